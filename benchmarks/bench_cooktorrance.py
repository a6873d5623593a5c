"""Render time of steradian's ``cooktorrance`` against Mitsuba's ``roughconductor``.

Usage::

    .venv/bin/python benchmarks/bench_cooktorrance.py [--res 256] [--spp 16] [--repeats 11] [--warm-cache]

The sphere scene of ``_timing.py`` with the sphere's BSDF swapped between
the C++ ``roughconductor`` (the baseline) and the Python/Dr.Jit
``cooktorrance`` with the same model (Smith masking, measured gold
``material="Au"``, visible-normal sampling), for Beckmann and GGX at alpha
0.2, at equal resolution and spp, in ``llvm_ad_rgb``, in this one process.
Each ratio is against ``roughconductor`` with the same distribution. What
"compile", "min" and "median" mean is in ``_timing.py``.
"""

from __future__ import annotations

import sys

import _timing


def bsdfs(mi):
    model = {"alpha": 0.2, "material": "Au"}
    out, baseline_of = {}, {}
    for dist in ("beckmann", "ggx"):
        out[f"roughconductor/{dist}"] = {"type": "roughconductor", "distribution": dist, **model}
        out[f"cooktorrance/{dist}"] = {"type": "cooktorrance", "distribution": dist, **model}
        baseline_of[f"cooktorrance/{dist}"] = f"roughconductor/{dist}"
    return out, baseline_of


if __name__ == "__main__":
    sys.exit(_timing.main("bench_cooktorrance", __doc__, bsdfs, "roughconductor"))
