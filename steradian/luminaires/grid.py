"""Illuminance grids: irradiance on a calculation plane, and its lighting statistics.

Public API
----------
- :class:`CalculationPlane`: a parallelogram (origin, two edge vectors, the
  receiving normal) divided into ``nu x nv`` cells; the calculation points are
  the cell centres, half a spacing from the edges, as EN 13201-3:2015 ("Road
  lighting - Calculation of performance", section 7.1) places them.
- :func:`plane_from_vectors` ``(origin, edge_u, edge_v, counts)``: a plane
  from vectors; the normal is edge_u x edge_v (right-hand rule).
- :func:`plane_from_shape` ``(scene, shape_id, counts)``: the rectangle of the
  scene with that id (Mitsuba's ``rectangle``: [-1, 1]^2 at z = 0 mapped by
  its ``to_world``), its normal the shape's.
- :func:`parse_counts` / :func:`parse_vector`: the ``NUxNV`` and ``x,y,z``
  texts of the command line, checked (counts capped by :data:`MAX_COUNT` and
  :data:`MAX_POINTS`: bounded work).
- :func:`grid_statistics` ``(per_pass, weights, exact)``: Emin, Eavg, Emax
  and the uniformity U0 = Emin / Eavg (EN 12464-1:2021 and EN 13201-2:2015
  define U0 so) of the mean field, with standard errors from a
  delete-one-pass jackknife (see the function).
- :func:`measure_grid`: the irradiance probes (:func:`steradian.probes.irradiance_probes`:
  exact for delta lights, a control variate for uniform area lights) at the
  plane's points, pass by pass, and the statistics.

Units: W m^-2 (lx with ``photometric``), as the probes report them.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from .. import area_sampling
from ..errors import MeasureError
from ..measurement import Measurement

__all__ = ["MAX_COUNT", "MAX_POINTS", "CalculationPlane", "luminaire_marks", "world_axes", "value_decimals", "GridMeasurement", "GridStatistics", "grid_statistics",
           "measure_grid", "parse_counts", "parse_vector", "plane_from_shape", "plane_from_vectors"]

#: Most calculation points along one edge of a grid (bounded work: each point is a probe).
MAX_COUNT = 256
#: Most calculation points of one grid.
MAX_POINTS = 65536


@dataclass
class CalculationPlane:
    """``nu x nv`` cells on the parallelogram origin + s edge_u + t edge_v, s, t in [0, 1] (m)."""

    origin: np.ndarray
    edge_u: np.ndarray
    edge_v: np.ndarray
    normal: np.ndarray  # unit, the side that receives
    nu: int
    nv: int
    name: str = "plane"

    @property
    def size(self) -> tuple[float, float]:
        """Edge lengths (m)."""
        return float(np.linalg.norm(self.edge_u)), float(np.linalg.norm(self.edge_v))

    def coordinates(self) -> tuple[np.ndarray, np.ndarray]:
        """The points' distances along edge_u (nu,) and edge_v (nv,) from the origin (m)."""
        lu, lv = self.size
        return (np.arange(self.nu) + 0.5) * lu / self.nu, (np.arange(self.nv) + 0.5) * lv / self.nv

    def points(self) -> tuple[np.ndarray, np.ndarray]:
        """Positions and normals (nv * nu, 3): row j (along edge_v) after row j - 1, u fastest."""
        s = (np.arange(self.nu) + 0.5) / self.nu
        t = (np.arange(self.nv) + 0.5) / self.nv
        T, S = np.meshgrid(t, s, indexing="ij")
        P = self.origin + S.reshape(-1, 1) * self.edge_u + T.reshape(-1, 1) * self.edge_v
        return P, np.tile(self.normal, (P.shape[0], 1))

    def describe(self) -> dict:
        """The plane as header fields (JSON)."""
        return {"grid_name": self.name, "grid_origin": self.origin.tolist(), "grid_edge_u": self.edge_u.tolist(),
                "grid_edge_v": self.edge_v.tolist(), "grid_normal": self.normal.tolist(),
                "grid_counts": [self.nu, self.nv]}


