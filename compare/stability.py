"""Stability atlas: where each BSDF and light model fails, measured cell by cell.

A *cell* is one point of a parameter grid (a BSDF at one exponent or roughness
and one incidence angle; a light at one exponent and cutoff; a receiver at one
distance; an area light at one radius). :func:`run_cell` measures it and is a
pure function of the cell (its parameters and seed), so a sweep can be spread
over processes (:func:`run_sweep`, one Mitsuba variant per worker) or machines.
:func:`judge` turns the raw figures into flags in the parent process (the
Sidak bound depends on how many cells were run), :func:`findings` condenses the
flags into the table ``method | regime | symptom | measured figure | what
steradian does``, and :func:`write_outputs` writes ``index.html``,
``stability.md`` and ``results.json``.

Figures of a BSDF cell (incidence ``wi`` at ``theta`` from the normal):

- ``chi2_p``: Pearson chi-square p-value of the BSDF's sampling against its own
  ``pdf`` (Mitsuba's :class:`mitsuba.chi2.ChiSquareTest`, 1 % level), on a
  log-polar grid about the mirror direction (:func:`lobe_grid`): rows get finer
  towards the lobe's axis so that sharp lobes span many cells. On Mitsuba's
  plain (phi, cos theta) grid a lobe of exponent 1e3 falls into one row and the
  test fails for integration reasons, not sampler reasons.
- ``pdf_integral``: the chi-square harness's quadrature of ``pdf`` over the
  sphere (must not exceed 1; below 1 where samples are rejected).
- ``albedo_mc`` +- ``albedo_se``: the directional albedo from the plugin's own
  sample weights, mean of f cos / pdf, with its Monte Carlo standard error;
  ``albedo_quad`` +- ``quad_err``: an independent quadrature of ``eval`` over
  the same warped grid (composite Gauss-Legendre in both parameters; the error
  is the difference to the rule with half the panels). Energy gain: the Monte
  Carlo albedo exceeds 1 by more than its Sidak-corrected bound.
- ``reciprocity_err``: max |f(wi, wo) - f(wo, wi)| / max f over sampled and
  uniform ``wo``, with the float32 tolerance ``4 n_eff eps + 1e-5`` (``c^n``
  carries about n ulps of its base's error; ``n_eff`` the exponent or
  ``2/alpha^2``, Walter et al. 2007, sec. 5.2), capped at 1e-2.
- ``nan``/``inf``/``neg``: counts over every eval, pdf, sample weight and
  sample pdf the cell computed.

Units: BSDF values in sr^-1, albedo dimensionless, flux in W for I0 = 1 W/sr,
irradiance in W m^-2, distances in m, angles in degrees where named ``_deg``.

References: K. Pearson (1900) and Mitsuba 3's ``chi2.py`` for the test;
Z. Sidak (1967) for the bound (:mod:`steradian.compare.stats`); D. R. Warn,
"Lighting controls for synthetic images", SIGGRAPH 1983, for the spot's flux;
B. Walter et al., "Microfacet models for refraction through rough surfaces",
EGSR 2007, for n = 2/alpha^2 - 2.
"""

from __future__ import annotations

import fnmatch
import json
import math
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from . import analytic, stats
from steradian import selection as _selection
from steradian.errors import SteradianError
from steradian.outputs import atomic_path

__all__ = ["BsdfCell", "LightCell", "bsdf_cells", "control_cells", "light_cells", "lobe_cells", "SHARP_LOBES",
           "all_cells", "run_cell",
           "run_sweep", "judge", "findings", "verified_rows", "build_report", "write_outputs", "machine", "warn_flux",
           "StabilityError", "TABLE_HEADERS", "ACTIONS", "DETECTED_BY", "CHI2_CAUSES", "known_fixes", "doc_block",
           "check_doc", "update_doc", "DOC_BEGIN", "DOC_END", "FLOAT32_POSITIONS",
           "FLOAT32_UNDERFLOW", "POSITION_TOLERANCE", "load_note", "FIXED_REGIMES"]

#: A pdf integral above this fails: the harness quadrature is good to better than 1e-3 on
#: lobes it resolves (measured on the known-good cells; docs/stability.md).
PDF_INTEGRAL_MAX = 1.01
CHI2_LEVEL = 0.01
#: A pixel this many times the mean reads as a firefly (a display threshold, not a statistic).
FIREFLY_RATIO = 10.0
#: Below this many non-zero samples the mean of an area-light estimate is not judged for bias
#: (its distribution is far from normal; the z-test would not hold its level).
MIN_HITS = 100
#: Relative accuracy credited to the albedo quadrature at least (its half-panel error estimate can
#: be smaller): lobes it resolves integrate to their closed form within 6e-6 on this grid (Beckmann,
#: alpha 1e-4, at 45 deg: 1.0000055; Lafortune's phong n = 10 at normal incidence: 1.000000).
QUAD_FLOOR = 1e-5
#: Incidence angles from this on (degrees) are reported as their own regime.
GRAZING_DEG = 85.0
#: Spot cutoffs up to this (degrees) are reported as their own regime (float32 directions).
NARROW_CONE_DEG = 1.0
#: The mean sample weight disagrees with the quadrature of eval beyond both their errors.
WEIGHT_BIAS = "mean weight != quadrature of eval"
#: The symptom of a cell that produced NaN, Inf or negative values.
BAD_VALUES = "non-finite or negative values"
#: The symptom of receivers whose float32 positions move 1/r^2 by more than the probes accept.
FLOAT32_POSITIONS = "float32 positions"
#: The symptom of receivers so far from a point light that 1/r^2 is below float32's smallest normal number.
FLOAT32_UNDERFLOW = "float32 underflow"
#: The relative change of E that the probes allow float32 positions to cause (steradian.selection).
POSITION_TOLERANCE = _selection.POSITION_TOLERANCE
#: A cell's chi-square failure by its cause (steradian.stability_cells._chi2_cause), at any incidence.
CHI2_CAUSES = {"sampler": "chi2: sampler (an exact lobe of that width passes the harness there; two fresh "
                          "runs fail again)",
               "chance": "chi2: not reproduced (a fresh run with twice or three times the samples passes: the "
                         "1 % level's false alarms)",
               "repeats": "chi2 (a fresh run with twice the samples fails again)",
               "harness": "chi2: harness (an exact lobe of that width fails too)",
               "harness resolution": "chi2: harness resolution (passes on a 2x finer grid, as the exact lobe)",
               "harness integration": "chi2: harness integration (a fresh run fails, the same samples pass with the "
                                      "pdf integrated on 8x and 16x finer nodes per cell)"}

EXPONENTS = {"quick": (0.0, 1.0, 10.0, 100.0, 1e3, 1e4, 1e5, 1e6),
             "full": (0.0, 0.1, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1e3, 3e3, 1e4, 3e4, 1e5, 3e5, 1e6)}
ALPHAS = {"quick": (1e-4, 1e-3, 1e-2, 0.1, 0.3, 0.5, 1.0),
          "full": (1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 0.03, 0.1, 0.2, 0.3, 0.4, 0.5, 0.7, 1.0)}
#: Samples per cell: chi-square histogram and Monte Carlo albedo.
SAMPLES = {"quick": {"chi2_samples": 500_000, "albedo_samples": 1 << 17},
           "full": {"chi2_samples": 1_000_000, "albedo_samples": 1 << 18}}
ANGLES = {"quick": (0.0, 45.0, 80.0, 89.9),
          "full": (0.0, 15.0, 30.0, 45.0, 60.0, 70.0, 80.0, 85.0, 89.0, 89.9)}


class StabilityError(SteradianError):
    """Bad input to the stability sweep."""


# --- cells --------------------------------------------------------------------------------------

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
    """One light grid point: ``light`` = ``warnspot`` (x = exponent, y = cutoff in degrees),
    ``point`` (x = receiver distance in m, params: plugin, attenuation, position) or
    ``area`` (x = disk radius in m, params: technique)."""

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
                                      seed=_cell_seed(seed, k, i, j), **SAMPLES[mode]))
    cells += control_cells(seed)
    return cells


def control_cells(seed: int = 0) -> list[BsdfCell]:
    """Negative controls: samples of one parameter judged against the pdf of another (30 % and 20 % off)."""
    lobe = (("diffuse_reflectance", 0.0), ("specular_reflectance", 1.0))
    return [BsdfCell("control: phong, pdf of exponent 13", "phong", lobe, "exponent", 10.0, 45.0,
                     seed=_cell_seed(seed, 99, 0, 0), pdf_x=13.0),
            BsdfCell("control: cooktorrance, pdf of alpha 0.06", "cooktorrance", (("distribution", "beckmann"),),
                     "alpha", 0.05, 45.0, seed=_cell_seed(seed, 99, 1, 0), pdf_x=0.06)]


