"""Judging the validation suite: each check's result, judged together (Sidak), from plain data.

A check passes when ``|z|`` is within the Sidak bound over all checks of the
run AND its relative error is within the case's tolerance
(:func:`steradian.compare.stats.verdict`). In spectral variants the analytic
values are judged times :func:`steradian.spectral.film_colour_factor`, the
film's reading of an emitter given as rgb 1 (evaluated in the variant each case ran in: under
``--variant auto`` each case runs in the variant the plan picks for its scene); the factor is
carried in each :class:`CheckResult`.

With a target error (:class:`~steradian.compare.validation.measure.ModelAsk`) a Monte Carlo case's
value and standard error come from the fresh run of the two-stage design alone (the pilot is
not reused), so its K passes are independent with a standard error of K - 1 degrees of freedom
and the Student-t / Sidak bound below applies unchanged.

The studies' statistics: the RMS relative error of one render over R independent renders,
``sqrt(mean(e_i^2))``, with its standard error by the delta method, ``se(mean(e^2)) / (2 RMS)`` with
``se(mean(e^2)) = sd(e^2) / sqrt(R)`` (Casella and Berger, *Statistical Inference*, 2nd ed., 2002,
sec. 5.5.4); :func:`speed_accuracy_problems` checks a speed-accuracy study's data.

No Mitsuba here, and nothing of :mod:`~steradian.compare.validation.run`: numbers in, verdicts out.

Public API: :func:`judge`, :class:`CheckResult`, :class:`SuiteResult`, :func:`rel_errors`,
:func:`rms_with_stderr`, :func:`mean_with_stderr`, :func:`speed_accuracy_problems`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import stats

__all__ = ["CheckResult", "SuiteResult", "judge", "mean_with_stderr", "rel_errors", "rms_with_stderr",
           "speed_accuracy_problems"]


@dataclass
class CheckResult:
    case: str
    check: str
    title: str
    quantity: str
    units: str
    source: str
    value: float
    stderr: float
    analytic: float
    dof: float | None
    spp: int
    passes: int
    seconds: float
    verdict: stats.Verdict | None = None
    expected: float | None = None  # the estimator's expectation, z is against it (None: the analytic value)
    film_factor: float = 1.0  # what the film reports for an rgb emitter of 1 (spectral.film_colour_factor)
    case_seconds: float = 0.0  # wall time of the whole case: scene loading, expectations, measurement (run_suite)
    case_cpu_seconds: float = 0.0  # CPU time of the process that ran the case (all threads) over the same span
    variant: str = ""  # the Mitsuba variant the case ran in
    model: dict = field(default_factory=dict)  # what was chosen and why (measure.CaseMeasurement.model)
    target: dict | None = None  # the --target-error run (measure.CaseMeasurement.target), None without one

    def as_dict(self) -> dict:
        d = {k: getattr(self, k) for k in ("case", "check", "title", "quantity", "units", "source", "value",
                                           "stderr", "analytic", "expected", "film_factor", "dof", "spp", "passes",
                                           "seconds", "case_seconds", "case_cpu_seconds", "variant", "model",
                                           "target")}
        v = self.verdict
        d.update(z=v.z, rel_error=v.rel_error, tolerance=v.tolerance, bound=v.bound,
                 verdict="pass" if v.passed else "FAIL", reason=v.reason)
        return {k: (_json_num(x) if isinstance(x, float) else x) for k, x in d.items()}


def _json_num(x: float):
    return x if math.isfinite(x) else str(x)


@dataclass
class SuiteResult:
    mode: str
    seed: int
    alpha: float
    results: list[CheckResult]
    skipped: list[tuple[str, str]]
    seconds: float
    variant: str
    command: str = ""
    studies: dict = field(default_factory=dict)
    images: dict = field(default_factory=dict)
    cases: list = field(default_factory=list)
    study_seconds: dict = field(default_factory=dict)  # {study: {case: wall s}}
    study_cpu_seconds: dict = field(default_factory=dict)  # {study: {case: CPU s of the process that ran it}}
    cpu_seconds: float = 0.0  # CPU time of this process over the whole run, plus the cells' where they ran elsewhere
    ran_on: str = "this process"  # where the cases and studies ran (run.run_suite: "2 worker processes", ...)
    asked: dict = field(default_factory=dict)  # the ModelAsk of the run (variant, depth, target error, caps)

    @property
    def case_seconds(self) -> dict[str, float]:
        """{case: wall s} of every case that ran (scene loading, expectations and measurement)."""
        return {r.case: r.case_seconds for r in self.results}

    @property
    def case_cpu_seconds(self) -> dict[str, float]:
        """{case: CPU s} of this process (all threads) while each case ran: less sensitive than the wall
        time to other jobs on a shared machine."""
        return {r.case: r.case_cpu_seconds for r in self.results}

    @property
    def m(self) -> int:
        return len(self.results)

    @property
    def passed(self) -> bool:
        return all(r.verdict.passed for r in self.results)

    @property
    def failures(self) -> list[CheckResult]:
        return [r for r in self.results if not r.verdict.passed]

    @property
    def film_factors(self) -> dict[str, float]:
        """{variant: the factor its analytic values were judged times} over the cases that ran."""
        return {r.variant: r.film_factor for r in self.results}

    @property
    def target_missed(self) -> list[str]:
        """Cases whose --target-error was not reached (a cap stopped it, or the fresh run's error came out above)."""
        return sorted({r.case for r in self.results if r.target is not None and not r.target.get("target_met", True)})

    @property
    def film_factor(self) -> float:
        """The factor the analytic values were judged times (spectral.film_colour_factor; 1 without results)."""
        return self.results[0].film_factor if self.results else 1.0


def judge(results: list[CheckResult], tolerances: dict[str, float], m: int | None = None,
          alpha: float = stats.DEFAULT_ALPHA) -> list[CheckResult]:
    """Attach a :class:`~steradian.compare.stats.Verdict` to each result; Sidak over ``m`` checks (default all)."""
    m = m or len(results)
    for r in results:
        f = r.film_factor
        r.verdict = stats.verdict(r.value, r.stderr, r.analytic * f, tolerances[r.case], m, alpha, r.dof,
                                  expected=None if r.expected is None else r.expected * f)
    return results


def rel_errors(per_pass: list, analytic_value: float, check: int = 0) -> np.ndarray:
    """Relative error of check ``check`` in each pass against the analytic value."""
    return np.array([(p[check] - analytic_value) / analytic_value for p in per_pass], float)


def rms_with_stderr(e: np.ndarray) -> tuple[float, float]:
    """RMS of ``e`` and its standard error (delta method on the mean of e^2; module docstring)."""
    sq = np.asarray(e, float) ** 2
    rms = float(np.sqrt(sq.mean()))
    if sq.size < 2 or rms == 0.0:
        return rms, float("nan")
    return rms, float(sq.std(ddof=1) / math.sqrt(sq.size) / (2.0 * rms))


def mean_with_stderr(x) -> tuple[float, float]:
    """Mean of ``x`` and its standard error sd / sqrt(n) (NaN for one value)."""
    x = np.asarray(x, float)
    return float(x.mean()), (float(x.std(ddof=1) / math.sqrt(x.size)) if x.size > 1 else float("nan"))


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
