"""A sharp lobe lit by a small disk light in the viewer's mirror direction, rendered by Mitsuba's
``direct`` integrator with emitter sampling, BSDF sampling and both (MIS): x = the disk's radius
(m) at 1 m.

Figures of a cell: as a disk-light cell (:mod:`.area`), against the quadrature of eval over
the disk (its error: the rule with half the nodes, and the float32 floor).
"""

from __future__ import annotations

import math

import numpy as np

from steradian.quadrature import gauss_legendre

from ... import stats
from ..grid import LightCell, cell_seed
from ..knowledge import LOBE_MIS
from ..text import span
from .area import DiskLight, area_scene, estimate_figures

__all__ = ["SharpLobe", "SHARP_LOBES", "LOBE_VIEW_DEG", "LOBE_STRATEGIES"]

#: Sharp lobes of the lobe-light cells (the lobe alone, diffuse_reflectance 0): (label, BSDF dict items).
SHARP_LOBES = (("phong exponent 1000", (("type", "phong"), ("exponent", 1e3), ("diffuse_reflectance", 0.0),
                                        ("specular_reflectance", 1.0))),
               ("cooktorrance ggx alpha 0.01", (("type", "cooktorrance"), ("distribution", "ggx"), ("alpha", 0.01),
                                                ("diffuse_reflectance", 0.0))))

#: The viewer's elevation from the normal in the sharp-lobe cells (degrees; the light in the mirror direction).
LOBE_VIEW_DEG = 45.0
#: (emitter_samples, bsdf_samples) of Mitsuba's direct integrator per strategy; both = MIS (power heuristic).
LOBE_STRATEGIES = {"emitter": (1, 0), "bsdf": (0, 1), "mis": (1, 1)}


class SharpLobe(DiskLight):
    """x = the disk's radius (m) at 1 m; params: bsdf (a BSDF dict's items), technique (LOBE_STRATEGIES)."""

    name = "lobe"
    comparisons = 1  # the bias z-test

    def cells(self, mode: str, seed: int) -> list[LightCell]:
        radii = (0.1, 0.01, 1e-3) if mode == "quick" else (0.3, 0.1, 0.03, 0.01, 3e-3, 1e-3)
        return [LightCell(f"sharp lobe, {tech} sampling: {label}", "lobe", radius,
                          params=(("bsdf", bsdf), ("technique", tech)), seed=cell_seed(seed, 80 + j, k, i))
                for j, (label, bsdf) in enumerate(SHARP_LOBES) for k, tech in enumerate(("emitter", "bsdf", "mis"))
                for i, radius in enumerate(radii)]

    def measure(self, cell: LightCell) -> dict:
        return _measure(cell, stats.FLOAT32_FLOOR)

    def verified(self, results: list[dict]) -> list[list[str]]:
        """A row per sharp lobe whose MIS cells (Mitsuba's direct, emitter and BSDF samples) are all unbiased
        with no fireflies, with what each strategy alone reads at the ends of the radii."""
        rows = []
        lobe = [r for r in results if r.get("light") == self.name]
        for label, _ in SHARP_LOBES:
            mis = [r for r in lobe if r["method"] == f"sharp lobe, mis sampling: {label}"]
            if not mis or any(r.get("flags") for r in mis):
                continue
            big, small = max(c["x"] for c in mis), min(c["x"] for c in mis)

            def variance(tech, x):
                v = [c["rel_variance"] for c in lobe if c["method"] == f"sharp lobe, {tech} sampling: {label}"
                     and c["x"] == x and c.get("rel_variance") is not None]
                return f"{v[0]:.3g}" if v else "no figure"
            rows.append([mis[0]["method"],
                         f"disk radius {span([c['x'] for c in mis], ' m')} at 1 m ({len(mis)} cells)",
                         "none: unbiased, no fireflies",
                         f"max pixel / mean <= {max(c['firefly_ratio'] for c in mis):.3g}, |bias z| <= "
                         f"{max(abs(c['bias_z']) for c in mis):.2g}; relative variance per sample at {big:g} m: MIS "
                         f"{variance('mis', big)}, emitter {variance('emitter', big)}, BSDF {variance('bsdf', big)}; at "
                         f"{small:g} m: MIS {variance('mis', small)}, emitter {variance('emitter', small)}, BSDF "
                         f"{variance('bsdf', small)}", LOBE_MIS.text()])
        return rows

    def figures(self, cells: list[dict]) -> list[tuple]:
        from ..figures import lines

        if not cells:
            return []
        title = "sharp lobes under a small disk light: emitter, BSDF and MIS sampling (Mitsuba's direct)"
        return [("lobe-rel_variance", lines(cells, "rel_variance", "relative variance per sample", title,
                                            "radius (m)"), title)]


