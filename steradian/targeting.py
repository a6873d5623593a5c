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

Public API: :func:`run_to_target`, :class:`TargetResult`, :func:`relative_error`,
:func:`check_target`, :func:`pilot_seed`, the constants, :class:`TargetError`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .errors import SteradianError

__all__ = ["DEFAULT_MAX_SECONDS", "DEFAULT_MAX_SPP", "FINAL_PASSES", "MIN_TARGET_ERROR", "PILOT_PASSES", "SAFETY",
           "TargetError", "TargetResult", "check_target", "pilot_seed", "relative_error", "run_to_target"]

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
    if not 0 < max_seconds <= 7 * 86400 or math.isnan(max_seconds):
        raise TargetError(f"--max-seconds {max_seconds:g}: allowed range 0 < T <= 604800 (a week)")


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
