"""delta-GAS checks for quadratic incremental Lyapunov functions, and the Thm 5.4 bound on mu_x.

The Lyapunov function is ``V(x, y) = (x - y)^T M (x - y)`` with a symmetric positive definite
metric ``M`` (default ``I/2``, the paper's ``|x - y|_2^2 / 2``). Distances are measured in the
infinity norm, as everywhere in ncsbdd.

Decrease condition (Def. 5.6 (ii))
----------------------------------
For ``e = x - y`` and the same input ``u`` in both copies,
``dV = 2 e^T M (f(x, u) - f(y, u)) = e^T (Jbar^T M + M Jbar) e`` with the mean-value Jacobian
``Jbar = int_0^1 J(y + s e, u) ds``. The box is convex, so ``Jbar`` lies in the closed convex hull
of ``{J(z, u) : z in X}``. The condition ``J^T M + M J <= -lambda M`` (Loewner order) is convex
in ``J``, so it holds for ``Jbar`` as soon as it holds for every ``J(z, u)``, ``z in X``,
``u in U``. Hence the best rate is

    lambda = min_{z in X, u in U} -lambda_max(P J P^-1 + (P J P^-1)^T),   M = P^T P,

the generalized eigenvalue ``-lambda_max(J^T M + M J, M)``. Two numbers are computed:

- ``lambda_sampled``: the minimum over random and grid points of ``X x U`` (Jacobian exact, from
  the plant's expressions, or by central differences for a Python callable). The minimum over
  a finite sample is an *upper* bound on the true ``lambda``.
- ``lambda_sound``: a *lower* bound by branch and bound over sub-boxes of ``X x U``. Interval
  arithmetic over the expression tree (``interval_eval``) encloses each Jacobian entry on each
  sub-box; the largest eigenvalue over the interval matrix is bounded exactly at the vertices
  of the Jacobian's interval box (the condition is convex in ``J``), or, when there are too
  many vertices, by Rohn's vertex formula on the symmetric interval matrix and Weyl's bound
  ``lambda_max(center) + ||radius||_2``. The sub-box with the worst bound is split (along the
  widest coordinate the Jacobian depends on) until the gap between ``lambda_sound`` and
  ``lambda_sampled`` is below ``tol`` (relative) or the box budget is spent.

Soundness is up to floating point: interval endpoints are rounded outward (one ulp for the
arithmetic operations, four for library functions) and every eigenvalue bound carries a margin
``100 n eps (cond(P)^2 (1 + ||S||_F) + cond(P) ||J||_F)`` for the rounding of ``S`` and of its
eigenvalues. Partial functions (``sqrt``, ``log``, real powers,
division by an interval holding 0) give ``[-inf, inf]`` on an interval that leaves their
domain, so a box where the plant may be undefined is never certified. For the
non-smooth ``abs``, ``min``, ``max`` the Jacobian is the chain rule with ``sign`` and ``step``,
which holds almost everywhere along each segment, so the mean-value argument stands.
Half-open boxes are treated as their closure. As in the paper, the decrease is required on
``X`` only: the argument assumes that the flows between samples stay in ``X``.

Comparison functions (infinity norm)
------------------------------------
- ``alpha_lo(r) = c_lo r^2`` with ``c_lo = 1 / max_i (M^-1)_ii``: if ``|e|_inf = r`` some
  ``|e_i| = r``, and the least ``e^T M e`` with ``e_i = r`` (others free) is
  ``r^2 / (M^-1)_ii`` (Schur complement). ``c_lo >= lambda_min(M)``.
- ``alpha_hi(r) = c_hi r^2`` with ``c_hi = max_{z in {-1, 1}^n} z^T M z`` (a convex function
  is largest at a vertex of the cube ``|e|_inf <= r``). ``c_hi <= n lambda_max(M)``, with
  equality for multiples of the identity. For ``I/2`` in 2-D: ``0.5 r^2`` and ``r^2``.
- ``gamma(r) = g r`` (the footnote of Thm 5.4): ``V(x, y') - V(x, y'') <= sup ||dV/dy||_1
  ||y' - y''||_inf``, the 1-norm being the dual of the infinity norm, and
  ``dV/dy = -2 M (x - y)`` with ``x - y`` anywhere in ``[-w, w]``, ``w`` the box widths:
  ``g = 2 max_{z in {-1, 1}^n} ||M diag(w) z||_1``. For ``I/2`` this is ``sum_i w_i``
  (4.09 for loop a, 4 for loop b; the paper's 2.09 and 2 are ``max_i w_i``, the sup of the
  infinity norm, which is not the dual pairing).

The Thm 5.4 bound (inequality (20))
-----------------------------------
``mu_x <= min{gamma^-1((1 - e^{-lambda tau}) alpha_lo(eps)), alpha_hi^-1(alpha_lo(eps)),
mu_hat_X} = min{a eps^2, b eps, mu_hat_X}`` with ``a = (1 - e^{-lambda tau}) c_lo / g``,
``b = sqrt(c_lo / c_hi)`` and ``mu_hat_X`` the least width of ``X`` (Sec. 2). The smallest
precision for a given ``mu_x`` is therefore ``eps_min = max{sqrt(mu_x / a), mu_x / b}``
(infinite when ``mu_x > mu_hat_X``). Thm 6.5 asks the same inequality of ``theta``, so the
closed loop's precision is ``theta + theta_s`` with ``theta = eps_min``. A per-dimension
``mu_x`` enters as its largest value (the infinity-norm quantization error).

Metric search
-------------
When ``I/2`` does not certify, ``M = L L^T`` (``L`` lower triangular, positive diagonal,
``L_11 = 1``) is searched with Nelder-Mead over a finite set of Jacobians (sampled points and
the vertices of the interval enclosures of the identity's cover), first maximizing ``lambda``
and then the coefficient ``a`` above (which minimizes ``eps_min``) among metrics with
``lambda > 0``. Every candidate is confirmed, or rejected, by the sound branch and bound.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import asdict, dataclass, field
from typing import Callable, Mapping, Sequence

import numpy as np
from scipy.linalg import solve_continuous_lyapunov
from scipy.optimize import minimize

from .errors import ParameterError
from .expr import Binary, Call, Expr, Num, Unary, Var

__all__ = [
    "Certificate", "DeltaGasBound", "RateBound", "certify", "decrease_rate", "fail_fraction",
    "interval_eval", "alpha_coefficients", "gamma_coefficient",
]

Interval = tuple[np.ndarray, np.ndarray]

#: Jacobian entries that vary over a box are enclosed at their vertices up to this many
MAX_VERTEX_ENTRIES = 6
#: Rohn's vertex formula (2^(n-1) eigenvalue problems) is used up to this state dimension
MAX_ROHN_DIM = 8
_EPS = np.finfo(float).eps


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

class _Jacobian:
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


# --------------------------------------------------------------------------------------------
# the metric and eigenvalue bounds
# --------------------------------------------------------------------------------------------

class _Metric:
    """``M = P^T P``; maps a Jacobian to ``S = P J P^-1 + (P J P^-1)^T``."""

    def __init__(self, M: np.ndarray):
        self.M = M
        self.P = np.linalg.cholesky(M).T
        self.Pinv = np.linalg.inv(self.P)
        self.n = M.shape[0]
        self.cond = float(np.linalg.cond(self.P))
        # S_ab = sum_ij C_abij J_ij with C_abij = P_ai Pinv_jb + P_bi Pinv_ja
        c = np.einsum("ai,jb->abij", self.P, self.Pinv)
        self.absC = np.abs(c + c.transpose(1, 0, 2, 3))

    def sym(self, J: np.ndarray) -> np.ndarray:
        Jh = self.P @ J @ self.Pinv
        return Jh + np.swapaxes(Jh, -1, -2)

    def margin(self, S: np.ndarray, J: np.ndarray) -> np.ndarray:
        """Bound on the rounding error of ``lambda_max(sym(J))`` as computed (``S = sym(J)``).

        Forming ``P J P^-1`` errs by about ``n eps cond(P) ||J||``; Cholesky's error in ``P``
        and the eigenvalue solver's add about ``n eps cond(P)^2 ||S||``; a factor 100 on top.
        """
        fro = lambda A: np.sqrt((A * A).sum(axis=(-1, -2)))
        return 100.0 * self.n * _EPS * (self.cond ** 2 * (1.0 + fro(S)) + self.cond * fro(J))

    def radius(self, jr: np.ndarray) -> np.ndarray:
        return np.einsum("abij,kij->kab", self.absC, jr)


def _lmax(S: np.ndarray) -> np.ndarray:
    """Largest eigenvalues of symmetric matrices (..., n, n)."""
    if S.shape[-1] == 1:
        return S[..., 0, 0].copy()
    if S.shape[-1] == 2:
        a, b, c = S[..., 0, 0], S[..., 0, 1], S[..., 1, 1]
        return 0.5 * (a + c) + np.hypot(0.5 * (a - c), b)
    return np.linalg.eigvalsh(S)[..., -1]


def _box_upper(metric: _Metric, jlo: np.ndarray, jhi: np.ndarray, varying: np.ndarray) -> np.ndarray:
    """Upper bounds (K,) of ``lambda_max(S(J))`` over the interval matrices ``[jlo, jhi]``."""
    k, n = jlo.shape[0], metric.n
    out = np.full(k, np.inf)
    finite = np.all(np.isfinite(jlo) & np.isfinite(jhi), axis=(1, 2))
    if not np.any(finite):
        return out
    jlo, jhi = jlo[finite], jhi[finite]
    jc, jr = 0.5 * (jlo + jhi), 0.5 * (jhi - jlo)
    idx = np.argwhere(varying)
    if len(idx) <= MAX_VERTEX_ENTRIES:
        # exact over the interval box of J: the max of a convex function is at a vertex;
        # constant entries carry only rounding width, which enters as a perturbation
        fixed_r = np.where(varying, 0.0, jr)
        extra = np.sqrt((metric.radius(fixed_r) ** 2).sum(axis=(1, 2)))
        best = np.full(len(jc), -np.inf)
        for signs in itertools.product((-1.0, 1.0), repeat=len(idx)):
            J = jc.copy()
            for (i, j), s in zip(idx, signs):
                J[:, i, j] = jlo[:, i, j] if s < 0 else jhi[:, i, j]
            S = metric.sym(J)
            best = np.maximum(best, _lmax(S) + metric.margin(S, J))
        bound = best + extra
    else:
        Sc, Sr = metric.sym(jc), metric.radius(jr)
        bound = _lmax(Sc) + _lmax(Sr)  # Weyl; the radius matrix is nonnegative
        if n <= MAX_ROHN_DIM:
            rohn = np.full(len(jc), -np.inf)
            for tail in itertools.product((-1.0, 1.0), repeat=n - 1):
                z = np.array((1.0,) + tail)
                rohn = np.maximum(rohn, _lmax(Sc + Sr * np.outer(z, z)))
            bound = np.minimum(bound, rohn)
        bound = bound + metric.margin(Sc, jc) + metric.margin(Sr, jr)
    out[finite] = bound
    return out


# --------------------------------------------------------------------------------------------
# sampled and sound decrease rates
# --------------------------------------------------------------------------------------------

@dataclass
class RateBound:
    """Result of `decrease_rate`: bounds on the best ``lambda`` for one metric.

    Attributes
    ----------
    lambda_sound : float or None
        A lower bound on ``lambda`` (None without expressions).
    lambda_sampled : float
        The least rate seen at a sampled point: an upper bound on ``lambda``.
    point : ndarray
        The sampled point of ``X x U`` with the least rate (states, then inputs).
    direction : ndarray
        There, the direction ``e = x - y`` (infinity norm 1) in which ``V`` decreases slowest
        (or grows fastest).
    box : tuple of ndarray or None
        ``(lo, hi)`` of the sub-box holding the worst sound bound.
    boxes : int
        Number of sub-boxes of the final cover.
    converged : bool
        Whether the gap closed within the tolerance (else the box budget was spent).
    """

    lambda_sound: float | None
    lambda_sampled: float
    point: np.ndarray
    direction: np.ndarray
    box: tuple[np.ndarray, np.ndarray] | None
    boxes: int
    converged: bool
    cover: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False)


def _sample_points(jac: _Jacobian, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` random points of ``X x U`` and a grid of at most about as many (bounds
    included) over the coordinates the Jacobian reads."""
    d = jac.lo.size
    rand = jac.lo + (jac.hi - jac.lo) * rng.random((count, d))
    spread = jac.relevant & (jac.hi > jac.lo)
    per = int(count ** (1.0 / max(int(spread.sum()), 1)) + 1e-9)
    if per < 2:
        return rand
    axes = [np.linspace(jac.lo[i], jac.hi[i], per) if spread[i] else np.array([0.5 * (jac.lo[i] + jac.hi[i])])
            for i in range(d)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, d)
    return np.concatenate([rand, grid])


