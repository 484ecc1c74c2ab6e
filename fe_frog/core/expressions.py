"""Safe user expressions: loads h_T(τ), h_F(τ), a prescribed ż(τ), and θ0(x).

A scene may write a load as a number (a constant), as ``"step"`` (the paper's unit
step, 1 for τ > 0, paper notes §9), or as a formula in one variable, e.g.
``"1 - exp(-tau/0.5)"`` or ``"0.5*(1 - x**2)"``. Formulas are parsed with
:mod:`ast` and may use only numbers, the variable, arithmetic, comparisons and the
functions in :data:`FUNCTIONS`; anything else (attribute access, names, calls to
other functions, a wrong number of arguments) is rejected with a message naming the
scene key.

Evaluation is bounded: a formula has at most :data:`MAX_LENGTH` characters, and every
integer constant is made a float before anything is evaluated, so ``(10**7)**(10**6)``
overflows at once (an error) instead of computing a seven-million-digit integer. Float
arithmetic on a formula of bounded length takes bounded time. A failure while evaluating
(division by zero, overflow, a complex or undefined value) is an :class:`ArithmeticError`
or :class:`ValueError`; :func:`parse_load` and the scene turn it into a
:class:`~fe_frog.core.parameters.ParameterError` naming the key.
"""

from __future__ import annotations

import ast
import functools
import math
from collections.abc import Callable

import numpy as np

from fe_frog.core.parameters import ParameterError

__all__ = ["EVAL_ERRORS", "FUNCTIONS", "MAX_LENGTH", "Expression", "eval_error", "parse_load"]

#: The longest formula accepted [characters].
MAX_LENGTH = 2000
#: What evaluating a valid formula may raise: division by zero, overflow, a math domain
#: error or a complex result (all reported against the scene key by the callers).
EVAL_ERRORS = (ArithmeticError, ValueError)

FUNCTIONS = (
    "exp",
    "log",
    "sqrt",
    "sin",
    "cos",
    "tan",
    "tanh",
    "sinh",
    "cosh",
    "abs",
    "min",
    "max",
    "heaviside",
)
#: Functions of two or more arguments; every other function takes exactly one.
_VARIADIC = ("min", "max")
_CONSTANTS = {"pi": math.pi, "e": math.e}
_ALLOWED = (
    ast.Expression,
    ast.BinOp,
    ast.UnaryOp,
    ast.Constant,
    ast.Name,
    ast.Load,
    ast.Call,
    ast.Compare,
    ast.IfExp,
    ast.Add,
    ast.Sub,
    ast.Mult,
    ast.Div,
    ast.Pow,
    ast.Mod,
    ast.USub,
    ast.UAdd,
    ast.Lt,
    ast.LtE,
    ast.Gt,
    ast.GtE,
)


def eval_error(exc: BaseException) -> str:
    """A short description of an :data:`EVAL_ERRORS` exception for a one-line message."""
    if isinstance(exc, OverflowError):
        return "overflow"
    if isinstance(exc, ZeroDivisionError):
        return "division by zero"
    return str(exc) or type(exc).__name__


def _heaviside_scalar(x: float) -> float:
    return 1.0 if x > 0 else 0.0


_SCALAR_NS = {
    "exp": math.exp,
    "log": math.log,
    "sqrt": math.sqrt,
    "sin": math.sin,
    "cos": math.cos,
    "tan": math.tan,
    "tanh": math.tanh,
    "sinh": math.sinh,
    "cosh": math.cosh,
    "abs": abs,
    "min": min,
    "max": max,
    "heaviside": _heaviside_scalar,
    **_CONSTANTS,
}
_ARRAY_NS = {
    "exp": np.exp,
    "log": np.log,
    "sqrt": np.sqrt,
    "sin": np.sin,
    "cos": np.cos,
    "tan": np.tan,
    "tanh": np.tanh,
    "sinh": np.sinh,
    "cosh": np.cosh,
    "abs": np.abs,
    "min": lambda *a: functools.reduce(np.minimum, a),
    "max": lambda *a: functools.reduce(np.maximum, a),
    "heaviside": lambda x: np.where(x > 0, 1.0, 0.0),
    **_CONSTANTS,
}


