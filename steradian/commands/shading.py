"""``steradian shading``: flat, facet, Gouraud and Phong shading against an analytic reference."""

from __future__ import annotations

import math
from pathlib import Path

from .. import render
from ..outputs import check_writable
from ..compare.shading import GROUPS, ShadingError, run_study
from ..backend import DEFAULT_VARIANT
from .cluster import add_scheduler_arg, cluster_line, open_cluster
from .options import add_sampling_args, add_workers_arg, check_workers

__all__ = ["check_sizes", "register", "run_shading"]


def register(sub) -> None:
    p = sub.add_parser("shading", help="flat, Gouraud and Phong shading against a reference; writes a report",
                       description="Render the shading study (scenes/shading/) with flat, Gouraud and Phong "
                                   "shading and a reference, and write DIR/index.html and DIR/report.md. "
                                   "--spp is per method image; --passes splits the "
                                   "references and the room into independent passes for their standard errors.")
    p.add_argument("scenes", nargs="*", metavar="SCENE",
                   help=f"study groups ({', '.join(GROUPS)}; 'sphere' = both spheres) or XML files with "
                        "$integrator and $face_normals parameters (default: all groups)")
    p.add_argument("-o", "--output", type=Path, default=Path("out/shading"), help="report folder (default out/shading)")
    p.add_argument("--res", type=int, default=128, help="image width and height in pixels (default 128)")
    p.add_argument("--reference-spp", type=int, default=256, help="samples per pixel of the references (default 256)")
    p.add_argument("--levels", type=int, default=None, help="only the coarsest N tessellations of each sphere")
    p.add_argument("--room-spp", type=int, default=1024,
                   help="samples per pixel of the room's path tracing (default 1024)")
    p.add_argument("--room-res", type=int, default=96, help="room image size in pixels (default 96)")
    add_sampling_args(p, spp=16, passes=4)
    add_workers_arg(p, "the renders one after another in this process")
    add_scheduler_arg(p)
    p.set_defaults(func=run_shading)


def run_shading(args) -> int:
    groups, custom = [], []
    for s in args.scenes or GROUPS:
        if s == "sphere":
            groups += ["uvsphere", "icosphere"]
        elif s in GROUPS:
            groups.append(s)
        else:
            custom.append(Path(s))
    for name, v in (("--res", args.res), ("--spp", args.spp), ("--reference-spp", args.reference_spp),
                    ("--room-spp", args.room_spp), ("--room-res", args.room_res)):
        if v is None or v < 1:
            raise ShadingError(f"{name} {v}: must be a positive integer")
    check_workers(args.workers)
    if args.levels is not None and args.levels < 1:
        raise ShadingError(f"--levels {args.levels}: must be a positive integer")
    passes = 4 if args.passes is None else args.passes  # --passes 0 is an error, not the default
    check_sizes(args, passes, room="room" in groups)
    check_writable(args.output, folder=True)  # before the study renders
    with open_cluster(args, args.variant or DEFAULT_VARIANT) as cluster:  # --scheduler: the renders as Dask tasks
        out = run_study(args.output, groups, custom, res=args.res, spp=args.spp, ref_spp=args.reference_spp,
                        passes=passes, seed=args.seed, levels=args.levels, defines=render.parse_defines(args.defines),
                        room_res=args.room_res, room_spp=args.room_spp, variant=args.variant,
                        workers=args.workers, executor=cluster.executor if cluster is not None else None)
        ran_on = cluster_line(cluster.header()) if cluster is not None else None
    print(f"wrote {out['html']} and {out['markdown']} ({out['seconds']:.1f} s)" + (f"; {ran_on}" if ran_on else ""))
    return 0


def check_sizes(args, passes: int, room: bool) -> None:
    """Before the study renders, each message naming the options typed: the
    spp ranges and passes (:func:`steradian.render.split_spp`), the image
    sides (res x res at most :data:`steradian.render.MAX_FILM_PIXELS`), and
    the samples of each Mitsuba launch (a method image is one launch of
    --spp, a reference pass one of --reference-spp / passes, a room pass one
    of --room-spp / passes), at most :data:`steradian.render.MAX_LAUNCH_SAMPLES`."""
    render.split_spp(args.spp, 1)
    render.split_spp(args.reference_spp, passes, spp_name="--reference-spp {}")
    room_passes = max(2, passes)  # the room's indirect light needs a standard error
    if room:
        render.split_spp(args.room_spp, room_passes, spp_name="--room-spp {}",
                         passes_name="the room's {} passes (--passes, at least 2)")
    side = math.isqrt(render.MAX_FILM_PIXELS)
    ref = -(-args.reference_spp // passes)
    launches = [("--res", args.res, f"--spp {args.spp}", args.spp),
                ("--res", args.res, f"--reference-spp {args.reference_spp} over {passes} passes", ref)]
    if room:
        n = -(-args.room_spp // room_passes)
        launches.append(("--room-res", args.room_res, f"--room-spp {args.room_spp} over {room_passes} passes", n))
    for res_name, res, spp_name, spp in launches:
        if res > side:
            raise ShadingError(f"{res_name} {res}: must be at most {side} (a {res} x {res} image is {res * res} "
                               f"pixels, more than the limit of {render.MAX_FILM_PIXELS} per film)")
        if res * res * spp > render.MAX_LAUNCH_SAMPLES:
            raise ShadingError(f"{res_name} {res} with {spp_name}: {res} x {res} pixels x {spp} spp = "
                               f"{res * res * spp} samples in one Mitsuba launch, more than its limit of "
                               f"{render.MAX_LAUNCH_SAMPLES}")
