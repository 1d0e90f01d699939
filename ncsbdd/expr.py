"""Arithmetic expressions of problem files: a small tree, evaluated with numpy, never `eval`ed.

The parser builds these nodes; `Plant` evaluates them on arrays of points; `stability`
differentiates them symbolically and encloses them in intervals.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass
from typing import Callable, Mapping, Sequence, Union

import numpy as np

__all__ = ["Expr", "Num", "Var", "Unary", "Binary", "Call", "FUNCTIONS", "CONSTANTS", "simplify", "substitute"]

Value = Union[float, np.ndarray]

#: user-callable functions and their arity; `sign` and `step` are internal (derivatives)
FUNCTIONS: dict[str, int] = {
    "sin": 1, "cos": 1, "tan": 1, "exp": 1, "log": 1, "sqrt": 1, "abs": 1, "tanh": 1,
    "atan": 1, "atan2": 2, "min": 2, "max": 2,
}
_INTERNAL: dict[str, int] = {"sign": 1, "step": 1}
CONSTANTS: dict[str, float] = {"pi": math.pi, "e": math.e}

_NUMPY = {
    "sin": np.sin, "cos": np.cos, "tan": np.tan, "exp": np.exp, "log": np.log,
    "sqrt": np.sqrt, "abs": np.abs, "tanh": np.tanh, "atan": np.arctan, "atan2": np.arctan2,
    "min": np.minimum, "max": np.maximum, "sign": np.sign,
    "step": lambda a: np.where(np.asarray(a) >= 0, 1.0, 0.0),
}

_OPERATORS = {"+": operator.add, "-": operator.sub, "*": operator.mul, "/": operator.truediv, "^": np.power}


class Expr:
    """Base of expression nodes (immutable, hashable)."""

    def evaluate(self, env: Mapping[str, Value]) -> Value:
        """Value of the expression, with names bound by `env` (arrays broadcast)."""
        raise NotImplementedError

    def compile(self, names: Sequence[str], constants: Mapping[str, float] | None = None
                ) -> Callable[[Sequence[Value]], Value]:
        """The expression as a function of the arrays `cols` bound to `names` (in that order).

        Built once from closures, one per node, with `constants` folded in: a call walks no tree
        and looks up no name, which is what small batches (one orbit step) pay for. It computes
        exactly what `evaluate` computes, in the same order.
        """
        return self._closure({n: i for i, n in enumerate(names)}, dict(constants or {}))

    def _closure(self, index: dict, constants: dict):
        raise NotImplementedError

    def diff(self, name: str) -> "Expr":
        """Symbolic partial derivative with respect to the variable `name`."""
        raise NotImplementedError

    def names(self) -> frozenset[str]:
        """Variable names the expression reads."""
        raise NotImplementedError

    # tiny builders that fold constants, so derivatives stay readable
    def __add__(self, other: "Expr") -> "Expr":
        return simplify(Binary("+", self, other))

    def __sub__(self, other: "Expr") -> "Expr":
        return simplify(Binary("-", self, other))

    def __mul__(self, other: "Expr") -> "Expr":
        return simplify(Binary("*", self, other))

    def __truediv__(self, other: "Expr") -> "Expr":
        return simplify(Binary("/", self, other))

    def __neg__(self) -> "Expr":
        return simplify(Unary("-", self))


@dataclass(frozen=True, eq=True)
class Num(Expr):
    value: float

    def evaluate(self, env):
        return self.value

    def _closure(self, index, constants):
        value = self.value
        return lambda cols: value

    def diff(self, name):
        return Num(0.0)

    def names(self):
        return frozenset()

    def __str__(self):
        return repr(self.value)


@dataclass(frozen=True, eq=True)
class Var(Expr):
    name: str

    def evaluate(self, env):
        return env[self.name]

    def _closure(self, index, constants):
        if self.name in index:
            return operator.itemgetter(index[self.name])
        value = constants[self.name]
        return lambda cols: value

    def diff(self, name):
        return Num(1.0 if name == self.name else 0.0)

    def names(self):
        return frozenset([self.name])

    def __str__(self):
        return self.name


@dataclass(frozen=True, eq=True)
class Unary(Expr):
    op: str  # only "-"
    arg: Expr

    def evaluate(self, env):
        return -self.arg.evaluate(env)

    def _closure(self, index, constants):
        arg = self.arg._closure(index, constants)
        return lambda cols: -arg(cols)

    def diff(self, name):
        return -self.arg.diff(name)

    def names(self):
        return self.arg.names()

    def __str__(self):
        return f"(-{self.arg})"


@dataclass(frozen=True, eq=True)
class Binary(Expr):
    op: str  # one of + - * / ^
    left: Expr
    right: Expr

    def evaluate(self, env):
        a, b = self.left.evaluate(env), self.right.evaluate(env)
        if self.op == "+":
            return a + b
        if self.op == "-":
            return a - b
        if self.op == "*":
            return a * b
        if self.op == "/":
            return a / b
        return np.power(a, b)

    def _closure(self, index, constants):
        op = _OPERATORS[self.op]
        left, right = self.left._closure(index, constants), self.right._closure(index, constants)
        if isinstance(self.right, Num):
            value = self.right.value
            return lambda cols: op(left(cols), value)
        if isinstance(self.left, Num):
            value = self.left.value
            return lambda cols: op(value, right(cols))
        return lambda cols: op(left(cols), right(cols))

    def diff(self, name):
        a, b = self.left, self.right
        da, db = a.diff(name), b.diff(name)
        if self.op == "+":
            return da + db
        if self.op == "-":
            return da - db
        if self.op == "*":
            return da * b + a * db
        if self.op == "/":
            return (da * b - a * db) / simplify(Binary("^", b, Num(2.0)))
        if isinstance(b, Num):  # a^c
            return Num(b.value) * simplify(Binary("^", a, Num(b.value - 1.0))) * da
        return self * (db * Call("log", (a,)) + b * da / a)

    def names(self):
        return self.left.names() | self.right.names()

    def __str__(self):
        return f"({self.left} {self.op} {self.right})"


@dataclass(frozen=True, eq=True)
class Call(Expr):
    fn: str
    args: tuple[Expr, ...]

    def __post_init__(self):
        arity = FUNCTIONS.get(self.fn, _INTERNAL.get(self.fn))
        if arity is None or arity != len(self.args):
            raise ValueError(f"Call: {self.fn} takes {arity} arguments, got {len(self.args)}")

    def evaluate(self, env):
        return _NUMPY[self.fn](*(arg.evaluate(env) for arg in self.args))

    def _closure(self, index, constants):
        fn, args = _NUMPY[self.fn], [arg._closure(index, constants) for arg in self.args]
        if len(args) == 1:
            (arg,) = args
            return lambda cols: fn(arg(cols))
        return lambda cols: fn(*(arg(cols) for arg in args))

    def diff(self, name):
        if self.fn in ("min", "max"):
            a, b = self.args
            pick_a = Call("step", (b - a if self.fn == "min" else a - b,))
            return pick_a * a.diff(name) + (Num(1.0) - pick_a) * b.diff(name)
        if self.fn == "atan2":
            y, x = self.args
            return (x * y.diff(name) - y * x.diff(name)) / (x * x + y * y)
        (a,) = self.args
        da = a.diff(name)
        if isinstance(simplify(da), Num) and simplify(da).value == 0.0:
            return Num(0.0)
        outer = {
            "sin": lambda: Call("cos", (a,)),
            "cos": lambda: -Call("sin", (a,)),
            "tan": lambda: Num(1.0) + self * self,
            "exp": lambda: self,
            "log": lambda: Num(1.0) / a,
            "sqrt": lambda: Num(0.5) / self,
            "abs": lambda: Call("sign", (a,)),
            "tanh": lambda: Num(1.0) - self * self,
            "atan": lambda: Num(1.0) / (Num(1.0) + a * a),
            "sign": lambda: Num(0.0),
            "step": lambda: Num(0.0),
        }[self.fn]()
        return outer * da

    def names(self):
        return frozenset().union(*(arg.names() for arg in self.args))

    def __str__(self):
        return f"{self.fn}({', '.join(map(str, self.args))})"


def simplify(node: Expr) -> Expr:
    """Fold constants and drop neutral elements at the top of `node` (one level)."""
    if isinstance(node, Unary):
        if isinstance(node.arg, Num):
            return Num(-node.arg.value)
        if isinstance(node.arg, Unary):
            return node.arg.arg
        return node
    if not isinstance(node, Binary):
        return node
    a, b, op = node.left, node.right, node.op
    if isinstance(a, Num) and isinstance(b, Num):
        with np.errstate(all="ignore"):  # 1/0 folds to inf, as numpy would evaluate it
            folded = Binary(op, Num(np.float64(a.value)), Num(np.float64(b.value))).evaluate({})
        return Num(float(folded))
    zero_a = isinstance(a, Num) and a.value == 0.0
    zero_b = isinstance(b, Num) and b.value == 0.0
    one_a = isinstance(a, Num) and a.value == 1.0
    one_b = isinstance(b, Num) and b.value == 1.0
    if op == "+":
        return b if zero_a else a if zero_b else node
    if op == "-":
        return a if zero_b else simplify(Unary("-", b)) if zero_a else node
    if op == "*":
        if zero_a or zero_b:
            return Num(0.0)
        return b if one_a else a if one_b else node
    if op == "/":
        return Num(0.0) if zero_a else a if one_b else node
    if op == "^":
        return Num(1.0) if zero_b else a if one_b else node
    return node


def substitute(expr: Expr, lets: dict) -> Expr:
    """`expr` with every `Var` named in `lets` replaced by its expression (`let NAME = EXPR`)."""
    if isinstance(expr, Var):
        return lets.get(expr.name, expr)
    if isinstance(expr, Unary):
        return Unary(expr.op, substitute(expr.arg, lets))
    if isinstance(expr, Binary):
        return Binary(expr.op, substitute(expr.left, lets), substitute(expr.right, lets))
    if isinstance(expr, Call):
        return Call(expr.fn, tuple(substitute(a, lets) for a in expr.args))
    return expr
