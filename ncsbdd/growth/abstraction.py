"""The growth-bound model (DESIGN.md Sec. 4b) as arrays: tube boxes and successor cell boxes.

A cell is the box `xi +- mu_x / 2` of a grid point. Under a fixed input `v` a box `(c, r)`
steps to `(phi(c, v), beta(r, v) + e(v))`, `beta` the growth bound (with the disturbance `w`:
`r' = L r + w`) and `e` the flow's own error bound (`bound.py`). From the cell of `xi` this
gives the boxes `B_1 = cell(xi)` widened by the measurement error `z` (DESIGN.md Sec. 4c: the
true state of a sensed cell), `B_{j+1}` = step of `B_j`; the cells `[lo, hi]` (integer corners,
half-open cells `[k - 1/2, k + 1/2) mu`, as the quantizer) that a sensed successor may fall in
are those met by `B_{j+1}` widened by `z` again (SCOTS's `compute_gb` does both).

- Ideal network: the state is `xi`, the successors of `(xi, u)` the cells of `B_2` under `u`.
- NCS: the state is `(xi, b)`; for a hold count `N` the tube is `B_1..B_N` under `b` and the
  successors `(xi', u)`, `xi'` a cell of `B_{N+1}`.

Nothing is listed: a successor set is the box `[lo, hi]`. The arrays are *factored*: the
vector field may ignore some coordinates (a vehicle's position), and the flow is then a
translation in them. The boxes are computed once per point of the grid of the coordinates
that are read (`n_r` points, all of X when every coordinate is read) and per input, and
shifted to every cell: `lo(xi, v, j) = k(xi) + lo_off[r(xi), v, j]`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..tolerance import MEET_TOL
from ..errors import ParameterError
from ..grid import Grid
from ..memory import guard
from ..plant import refuse_periodic
from ..progress import progress
from .affine import affine_deltas, affine_flow, read_axes, read_points
from .bound import flow_error, growth_matrix, radii
from .periodic import apply_periodic

__all__ = ["GrowthArrays", "compute_growth_arrays", "free_coordinates", "box_table", "growth_parameters",
           "estimate_bytes"]

#: (read-grid point, input) pairs integrated per numpy call: half the concise pass's chunk, as
#: each pair also carries its radii over every step of the tube ((pairs, steps, n) arrays)
CHUNK_PAIRS = 1 << 17
#: read points from which the integer corners are rounded a column (input, step, coordinate)
#: at a time, in place (fewer passes and no fresh temporaries per block; below, by blocks)
COLUMN_ROWS = 1 << 14
#: points per input on which the flow error is estimated by step doubling: three flows of 2048
#: points per input, small beside the flow pass of any grid of 10^5 cells, and spread evenly over
#: the read grid (tests/test_flow_error.py checks the estimate off the sample)
ERROR_SAMPLES = 2048


def free_coordinates(plant) -> np.ndarray:
    """States no `der` expression reads: the flow is a translation in them (all False for a
    callable plant). A periodic coordinate is never free: its fold depends on where the box is."""
    if plant.exprs is None:
        return np.zeros(plant.n, dtype=bool)
    read = set().union(*(e.names() for e in plant.exprs)) | set(getattr(plant, "periodic", None) or ())
    return np.array([name not in read for name in plant.state_names])


@dataclass
class GrowthArrays:
    """Boxes of the growth-bound model, factored over the read coordinates.

    The per-cell arrays (`r_index`, `k_cells`) are made on first use and cached: the BDD
    game never reads them, so a model solved on BDDs holds nothing per cell.

    Attributes
    ----------
    grid_x, grid_u : Grid
    n_min, n_max : int
        Hold counts (1, 1 for the ideal network).
    ideal : bool
    steps : int
        Boxes stepped from each cell: `B_2..B_{steps + 1}` (`n_max`; 1 when ideal).
    free : ndarray (n,) bool
        Coordinates the flow translates.
    delta : ndarray (n_r, n_u, steps, n)
        Centre of `B_{j+2}` minus the grid point (nan where the flow is not finite).
    radius : ndarray (n_u, steps + 1, n)
        Radius of `B_{j+1}` (`radius[:, 0] = mu_x / 2 + z`).
    lo_off, hi_off : ndarray (n_r, n_u, steps, n) int32
        Cell-index corners of `B_{j+2}` widened by `z` relative to the cell's own index (the
        successors, and the tube's test of lying in the cells: sound, and exact when `z = 0`).
        Along a periodic coordinate (`growth/periodic.py`) the first of its intervals.
    wrap : dict of int to (ndarray, ndarray)
        Per periodic coordinate `d`, the second interval of cells `(lo2, hi2)` (n_r, n_u, steps)
        int32 relative to the cell (none where `lo2 > hi2`): the successors of a pair are the
        boxes that take, on each periodic coordinate, one of its intervals (`boxes`).
    """

    grid_x: Grid
    grid_u: Grid
    n_min: int
    n_max: int
    ideal: bool
    steps: int
    free: np.ndarray
    delta: np.ndarray
    radius: np.ndarray
    lo_off: np.ndarray
    hi_off: np.ndarray
    flow_seconds: float
    seconds: float
    wrap: dict = field(default_factory=dict)

    @property
    def n_x(self) -> int:
        return self.grid_x.size

    @property
    def n_u(self) -> int:
        return self.grid_u.size

    @property
    def n_states(self) -> int:
        """`|[X]|` (ideal) or `|[X]| |[U]|` states `(xi, b)`."""
        return self.n_x if self.ideal else self.n_x * self.n_u

    @property
    def n_range(self) -> range:
        return range(self.n_min, self.n_max + 1)

    @property
    def r_index(self) -> np.ndarray:
        """Read-grid point (n_x,) int32 of each cell, cached (`read_index`)."""
        r = self.__dict__.get("_r_index")
        if r is None:
            r = self.__dict__["_r_index"] = read_index(self.grid_x, self.free)
        return r

    @property
    def k_cells(self) -> np.ndarray:
        """Grid-index coordinates (n_x, n) int32 of every cell (0-based per dimension), cached."""
        k = self.__dict__.get("_k_cells")
        if k is None:  # C order, one broadcast per axis: no (n_x, n) int64 on the way
            shape = tuple(int(s) for s in self.grid_x.shape)
            k = np.empty(shape + (len(shape),), dtype=np.int32)
            for d, size in enumerate(shape):
                view = [1] * len(shape)
                view[d] = size
                k[..., d] = np.arange(size, dtype=np.int32).reshape(view)
            k = self.__dict__["_k_cells"] = k.reshape(self.n_x, len(shape))
        return k

    def cell_k(self, xi) -> np.ndarray:
        """Grid-index coordinates (0-based per dimension) of cells `xi`."""
        return self.k_cells[np.asarray(xi)]

    def box(self, j: int, xi, v) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Corners `(lo, hi)` (..., n) of the cells met by `B_{j+1}` of cells `xi` under `v`,
        and whether that box lies inside the union of the grid's cells; `j >= 1`."""
        xi, v = np.broadcast_arrays(np.asarray(xi), np.asarray(v))
        k = self.cell_k(xi)
        r = self.r_index[xi]
        lo = k + self.lo_off[r, v, j - 1]
        hi = k + self.hi_off[r, v, j - 1]
        # a flow that is not finite has corners far outside (`compute_growth_arrays`)
        inside = np.all((lo >= 0) & (hi < np.asarray(self.grid_x.shape)), axis=-1)
        return lo, hi, inside

    def boxes(self, j: int = 0, wide: bool = True) -> list[tuple[np.ndarray, np.ndarray, np.ndarray | None]]:
        """The successor boxes `(lo, hi, present)` of every pair, step `j` (0-based: `B_{j+2}`),
        (n_r, n_u, n) corners relative to the cell (int64 when `wide`, else the main box's int32
        views): the main box (`present` None: every pair's), then one per choice of second
        intervals on the periodic coordinates (`present` (n_r, n_u) bool). Disjoint: their
        volumes add up to the pair's cells."""
        lo, hi = self.lo_off[:, :, j], self.hi_off[:, :, j]
        if wide:
            lo, hi = lo.astype(np.int64), hi.astype(np.int64)
        out = [(lo, hi, None)]
        for d, (lo2, hi2) in self.wrap.items():
            more = []
            for b_lo, b_hi, b_ok in out:
                has = lo2[:, :, j] <= hi2[:, :, j]
                c_lo, c_hi = b_lo.copy(), b_hi.copy()
                c_lo[..., d], c_hi[..., d] = lo2[:, :, j], hi2[:, :, j]
                more.append((c_lo, c_hi, has if b_ok is None else b_ok & has))
            out += more
        return out

    def centres(self, j: int, xi, v) -> np.ndarray:
        """Centres (..., n) of `B_j` (1-based; `B_1` is the cell) of cells `xi` under `v`."""
        xi, v = np.broadcast_arrays(np.asarray(xi), np.asarray(v))
        point = self.grid_x.points(self.grid_x.unflat(xi))
        if j == 1:
            return point
        return point + self.delta[self.r_index[xi], v, j - 2]

    def counts(self) -> tuple[int, int]:
        """Exact `(states, transitions)`: every state, and per state, hold count, input and
        successor cell one transition, where the tube and the successor box stay inside.

        Counted on the factored arrays, not cell by cell: for a read-grid point `r`, an input
        and a step, the box lies in the grid for the cells whose index `k_d` lies in an interval
        per dimension; a read coordinate is fixed by `r`, a free one ranges over its axis, so
        the cells that qualify are a product of per-dimension counts.
        """
        if self.ideal and not getattr(self, "wrap", None):  # one box per pair: no (n_r, n_u, n) copies
            return self.n_states, _ideal_transitions(self)
        shape = np.asarray(self.grid_x.shape, dtype=np.int64)
        lo, hi = self.lo_off.astype(np.int64), self.hi_off.astype(np.int64)  # (n_r, n_u, steps, n)
        k_min = np.maximum.accumulate(np.maximum(-lo, 0), axis=2)  # the tube so far inside: every step
        k_max = np.minimum.accumulate(np.minimum(shape - 1 - hi, shape - 1), axis=2)
        k_read = np.zeros((self.lo_off.shape[0], shape.size), dtype=np.int64)
        k_read[self.r_index] = self.k_cells  # the read coordinates of each read-grid point
        k = k_read[:, None, None, :]
        per_dim = np.where(self.free, np.maximum(k_max - k_min + 1, 0), (k >= k_min) & (k <= k_max))
        cells = np.prod(per_dim, axis=-1)  # (n_r, n_u, steps): cells whose boxes B_2..B_{j+2} lie inside
        span = hi - lo + 1
        for d, (lo2, hi2) in self.wrap.items():  # a periodic coordinate's second interval
            span[..., d] += np.maximum(hi2.astype(np.int64) - lo2 + 1, 0)
        volume = np.prod(span, axis=-1)
        if self.ideal:
            return self.n_states, int(np.sum(cells[:, :, 0] * volume[:, :, 0]))
        per_n = np.sum(cells * volume, axis=(0, 1))  # per step j: hold count n = j + 1
        return self.n_states, int(self.n_u * per_n[self.n_min - 1:self.n_max].sum())


