"""``steradian fit SCENE.xml --bsdf ID [--model phong,blinn,cooktorrance] [--space brdf|image]
[--reference REF.exr] [--tolerance T] [--fix NAME=VALUE ...] [-o FIT.json] [--json] [--strict]``: the
classic models fitted to a BSDF of the scene, and the simplest that reproduces it; ``--emitter ID``:
Warn's spot fitted to a point-like luminaire's intensity (docs/fitting.md).

``--space brdf`` (the default) fits f cos over both hemispheres with the quadrature and the
least-squares solver of :mod:`steradian.brdf_fit`; ``--space image`` puts each candidate in the
scene in place of the BSDF and fits it by differentiable rendering (:mod:`steradian.image_fit`) to
``--reference`` or to the scene rendered with its own BSDF; ``--emitter`` fits in intensity space
(:mod:`steradian.spot_fit`). ``-o FIT.json`` also writes ``FIT.html`` beside it (BSDF fits: loss
curves, lobes or residual maps, the XML fragments). Exit 0, or 1 with ``--strict`` when a fit did
not converge; bad input one line and exit 2.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

__all__ = ["register", "run_fit"]

EXIT_NOT_CONVERGED = 1


def register(sub) -> None:
    p = sub.add_parser("fit", help="fit phong, blinn and cooktorrance to a BSDF and name the simplest that suffices",
                       description="Fit each candidate model to the BSDF with id ID (any Mitsuba BSDF) and say "
                                   "which is the simplest that reproduces it within the tolerance; or, with "
                                   "--emitter ID, fit Warn's spot to a point-like luminaire's intensity.")
    p.add_argument("scene", type=Path, help="scene XML")
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--bsdf", metavar="ID", help="id of the reference BSDF (on a shape)")
    which.add_argument("--emitter", metavar="ID",
                       help="id of a point-like luminaire (photometric with an IES/LDT file, spot, ...): fit "
                            "Warn's spot (warnspot: intensity, exponent, cutoff_angle) to its radiant intensity")
    p.add_argument("--model", default=None,
                   help="comma-separated candidates (default phong,blinn,cooktorrance; with --emitter: warnspot)")
    p.add_argument("--space", choices=("brdf", "image"), default="brdf",
                   help="brdf: f cos over both hemispheres (deterministic quadrature); image: each model replaces "
                        "the BSDF in the scene and is moved by differentiable rendering (prb) to match the target")
    p.add_argument("--reference", type=Path, metavar="REF.exr",
                   help="--space image: the target image (a steradian EXR, its radiance_stderr the noise, or a "
                        "plain RGB EXR); without it the scene rendered with the BSDF ID is the target")
    p.add_argument("--spp", type=int, default=64, help="--space image: samples per pixel of each render (default 64)")
    p.add_argument("--seed", type=int, default=0, help="--space image: the random seed of every render (default 0)")
    p.add_argument("--tolerance", type=float, default=0.01,
                   help="relative L2 residual a model may leave and still suffice, 0 < T < 1 (default 0.01)")
    p.add_argument("--fix", action="append", default=[], metavar="NAME=VALUE",
                   help="hold a parameter or discrete choice (distribution, masking, fresnel) fixed (repeatable)")
    p.add_argument("-D", dest="defines", action="append", default=[], metavar="NAME=VALUE",
                   help="fill $NAME in the scene XML (repeatable)")
    p.add_argument("-o", "--output", type=Path, help="write FIT.json, and FIT.html beside it")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--strict", action="store_true", help="exit 1 when a fit did not converge")
    p.set_defaults(func=run_fit)


def _fixed(items: list[str]) -> dict[str, str]:
    from ..brdf_fit import FitError

    out = {}
    for item in items:
        name, eq, value = item.partition("=")
        if not eq or not name or not value:
            raise FitError(f"--fix {item}: expected NAME=VALUE")
        out[name.strip()] = value.strip()
    return out


def _lines(result: dict) -> list[str]:
    out = [f"reference: {result['reference']['class']} {result['reference']['bsdf']!r} "
           f"({result['reference']['quadrature_pairs']} direction pairs), tolerance {result['tolerance']:g}"]
    out += [f"note: {n}" for n in result["reference"]["notes"]]
    for f in result["fits"]:
        shown = ", ".join(f"{k}={v:.4g}" + (f" +- {f['stderr'][k]:.2g}" if f["stderr"].get(k) is not None else "")
                          if isinstance(v, float) else f"{k}={v}" for k, v in f["params"].items())
        verdict = "suffices" if f["suffices"] else "does not suffice"
        conv = "" if f["converged"] else " (DID NOT CONVERGE)"
        out.append(f"{f['model']}: residual {f['residual']:.3g} {verdict}{conv}; {shown} ({f['seconds']:.1f} s)")
    out.append(f"simplest: {result['simplest'] or 'none of the models (smallest residual %.3g)' % min(f['residual'] for f in result['fits'])}")
    return out


def run_fit(args) -> int:
    from .. import outputs
    from ..brdf_fit import FitError
    from ..compare.fit import run
    from ..render import parse_defines

    if not (0 < args.tolerance < 1) or math.isnan(args.tolerance):
        raise FitError(f"--tolerance {args.tolerance}: allowed range 0 < T < 1")
    fixed = _fixed(args.fix)
    if args.output is not None:
        outputs.check_writable(args.output)
    if args.emitter is not None:
        return _run_emitter(args, fixed)
    models = [m.strip() for m in (args.model or "phong,blinn,cooktorrance").split(",") if m.strip()]
    if not models:
        raise FitError("--model: name at least one of phong, blinn, cooktorrance")
    scene, bsdf, notes = run.load_reference(args.scene, args.bsdf, parse_defines(args.defines))
    if args.space == "image":
        return _run_image(args, scene, bsdf, models, fixed, notes)
    result, fits = run.fit_reference(bsdf, models, fixed, args.tolerance, notes)
    result["reference"]["scene"] = str(args.scene)
    if args.output is not None:
        _write(args.output, result, fits, bsdf)
    print(json.dumps(result, indent=2, allow_nan=False) if args.json else "\n".join(_lines(result)))
    if args.strict and not all(f["converged"] for f in result["fits"]):
        return EXIT_NOT_CONVERGED
    return 0


def _write(path: Path, result: dict, fits: dict, bsdf) -> None:
    from ..brdf_fit import load_bsdf
    from ..compare.fit import report, run

    lobes = run.lobes({"reference": bsdf, **{m: load_bsdf(run.plugin_dict(f)) for m, f in fits.items()}})
    _write_result_and_page(path, result, report.fit_page(result, lobes))


def _write_result_and_page(path: Path, result: dict, page: str) -> None:
    """FIT.json and the report beside it (FIT.html), written as one set: both or neither."""
    from ..outputs import atomic_path, output_set

    with output_set():
        with atomic_path(path) as tmp:
            Path(tmp).write_text(json.dumps(result, indent=2, allow_nan=False))
        with atomic_path(path.with_suffix(".html")) as tmp:
            Path(tmp).write_text(page, encoding="utf-8")


def _run_image(args, scene, bsdf, models: list[str], fixed: dict, notes: list[str]) -> int:
    from ..brdf_fit import FitError
    from ..compare.fit import run

    if not 1 <= args.spp <= 1 << 16:
        raise FitError(f"--spp {args.spp}: allowed range 1 to 65536")
    result, images = run.fit_in_image(scene, bsdf, args.reference, models, fixed, args.spp, args.seed,
                                      args.tolerance)
    result["reference"]["scene"] = str(args.scene)
    result["reference"]["notes"] += notes
    if args.output is not None:
        _write_image(args.output, result, images)
    print(json.dumps(result, indent=2, allow_nan=False) if args.json else "\n".join(_image_lines(result)))
    return 0


def _write_image(path: Path, result: dict, images: dict) -> None:
    from ..compare.fit import report

    _write_result_and_page(path, result, report.image_fit_page(result, images))


def _image_lines(result: dict) -> list[str]:
    out = [f"target: {result['reference']['target']}; tolerance {result['tolerance']:g}"]
    out += [f"note: {n}" for n in result["reference"]["notes"]]
    for f in result["fits"]:
        shown = ", ".join(f"{k}={v:.4g}" + (f" +- {f['stderr'][k]:.2g}" if f["stderr"][k] is not None else "")
                          for k, v in f["params"].items())
        held = "".join(f", {k}={v:g} (held)" for k, v in f["held"].items())
        out.append(f"{f['model']} (image space from {f['start']}, {f['iterations']} iterations, {f['seconds']:.1f} s): "
                   f"{shown}{held}")
        out.append(f"  residual {f['residual']:.3g}, reference noise {f['noise']:.3g}, reduced chi-square "
                   f"{f['reduced_chi2']:.3g} (bound {f['chi2_bound']:.3g}): "
                   + ("suffices" if f["suffices"] else "does not suffice"))
    out.append(f"simplest: {result['simplest'] or 'none of the models'}")
    return out


def _run_emitter(args, fixed: dict) -> int:
    from .. import outputs, render
    from ..backend import set_variant
    from ..brdf_fit import FitError
    from ..compare.fit import run

    if args.model not in (None, "warnspot"):
        raise FitError(f"--model {args.model}: with --emitter the model is warnspot")
    if args.space != "brdf" or args.reference is not None:
        raise FitError("--emitter fits in intensity space: no --space image, no --reference")
    set_variant(run.FIT_VARIANT)
    scene = render.load_scene(args.scene, render.parse_defines(args.defines))
    result = run.fit_emitter(scene, args.emitter, fixed, str(args.scene))
    result["reference"]["scene"] = str(args.scene)
    if args.output is not None:
        with outputs.atomic_path(args.output) as tmp:
            Path(tmp).write_text(json.dumps(result, indent=2, allow_nan=False))
    if args.json:
        print(json.dumps(result, indent=2, allow_nan=False))
    else:
        f = result["fits"][0]
        shown = ", ".join(f"{k}={v:.4g}" + (f" +- {f['stderr'][k]:.2g}" if f["stderr"].get(k) is not None else "")
                          for k, v in f["params"].items())
        print(f"reference: {result['reference']['class']} {args.emitter!r} ({result['reference']['grid']}); "
              f"{result['reference']['units']}")
        print(f"warnspot: residual {f['residual']:.3g} (of which {f['symmetric_floor']:.3g} no axially symmetric "
              f"model removes); {shown} ({f['seconds']:.1f} s)")
    return 0
