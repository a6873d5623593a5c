"""Irradiance probes: the irradiance at points on receivers, with shadows.

Public API
----------
- :func:`irradiance_probes` ``(scene, positions, normals, spp=64, passes=4,
  seed=0, interreflections=0, photometric=False) -> Measurement``:
  irradiance E (W m^-2; lx with ``photometric``) at N points with unit
  normals, over the hemisphere of each normal. ``.value`` and ``.stderr`` are
  (N, C) (C = 3 in RGB/spectral, 1 in mono or photometric). With only delta
  emitters (point, spot, warnspot ...) and no interreflections the result is
  exact: one emitter sample per light, ``.exact`` is True and ``.stderr`` is
  all zeros. A homogeneous absorbing medium filling the scene scales each
  light path by its Beer-Lambert transmittance (exact); other media are
  refused (:func:`steradian.selection.measurement_medium`).
- :func:`irradiance_values`: one pass of E at points in the output channels
  (what the far-field and flux measurements sample too).
- :func:`validate_points`: (N, 3) positions and normals, checked.

Spectral variants evaluate every figure at each 1 nm of 360..830 nm (exact
wavelength quadrature, so delta lights stay exact) and report linear sRGB
from the CIE 1931 functions as Mitsuba's film does (``MI_CIE_Y_NORMALIZATION``):
a ybar-weighted mean spectral density, per nm (:func:`steradian.spectral.output_units`,
:func:`steradian.spectral.channel_meaning`), not watts integrated over wavelength; or lux
with V(lambda) (:mod:`steradian.photometry`). The estimator is
:func:`steradian.estimators.irradiance_at`.
"""

from __future__ import annotations

import numpy as np

from . import area_sampling, estimators
from .errors import MeasureError
from .measurement import Measurement, output_labels, photometric_notes, sample_passes
from .samplers import AUTO, SAMPLER_TYPES, launch_counts, mitsuba_count
from .selection import all_delta, check_delta_light_distance, check_emitters, effective_interreflections, measurement_medium, medium_note
from .spectral import color_to_output, grid_groups, spectral_to_output

__all__ = ["SAMPLERS", "irradiance_probes", "irradiance_values", "pass_sampler", "resolve_sampler", "validate_points"]

#: Lanes per Dr.Jit launch when measuring many points (memory bound).
_MAX_LANES = 1 << 21

#: Per-pass samplers of the probes: :data:`steradian.samplers.SAMPLER_TYPES`. "auto" (the default) is
#: Mitsuba's ``multijitter`` (Kensler 2013, "Correlated Multi-Jittered Sampling") in RGB and mono JIT
#: variants, each pass split into launches of counts it keeps (:func:`steradian.samplers.launch_counts`),
#: so that the sampler does not depend on the spp (a --target-error pilot and its final run use the
#: same one); ``independent`` in spectral variants (a sample is G lanes per point, rarely a count
#: multijitter keeps) and in scalar variants, where samples are drawn one at a time. Passes stay
#: independent (their own seeds), so the error bar from them stays valid. Mitsuba 3.9.1's
#: ``ldsampler`` gains more on one 2D integral but rounds counts up to a power of four and correlates
#: the dimensions of a sequence (measured, docs/performance.md): not a default.
SAMPLERS = SAMPLER_TYPES


def resolve_sampler(sampler_type: str, counts) -> str:
    """The Mitsuba sampler for passes of ``counts`` lanes per point ("auto" resolved: multijitter where
    every count fills its grid, else independent; the others checked: a count the sampler would
    change is refused, :func:`steradian.samplers.mitsuba_count`)."""
    import drjit as dr
    import mitsuba as mi

    if sampler_type not in SAMPLERS:
        raise MeasureError(f"sampler {sampler_type!r}: must be one of {', '.join(SAMPLERS)}")
    jit = dr.is_jit_v(mi.Float)
    if sampler_type == AUTO:
        fills = all(c > 0 and mitsuba_count("multijitter", c) == c for c in counts)
        return "multijitter" if jit and fills else "independent"
    if sampler_type != "independent" and not jit:
        raise MeasureError(f"sampler {sampler_type!r}: needs a llvm_* or cuda_* variant (scalar: independent)")
    changed = sorted({c for c in counts if c < 1 or mitsuba_count(sampler_type, c) != c})
    if changed:
        raise MeasureError(f"sampler {sampler_type!r}: samples per pass {changed} are not counts it keeps "
                           f"(it would run {mitsuba_count(sampler_type, max(changed[0], 1))} for {changed[0]})")
    return sampler_type


def pass_sampler(sampler_type: str, exact: bool, groups: int):
    """(sampler, chunk) of a probe measurement: the sampler every pass runs and how a pass of n spp is
    split into launches (``chunk(n, None)``, None: one launch). auto, multijitter and stratified in a
    JIT variant with one lane per sample (``groups`` 1) run any spp as launches of counts they keep;
    auto is independent otherwise (see :data:`SAMPLERS`)."""
    import functools

    import drjit as dr
    import mitsuba as mi

    if sampler_type not in SAMPLERS:
        raise MeasureError(f"sampler {sampler_type!r}: must be one of {', '.join(SAMPLERS)}")
    jit = dr.is_jit_v(mi.Float)
    if exact or (sampler_type == AUTO and (not jit or groups > 1)):
        return "independent", None
    kind = "multijitter" if sampler_type == AUTO else sampler_type
    if jit and groups == 1 and kind in ("multijitter", "stratified"):
        return kind, functools.partial(launch_counts, kind)
    return kind, None


