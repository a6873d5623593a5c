"""Render time of Gouraud shading (``gouraud``) against per-pixel flat and Phong shading.

Usage::

    .venv/bin/python benchmarks/bench_shading.py [--res 256] [--spp 16] [--repeats 5] [--warm-cache]

Scene: ``scenes/shading/sphere.xml`` (one point light, steradian's ``phong``
BSDF) with the icosphere levels of ``--levels`` (default 1, 3, 4),
rendered these ways in ``llvm_ad_rgb`` in this one process:

- phong (the baseline): vertex normals, Mitsuba's ``direct`` integrator;
- flat: ``face_normals=true``, ``direct``;
- facet: ``face_normals=true``, ``gouraud`` with ``interpolation=constant``
  (one value per face, lit at its centroid; cached per face);
- gouraud: vertex normals, steradian's ``gouraud`` integrator with its
  per-vertex cache (lighting once per vertex and light sample, then a gather
  and interpolation per camera ray: the rasterizer's cost model);
- gouraud-nocache: ``cache=false``, three light evaluations, three shadow
  rays and three BSDF evaluations per camera ray;
- intersect-only: a Python integrator that only intersects the camera rays
  (returns the normal's x): the floor every method pays.

Printed per method and mesh: the first render (tracing + compilation +
run), the median of ``--repeats`` warm renders, each ended by ``dr.eval``
and ``dr.sync_thread`` (wall time: includes the Python tracing of the
Python integrator, which Mitsuba's C++ ``direct`` does not pay), the median
kernel execution time of those renders (``dr.kernel_history``, JIT kernels
only), the median CPU time (user + system, all threads, ``getrusage``) of
a warm render, and the ratios to the baseline's on the same mesh. On a
machine shared with other work the wall and kernel times include waiting
for a core; the CPU time counts only the work done (plus any spinning of
the thread pool), so it is the steadier measure there. By default HOME points at a fresh temporary folder so that
compile times are real compilations, not ``~/.drjit`` cache hits
(``--warm-cache`` keeps the user's cache).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import sys
import tempfile
import time


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--res", type=int, default=256)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--levels", default="1,3,4", help="icosphere levels (comma separated; 0..4 are bundled)")
    ap.add_argument("--warm-cache", action="store_true")
    args = ap.parse_args(argv)
    if not args.warm_cache:
        os.environ["HOME"] = tempfile.mkdtemp(prefix="bench_shading_")

    import drjit as dr

    import steradian
    from steradian import paths

    mi = steradian.set_variant("llvm_ad_rgb")

    class IntersectOnly(mi.SamplingIntegrator):
        def __init__(self, props):
            mi.SamplingIntegrator.__init__(self, props)

        def sample(self, scene, sampler, ray, medium=None, active=True):
            si = scene.ray_intersect(ray, active)
            return mi.Spectrum(dr.select(si.is_valid(), si.n.x, 0.0)), si.is_valid(), []

        def aov_names(self):
            return []

    mi.register_integrator("benchintersect", lambda props: IntersectOnly(props))
    methods = {"phong": {"integrator": "direct", "face_normals": "false"},
               "flat": {"integrator": "direct", "face_normals": "true"},
               "facet": {"integrator": "direct", "face_normals": "true"},
               "gouraud": {"integrator": "gouraud", "face_normals": "false"},
               "gouraud-nocache": {"integrator": "gouraud", "face_normals": "false"},
               "intersect-only": {"integrator": "benchintersect", "face_normals": "false"}}
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    print(f"{mi.variant()}, {args.res}x{args.res}, {args.spp} spp, median of {args.repeats}; "
          f"{os.cpu_count()} CPU threads")
    print(f"{'mesh':14s} {'method':16s} {'first s':>8s} {'warm ms':>8s} {'vs phong':>9s} {'kernel ms':>10s} "
          f"{'vs phong':>9s} {'CPU ms':>8s} {'vs phong':>9s}")

    def cpu():
        r = resource.getrusage(resource.RUSAGE_SELF)
        return r.ru_utime + r.ru_stime
    for level in [int(v) for v in args.levels.split(",")]:
        base = kbase = cbase = None
        for name, params in methods.items():
            scene = mi.load_file(str(paths.scene("shading/sphere.xml")), res=str(args.res), spp=str(args.spp),
                                 mesh=f"meshes/icosphere_{level}.ply", **params)
            integrator = {"gouraud-nocache": {"type": "gouraud", "cache": False},
                          "facet": {"type": "gouraud", "interpolation": "constant"}}.get(name)
            integrator = mi.load_dict(integrator) if integrator else None
            t0 = time.perf_counter()
            img = mi.render(scene, integrator=integrator, seed=0)
            dr.eval(img)
            dr.sync_thread()
            first = time.perf_counter() - t0
            warm, kern, cpus = [], [], []
            dr.kernel_history()  # clear
            for i in range(args.repeats):
                t0, c0 = time.perf_counter(), cpu()
                img = mi.render(scene, integrator=integrator, seed=i + 1)
                dr.eval(img)
                dr.sync_thread()
                warm.append(time.perf_counter() - t0)
                cpus.append(cpu() - c0)
                kern.append(sum(k["execution_time"] for k in dr.kernel_history()
                                if k["type"] == dr.KernelType.JIT) / 1e3)
            med, kmed, cmed = statistics.median(warm), statistics.median(kern), statistics.median(cpus)
            if name == "phong":
                base, kbase, cbase = med, kmed, cmed
            print(f"icosphere_{level:<4d} {name:16s} {first:8.3f} {1e3 * med:8.1f} {med / base:9.2f} "
                  f"{1e3 * kmed:10.1f} {kmed / kbase:9.2f} {1e3 * cmed:8.1f} {cmed / cbase:9.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