def _worst_direction(metric: _Metric, S: np.ndarray) -> np.ndarray:
    _, vecs = np.linalg.eigh(S)
    e = metric.Pinv @ vecs[:, -1]
    return e / np.max(np.abs(e))


def decrease_rate(plant, metric: np.ndarray | None = None, tol: float = 1e-3,
                  max_boxes: int = 20000, samples: int = 4096, seed: int = 0) -> RateBound:
    """Sampled and sound bounds on the best ``lambda`` with ``dV <= -lambda V`` on the box.

    Parameters
    ----------
    plant : Plant
    metric : ndarray (n, n), optional
        ``M`` of ``V = (x - y)^T M (x - y)``; default ``I/2``. Not validated here (see
        `certify`).
    tol : float
        Relative gap between the sound and the sampled rate at which splitting stops.
    max_boxes : int
        Budget of sub-boxes for the branch and bound.
    samples : int
        Random points of ``X x U`` (a grid of about as many is added).
    seed : int

    Returns
    -------
    RateBound
    """
    jac = _Jacobian(plant)
    M = np.eye(plant.n) / 2 if metric is None else np.asarray(metric, dtype=float)
    met = _Metric(M)
    rng = np.random.default_rng(seed)
    pts = _sample_points(jac, samples, rng)
    S = met.sym(jac.exact(pts))
    rates = np.where(np.isfinite(S).all(axis=(1, 2)), -_lmax(np.nan_to_num(S)), -np.inf)
    best = int(np.argmin(rates))
    point, u_samp, s_best = pts[best], float(rates[best]), S[best]
    scale = float(np.max(np.abs(rates[np.isfinite(rates)]), initial=1.0))
    if not jac.symbolic:
        return RateBound(None, u_samp, point, _worst_direction(met, np.nan_to_num(s_best)),
                         None, 0, False)

    def bounds(lo, hi):
        jlo, jhi = jac.enclose(lo, hi)
        sound = -_box_upper(met, jlo, jhi, jac.varying)
        mid = 0.5 * (lo + hi)
        Sm = met.sym(jac.exact(mid))
        ok = np.isfinite(Sm).all(axis=(1, 2))
        sampled = np.where(ok, -_lmax(np.nan_to_num(Sm)), -np.inf)
        return sound, sampled, mid, Sm

    lo, hi = jac.lo[None, :].copy(), jac.hi[None, :].copy()
    sound, sampled, mid, Sm = bounds(lo, hi)
    converged = False
    relevant = np.flatnonzero(jac.relevant)
    span = np.where(jac.hi > jac.lo, jac.hi - jac.lo, 1.0)
    while True:
        k_mid = int(np.argmin(sampled))
        if sampled[k_mid] < u_samp:
            u_samp, point, s_best = float(sampled[k_mid]), mid[k_mid], Sm[k_mid]
        if not np.isfinite(u_samp):  # a sampled Jacobian is undefined or infinite
            break
        atol = tol * max(abs(u_samp), 1e-3 * scale)
        if u_samp - sound.min() <= atol:
            converged = True
            break
        blocking = np.flatnonzero(sound < u_samp - atol)
        if len(lo) >= max_boxes or relevant.size == 0 or blocking.size == 0:
            break
        take = min(blocking.size, max_boxes - len(lo), 2048)  # a split adds one box
        chosen = blocking[np.argsort(sound[blocking])[:take]]
        widths = (hi[chosen][:, relevant] - lo[chosen][:, relevant]) / span[relevant]
        dims = relevant[np.argmax(widths, axis=1)]
        rows = np.arange(chosen.size)
        cut = 0.5 * (lo[chosen, dims] + hi[chosen, dims])
        left_hi, right_lo = hi[chosen].copy(), lo[chosen].copy()
        left_hi[rows, dims], right_lo[rows, dims] = cut, cut
        new_lo = np.concatenate([lo[chosen], right_lo])
        new_hi = np.concatenate([left_hi, hi[chosen]])
        ns, nsm, nmid, nSm = bounds(new_lo, new_hi)
        keep = np.ones(len(lo), dtype=bool)
        keep[chosen] = False
        lo, hi = np.concatenate([lo[keep], new_lo]), np.concatenate([hi[keep], new_hi])
        sound = np.concatenate([sound[keep], ns])
        sampled = np.concatenate([sampled[keep], nsm])
        mid = np.concatenate([mid[keep], nmid])
        Sm = np.concatenate([Sm[keep], nSm])
    worst = int(np.argmin(sound))
    l_sound = float(sound[worst])
    if not np.isfinite(l_sound):
        l_sound = -math.inf
    return RateBound(l_sound, u_samp, point, _worst_direction(met, np.nan_to_num(s_best)),
                     (lo[worst].copy(), hi[worst].copy()), len(lo), converged, (lo, hi))


