"""The fitting study's work through Mitsuba: the reference BSDF found in a scene, its values over
the quadrature of :mod:`steradian.brdf_fit`, every candidate fitted, the lobes the report draws,
and the runs behind docs/fitting.md's tables.

Public API: :func:`load_reference`, :func:`find_bsdf`,
:func:`fit_reference`, :func:`fit_json`, :func:`plugin_dict`, :func:`lobes`,
:func:`mapping_rows`, :func:`plastic_rows`, :func:`coverage_trials`; image space:
:func:`read_reference_image`, :func:`fit_in_image`.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from steradian import brdf_fit
from steradian.brdf_fit import FitError, plugin_dict, reference_values

from . import cases, judge

__all__ = ["FIT_VARIANT", "SPOT_FIXABLE", "TARGET_PASSES", "coverage_trials", "find_bsdf", "find_emitter",
           "fit_emitter", "fit_in_image", "fit_json",
           "fit_reference", "load_reference", "lobes", "mapping_rows", "plastic_rows", "plugin_dict",
           "read_reference_image", "scene_model"]

#: BRDF-space fits evaluate many directions at once: a JIT variant.
FIT_VARIANT = "llvm_ad_rgb"


def find_bsdf(scene, bsdf_id: str, where: str):
    """The BSDF with id ``bsdf_id`` attached to a shape of ``scene``; one-line errors for an id that
    names another kind of object or nothing."""
    found = [s.bsdf() for s in scene.shapes() if s.bsdf() is not None and s.bsdf().id() == bsdf_id]
    if found:
        return found[0]
    for kind, objs in (("shape", scene.shapes()), ("emitter", scene.emitters()), ("sensor", scene.sensors())):
        if any(o.id() == bsdf_id for o in objs):
            raise FitError(f"{where}: --bsdf {bsdf_id}: {bsdf_id!r} is a {kind}, not a BSDF")
    ids = sorted({s.bsdf().id() for s in scene.shapes() if s.bsdf() is not None and s.bsdf().id()})
    raise FitError(f"{where}: --bsdf {bsdf_id}: no BSDF with this id on a shape (BSDF ids: "
                   f"{', '.join(ids) or 'none'})")


def load_reference(scene_path: Path, bsdf_id: str, params: dict[str, str] | None = None):
    """Select :data:`FIT_VARIANT`, load the scene and return (scene, the reference BSDF, notes). Where
    the XML may carry spectral data (:func:`steradian.model.xml_sources`), the scene is first loaded
    spectral to read whether the reference has some (:func:`steradian.planning.object_spectral_data`):
    such a reference is fitted per channel to its RGB conversion, and the notes say so."""
    from steradian import model, planning, render, scenecheck
    from steradian.backend import set_variant

    checked = scenecheck.check_scene(scene_path, params or {})
    notes = []
    if model.xml_sources(checked).spectral is not None:
        set_variant(model.SPECTRAL)
        spectral = render.load_scene(scene_path, params, checked)
        what = planning.object_spectral_data(find_bsdf(spectral, bsdf_id, str(scene_path)))
        if what is not None:
            notes.append(f"the reference carries spectral data ({what}); it is fitted per channel to its RGB "
                         f"conversion ({FIT_VARIANT}, Mitsuba's RGB loader: BRDF-space fits evaluate channels); the "
                         "colour error of that conversion under the scene's lights is what plan --colour-tolerance "
                         "weighs")
    set_variant(FIT_VARIANT)
    scene = render.load_scene(scene_path, params, checked)
    return scene, find_bsdf(scene, bsdf_id, str(scene_path)), notes


def fit_json(fit, tolerance: float, noise: float) -> dict:
    return {"model": fit.form.model, "params": fit.params, "stderr": fit.stderr, "residual": fit.residual,
            "noise": noise, "suffices": judge.suffices(fit.residual, tolerance, noise), "seconds": fit.seconds,
            "iterations": fit.iterations, "evaluations": fit.evaluations, "free": fit.free,
            "converged": fit.converged, "xml": brdf_fit.xml_fragment(fit), "loss_curve": fit.loss_curve,
            "tried": []}


def _per_model_fixed(models: list[str], fixed: dict[str, str]) -> dict[str, dict[str, str]]:
    names = {m: brdf_fit.parameter_names(m) for m in models}
    for k, v in fixed.items():
        if not any(k in n for n in names.values()):
            raise FitError(f"--fix {k}={v}: none of the models {', '.join(models)} has a parameter {k!r}")
    return {m: {k: v for k, v in fixed.items() if k in names[m]} for m in models}


def fit_reference(bsdf, models: list[str], fixed: dict[str, str], tolerance: float,
                  notes: list[str] = ()) -> tuple[dict, dict]:
    """Every model fitted to ``bsdf`` in BRDF space: the JSON result of ``steradian fit`` and the
    fitted :class:`steradian.brdf_fit.Fit` objects by model."""
    for m in models:
        if m not in brdf_fit.MODELS:
            raise FitError(f"--model {m}: allowed {', '.join(brdf_fit.MODELS)}")
    per_model = _per_model_fixed(models, fixed)
    quad = brdf_fit.brdf_quadrature(anisotropic=brdf_fit.is_anisotropic(bsdf))
    ref = reference_values(bsdf, quad)
    noise = brdf_fit.FLOAT32_NOISE
    out, objs = [], {}
    for m in models:
        best, tried = brdf_fit.fit_model(m, ref, quad, per_model[m])
        entry = fit_json(best, tolerance, noise)
        entry["tried"] = [{"form": f.form.label, "residual": f.residual, "seconds": f.seconds} for f in tried]
        entry["seconds"] = sum(f.seconds for f in tried)
        entry["render_cost"] = brdf_fit.render_cost(brdf_fit.load_bsdf(plugin_dict(best)))
        out.append(entry)
        objs[m] = best
    reference = {"bsdf": bsdf.id(), "class": bsdf.class_name(), "channels": int(ref.shape[1]),
                 "quadrature_pairs": len(quad), "notes": [*notes, *brdf_fit.bsdf_notes(bsdf)]}
    result = {"reference": reference, "space": "brdf", "tolerance": tolerance, "fits": out,
              "simplest": judge.simplest(out, list(models))}
    return result, objs


def lobes(bsdfs: dict, incidences=cases.LOBE_INCIDENCES, steps: int = 179) -> dict:
    """g = f cos(theta_o) (first channel) in the incidence plane: theta_o from -89 to 89 degrees
    (positive: the mirror side) for each incidence, per labelled BSDF."""
    theta = np.linspace(-89.0, 89.0, steps)
    out = {"theta_o_deg": theta.tolist(), "incidences": list(incidences), "curves": {}}
    for label, bsdf in bsdfs.items():
        curves = []
        for inc in incidences:
            ti = math.radians(inc)
            wi = np.tile([math.sin(ti), 0.0, math.cos(ti)], (steps, 1))
            to = np.radians(theta)
            wo = np.stack([-np.sin(to), np.zeros(steps), np.cos(to)], 1)
            curves.append(brdf_fit.evaluate(bsdf, brdf_fit.Quadrature(wi, wo, np.zeros(steps)))[:, 0].tolist())
        out["curves"][label] = curves
    return out


def _fit_dict(reference: dict, model: str, quad, fixed=None):
    ref = reference_values(brdf_fit.load_bsdf(reference), quad)
    return brdf_fit.fit_model(model, ref, quad, fixed)[0]


def mapping_rows() -> list[dict]:
    """docs/fitting.md's table: Phong and Blinn exponents (and residuals) fitted to Beckmann and GGX
    mirrors (F = 1) at single incidences, beside n = 2/alpha^2 - 2."""
    rows = []
    for dist in cases.MAPPING_DISTRIBUTIONS:
        for alpha in cases.MAPPING_ALPHAS:
            for inc in cases.MAPPING_INCIDENCES:
                quad = brdf_fit.brdf_quadrature(incidence_deg=inc)
                ref = {"type": "roughconductor", "distribution": dist, "alpha": alpha}
                row = {"distribution": dist, "alpha": alpha, "incidence": inc,
                       "walter_n": cases.walter_exponent(alpha)}
                for model in ("phong", "blinn"):
                    fit = _fit_dict(ref, model, quad, {"diffuse_reflectance": "0"})
                    row[model] = {"exponent": fit.params["exponent"], "stderr": fit.stderr["exponent"],
                                  "specular_reflectance": fit.params["specular_reflectance"],
                                  "residual": fit.residual, "seconds": fit.seconds}
                rows.append(row)
    return rows


def plastic_rows(tolerance: float = 0.01) -> list[dict]:
    """Mitsuba's plastics (:data:`cases.PLASTICS`) fitted by the three models over both hemispheres."""
    rows = []
    for name, ref in cases.PLASTICS.items():
        result, _ = fit_reference(brdf_fit.load_bsdf(ref), list(cases.MODEL_ORDER), {}, tolerance)
        rows.append({"name": name, **result})
    return rows


