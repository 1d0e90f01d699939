"""Interval arithmetic over the expression tree, and the plant's state Jacobian.

`interval_eval` encloses the values of an expression (`ncsbdd.expr`) over boxes of its
variables; `Jacobian` gives ``df/dx`` exactly at points (from the plant's expressions, or by
central differences for a Python callable) and encloses it over boxes of ``X x U``.

Soundness is up to floating point: interval endpoints are rounded outward (one ulp for the
arithmetic operations, four for library functions). Partial functions (``sqrt``, ``log``, real
powers, division by an interval holding 0) give ``[-inf, inf]`` on an interval that leaves their
domain, so a box where the plant may be undefined is never certified. For the
non-smooth ``abs``, ``min``, ``max`` the Jacobian is the chain rule with ``sign`` and ``step``,
which holds almost everywhere along each segment, so the mean-value argument of `rate` stands.
"""

from __future__ import annotations

import math
from typing import Callable, Mapping

import numpy as np

from ..errors import ParameterError
from ..expr import Binary, Call, Expr, Num, Unary, Var

__all__ = ["Interval", "interval_eval", "Jacobian"]

Interval = tuple[np.ndarray, np.ndarray]


# --------------------------------------------------------------------------------------------
# interval arithmetic over the expression tree
# --------------------------------------------------------------------------------------------

def _nan_to_wide(lo: np.ndarray, hi: np.ndarray) -> Interval:
    bad = np.isnan(lo) | np.isnan(hi)
    if np.any(bad):
        lo, hi = np.where(bad, -np.inf, lo), np.where(bad, np.inf, hi)
    return lo, hi


def _round_out(lo: np.ndarray, hi: np.ndarray) -> Interval:
    """One ulp outward: enough for the correctly rounded operations + - * /."""
    return _nan_to_wide(np.nextafter(lo, -np.inf), np.nextafter(hi, np.inf))


def _widen(lo: np.ndarray, hi: np.ndarray, ulps: float = 4.0) -> Interval:
    """A few ulps outward, for library functions (sin, exp, pow, ...)."""
    with np.errstate(invalid="ignore"):
        lo = np.where(np.isfinite(lo), lo - ulps * np.abs(np.spacing(lo)), lo)
        hi = np.where(np.isfinite(hi), hi + ulps * np.abs(np.spacing(hi)), hi)
    return _nan_to_wide(lo, hi)


def _mul(a: Interval, b: Interval) -> Interval:
    with np.errstate(invalid="ignore", over="ignore"):
        p = np.stack(np.broadcast_arrays(a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1]))
    p = np.where(np.isnan(p), 0.0, p)  # 0 * inf = 0 in interval products
    return _round_out(p.min(axis=0), p.max(axis=0))


