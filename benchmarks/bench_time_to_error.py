"""Time to a given error, for every method: relative RMS error against seconds per render.

Usage::

    .venv/bin/python benchmarks/bench_time_to_error.py [--quick] [--doc docs/performance.md]

For each method and scene, renders at a ladder of spp (``reps`` independent renders with distinct seeds per
spp, each timed after a compiling warm-up, see ``_convergence.py``) and reports the mean relative RMS error
and time per spp with standard errors, the time to 1 % and 0.1 % read off the fitted t^(-1/2) line (and
measured directly where a point reached it) and the efficiency 1 / (relative variance x time).

Groups (each one chart ``docs/img/perf_tte_<group>.png`` and one table):

- bsdf: a glossy plane (steradian's ``phong``, ``blinn``, ``cooktorrance``; a soft and a sharp lobe) under a
  small and a large rectangular area light of the same power, Mitsuba's ``direct`` integrator with
  emitter_samples / bsdf_samples = 1 / 0 (emitter-only), 0 / 1 (BSDF-only) and 1 / 1 (MIS, the balance
  heuristic [Veach1997, ch. 9]);
- depth: Mitsuba's Cornell box, ``path`` with max_depth 2 (direct light), 3 and 5, each against its own
  reference;
- irradiance: the irradiance probes of ``bench_area_irradiance.py`` in the plate room (CIE 171:2006 geometry),
  area sampling, solid-angle sampling, the control variate, and the control variate with ``multijitter``,
  against the closed form (Lambert's contour integral), so the reference is exact;
- shading: flat, Phong and Gouraud shading of icospheres against the true sphere
  (``scenes/shading/sphere_reference.xml``): biased methods, whose error levels off at the shading error;
- variants: one built-in-only scene (a diffuse plane under the large light, ``direct`` with MIS) in
  scalar_rgb, llvm_ad_rgb, llvm_ad_mono, llvm_ad_spectral and, where a CUDA GPU is present, the cuda twins.

References: exact where steradian has a closed form (irradiance); elsewhere a converged render of the same
scene (MIS for the bsdf group) in independent passes, cached under ``out/bench_time_to_error/`` (keyed by
the scene, variant, resolution, spp and Mitsuba version), whose per-pixel variance is subtracted from each
squared error. scalar_rgb is scored against llvm_ad_rgb's reference (the same RGB estimator).

``--quick``: a reduced set (one BSDF configuration, two depths, one mesh, two variants, small images) for
testing; it writes its section and charts under ``out/bench_time_to_error/quick/`` and leaves docs/ alone.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import hashlib
import json
import os
import platform
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _convergence as cv  # noqa: E402

__all__ = ["LIGHTS", "LOBES", "STRATEGIES", "Settings", "main", "plane_scene", "settings"]

ROOT = Path(__file__).resolve().parent.parent
CACHE = ROOT / "out" / "bench_time_to_error"
RENDERED = [0]  # references rendered (not loaded from the cache) in this run

#: The BSDF lobes: soft and sharp (phong / blinn exponent, cooktorrance Beckmann alpha).
LOBES = {
    "phong": {"soft": {"type": "phong", "exponent": 10.0, "diffuse_reflectance": 0.1, "specular_reflectance": 0.8},
              "sharp": {"type": "phong", "exponent": 300.0, "diffuse_reflectance": 0.1,
                        "specular_reflectance": 0.8}},
    "blinn": {"soft": {"type": "blinn", "exponent": 10.0, "diffuse_reflectance": 0.1, "specular_reflectance": 0.8},
              "sharp": {"type": "blinn", "exponent": 300.0, "diffuse_reflectance": 0.1,
                        "specular_reflectance": 0.8}},
    "cooktorrance": {"soft": {"type": "cooktorrance", "alpha": 0.3},
                     "sharp": {"type": "cooktorrance", "alpha": 0.03}},
}
#: Light half-sides (m) and radiances (W m^-2 sr^-1): the same power, 100 x the area.
LIGHTS = {"small": (0.1, 100.0), "large": (1.0, 1.0)}
STRATEGIES = {"emitter": (1, 0), "bsdf": (0, 1), "mis": (1, 1)}


@dataclass
class Settings:
    res: int
    spps: list[int]
    reps: int
    ref_spp: int
    ref_passes: int
    bsdfs: dict
    lights: list[str]
    depths: list[int]
    probe_spps: list[int]
    meshes: list[int]
    variants: list[str]
    variant_res: int
    sampler_scenes: list[str] = dataclasses.field(default_factory=lambda: list(SAMPLER_SCENES))
    sampler_res: int = 32
    sampler_spps: list[int] = dataclasses.field(default_factory=lambda: [4, 16, 64, 256])


def settings(quick: bool) -> Settings:
    if quick:
        return Settings(res=24, spps=[1, 4, 16], reps=3, ref_spp=1024, ref_passes=8,
                        bsdfs={"phong": ["sharp"]}, lights=["small"], depths=[2, 3],
                        probe_spps=[256, 1024], meshes=[2], variants=["llvm_ad_rgb", "scalar_rgb"], variant_res=16,
                        sampler_scenes=["area"], sampler_res=16, sampler_spps=[4, 16])
    return Settings(res=64, spps=[1, 4, 16, 64, 256], reps=5, ref_spp=16384, ref_passes=16,
                    bsdfs={b: ["soft", "sharp"] for b in LOBES}, lights=["small", "large"], depths=[2, 3, 5],
                    probe_spps=[256, 1024, 4096, 16384, 65536], meshes=[2, 3],
                    variants=["scalar_rgb", "llvm_ad_rgb", "llvm_ad_mono", "llvm_ad_spectral"], variant_res=32)


# --- references ------------------------------------------------------------------------------------------

def cached_reference(key: dict, render_one, spp: int, passes: int) -> tuple[np.ndarray, np.ndarray]:
    """(mean, variance of the mean) per value of a converged render, from ``passes`` independent passes
    (``steradian.render.render_passes``); cached in ``out/bench_time_to_error/`` under a hash of ``key``."""
    import mitsuba as mi

    from steradian import render

    key = dict(key, spp=spp, passes=passes, mitsuba=mi.__version__)
    digest = hashlib.sha1(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]
    path = CACHE / f"ref-{digest}.npz"
    if path.exists():
        with np.load(path) as z:
            return z["mean"], z["var"]
    result = render.render_passes(render_one, spp, passes, seed=1_000_003, progress=False)
    RENDERED[0] += 1
    mean = np.asarray(result.mean, np.float64)
    var = np.asarray(result.stderr, np.float64) ** 2
    CACHE.mkdir(parents=True, exist_ok=True)
    np.savez(path, mean=mean, var=var, key=json.dumps(key, sort_keys=True))
    return mean, var


def reference_fn(mi, scene, integrator=None):
    """``render_one(seed, spp) -> np.ndarray`` for ``steradian.render.render_passes``."""
    return lambda seed, spp: np.asarray(mi.render(scene, integrator=integrator, spp=spp, seed=seed))


# --- the timed renders as cells ------------------------------------------------------------------------------

@dataclass(frozen=True)
class RenderCell:
    """One timed render of a sweep, a pure function of its fields (``compare.sweep.run_cells`` runs it here,
    in a local pool or on a Dask cluster): the variant, the scene (``scene``: one of :func:`cell_scene`'s
    descriptions), the integrator (a JSON dict, None: the scene's own), spp and seed."""

    variant: str
    scene: tuple
    integrator: str | None
    spp: int
    seed: int


#: Scenes (and integrators) a process built for its cells, each warmed up once (its kernels compiled).
_BUILT: dict = {}


def cell_scene(mi, scene: tuple):
    """A cell's scene: ("plane", bsdf JSON, light, res), ("cornell", max_depth, res), ("file", a bundled
    scene's path among steradian's scenes (``steradian.paths.scene``: the worker's own install), -D
    items), ("sampler", label, kind, res) or ("probes", [[point, normal], ...] JSON): the plate room
    of the irradiance group."""
    from steradian import paths, render

    kind = scene[0]
    if kind == "plane":
        return plane_scene(mi, json.loads(scene[1]), scene[2], scene[3])
    if kind == "cornell":
        d = mi.cornell_box()
        d["sensor"]["film"].update(width=scene[2], height=scene[2], rfilter={"type": "box"})
        d["integrator"] = {"type": "path", "max_depth": scene[1]}
        return mi.load_dict(d)
    if kind == "file":
        return render.load_scene(paths.scene(scene[1]), dict(scene[2]))
    if kind == "sampler":
        return sampler_scene(mi, scene[1], scene[2], scene[3])
    if kind == "probes":  # ("probes", receivers JSON): the points and normals ride with the cell
        return mi.load_file(str(paths.scene("validation/cie171_room_plate.xml")))
    raise ValueError(f"unknown cell scene {scene!r}")


def _cell_render(mi, cell: RenderCell, built, spp: int, seed: int):
    scene, integrator = built
    if cell.scene[0] == "probes":
        from steradian import probes

        receivers = np.array(json.loads(cell.scene[1]), float)
        P, N = receivers[:, 0], receivers[:, 1]
        method, sampler = json.loads(cell.integrator)
        return probes.irradiance_probes(scene, P, N, spp=spp, passes=1, seed=seed, light_sampling=method,
                                        sampler_type=sampler).value[:, 0]
    return mi.render(scene, integrator=integrator, spp=spp, seed=seed)


def render_cell(cell: RenderCell) -> tuple[np.ndarray, float]:
    """The cell's render (as float64 numpy) and its wall time (``_convergence.timed``), after one untimed
    warm-up render per scene and process (as ``_convergence.sweep`` warms up once per curve)."""
    import steradian

    mi = sys.modules.get("mitsuba")
    if mi is None or mi.variant() != cell.variant:
        mi = steradian.set_variant(cell.variant)  # a cluster worker keeps its Dr.Jit threads
    key = (cell.variant, cell.scene, cell.integrator)
    built = _BUILT.get(key)
    if built is None:
        integrator = (mi.load_dict(json.loads(cell.integrator)) if cell.integrator and cell.scene[0] != "probes"
                      else None)
        built = _BUILT[key] = (cell_scene(mi, cell.scene), integrator)
        cv.timed(lambda: _cell_render(mi, cell, built, cell.spp, cell.seed + cv.WARMUP_SEED))
    img, seconds = cv.timed(lambda: _cell_render(mi, cell, built, cell.spp, cell.seed))
    return np.asarray(img, np.float64), seconds


#: Where the cells run (``--scheduler`` / ``--workers``; default this process, as the timings always were).
EXECUTOR = [None]


def cell_sweep(variant: str, scene: tuple, integrator: dict | list | None, mse, spps: list[int],
               reps: int) -> list[cv.Point]:
    """``_convergence.sweep`` of the scene's renders as :class:`RenderCell` s through
    ``compare.sweep.run_cells`` on :data:`EXECUTOR`, scored here by ``mse``."""
    from steradian.compare.sweep import IN_PROCESS, run_cells

    cells = [RenderCell(variant, scene, None if integrator is None else json.dumps(integrator, sort_keys=True),
                        spp, seed) for spp, seed in cv.sweep_plan(spps, reps)]
    results = run_cells(cells, render_cell, executor=EXECUTOR[0] or IN_PROCESS)
    return cv.sweep_points(spps, reps, [(mse(img), t) for img, t in results])


# --- the groups --------------------------------------------------------------------------------------------

def plane_scene(mi, bsdf: dict, light: str, res: int):
    """A 10 x 10 m plane with ``bsdf`` under a square light facing down; the camera sees the light's
    mirror image at the centre of the frame but not the light itself."""
    T = mi.ScalarTransform4f
    half, radiance = LIGHTS[light]
    return mi.load_dict({
        "type": "scene",
        "sensor": {"type": "perspective", "fov": 40,
                   "to_world": T().look_at(origin=[0, -2, 2], target=[0, 0, 0], up=[0, 0, 1]),
                   "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"}},
                   "sampler": {"type": "independent"}},
        "plane": {"type": "rectangle", "to_world": T().scale(5), "bsdf": bsdf},
        "light": {"type": "rectangle", "to_world": T().translate([0, 2, 2]).rotate([1, 0, 0], 180).scale(half),
                  "emitter": {"type": "area", "radiance": radiance}},
    })


