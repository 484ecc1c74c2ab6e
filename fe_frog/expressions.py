"""Safe user expressions: loads h_T(τ), h_F(τ), a prescribed ż(τ), and θ0(x).

A scene may write a load as a number (a constant), as ``"step"`` (the paper's unit
step, 1 for τ > 0, ERRATA 9), or as a formula in one variable, e.g.
``"1 - exp(-tau/0.5)"`` or ``"0.5*(1 - x**2)"``. Formulas are parsed with
:mod:`ast` and may use only numbers, the variable, arithmetic, comparisons and the
functions in :data:`FUNCTIONS`; anything else (attribute access, names, calls to
other functions) is rejected with a message naming the scene key.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable

import numpy as np

from fe_frog.parameters import ParameterError

__all__ = ["FUNCTIONS", "Expression", "parse_load"]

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
    "min": np.minimum,
    "max": np.maximum,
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
        try:
            tree = ast.parse(text.strip(), mode="eval")
        except SyntaxError as exc:
            raise ParameterError(f"{key} = {text!r} is not a valid formula: {exc.msg}") from None
        for node in ast.walk(tree):
            if not isinstance(node, _ALLOWED):
                raise ParameterError(
                    f"{key} = {text!r}: '{type(node).__name__}' is not allowed in a formula"
                )
            if isinstance(node, ast.Name) and node.id not in (var, *FUNCTIONS, *_CONSTANTS):
                raise ParameterError(
                    f"{key} = {text!r}: unknown name {node.id!r}; the variable is {var!r}, "
                    f"functions: {', '.join(FUNCTIONS)}"
                )
            if isinstance(node, ast.Call) and not (
                isinstance(node.func, ast.Name) and node.func.id in FUNCTIONS
            ):
                raise ParameterError(f"{key} = {text!r}: only {', '.join(FUNCTIONS)} may be called")
            if isinstance(node, ast.Constant) and not isinstance(node.value, int | float):
                raise ParameterError(f"{key} = {text!r}: only numeric constants are allowed")
        code = compile(tree, f"<{key}>", "eval")
        self._scalar = _make(code, var, _SCALAR_NS)
        self._array = _make(code, var, _ARRAY_NS)

    def __call__(self, value: float) -> float:
        """Evaluate at a float."""
        return float(self._scalar(value))

    def array(self, values: np.ndarray) -> np.ndarray:
        """Evaluate elementwise on an array."""
        out = self._array(np.asarray(values, dtype=float))
        return np.broadcast_to(np.asarray(out, dtype=float), np.shape(values)).copy()

    def __repr__(self) -> str:
        return f"Expression({self.text!r})"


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
        c = float(value)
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
        except (ValueError, ZeroDivisionError, OverflowError) as exc:
            raise ParameterError(f"{key} = {value!r} fails at {var} = {t:g}: {exc}") from None
        if not math.isfinite(v):
            raise ParameterError(f"{key} = {value!r} is not finite at {var} = {t:g}")
    return expr, value
