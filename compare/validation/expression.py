"""The expression language of case files' ``analytic`` and ``expected`` fields.

Case files are input, so their expressions are parsed, never handed to
``eval``: :func:`parse` reads the text with Python's :mod:`ast` and accepts
only this whitelist of nodes:

- numbers (finite; no booleans, strings or complex numbers);
- ``+ - * / **``, unary ``-`` and ``+``, parentheses;
- the names of the case's parameters, the constant ``pi`` and the functions of
  :data:`steradian.compare.analytic.FUNCTIONS` plus ``sqrt``, ``cos``, ``sin``,
  ``tan``, ``radians`` and ``norm`` (the Euclidean length of a vector);
- calls of those functions with positional arguments only; an argument may
  also be a list ``[a, b, c]`` (a vector or a pixel window) or a function's
  bare name (a function handed to another, e.g.
  ``ortho_window_mean(with_args(albedo_phong, 1.0, n), ...)``).

Everything else (attributes, subscripts, lambdas, comprehensions, keyword
arguments, strings, comparisons...) is rejected with one line naming the
offending token. The work is bounded: at most :data:`MAX_LENGTH` characters
and :data:`MAX_NODES` syntax nodes, lists of at most :data:`MAX_LIST`
elements, calls of at most :data:`MAX_ARGS` arguments, exponents with
``|exponent| <= MAX_EXPONENT`` and every intermediate result finite (so
``10**10**10`` is refused instead of computed), and the arguments that set
a function's work (a resolution, a node count) are bounded by
:data:`WORK_LIMITS`.

Public API: :func:`parse` -> :class:`Expression` (``.evaluate(values)``),
:class:`ExpressionError`, :data:`MATH`.
"""

from __future__ import annotations

import ast
import math
import operator
from dataclasses import dataclass
from typing import Callable, Iterable, Mapping

import numpy as np

from steradian.errors import SteradianError

from .. import analytic

__all__ = ["EXCLUDED", "MATH", "MAX_ARGS", "MAX_EXPONENT", "MAX_LENGTH", "MAX_LIST", "MAX_NODES", "WORK_LIMITS", "Expression",
           "ExpressionError", "parse"]

MAX_LENGTH = 1000
MAX_NODES = 200
MAX_LIST = 16
MAX_ARGS = 16
MAX_EXPONENT = 64

#: Elementary functions and constants beside analytic's (radians in, plain numbers out).
MATH: dict[str, object] = {"pi": math.pi, "sqrt": math.sqrt, "cos": math.cos, "sin": math.sin, "tan": math.tan,
                           "radians": math.radians, "norm": lambda v: float(np.linalg.norm(v))}

#: Arguments that set how much work a function does (resolutions, node counts): position -> largest value.
WORK_LIMITS: dict[str, dict[int, int]] = {
    "gauss_legendre": {0: 1024},
    "solid_angle_cube_face_pixels": {0: 2048},
    "solid_angle_meter_expectation": {2: 2048, 3: 64},
    "ortho_window_mean": {5: 16},
}
#: Building blocks that case files do not call (:func:`steradian.compare.validation.cases.pixel_analytic` swaps the
#: per-pixel means in for a window mean itself; their work grows with the window's area).
EXCLUDED = frozenset({"ortho_pixel_means"})

_BINARY = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv,
           ast.Pow: operator.pow}
_UNARY = {ast.USub: operator.neg, ast.UAdd: operator.pos}


class ExpressionError(SteradianError):
    """An expression is not in the language, or cannot be evaluated."""


def _functions() -> dict[str, Callable]:
    funcs = {k: v for k, v in analytic.FUNCTIONS.items() if k not in EXCLUDED}
    funcs.update({k: v for k, v in MATH.items() if callable(v)})
    return funcs


def _allowed(params: Iterable[str]) -> str:
    names = ", ".join(sorted(params)) or "none"
    return (f"allowed: numbers, + - * / **, parentheses, lists [a, b], parameters {names}, pi, and calls with "
            "positional arguments of sqrt, cos, sin, tan, radians, norm and the functions of "
            "steradian.compare.analytic")