def coverage_trials(sigma: float, trials: int, seed: int = 0) -> list[dict]:
    """The phong reference of :data:`cases.SYNTHETIC` with independent normal noise of ``sigma``
    (relative to its weighted norm) on each weighted residual, fitted by phong ``trials`` times:
    each trial's values and standard errors."""
    reference, model, truth = cases.SYNTHETIC[cases.COVERAGE["reference"]]
    quad = brdf_fit.brdf_quadrature()
    ref = reference_values(brdf_fit.load_bsdf(reference), quad)
    norm = math.sqrt(float(np.sum(quad.weight[:, None] * ref**2)))
    form = brdf_fit.forms(model, {})[0]
    start = [math.log(30.0), 0.5, 0.2]  # the plugin's defaults, not the truth
    out = []
    for t in range(trials):
        noise = np.random.default_rng([seed, t]).standard_normal(ref.shape) * sigma * norm / np.sqrt(quad.weight)[:, None]
        fit = brdf_fit.fit_form(form, ref + noise, quad, start=start)
        out.append({"params": fit.params, "stderr": fit.stderr, "residual": fit.residual})
    return out


def read_reference_image(path: Path) -> tuple[np.ndarray, np.ndarray | None, int | None]:
    """The radiance (h, w, c) of a steradian EXR (its ``radiance_stderr`` and spp too) or of a plain RGB EXR."""
    from steradian import exr

    f = exr.read(path)
    if "radiance" in f.layers:
        data = f["radiance"].data
        err = f.layers["radiance_stderr"].data if "radiance_stderr" in f.layers else None
    elif all(c in f.layers for c in "RGB"):
        data, err = np.concatenate([f[c].data for c in "RGB"], axis=-1), None
    else:
        raise FitError(f"{path}: no radiance layer (radiance.R/G/B or .Y) and no R, G, B channels; layers: "
                       f"{', '.join(f.layers)}")
    data = np.asarray(data, np.float64)
    if not np.all(np.isfinite(data)) or (err is not None and not np.all(np.isfinite(err))):
        raise FitError(f"{path}: the reference image has NaN or infinite pixels")
    spp = f.header.get("spp")
    return data, None if err is None else np.asarray(err, np.float64), spp if isinstance(spp, int) and spp > 0 else None


