"""The numbers behind ``steradian explore``: every figure computed by Mitsuba and steradian's plugins.

Needs a Mitsuba variant set (:func:`steradian.set_variant`, which registers the plugins); the
server (:mod:`.server`) calls these functions on its one worker thread. Each returns a dict of
plain numbers, lists and strings (JSON-ready). Bad parameters raise :class:`ExploreError` with
one line: the plugin's own message where the plugin refuses them (Mitsuba wraps a Python
plugin's error in its traceback; :func:`plugin_message` keeps the last line).

Panels
------
- :func:`lobe`: f cos theta_o in the plane of incidence, i.e. Mitsuba's ``BSDF.eval`` (which
  returns the foreshortened BSDF), and ``BSDF.pdf``, at ``LOBE_ANGLES`` outgoing angles;
  theta_o is signed: wo = (sin theta_o, 0, cos theta_o) and wi = (sin theta_i, 0, cos theta_i),
  so the mirror direction is theta_o = -theta_i. Values are the mean over the colour channels.
  The directional albedo a(wi) = integral of f cos over the hemisphere is estimated from the
  plugin's own ``sample`` (the mean of its weights f cos / pdf over ``ALBEDO_SAMPLES``
  independent samples) with its Monte Carlo standard error (sample standard deviation / sqrt N).
- :func:`sphere`: a unit sphere of the model under a point, Warn spot or disk light, rendered by
  Mitsuba's ``direct`` integrator in independent passes of ``SPHERE_SPP`` samples; the picture
  is their mean, its relative standard error the RMS per-pixel standard error over the RMS
  radiance of the lit pixels (the passes' spread / sqrt K: needs K >= 2 passes).
- :func:`shading`: flat, Gouraud and Phong shading of a tessellated sphere against the analytic
  sphere (the shading study's scenes and measures: :mod:`steradian.compare.shading`).
- :func:`lights`: irradiance on a floor line under a Warn spot or a point light with the decay
  1/(a + b r + c r^2), measured by :func:`steradian.probes.irradiance_probes` (exact for delta
  lights) against the closed forms of :mod:`steradian.compare.analytic`.

Units: BSDF values sr^-1, radiance W m^-2 sr^-1, irradiance W m^-2, angles in degrees.
Pictures are display-only sRGB bytes (:func:`steradian.preview.to_srgb8`), base64-encoded.
"""

from __future__ import annotations

import base64
import math
import re
from dataclasses import dataclass, field

import numpy as np

from steradian.errors import SteradianError

__all__ = ["ALBEDO_SAMPLES", "LIGHTS", "LOBE_ANGLES", "MODELS", "SEGMENTS", "SPHERE_RES", "SPHERE_SPP",
           "ExploreError", "Param", "SphereRenderer", "bsdf_dict", "check_scene_files", "finite_or_none", "lights",
           "load_user_scene",
           "lobe", "model_params", "plugin_message", "render", "shading"]

LOBE_ANGLES = 181  # theta_o from -90 to 90 degrees, one degree apart
ALBEDO_SAMPLES = 1 << 16
SPHERE_RES = 64
SPHERE_SPP = 4  # per pass: a quick picture is two passes (the fewest with a standard error)
MAX_PASSES = 64  # refinement stops there (bounded work per parameter set)
SEGMENTS = (6, 8, 12, 16, 24, 32, 64)  # the shading study's UV spheres: meshes/uvsphere_{n}x{n/2}.ply


class ExploreError(SteradianError):
    """A parameter the explorer or a plugin refuses (HTTP 400 with this one line)."""


@dataclass(frozen=True)
class Param:
    """A plugin parameter as the page shows it: ``lo``/``hi`` is the slider's span only; the plugin
    judges every value (an API call may go beyond the slider)."""

    name: str
    kind: str  # "float", "bool" or "choice"
    default: object
    lo: float = 0.0
    hi: float = 1.0
    step: float = 0.01
    choices: tuple = ()


