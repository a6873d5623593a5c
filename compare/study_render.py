"""Rendering for the studies of :mod:`steradian.compare` (validation suite, shading study).

What the studies' ``run`` modules need from Mitsuba beyond :mod:`steradian.render`
(``load_scene``, ``render_passes``, ``mitsuba_render_fn``) is here, the one module of
``steradian.compare`` that calls Mitsuba; only ``run`` modules import it (a study's ``judge``
and ``report`` get plain data: tests/test_architecture.py).

Public API
----------
- :func:`current_variant`: the Mitsuba variant in use.
- :func:`sensor_films`: each sensor's film size and horizontal field of view.
- :func:`load_integrator`: an integrator from a plugin dictionary.
- :func:`render_image`: one synchronous render as an (H, W, C) float32 array.
- :func:`timed_render`: a render and its first-frame, wall, kernel and CPU times.
- :func:`coverage_mask`: which pixel centres' camera rays hit a shape.
- :func:`render_albedo`: the diffuse reflectance seen at each pixel (Mitsuba's ``aov`` albedo).
"""

from __future__ import annotations

import time

import numpy as np

from steradian.errors import SteradianError

__all__ = ["coverage_mask", "current_variant", "load_integrator", "render_albedo",
           "render_image", "sensor_films", "timed_render"]


def current_variant() -> str:
    import mitsuba as mi

    return mi.variant()


def sensor_films(scene) -> list[tuple[int, int, float | None]]:
    """(width, height, x_fov in degrees or None) of each sensor of ``scene``, in order."""
    import mitsuba as mi

    out = []
    for s in scene.sensors():
        size = s.film().crop_size()
        fov = mi.traverse(s).get("x_fov", None)
        fov = float(fov[0]) if fov is not None and hasattr(fov, "__len__") else float(fov) if fov is not None else None
        out.append((int(size[0]), int(size[1]), fov))
    return out


def load_integrator(props: dict):
    """An integrator from a Mitsuba plugin dictionary (``{"type": "gouraud", ...}``)."""
    import mitsuba as mi

    return mi.load_dict(props)


def _unwrap(e: BaseException) -> BaseException:
    """Mitsuba's AD render wraps a plugin's error; return the innermost cause."""
    while e.__cause__ is not None:
        e = e.__cause__
    return e


def render_image(scene, spp: int, seed: int = 0, integrator=None) -> np.ndarray:
    """One render of sensor 0, evaluated and synchronized (so that a timer around it times the work)."""
    import drjit as dr
    import mitsuba as mi

    try:
        img = mi.render(scene, integrator=integrator, spp=spp, seed=seed)
        dr.eval(img)
        dr.sync_thread()
    except RuntimeError as e:
        inner = _unwrap(e)
        if isinstance(inner, SteradianError):
            raise inner from None
        raise
    return np.array(img, dtype=np.float32)


def _cpu_seconds() -> float:
    """User + system CPU time of this process, all threads (``getrusage``)."""
    import resource

    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def timed_render(scene, spp: int, seed: int = 0, repeats: int = 3,
                 integrator=None) -> tuple[np.ndarray, float, float, float, float]:
    """(image, first-frame s, wall s, kernel s, CPU s per warm frame), each the fastest of ``repeats``.

    The kernel time is the execution time of the frame's JIT kernels that
    ``dr.kernel_history`` reports: it leaves out Python tracing and the wait
    for a busy machine's threads, which the wall time includes. The CPU time
    (user + system of the process) includes tracing but not the waiting.
    The minimum of a few frames is the usual estimator of the undisturbed
    time: disturbances only add.
    """
    import drjit as dr

    t0 = time.perf_counter()
    img = render_image(scene, spp, seed, integrator)
    first = time.perf_counter() - t0
    warm, kern, cpu = [], [], []
    flag = dr.flag(dr.JitFlag.KernelHistory)
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        dr.kernel_history()  # clear
        for i in range(repeats):
            t0, c0 = time.perf_counter(), _cpu_seconds()
            render_image(scene, spp, seed + 1 + i, integrator)
            warm.append(time.perf_counter() - t0)
            cpu.append(_cpu_seconds() - c0)
            kern.append(sum(k["execution_time"] for k in dr.kernel_history()
                            if k["type"] == dr.KernelType.JIT) / 1e3)
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, flag)
    return img, first, min(warm), min(kern), min(cpu)


def coverage_mask(scene) -> np.ndarray:
    """(H, W) bool: the camera ray through each pixel centre hits a shape."""
    import drjit as dr
    import mitsuba as mi

    sensor = scene.sensors()[0]
    w, h = (int(v) for v in sensor.film().crop_size())
    y, x = np.mgrid[0:h, 0:w]
    pos = mi.Point2f(mi.Float(((x + 0.5) / w).ravel()), mi.Float(((y + 0.5) / h).ravel()))
    n = w * h
    ray, _ = sensor.sample_ray(mi.Float(np.zeros(n)), mi.Float(np.full(n, 0.5)), pos,
                               mi.Point2f(mi.Float(np.full(n, 0.5)), mi.Float(np.full(n, 0.5))))
    valid = scene.ray_intersect(ray).is_valid()
    dr.eval(valid)
    return np.array(valid).reshape(h, w)


def render_albedo(scene, spp: int, seed: int = 0) -> np.ndarray:
    """(H, W, 3) diffuse reflectance at each pixel: Mitsuba's ``aov`` integrator, ``albedo:albedo``."""
    import drjit as dr
    import mitsuba as mi

    aov = mi.load_dict({"type": "aov", "aovs": "albedo:albedo"})
    alb = mi.render(scene, integrator=aov, spp=spp, seed=seed)
    dr.eval(alb)
    return np.array(alb)[..., :3]