def parse_counts(text: str, option: str = "--grid") -> tuple[int, int]:
    """``"NUxNV"`` -> (nu, nv), each in [1, MAX_COUNT], nu nv <= MAX_POINTS."""
    m = re.fullmatch(r"\s*(\d{1,9})\s*[xX]\s*(\d{1,9})\s*", str(text))
    if not m:
        raise MeasureError(f"{option} counts {text!r}: must be NUxNV, e.g. 20x10 (each in [1, {MAX_COUNT}])")
    nu, nv = int(m.group(1)), int(m.group(2))
    if not (1 <= nu <= MAX_COUNT and 1 <= nv <= MAX_COUNT):
        raise MeasureError(f"{option} counts {nu}x{nv}: each must be in [1, {MAX_COUNT}]")
    if nu * nv > MAX_POINTS:
        raise MeasureError(f"{option} counts {nu}x{nv}: at most {MAX_POINTS} points in all")
    return nu, nv


def parse_vector(text: str, what: str, option: str = "--grid") -> np.ndarray:
    """``"x,y,z"`` -> a finite float64 (3,) vector."""
    parts = str(text).split(",")
    try:
        v = np.array([float(p) for p in parts], dtype=np.float64)
    except ValueError:
        v = np.array([])
    if v.shape != (3,) or not np.isfinite(v).all() or (np.abs(v) > 1e12).any():
        raise MeasureError(f"{option} {what} {text!r}: must be three finite numbers x,y,z (|x| <= 1e12 m)")
    return v


def _plane(origin, edge_u, edge_v, normal, counts, name: str, option: str) -> CalculationPlane:
    lu, lv = np.linalg.norm(edge_u), np.linalg.norm(edge_v)
    cross = np.cross(edge_u, edge_v)
    # Edges shorter than float32 can resolve, or (nearly) parallel ones, span no area.
    if min(lu, lv) < 1e-6 or np.linalg.norm(cross) < 1e-6 * lu * lv:
        raise MeasureError(f"{option}: the edges {edge_u.tolist()} and {edge_v.tolist()} span no area "
                           "(each at least 1e-6 m long, not parallel)")
    n = np.asarray(normal, np.float64)
    return CalculationPlane(np.asarray(origin, np.float64), np.asarray(edge_u, np.float64),
                            np.asarray(edge_v, np.float64), n / np.linalg.norm(n), counts[0], counts[1], name)


def plane_from_vectors(origin, edge_u, edge_v, counts, option: str = "--grid") -> CalculationPlane:
    """A plane from an origin and two edges (m); the normal edge_u x edge_v (swap the edges to turn it)."""
    e_u, e_v = np.asarray(edge_u, np.float64), np.asarray(edge_v, np.float64)
    return _plane(origin, e_u, e_v, np.cross(e_u, e_v), counts, "plane", option)


def plane_from_shape(scene, shape_id: str, counts, option: str = "--grid") -> CalculationPlane:
    """The scene's rectangle ``shape_id`` as a plane: local [-1, 1]^2 mapped by its ``to_world``.

    The normal is the shape's: to_world^-T (0, 0, 1), as Mitsuba's ``rectangle`` computes it.
    """
    import mitsuba as mi

    from ..selection import find_shape

    shape = find_shape(scene, shape_id)
    kind = shape.class_name()
    if kind != "Rectangle":
        raise MeasureError(f"{option} {shape_id}: the shape is a {kind}; a calculation grid needs a rectangle "
                           "(or give ORIGIN EDGE_U EDGE_V NUxNV)")
    M = np.array(mi.traverse(shape)["to_world"].matrix, dtype=np.float64).reshape(4, 4)
    origin = M[:3, :3] @ np.array([-1.0, -1.0, 0.0]) + M[:3, 3]
    # to_world^-T (0, 0, 1) is (M e_x) x (M e_y) / det M (the cofactor column), which needs no inverse:
    # a rectangle scaled to zero along any axis is then refused by _plane in one line, not by LinAlgError.
    det = float(np.linalg.det(M[:3, :3]))
    normal = np.cross(M[:3, 0], M[:3, 1]) * (-1.0 if det < 0 else 1.0)
    return _plane(origin, 2.0 * M[:3, 0], 2.0 * M[:3, 1], normal, counts, shape_id, option)


