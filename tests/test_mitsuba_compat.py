"""steradian's plugins behave as Mitsuba's built-ins do at their interfaces:
typed properties (booleans, float32 numbers), ``mi.traverse`` names and
updates in scalar and JIT variants, Python lists as samples."""

from __future__ import annotations

import math

import drjit as dr
import numpy as np
import pytest

import steradian
from steradian.plugins import warnspot

# Tolerances: rel 1e-6 / atol 1e-6 are float32 floors (eps32 = 1.19e-7, about 8 ulp for the few
# operations between a parameter update and the value read back); rel 1e-5 allows the Fresnel
# ratio its two float32 divisions and squares; the negative controls use 1e-3, far above the
# float32 floor and far below the differences they must detect (a different exponent/cutoff).
BOOLEANS = [("phong", "normalized"), ("blinn", "normalized"), ("cooktorrance", "sample_visible"),
            ("gouraud", "shadows"), ("gouraud", "cache")]  # hide_emitters: Mitsuba's integrator checks it


def last_line(excinfo) -> str:
    return str(excinfo.value).strip().splitlines()[-1]  # Mitsuba prefixes the plugin's traceback


@pytest.mark.parametrize("plugin, key", BOOLEANS)
@pytest.mark.parametrize("value", ["false", 0.0, 1])
def test_boolean_given_as_string_or_number_is_refused(mi_rgb, plugin, key, value):
    # <string name="sample_visible" value="false"/> used to be read as true
    with pytest.raises(RuntimeError) as e:
        mi_rgb.load_dict({"type": plugin, key: value})
    line = last_line(e)
    assert f"{plugin}: {key} must be a boolean (true or false), got {value!r}" in line, line


@pytest.mark.parametrize("plugin, key", BOOLEANS)
def test_a_real_boolean_is_read(mi_rgb, plugin, key):
    # control for the test above: <boolean> passes, and false means false
    obj = mi_rgb.load_dict({"type": plugin, key: False})
    attr = {"normalized": "m_normalized", "sample_visible": "m_sample_visible", "shadows": "m_shadows",
            "cache": "m_cache"}[key]
    assert getattr(obj, attr) is False


def test_xml_string_boolean_is_refused(mi_rgb):
    xml = """<bsdf version="3.0.0" type="cooktorrance"><string name="sample_visible" value="false"/></bsdf>"""
    with pytest.raises(RuntimeError, match="sample_visible must be a boolean"):
        mi_rgb.load_string(xml)


@pytest.mark.parametrize("props, words", [
    ({"type": "cooktorrance", "alpha": 1e39}, "alpha = 1e+39 is out of range"),
    ({"type": "cooktorrance", "eta": 3.5e38}, "eta = 3.5e+38 is out of range"),
    ({"type": "cooktorrance", "fresnel": "dielectric", "int_ior": 1e300}, "int_ior = 1e+300 is out of range"),
    ({"type": "warnspot", "exponent": 3.5e38}, "finite in float32"),
    ({"type": "warnspot", "attenuation": [1e39, 0.0, 1.0]}, "attenuation"),
    ({"type": "attenuatedpoint", "intensity": 1e39}, "intensity"),
    ({"type": "attenuatedpoint", "position": [1e39, 0.0, 0.0]}, "position = (1e+39, 0.0, 0.0) is out of range"),
])
def test_numbers_beyond_float32_are_refused(mi_rgb, props, words):
    # finite in float64, infinite once stored in a float32 Dr.Jit array
    mi = mi_rgb
    if "attenuation" in props:
        props = {**props, "attenuation": mi.ScalarVector3f(*props["attenuation"])}
    with pytest.raises(RuntimeError) as e:
        mi.load_dict(props)
    line = last_line(e)
    assert props["type"] in line and words in line, line


def test_largest_float32_number_is_accepted(mi_rgb):
    # control: the float32 bound is not stricter than float32 itself (a parameter without a tighter
    # bound of its own: cooktorrance's eta and k stop at 1e9, where the Fresnel term's eta^4 overflows)
    mi_rgb.load_dict({"type": "phong", "exponent": 3.4e38})
    mi_rgb.load_dict({"type": "cooktorrance", "eta": 1e9})


@pytest.mark.parametrize("variant", ["scalar_rgb", "llvm_ad_rgb"])
def test_dielectric_eta_updates_through_traverse(variant):
    # scalar variants: a plain Python float member raised a nanobind TypeError here
    mi = steradian.set_variant(variant)
    b = mi.load_dict({"type": "cooktorrance", "fresnel": "dielectric", "alpha": 0.3})
    si = mi.SurfaceInteraction3f()
    si.wi = mi.Vector3f(0.0, 0.0, 1.0)
    si.sh_frame = mi.Frame3f(mi.Vector3f(0.0, 0.0, 1.0))
    wo = mi.Vector3f(0.0, 0.0, 1.0)
    f0 = float(np.ravel(np.array(b.eval(mi.BSDFContext(), si, wo)))[0])
    params = mi.traverse(b)
    params["eta"] = 2.0
    params.update()
    f1 = float(np.ravel(np.array(b.eval(mi.BSDFContext(), si, wo)))[0])
    # at normal incidence F = ((eta - 1)/(eta + 1))^2: the value scales by that ratio
    # (float32 evaluation: a few ulp)
    eta0 = 1.5046 / 1.000277
    ratio = ((2.0 - 1) / (2.0 + 1)) ** 2 / ((eta0 - 1) / (eta0 + 1)) ** 2
    assert f1 == pytest.approx(f0 * ratio, rel=1e-5)