def fail_fraction(plant, metric: np.ndarray | None = None, lam: float = 0.0, pairs: int = 20000,
                  seed: int = 0) -> float:
    """Fraction of random pairs ``(x, y)`` of X (one random ``u`` each) with ``dV > -lam V``.

    ``dV = 2 (x - y)^T M (f(x, u) - f(y, u))`` is computed from the plant's vector field
    directly. With ``lam = 0`` it counts the pairs whose distance ``V`` does not decrease.

    Parameters
    ----------
    plant : Plant
    metric : ndarray (n, n), optional
        ``M``; default ``I/2``.
    lam : float
        The rate to test (e.g. a claimed one).
    pairs : int
        Number of random pairs.
    seed : int

    Returns
    -------
    float
        In ``[0, 1]``.
    """
    rng = np.random.default_rng(seed)
    M = np.eye(plant.n) / 2 if metric is None else np.asarray(metric, dtype=float)
    xs = plant.states.lo + (plant.states.hi - plant.states.lo) * rng.random((2, pairs, plant.n))
    u = plant.inputs.lo + (plant.inputs.hi - plant.inputs.lo) * rng.random((pairs, plant.m))
    e = xs[0] - xs[1]
    df = np.asarray(plant.f(xs[0], u), dtype=float) - np.asarray(plant.f(xs[1], u), dtype=float)
    Me = e @ M
    dV, V = 2.0 * np.sum(Me * df, axis=1), np.sum(Me * e, axis=1)
    return float(np.mean(dV > -lam * V))


