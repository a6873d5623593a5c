"""The far field of a luminaire: its radiant intensity distribution.

Public API
----------
- :func:`intensity_map` ``(scene, emitter=None, resolution=(90, 180), ...)
  -> IntensityMap``: the far-field radiant intensity I(theta, phi) (W sr^-1;
  cd photometric) of one or all emitters, as I = E r^2 on a sphere of
  radius r around the photometric centre. By default the emitters are
  measured by themselves, as on a goniophotometer (:func:`isolated_scene`);
  ``in_scene=True`` keeps the scene's geometry, which blocks or reflects
  their light (the light that escapes the scene).
- :class:`IntensityMap`: a :class:`~steradian.measurement.Measurement` with
  its angular grid, distance and luminaire, and :meth:`IntensityMap.header`.
- :func:`far_field_setup`: what :func:`intensity_map` and
  :func:`steradian.flux.emitted_flux` share: the emitters, the luminaire's
  center and size, the measuring distance, the scene measured.
- :func:`luminaire_bounds`, :func:`far_field_distance`,
  :data:`FAR_FIELD_FACTOR`, :data:`MAX_DISTANCE_FACTOR`: the luminaire's
  photometric centre and size, the photometric distance rule and its
  float32-safe upper bound.
- :func:`angular_grid`, :func:`directions`, :func:`grid_directions`,
  :func:`parse_resolution`, :func:`luminaire_frame`, :data:`GRIDS`: the
  theta x phi grid (world axes) or the C-gamma grid about the luminaire's
  axis (:data:`C_GAMMA_AXES`); pixel centers, exact solid angles.
- :func:`zero_warning`: the guard of an all-zero measurement.

References: I = E r^2 in the far field and the photometric distance rule (at
least 5 luminaire sizes) follow IES LM-79-08 / CIE 121:1996.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import area_sampling
from .errors import MeasureError
from .measurement import Measurement, output_labels, photometric_notes, plugin_flux, sample_passes
from .selection import emitter_names, exact_for, has_reflectors, medium_note, select_emitters
from .spectral import channel_meaning

__all__ = ["C_GAMMA_AXES", "FAR_FIELD_FACTOR", "GRIDS", "MAX_DISTANCE_FACTOR", "FarField", "IntensityMap",
           "angular_grid", "directions", "node_grid", "far_field_distance", "far_field_setup", "grid_directions", "intensity_map",
           "isolated_scene", "luminaire_bounds", "luminaire_frame", "parse_resolution", "zero_warning"]

#: The photometric distance rule: measure at >= 5 luminaire sizes (IES LM-79-08 sec. 9.3.1,
#: CIE 121:1996 sec. 4), where the inverse-square law holds to about 1 %.
FAR_FIELD_FACTOR = 5.0

#: The float32-safe upper bound of the measuring distance, in photometric distances: Mitsuba
#: computes positions in float32 (relative precision 2^-24 = 6e-8), so at 1000 x the rule's
#: distance a receiver's position is uncertain by about 3e-4 luminaire sizes (shadow and
#: inverse-square figures stay at float32 precision); at 1e19 m r^2 overflows float32.
MAX_DISTANCE_FACTOR = 1000.0

#: The note of an in-scene far-field measurement without interreflections in a scene that reflects.
_DIRECT_ONLY = "direct light only: geometry blocks, reflections not counted (interreflections 0)"

#: The C-gamma grid of lighting practice (IES LM-63 photometric type C, CIE 121): what the header says.
C_GAMMA_AXES = ("gamma (rows) from the luminaire's axis: the emitter's local +z in world space (the beam axis "
                "of spot and warnspot lights, the emitting normal of an area light; world -z, the nadir, for "
                "isotropic point lights and for several emitters); C (columns) about that axis, C = 0 along the "
                "emitter's local +x (world +x for point lights) made perpendicular to the axis, C = 90 along "
                "axis x C0 (right-handed about the axis)")

GRIDS = ("theta-phi", "c-gamma")


def _box(b) -> tuple[np.ndarray, np.ndarray] | None:
    bmin = np.array([float(b.min[i]) for i in range(3)])
    bmax = np.array([float(b.max[i]) for i in range(3)])
    if np.all(np.isfinite(bmin)) and np.all(np.isfinite(bmax)) and np.all(bmax >= bmin):
        return bmin, bmax
    return None


def _union(boxes) -> tuple[np.ndarray, np.ndarray] | None:
    found = [b for b in (_box(x) for x in boxes) if b is not None]
    if not found:
        return None
    return np.min([b[0] for b in found], axis=0), np.max([b[1] for b in found], axis=0)


def _emitter_box(e):
    """An emitter's own extent: its position (delta lights) or its shape's bounding box (area lights)."""
    shape = e.get_shape()
    return shape.bbox() if shape is not None else e.bbox()


def luminaire_bounds(scene, emitters, in_scene: bool = False) -> tuple[np.ndarray, float]:
    """Photometric centre and size (m) of the luminaire.

    The centre is the centre of the chosen emitters' own extent: a point or
    spot light's position, an area light's shape's bounding-box centre.
    The size is that extent's diagonal (0 for one delta light); with
    ``in_scene`` the scene's geometry blocks or reflects the light and is
    part of the luminaire, so the size is the diameter of the smallest
    sphere about the centre that holds emitters and geometry.
    """
    own = _union([_emitter_box(e) for e in emitters])
    if own is None:
        raise MeasureError("the chosen emitters have no finite position (environment or directional light?)")
    center = 0.5 * (own[0] + own[1])
    size = float(np.linalg.norm(own[1] - own[0]))
    if in_scene:
        every = _union([_emitter_box(e) for e in emitters] + [s.bbox() for s in scene.shapes()])
        corners = np.array([[every[i >> k & 1][k] for k in range(3)] for i in range(8)])
        size = max(size, 2.0 * float(np.linalg.norm(corners - center, axis=1).max()))
    return center, size


def far_field_distance(size: float, distance: float | None = None) -> float:
    """``distance`` (m), checked against the photometric distance rule for a
    luminaire of ``size`` m and the float32-safe bound
    (:data:`MAX_DISTANCE_FACTOR` x the rule's distance); by default the
    rule's distance, at least 1 m."""
    rule = max(FAR_FIELD_FACTOR * size, 1.0)
    if distance is None:
        return rule
    if not (distance > 0 and math.isfinite(distance)):
        raise MeasureError(f"--distance {distance}: must be a positive number of metres")
    if distance < FAR_FIELD_FACTOR * size:
        raise MeasureError(f"--distance {distance:g} m is below the photometric distance "
                           f"{FAR_FIELD_FACTOR:g} x luminaire size = {FAR_FIELD_FACTOR * size:g} m")
    if distance > MAX_DISTANCE_FACTOR * rule:
        low = f"{FAR_FIELD_FACTOR * size:g}" if size > 0 else "above 0"
        raise MeasureError(f"--distance {distance:g} m: above the float32-safe bound {MAX_DISTANCE_FACTOR:g} x the "
                           f"photometric distance = {MAX_DISTANCE_FACTOR * rule:g} m (allowed: {low} .. "
                           f"{MAX_DISTANCE_FACTOR * rule:g} m)")
    return float(distance)


def isolated_scene(emitters):
    """A scene of ``emitters`` alone (an area light with its own shape), as on a goniophotometer:
    the other emitters and the scene's geometry are left out."""
    import mitsuba as mi

    parts = {"type": "scene"}
    objects = [e.get_shape() if e.get_shape() is not None else e for e in emitters]
    ids = [o.id() for o in objects]
    for i, (o, old) in enumerate(zip(objects, ids)):
        parts[old if old and old not in parts else f"luminaire_{i}"] = o
    scene = mi.load_dict(parts)
    # load_dict names the objects it is given after their keys: give them their own ids back.
    for o, old in zip(objects, ids):
        if o.id() != old:
            o.set_id(old)
    return scene


def _isotropic(emitter, center) -> bool:
    """Whether a delta-position emitter sends the same intensity along +-x, +-y, +-z (a point light)."""
    import mitsuba as mi

    from .estimators import dr_scalar, receiver_interaction

    seen = []
    for d in np.vstack([np.eye(3), -np.eye(3)]):
        p = center + d
        si = receiver_interaction(mi.Point3f(*map(float, p)), mi.Normal3f(*map(float, -d)))
        _, w = emitter.sample_direction(si, mi.Point2f(0.5, 0.5), True)
        seen.append(dr_scalar(w[0]))
    return max(seen) > 0 and max(seen) - min(seen) <= 1e-5 * max(seen)


def luminaire_frame(emitters, center) -> np.ndarray:
    """Rows: C = 0 direction, C = 90 direction, axis (gamma = 0), world space (:data:`C_GAMMA_AXES`)."""
    import mitsuba as mi

    from .estimators import is_delta_position

    x, z = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, -1.0])
    if len(emitters) == 1:
        e = emitters[0]
        shape = e.get_shape()
        if shape is not None:
            ps = shape.sample_position(0.0, mi.Point2f(0.5, 0.5))
            z = np.array([float(v) for v in np.array(ps.n).ravel()[:3]])
            x = np.cross([0.0, 1.0, 0.0], z) if abs(z[1]) < 0.9 else np.cross(z, [0.0, 0.0, 1.0])
        elif is_delta_position(e) and not _isotropic(e, center):
            m = np.array(e.world_transform().matrix, np.float64).reshape(4, 4)
            x, z = m[:3, 0], m[:3, 2]
    z = z / np.linalg.norm(z)
    x = x - (x @ z) * z
    x = x / np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z])


