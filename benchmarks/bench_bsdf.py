"""Render time of steradian's ``phong`` and ``blinn`` against Mitsuba's ``roughplastic``.

Usage::

    .venv/bin/python benchmarks/bench_bsdf.py [--res 256] [--spp 16] [--repeats 11] [--warm-cache]

The sphere scene of ``_timing.py`` with the sphere's BSDF swapped:
``roughplastic`` (C++, alpha 0.2, the baseline), ``phong`` and ``blinn``
(Python/Dr.Jit, exponent 30, traced into the same megakernel), at equal
resolution and spp, in ``llvm_ad_rgb``, all in this one process. What
"compile", "min" and "median" mean is in ``_timing.py``.
"""

from __future__ import annotations

import sys

import _timing


def bsdfs(mi):
    diffuse = {"type": "rgb", "value": [0.5, 0.2, 0.2]}
    return ({
        "roughplastic": {"type": "roughplastic", "alpha": 0.2, "diffuse_reflectance": diffuse},
        "phong": {"type": "phong", "exponent": 30.0, "diffuse_reflectance": diffuse},
        "blinn": {"type": "blinn", "exponent": 30.0, "diffuse_reflectance": diffuse},
    }, {"phong": "roughplastic", "blinn": "roughplastic"})


if __name__ == "__main__":
    sys.exit(_timing.main("bench_bsdf", __doc__, bsdfs, "roughplastic", width=14))
