"""Charts of the studies' reports (matplotlib through :mod:`steradian.figures`: Agg, no display needed).

Public API
----------
- :func:`fit_loglog_slope`: least-squares slope of log(y) against log(x).
- :func:`convergence_chart`: relative error against spp on log-log axes, one
  curve per series, each with its fitted slope; the Monte Carlo rate
  spp^(-1/2) as a dashed reference.
- :func:`speed_accuracy_chart`: error against wall time on log-log axes, one
  curve per method, each point the mean over independent renders with error
  bars and labelled with its spp, and the Monte Carlo rate time^(-1/2) as a
  dashed reference, so that speed and accuracy read off one picture (lower
  left is better; at equal error, the curve further left is faster).
- :func:`z_chart`: z-scores per check with their bounds (clipped bars labelled).
- :func:`z_map_figure`, :func:`z_map_rgb`: per-pixel z on a +-5 scale, colour only beyond the Sidak bound.
- :func:`error_map_figure`: a false-colour relative-error map with its colour scale.
- :func:`close`: free a figure (:func:`steradian.figures.close`; :data:`plt` is its pyplot).

Every function returns a matplotlib Figure; pass it to
:meth:`steradian.compare.report.Report.figure`.
"""

from __future__ import annotations

import numpy as np

from steradian.figures import close, pyplot

plt = pyplot()  # the Agg backend (reports are written headless), selected before anything draws

__all__ = ["Z_CHART_CLIP", "Z_MAP_SCALE", "close", "convergence_chart", "error_map_figure", "fit_loglog_slope", "plt",
           "speed_accuracy_chart",
           "z_chart", "z_map_figure", "z_map_rgb"]