def reference_passes(path: Path) -> int | None:
    """The passes a steradian EXR's stderr comes from (its header), None if it does not say."""
    from steradian import exr

    passes = exr.read(path).header.get("passes")
    return passes if isinstance(passes, int) and passes > 1 else None


#: The plugin class names (``str(bsdf)``'s head) of the candidate models.
_CLASSES = {"Phong": "phong", "Blinn": "blinn", "CookTorrance": "cooktorrance"}
#: Passes of the target rendered without a reference image (``--space image`` alone): independent
#: seeds, their spread the target's standard error (n - 1 = 7 degrees of freedom).
TARGET_PASSES = 8
_CHOICE = re.compile(r"\b(distribution|masking|fresnel) = (\w+)")


def scene_model(bsdf) -> tuple[str | None, dict[str, str]]:
    """The candidate model ``bsdf`` is an instance of (None: another plugin) and its discrete choices
    (cooktorrance: read from the plugin's own description)."""
    head = str(bsdf).split("[", 1)[0].strip()
    model = _CLASSES.get(head)
    return model, (dict(_CHOICE.findall(str(bsdf))) if model == "cooktorrance" else {})


def _scalar(params, name: str):
    key = f"{name}.value" if f"{name}.value" in params.keys() else name
    if key not in params.keys():
        return None
    v = np.array(params[key], np.float64).ravel()
    return float(v[0]) if v.size == 1 else [float(x) for x in v]