def angular_grid(resolution: tuple[int, int]):
    """Pixel-center angles and exact solid angles of a theta x phi grid.

    Rows: theta in [0, pi] from world +z; columns: phi in [0, 2 pi) from +x
    toward +y. Pixel (i, j) spans [i, i+1] pi/H x [j, j+1] 2 pi/W; its solid
    angle is (cos theta_i - cos theta_i+1) 2 pi / W (exact). Returns
    ``(theta, phi, solid_angle_per_row, theta_edges)``.
    """
    H, W = (int(v) for v in resolution)
    if H < 1 or W < 1:
        raise MeasureError(f"resolution {H}x{W}: both must be positive")
    t_edges = np.linspace(0.0, math.pi, H + 1)
    theta = 0.5 * (t_edges[:-1] + t_edges[1:])
    phi = (np.arange(W) + 0.5) * 2.0 * math.pi / W
    omega_row = (np.cos(t_edges[:-1]) - np.cos(t_edges[1:])) * 2.0 * math.pi / W
    return theta, phi, omega_row, t_edges


def node_grid(gamma_deg, c_deg):
    """Node angles (radians) and weights of a table on ``gamma_deg`` (0..180, increasing) and
    ``c_deg`` (equidistant from 0 over [0, 360)): ``(gamma, C, weight_per_row, None)``, the weight
    of node (i, j) that of the interpolant bilinear in (C, cos gamma): (cos g_i-1 - cos g_i+1) / 2
    x 2 pi / W (trapezoid rule, exact for it)."""
    g = np.radians(np.asarray(gamma_deg, np.float64))
    c = np.radians(np.asarray(c_deg, np.float64))
    if g.size < 2 or g[0] != 0 or abs(g[-1] - math.pi) > 1e-12 or np.any(np.diff(g) <= 0):
        raise MeasureError("node angles: gamma must increase from 0 to 180 degrees")
    if c[0] != 0 or not np.allclose(np.diff(np.append(c, 2 * math.pi)), 2 * math.pi / c.size, rtol=0, atol=1e-9):
        raise MeasureError("node angles: C must be equidistant from 0 over [0, 360) degrees")
    mu = np.cos(g)
    w = 0.5 * (np.concatenate([[mu[0]], mu[:-1]]) - np.concatenate([mu[1:], [mu[-1]]]))
    return g, c, w * 2.0 * math.pi / c.size, None


