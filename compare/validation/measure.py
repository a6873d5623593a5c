"""Measuring a validation case: what each ``measure`` of a case file renders or probes.

- ``irradiance``: irradiance probes (:func:`steradian.probes.irradiance_probes`)
  at each check's ``position``/``normal`` (W m^-2).
- ``pixels``: the mean of the rendered image of sensor 0 over each check's
  pixel ``window`` [x0, y0, x1, y1] (end exclusive; default the whole
  image), over all channels (W m^-2 sr^-1).
- ``solid_angle``: every sensor must be a 90-degree square perspective
  camera (together a cube map); sum over sensors and pixels of
  value * pixel solid angle / ``source_radiance`` (sr).
- ``flux_box``: irradiance probes at Gauss-Legendre nodes on the six inner
  faces of ``box`` [[x0, y0, z0], [x1, y1, z1]], weighted by the nodes'
  areas and summed (W).

Each pixel/solid-angle measurement runs :func:`steradian.render.render_passes`
with K passes; the standard error has K - 1 degrees of freedom. Irradiance
under delta lights is exact (standard error 0). The measuring library
(``steradian.probes``) is reached through :func:`_probes` and
:func:`probes_available` alone; rendering through :mod:`steradian.render`.

The model (``validate --variant auto``, ``--depth``, ``--target-error``; :class:`ModelAsk`):
the variant is chosen by :func:`steradian.model.load_in_variant` (the plan's rule) before the
case's scene is loaded in it; the path depth of a rendered case by
:func:`steradian.model.render_depth`; a target relative standard error by the two-stage design
of :func:`steradian.targeting.run_to_target` (a pilot, then a fresh run whose passes alone give
the value and its standard error). What was chosen and why is the measurement's ``model``.

Public API: :data:`MEASURERS`, :func:`measure`, :func:`box_nodes`,
:func:`pixel_solid_angles`, :func:`probes_available`, :func:`skip_reason`,
:class:`CaseMeasurement`, :class:`ModelAsk`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from steradian.targeting import DEFAULT_MAX_SECONDS, DEFAULT_MAX_SPP

from .. import analytic
from .cases import Case, ValidationError

__all__ = ["CaseMeasurement", "MEASURERS", "ModelAsk", "SPECTRAL_CHANNELS", "box_nodes", "measure", "pixel_solid_angles", "probes_available",
           "skip_reason"]


@dataclass
class CaseMeasurement:
    """One validation case measured: a value per check (not :class:`steradian.measurement.Measurement`,
    the core's one measured figure with its units and channels)."""

    values: np.ndarray      # per check
    stderr: np.ndarray      # per check
    dof: float | None       # degrees of freedom of the standard error (None: exact or normal)
    spp: int
    passes: int
    seconds: float
    images: list = field(default_factory=list)   # preview arrays (pixel measures)
    per_pass: list = field(default_factory=list)  # per-pass check values (pixel measures)
    pass_seconds: list = field(default_factory=list)  # wall seconds of each pass (pixel measures)
    variant: str = ""  # the Mitsuba variant the case ran in
    model: dict = field(default_factory=dict)  # ModelChoice.header(): decisions (what, why, source), warnings
    target: dict | None = None  # TargetResult.header() (--target-error), or why the target does not apply
    target_message: str = ""  # TargetResult.message(), one line


#: What a check's value is in a spectral variant (the measurers average the output channels).
SPECTRAL_CHANNELS = ("the mean of the film's linear sRGB channels of the per-nm spectral density (units per nm): "
                     "a grey rgb input reads as its own value times spectral.film_colour_factor, so a grey case's "
                     "analytic value is compared per nm; a case with spectral data needs expectations stated for "
                     "that film colour")


@dataclass(frozen=True)
class ModelAsk:
    """What ``validate`` was asked for: ``variant`` None (the active variant), "auto" (the plan's) or a
    name; ``depth`` None (the case's integrator as written), "auto" (the plan's) or a path max_depth;
    ``target_error`` None (the case's spp and passes) or a relative standard error, with its caps."""

    variant: str | None = None
    depth: str | int | None = None
    target_error: float | None = None
    max_spp: int = DEFAULT_MAX_SPP
    max_seconds: float = DEFAULT_MAX_SECONDS

    def plan_target(self) -> float:
        """The bound on the light a planned depth leaves out: the smaller of --target-error and the
        plan's default (1e-3): the analytic value is the unbounded one, so the truncation must stay
        below a case's tolerance whatever error the samples are sized for."""
        from steradian.planning import DEFAULT_TARGET_ERROR

        return DEFAULT_TARGET_ERROR if self.target_error is None else min(self.target_error, DEFAULT_TARGET_ERROR)


#: (res, res) solid angle of each pixel of a 90-degree square perspective camera (sr).
pixel_solid_angles = analytic.solid_angle_cube_face_pixels


# --- the measuring library: its only call sites -------------------------------------------------

def probes_available() -> bool:
    """Whether the irradiance probes (``steradian.probes``) can be imported here."""
    try:
        from steradian import probes  # noqa: F401
    except ImportError:
        return False
    return True


def skip_reason(case: Case) -> str | None:
    """Why a case cannot run here (a steradian plugin it needs is not registered), or None."""
    from steradian.backend import plugin_names

    names = plugin_names()
    missing = [r for r in case.requires if r not in names]
    if missing:
        return f"plugin {', '.join(missing)} is not available (plugins/{missing[0]}.py missing)"
    if case.measure in ("irradiance", "flux_box") and not probes_available():
        return "steradian.probes (irradiance probes) is not available"
    return None


def _probes(scene, positions, normals, spp: int, passes: int, seed: int):
    """Irradiance probes at ``positions`` facing ``normals``: (mean per probe, stderr per probe, result)."""
    from steradian import probes

    pr = probes.irradiance_probes(scene, positions, normals, spp=spp, passes=passes, seed=seed)
    return pr.value.mean(axis=1), pr.stderr.mean(axis=1), pr


# --- scenes -------------------------------------------------------------------------------------

def _load(case: Case, render_params: dict | None, mode_params: dict | None, quiet: bool = False):
    """The case's scene with its params (then the mode's, then ``render_params``) in the active variant.
    ``quiet``: a mono variant the plan chose (Mitsuba's film warns on every mono load that it writes
    luminance; the model line says why mono)."""
    from steradian import render
    from steradian.model import quiet_load

    params = dict(case.params)
    params.update(mode_params or {})
    params.update(render_params or {})
    defines = {k: _define(v) for k, v in params.items()}
    if quiet:
        return quiet_load(lambda: render.load_scene(case.scene, defines))
    return render.load_scene(case.scene, defines)


def _define(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return ", ".join(str(x) for x in v)
    return str(v)


def _windows(case: Case, shape) -> list[tuple[int, int, int, int]]:
    h, w = shape[:2]
    out = []
    for c in case.checks:
        x0, y0, x1, y1 = c.get("window", [0, 0, w, h])
        if not (0 <= x0 < x1 <= w and 0 <= y0 < y1 <= h):
            raise ValidationError(f"{case.name}/{c['name']}: window {c.get('window')} outside the {w} x {h} image")
        out.append((x0, y0, x1, y1))
    return out


def _check_cube_map(case: Case, scene) -> int:
    from ..study_render import sensor_films

    films = sensor_films(scene)
    if len(films) != 6:
        raise ValidationError(f"{case.name}: a solid-angle meter needs 6 sensors (a cube map), found {len(films)}")
    res = None
    for width, height, fov in films:
        if width != height or (fov is not None and abs(fov - 90.0) > 1e-4):
            raise ValidationError(f"{case.name}: every cube-map sensor must be square with fov 90 (got "
                                  f"{width} x {height}, fov {fov})")
        res = int(width)
    return res


# --- one function per measure -------------------------------------------------------------------

def _rendered(case: Case, render_fn: Callable, spp: int, passes: int, seed: int, images: list,
              per_pass: list) -> CaseMeasurement:
    """Run ``render_fn(seed, spp) -> check values`` in passes; the standard error is over the passes."""
    from steradian.render import render_passes

    pass_seconds: list = []

    def timed(s, n):
        t0 = time.perf_counter()
        values = render_fn(s, n)
        pass_seconds.append(time.perf_counter() - t0)
        return values

    r = render_passes(timed, spp, passes, seed, progress=False, desc=case.name)
    stderr = r.stderr if r.stderr is not None else np.full(len(case.checks), np.nan)
    return CaseMeasurement(np.asarray(r.mean, float), np.asarray(stderr, float), r.passes_done - 1 or None,
                       r.spp_done, r.passes_done, 0.0, images, per_pass, pass_seconds)


def _measure_pixels(case: Case, scene, spp: int, passes: int, seed: int, keep_images: bool,
                    integrator=None) -> CaseMeasurement:
    from steradian.render import mitsuba_render_fn

    images: list = []
    per_pass: list = []
    render_one = mitsuba_render_fn(scene, integrator=integrator)

    def one(s, n):
        img = render_one(s, n)  # (H, W, C) float32
        if keep_images and not images:
            images.append(img)
        arr = img.astype(np.float64)
        vals = np.array([arr[y0:y1, x0:x1].mean() for x0, y0, x1, y1 in _windows(case, arr.shape)])
        per_pass.append(vals)
        return vals

    return _rendered(case, one, spp, passes, seed, images, per_pass)


def _measure_solid_angle(case: Case, scene, spp: int, passes: int, seed: int, keep_images: bool,
                         integrator=None) -> CaseMeasurement:
    from steradian.render import mitsuba_render_fn

    images: list = []
    per_pass: list = []
    res = _check_cube_map(case, scene)
    omega = pixel_solid_angles(res)
    radiance = float(case.checks[0].get("source_radiance", 1.0))
    renders = [mitsuba_render_fn(scene, sensor=i, integrator=integrator) for i in range(6)]  # _check_cube_map: exactly 6 sensors

    def one(s, n):
        total = 0.0
        faces = []
        for render_face in renders:
            img = render_face(s, n)  # (H, W, C) float32
            total += float((img.astype(np.float64).mean(axis=2) * omega).sum())
            faces.append(img)
        if keep_images and not images:
            images.extend(faces)
        vals = np.array([total / radiance] * len(case.checks))
        per_pass.append(vals)
        return vals

    return _rendered(case, one, spp, passes, seed, images, per_pass)


def _measure_irradiance(case: Case, scene, spp: int, passes: int, seed: int, keep_images: bool,
                        integrator=None) -> CaseMeasurement:
    P = np.array([c["position"] for c in case.checks], float)
    N = np.array([c["normal"] for c in case.checks], float)
    vals, errs, pr = _probes(scene, P, N, spp, passes, seed)
    dof = None if pr.exact else pr.passes - 1
    return CaseMeasurement(vals, errs, dof, pr.spp, pr.passes, 0.0)


def _measure_flux_box(case: Case, scene, spp: int, passes: int, seed: int, keep_images: bool,
                      integrator=None) -> CaseMeasurement:
    values, errs = [], []
    dof, done_spp, done_passes = None, spp, passes
    for c in case.checks:
        P, N, W = box_nodes(c["box"], int(c.get("nodes", 24)))
        E, sE, pr = _probes(scene, P, N, spp, passes, seed)
        values.append(float(np.sum(W * E)))
        # Probes share no samples, so their errors add in quadrature.
        errs.append(float(np.sqrt(np.sum((W * sE) ** 2))))
        dof = None if pr.exact else pr.passes - 1
        done_spp, done_passes = pr.spp, pr.passes
    return CaseMeasurement(np.array(values), np.array(errs), dof, done_spp, done_passes, 0.0)


#: How each ``measure`` of a case file is measured: ``fn(case, scene, spp, passes, seed, keep_images, integrator)``
#: (``integrator``: the path integrator of ``--depth`` for rendered measures, None: the scene's; probes ignore it).
MEASURERS: dict[str, Callable[..., CaseMeasurement]] = {
    "irradiance": _measure_irradiance,
    "pixels": _measure_pixels,
    "solid_angle": _measure_solid_angle,
    "flux_box": _measure_flux_box,
}


def measure(case: Case, spp: int, passes: int, seed: int = 0, render_params: dict | None = None,
            mode_params: dict | None = None, keep_images: bool = False, model: ModelAsk | None = None) -> CaseMeasurement:
    """Measure every check of ``case`` with :data:`MEASURERS` (see the module docstring for the methods),
    in the model ``model`` asks for (default: the active variant, the case's integrator, ``spp``)."""
    model = model or ModelAsk()
    t0 = time.perf_counter()
    scene, choice = _load_model(case, render_params, mode_params, model)
    integrator = _depth(case, scene, choice, model)
    t_measure = time.perf_counter()
    run = MEASURERS[case.measure]
    if model.target_error is None:
        m = run(case, scene, spp, passes, seed, keep_images, integrator)
    else:
        m = _targeted(case, scene, spp, passes, seed, keep_images, integrator, model)
    m.seconds = time.perf_counter() - t_measure
    m.variant = _active_variant()
    m.model = choice.header()
    m.model["seconds_choosing"] = t_measure - t0  # the inspection loads and the plan
    if "_spectral" in m.variant:
        m.model["channels"] = SPECTRAL_CHANNELS
    return m


def _active_variant() -> str:
    from ..study_render import current_variant

    return current_variant()


def _load_model(case: Case, render_params: dict | None, mode_params: dict | None, model: ModelAsk):
    """The case's scene in the variant ``model`` asks for, and the choice (a ModelChoice) with its reason."""
    from steradian import backend
    from steradian import model as planned
    from steradian.planning import DEFAULT_COLOUR_TOLERANCE, Decision

    choice = planned.ModelChoice()
    if model.variant == planned.AUTO:
        def load(name: str):
            backend.set_variant(name)
            return _load(case, render_params, mode_params, quiet="_mono" in name)

        scene, decision, warnings = planned.load_in_variant(load, planned.AUTO,
                                                            colour_tolerance=DEFAULT_COLOUR_TOLERANCE)
        choice.add(decision, "auto")
        choice.warnings += warnings
        return scene, choice
    if model.variant is not None:
        backend.set_variant(model.variant)
    variant = _active_variant()
    if model.variant is not None:
        choice.add(Decision("variant", variant, "asked for (--variant; the plan is not consulted)"), "--variant")
    else:
        choice.add(Decision("variant", variant, "the active variant (validate's default: llvm_ad_rgb)"), "default")
    return _load(case, render_params, mode_params), choice


def _depth(case: Case, scene, choice, model: ModelAsk):
    """The path integrator of ``--depth`` for a rendered case (None: the scene's); the decision and any
    warning (an explicit depth below the plan's: the light it leaves out) go into ``choice``."""
    from steradian import model as planned
    from steradian import planning
    from steradian.render import integrator_name

    if model.depth is None or case.measure not in ("pixels", "solid_angle"):
        return None
    integrator = scene.integrator()
    if integrator_name(integrator) != "PathIntegrator":
        choice.add(planning.Decision("depth", integrator_name(integrator), "the case's integrator is kept (--depth "
                                     "applies to the path integrator)"), "case")
        return None
    variant = planning.Decision(**{k: v for k, v in choice.decisions[0].items() if k != "source"})
    plan = planning.plan_scene(scene, "radiance", model.plan_target(), variant=variant)
    depth, decision, warnings = planned.render_depth(plan, integrator, model.depth)
    choice.add(decision, "auto" if model.depth == planned.AUTO else "--depth")
    choice.warnings += warnings
    return None if depth is None else planned.path_integrator(integrator, depth)


def _exact(case: Case, scene) -> bool:
    """Whether the case's probes are exact (delta lights, no interreflections: one sample per light)."""
    from steradian.selection import all_delta

    return case.measure in ("irradiance", "flux_box") and all_delta(scene)


def _render_cap(case: Case, scene, max_spp: int) -> int:
    """--max-spp, and for rendered cases no more samples than one render may take (steradian.render)."""
    from steradian import render

    if case.measure not in ("pixels", "solid_angle"):
        return max_spp
    w, h = render.film_pixels(scene.sensors()[0])
    return min(max_spp, render.MAX_RENDER_SAMPLES // (w * h))


def _targeted(case: Case, scene, spp: int, passes: int, seed: int, keep_images: bool, integrator,
              model: ModelAsk) -> CaseMeasurement:
    """The two-stage design (steradian.targeting): a pilot of spp / 4 (at least one spp per pilot pass),
    then a fresh run sized for ``model.target_error``, at least FINAL_PASSES passes; the value and
    its standard error (Student t, passes - 1 degrees of freedom) come from that run alone.
    An exact case keeps its one sample."""
    from steradian import targeting

    run = MEASURERS[case.measure]
    if _exact(case, scene):
        m = run(case, scene, spp, passes, seed, keep_images, integrator)
        m.target = {"target_error": model.target_error, "achieved_error": 0.0, "target_met": True,
                    "exact": True, "final_spp": m.spp, "final_passes": m.passes}
        m.target_message = (f"target error {model.target_error:g}: exact (delta lights, one sample per light); "
                            "no pilot")
        return m

    def one_run(n: int, k: int, s: int):
        t0 = time.perf_counter()
        m = run(case, scene, n, k, s, keep_images, integrator)
        return m, m.values, m.stderr, time.perf_counter() - t0, True

    t = targeting.run_to_target(one_run, model.target_error, seed, max(targeting.PILOT_PASSES, spp // 4),
                                max(passes, targeting.FINAL_PASSES), _render_cap(case, scene, model.max_spp),
                                model.max_seconds)
    m = t.result
    m.target, m.target_message = t.header(), t.message()
    return m


def box_nodes(box, n: int):
    """Gauss-Legendre nodes (n x n per face) on the six inner faces of an axis-aligned box.

    Returns positions (M, 3), inward normals (M, 3) and area weights (M,)
    (the weights of one face sum to its area).
    """
    lo, hi = np.asarray(box[0], float), np.asarray(box[1], float)
    P, N, W = [], [], []
    for axis in range(3):
        u, v = [a for a in range(3) if a != axis]
        cu, wu = analytic.gauss_legendre(n, lo[u], hi[u])
        cv, wv = analytic.gauss_legendre(n, lo[v], hi[v])
        U, V = np.meshgrid(cu, cv, indexing="ij")
        ww = np.outer(wu, wv).ravel()
        for side, normal_sign in ((lo[axis], 1.0), (hi[axis], -1.0)):
            p = np.zeros((U.size, 3))
            p[:, axis], p[:, u], p[:, v] = side, U.ravel(), V.ravel()
            nn = np.zeros((U.size, 3))
            nn[:, axis] = normal_sign
            P.append(p)
            N.append(nn)
            W.append(ww)
    return np.concatenate(P), np.concatenate(N), np.concatenate(W)
