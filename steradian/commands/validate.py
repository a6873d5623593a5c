"""``steradian validate [--quick] [--cases PATTERN] [-o DIR]``: the analytic validation suite.

Runs every validation case (scenes/validation/*.json), writes DIR/index.html,
DIR/report.md and DIR/results.json. Exit 0 when every check passes, 1 when
any fails (cases that cannot run here are skipped and listed), or with
``--strict`` when a ``--target-error`` was not reached.

The model options (``--variant auto``, ``--depth``, ``--target-error`` with
``--max-spp``/``--max-seconds``/``--strict``) are those of ``render`` and
``measure`` (steradian.model, steradian.targeting); each case's variant,
depth and target, with the reason, go into the outputs and onto the console.
"""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

from ..errors import SteradianError
from ..outputs import check_writable
from .cluster import add_scheduler_arg, cluster_line, open_cluster
from .options import EXIT_TARGET_MISSED, add_workers_arg, check_workers, depth_arg, seed_arg

__all__ = ["EXIT_FAIL", "register", "run_validate"]

EXIT_FAIL = 1


def register(sub) -> None:
    from ..targeting import DEFAULT_MAX_SECONDS, DEFAULT_MAX_SPP, MIN_TARGET_ERROR

    p = sub.add_parser("validate", help="run the analytic validation suite and write a report",
                       description="Render every validation case, judge it against its analytic value "
                                   "(z-test with a Sidak bound AND a relative tolerance) and write "
                                   "DIR/index.html, DIR/report.md and DIR/results.json.")
    p.add_argument("--quick", action="store_true", help="the quick settings (CI; under 30 s on an idle 2-core machine)")
    p.add_argument("--cases", default=None, metavar="PATTERN",
                   help="only cases whose name matches (fnmatch, or a substring; comma-separated alternatives)")
    p.add_argument("-o", "--output", type=Path, default=Path("out/validation"), help="report folder (out/validation)")
    p.add_argument("--seed", type=seed_arg, default=0, help="base seed (default 0)")
    p.add_argument("--variant", default="auto",
                   help="Mitsuba variant, or auto (the default): each case in the variant the plan picks for its "
                        "scene (mono for a grey scene, spectral for spectral data RGB would render off by "
                        "dE2000 >= 1, else RGB; as steradian plan decides). The bundled cases are grey and pass "
                        "in auto (mono) and in llvm_ad_rgb, the variant their tolerances were derived in "
                        "(docs/validation.md)")
    p.add_argument("--depth", type=depth_arg, default=None,
                   help="path max_depth for the cases rendered with the path integrator (-1: unbounded), or auto: "
                        "the plan's depth, bounding the light left out by min(--target-error, 1e-3); default the "
                        "case's integrator as written; a depth below the plan's gets a warning with the light it "
                        "leaves out")
    p.add_argument("--target-error", type=float, default=None, metavar="E",
                   help="instead of the quick/full spp: each Monte Carlo case's samples are sized for a relative "
                        "standard error <= E (rms over checks / mean |value|) by a pilot and a fresh final run "
                        "whose passes alone give the value and its error (the pilot is not reused); exact cases "
                        f"keep one sample. Allowed {MIN_TARGET_ERROR:g} <= E < 1")
    p.add_argument("--max-spp", type=int, default=None,
                   help=f"--target-error's cap on each case's final spp (default {DEFAULT_MAX_SPP})")
    p.add_argument("--max-seconds", type=float, default=None,
                   help=f"--target-error's cap on each case's time, from the pilot's speed (default "
                        f"{DEFAULT_MAX_SECONDS:g} s)")
    p.add_argument("--strict", action="store_true",
                   help=f"exit {EXIT_TARGET_MISSED} when a case's --target-error was not reached even if every "
                        "check passes (default: say so)")
    p.add_argument("--alpha", type=float, default=None, help="family-wise false-failure probability (default 0.01)")
    p.add_argument("--no-studies", action="store_true", help="skip the convergence and speed-accuracy charts")
    p.add_argument("--case-dir", type=Path, default=None,
                   help="folder of case files (*.json beside their XML; default the bundled scenes/validation)")
    p.add_argument("--list", action="store_true", help="list the cases and exit")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_workers_arg(p, "the cases and studies one after another in this process")
    add_scheduler_arg(p)
    p.set_defaults(func=run_validate)


def _printer(progress: bool):
    """print, or tqdm.write while a progress bar is shown (so that the bar is redrawn below the line)."""
    if not progress:
        return lambda line: print(line, flush=True)
    from tqdm import tqdm

    return lambda line: tqdm.write(line, file=sys.stdout)


