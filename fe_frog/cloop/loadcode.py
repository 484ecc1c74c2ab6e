"""Formula loads as programs for the compiled loop: the validated AST, translated.

A load h_T(τ), h_F(τ) or a velocity drive ż(τ) given as a formula
(:class:`fe_frog.core.expressions.Expression`) is evaluated by the Python coupler at every
stage. The compiled loop evaluates the same formula from a small postfix program, a
list of (op, argument) pairs of :data:`~fe_frog.cloop.layout.EXPR_OPS` that
``loop.c``'s ``expr_eval`` interprets on a stack. The translation is of the very tree
Expression validated (the same parse, the same node checks, every constant made a float
as Expression makes it), node by node:

* numbers, the variable, ``pi`` and ``e``: ``const``/``var``;
* ``+ - * / ** %`` and unary ``- +``: Python's float semantics (``loop.c``'s ``py_pow``
  and ``py_mod`` are CPython's float_pow and float_rem; division and ``%`` by zero,
  overflow of ``**``, a negative base with a fractional exponent fail);
* the functions: the same libm calls CPython's math module makes, failing where it
  raises (a NaN from a non-NaN argument, an infinity from a finite one); ``min``/``max``
  of n arguments fold left as the builtins do; ``abs``; ``heaviside``;
* one comparison ``a < b`` (1.0 or 0.0); ``x if c else y`` by jumps, so the branch not
  taken is not evaluated, as in Python.

A failure sets a flag and the loop hands the step over to the Python coupler, which
evaluates the formula itself and raises what it raises (``HANDOVER``). So where the
program gives a value it is Python's, and where Python fails the program fails; the
program also fails where Python goes on with a complex intermediate (a negative base to a
fractional power, which Python's ``abs()`` or a conditional's test turns back into a
float): that step, too, is Python's (``tests/test_compiled_events.py`` checks this on
random formulas).

What is *not* translated, because the two evaluations could differ, is refused with the
reason (:func:`compile_formula` returns it; the scene runs the Python loop and the
summary says why): a chained comparison ``a < b < c`` (Python short-circuits it), and
arithmetic whose operands are all comparison results (Python computes it on ints, where
``-(tau > 1)`` is 0, not the float −0.0; ``min``/``max``/``abs``/a conditional may
pass such an int on), and programs deeper than
:data:`~fe_frog.cloop.layout.EXPR_STACK`.
"""

from __future__ import annotations

import ast
import math

from fe_frog.cloop import layout as loop_layout

__all__ = ["FUNCTION_OPS", "compile_formula", "load_program"]

_OP = loop_layout.index(loop_layout.EXPR_OPS)
_BIN = {ast.Add: "add", ast.Sub: "sub", ast.Mult: "mul", ast.Div: "div", ast.Pow: "pow",
        ast.Mod: "mod"}  # fmt: skip
_UN = {ast.USub: "neg", ast.UAdd: "pos"}
_CMP = {ast.Lt: "lt", ast.LtE: "le", ast.Gt: "gt", ast.GtE: "ge"}
#: the functions of :data:`fe_frog.core.expressions.FUNCTIONS`, by op name
FUNCTION_OPS = ("exp", "log", "sqrt", "sin", "cos", "tan", "tanh", "sinh", "cosh", "abs",
                "min", "max", "heaviside")  # fmt: skip
_CONSTANTS = {"pi": math.pi, "e": math.e}


class Refused(ValueError):
    """The formula cannot be evaluated by the compiled loop exactly as Python does."""