def bsdf_group(mi, s: Settings) -> list[cv.Curve]:
    curves = []
    for name, lobes in s.bsdfs.items():
        for lobe in lobes:
            for light in s.lights:
                scene = plane_scene(mi, LOBES[name][lobe], light, s.res)
                mis = mi.load_dict({"type": "direct", "emitter_samples": 1, "bsdf_samples": 1})
                ref, var = cached_reference({"group": "bsdf", "bsdf": LOBES[name][lobe], "light": LIGHTS[light],
                                             "res": s.res, "variant": mi.variant()},
                                            reference_fn(mi, scene, mis), s.ref_spp, s.ref_passes)
                panel = f"{name}, {lobe} lobe, {light} light"
                spec = ("plane", json.dumps(LOBES[name][lobe], sort_keys=True), light, s.res)
                for strategy, (ne, nb) in STRATEGIES.items():
                    integrator = {"type": "direct", "emitter_samples": ne, "bsdf_samples": nb}
                    points = cell_sweep(mi.variant(), spec, integrator, lambda img: cv.relative_mse(img, ref, var),
                                        s.spps, s.reps)
                    curves.append(cv.Curve("bsdf", panel, strategy, points))
                    _progress(curves[-1])
    return curves


def depth_group(mi, s: Settings) -> list[cv.Curve]:
    curves = []
    for depth in s.depths:
        d = mi.cornell_box()
        d["sensor"]["film"].update(width=s.res, height=s.res, rfilter={"type": "box"})
        d["integrator"] = {"type": "path", "max_depth": depth}
        scene = mi.load_dict(d)
        ref, var = cached_reference({"group": "depth", "depth": depth, "res": s.res, "variant": mi.variant()},
                                    reference_fn(mi, scene), s.ref_spp // 4, s.ref_passes)
        points = cell_sweep(mi.variant(), ("cornell", depth, s.res), None, lambda img: cv.relative_mse(img, ref, var),
                            s.spps, s.reps)
        curves.append(cv.Curve("depth", "Cornell box, path", f"max_depth {depth}", points))
        _progress(curves[-1])
    return curves


def irradiance_group(mi, s: Settings) -> list[cv.Curve]:
    import bench_area_irradiance as area

    P = np.array([r[1] for r in area.RECEIVERS], float)
    N = np.array([r[2] for r in area.RECEIVERS], float)
    exact = np.array([area.closed_form(p, n, True) for p, n in zip(P, N)])
    curves = []
    for label, method, sampler in (("area", "area", "independent"), ("solid angle", "solid_angle", "independent"),
                                   ("control variate", "control_variate", "independent"),
                                   ("control variate, multijitter", "control_variate", "multijitter")):
        receivers = json.dumps([[list(p), list(n)] for p, n in zip(P.tolist(), N.tolist())])
        points = cell_sweep(mi.variant(), ("probes", receivers), [method, sampler], lambda v: cv.relative_mse(v, exact),
                            s.probe_spps, s.reps)
        curves.append(cv.Curve("irradiance", "plate room, 11 receivers",
                               label, points))
        _progress(curves[-1])
    return curves


def shading_group(mi, s: Settings) -> list[cv.Curve]:
    from steradian import paths, render
    from steradian.compare.shading.judge import erode
    from steradian.compare.study_render import coverage_mask

    ref_scene = render.load_scene(paths.scene("shading/sphere_reference.xml"), {"res": str(s.res)})
    ref, var = cached_reference({"group": "shading", "res": s.res, "variant": mi.variant()},
                                reference_fn(mi, ref_scene), s.ref_spp // 4, s.ref_passes)
    ref_mask = coverage_mask(ref_scene)
    methods = {"flat": {"face_normals": "true"}, "phong": {}, "gouraud": {"integrator": "gouraud"}}
    curves = []
    for level in s.meshes:
        for name, params in methods.items():
            defines = {"res": str(s.res), "mesh": f"meshes/icosphere_{level}.ply", **params}
            scene = render.load_scene(paths.scene("shading/sphere.xml"), defines)
            mask = erode(erode(ref_mask & coverage_mask(scene)))
            spec = ("file", "shading/sphere.xml", tuple(sorted(defines.items())))
            points = cell_sweep(mi.variant(), spec, None, lambda img, m=mask: cv.relative_mse(img, ref, var, m),
                                s.spps, s.reps)
            curves.append(cv.Curve("shading", f"icosphere_{level} against the true sphere", name, points))
            _progress(curves[-1])
    return curves


def variant_group(s: Settings) -> tuple[list[cv.Curve], str]:
    import steradian
    from steradian.backend import cuda_status

    have_cuda, why = cuda_status()
    variants = list(s.variants)
    if have_cuda:
        variants += [v.replace("llvm_", "cuda_") for v in variants if v.startswith("llvm_")]
    note = ("CUDA GPU present: the cuda variants are measured too." if have_cuda else
            f"No CUDA GPU here ({why}): the cuda variants are not measured.")
    curves = []
    for variant in variants:
        ref_variant = "llvm_ad_rgb" if variant == "scalar_rgb" else variant
        ref_mi = steradian.set_variant(ref_variant)
        ref_scene = plane_scene(ref_mi, {"type": "diffuse", "reflectance": 0.5}, "large", s.variant_res)
        ref_mis = ref_mi.load_dict({"type": "direct", "emitter_samples": 1, "bsdf_samples": 1})
        ref, var = cached_reference({"group": "variants", "res": s.variant_res, "variant": ref_variant},
                                    reference_fn(ref_mi, ref_scene, ref_mis), s.ref_spp, s.ref_passes)
        steradian.set_variant(variant)
        points = cell_sweep(variant, ("plane", json.dumps({"type": "diffuse", "reflectance": 0.5}), "large",
                                      s.variant_res), {"type": "direct", "emitter_samples": 1, "bsdf_samples": 1},
                            lambda img: cv.relative_mse(img, ref, var), s.spps, s.reps)
        curves.append(cv.Curve("variants", "diffuse plane, large light, direct (MIS)", variant, points))
        _progress(curves[-1])
    steradian.set_variant("llvm_ad_rgb")
    return curves, note


#: The samplers group: bundled scenes (path, -D parameters, variant) and Mitsuba's samplers, each run per pass.
SAMPLER_SCENES = {
    "showcase": ("demo/showcase.xml", ("width", "height"), "llvm_ad_rgb"),
    "glass": ("demo/glass.xml", ("res",), "llvm_ad_rgb"),
    "warnspot": ("lights/warnspot.xml", ("res",), "llvm_ad_rgb"),
    "area": ("lights/area.xml", ("res",), "llvm_ad_rgb"),
    "Cornell box": (None, (), "llvm_ad_rgb"),
    "area, spectral": ("lights/area.xml", ("res",), "llvm_ad_spectral"),
    # Not a bundled scene: the checkout's test data (a --scheduler worker needs the checkout for it).
    "glossy": ("tests/data/glossy_interreflection.xml", ("res",), "llvm_ad_rgb"),
}
SAMPLER_KINDS = ("independent", "stratified", "multijitter", "orthogonal", "ldsampler")
#: Passes and spp per pass of the calibration (the error bars' check), and its seeds.
CALIBRATION = (16, 16, 3)
#: The calibration's reference: multijitter per pass, passes x spp (4 x the time-to-error reference's samples,
#: about 1/10 of its variance per pixel), checked against the independent reference (mean z^2 in the table's note).
CALIBRATION_REFERENCE = (64, 1024)


def sampler_scene(mi, label: str, kind: str, res: int):
    """The scene ``label`` of :data:`SAMPLER_SCENES` at ``res`` with ``kind`` as its sensor's sampler."""
    from steradian import paths, samplers

    path, names, _ = SAMPLER_SCENES[label]
    if path is None:
        d = mi.cornell_box()
        d["sensor"]["film"].update(width=res, height=res, rfilter={"type": "box"})
        d["sensor"]["sampler"] = {"type": kind}
        d["integrator"] = {"type": "path", "max_depth": 3}
        return mi.load_dict(d)
    where = ROOT / path if path.startswith("tests/") else paths.scene(path)
    return samplers.load_with_sampler(where, {n: str(res) for n in names}, kind)


def _calibration(mi, scene, kind: str, ref, var, seeds: int) -> dict:
    """Image-mean z, per-pixel mean z^2 and the coverage of |z| < 2 (lit pixels with Monte Carlo noise: all,
    and those ``radiance_stderr_reliable`` keeps) of ``seeds`` renders of K passes against the reference."""
    from steradian import render, reliability, samplers

    k, n, _ = CALIBRATION
    n = samplers.mitsuba_count(kind, n)
    fn = reference_fn(mi, scene)
    lit = ref > 1e-4 * ref.max()
    z2, zimg, cover = [], [], []
    for seed in range(seeds):
        passes, tails = [], reliability.TailStatistics(ref.shape[-1])
        for i in range(k):
            img = np.asarray(fn(render.pass_seed(10_007 + 101 * seed, i), n), np.float64)
            passes.append(img)
            tails.add(img)
        P = np.stack(passes)
        m, se2 = P.mean(0), P.var(0, ddof=1) / k
        # Pixels without Monte Carlo noise in both (the environment seen directly: every sample the same)
        # are left out: their difference is the film's float32 accumulation (1e-5 relative at 1024 spp).
        noisy = lit & ((se2 > 0) | (var > 0))
        z = (m - ref) / np.sqrt(se2 + var + 1e-300)
        z2.append(np.mean(z[noisy] ** 2))
        img_means = P.mean(axis=tuple(range(1, P.ndim)))
        zimg.append((img_means.mean() - ref.mean()) / np.sqrt(img_means.var(ddof=1) / k + var.sum() / var.size ** 2))
        ok = noisy & (tails.reliable() > 0)
        cover.append((float(np.mean(np.abs(z[noisy]) < 2)), float(np.mean(np.abs(z[ok]) < 2)),
                      float(1 - ok.sum() / noisy.sum())))
    c = np.array(cover)
    return {"spp": n * k, "z2": float(np.mean(z2)), "z_img": [float(v) for v in zimg],
            "cover_all": float(c[:, 0].mean()),
            "cover_reliable": float(c[:, 1].mean()), "flagged": float(c[:, 2].mean())}


def _reference_check(ref, var, ref2, var2) -> float:
    """Mean z^2 of two references against each other (lit pixels with noise): about 1 if both are unbiased."""
    lit = ref > 1e-4 * ref.max()
    noisy = lit & ((var > 0) | (var2 > 0))
    return float(np.mean(((ref - ref2) ** 2 / (var + var2 + 1e-300))[noisy]))


def samplers_group(mi, s: Settings) -> tuple[list[cv.Curve], str]:
    """Time to 1 % per sampler on the bundled scenes (ratio against independent), and the error bars' check."""
    import steradian
    from steradian import samplers

    curves, rows, checks = [], [], []
    for label, (path, _, variant) in SAMPLER_SCENES.items():
        if label not in s.sampler_scenes:
            continue
        mi = steradian.set_variant(variant)
        mi.set_log_level(mi.LogLevel.Error)
        base = sampler_scene(mi, label, "independent", s.sampler_res)
        ref, var = cached_reference({"group": "samplers", "scene": label, "res": s.sampler_res, "variant": variant},
                                    reference_fn(mi, base), s.ref_spp, s.ref_passes)
        jittered = sampler_scene(mi, label, "multijitter", s.sampler_res)
        k_ref, n_ref = CALIBRATION_REFERENCE
        ref2, var2 = cached_reference({"group": "samplers", "scene": label, "res": s.sampler_res, "variant": variant,
                                       "sampler": "multijitter"}, reference_fn(mi, jittered), k_ref * n_ref, k_ref)
        checks.append((label, _reference_check(ref, var, ref2, var2)))
        for kind in SAMPLER_KINDS:
            scene = base if kind == "independent" else sampler_scene(mi, label, kind, s.sampler_res)
            spps = sorted({samplers.mitsuba_count(kind, n) for n in s.sampler_spps})  # the spp it runs
            points = cell_sweep(variant, ("sampler", label, kind, s.sampler_res), None,
                                lambda img: cv.relative_mse(img, ref, var), spps, s.reps)
            curves.append(cv.Curve("samplers", label, kind, points))
            _progress(curves[-1])
            rows.append((label, kind, _calibration(mi, scene, kind, ref2, var2, CALIBRATION[2]), curves[-1]))
    steradian.set_variant("llvm_ad_rgb")
    return curves, _sampler_table(rows, checks)


def _sampler_table(rows, checks) -> str:
    """The calibration and time-to-1 % ratio table (Markdown)."""
    from scipy import stats

    from steradian import reliability

    k = CALIBRATION[0]
    k_ref, n_ref = CALIBRATION_REFERENCE
    t_cover = 2 * stats.t.cdf(2, k - 1) - 1
    lines = [f"Error bars: {CALIBRATION[2]} renders of {k} passes of {CALIBRATION[1]} spp per sampler (orthogonal: "
             f"25, the count it keeps), each pass its own seed; z per pixel against the calibration reference "
             f"(multijitter per pass, {k_ref * n_ref} spp in {k_ref} passes) with both variances; mean z^2 over the "
             f"lit pixels with Monte Carlo noise (the environment seen directly is exact), Student t with {k - 1} dof "
             f"expects {(k - 1) / (k - 3):.3f} (dominated by a few pixels: read the coverage); the image-mean z of "
             f"each render (|z| < 3 is unbiased within noise); coverage of |z| < 2 of all those pixels and of the "
             f"pixels `radiance_stderr_reliable` keeps (Student t: {t_cover:.3f}; flag level {reliability.ALPHA:g}, "
             f"spike share {reliability.SPIKE_SHARE:g}, {2 * reliability.RADIUS + 1} x {2 * reliability.RADIUS + 1}) "
             f"and the share it flags. Time to 1 %: the fit's (or the free power law's) over independent's in the "
             f"same run (< 1: faster). The calibration reference against the independent one (16384 spp in 16 "
             f"passes; mean z^2, about 1 where both are unbiased): "
             + ", ".join(f"{label} {v:.2f}" for label, v in checks) + ".", "",
             "| scene | sampler | mean z^2 | image-mean z | coverage (all) | coverage (reliable) | flagged | "
             "time to 1 % / independent |",
             "|---|---|---:|---:|---:|---:|---:|---:|"]
    base = {}
    for label, kind, cal, curve in rows:
        t1 = curve.fitted["fitted"][cv.TARGETS[0]]
        if kind == "independent":
            base[label] = t1
        ratio = f"{t1 / base[label]:.2f}" if t1 and base.get(label) else "-"
        lines.append(f"| {label} | {kind} | {cal['z2']:.2f} | {', '.join(f'{v:+.2f}' for v in cal['z_img'])} | "
                     f"{cal['cover_all']:.3f} | {cal['cover_reliable']:.3f} | {cal['flagged']:.2f} | {ratio} |")
    return "\n".join(lines)


def _progress(curve: cv.Curve) -> None:
    f = curve.fitted
    t1 = f["fitted"][cv.TARGETS[0]]
    print(f"  {curve.group:10s} {curve.panel:45.45s} {curve.method:30s} slope {f['slope']:+.2f}  "
          f"t(1%) {'-' if t1 is None else f'{t1:.3g} s'}", flush=True)


# --- the report ----------------------------------------------------------------------------------------------

GROUP_TITLES = {
    "bsdf": "BSDF-only, emitter-only and MIS sampling (`direct`)",
    "depth": "Path depth (`path`, Cornell box)",
    "irradiance": "Irradiance estimators (probes, exact reference)",
    "shading": "Flat, Phong and Gouraud shading (biased: error against the true sphere)",
    "variants": "Variants",
    "samplers": "Samplers per pass (`render --sampler-type`)",
}


GROUP_NOTES = {
    "bsdf": ("A 10 x 10 m plane with the BSDF under a square light 2 m up facing down, seen from 2 m up at 45 "
             "degrees so that the light's mirror image is in the middle of the frame (the light itself is out "
             "of view). Small light 0.2 x 0.2 m at 100 W m^-2 sr^-1, large 2 x 2 m at 1 W m^-2 sr^-1 (the "
             "same power). Lobes: `phong` and `blinn` exponent 10 (soft) and 300 (sharp), rho_d 0.1, rho_s "
             "0.8; `cooktorrance` Beckmann alpha 0.3 and 0.03 (its default conductor Fresnel). emitter: "
             "`direct` with emitter_samples 1, bsdf_samples 0; bsdf: 0 and 1; mis: 1 and 1 (the balance "
             "heuristic), so one spp of mis draws both samples. Each scene's reference is its MIS render."),
    "depth": ("Mitsuba's `cornell_box()` (box pixel filter). Each depth is scored against the converged render "
              "at the same depth, so this is the variance and cost of the extra bounces, not the light they "
              "add; every depth uses the same seeds."),
    "irradiance": ("The 11 receivers of `bench_area_irradiance.py` in `scenes/validation/cie171_room_plate.xml`, "
                   "one `irradiance_probes` call of one pass per render (its wall time, Python included); "
                   "independent samples except the last row."),
    "shading": ("`scenes/shading/sphere.xml` (one point light, steradian's `phong` BSDF) with icosphere meshes, "
                "against `scenes/shading/sphere_reference.xml` (the true sphere), over the pixels both cover, "
                "eroded by 2 pixels. The error levels off at the shading error (compare docs/shading.md)."),
    "samplers": ("The bundled scenes at 32 x 32 (the Cornell box: Mitsuba's `cornell_box()` with `path` max_depth "
                 "3; `area, spectral`: scenes/lights/area.xml in llvm_ad_spectral), each sampler run per pass "
                 "through `steradian.samplers.load_with_sampler`, at the spp it keeps (ldsampler and orthogonal "
                 "round 4, 16, 64, 256 to their own counts); each scene against its converged independent render."),
    "variants": ("Built-in plugins only: Mitsuba's `diffuse` (reflectance 0.5) on the plane under the large "
                 "light, `direct` with MIS. scalar_rgb is scored against llvm_ad_rgb's reference (the same RGB "
                 "estimator); mono and spectral against their own."),
}


def section(curves: list[cv.Curve], img_dir: Path, doc: Path, header: str, notes: dict) -> str:
    """The generated Markdown: the header, then per group (per BSDF in the bsdf group) a chart and a table."""
    lines = ["## Time to a given error (generated by `benchmarks/bench_time_to_error.py`)", "", header, ""]
    for group, title in GROUP_TITLES.items():
        mine = [c for c in curves if c.group == group]
        if not mine:
            continue
        lines += [f"### {title}", ""]
        lines += [" ".join(n for n in (GROUP_NOTES.get(group, ""), notes.get(group, "")) if n), ""]
        parts = (list(dict.fromkeys(c.panel.split(",")[0] for c in mine)) if group == "bsdf" else [None])
        for part in parts:
            these = [c for c in mine if part is None or c.panel.split(",")[0] == part]
            png = img_dir / (f"perf_tte_{group}_{part}.png" if part else f"perf_tte_{group}.png")
            label = f"{title}: {part}" if part else title
            cv.chart(these, png, label.replace("`", ""))
            lines += [f"![{label}]({os.path.relpath(png, doc.parent)})", "", cv.markdown_table(these), ""]
    return "\n".join(lines)


def run_text(argv: list[str], started: float, load0: float, refs: int) -> str:
    """The command, machine, load and duration of a measurement (saved with its results)."""
    import drjit as dr
    import mitsuba as mi

    return (
        f"Command: `.venv/bin/python benchmarks/bench_time_to_error.py{(' ' + ' '.join(argv)) if argv else ''}` "
        f"(part of `make bench`). Machine: {platform.machine()}, {os.cpu_count()} CPU threads, "
        f"{platform.python_implementation()} {platform.python_version()}, mitsuba {mi.__version__}, "
        f"drjit {dr.__version__}; load average {load0:.1f} at the start and {os.getloadavg()[0]:.1f} at the end "
        f"(above the core count the machine was shared with other work: compare methods by the ratios within "
        f"this run, not with other runs). Date {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; the "
        f"measurements took {time.perf_counter() - started:.0f} s ({refs} references rendered, the others loaded "
        f"from the cache).")


def method_text(s: Settings) -> str:
    """What a point, a reference and each column mean."""
    tol = cv.SLOPE_TOLERANCE
    return (
        f"Each point: {s.reps} independent renders (distinct seeds) after a compiling warm-up; its error is the "
        f"root of their mean relative squared error, mean (x - r)^2 / mean r^2 over the image and all "
        f"channels with the reference's own variance subtracted, its time their mean wall time (each render "
        f"ended by `dr.eval` + `dr.sync_thread`); bars are standard errors over the repetitions; labels are "
        f"spp. Images {s.res} x {s.res} ({s.variant_res} x {s.variant_res} for the variants). References: the "
        f"converged render of {s.ref_spp} spp in {s.ref_passes} passes (MIS for the BSDF scenes; a quarter of "
        f"that for depth and shading), cached under `out/bench_time_to_error/`; the irradiance probes' is "
        f"their closed form. \"fit\": read off err = a spp^(-1/2) (a fitted in log space) and t = t0 + t1 spp "
        f"(least squares; t0, the fixed cost of a render, bends the small renders off the -1/2 line); "
        f"\"slope\" is the free log-log slope of error against spp; a time is read off only where it and the "
        f"slope of the last two points are within {tol} of -1/2, so never for a method whose error levels "
        f"off at a bias (where both are steeper, as for a stratified sampler, along the free power law "
        f"err = A spp^slope, and said so); the extrapolation to 0.1 % assumes no bias below the smallest error "
        f"measured. \"x fastest\": that time over the fastest method's of the same scene, in the same run. "
        f"\"measured\": the time of the first point at or below 1 %. Efficiency: 1 / (a^2 t1), one over the "
        f"relative variance of a render times its time per spp [Veach1997, sec. 2.4.1]. For the irradiance "
        f"probes \"spp\" is samples per receiver.")


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a reduced set for testing; writes under out/ only")
    ap.add_argument("--doc", type=Path, default=None, help="Markdown file whose generated section is rewritten "
                    "(default docs/performance.md; with --quick out/bench_time_to_error/quick/performance.md)")
    ap.add_argument("--replot", action="store_true", help="rewrite the section and charts from the results "
                    "the last run saved (out/bench_time_to_error/results-{quick,full}.json), measuring nothing")
    ap.add_argument("--groups", default=",".join(GROUP_TITLES), help="comma-separated subset of "
                    + ", ".join(GROUP_TITLES))
    where = ap.add_mutually_exclusive_group()
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="time the renders as tasks on the Dask scheduler at ADDRESS or local:N (docs/distributed.md; "
                            "each render timed on its worker; the references render here); default: this process")
    where.add_argument("--workers", type=int, default=None, help="time the renders in a local pool of N processes")
    args = ap.parse_args(argv)
    groups = [g.strip() for g in args.groups.split(",") if g.strip()]
    unknown = [g for g in groups if g not in GROUP_TITLES]
    if unknown:
        ap.error(f"--groups: unknown {', '.join(unknown)}; allowed: {', '.join(GROUP_TITLES)}")
    s = settings(args.quick)
    doc = args.doc or (CACHE / "quick" / "performance.md" if args.quick else ROOT / "docs" / "performance.md")
    img_dir = doc.parent / "img" if doc.parent.name == "docs" else doc.parent
    saved = CACHE / f"results-{'quick' if args.quick else 'full'}.json"
    if args.replot:
        data = json.loads(saved.read_text(encoding="utf-8"))
        curves = [cv.Curve(c["group"], c["panel"], c["method"], [cv.Point(**p) for p in c["points"]], c["note"])
                  for c in data["curves"]]
        header, notes = data["header"], data["notes"]
    else:
        with _executor(args):
            curves, header, notes = measure(s, groups, argv)
        saved.parent.mkdir(parents=True, exist_ok=True)
        saved.write_text(json.dumps({"header": header, "notes": notes,
                                     "curves": [dataclasses.asdict(c) for c in curves]}, indent=1), encoding="utf-8")
    doc.parent.mkdir(parents=True, exist_ok=True)
    body = section(curves, img_dir, doc, header + "\n\n" + method_text(s), notes)
    cv.replace_section(doc, "bench_time_to_error", body)
    print(f"wrote {doc} and {img_dir}/perf_tte_*.png (results in {saved})")
    return 0


@contextlib.contextmanager
def _executor(args):
    """:data:`EXECUTOR` for the run: this process (default), a local pool (``--workers``) or a Dask
    cluster (``--scheduler``, ``DASK_SCHEDULER_ADDRESS``), through ``compare.sweep.executor_for``."""
    from steradian.compare.sweep import executor_for
    from steradian.distributed import scheduler_spec

    spec = scheduler_spec(args.scheduler)
    with contextlib.ExitStack() as stack:
        cluster = None
        if spec is not None:
            import cloudpickle

            from steradian.distributed.cluster import connect

            cluster = stack.enter_context(connect(spec, "llvm_ad_rgb"))
            # The cells' functions live in this script and _convergence, which workers cannot import:
            # they travel by value (the script itself, run as __main__, does so anyway).
            for module in (sys.modules[__name__], cv):
                if module.__name__ != "__main__":  # __main__ travels by value already
                    cloudpickle.register_pickle_by_value(module)
        EXECUTOR[0] = stack.enter_context(executor_for("llvm_ad_rgb", args.workers,
                                                       cluster.executor if cluster is not None else None))
        try:
            yield
        finally:
            EXECUTOR[0] = None
            if cluster is not None:
                from steradian.commands.cluster import cluster_line

                print(cluster_line(cluster.header()), flush=True)


def measure(s: Settings, groups: list[str], argv: list[str]) -> tuple[list[cv.Curve], str, dict]:
    """Every group's curves, the section's header text and the groups' notes."""
    import steradian

    started, load0 = time.perf_counter(), os.getloadavg()[0]
    mi = steradian.set_variant("llvm_ad_rgb")
    curves, notes = [], {}
    table = {"bsdf": bsdf_group, "depth": depth_group, "irradiance": irradiance_group, "shading": shading_group}
    for group in groups:
        print(f"{group}:", flush=True)
        if group == "variants":
            found, notes["variants"] = variant_group(s)
            print("  " + notes["variants"])
        elif group == "samplers":
            found, notes["samplers"] = samplers_group(mi, s)
            mi = steradian.set_variant("llvm_ad_rgb")
            print(notes["samplers"])
        else:
            found = table[group](mi, s)
        curves += found
    print(f"measured in {time.perf_counter() - started:.0f} s")
    return curves, run_text(argv, started, load0, RENDERED[0]), notes


if __name__ == "__main__":
    sys.exit(main())
