"""The spectral composition study's page, figures and ``results.json``; no Mitsuba, no run module.

Public API: :func:`results` (the JSON document), :func:`summary_rows` (the table docs/lights.md
quotes), :func:`swatches` (exact | spectral | RGB per patch, as an image array), :func:`write_report`.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from steradian import colorimetry as cm
from steradian.compare.report import Report
from steradian.outputs import atomic_path

from .cases import Patch
from .judge import RGB_TOLERANCE

__all__ = ["SUMMARY_HEADERS", "results", "summary_rows", "swatches", "write_report"]

SUMMARY_HEADERS = ["light", "Ra", "Rf", "spectral: max dE2000 (se)", "RGB: median dE2000", "RGB: max dE2000 (patch)",
                   "RGB estimate: max", "spectral / RGB time", "spectral check"]
#: Swatch layout: each patch a CELL x CELL pixel square cut into three vertical strips (exact, spectral, RGB).
CELL, GAP = 36, 6


def results(judged: dict, meta: dict) -> dict:
    """The JSON document: ``{"illuminants": {name: {"ra", "rf", "time_ratio_spectral_rgb", "patches": [...],
    ...}}, ...meta}`` (every number a plain float)."""
    return {**meta, "illuminants": judged["illuminants"]}


def _worst(light: dict, key: str) -> dict:
    return max(light["patches"], key=lambda p: p[key])


def summary_rows(judged: dict) -> list[list]:
    rows = []
    for name, r in judged["illuminants"].items():
        sp, rgb = _worst(r, "delta_e_spectral"), _worst(r, "delta_e_rgb")
        check = (f"z max {r['spectral_z_max']:.2f} <= {r['z_bound']:.2f}" if r["spectral_agrees"]
                 else f"FAIL z max {r['spectral_z_max']:.2f} > {r['z_bound']:.2f}")
        rows.append([name, f"{r['ra']:.1f}", f"{r['rf']:.1f}",
                     f"{sp['delta_e_spectral']:.2f} ({sp['delta_e_spectral_stderr']:.2f})",
                     f"{r['delta_e_rgb_median']:.2f}", f"{rgb['delta_e_rgb']:.2f} ({rgb['name']})",
                     f"{max(p['delta_e_rgb_estimate'] for p in r['patches']):.2f}",
                     f"{r['time_ratio_spectral_rgb']:.2f}", check])
    return rows


def swatches(light: dict) -> np.ndarray:
    """(H, W, 3) display sRGB of the 24 patches in chart order (6 x 4), each as three strips: exact, spectral
    render, RGB render, adapted from the light's white to D65 (:func:`steradian.colorimetry.display_srgb`)."""
    white = np.asarray(light["white_xyz"])
    img = np.ones((4 * (CELL + GAP) + GAP, 6 * (CELL + GAP) + GAP, 3))
    strip = CELL // 3
    for i, p in enumerate(light["patches"]):
        y, x = GAP + (i // 6) * (CELL + GAP), GAP + (i % 6) * (CELL + GAP)
        for j, key in enumerate(("xyz_exact", "xyz_spectral", "xyz_rgb")):
            img[y:y + CELL, x + j * strip:x + (j + 1) * strip] = cm.display_srgb(np.asarray(p[key]), white)
    return img


def _chart(name: str, light: dict):
    from steradian.compare.charts import speed_accuracy_chart

    series = {label: {"seconds": [r["seconds"] for r in light["ladder"][kind]],
                      "rms_rel_error": [r["median_delta_e"] for r in light["ladder"][kind]],
                      "spp": [r["spp"] for r in light["ladder"][kind]]}
              for kind, label in (("spectral", "spectral (llvm_ad_spectral)"), ("rgb", "RGB (llvm_ad_rgb)"))}
    return speed_accuracy_chart(series, title=name, ylabel="median CIEDE2000 over the 24 patches, one render")


def _patch_table(report: Report, light: dict) -> None:
    rows = [[p["name"], f"{p['delta_e_spectral']:.2f}", f"{p['delta_e_spectral_stderr']:.2f}",
             f"{p['delta_e_cmf_table']:.3f}", f"{p['delta_e_rgb']:.2f}", f"{p['delta_e_rgb_stderr']:.1e}",
             f"{p['delta_e_rgb_estimate']:.2f}", " ".join(f"{v:.1f}" for v in p["lab_exact"])]
            for p in light["patches"]]
    report.table(["patch", "dE spectral", "se", "of it: CMF table", "dE RGB", "se", "RGB estimate", "exact L* a* b*"],
                 rows)


def write_report(directory: Path, patches: list[Patch], judged: dict, meta: dict) -> dict:
    """``DIR/index.html``, ``DIR/report.md``, ``DIR/images/`` and ``DIR/results.json``; returns their paths."""
    r = Report("Spectral composition of light: colour under real illuminants, spectral against RGB")
    r.paragraph(f"Command: {meta['command']}. {meta['machine']}. {meta['budget_text']}")
    r.paragraph("The 24 ColorChecker patches (Ohta 1997 reflectances) lit by one directional light of each spectrum, "
                "rendered with direct lighting in llvm_ad_spectral and in llvm_ad_rgb (Mitsuba's loader replaces each "
                "spectrum by its linear sRGB: reflectances under D65, clipped to [0, 1]; the light by its XYZ), "
                "against the exact colorimetry: the integral of reflectance x illuminant x CIE 1931 2-degree "
                "colour-matching functions in float64, CIELAB under the light's own white, CIEDE2000. Standard errors "
                "of CIEDE2000: jackknife over the passes, float32 rounding included. 'RGB estimate': the CIEDE2000 the "
                "RGB model makes, computed without rendering (what steradian plan uses). 'CMF table': the part of "
                "the spectral render's error due to Mitsuba's colour-matching functions (the CIE 5 nm entries, linear "
                "between them) against the CIE 1 nm table.")
    r.heading("Summary")
    r.table(SUMMARY_HEADERS, summary_rows(judged))
    r.paragraph(f"Spectral check: every XYZ component of every patch against the film model (Mitsuba's tables), "
                f"Sidak-corrected Student-t bound at family-wise 1 %. RGB check: rendered CIEDE2000 within "
                f"{RGB_TOLERANCE} of the estimate: "
                + ", ".join(f"{n} {'pass' if v['rgb_reproduces_estimate'] else 'FAIL'} "
                            f"({v['rgb_estimate_gap_max']:.3f})" for n, v in judged["illuminants"].items()) + ".")
    r.heading("Patches: exact | spectral | RGB")
    r.images_row([(f"swatches-{n}", swatches(v), f"{n}: each patch exact (left), spectral render (middle), RGB "
                   "render (right), adapted to a D65 display (CAT02)") for n, v in judged["illuminants"].items()])
    r.heading("Colour error against time")
    r.paragraph("One render per spp (labels); the spectral render's error falls as time^-1/2 towards the film model, "
                "the RGB render's stays at the RGB model's error whatever the time.")
    r.images_row([(f"error-time-{n}", _chart(n, v), f"{n}: median CIEDE2000 against wall time per render")
                  for n, v in judged["illuminants"].items()])
    for name, light in judged["illuminants"].items():
        r.heading(f"{name}: Ra {light['ra']:.1f}, Rf {light['rf']:.1f}, {light['spp']} spp x {light['passes']} passes",
                  3)
        _patch_table(r, light)
    html_path, md_path = r.write(directory)
    json_path = Path(directory) / "results.json"
    with atomic_path(json_path) as tmp:
        Path(tmp).write_text(json.dumps(results(judged, meta), indent=1, allow_nan=False), encoding="utf-8")
    return {"html": html_path, "markdown": md_path, "json": json_path}
