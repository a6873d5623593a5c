"""The shading study's report: tables, figures, and the conclusions of
:mod:`~steradian.compare.shading.judge` (each conditioned on the numbers it states).

No Mitsuba here: the variant the study ran in comes in ``settings["variant"]``.

Public API: :func:`build_report`.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .cases import METHODS, reference_key
from .judge import (erode, highlight_conclusion, luminance, quad_conclusion, relative_rms, residual_pattern,
                    room_conclusion)

if TYPE_CHECKING:
    from ..report import Report

__all__ = ["build_report"]

#: What each method costs: the benchmark's measured ratios, not this run's few-ms frame times (timing noise
#: on a shared machine). Source: benchmarks/bench_shading.py, docs/performance.md "Shading methods"
#: (256x256, 16 spp, llvm_ad_rgb, median of 5 warm frames, icosphere levels 1 and 4, one idle run).
_COST_NOTE = ("Cost: the frame times of this run (a few ms each at this size) are dominated by timing noise, "
              "so no error-against-time chart is drawn. The benchmark (benchmarks/bench_shading.py, "
              "docs/performance.md: 256x256, 16 spp, median of 5 warm frames) measured, relative to Phong "
              "shading on the same mesh: flat 0.92, facet 1.13-1.34, Gouraud 1.33-1.40, Gouraud without its "
              "vertex cache 2.21-2.48 (warm wall time).")

# --- charts and pictures --------------------------------------------------------------------

def _srgb(img: np.ndarray, exposure: float = 0.0) -> np.ndarray:
    from steradian.preview import to_srgb8

    return to_srgb8(img, exposure)


#: Line colour of each method in the charts.
_METHOD_COLORS = {"flat": "C0", "gouraud": "C1", "phong": "C2", "facet": "C3"}


def _error_chart(xlabel: str, legend_fontsize: float, plot):
    """Log-log error chart: ``plot(ax)`` draws the curves; axes, grid and legend are the charts' common frame."""
    from ..charts import plt  # the Agg backend

    fig, ax = plt.subplots(figsize=(5.5, 4))
    plot(ax)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("relative RMS error vs reference")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=legend_fontsize)
    fig.tight_layout()
    return fig


def _chart_error_vs_triangles(results: list):
    def plot(ax):
        for group, style in {"uvsphere": "-o", "icosphere": "--s"}.items():
            for m in METHODS:
                rs = sorted((r for r in results if r.case.group == group and r.method == m),
                            key=lambda r: r.case.triangles)
                if rs:
                    ax.loglog([r.case.triangles for r in rs], [r.error for r in rs], style, color=_METHOD_COLORS[m],
                              label=f"{m} ({group})", ms=4)

    return _error_chart("triangles", 7, plot)


def _map_figure(data: np.ndarray, title: str, symmetric: bool = True, unit: str = "W m^-2 sr^-1"):
    from ..charts import plt  # the Agg backend

    fig, ax = plt.subplots(figsize=(3.6, 3.0))
    lim = float(np.nanmax(np.abs(data))) or 1.0
    im = ax.imshow(data, cmap="RdBu_r" if symmetric else "magma", vmin=-lim if symmetric else 0, vmax=lim)
    ax.set_title(title, fontsize=8)
    ax.set_axis_off()
    fig.colorbar(im, ax=ax, shrink=0.8, label=unit)
    fig.tight_layout()
    return fig


def _ref_for(case, refs):
    return refs[reference_key(case)]


# --- sections -----------------------------------------------------------------------------------

def _introduction(rep, settings: dict, variant: str) -> None:
    rep.paragraph(
        f"Direct lighting only. {settings['res']}x{settings['res']} pixels, {settings['spp']} spp per method "
        f"(box filter: the samples only antialias; under a point light each camera ray's value is exact), "
        f"references at {settings['ref_spp']} spp in {settings['passes']} passes, variant {variant}, "
        f"seed {settings['seed']}. Errors are over the pixels whose centre and 8 neighbours hit the object "
        "in both the image and its reference (the silhouette is left out). Radiance in W m^-2 sr^-1. "
        f"Whole study: {settings['seconds']:.1f} s.")
    rep.paragraph("flat = mesh with face_normals=true, per-pixel lighting (one normal per face); facet = one "
                  "value per face, the lighting at the face's centroid with the face normal (a rasterizer's "
                  "flat shading; gouraud integrator, interpolation=constant); "
                  "phong = interpolated vertex normals, per-pixel lighting; gouraud = lighting at the vertices (steradian's gouraud integrator), "
                  "interpolated with the barycentrics; reference = the analytic sphere (or the plane itself), "
                  "per-pixel lighting.")


