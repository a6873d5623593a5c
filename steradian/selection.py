"""Which emitters and shapes of a scene a measurement uses, and what the
scene's content makes of it (exact or not, reflections counted or not).

Public API
----------
- :func:`check_emitters` ``(scene) -> list``: the scene's emitters; raises
  :class:`~steradian.errors.MeasureError` when there are none.
- :func:`select_emitters` ``(scene, emitter_id=None) -> list``: one emitter by
  its id (or its shape's id), or every non-environment emitter.
- :func:`find_shape` ``(scene, shape_id)``: a shape by id.
- :func:`emitter_names` ``(emitters) -> list[str]``: how outputs name them.
- :func:`all_delta`, :func:`exact_for`: delta lights only (one exact sample
  per light, with no interreflections).
- :func:`delta_transmitters` ``(scene) -> list[str]``: the shapes whose BSDF
  transmits only through a delta lobe (smooth ``dielectric``,
  ``thindielectric``), and :func:`delta_surfaces`, those and smooth mirrors:
  a delta light's caustic through them reaches no path that starts at the camera.
- :func:`caustic_warning` ``(scene, estimator) -> str | None``: the one rule
  and message for that missed caustic (``render`` and ``plan`` both use it).
- :func:`reflects`, :func:`has_reflectors`, :func:`effective_interreflections`: whether a BSDF or the
  scene can reflect light at all, and so whether interreflections count.
- :func:`measurement_medium` ``(scene, interreflections) -> medium | None``:
  the one homogeneous, purely absorbing medium that fills the scene (None in
  vacuum); :class:`MediumError` (one line) for what the measurements cannot
  handle.
- :func:`medium_note`: what a measurement in that medium says about it.
- :func:`check_delta_light_distance` ``(scene, positions, source=None)``:
  :class:`PositionPrecisionError` (one line: the file, the point, the allowed
  distance) for a point so close to a point or spot light that the float32
  rounding of the positions moves ``1/r^2`` by more than
  :data:`POSITION_TOLERANCE`.
"""

from __future__ import annotations

import numpy as np

from .estimators import is_delta, is_delta_position
from .errors import MeasureError

__all__ = ["CAMERA_PATH_ESTIMATORS", "MAX_DISTANCE", "MIN_DISTANCE", "MediumError", "POSITION_TOLERANCE", "PositionPrecisionError",
           "all_delta", "caustic_warning", "check_delta_light_distance", "check_emitters", "delta_surfaces",
           "delta_transmitters", "effective_interreflections",
           "emitter_names", "exact_for", "find_shape", "has_reflectors", "measurement_medium", "medium_note",
           "reflects", "select_emitters"]


class MediumError(MeasureError):
    """A participating-medium configuration that the measurements refuse rather than get wrong."""


class PositionPrecisionError(MeasureError):
    """A point too close to a point or spot light for float32 scene positions."""


#: Largest relative change of a delta light's E = I cos / r^2 that the float32 rounding of the
#: positions may cause at a measured point (the exact estimate states zero error; its own float32
#: arithmetic is good to about 16 eps = 2e-6, so this leaves its figures good to 1e-4).
POSITION_TOLERANCE = 1e-4
#: Half an ulp of float32, relative (2^-24): each coordinate rounds by at most |x| 2^-24.
_HALF_ULP32 = 2.0 ** -24
#: Below this distance (m) float32 may not square the offset: where subnormal numbers are flushed to 0
#: a squared coordinate under 1.18e-38 (the smallest normal float32) drops out of r^2, by up to
#: 2 x 1.18e-38 / r^2 relative (two such coordinates), which must stay under the tolerance. Mitsuba's
#: point light squares the offset: in a process with Dr.Jit's default thread pool it measured wrong by
#: 1.2e-4 at 1e-17 m, right at 1e-16 m (right to 1e-19 m with one thread), and its probe read 0 (the
#: shadow ray has no direction) at 1e-25 m (docs/stability.md).
MIN_DISTANCE = float(np.sqrt(2.0 * np.finfo(np.float32).tiny / POSITION_TOLERANCE))
#: Beyond this distance (m) 1/r^2, which both point lights form before scaling by the intensity, is below
#: float32's smallest normal number (1/r^2 < 1.18e-38 for r > 2^63 = 9.2e18 m): it keeps fewer digits
#: (attenuatedpoint 2 % off at 1e22 m, 0 from 2.6e22 m) and Mitsuba's point squares the offset, which
#: overflows float32 from 1.8e19 m, and returns 0 there (docs/stability.md, "Point light, far side").
MAX_DISTANCE = float(1.0 / np.sqrt(np.finfo(np.float32).tiny))


