"""``steradian compare A.exr B.exr [-o DIR]`` or ``steradian compare A.exr --analytic CASE``.

Compares a render with a reference render (or an analytic case); writes
DIR/index.html, report.md, relerr.png (zmap.png) and comparison.json.
Exit 0, or 1 when a z-test is possible (standard-error layers) and rejects
the agreement; without standard errors only the statistics are reported.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import SteradianError
from ..outputs import check_writable
from .validate import EXIT_FAIL

__all__ = ["register", "run_compare"]


def register(sub) -> None:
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


def run_compare(args) -> int:
    from ..compare import compare  # here: scipy is slow to import, and every command builds this parser

    if (args.b is None) == (args.analytic is None):
        raise SteradianError("compare: give either a reference B.exr or --analytic CASE (exactly one)")
    if args.check and not args.analytic:
        raise SteradianError("--check needs --analytic")
    check_writable(args.output, folder=True)  # before the comparison
    if args.analytic:
        comp = compare.compare_to_case(args.a, args.analytic, args.check, args.layer)
    else:
        comp = compare.compare_files(args.a, args.b, args.layer)
    out = compare.write_comparison(comp, args.output)
    for note in comp.notes:
        print(note)
    if comp.excluded:
        print("pixels left out of the statistics: " + ", ".join(f"{n} {why}" for why, n in comp.excluded.items()))
    print(f"{comp.layer}: {int(comp.mask.sum())} pixels, RMSE {comp.rmse:.4g} {comp.units or '(units unknown)'}, relative RMSE {comp.rel_rmse:.3g}, "
          f"mean rel. error {comp.mean_rel_error:.3g}, max rel. error {comp.max_rel_error:.3g}")
    code = 0
    if comp.z is not None:
        zs = comp.z_summary
        dof = f", Student t with {zs['dof']:g} dof (more passes sharpen it)" if zs.get("dof") else ""
        print(f"z-test: max |z| {zs['max_abs_z']:.3g} vs Sidak bound {zs['sidak_bound']:.3g} over {zs['pixels']} "
              f"pixels{dof}: {'consistent' if zs['consistent'] else 'INCONSISTENT'} "
              f"(pooled z of the summed difference {zs['pooled_z']:+.2f} vs {zs['pooled_z_bound']:.2f}; "
              f"std z {zs['std_z']:.3f}, {zs['std_z_expected']:.3g} expected)")
        if zs.get("unreliable_pixels"):  # steradian.reliability: their error bars failed the heavy-tail check
            print(f"z-test: {zs['unreliable_pixels']} pixels left out (<layer>_stderr_reliable = 0: rare paths "
                  "dominate there, their error bars may be too small)")
        code = 0 if zs["consistent"] else EXIT_FAIL
    print(f"wrote {out['html']}")
    return code
