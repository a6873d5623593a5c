"""The model a scene needs: the variant, the integrator and its depth, and
whether a measurement is exact, each with the reason and the element that
decided it (``steradian plan``).

Public API
----------
- :class:`Decision`, :class:`Plan`: one decision (``topic``, ``choice``,
  ``why``, ``element``) and the plan of a scene (``to_json()`` is valid JSON:
  no NaN or infinity).
- :func:`spectral_data` ``(scene) -> (element, what) | None``: the first
  element carrying spectral data, read from a scene loaded in a *spectral*
  variant (an RGB load converts measured spectra to RGB and loses them).
- :func:`coloured_element` ``(scene) -> (element, what) | None``: the first
  reflectance, transmittance, emission or texture whose channels differ
  (scene loaded in an RGB variant).
- :func:`albedo_bound` ``(bsdf) -> float``: an upper estimate of a BSDF's
  directional albedo (maximum over incidence angles and texture positions).
- :func:`depth_for` ``(rho_max, target) -> int``: the reflections to keep so
  that the light left out is below ``target`` (the bound is in its docstring).
- :func:`colour_check` ``(scene) -> ColourCheck``: the largest CIEDE2000 an RGB render would make on
  the scene's reflectances under its emitters (spectral load; no rendering), or what it cannot weigh.
- :func:`variant_decision` ``(spectral, coloured, note, colour) -> Decision``: the variant rule (with
  ``colour`` = (check, tolerance): spectral data gives RGB below the tolerance, ``steradian plan``).
- :func:`plan_scene` ``(scene, quantity, target, spectral) -> Plan``.
- :func:`material_decisions` ``(scene, tolerance) -> list[Decision]``: per BSDF, the simplest of
  phong/blinn/cooktorrance that reproduces it within ``tolerance`` in BRDF space
  (:mod:`steradian.brdf_fit`), with its parameters (``steradian plan --materials``).
- :func:`measured_tail` ``(scene, planned_max_depth, target) -> Decision``: the depth the pilot
  measures as enough beside the bound's (``steradian plan --measure-tail``).

No rule is non-physical: each keeps the answer of the full model (the
spectral variant, a deep path) within its stated bound. The one-reflector
direct rule applies to radiance only: irradiance probes and flux receivers
may sit anywhere, where light a convex reflector sends out does arrive.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field

from . import selection
from .errors import SteradianError
from .estimators import MAX_INTERREFLECTIONS
from .render import QUANTITIES  # radiance, irradiance, flux: what a plan is made for

__all__ = ["DEFAULT_COLOUR_TOLERANCE", "DEFAULT_TARGET_ERROR", "ColourCheck", "Decision", "Plan",
           "PlanError", "albedo_bound", "colour_check", "coloured_element", "depth_for", "element_name",
           "material_decisions", "measured_tail", "object_spectral_data", "plan_scene", "spectral_data",
           "variant_decision"]

#: The light a truncated path may leave out, relative to the largest once-reflected radiance.
DEFAULT_TARGET_ERROR = 1e-3
#: Incidence cosines and texture positions (a 4 x 4 grid) at which a BSDF's albedo is estimated, and
#: the samples per (cosine, position) cell: 5 x 16 x 1024 = 81920 lanes, one Dr.Jit launch per BSDF.
_ALBEDO_COSINES = (0.05, 0.25, 0.5, 0.75, 1.0)
_ALBEDO_UV = 4
_ALBEDO_SAMPLES = 1024
#: One-sided margin on each cell's Monte Carlo mean (3 standard errors: 0.13 % chance per cell of an
#: estimate below the true albedo under a normal approximation).
_ALBEDO_SIGMAS = 3.0
#: Relative difference of channels that still counts as grey (float32 rounding of equal inputs).
_GREY_TOLERANCE = 1e-6


class PlanError(SteradianError):
    """Bad input to the planner (quantity or target error out of range)."""


@dataclass(frozen=True)
class Decision:
    """One decision of a plan: ``topic`` (variant, integrator, depth, exact), what was chosen, why,
    and the scene element that decided it (``None`` when no single element did)."""

    topic: str
    choice: str
    why: str
    element: str | None = None


@dataclass
class Plan:
    """The model ``steradian`` would use for ``quantity`` of a scene."""

    quantity: str
    target_error: float
    rho_max: float
    decisions: list[Decision] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    def decision(self, topic: str) -> Decision:
        return next(d for d in self.decisions if d.topic == topic)

    def lines(self) -> list[str]:
        """One line per decision (and per warning), as ``steradian plan`` prints them."""
        out = [f"{d.topic}: {d.choice} - {d.why}" + (f" [{d.element}]" if d.element else "")
               for d in self.decisions]
        return out + [f"warning: {w}" for w in self.warnings]

    def to_json(self) -> str:
        data = {"quantity": self.quantity, "target_error": self.target_error, "rho_max": self.rho_max,
                "decisions": [asdict(d) for d in self.decisions], "warnings": list(self.warnings)}
        return json.dumps(data, indent=2, allow_nan=False)


def element_name(obj, role: str = "") -> str:
    """``role ClassName 'id'`` of a Mitsuba object (the C++ class: ``SmoothDiffuse`` for ``diffuse``)."""
    name = f"{obj.class_name()} {obj.id()!r}" if obj.id() else obj.class_name()
    return f"{role} {name}".strip()


def _elements(scene) -> list[tuple[str, object]]:
    """Every object of the scene whose parameters carry light: each shape's BSDF and emitter, the
    other emitters, and the media of shapes, emitters and sensors."""
    out = []
    for s in scene.shapes():
        out.append((element_name(s.bsdf(), f"shape {s.id()!r} bsdf"), s.bsdf()))
        if s.emitter() is not None:
            out.append((element_name(s.emitter(), f"shape {s.id()!r} emitter"), s.emitter()))
        out += [(element_name(m, f"shape {s.id()!r} medium"), m) for m in (s.interior_medium(), s.exterior_medium())
                if m is not None]
    for e in scene.emitters():
        if e.get_shape() is None:
            out.append((element_name(e, "emitter"), e))
        if e.get_medium() is not None:
            out.append((element_name(e.get_medium(), "medium"), e.get_medium()))
    return out


def spectral_data(scene) -> tuple[str, str] | None:
    """The first element with spectral data in a scene loaded in a spectral variant: a blackbody
    (``temperature``), or a sampled spectrum (``values``: measured conductors such as
    ``material="Au"``, spectrum files, ``wavelength:value`` lists) whose values are not all equal.
    The D65 illuminant Mitsuba wraps around an RGB emission is not the scene's data."""
    for name, obj in _elements(scene):
        what = object_spectral_data(obj)
        if what is not None:
            return name, what
    return None