def check_delta_light_distance(scene, positions, source=None) -> None:
    """Refuse points so close to a point or spot light that float32 positions cannot place them.

    The receiver and the light are float32 scene positions: each coordinate rounds by at most
    |x| 2^-24, so the offset between them moves by delta <= 2^-24 (|p| + |l|) (m), and
    E = I cos / r^2 relatively by up to 3 delta / r (2 delta / r from 1/r^2, delta / r from the
    direction's cosine). A point with 3 delta / r > :data:`POSITION_TOLERANCE` (r = 0 included), or
    closer than :data:`MIN_DISTANCE`, is refused with :class:`PositionPrecisionError`, naming ``source`` (the points' file), the point
    (0-based, and its data row) and the smallest distance allowed there; so is a point farther than
    :data:`MAX_DISTANCE`, where float32's 1/r^2 is subnormal or 0, naming the largest.
    """
    p = np.asarray(positions, dtype=np.float64)
    where = f"{source}: " if source else ""
    for em in scene.emitters():
        if not (is_delta(em) and is_delta_position(em)):
            continue
        light = np.array([float(v) for v in em.bbox().center()], dtype=np.float64)
        r = np.linalg.norm(p - light, axis=1)
        reach = np.maximum(3.0 * _HALF_ULP32 * (np.linalg.norm(p, axis=1) + np.linalg.norm(light))
                           / POSITION_TOLERANCE, MIN_DISTANCE)
        name = em.id() or type(em).__name__
        far = r > MAX_DISTANCE
        if far.any():
            i = int(np.argmax(far))
            raise PositionPrecisionError(
                f"{where}point {i} (data row {i + 1}) is {r[i]:.3g} m from the light {name!r}; allowed: at most "
                f"{MAX_DISTANCE:.3g} m (beyond, float32's 1/r^2 is below its smallest normal number, "
                "subnormal or 0)")
        bad = r < reach
        if bad.any():
            i = int(np.argmax(bad))
            raise PositionPrecisionError(
                f"{where}point {i} (data row {i + 1}) is {r[i]:.3g} m from the light {name!r} at "
                f"({light[0]:g}, {light[1]:g}, {light[2]:g}); allowed: at least {reach[i]:.3g} m there (float32 "
                f"positions round by {_HALF_ULP32 * (np.linalg.norm(p[i]) + np.linalg.norm(light)):.2g} m, which "
                f"must move E = I cos / r^2 by at most {POSITION_TOLERANCE:g})")


def check_emitters(scene) -> list:
    """The scene's emitters; :class:`MeasureError` when it has none."""
    ems = list(scene.emitters())
    if not ems:
        raise MeasureError("the scene has no emitter: nothing to measure")
    return ems


def all_delta(scene) -> bool:
    """Whether every emitter of the scene is a delta light."""
    return all(is_delta(e) for e in scene.emitters())


def exact_for(scene, emitters, interreflections: int) -> bool:
    """Whether measuring ``emitters`` is exact: delta lights only and no
    interreflections (one emitter sample per light, zero stderr)."""
    return all(is_delta(e) for e in emitters) and interreflections == 0


def reflects(bsdf) -> bool:
    """Whether a BSDF scatters light: any reflection or non-null transmission
    lobe in its flags (Mitsuba's ``null`` BSDF has only the ``Null`` lobe)."""
    import mitsuba as mi

    f = mi.BSDFFlags
    scattering = f.Reflection | f.DiffuseTransmission | f.GlossyTransmission | f.DeltaTransmission
    return bool(int(bsdf.flags()) & int(scattering))


def delta_transmitters(scene, null_transmission: bool = True) -> list[str]:
    """Ids of the shapes whose BSDF transmits through a delta lobe and through nothing else:
    ``dielectric`` (DeltaTransmission) and, with ``null_transmission``, ``thindielectric``
    (a Null lobe beside its delta reflection; Mitsuba's ``volpath`` traces shadow rays through
    Null lobes, ``path`` and ``direct`` do not). ``roughdielectric`` transmits through a glossy
    lobe and ``null`` reflects nothing: neither counts."""
    import mitsuba as mi

    f = mi.BSDFFlags
    out = []
    for s in scene.shapes():
        flags = int(s.bsdf().flags())
        if flags & int(f.GlossyTransmission | f.DiffuseTransmission):
            continue
        thin = null_transmission and flags & int(f.Null) and flags & int(f.DeltaReflection)
        if flags & int(f.DeltaTransmission) or thin:
            out.append(s.id() or s.class_name())
    return out