_RHO = (Param("diffuse_reflectance", "float", 0.1), Param("specular_reflectance", "float", 0.7))
#: The models of the page, with the plugins' own parameter names (roughconductor: Mitsuba's built-in).
MODELS = {
    "phong": (*_RHO, Param("exponent", "float", 30.0, 0.0, 500.0, 1.0), Param("normalized", "bool", True)),
    "blinn": (*_RHO, Param("exponent", "float", 30.0, 0.0, 500.0, 1.0), Param("normalized", "bool", True)),
    "cooktorrance": (Param("alpha", "float", 0.2, 0.0, 1.0, 0.005),
                     Param("distribution", "choice", "ggx", choices=("beckmann", "ggx", "blinn")),
                     Param("fresnel", "choice", "schlick", choices=("conductor", "dielectric", "schlick")),
                     Param("diffuse_reflectance", "float", 0.1), Param("specular_reflectance", "float", 0.7)),
    "roughconductor": (Param("alpha", "float", 0.2, 0.0, 1.0, 0.005),
                       Param("distribution", "choice", "ggx", choices=("beckmann", "ggx"))),
}
#: The sphere's light kinds: point (Mitsuba's), spot (steradian's Warn spot), area (a disk).
LIGHTS = ("point", "spot", "area")
LIGHT_DISTANCE = 5.0  # m from the sphere's centre
LIGHT_INTENSITY = 30.0  # W sr^-1 (point, spot on its axis); the disk gives the same irradiance at the centre
DISK_RADIUS = 0.5  # m


def plugin_message(e: BaseException) -> str:
    """The one line a plugin (or Mitsuba) gave: the last line of a wrapped Python traceback, without
    the exception class and Mitsuba's ``[file.cpp:N]`` tag."""
    text = str(e).strip()
    head, tb, tail = text.partition("Traceback (most recent call last):")
    line = [ln for ln in tail.splitlines() if ln.strip()][-1] if tb else head
    line = re.sub(r"^\s*\w+(Error|Exception): ", "", line.strip())
    return re.sub(r"^\[[\w.]+:\d+\]\s*", "", " ".join(line.split()))


def _number(name: str, text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise ExploreError(f"{name}={text!r}: not a number") from None
    if not math.isfinite(v):
        raise ExploreError(f"{name}={text!r}: must be a finite number")
    return v


def _boolean(name: str, text: str) -> bool:
    if text.lower() in ("true", "1"):
        return True
    if text.lower() in ("false", "0"):
        return False
    raise ExploreError(f"{name}={text!r}: must be true or false")


def model_params(model: str, query: dict, own: tuple = ()) -> dict:
    """The model's parameters from a query (strings): typed, defaults filled in. ``own``: the
    route's other parameter names; any other name is refused (a misspelt name would be ignored)."""
    if model not in MODELS:
        raise ExploreError(f"model={model!r}: one of {', '.join(MODELS)}")
    spec = {p.name: p for p in MODELS[model]}
    unknown = sorted(set(query) - set(spec) - set(own) - {"model"})
    if unknown:
        raise ExploreError(f"{unknown[0]}: not a parameter of {model} (its parameters: {', '.join(spec)})")
    out = {}
    for p in spec.values():
        text = query.get(p.name)
        if text is None:
            out[p.name] = p.default
        elif p.kind == "float":
            out[p.name] = _number(p.name, text)
        elif p.kind == "bool":
            out[p.name] = _boolean(p.name, text)
        else:
            out[p.name] = str(text)
    return out


def bsdf_dict(model: str, params: dict) -> dict:
    """The Mitsuba plugin dictionary of ``model`` with ``params``."""
    d = {"type": model}
    for k, v in params.items():
        d[k] = {"type": "rgb", "value": float(v)} if k.endswith("_reflectance") else v
    if model == "roughconductor":
        d["material"] = "none"  # a perfect mirror's Fresnel term (F = 1): the lobe alone
    return d


def _load(d: dict):
    import mitsuba as mi

    try:
        return mi.load_dict(d)
    except Exception as e:  # the plugin's refusal: its own one-line message
        raise ExploreError(plugin_message(e)) from None


def query_float(query: dict, name: str, default: float, lo: float, hi: float) -> float:
    """A route's own number, checked against its stated range."""
    v = _number(name, query[name]) if name in query else default
    if not lo <= v <= hi:
        raise ExploreError(f"{name}={v:g}: outside the allowed range [{lo:g}, {hi:g}]")
    return v


# --- the lobe panel --------------------------------------------------------------------------------

def _interaction(mi, dr, theta_i: float, n: int):
    si = dr.zeros(mi.SurfaceInteraction3f, n)
    t = math.radians(theta_i)
    si.wi = mi.Vector3f(math.sin(t), 0.0, math.cos(t))
    si.n = mi.Normal3f(0.0, 0.0, 1.0)
    si.sh_frame = mi.Frame3f(si.n)
    si.uv = mi.Point2f(0.5, 0.5)
    return si


def finite_or_none(values) -> list:
    """A list for JSON: non-finite values (a plugin's NaN or inf, shown as such on the page) become None."""
    return [float(v) if math.isfinite(v) else None for v in np.asarray(values, np.float64).ravel()]


def _channel_mean(x) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)  # Dr.Jit: (channels, lanes)
    return a.mean(axis=0) if a.ndim == 2 else a