def light_cells(mode: str = "quick", seed: int = 0) -> list[LightCell]:
    """Warn spot (exponent x cutoff), point light (distance -> 0) and area light (radius -> 0) cells."""
    cells = []
    exps = (0.0, 1.0, 10.0, 100.0, 1e3, 1e4) if mode == "quick" else (0.0, 0.5, 1.0, 3.0, 10.0, 30.0, 100.0,
                                                                       300.0, 1e3, 3e3, 1e4)
    cuts = (0.01, 0.1, 1.0, 10.0, 45.0, 89.0, 90.0, 91.0, 120.0, 180.0)
    for i, s in enumerate(exps):
        for j, c in enumerate(cuts):
            cells.append(LightCell("warnspot", "warnspot", s, c, seed=_cell_seed(seed, 50, i, j),
                                   samples=SAMPLES[mode]["chi2_samples"]))
    dists = (1.0, 1e-3, 1e-6, 1e-10, 1e-15, 1e-18, 1e-19, 1e-20, 1e-25, 1e-30, 1e-38, 1e-44, 0.0)
    # the far side: 1/r^2 subnormal from 9.2e18 m, 0 in float32 from 2.6e22 m (grid indices after r -> 0's)
    dists_far = (1e19, 1e20, 1e22, 1e25)
    for k, (label, plugin, att, pos) in enumerate([
            ("point (Mitsuba), light at origin", "point", (0.0, 0.0, 1.0), (0.0, 0.0, 0.0)),
            ("attenuatedpoint 1/r^2, light at origin", "attenuatedpoint", (0.0, 0.0, 1.0), (0.0, 0.0, 0.0)),
            ("attenuatedpoint 1/r^2, light at (1, 2, 3)", "attenuatedpoint", (0.0, 0.0, 1.0), (1.0, 2.0, 3.0)),
            ("attenuatedpoint 1/(1 + 0.2 r + 0.5 r^2) (non-physical)", "attenuatedpoint", (1.0, 0.2, 0.5),
             (0.0, 0.0, 0.0))]):
        for i, r in enumerate(dists + dists_far):
            cells.append(LightCell(label, "point", r, params=(("attenuation", att), ("plugin", plugin),
                                                              ("position", pos)),
                                   seed=_cell_seed(seed, 60 + k, i, 0), samples=1024))
    radii = (1.0, 0.3, 0.1, 0.03, 0.01, 1e-3, 1e-4, 1e-5, 1e-6) if mode == "quick" else \
        (1.0, 0.5, 0.3, 0.1, 0.05, 0.03, 0.01, 3e-3, 1e-3, 3e-4, 1e-4, 1e-5, 1e-6, 1e-7)
    for k, tech in enumerate(("emitter", "bsdf")):
        for i, radius in enumerate(radii):
            cells.append(LightCell(f"disk area light, {tech} sampling", "area", radius,
                                   params=(("technique", tech),), seed=_cell_seed(seed, 70 + k, i, 0)))
    return cells + lobe_cells(mode, seed)


#: Sharp lobes of the lobe-light cells (the lobe alone, diffuse_reflectance 0): (label, BSDF dict items).
SHARP_LOBES = (("phong exponent 1000", (("type", "phong"), ("exponent", 1e3), ("diffuse_reflectance", 0.0),
                                        ("specular_reflectance", 1.0))),
               ("cooktorrance ggx alpha 0.01", (("type", "cooktorrance"), ("distribution", "ggx"), ("alpha", 0.01),
                                                ("diffuse_reflectance", 0.0))))


def lobe_cells(mode: str = "quick", seed: int = 0) -> list[LightCell]:
    """A sharp lobe lit by a small disk light in the viewer's mirror direction, by Mitsuba's ``direct``
    integrator with emitter sampling, BSDF sampling and both (MIS): x = the disk's radius (m) at 1 m."""
    radii = (0.1, 0.01, 1e-3) if mode == "quick" else (0.3, 0.1, 0.03, 0.01, 3e-3, 1e-3)
    cells = []
    for j, (label, bsdf) in enumerate(SHARP_LOBES):
        for k, tech in enumerate(("emitter", "bsdf", "mis")):
            for i, radius in enumerate(radii):
                cells.append(LightCell(f"sharp lobe, {tech} sampling: {label}", "lobe", radius,
                                       params=(("bsdf", bsdf), ("technique", tech)),
                                       seed=_cell_seed(seed, 80 + j, k, i)))
    return cells


def all_cells(mode: str = "quick", seed: int = 0) -> list:
    return bsdf_cells(mode, seed) + light_cells(mode, seed)


def _cell_seed(seed: int, *index: int) -> int:
    """A per-cell seed from the base seed and the cell's grid index (deterministic, distinct)."""
    h = int(seed) & 0xFFFFFFFF
    for i in index:
        h = (h * 1000003 + int(i) + 1) & 0x7FFFFFFF
    return h


# --- running ------------------------------------------------------------------------------------

def run_cell(cell) -> dict:
    """Measure one cell (in the current Mitsuba variant); a dict of plain numbers and strings."""
    from steradian import stability_cells as cells_impl

    t0 = time.perf_counter()
    if cell.kind == "bsdf":
        out = cells_impl.measure_bsdf(cell)
    elif cell.light == "warnspot":
        out = cells_impl.measure_warnspot(cell, warn_flux(float(cell.x), float(cell.y)))
    elif cell.light == "point":
        out = cells_impl.measure_point(cell)
    elif cell.light == "lobe":
        out = cells_impl.measure_lobe(cell, stats.FLOAT32_FLOOR)
    else:
        radius = float(cell.x)  # the cell's disk light gives 1 W m^-2 on its axis at height 1 m
        radiance = (radius ** 2 + 1.0) / (math.pi * radius ** 2)
        out = cells_impl.measure_area(cell, float(analytic.irradiance_disk(radiance, radius, 1.0)), stats.FLOAT32_FLOOR)
    base = {"kind": cell.kind, **{k: v for k, v in asdict(cell).items() if k != "params"},
            "params": dict(cell.params)}
    return {**base, **out, "seconds": time.perf_counter() - t0}


def _worker_init(variant: str) -> None:
    # One Mitsuba variant per worker process, set once; one Dr.Jit thread each, so that
    # N workers use N cores rather than N x N threads.
    from steradian import stability_cells

    stability_cells.init_worker(variant)


def run_sweep(cells: list, variant: str = "llvm_ad_rgb", workers: int | None = None, progress=None) -> list[dict]:
    """Run ``cells`` over ``workers`` processes (default: every core); results in cell order.

    Processes are spawned, not forked: a forked Dr.Jit/LLVM runtime is not safe.
    ``progress(done, total, result)`` is called as cells finish.
    """
    import concurrent.futures as cf
    import multiprocessing

    workers = max(1, min(workers or os.cpu_count() or 1, len(cells)))
    results: list = [None] * len(cells)
    # The costly cells first, so that the last ones to finish are short.
    order = sorted(range(len(cells)), key=lambda i: -_cost(cells[i]))
    with cf.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                                initializer=_worker_init, initargs=(variant,)) as pool:
        futures = {pool.submit(run_cell, cells[i]): i for i in order}
        for done, fut in enumerate(cf.as_completed(futures), 1):
            i = futures[fut]
            results[i] = fut.result()
            if progress is not None:
                progress(done, len(cells), results[i])
    return results


def _cost(cell) -> float:
    if cell.kind == "bsdf":
        return 1.0 + cell.chi2_samples / 1e6
    return 0.5


# --- judging ------------------------------------------------------------------------------------

def judge(results: list[dict], alpha: float = stats.DEFAULT_ALPHA) -> dict:
    """Add ``flags`` (a list of symptom names) to every result; return the bounds used.

    Monte Carlo comparisons use the two-sided Sidak bound over every such comparison of
    the sweep (:func:`steradian.compare.stats.z_bound`), so that a correct model is
    flagged anywhere in the sweep with probability at most ``alpha``.
    """
    bsdf = [r for r in results if r["kind"] == "bsdf"]
    # two per BSDF cell (energy gain, mean weight against eval), one per area-light and lobe-light cell (bias)
    m = max(1, 2 * len(bsdf) + len([r for r in results if r.get("light") in ("area", "lobe")]))
    bound = stats.z_bound(m, alpha)
    for r in results:
        r["flags"] = _bsdf_flags(r, bound) if r["kind"] == "bsdf" else _light_flags(r, bound)
    return {"z_bound": bound, "comparisons": m, "alpha": alpha, "chi2_level": CHI2_LEVEL,
            "pdf_integral_max": PDF_INTEGRAL_MAX}


def _quadrature_error(r: dict, bound: float) -> float | None:
    """The error of the quadrature of eval judged against ``bound``: the cell's (the rule with half
    the panels and the float32 rounding of the nodes, steradian.stability_cells._quadrature), at
    least QUAD_FLOOR relative. The float32 part is the standard error of the mean of the cell's
    rotated copies of the rule, from their spread: with few copies it is itself uncertain, so it is
    scaled by Student's t over the normal quantile at the bound's level (1.6 for 16 copies at
    |z| = 4.83), which keeps a correct cell's false-alarm probability at the bound's. Also stored
    as ``albedo_quad_err``."""
    q, qe = r.get("albedo_quad"), r.get("quad_err")
    if q is None or qe is None:
        return None
    qe = max(qe, QUAD_FLOOR * abs(q))
    f32, copies = r.get("quad_f32_err") or 0.0, r.get("quad_rotations") or 1
    if copies > 1 and f32 > 0:
        tail = 0.5 * math.erfc(bound / math.sqrt(2.0))
        t = stats.t_ppf(1.0 - tail, copies - 1) / bound
        qe = math.sqrt(qe * qe + (t * t - 1.0) * f32 * f32)  # f32 enters quad_err once already
    r["albedo_quad_err"] = qe
    return qe


