"""The figures of the stability atlas (matplotlib, through :mod:`steradian.compare.charts`): heat
maps of a BSDF method over (swept parameter x incidence), with failing cells crossed, and
log-log lines of a figure against a light's parameter. matplotlib is imported when a figure is
drawn; the light kinds draw theirs with :func:`heat` and :func:`lines`.
"""

from __future__ import annotations

import math

import numpy as np

from .symptoms import Symptom

__all__ = ["heat", "bsdf_figure", "lines"]

#: The heat-map panels of a BSDF method: (result key, title, transform, colour map, failing flag).
_PANELS = [
    ("chi2_p", "chi-square log10 p (fails below -2)", lambda v: math.log10(max(v, 1e-12)), "viridis", Symptom.CHI2,
     (-12, 0)),
    ("pdf_integral", "pdf integral over the sphere (clipped at 1.2)", lambda v: min(v, 1.2), "cividis",
     Symptom.PDF_INTEGRAL, (0, 1.2)),
    ("albedo_mc", "albedo, mean f cos / pdf (clipped at 1.5)", lambda v: min(v, 1.5), "magma", Symptom.ENERGY_GAIN,
     (0, 1.5)),
    ("reciprocity_err", "reciprocity log10 error", lambda v: math.log10(max(v, 1e-9)), "viridis", Symptom.RECIPROCITY,
     (-9, 0)),
    ("bad", "non-finite + negative values", lambda v: v, "Reds", Symptom.BAD_VALUES, (0, None)),
]


def heat(ax, rows, cols, values, marks, title, cmap, xlabel, ylabel, limits=(None, None), fmt="{:g}"):
    """One heat map with its colour bar (the legend); cells in ``marks`` crossed; missing values grey."""
    from ..charts import plt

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


def bsdf_figure(cells: list[dict]):
    """Heat maps of one BSDF method over (swept parameter x incidence angle); failing cells crossed."""
    from .. import charts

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
        heat(ax, xs, thetas, values, marks, title, cmap, "incidence (deg)", cells[0]["x_name"], limits)
    fig.suptitle(f"{cells[0]['method']}  (x: failing cell)", fontsize=10)
    fig.tight_layout()
    return fig


def lines(cells: list[dict], key: str, ylabel: str, title: str, xlabel: str):
    """log-log lines of ``key`` against x per method; missing (non-finite) points drawn at the bottom."""
    from .. import charts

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

