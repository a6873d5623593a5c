"""Validation case files: their declared schema, loading, checking and selection.

A case is an XML scene under ``scenes/validation/`` with a JSON expectation
file beside it (same stem); docs/validation.md describes the fields. Case
files are input: every field is checked against :data:`CASE_FIELDS`,
:data:`CHECK_FIELDS`, :data:`MODE_FIELDS` and :data:`VARIANT_FIELDS` (type,
presence, range) and every ``analytic``/``expected`` expression is parsed by
:mod:`steradian.compare.validation.expression` when the file is loaded, before anything
is rendered; a bad file is one :class:`ValidationError` line naming the file
and the field.

Public API: :func:`load_cases`, :func:`select`,
:func:`evaluate`, :func:`pixel_analytic`, :func:`expected_values`,
:func:`replace_check`, :func:`case_dir`, :class:`Case`,
:class:`ValidationError`, :data:`MEASURES`, :data:`MODES`, :data:`STUDIES`.
"""

from __future__ import annotations

import dataclasses
import fnmatch
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from steradian import paths
from steradian.paths import PortableScenes
from steradian.errors import SteradianError

from .. import analytic
from . import expression

__all__ = ["CASE_FIELDS", "CHECK_FIELDS", "MAX_CASE_BYTES", "MAX_ITEMS", "MAX_NODES", "MAX_PASSES", "MAX_SPP",
           "MEASURES", "MODES", "MODE_FIELDS", "STUDIES", "VARIANT_FIELDS", "Case", "ValidationError", "case_dir",
           "evaluate", "expected_values", "load_cases", "pixel_analytic", "replace_check", "select"]

MEASURES = ("irradiance", "pixels", "solid_angle", "flux_box")
MODES = ("quick", "full")
STUDIES = ("convergence", "speed_accuracy")
#: A case file is a page of JSON; anything larger is not one.
MAX_CASE_BYTES = 1 << 20
#: Bounds on the work a case file can ask for.
MAX_SPP = 1 << 26
MAX_PASSES = 1024
MAX_NODES = 64  # Gauss-Legendre nodes per box face axis
MAX_ITEMS = 64  # checks of a case, variants of a file


class ValidationError(SteradianError):
    """A case file is malformed or a case cannot be run as asked."""


def case_dir() -> Path:
    return paths.scene("validation")


# --- the schema: one checker per field ---------------------------------------------------------

def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _string(v):
    return None if isinstance(v, str) else "must be a string"


def _strings(v):
    return None if isinstance(v, list) and all(isinstance(x, str) for x in v) else "must be a list of strings"


def _positive(v):
    return None if _is_number(v) and v > 0 else "must be a positive number"


def _count(lo: int, hi: int) -> Callable:
    def check(v):
        ok = isinstance(v, int) and not isinstance(v, bool) and lo <= v <= hi
        return None if ok else f"must be an integer in [{lo}, {hi}]"
    return check


def _vector(n: int) -> Callable:
    def check(v):
        ok = isinstance(v, list) and len(v) == n and all(_is_number(x) for x in v)
        return None if ok else f"must be a list of {n} numbers"
    return check


def _box(v):
    ok = isinstance(v, list) and len(v) == 2 and all(_vector(3)(c) is None for c in v)
    return None if ok else "must be [[x0, y0, z0], [x1, y1, z1]] (numbers)"


def _window(v):
    ok = isinstance(v, list) and len(v) == 4 and all(isinstance(x, int) and not isinstance(x, bool) for x in v)
    return None if ok else "must be [x0, y0, x1, y1] (integer pixels)"


def _params(v):
    if not isinstance(v, dict):
        return "must be an object of name: number"
    for k, x in v.items():
        if not (k.isidentifier() and (_is_number(x) or isinstance(x, bool)
                                      or (isinstance(x, list) and len(x) <= 16 and all(_is_number(y) for y in x)))):
            return f"{k!r}: must be a name with a number, true/false or a list of numbers"
    return None


def _expression_text(v):
    return None if isinstance(v, str) or _is_number(v) else "must be an expression (a string) or a number"


def _one_of(allowed) -> Callable:
    return lambda v: None if v in allowed else f"must be one of {', '.join(allowed)}"


