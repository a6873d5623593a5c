"""A disk area light shrinking to a point (radius 1 m to 1e-7 m at 1 m, irradiance 1 W m^-2 on its
axis), its irradiance on a white Lambertian receiver by emitter or by BSDF sampling.

Figures of a cell: pixels x spp estimates at the receiver's centre, their mean and standard
error, relative variance per sample, max pixel / mean (fireflies), the samples that found the
light, and the bias in standard errors against the closed form (:func:`..analytic.irradiance_disk`).
:class:`DiskLight` is also the base of the sharp-lobe cells (:mod:`.lobe`), judged alike.
"""

from __future__ import annotations

import math

import numpy as np

from ... import analytic, stats
from ..grid import LightCell, cell_seed
from ..knowledge import MIS_DEFAULT
from ..symptoms import Symptom
from ..text import span
from ..tolerances import FIREFLY_RATIO, MIN_HITS
from .base import LightKind

__all__ = ["DiskLight", "area_scene", "estimate_figures"]


class DiskLight(LightKind):
    """x = the disk's radius (m) at 1 m; params: technique (emitter or bsdf sampling)."""

    name = "area"
    comparisons = 1  # the bias z-test

    def cells(self, mode: str, seed: int) -> list[LightCell]:
        radii = (1.0, 0.3, 0.1, 0.03, 0.01, 1e-3, 1e-4, 1e-5, 1e-6) if mode == "quick" else \
            (1.0, 0.5, 0.3, 0.1, 0.05, 0.03, 0.01, 3e-3, 1e-3, 3e-4, 1e-4, 1e-5, 1e-6, 1e-7)
        return [LightCell(f"disk area light, {tech} sampling", "area", radius, params=(("technique", tech),),
                          seed=cell_seed(seed, 70 + k, i, 0))
                for k, tech in enumerate(("emitter", "bsdf")) for i, radius in enumerate(radii)]

    def measure(self, cell: LightCell) -> dict:
        radius = float(cell.x)  # the cell's disk light gives 1 W m^-2 on its axis at height 1 m
        radiance = (radius ** 2 + 1.0) / (math.pi * radius ** 2)
        return _measure(cell, float(analytic.irradiance_disk(radiance, radius, 1.0)), stats.FLOAT32_FLOOR)

    def flags(self, r: dict, bound: float) -> list[Symptom]:
        flags = []
        if r.get("hits", 0) == 0:
            flags.append(Symptom.NO_LIGHT)
        elif r["hits"] < MIN_HITS:
            flags.append(Symptom.FEW_HITS)
        elif r.get("bias_z") is None or abs(r["bias_z"]) > bound:
            flags.append(Symptom.BIASED)
        if r.get("firefly_ratio") is not None and r["firefly_ratio"] > FIREFLY_RATIO:
            flags.append(Symptom.FIREFLIES)
        return flags

    def describe(self, rows: list[dict], symptom: str) -> str | None:
        if symptom == Symptom.FIREFLIES:
            r = max(rows, key=lambda r: r["firefly_ratio"])
            return f"max pixel / mean = {r['firefly_ratio']:.3g}, relative variance {r['rel_variance']:.3g} per " \
                   f"sample at radius {r['x']:g} m ({r['spp']} spp)"
        if symptom in (Symptom.NO_LIGHT, Symptom.FEW_HITS):
            return f"{min(r['hits'] for r in rows)} of {rows[0]['samples']} samples hit the light"
        if symptom == Symptom.BIASED:
            r = max(rows, key=lambda r: abs(r.get("bias_z") or 0))
            return f"bias_z = {r.get('bias_z'):.3g}{self.at(r)}"
        return None

    def regime(self, rows: list[dict]) -> str:
        return f"disk radius {span([r['x'] for r in rows], ' m')} at 1 m"

    def verified(self, results: list[dict]) -> list[list[str]]:
        emitter = [r for r in results if r.get("light") == self.name
                   and dict(r["params"]).get("technique") == "emitter" and not r.get("flags")]
        if not emitter:
            return []
        r = max(emitter, key=lambda r: r["firefly_ratio"] or 0)
        return [[r["method"], f"disk radius {span([c['x'] for c in emitter], ' m')} ({len(emitter)} cells)",
                 "none: unbiased, no fireflies", f"max pixel / mean <= {r['firefly_ratio']:.3g}, relative "
                 f"variance <= {max(c['rel_variance'] for c in emitter):.3g} per sample", MIS_DEFAULT.text()]]

    def figures(self, cells: list[dict]) -> list[tuple]:
        from ..figures import lines

        if not cells:
            return []
        out = []
        for key, ylabel, title in (("firefly_ratio", "max pixel / mean", "disk light shrinking to a point: fireflies"),
                                   ("rel_variance", "relative variance per sample",
                                    "disk light: emitter vs BSDF sampling")):
            out.append((f"area-{key}", lines(cells, key, ylabel, title, "radius (m)"), title))
        return out