@pytest.mark.parametrize("variant", ["scalar_rgb", "llvm_ad_rgb"])
def test_warnspot_shape_updates_through_traverse(variant):
    mi = steradian.set_variant(variant)
    em = mi.load_dict({"type": "warnspot", "exponent": 2.0, "cutoff_angle": 40.0})
    params = mi.traverse(em)
    params["cutoff_angle"] = 20.0
    params["exponent"] = 5.0
    params.update()
    assert np.allclose(em.flux(), warnspot.flux_factor(5.0, 20.0), rtol=1e-6)
    assert not np.allclose(em.flux(), warnspot.flux_factor(2.0, 40.0), rtol=1e-3)


def _ray_and_weight(mi, em, *args):
    ray, w = em.sample_ray(*args)
    return np.ravel(np.array(ray.d)), np.ravel(np.array(w))


@pytest.mark.parametrize("variant", ["scalar_rgb", "llvm_ad_rgb"])
@pytest.mark.parametrize("plugin", ["warnspot", "attenuatedpoint"])
def test_samples_may_be_python_lists(variant, plugin):
    # the C++ emitters' bindings convert lists; the plugins do the same
    mi = steradian.set_variant(variant)
    em = mi.load_dict({"type": plugin})
    d_list, w_list = _ray_and_weight(mi, em, 0.0, 0.5, [0.3, 0.4], [0.1, 0.2])
    d_typed, w_typed = _ray_and_weight(mi, em, mi.Float(0.0), mi.Float(0.5), mi.Point2f(0.3, 0.4),
                                       mi.Point2f(0.1, 0.2))
    assert np.array_equal(d_list, d_typed) and np.array_equal(w_list, w_typed)
    it = mi.SurfaceInteraction3f() if variant.startswith("scalar") else dr.zeros(mi.SurfaceInteraction3f, 1)
    it.p = mi.Point3f(0.0, 0.0, 2.0)
    ds, value = em.sample_direction(it, [0.1, 0.2])
    assert np.allclose(np.ravel(np.array(ds.d)), [0.0, 0.0, -1.0], atol=1e-6)
    ps, _ = em.sample_position(0.0, [0.5, 0.5])
    assert np.allclose(np.ravel(np.array(ps.p)), 0.0)


@pytest.mark.parametrize("variant", ["scalar_rgb", "llvm_ad_rgb"])
@pytest.mark.parametrize("plugin, builtin", [("attenuatedpoint", "point"), ("warnspot", "spot")])
def test_traverse_exposes_the_builtin_names(variant, plugin, builtin):
    # every name the built-in exposes that the model has (spot's beam_width is
    # the linear falloff Warn's model does not have; its cosine exponent is extra)
    mi = steradian.set_variant(variant)
    ours = set(mi.traverse(mi.load_dict({"type": plugin})).keys())
    theirs = set(mi.traverse(mi.load_dict({"type": builtin})).keys()) - {"beam_width", "texture.value"}
    assert theirs <= ours, theirs - ours


@pytest.mark.parametrize("variant", ["scalar_rgb", "llvm_ad_rgb"])
def test_position_and_to_world_updates_move_the_light(variant):
    mi = steradian.set_variant(variant)
    it = mi.SurfaceInteraction3f() if variant.startswith("scalar") else dr.zeros(mi.SurfaceInteraction3f, 1)
    it.p = mi.Point3f(0.0, 0.0, 0.0)
    point = mi.load_dict({"type": "attenuatedpoint", "position": [0.0, 0.0, 2.0]})
    params = mi.traverse(point)
    params["position"] = mi.Point3f(0.0, 0.0, 4.0)
    params.update()
    ds, value = point.sample_direction(it, [0.5, 0.5])
    assert float(np.ravel(np.array(ds.dist))[0]) == pytest.approx(4.0, rel=1e-6)
    assert float(np.ravel(np.array(value))[0]) == pytest.approx(1.0 / 16.0, rel=1e-6)  # I / r^2

    spot = mi.load_dict({"type": "warnspot", "cutoff_angle": 30.0})  # at the origin, pointing up +z
    params = mi.traverse(spot)
    params["to_world"] = mi.Transform4f().look_at(origin=[0, 0, 3], target=[0, 0, 0], up=[0, 1, 0])
    params.update()
    ds, value = spot.sample_direction(it, [0.5, 0.5])
    assert float(np.ravel(np.array(ds.dist))[0]) == pytest.approx(3.0, rel=1e-6)
    assert float(np.ravel(np.array(value))[0]) == pytest.approx(1.0 / 9.0, rel=1e-6)  # on the axis
    with pytest.raises(Exception, match="rigid"):
        params["to_world"] = mi.Transform4f().scale(2.0)
        params.update()


def test_sampling_weight_update_changes_the_emitter_pmf(mi_rgb):
    mi = mi_rgb
    scene = mi.load_dict({"type": "scene", "a": {"type": "warnspot", "sampling_weight": 1.0},
                          "b": {"type": "attenuatedpoint", "sampling_weight": 3.0}})
    pmf = [float(np.ravel(np.array(scene.pdf_emitter(i)))[0]) for i in range(2)]
    assert pmf == pytest.approx([0.25, 0.75])
    params = mi.traverse(scene)
    params["a.sampling_weight"] = 3.0
    params.update()
    pmf = [float(np.ravel(np.array(scene.pdf_emitter(i)))[0]) for i in range(2)]
    assert pmf == pytest.approx([0.5, 0.5])
    assert math.isclose(sum(pmf), 1.0)
