"""Luminaire and lighting charts: false-colour maps with a scale bar, isolux lines, polar candela diagrams.

Public API
----------
- :func:`illuminance_map_figure`: a calculation grid's irradiance (illuminance) in false colour
  with a scale bar in its unit and labelled contour lines (isolux lines in lx).
- :func:`falsecolor_figure`: any image layer in false colour, linear or logarithmic, with a
  labelled scale bar in the layer's unit.
- :func:`polar_intensity_figure`: a polar intensity diagram of the C0-C180 and C90-C270 planes
  as lighting datasheets draw them (nadir down, the planes' two halves left and right).
- :func:`plane_profiles`: the intensity of those planes from a full C-gamma table.
Each returns a matplotlib figure: :func:`steradian.figures.figure_png` makes its PNG bytes, and
:func:`steradian.compare.report.html_page` the page that carries the charts.

matplotlib is imported when a chart is drawn (:func:`steradian.figures.pyplot`, Agg backend: no
display needed), not when this module is imported.
"""

from __future__ import annotations

import numpy as np

from ..figures import pyplot, scale_bar

__all__ = ["BANDS", "COLORMAP", "VALUE_CHART_MAX", "falsecolor_figure", "illuminance_map_figure", "plane_profiles",
           "polar_intensity_figure", "value_chart_figure"]

#: Perceptually uniform (lightness rises monotonically with the value), so the colour reads as the figure.
COLORMAP = "viridis"


def _contour_levels(field: np.ndarray, count: int = 8) -> np.ndarray:
    """Round-numbered levels strictly inside the field's range (matplotlib's MaxNLocator)."""
    from matplotlib.ticker import MaxNLocator

    lo, hi = float(np.nanmin(field)), float(np.nanmax(field))
    if not np.isfinite(lo) or not np.isfinite(hi) or hi - lo <= 1e-9 * max(abs(hi), 1e-30):
        return np.array([])
    levels = MaxNLocator(count).tick_values(lo, hi)
    return levels[(levels > lo) & (levels < hi)]


def _oriented(field, u, v, size, world):
    """(field, x, y, extent, xlabel, ylabel) in world coordinates where ``world`` (from
    :func:`steradian.luminaires.grid.world_axes`) gives them, else along the edges."""
    lu, lv = size
    if world is None:
        return field, u, v, (0, lu, 0, lv), "along edge u (m)", "along edge v (m)"
    (x, flip_u, xlabel, _), (y, flip_v, ylabel, _) = world
    if flip_u:
        field = field[:, ::-1]
    if flip_v:
        field = field[::-1, :]
    du, dv = lu / len(x), lv / len(y)
    return field, x, y, (x[0] - du / 2, x[-1] + du / 2, y[0] - dv / 2, y[-1] + dv / 2), xlabel, ylabel


def _marks(ax, marks):
    """The luminaires' foot points (stars) with their ids and mounting heights."""
    x0, x1 = ax.get_xlim()
    for m in marks or []:
        if not m.get("inside", True):
            continue
        ax.plot([m["x"]], [m["y"]], marker="*", ms=13, mfc="white", mec="black", ls="none")
        right = m["x"] > 0.5 * (x0 + x1)  # the label towards the inside of the plot
        ax.annotate(f"{m['id']}\nh = {m['height_m']:.3g} m", (m["x"], m["y"]), textcoords="offset points",
                    xytext=(-8 if right else 8, 6), ha="right" if right else "left", fontsize=7, color="black",
                    bbox={"boxstyle": "round,pad=0.2", "fc": "white", "alpha": 0.8, "lw": 0})