def _chi2_failed(r: dict) -> bool:
    """p below the level, no p, or the harness's own sanity checks rejected (e.g. a sample in a cell
    of expected frequency 0): for BSDF and Warn-spot cells alike."""
    return r.get("chi2_p") is None or not r["chi2_p"] >= CHI2_LEVEL or bool(r.get("chi2_harness_fail"))


def _bsdf_flags(r: dict, bound: float) -> list[str]:
    flags = []
    if _chi2_failed(r):
        flags.append("chi2")
    if r.get("pdf_integral") is not None and r["pdf_integral"] > PDF_INTEGRAL_MAX:
        flags.append("pdf integral > 1")
    if r.get("pdf_below") is not None and r["pdf_below"] > 0:
        flags.append("pdf > 0 below the horizon")
    if r.get("sample_pdf_zero", 0) > 0:
        flags.append("samples where pdf() = 0")
    a, se = r.get("albedo_mc"), r.get("albedo_se")
    q, qe = r.get("albedo_quad"), _quadrature_error(r, bound)
    if a is None or se is None:
        flags.append("albedo not finite")
    else:
        r["gain_z"] = (a - 1.0) / math.hypot(se, stats.FLOAT32_FLOOR)
        if r["gain_z"] > bound:
            flags.append("energy gain")
        if q is not None and qe is not None:
            r["consistency_z"] = (a - q) / math.sqrt(se * se + qe * qe + (stats.FLOAT32_FLOOR * max(q, 1e-30)) ** 2)
            if abs(r["consistency_z"]) > bound:
                flags.append(WEIGHT_BIAS)
    if r.get("reciprocity_err") is None or r["reciprocity_err"] > r["reciprocity_tol"]:
        flags.append("reciprocity")
    if r.get("nan", 0) or r.get("inf", 0) or r.get("neg", 0):
        flags.append(BAD_VALUES)
    return flags


def _light_flags(r: dict, bound: float) -> list[str]:
    flags = []
    if r["light"] == "warnspot":
        if _chi2_failed(r):
            flags.append("chi2")
        for key, name in (("flux", "flux() error"), ("flux_eval", "eval'd flux error"),
                          ("flux_lt", "light-tracer flux error")):
            err, tol = r.get(key + "_rel_err"), r.get(key + "_tol")
            if err is None or abs(err) > tol:
                flags.append(name)
        if r.get("outside_cone", 0) > 0:
            flags.append("rays where I = 0")
    elif r["light"] == "point":
        if r.get("wrong", 0) or r.get("rel_err") is None or r["rel_err"] > r["rel_tol"]:
            flags.append("1/r^2 error")
        # the rounding of the positions, where the light is right for the positions it is given
        if "1/r^2 error" not in flags and r.get("position_err") is not None and r["position_err"] > POSITION_TOLERANCE:
            flags.append(FLOAT32_POSITIONS)
        if "1/r^2 error" not in flags and r.get("subnormal", 0):
            flags.append(FLOAT32_UNDERFLOW)
    else:
        if r.get("hits", 0) == 0:
            flags.append("no light found")
        elif r["hits"] < MIN_HITS:
            flags.append(f"under {MIN_HITS} hits")
        elif r.get("bias_z") is None or abs(r["bias_z"]) > bound:
            flags.append("biased")
        if r.get("firefly_ratio") is not None and r["firefly_ratio"] > FIREFLY_RATIO:
            flags.append("fireflies")
    if r.get("nan", 0) or r.get("inf", 0) or r.get("neg", 0):
        flags.append(BAD_VALUES)
    return flags


# --- Warn's closed form ---------------------------------------------------------------------------

def warn_flux(exponent: float, cutoff_deg: float) -> float:
    """Phi / I0 = 2 pi (1 - c^(s+1)) / (s+1), c = cos(theta_c), with c = max(cos, 0) for s > 0
    (Warn 1983: the cos^s lobe lives on the front hemisphere). Units: sr (W per W/sr)."""
    if exponent > 0:
        return float(analytic.flux_warnspot(1.0, exponent, math.radians(min(cutoff_deg, 90.0))))
    return float(analytic.flux_warnspot(1.0, 0.0, math.radians(cutoff_deg)))


# --- findings: the table ------------------------------------------------------------------------

T = "tests/test_stability.py::"
#: The test that shows the atlas detects each symptom (the cells behind it, with a control that passes).
DETECTED_BY = {
    "chi2": T + "test_wrong_pdf_fails_chi_square",
    "energy gain": T + "test_classic_phong_gains_energy_and_is_labelled",
    WEIGHT_BIAS: T + "test_weight_bias_is_detected",
    "pdf integral > 1": T + "test_pdf_integral_and_pdf_below_the_horizon_are_detected",
    "pdf > 0 below the horizon": T + "test_pdf_integral_and_pdf_below_the_horizon_are_detected",
    "reciprocity": T + "test_reciprocity_check_detects_an_asymmetric_bsdf",
    "samples where pdf() = 0": T + "test_judge_flags_each_symptom",
    BAD_VALUES: T + "test_judge_flags_each_symptom",
    "albedo not finite": T + "test_judge_flags_each_symptom",
    "1/r^2 error": T + "test_point_light_near_the_light_is_right_or_inf",
    FLOAT32_POSITIONS: T + "test_float32_positions_are_flagged",
    FLOAT32_UNDERFLOW: T + "test_point_light_far_side_is_right_subnormal_or_flagged",
    "fireflies": T + "test_bsdf_sampling_misses_a_small_area_light",
    "no light found": T + "test_bsdf_sampling_misses_a_small_area_light",
    f"under {MIN_HITS} hits": T + "test_bsdf_sampling_misses_a_small_area_light",
    "biased": T + "test_judge_flags_each_symptom",
    "rays where I = 0": "tests/test_warnspot.py::test_narrow_cone_rays_stay_inside_and_follow_the_density",
    "flux() error": T + "test_warnspot_beyond_90_degrees_matches_the_clamped_closed_form",
    "eval'd flux error": T + "test_warnspot_beyond_90_degrees_matches_the_clamped_closed_form",
    "light-tracer flux error": T + "test_warnspot_beyond_90_degrees_matches_the_clamped_closed_form",
    "refused": T + "test_judge_flags_each_symptom",
}
for _cause in CHI2_CAUSES.values():
    DETECTED_BY[_cause] = T + "test_grazing_chi2_failure_is_split_into_harness_and_sampler"
DETECTED_BY[CHI2_CAUSES["repeats"]] = DETECTED_BY["chi2"]
DETECTED_BY[CHI2_CAUSES["harness integration"]] = (T + "test_a_step_in_the_pdf_is_the_harness_integration_not_"
                                                   "the_sampler")
DETECTED_BY[CHI2_CAUSES["harness resolution"]] = (T + "test_a_chi2_failure_of_the_grid_resolution_passes_on_the_"
                                                  "finer_grid")

_MIS_DEFAULT = ("better default: steradian's measurements never sample area lights by the BSDF alone "
                "(probes and irradiance maps: the closed form with a control variate, or emitter sampling "
                "with MIS; Mitsuba's path/direct weight both by MIS) "
                "(tests/test_stability.py::test_measurements_sample_small_area_lights)")
_FAR_REFUSAL = ("refusal: measure irradiance refuses probes farther than 2^63 = 9.2e18 m from a point or spot light, "
                "where float32's 1/r^2 is subnormal or 0 (steradian.selection.MAX_DISTANCE) "
                "(tests/test_probe_float32.py::test_far_from_the_light_is_refused_in_one_line)")
_LOBE_TEST = "tests/test_stability.py::test_sharp_lobe_under_a_small_light_needs_emitter_samples_and_mis_holds"
_LOBE_MIS = ("better default: steradian's measurements never sample area lights by the BSDF alone (probes and "
             "irradiance maps: emitter sampling with MIS, or the closed form); Mitsuba's path and direct weight "
             "emitter and BSDF samples by MIS, unbiased with no fireflies from a 1 mm to a 0.3 m disk "
             f"({_LOBE_TEST})")
_PRECISION = "tests/test_bsdf_precision.py::"
_SHARP_LOBES = _PRECISION + "test_sharp_phong_family_lobes_pass_the_atlas_cell"
_VCAVITY = ("fixed: wi.h = |wi+wo|/2, reciprocal to float32 (plugins/cooktorrance.py, half_cosine) "
            f"({_PRECISION}test_vcavity_masking_is_reciprocal_and_float32_accurate_at_grazing, "
            f"{_PRECISION}test_vcavity_brdf_is_reciprocal_at_grazing_incidence)")
_PHONG = ("fixed: cos^n from |R-wo|^2/2 via log1p; passes to n = 1e9 at 0-80 deg (docs/models.md, Float32 "
          f"limits); 89.9 deg remains the grazing regime ({_PRECISION}test_phong_lobe_keeps_float32_precision_at_"
          f"large_exponents, {_SHARP_LOBES})")
_BLINN = ("fixed: cos^n(theta_h) from tan^2 theta_h via log1p (docs/models.md, Float32 limits) "
          f"({_PRECISION}test_blinn_lobe_keeps_float32_precision_at_large_exponents, {_SHARP_LOBES})")