def directions(theta, phi) -> np.ndarray:
    """Unit vectors (..., 3) at polar angle ``theta`` from +z and azimuth ``phi`` from +x."""
    theta, phi = np.broadcast_arrays(theta, phi)
    st = np.sin(theta)
    return np.stack([st * np.cos(phi), st * np.sin(phi), np.cos(theta)], axis=-1)


def parse_resolution(text: str) -> tuple[int, int]:
    """``"90x180"`` -> (90, 180): THETAxPHI pixels, at most 4e6 in all."""
    try:
        h, w = text.lower().split("x")
        res = int(h), int(w)
    except ValueError:
        raise MeasureError(f"--resolution {text!r}: expected THETAxPHI, e.g. 90x180") from None
    if min(res) < 1 or res[0] * res[1] > 4_000_000:
        raise MeasureError(f"--resolution {text!r}: each size must be >= 1 and the grid at most 4e6 pixels")
    return res


@dataclass(kw_only=True)
class IntensityMap(Measurement):
    """I(theta, phi): ``value``/``stderr`` (H, W, C) in W sr^-1 (cd photometric)."""

    theta: np.ndarray
    phi: np.ndarray
    solid_angle: np.ndarray  # (H,) per pixel of each row, sr
    distance: float
    center: np.ndarray
    size: float
    emitters: list[str] = field(default_factory=list)
    grid: str = "theta-phi"
    frame: np.ndarray | None = None  # c-gamma: rows C0, C90, axis (world space)
    in_scene: bool = False
    nodes: bool = False  # measured at table nodes (node_grid), not at pixel centres

    def header(self) -> dict:
        """The EXR header fields of the map: its grid, luminaire and sampling."""
        if self.grid == "c-gamma":
            grid = {"type": "C-gamma (IES LM-63 type C)", "axes": C_GAMMA_AXES,
                    "gamma": ("rows, table nodes from 0 to 180 degrees" if self.nodes else
                              "rows, pixel centers (i + 0.5) 180 / H degrees from the axis"),
                    "C": ("columns, table nodes j 360 / W degrees" if self.nodes else
                          "columns, pixel centers (j + 0.5) 360 / W degrees about the axis"),
                    "axis_world": [float(v) for v in self.frame[2]], "C0_world": [float(v) for v in self.frame[0]],
                    "C90_world": [float(v) for v in self.frame[1]]}
        else:
            grid = {"type": "theta-phi", "theta": "rows, pixel centers (i + 0.5) pi / H, from world +z",
                    "phi": "columns, pixel centers (j + 0.5) 2 pi / W, from +x toward +y"}
        grid.update({"solid_angle_sr": "per pixel of row i: (cos theta_i - cos theta_i+1) 2 pi / W",
                     "shape": [int(self.theta.size), int(self.phi.size)]})
        return {"grid": grid,
                "measured": ("in the scene: escaping light, the scene's geometry blocks" if self.in_scene else
                             "the chosen emitters by themselves (goniophotometer)"),
                "solid_angle_per_row_sr": [float(v) for v in self.solid_angle],
                "far_field_distance_m": self.distance, "luminaire_center": [float(v) for v in self.center],
                "luminaire_size_m": self.size,
                "far_field_rule": (f"distance >= {FAR_FIELD_FACTOR:g} x luminaire size (at least 1 m), at most "
                                   f"{MAX_DISTANCE_FACTOR:g} x that (float32); I = E r^2"),
                "channels_meaning": channel_meaning(self.quantity),
                "emitters": self.emitters, "exact": self.exact, "spp": self.spp, "passes": self.passes,
                "seed": self.seed, "measure_seconds": self.seconds}