def albedo(bsdf, theta_i: float, samples: int = ALBEDO_SAMPLES, seed: int = 0) -> tuple[float, float]:
    """(mean, standard error) of the plugin's sample weights f cos / pdf at incidence ``theta_i``."""
    import drjit as dr
    import mitsuba as mi

    rng = np.random.default_rng(seed)
    u = rng.random((3, samples), dtype=np.float32)
    si = _interaction(mi, dr, theta_i, samples)
    _, weight = bsdf.sample(mi.BSDFContext(), si, mi.Float(u[0]), mi.Point2f(mi.Float(u[1]), mi.Float(u[2])))
    w = _channel_mean(weight)
    w = np.where(np.isfinite(w), w, np.nan)
    return float(np.mean(w)), float(np.std(w, ddof=1) / math.sqrt(samples))


def lobe(model: str, params: dict, theta_i: float, seed: int = 0) -> dict:
    """The lobe panel's numbers (module docstring): theta_o, value (f cos), pdf, albedo and its error."""
    import drjit as dr
    import mitsuba as mi

    bsdf = _load(bsdf_dict(model, params))
    theta_o = np.linspace(-90.0, 90.0, LOBE_ANGLES)
    t = np.radians(theta_o)
    si = _interaction(mi, dr, theta_i, LOBE_ANGLES)
    wo = mi.Vector3f(mi.Float(np.sin(t).astype(np.float32)), mi.Float(np.zeros(LOBE_ANGLES, np.float32)),
                     mi.Float(np.cos(t).astype(np.float32)))
    ctx = mi.BSDFContext()
    value, pdf = bsdf.eval(ctx, si, wo), bsdf.pdf(ctx, si, wo)
    a, se = albedo(bsdf, theta_i, seed=seed)
    return {"model": model, "params": params, "theta_i": theta_i, "theta_o": theta_o.tolist(),
            "value": finite_or_none(_channel_mean(value)), "pdf": finite_or_none(pdf),
            "albedo": finite_or_none([a])[0], "albedo_stderr": finite_or_none([se])[0],
            "albedo_samples": ALBEDO_SAMPLES,
            "units": {"value": "sr^-1 (f cos theta_o)", "pdf": "sr^-1", "theta_o": "degrees"}}


# --- the sphere panel ------------------------------------------------------------------------------

def _light_direction(x: float, y: float) -> np.ndarray:
    """A point of the picture's unit disk (x right, y up) -> the unit direction towards the camera side."""
    r2 = x * x + y * y
    if r2 > 1.0:
        raise ExploreError(f"light_x, light_y = {x:g}, {y:g}: must lie in the unit disk (x^2 + y^2 <= 1)")
    return np.array([x, y, math.sqrt(1.0 - r2)])


