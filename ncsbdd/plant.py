"""Plants `dx/dt = f(x, u)`, their flows by vectorized RK4, and the flow-error estimate. No BDDs."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Callable, Mapping, NamedTuple, Sequence

import numpy as np

from .errors import ParameterError, require_finite
from .expr import Expr, Num
from .grid import Box

__all__ = ["Plant", "FlowAccuracy", "check_growth", "PeriodicAxis", "periodic_axes", "refuse_periodic"]

VectorField = Callable[[np.ndarray, np.ndarray], np.ndarray]
#: the symbolic models a plant may ask for (DESIGN.md Sec. 4 and Sec. 4b)
ABSTRACTIONS = ("delta_gas", "growth_bound")


class Plant:
    """A nonlinear control system `dx/dt = f(x, u)`, `x` in `states`, `u` in `inputs`.

    Parameters
    ----------
    f : callable
        `f(x, u)` on arrays of shape (M, n) and (M, m), returning (M, n).
    states, inputs : Box
        The state space X and the input set U.
    state_names, input_names : sequence of str, optional
        Defaults `x1..xn` and `u1..um`.
    substeps : int
        RK4 steps per flow call (default 10).
    exprs : tuple of Expr, optional
        The right-hand side as expressions (from a problem file), for symbolic Jacobians.
        They may read the states, the inputs and the names in `params`, nothing else.
    params : mapping of str to float, optional
        Values of the constants that `exprs` read by name (`param k = 5`), kept as
        `self.params` (a dict) for whoever evaluates or differentiates `exprs`.
    growth : matrix of Expr, or callable, optional
        The growth bound `L(u)` of DESIGN.md Sec. 4b: an `n x n` matrix of expressions over
        the inputs and params, or `growth(u) -> (M, n, n)` on input points (M, m); default
        the interval Jacobian of `exprs` over X (`ncsbdd.growth.bound`).
    abstraction : {"delta_gas", "growth_bound"}
        The symbolic model `ncsbdd.abstract` builds by default: the concise model of Sec. 4
        (delta-GAS plants) or the growth-bound model of Sec. 4b.
    disturbance, measurement_error : sequence of float, optional
        The growth-bound model's `w` (`r' = L(u) r + w`) and `z` (a sensed state within `z`
        of the true one), one entry >= 0 per state (DESIGN.md Sec. 4c); default zeros.
    integrator : tuple, optional
        ``("rk4",)`` (default: `substeps` fixed steps) or ``("dopri5", rtol, atol)``: the flow
        by scipy's adaptive Dormand-Prince (`solve_ivp`, method RK45) at those tolerances.
    flow_error : sequence of float, optional
        A bound on the flow's own error per state, added to every growth-bound radius in
        place of the step-doubling estimate (zeros: SCOTS's semantics); default estimated.
    periodic : mapping of str to (float, (float, float) or None), optional
        Periodic state coordinates of the growth-bound model (DESIGN.md Sec. 4c): per state
        name its period `P` and either None (the grid's cells tile one period and indices,
        boxes and successors wrap modulo `P`) or SCOTS's fold interval `(a, a + P)` (a box
        that pokes past the grid's edge on that coordinate is folded into `[a, a + P]`, as
        SCOTS's vehicle_recurrence and khepera do; `growth.abstraction.fold_axis`).

    Raises
    ------
    ParameterError
        For names of the wrong count, a `substeps` that is not a positive integer, a param
        that is not a finite number or shares a state's or input's name, and `exprs` of the
        wrong count or reading an unknown name.
    """

    def __init__(self, f: VectorField, states: Box, inputs: Box,
                 state_names: Sequence[str] | None = None, input_names: Sequence[str] | None = None,
                 substeps: int = 10, exprs: Sequence[Expr] | None = None,
                 params: Mapping[str, float] | None = None, growth=None,
                 abstraction: str = "delta_gas", disturbance=None, measurement_error=None,
                 integrator=("rk4",), flow_error=None, periodic=None):
        self.f, self.states, self.inputs = f, states, inputs
        self.state_names = tuple(state_names or (f"x{i + 1}" for i in range(states.dim)))
        self.input_names = tuple(input_names or (f"u{i + 1}" for i in range(inputs.dim)))
        if len(self.state_names) != states.dim:
            raise ParameterError("Plant", "state_names", f"expected {states.dim} names, got {len(self.state_names)}")
        if len(self.input_names) != inputs.dim:
            raise ParameterError("Plant", "input_names", f"expected {inputs.dim} names, got {len(self.input_names)}")
        require_finite("Plant", "substeps", substeps)
        if int(substeps) != substeps or substeps < 1:
            raise ParameterError("Plant", "substeps", f"must be a positive integer, got {substeps}")
        self.substeps = int(substeps)
        self.params = _check_params(params or {}, self.state_names + self.input_names)
        self.exprs = tuple(exprs) if exprs is not None else None
        if self.exprs is not None:
            _check_exprs(self.exprs, self.state_names, set(self.state_names + self.input_names)
                         | set(self.params))
        if abstraction not in ABSTRACTIONS:
            raise ParameterError("Plant", "abstraction", f"expected one of {ABSTRACTIONS}, got {abstraction!r}")
        self.abstraction = abstraction
        self.growth = check_growth(growth, states.dim, self.input_names, self.params)
        self.disturbance, self.measurement_error, self.integrator, self.flow_error = _check_uncertainty(
            states.dim, disturbance, measurement_error, integrator, flow_error)
        self.periodic = _check_periodic(periodic or {}, self.state_names)

    @classmethod
    def from_exprs(cls, exprs: Sequence[Expr], states: Box, inputs: Box, state_names: Sequence[str],
                   input_names: Sequence[str], substeps: int = 10,
                   params: dict[str, float] | None = None, growth=None,
                   abstraction: str = "delta_gas", **uncertainty) -> "Plant":
        """Plant whose derivatives are expression trees over the named states, inputs and params.

        Parameters
        ----------
        exprs : sequence of Expr
            `der x_i`, in state order.
        states, inputs : Box
        state_names, input_names : sequence of str
            The names `exprs` read as variables.
        substeps : int
            RK4 steps per flow call.
        params : mapping of str to float, optional
            The names `exprs` read as constants; kept as `plant.params`, so that
            `ncsbdd.certify` differentiates `exprs` with them.
        growth, abstraction, **uncertainty
            As for `Plant` (`disturbance`, `measurement_error`, `integrator`, `flow_error`,
            `periodic`).

        Returns
        -------
        Plant
        """
        exprs, params = tuple(exprs), dict(params or {})
        names_x, names_u = tuple(state_names), tuple(input_names)

        fns: list = []  # compiled on first use, after the constructor has checked the names
        n_x, n_u = len(names_x), len(names_u)

        def f(x: np.ndarray, u: np.ndarray) -> np.ndarray:
            if not fns:
                fns.extend(e.compile(names_x + names_u, params) for e in exprs)
            cols = [x[:, i] for i in range(n_x)] + [u[:, j] for j in range(n_u)]
            out = np.empty(x.shape[:1] + (len(fns),))
            for i, fn in enumerate(fns):  # a constant component broadcasts into its column
                out[:, i] = fn(cols)
            return out

        return cls(f, states, inputs, names_x, names_u, substeps, exprs, params, growth, abstraction,
                   **uncertainty)

    def check_field(self, samples: int = 64, seed: int = 0) -> None:
        """Raise `ParameterError` when `f` is not finite, or of the wrong shape, on a sample of X x U."""
        rng = np.random.default_rng(seed)
        x = rng.uniform(self.states.lo, self.states.hi, size=(samples, self.n))
        u = rng.uniform(self.inputs.lo, self.inputs.hi, size=(samples, self.m))
        with np.errstate(all="ignore"):
            dx = np.asarray(self.f(x, u), dtype=float)
        if dx.shape != x.shape:
            raise ParameterError("Plant", "f", f"f(x, u) returned shape {dx.shape} for x of shape {x.shape}")
        bad = ~np.isfinite(dx)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            at = ", ".join(f"{nm} = {v:.4g}" for nm, v in zip(self.state_names + self.input_names,
                                                             np.concatenate([x[i], u[i]])))
            raise ParameterError("Plant", f"der {self.state_names[j]}", f"is not finite at {at}")

    @property
    def n(self) -> int:
        return self.states.dim

    @property
    def m(self) -> int:
        return self.inputs.dim

    def flow(self, tau: float, x: np.ndarray, u: np.ndarray, substeps: int | None = None) -> np.ndarray:
        """`phi(tau, x, u)`: the state after `tau` under constant `u`, by classical RK4.

        A trajectory may leave the domain of `f` on the way (`sqrt(h)` with `h` stepping
        below 0, an overflow): numpy evaluates it under `np.errstate(all="ignore")`, so no
        floating-point warning escapes, and every row that is not finite at the end (nan or
        infinite in any coordinate) comes back as a row of nan. `Grid.locate` puts such a
        row outside X (-1), silently; counting and reporting them is the caller's part.

        Parameters
        ----------
        tau : float
        x : ndarray (M, n)
        u : ndarray (M, m) or (m,)
        substeps : int, optional
            Overrides the plant's RK4 steps (with ``integrator = dopri5``, `substeps / self.substeps`
            times as many steps: the tolerances divided by its fifth power).

        Returns
        -------
        ndarray (M, n)
            The states after `tau`; whole rows of nan where the flow is not finite.
        """
        x = np.array(x, dtype=float, ndmin=2)
        u = np.broadcast_to(np.asarray(u, dtype=float), (x.shape[0], self.m))
        if self.integrator[0] == "dopri5":  # finer: the tolerances of a 5th-order method at that many steps
            finer = (substeps or self.substeps) / self.substeps
            rtol, atol = (t / finer ** 5 for t in self.integrator[1:])
            return _dopri5_flow(self.f, tau, x, u, rtol, atol)
        k = substeps or self.substeps
        h = tau / k
        with np.errstate(all="ignore"):
            for _ in range(k):
                k1 = self.f(x, u)
                k2 = self.f(x + 0.5 * h * k1, u)
                k3 = self.f(x + 0.5 * h * k2, u)
                k4 = self.f(x + h * k3, u)
                x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        x[~np.isfinite(x).all(axis=1)] = np.nan  # a nan never turns finite again: rows are final
        return x

    def flow_accuracy(self, tau: float, mu_x: float | np.ndarray, samples: int = 32, seed: int = 0,
                      warn: bool = True) -> "FlowAccuracy":
        """Estimate the RK4 error of `flow` against `solve_ivp` (tight tolerances) on a sample.

        Returns the largest infinity-norm error and its ratio to `mu_x` (the smallest if per
        dimension); warns when the ratio exceeds 1%. Samples whose flow is not finite under
        either integrator (the trajectory left the domain of `f`) are left out of the error
        and counted in `FlowAccuracy.nonfinite`; no floating-point warning escapes.
        """
        from scipy.integrate import solve_ivp  # here, not at import: half of `import ncsbdd`

        rng = np.random.default_rng(seed)
        x = rng.uniform(self.states.lo, self.states.hi, size=(samples, self.n))
        u = rng.uniform(self.inputs.lo, self.inputs.hi, size=(samples, self.m))
        ours = self.flow(tau, x, u)
        exact = np.full_like(ours, np.nan)
        with np.errstate(all="ignore"):
            for i in range(samples):  # a small fixed sample: the reference integrator is scalar
                rhs = lambda t, y, ui=u[i]: self.f(y[None, :], ui[None, :])[0]
                sol = solve_ivp(rhs, (0.0, tau), x[i], method="DOP853", rtol=1e-12, atol=1e-12)
                if sol.success:  # else it stopped short of tau: no reference for this sample
                    exact[i] = sol.y[:, -1]
        both = np.isfinite(ours).all(axis=1) & np.isfinite(exact).all(axis=1)
        error = float(np.max(np.abs(ours[both] - exact[both]))) if both.any() else float("nan")
        ratio = error / float(np.min(mu_x))
        if warn and ratio > 0.01:
            warnings.warn(f"RK4 flow error {error:.3g} is {100 * ratio:.2g}% of mu_x; "
                          f"raise substeps (now {self.substeps})", stacklevel=2)
        return FlowAccuracy(error, ratio, samples, self.substeps, int(samples - both.sum()))


#: points integrated together by `_dopri5_flow`: its error control is scipy's RMS norm over the
#: chunk, so the tolerances are divided by sqrt(points x n) to hold per component
DOPRI5_CHUNK = 256


def _check_uncertainty(n: int, disturbance, measurement_error, integrator, flow_error):
    """`(w, z, integrator, flow_error)` checked: vectors of `n` finite entries >= 0 (None for an
    estimated flow error), the integrator ``("rk4",)`` or ``("dopri5", rtol, atol)``."""
    def vector(name, value, default):
        if value is None:
            return default
        v = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy() if np.ndim(value) == 0 or \
            np.size(value) == 1 else np.asarray(value, dtype=float)
        if v.shape != (n,) or not np.all(np.isfinite(v)) or np.any(v < 0):
            raise ParameterError("Plant", name, f"expected one finite number >= 0 per state ({n}), got {value!r}")
        return v
    w = vector("disturbance", disturbance, np.zeros(n))
    z = vector("measurement_error", measurement_error, np.zeros(n))
    e = vector("flow_error", flow_error, None)
    integrator = tuple(integrator) if not isinstance(integrator, str) else (integrator,)
    if integrator == ("rk4",):
        return w, z, integrator, e
    if len(integrator) == 3 and integrator[0] == "dopri5":
        rtol, atol = (float(t) for t in integrator[1:])
        if rtol > 0 and atol > 0 and np.isfinite(rtol) and np.isfinite(atol):
            return w, z, ("dopri5", rtol, atol), e
    raise ParameterError("Plant", "integrator", f"expected ('rk4',) or ('dopri5', rtol, atol) with "
                         f"positive tolerances, got {integrator!r}")


def _check_periodic(periodic: Mapping, state_names: tuple[str, ...]) -> dict:
    """`{state: (P, fold)}` checked: a state's name, a finite period > 0, and a fold interval
    None or `(a, b)` finite with `b - a = P` (within a relative 1e-9)."""
    out = {}
    for name, value in periodic.items():
        if name not in state_names:
            raise ParameterError("Plant", f"periodic {name}", f"is not a state ({', '.join(state_names)})")
        period, fold = value if isinstance(value, (tuple, list)) and len(value) == 2 else (value, None)
        try:
            period = float(period)
        except (TypeError, ValueError):
            raise ParameterError("Plant", f"periodic {name}", f"the period must be a number, got {period!r}") from None
        if not (np.isfinite(period) and period > 0):
            raise ParameterError("Plant", f"periodic {name}", f"the period must be a finite number > 0, got {period!r}")
        if fold is not None:
            a, b = (float(v) for v in fold)
            if not (np.isfinite(a) and np.isfinite(b) and a < b and abs((b - a) - period) <= 1e-9 * period):
                raise ParameterError("Plant", f"periodic {name}", f"the fold interval [{a:g}, {b:g}] must be "
                                     f"one period ({period:g}) long")
            fold = (a, b)
        out[str(name)] = (period, fold)
    return out


class PeriodicAxis(NamedTuple):
    """A periodic state coordinate on a grid (`periodic_axes`).

    Attributes
    ----------
    d : int
        The coordinate.
    period : float
    fold : (float, float) or None
        SCOTS's fold interval `[a, a + P]`, or None: the cells tile one period and wrap.
    n : int
        Cells along the coordinate.
    low, high : float
        The edges of the grid's cells along it.
    first, last : int
        0-based cells of `a` and `a + P` (fold), else 0 and `n - 1`.
    """

    d: int
    period: float
    fold: tuple | None
    n: int
    low: float
    high: float
    first: int
    last: int


def refuse_periodic(problem, what: str) -> None:
    """`ParameterError` naming `periodic` when the plant has a periodic coordinate and `what`
    (a call, a model or a network) cannot honour it (DESIGN.md Sec. 4c)."""
    periodic = getattr(problem.plant, "periodic", None)
    if periodic:
        raise ParameterError(what, "periodic", f"periodic coordinates ({', '.join(periodic)}) are supported by "
                             "the growth-bound model on the ideal network only (abstraction = growth_bound)")


def periodic_axes(periodic: Mapping, state_names: Sequence[str], grid) -> tuple[PeriodicAxis, ...]:
    """The periodic coordinates of `Plant.periodic` on the state grid `grid`, checked.

    Raises
    ------
    ParameterError
        When the cells of a wrapping coordinate do not tile exactly one period, or a fold
        interval does not lie in the grid's cells (the message names the coordinate).
    """
    out = []
    for name, (period, fold) in periodic.items():
        d = list(state_names).index(name)
        mu, k_lo, k_hi = float(grid.mu[d]), int(grid.k_lo[d]), int(grid.k_hi[d])
        n = k_hi - k_lo + 1
        low, high = (k_lo - 0.5) * mu, (k_hi + 0.5) * mu
        tol = 1e-9 * max(period, abs(low), abs(high))
        if fold is None:
            if abs(n * mu - period) > tol:
                raise ParameterError("periodic", name, f"the grid's {n} cells of {mu:g} span {n * mu:g}, not one "
                                     f"period ({period:g}): the wrap needs cells that tile the period exactly "
                                     f"(or SCOTS's rule: 'fold [a, a + P]')")
            out.append(PeriodicAxis(d, float(period), None, n, low, high, 0, n - 1))
            continue
        a, b = fold
        if a < low - tol or b > high + tol:
            raise ParameterError("periodic", name, f"the fold interval [{a:g}, {b:g}] does not lie in the grid's "
                                 f"cells [{low:g}, {high:g}]")
        first = min(max(int(np.floor(a / mu + 0.5)) - k_lo, 0), n - 1)
        last = min(max(int(np.floor(b / mu + 0.5)) - k_lo, 0), n - 1)
        out.append(PeriodicAxis(d, float(period), (float(a), float(b)), n, low, high, first, last))
    return tuple(out)


def _dopri5_flow(f: VectorField, tau: float, x: np.ndarray, u: np.ndarray, rtol: float,
                 atol: float) -> np.ndarray:
    """`phi(tau, x, u)` by scipy's adaptive Dormand-Prince 5(4), `DOPRI5_CHUNK` points per call as
    one system (each point's error within the tolerances); rows of nan where it fails."""
    from scipy.integrate import solve_ivp  # here, not at import: half of `import ncsbdd`

    out = np.full_like(x, np.nan)
    todo = [(start, min(start + DOPRI5_CHUNK, x.shape[0])) for start in range(0, x.shape[0], DOPRI5_CHUNK)]
    while todo:
        lo, hi = todo.pop()
        shape, uu = x[lo:hi].shape, u[lo:hi]
        scale = np.sqrt(x[lo:hi].size)

        def rhs(t, y):
            dy = np.asarray(f(y.reshape(shape), uu), dtype=float).ravel()
            if not np.isfinite(dy).all():  # solve_ivp would shrink its step for ever on a nan
                raise FloatingPointError
            return dy

        try:
            with np.errstate(all="ignore"):
                sol = solve_ivp(rhs, (0.0, tau), x[lo:hi].ravel(), method="RK45",
                                rtol=max(rtol / scale, 100 * np.finfo(float).eps), atol=atol / scale)
            y = sol.y[:, -1].reshape(shape) if sol.success else None
        except FloatingPointError:
            y = None
        if y is not None and np.isfinite(y).all():
            out[lo:hi] = y
        elif hi - lo > 1:  # a point that leaves the domain of f: integrate the halves apart
            mid = (lo + hi) // 2
            todo += [(lo, mid), (mid, hi)]
    return out


def _check_params(params: Mapping[str, float], variables: Sequence[str]) -> dict[str, float]:
    """`params` as a dict of floats, each finite and named unlike every state and input."""
    out = {}
    for name, value in params.items():
        if name in variables:
            raise ParameterError("Plant", f"param {name}", "has the name of a state or input")
        require_finite("Plant", f"param {name}", value)
        out[str(name)] = float(value)
    return out


def _check_exprs(exprs: tuple[Expr, ...], state_names: tuple[str, ...], known: set[str]) -> None:
    """One expression per state, each reading known names only."""
    if len(exprs) != len(state_names):
        raise ParameterError("Plant", "exprs", f"expected {len(state_names)} expressions (one per "
                             f"state), got {len(exprs)}")
    for name, e in zip(state_names, exprs):
        unknown = sorted(e.names() - known)
        if unknown:
            raise ParameterError("Plant", f"der {name}", f"reads unknown names {unknown}; expected "
                                 f"states, inputs or params ({', '.join(sorted(known))})")


@dataclass(frozen=True)
class FlowAccuracy:
    """Estimated flow error: `error` (inf-norm) and `ratio` = error / mu_x.

    `nonfinite` of the `samples` left the domain of `f` (a flow that is not finite) and are
    not in `error`; `error` is nan when every sample did.
    """

    error: float
    ratio: float
    samples: int
    substeps: int
    nonfinite: int = 0


def check_growth(growth, n: int, input_names: Sequence[str], params: dict) -> object:
    """Validate a plant's `growth`: None, a callable, or an `n x n` matrix of expressions.

    Raises
    ------
    ParameterError
        A matrix of the wrong shape, or an entry reading anything but inputs and params.
    """
    if growth is None or callable(growth):
        return growth
    rows = tuple(tuple(row) for row in growth)
    if len(rows) != n or any(len(row) != n for row in rows):
        raise ParameterError("Plant", "growth", f"expected an {n} x {n} matrix (one row per state), "
                             f"got rows of lengths {[len(r) for r in rows]}")
    known = set(input_names) | set(params)
    for i, row in enumerate(rows):
        for j, e in enumerate(row):
            if not isinstance(e, Expr):
                e = Num(float(e))
            unknown = sorted(e.names() - known)
            if unknown:
                raise ParameterError("Plant", f"growth[{i}][{j}]", f"reads {unknown}; L(u) may read the "
                                     f"inputs and params only ({', '.join(sorted(known)) or 'none'})")
    return tuple(tuple(e if isinstance(e, Expr) else Num(float(e)) for e in row) for row in rows)