@dataclass
class GridStatistics:
    """Emin, Eavg, Emax, U0 = Emin / Eavg and Ud = Emin / Emax of a grid and their standard errors
    (0 when exact, NaN with one pass). Ud = Emin / Emax is the illuminance diversity (SLL Code
    for Lighting, CIBSE 2012 [SLL]; g2 of DIN 5035 and of DIALux's reports)."""

    e_min: float
    e_avg: float
    e_max: float
    u0: float
    e_min_stderr: float
    e_avg_stderr: float
    e_max_stderr: float
    u0_stderr: float
    method: str
    ud: float = math.nan
    ud_stderr: float = math.nan

    def as_dict(self) -> dict:
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in self.__dict__.items()}


#: How :func:`grid_statistics` gets its standard errors (stated in every output).
JACKKNIFE_NOTE = ("standard errors: delete-one-pass jackknife of each statistic of the mean field (Efron 1982, "
                  "'The Jackknife, the Bootstrap and Other Resampling Plans', SIAM, ch. 2), which propagates the "
                  "errors of Emin and Eavg into U0 with their covariance; Emin (Emax) of a noisy field is biased "
                  "low (high) by up to about the points' standard error where several points are near it")


def _stats(field_values: np.ndarray) -> np.ndarray:
    e_min, e_avg, e_max = field_values.min(), field_values.mean(), field_values.max()
    return np.array([e_min, e_avg, e_max, e_min / e_avg if e_avg > 0 else np.nan,
                     e_min / e_max if e_max > 0 else np.nan])


def grid_statistics(per_pass, weights=None, exact: bool = False, unseen=None) -> GridStatistics:
    """Statistics of the weighted mean over passes of ``per_pass`` (K, N) (one scalar per point).

    ``unseen`` (N,): per point, a bound on its error where its passes agree exactly (no shadow ray
    blocked: :func:`steradian.area_sampling.unseen_floor`), 0 elsewhere. A statistic whose jackknife
    error is exactly 0 then states the bound those give it instead: Emin and Emax move by at most
    the largest point bound, Eavg by at most their mean; U0 and Ud by the sum of their two relative
    bounds (to first order).

    Standard errors (K >= 2): the delete-one-pass jackknife, var = (K - 1) / K sum_k (theta_(k) -
    theta_(.))^2 with theta_(k) the statistic of the mean of the other passes [Efron 1982]. For
    Eavg (linear) it is the standard error of the mean over passes exactly; for U0 it is the
    first-order propagation of the errors with their covariance. Exact fields: 0; one pass: NaN.
    """
    X = np.asarray(per_pass, dtype=np.float64)
    if X.ndim != 2 or X.shape[0] < 1 or X.shape[1] < 1:
        raise ValueError(f"per_pass must be (passes, points), got {X.shape}")
    K = X.shape[0]
    w = np.ones(K) if weights is None else np.asarray(weights, dtype=np.float64)
    theta = _stats((w[:, None] * X).sum(axis=0) / w.sum())
    if exact:
        err, method = np.zeros(5), "exact (delta lights, no interreflections): no Monte Carlo error, float32 rounding only"
    elif K < 2:
        err, method = np.full(5, np.nan), "one pass: no standard error"
    else:
        loo = np.array([_stats((np.delete(w, k)[:, None] * np.delete(X, k, axis=0)).sum(axis=0)
                               / np.delete(w, k).sum()) for k in range(K)])
        err = np.sqrt((K - 1) / K * ((loo - loo.mean(axis=0)) ** 2).sum(axis=0))
        method = JACKKNIFE_NOTE
        b = np.zeros(X.shape[1]) if unseen is None else np.abs(np.asarray(unseen, np.float64))
        if (err == 0).any() and b.any():
            e_min, e_avg, e_max = (abs(float(v)) for v in theta[:3])
            with np.errstate(divide="ignore", invalid="ignore"):
                rel = np.array([b.max() / e_min, b.mean() / e_avg, b.max() / e_max])
            bounds = np.array([b.max(), b.mean(), b.max(), abs(theta[3]) * (rel[0] + rel[1]),
                               abs(theta[4]) * (rel[0] + rel[2])])
            err = np.where(err == 0, np.where(np.isfinite(bounds), bounds, np.nan), err)
            method += ("; where the passes agree exactly (no shadow ray blocked), the bound on an occluder "
                       "every ray missed instead (steradian.area_sampling.unseen_floor)")
    t, e = [float(v) for v in theta], [float(v) for v in err]
    return GridStatistics(*t[:4], *e[:4], method, ud=t[4], ud_stderr=e[4])