def object_spectral_data(obj) -> str | None:
    """What spectral data one Mitsuba object (loaded in a spectral variant) carries, in words (the rule
    of :func:`spectral_data`), or None."""
    import mitsuba as mi
    import numpy as np

    params = mi.traverse(obj)
    for key in params.keys():
        if ".d65." in f".{key}":
            continue
        if key.endswith("temperature"):
            return f"{key} = {float(params[key]):g} K (a blackbody)"
        if key.endswith("values"):
            values = np.array(params[key], np.float64).ravel()
            if values.size > 1 and np.ptp(values) > _GREY_TOLERANCE * np.max(np.abs(values)):
                spread = np.ptp(values) / np.max(np.abs(values))
                return (f"{key}: a sampled spectrum of {values.size} values (they differ by up to "
                        f"{spread:.0%} of the largest)")
    return None


def _unequal_channels(arr) -> bool:
    """Whether some entry of ``arr`` (channels last) has channels that differ beyond float32 rounding."""
    import numpy as np

    if arr.ndim == 0 or arr.shape[-1] < 2:
        return False
    arr = arr.reshape(-1, arr.shape[-1])
    return bool(np.any(np.ptp(arr, axis=1) > _GREY_TOLERANCE * np.maximum(np.max(np.abs(arr), axis=1), 1e-30)))


def coloured_element(scene) -> tuple[str, str] | None:
    """The first colour value (``Color3f``) or multi-channel texture (bitmap ``data``) whose channels
    differ, in a scene loaded in an RGB variant."""
    import mitsuba as mi
    import numpy as np

    for name, obj in _elements(scene):
        params = mi.traverse(obj)
        for key in params.keys():
            value = params[key]
            colour = isinstance(value, mi.Color3f)
            texture = isinstance(value, mi.TensorXf) and len(value.shape) == 3
            if not (colour or texture):
                continue
            channels = np.array(value, np.float64).reshape(3, -1).T if colour else np.array(value, np.float64)
            if _unequal_channels(channels):
                spread = float(np.max(np.ptp(channels, axis=1) / np.maximum(np.max(np.abs(channels), axis=1), 1e-30)))
                shown = (f" = {[round(float(c), 6) for c in channels[0]]}" if colour
                         else f" (a {value.shape[-1]}-channel texture)")
                shown += f" (channels differ by up to {spread:.0%} of the largest)"
                return name, f"{key}{shown}"
    return None