def _studies(v):
    return _strings(v) or next((f"{s!r}: must be one of {', '.join(STUDIES)}" for s in v if s not in STUDIES), None)


def _methods(v):
    if not isinstance(v, dict):
        return "must be an object of label: params"
    return next((f"{k!r}: {why}" for k, p in v.items() if (why := _params(p))), None)


def _variant_name(v):
    # Part of the case's name, which names files of the report: letters, digits and _ . + = - only.
    ok = isinstance(v, str) and 0 < len(v) <= 64 and all(c.isascii() and (c.isalnum() or c in "_.+=-") for c in v)
    return None if ok else "must be 1 to 64 letters, digits or _ . + = -"


def _object(v):
    return None if isinstance(v, dict) else "must be an object"


def _list_of_objects(v):
    if not (isinstance(v, list) and v and all(isinstance(x, dict) for x in v)):
        return "must be a non-empty list of objects"
    return None if len(v) <= MAX_ITEMS else f"has {len(v)} entries; at most {MAX_ITEMS}"


#: Top-level fields of a case file: name -> (required, checker).
CASE_FIELDS = {
    "title": (True, _string), "measure": (True, _one_of(MEASURES)), "tolerance": (True, _positive),
    "scene": (False, _string), "quantity": (False, _string), "units": (False, _string),
    "params": (False, _params), "tolerance_why": (False, _string), "source": (False, _string),
    "requires": (False, _strings), "integrator": (False, _string), "studies": (False, _studies),
    "methods": (False, _methods), "quick": (False, _object), "full": (False, _object),
    "checks": (True, _list_of_objects), "variants": (False, _list_of_objects),
}
#: Fields of one check: name -> (required, checker); which geometry a measure needs is :data:`_NEEDS`.
CHECK_FIELDS = {
    "name": (True, _string), "analytic": (True, _expression_text), "expected": (False, _expression_text),
    "position": (False, _vector(3)), "normal": (False, _vector(3)), "window": (False, _window),
    "box": (False, _box), "nodes": (False, _count(1, MAX_NODES)), "source_radiance": (False, _positive),
}
_NEEDS = {"irradiance": ("position", "normal"), "flux_box": ("box",), "pixels": (), "solid_angle": ()}
MODE_FIELDS = {"spp": (True, _count(1, MAX_SPP)), "passes": (True, _count(1, MAX_PASSES)),
               "params": (False, _params)}
#: A variant names itself and may override these top-level fields (params are merged).
VARIANT_FIELDS = {"name": (True, _variant_name), "params": (False, _params), "checks": (False, _list_of_objects),
                  "studies": (False, _studies), "quick": (False, _object), "full": (False, _object),
                  "tolerance": (False, _positive), "tolerance_why": (False, _string)}


def _check_fields(data, fields: dict, where: str) -> None:
    """One :class:`ValidationError` line for the first field of ``data`` that breaks ``fields``."""
    if not isinstance(data, dict):
        raise ValidationError(f"{where}: must be an object, not a {type(data).__name__}")
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ValidationError(f"{where}: unknown field {unknown[0]!r} (allowed: {', '.join(fields)})")
    for name, (required, check) in fields.items():
        if name not in data:
            if required:
                raise ValidationError(f"{where}: missing field {name!r}")
            continue
        why = check(data[name])
        if why:
            raise ValidationError(f"{where}: {name}: {why}")


def _check_case_data(data: dict, where: str) -> None:
    """The schema of the merged (variant applied) data of one case."""
    _check_fields(data, CASE_FIELDS, where)
    for mode in MODES:
        if mode in data:
            _check_fields(data[mode], MODE_FIELDS, f"{where}: {mode}")
            if data[mode]["passes"] > data[mode]["spp"]:
                raise ValidationError(f"{where}: {mode}: passes {data[mode]['passes']} exceeds spp "
                                      f"{data[mode]['spp']} (each pass needs a sample)")
    for i, check in enumerate(data["checks"]):
        label = f"{where}: checks[{i}]" + (f" {check['name']!r}" if isinstance(check.get("name"), str) else "")
        _check_fields(check, CHECK_FIELDS, label)
        for key in _NEEDS[data["measure"]]:
            if key not in check:
                raise ValidationError(f"{label}: missing field {key!r} (a {data['measure']} check needs "
                                      f"{', '.join(_NEEDS[data['measure']])})")


