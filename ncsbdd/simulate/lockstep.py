"""One lockstep engine for every closed loop: the plant of a chunk of runs integrated between
sample times, a controller side acting at them.

The concise controller (`closed_loop.py`) and the growth-bound state feedback (`feedback.py`)
differ only in their side (`Side`): what they do at a sample, which runs still move, which
input each holds. The engine integrates all moving runs as one `solve_ivp` system per interval
and keeps the samples and the continuous trace that the reports and plots read.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..errors import NcsbddError

__all__ = ["Side", "Lockstep", "lockstep", "integrate"]


class Side(Protocol):
    """The controller side of a chunk of runs."""

    def act(self, j: int, x: np.ndarray) -> None:
        """At sample `j`, with the real states `x` (R, n) of every run (NaN where a run stopped)."""

    def finished(self, j: int) -> bool:
        """Whether no run needs the plant past sample `j`."""

    def moving(self, j: int) -> np.ndarray:
        """(R,) booleans: the runs whose plant is integrated over `[j tau, (j + 1) tau]`."""

    def inputs(self, j: int, moving: np.ndarray) -> np.ndarray:
        """(M, m) input points the moving runs hold over that interval."""


@dataclass
class Lockstep:
    """What a chunk's plant did: `samples` (R, J, n), and between them `trace_points` points per
    interval, at times `fine_t` (K,) with states `fine_x` (K, R, n); NaN where a run had stopped."""

    samples: np.ndarray
    fine_t: np.ndarray
    fine_x: np.ndarray
    tau: float

    def trace(self, r: int, samples: int) -> tuple[np.ndarray, np.ndarray]:
        """Run `r`'s continuous trace up to its last scored sample (`samples` of them), in time order."""
        keep = self.fine_t < (samples - 1) * self.tau + 1e-12  # sample times are j * tau exactly
        t = np.concatenate([np.arange(samples) * self.tau, self.fine_t[keep]])
        x = np.concatenate([self.samples[r, :samples], self.fine_x[keep, r]])
        order = np.argsort(t, kind="stable")
        return t[order], x[order]


def integrate(plant, x: np.ndarray, u: np.ndarray, t0: float, t1: float, points: int,
              rtol: float, atol: float) -> tuple[np.ndarray, np.ndarray]:
    """All runs over one interval of constant (per run) input: end states and interior points."""
    from scipy.integrate import solve_ivp  # scipy on use: `import ncsbdd` stays quick

    shape = x.shape

    def rhs(t, y):
        return plant.f(y.reshape(shape), u).ravel()

    t_eval = np.linspace(t0, t1, points + 2)[1:] if points else np.array([t1])
    sol = solve_ivp(rhs, (t0, t1), x.ravel(), method="DOP853", t_eval=t_eval, rtol=rtol, atol=atol)
    if not sol.success:
        raise NcsbddError(f"solve_ivp failed on [{t0:g}, {t1:g}] s: {sol.message}")
    ys = sol.y.T.reshape(len(t_eval), *shape)  # (points + 1, R, n)
    return ys[-1], ys[:-1]


def lockstep(plant, tau: float, x0s: np.ndarray, side: Side, limit: int, trace_points: int,
             rtol: float, atol: float) -> Lockstep:
    """Run a chunk of closed loops in lockstep: `side.act` at each sample, the plant between.

    Raises
    ------
    RuntimeError
        When the side has not finished `limit` samples in (a bug of the side, not of the input).
    """
    x = np.array(x0s, dtype=float).reshape(-1, plant.n)
    R = x.shape[0]
    samples, fine_t, fine_x = [x.copy()], [], []
    j = 0
    while True:
        side.act(j, x)
        if side.finished(j):
            break
        if j > limit:
            raise RuntimeError("simulation ran past its horizon (internal error)")
        moving = side.moving(j)
        x_new, inner = integrate(plant, x[moving], side.inputs(j, moving), j * tau, (j + 1) * tau,
                                 trace_points, rtol, atol)
        x = np.full_like(x, np.nan)
        x[moving] = x_new
        pts = np.full((inner.shape[0], R, plant.n), np.nan)
        pts[:, moving] = inner
        fine_t.append(j * tau + tau * np.arange(1, trace_points + 1) / (trace_points + 1))
        fine_x.append(pts)
        samples.append(x.copy())
        j += 1
    return Lockstep(np.stack(samples, axis=1),
                    np.concatenate(fine_t) if fine_t else np.zeros(0),
                    np.concatenate(fine_x, axis=0) if fine_x else np.zeros((0, R, plant.n)), tau)