_PHONG_D = f"fixed: Phong D as (1+tan^2)^(-n/2) (plugins/cooktorrance.py, phong_d) ({_SHARP_LOBES})"
_COMPENSATION = ("fixed to the tables' accuracy: tables crowd towards grazing incidence, store the losses, "
                 "normalized by the average as read (plugins/_ms_tables.py); furnace within 2e-3 of 1 at alpha "
                 "1e-4..1, 0-89.9 deg, the gain left here within it "
                 f"({_PRECISION}test_energy_compensation_furnace_reads_one_at_grazing_incidence, control "
                 f"{_PRECISION}test_furnace_check_catches_a_misnormalized_compensation)")
_BECKMANN_VNDF = ("baseline: Mitsuba's Beckmann visible normals follow the exact Smith G1(wi) (Walter 2007, eq. 25), "
                  "its pdf and weights the rational approximation (eq. 27): the mean weight is off by "
                  "G1/G1_approx - 1, up to 0.31 %, beyond 1e-4 where alpha tan(theta_i) > 0.46 (at any incidence); "
                  "cooktorrance's pdf carries the exact G1 (plugins/cooktorrance.py, _visible_scale) "
                  f"({_PRECISION}test_beckmann_visible_normal_weights_follow_the_exact_smith_g1)")
_BECKMANN_G1 = ("fixed: the visible-normal pdf and weights carry the exact Smith G1(wi) (Walter 2007, eq. 25) that "
                "Mitsuba's sampler draws with (plugins/cooktorrance.py, _visible_scale) "
                f"({_PRECISION}test_beckmann_visible_normal_weights_follow_the_exact_smith_g1, control "
                f"{_PRECISION}test_beckmann_weight_check_catches_the_approximate_g1)")
#: Where float32 wi and wo move a microfacet lobe's half vector by this fraction of its half-width or
#: more, the harness cannot judge the sampler: at alpha 1e-4 and 89 deg (a shift of 4.8 %) the pdf at
#: float32 directions is off by 5 % rms over the lobe and an exact lobe of that shape fails 17 of 20
#: seeds (tests/test_stability.py::test_a_marginal_harness_is_judged_by_several_control_runs).
F32_HALF_VECTOR_SHIFT = 0.03


def _half_vector_shift(r: dict) -> float:
    from steradian.stability_cells import float32_node_shift
    return float32_node_shift(r["theta"], r["n_eff"])


_F32_HALF_VECTORS = ("none: the harness cannot judge the sampler where float32 wi and wo move the half vector by "
                     f"{F32_HALF_VECTOR_SHIFT:.0%} of the lobe's half-width or more "
                     "(steradian.stability_cells.float32_node_shift): at alpha 1e-4 and 89 deg the pdf at float32 "
                     "directions is off by 5 % rms over the lobe, an exact lobe of that shape fails 17 of 20 seeds and "
                     "Mitsuba's roughconductor gives the same p on the same samples; the mean weight agrees with the "
                     "quadrature there (tests/test_stability.py::test_a_marginal_harness_is_judged_by_several_control_"
                     "runs, tests/test_stability.py::test_float32_half_vector_cells_are_a_regime_apart)")
#: What steradian does, for (method prefix, symptom) pairs where the project documents or handles
#: it: the handling and, in parentheses, the test that shows it. Anything not listed reads "none
#: (reported here only)" with the test that shows the atlas detects the symptom (:data:`DETECTED_BY`).
#: A regime apart (BSDFs: "grazing" from GRAZING_DEG on, "below grazing"; lights: "narrow cone") is
#: matched as "symptom (regime)" first, then "symptom"; the method is a prefix, with * and ? as in fnmatch.
ACTIONS = {
    ("cooktorrance", "energy loss"): "fix offered: energy_compensation=true (Kulla & Conty 2017; Known fixes) "
                                     "(tests/test_cooktorrance.py::test_without_energy_compensation_the_furnace_"
                                     "loses_energy)",
    ("attenuatedpoint", "1/r^2 error"): "better method: the distance from the offset scaled by its largest "
                                        "component, 1/r^2 as (1/(r sqrt c))^2: right or +inf (plugins/warnspot.py, "
                                        "Near the light) (tests/test_attenuatedpoint.py::test_inverse_square_is_"
                                        "right_or_inf_down_to_the_light)",
    ("attenuatedpoint", FLOAT32_POSITIONS): "refusal: measure irradiance refuses probes where float32 positions move "
                                            f"E by more than {POSITION_TOLERANCE:g} (steradian.selection.check_"
                                            "delta_light_distance) (tests/test_probe_float32.py::test_cli_refuses_in_"
                                            "one_line_naming_file_row_and_range)",
    ("cooktorrance", CHI2_CAUSES["sampler"] + " (float32 half vectors)"): _F32_HALF_VECTORS,
    ("roughconductor", CHI2_CAUSES["sampler"] + " (float32 half vectors)"): _F32_HALF_VECTORS,
    ("point (Mitsuba)", "1/r^2 error (far)"): _FAR_REFUSAL,
    ("attenuatedpoint", "1/r^2 error (far)"): _FAR_REFUSAL,  # the non-physical decay overflows float32 there
    ("", FLOAT32_UNDERFLOW): _FAR_REFUSAL,
    ("point (Mitsuba)", FLOAT32_POSITIONS): "refusal: measure irradiance refuses probes where float32 positions move "
                                            f"E by more than {POSITION_TOLERANCE:g} (tests/test_probe_float32.py::"
                                            "test_the_refusal_is_needed_closer_in)",
    ("disk area light, bsdf", "fireflies"): _MIS_DEFAULT,
    ("disk area light, bsdf", "no light found"): _MIS_DEFAULT,
    ("disk area light, bsdf", f"under {MIN_HITS} hits"): _MIS_DEFAULT,
    ("sharp lobe, bsdf", "fireflies"): _LOBE_MIS,
    ("sharp lobe, bsdf", "no light found"): _LOBE_MIS,
    ("sharp lobe, bsdf", f"under {MIN_HITS} hits"): _LOBE_MIS,
    ("sharp lobe, emitter", "fireflies"): _LOBE_MIS,
    ("", CHI2_CAUSES["chance"]): "none needed: a false alarm of the per-cell 1 % level, not reproduced "
                                 "(tests/test_stability.py::test_a_chi2_false_alarm_is_not_reproduced)",
    ("", CHI2_CAUSES["harness"]): "none: the atlas's harness cannot judge this lobe (an exact von Mises-Fisher lobe "
                                  "of the same width and shape fails there too); no finding about the sampler "
                                  "(tests/test_stability.py::test_grazing_chi2_failure_is_split_into_harness_and_"
                                  "sampler)",
    ("", CHI2_CAUSES["harness resolution"]): "none needed: the cell's grid is too coarse for the lobe there (the exact "
                                             "lobe fails on it too); on a grid twice as fine the BSDF passes, as the "
                                             "exact lobe (tests/test_stability.py::test_a_chi2_failure_of_the_grid_"
                                             "resolution_passes_on_the_finer_grid)",
    ("", CHI2_CAUSES["harness integration"]): "none needed: the harness's 10 x 10 trapezoid nodes per cell do not "
                                              "integrate the pdf there (Phong at n <= 0.1: max(cos, 0)^n about the "
                                              "mirror direction steps on a great circle that no row follows); the "
                                              "same samples pass with 80 x 80 and 160 x 160, as an exact uniform "
                                              "lobe with the same step (tests/test_stability.py::test_a_step_in_the_"
                                              "pdf_is_the_harness_integration_not_the_sampler)",
    # --- the float32 work on the BSDF plugins (tests/test_bsdf_precision.py); a "fixed" row is what the
    # fix leaves (the regime that still fails), a regime the fix cleared has no row
    # (the V-cavity, Phong, Blinn and Phong-D fixes cleared their regimes: see FIXED_REGIMES)
    ("cooktorrance * energy_compensation=true", "energy gain"): _COMPENSATION,
    # the bias of Mitsuba's Beckmann visible normals, at every incidence where alpha tan(theta_i) > 0.46
    ("roughconductor beckmann (Mitsuba)", WEIGHT_BIAS): _BECKMANN_VNDF,
}


def _action(method: str, symptom: str, regime: str, labelled: int, total: int) -> str:
    """What steradian does: measured (the material's nonphysical label), from :data:`ACTIONS`, or
    "none (reported here only)"; each with the test that shows it."""
    detected = DETECTED_BY.get(symptom, T + "test_judge_flags_each_symptom")
    if method.startswith("control"):
        return f"negative control: must fail ({detected})"
    if symptom == "energy gain" and labelled == total:
        return ("label: the material sets nonphysical (written to output headers) "
                f"(tests/test_stability.py::test_classic_phong_gains_energy_and_is_labelled)")
    if symptom == "energy gain" and labelled:
        return f"label on {labelled} of {total} cells (nonphysical); none on the others ({detected})"
    keys = ([f"{symptom} ({regime})"] if regime else []) + [symptom]
    for key in keys:
        for (m, sym), v in sorted(ACTIONS.items(), key=lambda kv: -len(kv[0][0])):
            if fnmatch.fnmatchcase(method, m + "*") and sym == key:
                return v
    if "(Mitsuba)" in method:
        return f"baseline: Mitsuba built-in, reported here only (detected: {detected})"
    return f"none (reported here only; detected: {detected})"


def _span(values, unit="") -> str:
    v = sorted(set(values))
    f = (lambda x: f"{x:g}{unit}")
    return f(v[0]) if len(v) == 1 else f"{f(v[0])} to {f(v[-1])}"