def _token(node: ast.AST, text: str) -> str:
    """The offending token of a node outside the language, for the message."""
    if isinstance(node, ast.Attribute):
        return repr(node.attr)
    if isinstance(node, ast.Lambda):
        return "'lambda'"
    if isinstance(node, (ast.ListComp, ast.SetComp, ast.DictComp, ast.GeneratorExp, ast.comprehension)):
        return "'for' (a comprehension)"
    if isinstance(node, ast.Subscript):
        return "'[...]' (a subscript)"
    if isinstance(node, ast.keyword):
        return f"'{node.arg}=' (a keyword argument)" if node.arg else "'**' (keyword unpacking)"
    if isinstance(node, ast.Starred):
        return "'*' (argument unpacking)"
    if isinstance(node, ast.Constant):
        shown = repr(node.value) if len(repr(node.value)) <= 40 else repr(node.value)[:37] + "..."
        if isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
            return shown
        return f"{shown} (a {type(node.value).__name__}, not a number)"
    if isinstance(node, (ast.BinOp, ast.UnaryOp, ast.BoolOp, ast.Compare)):
        op = getattr(node, "op", None) or (node.ops[0] if isinstance(node, ast.Compare) else None)
        return f"'{type(op).__name__}' (an operator)"
    segment = ast.get_source_segment(text, node)
    return repr(segment if segment and len(segment) <= 40 else type(node).__name__)


@dataclass(frozen=True)
class Expression:
    """A parsed expression: :meth:`evaluate` computes it over parameter values."""

    text: str
    tree: ast.Expression
    names: frozenset  # the parameter names it may use

    def evaluate(self, values: Mapping[str, object], functions: Mapping[str, Callable] | None = None):
        """The value (a float or, from a function returning one, an array) at ``values`` of the parameters.

        ``functions`` replaces functions by name (e.g. a window mean by its per-pixel means).
        """
        funcs = _functions()
        funcs.update(functions or {})
        out = _Evaluator(self.text, values, funcs).value(self.tree.body)
        return _number(out, "the expression's value")


def parse(text, params: Iterable[str]) -> Expression:
    """Parse ``text`` (a string, or a plain number) over the parameter names ``params``.

    Raises :class:`ExpressionError` (one line, naming the offending token)
    for anything outside the language; nothing is evaluated here except the
    exponents made of numbers alone, which are checked against their bound.
    """
    params = frozenset(params)
    if isinstance(text, bool) or not isinstance(text, (str, int, float)):
        raise ExpressionError(f"{text!r} is not an expression (a string or a number)")
    text = str(text).strip()
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"{len(text)} characters; at most {MAX_LENGTH}")
    try:
        tree = ast.parse(text, mode="eval")
    except (SyntaxError, ValueError, MemoryError, RecursionError) as e:
        where = f" at column {e.offset}" if getattr(e, "offset", None) else ""
        shown = text if len(text) <= 60 else text[:57] + "..."
        raise ExpressionError(f"{shown!r} is not an expression (syntax error{where})") from None
    nodes = list(ast.walk(tree))
    if len(nodes) > MAX_NODES:
        raise ExpressionError(f"{len(nodes)} syntax nodes; at most {MAX_NODES}")
    _Checker(text, params).check(tree.body)
    return Expression(text, tree, params)


class _Checker:
    """The static half of the language: node types, names, call shapes."""

    def __init__(self, text: str, params: frozenset):
        self.text, self.params, self.functions = text, params, _functions()

    def reject(self, node: ast.AST, why: str = "is not allowed"):
        raise ExpressionError(f"{_token(node, self.text)} {why} ({_allowed(self.params)})")

    def check(self, node: ast.AST, argument: bool = False) -> None:
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                self.reject(node)
            try:
                finite = math.isfinite(float(node.value))
            except OverflowError:
                finite = False
            if not finite:
                self.reject(node, "is not a finite number")
        elif isinstance(node, ast.Name):
            if node.id in self.params or node.id == "pi":
                return
            if node.id in self.functions:
                if not argument:
                    self.reject(node, "is a function: call it, or hand it to another function as an argument")
                return
            self.reject(node, "is not a parameter of the case or a known function")
        elif isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
            self.check(node.left)
            self.check(node.right)
            if isinstance(node.op, ast.Pow) and _numbers_only(node.right):
                _check_exponent(_Evaluator(self.text, {}, {}).value(node.right))
        elif isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
            self.check(node.operand)
        elif isinstance(node, ast.List) and argument:
            if len(node.elts) > MAX_LIST:
                self.reject(node, f"has {len(node.elts)} elements; at most {MAX_LIST}")
            for e in node.elts:
                self.check(e, argument=True)
        elif isinstance(node, ast.Call):
            self.check_call(node)
        else:
            self.reject(node)

    def check_call(self, node: ast.Call) -> None:
        if node.keywords:
            self.reject(node.keywords[0])
        if not isinstance(node.func, ast.Name):
            self.reject(node.func)
        if node.func.id not in self.functions:
            self.reject(node.func, "is not a function of the language")
        if len(node.args) > MAX_ARGS:
            self.reject(node, f"has {len(node.args)} arguments; at most {MAX_ARGS}")
        for a in node.args:
            if isinstance(a, ast.Starred):
                self.reject(a)
            self.check(a, argument=True)


