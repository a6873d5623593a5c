"""Judging the shading study: image metrics, the ambient-term fit and its residual pattern, and the
conclusions drawn from them (plain arrays and numbers in; no Mitsuba).

Radiance in W m^-2 sr^-1 throughout; masks are (H, W) bool.

- :func:`relative_rms` ``sqrt(mean (I - R)^2) / sqrt(mean R^2)`` over a mask and all channels;
- :func:`peak_ratio`: the largest luminance of ``I`` over the largest of ``R``
  (:func:`luminance`: Y = 0.2126 R + 0.7152 G + 0.0722 B, ITU-R BT.709-6 [BT709] item 3.3);
- :func:`erode`: pixels whose 3x3 neighbourhood lies in a mask (the silhouette left out);
- :func:`ambient_fit`: the least-squares constant ambient ``I_a`` for ``L_ind ~ k_a I_a``;
- :func:`ambient_integrating_sphere`: ``I_a ~ E_ind / pi`` of an integrating sphere (Goebel 1967
  [Goebel1967]);
- :func:`residual_pattern`: where the fitted ambient term is too dark or too bright;
- :func:`quad_conclusion`, :func:`highlight_conclusion`, :func:`room_conclusion`: each finding's sentence,
  conditioned on the numbers it states: the explanation of the expected pattern when the measurements
  show it, otherwise what was measured (thresholds :data:`BLIND`, :data:`KEPT`, :data:`LOST`).

Public API: the functions above, :class:`ShadingError`, :data:`LUMA`, :data:`ROOM_WALLS`,
:data:`ROOM_INTENSITY`.

References (docs/references.md):

- [BT709] Recommendation ITU-R BT.709-6, Parameter values for the HDTV standards for production and
  international programme exchange, 2015, item 3.3.
- [Goebel1967] D. G. Goebel, "Generalized integrating-sphere theory", Applied Optics 6(1), 1967.
"""

from __future__ import annotations

import numpy as np

from .. import stats
from .cases import ShadingError  # noqa: F401 - re-exported

__all__ = ["BLIND", "KEPT", "LOST", "LUMA", "ROOM_INTENSITY", "ROOM_WALLS", "ShadingError", "ambient_fit",
           "ambient_integrating_sphere", "erode", "highlight_conclusion", "luminance", "peak_ratio", "quad_conclusion",
           "relative_rms", "residual_pattern", "room_conclusion"]

#: Rec. 709 / sRGB luminance weights (ITU-R BT.709-6 [BT709], item 3.3).
LUMA = np.array([0.2126, 0.7152, 0.0722])


def erode(mask: np.ndarray) -> np.ndarray:
    """Pixels whose 3x3 neighbourhood lies wholly in ``mask`` (edges count as outside)."""
    m = np.pad(mask, 1, constant_values=False)
    out = np.ones_like(mask)
    for dy in (0, 1, 2):
        for dx in (0, 1, 2):
            out &= m[dy:dy + mask.shape[0], dx:dx + mask.shape[1]]
    return out


def luminance(img: np.ndarray) -> np.ndarray:
    img = np.asarray(img, dtype=np.float64)
    return img[..., 0] if img.shape[-1] == 1 else img[..., :3] @ LUMA


def relative_rms(img: np.ndarray, ref: np.ndarray, mask: np.ndarray) -> float:
    """sqrt(mean (img - ref)^2) / sqrt(mean ref^2) over ``mask`` and all channels."""
    if not mask.any():
        raise ShadingError("the object covers no pixel of both images: nothing to compare")
    a, b = np.asarray(img, float)[mask], np.asarray(ref, float)[mask]
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b ** 2)))


def peak_ratio(img: np.ndarray, ref: np.ndarray, mask: np.ndarray) -> float:
    """Largest luminance of ``img`` over the largest of ``ref``, both within ``mask``."""
    return float(luminance(img)[mask].max() / luminance(ref)[mask].max())


