"""Gauss-Legendre quadrature, the one helper every numerical integral of the
project uses (closed-form checks in :mod:`steradian.compare.analytic`, the
stability atlas's cells in :mod:`steradian.compare.stability.warp`).

Public API: :func:`gauss_legendre`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["gauss_legendre"]


def gauss_legendre(n, a=-1.0, b=1.0):
    """``n``-point Gauss-Legendre nodes and weights on [a, b] (the weights sum to b - a)."""
    x, w = np.polynomial.legendre.leggauss(int(n))
    half = 0.5 * (b - a)
    return half * x + 0.5 * (b + a), half * w