def _sphere_tables(rep, spheres, cases) -> None:
    rows, trows = [], []
    for case in [c for c in cases if c.group in ("uvsphere", "icosphere", "custom")]:
        rs = {r.method: r for r in spheres if r.case is case}
        rows.append([case.label, case.triangles] + [q for m in METHODS for q in (rs[m].error, rs[m].peak)])
        trows.append([case.label, case.triangles] + [
            f"{1e3 * rs[m].kernel_s:.1f} / {1e3 * rs[m].cpu_s:.1f} / {1e3 * rs[m].frame_s:.1f}" for m in METHODS])
    rep.table(["mesh", "triangles"] + [f"{m} {q}" for m in METHODS for q in ("error", "peak")], rows)
    rep.paragraph("error: relative RMS against the reference; peak: the largest luminance over the "
                  "reference's (1 = the highlight kept; below 1 = lost or dimmed).")
    rep.table(["mesh", "triangles"] + [f"{m} ms" for m in METHODS], trows)
    rep.paragraph("Time per frame in ms, kernel / CPU / wall, each the fastest of 3 warm frames (the first "
                  "frame, with JIT compilation, is left out). kernel: the execution time of the frame's JIT "
                  "kernels (dr.kernel_history); CPU: user + system time of the process over the frame "
                  "(getrusage; it counts the work and not the waiting, so it is the steadiest on a shared "
                  "machine); wall: the whole frame, including Python tracing and any waiting. At this size "
                  "these are a few ms: compare methods within one run, not across machines "
                  "(benchmarks/bench_shading.py measures them properly).")


def _reference_noise(rep, refs, settings: dict) -> None:
    ref_noise = []
    for key, (ref, se, mask) in refs.items():
        if se is not None:
            m = erode(mask)
            rel = float(np.sqrt(np.mean(se[m] ** 2)) / np.sqrt(np.mean(ref[m] ** 2)))
            label = Path(key[0]).name + "".join(f" {k}={v}" for k, v in key[1] if k == "mesh")
            # a spp-sample image has sqrt(ref_spp / spp) times the reference's standard error
            ref_noise.append([label, rel, rel * np.sqrt(settings["ref_spp"] / settings["spp"])])
    if ref_noise:
        rep.table(["reference", "relative RMS standard error", f"same at {settings['spp']} spp (noise floor)"],
                  ref_noise)
        rep.paragraph("The standard error is from the spread of the independent reference passes; an "
                      "error near the noise floor is antialiasing noise, not shading error.")


