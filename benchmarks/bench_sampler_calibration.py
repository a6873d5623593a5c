"""Why the stratified samplers' error bars over 16 passes are less well calibrated: the checks behind
docs/performance.md ("Calibration, measured again").

Usage::

    .venv/bin/python benchmarks/bench_sampler_calibration.py [--scene area]

On one scene of ``bench_time_to_error.SAMPLER_SCENES`` at 32 x 32, against its two cached references
(independent, 16384 spp in 16 passes; multijitter per pass, 65536 spp in 64 passes):

1. Per sampler, renders A and B of 16 passes of 16 spp (other seeds): mean z^2 of A against each reference
   and the share of it in the top 1 % of pixels; mean z^2 of A - B (no reference: both error bars); the
   mean correlation over the pixels of two passes' residuals (passes of A, against the multijitter
   reference). Independent replicates give correlation about 0 and A - B about 1.
2. Multijitter's render A, its lit pixels binned by relative standard error: coverage of |z| < 2, the
   mean sample skewness of the passes and the mean z.
3. 256 spp as K passes of 256 / K (K = 16, 32, 64), 3 renders each, independent and multijitter, on the
   scene and on the glossy one: coverage of |z| < 2 against the multijitter reference (Student t's value
   beside it).

Prints Markdown; figures and the command are kept in docs/performance.md.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_time_to_error as tte  # noqa: E402

RES = 32


def _refs(mi, label):
    variant = tte.SAMPLER_SCENES[label][2]
    key = {"group": "samplers", "scene": label, "res": RES, "variant": variant}
    k, n = tte.CALIBRATION_REFERENCE
    mj = tte.cached_reference(dict(key, sampler="multijitter"),
                              tte.reference_fn(mi, tte.sampler_scene(mi, label, "multijitter", RES)), k * n, k)
    ind = tte.cached_reference(key, tte.reference_fn(mi, tte.sampler_scene(mi, label, "independent", RES)), 16384, 16)
    return mj, ind


def _passes(mi, scene, n, k, seed):
    from steradian import render

    fn = tte.reference_fn(mi, scene)
    return np.stack([np.asarray(fn(render.pass_seed(seed, i), n), np.float64) for i in range(k)])


def _z(P, ref, var):
    k = P.shape[0]
    m, se2 = P.mean(0), P.var(0, ddof=1) / k
    lit = ref > 1e-4 * ref.max()
    noisy = lit & ((se2 > 0) | (var > 0))
    return ((m - ref) / np.sqrt(se2 + var + 1e-300)), noisy, se2


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="area")
    args = ap.parse_args(argv)
    import steradian
    from scipy import stats
    from steradian import samplers

    load0 = os.getloadavg()[0]
    mi = steradian.set_variant(tte.SAMPLER_SCENES[args.scene][2])
    mi.set_log_level(mi.LogLevel.Error)
    (ref, var), (iref, ivar) = _refs(mi, args.scene)
    print(f"## {args.scene}, 32 x 32\n\n| sampler | mean z^2 vs independent ref (top 1 % share) | vs multijitter ref "
          "(top 1 % share) | A - B mean z^2 | pass residual correlation |\n|---|---:|---:|---:|---:|")
    keep = {}
    for kind in ("independent", "stratified", "multijitter", "orthogonal"):
        scene = tte.sampler_scene(mi, args.scene, kind, RES)
        n = samplers.mitsuba_count(kind, 16)
        A, B = _passes(mi, scene, n, 16, 10_007), _passes(mi, scene, n, 16, 20_011)
        keep[kind] = A
        cells = []
        for r, v in ((iref, ivar), (ref, var)):
            z, noisy, _ = _z(A, r, v)
            z2 = np.sort(z[noisy] ** 2)[::-1]
            cells.append(f"{z2.mean():.2f} ({z2[:max(1, z2.size // 100)].sum() / z2.sum():.2f})")
        ma, va = A.mean(0), A.var(0, ddof=1) / 16
        mb, vb = B.mean(0), B.var(0, ddof=1) / 16
        lit = ref > 1e-4 * ref.max()
        both = lit & ((va > 0) | (vb > 0))
        ab = float(np.mean(((ma - mb) ** 2 / (va + vb + 1e-300))[both]))
        c = np.corrcoef((A - ref).reshape(16, -1))[np.triu_indices(16, 1)].mean()
        print(f"| {kind} | {cells[0]} | {cells[1]} | {ab:.2f} | {c:+.4f} |", flush=True)
    P = keep["multijitter"]
    z, noisy, se2 = _z(P, ref, var)
    rel = np.sqrt(se2) / np.maximum(ref, 1e-300)
    g1 = stats.skew(P, axis=0)
    print("\nmultijitter, 16 x 16 spp, pixels by relative standard error:\n\n| relative stderr | pixels | "
          "coverage | mean skewness | mean z |\n|---|---:|---:|---:|---:|")
    for lo, hi in ((1e-3, 1e-2), (1e-2, 3e-2), (3e-2, np.inf)):
        sel = noisy & (rel >= lo) & (rel < hi) & (se2 > 0)
        if sel.any():
            print(f"| [{lo:g}, {hi:g}) | {sel.sum()} | {np.mean(np.abs(z[sel]) < 2):.3f} | {np.mean(g1[sel]):+.2f} | "
                  f"{z[sel].mean():+.2f} |")
    print("\n256 spp as K x 256 / K, coverage of |z| < 2 (3 renders) against the multijitter reference:\n\n"
          "| scene | sampler | K = 16 | K = 32 | K = 64 |\n|---|---|---:|---:|---:|")
    for label in dict.fromkeys([args.scene, "glossy"]):
        mi = steradian.set_variant(tte.SAMPLER_SCENES[label][2])
        mi.set_log_level(mi.LogLevel.Error)
        (ref, var), _ = _refs(mi, label)
        for kind in ("independent", "multijitter"):
            scene = tte.sampler_scene(mi, label, kind, RES)
            cells = []
            for k in (16, 32, 64):
                cov = []
                for s in range(3):
                    z, noisy, _ = _z(_passes(mi, scene, 256 // k, k, 30_011 + 101 * s), ref, var)
                    cov.append(np.mean(np.abs(z[noisy]) < 2))
                cells.append(f"{np.mean(cov):.3f} (t {2 * stats.t.cdf(2, k - 1) - 1:.3f})")
            print(f"| {label} | {kind} | {' | '.join(cells)} |", flush=True)
    print(f"\nload average {load0:.1f} at the start, {os.getloadavg()[0]:.1f} at the end")
    steradian.set_variant("llvm_ad_rgb")
    return 0


if __name__ == "__main__":
    sys.exit(main())
