"""``steradian validate [--quick] [--cases PATTERN] [-o DIR]``: the analytic validation suite.

Runs every validation case (scenes/validation/*.json), writes DIR/index.html,
DIR/report.md and DIR/results.json. Exit 0 when every check passes, 1 when
any fails (cases that cannot run here are skipped and listed).
"""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

from ..errors import SteradianError
from ..outputs import check_writable
from .options import seed_arg

__all__ = ["EXIT_FAIL", "register", "run_validate"]

EXIT_FAIL = 1


def register(sub) -> None:
    p = sub.add_parser("validate", help="run the analytic validation suite and write a report",
                       description="Render every validation case, judge it against its analytic value "
                                   "(z-test with a Sidak bound AND a relative tolerance) and write "
                                   "DIR/index.html, DIR/report.md and DIR/results.json.")
    p.add_argument("--quick", action="store_true", help="the quick settings (CI; under 30 s on an idle 2-core machine)")
    p.add_argument("--cases", default=None, metavar="PATTERN",
                   help="only cases whose name matches (fnmatch, or a substring; comma-separated alternatives)")
    p.add_argument("-o", "--output", type=Path, default=Path("out/validation"), help="report folder (out/validation)")
    p.add_argument("--seed", type=seed_arg, default=0, help="base seed (default 0)")
    p.add_argument("--variant", default=None, help="Mitsuba variant (default llvm_ad_rgb)")
    p.add_argument("--alpha", type=float, default=None, help="family-wise false-failure probability (default 0.01)")
    p.add_argument("--no-studies", action="store_true", help="skip the convergence and speed-accuracy charts")
    p.add_argument("--case-dir", type=Path, default=None,
                   help="folder of case files (*.json beside their XML; default the bundled scenes/validation)")
    p.add_argument("--list", action="store_true", help="list the cases and exit")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run_validate)


def _printer(progress: bool):
    """print, or tqdm.write while a progress bar is shown (so that the bar is redrawn below the line)."""
    if not progress:
        return lambda line: print(line, flush=True)
    from tqdm import tqdm

    return lambda line: tqdm.write(line, file=sys.stdout)


def _print_case(say, case, results) -> None:
    """One line per case as it finishes; a failing check adds its own line."""
    from ..compare.reporting import check_label

    labels = {c["name"]: check_label(c) for c in case.checks}
    n_pass = sum(r.verdict.passed for r in results)
    seconds = results[0].case_seconds if results else 0.0  # the whole case: loading, expectations, measurement
    worst = max(results, key=lambda r: abs(r.verdict.z) if r.verdict.z == r.verdict.z else float("inf"))
    mark = "pass" if n_pass == len(results) else "FAIL"
    say(f"{mark:4s}  {case.name}: {n_pass}/{len(results)} checks, largest |z| {abs(worst.verdict.z):.2f} "
        f"(bound {worst.verdict.bound:.2f}), {seconds:.1f} s")
    for r in results:
        if not r.verdict.passed:
            v = r.verdict
            say(f"      {labels.get(r.check, r.check)}: {r.value:.6g} +- {r.stderr:.2g} vs {r.analytic:.6g} "
                f"{r.units} (z {v.z:+.2f}, rel {v.rel_error:.1e})  [{v.reason}]")


def run_validate(args) -> int:
    # Imported here: every command builds this parser, and scipy is slow to import.
    from .. import backend
    from ..compare import stats, validation

    mode = "quick" if args.quick else "full"
    if args.case_dir is not None and not args.case_dir.is_dir():
        raise SteradianError(f"--case-dir {args.case_dir}: not a folder (give a folder of *.json case files "
                             "beside their XML scenes)")
    every = validation.load_cases(args.case_dir)  # checks every case file before anything runs
    cases = validation.select(every, args.cases, mode)
    if args.list:
        for c in cases:
            print(f"{c.name:36s} {c.measure:12s} {c.title}")
        return 0
    if not cases:
        if args.cases is not None:
            raise SteradianError(f"--cases {args.cases!r}: no {mode} case matches")
        where = f"--case-dir {args.case_dir}" if args.case_dir is not None else "scenes/validation"
        raise SteradianError(f"{where}: no case file with {mode!r} settings ({len(every)} cases in all)")
    check_writable(args.output, folder=True)  # before the suite runs
    alpha = stats.DEFAULT_ALPHA if args.alpha is None else args.alpha
    if not 0.0 < alpha < 1.0:
        raise SteradianError(f"--alpha {alpha}: must be in (0, 1)")
    backend.set_variant(args.variant or backend.DEFAULT_VARIANT)
    command = "steradian " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv else ""
    say = _printer(not args.no_progress)
    suite = validation.run_suite(cases, mode, args.seed, alpha, progress=not args.no_progress,
                                 studies=not args.no_studies, command=command,
                                 on_case=lambda case, res: _print_case(say, case, res),
                                 on_study=lambda study, name, s: say(f"study {study.replace('_', ' ')} {name}: "
                                                                     f"{s:.1f} s"))
    out = validation.write_outputs(suite, args.output)
    factor = suite.film_factor
    if factor != 1.0:
        print(f"{suite.variant}: analytic values are judged times {factor:.7f}, the film's reading of an rgb 1 "
              "emitter (rgb -> spectrum -> film round trip; docs/validation.md, Variants)")
    for name, why in suite.skipped:
        print(f"skip  {name}: {why}")
    for r in suite.failures:
        print(f"FAIL  {r.case}/{r.check}: {r.verdict.reason}")
    n_fail = len(suite.failures)
    print(f"{suite.m - n_fail}/{suite.m} checks pass, {len(suite.skipped)} cases skipped, "
          f"{suite.seconds:.1f} s; wrote {out['html']}, {out['markdown']}, {out['json']}")
    return 0 if suite.passed else EXIT_FAIL
