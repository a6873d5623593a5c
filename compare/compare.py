"""Comparing a render against a reference render, or against an analytic case.

``steradian compare A.exr B.exr -o DIR`` compares layer by layer (the primary
layer by default): B is the reference. Per pixel, the values are first
averaged over channels (the radiometric colour channels of a grey validation
scene carry the same quantity; for colour scenes this compares their mean).

Statistics
----------
- pixels compared: inside the mask (an analytic check's window), finite in
  both images (NaN or infinite pixels are counted and reported, never
  averaged in), and not zero in both (black sky is no evidence of agreement:
  it would pull the mean relative error towards 0). Pixels not compared are
  grey in the maps;
- relative error e = |A - B| / |B| per pixel, where |B| is floored at
  1e-6 times the mean |B| so that black reference pixels do not divide by
  zero (they show as large errors instead);
- RMSE = sqrt(mean (A - B)^2) in the layer's units, relative RMSE = RMSE /
  mean |B|, mean and max of e;
- when both files carry ``<layer>_stderr``: z = (A - B) / sqrt(sA^2 + sB^2 +
  (f B)^2) per pixel (f the float32 floor of :mod:`steradian.compare.stats`),
  with the fraction of |z| > 1.96 and the mean and spread of z, each beside
  its expectation under the distribution the bound uses (Student t with nu
  degrees of freedom: spread sqrt(nu / (nu - 2)) for nu > 2, tail
  2 P(t_nu > 1.96) from SciPy; the normal's 1 and 0.05 without dof). Two tests at alpha/2 each
  (alpha = 0.01): max |z| against the Sidak bound for that many pixels
  (Student t with min(K_A, K_B) - 1 degrees of freedom when the headers give
  the passes), which catches a local error, and the pooled z of the summed
  difference, sum(A - B) / sqrt(sum sigma^2), against the normal bound, which
  catches a global bias hidden in per-pixel noise. The renders are
  consistent when both pass.
- ``--analytic CASE``: B is the analytic value of one check of a ``pixels``
  validation case, per pixel of that check's window (pixels outside it are
  not compared), with no standard error: uniform for most checks; for a
  sphere seen at varying incidence (the white-furnace lobes) each pixel's own
  mean (:func:`steradian.compare.validation.pixel_analytic`). The render must
  have the case's resolution; its scene parameters are not in the EXR header
  and cannot be checked.

A plain EXR written by another tool (channels R, G, B without steradian's
header) is read as one radiance-like layer of three channels whose units are
unknown; the report says so.

Outputs in DIR: ``index.html`` (self-contained), ``report.md``,
``relerr.png`` (the false-colour relative-error map with its scale),
``zmap.png`` where there is a z-test, and ``comparison.json``.

Public API: :func:`compare_arrays`, :func:`compare_files`,
:func:`compare_to_case`, :func:`write_comparison`, :class:`Comparison`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from steradian.errors import SteradianError

from . import stats

__all__ = ["CompareError", "Comparison", "compare_arrays", "compare_files", "compare_to_case",
           "expected_z_spread", "write_comparison"]


class CompareError(SteradianError):
    """The two inputs cannot be compared (missing layer, different sizes)."""


@dataclass
class Comparison:
    """The result of comparing A against the reference B (arrays are (H, W), channel means)."""

    a: np.ndarray
    b: np.ndarray
    rel_error: np.ndarray
    mask: np.ndarray
    rmse: float
    rel_rmse: float
    mean_rel_error: float
    max_rel_error: float
    units: str
    layer: str
    z: np.ndarray | None = None
    z_summary: dict = field(default_factory=dict)
    labels: tuple[str, str] = ("A", "B")
    colour: tuple[np.ndarray, np.ndarray] | None = None  # the (H, W, C) inputs, for the previews
    excluded: dict = field(default_factory=dict)  # why pixels were left out: {"not finite in A": n, ...}
    notes: list[str] = field(default_factory=list)

    @property
    def consistent(self) -> bool | None:
        """None without a z-test; else whether max |z| is within the Sidak bound."""
        return self.z_summary.get("consistent") if self.z is not None else None

    def summary(self) -> dict:
        d = {"layer": self.layer, "units": self.units, "pixels": int(self.mask.sum()), "rmse": self.rmse,
             "rel_rmse": self.rel_rmse, "mean_rel_error": self.mean_rel_error, "max_rel_error": self.max_rel_error,
             "A": self.labels[0], "B": self.labels[1], "excluded_pixels": dict(self.excluded)}
        if self.notes:
            d["notes"] = list(self.notes)
        if self.z is not None:
            d["z_test"] = {k: _json_num(v) for k, v in self.z_summary.items()}
        return {k: _json_num(v) for k, v in d.items()}


def _json_num(v):
    """JSON has no inf or nan: those become strings."""
    return v if not isinstance(v, float) or math.isfinite(v) else str(v)


def _channel_mean(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, np.float64)
    return x.mean(axis=2) if x.ndim == 3 else x


def expected_z_spread(dof: float | None) -> tuple[float, float]:
    """(std, P(|z| > 1.96)) of the distribution the bound uses: Student t with ``dof`` (None: the normal).

    Student t with nu degrees of freedom has variance nu / (nu - 2) for nu > 2 (infinite for nu <= 2);
    the two-sided tail is 2 P(t_nu > 1.96) (SciPy's t survival function).
    """
    from scipy import stats as sps

    if dof is None:
        return 1.0, float(2 * sps.norm.sf(1.96))
    return (math.sqrt(dof / (dof - 2)) if dof > 2 else math.inf), float(2 * sps.t.sf(1.96, dof))


def _compared_pixels(A: np.ndarray, B: np.ndarray, mask) -> tuple[np.ndarray, dict]:
    """The pixels to compare and how many were left out, and why (see the module docstring)."""
    m = np.ones(A.shape, bool) if mask is None else np.asarray(mask, bool)
    bad_a, bad_b = m & ~np.isfinite(A), m & ~np.isfinite(B)
    both_zero = m & (A == 0) & (B == 0)
    excluded = {k: int(v.sum()) for k, v in (("not finite in A", bad_a), ("not finite in B", bad_b),
                                             ("zero in both", both_zero)) if v.any()}
    m = m & ~bad_a & ~bad_b & ~both_zero
    if not m.any():
        why = ", ".join(f"{n} {k}" for k, n in excluded.items()) or "an empty mask"
        raise CompareError(f"no pixels to compare ({why})")
    return m, excluded


def compare_arrays(a, b, sa=None, sb=None, mask=None, units: str = "", layer: str = "radiance",
                   dof: float | None = None, alpha: float = stats.DEFAULT_ALPHA,
                   labels: tuple[str, str] = ("A", "B"), reliable=None) -> Comparison:
    """Compare (H, W[, C]) arrays; ``sa``/``sb`` standard errors (None: no z-test unless one is given).
    ``reliable``: (H, W[, 1]) flags (``<layer>_stderr_reliable``, :mod:`steradian.reliability`): the
    per-pixel z-test judges only the pixels whose error bars passed the heavy-tail check."""
    A, B = _channel_mean(a), _channel_mean(b)
    if A.shape != B.shape:
        raise CompareError(f"cannot compare a {A.shape[1]} x {A.shape[0]} image with a {B.shape[1]} x {B.shape[0]} one")
    m, excluded = _compared_pixels(A, B, mask)
    scale = float(np.mean(np.abs(B[m])))
    denom = np.maximum(np.abs(B), 1e-6 * scale if scale > 0 else 1e-30)
    with np.errstate(invalid="ignore"):
        rel = np.where(m, np.abs(A - B) / denom, np.nan)
    diff = (A - B)[m]
    rmse = float(np.sqrt(np.mean(diff * diff)))
    comp = Comparison(A, B, rel, m, rmse, rmse / scale if scale > 0 else math.inf, float(np.nanmean(rel)),
                      float(np.nanmax(rel)), units, layer, labels=labels, excluded=excluded)
    if np.ndim(a) == 3 and np.ndim(b) == 3:
        comp.colour = (np.asarray(a, np.float64), np.asarray(b, np.float64))
    if sa is not None or sb is not None:
        SA = _channel_mean(sa) if sa is not None else np.zeros_like(A)
        SB = _channel_mean(sb) if sb is not None else np.zeros_like(B)
        zm = m if reliable is None else m & (_channel_mean(reliable) > 0.5)
        comp.z, comp.z_summary = _z_test(A, B, SA, SB, zm, dof, alpha)
        comp.z_summary["unreliable_pixels"] = int(np.sum(m & ~zm))
    return comp


def _z_test(A, B, SA, SB, m, dof, alpha) -> tuple[np.ndarray, dict]:
    """Per-pixel z and its summary (the two tests of the module docstring)."""
    sigma = np.sqrt(SA * SA + SB * SB + (stats.FLOAT32_FLOOR * B) ** 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(sigma > 0, (A - B) / sigma, np.where(A == B, 0.0, np.inf))
    z = np.where(m, z, np.nan)
    zm = z[m]
    n = int(m.sum())
    finite = zm[np.isfinite(zm)]
    # Two tests at alpha/2 each: no single pixel beyond the Sidak bound (a local
    # error), and the pooled z of the summed difference, sum(A - B) /
    # sqrt(sum sigma^2), near 0 (a global bias hidden in per-pixel noise; pixels
    # are independent, and pooling the variances avoids the negative bias that
    # the mean of per-pixel z has when pass estimates are skewed).
    bound = stats.z_bound(n, alpha / 2, dof)
    var_sum = float(np.sum(sigma[m] ** 2))
    pooled = float(np.sum((A - B)[m]) / math.sqrt(var_sum)) if var_sum > 0 else 0.0
    pooled_bound = stats.normal_ppf(1 - alpha / 4)
    std_expected, tail_expected = expected_z_spread(dof)
    max_abs = float(np.max(np.abs(zm)))
    return z, {
        "pixels": n, "alpha": alpha, "dof": dof, "sidak_bound": bound,
        "max_abs_z": max_abs,
        "mean_z": float(finite.mean()) if finite.size else math.nan,
        "std_z": float(finite.std(ddof=1)) if finite.size > 1 else math.nan,
        "std_z_expected": std_expected,
        "pooled_z": pooled, "pooled_z_bound": pooled_bound,
        "frac_abs_z_gt_1.96": float(np.mean(np.abs(zm) > 1.96)),
        "frac_abs_z_gt_1.96_expected": tail_expected,
        "pixels_beyond_bound": int(np.sum(np.abs(zm) > bound)),
        "consistent": bool(max_abs <= bound and abs(pooled) <= pooled_bound),
    }


def _pick_layer(fa, fb, layer: str | None) -> str:
    if layer:
        for f, name in ((fa, "A"), (fb, "B")):
            if layer not in f.layers:
                raise CompareError(f"{name} has no layer {layer!r} (layers: {', '.join(f.layers)})")
        return layer
    for name in fa.layers:
        if not name.endswith(("_stderr", RELIABLE_SUFFIX)) and name in fb.layers:
            return name
    raise CompareError(f"no common layer: A has {', '.join(fa.layers)}; B has {', '.join(fb.layers)}")


def _dof(header_a: dict, header_b: dict | None) -> float | None:
    ks = [h.get("passes") for h in (header_a, header_b) if h is not None]
    ks = [int(k) for k in ks if isinstance(k, (int, float))]
    return (min(ks) - 1) if ks and min(ks) >= 2 else None


#: The channels of a plain colour EXR (no ``<layer>.`` prefix), read as one layer.
_PLAIN_COLOUR = ("R", "G", "B")


def _read(path, notes: list[str]):
    """:func:`steradian.exr.read`, with a plain R, G, B image as one radiance-like layer of unknown units."""
    from steradian import exr

    f = exr.read(path)
    plain = [f.layers.get(c) for c in _PLAIN_COLOUR]
    if all(lay is not None and lay.data.shape[-1] == 1 for lay in plain) and "radiance" not in f.layers:
        data = np.concatenate([lay.data for lay in plain], axis=-1)
        rest = {n: lay for n, lay in f.layers.items() if n not in _PLAIN_COLOUR + ("A",)}
        f.layers = {"radiance": exr.Layer("radiance", data, list(_PLAIN_COLOUR), ""), **rest}
        notes.append(f"{path}: channels R, G, B without a steradian header, read as one radiance-like "
                     "layer; its units are unknown")
    return f


#: The suffix of a layer's heavy-tail flags (:mod:`steradian.reliability`).
RELIABLE_SUFFIX = "_stderr_reliable"


def _reliable(*files_and_name):
    """The product of the files' ``<name>_stderr_reliable`` layers (None: neither has one)."""
    *files, name = files_and_name
    flags = [f.layers[name + RELIABLE_SUFFIX].data for f in files if f is not None and name + RELIABLE_SUFFIX in f.layers]
    return None if not flags else np.prod(np.stack([fl[..., :1] for fl in flags]), axis=0)


def compare_files(path_a, path_b, layer: str | None = None) -> Comparison:
    """Compare EXR ``path_a`` against the reference ``path_b`` (see the module docstring)."""
    notes: list[str] = []
    fa, fb = _read(path_a, notes), _read(path_b, notes)
    name = _pick_layer(fa, fb, layer)
    la, lb = fa[name], fb[name]
    if la.units and lb.units and la.units != lb.units:
        raise CompareError(f"layer {name}: A is in {la.units}, B in {lb.units}")
    sa = fa.layers.get(name + "_stderr")
    sb = fb.layers.get(name + "_stderr")
    both = sa is not None and sb is not None
    if la.data.shape[-1] != lb.data.shape[-1]:
        notes.append(f"A has {la.data.shape[-1]} channels, B {lb.data.shape[-1]}: their means are compared")
    comp = compare_arrays(la.data, lb.data, sa.data if both else None, sb.data if both else None,
                          units=la.units or lb.units, layer=name, dof=_dof(fa.header, fb.header),
                          labels=(str(path_a), str(path_b)), reliable=_reliable(fa, fb, name))
    comp.notes = notes
    return comp


def compare_to_case(path_a, case_name: str, check: str | None = None, layer: str | None = None) -> Comparison:
    """Compare EXR ``path_a`` against the analytic value of a ``pixels`` validation case's check."""
    from steradian import exr

    from . import validation

    cases = {c.name: c for c in validation.load_cases()}
    if case_name not in cases:
        names = [n for n, c in cases.items() if c.measure == "pixels"]
        raise CompareError(f"--analytic {case_name}: no such case; image cases: {', '.join(names)}")
    case = cases[case_name]
    if case.measure != "pixels":
        raise CompareError(f"--analytic {case_name}: a {case.measure} case has no image to compare with")
    idx = 0
    if check is not None:
        names = [c["name"] for c in case.checks]
        if check not in names:
            raise CompareError(f"--check {check!r}: case {case_name} has checks {', '.join(names)}")
        idx = names.index(check)
    fa = exr.read(path_a)
    name = layer or next((n for n in fa.layers if not n.endswith(("_stderr", RELIABLE_SUFFIX))), None)
    if name not in fa.layers:
        raise CompareError(f"{path_a} has no layer {name!r}")
    data = fa[name].data
    h, w = data.shape[:2]
    res = case.params.get("res")
    if res is not None and (h, w) != (int(res), int(res)):
        raise CompareError(f"{path_a}: {w} x {h} pixels, but case {case_name} is rendered at {res} x {res} "
                           "(its windows and analytic values are for that size)")
    a_val = case.analytic_values()[idx]
    x0, y0, x1, y1 = case.checks[idx].get("window", [0, 0, w, h])
    mask = np.zeros((h, w), bool)
    mask[y0:y1, x0:x1] = True
    # Per-pixel expectation: where the check's value is a window mean (a sphere seen at
    # varying incidence), each pixel is compared with its own analytic mean.
    per_pixel = validation.pixel_analytic(case, idx)
    ref = np.full((h, w), a_val)
    ref[y0:y1, x0:x1] = per_pixel
    sa = fa.layers.get(name + "_stderr")
    label = f"analytic {case_name}/{case.checks[idx]['name']} = {a_val:.6g}"
    if np.ndim(per_pixel):
        label += " (the window mean; each pixel is compared with its own analytic value)"
    comp = compare_arrays(data, ref, sa.data if sa is not None else None, None, mask,
                          fa[name].units, name, _dof(fa.header, None), labels=(str(path_a), label),
                          reliable=_reliable(fa, name))
    if data.ndim == 3:  # A in colour; the analytic B is grey (one value per pixel)
        comp.colour = (np.asarray(data, np.float64), np.repeat(ref[..., None], data.shape[2], axis=2))
    return comp


def _statistics_rows(comp: Comparison) -> list[list]:
    s = comp.summary()
    rows = [["pixels compared", s["pixels"]]]
    rows += [[f"pixels left out: {why}", n] for why, n in comp.excluded.items()]
    rows += [["RMSE (" + (comp.units or "units unknown") + ")", comp.rmse], ["relative RMSE", comp.rel_rmse],
             ["mean relative error", comp.mean_rel_error], ["max relative error", comp.max_rel_error]]
    if comp.z is not None:
        zs = comp.z_summary
        dist = f"Student t, {zs['dof']:g} dof" if zs.get("dof") else "normal"
        rows += [["max |z|", zs["max_abs_z"]], ["Sidak bound (" + dist + ")", zs["sidak_bound"]],
                 ["pixels beyond the bound", zs["pixels_beyond_bound"]],
                 ["mean z (0 expected)", zs["mean_z"]],
                 [f"std z ({zs['std_z_expected']:.3g} expected, {dist})", zs["std_z"]],
                 ["pooled z of sum(A - B) (bias test)", zs["pooled_z"]], ["its bound", zs["pooled_z_bound"]],
                 [f"fraction |z| > 1.96 ({zs['frac_abs_z_gt_1.96_expected']:.3g} expected, {dist})",
                  zs["frac_abs_z_gt_1.96"]],
                 ["z-test", "pass" if zs["consistent"] else "FAIL"]]
        if zs.get("unreliable_pixels"):  # <layer>_stderr_reliable = 0 in A or B (steradian.reliability)
            rows.insert(-1, ["pixels left out of the z-test (error bars failed the heavy-tail check)",
                             zs["unreliable_pixels"]])
    return rows


def _previews(comp: Comparison) -> list:
    """A and B in colour where both have colour channels, at one exposure (99th percentile of B at 0.8)."""
    from steradian.preview import to_srgb8

    a, b = comp.colour if comp.colour is not None else (comp.a[..., None], comp.b[..., None])
    finite = np.abs(comp.b[np.isfinite(comp.b)])
    hi = float(np.percentile(finite, 99)) if finite.size else 1.0
    hi = hi if hi > 0 else 1.0
    k = max(1, -(-200 // comp.a.shape[1]))  # small renders enlarged by pixel repetition, to about 200 px

    def shown(x):
        return np.repeat(np.repeat(to_srgb8(x * (0.8 / hi)), k, axis=0), k, axis=1)

    return [("A", shown(a), "A (preview)"), ("B", shown(b), "B (preview, same exposure)")]


def write_comparison(comp: Comparison, directory, title: str = "steradian compare") -> dict[str, Path]:
    """Write the report (index.html, report.md), relerr.png, zmap.png and comparison.json."""
    from steradian.outputs import atomic_path

    from . import charts
    from .report import Report

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    rep = Report(title)
    rep.paragraph(f"A = {comp.labels[0]}; reference B = {comp.labels[1]}; layer {comp.layer} "
                  f"({comp.units or 'units unknown'}), channel means per pixel. Pixels zero in both images, "
                  "not finite, or outside the compared window are left out of the statistics and grey in the maps.")
    for note in comp.notes:
        rep.paragraph(note)
    rep.table(["statistic", "value"], _statistics_rows(comp))
    fig = charts.error_map_figure(comp.rel_error)
    items = [("relerr", fig, "relative error |A - B| / |B| (log colour scale; grey: not compared)")]
    if comp.z is not None:
        items.append(("zmap", charts.z_map_figure(comp.z, comp.z_summary["sidak_bound"]),
                      "per-pixel z on a +-5 scale: grey within the Sidak bound (black marks on the colour bar "
                      "when it lies within the scale), red or blue beyond it; grey checks: not compared"))
    rep.images_row(items, top_level=True)  # relerr.png and zmap.png: the report's own files, written once
    for _, f, _ in items:
        charts.close(f)
    rep.images_row(_previews(comp))
    html, md = rep.write(directory)
    out = {"html": html, "markdown": md}
    for name, _, _ in items:
        out[name + ".png"] = directory / (name + ".png")
    with atomic_path(directory / "comparison.json") as tmp:
        Path(tmp).write_text(json.dumps(comp.summary(), indent=1))
    out["json"] = directory / "comparison.json"
    return out