# --- cases --------------------------------------------------------------------------------------

_ANALYTIC_CACHE: dict[str, list[float]] = {}


@dataclass
class Case(PortableScenes):
    """One validation case (one scene with one set of parameters), checked against the schema."""

    name: str
    title: str
    scene: Path
    expectation: Path
    measure: str
    quantity: str
    units: str
    params: dict
    checks: list[dict]
    tolerance: float
    tolerance_why: str
    source: str
    requires: list[str] = field(default_factory=list)
    modes: dict = field(default_factory=dict)
    integrator_note: str = ""
    studies: list[str] = field(default_factory=list)
    methods: dict = field(default_factory=dict)

    def expression(self, index: int, key: str = "analytic") -> expression.Expression:
        """Check ``index``'s ``analytic`` (or ``expected``) expression, parsed."""
        check = self.checks[index]
        names = set(self.params)
        if key == "expected":  # the estimator's expectation may use the mode's params (the resolution)
            names.update(k for s in self.modes.values() for k in (s.get("params") or {}))
        try:
            return expression.parse(check[key], names)
        except expression.ExpressionError as e:
            raise ValidationError(f"{self.expectation}: check {check['name']!r}: {key}: {e}") from None

    def evaluate(self, index: int, key: str = "analytic", params: dict | None = None,
                 functions: dict | None = None):
        """The value of check ``index``'s ``key`` expression at ``params`` (default the case's)."""
        expr = self.expression(index, key)
        try:
            return expr.evaluate(self.params if params is None else params, functions)
        except expression.ExpressionError as e:
            raise ValidationError(f"{self.expectation}: check {self.checks[index]['name']!r}: {key}: {e}") from None

    def value(self, index: int, key: str = "analytic", params: dict | None = None) -> float:
        """:meth:`evaluate`, which must give one number (a check has one value)."""
        out = self.evaluate(index, key, params)
        if np.ndim(out):
            raise ValidationError(f"{self.expectation}: check {self.checks[index]['name']!r}: {key}: gives an "
                                  f"array of shape {np.shape(out)}, not one number")
        return float(out)

    def analytic_values(self) -> list[float]:
        key = json.dumps([self.params, [c["analytic"] for c in self.checks]], sort_keys=True, default=str)
        if key not in _ANALYTIC_CACHE:  # some expectations are quadratures (white furnace): compute once
            _ANALYTIC_CACHE[key] = [self.value(i) for i in range(len(self.checks))]
        return list(_ANALYTIC_CACHE[key])

    def settings(self, mode: str) -> dict:
        if mode not in self.modes:
            raise ValidationError(f"case {self.name} has no {mode!r} settings")
        return self.modes[mode]


def evaluate(expr, params: dict) -> float:
    """Evaluate an expression of the case-file language (a number, or text) over ``params``."""
    try:
        return float(expression.parse(expr, params).evaluate(params))
    except expression.ExpressionError as e:
        raise ValidationError(f"expression {expr!r}: {e}") from None


def pixel_analytic(case: Case, index: int = 0):
    """The analytic value of check ``index`` per pixel of its window: a float where it is uniform, else an array.

    A window mean in an expression comes from :func:`analytic.ortho_window_mean`;
    here it is replaced by :func:`analytic.ortho_pixel_means`, so the result is
    an array of the window's shape (rows, columns) whose mean is the check's
    value. Any other expression is uniform over the window.
    """
    def per_pixel(func, window, res, half_extent, radius=1.0, nodes=6):
        return analytic.ortho_pixel_means(func, window, res, half_extent, radius)

    out = case.evaluate(index, functions={"ortho_window_mean": per_pixel})
    return np.asarray(out, float) if np.ndim(out) else float(out)


def expected_values(case: Case, mode: str) -> list[float | None]:
    """Each check's ``expected`` (the estimator's expectation at ``mode``'s settings), or None where absent."""
    params = dict(case.params)
    params.update(case.settings(mode).get("params") or {})
    return [None if c.get("expected") is None else case.value(i, "expected", params)
            for i, c in enumerate(case.checks)]


