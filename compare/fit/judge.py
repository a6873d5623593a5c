"""Verdicts of the fitting study from plain numbers (no Mitsuba, no run module).

- :func:`suffices`: a fit reproduces its reference when its residual is at most the tolerance or
  the reference's own noise.
- :func:`simplest`: the first model that suffices, ordered by free parameter count, then by measured
  render cost, then as listed.
- :func:`coverage`: how often intervals value +- z stderr hold the true value over repeated trials,
  and whether that rate is compatible with the stated level (one-sided binomial test).
"""

from __future__ import annotations

import math

from steradian import brdf_fit

__all__ = ["coverage", "simplest", "suffices"]


def suffices(residual: float, tolerance: float, noise: float = 0.0) -> bool:
    return brdf_fit.suffices(residual, tolerance, noise)


def simplest(fits: list[dict], order: list[str], resolution: float = brdf_fit.COST_RESOLUTION) -> str | None:
    """The simplest of the JSON fits (``model``, ``free``, ``suffices``, ``render_cost`` in ns per lane):
    :func:`steradian.brdf_fit.simplest`."""
    return brdf_fit.simplest([(f["model"], f["free"], f["suffices"], f.get("render_cost")) for f in fits], order,
                             resolution)


def _binom_cdf(k: int, n: int, p: float) -> float:
    return sum(math.comb(n, i) * p**i * (1 - p) ** (n - i) for i in range(k + 1))


def coverage(values: list[float], stderrs: list[float], truth: float, z: float, level: float,
             p_fail: float = 1e-3) -> dict:
    """Intervals ``value +- z stderr`` over trials: how many hold ``truth``, the rate, and the verdict:
    pass unless P(at most that many | coverage = level) < ``p_fail`` (too few covered: intervals too
    narrow) or P(at least that many | level) < p_fail with none missed where misses were due."""
    n = len(values)
    covered = sum(1 for v, s in zip(values, stderrs) if s is not None and abs(v - truth) <= z * s)
    low = _binom_cdf(covered, n, level)
    high = 1 - _binom_cdf(covered - 1, n, level) if covered > 0 else 1.0
    return {"covered": covered, "trials": n, "rate": covered / n if n else float("nan"), "level": level,
            "p_low": low, "p_high": high, "pass": bool(low >= p_fail and high >= p_fail)}