def _affine_boxes(affine, axes: list, sub: tuple, steps: int, r_sensed: np.ndarray, mu: np.ndarray):
    """`(delta, lo_off, hi_off, rounding seconds)` of a field affine in the state
    (`affine.affine_deltas`), by blocks of the read grid's first axis, each block's corners
    rounded while it is in cache (`_round_columns`: the same floats as `compute_growth_arrays`'
    other paths)."""
    n_u, n = affine[1].shape
    per = int(np.prod(sub[1:]))
    delta = np.empty((sub[0] * per, n_u, steps, n))
    lo_off, hi_off = np.empty(delta.shape, dtype=np.int32), np.empty(delta.shape, dtype=np.int32)
    r_step = r_sensed[None, :, 1:, :]
    rows = max(1, CHUNK_PAIRS // 2 // per)
    rounding = 0.0
    for r0 in range(0, sub[0], rows):
        r1 = min(r0 + rows, sub[0])
        part = [x[r0:r1] if np.ndim(x) and x.shape[0] > 1 else x for x in axes]  # the first read axis, cut
        block = slice(r0 * per, r1 * per)
        affine_deltas(*affine, part, (r1 - r0,) + sub[1:], steps, out=delta[block])
        t0 = time.perf_counter()
        if per * (r1 - r0) >= COLUMN_ROWS // 4:
            _round_columns(delta[block], r_step, mu, lo_off[block], hi_off[block])
        else:
            _round_blocks(delta[block], r_step, mu, lo_off[block], hi_off[block])
        rounding += time.perf_counter() - t0
    return delta, lo_off, hi_off, rounding


def _round_blocks(delta, r_step, mu, lo_off, hi_off) -> None:
    """`compute_growth_arrays`' integer corners by blocks of read points (the same floats as its
    column loop), for a read grid of few points and many inputs."""
    big = np.iinfo(np.int32).max // 4
    rows = max(1, CHUNK_PAIRS // delta.shape[1])
    for first in range(0, delta.shape[0], rows):  # float temporaries of a block only
        block = slice(first, first + rows)
        with np.errstate(invalid="ignore"):
            lo = np.ceil((delta[block] - r_step) / mu - 0.5 - MEET_TOL)
            hi = np.floor((delta[block] + r_step) / mu + 0.5 + MEET_TOL)
        bad = ~np.isfinite(lo) | ~np.isfinite(hi)
        lo_off[block] = np.where(bad, big, np.clip(lo, -big, big))
        hi_off[block] = np.where(bad, big, np.clip(hi, -big, big))


def _round_columns(delta, r_step, mu, lo_off, hi_off) -> None:
    """`_round_blocks` a column (input, step, coordinate) at a time, in place: the same floats,
    fewer passes, and two temporaries in all (a grid of 10^5 and more read points)."""
    big = np.iinfo(np.int32).max // 4
    lo, hi = np.empty(delta.shape[0]), np.empty(delta.shape[0])
    for v, j, d in np.ndindex(*delta.shape[1:]):
        col, r = delta[:, v, j, d], r_step[0, v, j, d]
        with np.errstate(invalid="ignore"):  # ceil((delta - r) / mu - 0.5 - tol), floor(... + ...)
            np.subtract(col, r, out=lo)
            lo /= mu[d]
            lo -= 0.5
            lo -= MEET_TOL
            np.ceil(lo, out=lo)
            np.add(col, r, out=hi)
            hi /= mu[d]
            hi += 0.5
            hi += MEET_TOL
            np.floor(hi, out=hi)
        bad = ~(np.isfinite(lo) & np.isfinite(hi))
        np.clip(lo, -big, big, out=lo)
        np.clip(hi, -big, big, out=hi)
        if bad.any():
            lo[bad] = hi[bad] = big
        lo_off[:, v, j, d] = lo
        hi_off[:, v, j, d] = hi


def _ideal_transitions(a: GrowthArrays) -> int:
    """`GrowthArrays.counts`' transitions on the ideal network (one step, one box per pair), input
    by input on views shaped as the read grid, by blocks of its first axis (small temporaries):
    per read coordinate whether the box lies in the grid, per free one the cells whose box does,
    times the box's volume."""
    shape = tuple(int(s) for s in a.grid_x.shape)
    read = ~np.asarray(a.free, dtype=bool)
    sub = tuple(s for s, r in zip(shape, read) if r) or (1,)
    rows = max(1, (1 << 16) // max(1, int(np.prod(sub[1:]))))
    total = 0
    for u in range(a.n_u):
        for first in range(0, sub[0], rows):
            block = slice(first, min(first + rows, sub[0]))
            part = (block.stop - block.start,) + sub[1:]
            cells = np.ones(part, dtype=np.int64)
            volume = np.ones(part, dtype=np.int64)
            at = 0
            for d, size in enumerate(shape):
                lo = a.lo_off[:, u, 0, d].reshape(sub)[block]  # int32
                hi = a.hi_off[:, u, 0, d].reshape(sub)[block]
                if read[d]:
                    view = [1] * len(sub)
                    view[at] = size
                    k = np.arange(size, dtype=np.int32).reshape(view)
                    k = k[block] if at == 0 else k
                    cells *= (k + lo >= 0) & (k <= size - 1 - hi)
                    at += 1
                else:  # k in [max(-lo, 0), min(size - 1 - hi, size - 1)]
                    top = np.minimum(size - 1 - hi.astype(np.int64), size - 1)
                    cells *= np.maximum(top - np.maximum(-lo.astype(np.int64), 0) + 1, 0)
                volume *= (hi - lo).astype(np.int64) + 1
            total += int(np.sum(np.where(cells > 0, cells * volume, 0)))
    return total


def estimate_bytes(problem, steps: int, n_r: int) -> int:
    """Peak bytes of the factored arrays and the flow scratch."""
    n, n_u = problem.plant.n, problem.grid_u.size
    return n_r * n_u * steps * n * (8 + 4 + 4) + min(n_r * n_u, CHUNK_PAIRS) * n * 8 * 16


def _read_grid(problem, free: np.ndarray) -> np.ndarray:
    """Points of the grid of the read coordinates (free ones at 0), in C order."""
    gx = problem.grid_x
    shape = np.array(gx.shape)
    read = ~free
    sub = tuple(int(s) for s in shape[read]) or (1,)
    idx = np.arange(int(np.prod(sub)))
    k_sub = np.stack(np.unravel_index(idx, sub), axis=-1) if read.any() else np.zeros((1, 0), np.int64)
    points = np.zeros((idx.size, gx.dim))
    points[:, read] = (k_sub + gx.k_lo[read]) * gx.mu[read]
    return points


def read_index(grid_x: Grid, free: np.ndarray) -> np.ndarray:
    """Each cell's row (n_x,) int32 in the read grid of `_read_grid`: a sum of per-axis terms
    broadcast over the grid's shape (no (n_x, n) array on the way)."""
    shape = tuple(int(s) for s in grid_x.shape)
    read = [d for d in range(len(shape)) if not free[d]]
    stride, r = 1, np.zeros((1,) * len(shape), dtype=np.int32)
    for d in reversed(read):  # C order over the read coordinates
        axis = [1] * len(shape)
        axis[d] = shape[d]
        r = r + (np.arange(shape[d], dtype=np.int32) * stride).reshape(axis)
        stride *= shape[d]
    return np.broadcast_to(r, shape).ravel()


def box_table(problem, points: np.ndarray, v: np.ndarray, steps: int, L: np.ndarray | None = None,
              error: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Centre offsets (K, steps, n) and radii (K, steps + 1, n) of the boxes stepped from the cells
    of `points` (K, n) under the inputs of flat indices `v` (K,).

    `L` (n_u, n, n) and `error` (n_u, n) default to the plant's growth bound and flow error.
    """
    plant, gu, tau = problem.plant, problem.grid_u, problem.tau
    u_pts = gu.points(gu.all_k())
    L = growth_matrix(plant, u_pts) if L is None else L
    error = _flow_errors(problem, points, u_pts) if error is None else error
    r = np.empty((gu.size, steps + 1, plant.n))
    r[:, 0] = 0.5 * problem.grid_x.mu + plant.measurement_error
    for j in range(steps):
        r[:, j + 1] = radii(L, r[:, j], tau, plant.substeps, plant.disturbance) + error
    c = np.array(points, dtype=float)
    delta = np.empty((c.shape[0], steps, plant.n))
    # a field affine in the state: one RK4 map per input (the adaptive integrator is its own)
    affine = affine_flow(plant, tau, u_pts) if plant.integrator[0] == "rk4" else None
    for j in range(steps):
        c = plant.flow(tau, c, u_pts[v]) if affine is None else \
            np.einsum("kij,kj->ki", affine[0][v], c) + affine[1][v]
        delta[:, j] = c - points
    return delta, r[v]


def _flow_errors(problem, points: np.ndarray, u_pts: np.ndarray) -> np.ndarray:
    """Per input, the largest flow error estimate over a fixed sample of `points` (every one when few)."""
    take = np.linspace(0, points.shape[0] - 1, min(points.shape[0], ERROR_SAMPLES)).astype(np.int64)
    x = np.repeat(points[take], u_pts.shape[0], axis=0)
    u = np.tile(u_pts, (take.size, 1))
    err = flow_error(problem.plant, problem.tau, x, u).reshape(take.size, u_pts.shape[0], -1)
    return err.max(axis=0)


def growth_parameters(problem, points: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """`L(u)` (n_u, n, n) and the flow error estimate (n_u, n) at every input grid point, as the
    model uses them (the error sampled on the read grid's points)."""
    if points is None:
        points = _read_grid(problem, free_coordinates(problem.plant))
    u_pts = problem.grid_u.points(problem.grid_u.all_k())
    return growth_matrix(problem.plant, u_pts), _flow_errors(problem, points, u_pts)


def compute_growth_arrays(problem, quiet: bool = True) -> GrowthArrays:
    """Tube boxes and successor cell boxes of every cell and input, factored (see the module).

    Raises
    ------
    ModelTooLargeError
        Before any work, when the arrays would not fit in memory.
    ParameterError
        When the plant has no usable growth bound.
    """
    t0 = time.perf_counter()
    plant, gx, gu = problem.plant, problem.grid_x, problem.grid_u
    ideal = bool(getattr(problem.network, "ideal", False))
    if not ideal:
        refuse_periodic(problem, "growth-bound model (NCS network)")
    steps = 1 if ideal else problem.n_max
    free = free_coordinates(plant)
    n_u = gu.size
    affine = affine_flow(plant, problem.tau, gu.points(gu.all_k())) if plant.integrator[0] == "rk4" else None
    if affine is None:
        points = _read_grid(problem, free)
        n_r = points.shape[0]
    else:  # one RK4 map per input: from the read grid's axes, not its (n_r, n) points
        axes, sub = read_axes(gx, free)
        n_r = int(np.prod(sub))
    guard(estimate_bytes(problem, steps, n_r), f"the growth-bound model of {problem.name} ({n_r:,} "
          f"read-grid points x {n_u:,} inputs x {steps} steps)", "coarsen mu_x or mu_u, or shrink X")
    if affine is not None:  # the same floats as the loop below (`affine.affine_deltas`)
        sample = read_points(gx, free, np.linspace(0, n_r - 1, min(n_r, ERROR_SAMPLES)).astype(np.int64))
        L, error = growth_parameters(problem, sample)  # the flow error on the loop's own sample
        radius = box_table(problem, np.repeat(sample[:1], n_u, axis=0), np.arange(n_u), steps, L, error)[1]
        delta, lo_off, hi_off, rounding = _affine_boxes(affine, axes, sub, steps, radius + plant.measurement_error,
                                                        gx.mu)
    else:
        L, error = growth_parameters(problem, points)
        delta = np.empty((n_r, n_u, steps, plant.n))
        radius = np.empty((n_u, steps + 1, plant.n))
        pairs = n_r * n_u
        chunk = max(1, CHUNK_PAIRS // n_u) * n_u
        bar = progress(total=pairs, desc="growth boxes", quiet=quiet, unit="pair")
        for start in range(0, pairs, chunk):
            idx = np.arange(start, min(start + chunk, pairs))
            d, rad = box_table(problem, points[idx // n_u], idx % n_u, steps, L, error)
            delta.reshape(pairs, steps, plant.n)[idx[0]:idx[-1] + 1] = d  # a chunk is a run of pairs
            radius[idx[:n_u] % n_u] = rad[:n_u]  # a radius depends on the input only
            bar.update(idx.size)
        bar.close()
    flow_seconds = time.perf_counter() - t0 - (0.0 if affine is None else rounding)  # the boxes' centres
    mu = gx.mu
    r_step = radius[None, :, 1:, :] + plant.measurement_error  # the sensed successor
    if affine is None:  # (the affine boxes are rounded with their flow)
        lo_off, hi_off = np.empty(delta.shape, dtype=np.int32), np.empty(delta.shape, dtype=np.int32)
        if n_r < COLUMN_ROWS:  # few read points: by blocks of them, whole arrays per numpy call
            _round_blocks(delta, r_step, mu, lo_off, hi_off)
        else:
            _round_columns(delta, r_step, mu, lo_off, hi_off)
    if not np.all(np.isfinite(radius)):
        raise ParameterError("growth bound", "radius", "beta(r, u) is not finite")
    arrays = GrowthArrays(gx, gu, 1 if ideal else problem.n_min, 1 if ideal else problem.n_max, ideal,
                          steps, free, delta, radius, lo_off, hi_off, flow_seconds, 0.0)
    apply_periodic(arrays, problem)  # the boxes along periodic coordinates: wrapped or folded
    arrays.seconds = time.perf_counter() - t0
    return arrays
