"""``steradian plan SCENE.xml [-D ...] [--quantity Q] [--target-error E] [--json]``: the model
steradian would use for a scene (variant, integrator and depth, exact or sampled) and why,
one line per decision. With spectral data the variant follows the colour error an RGB render would make
(``--colour-tolerance``, CIEDE2000; :func:`steradian.planning.colour_check`). Nothing is rendered; the scene is loaded as ``render --variant auto`` loads
it (:func:`steradian.commands.options.setup_scene`: the variant decided from the parsed XML and the
inspection loads that can find something, :func:`steradian.model.load_in_variant`), and the depth is
planned on the load in that variant, so ``plan`` and ``render`` agree.
"""

from __future__ import annotations

import math
from pathlib import Path

__all__ = ["register", "run_plan"]


def register(sub) -> None:
    from ..planning import DEFAULT_COLOUR_TOLERANCE, DEFAULT_TARGET_ERROR
    from ..render import QUANTITIES

    p = sub.add_parser("plan", help="print the model a scene needs (variant, depth, exactness) and why",
                       description="Load the scene and print, one line per decision, the Mitsuba variant "
                                   "(mono for a grey scene, spectral for spectral data on which RGB would be "
                                   "off by --colour-tolerance or more, else RGB), the integrator and path depth "
                                   "(from the scene's largest albedo), and whether the measurement is exact. "
                                   "Nothing is rendered.")
    p.add_argument("scene", type=Path, help="scene XML")
    p.add_argument("-D", dest="defines", action="append", default=[], metavar="NAME=VALUE",
                   help="fill $NAME in the scene XML (repeatable)")
    p.add_argument("--quantity", choices=QUANTITIES, default="radiance", help="what is computed (default radiance)")
    p.add_argument("--target-error", type=float, default=DEFAULT_TARGET_ERROR,
                   help="light a truncated path may leave out, relative to the largest once-reflected "
                        f"radiance; 0 < E < 1 (default {DEFAULT_TARGET_ERROR:g})")
    p.add_argument("--colour-tolerance", type=float, default=DEFAULT_COLOUR_TOLERANCE,
                   help="largest CIEDE2000 an RGB render may make on the scene's reflectances under its emitters "
                        "before spectral data asks for the spectral variant; > 0 (default "
                        f"{DEFAULT_COLOUR_TOLERANCE:g})")
    p.add_argument("--materials", action="store_true",
                   help="also name, per BSDF, the simplest of phong/blinn/cooktorrance that reproduces it within "
                        "the target error (BRDF space, steradian fit), with its parameters")
    p.add_argument("--measure-tail", action="store_true",
                   help="render a small pilot at shorter depths and report the depth measured as enough beside "
                        "the bound's")
    p.add_argument("--json", action="store_true", help="print the plan as JSON")
    p.set_defaults(func=run_plan)


def run_plan(args) -> int:
    # Imported here: every command builds this parser.
    from .. import planning
    from .options import colour_tolerance, setup_scene

    if not (0 < args.target_error < 1) or math.isnan(args.target_error):
        raise planning.PlanError(f"--target-error {args.target_error}: allowed range 0 < E < 1")
    loaded = setup_scene(args.scene, "auto", args.defines, 1, 1, args.quantity == "radiance", choose_model=True,
                         colour_tolerance=colour_tolerance(args))
    plan = planning.plan_scene(loaded.scene, args.quantity, args.target_error, variant=loaded.variant)
    if getattr(args, "materials", False):
        plan.decisions += _materials(args, loaded, planning)
    depth = next((d for d in plan.decisions if d.topic == "depth"), None)
    if getattr(args, "measure_tail", False) and depth is not None and depth.choice.split()[-1].isdigit():
        plan.decisions.append(planning.measured_tail(loaded.scene, int(depth.choice.split()[-1]), args.target_error))
    if args.json:
        print(plan.to_json())
    else:
        print("\n".join(plan.lines()))
    return 0


def _materials(args, loaded, planning) -> list:
    """``--materials``: the BRDF-space decisions, which evaluate channels: on the scene as loaded, or, for
    a scene planned spectral, on its RGB load. A BSDF with spectral data (read from a spectral load: the
    one planned, or one made for this where the XML may carry spectral data and the plan chose RGB) is
    fitted per channel to its RGB conversion, and its decision says so. The variant active on entry is
    active again on return."""
    import mitsuba as mi

    from .. import backend, model, render, scenecheck

    def spectral_data(scene) -> dict[int, str]:  # by shape index: both loads list the shapes alike
        return {i: w for i, s in enumerate(scene.shapes()) if s.bsdf() is not None
                for w in [planning.object_spectral_data(s.bsdf())] if w is not None}

    variant = mi.variant()
    try:
        if mi.is_spectral:
            data = spectral_data(loaded.scene)
            backend.set_variant(model.RGB)
            return planning.material_decisions(render.load_scene(args.scene, loaded.params), args.target_error, data)
        checked = scenecheck.check_scene(args.scene, loaded.params)
        data = {}
        if model.xml_sources(checked).spectral is not None:
            backend.set_variant(model.SPECTRAL)
            data = spectral_data(render.load_scene(args.scene, loaded.params, checked))
            backend.set_variant(variant)
        return planning.material_decisions(loaded.scene, args.target_error, data)
    finally:
        backend.set_variant(variant)