def _case_from(data: dict, path: Path, variant: dict | None) -> Case:
    # A variant may override params (merged), checks, studies, the mode settings and the tolerance.
    suffix = None
    if variant is not None:
        _check_fields(variant, VARIANT_FIELDS, f"{path}: variant")
        why = _params(data.get("params", {}))  # checked before the variant's params are merged into it
        if why:
            raise ValidationError(f"{path}: params: {why}")
        suffix = variant["name"]
        data = dict(data, **{k: v for k, v in variant.items() if k not in ("name", "params")})
        data["params"] = {**data.get("params", {}), **variant.get("params", {})}
        data.pop("variants", None)
    where = f"{path}" + (f": variant {suffix!r}" if suffix else "")
    _check_case_data(data, where)
    scene = path.parent / data.get("scene", path.stem + ".xml")  # relative to the JSON file, or absolute
    if not scene.is_file():
        raise ValidationError(f"{path}: scene {scene.name} does not exist")
    case = Case(name=path.stem + (f"-{suffix}" if suffix else ""), title=data["title"] + (f" ({suffix})" if suffix
                                                                                          else ""),
                scene=scene, expectation=path, measure=data["measure"], quantity=data.get("quantity", "radiance"),
                units=data.get("units", ""), params=dict(data.get("params", {})), checks=list(data["checks"]),
                tolerance=float(data["tolerance"]), tolerance_why=data.get("tolerance_why", ""),
                source=data.get("source", ""), requires=list(data.get("requires", [])),
                modes={m: data[m] for m in MODES if m in data}, integrator_note=data.get("integrator", ""),
                studies=list(data.get("studies", [])), methods=dict(data.get("methods", {})))
    for i, check in enumerate(case.checks):  # parse every expression now: a bad one fails before any render
        for key in ("analytic", "expected"):
            if key in check:
                case.expression(i, key)
    return case


def _read_case_file(path: Path) -> dict:
    if path.stat().st_size > MAX_CASE_BYTES:
        raise ValidationError(f"{path}: {path.stat().st_size} bytes; a case file has at most {MAX_CASE_BYTES}")
    try:
        data = json.loads(path.read_text())
    except (ValueError, RecursionError) as e:
        raise ValidationError(f"{path}: not valid JSON ({' '.join(str(e).split())})") from None
    if not isinstance(data, dict):
        raise ValidationError(f"{path}: must be a JSON object, not a {type(data).__name__}")
    return data


def load_cases(directory: str | Path | None = None) -> list[Case]:
    """Every case of ``directory`` (default the bundled ``scenes/validation``), sorted by name."""
    directory = Path(directory) if directory else case_dir()
    if not directory.is_dir():
        raise ValidationError(f"{directory}: not a folder of case files (*.json beside their XML)")
    cases = []
    for path in sorted(directory.glob("*.json")):
        data = _read_case_file(path)
        variants = data.get("variants")
        if variants is not None:
            why = _list_of_objects(variants)
            if why:
                raise ValidationError(f"{path}: variants: {why}")
            base = {k: v for k, v in data.items() if k != "variants"}
            if "checks" not in base:  # every variant brings its own
                if any("checks" not in v for v in variants):
                    raise ValidationError(f"{path}: missing field 'checks' (at the top or in every variant)")
            cases.extend(_case_from(base, path, v) for v in variants)
        else:
            cases.append(_case_from(data, path, None))
    return cases


def select(cases: list[Case], pattern: str | None = None, mode: str = "full") -> list[Case]:
    """Cases with settings for ``mode`` whose name matches ``pattern`` (fnmatch; comma-separated alternatives)."""
    out = [c for c in cases if mode in c.modes]
    if pattern:
        pats = [p.strip() for p in pattern.split(",") if p.strip()]
        out = [c for c in out if any(fnmatch.fnmatchcase(c.name, p if any(ch in p for ch in "*?[") else f"*{p}*")
                                     for p in pats)]
    return out


def replace_check(case: Case, index: int, **changes) -> Case:
    """A copy of ``case`` with check ``index`` changed (e.g. a wrong receiver normal for a test)."""
    checks = [dict(c) for c in case.checks]
    checks[index].update(changes)
    return dataclasses.replace(case, checks=checks)
