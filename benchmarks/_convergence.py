"""Error against time: the sweep, the fit, the charts and the generated documentation sections of
bench_time_to_error.py and bench_scaling.py.

- :func:`sweep`: one method rendered at a ladder of spp, ``reps`` independent renders (distinct seeds)
  per spp, each timed from its call to ``dr.eval`` + ``dr.sync_thread`` (launches are asynchronous)
  after an untimed warm-up render that compiles the kernels; a :class:`Point` per spp is the mean over
  the repetitions of the time, and the root of the mean of the relative squared error, with standard
  errors.
- :func:`relative_mse`: the relative mean squared error of one render against a reference,
  sqrt(mean (x - r)^2) / sqrt(mean r^2) over a mask and all channels (the normalisation of
  ``steradian.compare.shading.judge.relative_rms``, squared), with the reference's own Monte Carlo variance
  subtracted from the mean squared error: E[(x - r)^2] = Var x + Var r + bias^2 for independent x and
  r, so the difference estimates the error against the exact answer.
- :func:`fit`: an unbiased Monte Carlo estimator's error falls as N^(-1/2) in the samples N (its
  variance as 1/N [Veach1997, sec. 2.4]), so err = a spp^(-1/2); a render's time is t0 + t1 spp (a fixed
  cost, which dominates small renders, plus a cost per spp). The time to a target error e is read off the
  two fits, t0 + t1 (a / e)^2, and the efficiency 1 / (relative variance x time) [Veach1997, sec. 2.4.1]
  is 1 / (a^2 t1). The log-log slope of error against spp is fitted too, over all points and over the last
  two: where either is far from -1/2 (a biased method, whose error levels off) no time is read off the
  line; where both are steeper (a stratified sampler) the free power law is used instead.
- :func:`chart`: log-log error against seconds, one curve per method, spp labels on the points, the
  -1/2 reference slope and the target errors.
- :func:`replace_section`: rewrites the part of a Markdown file between a begin and an end marker, or
  inserts it before the ``## References`` heading on the first run.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

__all__ = ["Curve", "Point", "TARGETS", "chart", "fit", "markdown_table", "relative_error", "relative_mse", "replace_section",
           "sweep", "timed"]

#: The relative RMS errors whose time is reported: 1 % and 0.1 %.
TARGETS = (1e-2, 1e-3)
#: A fitted log-log slope outside -1/2 +- this is not extrapolated along the -1/2 line.
SLOPE_TOLERANCE = 0.15


@dataclass
class Point:
    spp: int
    seconds: float  # mean wall time of one render
    seconds_se: float
    error: float  # mean relative RMS error of one render
    error_se: float
    reps: int


@dataclass
class Curve:
    """One method's measured points and the fit through them."""
    group: str  # which chart and table
    panel: str  # which panel of the chart
    method: str  # the curve's label
    points: list[Point] = field(default_factory=list)
    note: str = ""

    @property
    def fitted(self) -> dict:
        return fit(self.points)


def timed(render: Callable[[], object]) -> tuple[object, float]:
    """(result, wall seconds) of ``render()``, ended by ``dr.eval`` + ``dr.sync_thread``."""
    import drjit as dr

    t0 = time.perf_counter()
    out = render()
    if not isinstance(out, np.ndarray):
        dr.eval(out)
    dr.sync_thread()
    return out, time.perf_counter() - t0


def relative_mse(image, reference: np.ndarray, reference_var: np.ndarray | None = None,
                 mask: np.ndarray | None = None) -> float:
    """Relative mean squared error of ``image`` against ``reference``, mean (x - r)^2 / mean r^2 over
    ``mask`` (the pixels, leading axes; None: all) and all channels.

    ``reference_var``: the variance of each reference value (its squared standard error), subtracted from
    the mean squared error (so a single render's value may be negative; the mean over repetitions is an
    unbiased estimate); None for an exact (analytic) reference.
    """
    x = np.asarray(image, dtype=np.float64)
    r = np.asarray(reference, dtype=np.float64)
    if x.shape != r.shape:
        raise ValueError(f"image shape {x.shape} against reference shape {r.shape}")
    if mask is not None:
        x, r = x[mask], r[mask]
    mse = np.mean((x - r) ** 2)
    if reference_var is not None:
        v = np.asarray(reference_var, dtype=np.float64)
        mse -= np.mean(v[mask] if mask is not None else v)
    return float(mse / np.mean(r ** 2))