def illuminance_map_figure(field, u, v, size, units: str, label: str, title: str = "", contours: bool = True,
                           world=None, marks=None):
    """``field`` (nv, nu) at cell centres ``u`` (nu,), ``v`` (nv,) (m along the two edges), over a
    plane of ``size`` (lu, lv) m: false colour and labelled contour lines, both interpolated
    linearly between the points (grey beyond the outermost ones; a single row: its cells), a
    scale bar in ``units``; ``world``: world coordinates on the axes
    (:func:`steradian.luminaires.grid.world_axes`); ``marks``: the luminaires
    (:func:`steradian.luminaires.grid.luminaire_marks`)."""
    plt = pyplot()
    field = np.asarray(field, dtype=np.float64)
    field, x, y, extent, xlabel, ylabel = _oriented(field, u, v, size, world)
    lu, lv = size
    aspect = lv / lu if lu > 0 else 1.0
    width = 7.0
    fig, ax = plt.subplots(figsize=(width, float(np.clip(width * aspect * 0.8 + 1.0, 2.4, 9.0))))
    if min(field.shape) >= 2:  # colour and isolines both interpolated linearly between the points
        from matplotlib.ticker import MaxNLocator

        fill = MaxNLocator(24).tick_values(float(np.nanmin(field)), float(np.nanmax(field)))
        im = ax.contourf(x, y, field, levels=fill, cmap=COLORMAP, extend="neither")
        ax.set_facecolor("0.85")  # beyond the outermost points: no value drawn
        ax.set_xlim(extent[0], extent[1])
        ax.set_ylim(extent[2], extent[3])
        ax.set_aspect("equal")
    else:  # one row of points: their cells
        im = ax.imshow(field, origin="lower", extent=extent, cmap=COLORMAP, interpolation="nearest",
                       aspect="equal")
    bar = scale_bar(fig, ax, im)
    bar.set_label(f"{label} ({units})")
    levels = _contour_levels(field) if contours and min(field.shape) >= 2 else np.array([])
    if levels.size:
        cs = ax.contour(x, y, field, levels=levels, colors="white", linewidths=0.9)
        ax.clabel(cs, fmt=lambda t: f"{t:g}", fontsize=7, colors="white")
        bar.add_lines(cs)
        bar.set_ticks(levels)  # the scale bar names the isolines' values
    _marks(ax, marks)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return fig


#: The value chart is drawn for grids of at most this many points along each edge.
VALUE_CHART_MAX = 30


