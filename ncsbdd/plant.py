"""Plants `dx/dt = f(x, u)`, their flows by vectorized RK4, and the flow-error estimate. No BDDs."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from scipy.integrate import solve_ivp

from .errors import ParameterError
from .expr import Expr
from .grid import Box

__all__ = ["Plant", "FlowAccuracy"]

VectorField = Callable[[np.ndarray, np.ndarray], np.ndarray]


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
    """

    def __init__(self, f: VectorField, states: Box, inputs: Box,
                 state_names: Sequence[str] | None = None, input_names: Sequence[str] | None = None,
                 substeps: int = 10, exprs: Sequence[Expr] | None = None):
        self.f, self.states, self.inputs = f, states, inputs
        self.state_names = tuple(state_names or (f"x{i + 1}" for i in range(states.dim)))
        self.input_names = tuple(input_names or (f"u{i + 1}" for i in range(inputs.dim)))
        if len(self.state_names) != states.dim:
            raise ParameterError("Plant", "state_names", f"expected {states.dim} names, got {len(self.state_names)}")
        if len(self.input_names) != inputs.dim:
            raise ParameterError("Plant", "input_names", f"expected {inputs.dim} names, got {len(self.input_names)}")
        if int(substeps) != substeps or substeps < 1:
            raise ParameterError("Plant", "substeps", f"must be a positive integer, got {substeps}")
        self.substeps = int(substeps)
        self.exprs = tuple(exprs) if exprs is not None else None

    @classmethod
    def from_exprs(cls, exprs: Sequence[Expr], states: Box, inputs: Box, state_names: Sequence[str],
                   input_names: Sequence[str], substeps: int = 10,
                   params: dict[str, float] | None = None) -> "Plant":
        """Plant whose derivatives are expression trees over the named states and inputs."""
        exprs, params = tuple(exprs), dict(params or {})
        names_x, names_u = tuple(state_names), tuple(input_names)

        def f(x: np.ndarray, u: np.ndarray) -> np.ndarray:
            env = dict(params)
            env.update({name: x[:, i] for i, name in enumerate(names_x)})
            env.update({name: u[:, j] for j, name in enumerate(names_u)})
            return np.stack([np.broadcast_to(e.evaluate(env), x.shape[:1]) for e in exprs], axis=1)

        return cls(f, states, inputs, names_x, names_u, substeps, exprs)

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

        Parameters
        ----------
        tau : float
        x : ndarray (M, n)
        u : ndarray (M, m) or (m,)
        substeps : int, optional
            Overrides the plant's RK4 steps.
        """
        x = np.array(x, dtype=float, ndmin=2)
        u = np.broadcast_to(np.asarray(u, dtype=float), (x.shape[0], self.m))
        k = substeps or self.substeps
        h = tau / k
        for _ in range(k):
            k1 = self.f(x, u)
            k2 = self.f(x + 0.5 * h * k1, u)
            k3 = self.f(x + 0.5 * h * k2, u)
            k4 = self.f(x + h * k3, u)
            x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        return x

    def flow_accuracy(self, tau: float, mu_x: float | np.ndarray, samples: int = 32, seed: int = 0,
                      warn: bool = True) -> "FlowAccuracy":
        """Estimate the RK4 error of `flow` against `solve_ivp` (tight tolerances) on a sample.

        Returns the largest infinity-norm error and its ratio to `mu_x` (the smallest if per
        dimension); warns when the ratio exceeds 1%.
        """
        rng = np.random.default_rng(seed)
        x = rng.uniform(self.states.lo, self.states.hi, size=(samples, self.n))
        u = rng.uniform(self.inputs.lo, self.inputs.hi, size=(samples, self.m))
        ours = self.flow(tau, x, u)
        exact = np.empty_like(ours)
        for i in range(samples):  # a small fixed sample: the reference integrator is scalar
            rhs = lambda t, y, ui=u[i]: self.f(y[None, :], ui[None, :])[0]
            sol = solve_ivp(rhs, (0.0, tau), x[i], method="DOP853", rtol=1e-12, atol=1e-12)
            exact[i] = sol.y[:, -1]
        error = float(np.max(np.abs(ours - exact)))
        ratio = error / float(np.min(mu_x))
        if warn and ratio > 0.01:
            warnings.warn(f"RK4 flow error {error:.3g} is {100 * ratio:.2g}% of mu_x; "
                          f"raise substeps (now {self.substeps})", stacklevel=2)
        return FlowAccuracy(error, ratio, samples, self.substeps)


@dataclass(frozen=True)
class FlowAccuracy:
    """Estimated flow error: `error` (inf-norm) and `ratio` = error / mu_x."""

    error: float
    ratio: float
    samples: int
    substeps: int
