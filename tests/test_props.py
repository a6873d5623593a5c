"""plugins/_props.py: the property readers every plugin uses (messages name the
plugin, the parameter and the allowed values)."""

from __future__ import annotations

import math

import pytest

from steradian.plugins import _props


def props(mi, **values):
    p = mi.Properties()
    for k, v in values.items():
        p[k] = v
    return p


def test_float32_bound_is_the_rounding_threshold():
    # values round to FLOAT32_MAX up to half an ulp (2^103) above it, to inf beyond
    import numpy as np
    assert _props.is_finite32(_props.FLOAT32_MAX) and _props.is_finite32(-_props.FLOAT32_MAX)
    assert np.isfinite(np.float32(_props.FLOAT32_MAX + 2.0 ** 102))
    assert _props.is_finite32(_props.FLOAT32_MAX + 2.0 ** 102)
    with np.errstate(over="ignore"):
        assert not np.isfinite(np.float32(3.5e38)) and not _props.is_finite32(3.5e38)
    assert not _props.is_finite32(math.inf) and not _props.is_finite32(math.nan)


def test_integer(mi_scalar):
    mi = mi_scalar
    assert _props.integer(props(mi), "p", "n", 3, 0, 5) == 3
    assert _props.integer(props(mi, n=4), "p", "n", 3, 0, 5) == 4
    for bad in (6, -1, 2.5, True, "2"):
        with pytest.raises(ValueError, match=r"^p: parameter 'n' = .*: must be an integer in 0..5$"):
            _props.integer(props(mi, n=bad), "p", "n", 3, 0, 5)


def test_boolean_and_choice(mi_scalar):
    mi = mi_scalar
    assert _props.boolean(props(mi, b=False), "p", "b", True) is False
    assert _props.boolean(props(mi), "p", "b", True) is True
    with pytest.raises(ValueError, match=r"^p: b must be a boolean \(true or false\), got 'no'$"):
        _props.boolean(props(mi, b="no"), "p", "b", True)
    assert _props.choice(props(mi, c=" GGX "), "p", "c", "x", ("x", "ggx")) == "ggx"
    with pytest.raises(ValueError, match=r"^p: unknown c 'GGX'; allowed: x, ggx$"):
        _props.choice(props(mi, c="GGX"), "p", "c", "x", ("x", "ggx"), fold_case=False)


def test_number_and_constants(mi_scalar):
    mi = mi_scalar
    assert _props.number(props(mi, s=2), "p", "s", 1.0) == 2.0
    with pytest.raises(ValueError, match="^p: s must be a number"):
        _props.number(props(mi, s="2"), "p", "s", 1.0)
    p = props(mi, a=0.5, c=mi.ScalarColor3f(0.1, 0.2, 0.3))
    assert _props.constant_values(p, "a") == [0.5]
    assert _props.constant_values(p, "c") == pytest.approx([0.1, 0.2, 0.3])
    assert _props.constant_values(p, "missing") is None
    with pytest.raises(ValueError, match="^bad 1.5$"):
        _props.check_constant(props(mi, a=1.5), "a", 0.0, 1.0, lambda v: f"bad {v[0]}")


# --- the declarative parameter spec (Param, Spec) ---------------------------------------------

def test_spec_message_names_plugin_parameter_and_range(mi_scalar):
    mi = mi_scalar
    spec = _props.Spec("p", (_props.param("a", "float", lo=0.0, hi=1.0, allowed="[0, 1]"),
                             _props.param("b", "float", lo=0.0, lo_open=True, allowed="finite and > 0")))
    assert spec.constant(props(mi, a=0.5), "a") == [0.5]
    assert spec.constant(props(mi), "a") is None
    for bad in (-0.1, 1.5, math.inf, math.nan, 3.5e38):
        with pytest.raises(ValueError, match=r"^p: a = .* is out of range; allowed: \[0, 1\]$"):
            spec.constant(props(mi, a=bad), "a")
    # the open lower bound: 0 itself is refused, the smallest positive double is not
    assert spec.value("b", 5e-324) == 5e-324
    with pytest.raises(ValueError, match=r"^p: b = 0.0 is out of range; allowed: finite and > 0$"):
        spec.value("b", 0.0)
    # a bound given at the call (a range that depends on another parameter) overrides the declared one
    with pytest.raises(ValueError, match=r"^p: a = 0.75 is out of range; allowed: \[0, 0.5\]$"):
        spec.check_values("a", [0.75], hi=0.5, allowed="[0, 0.5]")


def test_spec_refuses_duplicates_unknown_flags_and_undeclared_names():
    with pytest.raises(ValueError, match="declared twice"):
        _props.Spec("p", (_props.param("a", "float"), _props.param("a", "float")))
    with pytest.raises(ValueError, match=r"unknown flags \['exposd'\]"):
        _props.param("a", "float", "exposd")
    with pytest.raises(KeyError, match="declares no parameter 'z'"):
        _props.Spec("p", ())["z"]
    spec = _props.Spec("p", (_props.param("a", "float", "exposed nonphysical"),))
    assert spec.table() == {"a": frozenset({"exposed"})}  # nonphysical is no docstring flag


@pytest.mark.parametrize("plugin, params, message", [
    ("phong", {"exponent": -1.0},
     r"phong: exponent = -1 is outside the allowed range \[0, 3\.40282e\+38\] \(float32: larger exponents overflow\)"),
    ("blinn", {"specular_reflectance": 1.5}, r"blinn: specular_reflectance = 1\.5 is outside the allowed range \[0, 1\]"),
    ("cooktorrance", {"alpha": -1.0}, r"cooktorrance: alpha = -1\.0 is out of range; allowed: a finite number >= 0"),
    ("cooktorrance", {"distribution": "blinn", "alpha": 2.0},
     r"cooktorrance: alpha = 2\.0 is out of range; allowed: a finite number in \[0, 1\] \(distribution=blinn"),
    ("cooktorrance", {"fresnel": "dielectric", "int_ior": -1.5},
     r"cooktorrance: int_ior = -1\.5 is out of range; allowed: a finite number > 0"),
    ("warnspot", {"cutoff_angle": 200.0},
     r"warnspot: cutoff_angle = 200 is out of range; the half-angle from the axis must satisfy 0 < cutoff_angle <= 180"),
    ("warnspot", {"exponent": -2.0}, r"warnspot: exponent = -2 is out of range; Warn's exponent s must be >= 0"),
    ("attenuatedpoint", {"position": [0.0, 0.0, 1e39]},
     r"attenuatedpoint: position = \(0\.0, 0\.0, 1e\+39\) is out of range; allowed: coordinates finite in float32"),
    ("photometric", {"scale": -1.0}, r"photometric: scale = -1 is out of range; allowed: finite and > 0"),
    ("irradiance", {"emitter_samples": 0}, r"irradiance: parameter 'emitter_samples' = 0: must be an integer in 1\.\.1024"),
])
def test_out_of_range_gives_the_spec_message(mi_scalar, plugin, params, message):
    """A parameter out of range: Mitsuba's instantiation error carries the spec's one line, which
    names the plugin, the parameter and the allowed range."""
    with pytest.raises(Exception, match=message):
        mi_scalar.load_dict({"type": plugin, **params})