# --------------------------------------------------------------------------------------------
# comparison functions and the Thm 5.4 bound
# --------------------------------------------------------------------------------------------

def _cube_vertices(n: int) -> np.ndarray:
    """The vertices of ``[-1, 1]^n`` with first coordinate 1 (the others are their negatives)."""
    tails = np.array(list(itertools.product((-1.0, 1.0), repeat=n - 1)), dtype=float)
    return np.hstack([np.ones((tails.shape[0], 1)), tails.reshape(tails.shape[0], n - 1)])


def alpha_coefficients(metric: np.ndarray) -> tuple[float, float]:
    """Coefficients of ``alpha_lo(r) = c_lo r^2`` and ``alpha_hi(r) = c_hi r^2`` (infinity norm).

    Parameters
    ----------
    metric : ndarray (n, n)
        Symmetric positive definite ``M``.

    Returns
    -------
    c_lo, c_hi : float
        ``c_lo |e|_inf^2 <= e^T M e <= c_hi |e|_inf^2`` with ``c_lo = 1 / max_i (M^-1)_ii``
        and ``c_hi = max_{z in {-1, 1}^n} z^T M z`` (see the module docstring; beyond 20
        dimensions ``c_hi = n lambda_max(M)``). ``c_hi`` is attained, and so is ``c_lo``
        when the minimizer of its face lies in the cube.
    """
    M = np.asarray(metric, dtype=float)
    n = M.shape[0]
    c_lo = 1.0 / float(np.max(np.diag(np.linalg.inv(M))))
    if n <= 20:
        z = _cube_vertices(n)
        c_hi = float(np.max(np.einsum("ki,ij,kj->k", z, M, z)))
    else:
        c_hi = n * float(np.linalg.eigvalsh(M)[-1])
    return c_lo, c_hi


def gamma_coefficient(metric: np.ndarray, states) -> float:
    """Coefficient of ``gamma(r) = g r`` (Thm 5.4, footnote), for the infinity norm.

    Parameters
    ----------
    metric : ndarray (n, n)
        Symmetric positive definite ``M``.
    states : Box
        The state space X.

    Returns
    -------
    float
        ``g = sup_{x, y in X} ||dV/dy||_1 = 2 max_{z in {-1, 1}^n} ||M diag(w) z||_1``, ``w``
        the widths of X, so that ``V(x, y') - V(x, y'') <= g |y' - y''|_inf`` (beyond 20
        dimensions the larger ``2 sum_ab |M_ab| w_b``).
    """
    w = np.asarray(states.hi, dtype=float) - np.asarray(states.lo, dtype=float)
    return _gamma_widths(np.asarray(metric, dtype=float), w)


def _gamma_widths(M: np.ndarray, w: np.ndarray) -> float:
    n = M.shape[0]
    if n <= 20:
        z = _cube_vertices(n) * w
        return 2.0 * float(np.max(np.abs(z @ M.T).sum(axis=1)))
    return 2.0 * float(np.sum(np.abs(M) * w[None, :]))


