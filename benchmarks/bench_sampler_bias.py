"""Per-pixel bias of Mitsuba's samplers run per pass: many passes of few spp against a converged reference.

Usage::

    .venv/bin/python benchmarks/bench_sampler_bias.py [--scenes area,Cornell box] [--passes 1024] [--spp 16]

Each pass is an unbiased estimate only if the sampler's points are uniform in every dimension *jointly*
within a pass. With K = 1024 passes of 16 spp (16384 spp, each pass its own seed) the per-pixel mean's
standard error is small enough to show a bias that 16 passes hide: mean z^2 per pixel (lit pixels with
noise) against the calibration reference of ``bench_time_to_error.py`` (multijitter per pass, 65536 spp in
64 passes; cached) and against its independent reference (16384 spp in 16 passes), both variances in the
denominator. An unbiased sampler gives about 1 (Student t with K - 1 dof); a bias of b standard errors
adds b^2. Prints a Markdown table; figures and the command are kept in docs/performance.md.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_time_to_error as tte  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default="area,Cornell box", help="comma-separated scenes of bench_time_to_error's "
                    "SAMPLER_SCENES: " + ", ".join(tte.SAMPLER_SCENES))
    ap.add_argument("--passes", type=int, default=1024)
    ap.add_argument("--spp", type=int, default=16)
    args = ap.parse_args(argv)
    import steradian
    from steradian import render, samplers

    load0, res = os.getloadavg()[0], 32
    print("| scene | sampler | spp per pass | mean z^2 vs multijitter reference | vs independent reference | "
          "mean z | image-mean relative difference |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for label in [s.strip() for s in args.scenes.split(",") if s.strip()]:
        variant = tte.SAMPLER_SCENES[label][2]
        mi = steradian.set_variant(variant)
        mi.set_log_level(mi.LogLevel.Error)
        key = {"group": "samplers", "scene": label, "res": res, "variant": variant}
        base = tte.sampler_scene(mi, label, "independent", res)
        refs = [tte.cached_reference(dict(key, sampler="multijitter"),
                                     tte.reference_fn(mi, tte.sampler_scene(mi, label, "multijitter", res)),
                                     tte.CALIBRATION_REFERENCE[0] * tte.CALIBRATION_REFERENCE[1],
                                     tte.CALIBRATION_REFERENCE[0]),
                tte.cached_reference(key, tte.reference_fn(mi, base), 16384, 16)]
        for kind in tte.SAMPLER_KINDS:
            scene = base if kind == "independent" else tte.sampler_scene(mi, label, kind, res)
            n = samplers.mitsuba_count(kind, args.spp)
            fn = tte.reference_fn(mi, scene)
            acc = render.Accumulator()
            for i in range(args.passes):
                acc.add(np.asarray(fn(render.pass_seed(55_555, i), n), np.float64), n)
            m, se = (np.asarray(a, np.float64) for a in acc.result())
            z2, zbar = [], None
            for ref, var in refs:
                lit = ref > 1e-4 * ref.max()
                noisy = lit & ((se > 0) | (var > 0))
                z = ((m - ref) / np.sqrt(se ** 2 + var + 1e-300))[noisy]
                z2.append(float(np.mean(z ** 2)))
                zbar = float(z.mean()) if zbar is None else zbar
            rel = (m.mean() - refs[0][0].mean()) / refs[0][0].mean()
            print(f"| {label} | {kind} | {n} | {z2[0]:.2f} | {z2[1]:.2f} | {zbar:+.3f} | {rel:+.1e} |", flush=True)
    print(f"\nload average {load0:.1f} at the start, {os.getloadavg()[0]:.1f} at the end")
    steradian.set_variant("llvm_ad_rgb")
    return 0


if __name__ == "__main__":
    sys.exit(main())
