"""Radiometric measurements: irradiance probes, intensity maps, flux.

Every function takes a loaded Mitsuba scene (current variant, steradian's
plugins registered: see :func:`steradian.set_variant`) and returns numpy
arrays in SI units, with the standard error of the mean over independent
passes (:func:`steradian.render.render_passes`) for every Monte Carlo figure.

Public API
----------
- :func:`irradiance_probes` ``(scene, positions, normals, spp=64, passes=4,
  seed=0, interreflections=0, photometric=False) -> ProbeResult``:
  irradiance E (W m^-2; lx with ``photometric``) at N points with unit
  normals, over the hemisphere of each normal, with shadows. ``.mean`` and
  ``.stderr`` are (N, C) (C = 3 in RGB/spectral, 1 in mono or photometric).
  With only delta emitters (point, spot, warnspot ...) and no
  interreflections the result is exact: one emitter sample per light,
  ``.exact`` is True and ``.stderr`` is all zeros.
- :func:`intensity_map` ``(scene, emitter=None, resolution=(90, 180), ...)
  -> IntensityMap``: the far-field radiant intensity I(theta, phi) (W sr^-1)
  of one or all emitters, with what the scene's geometry blocks or reflects,
  as I = E r^2 on a sphere of radius r around the luminaire.
- :func:`emitted_flux` ``(scene, emitter=None, ...) -> FluxResult``: total
  emitted flux (W), sum of I dOmega over the intensity map, plus the
  emitter plugin's own ``flux()`` where it has one.
- :func:`received_flux` ``(scene, shape_id, ...) -> FluxResult``: flux (W)
  received by a shape, the integral of E over its area by area sampling.
- :func:`read_points` / :func:`write_probe_csv`: the CSV format of
  ``steradian measure irradiance``.
- :func:`register`: the ``steradian measure`` subcommands.

Spectral variants evaluate every figure at each 1 nm of 360..830 nm (exact
wavelength quadrature, so delta lights stay exact) and report linear sRGB
from the CIE 1931 functions as Mitsuba's film does (``MI_CIE_Y_NORMALIZATION``),
or lumens etc. with V(lambda) (:mod:`steradian.photometry`).

References: the irradiance estimator is documented in
``steradian.plugins.irradiance``; I = E r^2 in the far field and the
photometric distance rule (at least 5 luminaire sizes) follow IES LM-79 /
CIE 121:1996.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .errors import SteradianError

#: Lanes per Dr.Jit launch when measuring many points (memory bound).
_MAX_LANES = 1 << 21


class MeasureError(SteradianError):
    """Bad input to a measurement (points, ids, scene without emitters)."""


@dataclass
class ProbeResult:
    """Irradiance at N probes: ``mean`` and ``stderr`` are (N, C)."""

    mean: np.ndarray
    stderr: np.ndarray
    channels: list[str]
    quantity: str  # "irradiance" or "illuminance"
    units: str
    exact: bool
    spp: int
    passes: int
    seed: int
    seconds: float
    notes: list[str] = field(default_factory=list)


# --- helpers ------------------------------------------------------------------------------

def _mi():
    import mitsuba as mi
    return mi


def _jit() -> bool:
    import drjit as dr
    mi = _mi()
    return dr.is_jit_v(mi.Float)


def _plugin():
    from steradian.plugins import irradiance
    return irradiance


def check_emitters(scene) -> list:
    ems = list(scene.emitters())
    if not ems:
        raise MeasureError("the scene has no emitter: nothing to measure")
    return ems


def all_delta(scene) -> bool:
    return all(_plugin().is_delta(e) for e in scene.emitters())


def _color_channels(photometric: bool) -> list[str]:
    mi = _mi()
    if photometric or mi.is_monochromatic:
        return ["Y"]
    return ["R", "G", "B"]


def _grid_groups():
    """Spectral variants: the 1 nm grid split into lanes of 4 wavelengths
    (Mitsuba's spectral width); the last group is padded (weight 0)."""
    from . import photometry

    grid = photometry.wavelength_grid()
    g = -(-grid.size // 4)
    padded = np.full(g * 4, grid[-1])
    padded[:grid.size] = grid
    return grid, padded.reshape(g, 4)


def _cie_xyz_on_grid() -> np.ndarray:
    """Mitsuba's CIE 1931 functions on the 1 nm grid, (471, 3)."""
    from . import photometry

    mi = _mi()
    grid = photometry.wavelength_grid()
    if _jit():
        return np.array(mi.cie1931_xyz(mi.Float(grid.astype(np.float32)))).T.astype(np.float64)
    return np.array([np.array(mi.cie1931_xyz(float(w))) for w in grid], dtype=np.float64)


def _xyz_to_srgb_matrix() -> np.ndarray:
    mi = _mi()
    cols = []
    for e in np.eye(3):
        c = mi.xyz_to_srgb(mi.Color3f(*[float(v) for v in e]))
        cols.append(np.array(c, dtype=np.float64).reshape(-1)[:3])
    return np.array(cols).T


def spectral_to_output(spec: np.ndarray, photometric: bool) -> np.ndarray:
    """(..., 471) spectral densities on the grid -> (..., 3) linear sRGB (as
    Mitsuba's film: XYZ = sum cmf S dlambda * MI_CIE_Y_NORMALIZATION) or
    (..., 1) luminous figures (683 V(lambda))."""
    from . import photometry

    if photometric:
        return photometry.luminous_from_spectrum(spec)[..., None]
    mi = _mi()
    xyz = spec @ _cie_xyz_on_grid() * (photometry.GRID_STEP_NM * float(mi.MI_CIE_Y_NORMALIZATION))
    return xyz @ _xyz_to_srgb_matrix().T


def color_to_output(values: np.ndarray, photometric: bool) -> np.ndarray:
    from . import photometry

    return photometry.luminous_from_color(values) if photometric else values


def _as_numpy_spectrum(E, k: int) -> np.ndarray:
    """A Dr.Jit Spectrum/Color of L lanes (JIT variants) -> (L, k) float64."""
    return np.array(E, dtype=np.float64).reshape(k, -1).T


# --- irradiance probes -------------------------------------------------------------------

def validate_points(positions, normals) -> tuple[np.ndarray, np.ndarray]:
    """Check (N, 3) positions and normals; return float64 copies with unit normals.

    Raises :class:`MeasureError` naming the first bad row (0-based index).
    """
    p = np.asarray(positions, dtype=np.float64)
    n = np.asarray(normals, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or n.shape != p.shape:
        raise MeasureError(f"positions and normals must both be (N, 3) arrays, got {p.shape} and {n.shape}")
    if p.shape[0] == 0:
        raise MeasureError("no points to measure")
    bad = ~np.isfinite(p).all(axis=1) | ~np.isfinite(n).all(axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise MeasureError(f"point {i}: position or normal is not a finite number (NaN or inf)")
    length = np.linalg.norm(n, axis=1)
    if (length < 1e-12).any():
        i = int(np.argmax(length < 1e-12))
        raise MeasureError(f"point {i}: the normal has zero length")
    return p, n / length[:, None]


def _probe_chunk(scene, p: np.ndarray, n: np.ndarray, spp: int, seed: int, interreflections: int,
                 emitter_samples: int, cosine_samples: int) -> np.ndarray:
    """Mean over ``spp`` samples of E at each point: (N, 3|1) in RGB/mono,
    (N, 471) spectral densities on the 1 nm grid in spectral variants."""
    import drjit as dr

    mi = _mi()
    plug = _plugin()
    path = plug.make_path(interreflections) if interreflections else None
    N = p.shape[0]
    spectral = bool(mi.is_spectral)
    if spectral:
        grid, groups = _grid_groups()
        G = groups.shape[0]
        k = 4
    else:
        G, k = 1, (1 if mi.is_monochromatic else 3)
    lanes = N * spp * G
    sampler = mi.load_dict({"type": "independent"})
    if _jit():
        sampler.seed(seed, lanes)
        idx = dr.arange(mi.UInt32, lanes)
        point = idx // (spp * G)
        g = idx % G

        def gather3(a):
            return [dr.gather(mi.Float, mi.Float(a[:, j].astype(np.float32)), point) for j in range(3)]

        P = mi.Point3f(*gather3(p))
        Nn = dr.normalize(mi.Vector3f(*gather3(n)))
        wl = None
        if spectral:
            flat = mi.Float(groups.reshape(-1).astype(np.float32))
            wl = mi.Spectrum(*[dr.gather(mi.Float, flat, g * 4 + j) for j in range(4)])
        si = plug.receiver_interaction(P, mi.Normal3f(Nn), wl)
        E = plug.irradiance_at(scene, si, sampler, mi.Bool(True), interreflections, emitter_samples,
                               cosine_samples, path)
        dr.eval(E)
        vals = _as_numpy_spectrum(E, k).reshape(N, spp, G * k)
    else:
        sampler.seed(seed, 1)
        vals = np.zeros((N, spp, G * k))
        for i in range(N):
            P = mi.Point3f(*p[i])
            Nn = mi.Normal3f(*n[i])
            for s in range(spp):
                for gi in range(G):
                    wl = mi.Spectrum(*groups[gi]) if spectral else None
                    si = plug.receiver_interaction(P, Nn, wl)
                    E = plug.irradiance_at(scene, si, sampler, True, interreflections, emitter_samples,
                                           cosine_samples, path)
                    vals[i, s, gi * k:(gi + 1) * k] = np.array(E, dtype=np.float64).reshape(-1)[:k]
    mean = vals.mean(axis=1)
    if spectral:
        mean = mean[:, :grid.size]
    return mean


def irradiance_values(scene, p: np.ndarray, n: np.ndarray, spp: int, seed: int, interreflections: int = 0,
                      photometric: bool = False, emitter_samples: int = 1, cosine_samples: int = 1) -> np.ndarray:
    """One pass: E at each point (N, C), averaged over ``spp`` samples, in the
    output channels (RGB/mono, linear sRGB from spectra, or luminous)."""
    from .render import pass_seed

    mi = _mi()
    G = _grid_groups()[1].shape[0] if mi.is_spectral else 1
    per = max(1, _MAX_LANES // max(1, spp * G))
    out = []
    for c, start in enumerate(range(0, p.shape[0], per)):
        chunk = _probe_chunk(scene, p[start:start + per], n[start:start + per], spp,
                             pass_seed(seed, 1000 + c) if c else seed, interreflections, emitter_samples,
                             cosine_samples)
        out.append(chunk)
    raw = np.concatenate(out, axis=0)
    return spectral_to_output(raw, photometric) if mi.is_spectral else color_to_output(raw, photometric)


def irradiance_probes(scene, positions, normals, spp: int = 64, passes: int = 4, seed: int = 0,
                      interreflections: int = 0, photometric: bool = False, progress: bool = False,
                      emitter_samples: int = 1, cosine_samples: int = 1) -> ProbeResult:
    """Irradiance at points ``positions`` (N, 3) on receivers with normals
    ``normals`` (N, 3; normalized here), world space.

    Returns a :class:`ProbeResult`: ``mean`` and ``stderr`` (N, C) in W m^-2
    (lx with ``photometric``). Exact, with zero ``stderr`` and one sample,
    when every emitter is a delta light and ``interreflections == 0``;
    otherwise ``spp`` samples per point split over ``passes`` independent
    passes (``stderr`` is NaN with a single pass).
    """
    from . import exr, photometry
    from .render import render_passes

    mi = _mi()
    check_emitters(scene)
    p, n = validate_points(positions, normals)
    if int(interreflections) < 0:
        raise MeasureError(f"interreflections {interreflections}: must be >= 0")
    quantity = "illuminance" if photometric else "irradiance"
    notes = [photometry.assumption(mi.variant())] if photometric else []
    t0 = time.perf_counter()
    if all_delta(scene) and interreflections == 0:
        mean = irradiance_values(scene, p, n, 1, seed, 0, photometric)
        return ProbeResult(mean, np.zeros_like(mean), _color_channels(photometric), quantity, exr.UNITS[quantity],
                           True, 1, 1, seed, time.perf_counter() - t0, notes)
    res = render_passes(lambda s, k: irradiance_values(scene, p, n, k, s, interreflections, photometric,
                                                       emitter_samples, cosine_samples),
                        spp, passes, seed, progress=progress, desc="irradiance")
    stderr = res.stderr if res.stderr is not None else np.full_like(res.mean, np.nan)
    return ProbeResult(np.asarray(res.mean, np.float64), np.asarray(stderr, np.float64), _color_channels(photometric),
                       quantity, exr.UNITS[quantity], False, res.spp_done, res.passes_done, seed, res.seconds, notes)
