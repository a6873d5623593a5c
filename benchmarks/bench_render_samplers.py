"""``steradian render`` with each sampler on the showcase at the ``make render`` settings: time and the
median per-pixel relative standard error, interleaved rounds, ratios against independent in the same run.

Usage::

    .venv/bin/python benchmarks/bench_render_samplers.py [--rounds 2] [--spp 392] [--passes 8]

Each round renders scenes/demo/showcase.xml at 240 x 160 once per sampler (independent, multijitter,
orthogonal; in that order, so that a change of the machine's load falls on every sampler alike), through
the command itself (``steradian.commands.main``: the planned variant, launches, the reliability flag).
Reported per sampler: the render's own seconds (the header's ``render_seconds``; the median over rounds), the
median over the pixels of stderr / value (channel means), the share ``radiance_stderr_reliable`` flags, and
the time to a median of 1 %: seconds x (median / 0.01)^2 (1 / sqrt(n) convergence; a stratified sampler
converges at least that fast, so its figure is an upper bound). Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
KINDS = ("independent", "multijitter", "orthogonal")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--spp", type=int, default=392)
    ap.add_argument("--passes", type=int, default=8)
    args = ap.parse_args(argv)
    from steradian import exr
    from steradian.commands import main as cli

    load0 = os.getloadavg()[0]
    runs = {k: [] for k in KINDS}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.rounds):
            for kind in KINDS:
                out = Path(tmp) / f"{kind}.exr"
                assert cli(["render", str(ROOT / "scenes/demo/showcase.xml"), "-D", "width=240", "-D", "height=160",
                            "--spp", str(args.spp), "--passes", str(args.passes), "--sampler-type", kind, "-o",
                            str(out), "--no-progress", "--no-preview"]) == 0
                f = exr.read(out)
                m = f["radiance"].data.astype(np.float64).mean(-1)
                se = f["radiance_stderr"].data.astype(np.float64).mean(-1)
                lit = m > 0
                runs[kind].append((float(f.header["render_seconds"]), float(np.median(se[lit] / m[lit])),
                                   float(f.header["stderr_reliable"]["unreliable_share"])))
    print(f"showcase 240 x 160, {args.spp} spp in {args.passes} passes, {args.rounds} interleaved rounds; load "
          f"average {load0:.1f} at the start, {os.getloadavg()[0]:.1f} at the end\n")
    print("| sampler | render seconds (rounds) | median relative stderr | flagged | time to 1 % median | "
          "/ independent |")
    print("|---|---|---:|---:|---:|---:|")
    t_ind = None
    for kind in KINDS:
        secs = [r[0] for r in runs[kind]]
        rel, flagged = np.median([r[1] for r in runs[kind]]), np.median([r[2] for r in runs[kind]])
        t1 = float(np.median(secs)) * (rel / 0.01) ** 2
        t_ind = t1 if kind == "independent" else t_ind
        print(f"| {kind} | {', '.join(f'{s:.2f}' for s in secs)} | {rel:.4f} | {flagged:.3f} | {t1:.1f} s | "
              f"{t1 / t_ind:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
