"""The concise symbolic model S*(Sigma) (paper Sec. 5, Remark 5.2) as arrays, computed once.

A state is `s = (xi, a, b, N)`. With `F(x, u) = [phi(tau, x, u)]_mu_x` the quantized one-step
map on the grid, its tube is `x_1 = xi`, `x_{i+1} = F(x_i, a)` for `i = 1..N-2`,
`x_N = F(x_{N-1}, b)`. Every transition is `s --u--> (xi', b, u, N')` for every `N'` in range,
with `xi' = G(s) = F(x_N, b)` when `N' >= 2` and `xi' = F(x_N, u)` when `N' = 1` (DESIGN.md
Sec. 4: with a hold count of 1, `b` is held one interval only and `u` already drives
`x_N -> xi'`). So the whole model is the table `F`, the tube ends `x_N(s)` and the successor
map `G(s)`: no transition is ever listed. Those are gathers from tables of size `n_x * n_u`
(see `ConciseArrays`). Both backends consume these arrays.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import numpy as np

from .errors import FlowWarning  # with the errors: the CLI catches it without loading this module
from .executor import Executor, check_options, from_options
from .grid import Grid
from .memory import guard
from .network import HeldCounts, HoldRange
from .problem import Problem
from .progress import progress

__all__ = ["ConciseArrays", "FlowWarning", "compute_arrays", "estimate_bytes", "flow_chunks", "flow_table",
           "tubes_from_step"]

INVALID = -1
#: grid-point x input pairs integrated per numpy call: RK4's stage arrays (about ten of shape
#: (pairs, n)) stay near 40 MB for n = 2, while numpy's per-call overhead (microseconds) is spread
#: over 10^5 points, and a chunk is the unit the executor hands its workers
CHUNK_PAIRS = 1 << 18


@dataclass
class ConciseArrays(HeldCounts):
    """The concise model in factored form, over flat grid indices (-1: outside X).

    Every state's tube and successor are one gather away from three kinds of table, each of
    size `n_x * n_u`: the one-step map `F`, the two-step map under one input `F2(x, u) =
    F(F(x, u), u)`, and the prefixes `F^j(xi, a)`. With `x_{N-1} = prefix[N-2](xi, a)`:
    `x_N = F(x_{N-1}, b)` and `G(xi, a, b, N) = F2(x_{N-1}, b)` (for `N = 1`: `x_1 = xi`,
    `G = F(xi, b)`). Nothing of size `n_x * n_u^2` is stored; `tube_end` and `successor` build
    such arrays when a caller wants them whole.

    Attributes
    ----------
    holds : HoldRange
        The hold counts `[N_min..N_max]` of the model (`n_min`, `n_max` its ends).
    step : ndarray (n_x, n_u) int32
        `F(x, u)`.
    step2 : ndarray (n_x, n_u) int32
        `F(F(x, u), u)`.
    prefix : list of ndarray (n_x, n_u) int32
        `prefix[j] = F^j(xi, a)`, the tube point `x_{j+1}` of blocks with `N >= j + 2`.
    """

    grid_x: Grid
    grid_u: Grid
    holds: HoldRange
    step: np.ndarray
    step2: np.ndarray
    prefix: list
    flow_seconds: float
    seconds: float

    @property
    def n_x(self) -> int:
        return self.grid_x.size

    @property
    def n_u(self) -> int:
        return self.grid_u.size

    @property
    def n_range(self) -> HoldRange:
        """The hold counts, `holds` (kept for scripts that iterate over `n_range`)."""
        return self.holds

    # ---- gathers -----------------------------------------------------------------------------

    @staticmethod
    def _apply(table: np.ndarray, x: np.ndarray, u) -> np.ndarray:
        """`table[x, u]` on broadcast index arrays, -1 in and -1 out."""
        n_x, n_u = table.shape
        flat = np.append(table.ravel(), np.full(n_u, INVALID, dtype=table.dtype))
        # x = -1 lands in the -1 block appended at the end; the index is built in place
        idx = np.empty(np.broadcast_shapes(np.shape(x), np.shape(u)), dtype=np.int64)
        np.multiply(x, n_u, out=idx)
        np.add(idx, u, out=idx)
        return flat.take(idx)

    def _before_last(self, n: int, xi, a):
        """`x_{N-1}` of blocks of length `n >= 2`."""
        return self.prefix[n - 2][xi, a]

    def tube_end_at(self, n: int, xi, a, b) -> np.ndarray:
        """`x_N` of the states `(xi, a, b, n)` (index arrays that broadcast)."""
        if n == 1:
            return np.broadcast_to(np.asarray(xi), np.broadcast_shapes(np.shape(xi), np.shape(a), np.shape(b)))
        return self._apply(self.step, self._before_last(n, xi, a), b)

    def successor_at(self, n: int, xi, a, b) -> np.ndarray:
        """`G(xi, a, b, n)`: the first sample of the successors with `N' >= 2`; -1 if the state is
        invalid or it leaves X."""
        if n == 1:
            return self._apply(self.step, np.broadcast_to(np.asarray(xi), np.broadcast_shapes(
                np.shape(xi), np.shape(a), np.shape(b))), b)
        return self._apply(self.step2, self._before_last(n, xi, a), b)

    def successor_and_end_at(self, n: int, xi, a, b) -> tuple[np.ndarray, np.ndarray]:
        """`(successor_at, tube_end_at)` of the states `(xi, a, b, n)` (1-d index arrays of one
        length), the tube point before the last gathered once."""
        if n == 1:
            return self._apply(self.step, xi, b), np.asarray(xi)
        y = xi if n == 2 else self._before_last(n, xi, a)
        return self._apply(self.step2, y, b), self._apply(self.step, y, b)

    def step_at(self, x, u) -> np.ndarray:
        """`F(x, u)` on broadcast index arrays, -1 in and -1 out."""
        return self._apply(self.step, x, u)

    def successor_one_at(self, n: int, xi, a, b, u) -> np.ndarray:
        """`F(x_N, u)`: the first sample of the successor with `N' = 1` under input `u`."""
        return self.step_at(self.tube_end_at(n, xi, a, b), u)

    def next_sample(self, n: int, xi, a, b, u, n_next: int) -> np.ndarray:
        """The successor's first sample for hold count `n_next` (DESIGN.md Sec. 4)."""
        if n_next == 1:
            return self.successor_one_at(n, xi, a, b, u)
        return np.broadcast_to(self.successor_at(n, xi, a, b),
                               np.broadcast_shapes(np.shape(xi), np.shape(a), np.shape(b), np.shape(u)))

    def _grid(self, xi=None):
        xi = np.arange(self.n_x) if xi is None else np.asarray(xi)
        return xi[:, None, None], np.arange(self.n_u)[None, :, None], np.arange(self.n_u)[None, None, :]

    def tube_end(self, n: int, xi=None) -> np.ndarray:
        """`x_N` for every `(a, b)` of the first samples `xi` (default all): shape (k, n_u, n_u)."""
        x, a, b = self._grid(xi)
        shape = (x.shape[0], self.n_u, self.n_u)
        if n <= 2:  # blocks of one or two samples do not depend on a
            return np.broadcast_to(self.tube_end_at(n, x, a[:, :1], b), shape)
        return self.tube_end_at(n, x, a, b)

    def successor(self, n: int, xi=None) -> np.ndarray:
        """`G` for every `(a, b)` of the first samples `xi` (default all): shape (k, n_u, n_u)."""
        x, a, b = self._grid(xi)
        shape = (x.shape[0], self.n_u, self.n_u)
        if n <= 2:
            return np.broadcast_to(self.successor_at(n, x, a[:, :1], b), shape)
        return self.successor_at(n, x, a, b)

    def valid(self, n: int, xi=None) -> np.ndarray:
        """Which `(xi, a, b)` are states for hold count `n` (every tube point in X)."""
        return self.tube_end(n, xi) >= 0

    def tube(self, n: int, i: int, xi=None) -> np.ndarray:
        """Tube point `x_i` (1-based) of the blocks of length `n`, broadcastable to (k, n_u, n_u)."""
        if i == n:
            return self.tube_end(n, xi)
        points = self.prefix[i - 1] if xi is None else self.prefix[i - 1][np.asarray(xi)]
        return points[:, :, None]

    # ---- counts, from per-point tables: O(n_x n_u (n_u + N)), nothing of size n_x n_u^2 --------

    def counts(self) -> tuple[int, int]:
        """Exact `(states, transitions)` over `N` in `[n_min..n_max]` (DESIGN.md Sec. 4).

        A state `s` and an input `u` have one successor per `N'`: `(G(s), b, u, N')` for
        `N' >= 2`, `(F(x_N, u), b, u, 1)` for `N' = 1` (a block of one sample is a state
        wherever its sample lies in X).
        """
        n_x, n_u = self.n_x, self.n_u
        inside = self.step >= 0
        row_valid = np.append(inside.sum(axis=1, dtype=np.int64), 0)  # valid u per x; -1 -> 0

        def per_block(table: np.ndarray, n: int) -> int:
            """Sum of `table[x_{N-1}]` over every `(xi, a)` of blocks of length n >= 2."""
            return int(table[self.prefix[n - 2]].sum(dtype=np.int64)) if n > 2 else \
                int(table[:-1].sum(dtype=np.int64)) * n_u

        # out_degree(x', a') = #(b', N' >= 2) making (x', a', b', N') a state
        degree = np.zeros((n_x + 1, n_u), dtype=np.int64)
        for n in self.holds:
            if n == 2:
                degree[:-1] += row_valid[:-1, None]
            elif n > 2:
                degree[:-1] += row_valid[self.prefix[n - 2]]
        one = 1 in self.holds  # successors with N' = 1: #u with F(x_N, u) in X, i.e. row_valid[x_N]
        b = np.arange(n_u)[None, :]
        states = transitions = 0
        for n in self.holds:
            if n == 1:
                states += n_x * n_u * n_u
                transitions += n_u * int(degree[self.step, b].sum(dtype=np.int64))
                transitions += n_u * n_u * int(row_valid[:-1].sum(dtype=np.int64))
                continue
            # a state (.., n) with x_{N-1} = x exists for each b with x_N = F(x, b) in X; its
            # successors: G = F2(x, b) of out-degree degree[G, b], and row_valid[x_N] with N' = 1
            out = degree[self.step2, b] + (row_valid[self.step] if one else 0)
            leaving = np.append(np.where(inside, out, 0).sum(axis=1, dtype=np.int64), 0)
            states += per_block(row_valid, n)
            transitions += per_block(leaving, n)
        return states, transitions


