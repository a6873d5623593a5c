"""Verdicts of the validation suite: each check's result, judged together (Sidak), and the suite run.

A check passes when ``|z|`` is within the Sidak bound over all checks of the
run AND its relative error is within the case's tolerance
(:func:`steradian.compare.stats.verdict`). In spectral variants the analytic
values are judged times :func:`steradian.spectral.film_colour_factor`, the
film's reading of an emitter given as rgb 1 (evaluated in the variant each case ran in: under
``--variant auto`` each case runs in the variant the plan picks for its scene).

With a target error (:class:`~steradian.compare.measuring.ModelAsk`) a Monte Carlo case's
value and standard error come from the fresh run of the two-stage design alone (the pilot is
not reused), so its K passes are independent with a standard error of K - 1 degrees of freedom
and the Student-t / Sidak bound below applies unchanged.

Public API: :func:`run_case`, :func:`judge`, :func:`run_suite`, :func:`process_cpu_seconds`,
:class:`CheckResult`, :class:`SuiteResult`.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from . import stats
from .cases import Case, expected_values
from .measuring import Measurement, ModelAsk, measure, skip_reason

__all__ = ["CaseCallback", "CheckResult", "StudyCallback", "SuiteResult", "judge", "process_cpu_seconds",
           "run_case", "run_suite"]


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
    case_cpu_seconds: float = 0.0  # CPU time of this process (all threads) over the same span
    variant: str = ""  # the Mitsuba variant the case ran in
    model: dict = field(default_factory=dict)  # what was chosen and why (measuring.Measurement.model)
    target: dict | None = None  # the --target-error run (measuring.Measurement.target), None without one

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
    study_cpu_seconds: dict = field(default_factory=dict)  # {study: {case: CPU s of this process}}
    cpu_seconds: float = 0.0  # CPU time of this process over the whole run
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


def process_cpu_seconds() -> float:
    """User + system CPU time of this process, all threads (``getrusage``), s."""
    import resource

    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def run_case(case: Case, mode: str = "quick", seed: int = 0, render_params: dict | None = None,
             keep_images: bool = False, model: ModelAsk | None = None) -> tuple[list[CheckResult], Measurement]:
    """Measure ``case`` with the settings of ``mode``; verdicts are added by :func:`judge`.

    ``render_params`` override the scene's -D values for the render only;
    the analytic values always come from the case's own params (this is how
    the tests make a deliberately wrong render). The expectations are
    evaluated first, so that an expression that cannot be evaluated stops
    the case before it renders. ``model``: the variant, depth and target error asked for (default:
    the active variant, the case's integrator and the mode's spp).
    """
    from steradian.spectral import film_colour_factor

    s = case.settings(mode)
    analytic_values = case.analytic_values()
    expected = expected_values(case, mode)
    m = measure(case, int(s["spp"]), int(s["passes"]), seed, render_params, s.get("params"), keep_images, model)
    factor = film_colour_factor()  # in the variant the case ran in
    out = []
    for i, c in enumerate(case.checks):
        out.append(CheckResult(case.name, c["name"], case.title, case.quantity, case.units, case.source,
                               float(m.values[i]), float(m.stderr[i]), float(analytic_values[i]), m.dof, m.spp,
                               m.passes, m.seconds / len(case.checks), expected=expected[i],
                               film_factor=factor, variant=m.variant, model=m.model, target=m.target))
    return out, m


def judge(results: list[CheckResult], tolerances: dict[str, float], m: int | None = None,
          alpha: float = stats.DEFAULT_ALPHA) -> list[CheckResult]:
    """Attach a :class:`~steradian.compare.stats.Verdict` to each result; Sidak over ``m`` checks (default all)."""
    m = m or len(results)
    for r in results:
        f = r.film_factor
        r.verdict = stats.verdict(r.value, r.stderr, r.analytic * f, tolerances[r.case], m, alpha, r.dof,
                                  expected=None if r.expected is None else r.expected * f)
    return results


#: ``on_case(case, results)``: called as each case finishes, its checks already judged (the Sidak bound
#: over every check the run will make, so the verdict is the final one).
CaseCallback = Callable[[Case, list[CheckResult]], None]
#: ``on_study(study, case, seconds)``: called as each study finishes.
StudyCallback = Callable[[str, str, float], None]


def _run_studies(suite: SuiteResult, cases: list[Case], mode: str, seed: int, progress: bool,
                 on_study: StudyCallback | None) -> None:
    from tqdm import tqdm

    from steradian import backend
    from steradian.model import quiet_load

    from .studies import convergence_study, speed_accuracy_study

    skipped_names = {n for n, _ in suite.skipped}
    studies = {"convergence": convergence_study, "speed_accuracy": speed_accuracy_study}
    todo = [(s, c) for c in cases if c.name not in skipped_names for s in studies if s in c.studies]
    bar = tqdm(todo, desc="studies", unit="study", disable=not progress or not todo, leave=False)
    ran_in = {r.case: r.variant for r in suite.results}
    planned_mono = {r.case for r in suite.results if "_mono" in r.variant
                    and any(d["topic"] == "variant" and d["source"] == "auto" for d in r.model.get("decisions", []))}
    for study, c in bar:
        bar.set_postfix_str(f"{study} {c.name}")
        if ran_in.get(c.name):  # the variant the case ran in (--variant auto: the plan's for its scene)
            backend.set_variant(ran_in[c.name])
        t0, c0 = time.perf_counter(), process_cpu_seconds()
        run = (lambda: studies[study](c, mode, seed))  # noqa: E731 (called at once, in this iteration)
        # The plan's mono: the film's luminance warning on each load is not news (the model line says why).
        suite.studies.setdefault(study, {})[c.name] = quiet_load(run) if c.name in planned_mono else run()
        seconds = time.perf_counter() - t0
        suite.study_seconds.setdefault(study, {})[c.name] = seconds
        suite.study_cpu_seconds.setdefault(study, {})[c.name] = process_cpu_seconds() - c0
        if on_study is not None:
            on_study(study, c.name, seconds)
    bar.close()


def run_suite(cases: list[Case], mode: str = "quick", seed: int = 0, alpha: float = stats.DEFAULT_ALPHA,
              progress: bool = True, studies: bool = True, command: str = "",
              on_case: CaseCallback | None = None, on_study: StudyCallback | None = None,
              model: ModelAsk | None = None) -> SuiteResult:
    """Run ``cases`` (skipping those that cannot run here) and judge all checks together.

    ``progress``: a progress bar (cases, then studies) on stderr; ``on_case`` / ``on_study`` report each
    case's verdicts and each study as they finish (whether or not the bar is shown). ``model``: the
    variant (``auto``: the plan's per case), depth and target error (:class:`ModelAsk`); the studies run
    at the mode's settings in the variant each case ran in. The variant active before the call is
    active again after it.
    """
    from steradian import backend
    from steradian.study_render import current_variant

    before = current_variant()
    try:
        suite = _run_suite(cases, mode, seed, alpha, progress, studies, command, on_case, on_study, model)
    finally:
        if before and current_variant() != before:
            backend.set_variant(before)
    if model is not None:
        suite.asked = dataclasses.asdict(model)
        if model.variant is not None:
            suite.variant = model.variant
    return suite


def _run_suite(cases, mode, seed, alpha, progress, studies, command, on_case, on_study, model) -> SuiteResult:
    from tqdm import tqdm

    from steradian.study_render import current_variant

    t0, c0 = time.perf_counter(), process_cpu_seconds()
    results: list[CheckResult] = []
    reasons = {c.name: skip_reason(c) for c in cases}
    skipped = [(c.name, reasons[c.name]) for c in cases if reasons[c.name]]
    runnable = [c for c in cases if not reasons[c.name]]
    m = sum(len(c.checks) for c in runnable)  # known before the first render: each case is judged as it ends
    images: dict = {}
    tolerances = {}
    bar = tqdm(runnable, desc="validate", unit="case", disable=not progress, leave=False)
    for case in bar:
        bar.set_postfix_str(case.name)
        t_case, c_case = time.perf_counter(), process_cpu_seconds()
        res, meas = run_case(case, mode, seed, keep_images=True, model=model)
        t_case, c_case = time.perf_counter() - t_case, process_cpu_seconds() - c_case
        for r in res:
            r.case_seconds, r.case_cpu_seconds = t_case, c_case
        if meas.images:
            images[case.name] = meas.images
        tolerances[case.name] = case.tolerance
        judge(res, tolerances, m=max(m, 1), alpha=alpha)
        results.extend(res)
        if on_case is not None:
            on_case(case, res)
    bar.close()
    judge(results, tolerances, alpha=alpha)  # the same m: the verdicts above are unchanged
    suite = SuiteResult(mode, seed, alpha, results, skipped, 0.0, current_variant(), command, images=images,
                        cases=list(cases))
    if studies:
        _run_studies(suite, cases, mode, seed, progress, on_study)
    suite.seconds = time.perf_counter() - t0
    suite.cpu_seconds = process_cpu_seconds() - c0
    return suite