def _image_candidate(bsdf, model: str, own: tuple, discrete: dict, continuous: dict, brdf_start) -> tuple:
    """The candidate BSDF that replaces ``bsdf`` in the scene: ``bsdf`` itself when it is of ``model``
    (the scene as written is the start; a discrete ``--fix`` that differs from it starts from the
    BRDF-space fit instead), else the candidate fitted in BRDF space to ``bsdf`` (``brdf_start(model)``);
    ``continuous`` ``--fix`` values set on it. Returns (candidate, its discrete choices, the start's name)."""
    import mitsuba as mi

    if own[0] == model and all(own[1].get(k) == v for k, v in discrete.items()):
        cand, choices, start = bsdf, dict(own[1]), "the scene's BSDF as written"
    else:
        fit = brdf_start(model)
        d = plugin_dict(fit)
        cand = brdf_fit.load_bsdf({**d, "id": bsdf.id()})
        choices, start = dict(fit.form.choices), "its BRDF-space fit to the scene's BSDF"
    params = mi.traverse(cand)
    for k, v in continuous.items():
        key = f"{k}.value" if f"{k}.value" in params.keys() else k
        if key not in params.keys():
            raise FitError(f"--fix {k}={v:g}: the {model} candidate has no parameter {k!r} to hold in image space")
        params[key] = mi.Float(v) if np.array(params[key]).size == 1 else mi.Color3f(v)
    params.update()
    return cand, choices, start


_IMAGE_PARAMS = ("exponent", "alpha", "f0", "eta", "k", "diffuse_reflectance", "specular_reflectance")


def _image_xml(model: str, choices: dict, params: dict, cand) -> str:
    """The fitted candidate as XML: its choices, the fitted values, the others as the candidate holds them."""
    import mitsuba as mi

    values = dict(choices)
    p = mi.traverse(cand)
    for name in _IMAGE_PARAMS:
        v = params.get(name, _scalar(p, name))
        if v is not None:
            values[name] = v
    if values.get("fresnel") == "dielectric" and "eta" in values:
        values["int_ior"], values["ext_ior"] = values.pop("eta"), 1.0
    body = "".join(f"\n    {brdf_fit.xml_value(k, v)}" for k, v in values.items())
    return f'<bsdf type="{model}">{body}\n</bsdf>'