def _point_figure(rows: list[dict], symptom: str) -> str:
    """The figure of a point light's "1/r^2 error" or "float32 underflow" rows, in words."""
    if symptom == "1/r^2 error":
        zero = [r for r in rows if r.get("zero")]
        # the relative error over receivers with a normal float32 value (none in a far cell: rel_err 0 there)
        worst = max((r["rel_err"] for r in rows if r.get("rel_err") is not None
                     and r.get("subnormal", 0) < r["receivers"]), default=None)
        text = (f"{sum(r.get('wrong', 0) for r in rows)} of {sum(r['receivers'] for r in rows)} receivers wrong; "
                f"max relative error {worst:.3g} where finite") if worst is not None else "no normal float32 value"
        far = [r for r in zero if r["x"] > 1.0]
        near = [r for r in zero if r["x"] <= 1.0]
        return (text + (f"; value 0 from r = {max(r['x'] for r in near):g} m down" if near else "")
                + (f"; value 0 from r = {min(r['x'] for r in far):g} m on (float32 holds 1/decay there)"
                   if far else ""))
    # FLOAT32_UNDERFLOW
    return (f"{sum(c['subnormal'] for c in rows)} of {sum(c['receivers'] for c in rows)} receivers where 1/decay "
            f"is below 1.2e-38 (r = {_span([c['x'] for c in rows], ' m')}): the light returns its float32 "
            f"rounding, subnormal or 0 ({sum(c['zero'] for c in rows)} zeros where float32 holds it)")


def _figure(rows: list[dict], symptom: str) -> str:
    """The worst measured value of ``symptom`` over ``rows`` (failing cells of one method), in words."""
    def at(r):
        if r["kind"] == "bsdf":
            return f" at {r['x_name']} {r['x']:g}, {r['theta']:g} deg"
        if r["light"] == "warnspot":
            return f" at exponent {r['x']:g}, cutoff {r['y']:g} deg"
        return f" at {r['x']:g} m"
    if symptom == "chi2" or symptom in CHI2_CAUSES.values():
        r = min(rows, key=lambda r: r.get("chi2_p") if r.get("chi2_p") is not None else -1)
        harness = sum(1 for r in rows if r.get("chi2_harness_fail"))
        text = f"p = {r.get('chi2_p') or 0:.2g}{at(r)}" + (f"; {harness} by the harness's sanity checks" if harness
                                                         else "")
        retest = [float(f"{c['retest_p'] or 0.0:.2g}") for c in rows if "retest_p" in c]
        if retest:
            text += f"; fresh run p {_span(retest)}"
        second = [float(f"{c['retest2_p'] or 0.0:.2g}") for c in rows if "retest2_p" in c]
        if second:
            text += f", second fresh run p {_span(second)}"
        if symptom != "chi2" and any("control_p" in c for c in rows):  # the exact lobe, this grid and the finer
            ctrl = [float(f"{c.get('control_p') or 0.0:.2g}") for c in rows]
            text += f"; exact lobe p {_span(ctrl)}"
            fine = [float(f"{c['control_fine_p']:.2g}") for c in rows if c.get("control_fine_p") is not None]
            if fine:
                text += f", on the finer grid {_span(fine)}"
            integrated = [float(f"{c['integrated_p'] or 0.0:.2g}") for c in rows if "integrated_p" in c]
            if integrated:
                text += f"; fresh samples, pdf on finer nodes: p {_span(integrated)}"
        return text
    if symptom == "energy gain":
        r = max(rows, key=lambda r: r["albedo_mc"])
        return f"albedo {r['albedo_mc']:.4g} +- {r['albedo_se']:.2g}{at(r)}"
    if symptom == "pdf integral > 1":
        r = max(rows, key=lambda r: r["pdf_integral"])
        return f"pdf integral {r['pdf_integral']:.4g}{at(r)}"
    if symptom == "pdf > 0 below the horizon":
        r = max(rows, key=lambda r: r["pdf_below"])
        return f"integral of pdf below the horizon {r['pdf_below']:.3g}{at(r)}"
    if symptom == "samples where pdf() = 0":
        r = max(rows, key=lambda r: r["sample_pdf_zero"])
        return f"{r['sample_pdf_zero']} of {r['albedo_samples']} samples{at(r)}"
    if symptom == WEIGHT_BIAS:
        r = max(rows, key=lambda r: abs(r["albedo_mc"] - r["albedo_quad"]))
        return f"mean weight {r['albedo_mc']:.4g} vs quadrature {r['albedo_quad']:.4g} +- {r['quad_err']:.1g}{at(r)}"
    if symptom == "reciprocity":
        r = max(rows, key=lambda r: r["reciprocity_err"] or 0)
        return f"max |f(wi,wo) - f(wo,wi)| / max f = {r['reciprocity_err']:.2g}{at(r)}"
    if symptom == BAD_VALUES:
        # spelled out: "NaN" in a report reads as a failed computation of the report itself
        return f"{sum(r.get('nan', 0) for r in rows)} not-a-number, {sum(r.get('inf', 0) for r in rows)} " \
               f"infinite, {sum(r.get('neg', 0) for r in rows)} negative values"
    if symptom in ("1/r^2 error", FLOAT32_UNDERFLOW):
        return _point_figure(rows, symptom)
    if symptom == FLOAT32_POSITIONS:
        r = max(rows, key=lambda r: r["position_err"])
        first = max(rows, key=lambda r: r["x"])
        return (f"E r^2 / I against the nominal r off by up to {first['position_err']:.2g} at r = {first['x']:g} m "
                f"({r['position_err']:.2g} at {r['x']:g} m); the light's value for the rounded positions is right")
    if symptom == "fireflies":
        r = max(rows, key=lambda r: r["firefly_ratio"])
        return f"max pixel / mean = {r['firefly_ratio']:.3g}, relative variance {r['rel_variance']:.3g} per sample " \
               f"at radius {r['x']:g} m ({r['spp']} spp)"
    if symptom in ("no light found", f"under {MIN_HITS} hits"):
        return f"{min(r['hits'] for r in rows)} of {rows[0]['samples']} samples hit the light"
    if symptom == "rays where I = 0":
        return f"{sum(r['outside_cone'] for r in rows)} of {sum(r['rays'] for r in rows)} rays"
    key = {"flux() error": "flux_rel_err", "eval'd flux error": "flux_eval_rel_err",
           "light-tracer flux error": "flux_lt_rel_err", "biased": "bias_z"}.get(symptom)
    if key:
        r = max(rows, key=lambda r: abs(r.get(key) or 0))
        return f"{key} = {r.get(key):.3g}{at(r)}"
    return f"{len(rows)} cells"


def _regime(rows: list[dict], total: int) -> str:
    r0 = rows[0]
    if r0["kind"] == "bsdf":
        text = f"{r0['x_name']} {_span([r['x'] for r in rows])}, incidence {_span([r['theta'] for r in rows], ' deg')}"
    elif r0["light"] == "warnspot":
        text = f"exponent {_span([r['x'] for r in rows])}, cutoff {_span([r['y'] for r in rows], ' deg')}"
    elif r0["light"] == "point":
        text = f"receiver distance {_span([r['x'] for r in rows], ' m')}"
    else:
        text = f"disk radius {_span([r['x'] for r in rows], ' m')} at 1 m"
    return f"{text} ({len(rows)} of {total} cells)"


def _regime_class(r: dict) -> str:
    """A regime reported apart from the rest: grazing incidence (there the horizon, not the
    parameter, is the cause) and cones of 1 degree or less (float32 directions)."""
    if r["kind"] == "bsdf":
        if r.get("x_name") == "alpha" and r.get("n_eff") and _half_vector_shift(r) >= F32_HALF_VECTOR_SHIFT:
            return "float32 half vectors"
        return "grazing" if r["theta"] >= GRAZING_DEG else "below grazing"
    if r["light"] == "warnspot":
        return "narrow cone" if r["y"] <= NARROW_CONE_DEG else ""
    if r["light"] == "point":
        return "far" if r["x"] > 1.0 else ""  # beyond 1 m: float32 underflow, not the rounding near the light
    return ""


