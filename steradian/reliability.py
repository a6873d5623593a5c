"""Whether a pixel's error bar can be trusted: the ``<layer>_stderr_reliable`` layer (1 or 0).

The standard error s / sqrt(K) over K passes is valid when the pass values are not heavy-tailed.
Where rare light paths carry much of a pixel's light (glossy caustics, small bright lights seen
through glossy reflections), most passes miss them: those pixels read low with a small spread,
and the few passes that catch one read far above the rest. docs/radiometry.md ("Error bars under
heavy tails") measured this on a glossy Cook-Torrance sphere over a Phong floor under an area
light: 71-75 % of the lit pixels within 2 standard errors (Student t: 93.6 %).

The check, per pixel, on the sum of the layer's channels over the K passes:

1. Outlier: Grubbs' test for one outlier [Grubbs1950], one-sided on the largest pass:
   G = (x_max - mean) / s against its critical value at level :data:`ALPHA`,
   G_c = (K - 1) / sqrt(K) sqrt(t^2 / (K - 2 + t^2)), t the 1 - ALPHA / K quantile of Student's t
   with K - 2 degrees of freedom (exact for normal passes, so a pixel of normal passes fails it
   with probability ALPHA). An outlier pixel is flagged.
2. Missed spikes: an outlier pixel's spike is the largest pass's excess over the mean of the
   others, divided by K (what it adds to the pixel's mean). The same rare paths reach the
   neighbours, and a neighbour whose passes all missed them shows no outlier itself: it reads low
   with a small spread. So a pixel is flagged where the mean spike of the (2 :data:`RADIUS` + 1)^2
   neighbourhood exceeds :data:`SPIKE_SHARE` of its own standard error: the light its passes may
   have missed is not small against the error bar it states. A spike that is small against a
   neighbour's error bar (a noisy neighbour, or a spike of normal passes: G_c s / (K - 1) is about
   s / 5 for K = 16, under s / 100 after averaging over 25 pixels) flags nothing more.
   A pixel whose passes all read the same (s = 0) next to an outlier is flagged by this (its stated
   error of 0 is no bound on the light they all missed).

On normal passes the flagged share is ALPHA (test 1; 2 adds almost nothing), checked in
tests/test_samplers.py. Measured (docs/radiometry.md) on the glossy scene: the unflagged pixels
cover near Student t's value; on a light-tailed scene the flag marks a few per cent of the pixels.

K < 4 passes: no test (``None``).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["ALPHA", "MIN_PASSES", "RADIUS", "SPIKE_SHARE", "TailStatistics", "grubbs_critical", "reliable_mask"]

#: Per-pixel level of the outlier test: the share of the pixels of normal passes it flags.
ALPHA = 1e-3
#: The neighbourhood of the missed-spike check, in pixels (2: the 5 x 5 neighbourhood).
RADIUS = 2
#: A pixel is flagged where its neighbourhood's mean spike exceeds this share of its own standard error.
SPIKE_SHARE = 0.5
#: Fewest passes the test needs (Student t with K - 2 >= 2 degrees of freedom).
MIN_PASSES = 4


def grubbs_critical(passes: int, alpha: float = ALPHA) -> float:
    """Grubbs' one-sided critical value for the largest of ``passes`` normal values at level ``alpha``."""
    from scipy import stats

    k = passes
    t = float(stats.t.ppf(1.0 - alpha / k, k - 2))
    return (k - 1) / math.sqrt(k) * math.sqrt(t * t / (k - 2 + t * t))


def reliable_mask(outliers: np.ndarray, spike: np.ndarray | None = None, stderr: np.ndarray | None = None,
                  radius: int = RADIUS, share: float = SPIKE_SHARE) -> np.ndarray:
    """(H, W) bool: the pixel is no outlier and its neighbourhood's mean ``spike`` (the outlier pixels'
    largest-pass excess / K, 0 elsewhere) is at most ``share`` of its ``stderr``; without ``spike``:
    no outlier within ``radius`` pixels (a square neighbourhood)."""
    from scipy import ndimage

    size = 2 * radius + 1
    if spike is None:
        return ndimage.maximum_filter(outliers.astype(np.uint8), size=size, mode="constant") == 0
    near = ndimage.uniform_filter(np.where(outliers, spike, 0.0), size=size, mode="constant")
    return ~outliers & (near <= share * stderr)


class TailStatistics:
    """Running per-pixel statistics of the pass images (``add`` once per pass, as
    :func:`steradian.render.render_passes` does with ``tails``): the count, Welford's mean and M2,
    and the largest pass, of the sum of the first ``channels`` channels."""

    def __init__(self, channels: int | None = None):
        self.channels = channels
        self.n = 0
        self.mean = self.m2 = self.max = None

    def add(self, image) -> None:
        x = np.asarray(image, dtype=np.float64)
        x = (x if x.ndim == 2 else x[..., :self.channels].sum(axis=-1))
        self.n += 1
        if self.mean is None:
            self.mean, self.m2, self.max = x.copy(), np.zeros_like(x), x.copy()
            return
        delta = x - self.mean
        self.mean += delta / self.n
        self.m2 += delta * (x - self.mean)
        np.maximum(self.max, x, out=self.max)

    def _spread(self) -> np.ndarray:
        return np.sqrt(self.m2 / (self.n - 1))

    def outliers(self, alpha: float = ALPHA) -> np.ndarray | None:
        """(H, W) bool: the largest pass fails Grubbs' test; None below :data:`MIN_PASSES` passes."""
        if self.n < MIN_PASSES:
            return None
        s = self._spread()
        with np.errstate(divide="ignore", invalid="ignore"):
            g = np.where(s > 0, (self.max - self.mean) / s, 0.0)
        return g > grubbs_critical(self.n, alpha)

    def reliable(self, alpha: float = ALPHA, radius: int = RADIUS, share: float = SPIKE_SHARE) -> np.ndarray | None:
        """(H, W, 1) float32, 1 where the error bar passed the check (the module's 1 and 2), 0 where it did
        not (None: too few passes)."""
        out = self.outliers(alpha)
        if out is None:
            return None
        k, s = self.n, self._spread()
        rest = (self.mean * k - self.max) / (k - 1)  # the mean of the other passes
        spike = (self.max - rest) / k
        return reliable_mask(out, spike, s / math.sqrt(k), radius, share)[..., None].astype(np.float32)
