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

__all__ = ["COLORMAP", "falsecolor_figure", "illuminance_map_figure", "plane_profiles",
           "polar_intensity_figure"]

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


def illuminance_map_figure(field, u, v, size, units: str, label: str, title: str = "", contours: bool = True):
    """``field`` (nv, nu) at cell centres ``u`` (nu,), ``v`` (nv,) (m along the two edges), over a
    plane of ``size`` (lu, lv) m: false colour, a scale bar in ``units``, labelled contour lines."""
    plt = pyplot()
    field = np.asarray(field, dtype=np.float64)
    lu, lv = size
    aspect = lv / lu if lu > 0 else 1.0
    width = 7.0
    fig, ax = plt.subplots(figsize=(width, float(np.clip(width * aspect * 0.8 + 1.0, 2.4, 9.0))))
    im = ax.imshow(field, origin="lower", extent=(0, lu, 0, lv), cmap=COLORMAP, interpolation="nearest",
                   aspect="equal")
    bar = scale_bar(fig, ax, im)
    bar.set_label(f"{label} ({units})")
    levels = _contour_levels(field) if contours and min(field.shape) >= 2 else np.array([])
    if levels.size:
        cs = ax.contour(u, v, field, levels=levels, colors="white", linewidths=0.9)
        ax.clabel(cs, fmt=lambda x: f"{x:g}", fontsize=7, colors="white")
        bar.add_lines(cs)
        bar.set_ticks(levels)  # the scale bar names the isolines' values
    ax.set_xlabel("along edge u (m)")
    ax.set_ylabel("along edge v (m)")
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return fig


def falsecolor_figure(image, units: str, label: str, log: bool = False, title: str = ""):
    """``image`` (H, W) in false colour with a scale bar labelled ``label (units)``.

    ``log``: logarithmic colour scale from the largest value down to the 1st percentile of the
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
        img = np.where(img > 0, img, np.nan)
    else:
        lo = float(finite.min()) if finite.size else 0.0
        norm = Normalize(vmin=min(lo, 0.0), vmax=hi if hi > min(lo, 0.0) else min(lo, 0.0) + 1.0)
    h, w = img.shape
    width = 7.0
    fig, ax = plt.subplots(figsize=(width, float(np.clip(width * h / max(w, 1) * 0.85 + 0.8, 2.4, 9.0))))
    cmap = plt.get_cmap(COLORMAP).with_extremes(bad="black")
    im = ax.imshow(img, cmap=cmap, norm=norm, interpolation="nearest")
    bar = scale_bar(fig, ax, im)
    bar.set_label(f"{label} ({units})" + (", log scale" if log else ""))
    ax.set_axis_off()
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
