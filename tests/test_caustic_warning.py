"""`render` warns once when a camera-path integrator meets a delta light behind a smooth
dielectric (a point-light caustic it cannot find), and names the alternative."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest

import steradian
from steradian import render
from steradian.commands import main

DEMO = Path(__file__).resolve().parents[1] / "scenes" / "demo"


def _render_warnings(scene, tmp_path, *defines):
    args = ["render", str(scene), "-o", str(tmp_path / "out.exr"), "--no-progress", "-D", "spp=1"]
    for d in defines:
        args += ["-D", d]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert main(args) == 0
    return [str(w.message) for w in caught if "caustic" in str(w.message)]


def test_glass_scene_warns_once_naming_ptracer(tmp_path):
    # scenes/demo/glass.xml: point light "lamp", smooth dielectric "glass_sphere", path integrator
    found = _render_warnings(DEMO / "glass.xml", tmp_path, "res=8")
    assert len(found) == 1, found
    assert "ptracer" in found[0] and "area light" in found[0]
    assert "lamp" in found[0] and "glass_sphere" in found[0] and "\n" not in found[0]


def test_scene_without_glass_does_not_warn(tmp_path):
    # control: showcase.xml has the same point light and path integrator, no delta transmitter
    assert _render_warnings(DEMO / "showcase.xml", tmp_path, "width=8", "height=8") == []


@pytest.mark.parametrize("integrator, light, bsdf, warns", [
    ("path", "point", "dielectric", True), ("path", "spot", "thindielectric", True),
    ("volpath", "point", "dielectric", True),
    ("volpath", "spot", "thindielectric", False),         # volpath's shadow rays pass Null lobes
    ("direct", "directional", "dielectric", True), ("path", "warnspot", "dielectric", True),
    ("path", "attenuatedpoint", "dielectric", True),
    ("ptracer", "point", "dielectric", False),            # the light tracer finds the caustic
    ("path", "point", "roughdielectric", False),          # glossy transmission: reachable by NEE
    ("path", "constant", "dielectric", False),            # no delta light
    ("path", "point", "null", False),                     # reflects nothing
    ("path", "point", "conductor", True),                 # a smooth mirror: its caustic is missed too
    ("path", "point", "roughconductor", False),           # glossy reflection: reachable by NEE
])
def test_caustic_query(integrator, light, bsdf, warns):
    mi = steradian.set_variant("llvm_ad_rgb")
    emitter = {"type": light}
    if light == "directional":
        emitter["direction"] = [0, -1, 0]
    scene = mi.load_dict({"type": "scene", "integrator": {"type": integrator},
                          "light": emitter, "ball": {"type": "sphere", "bsdf": {"type": bsdf}}})
    assert (render.caustic_warning(scene) is not None) == warns