class Expression:
    """A validated formula in one variable, callable on floats or NumPy arrays.

    Args:
        text: the formula.
        var: its variable, ``"tau"`` or ``"x"``.
        key: the scene key it belongs to (for error messages).
    """

    def __init__(self, text: str, var: str, key: str) -> None:
        self.text = text
        self.var = var
        self.key = key
        shown = text if len(text) <= 60 else text[:57] + "..."
        if len(text) > MAX_LENGTH:
            raise ParameterError(
                f"{key} = {shown!r}: a formula has at most {MAX_LENGTH} characters, "
                f"got {len(text)}"
            )
        try:
            tree = ast.parse(text.strip(), mode="eval")
        except SyntaxError as exc:
            raise ParameterError(f"{key} = {shown!r} is not a valid formula: {exc.msg}") from None
        except (ValueError, RecursionError, MemoryError):  # NUL bytes; nesting too deep
            raise ParameterError(f"{key} = {shown!r} is not a valid formula") from None
        for node in ast.walk(tree):
            _check_node(node, shown, var, key)
        tree = ast.fix_missing_locations(_FloatConstants(shown, key).visit(tree))
        try:
            code = compile(tree, f"<{key}>", "eval")
        except (RecursionError, MemoryError, ValueError):
            raise ParameterError(f"{key} = {shown!r} is nested too deeply") from None
        self._scalar = _make(code, var, _SCALAR_NS)
        self._array = _make(code, var, _ARRAY_NS)

    def __call__(self, value: float) -> float:
        """Evaluate at a float.

        Raises:
            ArithmeticError: division by zero or overflow.
            ValueError: a math domain error or a complex result.
        """
        out = self._scalar(value)
        if isinstance(out, complex):  # e.g. (-1)**0.5
            raise ValueError(f"complex value {out}")
        return float(out)

    def array(self, values: np.ndarray) -> np.ndarray:
        """Evaluate elementwise on an array; NaN where the formula has no real value.

        A formula that cannot be vectorized (a conditional, a chained comparison) or
        fails on constants is evaluated point by point.
        """
        x = np.asarray(values, dtype=float)
        try:
            with np.errstate(all="ignore"):
                out = np.asarray(self._array(x))
            if out.dtype.kind == "c":
                raise ValueError("complex value")
            out = out.astype(float)
        except (*EVAL_ERRORS, TypeError):
            out = np.array([self._point(v) for v in x.ravel()]).reshape(x.shape)
        return np.broadcast_to(out, np.shape(values)).copy()

    def _point(self, value: float) -> float:
        try:
            return self(float(value))
        except EVAL_ERRORS:
            return math.nan

    def __repr__(self) -> str:
        return f"Expression({self.text!r})"


def _check_node(node: ast.AST, shown: str, var: str, key: str) -> None:
    """Reject a syntax node a formula may not contain (:data:`_ALLOWED`, names, calls)."""
    if not isinstance(node, _ALLOWED):
        raise ParameterError(
            f"{key} = {shown!r}: '{type(node).__name__}' is not allowed in a formula"
        )
    if isinstance(node, ast.Name) and node.id not in (var, *FUNCTIONS, *_CONSTANTS):
        raise ParameterError(
            f"{key} = {shown!r}: unknown name {node.id!r}; the variable is {var!r}, "
            f"functions: {', '.join(FUNCTIONS)}"
        )
    if isinstance(node, ast.Call):
        if not (isinstance(node.func, ast.Name) and node.func.id in FUNCTIONS):
            raise ParameterError(f"{key} = {shown!r}: only {', '.join(FUNCTIONS)} may be called")
        name, n = node.func.id, len(node.args)
        if node.keywords or (n < 2 if name in _VARIADIC else n != 1):
            need = "two or more arguments" if name in _VARIADIC else "one argument"
            raise ParameterError(f"{key} = {shown!r}: {name}() takes {need}")
    if isinstance(node, ast.Constant) and not isinstance(node.value, int | float):
        raise ParameterError(f"{key} = {shown!r}: only numeric constants are allowed")


class _FloatConstants(ast.NodeTransformer):
    """Make every integer constant a float, so no operation computes a huge integer."""

    def __init__(self, shown: str, key: str) -> None:
        self.shown, self.key = shown, key

    def visit_Constant(self, node: ast.Constant) -> ast.Constant:
        try:
            value = float(node.value)
        except OverflowError:
            raise ParameterError(
                f"{self.key} = {self.shown!r}: the constant is too large for a float"
            ) from None
        return ast.copy_location(ast.Constant(value), node)


def _make(code, var: str, ns: dict) -> Callable:
    env = {"__builtins__": {}, **ns}

    def f(value):
        return eval(code, env, {var: value})

    return f


def _step(tau: float) -> float:
    return 1.0 if tau > 0.0 else 0.0


def parse_load(key: str, value, var: str = "tau") -> tuple[Callable[[float], float], str]:
    """Turn a scene load entry into a scalar function of τ and a description.

    Accepted: a number (constant), ``"step"`` (1 for τ > 0), or a formula in ``var``.
    The result is checked to be finite at a few sample times.
    """
    if isinstance(value, bool):
        raise ParameterError(f"{key} must be a number, 'step' or a formula, got {value!r}")
    if isinstance(value, int | float):
        try:
            c = float(value)
        except OverflowError:
            raise ParameterError(
                f"{key} must be finite, got an integer too large for a float"
            ) from None
        if not math.isfinite(c):
            raise ParameterError(f"{key} must be finite, got {value!r}")
        return (lambda _t, c=c: c), f"{c:g}"
    if not isinstance(value, str):
        raise ParameterError(f"{key} must be a number, 'step' or a formula, got {value!r}")
    if value.strip() == "step":
        return _step, "step"
    expr = Expression(value, var, key)
    for t in (0.0, 0.5, 1.0, 10.0):
        try:
            v = expr(t)
        except EVAL_ERRORS as exc:
            raise ParameterError(
                f"{key} = {value!r} fails at {var} = {t:g}: {eval_error(exc)}"
            ) from None
        if not math.isfinite(v):
            raise ParameterError(f"{key} = {value!r} is not finite at {var} = {t:g}")
    return expr, value
