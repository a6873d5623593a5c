"""Fitting a BSDF model to a reference BSDF in BRDF space: the stated quadrature, the evaluation of
any Mitsuba BSDF over it, the bounded least-squares fit and its Gauss-Newton uncertainties
(``steradian fit --space brdf`` and ``steradian plan --materials``).

The loss
--------
A BSDF is compared with its reference through Mitsuba's ``BSDF.eval``, which returns
g(wi, wo) = f(wi, wo) cos(theta_o) (sr^-1): the integrand of the radiance reflected towards wi
under incident radiance arriving from wo. The residual of a fit is the relative L2 norm

    r = sqrt( sum_k w_k |g_fit(k) - g_ref(k)|^2 / sum_k w_k |g_ref(k)|^2 ),

summed over the channels, with w_k the quadrature weights of dw_i dw_o over both upper hemispheres
(uniform incidence: every incident direction counts with its solid angle, as the reflected radiance
under a uniform sky does). The quadrature (:func:`brdf_quadrature`):

- wi: Gauss-Legendre in cos(theta_i) on (0, 1) (12 nodes), azimuth 0 for an isotropic reference
  (its g depends on the azimuth difference only), 8 azimuths for an anisotropic one;
- wo through the half vector h (Walter et al. 2007 [Walter2007], eq. 14: dw_o = 4 |wo . h| dw_h):
  theta_h by Gauss-Legendre on panels whose width doubles from 0.004 rad to pi/2 (so that lobes from
  alpha ~ 0.01 are resolved), phi_h by the trapezoidal rule (periodic), wo = 2 (wi . h) h - wi;
  nodes with wi . h <= 0 or wo below the horizon carry weight 0 (reflection only is fitted).

The fit
-------
Each candidate is a plugin type with its discrete choices fixed (a :class:`Form`). Its
reflectances (``diffuse_reflectance``, ``specular_reflectance``) enter linearly, one per channel
of a coloured reference; its shape parameters (exponent, alpha, Fresnel parameters) non-linearly,
log-transformed where they are scales. The model's g is assembled from the plugin's own ``eval``
(a Lambert basis with rho_d = 1, a lobe basis with rho_s = 1 at the shape parameters), so the
plugin, not a copy of its formula, is fitted. ``scipy.optimize.least_squares`` (trust-region
reflective, bounds) minimises the weighted residual vector from the best point of a coarse grid
over the first shape parameter; the Jacobian's linear columns are exact, the shape columns central
differences (step 1e-3 in the transformed parameter: the truncation error, O(step^2), and the
float32 rounding of eval divided by the step, about 1e-4 relative, are both far below the
uncertainties reported).

Uncertainties (Gauss-Newton): cov = s^2 (J^T J)^-1 with s^2 = |r|^2 / (m - p) over the m weighted
residuals and p free parameters: the standard errors a fit has when the weighted residuals are
independent with equal variance; a deterministic reference's misfit is treated the same way, so
they are zero only where the fit is exact to float32. Parameters the loss does not determine
(J^T J singular to 1e-12) get ``None``.

Public API: :func:`brdf_quadrature`, :func:`evaluate`, :data:`MODELS`, :func:`forms`,
:func:`reference_values` (grey or per channel), :func:`fit_form`, :func:`fit_model`,
:func:`suffices`, :func:`simplest` (the rule ``steradian fit`` and ``plan --materials`` share),
:class:`Fit`, :class:`Form`, :class:`Param`, :class:`FitError`, :func:`xml_fragment`,
:data:`FLOAT32_NOISE`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .errors import SteradianError
from .quadrature import gauss_legendre

__all__ = ["COST_RESOLUTION", "FLOAT32_NOISE", "Fit", "FitError", "Form", "MODELS", "Param", "Quadrature",
           "brdf_quadrature", "bsdf_notes", "evaluate", "fit_form", "fit_model", "forms", "is_anisotropic",
           "load_bsdf", "parameter_names", "parse_fixed", "plugin_dict", "reference_values", "render_cost",
           "simplest", "suffices", "xml_fragment", "xml_value"]

#: The relative noise of a reference evaluated in float32 (unit roundoff 2^-24): the residual a
#: perfect model reaches in BRDF space.
FLOAT32_NOISE = 2.0**-24
_COS_NODES = 12
_ANISO_AZIMUTHS = 8
_PHI_H = 48
_THETA_H_NODES = 6
_THETA_H_FIRST = 0.004
_FD_STEP = 1e-3
_GREY = 1e-6  # relative channel difference that still counts as grey (float32 rounding of equal inputs)
_GRID = 9


class FitError(SteradianError):
    """Bad input to a fit (unknown model or parameter, a value out of range, NaN in the reference)."""


@dataclass(frozen=True)
class Quadrature:
    """Direction pairs (wi, wo: (n, 3), local frame, normal +z) and weights of dw_i dw_o (sr^2)."""

    wi: np.ndarray
    wo: np.ndarray
    weight: np.ndarray
    _jit: dict = field(default_factory=dict, compare=False, repr=False)  # the Dr.Jit arrays, per variant

    def __len__(self) -> int:
        return len(self.weight)


def _theta_h_rule() -> tuple[np.ndarray, np.ndarray]:
    edges = [0.0]
    while edges[-1] * 2 + _THETA_H_FIRST < math.pi / 2:
        edges.append(max(_THETA_H_FIRST, edges[-1] * 2))
    edges.append(math.pi / 2)
    nodes = [gauss_legendre(_THETA_H_NODES, a, b) for a, b in zip(edges[:-1], edges[1:])]
    return np.concatenate([n[0] for n in nodes]), np.concatenate([n[1] for n in nodes])


def brdf_quadrature(anisotropic: bool = False, incidence_deg: float | None = None) -> Quadrature:
    """The quadrature of the module docstring (about 28 000 direction pairs when isotropic);
    ``incidence_deg``: one incidence only (weight 2 pi: the fit of a lobe at that angle)."""
    mu, w_mu = gauss_legendre(_COS_NODES, 0.0, 1.0)
    if incidence_deg is not None:
        mu, w_mu = np.array([math.cos(math.radians(incidence_deg))]), np.ones(1)
    azimuths = np.arange(_ANISO_AZIMUTHS) * 2 * math.pi / _ANISO_AZIMUTHS if anisotropic else np.zeros(1)
    w_phi_i = 2 * math.pi / len(azimuths)
    th, w_th = _theta_h_rule()
    ph = np.arange(_PHI_H) * 2 * math.pi / _PHI_H
    th_g, ph_g = np.meshgrid(th, ph, indexing="ij")
    w_h = (w_th[:, None] * np.sin(th_g) * (2 * math.pi / _PHI_H)).ravel()
    h = np.stack([np.sin(th_g) * np.cos(ph_g), np.sin(th_g) * np.sin(ph_g), np.cos(th_g)], -1).reshape(-1, 3)
    wis, wos, ws = [], [], []
    for m, wm in zip(mu, w_mu):
        s = math.sqrt(max(0.0, 1 - m * m))
        for a in azimuths:
            wi = np.array([s * math.cos(a), s * math.sin(a), m])
            dot = h @ wi
            wo = 2 * dot[:, None] * h - wi
            ok = (dot > 0) & (wo[:, 2] > 0)
            wis.append(np.broadcast_to(wi, wo.shape)[ok])
            wos.append(wo[ok])
            ws.append((wm * w_phi_i * w_h * 4 * dot)[ok])
    return Quadrature(np.concatenate(wis), np.concatenate(wos), np.concatenate(ws))


def evaluate(bsdf, quad: Quadrature) -> np.ndarray:
    """``bsdf.eval`` = f cos(theta_o) at every pair, (n, channels) float64, in the current JIT
    variant (one kernel launch for all pairs). Texture coordinates: the centre (0.5, 0.5)."""
    import drjit as dr
    import mitsuba as mi

    n = len(quad)
    if mi.is_spectral:
        raise FitError("BRDF-space fits run in an RGB or mono variant (spectral references: fit per channel)")
    if mi.variant() not in quad._jit:
        si = dr.zeros(mi.SurfaceInteraction3f, n)
        si.wi = mi.Vector3f(*(quad.wi[:, j].astype(np.float32) for j in range(3)))
        si.n = mi.Normal3f(0, 0, 1)
        si.sh_frame = mi.Frame3f(si.n)
        si.uv = mi.Point2f(0.5, 0.5)
        wo = mi.Vector3f(*(quad.wo[:, j].astype(np.float32) for j in range(3)))
        dr.eval(si, wo)
        quad._jit[mi.variant()] = (si, wo)
    si, wo = quad._jit[mi.variant()]
    value = bsdf.eval(mi.BSDFContext(), si, wo)
    if dr.width(value) != n:  # a literal (a delta-only BSDF's eval is 0 everywhere): one value for all pairs
        value = value + dr.zeros(type(value), n)
    out = np.array(value, np.float64)
    return out.reshape(-1, n).T if out.ndim > 1 or out.size != n else out.reshape(n, 1)


def load_bsdf(props: dict):
    """A BSDF from a ``mi.load_dict`` dictionary in the current variant (the studies' one way to build one)."""
    import mitsuba as mi

    return mi.load_dict(props)


def is_anisotropic(bsdf) -> bool:
    import mitsuba as mi

    return bool(int(bsdf.flags()) & int(mi.BSDFFlags.Anisotropic))


def bsdf_notes(bsdf) -> list[str]:
    """What BRDF space does not see of ``bsdf``: a delta component, transmission."""
    import mitsuba as mi

    flags, out = int(bsdf.flags()), []
    if flags & int(mi.BSDFFlags.DeltaReflection | mi.BSDFFlags.DeltaTransmission):
        out.append("the reference has a delta (smooth) component, which BSDF.eval does not see: only its "
                   "non-delta part is fitted")
    if flags & int(mi.BSDFFlags.Transmission):
        out.append("transmission is not fitted (reflection only)")
    return out


def reference_values(bsdf, quad: Quadrature) -> np.ndarray:
    """``eval`` over the quadrature: (n, 1) for a grey reference, (n, 3) for a coloured one; a
    one-line error for NaN or infinite values."""
    g = evaluate(bsdf, quad)
    if not np.all(np.isfinite(g)):
        raise FitError(f"the reference {bsdf.class_name()} {bsdf.id()!r} returns NaN or infinite values")
    if g.shape[1] == 1 or np.all(np.ptp(g, axis=1) <= _GREY * np.maximum(np.max(np.abs(g), axis=1), 1e-30)):
        return g[:, :1]
    return g


def suffices(residual: float, tolerance: float, noise: float = 0.0) -> bool:
    """A fit reproduces its reference when its residual is at most the tolerance or the reference's noise."""
    return bool(math.isfinite(residual) and residual <= max(tolerance, noise))


#: Render costs closer than this (relative) count as equal in "simplest": the spread of the
#: micro-run's ratios on a shared machine (:func:`render_cost`; blinn / phong measured 1.12, 1.17 and
#: 1.01 in three runs of one process, cooktorrance / phong 0.43 to 0.92, docs/fitting.md), so that a
#: tie is broken by a measured difference, not by timing noise.
COST_RESOLUTION = 0.5


def simplest(fits: list[tuple], order: list[str], resolution: float = COST_RESOLUTION) -> str | None:
    """The first model of (model, free parameters, suffices[, render cost]) tuples that suffices, ordered
    by free parameter count, then by measured render cost (ns per lane, :func:`render_cost`; costs
    within ``resolution`` of the smallest of the same count are equal), then by its place in ``order``;
    ``None`` if none does. A tuple without a cost (or ``None``) ranks after measured ones of its count."""
    ok = [f for f in fits if f[2]]
    if not ok:
        return None
    fewest = min(f[1] for f in ok)
    ok = [f for f in ok if f[1] == fewest]
    costs = [f[3] for f in ok if len(f) > 3 and f[3] is not None]
    if costs:
        cheapest = min(costs)
        ok = [f for f in ok if len(f) > 3 and f[3] is not None and f[3] <= cheapest * (1 + resolution)]
    return min(ok, key=lambda f: order.index(f[0]))[0]


#: The render-cost micro-run (:func:`render_cost`): lanes of the two timed launches and timed repeats.
COST_LANES = (1 << 18, 1 << 21)
COST_REPEATS = 3


def render_cost(bsdf, lanes: tuple[int, int] = COST_LANES, repeats: int = COST_REPEATS) -> float:
    """The render cost of ``bsdf`` in ns per lane: ``BSDF.sample`` then ``BSDF.eval`` at the sampled
    direction (what a path tracer's bounce calls), on n lanes of random incidence (a fixed
    pseudo-random set, cos(theta_i) uniform on (0, 1)), timed in process CPU time (all threads; the
    waits of a shared machine do not count) to ``dr.eval`` of the results. The cost
    per lane is the slope (t(n2) - t(n1)) / (n2 - n1) between the two lane counts (the Python tracing
    and launch overhead, the same for both, cancels), each t the fastest of ``repeats`` runs after a
    warm-up run that compiles the kernels. A measured figure of this machine and load: only ratios
    between models measured in one run mean anything."""
    import drjit as dr
    import mitsuba as mi

    def once(n):
        rng = np.random.default_rng(n)
        mu, phi = rng.random(n), rng.random(n) * 2 * math.pi
        s = np.sqrt(1 - mu * mu)
        si = dr.zeros(mi.SurfaceInteraction3f, n)
        si.wi = mi.Vector3f(*(a.astype(np.float32) for a in (s * np.cos(phi), s * np.sin(phi), mu)))
        si.n = mi.Normal3f(0, 0, 1)
        si.sh_frame = mi.Frame3f(si.n)
        si.uv = mi.Point2f(0.5, 0.5)
        u1 = mi.Float(rng.random(n).astype(np.float32))
        u2 = mi.Point2f(*(rng.random(n).astype(np.float32) for _ in range(2)))
        dr.eval(si, u1, u2)
        t0 = time.process_time()  # CPU time of the process's threads: what the work costs, not the waits of a shared machine
        bs, weight = bsdf.sample(mi.BSDFContext(), si, u1, u2)
        value = bsdf.eval(mi.BSDFContext(), si, bs.wo)
        dr.eval(bs, weight, value)
        dr.sync_thread()
        return time.process_time() - t0

    times = []
    for n in lanes:
        once(n)  # warm-up: traces and compiles the kernels
        times.append(min(once(n) for _ in range(repeats)))
    return max(times[1] - times[0], 0.0) / (lanes[1] - lanes[0]) * 1e9


@dataclass(frozen=True)
class Param:
    """A shape parameter: its plugin name, bounds, the start value, and whether it is fitted in log."""

    name: str
    lo: float
    hi: float
    start: float
    log: bool = False


@dataclass(frozen=True)
class Form:
    """A candidate with its discrete choices fixed: the plugin type, the choices (plugin names and
    values), the shape parameters and the linear reflectances (``diffuse_reflectance`` first)."""

    model: str
    choices: tuple[tuple[str, str], ...]
    shape: tuple[Param, ...]
    linear: tuple[str, ...]

    @property
    def label(self) -> str:
        return self.model + "".join(f" {k}={v}" for k, v in self.choices)


_EXPONENT = Param("exponent", 0.01, 1e6, 30.0, log=True)
_ALPHA = {"beckmann": 2.0, "ggx": 2.0, "blinn": 1.0}  # blinn: n = 2/alpha^2 - 2 >= 0
#: The Fresnel forms' shape parameters. Every form also fits diffuse_reflectance and the scale
#: specular_reflectance, tied so that their sum stays <= 1 (the plugin's energy bound).
_FRESNEL = {"schlick": (Param("f0", 0.0, 1.0, 0.5),),
            "conductor": (Param("eta", 0.0, 10.0, 1.0), Param("k", 0.0, 20.0, 3.0)),
            "dielectric": (Param("eta", 1.001, 4.0, 1.5),)}
_REFLECTANCES = ("diffuse_reflectance", "specular_reflectance")
#: Each model's discrete choices (searched over unless fixed), in search order.
MODELS = {"phong": {}, "blinn": {},
          "cooktorrance": {"distribution": ("beckmann", "ggx", "blinn"), "masking": ("smith", "vcavity"),
                           "fresnel": ("schlick", "conductor", "dielectric")}}


def _cook_form(distribution: str, masking: str, fresnel: str) -> Form:
    alpha = Param("alpha", 1e-3, _ALPHA[distribution], 0.2, log=True)
    return Form("cooktorrance", (("distribution", distribution), ("masking", masking), ("fresnel", fresnel)),
                (alpha, *_FRESNEL[fresnel]), _REFLECTANCES)


def parameter_names(model: str) -> dict[str, tuple]:
    """Every parameter ``--fix`` may name for ``model``: discrete choices -> their values, continuous
    parameters -> ()."""
    if model not in MODELS:
        raise FitError(f"model {model!r}: allowed {', '.join(MODELS)}")
    names = dict(MODELS[model])
    for form in forms(model, {}, stage=None):
        names.update({p.name: () for p in form.shape}, **{n: () for n in form.linear})
    return names


def forms(model: str, fixed: dict[str, str], stage: tuple[str, str] | None = ("", "")) -> list[Form]:
    """The forms searched for ``model`` given the fixed discrete choices. Cook-Torrance is searched
    in two stages: every distribution x masking with Schlick's Fresnel (``stage=("", "")``), then the
    Fresnel forms at the best pair (``stage=(distribution, masking)``); ``stage=None``: every form."""
    if model in ("phong", "blinn"):
        return [Form(model, (), (_EXPONENT,), _REFLECTANCES)]
    if model != "cooktorrance":
        raise FitError(f"model {model!r}: allowed {', '.join(MODELS)}")
    choice = {k: [fixed[k]] if k in fixed else list(v) for k, v in MODELS[model].items()}
    for k, v in choice.items():
        if v[0] not in MODELS[model][k]:
            raise FitError(f"--fix {k}={v[0]}: allowed {', '.join(MODELS[model][k])}")
    if stage is not None and stage != ("", ""):
        choice["distribution"], choice["masking"] = [stage[0]], [stage[1]]
    elif stage is not None and "fresnel" not in fixed:
        choice["fresnel"] = ["schlick"]
    return [_cook_form(d, m, f) for d in choice["distribution"] for m in choice["masking"] for f in choice["fresnel"]]


@dataclass
class Fit:
    """One fitted form: parameter values (plugin names; reflectances a float, or a list per channel),
    their standard errors (``None`` where undetermined), the relative residual, and the record."""

    form: Form
    params: dict
    stderr: dict
    residual: float
    seconds: float
    iterations: int
    evaluations: int
    loss_curve: list[float] = field(default_factory=list)
    free: int = 0
    converged: bool = True
    message: str = ""


class _Model:
    """A form's plugin instances (Lambert basis, lobe basis) and its parameter vector layout."""

    def __init__(self, form: Form, fixed: dict[str, float], quad: Quadrature, channels: int):
        import mitsuba as mi

        self.form, self.quad, self.channels = form, quad, channels
        self.fixed = fixed
        self.shape = [p for p in form.shape if p.name not in fixed]
        self.linear = [n for n in form.linear if n not in fixed]
        base = {"type": form.model, **dict(form.choices)}
        base.update({p.name: float(fixed.get(p.name, p.start)) for p in form.shape})
        if form.model == "cooktorrance" and dict(form.choices)["fresnel"] == "dielectric":
            base["int_ior"], base["ext_ior"] = base.pop("eta"), 1.0
        lobe = dict(base, diffuse_reflectance=0.0, specular_reflectance=1.0)
        self.lobe = mi.load_dict(lobe)
        self.params = mi.traverse(self.lobe)
        lambert = dict(base, diffuse_reflectance=1.0, specular_reflectance=0.0)
        self.lambert = evaluate(mi.load_dict(lambert), quad)[:, 0]
        self._cache: dict[tuple, np.ndarray] = {}

    def _key(self, name: str) -> str:
        return f"{name}.value" if f"{name}.value" in self.params.keys() else name

    def lobe_basis(self, shape: np.ndarray) -> np.ndarray:
        """The lobe's g at the shape parameters (natural units), rho_s = 1 (or the Fresnel's scale)."""
        import mitsuba as mi

        key = tuple(np.round(shape, 12))
        if key not in self._cache:
            for p, v in zip(self.shape, shape):
                self.params[self._key(p.name)] = mi.Float(float(v))
            self.params.update()
            self._cache = {key: evaluate(self.lobe, self.quad)[:, 0]}  # keep one: points are not revisited
        return self._cache[key]

    def bases(self, shape: np.ndarray) -> dict[str, np.ndarray]:
        return {"diffuse_reflectance": self.lambert, "specular_reflectance": self.lobe_basis(shape)}

    def predict(self, shape: np.ndarray, coeffs: dict[str, np.ndarray]) -> np.ndarray:
        """g (n, channels) for shape parameters and reflectances (name -> per-channel array)."""
        b = self.bases(shape)
        out = np.zeros((len(self.quad), self.channels))
        for name in self.form.linear:
            out += b[name][:, None] * coeffs[name][None, :]
        return out


def _to_x(p: Param, v: float) -> float:
    return math.log(v) if p.log else v


def _from_x(p: Param, x: float) -> float:
    return math.exp(x) if p.log else x


class _Problem:
    """The weighted residual vector of a :class:`_Model` against reference values, as scipy wants it."""

    def __init__(self, model: _Model, ref: np.ndarray, weight: np.ndarray):
        self.model = model
        self.sw = np.sqrt(weight)[:, None]
        self.norm = float(np.sqrt(np.sum(weight[:, None] * ref**2)))
        if not self.norm > 0:
            raise FitError("the reference reflects nothing over the quadrature (g = 0 everywhere)")
        self.ref = ref
        self.curve: list[float] = []
        ns, c = len(model.shape), model.channels
        self.lo = [_to_x(p, p.lo if not p.log else max(p.lo, 1e-300)) for p in model.shape] + [0.0] * (c * len(model.linear))
        # a fixed reflectance leaves the other at most 1 - it (the plugins' rho_d + rho_s <= 1)
        room = 1.0 - max((float(model.fixed[n]) for n in model.form.linear if n in model.fixed), default=0.0)
        self.hi = [_to_x(p, p.hi) for p in model.shape] + [room] * (c * len(model.linear))
        self.ns = ns
        self.tied = model.linear == ["diffuse_reflectance", "specular_reflectance"]

    def split(self, x: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Shape parameters (natural units) and reflectances per channel from the vector ``x``; tied:
        the second block is t = rho_s / (1 - rho_d), so that rho_d + rho_s <= 1 (the plugins' bound)."""
        m, c = self.model, self.model.channels
        shape = np.array([_from_x(p, v) for p, v in zip(m.shape, x[:self.ns])])
        coeffs = {n: np.full(c, float(m.fixed[n])) for n in m.form.linear if n in m.fixed}
        for i, n in enumerate(m.linear):
            coeffs[n] = np.asarray(x[self.ns + i * c: self.ns + (i + 1) * c], np.float64)
        if self.tied:
            coeffs["specular_reflectance"] = coeffs["specular_reflectance"] * (1 - coeffs["diffuse_reflectance"])
        return shape, coeffs

    def residuals(self, x: np.ndarray) -> np.ndarray:
        shape, coeffs = self.split(x)
        r = ((self.model.predict(shape, coeffs) - self.ref) * self.sw / self.norm).ravel()
        self.curve.append(float(np.sqrt(np.sum(r * r))))
        return r

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        m, c = self.model, self.model.channels
        cols = []
        for j in range(self.ns):  # central differences inside the bounds (one-sided at a bound)
            lo, hi = max(self.lo[j], x[j] - _FD_STEP), min(self.hi[j], x[j] + _FD_STEP)
            xa, xb = x.copy(), x.copy()
            xa[j], xb[j] = lo, hi
            sa, ca = self.split(xa)
            sb, cb = self.split(xb)
            d = (m.predict(sb, cb) - m.predict(sa, ca)) / (hi - lo)
            cols.append((d * self.sw / self.norm).ravel())
        shape, _ = self.split(x)
        bases = m.bases(shape)
        for i, name in enumerate(m.linear):
            for ch in range(c):
                col = np.zeros((len(m.quad), c))
                col[:, ch] = bases[name]
                if self.tied:  # d g / d rho_d = B_d - t B_s, d g / d t = (1 - rho_d) B_s
                    rho_d, t = x[self.ns + ch], x[self.ns + c + ch]
                    col[:, ch] = bases[name] - t * bases["specular_reflectance"] if i == 0 else (1 - rho_d) * bases[name]
                cols.append((col * self.sw / self.norm).ravel())
        return np.stack(cols, axis=1)

    def linear_start(self, shape: np.ndarray) -> np.ndarray:
        """The bounded linear least-squares reflectances at fixed shape parameters."""
        from scipy.optimize import lsq_linear

        m, c = self.model, self.model.channels
        if not m.linear:
            return np.zeros(0)
        b = m.bases(shape)
        a = np.stack([b[n] for n in m.linear], 1) * self.sw
        base = m.predict(shape, {n: np.zeros(c) if n in m.linear else np.full(c, float(m.fixed[n]))
                                 for n in m.form.linear})
        out = np.zeros((len(m.linear), c))
        for ch in range(c):
            out[:, ch] = lsq_linear(a, (self.ref[:, ch] - base[:, ch]) * self.sw[:, 0], bounds=(0, 1)).x
        if self.tied:
            out[1] = np.clip(out[1] / np.maximum(1 - out[0], 1e-12), 0, 1)
        return out.ravel()


def _start(prob: _Problem) -> np.ndarray:
    """The best point of a log grid over the first shape parameter (others at their start values),
    reflectances by bounded linear least squares at each grid point."""
    m = prob.model
    shape0 = np.array([p.start for p in m.shape])
    if not m.shape:
        return prob.linear_start(shape0)
    best, best_x = math.inf, None
    p0 = m.shape[0]
    lo, hi = _to_x(p0, max(p0.lo, 1e-3) if p0.log else p0.lo), _to_x(p0, p0.hi)
    for v in np.linspace(lo, hi, _GRID):
        shape = shape0.copy()
        shape[0] = _from_x(p0, v)
        x = np.concatenate([[_to_x(p, s) for p, s in zip(m.shape, shape)], prob.linear_start(shape)])
        cost = float(np.sum(prob.residuals(x) ** 2))
        if cost < best:
            best, best_x = cost, x
    return best_x


def _covariance(r: np.ndarray, jac: np.ndarray) -> np.ndarray | None:
    """Gauss-Newton covariance of the vector parameters, s^2 (J^T J)^-1 (None where undetermined)."""
    m, p = jac.shape
    s2 = float(np.sum(r * r)) / max(m - p, 1)
    jtj = jac.T @ jac
    scale = np.sqrt(np.maximum(np.diag(jtj), 1e-300))
    norm = jtj / np.outer(scale, scale)
    eig = np.linalg.eigvalsh(norm)
    if eig[0] <= 1e-12 * eig[-1]:
        return None
    return np.linalg.inv(norm) / np.outer(scale, scale) * s2


def _pack(prob: _Problem, x: np.ndarray, cov: np.ndarray | None) -> tuple[dict, dict]:
    """Natural parameter values and standard errors (delta method through log and the tie)."""
    m, c = prob.model, prob.model.channels
    var = np.full(len(x), np.nan) if cov is None else np.maximum(np.diag(cov), 0.0)
    params, stderr = dict(m.form.choices), {}
    for j, p in enumerate(m.shape):
        v = _from_x(p, x[j])
        params[p.name] = float(v)
        stderr[p.name] = None if not np.isfinite(var[j]) else float(math.sqrt(var[j]) * (v if p.log else 1.0))
    _, coeffs = prob.split(x)
    for i, name in enumerate(m.linear):
        idx = [prob.ns + i * c + ch for ch in range(c)]
        errs = [math.sqrt(var[k]) if np.isfinite(var[k]) else None for k in idx]
        if prob.tied and i == 1 and cov is not None:
            errs = []
            for ch in range(c):
                a, b = prob.ns + ch, prob.ns + c + ch  # rho_s = t (1 - rho_d)
                grad = np.zeros(len(x))
                grad[a], grad[b] = -x[b], 1 - x[a]
                errs.append(float(math.sqrt(max(grad @ cov @ grad, 0.0))))
        vals = [float(v) for v in coeffs[name]]
        params[name] = vals[0] if c == 1 else vals
        stderr[name] = errs[0] if c == 1 else errs
    for name, v in m.fixed.items():
        params[name] = v
    return params, stderr


def fit_form(form: Form, ref: np.ndarray, quad: Quadrature, fixed: dict[str, float] | None = None,
             start: np.ndarray | None = None) -> Fit:
    """Fit one form to reference values ``ref`` (n, channels) over ``quad``; ``fixed``: continuous
    parameters held at a value; ``start``: the transformed parameter vector to start from (else
    the grid of :func:`_start`)."""
    from scipy.optimize import least_squares

    if not np.all(np.isfinite(ref)):
        raise FitError("the reference has NaN or infinite values over the quadrature")
    t0 = time.perf_counter()
    model = _Model(form, dict(fixed or {}), quad, ref.shape[1])
    prob = _Problem(model, ref, quad.weight)
    x0 = np.clip(_start(prob) if start is None else np.asarray(start, np.float64), prob.lo, prob.hi)
    evals0 = len(prob.curve)
    res = least_squares(prob.residuals, x0, jac=prob.jacobian, bounds=(prob.lo, prob.hi), method="trf",
                        x_scale="jac", ftol=1e-8, xtol=1e-8, gtol=1e-8, max_nfev=200)
    params, stderr = _pack(prob, res.x, _covariance(res.fun, res.jac))
    return Fit(form, params, stderr, float(np.sqrt(np.sum(res.fun**2))), time.perf_counter() - t0, int(res.njev or 0),
               len(prob.curve), prob.curve[evals0:], len(res.x), bool(res.status > 0), str(res.message))


def _fixed_range(model: str, name: str) -> tuple[float, float]:
    if name in _REFLECTANCES:
        return 0.0, 1.0
    bounds = [(p.lo, p.hi) for f in forms(model, {}, stage=None) for p in f.shape if p.name == name]
    return min(b[0] for b in bounds), max(b[1] for b in bounds)


def parse_fixed(model: str, fixed: dict[str, str] | None) -> tuple[dict[str, str], dict[str, float]]:
    """``--fix`` values (strings) of ``model`` checked and split: discrete choices by name, continuous
    parameters as numbers within the model's range (one-line :class:`FitError` otherwise)."""
    fixed = dict(fixed or {})
    names = parameter_names(model)
    for k, v in fixed.items():
        if k not in names:
            raise FitError(f"--fix {k}={v}: model {model} has no parameter {k!r} (its parameters: "
                           f"{', '.join(names)})")
    discrete = {k: v for k, v in fixed.items() if names[k]}
    continuous = {}
    for k, v in fixed.items():
        if not names[k]:
            try:
                continuous[k] = float(v)
            except ValueError:
                raise FitError(f"--fix {k}={v}: not a number") from None
            if not math.isfinite(continuous[k]):
                raise FitError(f"--fix {k}={v}: not a finite number")
            lo, hi = _fixed_range(model, k)
            if not lo <= continuous[k] <= hi:
                raise FitError(f"--fix {k}={v}: allowed range [{lo:g}, {hi:g}] for {model}")
    if sum(continuous.get(n, 0.0) for n in _REFLECTANCES) > 1:
        raise FitError(f"--fix: diffuse_reflectance + specular_reflectance exceed 1 (the energy bound of {model})")
    return discrete, continuous


def fit_model(model: str, ref: np.ndarray, quad: Quadrature, fixed: dict[str, str] | None = None) -> tuple[Fit, list[Fit]]:
    """The best form of ``model`` (smallest residual) and every form tried. ``fixed``: ``--fix``
    values as strings (discrete choices by name, continuous parameters as numbers)."""
    discrete, continuous = parse_fixed(model, fixed)
    tried = [fit_form(f, ref, quad, continuous) for f in forms(model, discrete)]
    best = min(tried, key=lambda f: f.residual)
    if model == "cooktorrance" and "fresnel" not in discrete:
        ch = dict(best.form.choices)
        more = [f for f in forms(model, discrete, (ch["distribution"], ch["masking"])) if f != best.form]
        tried += [fit_form(f, ref, quad, continuous) for f in more]
        best = min(tried, key=lambda f: f.residual)
    return best, tried


def xml_value(name: str, value) -> str:
    if isinstance(value, str):
        return f'<string name="{name}" value="{value}"/>'
    if isinstance(value, list):
        return f'<rgb name="{name}" value="{", ".join(f"{v:.6g}" for v in value)}"/>'
    return f'<float name="{name}" value="{value:.6g}"/>'


def plugin_dict(fit) -> dict:
    """The fitted BSDF as a plugin dictionary (:func:`load_bsdf`)."""
    d = {"type": fit.form.model}
    for k, v in fit.params.items():
        d[k] = {"type": "rgb", "value": v} if isinstance(v, list) else v
    if d.get("fresnel") == "dielectric":
        d["int_ior"], d["ext_ior"] = d.pop("eta"), 1.0
    return d


def xml_fragment(fit: Fit) -> str:
    """The fitted BSDF as a Mitsuba XML element to paste into a scene."""
    params = dict(fit.params)
    if dict(fit.form.choices).get("fresnel") == "dielectric":
        params["int_ior"], params["ext_ior"] = params.pop("eta"), 1.0
    body = "".join(f"\n    {xml_value(k, v)}" for k, v in params.items())
    return f'<bsdf type="{fit.form.model}">{body}\n</bsdf>'