def relative_error(image, reference: np.ndarray, reference_var: np.ndarray | None = None,
                   mask: np.ndarray | None = None) -> float:
    """The relative RMS error, sqrt(max(0, :func:`relative_mse`))."""
    return float(np.sqrt(max(relative_mse(image, reference, reference_var, mask), 0.0)))


def sweep(render: Callable[[int, int], object], mse: Callable[[np.ndarray], float], spps: list[int],
          reps: int, seed: int = 0) -> list[Point]:
    """``render(spp, seed)`` at each spp of ``spps``, ``reps`` times with distinct seeds, after one untimed
    warm-up render (the kernels compile there; seed and spp reach Mitsuba's kernels as opaque values, so no
    later render recompiles). ``mse(np.ndarray) -> float`` scores one render (:func:`relative_mse`); a point's
    error is the root of the mean over the repetitions, its standard error by the delta method,
    se(mse) / (2 sqrt(mse))."""
    timed(lambda: render(spps[0], seed + WARMUP_SEED))
    scored = []
    for spp, s in sweep_plan(spps, reps, seed):
        img, t = timed(lambda: render(spp, s))
        scored.append((mse(np.asarray(img)), t))
    return sweep_points(spps, reps, scored)


#: The warm-up render's seed offset (distinct from every timed render's seed).
WARMUP_SEED = 999_983


def sweep_plan(spps: list[int], reps: int, seed: int = 0) -> list[tuple[int, int]]:
    """The (spp, seed) of every timed render of :func:`sweep`, in its order (spp by spp, ``reps`` each)."""
    return [(spp, seed + 7919 * r + spp) for spp in spps for r in range(reps)]


def sweep_points(spps: list[int], reps: int, scored: list[tuple[float, float]]) -> list[Point]:
    """:func:`sweep`'s points from ``(mse, seconds)`` of the renders of :func:`sweep_plan`, in its order
    (however they were computed: here, or as cells on other processes)."""
    points = []
    for i, spp in enumerate(spps):
        errs = [e for e, _ in scored[i * reps:(i + 1) * reps]]
        secs = [t for _, t in scored[i * reps:(i + 1) * reps]]
        m = max(float(np.mean(errs)), 0.0)
        rms = float(np.sqrt(m))
        points.append(Point(spp, float(np.mean(secs)), _se(secs), rms, _se(errs) / (2 * rms) if rms > 0 else 0.0,
                            reps))
    return points


def _se(values) -> float:
    v = np.asarray(values, dtype=np.float64)
    return float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else float("nan")


def _slopes(pts: list[Point]) -> tuple[float, float]:
    """Least-squares log-log slope of error against spp over ``pts``, and that of the last two points."""
    if len(pts) < 2:
        return float("nan"), float("nan")
    ls, le = np.log([p.spp for p in pts]), np.log([p.error for p in pts])
    return float(np.polyfit(ls, le, 1)[0]), float((le[-1] - le[-2]) / (ls[-1] - ls[-2]))


def _time_model(points: list[Point]) -> tuple[float, float]:
    """(t0, t1) of t = t0 + t1 spp, least squares; t0 >= 0, t1 > 0."""
    spp = np.array([p.spp for p in points], float)
    t = np.array([p.seconds for p in points], float)
    t1, t0 = np.polyfit(spp, t, 1) if len(points) > 1 and np.ptp(spp) > 0 else (t[-1] / spp[-1], 0.0)
    if t1 <= 0:  # time flat in spp: all overhead; charge the largest render's time per spp
        t1, t0 = t[-1] / spp[-1], 0.0
    return max(float(t0), 0.0), float(t1)