def estimate_bytes(problem: Problem, workers: int = 1) -> int:
    """Peak bytes of the model arrays: the tables, one whole tube-end array as a consumer builds
    it, and the flow's scratch memory of one chunk per worker on this machine.

    Parameters
    ----------
    problem : Problem
    workers : int
        Chunks integrated at once on this machine (`executor.check_options` gives it).

    Returns
    -------
    int
    """
    n_x, n_u, n_max = problem.grid_x.size, problem.grid_u.size, problem.n_max
    pairs = n_x * n_u
    flow_scratch = min(pairs, CHUNK_PAIRS) * problem.plant.n * 8 * 12 * max(1, workers)
    return 4 * pairs * (n_max + 2) + 2 * 8 * pairs * n_u + flow_scratch


class _FlowChunk:
    """`F` on a range `[start, stop)` of flat pair indices `x * n_u + u`: one vectorized RK4 call.

    Returns `(step, nonfinite, first)`: the int32 grid indices, how many pairs have a flow that is
    not finite, and the flat index of the first of them (-1 if none). Picklable when the plant
    is; the executors send it to their workers.
    """

    def __init__(self, problem: Problem):
        self.plant, self.tau, self.grid_x = problem.plant, problem.tau, problem.grid_x
        self.inputs = problem.grid_u.points(problem.grid_u.all_k())

    def __call__(self, bounds: tuple[int, int]) -> tuple[np.ndarray, int, int]:
        start, stop = bounds
        gx, n_u = self.grid_x, self.inputs.shape[0]
        pairs = np.arange(start, stop)
        nxt = self.plant.flow(self.tau, gx.points(gx.unflat(pairs // n_u)), self.inputs[pairs % n_u])
        bad = ~np.isfinite(nxt).all(axis=1)  # Plant.flow gives whole nan rows there
        first = int(start + np.argmax(bad)) if bad.any() else INVALID
        return gx.locate(nxt).astype(np.int32), int(bad.sum()), first


def flow_chunks(problem: Problem, chunk_pairs: int = CHUNK_PAIRS) -> list[tuple[int, int]]:
    """The flow pass's chunks: ranges of flat pair indices, whole rows of inputs each.

    They depend on the problem and `chunk_pairs` only, never on the executor, so every executor
    performs the very same numpy calls and the merged table is the serial one, bit for bit.

    Parameters
    ----------
    problem : Problem
    chunk_pairs : int
        Pairs per chunk, rounded down to whole rows of `n_u` inputs (at least one row).

    Returns
    -------
    list of (int, int)
        `[start, stop)` ranges of flat pair indices `x * n_u + u`, in order, covering all pairs.
    """
    n_u, total = problem.grid_u.size, problem.grid_x.size * problem.grid_u.size
    chunk = max(1, chunk_pairs // n_u) * n_u
    return [(start, min(start + chunk, total)) for start in range(0, total, chunk)]


def flow_table(problem: Problem, quiet: bool = True, executor: Executor | None = None,
               chunk_pairs: int = CHUNK_PAIRS) -> np.ndarray:
    """`F(x, u)` for every grid point and input: one vectorized RK4 pass, in chunks.

    Parameters
    ----------
    problem : Problem
    quiet : bool
        No progress bar.
    executor : Executor, optional
        Who integrates the chunks (default: this process, serially). Every executor gives the
        same table.
    chunk_pairs : int
        Grid point x input pairs per chunk (rounded down to whole rows of inputs, at least one).

    Returns
    -------
    ndarray (n_x, n_u) int32
        Flat grid index of `[phi(tau, x, u)]`, -1 where it is outside X or the flow is not finite.

    Warns
    -----
    FlowWarning
        Once, when the flow is not finite from some pairs: how many, of how many, and one of them.
    """
    gx, gu = problem.grid_x, problem.grid_u
    n_x, n_u = gx.size, gu.size
    chunks = flow_chunks(problem, chunk_pairs)
    bar = progress(total=n_x * n_u, desc="flow", quiet=quiet, unit="pair")
    results = (executor or Executor.serial()).map(_FlowChunk(problem), chunks,
                                                   done=lambda i: bar.update(chunks[i][1] - chunks[i][0]))
    bar.close()
    step = np.empty(n_x * n_u, dtype=np.int32)
    for (start, stop), (part, _, _) in zip(chunks, results):
        step[start:stop] = part
    nonfinite = sum(r[1] for r in results)
    if nonfinite:
        first = min(r[2] for r in results if r[2] >= 0)
        _warn_nonfinite(problem, nonfinite, n_x * n_u, first)
    return step.reshape(n_x, n_u)


def _warn_nonfinite(problem: Problem, count: int, total: int, first: int) -> None:
    gx, gu, plant = problem.grid_x, problem.grid_u, problem.plant
    n_u = gu.size
    x = gx.points(gx.unflat(np.array([first // n_u])))[0]
    u = gu.points(gu.unflat(np.array([first % n_u])))[0]
    at = ", ".join(f"{name} = {v:.6g}" for name, v in zip(plant.state_names, x))
    under = ", ".join(f"{name} = {v:.6g}" for name, v in zip(plant.input_names, u))
    warnings.warn(FlowWarning(
        f"the vector field is not finite along the flow from {count:,} of {total:,} grid point x input "
        f"pairs (e.g. from {at} under {under}): those inputs are not admissible there (they count as "
        "leaving X)", count, total, x, u), stacklevel=3)


def compute_arrays(problem: Problem, quiet: bool = True, workers: int | None = None,
                   scheduler: str | None = None, dask_local: int | None = None) -> ConciseArrays:
    """Tubes and successors of every concise state, as arrays.

    The flow pass (one RK4 call per chunk of pairs, nearly all of the time) runs on the
    executor the options name (`ncsbdd.executor.from_options`); the tubes are gathers from the
    step table, done here. Every executor gives the same arrays, bit for bit.

    Parameters
    ----------
    problem : Problem
    quiet : bool
        No progress bars.
    workers : int, optional
        Integrate on this many processes of this machine (1: serially, the default).
    scheduler : str, optional
        Integrate on the Dask cluster of this scheduler, e.g. ``"tcp://host:8786"``
        (needs ``pip install 'ncsbdd[dask]'``).
    dask_local : int, optional
        Integrate on a local Dask cluster of this many worker processes, started and closed here.

    Returns
    -------
    ConciseArrays

    Raises
    ------
    ParameterError
        For more than one of `workers`, `scheduler`, `dask_local`, or a count below 1.
    ModelTooLargeError
        Before any work, when the arrays would not fit in memory.
    ExecutorError
        When Dask is not installed or the scheduler does not answer.

    Warns
    -----
    FlowWarning
        When the flow is not finite from some pairs (see `flow_table`).
    """
    local = check_options(workers, scheduler, dask_local)
    guard(estimate_bytes(problem, local), f"the concise model of {problem.name} "
          f"({problem.grid_x.size:,} grid points x {problem.grid_u.size:,} inputs^2 x N up to {problem.n_max})",
          "coarsen mu_x or mu_u, shrink the state domain, or decide it on the fly from x0 (ncsbdd synth --lazy)")
    with from_options(workers, scheduler, dask_local) as executor:
        t0 = time.perf_counter()
        step = flow_table(problem, quiet, executor)
        flow_seconds = time.perf_counter() - t0
    return tubes_from_step(problem, step, flow_seconds, t0, quiet)


def tubes_from_step(problem: Problem, step: np.ndarray, flow_seconds: float, t0: float | None = None,
                    quiet: bool = True) -> ConciseArrays:
    """The factored model from the step table `F` alone: `F2` and the prefixes."""
    t_start = time.perf_counter() if t0 is None else t0
    n_x, n_u, n_max = step.shape[0], step.shape[1], problem.n_max
    u = np.arange(n_u)[None, :]
    step2 = ConciseArrays._apply(step, step, u)
    prefix = [np.broadcast_to(np.arange(n_x, dtype=np.int32)[:, None], (n_x, n_u))]
    for _ in progress(range(max(0, n_max - 2)), desc="tubes", quiet=quiet):
        prefix.append(ConciseArrays._apply(step, prefix[-1], u))
    return ConciseArrays(problem.grid_x, problem.grid_u, problem.holds, step, step2, prefix,
                         flow_seconds, time.perf_counter() - t_start)