def fit_loglog_slope(x, y) -> tuple[float, float]:
    """(slope, intercept) of the least-squares line log10(y) = slope log10(x) + intercept (positive y only)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = (x > 0) & (y > 0) & np.isfinite(y)
    if ok.sum() < 2:
        return float("nan"), float("nan")
    slope, intercept = np.polyfit(np.log10(x[ok]), np.log10(y[ok]), 1)
    return float(slope), float(intercept)


def convergence_chart(series: dict, xlabel: str = "samples per pixel (spp)",
                      ylabel: str = "RMS relative error", expected_slope: float = -0.5):
    """``series``: {label: (spp, error[, standard error of the error])}. Log-log lines (with error bars where
    given) and fitted slopes in the legend."""
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    handles = []  # in drawing order: the legend would put the error-bar curves after the plain lines
    ref = None
    for label, (x, y, *err) in series.items():
        x, y = np.asarray(x, float), np.asarray(y, float)
        slope, icpt = fit_loglog_slope(x, y)
        bars = ax.errorbar(x, y, yerr=np.asarray(err[0], float) if err else None, fmt="o-", capsize=2,
                           label=f"{label} (slope {slope:+.2f})")
        handles.append(bars)
        if np.isfinite(slope):
            ax.plot(x, 10 ** (icpt + slope * np.log10(x)), ":", color=bars.lines[0].get_color(), lw=1)
        if ref is None and np.all(y > 0):
            ref, = ax.plot(x, y[0] * (x / x[0]) ** expected_slope, "k--", lw=1,
                           label=f"spp^{expected_slope:+.1f} (Monte Carlo)")
            handles.append(ref)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(handles=handles, fontsize=8)
    ax.set_title("Convergence")
    fig.tight_layout()
    return fig


def speed_accuracy_chart(series: dict, title: str = "", xlabel: str = "wall time per render (s)",
                         ylabel: str = "RMS relative error of one render", reference_slope: float = -0.5):
    """Error against time on log-log axes, one curve per method, each point labelled with its spp.

    ``series``: {method: {"seconds", "rms_rel_error"[, "seconds_stderr", "rms_rel_error_stderr", "spp",
    "repetitions"]}} (what :func:`steradian.compare.validation.run.speed_accuracy_study` returns): each point is
    the mean over independent renders, drawn with its standard errors as error bars. The dashed line is
    the Monte Carlo rate, error proportional to time^(-1/2) once time is proportional to spp, through the
    last point of the first method. Lower left is better; at equal error, the curve further left is faster.
    """
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    ref = None
    reps = sorted({d.get("repetitions") for d in series.values() if d.get("repetitions")})
    for label, d in series.items():
        t, e = np.asarray(d["seconds"], float), np.asarray(d["rms_rel_error"], float)
        t_se, e_se = (np.asarray(d[k], float) if k in d else None for k in ("seconds_stderr", "rms_rel_error_stderr"))
        slope, _ = fit_loglog_slope(t, e)
        bars = ax.errorbar(t, e, xerr=t_se, yerr=e_se, fmt="o-", ms=4, capsize=2, lw=1.2,
                           label=f"{label} (fitted slope {slope:+.2f})")
        colour = bars.lines[0].get_color()
        for x, y, n in zip(t, e, d.get("spp", [])):
            ax.annotate(f"{n}", (x, y), textcoords="offset points", xytext=(4, 4), fontsize=6.5, color=colour)
        if ref is None and t.size and t[-1] > 0 and e[-1] > 0:
            ref = (t[-1], e[-1])
    if ref is not None:
        lo = min(float(np.min(np.asarray(d["seconds"], float))) for d in series.values())
        hi = max(float(np.max(np.asarray(d["seconds"], float))) for d in series.values())
        x = np.array([lo, hi])
        ax.loglog(x, ref[1] * (x / ref[0]) ** reference_slope, "k--", lw=1,
                  label=f"time^{reference_slope:+.1f} (Monte Carlo)")
    from matplotlib.ticker import NullFormatter

    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.xaxis.set_minor_formatter(NullFormatter())  # 2 x 10^-3, 3 x 10^-3 ... would overlap
    each = f"mean of {reps[0]} renders per point (bars: standard errors), labelled with its spp" if len(reps) == 1 \
        else "labelled with its spp"
    ax.set_xlabel(f"{xlabel}\n{each}", fontsize=9)
    ax.set_ylabel(ylabel)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Speed against accuracy" + (f": {title}" if title else ""), fontsize=10)
    fig.tight_layout()
    return fig


#: Where the z chart's axis ends (in units of the largest bound); longer bars are clipped and labelled.
Z_CHART_CLIP = 3.0


def z_chart(labels: list[str], z: list[float], bounds: list[float]):
    """Horizontal bars of z per check; black ticks at each check's +-bound; failures in red.

    z is what the verdict uses: (x - a) / sigma_eff, sigma_eff = sqrt(sigma^2 + (f a)^2)
    (:func:`steradian.compare.stats.z_score`). Bars beyond Z_CHART_CLIP times the largest bound are
    clipped and carry their value as a label; the legend sits below the axes, covering no bar.
    """
    z = np.asarray(z, float)
    b = np.asarray(bounds, float)
    lim = Z_CHART_CLIP * float(np.max(b)) if b.size else 5.0
    shown = np.clip(np.nan_to_num(z, nan=0.0), -lim, lim)
    n = len(labels)
    fig, ax = plt.subplots(figsize=(7.0, 0.24 * n + 1.6))
    colors = ["#b00" if not abs(v) <= bb else "#396" for v, bb in zip(z, b)]
    ys = np.arange(n)
    ax.barh(ys, shown, color=colors)
    ax.scatter(b, ys, marker="|", color="k", s=120, label="Sidak bound (what the verdict uses)")
    ax.scatter(-b, ys, marker="|", color="k", s=120)
    for y, v, sv in zip(ys, z, shown):
        if not np.isfinite(v) or abs(v) > lim:  # clipped: say how far it went
            text = "nan" if not np.isfinite(v) else f"{v:+.3g} (clipped)"
            ax.text(sv * 0.98, y, text, va="center", ha="right" if sv > 0 else "left", fontsize=6.5,
                    color="white", fontweight="bold")
    ax.axvline(0.0, color="#999", lw=0.8)
    ax.set_xlim(-lim * 1.02, lim * 1.02)
    ax.set_yticks(ys)
    ax.set_yticklabels(labels, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel(f"z = (x - a) / sigma_eff, sigma_eff = sqrt(sigma^2 + (f a)^2); axis clipped at "
                  f"+-{lim:.3g} ({Z_CHART_CLIP:g} x the largest bound)", fontsize=8)
    handles = [plt.Rectangle((0, 0), 1, 1, color="#396"), plt.Rectangle((0, 0), 1, 1, color="#b00"),
               ax.collections[0]]
    fig.legend(handles, ["pass", "fail", "Sidak bound"], loc="lower center", ncol=3, fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, 0.06 if n > 3 else 0.12, 1, 1))
    return fig


def error_map_figure(rel_error: np.ndarray, title: str = "relative error |A - B| / |B|", vmax: float | None = None,
                     log: bool = True):
    """False-colour map of a (H, W) relative error with its colour bar (the scale); NaN (not compared) in grey."""
    from matplotlib.colors import LogNorm, Normalize

    e = np.asarray(rel_error, float)
    finite = e[np.isfinite(e)]
    vmax = vmax or (float(np.percentile(finite, 99.5)) if finite.size else 1.0) or 1.0
    fig, ax = plt.subplots(figsize=(5.0, 4.0))  # two side by side in a 1280 px window
    cmap = plt.get_cmap("inferno").with_extremes(bad="#888")  # pixels not compared (NaN) in grey
    if log:
        vmin = max(vmax * 1e-4, 1e-12)
        norm = LogNorm(vmin=vmin, vmax=vmax)
        shown = np.ma.masked_invalid(np.where(np.isfinite(e), np.clip(e, vmin, vmax), np.nan))
    else:
        norm = Normalize(0.0, vmax)
        shown = np.ma.masked_invalid(e)
    im = ax.imshow(shown, cmap=cmap, norm=norm, interpolation="nearest")
    ax.set_title(title)
    ax.set_xticks([])
    ax.set_yticks([])
    fig.colorbar(im, ax=ax, label="relative error")
    fig.tight_layout()
    return fig


#: The z map's colour scale: +-Z_MAP_SCALE (a consistent render's z rarely leaves +-5).
Z_MAP_SCALE = 5.0


def _z_map_colours(bound: float):
    """The z map's colour scale on [-Z_MAP_SCALE, Z_MAP_SCALE]: grey within the bound, colour beyond it."""
    from matplotlib.colors import ListedColormap

    v = np.linspace(-Z_MAP_SCALE, Z_MAP_SCALE, 512)
    grey = plt.get_cmap("Greys_r")(0.25 + 0.7 * (v + Z_MAP_SCALE) / (2 * Z_MAP_SCALE))
    colour = plt.get_cmap("coolwarm")((v + Z_MAP_SCALE) / (2 * Z_MAP_SCALE))
    colour[v > 0] = plt.get_cmap("Reds")(0.55 + 0.45 * v[v > 0] / Z_MAP_SCALE)
    colour[v < 0] = plt.get_cmap("Blues")(0.55 - 0.45 * v[v < 0] / Z_MAP_SCALE)
    return ListedColormap(np.where((np.abs(v) > bound)[:, None], colour, grey))


