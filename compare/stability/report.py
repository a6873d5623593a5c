"""The stability atlas's pages: DIR/index.html (self-contained), DIR/stability.md (+ images/) and
DIR/results.json (strict JSON: NaN and infinities as null), with the run's provenance.

No Mitsuba here: the pages are built from judged results (plain dicts).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from steradian.outputs import atomic_path

from .figures import bsdf_figure
from .findings import TABLE_HEADERS, findings, known_fixes
from .lights import LIGHTS

__all__ = ["TABLE_WIDTHS", "summary", "build_report", "write_outputs", "machine", "load_note"]

#: Column shares (%) of the HTML table: the figures and the handling are the long texts.
TABLE_WIDTHS = [13, 15, 16, 26, 30]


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


def summary(rep, results: list[dict], meta: dict, bounds: dict, level: int = 2) -> None:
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


def build_report(results: list[dict], meta: dict, bounds: dict):
    """The :class:`~steradian.compare.report.Report` of a judged sweep."""
    from .. import charts
    from ..report import Report

    rep = Report("steradian stability atlas")
    summary(rep, results, meta, bounds)
    rep.heading("BSDF maps")
    bsdf = [r for r in results if r["kind"] == "bsdf" and not r["method"].startswith("control")]
    for method in dict.fromkeys(r["method"] for r in bsdf):
        fig = bsdf_figure([r for r in bsdf if r["method"] == method])
        rep.figure("bsdf-" + "".join(c if c.isalnum() else "-" for c in method), fig, method)
        charts.close(fig)
    controls = [r for r in results if r["method"].startswith("control")]
    if controls:
        rep.heading("Negative controls (chi-square must fail)")
        rep.table(*_cell_table(controls))
    lights = [r for r in results if r["kind"] == "light"]
    heading = False
    for kind in LIGHTS.values():
        for name, fig, caption in kind.figures([r for r in lights if r["light"] == kind.name]):
            if not heading:
                rep.heading("Lights")
                heading = True
            rep.figure(name, fig, caption)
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