def _verified_lights(results: list[dict]) -> list[list[str]]:
    """Rows for the light regimes where steradian clamps or does better, found right by the sweep."""
    rows = []
    past = [r for r in results if r.get("light") == "warnspot" and r["x"] > 0 and r["y"] > 90 and
            not {"flux() error", "eval'd flux error", "light-tracer flux error"} & set(r.get("flags", []))]
    if past:
        worst = max(max(abs(r["flux_rel_err"]), abs(r["flux_eval_rel_err"]), abs(r["flux_lt_rel_err"] or 0))
                    for r in past)
        rows.append(["warnspot", f"exponent {_span([r['x'] for r in past])}, cutoff "
                     f"{_span([r['y'] for r in past], ' deg')} ({len(past)} cells)",
                     "none: flux matches Warn's closed form with max(cos theta_c, 0)",
                     f"max |flux / closed form - 1| = {worst:.2g} (flux(), eval quadrature, light tracer)",
                     "clamp: emission stops at 90 deg for s > 0 (plugins/warnspot.py) "
                     "(tests/test_warnspot.py::test_flux_is_what_is_emitted_beyond_90_degrees)"])
    narrow = [r for r in results if r.get("light") == "warnspot" and r["y"] <= NARROW_CONE_DEG]
    good = [r for r in narrow if "rays where I = 0" not in r.get("flags", []) and
            ("chi2" not in r.get("flags", []) or r.get("chi2_cause") == "chance")]
    if good:
        chance = sum(1 for r in good if r.get("chi2_cause") == "chance")
        rows.append(["warnspot", f"exponent {_span([r['x'] for r in good])}, cutoff "
                     f"{_span([r['y'] for r in good], ' deg')} ({len(good)} of {len(narrow)} cells)",
                     "none: chi-square passes, no ray outside the cone",
                     f"min p = {min(r['chi2_p'] for r in good):.2g}" + (f" ({chance} not reproduced by a fresh "
                     "run)" if chance else "") + f"; {sum(r['outside_cone'] for r in good)} of "
                     f"{sum(r['rays'] for r in good)} rays where I = 0",
                     "better method: rays sampled and the cone tested on 1 - cos(theta) (plugins/warnspot.py, "
                     "Precision) (tests/test_warnspot.py::test_narrow_cone_rays_stay_inside_and_follow_the_density)"])
    near = [r for r in results if r.get("light") == "point" and dict(r["params"]).get("plugin") == "attenuatedpoint"
            and "1/r^2 error" not in r.get("flags", []) and BAD_VALUES not in r.get("flags", []) and r["x"] < 1e-6]
    if near:
        rows.append(["attenuatedpoint, light at origin or at (1, 2, 3)",
                     f"receiver distance {_span([r['x'] for r in near], ' m')} ({len(near)} cells)",
                     "none: the value for the float32 positions, or +inf where 1/decay exceeds float32",
                     f"{sum(r['overflow'] for r in near)} of {sum(r['receivers'] for r in near)} receivers at +inf "
                     f"(1/r^2 > 3.4e38), the others within {max(r['rel_err'] for r in near):.2g} of 1/decay; "
                     f"{sum(r['zero'] for r in near)} zeros",
                     ACTIONS[("attenuatedpoint", "1/r^2 error")]])
    emitter = [r for r in results if r.get("light") == "area" and dict(r["params"]).get("technique") == "emitter"
               and not r.get("flags")]
    if emitter:
        r = max(emitter, key=lambda r: r["firefly_ratio"] or 0)
        rows.append([r["method"], f"disk radius {_span([c['x'] for c in emitter], ' m')} ({len(emitter)} cells)",
                     "none: unbiased, no fireflies", f"max pixel / mean <= {r['firefly_ratio']:.3g}, relative "
                     f"variance <= {max(c['rel_variance'] for c in emitter):.3g} per sample",
                     _MIS_DEFAULT])
    return rows


#: Regimes a float32 fix of the BSDF plugins cleared: (method pattern as in ACTIONS, regime in words,
#: which cells, the symptoms the fix removed, what steradian does). Their cells are reported as one
#: row each, with how many of them show none of those symptoms; a cell that still does keeps its
#: own row in the table with the default handling.
FIXED_REGIMES = [
    ("cooktorrance */vcavity/", "grazing", lambda r: r["theta"] >= GRAZING_DEG, ("reciprocity",), _VCAVITY),
    ("phong", "exponent 1e4 and up, below grazing", lambda r: r["x"] >= 1e4 and r["theta"] < GRAZING_DEG,
     ("chi2", "pdf integral > 1", WEIGHT_BIAS), _PHONG),
    ("blinn", "exponent 1e4 and up, below grazing", lambda r: r["x"] >= 1e4 and r["theta"] < GRAZING_DEG,
     ("chi2", "pdf integral > 1", WEIGHT_BIAS), _BLINN),
    ("cooktorrance blinn/", "alpha 0.01 and below, below grazing",
     lambda r: r["x"] <= 0.01 and r["theta"] < GRAZING_DEG, ("chi2", "pdf integral > 1", WEIGHT_BIAS), _PHONG_D),
    # where Mitsuba's approximate G1 departs from the exact one by more than 1e-4 (alpha tan(theta_i) > 0.46)
    ("cooktorrance beckmann/", "alpha tan(theta_i) above 0.46",
     lambda r: r["x"] * math.tan(math.radians(r["theta"])) > 0.46, (WEIGHT_BIAS,), _BECKMANN_G1),
]


def _verified_bsdfs(results: list[dict]) -> list[list[str]]:
    rows = []
    for pattern, words, where, cleared, action in FIXED_REGIMES:
        cells = [r for r in results if r["kind"] == "bsdf" and not r["method"].startswith("control")
                 and fnmatch.fnmatchcase(r["method"], pattern + "*") and where(r)]
        good = [r for r in cells if not set(cleared) & set(r.get("flags", []))]
        if not good:
            continue
        figure = {"reciprocity": f"max |f(wi,wo) - f(wo,wi)| / max f = {max(r['reciprocity_err'] or 0 for r in good):.2g}",
                  "chi2": f"min chi-square p = {min(r['chi2_p'] or 0 for r in good):.2g}",
                  "pdf integral > 1": f"max pdf integral {max(r['pdf_integral'] or 0 for r in good):.4g}",
                  WEIGHT_BIAS: f"max |z| mean weight vs quadrature {max(abs(r.get('consistency_z', 0)) for r in good):.2g}"}
        methods = sorted({r["method"] for r in cells})
        rows.append([", ".join(methods) if len(methods) <= 2 else pattern.rstrip("/") + " (every combination)",
                     f"{words}: {good[0]['x_name']} {_span([r['x'] for r in good])}, incidence "
                     f"{_span([r['theta'] for r in good], ' deg')} ({len(good)} of {len(cells)} cells)",
                     "none of: " + ", ".join(cleared), "; ".join(figure[c] for c in cleared), action])
    return rows


def _verified_lobes(results: list[dict]) -> list[list[str]]:
    """A row per sharp lobe whose MIS cells (Mitsuba's direct, emitter and BSDF samples) are all unbiased
    with no fireflies, with what each strategy alone reads at the ends of the radii."""
    rows = []
    lobe = [r for r in results if r.get("light") == "lobe"]
    for label, _ in SHARP_LOBES:
        mis = [r for r in lobe if r["method"] == f"sharp lobe, mis sampling: {label}"]
        if not mis or any(r.get("flags") for r in mis):
            continue
        big, small = max(c["x"] for c in mis), min(c["x"] for c in mis)

        def variance(tech, x):
            v = [c["rel_variance"] for c in lobe if c["method"] == f"sharp lobe, {tech} sampling: {label}"
                 and c["x"] == x and c.get("rel_variance") is not None]
            return f"{v[0]:.3g}" if v else "no figure"
        rows.append([mis[0]["method"], f"disk radius {_span([c['x'] for c in mis], ' m')} at 1 m ({len(mis)} cells)",
                     "none: unbiased, no fireflies",
                     f"max pixel / mean <= {max(c['firefly_ratio'] for c in mis):.3g}, |bias z| <= "
                     f"{max(abs(c['bias_z']) for c in mis):.2g}; relative variance per sample at {big:g} m: MIS "
                     f"{variance('mis', big)}, emitter {variance('emitter', big)}, BSDF {variance('bsdf', big)}; at "
                     f"{small:g} m: MIS {variance('mis', small)}, emitter {variance('emitter', small)}, BSDF "
                     f"{variance('bsdf', small)}", _LOBE_MIS])
    return rows


def verified_rows(results: list[dict]) -> list[list[str]]:
    """Rows for regimes where steradian clamps, fixed or does better and the sweep found it right."""
    return _verified_bsdfs(results) + _verified_lights(results) + _verified_lobes(results)


def findings(results: list[dict]) -> list[list[str]]:
    """Rows ``[method, regime, symptom, measured figure, what steradian does]``: one per method and
    symptom that any cell of the sweep showed (the flags of :func:`judge`), worst figure first."""
    by_method: dict[str, list[dict]] = {}
    for r in results:
        by_method.setdefault(r["method"], []).append(r)
    rows = []
    for method, cells in by_method.items():
        symptoms: dict[tuple, list[dict]] = {}
        for r in cells:
            # grazing incidence apart: there the horizon, not the parameter, is the cause
            regime = _regime_class(r)
            for f in r.get("flags", []) + (["refused"] if r.get("refused") else []):
                if f == "chi2" and r.get("chi2_cause"):  # re-tested for its cause
                    f = CHI2_CAUSES[r["chi2_cause"]]
                symptoms.setdefault((f, regime), []).append(r)
        for (symptom, regime), bad in symptoms.items():
            labelled = sum(1 for r in bad if r.get("labelled"))
            action = _action(method, symptom, regime, labelled, len(bad))
            rows.append([method, _regime(bad, len(cells)), symptom, _figure(bad, symptom), action])
    return rows + verified_rows(results)


#: The single-scattering model and its fix, measured side by side (a perfect mirror: the white furnace).
UNCOMPENSATED = "cooktorrance ggx/smith/conductor"
COMPENSATED = "cooktorrance ggx/smith/conductor energy_compensation=true"
_KC_TEST = "tests/test_cooktorrance.py::test_energy_compensation_white_furnace_reads_one"
#: The compensated furnace's accuracy the tables are built to (plugins/_ms_tables.py; the tolerance of
#: tests/test_bsdf_precision.py::test_energy_compensation_furnace_reads_one_at_grazing_incidence).
COMPENSATION_ACCURACY = 2e-3
_COMPENSATION_TEST = "tests/test_bsdf_precision.py::test_energy_compensation_furnace_reads_one_at_grazing_incidence"