def fit(points: list[Point]) -> dict:
    """Times to :data:`TARGETS` and the efficiency from the measured points.

    Error: the free log-log slope of error against spp over all points (``slope``) and over the last two
    (``last_slope``). Where both are within :data:`SLOPE_TOLERANCE` of -1/2 (``kind`` "-1/2"), the error is
    err = a spp^(-1/2), a fitted in log space; where both are steeper (a stratified sampler, ``kind`` "free
    slope") err = A spp^slope, the free fit; otherwise (``kind`` None: an error that levels off, a bias) no
    time is read off. Time: t = t0 + t1 spp (least squares; t0 the fixed cost). The spp to a target e is
    the model's inverse, its time t0 + t1 spp_e; the efficiency 1 / (a^2 t1) (s^-1: one over the relative
    variance of a render times its time, per spp, without the fixed cost) only under the -1/2 model.
    ``measured``: the time of the first point whose mean error is at or below the target (None if none).
    """
    pts = [p for p in points if p.error > 0 and p.seconds > 0]
    none = {e: None for e in TARGETS}
    out = {"slope": float("nan"), "last_slope": float("nan"), "kind": None, "efficiency": None, "spp": none,
           "fitted": none, "measured": {e: next((p.seconds for p in points if p.error <= e), None) for e in TARGETS}}
    if len(pts) < 2:
        return out
    slope, last = _slopes(pts)
    out.update(slope=slope, last_slope=last)
    t0, t1 = _time_model(points)
    ls, le = np.log([p.spp for p in pts]), np.log([p.error for p in pts])
    if abs(slope + 0.5) <= SLOPE_TOLERANCE and abs(last + 0.5) <= SLOPE_TOLERANCE:
        a = float(np.exp(np.mean(le + 0.5 * ls)))
        spp_e = {e: (a / e) ** 2 for e in TARGETS}
        out.update(kind="-1/2", efficiency=1.0 / (a * a * t1))
    elif slope < -0.5 - SLOPE_TOLERANCE and last < -0.5:
        log_a = float(np.mean(le - slope * ls))
        spp_e = {e: float(np.exp((np.log(e) - log_a) / slope)) for e in TARGETS}
        out.update(kind="free slope")
    else:
        return out
    out.update(spp=spp_e, fitted={e: t0 + t1 * n for e, n in spp_e.items()})
    return out


def _fmt_time(t: float | None) -> str:
    if t is None:
        return "-"
    if t >= 3600:
        return f"{t / 3600:.3g} h"
    if t >= 1:
        return f"{t:.3g} s"
    return f"{t * 1e3:.3g} ms"


def _fmt_count(n: float | None) -> str:
    return "-" if n is None else f"{n:.3g}"