@dataclass(frozen=True)
class DeltaGasBound:
    """The ingredients of inequality (20): ``lambda``, ``alpha_lo``, ``alpha_hi``, ``gamma``.

    ``alpha_lo(r) = alpha_lo_coef r^2``, ``alpha_hi(r) = alpha_hi_coef r^2``,
    ``gamma(r) = gamma_coef r``, and ``mu_hat`` the least width of X (Sec. 2).
    """

    lam: float
    alpha_lo_coef: float
    alpha_hi_coef: float
    gamma_coef: float
    mu_hat: float

    def alpha_lo(self, r: float) -> float:
        """``alpha_lo(r) <= V(x, y)`` whenever ``|x - y|_inf = r``."""
        return self.alpha_lo_coef * r * r

    def alpha_hi(self, r: float) -> float:
        """``V(x, y) <= alpha_hi(r)`` whenever ``|x - y|_inf = r``."""
        return self.alpha_hi_coef * r * r

    def gamma(self, r: float) -> float:
        """``V(x, y') - V(x, y'') <= gamma(r)`` whenever ``|y' - y''|_inf = r`` (in X)."""
        return self.gamma_coef * r

    def _coefs(self, tau: float) -> tuple[float, float]:
        contraction = -math.expm1(-self.lam * tau)  # 1 - e^{-lambda tau}
        a = math.inf if self.gamma_coef == 0 else contraction * self.alpha_lo_coef / self.gamma_coef
        return a, math.sqrt(self.alpha_lo_coef / self.alpha_hi_coef)

    def mu_x_bound(self, epsilon: float, tau: float) -> float:
        """The right-hand side of (20): the largest admissible ``mu_x`` for ``epsilon``.

        ``min{gamma^-1((1 - e^{-lambda tau}) alpha_lo(eps)), alpha_hi^-1(alpha_lo(eps)),
        mu_hat_X}``.
        """
        _check_positive("DeltaGasBound.mu_x_bound", "epsilon", epsilon)
        _check_positive("DeltaGasBound.mu_x_bound", "tau", tau)
        a, b = self._coefs(tau)
        return min(a * epsilon * epsilon, b * epsilon, self.mu_hat)

    def epsilon_min(self, mu_x: float, tau: float) -> float:
        """The smallest ``epsilon`` for which (20) admits ``mu_x`` (inf if none does).

        ``max{sqrt(mu_x / a), mu_x / b}`` with ``a = (1 - e^{-lambda tau}) c_lo / g`` and
        ``b = sqrt(c_lo / c_hi)``; the theta of Thm 6.5.
        """
        _check_positive("DeltaGasBound.epsilon_min", "mu_x", mu_x)
        _check_positive("DeltaGasBound.epsilon_min", "tau", tau)
        if mu_x > self.mu_hat:
            return math.inf
        a, b = self._coefs(tau)
        return max(math.sqrt(mu_x / a), mu_x / b)

    def binding(self, epsilon: float, tau: float) -> str:
        """Which term of (20) is the least at ``epsilon``."""
        a, b = self._coefs(tau)
        terms = {"gamma^-1((1 - e^(-lambda tau)) alpha_lo(eps))": a * epsilon ** 2,
                 "alpha_hi^-1(alpha_lo(eps))": b * epsilon, "mu_hat_X": self.mu_hat}
        return min(terms, key=terms.get)


