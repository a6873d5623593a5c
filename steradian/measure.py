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
- :func:`select_emitters`, :func:`find_shape`, :func:`luminaire_bounds`,
  :func:`far_field_distance`, :func:`exact_for`: which emitters and shapes a
  measurement uses, the luminaire's size and far-field distance, and whether
  the measurement is exact.
- :func:`parse_quantities`, :func:`render_layer_names`, :func:`render_layers`:
  ``steradian render --quantity`` (radiance, irradiance and flux layers from
  the same camera passes).

Elsewhere: what the output channels mean, and the conversion of spectra to
linear sRGB or luminous figures, is :mod:`steradian.spectral`; the
``steradian measure`` command line and its point-CSV format is
:mod:`steradian.measure_cli`.

Spectral variants evaluate every figure at each 1 nm of 360..830 nm (exact
wavelength quadrature, so delta lights stay exact) and report linear sRGB
from the CIE 1931 functions as Mitsuba's film does (``MI_CIE_Y_NORMALIZATION``):
a ybar-weighted mean spectral density, per nm (:func:`steradian.spectral.output_units`,
:func:`steradian.spectral.channel_meaning`), not watts integrated over wavelength; or lumens
etc. with V(lambda) (:mod:`steradian.photometry`).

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
from .spectral import (channel_meaning, color_channels, color_to_output, film_to_luminous, grid_groups,
                       output_units, spectral_to_output)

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


def has_reflectors(scene) -> bool:
    """Whether the scene has a shape that can reflect light (every Mitsuba
    shape has a BSDF, emitting shapes included; ``null`` does not reflect)."""
    return any("Null" not in s.bsdf().class_name() for s in scene.shapes())


def effective_interreflections(scene, interreflections: int) -> int:
    """``interreflections``, or 0 when the scene has nothing to reflect
    (:func:`has_reflectors`): then the path estimate is skipped."""
    return interreflections if has_reflectors(scene) else 0


def _photometric_notes(photometric: bool) -> list[str]:
    from . import photometry

    return [photometry.assumption(_mi().variant())] if photometric else []


def _stderr(res) -> np.ndarray:
    """A PassResult's stderr, NaN with a single pass."""
    return res.stderr if res.stderr is not None else np.full_like(res.mean, np.nan)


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
                 emitter_samples: int, cosine_samples: int, only=None) -> np.ndarray:
    """Mean over ``spp`` samples of E at each point: (N, 3|1) in RGB/mono,
    (N, 471) spectral densities on the 1 nm grid in spectral variants."""
    import drjit as dr

    mi = _mi()
    plug = _plugin()
    path = plug.make_path(interreflections) if interreflections else None
    N = p.shape[0]
    spectral = bool(mi.is_spectral)
    if spectral:
        grid, groups = grid_groups()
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
                               cosine_samples, path, only)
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
                                           cosine_samples, path, only)
                    vals[i, s, gi * k:(gi + 1) * k] = np.array(E, dtype=np.float64).reshape(-1)[:k]
    mean = vals.mean(axis=1)
    if spectral:
        mean = mean[:, :grid.size]
    return mean


