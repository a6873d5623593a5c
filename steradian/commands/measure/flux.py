"""``steradian measure flux SCENE``: the emitted flux of the emitters (the integral of their
intensity over the sphere) or the flux a shape receives (:mod:`steradian.flux`)."""

from __future__ import annotations

import json

from ...errors import MeasureError
from ...farfield import parse_resolution
from ...flux import emitted_flux, received_flux
from ...spectral import channel_meaning, colour_rendering_notes
from .common import add_common_args, add_in_scene_arg, header, measured, say_notes, setup, target_status

__all__ = ["register", "run_flux"]


def register(msub) -> None:
    q = msub.add_parser("flux", help="emitted flux of the emitters, or flux received by a shape")
    add_common_args(q, 16)
    g = q.add_mutually_exclusive_group()
    g.add_argument("--emitter", default=None, metavar="ID", help="one emitter (its id or its shape's id)")
    g.add_argument("--receiver", default=None, metavar="SHAPE_ID", help="flux received by this shape")
    q.add_argument("--sides", choices=("front", "back", "both"), default="both",
                   help="receiver faces counted (default both)")
    q.add_argument("--resolution", default="90x180",
                   help="THETAxPHI strata of the integral over directions (emitted flux; received flux of delta "
                        "lights)")
    q.add_argument("--distance", type=float, default=None, help="measuring distance in m for emitted flux")
    add_in_scene_arg(q)
    q.add_argument("--json", action="store_true", help="print JSON")
    q.set_defaults(func=run_flux)


def run_flux(args) -> int:
    res = parse_resolution(args.resolution)
    loaded, st = setup(args, "flux")
    scene = loaded.scene
    if args.receiver is not None:
        if args.in_scene:
            raise MeasureError("--in-scene is for emitted flux: a received flux is always measured in the scene")
        def run(n, k, seed):
            return st.call(received_flux, args.receiver, n, k, seed, st.interreflections, args.photometric,
                                 args.sides, progress=not args.no_progress, resolution=res)
    else:
        def run(n, k, seed):
            return st.call(emitted_flux, args.emitter, res, n, k, seed, st.interreflections, args.photometric,
                                args.distance, progress=not args.no_progress, in_scene=args.in_scene)
    f, cut = measured(args, st, run, loaded.spp, False)
    if args.json:
        data = f.as_json(header(args, st, scene, {"channels_meaning": channel_meaning(f.quantity)}, []))
        data["flux"]["channels_meaning"] = data.pop("channels_meaning")
        print(json.dumps({**data, **cut.fields()}, allow_nan=False))
        say_notes(f.notes, scene)
        return cut.exit_code(target_status(args, st))
    print(f"{f.label()}:")
    for i, c in enumerate(f.channels):
        line = f"{f.quantity}.{c} = {f.value[i]:.6g} +- {f.stderr[i]:.2g} {f.units}"
        if f.plugin_flux is not None:
            line += f"   (emitted, plugin flux(): {f.plugin_flux[i]:.6g} {f.units})"
        print(line)
    print(f"  {f.method}; {f.spp} spp in {f.passes} passes")
    print(f"  channels: {channel_meaning(f.quantity)}")
    for n in f.notes + (colour_rendering_notes(scene, args.emitter) if args.photometric else []):
        if not n.startswith("warning: "):
            print(f"  note: {n}")
    if cut:
        print(f"  {cut.note()}")
    say_notes(f.notes, scene)
    return cut.exit_code(target_status(args, st))
