"""A target standard error without optional stopping: a pilot, then a fresh run of the planned size.

Why two stages: stopping a run when its running standard error first drops below the target E
picks the moment the error *estimate* happens to be small, which biases both the estimate and its
error bar (optional stopping; the running sample variance is correlated with the running mean
for skewed integrands, and its low excursions are exactly where the run stops). Stein's two-stage
design [Stein1945] avoids it: a pilot run estimates the variance; its size fixes the samples of a
second run, whose passes use other seeds and are independent of the pilot; the result and its
standard error come from the second run only (the pilot is not reused). Conditional on its
planned size the second run is an ordinary fixed-size run, so its mean is unbiased and its
standard error s / sqrt(K) over its K passes is the usual one (Student t with K - 1 degrees of
freedom).

The error measured (:func:`relative_error`, dimensionless): the root mean square over every entry
(pixel, point, channel) of the per-entry standard error, divided by the mean absolute value of the
entries. For one number (a flux) it is its relative standard error.

Sizing: the standard error of a mean of n independent samples falls as 1 / sqrt(n), so a pilot of
n_p spp with error e_p plans n = n_p (m e_p / E)^2 spp, where m = :data:`SAFETY` > 1 leaves room
for the noise of both variance estimates (the pilot's over :data:`PILOT_PASSES` passes and the
final one over :data:`FINAL_PASSES`).

Caps (no unbounded work from one number): E >= :data:`MIN_TARGET_ERROR`, the final run at most
``max_spp`` spp (default :data:`DEFAULT_MAX_SPP`) and at most ``max_seconds`` (default
:data:`DEFAULT_MAX_SECONDS`, from the pilot's seconds per spp). A capped run reports the error it
reached and says which cap stopped it.

A run of a fixed size (no --target-error) is bounded the same way: :func:`plan_run` times a few
probes (their own seeds, thrown away) when the run is not small, says the planned work (samples,
passes, estimated time) on the terminal when it is estimated over :data:`ANNOUNCE_SECONDS`, and with
``--max-seconds`` cuts the run to the spp that fit, as the final run of a target is cut: the result is
written and marked (:class:`RunPlan`), not refused.

Public API: :func:`run_to_target`, :class:`TargetResult`, :func:`relative_error`,
:func:`check_target`, :func:`pilot_seed`, :func:`plan_run`, :class:`RunPlan`,
:func:`check_max_seconds`, the constants, :class:`TargetError`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .errors import SteradianError

__all__ = ["ANNOUNCE_SECONDS", "DEFAULT_MAX_SECONDS", "DEFAULT_MAX_SPP", "FINAL_PASSES", "MIN_TARGET_ERROR",
           "PILOT_PASSES", "PROBE_SECONDS", "SAFETY", "UNPROBED_PASSES", "UNPROBED_SAMPLES", "UNPROBED_SPP", "RunPlan",
           "TargetError", "TargetResult", "check_max_seconds", "check_target", "pilot_seed", "plan_run",
           "relative_error", "run_to_target"]

#: The smallest target accepted: 1e-5 relative error needs about 10^10 / (relative variance) samples.
MIN_TARGET_ERROR = 1e-5
#: Default caps of the final run: samples per pixel (or per point) and wall-clock seconds.
DEFAULT_MAX_SPP = 2**20
DEFAULT_MAX_SECONDS = 600.0
#: Passes of the pilot (its variance estimate has PILOT_PASSES - 1 degrees of freedom) and of the final
#: run (its error bar is Student t with FINAL_PASSES - 1 degrees of freedom: +-2 sigma covers 94.6 %).
PILOT_PASSES = 32
FINAL_PASSES = 32
#: Factor on the pilot's error when sizing the final run (1.4^2 = 1.96 x the samples of the point
#: estimate). The reported error over the target is then sqrt(F) / 1.4 with F an F(31, 31) variate
#: (the ratio of the two variance estimates, each chi-square / dof), so it exceeds the target with
#: probability P(F > 1.96) = 0.033 (scipy.stats.f.sf(1.96, 31, 31)).
SAFETY = 1.4
#: Pass index of the timing run's base seed (after the pilot's, below 2^32 passes of the final run's).
_TIMING_INDEX = 2**31 + 2**30
#: The timing run's spp, at most this many times the pilot's spp per pass.
_TIMING_GROWTH = 64
#: Pass index of the pilot's base seed: pass_seed(seed, 2^31). Pass seeds are seed + i * (odd stride)
#: mod 2^32, so the pilot's passes seed + (2^31 + j) * stride never meet the final run's seed + i * stride
#: for i, j < 2^31 (steradian.render.pass_seed).
_PILOT_INDEX = 2**31


class TargetError(SteradianError):
    """A target error or cap out of range."""


def check_target(target: float, max_spp: int = DEFAULT_MAX_SPP, max_seconds: float = DEFAULT_MAX_SECONDS) -> None:
    """One-line refusals naming the option and its range."""
    if not MIN_TARGET_ERROR <= target < 1 or math.isnan(target):
        raise TargetError(f"--target-error {target:g}: allowed range {MIN_TARGET_ERROR:g} <= E < 1")
    if not FINAL_PASSES <= max_spp <= 2**32 - 1:
        raise TargetError(f"--max-spp {max_spp}: allowed range {FINAL_PASSES} (one spp per final pass) to 2^32 - 1")
    check_max_seconds(max_seconds)


def pilot_seed(seed: int) -> int:
    """The base seed of the pilot's passes (disjoint from the final run's, see :data:`_PILOT_INDEX`)."""
    from .render import pass_seed

    return pass_seed(seed, _PILOT_INDEX)


def relative_error(mean, stderr) -> float:
    """sqrt(mean of stderr^2) / mean of |mean| over every entry (dimensionless); 0 for an exact zero
    result, inf when the standard error is unknown (None) or the mean is 0 with a nonzero error."""
    if stderr is None:
        return math.inf
    m = np.abs(np.asarray(mean, np.float64))
    s = np.asarray(stderr, np.float64)
    rms = float(np.sqrt(np.mean(s**2)))
    scale = float(np.mean(m))
    if rms == 0:
        return 0.0
    return rms / scale if scale > 0 else math.inf


@dataclass
class TargetResult:
    """What :func:`run_to_target` did; ``result`` is the final run's (the caller's object)."""

    result: object
    target: float
    achieved: float
    pilot_spp: int
    pilot_error: float
    pilot_seconds: float
    planned_spp: int  # what the target asks for, before the caps
    spp: int  # the final run's
    passes: int
    capped_by: str | None  # "--max-spp N" or "--max-seconds T", or None

    @property
    def met(self) -> bool:
        return self.achieved <= self.target

    def header(self) -> dict:
        """Header / JSON fields (finite numbers only: an unknown error is written as null)."""
        finite = (lambda x: x if math.isfinite(x) else None)
        return {"target_error": self.target, "achieved_error": finite(self.achieved), "target_met": self.met,
                "target_error_meaning": "rms over entries of the standard error / mean |value| (relative)",
                "pilot": {"spp": self.pilot_spp, "passes": PILOT_PASSES, "error": finite(self.pilot_error),
                          "seconds": self.pilot_seconds, "reused": False},
                "planned_spp": self.planned_spp, "final_spp": self.spp, "final_passes": self.passes,
                "capped_by": self.capped_by}

    def message(self) -> str:
        """One line: target, achieved, samples; a cap or a miss says so."""
        line = (f"target error {self.target:g}: achieved {self.achieved:.3g} with {self.spp} spp in {self.passes} "
                f"passes (pilot {self.pilot_spp} spp, error {self.pilot_error:.3g}, not reused)")
        if self.capped_by:
            line += f"; capped by {self.capped_by} (the target asked for {self.planned_spp} spp)"
        if not self.met:
            line += "; TARGET NOT MET" + ("" if self.capped_by else " (the final run's error estimate came out above "
                                          "the target: probability 0.033 by design, SAFETY)")
        return line


#: measure(spp, passes, seed) -> (result, mean, stderr, seconds, complete): one fixed-size run; complete is
#: False when Ctrl-C cut it short (a cut pilot stops everything: KeyboardInterrupt).
Measure = Callable[[int, int, int], tuple]


def _planned_spp(pilot_spp: int, pilot_error: float, target: float, passes: int) -> int:
    if pilot_error == 0:
        return passes  # an exact (or black) result: the smallest final run
    if not math.isfinite(pilot_error):
        return 2**62  # no error estimate: as many as the caps allow
    n = math.ceil(pilot_spp * (SAFETY * pilot_error / target) ** 2)
    return max(passes, -(-n // passes) * passes)  # a multiple of the passes: equal passes


def _spp_in_time(measure: Measure, seed: int, planned: int, passes: int, pilot_spp: int, pilot_seconds: float,
                 max_seconds: float) -> int:
    """The final run's spp that fits ``max_seconds`` (less the pilot's time), a multiple of ``passes``.

    A pass's time is spp x cost + overhead; the pilot's passes are small, so their overhead would
    make a large final run look slow. Scaling a whole pilot pass by spp over-estimates the time (it
    scales the overhead too); when that estimate is within the cap it is used, else one timing pass
    of the final run's spp per pass (at most 64 x the pilot's) is run with its own seed, thrown away
    (not reused: it only measures time), and scaled by spp."""
    from .render import pass_seed

    left = max_seconds - pilot_seconds
    per_pass = pilot_seconds / PILOT_PASSES  # seconds of one pilot pass of pilot_spp / PILOT_PASSES spp
    pilot_per_pass = pilot_spp // PILOT_PASSES
    per_spp = per_pass / pilot_per_pass
    if passes * per_pass + planned * per_spp <= left:
        return planned
    n1 = max(1, min(planned // passes, _TIMING_GROWTH * pilot_per_pass))
    _, _, _, t1, complete = measure(n1, 1, pass_seed(seed, _TIMING_INDEX))
    if not complete:
        raise KeyboardInterrupt
    left -= t1
    fit = int(left / max(t1 / n1, 1e-12))  # t1 / n1 includes one pass's overhead: a safe side
    return max(0, fit) // passes * passes


def run_to_target(measure: Measure, target: float, seed: int, pilot_spp: int, passes: int = FINAL_PASSES,
                  max_spp: int = DEFAULT_MAX_SPP, max_seconds: float = DEFAULT_MAX_SECONDS) -> TargetResult:
    """Pilot of ``pilot_spp`` spp (rounded up to whole :data:`PILOT_PASSES` passes) with seeds from
    :func:`pilot_seed`; then a final run of the planned spp in ``passes`` passes from ``seed``.
    The final run's spp: the plan, capped by ``max_spp`` and by ``max_seconds`` less the pilot's
    time (:func:`_spp_in_time`)."""
    check_target(target, max_spp, max_seconds)
    if passes < 2:
        raise TargetError(f"--passes {passes}: a target error needs at least 2 passes (a standard error)")
    pilot_spp = max(PILOT_PASSES, -(-pilot_spp // PILOT_PASSES) * PILOT_PASSES)
    _, p_mean, p_stderr, p_seconds, complete = measure(pilot_spp, PILOT_PASSES, pilot_seed(seed))
    if not complete:
        raise KeyboardInterrupt
    pilot_error = relative_error(p_mean, p_stderr)
    planned = _planned_spp(pilot_spp, pilot_error, target, passes)
    spp, capped_by = planned, None
    by_time = _spp_in_time(measure, seed, planned, passes, pilot_spp, p_seconds, max_seconds)
    if spp > max_spp:
        spp, capped_by = max_spp // passes * passes, f"--max-spp {max_spp}"
    if spp > by_time:
        spp, capped_by = max(passes, by_time), f"--max-seconds {max_seconds:g}"
    result, mean, stderr, _, _ = measure(spp, passes, seed)
    return TargetResult(result, target, relative_error(mean, stderr), pilot_spp, pilot_error, p_seconds,
                        planned, spp, passes, capped_by)


# --- a run of a fixed size: its planned work said before it starts, and --max-seconds -------------------

#: A run estimated longer than this says its planned work on the terminal before it starts.
ANNOUNCE_SECONDS = 60.0
#: Runs this small are not probed: at most this many samples (pixels x spp, where the caller knows its
#: samples per spp) and :data:`UNPROBED_PASSES` passes. Measured on a shared two-core machine:
#: scenes/lights/point.xml at 256 x 256 renders 3.2e6 samples per second in scalar_rgb (path tracing,
#: 2 threads) and about 2e7 in llvm_ad_rgb, so 2^22 samples take seconds, not a minute, unless a
#: scene is 15 times slower per sample than that one.
UNPROBED_SAMPLES = 2**22
#: ... and passes (each costs a launch, milliseconds).
UNPROBED_PASSES = 64
#: Without samples per spp (measure commands): runs of at most this many spp are not probed.
UNPROBED_SPP = 1024
#: The probe grows its spp by this factor until one probe takes :data:`PROBE_SECONDS` (or reaches a
#: 16th of the run).
_PROBE_GROWTH = 4
PROBE_SECONDS = 0.25
#: Pass index of the probes' seeds (after the pilot's and the timing run's): the run itself keeps its
#: seeds, so a probed run is the run it would have been without the probe.
_PROBE_INDEX = 2**31 + 2**30 + 2**29


@dataclass
class RunPlan:
    """What :func:`plan_run` decided for a fixed-size run: the spp and passes to run, and why."""

    spp: int  # to run
    passes: int
    asked_spp: int
    asked_passes: int
    samples_per_spp: int | None  # pixels (render), or None where the caller does not say
    estimated_seconds: float | None  # of the asked run; None: not probed (a small run)
    probe_spp: int = 0
    probe_seconds: float = 0.0
    capped_by: str | None = None  # "--max-seconds T", or None

    @property
    def capped(self) -> bool:
        return self.capped_by is not None

    def announce(self) -> bool:
        """Whether the run is said on the terminal before it starts: estimated over a minute, or capped."""
        return self.capped or (self.estimated_seconds is not None and self.estimated_seconds > ANNOUNCE_SECONDS)

    def line(self) -> str:
        """The planned work in one line (samples, passes, estimated time and where it comes from)."""
        work = (f"{self.samples_per_spp} pixels x {self.asked_spp} spp = {self.samples_per_spp * self.asked_spp:.3g} "
                f"samples" if self.samples_per_spp else f"{self.asked_spp} spp") + f" in {_passes(self.asked_passes)}"
        line = (f"planned work: {work}, estimated {_duration(self.estimated_seconds)} (from a timed probe of "
                f"{self.probe_spp} spp, {self.probe_seconds:.2g} s)")
        if self.capped:
            line += (f"; capped by {self.capped_by}: {self.spp} spp in {_passes(self.passes)} are run, the result "
                     "says so")
        return line

    def capped_note(self) -> str:
        """What a result that --max-seconds cut says after the run (empty for a run as asked)."""
        if not self.capped:
            return ""
        return (f"capped by {self.capped_by}: {self.spp} spp in {_passes(self.passes)} of the {self.asked_spp} spp in "
                f"{_passes(self.asked_passes)} asked (estimated {_duration(self.estimated_seconds)})")

    def header(self) -> dict:
        """Header / JSON fields of a capped run (none for a run as asked)."""
        if not self.capped:
            return {}
        return {"budget": {"capped_by": self.capped_by, "asked_spp": self.asked_spp,
                           "asked_passes": self.asked_passes, "spp": self.spp, "passes": self.passes,
                           "estimated_seconds_asked": self.estimated_seconds,
                           "meaning": "the asked run was estimated longer than --max-seconds (from a timed probe, "
                                      "thrown away): fewer spp were run, the standard errors are those of the run "
                                      "that was made"}}


def _passes(n: int) -> str:
    return f"{n} pass" + ("" if n == 1 else "es")


def _duration(seconds: float | None) -> str:
    if seconds is None:
        return "unknown"
    if seconds < 120:
        return f"{seconds:.3g} s"
    if seconds < 7200:
        return f"{seconds / 60:.3g} min"
    if seconds < 2 * 86400:
        return f"{seconds / 3600:.3g} h"
    return f"{seconds / 86400:.3g} days"


def check_max_seconds(max_seconds: float | None) -> None:
    """``--max-seconds``: None (not given) or 0 < T <= a week; else one line."""
    if max_seconds is not None and (not 0 < max_seconds <= 7 * 86400 or math.isnan(max_seconds)):
        raise TargetError(f"--max-seconds {max_seconds:g}: allowed range 0 < T <= 604800 (a week)")


def plan_run(measure: Measure, spp: int, passes: int, seed: int, max_seconds: float | None = None,
             samples_per_spp: int | None = None, keep=None) -> RunPlan:
    """The size of a fixed run of ``spp`` in ``passes`` (``measure`` as for :func:`run_to_target`).

    A run larger than :data:`UNPROBED_SAMPLES` samples (or :data:`UNPROBED_SPP` spp when
    ``samples_per_spp`` is None) or :data:`UNPROBED_PASSES` passes is timed first by probes with
    their own seeds, thrown away: a warm-up of 1 spp (it compiles the kernel, which the run then
    reuses), 1 spp (time o + c), then spp growing 4-fold (2-fold when the 1-spp probe took
    :data:`PROBE_SECONDS` already) to m (o + m c) until a probe takes :data:`PROBE_SECONDS` and
    4 x the 1-spp probe (or m reaches a 16th of the run), timed twice: a probe's count may have
    compiled a kernel of its own (a sampler chosen by count), and where the second time is under
    half the first the growth goes on; the 1-spp time is the least of three. Its time is then passes x o + spp x c (o: a pass's own
    cost, c: a spp's), an upper estimate where a call's set-up is part of o, and a low one where the
    cost per spp grows with the spp of a call (measured below, docs/radiometry.md). With
    ``max_seconds`` (--max-seconds) a run estimated longer is cut to the spp (and at most the
    passes) that fit, as ``--target-error`` cuts its final run: the result is written and says so
    (:meth:`RunPlan.header`). ``keep(n) -> count``:
    the largest count <= n per pass that the sampler keeps (orthogonal, ldsampler)."""
    from .render import pass_seed

    check_max_seconds(max_seconds)
    plan = RunPlan(spp, passes, spp, passes, samples_per_spp, None)
    small = (spp * samples_per_spp <= UNPROBED_SAMPLES if samples_per_spp else spp <= UNPROBED_SPP)
    if small and passes <= UNPROBED_PASSES:
        return plan
    index = iter(range(_PROBE_INDEX, _PROBE_INDEX + 2**16))

    def probe(n: int) -> float:
        _, _, _, seconds, complete = measure(n, 1, pass_seed(seed, next(index)))
        if not complete:
            raise KeyboardInterrupt
        return float(seconds)

    warm = probe(1)  # warm-up: the kernel's compilation
    t1 = probe(1)
    spent = warm + t1
    t1 = min(warm, t1)  # either may have compiled (measured: the second 1-spp call of a measurement did)
    m, tm = 1, t1
    top = max(1, spp // 16)  # a probe is at most a 16th of the run
    goal = max(PROBE_SECONDS, 4 * t1)  # the spp's share of a probe at least 3 x its fixed cost
    # A 1-spp probe that is slow already (a huge film, a costly set-up) grows by 2, not 8: each probe
    # costs about its spp x the 1-spp time.
    growth = _PROBE_GROWTH if t1 < PROBE_SECONDS else 2
    while True:
        while tm < goal and m * growth <= top:
            m *= growth
            tm = probe(m)
            spent += tm
        if m == 1 or tm < goal:
            break  # the probe cannot grow further
        again = probe(m)  # a probe's count may have compiled a kernel of its own (a sampler chosen by count)
        spent += again
        if again >= tm / 2:
            tm = min(tm, again)
            break
        tm = again  # it was the compilation: grow on
    if t1 < PROBE_SECONDS:  # the fixed cost once more, after every compilation (cheap where it is small)
        again = probe(1)
        spent += again
        t1 = min(t1, again)
    per_spp = max((tm - t1) / (m - 1), 0.0) if m > 1 else t1
    per_pass = max(t1 - per_spp, 0.0) if m > 1 else 0.0
    seconds = passes * per_pass + spp * per_spp
    plan.estimated_seconds = seconds
    plan.probe_spp, plan.probe_seconds = m, tm
    if max_seconds is None or plan.estimated_seconds <= max_seconds:
        return plan
    left = max(max_seconds - spent, 0.0)
    k = min(passes, max(min(passes, 2), int(left / max(per_pass + per_spp, 1e-12))))
    n = int((left - k * per_pass) / max(per_spp, 1e-12))
    per = max(1, min(spp, max(n, k)) // k)
    if keep is not None:
        per = keep(per)
    plan.spp, plan.passes = per * k, k
    plan.capped_by = f"--max-seconds {max_seconds:g}"
    return plan
