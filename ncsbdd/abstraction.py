"""The concise symbolic model S*(Sigma) (paper Sec. 5, Remark 5.2) as arrays, computed once.

A state is `s = (xi, a, b, N)`. With `F(x, u) = [phi(tau, x, u)]_mu_x` the quantized one-step
map on the grid, its tube is `x_1 = xi`, `x_{i+1} = F(x_i, a)` for `i = 1..N-2`,
`x_N = F(x_{N-1}, b)`, and its successor first sample is `xi' = F(x_N, b)`. Every transition is
`s --u--> (xi', b, u, N')` for every `N'` in range, so the whole model is the table `F`, the
tube ends `x_N(s)` and the successor map `G(s) = xi'`: no transition is ever listed.
Both backends consume these arrays.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .grid import Grid
from .memory import guard
from .problem import Problem
from .progress import progress

__all__ = ["ConciseArrays", "compute_arrays", "estimate_bytes", "flow_table", "tubes_from_step"]

INVALID = -1
#: grid-point x input pairs integrated per numpy call
CHUNK_PAIRS = 1 << 18


@dataclass
class ConciseArrays:
    """The concise model as integer arrays over flat grid indices (-1: outside X).

    Attributes
    ----------
    step : ndarray (n_x, n_u) int32
        `F(x, u)`.
    prefix : list of ndarray (n_x, n_u) int32
        `prefix[j] = F^j(xi, a)`, the tube point `x_{j+1}` of blocks with `N >= j + 2`.
    last : list of ndarray (n_x, n_u, n_u) int32, index N = 0..n_max (0 unused)
        `x_N` of state `(xi, a, b, N)`.
    succ : list of ndarray (n_x, n_u, n_u) int32, index N
        `G(xi, a, b, N) = F(x_N, b)`; -1 when the state is invalid or `xi'` leaves X.
    """

    grid_x: Grid
    grid_u: Grid
    n_min: int
    n_max: int
    step: np.ndarray
    prefix: list
    last: list
    succ: list
    flow_seconds: float
    seconds: float

    @property
    def n_x(self) -> int:
        return self.grid_x.size

    @property
    def n_u(self) -> int:
        return self.grid_u.size

    @property
    def n_range(self) -> range:
        return range(self.n_min, self.n_max + 1)

    def valid(self, n: int) -> np.ndarray:
        """Which `(xi, a, b)` are states for hold count `n` (every tube point in X)."""
        return self.last[n] >= 0

    def tube(self, n: int, i: int) -> np.ndarray:
        """Tube point `x_i` (1-based) of the blocks of length `n`, broadcastable to (n_x, n_u, n_u)."""
        if i == n:
            return self.last[n]
        return self.prefix[i - 1][:, :, None]

    def transitions_per_state(self) -> list[np.ndarray]:
        """Per `n`, the number of transitions `(s, u, s')` leaving each state `(xi, a, b, n)`."""
        # states reachable as successors: (xi', a', b', N') valid; count over (b', N') per (xi', a')
        out_degree = sum(self.valid(n).sum(axis=2, dtype=np.int64) for n in self.n_range)
        out_degree = np.vstack([out_degree, np.zeros((1, self.n_u), dtype=np.int64)])  # row -1
        b = np.arange(self.n_u)[None, None, :]
        return [out_degree[self.succ[n], b] * self.valid(n) if n >= 1 else None
                for n in range(self.n_max + 1)]

    def counts(self) -> tuple[int, int]:
        """Exact `(states, transitions)` over `N` in `[n_min..n_max]`."""
        per_state = self.transitions_per_state()
        states = sum(int(self.valid(n).sum(dtype=np.int64)) for n in self.n_range)
        transitions = sum(int(per_state[n].sum(dtype=np.int64)) for n in self.n_range)
        return states, transitions


def estimate_bytes(problem: Problem) -> int:
    """Peak bytes of `compute_arrays`: the step table, prefixes, tube ends and successors."""
    n_x, n_u, n_max = problem.grid_x.size, problem.grid_u.size, problem.n_max
    pairs = n_x * n_u
    flow_scratch = min(pairs, CHUNK_PAIRS) * problem.plant.n * 8 * 12
    return 4 * pairs * max(n_max, 1) + 2 * 4 * pairs * n_u * n_max + flow_scratch


def flow_table(problem: Problem, quiet: bool = True) -> np.ndarray:
    """`F(x, u)` for every grid point and input: one vectorized RK4 pass, in chunks."""
    gx, gu = problem.grid_x, problem.grid_u
    n_x, n_u = gx.size, gu.size
    inputs = gu.points(gu.all_k())
    step = np.empty(n_x * n_u, dtype=np.int32)
    chunk = max(1, CHUNK_PAIRS // n_u) * n_u  # whole rows of inputs per chunk
    bar = progress(total=n_x * n_u, desc="flow", quiet=quiet, unit="pair")
    for start in range(0, n_x * n_u, chunk):
        pairs = np.arange(start, min(start + chunk, n_x * n_u))
        x = gx.points(gx.unflat(pairs // n_u))
        nxt = problem.plant.flow(problem.tau, x, inputs[pairs % n_u])
        step[pairs] = gx.locate(nxt)
        bar.update(pairs.size)
    bar.close()
    return step.reshape(n_x, n_u)


def compute_arrays(problem: Problem, quiet: bool = True) -> ConciseArrays:
    """Tubes and successors of every concise state, as arrays.

    Parameters
    ----------
    problem : Problem
    quiet : bool
        No progress bars.

    Returns
    -------
    ConciseArrays

    Raises
    ------
    ModelTooLargeError
        Before any work, when the arrays would not fit in memory.
    """
    guard(estimate_bytes(problem), f"the concise model of {problem.name} "
          f"({problem.grid_x.size:,} grid points x {problem.grid_u.size:,} inputs^2 x N up to {problem.n_max})",
          "coarsen mu_x or mu_u, or shrink the state domain")
    t0 = time.perf_counter()
    step = flow_table(problem, quiet)
    return tubes_from_step(problem, step, time.perf_counter() - t0, t0, quiet)


def tubes_from_step(problem: Problem, step: np.ndarray, flow_seconds: float, t0: float | None = None,
                    quiet: bool = True) -> ConciseArrays:
    """Tube ends and successors of every state, from the step table `F` alone."""
    t_start = time.perf_counter() if t0 is None else t0
    n_x, n_u, n_max = step.shape[0], step.shape[1], problem.n_max
    flat_ext = np.append(step.ravel(), np.full(n_u, INVALID, dtype=np.int32))  # index -1 stays -1

    def apply(x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """F(x, u) on broadcast index arrays, -1 in and -1 out."""
        # x = -1 gives a negative index into the -1 block appended at the end
        return np.take(flat_ext, x.astype(index_type) * n_u + u)

    index_type = np.int32 if n_x * n_u < 2**31 - 1 else np.int64
    a = np.arange(n_u, dtype=np.int32)[None, :]
    b = np.arange(n_u, dtype=np.int32)[None, None, :]
    xi = np.arange(n_x, dtype=np.int32)
    prefix = [np.broadcast_to(xi[:, None], (n_x, n_u))]
    for _ in range(max(0, n_max - 2)):
        prefix.append(apply(prefix[-1], a))
    shape = (n_x, n_u, n_u)
    last, succ = [None], [None]
    for n in progress(range(1, n_max + 1), desc="tubes", quiet=quiet):
        # blocks of one or two samples do not depend on a: compute them once per b and broadcast
        first = xi[:, None, None] if n <= 2 else prefix[n - 2][:, :, None]
        x_n = first if n == 1 else apply(first, b)
        last.append(np.broadcast_to(x_n, shape))
        succ.append(np.broadcast_to(apply(x_n, b), shape))
    return ConciseArrays(problem.grid_x, problem.grid_u, problem.n_min, n_max, step, prefix, last,
                         succ, flow_seconds, time.perf_counter() - t_start)