def _reciprocal(b: Interval) -> Interval:
    lo, hi = b
    ok = (lo > 0) | (hi < 0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        rlo, rhi = np.where(ok, 1.0 / hi, -np.inf), np.where(ok, 1.0 / lo, np.inf)
    return _round_out(rlo, rhi)


def _monotone(fn: Callable, a: Interval, lo_min: float = -np.inf, hi_max: float = np.inf) -> Interval:
    with np.errstate(all="ignore"):
        lo, hi = _widen(fn(a[0]), fn(a[1]))
    return np.maximum(lo, lo_min), np.minimum(hi, hi_max)


def _periodic(a: Interval, fn: Callable, at_max: float, at_min: float) -> Interval:
    """Enclosure of sin or cos: extrema where the interval holds ``at_max + 2k pi`` etc."""
    lo, hi = a
    two_pi = 2.0 * math.pi
    with np.errstate(all="ignore"):
        flo, fhi = fn(lo), fn(hi)
        rlo, rhi = _widen(np.minimum(flo, fhi), np.maximum(flo, fhi))
        slack = 1e-9 * (1.0 + np.abs(lo) + np.abs(hi))  # err on the side of holding an extremum
        k_max = np.ceil((lo - at_max) / two_pi - 1e-9)
        has_max = at_max + two_pi * k_max <= hi + slack
        k_min = np.ceil((lo - at_min) / two_pi - 1e-9)
        has_min = at_min + two_pi * k_min <= hi + slack
    wide = ~np.isfinite(lo) | ~np.isfinite(hi) | (hi - lo >= two_pi)
    rhi = np.where(has_max | wide, 1.0, np.minimum(rhi, 1.0))
    rlo = np.where(has_min | wide, -1.0, np.maximum(rlo, -1.0))
    return rlo, rhi


def _tan(a: Interval) -> Interval:
    lo, hi = a
    with np.errstate(all="ignore"):
        k = np.ceil((lo - math.pi / 2) / math.pi - 1e-9)
        pole = math.pi / 2 + math.pi * k <= hi + 1e-9 * (1.0 + np.abs(lo) + np.abs(hi))
        rlo, rhi = _widen(np.tan(lo), np.tan(hi))
    wide = pole | ~np.isfinite(lo) | ~np.isfinite(hi)
    return np.where(wide, -np.inf, rlo), np.where(wide, np.inf, rhi)


def _outside(a: Interval, lower: float) -> np.ndarray:
    """Where the interval leaves the domain ``[lower, inf)`` of a partial function."""
    return a[0] < lower


def _undefined(r: Interval, bad: np.ndarray) -> Interval:
    return np.where(bad, -np.inf, r[0]), np.where(bad, np.inf, r[1])


def _sqrt(a: Interval) -> Interval:
    return _undefined(_monotone(np.sqrt, a, lo_min=0.0), _outside(a, 0.0))


def _log(a: Interval) -> Interval:
    return _undefined(_monotone(np.log, a), _outside(a, 0.0))


def _abs(a: Interval) -> Interval:
    lo, hi = a
    rlo = np.where(lo >= 0, lo, np.where(hi <= 0, -hi, 0.0))
    rhi = np.maximum(np.abs(lo), np.abs(hi))
    return rlo, rhi  # exact: negation and max do not round


def _int_power(a: Interval, p: int) -> Interval:
    if p == 0:
        return np.ones_like(a[0]), np.ones_like(a[1])
    if p < 0:
        return _reciprocal(_int_power(a, -p))
    lo, hi = a
    with np.errstate(over="ignore", invalid="ignore"):
        plo, phi = lo ** p, hi ** p
    if p % 2:  # odd: increasing
        return _widen(plo, phi)
    rlo = np.where(lo >= 0, plo, np.where(hi <= 0, phi, 0.0))
    rhi = np.where(lo >= 0, phi, np.where(hi <= 0, plo, np.maximum(plo, phi)))
    rlo, rhi = _widen(rlo, rhi)
    return np.maximum(rlo, 0.0), rhi


def _real_power(a: Interval, p: float) -> Interval:
    with np.errstate(all="ignore"):
        plo, phi = a[0] ** p, a[1] ** p
    if p > 0:
        r = _widen(plo, phi)
    else:  # decreasing on (0, inf); 0^p = inf
        r = _widen(phi, plo)
    return _undefined((np.maximum(r[0], 0.0), r[1]), _outside(a, 0.0))


def _atan2(y: Interval, x: Interval) -> Interval:
    ratio = _mul(y, _reciprocal(x))
    lo, hi = _monotone(np.arctan, ratio, -math.pi / 2, math.pi / 2)
    right = x[0] > 0
    full_lo, full_hi = _widen(np.full_like(lo, -math.pi), np.full_like(hi, math.pi))
    return np.where(right, lo, full_lo), np.where(right, hi, full_hi)


def _step(v: np.ndarray) -> np.ndarray:
    return np.where(v >= 0, 1.0, 0.0)


_UNARY_CALLS: dict[str, Callable[[Interval], Interval]] = {
    "sin": lambda a: _periodic(a, np.sin, math.pi / 2, -math.pi / 2),
    "cos": lambda a: _periodic(a, np.cos, 0.0, math.pi),
    "tan": _tan,
    "exp": lambda a: _monotone(np.exp, a, lo_min=0.0),
    "log": _log,
    "sqrt": _sqrt,
    "abs": _abs,
    "tanh": lambda a: _monotone(np.tanh, a, -1.0, 1.0),
    "atan": lambda a: _monotone(np.arctan, a, -math.pi / 2, math.pi / 2),
    "sign": lambda a: (np.sign(a[0]), np.sign(a[1])),
    "step": lambda a: (_step(a[0]), _step(a[1])),
}


def interval_eval(expr: Expr, bounds: Mapping[str, Interval]) -> Interval:
    """Enclose the values of ``expr`` over boxes of its variables.

    Parameters
    ----------
    expr : Expr
        An expression tree (`ncsbdd.expr`).
    bounds : mapping of name to (lo, hi)
        For each variable, the lower and upper bounds of its interval: numbers or arrays of
        one shape (one entry per box).

    Returns
    -------
    lo, hi : ndarray
        Bounds with ``lo <= expr(v) <= hi`` for every ``v`` in the box (outward rounded; an
        unbounded or undefined result is ``[-inf, inf]``). Shared subtrees are evaluated once.
    """
    env = {name: (np.asarray(lo, dtype=float), np.asarray(hi, dtype=float))
           for name, (lo, hi) in bounds.items()}
    shape = np.broadcast_shapes(*(b.shape for pair in env.values() for b in pair)) if env else ()
    memo: dict[int, Interval] = {}

    def walk(node: Expr) -> Interval:
        key = id(node)
        if key in memo:
            return memo[key]
        if isinstance(node, Num):
            v = np.full(shape, float(node.value))
            out = (v, v)
        elif isinstance(node, Var):
            if node.name not in env:
                raise ParameterError("interval_eval", "bounds", f"no interval for variable {node.name!r}")
            out = env[node.name]
        elif isinstance(node, Unary):
            lo, hi = walk(node.arg)
            out = (-hi, -lo)
        elif isinstance(node, Binary):
            out = _binary(node, walk)
        elif isinstance(node, Call):
            args = [walk(arg) for arg in node.args]
            if node.fn == "min":
                out = (np.minimum(args[0][0], args[1][0]), np.minimum(args[0][1], args[1][1]))
            elif node.fn == "max":
                out = (np.maximum(args[0][0], args[1][0]), np.maximum(args[0][1], args[1][1]))
            elif node.fn == "atan2":
                out = _atan2(args[0], args[1])
            else:
                out = _UNARY_CALLS[node.fn](args[0])
        else:
            raise TypeError(f"interval_eval: unknown node {type(node).__name__}")
        out = tuple(np.broadcast_to(np.asarray(b, dtype=float), shape) for b in out)
        memo[key] = out
        return out

    with np.errstate(all="ignore"):  # infinities are intended: unbounded enclosures
        return walk(expr)


def _binary(node: Binary, walk: Callable[[Expr], Interval]) -> Interval:
    if node.op == "^":
        a = walk(node.left)
        if isinstance(node.right, Num):
            p = float(node.right.value)
            if p == round(p) and abs(p) < 2 ** 31:
                return _int_power(a, int(p))
            return _real_power(a, p)
        # a^b = exp(b log a) for a >= 0; a negative base has a value only for integer b
        r = _UNARY_CALLS["exp"](_mul(walk(node.right), _log(a)))
        neg = a[0] < 0
        return np.where(neg, -np.inf, r[0]), np.where(neg, np.inf, r[1])
    a, b = walk(node.left), walk(node.right)
    with np.errstate(invalid="ignore"):
        if node.op == "+":
            return _round_out(a[0] + b[0], a[1] + b[1])
        if node.op == "-":
            return _round_out(a[0] - b[1], a[1] - b[0])
    if node.op == "*":
        return _mul(a, b)
    if node.op == "/":
        return _mul(a, _reciprocal(b))
    raise TypeError(f"interval_eval: unknown operator {node.op!r}")


# --------------------------------------------------------------------------------------------
# Jacobians: exact (expressions) or by central differences (a Python callable)
# --------------------------------------------------------------------------------------------

class Jacobian:
    """State Jacobian ``df/dx`` of a plant on points or boxes of ``X x U``."""

    def __init__(self, plant):
        self.plant = plant
        self.n, self.m = plant.n, plant.m
        self.names = tuple(plant.state_names) + tuple(plant.input_names)
        self.lo = np.concatenate([plant.states.lo, plant.inputs.lo]).astype(float)
        self.hi = np.concatenate([plant.states.hi, plant.inputs.hi]).astype(float)
        self.params = dict(getattr(plant, "params", None) or {})
        self.entries: list[list[Expr]] | None = None
        self.why_not = None
        exprs = getattr(plant, "exprs", None)
        if exprs is None:
            self.why_not = "the plant is a Python callable without expressions"
        else:
            known = set(self.names) | set(self.params)
            free = set().union(*(e.names() for e in exprs)) - known
            if len(exprs) != self.n:
                self.why_not = f"it has {len(exprs)} expressions for {self.n} states"
            elif free:
                self.why_not = f"its expressions read unknown names {sorted(free)}"
            else:
                self.entries = [[e.diff(name) for name in plant.state_names] for e in exprs]
        if self.entries is not None:
            depends = set().union(*(e.names() for row in self.entries for e in row))
            self.relevant = np.array([name in depends for name in self.names])
            self.varying = np.array([[bool(e.names() - set(self.params)) for e in row]
                                     for row in self.entries])
        else:
            self.relevant = np.ones(len(self.names), dtype=bool)
            self.varying = np.ones((self.n, self.n), dtype=bool)

    @property
    def symbolic(self) -> bool:
        return self.entries is not None

    def exact(self, points: np.ndarray) -> np.ndarray:
        """Jacobians at points of shape (K, n + m), as (K, n, n)."""
        k = points.shape[0]
        if self.entries is None:
            return self._differences(points)
        env = dict(self.params)
        env.update({name: points[:, i] for i, name in enumerate(self.names)})
        out = np.empty((k, self.n, self.n))
        with np.errstate(all="ignore"):
            for i, row in enumerate(self.entries):
                for j, e in enumerate(row):
                    out[:, i, j] = np.broadcast_to(e.evaluate(env), (k,))
        return out

    def _differences(self, points: np.ndarray) -> np.ndarray:
        x, u = points[:, :self.n], points[:, self.n:]
        width = np.maximum(self.hi[:self.n] - self.lo[:self.n], 1e-3)
        out = np.empty((points.shape[0], self.n, self.n))
        for j in range(self.n):
            h = 1e-6 * width[j]
            dx = np.zeros(self.n)
            dx[j] = h
            fp = np.asarray(self.plant.f(x + dx, u), dtype=float)
            fm = np.asarray(self.plant.f(x - dx, u), dtype=float)
            out[:, :, j] = (fp - fm) / (2 * h)
        return out

    def enclose(self, lo: np.ndarray, hi: np.ndarray) -> Interval:
        """Interval enclosures (K, n, n) of the Jacobian over boxes ``[lo, hi]`` (K, n + m)."""
        bounds = {name: (lo[:, i], hi[:, i]) for i, name in enumerate(self.names)}
        bounds.update({name: (v, v) for name, v in self.params.items()})
        jlo = np.empty((lo.shape[0], self.n, self.n))
        jhi = np.empty_like(jlo)
        with np.errstate(all="ignore"):
            for i, row in enumerate(self.entries):
                for j, e in enumerate(row):
                    jlo[:, i, j], jhi[:, i, j] = interval_eval(e, bounds)
        return jlo, jhi
