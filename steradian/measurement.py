"""The result of a radiometric measurement, and what the measurements share.

Public API
----------
- :class:`Measurement`: ``value`` and ``stderr`` in the output channels, with
  units, quantity, channel names, sample counts, exactness or method, notes.
  Irradiance probes (:mod:`steradian.probes`) return it as it is; intensity
  maps (:class:`steradian.farfield.IntensityMap`) and flux
  (:class:`steradian.flux.FluxResult`) add their own fields.
- :func:`output_labels` ``(quantity, photometric) -> dict``: the channels,
  quantity name and unit of a measurement of radiometric ``quantity``
  (its photometric twin with ``photometric``).
- :func:`photometric_notes`, :func:`pass_stderr`, :func:`sample_passes`: the
  notes, standard errors and pass loop every measurement uses; :func:`passes_run_by`: that
  loop's passes run elsewhere (``measure --scheduler``: :mod:`steradian.distributed.measure`).
- :func:`plugin_flux` ``(emitters, photometric) -> array | None``: the sum of
  the emitters' own ``flux()`` in the output channels (the closed form the
  flux measurements and their guards compare with).

Every figure is in SI units (W m^-2, W sr^-1, W; lx, cd, lm photometric),
with the standard error of the mean over independent passes
(:func:`steradian.render.render_passes`).
"""

from __future__ import annotations

import contextlib
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from .spectral import color_channels, color_to_output, output_units, spectral_to_output

__all__ = ["Measurement", "Passes", "output_labels", "pass_stderr", "passes_run_by", "photometric_notes", "plugin_flux",
           "sample_passes"]


@dataclass(kw_only=True)
class Measurement:
    """A measured figure: ``value`` and ``stderr`` have the output channels
    last (``channels``; C = 3 in RGB/spectral, 1 in mono or photometric).

    ``exact``: delta lights without interreflections, one sample per light,
    ``stderr`` all zeros. ``method``: how a Monte Carlo figure was estimated
    (empty where the quantity says it). ``stderr`` is NaN with a single pass.
    ``notes``: what the figure is and assumes; a note that starts with
    ``"warning: "`` is a consistency guard (an all-zero figure although the
    emitters emit, an emitted flux beyond its error bound from the plugins'
    ``flux()``), which the commands also print on the terminal.
    """

    value: np.ndarray
    stderr: np.ndarray
    channels: list[str]
    quantity: str  # "irradiance", "illuminance", "intensity", "luminous_flux" ...
    units: str
    spp: int
    passes: int
    seed: int
    seconds: float
    exact: bool = False
    method: str = ""
    notes: list[str] = field(default_factory=list)


def output_labels(quantity: str, photometric: bool) -> dict:
    """``channels``, ``quantity`` and ``units`` of a measurement of the
    radiometric ``quantity`` (its photometric twin with ``photometric``) in
    the current variant, as :class:`Measurement` keywords."""
    from . import photometry

    name = photometry.PHOTOMETRIC[quantity] if photometric else quantity
    return {"channels": color_channels(photometric), "quantity": name, "units": output_units(name)}


def photometric_notes(photometric: bool) -> list[str]:
    """The photometric weighting assumption of the current variant, as a note (none when radiometric)."""
    import mitsuba as mi

    from . import photometry

    return [photometry.assumption(mi.variant())] if photometric else []


def pass_stderr(res) -> np.ndarray:
    """A PassResult's stderr, NaN with a single pass."""
    return res.stderr if res.stderr is not None else np.full_like(res.mean, np.nan)


@dataclass
class Passes:
    """What :func:`sample_passes` returns: float64 mean and stderr, and the samples actually taken."""

    mean: np.ndarray
    stderr: np.ndarray
    spp: int
    passes: int
    seconds: float


#: Who runs the Monte Carlo passes of :func:`sample_passes` in this thread (``runner`` unset: this process;
#: :func:`passes_run_by`). Per thread: a worker with several threads runs several measurements' passes at once.
_pass_runner = threading.local()


@contextlib.contextmanager
def passes_run_by(runner):
    """While open, :func:`sample_passes` hands its Monte Carlo passes to
    ``runner(one, spp, passes, seed, progress, desc) -> Passes`` instead of running them here
    (an exact measurement is one call and stays here): a cluster runs pass i from the same
    ``pass_seed(seed, i)`` (:mod:`steradian.distributed.measure`), and a worker computes one pass of
    a measurement set up as on the client."""
    before = getattr(_pass_runner, "runner", None)
    _pass_runner.runner = runner
    try:
        yield
    finally:
        _pass_runner.runner = before


def sample_passes(one, exact: bool, spp: int, passes: int, seed: int, progress: bool, desc: str) -> Passes:
    """``one(seed, spp) -> array`` once with one sample when ``exact`` (zero
    stderr), else over ``passes`` independent passes
    (:func:`steradian.render.render_passes`: pass i is ``one(pass_seed(seed, i), n_i)``), or by
    the runner of :func:`passes_run_by`."""
    from .render import render_passes

    t0 = time.perf_counter()
    if exact:
        mean = np.asarray(one(seed, 1), np.float64)
        return Passes(mean, np.zeros_like(mean), 1, 1, time.perf_counter() - t0)
    runner = getattr(_pass_runner, "runner", None)
    if runner is not None:
        return runner(one, spp, passes, seed, progress, desc)
    res = render_passes(one, spp, passes, seed, progress=progress, desc=desc)
    return Passes(np.asarray(res.mean, np.float64), np.asarray(pass_stderr(res), np.float64), res.spp_done,
                  res.passes_done, time.perf_counter() - t0)


def plugin_flux(emitters, photometric: bool = False) -> np.ndarray | None:
    """Sum of the emitters' own ``flux()`` in the output channels, or None
    when one of them has no ``flux()`` method."""
    import mitsuba as mi

    from . import photometry

    total = None
    for e in emitters:
        f = getattr(e, "flux", None)
        if not callable(f):
            return None
        if mi.is_spectral:
            v = spectral_to_output(np.asarray(f(photometry.wavelength_grid()), np.float64)[None, :], photometric)[0]
        else:
            v = np.asarray(f(), np.float64).ravel()
            if mi.is_monochromatic:
                v = v[:1]
            v = color_to_output(v[None, :], photometric)[0]
        total = v if total is None else total + v
    return total
