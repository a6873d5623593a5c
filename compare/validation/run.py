"""Running the validation suite: each case measured (through :mod:`~steradian.compare.validation.measure`),
judged as it ends (:mod:`~steradian.compare.validation.judge`), then the studies: convergence against spp,
and error against time per sampling method.

Both studies estimate the error of ONE render at a given spp from R independent renders (repetitions),
the RMS relative error over them with its standard error (:func:`~steradian.compare.validation.judge.rms_with_stderr`).
The speed-accuracy study also times each render (wall clock, seconds) and reports the mean time per render
with its standard error; the first render at each spp is a warm-up (kernel compilation, first launch),
rendered and left out of both.

The cases and the studies are cells of the one sweep runner (:func:`steradian.compare.sweep.run_cells`):
a :class:`CaseCell` or :class:`StudyCell` is a pure function of its fields (the case, the mode, its random seed,
the model asked for, the variant), and :func:`measure_case` / :func:`study_case` return plain data
(:class:`CaseRun`, :class:`StudyRun`) that this process judges, so they run alike in this process (the
default), in worker processes or on any executor.

Public API: :func:`run_case`, :func:`run_suite`, :func:`process_cpu_seconds`, :func:`convergence_study`,
:func:`speed_accuracy_study`, :data:`CONVERGENCE_SPP`, :data:`SPEED_SPP`, :data:`REPETITIONS`, the cells
(:class:`CaseCell`, :class:`StudyCell`, :data:`STUDIES`) and their functions (:func:`measure_case`,
:func:`study_case`) with what they return (:class:`CaseRun`, :class:`StudyRun`).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

from .. import stats
from .cases import Case, ValidationError, expected_values
from .judge import CheckResult, SuiteResult, judge, mean_with_stderr, rel_errors, rms_with_stderr
from .measure import CaseMeasurement, ModelAsk, measure, skip_reason

__all__ = ["CONVERGENCE_SPP", "CaseCallback", "CaseCell", "CaseRun", "REPETITIONS", "SPEED_SPP", "STUDIES",
           "StudyCallback", "StudyCell", "StudyRun", "convergence_study", "measure_case", "process_cpu_seconds",
           "run_case", "run_suite", "speed_accuracy_study", "study_case"]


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


def process_cpu_seconds() -> float:
    """User + system CPU time of this process, all threads (``getrusage``), s."""
    import resource

    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def run_case(case: Case, mode: str = "quick", seed: int = 0, render_params: dict | None = None,
             keep_images: bool = False, model: ModelAsk | None = None) -> tuple[list[CheckResult], CaseMeasurement]:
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


#: ``on_case(case, results)``: called as each case finishes, its checks already judged (the Sidak bound
#: over every check the run will make, so the verdict is the final one).
CaseCallback = Callable[[Case, list[CheckResult]], None]
#: ``on_study(study, case, seconds)``: called as each study finishes.
StudyCallback = Callable[[str, str, float], None]


# --- the cells of the sweep: a case, a study of a case (each a pure function of its fields) -------

@dataclass(frozen=True)
class CaseCell:
    """One case to measure: the case, the mode, its random seed, the model asked for and the caller's active
    variant (the one the case runs in when the model asks for none)."""

    case: Case
    mode: str
    seed: int
    variant: str
    model: ModelAsk | None = None


@dataclass(frozen=True)
class StudyCell:
    """One study of a case, in the variant the case ran in; ``quiet``: a mono variant the plan chose
    (the film's luminance warning on each load is not news: the model line says why)."""

    study: str
    case: Case
    mode: str
    seed: int
    variant: str
    quiet: bool = False


class CaseRun(NamedTuple):
    """What a case cell returns: the case's name, its checks (not yet judged) and its measurement."""

    case: str
    results: list[CheckResult]
    measurement: CaseMeasurement


class StudyRun(NamedTuple):
    """What a study cell returns: which study of which case, its figures, and its wall and CPU seconds
    (the CPU time of the process that ran it, all threads)."""

    study: str
    case: str
    figures: dict
    seconds: float
    cpu_seconds: float


def _enter(variant: str) -> None:
    """Make ``variant`` the active one (a worker may hold another from its previous cell)."""
    from steradian import backend

    from ..study_render import current_variant

    if variant and current_variant() != variant:
        backend.set_variant(variant)


def measure_case(cell: CaseCell) -> CaseRun:
    """The cell function of the cases: :func:`run_case` (images kept), with the wall and CPU seconds of
    the whole case (the process that ran it, all threads) on each check; the caller judges."""
    if cell.model is None or cell.model.variant is None:  # else measure() selects the variant (a switch costs ~1 s)
        _enter(cell.variant)
    t0, c0 = time.perf_counter(), process_cpu_seconds()
    res, meas = run_case(cell.case, cell.mode, cell.seed, keep_images=True, model=cell.model)
    seconds, cpu = time.perf_counter() - t0, process_cpu_seconds() - c0
    for r in res:
        r.case_seconds, r.case_cpu_seconds = seconds, cpu
    return CaseRun(cell.case.name, res, meas)


def study_case(cell: StudyCell) -> StudyRun:
    """The cell function of the studies: the study of the case, timed."""
    from steradian.model import quiet_load

    _enter(cell.variant)
    t0, c0 = time.perf_counter(), process_cpu_seconds()
    run = (lambda: STUDIES[cell.study](cell.case, cell.mode, cell.seed))  # noqa: E731 (called at once)
    out = quiet_load(run) if cell.quiet else run()
    return StudyRun(cell.study, cell.case.name, out, time.perf_counter() - t0, process_cpu_seconds() - c0)


class _Bar:
    """A tqdm bar over a sweep's cells naming the first cell not yet finished (in this process: the
    one running, as the cells finish in order; in a pool: the oldest still running)."""

    def __init__(self, names: list[str], desc: str, unit: str, progress: bool):
        from tqdm import tqdm

        self.names, self.left = names, dict.fromkeys(names)
        self.bar = tqdm(total=len(names), desc=desc, unit=unit, disable=not progress or not names, leave=False)
        self._name()

    def _name(self) -> None:
        if self.left:
            self.bar.set_postfix_str(next(iter(self.left)))

    def done(self, name: str) -> None:
        self.left.pop(name, None)
        self.bar.update(1)
        self._name()

    def close(self) -> None:
        self.bar.close()


# --- the suite --------------------------------------------------------------------------------------

def run_suite(cases: list[Case], mode: str = "quick", seed: int = 0, alpha: float = stats.DEFAULT_ALPHA,
              progress: bool = True, studies: bool = True, command: str = "",
              on_case: CaseCallback | None = None, on_study: StudyCallback | None = None,
              model: ModelAsk | None = None, workers: int | None = None, executor=None) -> SuiteResult:
    """Run ``cases`` (skipping those that cannot run here) and judge all checks together.

    ``progress``: a progress bar (cases, then studies) on stderr; ``on_case`` / ``on_study`` report each
    case's verdicts and each study as they finish (whether or not the bar is shown). ``model``: the
    variant (``auto``: the plan's per case), depth and target error (:class:`ModelAsk`); the studies run
    at the mode's settings in the variant each case ran in. The cases and studies are cells of
    :func:`steradian.compare.sweep.run_cells`: in this process, one after another (the default), on
    ``workers`` spawned processes, or on ``executor`` (:func:`steradian.compare.sweep.executor_for`);
    the figures are the same on any. The variant active before the call is active again after it.
    """
    from steradian import backend

    from .. import sweep
    from ..study_render import current_variant

    before = current_variant()
    try:
        with sweep.executor_for(before, workers, executor) as ex:
            suite = _run_suite(cases, mode, seed, alpha, progress, studies, command, on_case, on_study, model, ex)
        suite.ran_on = (type(executor).__name__ if executor is not None else
                        f"{workers} worker processes" if workers is not None else "this process")
    finally:
        if before and current_variant() != before:
            backend.set_variant(before)
    if model is not None:
        suite.asked = dataclasses.asdict(model)
        if model.variant is not None:
            suite.variant = model.variant
    return suite


def _run_suite(cases, mode, seed, alpha, progress, studies, command, on_case, on_study, model,
               executor) -> SuiteResult:
    from .. import sweep
    from ..study_render import current_variant

    t0, c0 = time.perf_counter(), process_cpu_seconds()
    reasons = {c.name: skip_reason(c) for c in cases}
    skipped = [(c.name, reasons[c.name]) for c in cases if reasons[c.name]]
    runnable = [c for c in cases if not reasons[c.name]]
    m = sum(len(c.checks) for c in runnable)  # known before the first render: each case is judged as it ends
    tolerances = {c.name: c.tolerance for c in runnable}
    by_name = {c.name: c for c in runnable}
    bar = _Bar([c.name for c in runnable], "validate", "case", progress)

    def finished(done: int, total: int, run: CaseRun) -> None:
        judge(run.results, tolerances, m=max(m, 1), alpha=alpha)
        bar.done(run.case)
        if on_case is not None:
            on_case(by_name[run.case], run.results)

    variant = current_variant()
    measured = sweep.run_cells([CaseCell(c, mode, seed, variant, model) for c in runnable], measure_case,
                               executor=executor, progress=finished)
    bar.close()
    results = [r for run in measured for r in run.results]
    images = {run.case: run.measurement.images for run in measured if run.measurement.images}
    judge(results, tolerances, alpha=alpha)  # the same m: the verdicts above are unchanged
    suite = SuiteResult(mode, seed, alpha, results, skipped, 0.0, current_variant(), command, images=images,
                        cases=list(cases))
    # Cells run elsewhere spend their CPU time in other processes: theirs is added to this one's.
    elsewhere = executor is not sweep.IN_PROCESS
    cpu = sum(run.results[0].case_cpu_seconds for run in measured if run.results) if elsewhere else 0.0
    if studies:
        study_cpu = _run_studies(suite, cases, mode, seed, progress, on_study, executor)
        cpu += study_cpu if elsewhere else 0.0
    suite.seconds = time.perf_counter() - t0
    suite.cpu_seconds = process_cpu_seconds() - c0 + cpu
    return suite


def _run_studies(suite: SuiteResult, cases: list[Case], mode: str, seed: int, progress: bool,
                 on_study: StudyCallback | None, executor) -> float:
    """The studies of ``cases`` into ``suite``, each a cell on ``executor``; the CPU seconds of the cells."""
    from .. import sweep
    from ..study_render import current_variant

    skipped_names = {n for n, _ in suite.skipped}
    ran_in = {r.case: r.variant for r in suite.results}
    planned_mono = {r.case for r in suite.results if "_mono" in r.variant
                    and any(d["topic"] == "variant" and d["source"] == "auto" for d in r.model.get("decisions", []))}
    cells = [StudyCell(s, c, mode, seed, ran_in.get(c.name) or current_variant(), c.name in planned_mono)
             for c in cases if c.name not in skipped_names for s in STUDIES if s in c.studies]
    bar = _Bar([f"{cell.study} {cell.case.name}" for cell in cells], "studies", "study", progress)

    def finished(done: int, total: int, run: StudyRun) -> None:
        bar.done(f"{run.study} {run.case}")
        if on_study is not None:
            on_study(run.study, run.case, run.seconds)

    runs = sweep.run_cells(cells, study_case, executor=executor, progress=finished)
    bar.close()
    for run in runs:
        suite.studies.setdefault(run.study, {})[run.case] = run.figures
        suite.study_seconds.setdefault(run.study, {})[run.case] = run.seconds
        suite.study_cpu_seconds.setdefault(run.study, {})[run.case] = run.cpu_seconds
    return sum(run.cpu_seconds for run in runs)


# --- the studies ------------------------------------------------------------------------------------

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
        rms, se = rms_with_stderr(rel_errors(m.per_pass, a))
        errs.append(rms)
        ses.append(se)
    from ..charts import fit_loglog_slope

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
            t, t_se = mean_with_stderr(m.pass_seconds[1:])  # pass 0: the warm-up
            e, e_se = rms_with_stderr(rel_errors(m.per_pass[1:], a))
            for key, v in (("seconds", t), ("seconds_stderr", t_se), ("rms_rel_error", e),
                           ("rms_rel_error_stderr", e_se)):
                point[key].append(v)
        out[label] = point
    return out


#: The studies a case may ask for (its ``studies`` field), by name.
STUDIES = {"convergence": convergence_study, "speed_accuracy": speed_accuracy_study}
