"""The ``steradian`` command line (also ``python -m steradian``).

Subcommands register themselves: each module in :data:`COMMAND_MODULES`
has ``register(subparsers)`` that adds its parser and sets ``func``. Shared
options (sampling, variant, ``-D``) come from :func:`add_sampling_args`, so
every command spells them the same way.

Errors: a :class:`~steradian.errors.SteradianError` prints one line
``steradian: error: ...`` and exits 2; ``--debug`` shows the traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings
from pathlib import Path

from .errors import SteradianError

#: Modules that add subcommands (each has ``register(subparsers)``).
COMMAND_MODULES = (
    "steradian.cli",  # render
    "steradian.measure_cli",  # measure irradiance|intensity|flux
    "steradian.compare.shading",  # shading (flat, Gouraud, Phong study)
    "steradian.compare.cli",  # validate, compare
)

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    """argparse that names the program consistently and exits 2 on bad usage."""

    def error(self, message):  # noqa: D401 - argparse API
        self.exit(EXIT_USAGE, f"steradian: error: {message}\n")


def add_sampling_args(p: argparse.ArgumentParser, spp: int | None = None) -> None:
    """The options every rendering or measuring command takes.

    ``spp=None`` means: the sample count of the scene's own sampler.
    """
    p.add_argument("--spp", type=int, default=spp,
                   help="samples per pixel in total (default: " + (str(spp) if spp else "the scene's sampler") + ")")
    p.add_argument("--passes", type=int, default=1,
                   help="independent passes the spp are split into; K >= 2 gives a standard error (default 1)")
    p.add_argument("--seed", type=int, default=0, help="base seed; pass i uses a seed derived from it (default 0)")
    p.add_argument("--variant", default=None, help="Mitsuba variant (default llvm_ad_rgb)")
    p.add_argument("-D", dest="defines", action="append", default=[], metavar="NAME=VALUE",
                   help="fill $NAME in the scene XML (repeatable)")


def setup_scene(args, scene_path: Path):
    """Select the variant, then load the scene with ``-D`` parameters."""
    from . import backend, render

    variant = args.variant or backend.DEFAULT_VARIANT
    params = render.parse_defines(args.defines)
    args.params = params  # recorded in output headers: what the scene was rendered with
    if args.spp is not None:
        render.split_spp(args.spp, args.passes)  # validate before any work
    backend.set_variant(variant)
    if Path(scene_path).is_file():
        backend.warn_if_slow(variant, Path(scene_path).read_text(errors="replace"))
    scene = render.load_scene(scene_path, params)
    # render needs a camera (and so does a default spp, read from its sampler);
    # measure works from the scene's emitters and shapes alone.
    if not scene.sensors() and (args.command == "render" or args.spp is None):
        raise SteradianError(f"{scene_path}: the scene has no <sensor>; add one to render or measure from it")
    if args.spp is None:
        args.spp = scene.sensors()[0].sampler().sample_count()
        render.split_spp(args.spp, args.passes)
    return scene


# --- render -------------------------------------------------------------------------------

def register(sub) -> None:
    p = sub.add_parser("render", help="render an XML scene to a radiometric EXR (and a PNG preview)",
                       description="Render SCENE.xml to a radiometric EXR with units in its header.")
    p.add_argument("scene", type=Path, help="Mitsuba XML scene")
    p.add_argument("-o", "--output", type=Path, default=None, help="output EXR (default out/<scene>.exr)")
    add_sampling_args(p)
    p.add_argument("--preview", action=argparse.BooleanOptionalAction, default=True,
                   help="also write a PNG preview beside the EXR (default on)")
    p.add_argument("--exposure", type=float, default=0.0, help="preview exposure in stops (display only)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--quantity", default="radiance",
                   help="comma-separated layers from the same camera: radiance (W m^-2 sr^-1), irradiance "
                        "(W m^-2), flux (W per pixel, orthographic camera); default radiance")
    p.add_argument("--photometric", action="store_true",
                   help="write the photometric layers instead: luminance (cd m^-2), illuminance (lx), "
                        "luminous_flux (lm per pixel); 683 lm/W x V(lambda) in spectral variants, x Rec.709 "
                        "luminance in RGB (an assumption, stated in the header), x the channel in mono")
    p.set_defaults(func=run_render)


def run_render(args) -> int:
    from . import exr, preview, render

    out = args.output or Path("out") / (args.scene.stem + ".exr")
    if out.suffix.lower() != ".exr":
        raise SteradianError(f"-o {out}: the output must be an .exr file")
    from . import measure, spectral  # --quantity: several layers from the same camera

    quantities = measure.parse_quantities(getattr(args, "quantity", "radiance"))
    scene = setup_scene(args, args.scene)
    photometric = bool(getattr(args, "photometric", False))
    result, layers = measure.render_layers(scene, quantities, args.spp, args.passes, args.seed,
                                           progress=not args.no_progress, desc=args.scene.name,
                                           photometric=photometric)
    names = measure.render_layer_names(quantities, photometric)
    header = render.provenance(args.scene)
    header.update(render.output_header(scene, result, args.seed))
    header["quantities"] = names
    header["defines"] = args.params
    # In spectral variants the channels are per-nm densities; photometric layers state their weighting.
    units = {q: spectral.output_units(q) for q in names}
    header["channels_meaning"] = {q: spectral.render_channel_meaning(q) for q in names}
    if photometric:
        header["photometric"] = spectral.render_photometric_assumption()
    exr.write(out, layers, units=units, header=header)
    print(f"wrote {out}" + (" (interrupted: partial result)" if result.interrupted else ""))
    if photometric:
        print(f"  {', '.join(f'{q} ({units[q]})' for q in names)}: {header['photometric']}")
    if args.preview:
        from . import photometry

        # Photometric layers are 683x their radiometric size: the preview shows them / 683 so that
        # --exposure means the same for both (display only).
        shown = result.mean / photometry.k_m() if photometric else result.mean
        png = preview.write_png(out.with_suffix(".png"), shown, args.exposure)
        print(f"wrote {png}" + (" (grey: luminous value / 683)" if photometric else ""))
    return 130 if result.interrupted else 0


# --- main ---------------------------------------------------------------------------------

def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="steradian", description="A physically grounded reference renderer built on Mitsuba 3.")
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv  # accepted anywhere on the line
    argv = [a for a in argv if a != "--debug"]
    parser = build_parser()
    args = parser.parse_args(argv)
    args.debug = debug
    warnings.formatwarning = lambda msg, cat, *a, **k: f"steradian: warning: {msg}\n"
    try:
        return args.func(args) or 0
    except SteradianError as e:
        if args.debug:
            raise
        print(f"steradian: error: {e}", file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt:
        if args.debug:
            raise
        print("steradian: interrupted; nothing was written", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