def _light(kind: str, direction: np.ndarray) -> dict:
    import mitsuba as mi

    pos = (LIGHT_DISTANCE * direction).tolist()
    up = [0.0, 1.0, 0.0] if abs(direction[1]) < 0.99 else [1.0, 0.0, 0.0]
    aim = mi.ScalarTransform4f().look_at(origin=pos, target=[0.0, 0.0, 0.0], up=up)
    if kind == "point":
        return {"type": "point", "position": pos, "intensity": {"type": "rgb", "value": LIGHT_INTENSITY}}
    if kind == "spot":
        return {"type": "warnspot", "to_world": aim, "exponent": 20.0, "cutoff_angle": 30.0,
                "intensity": {"type": "rgb", "value": LIGHT_INTENSITY}}
    # a Lambertian disk facing the sphere: E = pi L R^2 / (R^2 + d^2) on its axis ([Howell2021]; analytic.py)
    from steradian.compare.analytic import irradiance_disk

    radiance = LIGHT_INTENSITY / LIGHT_DISTANCE ** 2 / float(irradiance_disk(1.0, DISK_RADIUS, LIGHT_DISTANCE))
    disk_to_world = aim @ mi.ScalarTransform4f().scale([DISK_RADIUS, DISK_RADIUS, 1.0])
    return {"type": "disk", "to_world": disk_to_world,
            "emitter": {"type": "area", "radiance": {"type": "rgb", "value": radiance}}}


def sphere_scene(model: str, params: dict, light: str, x: float, y: float):
    """The unit sphere of ``model`` seen from (0, 0, 5), lit from the direction (x, y, sqrt(1 - x^2 - y^2))."""
    import mitsuba as mi

    if light not in LIGHTS:
        raise ExploreError(f"light={light!r}: one of {', '.join(LIGHTS)}")
    bsdf = _load(bsdf_dict(model, params))
    cam = mi.ScalarTransform4f().look_at(origin=[0.0, 0.0, 5.0], target=[0.0, 0.0, 0.0], up=[0.0, 1.0, 0.0])
    return mi.load_dict({
        "type": "scene", "integrator": {"type": "direct"},
        "sensor": {"type": "perspective", "fov": 28.0, "to_world": cam, "sampler": {"type": "independent"},
                   "film": {"type": "hdrfilm", "width": SPHERE_RES, "height": SPHERE_RES,
                            "rfilter": {"type": "box"}}},
        "sphere": {"type": "sphere", "bsdf": bsdf}, "light": _light(light, _light_direction(x, y))})


def render(scene, spp: int, seed: int, integrator=None) -> np.ndarray:
    """One render of ``scene`` (:func:`steradian.compare.study_render.render_image`)."""
    from steradian.compare.study_render import render_image

    return render_image(scene, spp, seed, integrator)


def picture(image: np.ndarray, exposure: float) -> dict:
    """Display-only sRGB bytes of a linear image (base64), its size."""
    from steradian.preview import to_srgb8

    rgb = to_srgb8(image, exposure)
    return {"width": int(rgb.shape[1]), "height": int(rgb.shape[0]),
            "rgb": base64.b64encode(np.ascontiguousarray(rgb).tobytes()).decode("ascii")}


def relative_stderr(mean: np.ndarray, stderr: np.ndarray | None) -> float | None:
    """RMS standard error over RMS radiance of the lit pixels; None without a standard error."""
    if stderr is None:
        return None
    lit = np.asarray(mean).sum(axis=-1) > 0
    if not lit.any():
        return None
    return float(np.sqrt(np.mean(stderr[lit] ** 2)) / np.sqrt(np.mean(mean[lit] ** 2)))


@dataclass
class SphereRenderer:
    """Progressive renders of one parameter set per slot: a new set starts over, the same set is
    refined by further passes (seeds 0, 1, 2, ...: a pass is a pure function of the parameters and
    its seed)."""

    slots: dict = field(default_factory=dict)  # slot -> (key, scene, Accumulator)

    def render(self, slot: str, model: str, params: dict, light: str, x: float, y: float, passes: int,
               exposure: float = 0.0, cancelled=lambda: False, scene=None) -> dict:
        from steradian import render as core_render

        passes = int(min(max(passes, 2), MAX_PASSES))
        key = (model, tuple(sorted(params.items())), light, x, y) if scene is None else ("scene",)
        if slot not in self.slots or self.slots[slot][0] != key:
            built = scene if scene is not None else sphere_scene(model, params, light, x, y)
            self.slots[slot] = (key, built, core_render.Accumulator())
        _, built, acc = self.slots[slot]
        while acc.n < passes and not (acc.n >= 2 and cancelled()):
            acc.add(render(built, SPHERE_SPP, seed=acc.n))
        mean, stderr = acc.result()
        return {**picture(mean, exposure), "passes": acc.n, "spp": acc.n * SPHERE_SPP,
                "rel_stderr": relative_stderr(mean, stderr), "complete": acc.n >= MAX_PASSES}