def _compensation_action(pairs: list, z_bound: float, loss: list, gain: list) -> str:
    """What the known-fixes row of one alpha says energy_compensation=true does, from its cells
    ``pairs`` = [(theta, uncompensated, compensated)]: each claim is checked on every compensated
    cell, whose energy is the quadrature of eval with its error (``albedo_quad_err``, _bsdf_flags)."""
    def error(c):
        return c.get("albedo_quad_err", c.get("quad_err")) or 0.0

    over = max((c["albedo_quad"] - 1.0 for t, _, c in pairs if t in gain), default=math.inf)
    # short of 1 by more than the tables' accuracy and the quadrature's error together
    short = [t for t, _, c in pairs
             if 1.0 - c["albedo_quad"] > COMPENSATION_ACCURACY + z_bound * math.hypot(error(c), stats.FLOAT32_FLOOR)]
    if gain and over <= COMPENSATION_ACCURACY and not short:
        return (f"over-correction at {_span(gain, ' deg')} by up to {over:.1g}, within the "
                f"{COMPENSATION_ACCURACY:g} the tables are built to ({_COMPENSATION_TEST})")
    if gain:
        return (f"over-correction at {_span(gain, ' deg')}: reported here only, not yet handled "
                f"(detected: {DETECTED_BY['energy gain']})")
    if short:
        return (f"energy_compensation=true falls short of 1 by more than the tables' {COMPENSATION_ACCURACY:g} at "
                f"{_span(short, ' deg')}: reported here only, not yet handled (detected: {_COMPENSATION_TEST})")
    if loss:
        dev = max(abs(c["albedo_quad"] - 1.0) for _, _, c in pairs)
        err = max(error(c) for _, _, c in pairs)
        within = (f"inside the {COMPENSATION_ACCURACY:g} its tables are built to (quadrature of eval, error up to "
                  f"{err:.1g})" if dev <= COMPENSATION_ACCURACY else
                  f"the tables' {COMPENSATION_ACCURACY:g} and the quadrature's error (up to {err:.1g}) together")
        return (f"fix: energy_compensation=true reads 1 within {dev:.1g} at every angle, {within} "
                f"(Kulla & Conty 2017) ({_KC_TEST})")
    return f"none needed; energy_compensation=true changes nothing measurable ({_KC_TEST})"


def known_fixes(results: list[dict], z_bound: float, command: str) -> list[list[str]]:
    """Rows ``[method, regime, symptom, measured figure (command), what steradian does]``: per alpha, the
    white furnace of single-scattering Cook-Torrance (GGX, Smith, F = 1) against the same cells with
    ``energy_compensation=true`` (Kulla & Conty 2017), from the sweep's own cells. Energy loss: the
    furnace below 1 by more than ``z_bound`` standard errors; a compensated cell flagged for energy
    gain is reported as over-correction."""
    cell = {(r["method"], r["x"], r["theta"]): r for r in results if r.get("albedo_mc") is not None
            and r["method"] in (UNCOMPENSATED, COMPENSATED)}
    alphas = sorted({x for (m, x, _) in cell if m == COMPENSATED} & {x for (m, x, _) in cell if m == UNCOMPENSATED},
                    reverse=True)
    rows = []
    for alpha in alphas:
        thetas = sorted(t for (m, x, t) in cell if m == UNCOMPENSATED and x == alpha and (COMPENSATED, x, t) in cell)
        pairs = [(t, cell[(UNCOMPENSATED, alpha, t)], cell[(COMPENSATED, alpha, t)]) for t in thetas]
        loss = [t for t, b, _ in pairs if (1.0 - b["albedo_mc"]) > z_bound * math.hypot(b["albedo_se"],
                                                                                       stats.FLOAT32_FLOOR)]
        gain = [t for t, _, c in pairs if "energy gain" in c.get("flags", [])]
        # the fix's figure is the quadrature of eval: deterministic, where the mean weight carries its sample error
        figure = "; ".join(f"{t:g} deg: {b['albedo_mc']:.4f} -> {c['albedo_quad']:.4f}" for t, b, c in pairs)
        symptom = (f"energy loss at {_span(loss, ' deg')}: the light scattered between microfacets is dropped"
                   if loss else "none within the Monte Carlo error")
        action = _compensation_action(pairs, z_bound, loss, gain)
        rows.append([f"{UNCOMPENSATED}: single scattering -> energy_compensation=true", f"alpha {alpha:g}",
                     symptom, f"white furnace, mean weight ({pairs[0][1]['albedo_samples']} samples) -> quadrature of "
                     f"eval with the fix: {figure} "
                     f"(`{command}`)", action])
    return rows


# --- outputs ------------------------------------------------------------------------------------

TABLE_HEADERS = ["method", "regime", "symptom", "measured figure", "what steradian does"]
#: Column shares (%) of the HTML table: the figures and the handling are the long texts.
TABLE_WIDTHS = [13, 15, 16, 26, 30]

#: The heat-map panels of a BSDF method: (result key, title, transform, colour map, failing flag).
_PANELS = [
    ("chi2_p", "chi-square log10 p (fails below -2)", lambda v: math.log10(max(v, 1e-12)), "viridis", "chi2",
     (-12, 0)),
    ("pdf_integral", "pdf integral over the sphere (clipped at 1.2)", lambda v: min(v, 1.2), "cividis",
     "pdf integral > 1", (0, 1.2)),
    ("albedo_mc", "albedo, mean f cos / pdf (clipped at 1.5)", lambda v: min(v, 1.5), "magma", "energy gain",
     (0, 1.5)),
    ("reciprocity_err", "reciprocity log10 error", lambda v: math.log10(max(v, 1e-9)), "viridis", "reciprocity",
     (-9, 0)),
    ("bad", "non-finite + negative values", lambda v: v, "Reds", BAD_VALUES, (0, None)),
]


def _heat(ax, rows, cols, values, marks, title, cmap, xlabel, ylabel, limits=(None, None), fmt="{:g}"):
    """One heat map with its colour bar (the legend); cells in ``marks`` crossed; missing values grey."""
    from .charts import plt

    data = np.ma.masked_invalid(np.array(values, float))
    vmin, vmax = limits
    if vmax is None and vmin is not None:  # counts: 0 white, at least 1 at the top of the scale
        vmax = max(1.0, float(data.max()) if data.count() else 1.0)
    im = ax.imshow(data, origin="lower", aspect="auto", interpolation="nearest", vmin=vmin, vmax=vmax,
                   cmap=plt.get_cmap(cmap).with_extremes(bad="#999"))
    for i, j in marks:
        ax.plot(j, i, "x", color="#e00", ms=7, mew=2)
    ax.set_xticks(range(len(cols)), [fmt.format(c) for c in cols], fontsize=7, rotation=45)
    ax.set_yticks(range(len(rows)), [fmt.format(r) for r in rows], fontsize=7)
    ax.set_xlabel(xlabel, fontsize=8)
    ax.set_ylabel(ylabel, fontsize=8)
    ax.set_title(title, fontsize=9)
    ax.figure.colorbar(im, ax=ax, fraction=0.05)


def _bsdf_figure(cells: list[dict]):
    """Heat maps of one BSDF method over (swept parameter x incidence angle); failing cells crossed."""
    from . import charts

    xs = sorted({r["x"] for r in cells})
    thetas = sorted({r["theta"] for r in cells})
    grid = {(r["x"], r["theta"]): r for r in cells}
    fig, axes = charts.plt.subplots(1, len(_PANELS), figsize=(3.3 * len(_PANELS), 3.0))
    for ax, (key, title, fn, cmap, flag, limits) in zip(axes, _PANELS):
        values, marks = [], []
        for i, x in enumerate(xs):
            row = []
            for j, t in enumerate(thetas):
                r = grid.get((x, t), {})
                v = (r.get("nan", 0) + r.get("inf", 0) + r.get("neg", 0)) if key == "bad" and r else r.get(key)
                row.append(fn(v) if v is not None else float("nan"))
                if flag in r.get("flags", ()):
                    marks.append((i, j))
            values.append(row)
        _heat(ax, xs, thetas, values, marks, title, cmap, "incidence (deg)", cells[0]["x_name"], limits)
    fig.suptitle(f"{cells[0]['method']}  (x: failing cell)", fontsize=10)
    fig.tight_layout()
    return fig


def _warnspot_figure(cells: list[dict]):
    from . import charts

    xs, ys = sorted({r["x"] for r in cells}), sorted({r["y"] for r in cells})
    grid = {(r["x"], r["y"]): r for r in cells}
    panels = [("chi2_p", "chi-square log10 p (fails below -2)", lambda v: math.log10(max(v, 1e-12)), "viridis",
               "chi2", (-12, 0)),
              ("flux_eval_rel_err", "log10 |eval'd flux / closed form - 1|", lambda v: math.log10(max(abs(v), 1e-12)),
               "magma", "eval'd flux error", (-12, 0)),
              ("outside_cone", "rays where I = 0", lambda v: v, "Reds", "rays where I = 0", (0, None))]
    fig, axes = charts.plt.subplots(1, 3, figsize=(11, 3.2))
    for ax, (key, title, fn, cmap, flag, limits) in zip(axes, panels):
        values = [[fn(grid[(x, y)][key]) if grid.get((x, y), {}).get(key) is not None else float("nan")
                   for y in ys] for x in xs]
        marks = [(i, j) for i, x in enumerate(xs) for j, y in enumerate(ys) if flag in grid.get((x, y), {}).get(
            "flags", ())]
        _heat(ax, xs, ys, values, marks, title, cmap, "cutoff (deg)", "exponent s", limits)
    fig.suptitle("warnspot: Warn (1983) flux and sampling  (x: failing cell)", fontsize=10)
    fig.tight_layout()
    return fig


