"""Fitting a BSDF's parameters in the scene itself by differentiable rendering (``steradian fit
--space image``): the scene's BSDF, as written, is the starting point; its continuous parameters are
moved until the rendered image matches a reference image.

Method: Gauss-Newton with Levenberg-Marquardt damping (Levenberg 1944; Marquardt 1963) on the
weighted pixel residuals r = (I(x) - I_ref) / sigma, the Jacobian dI/dx from Mitsuba's forward-mode
AD of the ``prb`` integrator (one forward-mode render per parameter, ``mi.render(..., seed_grad)``),
every render with the same seed (common random numbers: the objective is a smooth function of x).
Scales (``exponent``, ``alpha``) move in log. The pixels are weighted equally: a reference's
per-pixel ``radiance_stderr`` from a few passes is itself noisy (3 degrees of freedom at 4 passes)
and would weight pixels by chance; it sets the noise level of the verdict instead.

Uncertainty: the pixel noise is far from uniform (a highlight's pixels carry most of it, and most of
the information on the exponent), so the covariance is the sandwich form
(J^T J)^-1 J^T diag(v) J (J^T J)^-1 (White 1980, heteroscedasticity-consistent) with v the
per-pixel variance of the residual: sigma_ref^2 (1 + spp_ref / spp) from the reference's stderr
layer (the model image's own Monte Carlo noise, rendered at ``spp`` with one seed, counted with the
reference's), or the squared residual itself without a stderr layer (HC0).
Verdict: a perfect model leaves residuals whose summed square is about
sum(sigma_ref^2) (1 + spp_ref / spp) (the model image's variance scales as 1/spp); the fit
"suffices" when that ratio is below 1 + 3.1 sqrt(2 / m) over the m pixel channels with
sigma_ref > 0 (the 0.1 % normal bound of a chi-square of m degrees of freedom, approximate for
unequal pixel variances), or its relative residual is within the tolerance.

Public API: :func:`fit_image`, :func:`render_target` (the target without a reference image),
:func:`differentiable_names`, :class:`ImageFitError`.
"""

from __future__ import annotations

import math
import time

import numpy as np

from .errors import SteradianError

__all__ = ["ImageFitError", "differentiable_names", "fit_image", "render_target"]

_LOG = ("exponent", "alpha")
_BOUNDS = {"exponent": (1e-2, 1e6), "alpha": (1e-3, 2.0), "diffuse_reflectance": (0.0, 1.0),
           "specular_reflectance": (0.0, 1.0)}
_CHI2_SIGMAS = 3.1  # one-sided normal quantile of 1e-3


class ImageFitError(SteradianError):
    """Bad input to an image-space fit."""


def differentiable_names(params) -> list[str]:
    """The scalar parameters (of ``mi.traverse(bsdf)``) that an image-space fit moves (those in ``_BOUNDS``)."""
    out = []
    for name in _BOUNDS:
        for key in (f"{name}.value", name):
            if key in params.keys() and np.array(params[key]).size == 1:
                out.append(name)
                break
    return out


def _key(params, name: str) -> str:
    return f"{name}.value" if f"{name}.value" in params.keys() else name


def _to_x(name, v):
    return math.log(v) if name in _LOG else v


def _from_x(name, x):
    return math.exp(x) if name in _LOG else x


class _Renderer:
    def __init__(self, scene, bsdf, names, spp, seed, max_depth):
        import mitsuba as mi

        self.scene, self.names, self.spp, self.seed = scene, names, spp, seed
        self.params = mi.traverse(bsdf)
        self.keys = [_key(self.params, n) for n in names]
        self.integrator = mi.load_dict({"type": "prb", "max_depth": max_depth})

    def _set(self, x):
        import mitsuba as mi

        for k, n, v in zip(self.keys, self.names, x):
            self.params[k] = mi.Float(_from_x(n, float(v)))

    def render(self, x, jacobian: bool):
        """The image (h, w, c) at x and, if asked, dI/dx (h, w, c, p) by forward-mode AD."""
        import drjit as dr
        import mitsuba as mi

        self._set(x)
        self.params.update()
        if not jacobian:
            return np.array(mi.render(self.scene, self.params, integrator=self.integrator, spp=self.spp,
                                      seed=self.seed), np.float64), None
        cols, img = [], None
        for j, k in enumerate(self.keys):
            self._set(x)
            dr.enable_grad(self.params[k])
            self.params.update()
            out = mi.render(self.scene, self.params, integrator=self.integrator, spp=self.spp, seed=self.seed,
                            seed_grad=self.seed + 1)
            dr.forward(self.params[k])
            scale = _from_x(self.names[j], float(x[j])) if self.names[j] in _LOG else 1.0  # d/d log v = v d/dv
            cols.append(np.array(dr.grad(out), np.float64) * scale)
            img = np.array(out, np.float64)
            dr.disable_grad(self.params[k])
        return img, np.stack(cols, axis=-1)


