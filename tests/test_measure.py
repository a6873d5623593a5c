"""steradian.measure: irradiance probes, intensity maps, flux, and the
``steradian measure`` command line (bad input included)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import steradian
from steradian import measure

# float32 precision: Mitsuba computes in float32; a few ulps of relative error
# accumulate through the inverse-square law and the cosine.
F32_RTOL = 8 * np.finfo(np.float32).eps


def _point_scene(mi, pos=(0.0, 0.0, 2.0), intensity=3.0):
    return mi.load_dict({"type": "scene", "light": {"type": "point", "position": list(pos),
                                                    "intensity": {"type": "rgb", "value": intensity}}})


def test_probes_point_light_exact(mi_rgb):
    """E = I h / d^3 (inverse-square cosine law) to float32 precision, zero stderr."""
    mi = mi_rgb
    scene = _point_scene(mi)
    P = np.array([[0, 0, 0], [1, 0, 0], [2, 1, 0], [-3, 0.5, 0]], float)
    N = np.tile([0, 0, 1.0], (4, 1))
    r = measure.irradiance_probes(scene, P, N)
    d = np.linalg.norm(P - [0, 0, 2], axis=1)
    expected = 3.0 * 2.0 / d ** 3
    assert r.exact and np.all(r.stderr == 0)
    np.testing.assert_allclose(r.mean, np.repeat(expected[:, None], 3, 1), rtol=F32_RTOL)
    # A wrong law (1/d^2 without the cosine) is caught by the same check.
    assert not np.allclose(r.mean[:, 0], 3.0 / d ** 2, rtol=F32_RTOL)


def test_probes_disk_light_converges(mi_rgb):
    """Lambertian disk: E = pi L R^2 / (R^2 + h^2) (Howell's catalogue)."""
    mi = mi_rgb
    T = mi.ScalarTransform4f
    R, h, L = 0.5, 1.0, 2.0
    scene = mi.load_dict({"type": "scene", "disk": {
        "type": "disk", "to_world": T().translate([0, 0, h]).scale(R) @ T().rotate([1, 0, 0], 180),
        "emitter": {"type": "area", "radiance": {"type": "rgb", "value": L}}}})
    r = measure.irradiance_probes(scene, [[0, 0, 0]], [[0, 0, 1]], spp=1024, passes=8, seed=1)
    expected = math.pi * L * R ** 2 / (R ** 2 + h ** 2)
    assert not r.exact and r.stderr[0, 0] > 0
    # 4 sigma of the pass-to-pass standard error (8 passes): a false alarm ~1e-4.
    assert abs(r.mean[0, 0] - expected) < 4 * r.stderr[0, 0]
    assert r.stderr[0, 0] < 0.01 * expected