def area_scene(mi, radius, height, radiance, bsdf=None, centre=None):
    """A 8 m x 8 m receiver on z = 0 (``bsdf``, default a white Lambertian) under a one-sided disk light of
    ``radius`` facing the origin: at ``height`` on the axis, or at ``centre`` (a point, m)."""
    T = mi.ScalarTransform4f
    if centre is None:
        place = T().translate([0.0, 0.0, height]) @ T().rotate([1.0, 0.0, 0.0], 180.0)
    else:  # look_at turns the disk's normal (+z) towards the origin
        up = [0.0, 1.0, 0.0] if abs(centre[1]) < 0.5 * math.hypot(*centre) else [1.0, 0.0, 0.0]
        place = T().look_at(origin=list(centre), target=[0.0, 0.0, 0.0], up=up)
    return mi.load_dict({
        "type": "scene",
        "floor": {"type": "rectangle", "to_world": T().scale([4.0, 4.0, 1.0]),
                  "bsdf": bsdf or {"type": "diffuse", "reflectance": {"type": "rgb", "value": 1.0}}},
        "lamp": {"type": "disk", "to_world": place @ T().scale([radius, radius, 1.0]),
                 "emitter": {"type": "area", "radiance": {"type": "rgb", "value": radiance}}}})


def estimate_figures(e: np.ndarray, pixels: int, spp: int, exact: float, err: float) -> dict:
    """The figures of ``pixels`` x ``spp`` estimates ``e`` of a value ``exact`` known to ``err`` (absolute):
    mean and its standard error over the pixels, samples that found the light, relative variance per sample,
    max pixel / mean (fireflies) and the bias in combined standard errors."""
    from ..arrays import bad_counts, finite_or_none

    nan, inf, neg = bad_counts(e)
    e = np.where(np.isfinite(e), e, 0.0)
    pix = e.reshape(pixels, spp).mean(axis=1)
    mean = float(pix.mean())
    se = float(pix.std(ddof=1) / math.sqrt(pixels))
    return {"exact": exact, "mean": mean, "stderr": se, "hits": int(np.sum(e > 0)), "samples": e.size, "spp": spp,
            "rel_variance": finite_or_none(e.var() / mean ** 2) if mean > 0 else None,
            "firefly_ratio": finite_or_none(pix.max() / mean) if mean > 0 else None,
            "bias_z": finite_or_none((mean - exact) / math.hypot(se, err)) if math.hypot(se, err) > 0 else None,
            "nan": nan, "inf": inf, "neg": neg}


def _measure(cell, exact: float, floor: float, pixels: int = 4096, spp: int = 16) -> dict:
    """Irradiance under a shrinking disk light (fixed irradiance 1 W/m^2 on its axis) by emitter or
    BSDF sampling at one receiver point: pixels x spp estimates, their relative variance per sample,
    max pixel / mean (fireflies) and the bias against the closed form ``exact`` (W m^-2, from the
    caller), with ``floor`` the relative float32 floor of that comparison."""
    from ..arrays import mi_dr

    mi, dr = mi_dr()
    radius, height = float(cell.x), 1.0
    radiance = (radius ** 2 + height ** 2) / (math.pi * radius ** 2)  # W m^-2 sr^-1
    scene = area_scene(mi, radius, height, radiance)
    n = pixels * spp
    # n copies of one ray that reaches the receiver's centre from the side (below the lamp)
    ray = mi.Ray3f(mi.Point3f(dr.full(mi.Float, 2.0, n), dr.zeros(mi.Float, n), dr.full(mi.Float, 0.5, n)),
                   dr.normalize(mi.Vector3f(-2.0, 0.0, -0.5)))
    si = scene.ray_intersect(ray)
    rng = mi.PCG32(size=n, initstate=cell.seed + 1)
    u1, u2, u3 = rng.next_float32(), rng.next_float32(), rng.next_float32()
    ctx, bsdf = mi.BSDFContext(), si.bsdf()
    if dict(cell.params)["technique"] == "emitter":
        ds, em_val = scene.sample_emitter_direction(si, mi.Point2f(u1, u2), True)
        est = bsdf.eval(ctx, si, si.to_local(ds.d)) * em_val
    else:
        bs, w = bsdf.sample(ctx, si, u3, mi.Point2f(u1, u2))
        si2 = scene.ray_intersect(si.spawn_ray(si.to_world(bs.wo)))
        est = w * si2.emitter(scene).eval(si2)
    e = math.pi * np.asarray(est[0], np.float64)  # L_o = rho E / pi with rho = 1
    return estimate_figures(e, pixels, spp, exact, floor * exact)