def _check_positive(owner: str, name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(owner, name, f"expected a positive number, got {value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise ParameterError(owner, name, f"must be a positive finite number, got {value!r}")
    return v


def _check_metric(metric, n: int) -> np.ndarray:
    try:
        M = np.array(metric, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError("certify", "metric", f"expected None, 'identity' or an {n}x{n} "
                             f"array, got {metric!r}") from None
    if M.shape != (n, n):
        raise ParameterError("certify", "metric", f"expected shape ({n}, {n}), got {M.shape}")
    if not np.all(np.isfinite(M)):
        raise ParameterError("certify", "metric", "entries must be finite")
    if np.max(np.abs(M - M.T)) > 1e-12 * max(1.0, float(np.max(np.abs(M)))):
        raise ParameterError("certify", "metric", f"must be symmetric, got {M.tolist()}")
    M = 0.5 * (M + M.T)
    eig = np.linalg.eigvalsh(M)
    if eig[0] <= 1e-12 * max(abs(eig[-1]), 1e-300):
        raise ParameterError("certify", "metric",
                             f"must be positive definite (eigenvalues {eig.tolist()})")
    return M


# --------------------------------------------------------------------------------------------
# metric search
# --------------------------------------------------------------------------------------------

def _from_params(t: np.ndarray, n: int) -> np.ndarray:
    L = np.zeros((n, n))
    L[0, 0] = 1.0
    rows, cols = np.tril_indices(n)
    vals = iter(t)
    for r, c in zip(rows, cols):
        if (r, c) == (0, 0):
            continue
        v = next(vals)
        L[r, c] = math.exp(min(v, 30.0)) if r == c else v
    return L @ L.T


def _to_params(M: np.ndarray) -> np.ndarray:
    L = np.linalg.cholesky(M / M[0, 0])
    rows, cols = np.tril_indices(M.shape[0])
    return np.array([math.log(L[r, c]) if r == c else L[r, c]
                     for r, c in zip(rows, cols) if (r, c) != (0, 0)])


def _rates(M: np.ndarray, Js: np.ndarray) -> np.ndarray:
    """The rate ``-lambda_max(J^T M + M J, M)`` of each Jacobian (-inf if M is not PD)."""
    try:
        met = _Metric(M)
    except np.linalg.LinAlgError:
        return np.full(len(Js), -math.inf)
    return -_lmax(met.sym(Js))


def _rate_on(M: np.ndarray, Js: np.ndarray) -> float:
    return float(np.min(_rates(M, Js)))


def _starts(Js: np.ndarray, n: int) -> list[np.ndarray]:
    starts = [np.eye(n)]
    for A in (Js.mean(axis=0), Js[np.argmax(np.abs(Js).sum(axis=(1, 2)))]):
        if np.all(np.linalg.eigvals(A).real < 0):
            try:
                X = solve_continuous_lyapunov(A.T, -np.eye(n))  # A^T X + X A = -I
                X = 0.5 * (X + X.T)
                if np.linalg.eigvalsh(X)[0] > 0:
                    starts.append(X)
            except (np.linalg.LinAlgError, ValueError):
                pass
    return starts


def _fit(objective: Callable, t0: np.ndarray, Js: np.ndarray, n: int) -> tuple[np.ndarray, float]:
    """Minimize ``objective(t, J)`` (which reads ``J`` only through the least rate) by
    Nelder-Mead on an active subset of ``Js``, grown until no Jacobian outside it is worse."""
    k = len(t0)
    active = np.argsort(_rates(_from_params(t0, n), Js))[:256]
    for _ in range(8):
        with np.errstate(invalid="ignore"):  # an infeasible simplex vertex scores inf: inf - inf is fine here
            res = minimize(lambda t: objective(t, Js[active]), t0, method="Nelder-Mead",
                           options={"maxiter": 400 * k, "xatol": 1e-8, "fatol": 1e-12})
        t0 = res.x
        r = _rates(_from_params(t0, n), Js)
        floor = r[active].min()
        worse = np.setdiff1d(np.flatnonzero(r < floor - 1e-12 * (1 + abs(floor))), active)
        if worse.size == 0:
            break
        active = np.union1d(active, worse[np.argsort(r[worse])[:256]])
    return t0, float(objective(t0, Js))


def _search(Js: np.ndarray, n: int, tau: float, widths: np.ndarray, notes: list[str]) -> list[np.ndarray]:
    """Candidate metrics from the Jacobians ``Js``: the rate maximizer, then the bound maximizer."""
    if n == 1:  # every metric is a multiple of 1
        return [np.eye(1)]

    def neg_rate(t, J):
        return -_rate_on(_from_params(t, n), J)

    best_t, best_rate = None, -math.inf
    for M0 in _starts(Js, n):
        t, value = _fit(neg_rate, _to_params(M0), Js, n)
        if -value > best_rate:
            best_t, best_rate = t, -value
    M_rate = _from_params(best_t, n)
    notes.append(f"metric search: Nelder-Mead over the Cholesky factor of M on {len(Js)} "
                 f"Jacobians (samples and interval vertices): best sampled lambda {best_rate:.6g}")
    if best_rate <= 0:
        return [M_rate]

    def neg_coef(t, J):
        M = _from_params(t, n)
        lam = _rate_on(M, J)
        if not lam > 0:
            return math.inf
        c_lo, _ = alpha_coefficients(M)
        return math.expm1(-lam * tau) * c_lo / _gamma_widths(M, widths)  # -(1 - e^-lt) c_lo / g

    t, _ = _fit(neg_coef, best_t, Js, n)
    M_coef = _from_params(t, n)
    notes.append(f"metric search: then maximized (1 - e^(-lambda tau)) alpha_lo / gamma "
                 f"(sampled lambda {_rate_on(M_coef, Js):.6g})")
    return [M_coef, M_rate]


def _vertex_jacobians(jac: _Jacobian, lo: np.ndarray, hi: np.ndarray, limit: int,
                      rng: np.random.Generator) -> np.ndarray:
    if len(lo) > limit:
        pick = rng.choice(len(lo), limit, replace=False)
        lo, hi = lo[pick], hi[pick]
    jlo, jhi = jac.enclose(lo, hi)
    ok = np.all(np.isfinite(jlo) & np.isfinite(jhi), axis=(1, 2))
    jlo, jhi = jlo[ok], jhi[ok]
    idx = np.argwhere(jac.varying)[:MAX_VERTEX_ENTRIES]
    out = []
    for signs in itertools.product((0, 1), repeat=len(idx)):
        J = 0.5 * (jlo + jhi)
        for (i, j), s in zip(idx, signs):
            J[:, i, j] = (jlo if s == 0 else jhi)[:, i, j]
        out.append(J)
    return np.concatenate(out) if out else np.empty((0, jac.n, jac.n))


# --------------------------------------------------------------------------------------------
# the certificate
# --------------------------------------------------------------------------------------------

@dataclass
class Certificate:
    """Outcome of `certify`: the delta-GAS check and the Thm 5.4 bound (``check --certify``).

    Attributes
    ----------
    lambda_sound : float or None
        Proven lower bound on the decrease rate (None without expressions).
    lambda_sampled : float
        Least rate at sampled points: an upper bound on the true rate.
    metric : list of list of float
        ``M`` of ``V = (x - y)^T M (x - y)``.
    metric_searched : bool
        Whether ``M`` came from the metric search.
    gamma, alpha_lo, alpha_hi : float
        Coefficients: ``gamma(r) = gamma r``, ``alpha_lo(r) = alpha_lo r^2``, ...
    epsilon : float or None
        The precision asked for.
    mu_x, tau : float
    mu_x_bound : float or None
        Right-hand side of (20) for ``epsilon`` (None without ``epsilon`` or a proven rate).
    mu_x_ok : bool or None
        ``mu_x <= mu_x_bound`` (None when not evaluated).
    epsilon_min : float or None
        Smallest precision (20) admits for ``mu_x`` (None without a proven rate or when no
        precision is admissible).
    theta : float or None
        ``epsilon_min`` when certified (Thm 6.5: the closed loop gets ``theta + theta_s``).
    certified : bool
        ``lambda_sound > 0`` and (``mu_x_ok`` or no ``epsilon`` given).
    failure : str or None
        Which condition fails, and where.
    fail_fraction : float
        Fraction of random pairs ``(x, y)`` with ``dV > -fail_lambda V`` for ``metric``.
    fail_lambda : float
        The rate ``fail_fraction`` was measured at (0, or the ``lambda_claim`` given).
    where : dict or None
        When the decrease fails: the worst sub-box, sampled point and direction, by name.
    boxes : int
        Sub-boxes of the final branch-and-bound cover.
    mu_hat : float
        ``mu_hat_X``, the least width of X: the third term of (20).
    notes : list of str
        What was tried.
    """

    lambda_sound: float | None
    lambda_sampled: float
    metric: list
    metric_searched: bool
    gamma: float
    alpha_lo: float
    alpha_hi: float
    epsilon: float | None
    mu_x: float
    tau: float
    mu_x_bound: float | None
    mu_x_ok: bool | None
    epsilon_min: float | None
    theta: float | None
    certified: bool
    failure: str | None
    fail_fraction: float
    fail_lambda: float = 0.0
    where: dict | None = None
    boxes: int = 0
    notes: list = field(default_factory=list)

    mu_hat: float = math.inf

    @property
    def bound(self) -> DeltaGasBound | None:
        """The proven ingredients of (20), or None without a positive sound rate."""
        if self.lambda_sound is None or not self.lambda_sound > 0:
            return None
        return DeltaGasBound(self.lambda_sound, self.alpha_lo, self.alpha_hi, self.gamma,
                             self.mu_hat)

    def to_dict(self) -> dict:
        """JSON-ready dict (non-finite numbers become None)."""
        def clean(v):
            if isinstance(v, float) and not math.isfinite(v):
                return None
            if isinstance(v, dict):
                return {k: clean(x) for k, x in v.items()}
            if isinstance(v, (list, tuple)):
                return [clean(x) for x in v]
            if isinstance(v, np.generic):
                return clean(v.item())
            if isinstance(v, np.ndarray):
                return clean(v.tolist())
            return v
        return clean(asdict(self))


def _fmt_point(names: Sequence[str], values: np.ndarray) -> str:
    return ", ".join(f"{name} = {v:.6g}" for name, v in zip(names, values))


def _where(jac: _Jacobian, rate: RateBound) -> dict:
    n = jac.n
    out = {"point": {name: float(v) for name, v in zip(jac.names, rate.point)},
           "direction": {name: float(v) for name, v in zip(jac.names[:n], rate.direction)}}
    if rate.box is not None:
        out["box"] = {name: [float(a), float(b)] for name, a, b in zip(jac.names, *rate.box)}
    return out


def _describe(jac: _Jacobian, rate: RateBound, frac: float, fail_lam: float) -> str:
    n = jac.n
    x = _fmt_point(jac.names[:n], rate.point[:n])
    u = _fmt_point(jac.names[n:], rate.point[n:])
    e = _fmt_point(jac.names[:n], rate.direction)
    text = []
    if rate.lambda_sampled <= 0:
        text.append(f"the decrease condition dV <= -lambda V fails for every lambda > 0: at "
                    f"x = ({x}), u = ({u}) the rate is {rate.lambda_sampled:.6g} "
                    f"(V grows along e = ({e}))")
    else:
        text.append(f"the decrease is not proven: samples suggest lambda = "
                    f"{rate.lambda_sampled:.6g} (least at x = ({x}), u = ({u}))")
    if rate.lambda_sound is not None and rate.box is not None:
        box = " x ".join(f"{name} in [{a:.6g}, {b:.6g}]" for name, a, b in zip(jac.names, *rate.box))
        text.append(f"sound bound {rate.lambda_sound:.6g} on the sub-box {box}")
        if not rate.converged and rate.lambda_sampled > 0:
            text.append(f"the box budget ran out at {rate.boxes} sub-boxes (raise max_boxes)")
    elif rate.lambda_sound is None:
        text.append(f"no sound bound: {jac.why_not}")
    rhs = f"-{fail_lam:g} V" if fail_lam > 0 else "0"
    text.append(f"{100 * frac:.3g}% of random pairs (x, y) have dV > {rhs}")
    return "; ".join(text)


def _describe_rate(label: str, rate: RateBound) -> str:
    sound = "none" if rate.lambda_sound is None else f"{rate.lambda_sound:.6g}"
    spent = "" if rate.converged or rate.lambda_sound is None else ", budget spent"
    return (f"{label}: lambda_sound = {sound}, lambda_sampled = {rate.lambda_sampled:.6g} "
            f"({rate.boxes} sub-boxes{spent})")


def _metric_search(jac: _Jacobian, evaluate: Callable, first: tuple, tau: float,
                   widths: np.ndarray, notes: list[str], seed: int) -> tuple[tuple, str | None]:
    """Search a metric better than ``first = (score, rate, bound, good, M)``; every candidate
    is judged by ``evaluate`` (the sound branch and bound). Returns the best entry and, when
    no quadratic V can work at all, the reason."""
    rng = np.random.default_rng(seed + 1)
    rate = first[1]
    pts = np.concatenate([rate.point[None, :], _sample_points(jac, 2048, rng)])
    Js = jac.exact(pts)
    finite = np.isfinite(Js).all(axis=(1, 2))
    pts, Js = pts[finite], Js[finite]
    # any metric: J^T M + M J <= -lambda M forces Re(eig J) <= -lambda / 2 at every point
    decay = -np.max(np.linalg.eigvals(Js).real, axis=1)
    k = int(np.argmin(decay))
    limit, at = 2.0 * float(decay[k]), _fmt_point(jac.names, pts[k])
    if limit <= 0:
        why = (f"no quadratic V works: at ({at}) the Jacobian has an eigenvalue with real part "
               f"{-decay[k]:.6g} >= 0")
        notes.append(why)
        return first, why
    notes.append(f"no quadratic metric can prove more than lambda = {limit:.6g} (twice the "
                 f"least decay rate -max Re eig J, at {at})")
    if jac.symbolic and rate.cover is not None:
        Js = np.concatenate([Js, _vertex_jacobians(jac, *rate.cover, 1000, rng)])
    best = first
    for _ in range(3):  # rounds: a candidate the sound check rejects teaches the search
        candidates = _search(Js, jac.n, tau, widths, notes)
        if _rate_on(candidates[-1], Js) <= 0:
            notes.append("metric search: no metric found with a positive sampled rate")
            break
        proven_any = False
        for cand in candidates:
            cand = cand * (jac.n / 2) / np.trace(cand)  # scaled like I/2: trace n/2
            entry = evaluate(cand)
            r2, b2, g2 = entry[1], entry[2], entry[3]
            notes.append(_describe_rate(f"candidate M = {np.round(cand, 6).tolist()}", r2))
            if entry[0] > best[0]:
                best = entry
            proven_any = proven_any or b2 is not None
            if g2:
                break
            if b2 is None and r2.cover is not None:  # learn where the sound bound failed
                Js = np.concatenate([Js, _vertex_jacobians(jac, *r2.cover, 500, rng)])
        if proven_any or not jac.symbolic:
            break
    if best is first:
        notes.append("metric search: no metric did better than I/2")
    return best, None


def certify(plant, tau: float, mu_x, epsilon: float | None = None, metric=None, tol: float = 1e-3,
            seed: int = 0, *, max_boxes: int = 20000, lambda_claim: float | None = None) -> Certificate:
    """Check (H1)-(H2) of Thm 5.4 for a quadratic ``V`` and evaluate inequality (20).

    Parameters
    ----------
    plant : Plant
        With expressions (`Plant.exprs`) for a sound bound; a Python callable is sampled only.
    tau : float
        Sampling time.
    mu_x : float or sequence of float
        State quantization (per dimension: its largest value is used).
    epsilon : float, optional
        Desired precision; when given, (20) is checked for it.
    metric : None, "identity" or array (n, n)
        ``M`` of ``V = (x - y)^T M (x - y)``. ``None``: ``I/2`` first, then a metric search
        when it fails; ``"identity"``: ``I/2`` only; an array: that ``M`` only.
    tol : float
        Relative gap between the sound and the sampled rate for the branch and bound.
    seed : int
        Seed of the random samples.
    max_boxes : int
        Branch-and-bound budget per metric.
    lambda_claim : float, optional
        A claimed rate (e.g. the paper's) to check; ``fail_fraction`` is then measured at it.

    Returns
    -------
    Certificate

    Raises
    ------
    ParameterError
        For ``tau``, ``mu_x``, ``epsilon``, ``tol`` not positive, or ``metric`` not a symmetric
        positive definite (n, n) array.
    """
    tau = _check_positive("certify", "tau", tau)
    mu_arr = np.atleast_1d(np.asarray(mu_x, dtype=float)) if np.ndim(mu_x) else None
    if mu_arr is not None:
        if mu_arr.size not in (1, plant.n):
            raise ParameterError("certify", "mu_x", f"expected 1 or {plant.n} values, got {mu_arr.size}")
        for v in mu_arr:
            _check_positive("certify", "mu_x", v)
        mu = float(np.max(mu_arr))
    else:
        mu = _check_positive("certify", "mu_x", mu_x)
    if epsilon is not None:
        epsilon = _check_positive("certify", "epsilon", epsilon)
    tol = _check_positive("certify", "tol", tol)
    if lambda_claim is not None:
        lambda_claim = float(lambda_claim)
    if isinstance(metric, str):
        if metric != "identity":
            raise ParameterError("certify", "metric",
                                 f"expected None, 'identity' or an array, got {metric!r}")
        fixed, search = np.eye(plant.n) / 2, False
    elif metric is None:
        fixed, search = np.eye(plant.n) / 2, True
    else:
        fixed, search = _check_metric(metric, plant.n), False

    jac = _Jacobian(plant)
    notes: list[str] = []
    if not jac.symbolic:
        notes.append(f"sampled only (finite differences): {jac.why_not}")
    widths = plant.states.hi - plant.states.lo
    mu_hat = float(np.min(widths))

    def evaluate(M: np.ndarray) -> tuple:
        """(score, rate, proven bound or None, certified, M); a larger score is a better M."""
        rate = decrease_rate(plant, M, tol=tol, max_boxes=max_boxes, seed=seed)
        c_lo, c_hi = alpha_coefficients(M)
        g = gamma_coefficient(M, plant.states)
        proven = rate.lambda_sound is not None and rate.lambda_sound > 0
        lam = rate.lambda_sound if proven else rate.lambda_sampled
        bnd = DeltaGasBound(lam, c_lo, c_hi, g, mu_hat) if lam > 0 else None
        good = proven and (epsilon is None or mu <= bnd.mu_x_bound(epsilon, tau))
        score = (good, proven, lam > 0, -bnd.epsilon_min(mu, tau) if bnd else lam)
        return score, rate, (bnd if proven else None), good, M

    M = fixed
    score, rate, bnd, good, _ = evaluate(M)
    label = "metric I/2" if search or isinstance(metric, str) else "given metric"
    notes.append(_describe_rate(label, rate))
    searched, no_metric = False, None
    if search and not good:
        (_, rate, bnd, good, M), no_metric = _metric_search(
            jac, evaluate, (score, rate, bnd, good, M), tau, widths, notes, seed)
        searched = M is not fixed

    c_lo, c_hi = alpha_coefficients(M)
    g = gamma_coefficient(M, plant.states)
    fail_lam = max(lambda_claim, 0.0) if lambda_claim is not None else 0.0
    frac = fail_fraction(plant, M, lam=fail_lam, seed=seed)
    if lambda_claim is not None:
        if rate.lambda_sound is not None and rate.lambda_sound >= lambda_claim:
            verdict = "proven"
        elif rate.lambda_sampled < lambda_claim:
            verdict = (f"refuted at x, u = ({_fmt_point(jac.names, rate.point)}), where the rate "
                       f"is {rate.lambda_sampled:.6g}")
        else:
            verdict = "not decided"
        notes.append(f"claim lambda = {lambda_claim:g} for this metric: {verdict}")

    failure, where = None, None
    mu_bound = mu_ok = eps_min = None
    if bnd is None:
        failure = _describe(jac, rate, frac, fail_lam)
        if no_metric:
            failure += "; " + no_metric
        where = _where(jac, rate)
    else:
        eps_min = bnd.epsilon_min(mu, tau)
        if epsilon is not None:
            mu_bound = bnd.mu_x_bound(epsilon, tau)
            mu_ok = bool(mu <= mu_bound)
            if not mu_ok:
                need = "no epsilon works (mu_x > mu_hat_X)" if not math.isfinite(eps_min) else \
                    f"the least admissible epsilon is {eps_min:.6g}"
                failure = (f"inequality (20) fails: mu_x = {mu:.6g} > {mu_bound:.6g} for epsilon = "
                           f"{epsilon:.6g} (binding term {bnd.binding(epsilon, tau)}); {need}")
        if not math.isfinite(eps_min):
            eps_min = None
    certified = bnd is not None and (epsilon is None or bool(mu_ok))
    return Certificate(
        lambda_sound=rate.lambda_sound, lambda_sampled=rate.lambda_sampled,
        metric=np.asarray(M).tolist(), metric_searched=searched, gamma=g, alpha_lo=c_lo,
        alpha_hi=c_hi, epsilon=epsilon, mu_x=mu, tau=tau, mu_x_bound=mu_bound, mu_x_ok=mu_ok,
        epsilon_min=eps_min, theta=eps_min if certified else None, certified=certified,
        failure=failure, fail_fraction=frac, fail_lambda=fail_lam, where=where, boxes=rate.boxes,
        notes=notes, mu_hat=mu_hat)