@dataclass
class GridMeasurement:
    """What :func:`measure_grid` returns: the probes' result on the grid's points (row-major, u fastest),
    the scalar field the statistics are of ((nv, nu), with its label), and the statistics."""

    plane: CalculationPlane
    probes: Measurement
    field: np.ndarray
    field_stderr: np.ndarray
    field_label: str
    stats: GridStatistics
    notes: list[str] = field(default_factory=list)


def _scalar(values: np.ndarray) -> np.ndarray:
    """One figure per point: the only channel, or the mean of R, G, B (a white light's irradiance)."""
    return values[:, 0] if values.shape[1] == 1 else values.mean(axis=1)


def measure_grid(scene, plane: CalculationPlane, spp: int = 64, passes: int = 4, seed: int = 0,
                 interreflections: int = 0, photometric: bool = False, progress: bool = False,
                 light_sampling: str = "control_variate", sampler_type: str = "auto",
                 run_calls=None) -> GridMeasurement:
    """Irradiance (lx with ``photometric``) at the plane's points, ``passes`` independent passes of
    :func:`steradian.probes.irradiance_probes` (seeds :func:`steradian.render.pass_seed`; one call when
    the probes are exact; ``light_sampling`` and ``sampler_type`` as there), and
    :func:`grid_statistics` of the scalar field (the only channel, or the mean of R, G, B).

    ``run_calls(function, args, calls) -> [function(scene, *args, **kw) for kw in calls]`` runs the
    passes' probe calls elsewhere (``--scheduler``: all at once on a Dask cluster,
    :func:`steradian.distributed.measure.measure_calls_on`); it may return fewer (an interrupted run:
    the passes that finished). Default: here, one after the other."""
    from ..probes import irradiance_probes
    from ..render import pass_seed, split_spp

    P, N = plane.points()
    calls = [dict(spp=n, passes=1, seed=pass_seed(seed, i), interreflections=interreflections,
                  photometric=photometric, progress=progress, light_sampling=light_sampling, sampler_type=sampler_type)
             for i, n in enumerate(split_spp(spp, passes))]
    if run_calls is not None:
        runs = run_calls(irradiance_probes, (P, N), calls)
    else:
        runs = []
        for kw in calls:
            r = irradiance_probes(scene, P, N, **kw)
            runs.append(r)
            if r.exact:
                break
    first = runs[0]
    per_pass = np.stack([r.value for r in runs])  # (K, N, C)
    w = np.array([r.spp for r in runs], dtype=np.float64)
    mean = (w[:, None, None] * per_pass).sum(axis=0) / w.sum()
    K = len(runs)
    if first.exact:
        stderr = np.zeros_like(mean)
    elif K >= 2:  # as steradian.render.Accumulator: the unweighted spread over passes
        stderr = per_pass.std(axis=0, ddof=1) / math.sqrt(K)
    else:
        stderr = np.full_like(mean, np.nan)
    probes = Measurement(value=mean, stderr=stderr, channels=first.channels, quantity=first.quantity,
                         units=first.units, spp=int(w.sum()), passes=K, seed=seed,
                         seconds=sum(r.seconds for r in runs), exact=first.exact, method=first.method,
                         notes=first.notes)
    scal = np.stack([_scalar(v) for v in per_pass])  # (K, N)
    scal_mean = (w[:, None] * scal).sum(axis=0) / w.sum()
    scal_err = (np.zeros_like(scal_mean) if first.exact else scal.std(axis=0, ddof=1) / math.sqrt(K) if K >= 2
                else np.full_like(scal_mean, np.nan))
    label = (first.quantity if mean.shape[1] == 1
             else f"{first.quantity}, mean of the {', '.join(first.channels)} channels")
    unseen, notes = np.zeros(scal_mean.shape), list(first.notes)
    if not first.exact and K >= 2:  # passes that agree exactly: the bound on an occluder no ray met, not 0
        rays = int(w.sum())
        stderr, bound, said = area_sampling.unseen_floor(scene, P, N, mean, stderr, rays, light_sampling)
        unseen = np.abs(scal_mean) * bound
        scal_err = np.where(scal_err == 0, unseen, scal_err)
        probes.stderr = stderr
        probes.notes = notes = notes + said
    stats = grid_statistics(scal, w, first.exact, unseen)
    if stats.e_min < 0:  # the control variate (exact light minus the sampled blocked part) can undershoot 0
        notes.append(f"warning: Emin = {stats.e_min:.3g} {first.units} < 0 (and so U0): a Monte Carlo estimate in "
                     "a shadow (the area-light control variate subtracts the sampled blocked part), to be read "
                     "against its standard error; more --spp narrows it")
    return GridMeasurement(plane, probes, scal_mean.reshape(plane.nv, plane.nu),
                           scal_err.reshape(plane.nv, plane.nu), label, stats, notes)