@dataclass
class FarField:
    """The set-up of a far-field measurement (:func:`far_field_setup`)."""

    emitters: list
    center: np.ndarray
    size: float
    distance: float
    interreflections: int
    notes: list[str]
    scene: object = None  # what is measured: the emitters alone, or the whole scene (in_scene)
    in_scene: bool = False
    medium: object = None  # the homogeneous medium filling the measured scene (in_scene only)


def _isolation_note(scene, ems) -> str:
    left = len(list(scene.emitters())) - len(ems)
    parts = [f"{left} other emitter(s)"] if left else []
    parts.append("the scene's geometry" + (" (the area light keeps its own shape)" if any(
        e.get_shape() is not None for e in ems) else ""))
    if any(e.get_medium() is not None for e in ems):
        parts.append("its participating medium")
    return ("goniophotometer: the chosen emitter(s) measured by themselves, in vacuum; left out: "
            + ", ".join(parts) + " (--in-scene keeps the scene)")


def far_field_setup(scene, emitter: str | None, distance: float | None, interreflections: int,
                    in_scene: bool = False) -> FarField:
    """The set-up of :func:`intensity_map` and :func:`steradian.flux.emitted_flux`.

    By default the chosen emitters are measured by themselves, as on a
    goniophotometer (:func:`isolated_scene`); ``in_scene`` keeps the scene's
    geometry (which blocks and, with interreflections, reflects), its other
    emitters' reflected light and its medium: the light that escapes the scene.
    Returns the emitters, the photometric centre and size
    (:func:`luminaire_bounds`), the distance (:func:`far_field_distance`), the
    interreflections that count (:func:`steradian.selection.effective_interreflections`)
    and the notes saying what was measured."""
    from .selection import measurement_medium

    ems = select_emitters(scene, emitter)
    center, size = luminaire_bounds(scene, ems, in_scene)
    r = far_field_distance(size, distance)
    if not in_scene:
        alone = isolated_scene(ems)
        interreflections = interreflections if has_reflectors(alone) else 0
        return FarField(ems, center, size, r, interreflections, [_isolation_note(scene, ems)], alone, False, None)
    reflectors = has_reflectors(scene)
    if not reflectors:
        interreflections = 0
    medium = measurement_medium(scene, interreflections)
    notes = ["in the scene (--in-scene): the light that escapes it; the scene's geometry blocks"
             + (" and reflects" if interreflections else "")]
    notes += [_DIRECT_ONLY] if interreflections == 0 and reflectors else []
    notes += medium_note(medium)
    return FarField(ems, center, size, r, interreflections, notes, scene, True, medium)