def fit_in_image(scene, bsdf, reference: Path | None, models: list[str], fixed: dict[str, str], spp: int, seed: int,
                 tolerance: float) -> tuple[dict, dict]:
    """``steradian fit --space image``: each candidate model replaces ``bsdf`` in ``scene`` in place
    (on every shape that has it; :func:`_image_candidate` says where it starts) and is fitted to the
    target by :func:`steradian.image_fit.fit_image`: the reference image, or without one the scene
    rendered with ``bsdf`` itself (:func:`steradian.image_fit.render_target`, :data:`TARGET_PASSES`
    passes of ``spp`` at seeds after the fit's). Returns the JSON result and the images of the page
    (``target``, ``stderr``, one fitted render per model)."""
    import mitsuba as mi

    from steradian import image_fit

    for m in models:
        if m not in brdf_fit.MODELS:
            raise FitError(f"--model {m}: allowed {', '.join(brdf_fit.MODELS)}")
    per_model = {m: brdf_fit.parse_fixed(m, f) for m, f in _per_model_fixed(models, fixed).items()}
    for m, (discrete, _) in per_model.items():
        brdf_fit.forms(m, discrete)  # a discrete value not allowed: one line
    film = scene.sensors()[0].film().size() if scene.sensors() else None
    if film is None:
        raise FitError("--space image: the scene has no <sensor> to render")
    if reference is not None:
        target, stderr, ref_spp = read_reference_image(reference)
        if (target.shape[1], target.shape[0]) != (int(film[0]), int(film[1])):
            raise FitError(f"{reference}: {target.shape[1]}x{target.shape[0]} pixels, the scene's film is "
                           f"{int(film[0])}x{int(film[1])}")
        if target.shape[2] == 1:  # a mono (grey) reference against the RGB render: R = G = B
            target = np.repeat(target, 3, axis=2)
            stderr = None if stderr is None else np.repeat(stderr, 3, axis=2)
    else:
        target, stderr, ref_spp = image_fit.render_target(scene, spp, TARGET_PASSES, seed + 2)
    own = scene_model(bsdf)
    quad = brdf_fit.brdf_quadrature(anisotropic=brdf_fit.is_anisotropic(bsdf))
    ref_values = reference_values(bsdf, quad)  # before any candidate moves the scene's BSDF
    original = {n: _scalar(mi.traverse(bsdf), n) for n in _IMAGE_PARAMS}

    def brdf_start(model):
        return brdf_fit.fit_model(model, ref_values, quad, _per_model_fixed(models, fixed)[model])[0]

    shapes = [s for s in scene.shapes() if s.bsdf() is not None and s.bsdf().id() == bsdf.id()]
    passes = TARGET_PASSES if reference is None else reference_passes(reference)
    out, images = [], {"target": target, "stderr": stderr, "dof": None if passes is None else passes - 1}
    for m in models:
        discrete, continuous = per_model[m]
        cand, choices, start = _image_candidate(bsdf, m, own, discrete, continuous, brdf_start)
        for s in shapes:
            s.set_bsdf(cand)
        try:
            fit = image_fit.fit_image(scene, cand, target, stderr, spp, seed, tolerance=tolerance,
                                      reference_spp=ref_spp, held=tuple(continuous))
            xml = _image_xml(m, choices, fit["params"], cand)
            cost = brdf_fit.render_cost(cand)
        finally:
            for s in shapes:
                s.set_bsdf(bsdf)
            _restore(bsdf, original)
        images[m] = fit.pop("image")
        entry = {"model": m, "start": start, "choices": choices, "held": continuous, **fit, "xml": xml,
                 "converged": True}
        entry["render_cost"] = cost
        out.append(entry)
    reference_info = {"bsdf": bsdf.id(), "class": bsdf.class_name(),
                      "image": str(reference) if reference is not None else None,
                      "target": ("the reference image" if reference is not None else
                                 f"the scene rendered with its BSDF '{bsdf.id()}' (prb, {TARGET_PASSES} passes x "
                                 f"{spp} spp)"),
                      "stderr_weights": stderr is not None, "notes": []}
    result = {"reference": reference_info, "space": "image", "tolerance": tolerance, "fits": out,
              "simplest": judge.simplest(out, list(models))}
    return result, images