#: Launch j of a split pass takes the pass's seed plus j x 2^28 strides (:func:`_split_pass`).
_LAUNCH_SEED_STEP = 1 << 28


def _split_pass(launch, chunk):
    """``one(seed, spp)`` for :func:`~steradian.measurement.sample_passes` whose pass is the spp-weighted
    mean of launches of ``chunk(spp, None)`` samples (counts the sampler keeps), launch j with the seed
    ``pass_seed(seed, j * 2^28)``. The pass seeds of a measurement are ``pass_seed(base, i)``, so launch
    j of pass i runs ``pass_seed(base, i + j 2^28)``: distinct from every other launch and pass for
    fewer than 2^28 passes of fewer than 16 launches (a multijitter pass of any count takes at most
    about 8; the stride is odd, so distinct indices give distinct seeds). A pass is one call of ``one``,
    so a cluster's worker (:mod:`steradian.distributed.measure`) computes the pass the local run does."""
    from .render import pass_seed

    def one(seed, spp):
        total = None
        for j, c in enumerate(chunk(spp, None)):
            part = np.asarray(launch(pass_seed(seed, j * _LAUNCH_SEED_STEP), c), np.float64) * c
            total = part if total is None else total + part
        return total / spp

    return one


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


def _as_numpy_spectrum(E, k: int) -> np.ndarray:
    """A Dr.Jit Spectrum/Color of L lanes (JIT variants) -> (L, k) float64."""
    return np.array(E, dtype=np.float64).reshape(k, -1).T


def _probe_chunk(scene, p: np.ndarray, n: np.ndarray, spp: int, seed: int, interreflections: int,
                 emitter_samples: int, cosine_samples: int, only=None, medium=None,
                 light_sampling: str = "control_variate", sampler_type: str = "auto") -> np.ndarray:
    """Mean over ``spp`` samples of E at each point: (N, 3|1) in RGB/mono,
    (N, 471) spectral densities on the 1 nm grid in spectral variants."""
    import drjit as dr
    import mitsuba as mi

    path = estimators.make_path(interreflections) if interreflections else None
    N = p.shape[0]
    spectral = bool(mi.is_spectral)
    if spectral:
        grid, groups = grid_groups()
        G = groups.shape[0]
        k = 4
    else:
        G, k = 1, (1 if mi.is_monochromatic else 3)
    lanes = N * spp * G
    # Mitsuba's samplers stratify the spp * G consecutive lanes of one point (a "pixel").
    sampler_type = resolve_sampler(sampler_type, [spp * G])
    sampler = mi.load_dict({"type": sampler_type, "sample_count": spp * G} if sampler_type != "independent"
                           else {"type": "independent"})
    if dr.is_jit_v(mi.Float):
        if sampler_type != "independent":
            # Before seeding: one sequence per point, else every lane is a sequence of its own (no stratification).
            sampler.set_samples_per_wavefront(spp * G)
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
        si = estimators.receiver_interaction(P, mi.Normal3f(Nn), wl)
        E = estimators.irradiance_at(scene, si, sampler, mi.Bool(True), interreflections, emitter_samples,
                                     cosine_samples, path, only, medium, light_sampling=light_sampling)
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
                    si = estimators.receiver_interaction(P, Nn, wl)
                    E = estimators.irradiance_at(scene, si, sampler, True, interreflections, emitter_samples,
                                                 cosine_samples, path, only, medium,
                                                 light_sampling=light_sampling)
                    vals[i, s, gi * k:(gi + 1) * k] = np.array(E, dtype=np.float64).reshape(-1)[:k]
    mean = vals.mean(axis=1)
    if spectral:
        mean = mean[:, :grid.size]
    return mean


