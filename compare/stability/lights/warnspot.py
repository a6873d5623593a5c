"""Warn's spot light (D. R. Warn, "Lighting controls for synthetic images", SIGGRAPH 1983): the
``warnspot`` plugin over exponent x cutoff.

Figures of a cell: its flux three ways (``flux()``, a quadrature of its intensity, the mean
light-tracer weight) against Warn's closed form; the chi-square p of ``sample_ray`` against
I(theta) / Phi; the rays sent where the light's own intensity is 0 (``outside_cone``).
Units: flux in W for I0 = 1 W/sr, angles in degrees.
"""

from __future__ import annotations

import math

import numpy as np

from ... import analytic
from ..grid import LightCell, SAMPLES, cell_seed
from ..knowledge import WARN_CLAMP, WARN_NARROW_CONE
from ..symptoms import Symptom, chi2_failed
from ..text import span
from ..tolerances import F32_TINY, FLUX_LT_TOL, NARROW_CONE_DEG, flux_eval_tol, flux_tol
from .base import LightKind

__all__ = ["WarnSpot", "warn_flux"]

_FLUX_CHECKS = (("flux", Symptom.FLUX), ("flux_eval", Symptom.FLUX_EVAL), ("flux_lt", Symptom.FLUX_LIGHT_TRACER))


def warn_flux(exponent: float, cutoff_deg: float) -> float:
    """Phi / I0 = 2 pi (1 - c^(s+1)) / (s+1), c = cos(theta_c), with c = max(cos, 0) for s > 0
    (Warn 1983: the cos^s lobe lives on the front hemisphere). Units: sr (W per W/sr)."""
    if exponent > 0:
        return float(analytic.flux_warnspot(1.0, exponent, math.radians(min(cutoff_deg, 90.0))))
    return float(analytic.flux_warnspot(1.0, 0.0, math.radians(cutoff_deg)))


class WarnSpot(LightKind):
    """x = exponent s, y = cutoff angle (degrees)."""

    name = "warnspot"

    def cells(self, mode: str, seed: int) -> list[LightCell]:
        exps = (0.0, 1.0, 10.0, 100.0, 1e3, 1e4) if mode == "quick" else (0.0, 0.5, 1.0, 3.0, 10.0, 30.0, 100.0,
                                                                           300.0, 1e3, 3e3, 1e4)
        cuts = (0.01, 0.1, 1.0, 10.0, 45.0, 89.0, 90.0, 91.0, 120.0, 180.0)
        return [LightCell("warnspot", "warnspot", s, c, seed=cell_seed(seed, 50, i, j),
                          samples=SAMPLES[mode]["chi2_samples"])
                for i, s in enumerate(exps) for j, c in enumerate(cuts)]

    def measure(self, cell: LightCell) -> dict:
        return _measure(cell, warn_flux(float(cell.x), float(cell.y)))

    def flags(self, r: dict, bound: float) -> list[Symptom]:
        flags = [Symptom.CHI2] if chi2_failed(r) else []
        for key, name in _FLUX_CHECKS:
            err, tol = r.get(key + "_rel_err"), r.get(key + "_tol")
            if err is None or abs(err) > tol:
                flags.append(name)
        if r.get("outside_cone", 0) > 0:
            flags.append(Symptom.RAYS_WHERE_ZERO)
        return flags

    def describe(self, rows: list[dict], symptom: str) -> str | None:
        if symptom == Symptom.RAYS_WHERE_ZERO:
            return f"{sum(r['outside_cone'] for r in rows)} of {sum(r['rays'] for r in rows)} rays"
        key = {name: k + "_rel_err" for k, name in _FLUX_CHECKS}.get(symptom)
        if key:
            r = max(rows, key=lambda r: abs(r.get(key) or 0))
            return f"{key} = {r.get(key):.3g}{self.at(r)}"
        return None

    def at(self, r: dict) -> str:
        return f" at exponent {r['x']:g}, cutoff {r['y']:g} deg"

    def regime(self, rows: list[dict]) -> str:
        return f"exponent {span([r['x'] for r in rows])}, cutoff {span([r['y'] for r in rows], ' deg')}"

    def regime_class(self, r: dict) -> str:
        return "narrow cone" if r["y"] <= NARROW_CONE_DEG else ""

    def verified(self, results: list[dict]) -> list[list[str]]:
        rows = []
        flux_flags = {name for _, name in _FLUX_CHECKS}
        past = [r for r in results if r.get("light") == self.name and r["x"] > 0 and r["y"] > 90 and
                not flux_flags & set(r.get("flags", []))]
        if past:
            worst = max(max(abs(r["flux_rel_err"]), abs(r["flux_eval_rel_err"]), abs(r["flux_lt_rel_err"] or 0))
                        for r in past)
            rows.append(["warnspot", f"exponent {span([r['x'] for r in past])}, cutoff "
                         f"{span([r['y'] for r in past], ' deg')} ({len(past)} cells)",
                         "none: flux matches Warn's closed form with max(cos theta_c, 0)",
                         f"max |flux / closed form - 1| = {worst:.2g} (flux(), eval quadrature, light tracer)",
                         WARN_CLAMP.text()])
        narrow = [r for r in results if r.get("light") == self.name and r["y"] <= NARROW_CONE_DEG]
        good = [r for r in narrow if Symptom.RAYS_WHERE_ZERO not in r.get("flags", []) and
                (Symptom.CHI2 not in r.get("flags", []) or r.get("chi2_cause") == "chance")]
        if good:
            chance = sum(1 for r in good if r.get("chi2_cause") == "chance")
            rows.append(["warnspot", f"exponent {span([r['x'] for r in good])}, cutoff "
                         f"{span([r['y'] for r in good], ' deg')} ({len(good)} of {len(narrow)} cells)",
                         "none: chi-square passes, no ray outside the cone",
                         f"min p = {min(r['chi2_p'] for r in good):.2g}" + (f" ({chance} not reproduced by a fresh "
                         "run)" if chance else "") + f"; {sum(r['outside_cone'] for r in good)} of "
                         f"{sum(r['rays'] for r in good)} rays where I = 0", WARN_NARROW_CONE.text()])
        return rows

    def figures(self, cells: list[dict]) -> list[tuple]:
        if not cells:
            return []
        return [("warnspot", _figure(cells), "Warn spot: chi-square, flux and rays sent where the light's intensity "
                 "is 0")]


