"""``steradian gallery [-o DIR]``: every bundled scene, rendered small, on one HTML page."""

from __future__ import annotations

from pathlib import Path

from ..errors import SteradianError
from ..outputs import check_writable
from .options import add_workers_arg, check_workers, seed_arg

__all__ = ["register", "run_gallery"]


def register(sub) -> None:
    p = sub.add_parser("gallery", help="render every bundled scene small into one HTML page",
                       description="Render every bundled scene (scenes/) at a small size and write "
                                   "DIR/index.html (self-contained: the scene's name, what it shows and the "
                                   "command that renders it), DIR/report.md and DIR/images/.")
    p.add_argument("-o", "--output", type=Path, default=Path("out/gallery"), help="page folder (out/gallery)")
    p.add_argument("--size", type=int, default=96, help="image width in pixels (default 96)")
    p.add_argument("--spp", type=int, default=64, help="samples per pixel (default 64, multijitter per launch "
                   "where the scene names independent: a picture, no error bar)")
    p.add_argument("--seed", type=seed_arg, default=0, help="seed (default 0)")
    p.add_argument("--variant", default=None, help="Mitsuba variant (default llvm_ad_rgb)")
    p.add_argument("--scenes", default=None, metavar="NAMES",
                   help="comma-separated scenes below scenes/, e.g. lights/point,demo/glass (default all)")
    p.add_argument("--no-progress", action="store_true", help="no line per scene")
    add_workers_arg(p, "the scenes one after another in this process")
    p.set_defaults(func=run_gallery)


def _selected(names: str | None) -> list[Path] | None:
    from ..compare.gallery import bundled_scenes
    from ..paths import scenes_dir

    if names is None:
        return None
    every = {p.relative_to(scenes_dir()).as_posix().removesuffix(".xml"): p for p in bundled_scenes()}
    chosen = []
    for name in (n.strip().removesuffix(".xml") for n in names.split(",") if n.strip()):
        if name not in every:
            raise SteradianError(f"--scenes {name}: no such bundled scene (e.g. {', '.join(sorted(every)[:4])})")
        chosen.append(every[name])
    if not chosen:
        raise SteradianError("--scenes: give at least one scene name")
    return chosen


def run_gallery(args) -> int:
    from .. import backend
    from ..compare import gallery

    scenes = _selected(args.scenes)
    check_workers(args.workers)
    for name, value, hi in (("--size", args.size, gallery.MAX_SIZE), ("--spp", args.spp, gallery.MAX_SPP)):
        if not 1 <= value <= hi:
            raise SteradianError(f"{name} {value}: must be in [1, {hi}]")
    check_writable(args.output, folder=True)  # before the renders
    backend.set_variant(args.variant or backend.DEFAULT_VARIANT)

    def said(entry) -> None:
        if not args.no_progress:
            print(f"{entry.name:40s} " + (f"{entry.seconds:5.1f} s" if entry.image is not None else entry.note),
                  flush=True)

    entries = gallery.render_gallery(scenes, args.size, args.spp, args.seed, on_scene=said, workers=args.workers)
    out = gallery.write_gallery(entries, args.output, f"{args.size} px wide, {args.spp} spp, seed {args.seed}")
    n = sum(e.image is not None for e in entries)
    print(f"{n} of {len(entries)} scenes rendered; wrote {out['html']}")
    return 0
