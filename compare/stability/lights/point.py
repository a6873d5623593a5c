"""Point lights as a receiver approaches them (r -> 0) and recedes (r -> 1e25 m): Mitsuba's
``point`` and steradian's ``attenuatedpoint`` (1/r^2 and a non-physical decay).

Figures of a cell: E r^2 / I against 1/decay(r) over receivers at distance r in random
directions, at float32 scene positions (the light's own error, and what the rounding of the
positions adds); the receivers where the right float32 value overflows (+inf) or is subnormal.
"""

from __future__ import annotations

import math

import numpy as np

from ..grid import LightCell, cell_seed
from ..knowledge import INVERSE_SQUARE_FIX
from ..symptoms import Symptom
from ..text import span
from ..tolerances import F32_MAX, F32_SUBNORMAL_ULP, F32_TINY, POINT_REL_TOL, POSITION_TOLERANCE
from .base import LightKind

__all__ = ["PointLight"]

#: (method label, plugin, attenuation (a, b, c) of 1/(a + b r + c r^2), light position (m)).
_LIGHTS = (("point (Mitsuba), light at origin", "point", (0.0, 0.0, 1.0), (0.0, 0.0, 0.0)),
           ("attenuatedpoint 1/r^2, light at origin", "attenuatedpoint", (0.0, 0.0, 1.0), (0.0, 0.0, 0.0)),
           ("attenuatedpoint 1/r^2, light at (1, 2, 3)", "attenuatedpoint", (0.0, 0.0, 1.0), (1.0, 2.0, 3.0)),
           ("attenuatedpoint 1/(1 + 0.2 r + 0.5 r^2) (non-physical)", "attenuatedpoint", (1.0, 0.2, 0.5),
            (0.0, 0.0, 0.0)))
_DISTANCES = (1.0, 1e-3, 1e-6, 1e-10, 1e-15, 1e-18, 1e-19, 1e-20, 1e-25, 1e-30, 1e-38, 1e-44, 0.0)
# the far side: 1/r^2 subnormal from 9.2e18 m, 0 in float32 from 2.6e22 m (grid indices after r -> 0's)
_DISTANCES_FAR = (1e19, 1e20, 1e22, 1e25)


class PointLight(LightKind):
    """x = receiver distance (m); params: plugin, attenuation, position."""

    name = "point"

    def cells(self, mode: str, seed: int) -> list[LightCell]:
        return [LightCell(label, "point", r, params=(("attenuation", att), ("plugin", plugin), ("position", pos)),
                          seed=cell_seed(seed, 60 + k, i, 0), samples=1024)
                for k, (label, plugin, att, pos) in enumerate(_LIGHTS)
                for i, r in enumerate(_DISTANCES + _DISTANCES_FAR)]

    def measure(self, cell: LightCell) -> dict:
        return _measure(cell)

    def flags(self, r: dict, bound: float) -> list[Symptom]:
        if r.get("wrong", 0) or r.get("rel_err") is None or r["rel_err"] > r["rel_tol"]:
            return [Symptom.INVERSE_SQUARE]
        flags = []
        # the rounding of the positions, where the light is right for the positions it is given
        if r.get("position_err") is not None and r["position_err"] > POSITION_TOLERANCE:
            flags.append(Symptom.FLOAT32_POSITIONS)
        if r.get("subnormal", 0):
            flags.append(Symptom.FLOAT32_UNDERFLOW)
        return flags

    def describe(self, rows: list[dict], symptom: str) -> str | None:
        if symptom in (Symptom.INVERSE_SQUARE, Symptom.FLOAT32_UNDERFLOW):
            return _inverse_square_figure(rows, symptom)
        if symptom == Symptom.FLOAT32_POSITIONS:
            r = max(rows, key=lambda r: r["position_err"])
            first = max(rows, key=lambda r: r["x"])
            return (f"E r^2 / I against the nominal r off by up to {first['position_err']:.2g} at r = "
                    f"{first['x']:g} m ({r['position_err']:.2g} at {r['x']:g} m); the light's value for the rounded "
                    "positions is right")
        return None

    def regime(self, rows: list[dict]) -> str:
        return f"receiver distance {span([r['x'] for r in rows], ' m')}"

    def regime_class(self, r: dict) -> str:
        return "far" if r["x"] > 1.0 else ""  # beyond 1 m: float32 underflow, not the rounding near the light

    def verified(self, results: list[dict]) -> list[list[str]]:
        near = [r for r in results if r.get("light") == self.name
                and dict(r["params"]).get("plugin") == "attenuatedpoint"
                and Symptom.INVERSE_SQUARE not in r.get("flags", []) and Symptom.BAD_VALUES not in r.get("flags", [])
                and r["x"] < 1e-6]
        if not near:
            return []
        return [["attenuatedpoint, light at origin or at (1, 2, 3)",
                 f"receiver distance {span([r['x'] for r in near], ' m')} ({len(near)} cells)",
                 "none: the value for the float32 positions, or +inf where 1/decay exceeds float32",
                 f"{sum(r['overflow'] for r in near)} of {sum(r['receivers'] for r in near)} receivers at +inf "
                 f"(1/r^2 > 3.4e38), the others within {max(r['rel_err'] for r in near):.2g} of 1/decay; "
                 f"{sum(r['zero'] for r in near)} zeros", INVERSE_SQUARE_FIX.text()]]

    def figures(self, cells: list[dict]) -> list[tuple]:
        from ..figures import lines

        if not cells:
            return []
        title = "point light as the receiver approaches it"
        return [("point-rel_err", lines(cells, "rel_err", "max |E r^2 / I - 1/decay|", title,
                                        "receiver distance r (m)"), title)]