# --- the shading panel -----------------------------------------------------------------------------

_SHADING_RES = 96


def _error_map(img: np.ndarray, ref: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """|luminance difference| over the reference's peak luminance, as a display-only heat ramp
    (black, red, yellow, white for 0, 1/3, 2/3, >= 1 of ``ERROR_SCALE``)."""
    from steradian.compare.shading.judge import luminance

    err = np.abs(luminance(img) - luminance(ref)) / max(luminance(ref)[mask].max(), 1e-30)
    t = np.clip(err / ERROR_SCALE, 0.0, 1.0) * 3.0
    return np.stack([np.clip(t, 0, 1), np.clip(t - 1, 0, 1), np.clip(t - 2, 0, 1)], axis=-1)


ERROR_SCALE = 0.25  # the error map's full scale: 25 % of the reference's peak luminance


def shading(segments: int, seed: int = 0, cache: dict | None = None) -> dict:
    """Flat, Gouraud and Phong shading of the shading study's UV sphere with ``segments`` x
    ``segments / 2`` quads against the analytic sphere: pictures, error maps, relative RMS error and
    the highlight's peak ratio (the study's measures, over the same eroded mask)."""
    from steradian import paths
    from steradian.compare import shading as study
    from steradian.compare.study_render import coverage_mask, load_integrator

    if segments not in SEGMENTS:
        raise ExploreError(f"segments={segments:g}: one of {', '.join(map(str, SEGMENTS))}")
    cache = {} if cache is None else cache
    if "reference" not in cache:
        ref_scene = study.load(paths.scene("shading/sphere_reference.xml"), {"res": _SHADING_RES, "spp": 64})
        cache["reference"] = (render(ref_scene, 64, seed), coverage_mask(ref_scene))
    ref, ref_mask = cache["reference"]
    mesh = f"meshes/uvsphere_{segments}x{segments // 2}.ply"
    out = {"segments": segments, "triangles": 2 * segments * (segments // 2 - 1), "reference": picture(ref, 1.0),
           "methods": {}, "error_scale": ERROR_SCALE}
    for method in ("flat", "gouraud", "phong"):
        scene = study.load(paths.scene("shading/sphere.xml"),
                           {**study.METHOD_PARAMS[method], "res": _SHADING_RES, "spp": 16, "mesh": mesh})
        integ = load_integrator(study.METHOD_INTEGRATORS[method]) if method in study.METHOD_INTEGRATORS else None
        img = render(scene, 16, seed, integ)
        m = study.erode(coverage_mask(scene) & ref_mask)
        out["methods"][method] = {"picture": picture(img, 1.0), "error_map": picture(_error_map(img, ref, m), 0.0),
                                  "relative_rms": study.relative_rms(img, ref, m),
                                  "peak_ratio": study.peak_ratio(img, ref, m)}
    return out


# --- the lights panel ------------------------------------------------------------------------------

LIGHT_HEIGHT = 2.0  # m above the floor, aimed at nadir
FLOOR_POINTS = np.linspace(-4.0, 4.0, 161)  # m along the floor line y = 0


def _attenuation(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    if len(parts) != 3:
        raise ExploreError(f"attenuation={text!r}: three numbers a,b,c")
    return tuple(_number("attenuation", p) for p in parts)


def lights(kind: str, exponent: float, cutoff_angle: float, attenuation: str) -> dict:
    """E(x) on the floor line below a ``warnspot`` or an ``attenuatedpoint`` light: the plugin through
    :func:`steradian.probes.irradiance_probes` (exact for a delta light) and the closed form:
    E = I(theta) cos(theta) / (a + b d + c d^2) with cos(theta) = h / d ([Warn1983]; the decay of the
    plugins' docs), i.e. analytic.py's inverse-square form times d^2 / (a + b d + c d^2)."""
    import mitsuba as mi

    from steradian.compare import analytic
    from steradian.probes import irradiance_probes

    a, b, c = _attenuation(attenuation)
    em = {"type": kind, "intensity": {"type": "rgb", "value": 1.0}, "attenuation": [a, b, c]}
    if kind == "warnspot":
        em.update(exponent=exponent, cutoff_angle=cutoff_angle,
                  to_world=mi.ScalarTransform4f().look_at(origin=[0, 0, LIGHT_HEIGHT], target=[0, 0, 0], up=[0, 1, 0]))
    elif kind == "attenuatedpoint":
        em["position"] = [0.0, 0.0, LIGHT_HEIGHT]
    else:
        raise ExploreError(f"light={kind!r}: warnspot or attenuatedpoint")
    scene = _load({"type": "scene", "light": em})
    x = FLOOR_POINTS
    pts = np.stack([x, np.zeros_like(x), np.zeros_like(x)], axis=1)
    m = irradiance_probes(scene, pts, np.tile([0.0, 0.0, 1.0], (len(x), 1)))
    measured = np.asarray(m.value, np.float64).mean(axis=1)
    d = np.hypot(LIGHT_HEIGHT, x)
    decay = d * d / (a + b * d + c * d * d)
    if kind == "warnspot":
        closed = analytic.irradiance_warnspot(1.0, exponent, math.radians(cutoff_angle), LIGHT_HEIGHT,
                                                np.abs(x)) * decay  # offset: a distance (>= 0)
    else:
        closed = analytic.irradiance_point(1.0, LIGHT_HEIGHT, x) * decay
    peak = float(np.max(closed)) if np.max(closed) > 0 else 1.0
    return {"light": kind, "x": x.tolist(), "measured": finite_or_none(measured), "closed_form": finite_or_none(closed),
            "max_abs_diff_over_peak": float(np.max(np.abs(measured - closed)) / peak), "method": m.method,
            "exact": bool(getattr(m, "exact", False)), "height": LIGHT_HEIGHT, "units": "W m^-2 for I0 = 1 W/sr",
            "nonphysical": (a, b, c) != (0.0, 0.0, 1.0)}


# --- a user's scene --------------------------------------------------------------------------------

MAX_SCENE_PIXELS = 512 * 512  # the scene panel renders the scene's own film: bounded work per pass


def check_scene_files(path) -> None:
    """Refuse a scene that names a file outside its own folder (``filename`` values and ``<include>``s,
    ``$name`` resolved from the scene's ``<default>``s): the explorer reads nothing else."""
    import xml.etree.ElementTree as ET
    from pathlib import Path

    path = Path(path).resolve()
    folder = path.parent
    root = ET.parse(path).getroot()  # after steradian.scenecheck (no DOCTYPE, bounded): see load_scene
    defaults = {d.get("name"): d.get("value", "") for d in root.iter("default")}
    for el in root.iter():
        value = el.get("filename") if el.tag == "include" else (
            el.get("value") if el.get("name") == "filename" else None)
        if value is None:
            continue
        value = re.sub(r"\$(\w+)", lambda m: defaults.get(m.group(1), m.group(0)), value)
        target = (folder / value).resolve()
        if "$" in value or not target.is_relative_to(folder):
            raise ExploreError(f"{path}: <{el.tag}> names {value!r}, outside the scene's folder {folder}; "
                               f"the explorer reads only files in the scene's folder")


def load_user_scene(path):
    """The scene given to ``steradian explore SCENE``, checked (:func:`check_scene_files`) and loaded."""
    from steradian import render as core_render
    from steradian.scenecheck import check_scene

    check_scene(path, {})
    check_scene_files(path)
    scene = core_render.load_scene(path)
    w, h = core_render.film_pixels(scene.sensors()[0])
    if w * h > MAX_SCENE_PIXELS:
        raise ExploreError(f"{path}: film {w}x{h} has more than {MAX_SCENE_PIXELS} pixels; the scene panel "
                           f"renders the scene's own film (give it a smaller width and height)")
    return scene
