"""``steradian measure irradiance SCENE --points P.csv``: irradiance (or illuminance) at points, to a
point CSV (:mod:`steradian.pointcsv`) from :mod:`steradian.probes`; ``--grid`` instead of
``--points`` is :mod:`.grid`."""

from __future__ import annotations

import sys
from pathlib import Path

from ...area_sampling import LIGHT_SAMPLING
from ...errors import MeasureError
from ..options import add_sampler_option
from . import grid
from .common import add_common_args, exact_note, exact_probes, header, measured, say_notes, setup, target_status

__all__ = ["register", "run_irradiance"]


def register(msub) -> None:
    q = msub.add_parser("irradiance", help="irradiance at points from a CSV (x,y,z,nx,ny,nz)")
    add_common_args(q, 256)
    where = q.add_mutually_exclusive_group(required=True)
    where.add_argument("--points", type=Path, help="CSV with columns x,y,z,nx,ny,nz (world space)")
    grid.add_grid_option(where)
    q.add_argument("-o", "--output", type=Path, default=None, help="output CSV (default: standard output)")
    _estimator_args(q)
    q.set_defaults(func=run_irradiance)


# --- the irradiance estimator's options (steradian.probes.irradiance_probes) ----------------------

def _estimator_args(q) -> None:
    """``--light-sampling`` and ``--sampler-type``; argparse refuses other values in one line (exit 2)."""
    q.add_argument("--light-sampling", choices=LIGHT_SAMPLING, default=LIGHT_SAMPLING[0],
                   help="estimator for uniform area lights (rectangle, triangle mesh, sphere, disk): "
                        "control_variate (default: the closed-form unoccluded irradiance minus the sampled "
                        "blocked part; where no ray is blocked its error is stated as the bound on an occluder "
                        "every ray missed, never 0), solid_angle (sampling the light's solid angle) or area (Mitsuba's "
                        "emitter sampling with cosine MIS, what every other light gets); see "
                        "steradian/area_sampling.py")
    add_sampler_option(q, "probes")

# --- end of the irradiance estimator's options ---------------------------------------------------


def run_irradiance(args) -> int:
    if args.grid is not None:  # an illuminance grid
        return grid.run_grid(args)
    from ...outputs import check_writable
    from ...pointcsv import read_points, write_probe_csv
    from ...probes import irradiance_probes
    from ...spectral import channel_meaning

    columns, rows, P, N = read_points(args.points)  # validate before loading the scene
    if args.output is not None and args.output.suffix.lower() != ".csv":
        raise MeasureError(f"-o {args.output}: the output must be a .csv file")
    if args.output is not None:
        check_writable(args.output)  # before the measurement
    loaded, st = setup(args, "irradiance", exact_probes)
    exact = exact_probes(loaded.scene, st.interreflections)
    r, cut = measured(args, st, lambda n, k, seed: st.call(
        irradiance_probes, P, N, spp=n, passes=k, seed=seed, interreflections=st.interreflections,
        photometric=args.photometric, progress=not args.no_progress, source=args.points,
        light_sampling=args.light_sampling, sampler_type=args.sampler_type), loaded.spp, exact)
    method = {"method": r.method} if r.method else {}  # which estimator and sampler the figures come from
    hdr = header(args, st, loaded.scene, {"measured": "received: irradiance at the points, in the scene", **method,
                                          "quantity": r.quantity, "units": r.units, "channels": r.channels,
                                          "spp": r.spp, "passes": r.passes, "exact": r.exact,
                                          "channels_meaning": channel_meaning(r.quantity), **cut.fields()}, r.notes)
    columns, rows = cut.mark_rows(columns, rows)
    write_probe_csv(args.output, columns, rows, r, hdr)
    msg = f"{len(rows)} points, {r.units}" + (", " + exact_note(loaded.spp, args.passes) if r.exact else
                                               f", {r.spp} spp in {r.passes} passes")
    if cut:
        msg += "; " + cut.note()
    if r.notes:
        msg += "; " + "; ".join(r.notes)
    import mitsuba as mi  # after set_variant: Dr.Jit picks its libLLVM at import

    if mi.is_spectral and not args.photometric:
        msg += "; " + channel_meaning(r.quantity)
    if args.output is not None:
        print(f"wrote {args.output} ({msg})")
    else:
        print(f"steradian: {msg}", file=sys.stderr)
    say_notes(r.notes, loaded.scene)
    return cut.exit_code(target_status(args, st))