def _measure(cell) -> dict:
    """E r^2 / I against 1/decay(r) for receivers at distance r (float32 positions) from a point light.

    Two comparisons: ``rel_err`` against 1/decay at the float64 distance of the float32 positions the
    light is given (the light's own error; +inf is right where that value exceeds float32), and
    ``position_err`` against 1/decay at the nominal r (what the float32 rounding of the positions
    adds, |p| 2^-24 per coordinate; steradian.selection.check_delta_light_distance refuses probes
    where it exceeds 1e-4). Far beyond 1 m, where 1/decay is below float32's smallest normal number,
    the right value is its float32 rounding: ``subnormal`` counts those receivers (selection.MAX_DISTANCE
    refuses probes there)."""
    from ..arrays import bad_counts, finite_or_none, mi_dr

    mi, dr = mi_dr()
    p = dict(cell.params)
    att, pos, r = tuple(p["attenuation"]), np.asarray(p["position"], float), float(cell.x)
    d = {"type": p["plugin"], "position": [float(v) for v in pos], "intensity": 1.0}
    if p["plugin"] != "point":
        d["attenuation"] = [float(v) for v in att]
    em = mi.load_dict(d)
    rng = np.random.default_rng(cell.seed)
    dirs = rng.normal(size=(cell.samples, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    recv = (pos + r * dirs).astype(np.float32)  # the receiver as a float32 scene position
    it = dr.zeros(mi.Interaction3f, cell.samples)
    it.p = mi.Point3f(*[mi.Float(np.ascontiguousarray(recv[:, i])) for i in range(3)])
    _, value = em.sample_direction(it, mi.Point2f(0.5, 0.5))
    v = np.asarray(value[0], np.float64)
    a, b, c = att
    # I / decay(r) for I = 1 W/sr ((0, 0, 1): the inverse square), in float64
    def inverse_decay(x):
        dec = a + b * x + c * x * x
        with np.errstate(divide="ignore"):
            return np.where(dec > 0, 1.0 / np.where(dec > 0, dec, 1.0), np.inf)
    actual = inverse_decay(np.linalg.norm(recv.astype(np.float64) - pos.astype(np.float32), axis=1))
    nominal = float(inverse_decay(np.array(r)))
    overflow = actual > F32_MAX  # +inf is the right float32 answer there
    # far side: below float32's smallest normal number the right answer is the value's float32 rounding,
    # subnormal (a few ulps of 2^-149 apart: 1/r^2 then a scale) or 0 below 2^-150
    subnormal = actual < F32_TINY
    right = np.where(overflow, v == np.inf, np.isfinite(v) & (np.abs(v / np.where(overflow, 1.0, actual) - 1.0)
                                                              <= POINT_REL_TOL))
    with np.errstate(invalid="ignore"):  # inf - inf where the value overflows (not subnormal: masked)
        right |= subnormal & (np.abs(v - actual) <= POINT_REL_TOL * actual + 4.0 * F32_SUBNORMAL_ULP)
    finite = np.isfinite(v) & ~overflow & ~subnormal
    rel = np.abs(v[finite] / actual[finite] - 1.0)
    pos_err = np.abs(v[finite] / nominal - 1.0) if math.isfinite(nominal) and finite.any() else np.array([])
    nan, inf, neg = bad_counts(v[~overflow])  # infinities where the value overflows float32 are right
    nan += int(np.isnan(v[overflow]).sum())
    return {"expected": finite_or_none(nominal), "value_median": finite_or_none(np.median(v)),
            "rel_err": finite_or_none(rel.max()) if rel.size else 0.0,
            "rel_tol": POINT_REL_TOL,
            "wrong": int((~right).sum()), "overflow": int(overflow.sum()), "subnormal": int(subnormal.sum()),
            # 0 where float32 holds the value (not where it rounds to 0, far beyond: right there)
            "zero": int(np.sum((v == 0) & (np.minimum(actual, F32_MAX).astype(np.float32) > 0))),
            "position_err": finite_or_none(pos_err.max()) if pos_err.size else None,
            "finite": int(np.isfinite(v).sum()), "receivers": cell.samples, "nan": nan, "inf": inf, "neg": neg}


def _inverse_square_figure(rows: list[dict], symptom: str) -> str:
    """The figure of a point light's "1/r^2 error" or "float32 underflow" rows, in words."""
    if symptom == Symptom.INVERSE_SQUARE:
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
            f"is below 1.2e-38 (r = {span([c['x'] for c in rows], ' m')}): the light returns its float32 "
            f"rounding, subnormal or 0 ({sum(c['zero'] for c in rows)} zeros where float32 holds it)")