def markdown_table(curves: list[Curve]) -> str:
    """One row per curve: the fit, the times to the targets, the ratio of its fitted time to 1 % to the
    fastest method's of the same panel (measured in the same run, so comparable on a shared machine), the
    efficiency, the last point's error and time."""
    head = ("| scene | method | slope | spp to 1 % | time to 1 % (fit) | x fastest | time to 1 % (measured) "
            "| time to 0.1 % (fit) | efficiency 1/(var t) (s^-1) | error at most spp | its time |")
    rows = [head, "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    fits = [cv.fitted for cv in curves]
    best = {}
    for cv, f in zip(curves, fits):
        t = f["fitted"][TARGETS[0]]
        if t is not None:
            best[cv.panel] = min(best.get(cv.panel, t), t)
    for cv, f in zip(curves, fits):
        last = cv.points[-1] if cv.points else None
        eff, t1 = f["efficiency"], f["fitted"][TARGETS[0]]
        ratio = "-" if t1 is None else f"{t1 / best[cv.panel]:.3g}"
        note = "; ".join(n for n in (cv.note, "fit along the free slope" if f["kind"] == "free slope" else "") if n)
        rows.append(
            f"| {cv.panel} | {cv.method}{' (' + note + ')' if note else ''} | {f['slope']:.2f} "
            f"| {_fmt_count(f['spp'][TARGETS[0]])} | {_fmt_time(t1)} | {ratio} | {_fmt_time(f['measured'][TARGETS[0]])} "
            f"| {_fmt_time(f['fitted'][TARGETS[1]])} | {'-' if eff is None else f'{eff:.3g}'} "
            + (f"| {last.error:.3g} +- {last.error_se:.2g} ({last.spp} spp) | {_fmt_time(last.seconds)} |"
               if last else "| - | - |"))
    return "\n".join(rows)


def chart(curves: list[Curve], path: Path, title: str) -> None:
    """One PNG: a panel per distinct ``panel``, a curve per method (error bars: standard errors over the
    repetitions), spp labels, the target errors and a dashed t^(-1/2) line through the panel's middle."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    panels = list(dict.fromkeys(cv.panel for cv in curves))
    cols = min(2, len(panels))
    rows = -(-len(panels) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(6.2 * cols, 4.4 * rows), squeeze=False)
    for ax, panel in zip(axes.ravel(), panels):
        mine = [cv for cv in curves if cv.panel == panel]
        allp = [p for cv in mine for p in cv.points if p.error > 0]
        for cv in mine:
            pts = [p for p in cv.points if p.error > 0]
            if not pts:
                continue
            t = [p.seconds for p in pts]
            e = [p.error for p in pts]
            line = ax.errorbar(t, e, yerr=[p.error_se for p in pts], xerr=[p.seconds_se for p in pts], marker="o",
                               ms=3.5, capsize=2, lw=1.2, label=cv.method)
            for p in pts:
                ax.annotate(str(p.spp), (p.seconds, p.error), textcoords="offset points", xytext=(3, 3),
                            fontsize=6.5, color=line[0].get_color())
        if allp:
            lt = np.log([p.seconds for p in allp])
            le = np.log([p.error for p in allp])
            t0, e0 = np.exp(lt.mean()), np.exp(le.mean())
            ts = np.exp(np.linspace(lt.min(), lt.max(), 2))
            ax.plot(ts, e0 * (ts / t0) ** -0.5, "k--", lw=0.9, alpha=0.6, label="slope -1/2")
        for target in TARGETS:
            ax.axhline(target, color="0.6", lw=0.7, ls=":")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())  # minor labels of a log axis overlap
        ax.set_title(panel, fontsize=9.5)
        ax.set_xlabel("seconds per render")
        ax.set_ylabel("relative RMS error")
        ax.grid(True, which="both", alpha=0.2)
        ax.legend(fontsize=7)
    for ax in axes.ravel()[len(panels):]:
        ax.set_visible(False)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.35 / fig.get_figheight()))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def replace_section(doc: Path, name: str, body: str) -> None:
    """Put ``body`` between ``<!-- begin generated: name -->`` and ``<!-- end generated: name -->`` in
    ``doc``: in place of the previous one, else before ``## References`` (else at the end); a blank line
    on either side."""
    begin, end = f"<!-- begin generated: {name} -->", f"<!-- end generated: {name} -->"
    block = f"{begin}\n{body.strip()}\n{end}\n"
    text = doc.read_text(encoding="utf-8") if doc.exists() else ""
    i, j = text.find(begin), text.find(end)
    if i >= 0 and j > i:
        before, after = text[:i], text[j + len(end):]
    elif "\n## References" in text:
        k = text.index("\n## References") + 1
        before, after = text[:k], text[k:]
    else:
        before, after = text, ""
    before = before.rstrip("\n") + "\n\n" if before.strip() else ""
    after = "\n" + after.lstrip("\n") if after.strip() else ""
    tmp = doc.with_suffix(doc.suffix + ".tmp")
    tmp.write_text(before + block + after, encoding="utf-8")
    tmp.replace(doc)
