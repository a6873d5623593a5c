"""Every numeric parameter of every steradian plugin (walked from its declarative SPEC, so that a new
parameter is covered without a new test) is refused in one line naming it when its value is beyond
float32's range, before Mitsuba or the plugin casts it to float32; and the products the plugins form
(photometric scale x candela, the conductor's eta^4) are refused where they overflow."""

from __future__ import annotations

import importlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import steradian
import steradian.plugins as plugins_pkg
from steradian.luminaires.files import format_ies
from steradian.plugins._props import FLOAT32_MAX
from steradian.render import _one_line

DATA = Path(__file__).parent / "data"
IES = DATA / "luminaires" / "asymmetric.ies"


MODULES = [m for m in plugins_pkg.plugin_modules() if hasattr(m, "SPEC")]


def _tag(module) -> str:
    """The XML element of a plugin (its kind: bsdf, emitter, integrator)."""
    return module.PLUGIN_KIND


def _element(p, value: str) -> str | None:
    """An XML property of kind ``p.kind`` whose number is ``value``; None for non-numeric kinds."""
    k = p.kind
    if "transform" in k:
        return f'<transform name="{p.name}"><translate x="{value}"/></transform>'
    if k.startswith("vector"):
        return f'<vector name="{p.name}" x="{value}" y="0" z="1"/>'
    if k.startswith("point"):
        return f'<point name="{p.name}" x="{value}" y="0" z="1"/>'
    if k.startswith("spectrum"):
        return f'<rgb name="{p.name}" value="{value}"/>'
    if k.startswith("float"):
        return f'<float name="{p.name}" value="{value}"/>'
    return None  # strings, booleans; integers have their own bounded range (spec.integer)


#: What a plugin needs besides the parameter under test.
_BASE = {"photometric": f'<string name="filename" value="{IES}"/>'}


#: What a parameter needs beside it (so that a refusal is the value's, not a missing partner's).
_PARTNER = {("cooktorrance", "alpha_u"): '<float name="alpha_v" value="0.2"/>',
            ("cooktorrance", "alpha_v"): '<float name="alpha_u" value="0.2"/>',
            ("cooktorrance", "int_ior"): '<string name="fresnel" value="dielectric"/>',
            ("cooktorrance", "ext_ior"): '<string name="fresnel" value="dielectric"/>',
            ("cooktorrance", "f0"): '<string name="fresnel" value="schlick"/>'}


def _scene(module, body: str, param: str = "") -> str:
    name = module.PLUGIN_NAME
    tag = _tag(module)
    extra = _BASE.get(name, "") + _PARTNER.get((name, param), "")
    return f'<scene version="3.0.0"><{tag} type="{name}">{extra}{body}</{tag}></scene>'


CASES = [(m, p) for m in MODULES for p in m.SPEC.params if _element(p, "1") is not None]


def test_the_walk_covers_every_numeric_parameter():
    # negative control of the walk itself: the plugins' numeric parameters are found, from every plugin
    # that has any (an empty walk would pass every test below)
    names = {(m.PLUGIN_NAME, p.name) for m, p in CASES}
    assert {("cooktorrance", "eta"), ("photometric", "scale"), ("warnspot", "sampling_weight"),
            ("attenuatedpoint", "position"), ("blinn", "exponent")} <= names
    assert len({m for m, _ in CASES}) >= 6


def _refusal(xml: str) -> str | None:
    import mitsuba as mi

    try:
        mi.load_string(xml)
    except Exception as e:  # Mitsuba wraps the plugin's ValueError; steradian prints its one line
        return _one_line(str(e))
    return None


@settings(max_examples=40, deadline=None)
@given(case=st.sampled_from(CASES), magnitude=st.floats(min_value=FLOAT32_MAX * 1.001, max_value=1e300),
       sign=st.sampled_from(["", "-"]))
def test_a_value_beyond_float32_is_refused_naming_the_parameter(case, magnitude, sign):
    steradian.set_variant("llvm_ad_rgb")
    module, p = case
    value = f"{sign}{magnitude:.17g}"
    msg = _refusal(_scene(module, _element(p, value), p.name))
    assert msg is not None, f"{module.PLUGIN_NAME}: {p.name} = {value} was accepted"
    assert p.name in msg and "\n" not in msg and "Traceback" not in msg, msg


@pytest.mark.parametrize("module, p", CASES, ids=[f"{m.PLUGIN_NAME}-{p.name}" for m, p in CASES])
def test_the_default_value_loads(module, p):
    """The control: the same scene with a value inside the range loads (so the refusals above are
    the value's, not the scene's)."""
    steradian.set_variant("llvm_ad_rgb")
    default = p.default if isinstance(p.default, (int, float)) and not isinstance(p.default, bool) else None
    if "transform" in p.kind or p.kind.startswith(("vector", "point")):
        default = 0.0
    if default is None:
        default = 0.5 if p.hi >= 0.5 else p.hi
    if p.name == "flux":
        default = 100.0
    body = _element(p, repr(float(default)))
    msg = _refusal(_scene(module, body, p.name))
    assert msg is None, msg


def test_photometric_scale_times_candela_beyond_float32_is_refused(tmp_path):
    steradian.set_variant("llvm_ad_rgb")
    g = np.arange(0.0, 181.0, 10.0)
    path = tmp_path / "bright.ies"
    path.write_text(format_ies(np.array([0.0]), g, np.full((1, g.size), 1e6), lumens=1000.0))
    import mitsuba as mi
    # 1e6 cd x 1e36 / 683 = 1.5e39 W/sr: finite in float64, inf in float32
    with pytest.raises(Exception) as e:
        mi.load_dict({"type": "photometric", "filename": str(path), "scale": 1e36})
    msg = _one_line(str(e.value))
    assert "scale x the candela" in msg and "float32" in msg and "\n" not in msg, msg
    # control: a scale that keeps it finite loads, and its table is finite in float32
    em = mi.load_dict({"type": "photometric", "filename": str(path), "scale": 1e30})
    assert np.all(np.isfinite(np.float32(em.m_table_np)))


@pytest.mark.parametrize("name", ["eta", "k"])
def test_conductor_eta_and_k_whose_fourth_power_overflows_are_refused(name):
    import mitsuba as mi

    steradian.set_variant("llvm_ad_rgb")
    with pytest.raises(Exception, match=rf"{name} = .* out of range; allowed: \[0, 1e9\]"):
        mi.load_dict({"type": "cooktorrance", name: 4e9})
    mi.load_dict({"type": "cooktorrance", name: 1e9})  # control: the bound itself loads