def albedo_bound(bsdf) -> float:
    """An upper estimate of the directional albedo rho(wi) = integral of f cos over the sphere,
    maximised over incidence cosines and a 4 x 4 grid of texture positions, channels included.

    Estimated from BSDF samples (mean of the sample weights f cos / pdf) in importance transport
    (no 1/eta^2 radiance scaling, so a dielectric conserves energy: rho = 1), plus 3 standard errors
    per cell. Finer texture detail than the grid is not seen.
    """
    import drjit as dr
    import mitsuba as mi
    import numpy as np

    cells = len(_ALBEDO_COSINES) * _ALBEDO_UV**2
    n = cells * _ALBEDO_SAMPLES
    cell = np.repeat(np.arange(cells), _ALBEDO_SAMPLES)
    cos_i = np.array(_ALBEDO_COSINES)[cell // _ALBEDO_UV**2]
    uv_cell = cell % _ALBEDO_UV**2
    rng = np.random.default_rng(15)
    si = dr.zeros(mi.SurfaceInteraction3f, n)
    si.wi = mi.Vector3f(np.sqrt(1 - cos_i**2), np.zeros(n), cos_i)
    si.n = mi.Normal3f(0, 0, 1)
    si.sh_frame = mi.Frame3f(si.n)
    si.uv = mi.Point2f((uv_cell % _ALBEDO_UV + 0.5) / _ALBEDO_UV, (uv_cell // _ALBEDO_UV + 0.5) / _ALBEDO_UV)
    if mi.is_spectral:
        si.wavelengths = mi.Spectrum(*[mi.Float(rng.uniform(360, 830, n)) for _ in range(4)])
    ctx = mi.BSDFContext(mi.TransportMode.Importance)
    _, weight = bsdf.sample(ctx, si, mi.Float(rng.random(n)), mi.Point2f(rng.random(n), rng.random(n)))
    w = np.nan_to_num(np.array(weight, np.float64).reshape(-1, n).T, nan=0.0, posinf=0.0)
    w = w.reshape(cells, _ALBEDO_SAMPLES, -1)
    bound = w.mean(axis=1) + _ALBEDO_SIGMAS * w.std(axis=1, ddof=1) / math.sqrt(_ALBEDO_SAMPLES)
    return float(np.max(bound))


def depth_for(rho_max: float, target: float) -> int:
    """Reflections k to keep so that the light carried by longer paths is at most ``target`` times
    the largest once-reflected radiance.

    The light transport operator T has sup norm at most rho_max (the largest directional albedo;
    Arvo, Torrance and Smits (1994) [ArvoTorranceSmits1994]), so the radiance after j reflections,
    T^(j-1) (T L_e), is at most rho_max^(j-1) ||T L_e|| (sup over points and directions, W m^-2 sr^-1),
    and the paths with more than k reflections carry at most
    sum_(j>k) rho_max^(j-1) ||T L_e|| = rho_max^k / (1 - rho_max) ||T L_e|| (the Neumann series of
    the rendering equation, Kajiya (1986) [Kajiya1986]). The bound is relative to the largest
    once-reflected radiance of the scene, not to each pixel's. Requires 0 < rho_max < 1.
    """
    if not 0 < rho_max < 1:
        raise PlanError(f"rho_max {rho_max}: the depth bound needs 0 < rho_max < 1")
    if not 0 < target < 1:
        raise PlanError(f"target error {target}: allowed range 0 < E < 1")
    return max(1, math.ceil(math.log(target * (1 - rho_max)) / math.log(rho_max) - 1e-9))


@dataclass(frozen=True)
class _Surface:
    """What the rules need of one shape: its name, albedo bound, and whether light it scatters can
    reach it again."""

    name: str
    albedo: float
    transmits: bool
    self_blind: bool  # light it reflects cannot reach it again (why in _self_blind)
    shape_kind: str


def _bbox(obj):
    import numpy as np

    b = obj.bbox()
    return np.array(b.min, np.float64).ravel(), np.array(b.max, np.float64).ravel()


def _outside(point, box) -> bool:
    import numpy as np

    lo, hi = box
    return bool(np.any(point < lo) or np.any(point > hi))


def _light_points(scene) -> list:
    """Where light starts and where it is seen from: delta-light positions, sensor origins, and the
    corners of area lights' bounding boxes (environment lights are outside everything)."""
    import mitsuba as mi
    import numpy as np

    points = []
    for e in scene.emitters():
        if e.is_environment():
            continue
        if e.get_shape() is not None:
            lo, hi = _bbox(e.get_shape())
            points += [np.where([i & 1, i & 2, i & 4], hi, lo) for i in range(8)]
            continue
        params = mi.traverse(e)
        pos = params["position"] if "position" in params.keys() else e.world_transform().translation()
        points.append(np.array(pos, np.float64).ravel()[:3])
    points += [np.array(s.world_transform().translation(), np.float64).ravel()[:3] for s in scene.sensors()]
    return points


def _self_blind(shape, scene) -> tuple[bool, str]:
    """Whether light reflected by ``shape`` cannot reach ``shape`` again: a planar shape (every vertex
    on one plane), or a sphere with every light and sensor outside its bounding box (convex, seen and
    lit from outside only; an integrating sphere is lit from inside and fails this)."""
    import mitsuba as mi
    import numpy as np

    if shape.shape_type() in (int(mi.ShapeType.Rectangle), int(mi.ShapeType.Disk)):
        return True, "planar"
    if shape.shape_type() == int(mi.ShapeType.Mesh):
        v = np.array(mi.traverse(shape)["vertex_positions"], np.float64).reshape(-1, 3)
        spread = np.linalg.svd(v - v.mean(axis=0), compute_uv=False) if len(v) >= 3 else np.zeros(3)
        planar = spread[0] > 0 and spread[-1] <= 1e-6 * spread[0]
        return bool(planar), "planar mesh" if planar else "mesh"
    if shape.shape_type() == int(mi.ShapeType.Sphere):
        box = _bbox(shape)
        inside = [p for p in _light_points(scene) if not _outside(p, box)]
        return not inside, "sphere, lit and seen from outside" if not inside else "sphere with a light or sensor inside"
    return False, "shape"


def _surfaces(scene) -> list[_Surface]:
    import mitsuba as mi

    out = []
    flags = mi.BSDFFlags
    albedos: dict[str, float] = {}  # one estimate per distinct BSDF (its description names every parameter)
    for s in scene.shapes():
        bsdf = s.bsdf()
        if selection.reflects(bsdf) and str(bsdf) not in albedos:
            albedos[str(bsdf)] = albedo_bound(bsdf)
        albedo = albedos.get(str(bsdf), 0.0) if selection.reflects(bsdf) else 0.0
        bits = int(bsdf.flags())
        transmits = bool(bits & int(flags.DiffuseTransmission | flags.GlossyTransmission | flags.DeltaTransmission))
        blind, kind = _self_blind(s, scene)
        out.append(_Surface(element_name(bsdf, f"shape {s.id()!r} bsdf"), albedo, transmits,
                            blind and not transmits, kind))
    return out


#: Texture parameters the colour check reads: reflectances of BSDFs, emission of emitters; a conductor's
#: eta and k count through their normal-incidence reflectance.
_REFLECTANCES = ("reflectance", "diffuse_reflectance", "specular_reflectance")
_EMISSIONS = ("radiance", "intensity", "irradiance")
DEFAULT_COLOUR_TOLERANCE = 1.0


@dataclass(frozen=True)
class ColourCheck:
    """The largest CIEDE2000 an RGB model makes on the scene's reflectances under its emitters
    (:func:`colour_check`), where, or why it could not be computed (``uncovered``)."""

    worst: float
    reflector: str
    emitter: str
    uncovered: str | None = None


def _normal_reflectance(eta, k):
    """Fresnel reflectance of a conductor at normal incidence, ((n - 1)^2 + k^2) / ((n + 1)^2 + k^2)
    (Born and Wolf [BornWolf1999], sec. 14.2)."""
    return ((eta - 1) ** 2 + k**2) / ((eta + 1) ** 2 + k**2)


def _scene_spectra(scene):
    """(reflectors, emitters, uncovered): [(name, Spectrum)] of the scene's reflectances (conductors by their
    normal reflectance) and emissions on the 1 nm grid, and the first other spectral texture, if any."""
    import mitsuba as mi
    import numpy as np

    from .colorimetry import Spectrum
    from .spectral import texture_params, texture_spectrum

    grid = np.arange(360.0, 831.0)
    reflectors, emitters, uncovered = [], [], None
    for name, obj in _elements(scene):
        tex = {k: texture_spectrum(t) for k, t in texture_params(obj).items()}
        if isinstance(obj, mi.Emitter):
            emitters += [(f"{name} ({k})", Spectrum(grid, v)) for k, v in tex.items() if k in _EMISSIONS]
        elif isinstance(obj, mi.BSDF):
            reflectors += [(f"{name} ({k})", Spectrum(grid, v)) for k, v in tex.items() if k in _REFLECTANCES]
            if "eta" in tex and "k" in tex:
                reflectors.append((f"{name} (eta, k)", Spectrum(grid, _normal_reflectance(tex["eta"], tex["k"]))))
        known = _REFLECTANCES + _EMISSIONS + (("eta", "k") if isinstance(obj, mi.BSDF) else ())
        for k, v in tex.items():
            if uncovered is None and k not in known and np.ptp(v) > _GREY_TOLERANCE * np.max(np.abs(v)):
                uncovered = f"{name} ({k})"
    return reflectors, emitters, uncovered


def colour_check(scene) -> ColourCheck:
    """The largest CIEDE2000 between the colour an RGB render gives and the exact colour, over every
    reflectance of ``scene`` (loaded in a spectral variant) under each of its emitters, computed without
    rendering (:func:`steradian.colorimetry.colour_errors`: each reflectance's sRGB under D65 times the
    emitter's sRGB, against the integral of reflectance x emission x CIE 1931 [CIE1931]; CIEDE2000
    [Luo2001] in CIELAB under the emitter's white). A perfect white stands in when no surface has a
    reflectance. Spectral data the check cannot weigh (a transmittance, a medium, an environment map)
    is ``uncovered``."""
    import numpy as np

    from . import colorimetry

    reflectors, emitters, uncovered = _scene_spectra(scene)
    if not emitters or uncovered is not None:
        return ColourCheck(float("nan"), "", "", uncovered or "no emitter with a spectrum")
    if not reflectors:
        reflectors = [("a white diffuser", colorimetry.Spectrum(np.array([360.0, 830.0]), np.ones(2)))]
    worst = ColourCheck(-1.0, "", "")
    for ename, light in emitters:
        errors = colorimetry.colour_errors([r for _, r in reflectors], light)
        i = int(np.argmax(errors))
        if errors[i] > worst.worst:
            worst = ColourCheck(float(errors[i]), reflectors[i][0], ename)
    return worst


def _colour_decision(spectral: tuple[str, str], check: ColourCheck, tolerance: float) -> Decision:
    if check.uncovered is not None:
        return Decision("variant", "llvm_ad_spectral", f"the scene carries spectral data: {spectral[1]}; the colour "
                        f"check does not cover {check.uncovered}", spectral[0])
    if check.worst < tolerance:
        return Decision("variant", "llvm_ad_rgb", f"RGB: largest dE2000 {check.worst:.2f} ({check.reflector} under "
                        f"{check.emitter}), below --colour-tolerance {tolerance:g}: the scene's spectra are "
                        f"rendered within tolerance by three bands", check.reflector)
    return Decision("variant", "llvm_ad_spectral", f"spectral: RGB would be off by dE2000 {check.worst:.1f} on "
                    f"{check.reflector} under {check.emitter} (--colour-tolerance {tolerance:g})", check.reflector)


def variant_decision(spectral: tuple[str, str] | None, coloured: tuple[str, str] | None,
                     spectral_note: str | None, colour: tuple[ColourCheck, float] | None = None) -> Decision:
    """Spectral for spectral data (:func:`spectral_data`), else RGB for a colour
    (:func:`coloured_element`), else mono; ``spectral_note`` says why spectral data is unknown.
    ``colour``: (:func:`colour_check`, tolerance): with spectral data, RGB when the largest CIEDE2000
    RGB would make is below the tolerance, and the figure in the reason."""
    if spectral is not None and colour is not None:
        return _colour_decision(spectral, *colour)
    if spectral is not None:
        return Decision("variant", "llvm_ad_spectral", f"the scene carries spectral data: {spectral[1]}", spectral[0])
    note = f"; {spectral_note}" if spectral_note else ""
    if coloured is not None:
        return Decision("variant", "llvm_ad_rgb", f"a colour with unequal channels: {coloured[1]}{note}", coloured[0])
    return Decision("variant", "llvm_ad_mono", "every reflectance, transmittance and emission is grey (equal "
                    f"channels, no spectral data): one channel gives the same answer{note}")


def _transport_decisions(surfaces: list[_Surface], quantity: str, target: float) -> tuple[list[Decision], float, int]:
    """The integrator (radiance) or interreflections (irradiance, flux), and the reflections kept
    (-1: unbounded)."""
    reflecting = [s for s in surfaces if s.albedo > 0]
    rho = max((s.albedo for s in reflecting), default=0.0)
    tool = "integrator" if quantity == "radiance" else "interreflections"
    if not reflecting:
        why = "no surface reflects light (every BSDF black or null): only direct light arrives"
        return [Decision(tool, "direct" if quantity == "radiance" else "0", why)], rho, 0
    if quantity == "radiance" and len(reflecting) == 1 and reflecting[0].self_blind:
        only = reflecting[0]
        why = (f"only one surface reflects ({only.shape_kind}, albedo <= {only.albedo:.3g}) and light it "
               "reflects cannot reach it again: one bounce is the whole answer")
        return [Decision(tool, "direct", why, only.name)], rho, 0
    worst = max(reflecting, key=lambda s: s.albedo)
    if rho >= 1:
        why = (f"rho_max = {rho:.4g} >= 1: no finite depth bounds the light left out (energy-conserving "
               "reflectors); full depth with Russian roulette")
        choice = ("path, max_depth -1" if quantity == "radiance"
                  else f"{MAX_INTERREFLECTIONS} (the estimator's largest)")
        return [Decision(tool, choice, why, worst.name)], rho, -1
    k = depth_for(rho, target)
    bound = (f"rho_max = {rho:.4g}: paths with more than k reflections carry at most rho_max^k / (1 - rho_max) "
             f"= {rho**k / (1 - rho):.2g} of the largest once-reflected radiance, <= target {target:g} at k = {k}")
    if quantity == "radiance":
        return [Decision(tool, "path", "light reflects from surface to surface", worst.name),
                Decision("depth", f"max_depth {k + 1}", bound + " (max_depth = k + 1: the camera ray's hit is "
                         "the first reflection)", worst.name)], rho, k
    return [Decision(tool, str(min(k, MAX_INTERREFLECTIONS)), bound, worst.name)], rho, k


def _caustic_warnings(scene, quantity: str, integrator: str) -> list[str]:
    """Point-light caustics (the one rule: :func:`steradian.selection.caustic_warning`) for the
    planned estimator: the integrator a radiance plan names, else the irradiance estimator."""
    estimator = "DirectIntegrator" if integrator == "direct" else "PathIntegrator"  # "path", "path, max_depth -1"
    warning = selection.caustic_warning(scene, estimator if quantity == "radiance" else "irradiance")
    return [warning] if warning else []


def _exact_decision(scene, quantity: str, reflections: int) -> Decision:
    if quantity != "irradiance":
        what = "a pixel averages over its footprint" if quantity == "radiance" else "flux integrates over directions"
        return Decision("exact", "no", f"sampled: {what}; the standard error comes from the passes")
    emitters = list(scene.emitters())
    n = selection.effective_interreflections(scene, max(reflections, 0) if reflections >= 0 else 1)
    if selection.exact_for(scene, emitters, n):
        return Decision("exact", "yes", "delta lights only and no interreflections: one sample per light gives "
                        "the exact irradiance (float32 rounding only); --spp 1 --passes 1")
    why = "a light is not a delta light" if not selection.all_delta(scene) else "interreflections are sampled"
    return Decision("exact", "no", f"{why}: the standard error comes from the passes")


def plan_scene(scene, quantity: str = "radiance", target: float = DEFAULT_TARGET_ERROR,
               spectral: tuple[str, str] | None = None, spectral_note: str | None = None,
               variant: Decision | None = None) -> Plan:
    """The plan of ``scene`` (loaded in an RGB variant) for ``quantity``; ``spectral`` is what
    :func:`spectral_data` found in the same scene loaded in a spectral variant (``spectral_note``
    says why that is unknown, when it is). ``variant``: the variant decision already taken
    (:func:`choose_variant`); then ``scene`` may be loaded in any variant."""
    if quantity not in QUANTITIES:
        raise PlanError(f"quantity {quantity!r}: allowed {', '.join(QUANTITIES)}")
    if not (0 < target < 1) or math.isnan(target):
        raise PlanError(f"target error {target}: allowed range 0 < E < 1")
    surfaces = _surfaces(scene)
    transport, rho, reflections = _transport_decisions(surfaces, quantity, target)
    plan = Plan(quantity, target, rho)
    plan.decisions.append(variant or variant_decision(spectral, coloured_element(scene), spectral_note))
    plan.decisions += transport
    plan.decisions.append(_exact_decision(scene, quantity, reflections))
    plan.warnings += _caustic_warnings(scene, quantity, transport[0].choice)
    if quantity != "radiance" and reflections > MAX_INTERREFLECTIONS:
        plan.warnings.append(f"the bound asks for {reflections} interreflections; the estimator stops at "
                             f"{MAX_INTERREFLECTIONS}: the light left out is at most "
                             f"{rho ** MAX_INTERREFLECTIONS / (1 - rho):.2g} of the once-reflected light")
    return plan


#: The candidates of ``plan --materials``, in the order that breaks ties.
MATERIAL_MODELS = ("phong", "blinn", "cooktorrance")


def _material_choice(fit) -> str:
    shown = ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else
                      f"{k}=({', '.join(f'{x:.3g}' for x in v)})" if isinstance(v, list) else f"{k}={v}"
                      for k, v in fit.params.items())
    return f"{fit.form.model} ({shown})"


def material_decisions(scene, tolerance: float, spectral: dict[int, str] | None = None) -> list[Decision]:
    """One ``material`` decision per distinct BSDF on a shape: the simplest classic model whose
    BRDF-space residual (:mod:`steradian.brdf_fit`: relative L2 of f cos over both hemispheres) is
    at most ``tolerance``, with its fitted parameters, or "none of the classic models" with the
    smallest residual. ``scene`` is loaded in an RGB or mono variant (BRDF-space fits evaluate
    channels); ``spectral``: {shape index: its BSDF's spectral data, :func:`object_spectral_data`} of
    the same scene loaded spectral (both loads list the shapes alike): those BSDFs are fitted per channel to their RGB conversion, and the
    decision says so. A scene loaded spectral is refused in one line per BSDF, with the reason."""
    import mitsuba as mi

    from . import brdf_fit

    out, seen = [], set()
    for index, s in enumerate(scene.shapes()):
        bsdf = s.bsdf()
        if bsdf is None or str(bsdf) in seen:
            continue
        seen.add(str(bsdf))
        name = element_name(bsdf, f"shape {s.id()!r} bsdf")
        if mi.is_spectral:
            out.append(Decision("material", "not fitted", "BRDF-space fits evaluate RGB or mono channels; the scene "
                                "was given loaded spectral (plan --materials fits its RGB load per channel)", name))
            continue
        what = (spectral or {}).get(index)
        per_channel = (f"; its spectral data ({what}) fitted per channel to its RGB conversion (Mitsuba's RGB "
                       "loader); the colour error of that conversion is the variant decision's") if what else ""
        quad = brdf_fit.brdf_quadrature(anisotropic=brdf_fit.is_anisotropic(bsdf))
        try:
            ref = brdf_fit.reference_values(bsdf, quad)
            fits = {m: brdf_fit.fit_model(m, ref, quad)[0] for m in MATERIAL_MODELS}
        except brdf_fit.FitError as e:  # e.g. a delta-only BSDF: eval is 0 everywhere
            notes = "; ".join(brdf_fit.bsdf_notes(bsdf))
            out.append(Decision("material", "not fitted", f"{e}" + (f" ({notes})" if notes else ""), name))
            continue
        ok = [(m, f.free, brdf_fit.suffices(f.residual, tolerance, brdf_fit.FLOAT32_NOISE)) for m, f in fits.items()]
        fewest = min((f[1] for f in ok if f[2]), default=None)
        tied = sum(1 for f in ok if f[2] and f[1] == fewest) > 1
        # the render cost breaks ties of parameter count only: measured where such a tie exists
        ok = [(m, n, good, brdf_fit.render_cost(brdf_fit.load_bsdf(brdf_fit.plugin_dict(fits[m])))
               if tied and good and n == fewest else None) for m, n, good in ok]
        best = brdf_fit.simplest(ok, list(MATERIAL_MODELS))
        residuals = ", ".join(f"{m} {f.residual:.2g}" for m, f in fits.items())
        if best is None:
            smallest = min(f.residual for f in fits.values())
            out.append(Decision("material", f"none of the classic models (residual {smallest:.2g})",
                                f"relative L2 residual of f cos over both hemispheres above {tolerance:g}: "
                                f"{residuals}{per_channel}", name))
        else:
            out.append(Decision("material", _material_choice(fits[best]),
                                f"the simplest model with residual <= {tolerance:g} (residuals: {residuals})"
                                f"{per_channel}", name))
    return out


#: The pilot of ``plan --measure-tail``: passes x spp at a film of at most this many pixels a side.
_TAIL_PASSES, _TAIL_SPP, _TAIL_SIZE = 4, 16, 48
_TAIL_SIGMAS = 3.0


def _tail_depths(planned: int) -> list[int]:
    out, a, b = [], 2, 3
    while a < planned:
        out.append(a)
        a, b = b, a + b  # Fibonacci: 2, 3, 5, 8, 13, 21, ...
    return out


def measured_tail(scene, planned_max_depth: int, target: float, seed: int = 0) -> Decision:
    """The light a shorter path leaves out, measured: images at max_depth 2, 3, 5, 8, ... against the
    planned max_depth, with the same seeds (so the difference is the longer paths of the same
    samples), in 4 passes of 16 spp at a film of at most 48 px a side. Reports the smallest depth
    whose relative change of the image mean, plus 3 standard errors over the passes, is at most
    ``target``, and the per-pixel rms change there (relative to the image mean; the bound is
    relative to the largest once-reflected radiance)."""
    import mitsuba as mi
    import numpy as np

    params = mi.traverse(scene)
    size_key = next((k for k in params.keys() if k.endswith("film.size")), None)
    if size_key is not None:
        w, h = (int(v) for v in np.array(params[size_key]).ravel()[:2])
        scale = min(1.0, _TAIL_SIZE / max(w, h))
        params[size_key] = mi.ScalarVector2u(max(1, round(w * scale)), max(1, round(h * scale)))
        params.update()
    depths = _tail_depths(planned_max_depth)
    means, rms = np.zeros((len(depths), _TAIL_PASSES)), np.zeros((len(depths), _TAIL_PASSES))
    for p in range(_TAIL_PASSES):
        def render(depth):
            return np.array(mi.render(scene, integrator=mi.load_dict({"type": "path", "max_depth": depth}),
                                      spp=_TAIL_SPP, seed=seed + p), np.float64)
        full = render(planned_max_depth)
        norm = max(float(np.mean(full)), 1e-300)
        for i, d in enumerate(depths):
            diff = full - render(d)
            means[i, p], rms[i, p] = float(np.mean(diff)) / norm, float(np.sqrt(np.mean(diff**2))) / norm
    tail = np.abs(means.mean(axis=1))
    err = means.std(axis=1, ddof=1) / math.sqrt(_TAIL_PASSES)
    ok = [i for i in range(len(depths)) if tail[i] + _TAIL_SIGMAS * err[i] <= target]
    table = ", ".join(f"{d}: {t:.2g}" for d, t in zip(depths, tail))
    how = (f"image mean change against max_depth {planned_max_depth} ({_TAIL_PASSES} passes x {_TAIL_SPP} spp, "
           f"seeds shared between depths; per depth: {table})")
    if not ok:
        return Decision("depth tail", f"bound: max_depth {planned_max_depth}; measured: no shorter depth leaves "
                        f"<= {target:g}", how)
    i = ok[0]
    return Decision("depth tail", f"bound: {planned_max_depth}; measured: {depths[i]} leaves {tail[i]:.2g}",
                    f"max_depth {depths[i]} changes the image mean by {tail[i]:.2g} +- {err[i]:.1g} and the "
                    f"per-pixel rms by {float(rms[i].mean()):.2g}; {how}")