def _lines_figure(cells: list[dict], key: str, ylabel: str, title: str, xlabel: str):
    """log-log lines of ``key`` against x per method; missing (non-finite) points drawn at the bottom."""
    from . import charts

    fig, ax = charts.plt.subplots(figsize=(6.4, 4.0))
    methods = list(dict.fromkeys(r["method"] for r in cells))
    for m in methods:
        rs = sorted((r for r in cells if r["method"] == m and r["x"] > 0), key=lambda r: r["x"])
        x = [r["x"] for r in rs]
        y = [r.get(key) if r.get(key) is not None else float("nan") for r in rs]
        ax.loglog(x, np.maximum(np.array(y, float), 1e-12), "o-", label=m, ms=4)
        bad = [r["x"] for r in rs if r.get(key) is None]
        if bad:
            ax.plot(bad, [1e-12] * len(bad), "x", color="#e00", ms=8, mew=2)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title + "  (x at the bottom: no finite value)", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def _json_safe(value):
    """NaN and infinities become null (results.json is strict JSON)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, (np.floating, np.integer)):
        return _json_safe(value.item())
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


def _cell_table(cells: list[dict]) -> tuple[list[str], list[list]]:
    head = ["method", "x", "theta", "chi2 p", "pdf integral", "albedo", "+-", "quadrature", "reciprocity", "flags"]
    rows = [[r["method"], r["x"], r["theta"], r.get("chi2_p"), r.get("pdf_integral"), r.get("albedo_mc"),
             r.get("albedo_se"), r.get("albedo_quad"), r.get("reciprocity_err"), ", ".join(r.get("flags", []))]
            for r in cells]
    return head, [[("-" if v is None else v) for v in row] for row in rows]


def _summary(rep, results: list[dict], meta: dict, bounds: dict, level: int = 2) -> None:
    """The run's provenance (command, machine, date), the table and the known fixes, into ``rep``."""
    flagged = sum(1 for r in results if r.get("flags"))
    versions = ", ".join(f"{k} {v}" for k, v in meta.get("versions", {}).items())
    rep.paragraph(f"Measured by `{meta['command']}` on {meta['machine']}, {meta['date']}, variant {meta['variant']}, "
                  f"seed {meta['seed']}, mode {meta['mode']}" + (f", {versions}" if versions else "") +
                  f": {len(results)} cells, {flagged} with a symptom, in {meta['seconds']:.0f} s. "
                  f"Monte Carlo comparisons use |z| <= {bounds['z_bound']:.3g} (Sidak over {bounds['comparisons']} "
                  f"comparisons, family-wise {bounds['alpha']}); chi-square at the {bounds['chi2_level']} level "
                  f"per cell (Mitsuba's harness); a pdf integral above {bounds['pdf_integral_max']} fails. "
                  "Each row's last column names the test that shows the symptom detected or handled.")
    rep.heading("Where each method fails", level)
    rep.table(TABLE_HEADERS, findings(results), widths=TABLE_WIDTHS)
    fixes = known_fixes(results, bounds["z_bound"], meta["command"])
    if fixes:
        rep.heading("Known fixes, measured against the failures they fix", level)
        rep.paragraph("Generated from the run's own cells: the white furnace (F = 1) of single-scattering "
                      "Cook-Torrance against the same cells with energy_compensation=true.")
        rep.table(TABLE_HEADERS, fixes, widths=TABLE_WIDTHS)


#: The lines between which ``--doc`` writes the generated part of a Markdown page.
DOC_BEGIN = "<!-- steradian stability: generated from here; edits up to the end mark are overwritten -->"
DOC_END = "<!-- steradian stability: end of the generated part -->"


def doc_block(results: list[dict], meta: dict, bounds: dict) -> str:
    """The generated part of docs/stability.md (provenance, table, known fixes), Markdown."""
    from .report import Report

    rep = Report("")
    _summary(rep, results, meta, bounds, level=3)
    return rep.to_markdown().split("\n", 2)[2].strip() + "\n"


def check_doc(path) -> str:
    """The text of ``path`` if it holds the generated part's marks once each, in order; else StabilityError."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise StabilityError(f"--doc {path}: cannot read it ({e.__class__.__name__})") from None
    if text.count(DOC_BEGIN) != 1 or text.count(DOC_END) != 1 or text.index(DOC_BEGIN) > text.index(DOC_END):
        raise StabilityError(f"--doc {path}: needs the lines {DOC_BEGIN!r} and {DOC_END!r}, once each, in this "
                             "order")
    return text


def update_doc(path, block: str) -> None:
    """Replace the generated part of ``path`` (between :data:`DOC_BEGIN` and :data:`DOC_END`) by ``block``."""
    text = check_doc(path)
    head, rest = text.split(DOC_BEGIN, 1)
    tail = rest.split(DOC_END, 1)[1]
    with atomic_path(Path(path)) as tmp:
        Path(tmp).write_text(f"{head}{DOC_BEGIN}\n\n{block}\n{DOC_END}{tail}", encoding="utf-8")


def build_report(results: list[dict], meta: dict, bounds: dict):
    """The :class:`~steradian.compare.report.Report` of a judged sweep."""
    from . import charts
    from .report import Report

    rep = Report("steradian stability atlas")
    _summary(rep, results, meta, bounds)
    rep.heading("BSDF maps")
    bsdf = [r for r in results if r["kind"] == "bsdf" and not r["method"].startswith("control")]
    for method in dict.fromkeys(r["method"] for r in bsdf):
        fig = _bsdf_figure([r for r in bsdf if r["method"] == method])
        rep.figure("bsdf-" + "".join(c if c.isalnum() else "-" for c in method), fig, method)
        charts.close(fig)
    controls = [r for r in results if r["method"].startswith("control")]
    if controls:
        rep.heading("Negative controls (chi-square must fail)")
        rep.table(*_cell_table(controls))
    lights = [r for r in results if r["kind"] == "light"]
    warn = [r for r in lights if r["light"] == "warnspot"]
    if warn:
        rep.heading("Lights")
        fig = _warnspot_figure(warn)
        rep.figure("warnspot", fig, "Warn spot: chi-square, flux and rays sent where the light's intensity is 0")
        charts.close(fig)
    for light, key, ylabel, title, xlabel in [
            ("point", "rel_err", "max |E r^2 / I - 1/decay|", "point light as the receiver approaches it",
             "receiver distance r (m)"),
            ("area", "firefly_ratio", "max pixel / mean", "disk light shrinking to a point: fireflies", "radius (m)"),
            ("area", "rel_variance", "relative variance per sample", "disk light: emitter vs BSDF sampling",
             "radius (m)"),
            ("lobe", "rel_variance", "relative variance per sample",
             "sharp lobes under a small disk light: emitter, BSDF and MIS sampling (Mitsuba's direct)", "radius (m)")]:
        cells = [r for r in lights if r["light"] == light]
        if cells:
            fig = _lines_figure(cells, key, ylabel, title, xlabel)
            rep.figure(f"{light}-{key}", fig, title)
            charts.close(fig)
    return rep


def write_outputs(results: list[dict], directory, meta: dict, bounds: dict) -> dict[str, Path]:
    """Write DIR/index.html (self-contained), DIR/stability.md (+ images/) and DIR/results.json."""
    directory = Path(directory)
    rep = build_report(results, meta, bounds)
    html_path, md_path = rep.write(directory, md_name="stability.md")
    json_path = directory / "results.json"
    doc = _json_safe({"meta": meta, "bounds": bounds, "table": {"headers": TABLE_HEADERS, "rows": findings(results)},
                      "cells": results})
    with atomic_path(json_path) as tmp:
        Path(tmp).write_text(json.dumps(doc, indent=1, allow_nan=False), encoding="utf-8")
    return {"html": html_path, "markdown": md_path, "json": json_path}


def machine() -> str:
    """The CPU model and core count, for the report."""
    import platform

    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} cores"


def load_note(before: tuple[float, float, float], after: tuple[float, float, float], seconds: float) -> str:
    """The load average over a run of ``seconds``, from :func:`os.getloadavg` at its start and end (at the
    end the 1-, 5- or 15-minute figure, the shortest window that covers the run): the sweep's own
    workers account for at most one per core, so a load above the core count means other work shared
    the machine (and the run's time is not an idle machine's)."""
    cores = os.cpu_count() or 1
    window, value = next(((w, v) for w, v in zip((1, 5, 15), after) if seconds <= 60 * w), (15, after[2]))
    text = f", load average {before[0]:.1f} at the start, {value:.1f} over the last {window} minute" + \
        ("s" if window > 1 else "")
    return text + (" (shared with other work: times are slower than an idle machine's)"
                   if max(before[0], value) > cores else "")