def ambient_fit(indirect: np.ndarray, albedo: np.ndarray, mask: np.ndarray | None = None) -> dict:
    """Least-squares constant ambient ``I_a`` (per channel) for ``indirect ~ albedo * I_a``.

    The ambient term ``k_a I_a`` of the classic local models with ``k_a`` the surface's diffuse
    reflectance. Minimizing ``sum (L - k I)^2`` over the pixels gives
    ``I = sum k L / sum k^2`` (normal equation of a one-parameter linear
    least-squares fit). Returns ``I_a`` (C,), the residual map ``L - k I_a``
    and its statistics: RMS, RMS relative to the RMS of ``L``, the largest
    absolute residual, the 5th/95th percentiles of the relative residual
    ``(L - k I_a) / (k I_a)`` and R^2 = 1 - SS_res / SS_tot (SS_tot about the
    mean of ``L``) per channel.
    """
    L = np.asarray(indirect, float)
    k = np.asarray(albedo, float)
    if L.shape != k.shape:
        raise ShadingError(f"ambient_fit: indirect {L.shape} and albedo {k.shape} differ in shape")
    m = np.ones(L.shape[:2], bool) if mask is None else mask
    Lm, km = L[m], k[m]
    denom = np.sum(km * km, axis=0)
    if np.any(denom <= 0):
        raise ShadingError("ambient_fit: the albedo is zero everywhere in a channel")
    ia = np.sum(km * Lm, axis=0) / denom
    resid = L - k * ia
    rm = resid[m]
    fitted = km * ia
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(fitted > 0, rm / fitted, np.nan)
    ss_tot = np.sum((Lm - Lm.mean(axis=0)) ** 2, axis=0)
    return {
        "I_a": ia,
        "residual": resid,
        "rms": float(np.sqrt(np.mean(rm ** 2))),
        "relative_rms": float(np.sqrt(np.mean(rm ** 2)) / np.sqrt(np.mean(Lm ** 2))),
        "max_abs": float(np.abs(rm).max()),
        "rel_p05": float(np.nanpercentile(rel, 5)),
        "rel_p95": float(np.nanpercentile(rel, 95)),
        "r2": 1.0 - np.sum(rm ** 2, axis=0) / np.where(ss_tot > 0, ss_tot, np.nan),
    }


#: The room of scenes/shading/room.xml: walls (area m^2, RGB reflectance) and its light.
ROOM_WALLS = [(4.0, (0.6, 0.6, 0.6))] * 4 + [(4.0, (0.65, 0.1, 0.1)), (4.0, (0.1, 0.6, 0.1))]
ROOM_INTENSITY = 1.0  # W/sr per channel, isotropic point light


def ambient_integrating_sphere(walls=ROOM_WALLS, intensity=ROOM_INTENSITY) -> np.ndarray:
    """I_a ~ E_ind / pi with E_ind = Phi rho / (A (1 - rho)), rho area-averaged (Goebel 1967 [Goebel1967]).

    The mean multiply-reflected irradiance of an integrating sphere of area A,
    reflectance rho and source flux Phi (= 4 pi I for a point light) is the
    total Phi / (A (1 - rho)) less the direct Phi / A; a Lambertian wall then
    returns L = k E_ind / pi, so the ambient constant is E_ind / pi. Exact
    for a sphere; for a box with walls of unequal colour an estimate.
    """
    from steradian.compare import analytic

    area = sum(a for a, _ in walls)
    rho = np.sum([a * np.array(r) for a, r in walls], axis=0) / area
    phi = analytic.flux_point(intensity)
    e_ind = analytic.irradiance_integrating_sphere(phi, area, rho) - phi / area
    return e_ind / np.pi


