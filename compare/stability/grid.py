"""The cells of the stability atlas and the BSDF parameter grids: pure data.

A *cell* is one point of a parameter grid: a BSDF at one exponent or roughness and one
incidence angle (:class:`BsdfCell`), or a light at one parameter point (:class:`LightCell`;
each light kind of :mod:`.lights` makes its own grid). Cells are frozen dataclasses and carry
their own seed (:func:`cell_seed`, from the base seed and the cell's grid index), so that the
measurement of a cell (:func:`steradian.compare.stability.run.run_cell`) is a pure function of
its parameters and seed and can run in any process or on any machine.
"""

from __future__ import annotations

from dataclasses import dataclass

from steradian.errors import SteradianError

__all__ = ["StabilityError", "BsdfCell", "LightCell", "EXPONENTS", "ALPHAS", "SAMPLES", "ANGLES", "bsdf_cells",
           "control_cells", "cell_seed", "cost"]


class StabilityError(SteradianError):
    """Bad input to the stability sweep."""


EXPONENTS = {"quick": (0.0, 1.0, 10.0, 100.0, 1e3, 1e4, 1e5, 1e6),
             "full": (0.0, 0.1, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1e3, 3e3, 1e4, 3e4, 1e5, 3e5, 1e6)}
ALPHAS = {"quick": (1e-4, 1e-3, 1e-2, 0.1, 0.3, 0.5, 1.0),
          "full": (1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 0.03, 0.1, 0.2, 0.3, 0.4, 0.5, 0.7, 1.0)}
#: Samples per cell: chi-square histogram and Monte Carlo albedo.
SAMPLES = {"quick": {"chi2_samples": 500_000, "albedo_samples": 1 << 17},
           "full": {"chi2_samples": 1_000_000, "albedo_samples": 1 << 18}}
ANGLES = {"quick": (0.0, 45.0, 80.0, 89.9),
          "full": (0.0, 15.0, 30.0, 45.0, 60.0, 70.0, 80.0, 85.0, 89.0, 89.9)}


@dataclass(frozen=True)
class BsdfCell:
    """One BSDF grid point. ``params`` are the plugin's parameters except the swept one
    (``x_name`` = ``exponent`` or ``alpha``); ``pdf_x``: judge the samples against the pdf
    of this other value (the negative control), None for the real test."""

    method: str
    plugin: str
    params: tuple
    x_name: str
    x: float
    theta: float
    seed: int = 0
    pdf_x: float | None = None
    chi2_samples: int = 1_000_000
    albedo_samples: int = 1 << 18

    kind = "bsdf"

    def bsdf_dict(self, x=None) -> dict:
        return {"type": self.plugin, **dict(self.params), self.x_name: float(self.x if x is None else x)}

    def n_eff(self) -> float:
        """Exponent-equivalent sharpness: n, or 2/alpha^2 (Walter et al. 2007, sec. 5.2)."""
        if self.x_name == "exponent":
            return max(float(self.x), 1.0)
        return min(2.0 / max(float(self.x), 1e-4) ** 2, 1e9)


@dataclass(frozen=True)
class LightCell:
    """One light grid point: ``light`` names its kind in :data:`steradian.compare.stability.lights.LIGHTS`,
    which says what ``x``, ``y`` and ``params`` are (e.g. ``warnspot``: x = exponent, y = cutoff in
    degrees; ``point``: x = receiver distance in m, params: plugin, attenuation, position)."""

    method: str
    light: str
    x: float
    y: float = 0.0
    params: tuple = ()
    seed: int = 0
    samples: int = 1 << 16

    kind = "light"


def _methods(mode: str) -> list[tuple[str, str, dict, str]]:
    """(method label, plugin, fixed parameters, swept parameter) for the BSDF maps."""
    lobe = {"diffuse_reflectance": 0.0, "specular_reflectance": 1.0}  # the lobe alone: the tightest energy test
    out = [("phong", "phong", lobe, "exponent"),
           ("phong normalized=false", "phong", {**lobe, "normalized": False}, "exponent"),
           ("blinn", "blinn", lobe, "exponent"),
           ("blinn normalized=false", "blinn", {**lobe, "normalized": False}, "exponent")]
    combos = [(d, m, f) for d in ("beckmann", "ggx", "blinn") for m in ("smith", "vcavity")
              for f in ("conductor", "dielectric", "schlick")]
    if mode == "quick":  # every distribution x masking with F = 1 (a mirror: the tightest), two Fresnels on GGX
        combos = [c for c in combos if c[2] == "conductor"] + [("ggx", "smith", "dielectric"),
                                                               ("ggx", "smith", "schlick")]
    for d, m, f in combos:
        out.append((f"cooktorrance {d}/{m}/{f}", "cooktorrance",
                    {"distribution": d, "masking": m, "fresnel": f}, "alpha"))
    # Kulla & Conty (2017) [KullaConty2017] energy compensation, the fix for the loss above (a perfect mirror)
    out.append(("cooktorrance ggx/smith/conductor energy_compensation=true", "cooktorrance",
                {"distribution": "ggx", "masking": "smith", "fresnel": "conductor", "energy_compensation": True},
                "alpha"))
    for d in ("beckmann", "ggx"):
        out.append((f"roughconductor {d} (Mitsuba)", "roughconductor", {"distribution": d, "material": "none"},
                    "alpha"))
    for d in (("ggx",) if mode == "quick" else ("beckmann", "ggx")):
        out.append((f"roughplastic {d} (Mitsuba)", "roughplastic", {"distribution": d}, "alpha"))
    return out


def bsdf_cells(mode: str = "quick", seed: int = 0) -> list[BsdfCell]:
    """The BSDF grid of ``mode`` (``quick`` or ``full``), plus the wrong-pdf negative controls."""
    cells = []
    for k, (label, plugin, params, x_name) in enumerate(_methods(mode)):
        grid = EXPONENTS[mode] if x_name == "exponent" else ALPHAS[mode]
        for i, x in enumerate(grid):
            for j, theta in enumerate(ANGLES[mode]):
                cells.append(BsdfCell(label, plugin, tuple(sorted(params.items())), x_name, x, theta,
                                      seed=cell_seed(seed, k, i, j), **SAMPLES[mode]))
    cells += control_cells(seed)
    return cells


def control_cells(seed: int = 0) -> list[BsdfCell]:
    """Negative controls: samples of one parameter judged against the pdf of another (30 % and 20 % off)."""
    lobe = (("diffuse_reflectance", 0.0), ("specular_reflectance", 1.0))
    return [BsdfCell("control: phong, pdf of exponent 13", "phong", lobe, "exponent", 10.0, 45.0,
                     seed=cell_seed(seed, 99, 0, 0), pdf_x=13.0),
            BsdfCell("control: cooktorrance, pdf of alpha 0.06", "cooktorrance", (("distribution", "beckmann"),),
                     "alpha", 0.05, 45.0, seed=cell_seed(seed, 99, 1, 0), pdf_x=0.06)]


def cell_seed(seed: int, *index: int) -> int:
    """A per-cell seed from the base seed and the cell's grid index (deterministic, distinct)."""
    h = int(seed) & 0xFFFFFFFF
    for i in index:
        h = (h * 1000003 + int(i) + 1) & 0x7FFFFFFF
    return h


def cost(cell) -> float:
    """The relative cost of measuring ``cell`` (the sweep starts the costly cells first)."""
    if cell.kind == "bsdf":
        return 1.0 + cell.chi2_samples / 1e6
    return 0.5
