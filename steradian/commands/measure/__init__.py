"""``steradian measure irradiance|intensity|flux``: radiometric measurements, one module each.

- :mod:`.irradiance`: irradiance at points from a CSV (:mod:`steradian.probes`, :mod:`steradian.pointcsv`);
  ``--grid``: :mod:`.grid`, a calculation grid with its map and page (:mod:`steradian.luminaires.grid`);
- :mod:`.intensity`: the far-field intensity distribution (:mod:`steradian.farfield`), to EXR, IES or
  EULUMDAT, with its polar diagram;
- :mod:`.flux`: emitted or received flux (:mod:`steradian.flux`).

Each parses, loads the scene once with the planned model, runs and writes through :mod:`.common`;
Ctrl-C and SIGTERM are handled in one place, :mod:`.interruption`. What the output channels mean
is :mod:`steradian.spectral`.
"""

from __future__ import annotations

from . import flux, intensity, irradiance
from .flux import run_flux
from .intensity import run_intensity
from .irradiance import run_irradiance

__all__ = ["register", "run_flux", "run_intensity", "run_irradiance"]


def register(sub) -> None:
    """``steradian measure irradiance|intensity|flux``."""
    p = sub.add_parser("measure", help="measure irradiance at points, intensity distributions, flux",
                       description="Radiometric measurements (W m^-2, W sr^-1, W; --photometric: lx, cd, lm).")
    msub = p.add_subparsers(dest="what", required=True, parser_class=type(p))
    for command in (irradiance, intensity, flux):
        command.register(msub)
