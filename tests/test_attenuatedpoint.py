"""attenuatedpoint: an isotropic point light with the classic decay 1/(a + b r + c r^2).

The decay is OpenGL's constant, linear and quadratic attenuation (Segal &
Akeley, The OpenGL Graphics System 1.x, sec. 2.14.1 [SegalAkeley]).

References (docs/references.md): [SegalAkeley] M. Segal, K. Akeley, The OpenGL
Graphics System: A Specification, versions 1.x, sec. 2.14.1.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from steradian import exr, paths
from steradian.render import load_scene, nonphysical_notes

EPS32 = float(np.finfo(np.float32).eps)
POS = [0.4, -0.3, 2.2]


def flat(mi, v):
    return {"type": "spectrum", "value": v} if mi.is_spectral else {"type": "rgb", "value": v}


def scene_with(mi, light, integrator="direct", res=16):
    return mi.load_dict({
        "type": "scene", "integrator": {"type": integrator},
        "sensor": {"type": "perspective", "fov": 50,
                   "to_world": mi.ScalarTransform4f().look_at(origin=[0, -3, 2.5], target=[0, 0, 0.3], up=[0, 0, 1]),
                   "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"}},
                   "sampler": {"type": "independent", "sample_count": 8}},
        "floor": {"type": "rectangle", "to_world": mi.ScalarTransform4f().scale(5), "bsdf": {"type": "diffuse"}},
        "ball": {"type": "sphere", "center": [0.2, 0.3, 0.6], "radius": 0.5, "bsdf": {"type": "diffuse"}},
        "light": light})


@pytest.mark.parametrize("integrator", ["direct", "path"])
def test_inverse_square_renders_like_mitsuba_point(mi_rgb, integrator):
    mi = mi_rgb
    ours = np.array(mi.render(scene_with(mi, {"type": "attenuatedpoint", "position": POS, "intensity": flat(mi, 7.0)},
                                           integrator), seed=3), dtype=np.float64)
    theirs = np.array(mi.render(scene_with(mi, {"type": "point", "position": POS, "intensity": flat(mi, 7.0)},
                                             integrator), seed=3), dtype=np.float64)
    assert theirs.mean() > 0
    # same seed, same samples: equal up to float32 rounding of I/r^2 computed in another
    # order (a few eps per light evaluation, relative to the pixel's value)
    assert np.abs(ours - theirs).max() <= 32 * EPS32 * theirs.max()
    # the check can fail: 1 % more intensity is far outside it
    assert np.abs(1.01 * ours - theirs).max() > 32 * EPS32 * theirs.max()


def test_light_tracing_matches_mitsuba_point(mi_rgb):
    """What ptracer uses: sample_ray starts at the light, carries the weight of Mitsuba's
    point (4 pi I, float32), and its directions are uniform on the sphere (chi-square)."""
    import drjit as dr
    from mitsuba.chi2 import ChiSquareTest, SphericalDomain

    mi = mi_rgb
    ours = mi.load_dict({"type": "attenuatedpoint", "position": POS, "intensity": flat(mi, 7.0)})
    theirs = mi.load_dict({"type": "point", "position": POS, "intensity": flat(mi, 7.0)})
    n = 4096
    u = np.random.default_rng(4).random((5, n)).astype(np.float32)
    args = (mi.Float(0.0), mi.Float(u[0]), mi.Point2f(u[1], u[2]), mi.Point2f(u[3], u[4]))
    (r1, w1), (r2, w2) = ours.sample_ray(*args), theirs.sample_ray(*args)
    assert np.allclose(np.array(r1.o), np.array(r2.o), atol=1e-6)
    w1, w2 = np.array(w1, dtype=np.float64), np.array(w2, dtype=np.float64)
    # the same Phi = 4 pi I per ray, computed in float32 in another order: a few eps
    assert np.allclose(w1, 4 * math.pi * 7.0, rtol=8 * EPS32, atol=0) and np.allclose(w1, w2, rtol=8 * EPS32, atol=0)
    for pdf_value, should_pass in ((1 / (4 * math.pi), True), (None, False)):
        def sample(s):
            return ours.sample_ray(0.0, 0.5, mi.Point2f(s.x, s.y), mi.Point2f(0.5, 0.5))[0].d

        def pdf(d):  # uniform on the sphere, or (the control) the cos-weighted upper hemisphere
            if pdf_value is not None:
                return dr.full(mi.Float, pdf_value, dr.width(d))
            return dr.maximum(d.x, 0.0) / math.pi
        chi2 = ChiSquareTest(domain=SphericalDomain(), sample_func=sample, pdf_func=pdf,
                             sample_dim=2, sample_count=200_000, res=61, ires=8)
        assert chi2.run(quiet=True) == should_pass, chi2.messages


def irradiance(mi, scene, pts):
    import drjit as dr

    si = dr.zeros(mi.SurfaceInteraction3f, len(pts))
    si.p = mi.Point3f(*pts.T.astype(np.float32))
    si.n = mi.Normal3f(0, 0, 1)
    si.sh_frame = mi.Frame3f(si.n)
    if mi.is_spectral:
        si.wavelengths = mi.UnpolarizedSpectrum(450, 500, 600, 700)
    ds, w = scene.sample_emitter_direction(si, mi.Point2f(0.5, 0.5), True)
    return np.array(w * dr.maximum(ds.d.z, 0.0), dtype=np.float64).T


@pytest.mark.parametrize("variant", ["llvm_ad_rgb", "llvm_ad_mono", "llvm_ad_spectral"])
@pytest.mark.parametrize("att", [(0.0, 0.0, 1.0), (1.0, 0.5, 0.25), (0.2, 1.0, 0.0)])
def test_irradiance_follows_decay_function(variant, att):
    import steradian

    mi = steradian.set_variant(variant)
    i = 7.0
    scene = mi.load_dict({"type": "scene", "light": {"type": "attenuatedpoint", "position": POS, "intensity": flat(mi, i),
                                                     "attenuation": mi.ScalarVector3f(*att)}})
    rng = np.random.default_rng(2)
    pts = np.column_stack([rng.uniform(-3, 3, 64), rng.uniform(-3, 3, 64), np.zeros(64)])
    got = irradiance(mi, scene, pts)
    p = pts.astype(np.float32).astype(np.float64)
    r = np.linalg.norm(p - np.array(POS, np.float32), axis=1)
    cos_xi = np.float32(POS[2]) / r
    a, b, c = att
    ref = i * cos_xi / (a + b * r + c * r * r)  # E = I cos(xi) / (a + b r + c r^2)
    # float32: ~8 roundings (r, the polynomial, the division, the cosine) of eps each, x2
    rel = np.abs(got - ref[:, None]) / ref[:, None]
    assert rel.max() < 16 * EPS32
    if att != (0.0, 0.0, 1.0):  # the check can fail: the inverse-square law is rejected
        assert (np.abs(got - (i * cos_xi / r ** 2)[:, None]) / ref[:, None]).max() > 1000 * 16 * EPS32


def test_flux_is_four_pi_i(mi_rgb):
    mi = mi_rgb
    scene = scene_with(mi, {"type": "attenuatedpoint", "position": POS, "intensity": {"type": "rgb", "value": [1, 2, 3]}})
    em = scene.emitters()[0]  # Mitsuba hands back the Python instance
    assert np.allclose(em.flux(), 4 * math.pi * np.array([1, 2, 3]), rtol=1e-12, atol=0)
    assert em.nonphysical is None


def test_cli_render_of_decay_scene_says_nonphysical(tmp_path):
    out = tmp_path / "decay.exr"
    r = subprocess.run([sys.executable, "-m", "steradian", "render", str(paths.scene("lights/decay.xml")),
                        "-o", str(out), "--spp", "4", "--no-preview", "--no-progress", "-D", "res=16"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    notes = exr.read(out).header["nonphysical"]
    assert notes == ["decay 1/(1 + 0.5 r + 0.25 r^2) instead of 1/r^2"]


def test_physical_decay_scene_has_no_note(mi_rgb):
    scene = load_scene(paths.scene("lights/decay.xml"), {"res": "8", "a": "0", "b": "0", "c": "1"})
    assert nonphysical_notes(scene) == []
    scene = load_scene(paths.scene("lights/decay.xml"), {"res": "8"})
    assert len(nonphysical_notes(scene)) == 1


def test_traverse_attenuation_updates_note_and_irradiance(mi_rgb):
    mi = mi_rgb
    scene = mi.load_dict({"type": "scene", "light": {"type": "attenuatedpoint", "position": POS,
                                                     "intensity": flat(mi, 2.0)}})
    pt = np.array([[0.4, -0.3, 0.0]])  # right below: r = 2.2, cos(xi) = 1
    e0 = irradiance(mi, scene, pt)[0, 0]
    params = mi.traverse(scene)
    params["light.attenuation"] = mi.Vector3f(1.0, 0.0, 1.0)
    params.update()
    e1 = irradiance(mi, scene, pt)[0, 0]
    r = np.float32(2.2)
    assert abs(e0 - 2.0 / r ** 2) < 8 * EPS32 * e0
    assert abs(e1 - 2.0 / (1 + r ** 2)) < 8 * EPS32 * e1
    assert scene.emitters()[0].nonphysical == "decay 1/(1 + 0 r + 1 r^2) instead of 1/r^2"


def test_ptracer_refuses_decay(mi_rgb):
    mi = mi_rgb
    scene = scene_with(mi, {"type": "attenuatedpoint", "position": POS, "attenuation": mi.ScalarVector3f(1, 0, 1)},
                       integrator="ptracer", res=8)
    with pytest.raises(Exception) as e:
        mi.render(scene, spp=1)
    # mi.render wraps it ("see above"); the plugin's message is the cause
    assert "cannot be light-traced" in str(e.value.__cause__) and "attenuation" in str(e.value.__cause__)


@pytest.mark.parametrize("bad, words", [
    ({"attenuation": [0.0, 0.0, 0.0]}, "attenuation"),
    ({"attenuation": [-1.0, 0.0, 1.0]}, "attenuation"),
    # a subnormal coefficient: float32 keeps it with fewer digits or flushes it (then 1 / 0 where all are)
    ({"attenuation": [0.0, 0.0, 1e-40]}, "is out of range; each coefficient of 1/(a + b r + c r^2) must be 0 or >="),
    # a > 0 caps the decay at 1 / a: 1000 W/sr over a = 1e-36 would be 1e39 W/sr, beyond float32
    ({"attenuation": [1e-36, 0.0, 1.0], "intensity": 1000.0}, "the decay's peak I / a = 1e+39 is beyond float32"),
    ({"intensity": -1.0}, "intensity"),
    ({"exponent": 2.0}, "exponent"),
    ({"to_world": "T"}, "position or to_world"),
])
def test_bad_input_names_the_parameter(mi_rgb, bad, words):
    mi = mi_rgb
    d = {"type": "attenuatedpoint", "position": POS}
    for k, v in bad.items():
        d[k] = (mi.ScalarVector3f(*v) if k == "attenuation" else
                mi.ScalarTransform4f().translate([0, 0, 1]) if k == "to_world" else v)
    with pytest.raises(RuntimeError) as e:
        mi.load_dict(d)
    last = str(e.value).strip().splitlines()[-1]
    assert "attenuatedpoint" in last and words in last


def test_the_peak_of_a_small_constant_term_is_checked_at_load_and_on_update(mi_rgb):
    """Control for the refusals above: a = 1e-34 under 1000 W/sr peaks at 1e37 W/sr, a float32 number, so
    it loads and the irradiance 1 mm under the light is finite; traversing a to 1e-36 is refused in one
    line naming the allowed range, and the light keeps its state."""
    mi = mi_rgb
    scene = mi.load_dict({"type": "scene", "light": {"type": "attenuatedpoint", "position": POS,
                                                     "intensity": flat(mi, 1000.0),
                                                     "attenuation": mi.ScalarVector3f(1e-34, 0.0, 1.0)}})
    near = np.array([[POS[0], POS[1], POS[2] - 1e-3]])
    assert np.all(np.isfinite(irradiance(mi, scene, near)))
    params = mi.traverse(scene)
    params["light.attenuation"] = mi.Vector3f(1e-36, 0.0, 1.0)
    with pytest.raises(ValueError, match=r"allowed: a >= 2\.9.e-36"):
        params.update()


# --- a receiver approaching the light (docs/stability.md, "Point light, r -> 0") ----------------

FLT_MAX = float(np.finfo(np.float32).max)


def value_at(mi, em, receivers):
    """I / decay at float32 receiver positions (N, 3), as the light returns it through sample_direction."""
    import drjit as dr

    recv = np.asarray(receivers, np.float32)
    it = dr.zeros(mi.Interaction3f, len(recv))
    it.p = mi.Point3f(*[mi.Float(np.ascontiguousarray(recv[:, i])) for i in range(3)])
    return np.asarray(em.sample_direction(it, mi.Point2f(0.5, 0.5))[1][0], np.float64)


def right_near_light(value, expected):
    """The light's answer is right: within 16 float32 eps of a finite expected value (a subtraction, a
    scale, a norm, a reciprocal and a square), or +inf where the expected value exceeds float32."""
    if expected > FLT_MAX:
        return value == math.inf
    return math.isfinite(value) and abs(value / expected - 1.0) <= 16 * EPS32


def test_inverse_square_is_right_or_inf_down_to_the_light(mi_rgb):
    """1/r^2 at the origin down to r = 0: the float32 value where 1/r^2 is finite in float32 (it
    was 0, a black receiver, from r = 1e-25 m: the plain norm squared the offset to 0), +inf beyond
    (as Mitsuba's point), never 0 and never NaN."""
    mi = mi_rgb
    ours = mi.load_dict({"type": "attenuatedpoint", "intensity": 1.0})
    theirs = mi.load_dict({"type": "point", "intensity": 1.0})
    direction = np.array([0.6, 0.0, 0.8])
    for r in (1.0, 1e-3, 1e-10, 1e-19, 6e-20, 5e-20, 1e-20, 1e-25, 1e-30, 1e-38, 1e-44, 0.0):
        recv = (r * direction).astype(np.float32)[None]
        dist = float(np.linalg.norm(recv[0].astype(np.float64)))  # the float32 position's own distance
        expected = 1.0 / dist ** 2 if dist > 0 else math.inf
        v = value_at(mi, ours, recv)[0]
        assert right_near_light(v, expected), (r, v, expected)
        # Mitsuba's point agrees wherever it is right itself: not from 1e-19 m to 6e-20 m, where its
        # r^2 (1e-38 and less) is subnormal in float32 and, on some machines, flushed to 0 (inf
        # measured at 1e-19 m on one, the right value on another)
        if r > 1e-19 or r <= 1e-20:
            assert right_near_light(value_at(mi, theirs, recv)[0], expected), r
    # the check can fail: the old answers (0 at 1e-25 m, a value 1 % off, NaN) are rejected
    assert not right_near_light(0.0, 1e50)
    assert not right_near_light(1.01e20, 1e20)
    assert not right_near_light(float("nan"), 1e20)


def test_off_origin_value_is_that_of_the_float32_positions(mi_rgb):
    """With the light at (1, 2, 3) a receiver's float32 position carries |p| eps of rounding: the
    light's value is right for the positions it is given (judged against their float64 distance),
    and +inf where the receiver rounds onto the light (it was 0 from r = 1e-10 m)."""
    mi = mi_rgb
    pos = np.array([1.0, 2.0, 3.0])
    em = mi.load_dict({"type": "attenuatedpoint", "position": list(pos), "intensity": 1.0})
    dirs = np.random.default_rng(5).normal(size=(256, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    light32 = pos.astype(np.float32).astype(np.float64)
    for r in (1.0, 1e-3, 1e-5, 1e-10, 0.0):
        recv = (pos + r * dirs).astype(np.float32)
        dist = np.linalg.norm(recv.astype(np.float64) - light32, axis=1)
        v = value_at(mi, em, recv)
        for vi, di in zip(v, dist):
            assert right_near_light(vi, 1.0 / di ** 2 if di > 0 else math.inf), (r, vi, di)
        if r == 1e-3:
            # the check can fail: against the nominal r the rounding of the positions shows (1e-4 of it)
            assert np.abs(v * r * r - 1.0).max() > 16 * EPS32


def test_decay_near_the_light_is_one_over_a(mi_rgb):
    """The non-physical decay 1/(1 + 0.2 r + 0.5 r^2) has no singularity: at r -> 0 it is 1/a = 1
    (it read 0 once the direction to the light was undefined)."""
    mi = mi_rgb
    em = mi.load_dict({"type": "attenuatedpoint", "intensity": 1.0, "attenuation": [1.0, 0.2, 0.5]})
    r = np.array([1e-10, 1e-25, 1e-44, 0.0])
    v = value_at(mi, em, np.outer(r, [0.6, 0.0, 0.8]))
    assert np.all(np.abs(v - 1.0) <= 4 * EPS32), v
    assert not np.all(np.abs(np.zeros(4) - 1.0) <= 4 * EPS32)  # the control: the old 0 fails