def _disk_quadrature(mi, dr, bsdf, wi, centre, radius, radiance, nodes):
    """L_o = L int_disk f(wi, wo) cos(theta_o) cos(theta_l) / d^2 dA at the origin (W m^-2 sr^-1), float64 sums
    of ``eval`` (which returns f cos theta_o) at float32 directions: composite Gauss-Legendre in the disk's
    radius (panels crowded towards the centre, where a lobe narrower than the disk peaks) and azimuth."""
    from ..arrays import channel_mean, surface_interaction, vec3

    c = np.asarray(centre, np.float64)
    n_l = c / np.linalg.norm(c)
    ex = np.cross(n_l, [0.0, 1.0, 0.0])
    ex /= np.linalg.norm(ex)
    ey = np.cross(n_l, ex)
    edges = np.concatenate([[0.0], radius * np.geomspace(1e-4, 1.0, 13)])
    rho, w_rho = (np.concatenate(parts) for parts in zip(*[gauss_legendre(nodes, a, b) for a, b in
                                                          zip(edges[:-1], edges[1:])]))
    phi, w_phi = (np.concatenate(parts) for parts in zip(*[gauss_legendre(nodes, a, a + math.pi / 8)
                                                          for a in np.arange(16) * math.pi / 8]))
    R, P = np.meshgrid(rho, phi, indexing="ij")
    pts = c + R.reshape(-1, 1) * (np.cos(P).reshape(-1, 1) * ex + np.sin(P).reshape(-1, 1) * ey)
    d2 = np.einsum("ij,ij->i", pts, pts)
    wo = pts / np.sqrt(d2)[:, None]
    jac = np.outer(w_rho * rho, w_phi).ravel() * (wo @ n_l) / d2  # d omega = cos(theta_l) dA / d^2
    si = surface_interaction(mi, dr, np.repeat(np.asarray([wi], np.float64), len(wo), axis=0), len(wo))
    f = channel_mean(bsdf.eval(mi.BSDFContext(), si, vec3(mi, wo)))
    return radiance * float(np.sum(f * jac))


def _measure(cell, floor: float, pixels: int = 4096, spp: int = 16) -> dict:
    """A sharp lobe (the cell's ``bsdf``) on the receiver, seen from LOBE_VIEW_DEG, lit by a disk of radius
    x (m) at 1 m in the viewer's mirror direction (radiance 1 / (pi x^2): about 1 W m^-2 at 1 m), by
    Mitsuba's ``direct`` integrator with the cell's strategy (LOBE_STRATEGIES): pixels x spp estimates of
    the radiance at the receiver's centre against the quadrature of eval over the disk (its error: the
    rule with half the nodes, and ``floor`` relative, float32)."""
    from ..arrays import direction, mi_dr

    mi, dr = mi_dr()
    p = dict(cell.params)
    radius = float(cell.x)
    radiance = 1.0 / (math.pi * radius ** 2)  # W m^-2 sr^-1
    wi = direction(LOBE_VIEW_DEG)
    centre = (-wi[0], 0.0, wi[2])  # the mirror direction, 1 m away
    bsdf_dict = dict(p["bsdf"])
    scene = area_scene(mi, radius, 1.0, radiance, bsdf=bsdf_dict, centre=centre)
    em, bs = LOBE_STRATEGIES[p["technique"]]
    integrator = mi.load_dict({"type": "direct", "emitter_samples": em, "bsdf_samples": bs})
    n = pixels * spp
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(cell.seed, n)
    origin = [2.0 * v for v in wi]
    ray = mi.Ray3f(mi.Point3f(*[dr.full(mi.Float, v, n) for v in origin]),
                   mi.Vector3f(*[dr.full(mi.Float, -v, n) for v in wi]))
    est = integrator.sample(scene, sampler, ray)[0]
    e = np.asarray(est[0], np.float64)
    bsdf = mi.load_dict(bsdf_dict)
    q = _disk_quadrature(mi, dr, bsdf, wi, centre, radius, radiance, 8)
    q2 = _disk_quadrature(mi, dr, bsdf, wi, centre, radius, radiance, 4)
    return {**estimate_figures(e, pixels, spp, q, math.hypot(q - q2, floor * q)), "quad_err": abs(q - q2)}