def irradiance_values(scene, p: np.ndarray, n: np.ndarray, spp: int, seed: int, interreflections: int = 0,
                      photometric: bool = False, emitter_samples: int = 1, cosine_samples: int = 1,
                      only=None, medium=None, light_sampling: str = "control_variate",
                      sampler_type: str = "auto") -> np.ndarray:
    """One pass: E at each point (N, C), averaged over ``spp`` samples, in the
    output channels (RGB/mono, linear sRGB from spectra, or luminous).
    ``only``: the emitters counted (None = all); ``medium``: the homogeneous
    medium filling the scene (:func:`steradian.selection.measurement_medium`; None = vacuum).
    ``light_sampling``: see :func:`steradian.estimators.irradiance_at`;
    ``sampler_type``: the Mitsuba sampler of the pass (:data:`SAMPLERS`)."""
    import mitsuba as mi

    from .render import pass_seed

    G = grid_groups()[1].shape[0] if mi.is_spectral else 1
    per = max(1, _MAX_LANES // max(1, spp * G))
    out = []
    for c, start in enumerate(range(0, p.shape[0], per)):
        chunk = _probe_chunk(scene, p[start:start + per], n[start:start + per], spp,
                             pass_seed(seed, 1000 + c) if c else seed, interreflections, emitter_samples,
                             cosine_samples, only, medium, light_sampling, sampler_type)
        out.append(chunk)
    raw = np.concatenate(out, axis=0)
    return spectral_to_output(raw, photometric) if mi.is_spectral else color_to_output(raw, photometric)


def _method(scene, light_sampling: str, sampler_type: str) -> str:
    label = area_sampling.method_label(list(scene.emitters()), light_sampling, scene)
    return f"{label}; sampler: {sampler_type} per pass" if label else ""


def irradiance_probes(scene, positions, normals, spp: int = 64, passes: int = 4, seed: int = 0,
                      interreflections: int = 0, photometric: bool = False, progress: bool = False,
                      emitter_samples: int = 1, cosine_samples: int = 1, light_sampling: str = "control_variate",
                      sampler_type: str = "auto", source=None) -> Measurement:
    """Irradiance at points ``positions`` (N, 3) on receivers with normals
    ``normals`` (N, 3; normalized here), world space.

    Returns a :class:`~steradian.measurement.Measurement`: ``value`` and
    ``stderr`` (N, C) in W m^-2 (lx with ``photometric``). Exact, with zero
    ``stderr`` and one sample, when every emitter is a delta light and
    ``interreflections == 0``; otherwise ``spp`` samples per point split over
    ``passes`` independent passes (``stderr`` is NaN with a single pass).
    Uniform area lights (:mod:`steradian.area_sampling`): ``light_sampling``
    ``"control_variate"`` (default; the closed form where no shadow ray is
    blocked, whose passes then agree exactly: ``stderr`` there is the bound on
    an occluder every ray missed, :func:`steradian.area_sampling.unseen_floor`,
    never 0), ``"solid_angle"`` or ``"area"``; ``.method`` says which,
    and which per-pass sampler ``sampler_type`` (:data:`SAMPLERS`) resolved to.
    Points too close to a point or spot light for float32 positions are refused
    (:func:`steradian.selection.check_delta_light_distance`; ``source`` names the points' file
    in that message), and so is a result that overflows float32.
    """
    import mitsuba as mi

    from .render import split_spp

    if light_sampling not in area_sampling.LIGHT_SAMPLING:
        raise MeasureError(f"light_sampling {light_sampling!r}: must be one of "
                           f"{', '.join(area_sampling.LIGHT_SAMPLING)}")
    check_emitters(scene)
    p, n = validate_points(positions, normals)
    check_delta_light_distance(scene, p, source)
    if not 0 <= int(interreflections) <= estimators.MAX_INTERREFLECTIONS:
        raise MeasureError(f"interreflections {interreflections}: must be in [0, {estimators.MAX_INTERREFLECTIONS}]")
    interreflections = effective_interreflections(scene, interreflections)
    medium = measurement_medium(scene, interreflections)
    exact = all_delta(scene) and interreflections == 0
    G = grid_groups()[1].shape[0] if mi.is_spectral else 1
    sampler_type, chunk = pass_sampler(sampler_type, exact, G)
    counts = [G] if exact else [c * G for k in split_spp(spp, passes) for c in (chunk(k, None) if chunk else [k])]
    sampler_type = resolve_sampler(sampler_type, counts)

    def launch(s, k):
        return irradiance_values(scene, p, n, k, s, interreflections, photometric, emitter_samples, cosine_samples,
                                 medium=medium, light_sampling=light_sampling, sampler_type=sampler_type)

    run = sample_passes(launch if chunk is None else _split_pass(launch, chunk), exact, spp, passes, seed, progress,
                        "irradiance")
    overflow = ~np.isfinite(run.mean).all(axis=1)
    if overflow.any():  # I / r^2 beyond float32 (a light of 1 W/sr under 5.4e-20 m away): no figure to write
        i = int(np.argmax(overflow))
        raise MeasureError(f"{source + ': ' if source else ''}point {i} (data row {i + 1}): the irradiance there "
                           "is not a finite float32 number (a point on or next to a light); allowed: points where "
                           "it is finite")
    stderr, unseen = run.stderr, []
    if not exact and run.passes >= 2:  # passes that agree exactly: the bound on an occluder no ray met, not 0
        rays = run.spp * max(1, int(emitter_samples))
        stderr, _, unseen = area_sampling.unseen_floor(scene, p, n, run.mean, run.stderr, rays, light_sampling)
    return Measurement(value=run.mean, stderr=stderr, **output_labels("irradiance", photometric), spp=run.spp,
                       passes=run.passes, seed=seed, seconds=run.seconds, exact=exact,
                       method=_method(scene, light_sampling, "independent" if exact else sampler_type),
                       notes=photometric_notes(photometric) + medium_note(medium) + unseen)
