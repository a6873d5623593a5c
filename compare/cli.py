"""The ``validate`` and ``compare`` subcommands (registered from :data:`steradian.cli.COMMAND_MODULES`).

``steradian validate [--quick] [--cases PATTERN] [-o DIR]``
    Run the validation suite (scenes/validation/*.json); write DIR/index.html,
    DIR/report.md and DIR/results.json. Exit 0 when every check passes, 1
    when any fails (cases that cannot run here are skipped and listed).

``steradian compare A.exr B.exr [-o DIR]`` or ``steradian compare A.exr --analytic CASE``
    Compare a render with a reference render (or an analytic case); write
    DIR/index.html, report.md, relerr.png (zmap.png) and comparison.json.
    Exit 0, or 1 when a z-test is possible (standard-error layers) and rejects
    the agreement; without standard errors only the statistics are reported.
"""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

from steradian.errors import SteradianError

EXIT_FAIL = 1


def register(sub) -> None:
    p = sub.add_parser("validate", help="run the analytic validation suite and write a report",
                       description="Render every validation case, judge it against its analytic value "
                                   "(z-test with a Sidak bound AND a relative tolerance) and write "
                                   "DIR/index.html, DIR/report.md and DIR/results.json.")
    p.add_argument("--quick", action="store_true", help="the quick settings (CI; under 2 minutes on 2 cores)")
    p.add_argument("--cases", default=None, metavar="PATTERN",
                   help="only cases whose name matches (fnmatch, or a substring; comma-separated alternatives)")
    p.add_argument("-o", "--output", type=Path, default=Path("out/validation"), help="report folder (out/validation)")
    p.add_argument("--seed", type=int, default=0, help="base seed (default 0)")
    p.add_argument("--variant", default=None, help="Mitsuba variant (default llvm_ad_rgb)")
    p.add_argument("--alpha", type=float, default=None, help="family-wise false-failure probability (default 0.01)")
    p.add_argument("--no-studies", action="store_true", help="skip the convergence and speed-accuracy charts")
    p.add_argument("--case-dir", type=Path, default=None,
                   help="folder of case files (*.json beside their XML; default the bundled scenes/validation)")
    p.add_argument("--list", action="store_true", help="list the cases and exit")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run_validate)

    p = sub.add_parser("compare", help="compare a render with a reference render or an analytic case",
                       description="Per-pixel relative error (false-colour PNG with its scale), RMSE, mean and "
                                   "max relative error, and a per-pixel z-test when both files carry "
                                   "standard-error layers.")
    p.add_argument("a", type=Path, help="the render (EXR)")
    p.add_argument("b", type=Path, nargs="?", default=None, help="the reference render (EXR)")
    p.add_argument("--analytic", metavar="CASE", default=None,
                   help="compare A with the analytic value of a validation case (an image case)")
    p.add_argument("--check", default=None, help="with --analytic: which check of the case (default the first)")
    p.add_argument("--layer", default=None, help="layer to compare (default the first common one)")
    p.add_argument("-o", "--output", type=Path, default=Path("out/compare"), help="report folder (out/compare)")
    p.set_defaults(func=run_compare)


def run_validate(args) -> int:
    from steradian import backend

    from . import stats, validation

    mode = "quick" if args.quick else "full"
    cases = validation.select(validation.load_cases(args.case_dir), args.cases, mode)
    if args.list:
        for c in cases:
            print(f"{c.name:36s} {c.measure:12s} {c.title}")
        return 0
    if not cases:
        raise SteradianError(f"--cases {args.cases!r}: no {mode} case matches")
    alpha = stats.DEFAULT_ALPHA if args.alpha is None else args.alpha
    if not 0.0 < alpha < 1.0:
        raise SteradianError(f"--alpha {alpha}: must be in (0, 1)")
    backend.set_variant(args.variant or backend.DEFAULT_VARIANT)
    command = "steradian " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv else ""
    suite = validation.run_suite(cases, mode, args.seed, alpha, progress=not args.no_progress,
                                 studies=not args.no_studies, command=command)
    out = validation.write_outputs(suite, args.output)
    factor = suite.film_factor
    if factor != 1.0:
        print(f"{suite.variant}: analytic values are judged times {factor:.7f}, the film's reading of an rgb 1 "
              "emitter (rgb -> spectrum -> film round trip; docs/validation.md, Variants)")
    for r in suite.results:
        v = r.verdict
        mark = "pass" if v.passed else "FAIL"
        print(f"{mark:4s}  {r.case}/{r.check}: {r.value:.6g} +- {r.stderr:.2g} vs {r.analytic:.6g} {r.units} "
              f"(z {v.z:+.2f}, rel {v.rel_error:.1e})" + ("" if v.passed else f"  [{v.reason}]"))
    for name, why in suite.skipped:
        print(f"skip  {name}: {why}")
    n_fail = len(suite.failures)
    print(f"{suite.m - n_fail}/{suite.m} checks pass, {len(suite.skipped)} cases skipped, "
          f"{suite.seconds:.1f} s; wrote {out['html']}, {out['markdown']}, {out['json']}")
    return 0 if suite.passed else EXIT_FAIL


def run_compare(args) -> int:
    from . import compare

    if (args.b is None) == (args.analytic is None):
        raise SteradianError("compare: give either a reference B.exr or --analytic CASE (exactly one)")
    if args.check and not args.analytic:
        raise SteradianError("--check needs --analytic")
    if args.analytic:
        comp = compare.compare_to_case(args.a, args.analytic, args.check, args.layer)
    else:
        comp = compare.compare_files(args.a, args.b, args.layer)
    out = compare.write_comparison(comp, args.output)
    print(f"{comp.layer}: RMSE {comp.rmse:.4g} {comp.units}, relative RMSE {comp.rel_rmse:.3g}, "
          f"mean rel. error {comp.mean_rel_error:.3g}, max rel. error {comp.max_rel_error:.3g}")
    code = 0
    if comp.z is not None:
        zs = comp.z_summary
        dof = f", Student t with {zs['dof']:g} dof (more passes sharpen it)" if zs.get("dof") else ""
        print(f"z-test: max |z| {zs['max_abs_z']:.3g} vs Sidak bound {zs['sidak_bound']:.3g} over {zs['pixels']} "
              f"pixels{dof}: {'consistent' if zs['consistent'] else 'INCONSISTENT'} "
              f"(pooled z of the summed difference {zs['pooled_z']:+.2f} vs {zs['pooled_z_bound']:.2f}; "
              f"std z {zs['std_z']:.3f})")
        code = 0 if zs["consistent"] else EXIT_FAIL
    print(f"wrote {out['html']}")
    return code
