"""The stated error of a control-variate irradiance whose shadow rays were never blocked, computed
here independently of steradian.area_sampling: its passes agree exactly, yet an occluder that every
ray missed is not ruled out, so the figure states |E| min(1, q G / Omega_perp), where q is the share
of the light's sampling measure such an occluder may cover at 84.13 % one-sided confidence (the
Gaussian mean + 1 sigma level of Gehrels, ApJ 303, 336, 1986: (1 - q)^rays = P(Z > 1)) and G /
Omega_perp the light's sampled solid angle (or its area bound) over its projected solid angle,
which each test takes from compare.analytic's formulas."""

from __future__ import annotations

from scipy import stats as sps

#: Relative tolerance between the stated bound and this file's: the code reads each light's geometry
#: back from Mitsuba's float32 transforms (a corner at 2 m comes back as 2.00000004), the tests take
#: the exact numbers, so each solid angle differs by a few 2^-24 times its condition number (under
#: 100 for the poses tested): about 1e-6 at most, 1e-5 with a margin. A wrong ingredient moves the
#: bound far more: the 95 % rule of three for q by 63 %, the solid angle for an area-sampled disk's
#: A / d_min^2 by 13-18 % on the coaxial disks tested.
UNSEEN_RTOL = 1e-5

#: P(Z > 1) of a standard normal.
PHI_MINUS_1 = float(sps.norm.sf(1.0))


def unseen_share(rays: int) -> float:
    """q: the largest share of the sampling measure ``rays`` rays all miss at 84.13 %."""
    return 1 - PHI_MINUS_1 ** (1 / rays)


def unseen_error(value: float, sampled_over_perp: float, rays: int) -> float:
    """|value| min(1, q G / Omega_perp)."""
    return abs(float(value)) * min(1.0, unseen_share(rays) * sampled_over_perp)