# --- what the grid page draws: world axes, the luminaires, the numbers' digits -----------------

_AXES = "xyz"


def world_axes(plane: CalculationPlane) -> list[tuple]:
    """Per edge (u, then v): ``(coordinates, flip, label, axis)``: where the edge runs along world
    axis ``axis`` the points' world coordinates on it (``flip``: the edge runs towards -axis, so
    the field's order reverses to keep the coordinates increasing) and the axis' name; else the
    distance along the edge from the origin (``axis`` None)."""
    out = []
    for coord, edge, name in zip(plane.coordinates(), (plane.edge_u, plane.edge_v), "uv"):
        k = int(np.argmax(np.abs(edge)))
        if np.abs(edge).max() >= (1 - 1e-9) * np.linalg.norm(edge):
            sign = 1.0 if edge[k] > 0 else -1.0
            world = plane.origin[k] + sign * coord
            out.append((world[::-1] if sign < 0 else world, sign < 0, f"{_AXES[k]} (m, world)", k))
        else:
            out.append((coord, False, f"along edge {name} (m) from {np.round(plane.origin, 4).tolist()}", None))
    return out


def _emitter_position(e):
    shape = e.get_shape()
    if shape is not None:
        b = shape.bbox()
        return np.array([0.5 * (float(b.min[i]) + float(b.max[i])) for i in range(3)])
    return np.array(e.world_transform().matrix, np.float64).reshape(4, 4)[:3, 3]


def luminaire_marks(scene, plane: CalculationPlane) -> list[dict]:
    """Each positioned emitter of ``scene`` (delta lights, area lights' shape centres; no environment
    or directional light): its id, world position, mounting height above the plane (m along the
    plane's normal) and its foot point on the plane in the coordinates of :func:`world_axes`."""
    ua, va = plane.edge_u / np.linalg.norm(plane.edge_u), plane.edge_v / np.linalg.norm(plane.edge_v)
    axes = world_axes(plane)
    out = []
    for e in scene.emitters():
        if any(k in e.class_name() for k in ("Envmap", "Directional", "Constant")):
            continue
        p = _emitter_position(e)
        if not np.all(np.isfinite(p)):
            continue
        d = p - plane.origin
        h = float(d @ plane.normal)
        # the foot point's distances along the edges (which need not be orthogonal)
        a, b = np.linalg.lstsq(np.stack([ua, va], axis=1), d - h * plane.normal, rcond=None)[0]
        xy = [float(p[ax[3]]) if ax[3] is not None else float(t) for ax, t in zip(axes, (a, b))]
        lu, lv = plane.size
        out.append({"id": e.id() or e.class_name(), "position": [float(v) for v in p], "height_m": h,
                    "x": xy[0], "y": xy[1], "inside": bool(-1e-9 <= a <= lu + 1e-9 and -1e-9 <= b <= lv + 1e-9)})
    return out


def value_decimals(values) -> int:
    """Decimals that give the largest of ``values`` four significant figures, used for every value
    of one table (so Emin, Eavg, Emax and the value chart share them)."""
    top = float(np.nanmax(np.abs(values))) if np.size(values) else 0.0
    if not (top > 0 and math.isfinite(top)):
        return 2
    return int(max(0, 3 - math.floor(math.log10(top))))
