"""Judging the spectral composition study: rendered patch colours against the exact colorimetry.

Plain data in (the patch means :mod:`.run` returns, the spectra of :mod:`.cases`), numbers and
verdicts out; no Mitsuba, no run module.

For each light and patch:

- exact: CIE XYZ of R(lambda) E(lambda) / pi with the CIE 1931 1 nm table, and CIELAB under the
  light's own white (a perfect white diffuser) [CIE15] (:mod:`steradian.colorimetry`);
- film model: the same integral with Mitsuba 3.9's colour-matching functions (the CIE 5 nm
  entries, linear between them: ``colorimetry.cmfs("5nm")``), which is what a spectral render's
  film converges to; its CIEDE2000 from the exact colour is reported as the table's share;
- a render's colour: the film's linear sRGB -> XYZ (Mitsuba's matrix), CIELAB under the film
  model's white (what the render shows a perfect white as), CIEDE2000 [Luo2001] from the exact;
- standard errors: of XYZ, over the K passes (sample standard deviation / sqrt K); of a CIEDE2000,
  the jackknife over the passes (Efron and Stein 1981 [EfronStein1981]: the K leave-one-pass-out
  CIEDE2000 values, se^2 = (K - 1)/K sum (dE_k - mean)^2), with the float32 rounding of the film
  (8 ulp relative, :data:`steradian.compare.stats.FLOAT32_FLOOR`) added in quadrature, so that the
  RGB render, whose passes agree to the last bit, does not read a standard error of 0;
- the spectral check: each XYZ component of each patch against the film model, z = (x - m) /
  sqrt(se^2 + (floor m)^2), within the Sidak-corrected Student-t bound over every component judged
  (:func:`steradian.compare.stats.z_bound`, K - 1 degrees of freedom);
- the RGB check: the rendered CIEDE2000 against the colorimetric estimate of the RGB model
  (:func:`steradian.colorimetry.colour_errors`), within :data:`RGB_TOLERANCE`.

Public API: :data:`RGB_TOLERANCE`, :func:`judge_light`, :func:`judge_study`.
"""

from __future__ import annotations

import numpy as np

from steradian import colorimetry as cm
from steradian.compare.stats import FLOAT32_FLOOR, z_bound

from .cases import Patch

__all__ = ["ALPHA", "RGB_TOLERANCE", "delta_e_with_stderr", "judge_light", "judge_study"]

ALPHA = 0.01
#: |rendered - estimated| CIEDE2000 allowed for the RGB model: the estimate converts spectra to RGB with the
#: CIE 1 nm tables and colour-science's D65; Mitsuba's loader sums its 5 nm-interpolated tables in 1000
#: steps (its table differs from the 1 nm one by up to 0.016 absolute, zbar near 450 nm;
#: tests/test_colorimetry.py). Measured on the chart: reflectance channels up to 0.0014 apart (2 % of the
#: darkest), FL11's emission 0.34 %; the rendered and estimated CIEDE2000 differ by at most 0.068 over the
#: six lights (docs/lights.md). 0.15 is about twice that, and far below the RGB model's errors (2 to 12).
RGB_TOLERANCE = 0.15


def _lab_de(xyz: np.ndarray, white: np.ndarray, lab_exact: np.ndarray) -> np.ndarray:
    return cm.delta_e(cm.lab(xyz, white), lab_exact)


