"""``steradian spectral [-o DIR] [--quick]``: the spectral composition study (colour under real
illuminants, rendered in spectral and in RGB, against the exact colorimetry)."""

from __future__ import annotations

import os
import shlex
import sys
import time
from pathlib import Path

from ..errors import SteradianError
from ..outputs import check_writable, output_set
from .options import seed_arg

__all__ = ["register", "run_spectral"]


def register(sub) -> None:
    p = sub.add_parser("spectral", help="colour under real illuminants: spectral against RGB renders; writes a report",
                       description="Render the ColorChecker scene (scenes/spectral/colorchecker.xml) under CIE A, "
                                   "D65, FL2, FL7, FL11 and LED-B3 in llvm_ad_spectral and llvm_ad_rgb, compare each "
                                   "patch with the exact colorimetry (CIE XYZ, CIELAB, CIEDE2000), and write "
                                   "DIR/index.html, DIR/report.md and DIR/results.json.")
    p.add_argument("-o", "--output", type=Path, default=Path("out/spectral"), help="report folder (out/spectral)")
    p.add_argument("--quick", action="store_true", help="the small budget (64 spp x 8 passes instead of 512 x 16)")
    p.add_argument("--illuminants", default=None, metavar="NAMES",
                   help="comma-separated subset of A, D65, FL2, FL7, FL11, LED-B3 (default all)")
    p.add_argument("--seed", type=seed_arg, default=0, help="seed (default 0)")
    p.add_argument("--no-progress", action="store_true", help="no line per render")
    p.set_defaults(func=run_spectral)


def _illuminants(text: str | None) -> tuple[str, ...]:
    from ..colorimetry import ILLUMINANTS

    if text is None:
        return ILLUMINANTS
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    bad = [n for n in names if n not in ILLUMINANTS]
    if bad or not names:
        raise SteradianError(f"--illuminants {text!r}: allowed names {', '.join(ILLUMINANTS)} (comma-separated)")
    return names


def run_spectral(args) -> int:
    from ..compare.spectral import cases, judge, report, run
    from ..compare.stability import load_note, machine
    from ..paths import scene

    names = _illuminants(args.illuminants)
    check_writable(args.output, folder=True)  # before the renders
    budget = cases.BUDGETS["quick" if args.quick else "full"]
    path = scene(cases.SCENE)
    patches = cases.patches(path)
    load, t0 = os.getloadavg(), time.perf_counter()
    raw = run.run_study(path, budget, args.seed, names, patches, None if args.no_progress else
                        (lambda text: print(text, flush=True)))
    judged = judge.judge_study(patches, {n: cases.light(path, n) for n in names}, raw)
    seconds = time.perf_counter() - t0
    command = "steradian " + shlex.join(sys.argv[1:]) if sys.argv[1:2] == ["spectral"] else "steradian spectral"
    meta = {"command": command,
            "machine": machine() + load_note(load, os.getloadavg(), seconds), "seconds": seconds, "seed": args.seed,
            "budget": {"spp": budget.spp, "passes": budget.passes, "ladder": list(budget.ladder)},
            "budget_text": f"{budget.spp} spp x {budget.passes} passes per light and variant, seed {args.seed}; "
                           f"{seconds:.1f} s in all"}
    with output_set():
        out = report.write_report(args.output, patches, judged, meta)
    for row in report.summary_rows(judged):
        print("  ".join(str(v) for v in row))
    print(f"wrote {out['html']} and {out['json']} ({seconds:.1f} s)")
    return 0
