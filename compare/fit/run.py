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
from pathlib import Path

import numpy as np

from steradian import brdf_fit
from steradian.brdf_fit import FitError, reference_values

from . import cases, judge

__all__ = ["FIT_VARIANT", "coverage_trials", "find_bsdf", "fit_json", "fit_reference", "load_reference", "lobes",
           "fit_in_image", "mapping_rows", "plastic_rows", "plugin_dict", "read_reference_image"]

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
    """Select :data:`FIT_VARIANT`, load the scene and return (scene, the reference BSDF)."""
    from steradian import render
    from steradian.backend import set_variant

    set_variant(FIT_VARIANT)
    scene = render.load_scene(scene_path, params)
    return scene, find_bsdf(scene, bsdf_id, str(scene_path))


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


def fit_reference(bsdf, models: list[str], fixed: dict[str, str], tolerance: float) -> tuple[dict, dict]:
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
        out.append(entry)
        objs[m] = best
    reference = {"bsdf": bsdf.id(), "class": bsdf.class_name(), "channels": int(ref.shape[1]),
                 "quadrature_pairs": len(quad), "notes": brdf_fit.bsdf_notes(bsdf)}
    result = {"reference": reference, "space": "brdf", "tolerance": tolerance, "fits": out,
              "simplest": judge.simplest(out, list(models))}
    return result, objs


def plugin_dict(fit) -> dict:
    """The fitted BSDF as a plugin dictionary (:func:`steradian.brdf_fit.load_bsdf`)."""
    d = {"type": fit.form.model}
    for k, v in fit.params.items():
        d[k] = {"type": "rgb", "value": v} if isinstance(v, list) else v
    if d.get("fresnel") == "dielectric":
        d["int_ior"], d["ext_ior"] = d.pop("eta"), 1.0
    return d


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


def fit_in_image(scene, bsdf, reference: Path, model: str, spp: int, seed: int, tolerance: float) -> dict:
    """``steradian fit --space image``: the scene's BSDF (as written, the start) fitted to the
    reference image by :func:`steradian.image_fit.fit_image`; the JSON result."""
    from steradian import image_fit

    target, stderr, ref_spp = read_reference_image(reference)
    film = scene.sensors()[0].film().size() if scene.sensors() else None
    if film is None:
        raise FitError("--space image: the scene has no <sensor> to render")
    if (target.shape[1], target.shape[0]) != (int(film[0]), int(film[1])):
        raise FitError(f"{reference}: {target.shape[1]}x{target.shape[0]} pixels, the scene's film is "
                       f"{int(film[0])}x{int(film[1])}")
    if target.shape[2] == 1:  # a mono (grey) reference against the RGB render: R = G = B
        target = np.repeat(target, 3, axis=2)
        stderr = None if stderr is None else np.repeat(stderr, 3, axis=2)
    fit = image_fit.fit_image(scene, bsdf, target, stderr, spp, seed, tolerance=tolerance, reference_spp=ref_spp)
    entry = {"model": model, **fit, "xml": ""}
    entry["xml"] = f'<bsdf type="{model}">' + "".join(
        f'\n    <float name="{k}" value="{v:.6g}"/>' for k, v in fit["params"].items()) + "\n</bsdf>"
    reference_info = {"bsdf": bsdf.id(), "class": bsdf.class_name(), "image": str(reference),
                      "stderr_weights": stderr is not None, "notes": []}
    return {"reference": reference_info, "space": "image", "tolerance": tolerance, "fits": [entry],
            "simplest": model if entry["suffices"] else None}