def delta_e_with_stderr(pass_xyz: np.ndarray, white: np.ndarray,
                        lab_exact: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """CIEDE2000 of the pass mean against ``lab_exact`` per patch, and its jackknife standard error over the
    K passes (module docstring), float32 floor included. ``pass_xyz``: (K, n, 3)."""
    k = pass_xyz.shape[0]
    mean = pass_xyz.mean(axis=0)
    de = _lab_de(mean, white, lab_exact)
    loo = np.stack([_lab_de((mean * k - pass_xyz[i]) / (k - 1), white, lab_exact) for i in range(k)])
    jack = np.sqrt((k - 1) / k * ((loo - loo.mean(axis=0)) ** 2).sum(axis=0))
    floor = _lab_de(mean * (1 + FLOAT32_FLOOR), white, cm.lab(mean, white))
    return de, np.sqrt(jack**2 + floor**2)


def _ladder(rungs: list[dict], white: np.ndarray, lab_exact: np.ndarray) -> list[dict]:
    out = []
    for r in rungs:
        de = _lab_de(cm.srgb_to_xyz(np.asarray(r["patches"])), white, lab_exact)
        out.append({"spp": r["spp"], "seconds": r["seconds"], "median_delta_e": float(np.median(de)),
                    "max_delta_e": float(np.max(de))})
    return out


def judge_light(patches: list[Patch], light: cm.Spectrum, raw: dict, components_judged: int) -> dict:
    """One light: per patch colours, CIEDE2000 and their standard errors, the checks, Ra and Rf, times.
    ``raw``: {"spectral": ..., "rgb": ...} from :func:`.run.render_light`; ``components_judged``: the size
    of the family the Sidak bound covers (3 x patches x lights)."""
    refl = [p.reflectance for p in patches]
    exact, white = cm.film_xyz(refl, light), cm.white_xyz(light)
    model, white_film = cm.film_xyz(refl, light, "5nm"), cm.white_xyz(light, "5nm")
    lab_exact = cm.lab(exact, white)
    table_de = _lab_de(model, white_film, lab_exact)
    renders = {}
    for kind in ("spectral", "rgb"):
        xyz = cm.srgb_to_xyz(np.asarray(raw[kind]["passes"]))
        k = xyz.shape[0]
        de, de_se = delta_e_with_stderr(xyz, white_film, lab_exact)
        se = xyz.std(axis=0, ddof=1) / np.sqrt(k)
        z = (xyz.mean(axis=0) - model) / np.sqrt(se**2 + (FLOAT32_FLOOR * model) ** 2)
        renders[kind] = {"xyz": xyz.mean(axis=0), "xyz_se": se, "lab": cm.lab(xyz.mean(axis=0), white_film),
                         "de": de, "de_se": de_se, "z": z, "passes": k}
    estimate = cm.colour_errors(refl, light)
    bound = z_bound(components_judged, ALPHA, renders["spectral"]["passes"] - 1)
    ra, rf = cm.colour_rendering(light)
    sp, rgb = raw["spectral"], raw["rgb"]
    rows = [_patch_row(p, i, exact, lab_exact, table_de, renders, estimate) for i, p in enumerate(patches)]
    z_max = float(np.max(np.abs(renders["spectral"]["z"])))
    rgb_gap = float(np.max(np.abs(renders["rgb"]["de"] - estimate)))
    return {"ra": ra, "rf": rf, "white_xyz": white.tolist(), "white_xyz_film": white_film.tolist(),
            "time_ratio_spectral_rgb": sp["seconds"] / rgb["seconds"],
            "kernel_time_ratio_spectral_rgb": sp["kernel_seconds"] / rgb["kernel_seconds"],
            "seconds_spectral": sp["seconds"], "seconds_rgb": rgb["seconds"], "spp": sp["spp"],
            "passes": renders["spectral"]["passes"],
            "spectral_z_max": z_max, "z_bound": bound, "spectral_agrees": bool(z_max <= bound),
            "rgb_estimate_gap_max": rgb_gap, "rgb_reproduces_estimate": bool(rgb_gap <= RGB_TOLERANCE),
            "delta_e_spectral_max": float(renders["spectral"]["de"].max()),
            "delta_e_rgb_median": float(np.median(renders["rgb"]["de"])),
            "delta_e_rgb_max": float(renders["rgb"]["de"].max()),
            "ladder": {kind: _ladder(raw[kind]["ladder"], white_film, lab_exact) for kind in ("spectral", "rgb")},
            "patches": rows}


def _patch_row(p: Patch, i: int, exact, lab_exact, table_de, renders, estimate) -> dict:
    sp, rgb = renders["spectral"], renders["rgb"]
    return {"name": p.name, "delta_e_spectral": float(sp["de"][i]), "delta_e_spectral_stderr": float(sp["de_se"][i]),
            "delta_e_rgb": float(rgb["de"][i]), "delta_e_rgb_stderr": float(rgb["de_se"][i]),
            "delta_e_rgb_estimate": float(estimate[i]), "delta_e_cmf_table": float(table_de[i]),
            "xyz_exact": exact[i].tolist(), "lab_exact": lab_exact[i].tolist(),
            "xyz_spectral": sp["xyz"][i].tolist(), "xyz_spectral_stderr": sp["xyz_se"][i].tolist(),
            "lab_spectral": sp["lab"][i].tolist(), "z_spectral": sp["z"][i].tolist(),
            "xyz_rgb": rgb["xyz"][i].tolist(), "lab_rgb": rgb["lab"][i].tolist()}


def judge_study(patches: list[Patch], lights: dict[str, cm.Spectrum], raw: dict) -> dict:
    """``{"illuminants": {name: judge_light(...)}}`` for every light rendered, Sidak over all of them."""
    m = 3 * len(patches) * len(raw)
    return {"illuminants": {name: judge_light(patches, lights[name], raw[name], m) for name in raw}}
