"""One way through a command: the variant is decided from the parsed XML plus at most the one
inspection load it needs, and the scene is loaded in the chosen variant once.

- Each plugin type that ``steradian.model`` treats as plain (its defaults carry no spectral data and no
  colour) is loaded with its defaults in a spectral and an RGB variant: the two rules find nothing.
  Negative control: a uniform spectrum on an emitter, which the XML rule does count, is a colour in RGB
  (Mitsuba tints it by D65), so the same check flags it.
- The decisions with the XML's sources equal the decisions made with every inspection load, on scenes
  that exercise each source; negative control: sources that wrongly say "no colour" change the decision.
- ``render`` and ``measure irradiance`` load a grey, a coloured and a spectral scene once each.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from steradian import backend, model, planning, render, scenecheck
from steradian.commands import main
from test_plan import BALL, GREY, POINT, ROOM, scene_file

ROOT = Path(__file__).resolve().parents[1]
SENSOR = ('<sensor type="perspective"><film type="hdrfilm"><integer name="width" value="4"/>'
          '<integer name="height" value="4"/></film></sensor>')
LAMP = '<emitter type="point"><point name="position" x="0" y="0" z="3"/></emitter>'
IES = ROOT / "scenes" / "validation" / "photometric_cos.ies"
PATH = '<integrator type="path"/>'


def _body(tag: str, kind: str) -> str:
    """A scene body holding one element of ``tag`` and ``kind`` with its parameters at their defaults
    (children only where the plugin needs one)."""
    if tag == "bsdf":
        child = {"twosided": '<bsdf type="diffuse"/>', "mask": '<bsdf type="diffuse"/>',
                 "blendbsdf": '<float name="weight" value="0.5"/><bsdf type="diffuse"/><bsdf type="conductor"/>',
                 "bumpmap": '<texture type="checkerboard"/><bsdf type="diffuse"/>'}.get(kind, "")
        return f'{LAMP}<shape type="sphere"><bsdf type="{kind}">{child}</bsdf></shape>'
    if tag == "emitter":
        if kind in ("area", "directionalarea"):
            return f'<shape type="rectangle"><emitter type="{kind}"/></shape>'
        child = f'<string name="filename" value="{IES}"/>' if kind == "photometric" else ""
        return f'<emitter type="{kind}">{child}</emitter>'
    if tag == "texture":
        return f'{LAMP}<shape type="sphere"><bsdf type="diffuse"><texture type="{kind}" name="reflectance"/></bsdf></shape>'
    inner = {"medium": "", "phase": f'<phase type="{kind}"/>', "volume": f'<volume type="{kind}" name="albedo"/>'}[tag]
    medium = kind if tag == "medium" else "homogeneous"
    return f'{LAMP}<shape type="sphere"><bsdf type="null"/><medium type="{medium}" name="interior">{inner}</medium></shape>'


def _found(tmp_path: Path, bodies: dict[str, str]) -> dict[str, tuple]:
    """``{name: (spectral_data of a spectral load, coloured_element of an RGB load)}`` of a scene per
    body (each variant selected once: a switch costs a reload of Mitsuba's Python modules)."""
    paths = {}
    for i, (name, body) in enumerate(bodies.items()):
        paths[name] = tmp_path / f"s{i}.xml"
        paths[name].write_text(f'<scene version="3.0.0">{SENSOR}{body}</scene>')
    found = {name: [] for name in bodies}
    for variant, rule in ((model.SPECTRAL, planning.spectral_data), (model.RGB, planning.coloured_element)):
        backend.set_variant(variant)
        for name, path in paths.items():
            found[name].append(rule(render.load_scene(path)))
    return {name: tuple(f) for name, f in found.items()}


def test_plain_types_carry_no_spectral_data_and_no_colour_at_their_defaults(tmp_path):
    plain = {f"{tag} {kind}": _body(tag, kind) for tag, kinds in sorted(model._PLAIN_TYPES.items())
             for kind in sorted(kinds)}
    # Negative control: a uniform spectrum on a point light becomes a D65-tinted colour in RGB, which
    # the same check must see (the XML rule counts every <spectrum> as a source).
    control = '<emitter type="point"><spectrum name="intensity" value="3"/></emitter>'
    found = _found(tmp_path, {**plain, "control": control})
    assert found.pop("control")[1] is not None
    assert {name: f for name, f in found.items() if f != (None, None)} == {}
    assert len(found) == len(plain) >= 30


def _counted_loads(monkeypatch) -> list[str]:
    """The variants of every ``render.load_scene`` call from now on."""
    import mitsuba as mi

    made: list[str] = []
    real = render.load_scene

    def load(*a, **k):
        made.append(mi.variant())
        return real(*a, **k)

    monkeypatch.setattr(render, "load_scene", load)
    return made


def _decide(path: Path, sources) -> tuple:
    """The variant decision of ``path`` for ``--variant auto`` with ``sources``, and the loads made."""
    import mitsuba as mi

    made = []

    def load(name):
        backend.set_variant(name)
        made.append(name)
        return model.quiet_load(lambda: render.load_scene(path))

    scene, decision, _ = model.load_in_variant(load, model.AUTO, sources)
    assert mi.variant() == decision.choice and scene is not None
    return decision, made


SCENES = {
    "grey": (BALL.format(bsdf="diffuse", param=GREY), model.MONO, 1),
    "grey, spaces": (BALL.format(bsdf="diffuse", param='<rgb name="reflectance" value="0.5 0.5 0.5"/>'), model.MONO, 1),
    "red": (BALL.format(bsdf="diffuse", param='<rgb name="reflectance" value="0.8,0.1,0.1"/>'), model.RGB, 1),
    "gold": (BALL.format(bsdf="conductor", param='<string name="material" value="Au"/>'), model.SPECTRAL, 1),
    "mirror": (BALL.format(bsdf="conductor", param='<string name="material" value="none"/>'), model.MONO, 1),
    "uniform spectrum, bsdf": (BALL.format(bsdf="diffuse", param='<spectrum name="reflectance" value="0.5"/>'),
                               model.MONO, 3),
    "uniform spectrum, lamp": ('<emitter type="spot"><spectrum name="intensity" value="3"/></emitter>', model.RGB, 2),
}


@pytest.mark.parametrize("name", list(SCENES))
def test_xml_sources_keep_the_decision_of_every_inspection_load(tmp_path, name):
    part, expected, loads = SCENES[name]
    path = scene_file(tmp_path, POINT.format(spectrum=""), part, ROOM.format(rho=0))
    checked = scenecheck.check_scene(path)
    decision, made = _decide(path, model.xml_sources(checked))
    full, made_full = _decide(path, model.UNKNOWN_SOURCES)
    assert decision == full and decision.choice == expected
    assert len(made) == loads and len(made) <= len(made_full)


def test_sources_that_miss_a_colour_change_the_decision(tmp_path):
    # Negative control of the comparison above: XML sources that wrongly rule out a colour give mono.
    path = scene_file(tmp_path, POINT.format(spectrum=""), SCENES["red"][0])
    wrong, made = _decide(path, model.XmlSources(None, None))
    assert wrong.choice == model.MONO and made == [model.MONO]
    assert _decide(path, model.UNKNOWN_SOURCES)[0].choice == model.RGB


@pytest.mark.parametrize("name, extra, expected", [
    ("grey", [], [model.MONO]), ("red", [], [model.RGB]),
    # spectral data: the spectral load decides; where RGB is within --colour-tolerance (gold under D65, dE2000
    # far below 1) the scene is then loaded in RGB, the variant chosen; below the figure it stays spectral
    ("gold", [], [model.SPECTRAL, model.RGB]), ("gold", ["--colour-tolerance", "1e-6"], [model.SPECTRAL])])
def test_render_and_measure_make_only_the_loads_the_decision_needs(tmp_path, monkeypatch, name, extra, expected):
    part = SCENES[name][0]
    path = scene_file(tmp_path, PATH, POINT.format(spectrum=""), part)
    points = tmp_path / "p.csv"
    points.write_text("x,y,z,nx,ny,nz\n0,0,0.6,0,0,1\n")
    made = _counted_loads(monkeypatch)
    assert main(["render", str(path), "-o", str(tmp_path / "o.exr"), "--no-progress", "--spp", "1", *extra]) == 0
    assert made == expected
    made.clear()
    assert main(["measure", "irradiance", str(path), "--points", str(points), "-o", str(tmp_path / "o.csv"),
                 "--no-progress", "--spp", "4", *extra]) == 0
    assert made == expected


def test_an_explicit_variant_below_the_plan_takes_one_inspection_load(tmp_path, monkeypatch):
    path = scene_file(tmp_path, PATH, POINT.format(spectrum=""), SCENES["red"][0])
    made = _counted_loads(monkeypatch)
    assert main(["render", str(path), "-o", str(tmp_path / "o.exr"), "--no-progress", "--spp", "1",
                 "--variant", model.MONO, "--no-preview"]) == 0
    assert made == [model.RGB, model.MONO]  # the RGB load finds the colour the warning names


def test_the_xml_is_parsed_once_per_command(tmp_path, monkeypatch):
    path = scene_file(tmp_path, PATH, POINT.format(spectrum=""), SCENES["red"][0])
    calls = []
    real = scenecheck.check_scene
    monkeypatch.setattr(scenecheck, "check_scene", lambda *a, **k: calls.append(a[0]) or real(*a, **k))
    assert main(["render", str(path), "-o", str(tmp_path / "o.exr"), "--no-progress", "--spp", "1",
                 "--no-preview"]) == 0
    assert [os.fspath(c) for c in calls] == [os.fspath(path)]


def test_xml_sources_read_the_values_after_defines_and_includes(tmp_path):
    """A colour given by -D, or in an included file, is seen in the XML (so the RGB load is made)."""
    from steradian.commands.options import setup_scene

    (tmp_path / "ball.xml").write_text('<scene version="3.0.0">' + BALL.format(
        bsdf="diffuse", param='<rgb name="reflectance" value="$c"/>') + "</scene>")
    path = scene_file(tmp_path, PATH, POINT.format(spectrum=""), '<default name="c" value="0.5"/>',
                      '<include filename="ball.xml"/>')
    grey = setup_scene(path, "auto", [], 1, 1, needs_sensor=True, choose_model=True)
    red = setup_scene(path, "auto", ["c=0.8,0.1,0.1"], 1, 1, needs_sensor=True, choose_model=True)
    assert grey.variant.choice == model.MONO and red.variant.choice == model.RGB
    assert "ballbsdf" in red.variant.element