def _intensity_at(mi, dr, emitter, dirs):
    """I(d) in W/sr of a light at the origin: its sample_direction seen from receivers at unit distance."""
    it = dr.zeros(mi.Interaction3f, dr.width(dirs))
    it.p = mi.Point3f(dirs.x, dirs.y, dirs.z)
    ds, value = emitter.sample_direction(it, mi.Point2f(0.5, 0.5))
    return value[0] * ds.dist * ds.dist


def _lobe64(d, s: float) -> np.ndarray:
    """Warn's cos^s(theta) in float64 for directions ``d`` of a spot on +z (1 for s = 0)."""
    z = np.maximum(np.asarray(d.z, np.float64), 0.0)
    return np.ones_like(z) if s == 0 else z ** s


def _measure(cell, closed: float) -> dict:
    """Flux of a Warn spot three ways (flux(), quadrature of its intensity, light-tracer weights)
    against Warn's closed form; chi-square of sample_ray against I(theta)/Phi; rays sent where
    the light's own intensity is 0. ``closed``: Warn's closed form of Phi / I0 (sr), from the caller."""
    from ..arrays import bad_counts, finite_or_none, mi_dr, vec3
    from ..harness import run_chi2
    from ..warp import QUAD_NODES, QUAD_PANELS, Grid, quadrature_nodes

    mi, dr = mi_dr()
    s, cut = float(cell.x), float(cell.y)
    try:
        em = mi.load_dict({"type": "warnspot", "exponent": s, "cutoff_angle": cut, "intensity": 1.0})
    except Exception as e:
        return {"refused": str(e).strip().splitlines()[-1][:300]}
    theta_eff = math.radians(min(cut, 90.0) if s > 0 else cut)
    u_split = 2.0 if theta_eff >= math.pi else 2.0 * math.sin(0.5 * theta_eff) ** 2
    grid = Grid.about(((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)), 0.0, 1.0 / math.sqrt(max(s, 1.0)),
                      u_split)

    def flux_by_quadrature(panels):
        dirs, weights = quadrature_nodes(grid, panels, QUAD_NODES, upper_only=False)
        i = np.asarray(_intensity_at(mi, dr, em, vec3(mi, dirs)), np.float64)
        return float(np.sum(i * weights)), i

    q, i_nodes = flux_by_quadrature(QUAD_PANELS)
    q2, _ = flux_by_quadrature(QUAD_PANELS // 2)
    n = cell.samples
    rng = mi.PCG32(size=n, initstate=cell.seed + 1)
    u = [rng.next_float32() for _ in range(5)]
    ray, w = em.sample_ray(0.0, u[0], mi.Point2f(u[1], u[2]), mi.Point2f(u[3], u[4]))
    w = np.asarray(w[0], np.float64)
    i_rays = np.asarray(_intensity_at(mi, dr, em, ray.d), np.float64)

    def sample_func(x):
        r, wt = em.sample_ray(0.0, x[0], mi.Point2f(x[1], x[2]), mi.Point2f(x[1], x[2]))
        return r.d, dr.select(wt[0] != 0.0, 1.0, 0.0)

    def pdf_func(d):
        return _intensity_at(mi, dr, em, d) * (1.0 / closed)

    out = run_chi2(grid, sample_func, pdf_func, n, cell.seed)
    if not out["chi2_ok"]:  # a fresh run, twice the samples: a false alarm of the 1 % level, or a repeat
        again = run_chi2(grid, sample_func, pdf_func, 2 * n, cell.seed + 1)
        out.update({"retest_p": again["chi2_p"], "chi2_cause": "chance" if again["chi2_ok"] else "repeats"})
    nan, inf, neg = bad_counts(w, i_rays, i_nodes)
    flux_plugin = float(np.asarray(em.flux(), np.float64).ravel()[0])
    out.update({"flux_closed": closed, "flux_plugin": flux_plugin, "flux_rel_err": flux_plugin / closed - 1.0,
                "flux_tol": flux_tol(u_split),
                "flux_eval": q, "flux_eval_rel_err": q / closed - 1.0,
                "flux_eval_tol": flux_eval_tol(s, q, q2, closed),
                "flux_lt": finite_or_none(w.mean()), "flux_lt_rel_err": finite_or_none(w.mean() / closed - 1.0),
                "flux_lt_tol": FLUX_LT_TOL,
                # rays the light's own intensity reads as 0 where Warn's lobe (float64, the ray's own
                # direction) is not below float32's smallest normal number: cos^s may underflow at the
                # horizon, which is the lobe's own zero, not a ray outside the cone
                "outside_cone": int(np.sum((i_rays <= 0.0) & (_lobe64(ray.d, s) >= F32_TINY))), "rays": n,
                "nan": nan, "inf": inf, "neg": neg})
    return out


def _figure(cells: list[dict]):
    """Heat maps over (exponent x cutoff): chi-square, the quadrature's flux error, rays where I = 0."""
    from ... import charts
    from ..figures import heat

    xs, ys = sorted({r["x"] for r in cells}), sorted({r["y"] for r in cells})
    grid = {(r["x"], r["y"]): r for r in cells}
    panels = [("chi2_p", "chi-square log10 p (fails below -2)", lambda v: math.log10(max(v, 1e-12)), "viridis",
               Symptom.CHI2, (-12, 0)),
              ("flux_eval_rel_err", "log10 |eval'd flux / closed form - 1|", lambda v: math.log10(max(abs(v), 1e-12)),
               "magma", Symptom.FLUX_EVAL, (-12, 0)),
              ("outside_cone", "rays where I = 0", lambda v: v, "Reds", Symptom.RAYS_WHERE_ZERO, (0, None))]
    fig, axes = charts.plt.subplots(1, 3, figsize=(11, 3.2))
    for ax, (key, title, fn, cmap, flag, limits) in zip(axes, panels):
        values = [[fn(grid[(x, y)][key]) if grid.get((x, y), {}).get(key) is not None else float("nan")
                   for y in ys] for x in xs]
        marks = [(i, j) for i, x in enumerate(xs) for j, y in enumerate(ys) if flag in grid.get((x, y), {}).get(
            "flags", ())]
        heat(ax, xs, ys, values, marks, title, cmap, "cutoff (deg)", "exponent s", limits)
    fig.suptitle("warnspot: Warn (1983) flux and sampling  (x: failing cell)", fontsize=10)
    fig.tight_layout()
    return fig