def _print_case(say, case, results, model_lines: bool = False) -> None:
    """One line per case as it finishes; a failing check adds its own line; ``model_lines`` (a model
    option was given): the case's variant, depth and target with why, and any warning."""
    from ..compare.validation.report import check_label

    labels = {c["name"]: check_label(c) for c in case.checks}
    n_pass = sum(r.verdict.passed for r in results)
    seconds = results[0].case_seconds if results else 0.0  # the whole case: loading, expectations, measurement
    worst = max(results, key=lambda r: abs(r.verdict.z) if r.verdict.z == r.verdict.z else float("inf"))
    mark = "pass" if n_pass == len(results) else "FAIL"
    say(f"{mark:4s}  {case.name}: {n_pass}/{len(results)} checks, largest |z| {abs(worst.verdict.z):.2f} "
        f"(bound {worst.verdict.bound:.2f}), {seconds:.1f} s")
    first = results[0] if results else None
    if first is not None and model_lines:
        for d in first.model.get("decisions", []):
            say(f"      model: {d['topic']} {d['choice']} ({d['source']}: {d['why']})")
        for w in first.model.get("warnings", []):
            say(f"      warning: {w}")
        if first.target is not None:
            say(f"      {_target_line(first.target)}")
    for r in results:
        if not r.verdict.passed:
            v = r.verdict
            say(f"      {labels.get(r.check, r.check)}: {r.value:.6g} +- {r.stderr:.2g} vs {r.analytic:.6g} "
                f"{r.units} (z {v.z:+.2f}, rel {v.rel_error:.1e})  [{v.reason}]")


def _target_line(target: dict) -> str:
    """One line: the target, the error reached, the final spp; a cap or a miss says so."""
    if target.get("exact"):
        return f"target error {target['target_error']:g}: exact (delta lights, one sample per light)"
    achieved = target.get("achieved_error")
    line = (f"target error {target['target_error']:g}: achieved "
            f"{'unknown' if achieved is None else format(achieved, '.3g')} with {target['final_spp']} spp in "
            f"{target['final_passes']} passes (pilot {target['pilot']['spp']} spp, not reused)")
    if target.get("capped_by"):
        line += f"; capped by {target['capped_by']} (the target asked for {target['planned_spp']} spp)"
    return line + ("" if target["target_met"] else "; TARGET NOT MET")


def _model_ask(args):
    """The model options as a ModelAsk, checked (one line naming the option and its range) before any work."""
    from ..compare.validation.measure import ModelAsk
    from ..targeting import DEFAULT_MAX_SECONDS, DEFAULT_MAX_SPP, check_target

    if args.target_error is None:
        for name, value in (("--max-spp", args.max_spp), ("--max-seconds", args.max_seconds),
                            ("--strict", args.strict or None)):
            if value is not None:
                raise SteradianError(f"{name}: applies to --target-error, which was not given")
        return ModelAsk(args.variant, args.depth)
    max_spp = DEFAULT_MAX_SPP if args.max_spp is None else args.max_spp
    max_seconds = DEFAULT_MAX_SECONDS if args.max_seconds is None else args.max_seconds
    check_target(args.target_error, max_spp, max_seconds)
    return ModelAsk(args.variant, args.depth, args.target_error, max_spp, max_seconds)


def _check_depth(depth) -> None:
    if isinstance(depth, int) and depth < 1 and depth != -1:
        raise SteradianError(f"--depth {depth}: allowed -1 (unbounded), an integer >= 1 (the path's max_depth), "
                             "or auto")


def run_validate(args) -> int:
    # Imported here: every command builds this parser, and scipy is slow to import.
    from .. import backend
    from ..compare import stats, validation

    mode = "quick" if args.quick else "full"
    if args.case_dir is not None and not args.case_dir.is_dir():
        raise SteradianError(f"--case-dir {args.case_dir}: not a folder (give a folder of *.json case files "
                             "beside their XML scenes)")
    _check_depth(args.depth)
    check_workers(args.workers)
    ask = _model_ask(args)  # the model options, before anything is read or written
    # An unknown name fails here, before the suite runs; auto starts from (and returns to) the default.
    backend.set_variant(backend.DEFAULT_VARIANT if args.variant in (None, "auto") else args.variant)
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
    command = "steradian " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv else ""
    say = _printer(not args.no_progress)
    model_lines = args.variant is not None or args.depth is not None or args.target_error is not None
    with open_cluster(args, backend.DEFAULT_VARIANT) as cluster:  # --scheduler: the cases as Dask tasks
        suite = validation.run_suite(cases, mode, args.seed, alpha, progress=not args.no_progress,
                                     studies=not args.no_studies, command=command,
                                     on_case=lambda case, res: _print_case(say, case, res, model_lines),
                                     on_study=lambda study, name, s: say(f"study {study.replace('_', ' ')} "
                                                                         f"{name}: {s:.1f} s"),
                                     model=ask, workers=args.workers,
                                     executor=cluster.executor if cluster is not None else None)
        if cluster is not None:
            suite.ran_on = cluster_line(cluster.header())
    out = validation.write_outputs(suite, args.output)
    for variant, factor in suite.film_factors.items():
        if factor != 1.0:
            print(f"{variant}: analytic values are judged times {factor:.7f}, the film's reading of an rgb 1 "
                  "emitter (rgb -> spectrum -> film round trip; docs/validation.md, Variants)")
    for name, why in suite.skipped:
        print(f"skip  {name}: {why}")
    for r in suite.failures:
        print(f"FAIL  {r.case}/{r.check}: {r.verdict.reason}")
    n_fail = len(suite.failures)
    print(f"{suite.m - n_fail}/{suite.m} checks pass, {len(suite.skipped)} cases skipped, "
          f"{suite.seconds:.1f} s; wrote {out['html']}, {out['markdown']}, {out['json']}")
    for name in suite.target_missed:
        print(f"target not met  {name}: --target-error {args.target_error:g}"
              + (f" (--strict: exit {EXIT_TARGET_MISSED})" if args.strict else ""))
    if not suite.passed:
        return EXIT_FAIL
    return EXIT_TARGET_MISSED if args.strict and suite.target_missed else 0