def fit_image(scene, bsdf, target: np.ndarray, stderr: np.ndarray | None, spp: int, seed: int = 0,
              max_depth: int = 8, iterations: int = 20, tolerance: float = 0.01, reference_spp: int | None = None,
              held: tuple[str, ...] = ()) -> dict:
    """Fit the continuous parameters of ``bsdf`` (a BSDF of ``scene``) (loaded in an AD variant) so that
    the ``prb`` image matches ``target`` (h, w, c); ``held``: parameters left at their value (``--fix``).
    Returns params, stderr, residual, noise, suffices, iterations, seconds, the loss curve (reduced
    chi-square per iteration) and ``image``, the fitted render (h, w, c; not JSON: for the residual maps)."""
    import mitsuba as mi

    t0 = time.perf_counter()
    params = mi.traverse(bsdf)
    names = [n for n in differentiable_names(params) if n not in held]
    if not names:
        raise ImageFitError(f"--bsdf {bsdf.id()}: no differentiable parameter the image fit moves "
                            f"({', '.join(n for n in _BOUNDS if n not in held)}) in this BSDF (phong, blinn, "
                            "cooktorrance have them)")
    rend = _Renderer(scene, bsdf, names, spp, seed, max_depth)
    x = np.array([_to_x(n, float(np.array(params[k]).ravel()[0])) for n, k in zip(names, rend.keys)])
    lo = np.array([_to_x(n, _BOUNDS[n][0]) for n in names])
    hi = np.array([_to_x(n, _BOUNDS[n][1]) for n in names])
    w = np.ones_like(target)
    img, jac = rend.render(x, True)
    if img.shape != target.shape:
        raise ImageFitError(f"--reference: {target.shape[1]}x{target.shape[0]}x{target.shape[2]} pixels "
                            f"and channels, the scene's film renders {img.shape[1]}x{img.shape[0]}x{img.shape[2]}")
    cost = float(np.sum(((img - target) * w) ** 2))
    curve, lam, done = [cost], 1e-3, 0
    for done in range(1, iterations + 1):
        r = ((img - target) * w).ravel()
        jm = (jac * w[..., None]).reshape(-1, len(names))
        jtj = jm.T @ jm
        step = np.linalg.solve(jtj + lam * np.diag(np.diag(jtj) + 1e-30), -jm.T @ r)
        x_new = np.clip(x + step, lo, hi)
        img_new, _ = rend.render(x_new, False)
        cost_new = float(np.sum(((img_new - target) * w) ** 2))
        if cost_new < cost:
            rel = (cost - cost_new) / cost
            x, cost, lam = x_new, cost_new, lam / 3
            img, jac = rend.render(x, True)
            curve.append(cost)
            if rel < 1e-5:
                break
        else:
            lam *= 10
            if lam > 1e8:
                break
    ratio = (reference_spp or spp) / spp
    return _summary(x, names, img, target, w, jac, curve, done, time.perf_counter() - t0, tolerance, stderr, ratio)


def _summary(x, names, img, target, w, jac, curve, iterations, seconds, tolerance, stderr, ratio) -> dict:
    r = ((img - target) * w).ravel()
    jm = (jac * w[..., None]).reshape(-1, len(names))
    m, p = jm.shape
    v = (stderr**2 * (1 + ratio)).ravel() if stderr is not None else r**2
    try:
        bread = np.linalg.inv(jm.T @ jm)
        cov = bread @ (jm.T * v) @ jm @ bread
        se = np.sqrt(np.maximum(np.diag(cov), 0))
    except np.linalg.LinAlgError:
        se = np.full(p, np.nan)
    values = {n: _from_x(n, float(v)) for n, v in zip(names, x)}
    errs = {n: (None if not np.isfinite(e) else float(e * values[n] if n in _LOG else e)) for n, e in zip(names, se)}
    norm = float(np.sqrt(np.sum(target**2)))
    residual = float(np.sqrt(np.sum((img - target) ** 2))) / norm
    noise = float(np.sqrt(np.sum(stderr**2))) / norm if stderr is not None else 0.0
    noisy = int(np.count_nonzero(stderr > 0)) if stderr is not None else 0
    chi2 = float(np.sum((img - target) ** 2) / (np.sum(stderr**2) * (1 + ratio))) if noisy else float("nan")
    bound = 1 + _CHI2_SIGMAS * math.sqrt(2 / max(noisy, 1))
    suffices = bool(residual <= tolerance or (math.isfinite(chi2) and chi2 <= bound))
    return {"params": values, "stderr": errs, "residual": residual, "noise": noise, "reduced_chi2": chi2,
            "chi2_bound": bound, "suffices": suffices, "iterations": iterations, "seconds": seconds,
            "loss_curve": [c / max(m - p, 1) for c in curve], "free": p, "spp_ratio": ratio, "image": img}


def render_target(scene, spp: int, passes: int, seed: int, max_depth: int = 8) -> tuple[np.ndarray, np.ndarray, int]:
    """The target of an image-space fit without a reference image: ``scene`` (its reference BSDF in
    place) rendered by the fit's ``prb`` integrator in ``passes`` independent passes of ``spp`` (seeds
    ``seed`` to ``seed + passes - 1``; the caller keeps them apart from the fit's own); returns the
    mean image, the standard error of the mean over the passes (n - 1 in the variance) and the total spp."""
    import mitsuba as mi

    integrator = mi.load_dict({"type": "prb", "max_depth": max_depth})
    imgs = np.stack([np.array(mi.render(scene, integrator=integrator, spp=spp, seed=seed + i), np.float64)
                     for i in range(passes)])
    return imgs.mean(0), imgs.std(0, ddof=1) / math.sqrt(passes), spp * passes
