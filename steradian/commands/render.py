"""``steradian render SCENE.xml``: a radiometric EXR (and a PNG preview)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..errors import SteradianError
from . import falsecolor
from .lighting import luminaire_header
from .options import EXIT_INTERRUPTED, add_sampling_args, interrupted_note, setup_scene

__all__ = ["MAX_EXPOSURE", "register", "run_render"]

#: Preview exposure bound in stops: 2^1024 overflows a float64.
MAX_EXPOSURE = 1000.0


def _exposure_arg(text: str):
    """argparse type of ``--exposure``: a number of stops or "auto"."""
    if text == "auto":
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is neither a number of stops nor 'auto'") from None


def register(sub) -> None:
    p = sub.add_parser("render", help="render an XML scene to a radiometric EXR (and a PNG preview)",
                       description="Render SCENE.xml to a radiometric EXR with units in its header.")
    p.add_argument("scene", type=Path, help="Mitsuba XML scene")
    p.add_argument("-o", "--output", type=Path, default=None, help="output EXR (default out/<scene>.exr)")
    add_sampling_args(p)
    p.add_argument("--preview", action=argparse.BooleanOptionalAction, default=True,
                   help="also write a PNG preview beside the EXR (default on)")
    p.add_argument("--exposure", type=_exposure_arg, default=0.0,
                   help="preview exposure in stops, or 'auto': the log-average luminance of the lit pixels at "
                        "0.18 (display only; default 0)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--quantity", default=None,
                   help="comma-separated layers from the same camera: radiance (W m^-2 sr^-1), irradiance "
                        "(W m^-2), flux (W per pixel, orthographic camera); default radiance, or what the scene's "
                        "integrator measures (steradian's irradiance: irradiance, and flux with an orthographic "
                        "camera)")
    p.add_argument("--photometric", action="store_true",
                   help="write the photometric layers instead: luminance (cd m^-2), illuminance (lx), "
                        "luminous_flux (lm per pixel); 683 lm/W x V(lambda) in spectral variants, x Rec.709 "
                        "luminance in RGB (an assumption, stated in the header), x the channel in mono")
    falsecolor.add_render_option(p)
    p.set_defaults(func=run_render)


def run_render(args) -> int:
    from .. import outputs

    out = args.output or Path("out") / (args.scene.stem + ".exr")
    if out.suffix.lower() != ".exr":
        raise SteradianError(f"-o {out}: the output must be an .exr file")
    if args.exposure != "auto" and (not math.isfinite(args.exposure) or abs(args.exposure) > MAX_EXPOSURE):
        raise SteradianError(f"--exposure {args.exposure}: must be within +-{MAX_EXPOSURE:g} stops")
    for path in [out] + ([out.with_suffix(".png")] if args.preview else []) + falsecolor.render_falsecolor_path(args, out):
        outputs.check_writable(path)  # before the render: a bad -o fails in a second, not after an hour
    with outputs.output_set():  # the EXR and its PNG are renamed into place together, or neither is
        result, messages = _render_outputs(args, out)
    for line in messages:
        print(line)
    return EXIT_INTERRUPTED if result.interrupted else 0


def _render_outputs(args, out: Path):
    from .. import exr, preview, render

    from .. import spectral  # --quantity: several layers from the same camera

    asked = getattr(args, "quantity", None)
    quantities = render.parse_quantities(asked) if asked is not None else None
    loaded = setup_scene(args.scene, args.variant, args.defines, args.spp, args.passes, needs_sensor=True)
    scene = loaded.scene
    if quantities is None:
        quantities = render.default_quantities(scene)
    photometric = bool(getattr(args, "photometric", False))
    result, layers = render.render_layers(scene, quantities, loaded.spp, args.passes, args.seed,
                                          progress=not args.no_progress, desc=args.scene.name,
                                          photometric=photometric)
    names = render.render_layer_names(quantities, photometric)
    header = render.provenance(args.scene)
    header.update(render.output_header(scene, result, args.seed))
    header["quantities"] = names
    header["defines"] = loaded.params
    header.update(luminaire_header(scene))  # luminaires: the 683 lm/W conversion of their files
    # In spectral variants the channels are per-nm densities; photometric layers state their weighting.
    units = {q: spectral.output_units(q) for q in names}
    header["channels_meaning"] = {q: spectral.render_channel_meaning(q) for q in names}
    if photometric:
        header["photometric"] = spectral.render_photometric_assumption()
    exr.write(out, layers, units=units, header=header)
    note = interrupted_note(result.passes_done, result.passes_planned, result.discarded_spp)
    messages = [f"wrote {out} ({', '.join(names)})" + (f" ({note})" if result.interrupted else "")]
    messages += [f"steradian: non-physical: {note}" for note in header.get("nonphysical", [])]
    if photometric:
        messages.append(f"  {', '.join(f'{q} ({units[q]})' for q in names)}: {header['photometric']}")
    if args.preview:
        from .. import photometry

        # Photometric layers are 683x their radiometric size: the preview shows them / 683 so that
        # --exposure means the same for both (display only).
        shown = result.mean / photometry.k_m() if photometric else result.mean
        stops = preview.resolve_exposure(shown, args.exposure)
        png = preview.write_png(out.with_suffix(".png"), shown, stops)
        messages.append(f"wrote {png}" + (" (grey: luminous value / 683)" if photometric else "")
                        + (f" (auto exposure {stops:+.2f} stops)" if args.exposure == "auto" else ""))
    if getattr(args, "falsecolor", None):  # steradian.commands.falsecolor
        messages.append(falsecolor.render_falsecolor(args, out, layers, names, units))
    return result, messages