def irradiance_values(scene, p: np.ndarray, n: np.ndarray, spp: int, seed: int, interreflections: int = 0,
                      photometric: bool = False, emitter_samples: int = 1, cosine_samples: int = 1,
                      only=None) -> np.ndarray:
    """One pass: E at each point (N, C), averaged over ``spp`` samples, in the
    output channels (RGB/mono, linear sRGB from spectra, or luminous)."""
    from .render import pass_seed

    mi = _mi()
    G = grid_groups()[1].shape[0] if mi.is_spectral else 1
    per = max(1, _MAX_LANES // max(1, spp * G))
    out = []
    for c, start in enumerate(range(0, p.shape[0], per)):
        chunk = _probe_chunk(scene, p[start:start + per], n[start:start + per], spp,
                             pass_seed(seed, 1000 + c) if c else seed, interreflections, emitter_samples,
                             cosine_samples, only)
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
    from .render import render_passes

    check_emitters(scene)
    p, n = validate_points(positions, normals)
    if int(interreflections) < 0:
        raise MeasureError(f"interreflections {interreflections}: must be >= 0")
    quantity = "illuminance" if photometric else "irradiance"
    notes = _photometric_notes(photometric)
    t0 = time.perf_counter()
    interreflections = effective_interreflections(scene, interreflections)
    if all_delta(scene) and interreflections == 0:
        mean = irradiance_values(scene, p, n, 1, seed, 0, photometric)
        return ProbeResult(mean, np.zeros_like(mean), color_channels(photometric), quantity, output_units(quantity),
                           True, 1, 1, seed, time.perf_counter() - t0, notes)
    res = render_passes(lambda s, k: irradiance_values(scene, p, n, k, s, interreflections, photometric,
                                                       emitter_samples, cosine_samples),
                        spp, passes, seed, progress=progress, desc="irradiance")
    return ProbeResult(np.asarray(res.mean, np.float64), np.asarray(_stderr(res), np.float64), color_channels(photometric),
                       quantity, output_units(quantity), False, res.spp_done, res.passes_done, seed, res.seconds, notes)


# --- emitters, shapes and the luminaire --------------------------------------------------

def select_emitters(scene, emitter_id: str | None = None) -> list:
    """The emitter with id (or shape id) ``emitter_id``, or every non-environment
    emitter; raises :class:`MeasureError` naming the id."""
    ems = check_emitters(scene)
    if emitter_id is None:
        chosen = [e for e in ems if not e.is_environment()]
        if not chosen:
            raise MeasureError("the scene has only environment emitters: they have no intensity distribution")
        return chosen
    names = []
    for e in ems:
        shape = e.get_shape()
        ids = {e.id()} | ({shape.id()} if shape is not None else set())
        names.append(e.id() if shape is None else f"{e.id()} (shape {shape.id()})")
        if emitter_id in ids:
            if e.is_environment():
                raise MeasureError(f"emitter {emitter_id!r} is an environment emitter: it has no intensity "
                                   "distribution")
            return [e]
    raise MeasureError(f"emitter {emitter_id!r} is not in the scene (emitters: {', '.join(names)})")


def find_shape(scene, shape_id: str):
    ids = []
    for s in scene.shapes():
        ids.append(s.id())
        if s.id() == shape_id:
            return s
    raise MeasureError(f"shape {shape_id!r} is not in the scene (shapes: {', '.join(ids) or 'none'})")


def luminaire_bounds(scene, emitters) -> tuple[np.ndarray, float]:
    """Center and size (bounding-box diagonal, m) of the luminaire: the chosen
    emitters together with the scene's geometry, which blocks or reflects
    their light."""
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    boxes = [e.bbox() for e in emitters] + [s.bbox() for s in scene.shapes()]
    for b in boxes:
        bmin = np.array([float(b.min[i]) for i in range(3)])
        bmax = np.array([float(b.max[i]) for i in range(3)])
        if np.all(np.isfinite(bmin)) and np.all(np.isfinite(bmax)) and np.all(bmax >= bmin):
            lo = np.minimum(lo, bmin)
            hi = np.maximum(hi, bmax)
    if not np.all(np.isfinite(lo)):
        raise MeasureError("the chosen emitters have no finite position (environment light?)")
    return 0.5 * (lo + hi), float(np.linalg.norm(hi - lo))


#: The photometric distance rule: measure at >= 5 luminaire sizes (IES LM-79-08 sec. 9.3.1,
#: CIE 121:1996 sec. 4), where the inverse-square law holds to about 1 %.
FAR_FIELD_FACTOR = 5.0


def far_field_distance(size: float, distance: float | None = None) -> float:
    rule = FAR_FIELD_FACTOR * size
    if distance is None:
        return max(rule, 1.0)
    if not (distance > 0 and math.isfinite(distance)):
        raise MeasureError(f"distance {distance}: must be a positive number of metres")
    if distance < rule:
        raise MeasureError(f"distance {distance:g} m is below the photometric distance "
                           f"{FAR_FIELD_FACTOR:g} x luminaire size = {rule:g} m")
    return float(distance)


def angular_grid(resolution: tuple[int, int]):
    """Pixel-center angles and exact solid angles of a theta x phi grid.

    Rows: theta in [0, pi] from world +z; columns: phi in [0, 2 pi) from +x
    toward +y. Pixel (i, j) spans [i, i+1] pi/H x [j, j+1] 2 pi/W; its solid
    angle is (cos theta_i - cos theta_i+1) 2 pi / W (exact).
    """
    H, W = (int(v) for v in resolution)
    if H < 1 or W < 1:
        raise MeasureError(f"resolution {H}x{W}: both must be positive")
    t_edges = np.linspace(0.0, math.pi, H + 1)
    theta = 0.5 * (t_edges[:-1] + t_edges[1:])
    phi = (np.arange(W) + 0.5) * 2.0 * math.pi / W
    omega_row = (np.cos(t_edges[:-1]) - np.cos(t_edges[1:])) * 2.0 * math.pi / W
    return theta, phi, omega_row, t_edges


def _dirs(theta, phi) -> np.ndarray:
    theta, phi = np.broadcast_arrays(theta, phi)
    st = np.sin(theta)
    return np.stack([st * np.cos(phi), st * np.sin(phi), np.cos(theta)], axis=-1)


def parse_resolution(text: str) -> tuple[int, int]:
    try:
        h, w = text.lower().split("x")
        res = int(h), int(w)
    except ValueError:
        raise MeasureError(f"--resolution {text!r}: expected THETAxPHI, e.g. 90x180") from None
    if min(res) < 1 or res[0] * res[1] > 4_000_000:
        raise MeasureError(f"--resolution {text!r}: each size must be >= 1 and the grid at most 4e6 pixels")
    return res


@dataclass
class IntensityMap:
    """I(theta, phi): ``mean``/``stderr`` (H, W, C) in W sr^-1 (cd photometric)."""

    mean: np.ndarray
    stderr: np.ndarray
    theta: np.ndarray
    phi: np.ndarray
    solid_angle: np.ndarray  # (H,) per pixel of each row, sr
    distance: float
    center: np.ndarray
    size: float
    channels: list[str]
    quantity: str
    units: str
    exact: bool
    spp: int
    passes: int
    seed: int
    seconds: float
    emitters: list[str]
    notes: list[str] = field(default_factory=list)

    def header(self) -> dict:
        return {"grid": {"theta": "rows, pixel centers (i + 0.5) pi / H, from world +z",
                         "phi": "columns, pixel centers (j + 0.5) 2 pi / W, from +x toward +y",
                         "solid_angle_sr": "per pixel of row i: (cos theta_i - cos theta_i+1) 2 pi / W",
                         "shape": [int(self.theta.size), int(self.phi.size)]},
                "solid_angle_per_row_sr": [float(v) for v in self.solid_angle],
                "far_field_distance_m": self.distance, "luminaire_center": [float(v) for v in self.center],
                "luminaire_size_m": self.size,
                "far_field_rule": f"distance >= {FAR_FIELD_FACTOR:g} x luminaire size; I = E r^2",
                "channels_meaning": channel_meaning(self.quantity),
                "emitters": self.emitters, "exact": self.exact, "spp": self.spp, "passes": self.passes,
                "seed": self.seed, "measure_seconds": self.seconds}


def _emitter_names(emitters) -> list[str]:
    out = []
    for e in emitters:
        s = e.get_shape()
        out.append(e.id() if s is None else f"{e.id()} (shape {s.id()})")
    return out


def exact_for(scene, emitters, interreflections: int) -> bool:
    """Whether measuring ``emitters`` is exact: delta lights only and no
    interreflections (one emitter sample per light, zero stderr)."""
    return all(_plugin().is_delta(e) for e in emitters) and interreflections == 0


#: The note of a far-field measurement without interreflections in a scene that reflects.
_DIRECT_ONLY = "direct light only: geometry blocks, reflections not counted (interreflections 0)"


def _far_field(scene, emitter: str | None, distance: float | None, interreflections: int):
    """The set-up of :func:`intensity_map` and :func:`emitted_flux`: the chosen
    emitters, the luminaire's center and size, the far-field distance, the
    interreflections that count (:func:`effective_interreflections`) and the
    direct-light-only note where reflections are left out."""
    ems = select_emitters(scene, emitter)
    center, size = luminaire_bounds(scene, ems)
    r = far_field_distance(size, distance)
    reflectors = has_reflectors(scene)
    if not reflectors:
        interreflections = 0
    notes = [_DIRECT_ONLY] if interreflections == 0 and reflectors else []
    return ems, center, size, r, interreflections, notes


def intensity_map(scene, emitter: str | None = None, resolution=(90, 180), spp: int = 16, passes: int = 4,
                  seed: int = 0, interreflections: int = 0, photometric: bool = False,
                  distance: float | None = None, progress: bool = False) -> IntensityMap:
    """Far-field radiant intensity I = E r^2 of ``emitter`` (id) or all
    emitters, on a theta x phi grid (:func:`angular_grid`), measured at pixel
    centers on a sphere of radius ``distance`` (default: 5 x luminaire size,
    at least 1 m) around the luminaire, receivers facing its center.

    Exact (zero stderr) for delta emitters without interreflections.
    """
    from .render import render_passes

    ems, center, size, r, interreflections, direct_notes = _far_field(scene, emitter, distance, interreflections)
    theta, phi, omega_row, _ = angular_grid(resolution)
    H, W = theta.size, phi.size
    d = _dirs(theta[:, None], phi[None, :]).reshape(-1, 3)
    p = center + r * d
    n = -d
    # Always the chosen emitters: with emitter=None an environment emitter must not add its
    # irradiance (pi L r^2) to the luminaire's intensity.
    only = ems

    def one(s, k):
        E = irradiance_values(scene, p, n, k, s, interreflections, photometric, only=only)
        return (E * r * r).reshape(H, W, -1)

    t0 = time.perf_counter()
    exact = exact_for(scene, ems, interreflections)
    if exact:
        mean = one(seed, 1)
        stderr, spp_done, passes_done = np.zeros_like(mean), 1, 1
    else:
        res = render_passes(one, spp, passes, seed, progress=progress, desc="intensity")
        mean, spp_done, passes_done = res.mean, res.spp_done, res.passes_done
        stderr = _stderr(res)
    quantity = "luminous_intensity" if photometric else "intensity"
    notes = _photometric_notes(photometric) + direct_notes
    if interreflections and len(ems) < len(list(scene.emitters())):
        notes.append("interreflected light includes every emitter of the scene")
    return IntensityMap(np.asarray(mean, np.float64), np.asarray(stderr, np.float64), theta, phi, omega_row, r,
                        center, size, color_channels(photometric), quantity, output_units(quantity), exact,
                        spp_done, passes_done, seed, time.perf_counter() - t0, _emitter_names(ems), notes)


# --- flux --------------------------------------------------------------------------------

@dataclass
class FluxResult:
    """A flux (W; lm photometric): ``value`` and ``stderr`` are (C,)."""

    value: np.ndarray
    stderr: np.ndarray
    channels: list[str]
    quantity: str
    units: str
    method: str
    spp: int
    passes: int
    seed: int
    seconds: float
    plugin_flux: np.ndarray | None = None  # from the emitter plugins' flux(), where all have one
    notes: list[str] = field(default_factory=list)

    def as_json(self) -> dict:
        def arr(a):
            return None if a is None else [float(v) for v in np.ravel(a)]

        out = {"flux": {"value": arr(self.value), "stderr": arr(self.stderr), "units": self.units,
                        "channels": self.channels, "quantity": self.quantity, "method": self.method,
                        "channels_meaning": channel_meaning(self.quantity)},
               "spp": self.spp, "passes": self.passes, "seed": self.seed}
        if self.plugin_flux is not None:
            out["plugin_flux"] = {"value": arr(self.plugin_flux), "units": self.units,
                                  "method": "closed form, emitter plugin flux()"}
        if self.notes:
            out["notes"] = self.notes
        return out


def plugin_flux(emitters, photometric: bool = False) -> np.ndarray | None:
    """Sum of the emitters' own ``flux()`` in the output channels, or None
    when one of them has no ``flux()`` method."""
    from . import photometry

    mi = _mi()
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


def emitted_flux(scene, emitter: str | None = None, resolution=(90, 180), spp: int = 16, passes: int = 4,
                 seed: int = 0, interreflections: int = 0, photometric: bool = False,
                 distance: float | None = None, progress: bool = False) -> FluxResult:
    """Total flux leaving the luminaire: Phi = integral of I dOmega over the
    sphere, estimated as sum_pixels dOmega_ij * mean of I at ``spp`` directions
    jittered uniformly (in cos theta and phi) inside each pixel of the grid
    (stratified Monte Carlo, unbiased; stderr from ``passes`` passes).
    ``plugin_flux`` carries the emitters' closed form ``flux()`` where they
    all have one.
    """
    from .render import render_passes

    ems, center, _, r, interreflections, direct_notes = _far_field(scene, emitter, distance, interreflections)
    _, _, omega_row, t_edges = angular_grid(resolution)
    H, W = omega_row.size, int(resolution[1])
    # Always the chosen emitters: with emitter=None an environment emitter must not add its
    # irradiance (pi L r^2) to the luminaire's intensity.
    only = ems
    c0, c1 = np.cos(t_edges[:-1]), np.cos(t_edges[1:])

    def one(s, k):
        rng = np.random.default_rng(s)
        u = rng.random((H, W, k))
        v = rng.random((H, W, k))
        # Uniform in solid angle inside pixel (i, j): cos theta uniform in [c1, c0], phi uniform.
        cos_t = c0[:, None, None] + u * (c1 - c0)[:, None, None]
        ph = (np.arange(W)[None, :, None] + v) * 2.0 * math.pi / W
        st = np.sqrt(np.maximum(0.0, 1.0 - cos_t ** 2))
        d = np.stack([st * np.cos(ph), st * np.sin(ph), cos_t], axis=-1).reshape(-1, 3)
        E = irradiance_values(scene, center + r * d, -d, 1, s, interreflections, photometric, only=only)
        intensity = (E * r * r).reshape(H, W, k, -1).mean(axis=2)
        return (intensity * omega_row[:, None, None]).sum(axis=(0, 1))

    t0 = time.perf_counter()
    res = render_passes(one, spp, passes, seed, progress=progress, desc="flux")
    quantity = "luminous_flux" if photometric else "flux"
    notes = _photometric_notes(photometric) + direct_notes
    return FluxResult(np.asarray(res.mean, np.float64), np.asarray(_stderr(res), np.float64), color_channels(photometric),
                      quantity, output_units(quantity),
                      f"sum of I dOmega over a {H}x{W} grid, I = E r^2 at r = {r:g} m, jittered directions",
                      res.spp_done, res.passes_done, seed, time.perf_counter() - t0,
                      plugin_flux(ems, photometric), notes)


def received_flux(scene, shape_id: str, spp: int = 1024, passes: int = 4, seed: int = 0,
                  interreflections: int = 0, photometric: bool = False, sides: str = "both",
                  progress: bool = False) -> FluxResult:
    """Flux received by shape ``shape_id``: Phi = integral over its area of E,
    estimated as mean E(p)/pdf(p) over points from ``shape.sample_position``
    (area sampling, pdf in m^-2). ``sides``: "front" (the shape's normal),
    "back", or "both" (default: the sum; a sheet receives on both faces)."""
    import drjit as dr

    from .render import render_passes

    mi = _mi()
    check_emitters(scene)
    shape = find_shape(scene, shape_id)
    if sides not in ("front", "back", "both"):
        raise MeasureError(f"sides {sides!r}: must be front, back or both")
    interreflections = effective_interreflections(scene, interreflections)

    def sample_points(rng, k):
        uv = rng.random((k, 2))
        if _jit():
            ps = shape.sample_position(0.0, mi.Point2f(mi.Float(uv[:, 0].astype(np.float32)),
                                                       mi.Float(uv[:, 1].astype(np.float32))))
            dr.eval(ps)
            p = np.array(ps.p, np.float64).reshape(3, -1).T
            n = np.array(ps.n, np.float64).reshape(3, -1).T
            pdf = np.array(ps.pdf, np.float64).ravel()
        else:
            rows = [shape.sample_position(0.0, mi.Point2f(*map(float, x))) for x in uv]
            p = np.array([np.array(s.p) for s in rows], np.float64)
            n = np.array([np.array(s.n) for s in rows], np.float64)
            pdf = np.array([float(s.pdf) for s in rows])
        return p, n, pdf

    def one(s, k):
        rng = np.random.default_rng(s)
        p, n, pdf = sample_points(rng, k)
        total = 0.0
        if sides in ("front", "both"):
            total = total + irradiance_values(scene, p, n, 1, s, interreflections, photometric)
        if sides in ("back", "both"):
            total = total + irradiance_values(scene, p, -n, 1, s + 1, interreflections, photometric)
        return (total / pdf[:, None]).mean(axis=0)

    t0 = time.perf_counter()
    res = render_passes(one, spp, passes, seed, progress=progress, desc="received flux")
    quantity = "luminous_flux" if photometric else "flux"
    return FluxResult(np.asarray(res.mean, np.float64), np.asarray(_stderr(res), np.float64), color_channels(photometric),
                      quantity, output_units(quantity),
                      f"integral of E over shape {shape_id!r} ({sides} side(s)), area sampling", res.spp_done,
                      res.passes_done, seed, time.perf_counter() - t0, None, _photometric_notes(photometric))


# --- render --quantity -------------------------------------------------------------------

RENDER_QUANTITIES = ("radiance", "irradiance", "flux")


def parse_quantities(text: str) -> list[str]:
    """``"radiance,irradiance"`` -> ["radiance", "irradiance"] (validated)."""
    qs = [q.strip() for q in str(text).split(",") if q.strip()]
    bad = [q for q in qs if q not in RENDER_QUANTITIES]
    if not qs or bad:
        raise MeasureError(f"--quantity {text!r}: expected a comma-separated list of {', '.join(RENDER_QUANTITIES)}")
    return list(dict.fromkeys(qs))


def render_layer_names(quantities: list[str], photometric: bool = False) -> list[str]:
    """Layer names of ``quantities``: themselves, or their photometric twins
    (radiance -> luminance, irradiance -> illuminance, flux -> luminous_flux)."""
    from . import photometry

    return [photometry.PHOTOMETRIC[q] if photometric else q for q in quantities]


def render_layers(scene, quantities: list[str], spp: int, passes: int, seed: int, progress: bool = True,
                  desc: str = "render", photometric: bool = False):
    """Render ``quantities`` from the scene's first sensor in the same passes;
    return ``(PassResult of the first layer, {layer: array})`` with
    ``<layer>_stderr`` layers when passes >= 2.

    radiance: the scene's integrator (W m^-2 sr^-1); irradiance: the
    ``irradiance`` integrator (W m^-2); flux: its ``flux`` AOV (W per pixel),
    which needs an orthographic sensor.

    ``photometric``: the layers are named and valued as their photometric
    twins (:func:`render_layer_names`; cd m^-2, lx, lm per pixel), one channel
    ``Y`` from :func:`film_to_luminous`. The conversion is applied to every
    pass before the passes are accumulated, so ``<layer>_stderr`` is the
    spread of the converted passes: converting the RGB standard errors
    afterwards would ignore the covariance between channels (the standard
    error of w . C is sqrt(w^T Cov w) / sqrt(K), not w . stderr).
    """
    import drjit as dr

    from .render import mitsuba_render_fn, render_passes

    mi = _mi()
    plug = _plugin()
    quantities = parse_quantities(",".join(quantities))
    sensor = scene.sensors()[0]
    if "flux" in quantities and plug.ortho_pixel_area(sensor) is None:
        raise MeasureError(f"--quantity flux needs an orthographic sensor (the scene's first sensor is "
                           f"{sensor.class_name()})")
    if ("irradiance" in quantities or "flux" in quantities):
        check_emitters(scene)
    k = len(plug.channel_suffixes())
    own = scene.integrator()
    own_is_irradiance = type(own).__name__ == "IrradianceIntegrator"
    if "radiance" in quantities and own_is_irradiance:
        raise MeasureError("the scene's integrator is 'irradiance': it renders irradiance (W m^-2), not radiance; "
                           "use --quantity irradiance (or irradiance,flux)")
    radiance_fn = mitsuba_render_fn(scene) if "radiance" in quantities else None
    # The scene's own irradiance integrator keeps its parameters (interreflections ...).
    integ = None
    if {"irradiance", "flux"} & set(quantities):
        integ = own if own_is_irradiance else mi.load_dict({"type": "irradiance"})
    widths: dict[str, int] = {}

    def one(s, n):
        parts = {}
        if radiance_fn is not None:
            parts["radiance"] = radiance_fn(s, n)
        if integ is not None:
            img = mi.render(scene, integrator=integ, seed=s, spp=n)
            dr.eval(img)
            arr = np.array(img, dtype=np.float32)
            parts["irradiance"] = arr[..., :k]
            parts["flux"] = arr[..., arr.shape[-1] - k:]
        chosen = [parts[q] for q in quantities]
        if photometric:
            chosen = [film_to_luminous(a) for a in chosen]
        for q, a in zip(quantities, chosen):
            widths[q] = a.shape[-1]
        return np.concatenate(chosen, axis=-1)

    res = render_passes(one, spp, passes, seed, progress=progress, desc=desc)
    names = render_layer_names(quantities, photometric)
    layers = {}
    start = 0
    for q, name in zip(quantities, names):
        w = widths[q]
        layers[name] = res.mean[..., start:start + w]
        start += w
    if res.stderr is not None:
        start = 0
        for q, name in zip(quantities, names):
            w = widths[q]
            layers[name + "_stderr"] = res.stderr[..., start:start + w]
            start += w
    first = names[0]
    res.mean = layers[first]
    res.stderr = layers.get(first + "_stderr")
    res.extra["quantities"] = names
    return res, layers
