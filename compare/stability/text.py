"""How the atlas's tables write a set of measured values in words."""

from __future__ import annotations

__all__ = ["span"]


def span(values, unit="") -> str:
    """The smallest and largest of ``values`` ("1e-06 m to 0.1 m"), or the one value."""
    v = sorted(set(values))
    f = (lambda x: f"{x:g}{unit}")
    return f(v[0]) if len(v) == 1 else f"{f(v[0])} to {f(v[-1])}"