def residual_pattern(residual: np.ndarray, albedo: np.ndarray) -> dict:
    """Where a fitted ambient term errs, from its (H, W, 3) residual ``L_ind - k_a I_a`` (image rows top down).

    ``upper``/``lower``: the mean residual luminance of the upper and lower
    half of the image (positive: the ambient term too dark there).
    ``bleed_left``/``bleed_right``: on the grey pixels (k_R = k_G) of the
    left and right third, the mean of R - G and G - R of the residual:
    positive where red (left wall) or green (right wall) light reaches grey
    surfaces beyond what one grey-weighted constant per channel puts there.
    """
    y = luminance(residual)
    h, w = y.shape
    k = np.asarray(albedo, float)
    grey = np.abs(k[..., 0] - k[..., 1]) < 1e-3
    third = max(1, w // 3)
    rg = residual[..., 0] - residual[..., 1]
    left, right = grey[:, :third], grey[:, w - third:]
    return {"upper": float(y[:h // 2].mean()), "lower": float(y[h - h // 2:].mean()),
            "bleed_left": float(rg[:, :third][left].mean()) if left.any() else float("nan"),
            "bleed_right": float(-rg[:, w - third:][right].mean()) if right.any() else float("nan")}


#: Two splits of the quad are indistinguishable for a method when their relative RMS difference is within
#: float32 rounding (stats.FLOAT32_FLOOR = 8 * 2^-23 relative).
BLIND = stats.FLOAT32_FLOOR
#: A highlight is kept when the peak luminance is at least KEPT of the reference's, lost below LOST.
KEPT, LOST = 0.9, 0.5


# --- conclusions: each conditioned on the numbers it states -------------------------------------

def quad_conclusion(diffs: dict[str, float]) -> str:
    """What the two triangulations show, from each method's relative RMS difference between the splits."""
    blind = {m for m, d in diffs.items() if d <= BLIND}
    if blind == {"flat", "phong"} and {"facet", "gouraud"} <= set(diffs):
        return ("The quad is planar and all four vertex normals are +z, so flat and Phong shading cannot see "
                "the diagonal (differences at float32 rounding); facet shading takes one value per triangle, "
                "at centroids that move with the split, so it sees it too; Gouraud interpolates different vertex "
                "pairs in each split and the light near v0 makes the splits disagree.")
    said = "; ".join(f"{m} {'does not see' if d <= BLIND else 'sees'} the diagonal (relative RMS difference "
                     f"{d:.3g})" for m, d in diffs.items())
    return (f"Measured: {said}. Expected for a planar quad with +z vertex normals: flat and Phong blind to the "
            f"split (within float32 rounding, {BLIND:.1e}), facet and Gouraud not; this run differs.")


def highlight_conclusion(peaks: dict[str, float]) -> str:
    """What the large triangle shows, from each method's peak luminance over the reference's."""
    kept = {m for m, p in peaks.items() if p >= KEPT}
    lost = {m for m, p in peaks.items() if p < LOST}
    if {"flat", "phong"} <= kept and {"gouraud", "facet"} <= lost:
        return ("The mirror point lies far from the three vertices: their values hold only the diffuse "
                "term and the lobe's tail, so Gouraud shading has no highlight at all. Flat shading still "
                "shows it here: Mitsuba's face normals keep per-pixel lighting (position and view "
                "direction change across the face); only the normal is constant. One-value-per-face "
                "shading (facet) loses it as Gouraud does: its one value is the lighting at the "
                "centroid.")
    said = "; ".join(f"{m} {'keeps' if p >= KEPT else 'loses' if p < LOST else 'dims'} the highlight (peak "
                     f"{p:.3g})" for m, p in peaks.items())
    return (f"Measured: {said} (kept: peak >= {KEPT} of the reference's; lost: below {LOST}). Expected: flat and "
            "Phong keep it (per-pixel lighting), Gouraud and facet lose it (lighting only at the vertices or "
            "the centroid, far from the mirror point); this run differs.")


def room_conclusion(pattern: dict, rms: float, se: float) -> str:
    """Where the constant ambient term errs (:func:`residual_pattern`), and whether that is beyond the noise."""
    if pattern["upper"] > 0 > pattern["lower"]:
        bleed = pattern["bleed_left"] > 0 and pattern["bleed_right"] > 0
        text = ("Where the residual is positive the ambient term is too dark: near the light (the upper "
                "back wall and the ceiling, which face the brightly lit upper walls)"
                + (" and, channel by channel, next to the red and green walls (colour bleeding, which one "
                   "grey-weighted constant per channel cannot place)" if bleed else "")
                + "; where negative, too bright: the lower half of the room (floor, lower walls), far from the "
                  "light. ")
    else:
        text = (f"The mean residual luminance is {pattern['upper']:+.3g} in the upper half of the image and "
                f"{pattern['lower']:+.3g} in the lower half (positive: the ambient term too dark there). ")
    if rms > 2 * se:
        return text + (f"The residual's RMS is {rms / se:.1f} times the Monte Carlo standard error: "
                       "mostly the model's error, not the estimate's.")
    return text + (f"The residual's RMS is only {rms / se:.1f} times the Monte Carlo standard "
                   "error: raise --room-spp to separate the model's error from the noise.")
