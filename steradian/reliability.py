"""Whether a pixel's error bar can be trusted: the ``<layer>_stderr_reliable`` layer (1 or 0).

The standard error s / sqrt(K) over K passes is valid when the pass values are not heavy-tailed.
Where rare light paths carry much of a pixel's light (glossy caustics, small bright lights seen
through glossy reflections), most passes miss them: those pixels read low with a small spread,
and the few passes that catch one read far above the rest. docs/radiometry.md ("Error bars under
heavy tails") measured this on a glossy Cook-Torrance sphere over a Phong floor under an area
light: 75-78 % of the lit pixels within 2 standard errors (Student t: 93.6 %), mean z -0.9.

The check, per pixel, on the sum of the layer's channels over the K passes:

1. Grubbs' test for one outlier [Grubbs1950], one-sided on the largest pass: G = (x_max - mean) / s
   against its critical value at level :data:`ALPHA`,
   G_c = (K - 1) / sqrt(K) sqrt(t^2 / (K - 2 + t^2)), t the 1 - ALPHA / K quantile of Student's t
   with K - 2 degrees of freedom (exact for normal passes; a pass of n samples is a mean of n, so
   light-tailed pixels are near normal).
2. The flag is spread to the 3 x 3 neighbours (:data:`RADIUS`): the same rare paths reach a
   pixel's neighbours, and a neighbour whose passes all missed them shows no outlier itself (it
   reads low with a small spread, the pixels that make the error bars too small). Measured
   (docs/radiometry.md): the outlier pixels alone are those whose error bars *do* cover (a caught
   spike inflates s), so flagging only them lowers the coverage of the rest; with the neighbours
   the unflagged pixels' coverage comes near Student t's.

K < 4 passes: no test (``None``).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["ALPHA", "RADIUS", "TailStatistics", "grubbs_critical", "reliable_mask"]

#: Per-pixel level of the outlier test: the share of pixels of a light-tailed image flagged by the
#: test itself (before the neighbours are added; measured on scenes/lights/area.xml in docs/radiometry.md).
ALPHA = 1e-4
#: The flag's spread, in pixels (1: the 3 x 3 neighbourhood).
RADIUS = 2
#: Fewest passes the test needs (Student t with K - 2 >= 2 degrees of freedom).
MIN_PASSES = 4


def grubbs_critical(passes: int, alpha: float = ALPHA) -> float:
    """Grubbs' one-sided critical value for the largest of ``passes`` normal values at level ``alpha``."""
    from scipy import stats

    k = passes
    t = float(stats.t.ppf(1.0 - alpha / k, k - 2))
    return (k - 1) / math.sqrt(k) * math.sqrt(t * t / (k - 2 + t * t))


def reliable_mask(outliers: np.ndarray, radius: int = RADIUS) -> np.ndarray:
    """(H, W) bool: no outlier within ``radius`` pixels (a square neighbourhood)."""
    from scipy import ndimage

    spread = ndimage.maximum_filter(outliers.astype(np.uint8), size=2 * radius + 1, mode="constant")
    return spread == 0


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

    def outliers(self, alpha: float = ALPHA) -> np.ndarray | None:
        """(H, W) bool: the largest pass fails Grubbs' test; None below :data:`MIN_PASSES` passes."""
        if self.n < MIN_PASSES:
            return None
        s = np.sqrt(self.m2 / (self.n - 1))
        with np.errstate(divide="ignore", invalid="ignore"):
            g = np.where(s > 0, (self.max - self.mean) / s, 0.0)
        return g > grubbs_critical(self.n, alpha)

    def reliable(self, alpha: float = ALPHA, radius: int = RADIUS) -> np.ndarray | None:
        """(H, W, 1) float32, 1 where the error bar passed the check, 0 where it did not (None: too few passes)."""
        out = self.outliers(alpha)
        if out is None:
            return None
        return reliable_mask(out, radius)[..., None].astype(np.float32)