def grid_directions(theta, phi, grid: str = "theta-phi", frame=None) -> np.ndarray:
    """World directions (..., 3) of grid angles: theta from world +z and phi from +x
    (``theta-phi``), or gamma from the luminaire's axis and C about it (``c-gamma``,
    ``frame`` from :func:`luminaire_frame`)."""
    d = directions(theta, phi)
    if grid == "c-gamma":
        return d @ np.asarray(frame)
    if grid != "theta-phi":
        raise MeasureError(f"--grid {grid!r}: must be one of {', '.join(GRIDS)}")
    return d


def zero_warning(value, emitters, in_scene: bool, what: str, medium=None) -> list[str]:
    """The consistency guard of a measurement that reads all zero although its emitters emit
    (``medium``: the medium the measurement went through, None in vacuum)."""
    if np.any(np.asarray(value) != 0):
        return []
    emits = plugin_flux(emitters)
    if emits is not None and not np.any(emits > 0):
        return []
    cause = ("blocked by the scene's geometry" + (" or absorbed by its medium over the measuring distance"
                                                  if medium is not None else "")
             + " (measure without --in-scene for the emitter itself)" if in_scene else
             "the emitter's light misses the grid or the distance (a beam narrower than the pixels?)")
    return [f"warning: {what} is all zero although the emitter(s) emit: likely {cause}"]