def delta_surfaces(scene, null_transmission: bool = True) -> list[str]:
    """:func:`delta_transmitters` and the smooth mirrors (a BSDF whose only lobe is a delta
    reflection, ``conductor``): every shape through or off which a delta light's light travels
    along a single direction."""
    import mitsuba as mi

    lobes, mirror = int(mi.BSDFFlags.All), int(mi.BSDFFlags.DeltaReflection)  # All: the lobe bits, no side bits
    mirrors = [s.id() or s.class_name() for s in scene.shapes() if int(s.bsdf().flags()) & lobes == mirror]
    return delta_transmitters(scene, null_transmission) + [m for m in mirrors if m not in
                                                              delta_transmitters(scene, null_transmission)]


#: Estimators that build paths from the camera (or the measuring point) only: a delta light seen
#: through or in a delta surface (its caustic) is a path they cannot sample: no vertex of it can be
#: connected to the light or hit by chance (Veach 1997 [Veach1997], on paths that local path
#: sampling misses). "irradiance" is steradian's irradiance estimator (probes, flux, render layers).
CAMERA_PATH_ESTIMATORS = ("PathIntegrator", "VolumetricPathIntegrator", "DirectIntegrator", "irradiance")


def caustic_warning(scene, estimator: str) -> str | None:
    """The one-line warning for a scene whose ``estimator`` (an integrator's class name, or
    ``"irradiance"``) cannot find the caustic of its delta lights through or in a delta surface
    (the light under a glass sphere reads black), or None. Mitsuba's ``volpath`` traces shadow
    rays through a Null lobe, so ``thindielectric`` does not count for it."""
    lights = [e.id() or e.class_name() for e in scene.emitters() if is_delta(e)]
    glass = delta_surfaces(scene, null_transmission=estimator != "VolumetricPathIntegrator")
    if not lights or not glass or estimator not in CAMERA_PATH_ESTIMATORS:
        return None
    return (f"{estimator} cannot find the caustic of the delta light(s) {', '.join(lights)} through the delta "
            f"surface(s) {', '.join(glass)}: light under them renders black; use the ptracer integrator "
            "for the caustic, or a small area light instead of the point light (docs/stability.md)")


def has_reflectors(scene) -> bool:
    """Whether the scene has a shape that can reflect light (every Mitsuba
    shape has a BSDF, emitting shapes included; ``null`` does not reflect)."""
    return any(reflects(s.bsdf()) for s in scene.shapes())


def effective_interreflections(scene, interreflections: int) -> int:
    """``interreflections``, or 0 when the scene has nothing to reflect
    (:func:`has_reflectors`): then the path estimate is skipped."""
    return interreflections if has_reflectors(scene) else 0


def select_emitters(scene, emitter_id: str | None = None) -> list:
    """The emitter with id (or shape id) ``emitter_id``, or every non-environment
    emitter; raises :class:`MeasureError` naming the id."""
    ems = check_emitters(scene)
    if emitter_id is None:
        chosen = [e for e in ems if not e.is_environment()]
        if not chosen:
            raise MeasureError("the scene has only environment emitters: they have no intensity distribution")
        return chosen
    for e in ems:
        shape = e.get_shape()
        ids = {e.id()} | ({shape.id()} if shape is not None else set())
        if emitter_id in ids:
            if e.is_environment():
                raise MeasureError(f"emitter {emitter_id!r} is an environment emitter: it has no intensity "
                                   "distribution")
            return [e]
    raise MeasureError(f"emitter {emitter_id!r} is not in the scene (emitters: {', '.join(emitter_names(ems))})")


def emitter_names(emitters) -> list[str]:
    """``id`` of each emitter, or ``id (shape shape_id)`` for an area light."""
    out = []
    for e in emitters:
        s = e.get_shape()
        out.append(e.id() if s is None else f"{e.id()} (shape {s.id()})")
    return out


