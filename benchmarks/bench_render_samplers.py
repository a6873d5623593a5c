"""``steradian render`` with each sampler on the showcase at the ``make render`` settings: time and the
median per-pixel relative standard error, interleaved rounds, ratios against independent in the same run.

Usage::

    .venv/bin/python benchmarks/bench_render_samplers.py [--rounds 2] [--spp 392] [--passes 8]

Each round renders scenes/demo/showcase.xml at 240 x 160 once per sampler (independent, multijitter,
orthogonal, and auto with the sampler it chose; in that order, so that a change of the machine's load
falls on every sampler alike), through
the command itself (``steradian.commands.main``: the planned variant, launches, the reliability flag).
Reported per sampler: the render's own seconds (the header's ``render_seconds``; the median over rounds), the
median over the pixels with Monte Carlo noise of stderr / value (channel means; in brackets over all lit
pixels, the exact ones included), the share ``radiance_stderr_reliable`` flags, and
the time to a median of 1 %: seconds x (median / 0.01)^2 (1 / sqrt(n) convergence; a stratified sampler
converges at least that fast, so its figure is an upper bound). Prints a Markdown table.

``--one-pass``: instead, ``auto``'s one-pass case on every scene of ``bench_time_to_error.SAMPLER_SCENES``
at 32 x 32: one render of 256 spp (Mitsuba's ``render``, after a compiling warm-up) per sampler,
independent and multijitter alternating for ``--rounds`` rounds with other seeds; its relative RMS error
against the cached calibration reference (the reference's variance subtracted, as in
``_convergence.relative_mse``) and its time (``dr.eval`` + ``dr.sync_thread``); the time to 1 %:
median time x (RMS error / 0.01)^2, and its ratio to independent's in the same run.

``--error-bars``: ``auto``'s case with error bars on every scene of ``bench_time_to_error.SAMPLER_SCENES``
at 32 x 32 (``--res``; other sizes with the stated errors, or ``--reference``): renders of ``--passes``
(default here 16) passes of ``--spp`` spp per pass (default here 196)
through ``steradian.render.render_passes`` with the sampler's launches (``samplers.launch_counts``;
orthogonal with launches of at most ``--launches`` spp, default 49, ``samplers.ORTHOGONAL_LAUNCH``) and the
heavy-tail flag (``reliability.TailStatistics``), after a compiling warm-up, the samplers alternating
for ``--rounds`` rounds (default here 3) with other seeds. Per render against the cached calibration
reference (its variance in z and subtracted from the squared error): the relative RMS error, the time
(the passes' seconds), the coverage of |z| < 2 over the lit values with Monte Carlo noise (all, and
those the flag keeps; Student t with K - 1 dof beside it) and the share flagged; the time to 1 %:
median time x mean relative MSE / 1e-4, and its ratio to independent's in the same run.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
KINDS = ("independent", "multijitter", "orthogonal", "auto")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--spp", type=int, default=392)
    ap.add_argument("--passes", type=int, default=8)
    ap.add_argument("--one-pass", action="store_true", help="auto's one-pass case on the bundled scenes")
    ap.add_argument("--error-bars", action="store_true", help="auto's case with error bars on the bundled scenes")
    ap.add_argument("--scenes", default=None, help="--error-bars: SAMPLER_SCENES separated by ';' (default all)")
    ap.add_argument("--res", type=int, default=32, help="--error-bars: image side; other than 32 (the cached "
                    "reference's), the errors are the stated ones (mean stderr^2), no coverage")
    ap.add_argument("--reference", action="store_true", help="--error-bars at --res other than 32: render and "
                    "cache the calibration reference at that size (65536 spp per pixel: minutes per scene)")
    ap.add_argument("--launches", default="49", help="--error-bars: orthogonal's largest launches to compare, "
                    "comma-separated (samplers.ORTHOGONAL_LAUNCH)")
    args = ap.parse_args(argv)
    if args.one_pass:
        return one_pass(max(args.rounds, 5))
    if args.error_bars:
        given = {a.split("=")[0] for a in (argv if argv is not None else sys.argv[1:])}
        return error_bars(args.rounds if "--rounds" in given else 3, args.spp if "--spp" in given else 196,
                          args.passes if "--passes" in given else 16, args.scenes, args.res,
                          [int(c) for c in args.launches.split(",")], args.reference)
    from steradian import exr
    from steradian.commands import main as cli

    load0 = os.getloadavg()[0]
    runs, chosen = {k: [] for k in KINDS}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.rounds):
            for kind in KINDS:
                out = Path(tmp) / f"{kind}.exr"
                assert cli(["render", str(ROOT / "scenes/demo/showcase.xml"), "-D", "width=240", "-D", "height=160",
                            "--spp", str(args.spp), "--passes", str(args.passes), "--sampler-type", kind, "-o",
                            str(out), "--no-progress", "--no-preview"]) == 0
                f = exr.read(out)
                chosen[kind] = [d["choice"] for d in f.header["model"]["decisions"] if d["topic"] == "sampler"][0]
                m = f["radiance"].data.astype(np.float64).mean(-1)
                se = f["radiance_stderr"].data.astype(np.float64).mean(-1)
                lit, noisy = m > 0, (m > 0) & (se > 0)  # noisy: not exact (the sky seen directly is, in RGB)
                runs[kind].append((float(f.header["render_seconds"]), float(np.median(se[noisy] / m[noisy])),
                                   float(f.header["stderr_reliable"]["unreliable_share"]),
                                   float(np.median(se[lit] / m[lit]))))
    print(f"showcase 240 x 160, {args.spp} spp in {args.passes} passes, {args.rounds} interleaved rounds; load "
          f"average {load0:.1f} at the start, {os.getloadavg()[0]:.1f} at the end\n")
    print("| sampler | render seconds (rounds) | median relative stderr, pixels with noise (all pixels) | flagged | "
          "time to 1 % median | / independent |")
    print("|---|---|---:|---:|---:|---:|")
    t_ind = None
    for kind in KINDS:
        secs = [r[0] for r in runs[kind]]
        rel, flagged = np.median([r[1] for r in runs[kind]]), np.median([r[2] for r in runs[kind]])
        rel_all = np.median([r[3] for r in runs[kind]])
        t1 = float(np.median(secs)) * (rel / 0.01) ** 2
        t_ind = t1 if kind == "independent" else t_ind
        name = kind if kind != "auto" else f"auto ({chosen[kind]})"
        print(f"| {name} | {', '.join(f'{s:.2f}' for s in secs)} | {rel:.4f} ({rel_all:.4f}) | {flagged:.3f} | "
              f"{t1:.1f} s | {t1 / t_ind:.2f} |")
    return 0


def one_pass(rounds: int) -> int:
    import time

    import drjit as dr
    import steradian

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import bench_time_to_error as tte

    load0 = os.getloadavg()[0]
    print(f"one pass of 256 spp at 32 x 32, {rounds} interleaved rounds\n")
    print("| scene | independent: RMS error, time | multijitter: RMS error, time | time to 1 %, multijitter / "
          "independent |\n|---|---|---|---:|")
    ratios = []
    for label, (_, _, variant) in tte.SAMPLER_SCENES.items():
        mi = steradian.set_variant(variant)
        mi.set_log_level(mi.LogLevel.Error)
        key = {"group": "samplers", "scene": label, "res": 32, "variant": variant, "sampler": "multijitter"}
        k, n = tte.CALIBRATION_REFERENCE
        scenes = {kind: tte.sampler_scene(mi, label, kind, 32) for kind in ("independent", "multijitter")}
        ref, var = tte.cached_reference(key, tte.reference_fn(mi, scenes["multijitter"]), k * n, k)
        got = {kind: ([], []) for kind in scenes}
        for kind, sc in scenes.items():  # the compiling warm-up
            dr.eval(mi.render(sc, spp=256, seed=0))
            dr.sync_thread()
        for r in range(rounds):
            for kind, sc in scenes.items():
                t0 = time.perf_counter()
                img = mi.render(sc, spp=256, seed=1 + r)
                dr.eval(img)
                dr.sync_thread()
                got[kind][1].append(time.perf_counter() - t0)
                x = np.asarray(img, np.float64)
                got[kind][0].append(max(float(np.mean((x - ref) ** 2 - var)), 0.0) / float(np.mean(ref ** 2)))
        t1 = {kind: float(np.median(t)) * np.mean(e) / 1e-4 for kind, (e, t) in got.items()}
        ratios.append(t1["multijitter"] / t1["independent"])
        cells = [f"{np.sqrt(np.mean(e)):.4f}, {np.median(t) * 1e3:.0f} ms" for e, t in got.values()]
        print(f"| {label} | {cells[0]} | {cells[1]} | {ratios[-1]:.2f} |", flush=True)
    print(f"\nmedian ratio {np.median(ratios):.2f}, largest {max(ratios):.2f}; load average {load0:.1f} at the "
          f"start, {os.getloadavg()[0]:.1f} at the end")
    steradian.set_variant("llvm_ad_rgb")
    return 0


def error_bars(rounds: int, spp: int, passes: int, scenes: str | None, res: int = 32,
               launches=(49,), reference: bool = False) -> int:
    import functools

    import steradian
    from scipy import stats
    from steradian import reliability, render, samplers

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import bench_time_to_error as tte

    load0 = os.getloadavg()[0]
    kinds = [("independent", "independent", None)] + [(f"orthogonal <= {c}", "orthogonal", c) for c in launches]
    stated = res != 32 and not reference  # no reference at this size: the stated errors (calibrated where the 32 x 32 run says so)
    t_cover = 2 * stats.t.cdf(2, passes - 1) - 1
    labels = [s.strip() for s in scenes.split(";")] if scenes else list(tte.SAMPLER_SCENES)
    print(f"{passes} passes of {spp} spp at {res} x {res}, {rounds} interleaved rounds; coverage of |z| < 2 "
          f"(Student t with {passes - 1} dof: {t_cover:.3f})\n")
    if stated:
        print(f"(no reference at {res} x {res}: RMS error = sqrt(mean stderr^2 / mean value^2), the stated error; "
              "the median column: median over the pixels with noise of stderr / value; no coverage)\n")
    cover = "median relative stderr | -" if stated else "coverage (all) | coverage (unflagged)"
    print(f"| scene | sampler | launches per pass | RMS error | seconds (median) | {cover} | flagged | time to 1 % | "
          "/ independent |\n|---|---|---|---:|---:|---:|---:|---:|---:|---:|")
    ratios = {name: [] for name, _, _ in kinds[1:]}
    kept = samplers.ORTHOGONAL_LAUNCH
    try:
        for label in labels:
            variant = tte.SAMPLER_SCENES[label][2]
            mi = steradian.set_variant(variant)
            mi.set_log_level(mi.LogLevel.Error)
            key = {"group": "samplers", "scene": label, "res": res, "variant": variant, "sampler": "multijitter"}
            k, n = tte.CALIBRATION_REFERENCE
            if not stated:
                ref, var = tte.cached_reference(key, tte.reference_fn(mi, tte.sampler_scene(mi, label, "multijitter",
                                                                                              res)), k * n, k)
                lit = ref > 1e-4 * ref.max()
            fns = {kind: tte.reference_fn(mi, tte.sampler_scene(mi, label, kind, res))
                   for kind in ("independent", "orthogonal")}
            got = {name: ([], [], [], [], []) for name, _, _ in kinds}
            for r in range(rounds + 1):  # round 0: the compiling warm-up, not counted
                for name, kind, cap in kinds:
                    samplers.ORTHOGONAL_LAUNCH = cap or kept
                    tails = reliability.TailStatistics(3)
                    out = render.render_passes(fns[kind], spp * passes, passes, seed=7_919 * (r + 1), progress=False,
                                               lanes=res * res, chunk=functools.partial(samplers.launch_counts, kind),
                                               tails=tails)
                    if r == 0:
                        continue
                    m, se = (np.asarray(a, np.float64) for a in (out.mean, out.stderr))
                    e = got[name]
                    e[1].append(out.seconds)
                    e[4].append(float(1 - tails.reliable()[..., 0].mean()))
                    if stated:
                        c, sc = m.mean(-1), se.mean(-1)
                        noisy = (c > 0) & (sc > 0)
                        e[0].append(float(np.mean(se ** 2) / np.mean(m ** 2)))
                        e[2].append(float(np.median(sc[noisy] / c[noisy])))
                        e[3].append(float("nan"))  # printed as "-"
                        continue
                    noisy = lit & ((se > 0) | (var > 0))
                    ok = noisy & (tails.reliable()[..., :1] > 0)
                    z = (m - ref) / np.sqrt(se ** 2 + var + 1e-300)
                    e[0].append(max(float(np.mean((m - ref) ** 2 - var)), 0.0) / float(np.mean(ref ** 2)))
                    e[2].append(float(np.mean(np.abs(z[noisy]) < 2)))
                    e[3].append(float(np.mean(np.abs(z[ok]) < 2)))
            t1 = {name: float(np.median(e[1])) * np.mean(e[0]) / 1e-4 for name, e in got.items()}
            for name, kind, cap in kinds:
                samplers.ORTHOGONAL_LAUNCH = cap or kept
                e = got[name]
                split = samplers.launch_counts(kind, spp, res * res)
                if name != "independent":
                    ratios[name].append(t1[name] / t1["independent"])
                shown = "+".join(map(str, split)) if len(set(split)) > 1 else f"{len(split)} x {split[0]}"
                print(f"| {label} | {name} | {shown} "
                      f"| {np.sqrt(np.mean(e[0])):.4f} | {np.median(e[1]):.3f} | {np.mean(e[2]):.4f} | "
                      f"{'-' if stated else f'{np.mean(e[3]):.3f}'} | {np.mean(e[4]):.3f} | {t1[name]:.3g} s | "
                      f"{t1[name] / t1['independent']:.2f} |", flush=True)
    finally:
        samplers.ORTHOGONAL_LAUNCH = kept
    for name, r in ratios.items():
        print(f"\n{name} / independent, time to 1 %: median {np.median(r):.2f}, largest {max(r):.2f}", end="")
    print(f"\n\nload average {load0:.1f} at the start, {os.getloadavg()[0]:.1f} at the end")
    steradian.set_variant("llvm_ad_rgb")
    return 0


if __name__ == "__main__":
    sys.exit(main())