class _Translator:
    def __init__(self, var: str) -> None:
        self.var = var
        self.code: list[list[float]] = []
        self.depth = 0
        self.max_depth = 0

    def emit(self, op: str, arg: float = 0.0, push: int = 0) -> int:
        self.code.append([float(_OP[op]), float(arg)])
        self.depth += push
        self.max_depth = max(self.max_depth, self.depth)
        return len(self.code) - 1

    def visit(self, node: ast.AST) -> bool:
        """Emit node's program; True when its value may be a Python int (a comparison's)."""
        if isinstance(node, ast.Expression):
            return self.visit(node.body)
        if isinstance(node, ast.Constant):
            self.emit("const", float(node.value), +1)  # as expressions._FloatConstants
            return False
        if isinstance(node, ast.Name):
            if node.id == self.var:
                self.emit("var", 0.0, +1)
            else:
                self.emit("const", _CONSTANTS[node.id], +1)
            return False
        if isinstance(node, ast.BinOp):
            a = self.visit(node.left)
            b = self.visit(node.right)
            if a and b:
                raise Refused("arithmetic on two comparison results (Python computes it on ints)")
            self.emit(_BIN[type(node.op)], 0.0, -1)
            return False
        if isinstance(node, ast.UnaryOp):
            if self.visit(node.operand):
                raise Refused("a sign applied to a comparison result (Python: an int)")
            self.emit(_UN[type(node.op)])
            return False
        if isinstance(node, ast.Compare):
            if len(node.ops) != 1:
                raise Refused("a chained comparison (Python short-circuits it)")
            self.visit(node.left)
            self.visit(node.comparators[0])
            self.emit(_CMP[type(node.ops[0])], 0.0, -1)
            return True
        if isinstance(node, ast.IfExp):
            self.visit(node.test)
            jf = self.emit("jump_if_false", 0.0, -1)
            a = self.visit(node.body)
            self.depth -= 1  # the other branch pushes the same slot
            j = self.emit("jump")
            self.code[jf][1] = float(len(self.code))
            b = self.visit(node.orelse)
            self.code[j][1] = float(len(self.code))
            return a or b
        if isinstance(node, ast.Call):
            name = node.func.id
            ints = [self.visit(arg) for arg in node.args]
            n = len(node.args)
            self.emit(name, float(n), 1 - n)
            if name in ("min", "max"):
                return any(ints)
            return name == "abs" and ints[0]
        raise Refused(f"{type(node).__name__} is not translated")  # Expression rejects it


def compile_formula(text: str, var: str, key: str) -> tuple[list[float] | None, str | None]:
    """(the program as a flat list of doubles, None), or (None, why it stays with Python).

    ``text`` must be a formula :class:`~fe_frog.core.expressions.Expression` accepts (it is
    validated here again, with the same messages).
    """
    from fe_frog.core.expressions import Expression

    Expression(text, var, key)  # the validation (raises ParameterError)
    tree = ast.parse(text.strip(), mode="eval")
    tr = _Translator(var)
    try:
        tr.visit(tree)
    except Refused as exc:
        return None, f"{key} = {text!r}: {exc}"
    except RecursionError:
        return None, f"{key} = {text!r}: nested too deeply to translate"
    tr.emit("end")
    if tr.max_depth > loop_layout.EXPR_STACK:
        return None, f"{key} = {text!r}: needs a stack deeper than {loop_layout.EXPR_STACK}"
    return [x for pair in tr.code for x in pair], None


def load_program(key: str, value, var: str = "tau") -> tuple[tuple[float, float, list], str | None]:
    """((kind, value, program), None) of a scene load for the loop, or (None, why not).

    kind as :data:`~fe_frog.cloop.layout.LOADS`: a number is ``constant``,
    ``"step"`` is ``step``, any other string a ``formula`` with its program (value: 0,
    its offset is set when the programs are packed).
    """
    if isinstance(value, bool) or value is None:
        return None, f"{key} = {value!r}"
    if isinstance(value, int | float):
        return (float(loop_layout.LOADS.index("constant")), float(value), []), None
    if isinstance(value, str) and value.strip() == "step":
        return (float(loop_layout.LOADS.index("step")), 1.0, []), None
    if isinstance(value, str):
        prog, why = compile_formula(value, var, key)
        if prog is None:
            return None, why
        return (float(loop_layout.LOADS.index("formula")), 0.0, prog), None
    return None, f"{key} = {value!r}"