def _spheres(rep, results, refs, cases, settings: dict) -> None:
    spheres = [r for r in results if r.case.group in ("uvsphere", "icosphere", "custom")]
    if not spheres:
        return
    rep.heading("Spheres: error against tessellation")
    _sphere_tables(rep, spheres, cases)
    _reference_noise(rep, refs, settings)
    rep.figure("error_vs_triangles", _chart_error_vs_triangles(spheres), "Relative RMS error against triangle count")
    rep.paragraph(_COST_NOTE)
    for group in ("uvsphere", "icosphere"):
        gcases = [c for c in cases if c.group == group]
        picks = gcases[:1] + gcases[len(gcases) // 2:len(gcases) // 2 + 1]
        for case in picks[:1] if len(gcases) < 2 else picks:  # one level only: shown once
            rs = {r.method: r for r in spheres if r.case is case}
            ref = _ref_for(case, refs)[0]
            rep.images_row([(f"{case.name}_{m}", _srgb(rs[m].image), f"{case.label}: {m} (error {rs[m].error:.3f})")
                            for m in METHODS] + [(f"{case.name}_reference", _srgb(ref), "reference")])


def _quads(rep, results, refs) -> None:
    quads = [r for r in results if r.case.group == "quad"]
    if not quads:
        return
    rep.heading("Two triangulations of one quad")
    rows, diffs = [], {}
    a = {r.method: r for r in quads if r.case.name == "quad_diag02"}
    b = {r.method: r for r in quads if r.case.name == "quad_diag13"}
    mask = erode(_ref_for(quads[0].case, refs)[2])
    for m in METHODS:
        diffs[m] = relative_rms(a[m].image, b[m].image, mask)
        rows.append([m, diffs[m], float(np.abs(a[m].image - b[m].image)[mask].max()), a[m].error, b[m].error])
    rep.table(["method", "v0-v2 vs v1-v3 (relative RMS)", "largest difference", "error v0-v2", "error v1-v3"], rows)
    rep.paragraph(quad_conclusion(diffs))
    rep.images_row([(f"quad_{m}_{d}", _srgb(x[m].image), f"{m}, split {d}") for m in ("flat", "facet", "gouraud")
                    for d, x in (("v0-v2", a), ("v1-v3", b))])


def _big_triangle(rep, results, refs) -> None:
    tri = [r for r in results if r.case.group == "bigtriangle"]
    if not tri:
        return
    rep.heading("A highlight inside one large triangle")
    rs = {r.method: r for r in tri}
    rep.table(["method", "peak / reference peak", "relative RMS error"], [[m, rs[m].peak, rs[m].error] for m in METHODS])
    ref = _ref_for(tri[0].case, refs)[0]
    rep.images_row([(f"bigtriangle_{m}", _srgb(rs[m].image), f"{m} (peak {rs[m].peak:.2f})") for m in METHODS]
                   + [("bigtriangle_reference", _srgb(ref), "reference")])
    rep.paragraph(highlight_conclusion({m: rs[m].peak for m in METHODS}))


def _room(rep, room, settings: dict) -> None:
    fit = room["fit"]
    rep.heading("The ambient term against path-traced interreflection")
    rep.paragraph(f"Closed room (scenes/shading/room.xml), {settings['room_res']}x{settings['room_res']} pixels. "
                  f"Indirect = full path tracing ({settings['room_spp']} spp, max_depth 64) - direct "
                  "(max_depth 2), each from independent passes. Model: indirect = k_a I_a with k_a the "
                  "diffuse reflectance at the pixel (Mitsuba's albedo AOV) and one constant I_a per channel, "
                  "fitted by least squares.")
    se = float(np.sqrt(np.mean(room["indirect_stderr"] ** 2)))
    # residual = model error + Monte Carlo noise (independent): RMS^2 = model^2 + SE^2
    model_rms = float(np.sqrt(max(0.0, fit["rms"] ** 2 - se ** 2)))
    rep.table(["quantity", "R", "G", "B"], [
        ["fitted I_a (W m^-2 sr^-1)"] + [float(v) for v in fit["I_a"]],
        ["integrating-sphere estimate E_ind/pi"] + [float(v) for v in room["sphere_estimate"]],
        ["R^2 of the fit"] + [float(v) for v in fit["r2"]],
    ])
    rep.table(["statistic", "value"], [
        ["RMS residual (W m^-2 sr^-1)", fit["rms"]],
        ["RMS residual / RMS indirect", fit["relative_rms"]],
        ["largest absolute residual", fit["max_abs"]],
        ["relative residual, 5th percentile", fit["rel_p05"]],
        ["relative residual, 95th percentile", fit["rel_p95"]],
        ["RMS Monte Carlo standard error of the indirect image", se],
        ["RMS residual with the noise removed, sqrt(RMS^2 - SE^2)", model_rms],
        ["RMS indirect", float(np.sqrt(np.mean(room["indirect"] ** 2)))],
    ])
    rep.images_row([("room_full", _srgb(room["full"]), "full (path traced)"),
                    ("room_direct", _srgb(room["direct"]), "direct"),
                    ("room_indirect", _srgb(room["indirect"], 1.0), "indirect (+1 stop)"),
                    ("room_ambient", _srgb(room["direct"] + room["albedo"] * fit["I_a"]), "direct + k_a I_a")])
    rep.figure("room_residual", _map_figure(luminance(fit["residual"]),
                                            "residual luminance: indirect - k_a I_a"),
               "Residual map of the best constant ambient term (luminance)")
    rep.paragraph(room_conclusion(residual_pattern(fit["residual"], room["albedo"]), fit["rms"], se))


def build_report(results, refs, cases, room, settings) -> "Report":
    """The report of one study run (not yet written): :class:`steradian.compare.report.Report`."""
    from ..report import Report

    rep = Report("Shading study: flat, Gouraud and Phong shading")
    _introduction(rep, settings, settings["variant"])
    _spheres(rep, results, refs, cases, settings)
    _quads(rep, results, refs)
    _big_triangle(rep, results, refs)
    if room is not None:
        _room(rep, room, settings)
    return rep