def z_map_rgb(z: np.ndarray, bound: float) -> np.ndarray:
    """(H, W, 3) float colours of a z map: see :func:`z_map_figure`."""
    z = np.asarray(z, float)
    cmap = _z_map_colours(bound)
    t = (np.clip(np.nan_to_num(z, nan=0.0), -Z_MAP_SCALE, Z_MAP_SCALE) + Z_MAP_SCALE) / (2 * Z_MAP_SCALE)
    rgb = cmap(t)[..., :3]
    beyond = np.isfinite(z) & (np.abs(z) > bound)  # a bound beyond the scale: saturated red / blue
    rgb[beyond & (z > 0)] = (0.7, 0.0, 0.0)
    rgb[beyond & (z < 0)] = (0.0, 0.2, 0.75)
    yy, xx = np.indices(z.shape)
    checker = np.where(((yy // 4 + xx // 4) % 2 == 0)[..., None], 0.62, 0.78)  # not compared: grey checks
    return np.where(np.isfinite(z)[..., None], rgb, checker)


def z_map_figure(z: np.ndarray, bound: float, title: str = "per-pixel z"):
    """Map of per-pixel z on a +-Z_MAP_SCALE scale with the Sidak bound marked on the colour bar.

    Pixels within the bound are grey (darker for negative z, lighter for positive), pixels beyond it red
    (z > bound) or blue (z < -bound); pixels not compared (NaN: outside the window, zero in both images,
    not finite) are grey checks. A bound beyond the scale is stated in the title.
    """
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    z = np.asarray(z, float)
    n_beyond = int(np.sum(np.isfinite(z) & (np.abs(z) > bound)))
    fig, ax = plt.subplots(figsize=(5.0, 4.0))  # two side by side in a 1280 px window
    ax.imshow(z_map_rgb(z, bound), interpolation="nearest")
    where = "marked on the scale" if bound < Z_MAP_SCALE else f"beyond the +-{Z_MAP_SCALE:g} scale"
    ax.set_title(f"{title}: {n_beyond} pixels beyond the Sidak bound {bound:.3g}\n(coloured; bound {where})",
                 fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])
    sm = ScalarMappable(Normalize(-Z_MAP_SCALE, Z_MAP_SCALE), _z_map_colours(bound))
    cb = fig.colorbar(sm, ax=ax, label="z (clipped at +-5)")
    for v in (-bound, bound):
        if abs(v) < Z_MAP_SCALE:
            cb.ax.axhline(v, color="k", lw=1.5)
    fig.tight_layout()
    return fig
