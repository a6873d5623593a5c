"""Every plugin's parameter table (plugins/__init__.py: the ``pluginparameters``
layout) says exactly what its ``traverse()`` exposes, with the right flags."""

from __future__ import annotations

import pytest

import steradian
from steradian import plugins

#: Properties that together make every exposable parameter appear (some are
#: exposed only for one choice, e.g. cooktorrance's f0 with fresnel=schlick).
CONFIGS = {
    "cooktorrance": [{}, {"alpha_u": 0.1, "alpha_v": 0.2}, {"fresnel": "dielectric"},
                     {"fresnel": "schlick", "specular_reflectance": 0.5, "diffuse_reflectance": 0.3}],
}


def traversed(mi, name):
    """name -> set of flags ("differentiable", "discontinuous") over the keys of
    every configuration of plugin ``name`` (a key ``a.value`` counts for ``a``)."""
    out: dict[str, set[str]] = {}
    for props in CONFIGS.get(name, [{}]):
        params = mi.traverse(mi.load_dict({"type": name, **props}))
        for key in params.keys():
            flags = int(params.flags(key))
            got = out.setdefault(key.split(".")[0], set())
            if not flags & int(mi.ParamFlags.NonDifferentiable):
                got.add("differentiable")
            if flags & int(mi.ParamFlags.Discontinuous):
                got.add("discontinuous")
    return out


def mismatches(doc: str, exposed: dict[str, set[str]]) -> list[str]:
    """What the table in ``doc`` gets wrong about ``exposed`` (empty: nothing)."""
    table = plugins.parameter_table(doc)
    documented = {n for n, f in table.items() if "exposed" in f}
    problems = [f"exposed but not in the table as |exposed|: {sorted(set(exposed) - documented)}"] \
        if set(exposed) - documented else []
    if documented - set(exposed):
        problems.append(f"marked |exposed| but not traversed: {sorted(documented - set(exposed))}")
    for name in sorted(documented & set(exposed)):
        for flag in ("differentiable", "discontinuous"):
            if (flag in table[name]) != (flag in exposed[name]):
                problems.append(f"{name}: |{flag}| is {'' if flag in table[name] else 'not '}in the table, "
                                f"but traverse says {sorted(exposed[name])}")
    return problems


@pytest.mark.parametrize("variant", ["llvm_ad_rgb", "scalar_rgb"])
@pytest.mark.parametrize("module", plugins.plugin_modules(), ids=lambda m: m.PLUGIN_NAME)
def test_table_matches_traverse(variant, module):
    mi = steradian.set_variant(variant)
    assert mismatches(module.__doc__, traversed(mi, module.PLUGIN_NAME)) == []


def test_every_plugin_has_a_table_of_four_cells_per_row():
    for module in plugins.plugin_modules():
        table = plugins.parameter_table(module.__doc__)
        assert table, module.PLUGIN_NAME


def test_checker_catches_a_missing_row_and_a_wrong_flag(mi_rgb):
    # negative controls: edited docstrings of phong must fail the check
    from steradian.plugins import phong
    exposed = traversed(mi_rgb, "phong")
    doc = phong.__doc__
    start = doc.index(" * - specular_reflectance")
    end = doc.index(" * - exponent")
    assert mismatches(doc[:start] + doc[end:], exposed) == [
        "exposed but not in the table as |exposed|: ['specular_reflectance']"]
    no_flag = doc.replace("   - |exposed|, |differentiable|, |discontinuous|", "   - |exposed|, |differentiable|")
    assert mismatches(no_flag, exposed) == [
        "exponent: |discontinuous| is not in the table, but traverse says ['differentiable', 'discontinuous']"]
    extra = doc.replace("(Default: true)\n   - -", "(Default: true)\n   - |exposed|")
    assert mismatches(extra, exposed) == ["marked |exposed| but not traversed: ['normalized']"]


def test_parser_refuses_malformed_tables():
    with pytest.raises(ValueError, match="no '.. pluginparameters::'"):
        plugins.parameter_table("no table here")
    with pytest.raises(ValueError, match="3 cells"):
        plugins.parameter_table(".. pluginparameters::\n\n * - a\n   - float\n   - text\n")
    with pytest.raises(ValueError, match="unknown flags"):
        plugins.parameter_table(".. pluginparameters::\n\n * - a\n   - float\n   - text\n   - |exposd|\n")


# --- the table against the declared parameters (plugins/_props.py, Spec) ---------------------

def doc_default(value) -> str | None:
    """A spec default as the table writes it (None: the spec declares none)."""
    if value is None:
        return None
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return f"{value:.12g}"
    if isinstance(value, tuple):
        return "(" + ", ".join(f"{v:.12g}" for v in value) + ")"
    return str(value)


def spec_mismatches(doc: str, spec) -> list[str]:
    """What the table in ``doc`` and the plugin's ``spec`` disagree on: the names, each
    parameter's type cell and flags, and its default (which the ``(Default: ...)`` text must
    contain as a word). Empty: nothing."""
    import re
    rows = plugins.parameter_rows(doc)
    declared = spec.table()
    problems = []
    if set(rows) - set(declared):
        problems.append(f"in the table but not declared: {sorted(set(rows) - set(declared))}")
    if set(declared) - set(rows):
        problems.append(f"declared but not in the table: {sorted(set(declared) - set(rows))}")
    for name in [n for n in spec.names() if n in rows]:
        kind, description, flags = rows[name]
        p = spec[name]
        if kind != p.kind:
            problems.append(f"{name}: type {kind!r} in the table, {p.kind!r} declared")
        if flags != declared[name]:
            problems.append(f"{name}: flags {sorted(flags)} in the table, {sorted(declared[name])} declared")
        default = doc_default(p.default)
        said = description.split("(Default:", 1)[1] if "(Default:" in description else ""
        if default is not None and not re.search(r"(?<![\w.])" + re.escape(default) + r"(?![\w]|\.\d)", said):
            problems.append(f"{name}: default {default} declared, the table says '(Default:{said}'")
    return problems


@pytest.mark.parametrize("module", plugins.plugin_modules(), ids=lambda m: m.PLUGIN_NAME)
def test_table_matches_the_declared_parameters(module):
    assert module.SPEC.plugin == module.PLUGIN_NAME
    assert spec_mismatches(module.__doc__, module.SPEC) == []


def test_spec_check_catches_a_wrong_type_flag_default_and_name():
    # negative controls: specs of phong that disagree with its table must fail the check
    import dataclasses
    from steradian.plugins import phong
    spec, doc = phong.SPEC, phong.__doc__

    def edited(which, **fields):
        params = tuple(dataclasses.replace(p, **fields) if p.name == which else p for p in spec.params)
        return dataclasses.replace(spec, params=params)

    assert spec_mismatches(doc, edited("exponent", kind="float")) == [
        "exponent: type 'float or texture' in the table, 'float' declared"]
    assert spec_mismatches(doc, edited("exponent", flags=frozenset({"exposed", "differentiable"}))) == [
        "exponent: flags ['differentiable', 'discontinuous', 'exposed'] in the table, "
        "['differentiable', 'exposed'] declared"]
    assert spec_mismatches(doc, edited("exponent", default=3.0)) == [
        "exponent: default 3 declared, the table says '(Default: 30)'"]
    assert spec_mismatches(doc, edited("normalized", default=False)) == [
        "normalized: default false declared, the table says '(Default: true)'"]
    assert spec_mismatches(doc, edited("normalized", name="normalised")) == [
        "in the table but not declared: ['normalized']", "declared but not in the table: ['normalised']"]
