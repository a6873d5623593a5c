"""Studies of the validation suite: convergence against spp, and error against time per sampling method.

Both studies estimate the error of ONE render at a given spp from R independent renders (repetitions):
the point is the RMS relative error over them, ``sqrt(mean(e_i^2))``, with its standard error by the
delta method, ``se(mean(e^2)) / (2 RMS)`` with ``se(mean(e^2)) = sd(e^2) / sqrt(R)`` (Casella and
Berger, *Statistical Inference*, 2nd ed., 2002, sec. 5.5.4). The speed-accuracy study also times each
render (wall clock, seconds) and reports the mean time per render with its standard error; the first
render at each spp is a warm-up (kernel compilation, first launch), rendered and left out of both.

Public API: :func:`convergence_study`, :func:`speed_accuracy_study`, :func:`speed_accuracy_problems`,
:data:`CONVERGENCE_SPP`, :data:`SPEED_SPP`, :data:`REPETITIONS`.
"""

from __future__ import annotations

import math

import numpy as np

from . import stats
from .cases import Case, ValidationError
from .measuring import measure

__all__ = ["CONVERGENCE_SPP", "REPETITIONS", "SPEED_SPP", "convergence_study", "speed_accuracy_problems",
           "speed_accuracy_study"]

#: spp of one render at each point of the convergence study, per mode: 2.4 and 3 decades, enough for the
#: fitted slope. The study renders 16 x the sum of these spp: 5.3 times the quick enclosure_cube case
#: (1024 spp) and 1.3 times the full one (16384 spp); up to 16384 spp per render it was 21 times the case
#: in both modes, the largest item of the suite's time (docs/validation.md, Time budgets).
CONVERGENCE_SPP = {"quick": (1, 4, 16, 64, 256), "full": (1, 4, 16, 64, 256, 1024)}
#: spp of one render at each point of the speed-accuracy study, per mode: the same in both, 2.4 decades
#: (16384 in full mode cost 4 times the rest of the study and added one point).
SPEED_SPP = {"quick": (16, 64, 256, 1024, 4096), "full": (16, 64, 256, 1024, 4096)}
#: Independent renders behind each point (plus one warm-up render for the timings): with 16 the RMS is
#: known to about 1/sqrt(2 x 16) = 18 % for normal errors, while each 4x step in spp halves it, so the
#: curve is monotone well beyond its error bars.
REPETITIONS = 16


def _rel_errors(per_pass: list, analytic_value: float, check: int = 0) -> np.ndarray:
    return np.array([(p[check] - analytic_value) / analytic_value for p in per_pass], float)


def _rms_with_stderr(e: np.ndarray) -> tuple[float, float]:
    """RMS of ``e`` and its standard error (delta method on the mean of e^2; module docstring)."""
    sq = np.asarray(e, float) ** 2
    rms = float(np.sqrt(sq.mean()))
    if sq.size < 2 or rms == 0.0:
        return rms, float("nan")
    return rms, float(sq.std(ddof=1) / math.sqrt(sq.size) / (2.0 * rms))


def _mean_with_stderr(x) -> tuple[float, float]:
    x = np.asarray(x, float)
    return float(x.mean()), (float(x.std(ddof=1) / math.sqrt(x.size)) if x.size > 1 else float("nan"))


def convergence_study(case: Case, mode: str = "quick", seed: int = 0, spps=None,
                      passes: int = REPETITIONS) -> dict:
    """RMS relative error of a single render at each spp (first check), over ``passes`` independent repeats.

    Each repeat is an independent render at that spp, so the RMS over
    repeats estimates the error of a single render; Monte Carlo predicts a
    slope of -1/2 on log-log axes.
    """
    if case.measure not in ("pixels", "solid_angle"):
        raise ValidationError(f"{case.name}: convergence needs a rendered (pixels/solid_angle) case")
    spps = list(spps or CONVERGENCE_SPP[mode])
    a = case.analytic_values()[0]
    mode_params = case.settings(mode).get("params")
    errs, ses = [], []
    for k, n in enumerate(spps):
        m = measure(case, n * passes, passes, seed + 7919 * (k + 1), mode_params=mode_params)
        rms, se = _rms_with_stderr(_rel_errors(m.per_pass, a))
        errs.append(rms)
        ses.append(se)
    from .charts import fit_loglog_slope

    slope, _ = fit_loglog_slope(spps, errs)
    return {"spp": spps, "rms_rel_error": errs, "rms_rel_error_stderr": ses, "slope": slope, "passes": passes}