def value_chart_figure(field, u, v, size, units: str, decimals: int, title: str = "", world=None, marks=None):
    """The value chart (numbers at the grid points, as DIALux and Relux print them) of a grid of at
    most :data:`VALUE_CHART_MAX` x :data:`VALUE_CHART_MAX` points, each value with ``decimals``."""
    plt = pyplot()
    field, x, y, extent, xlabel, ylabel = _oriented(np.asarray(field, np.float64), u, v, size, world)
    nv, nu = field.shape
    fig, ax = plt.subplots(figsize=(float(np.clip(0.5 * nu + 1.6, 4.0, 13.0)),
                                    float(np.clip(0.3 * nv + 1.4, 2.4, 11.0))))
    fs = 8 if max(nu, nv) <= 12 else 7 if max(nu, nv) <= 20 else 5.5
    for j in range(nv):
        for i in range(nu):
            ax.text(x[i], y[j], f"{field[j, i]:.{decimals}f}", ha="center", va="center", fontsize=fs)
    _marks(ax, marks)
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_xticks(x if nu <= 12 else x[::max(1, nu // 8)])
    ax.set_yticks(y if nv <= 12 else y[::max(1, nv // 8)])
    ax.tick_params(labelsize=7)
    ax.grid(True, lw=0.3, alpha=0.4)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title((title + "\n" if title else "") + f"values in {units} at the calculation points", fontsize=9)
    fig.tight_layout()
    return fig


#: Colour bands of a false-colour picture, each labelled on the scale bar (as Radiance's ``falsecolor -n 8``).
BANDS = 8


def falsecolor_figure(image, units: str, label: str, log: bool = False, title: str = ""):
    """``image`` (H, W) in false colour with a scale bar labelled ``label (units)``.

    :data:`BANDS` colour bands, every band edge labelled with its value (Radiance's
    ``falsecolor`` labels each band); the title ends with the image's min, average and max.
    ``log``: bands equal in log from the largest value down to the 1st percentile of the
    positive values (at least 1e-6 of the largest: a few dark pixels do not stretch the scale);
    zero and negative pixels are drawn black, darker values in the scale's lowest colour.
    """
    from matplotlib.colors import LogNorm, Normalize

    plt = pyplot()
    img = np.asarray(image, dtype=np.float64)
    finite = img[np.isfinite(img)]
    hi = float(finite.max()) if finite.size else 1.0
    if log:
        pos = finite[finite > 0]
        hi = float(pos.max()) if pos.size else 1.0
        lo = max(float(np.percentile(pos, 1)) if pos.size else hi * 1e-6, hi * 1e-6)
        norm = LogNorm(vmin=lo, vmax=max(hi, lo * 10))
        edges = np.geomspace(norm.vmin, norm.vmax, BANDS + 1)
        img = np.where(img > 0, img, np.nan)
    else:
        lo = float(finite.min()) if finite.size else 0.0
        norm = Normalize(vmin=min(lo, 0.0), vmax=hi if hi > min(lo, 0.0) else min(lo, 0.0) + 1.0)
        edges = np.linspace(norm.vmin, norm.vmax, BANDS + 1)
    h, w = img.shape
    width = 7.0
    fig, ax = plt.subplots(figsize=(width, float(np.clip(width * h / max(w, 1) * 0.85 + 0.8, 2.4, 9.0))))
    cmap = plt.get_cmap(COLORMAP).resampled(BANDS).with_extremes(bad="black")
    im = ax.imshow(img, cmap=cmap, norm=norm, interpolation="nearest")
    bar = scale_bar(fig, ax, im)
    bar.set_ticks(edges)
    bar.set_ticklabels([f"{v:.3g}" for v in edges])
    bar.minorticks_off()
    bar.set_label(f"{label} ({units})" + (", log scale" if log else ""))
    ax.set_axis_off()
    if finite.size:
        figures = f"min {finite.min():.4g}, avg {finite.mean():.4g}, max {finite.max():.4g} {units}"
        title = f"{title}: {figures}" if title else figures
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return fig


def plane_profiles(c_angles, gamma, table) -> dict[str, np.ndarray]:
    """I(gamma) in the half planes C = 0, 90, 180, 270 degrees of a full table ``table`` (C, gamma)
    on ``c_angles`` 0..360 (linear interpolation in C between the table's planes)."""
    c = np.asarray(c_angles, np.float64)
    t = np.asarray(table, np.float64)
    out = {}
    for plane in (0.0, 90.0, 180.0, 270.0):
        out[f"C{plane:g}"] = np.array([np.interp(plane, c, t[:, g]) for g in range(t.shape[1])])
    return out


def polar_intensity_figure(gamma_deg, profiles: dict[str, np.ndarray], units: str, title: str = "",
                           plane_names=("C0", "C180", "C90", "C270"), zero: str = "nadir",
                           per_klm: float | None = None):
    """A datasheet polar diagram: gamma = 0 (nadir) points down; the C0 plane's curve is drawn on
    the right half and C180 on the left (one line, C0-C180, solid); C90 right, C270 left (dashed).
    ``profiles`` as :func:`plane_profiles` returns them; ``plane_names`` the four half planes' keys
    (a theta-phi map names them phi0 ... phi270); ``zero``: what the angle 0 (drawn down) is.
    The halves are labelled with their planes; the radial labels carry the unit, placed between
    two spokes; ``per_klm`` (cd per 1000 lm = cd x per_klm) adds the cd/klm scale beside cd."""
    from matplotlib.ticker import FuncFormatter, MaxNLocator

    plt = pyplot()
    g = np.radians(np.asarray(gamma_deg, np.float64))
    fig = plt.figure(figsize=(6.4, 6.4))
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("S")  # nadir down
    right, left, right2, left2 = plane_names
    for (a, b), style in (((right, left), "-"), ((right2, left2), "--")):
        theta = np.concatenate([g, -g[::-1]])  # counter-clockwise from nadir: the right half first
        radius = np.concatenate([profiles[a], profiles[b][::-1]])
        ax.plot(theta, radius, style, lw=1.6, label=f"{a}-{b}")
    ax.set_thetagrids(range(0, 360, 30), [f"{abs(((d + 180) % 360) - 180)}°" for d in range(0, 360, 30)])
    ax.yaxis.set_major_locator(MaxNLocator(4))

    def label(x, _pos):
        return f"{x:g} {units}" + (f"\n{x * per_klm:.3g} {units}/klm" if per_klm else "")

    ax.yaxis.set_major_formatter(FuncFormatter(label))
    ax.set_rlabel_position(165)  # between the 150 and 180 degree spokes, clear of the curves' usual lobes
    ax.tick_params(axis="y", labelsize=7)
    ax.text(0.98, 0.02, f"{right} / {right2} →", transform=ax.transAxes, ha="right", fontsize=9)
    ax.text(0.02, 0.02, f"← {left} / {left2}", transform=ax.transAxes, ha="left", fontsize=9)
    ax.legend(loc="upper right", bbox_to_anchor=(1.12, 1.1), fontsize=8)
    ax.set_title((title + "\n" if title else "") + f"intensity ({units}); 0° = {zero}", fontsize=9)
    fig.tight_layout()
    return fig