def find_shape(scene, shape_id: str):
    """The shape with id ``shape_id``; :class:`MeasureError` listing the ids otherwise."""
    if not shape_id:  # Mitsuba gives unnamed shapes the id "": an empty id would pick one of them
        raise MeasureError("shape id '' is empty; allowed: the id=\"...\" of a shape in the scene")
    ids, unnamed = [], 0
    for s in scene.shapes():
        if s.id() == shape_id:
            return s
        if s.id():
            ids.append(s.id())
        else:
            unnamed += 1
    named = ", ".join(ids) if ids else "none has an id"
    extra = f"; {unnamed} without an id (give the shape id=\"...\" in the XML)" if unnamed else ""
    raise MeasureError(f"shape {shape_id!r} is not in the scene (shapes: {named}{extra})")


def _medium_name(medium) -> str:
    return repr(medium.id()) if medium.id() else "(no id)"


def _scatters(medium) -> bool:
    """Whether ``medium`` scatters: sigma_s > 0 at some wavelength (checked over the visible range in
    spectral variants, on the channels in RGB and mono)."""
    import drjit as dr
    import mitsuba as mi
    import numpy as np

    mei = mi.MediumInteraction3f()
    mei.p = mi.Point3f(0.0)
    mei.t = 0.0
    mei.time = 0.0
    if mi.is_spectral:
        from .spectral import grid_groups

        groups = grid_groups()[1]
        waves = [mi.Spectrum(*[float(x) for x in g]) for g in groups[:: max(1, len(groups) // 16)]]
    else:
        waves = [None]
    for wl in waves:
        if wl is not None:
            mei.wavelengths = wl
        sigma_s, _, _ = medium.get_scattering_coefficients(mei, True)
        dr.eval(sigma_s)
        if np.any(np.array(sigma_s, np.float64) > 0):
            return True
    return False


def measurement_medium(scene, interreflections: int = 0):
    """The participating medium between the lights and the receivers, or None (vacuum).

    Measured: one homogeneous, purely absorbing medium (albedo 0) that the
    scene's emitters (and sensors) are in, with no shape bounding a medium;
    the estimators scale every light path by its exact Beer-Lambert
    transmittance (:func:`steradian.estimators.transmittance`). Refused with
    one line (:class:`MediumError`): media bounded by shapes, emitters in
    different media, a heterogeneous medium (no transmittance estimator
    here), a scattering medium (its in-scattered light is not a direct-light
    figure; with interreflections it would need a volumetric path tracer),
    and interreflections in any medium (Mitsuba's ``path`` ignores media).
    """
    emitters = [e for e in scene.emitters() if not e.is_environment()]
    for s in scene.shapes():
        if s.interior_medium() is not None or s.exterior_medium() is not None:
            raise MediumError(f"shape {s.id() or '(no id)'} bounds a participating medium: the measurements "
                              "handle only one homogeneous medium filling the whole scene")
    media = [e.get_medium() for e in emitters]
    media += [s.get_medium() for s in scene.sensors()] if not any(m is not None for m in media) else []
    present = [m for m in media if m is not None]
    if not present:
        return None
    medium = present[0]
    if any(m is None or m is not medium for m in [e.get_medium() for e in emitters]):
        raise MediumError(f"the emitters are not all in medium {_medium_name(medium)}: the measurements handle only "
                          "one medium filling the whole scene (reference it from every emitter)")
    if not medium.is_homogeneous():
        raise MediumError(f"medium {_medium_name(medium)} is heterogeneous: steradian has no unbiased transmittance "
                          "estimator for it; use a homogeneous medium")
    if _scatters(medium):
        why = ("its in-scattered light is not counted with interreflections 0, so no figure would be exact"
               if interreflections == 0 else "interreflections through a scattering medium are not supported")
        raise MediumError(f"medium {_medium_name(medium)} scatters (albedo > 0): {why}; use albedo 0 "
                          "(pure absorption) or render with volpath")
    if interreflections > 0:
        raise MediumError(f"medium {_medium_name(medium)}: interreflections through a participating medium are not "
                          "supported (Mitsuba's path integrator ignores media); use --interreflections 0")
    return medium


def medium_note(medium) -> list[str]:
    """The note of a measurement in ``medium`` (none in vacuum)."""
    if medium is None:
        return []
    return [f"homogeneous absorbing medium {_medium_name(medium)}: every light path scaled by its Beer-Lambert "
            "transmittance exp(-sigma_t d), exact"]