def intensity_map(scene, emitter: str | None = None, resolution=(90, 180), spp: int = 16, passes: int = 4,
                  seed: int = 0, interreflections: int = 0, photometric: bool = False,
                  distance: float | None = None, progress: bool = False, in_scene: bool = False,
                  grid: str = "theta-phi", nodes=None) -> IntensityMap:
    """Far-field radiant intensity I = E r^2 of ``emitter`` (id) or all
    emitters, on a theta x phi grid (:func:`angular_grid`; ``grid="c-gamma"``:
    gamma x C about the luminaire's axis, :data:`C_GAMMA_AXES`), measured at
    pixel centers on a sphere of radius ``distance`` (default: 5 x luminaire
    size, at least 1 m) around the photometric centre, receivers facing it.
    The emitters are measured by themselves unless ``in_scene``
    (:func:`far_field_setup`).

    ``nodes = (gamma, C)`` (degrees; c-gamma only): measured at these table nodes instead of pixel
    centres (:func:`node_grid`: gamma 0..180, C equidistant over [0, 360)), as luminaire files
    tabulate them; ``solid_angle`` then holds the nodes' weights of the interpolant bilinear in
    (C, cos gamma), so that sum(I x weight) is its integral.

    Exact (zero stderr) for delta emitters without interreflections.
    """
    from .probes import irradiance_values

    if grid not in GRIDS:
        raise MeasureError(f"--grid {grid!r}: must be one of {', '.join(GRIDS)}")
    ff = far_field_setup(scene, emitter, distance, interreflections, in_scene)
    theta, phi, omega_row, _ = angular_grid(resolution) if nodes is None else node_grid(*nodes)
    H, W = theta.size, phi.size
    frame = luminaire_frame(ff.emitters, ff.center) if grid == "c-gamma" else None
    d = grid_directions(theta[:, None], phi[None, :], grid, frame).reshape(-1, 3)
    p = ff.center + ff.distance * d
    n = -d
    r = ff.distance

    def one(s, k):
        # Always the chosen emitters: with emitter=None an environment emitter must not add its
        # irradiance (pi L r^2) to the luminaire's intensity.
        E = irradiance_values(ff.scene, p, n, k, s, ff.interreflections, photometric, only=ff.emitters,
                              medium=ff.medium)
        return (E * r * r).reshape(H, W, -1)

    exact = exact_for(ff.scene, ff.emitters, ff.interreflections)
    run = sample_passes(one, exact, spp, passes, seed, progress, "intensity")
    notes = photometric_notes(photometric) + ff.notes
    if ff.interreflections and len(ff.emitters) < len(list(ff.scene.emitters())):
        notes.append("interreflected light includes every emitter of the scene")
    notes += zero_warning(run.mean, ff.emitters, ff.in_scene, "the intensity map", ff.medium)
    stderr = run.stderr
    if not exact and run.passes >= 2:  # directions whose passes agree: the unseen-occluder bound, not 0
        flat, _, said = area_sampling.unseen_floor(ff.scene, p, n, run.mean.reshape(H * W, -1),
                                                   run.stderr.reshape(H * W, -1), run.spp, "control_variate",
                                                   ff.emitters)
        stderr, notes = flat.reshape(run.stderr.shape), notes + said
    return IntensityMap(value=run.mean, stderr=stderr, **output_labels("intensity", photometric), spp=run.spp,
                        passes=run.passes, seed=seed, seconds=run.seconds, exact=exact, notes=notes, theta=theta,
                        phi=phi, solid_angle=omega_row, distance=r, center=ff.center, size=ff.size,
                        emitters=emitter_names(ff.emitters), grid=grid, frame=frame, in_scene=ff.in_scene,
                        nodes=nodes is not None)