def _numbers_only(node: ast.AST) -> bool:
    return all(isinstance(n, (ast.Constant, ast.BinOp, ast.UnaryOp, ast.operator, ast.unaryop))
               for n in ast.walk(node))


def _check_exponent(e) -> None:
    if np.ndim(e) or not (abs(float(e)) <= MAX_EXPONENT):
        raise ExpressionError(f"exponent {e!r} is out of range (|exponent| <= {MAX_EXPONENT})")


def _number(x, what: str):
    """``x`` if it is a finite number or a finite numeric array, else an error."""
    if isinstance(x, (bool, np.bool_, complex)) or callable(x) or isinstance(x, (list, tuple, str)):
        raise ExpressionError(f"{what}: {type(x).__name__} where a number is needed")
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ExpressionError(f"{what}: {type(x).__name__} where a number is needed") from None
    if not np.all(np.isfinite(arr)):
        raise ExpressionError(f"{what}: not finite ({x!r})")
    return float(arr) if arr.ndim == 0 else arr


class _Evaluator:
    """The dynamic half: arithmetic in floats, every result checked finite."""

    def __init__(self, text: str, values: Mapping, functions: Mapping):
        self.text, self.values, self.functions = text, values, functions

    def value(self, node: ast.AST):
        if isinstance(node, ast.Constant):
            return float(node.value)
        if isinstance(node, ast.Name):
            if node.id in self.values:
                v = self.values[node.id]
                return [float(x) for x in v] if isinstance(v, (list, tuple)) else _number(v, node.id)
            if node.id == "pi":
                return math.pi
            if node.id in self.functions:
                return self.functions[node.id]  # a function handed to another (the checker allowed only that)
            raise ExpressionError(f"parameter {node.id!r} has no value here (given: {', '.join(sorted(self.values))})")
        if isinstance(node, ast.List):
            return [self.value(e) for e in node.elts]
        if isinstance(node, ast.UnaryOp):
            return _number(_UNARY[type(node.op)](_number(self.value(node.operand), "operand")), "result")
        if isinstance(node, ast.BinOp):
            left = _number(self.value(node.left), "operand")
            right = _number(self.value(node.right), "operand")
            if isinstance(node.op, ast.Pow):
                _check_exponent(right)
            try:
                with np.errstate(all="raise"):
                    out = _BINARY[type(node.op)](left, right)
            except (ArithmeticError, FloatingPointError) as e:
                raise ExpressionError(f"{ast.get_source_segment(self.text, node) or 'arithmetic'}: "
                                      f"{type(e).__name__}: {e}") from None
            return _number(out, ast.get_source_segment(self.text, node) or "result")
        if isinstance(node, ast.Call):
            return self.call(node)
        raise ExpressionError(f"{_token(node, self.text)} is not allowed")  # unreachable after the checker

    def call(self, node: ast.Call):
        name = node.func.id
        args = [self.value(a) for a in node.args]
        for i, most in WORK_LIMITS.get(name, {}).items():
            if i < len(args) and not (isinstance(args[i], float) and 0 <= args[i] <= most):
                raise ExpressionError(f"{name}(...): argument {i + 1} is {args[i]!r}; it sets the work and must be "
                                      f"a number in [0, {most}]")
        try:
            out = self.functions[name](*args)
        except SteradianError:
            raise
        except Exception as e:  # a domain error or a wrong argument count: one line, not a traceback
            msg = " ".join(str(e).split()) or type(e).__name__
            raise ExpressionError(f"{name}(...): {type(e).__name__}: {msg}") from None
        return out if callable(out) else _number(out, f"{name}(...)")