def _restore(bsdf, original: dict) -> None:
    """The scene's BSDF back at the values it was loaded with (a candidate of its own model moved them)."""
    import mitsuba as mi

    params = mi.traverse(bsdf)
    for name, v in original.items():
        key = f"{name}.value" if f"{name}.value" in params.keys() else name
        if v is not None and key in params.keys():
            params[key] = mi.Float(v) if not isinstance(v, list) else mi.Color3f(*v)
    params.update()


def find_emitter(scene, emitter_id: str, where: str):
    """The emitter with id ``emitter_id`` (point-like, with an axis); one-line errors otherwise."""
    import mitsuba as mi

    found = [e for e in scene.emitters() if e.id() == emitter_id]
    if not found:
        ids = sorted(e.id() for e in scene.emitters() if e.id())
        raise FitError(f"{where}: --emitter {emitter_id}: no emitter with this id (emitter ids: "
                       f"{', '.join(ids) or 'none'})")
    e = found[0]
    if not int(e.flags()) & int(mi.EmitterFlags.DeltaPosition):
        raise FitError(f"{where}: --emitter {emitter_id}: a {e.class_name()} is not a point-like luminaire (its "
                       "intensity is fitted from one position: photometric, warnspot, spot, point)")
    return e


#: The parameters ``--fix`` may hold in an intensity fit, with their allowed ranges.
SPOT_FIXABLE = {"exponent": (0.0, 1e5), "cutoff_angle": (0.0, 90.0)}


def fit_emitter(scene, emitter_id: str, fixed: dict[str, str], where: str) -> dict:
    """``steradian fit --emitter ID``: Warn's spot fitted to the emitter's radiant intensity
    (:mod:`steradian.spot_fit`); the JSON result."""
    from steradian import spot_fit

    emitter = find_emitter(scene, emitter_id, where)
    held = {}
    for k, v in fixed.items():
        if k not in SPOT_FIXABLE:
            raise FitError(f"--fix {k}={v}: the warnspot fit has no parameter {k!r} to hold (allowed: "
                           f"{', '.join(SPOT_FIXABLE)})")
        try:
            held[k] = float(v)
        except ValueError:
            raise FitError(f"--fix {k}={v}: not a number") from None
        lo, hi = SPOT_FIXABLE[k]
        inside = lo < held[k] <= hi if k == "cutoff_angle" else lo <= held[k] <= hi  # NaN is inside neither
        if not (math.isfinite(held[k]) and inside):
            raise FitError(f"--fix {k}={v}: allowed range {'(' if k == 'cutoff_angle' else '['}{lo:g}, {hi:g}]")
    grid = spot_fit.intensity_grid()
    ref = spot_fit.emitter_intensity(emitter, grid)
    fit = spot_fit.fit_warn(ref, grid, held)
    p = fit.params
    xml = (f'<emitter type="warnspot">\n    <float name="intensity" value="{p["intensity"]:.6g}"/>\n'
           f'    <float name="exponent" value="{p["exponent"]:.6g}"/>\n'
           f'    <float name="cutoff_angle" value="{p["cutoff_angle"]:.6g}"/>\n'
           "    <!-- the luminaire's own to_world: the spot's axis is its gamma = 0 -->\n</emitter>")
    entry = {"model": "warnspot", "params": p, "stderr": fit.stderr, "float32_bound": fit.float32_bound,
             "held": held, "residual": fit.residual, "symmetric_floor": fit.symmetric_floor,
             "seconds": fit.seconds, "evaluations": fit.evaluations, "converged": fit.converged, "xml": xml}
    reference = {"emitter": emitter.id(), "class": str(emitter).split("[", 1)[0].strip() or emitter.class_name(),
                 "grid": f"{spot_fit.GAMMA_STEPS} gamma x {spot_fit.C_STEPS} C steps",
                 "units": "intensity in W sr^-1 (the photometric emitter's candela = 683 x W sr^-1)"}
    return {"reference": reference, "space": "intensity", "fits": [entry]}