def speed_accuracy_study(case: Case, mode: str = "quick", seed: int = 0, spps=None,
                         repetitions: int = REPETITIONS) -> dict:
    """Error against wall time for each sampling method of the case (``methods`` in its JSON).

    Each method is a set of -D params (e.g. the ``direct`` integrator's emitter/BSDF sample counts).
    Per method and spp: ``repetitions`` independent renders (after a warm-up render, left out), giving
    the mean seconds per render and the RMS relative error of one render, each with its standard error
    (module docstring). Returns {method: {"spp", "repetitions", "seconds", "seconds_stderr",
    "rms_rel_error", "rms_rel_error_stderr"}}.
    """
    if repetitions < 2:
        raise ValidationError(f"{case.name}: a speed-accuracy point needs at least 2 repetitions, got {repetitions}")
    spps = list(spps or SPEED_SPP[mode])
    a = case.analytic_values()[0]
    mode_params = case.settings(mode).get("params")
    out = {}
    for label, params in case.methods.items():
        point = {"spp": spps, "repetitions": repetitions, "seconds": [], "seconds_stderr": [],
                 "rms_rel_error": [], "rms_rel_error_stderr": []}
        for k, n in enumerate(spps):
            m = measure(case, n * (repetitions + 1), repetitions + 1, seed + 104729 * (k + 1),
                        render_params=params, mode_params=mode_params)
            t, t_se = _mean_with_stderr(m.pass_seconds[1:])  # pass 0: the warm-up
            e, e_se = _rms_with_stderr(_rel_errors(m.per_pass[1:], a))
            for key, v in (("seconds", t), ("seconds_stderr", t_se), ("rms_rel_error", e),
                           ("rms_rel_error_stderr", e_se)):
                point[key].append(v)
        out[label] = point
    return out


#: The fields of one method's speed-accuracy data, each a list with one entry per spp.
_SPEED_FIELDS = ("spp", "seconds", "seconds_stderr", "rms_rel_error", "rms_rel_error_stderr")


def speed_accuracy_problems(study: dict, alpha: float = stats.DEFAULT_ALPHA) -> list[str]:
    """Why a speed-accuracy study's data does not make the chart it should ([] when it does).

    Per method: at least 2 repetitions behind every point; every field present with one entry per
    spp; positive times; positive, finite error bars; spp increasing; and the error monotone within its
    error bars: each step to the next spp may raise the RMS by at most ``b`` combined standard errors,
    ``e[k+1] - e[k] <= b sqrt(se[k]^2 + se[k+1]^2)``, where ``b`` is the one-sided normal quantile
    with a Sidak correction over every step of the study at family-wise level ``alpha``
    (:func:`steradian.compare.stats.z_bound` at 2 alpha), so that a correct study fails with
    probability at most ``alpha``.
    """
    problems: list[str] = []
    steps = sum(max(0, len(d.get("spp", [])) - 1) for d in study.values() if isinstance(d, dict))
    bound = stats.z_bound(max(1, steps), min(0.5, 2.0 * alpha))
    for method, d in study.items():
        missing = [k for k in _SPEED_FIELDS if not isinstance(d, dict) or k not in d]
        if missing:
            problems.append(f"{method}: no {', '.join(missing)} (single-render points without error bars)")
            continue
        reps = d.get("repetitions", 1)
        if not isinstance(reps, int) or reps < 2:
            problems.append(f"{method}: {reps} repetition(s) per point; at least 2 independent renders are needed")
        n = len(d["spp"])
        if n < 2 or any(len(d[k]) != n for k in _SPEED_FIELDS):
            problems.append(f"{method}: {n} spp but fields of lengths {[len(d[k]) for k in _SPEED_FIELDS]}")
            continue
        spp, t, e, e_se = (np.asarray(d[k], float) for k in ("spp", "seconds", "rms_rel_error",
                                                             "rms_rel_error_stderr"))
        t_se = np.asarray(d["seconds_stderr"], float)
        if np.any(np.diff(spp) <= 0):
            problems.append(f"{method}: spp {list(d['spp'])} not increasing")
        if not (np.all(t > 0) and np.all(np.isfinite(t))):
            problems.append(f"{method}: seconds {list(d['seconds'])} not all positive")
        for name, se in (("rms_rel_error_stderr", e_se), ("seconds_stderr", t_se)):
            if not (np.all(np.isfinite(se)) and np.all(se > 0)):
                problems.append(f"{method}: error bars {name} {list(d[name])} not all positive and finite")
        rise = np.diff(e) / np.sqrt(e_se[:-1] ** 2 + e_se[1:] ** 2)
        for k in np.flatnonzero(~(rise <= bound)):
            problems.append(f"{method}: RMS relative error rises from {e[k]:.3g} at {int(spp[k])} spp to "
                            f"{e[k + 1]:.3g} at {int(spp[k + 1])} spp, {rise[k]:.1f} standard errors "
                            f"(bound {bound:.2f}): not monotone within its error")
    return problems
