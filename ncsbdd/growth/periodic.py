"""Periodic state coordinates of the growth-bound model (DESIGN.md Sec. 4c): the successor cells
of a box along such a coordinate, a union of at most two disjoint intervals of cells.

Two rules (`plant.periodic_axes`), both sound because `x` and `x + k P` are one physical state
(the closed loop tracks the representative that lies in the claimed cells, `representative`):

- *wrap* (``periodic theta = P``; the cells tile exactly one period): the cells a box meets,
  counted on the integers, taken modulo the cell count `n`; `n` of them or more: every cell.
- *fold* (``periodic theta = P fold [a, a + P]``, SCOTS's vehicle_recurrence and khepera): a box
  `[left, right]` that lies in the grid's cells is kept as is (even past `a + P`; touching an
  edge counts as inside, SCOTS's `>=`); one that covers them all (edge to edge) has no
  successors (the pair is not admissible); otherwise, with `idx` the
  cell of a value: `right > a + P` gives `idx(left)..idx(a + P)` and `idx(a)..idx(right - P)`,
  `left < a` gives `idx(a)..idx(right)` and `idx(left + P)..idx(a + P)` (both may hold; their
  union is what is claimed). Where one of those bounds leaves the grid (`idx(left) < 0` or
  `idx(right) >= n`: a box nearly as wide as the grid, never in SCOTS's examples, where its code
  casts a negative index to unsigned or names cells that do not exist) the pair is not
  admissible either.

The intervals are made disjoint here (merged when they touch), so a successor set's cells are
counted once: the main box (`lo_off`, `hi_off`) holds the first interval, `GrowthArrays.wrap`
the second (empty where `lo > hi`), and a pair's successor boxes are the products of each
periodic coordinate's intervals with the other coordinates' one interval.
"""

from __future__ import annotations

import numpy as np

from ..plant import periodic_axes, refuse_periodic
from ..tolerance import MEET_TOL

__all__ = ["axes", "fold_axis", "apply_periodic"]

#: the corners of a pair that is not admissible (as a flow that is not finite: far off the grid)
BIG = np.iinfo(np.int32).max // 4


def axes(problem) -> tuple:
    """The plant's periodic coordinates on the problem's state grid (`plant.periodic_axes`)."""
    plant = problem.plant
    periodic = getattr(plant, "periodic", None)
    if not periodic:
        return ()
    return periodic_axes(periodic, plant.state_names, problem.grid_x)


def fold_axis(ax, k: np.ndarray, k_lo: int, mu: float, delta: np.ndarray, r: np.ndarray):
    """The successor cells along periodic coordinate `ax` of the boxes `delta +- r` about the
    grid points of 0-based cells `k` (arrays broadcast together; `r` the sensed radius).

    Returns
    -------
    lo, hi, lo2, hi2 : ndarray of int64
        0-based cells of the first interval and of the second (empty: `lo2 > hi2`), disjoint
        and not touching; `lo = hi = BIG` where `ok` is False.
    ok : ndarray of bool
        Whether the pair has successors (a finite flow; under the fold, not covering the grid).
    """
    k = np.asarray(k, dtype=np.int64)
    with np.errstate(invalid="ignore"):
        def meets(shift):  # the cells met by the box shifted by `shift`, as compute_growth_arrays
            lo = np.ceil((delta - r + shift) / mu - 0.5 - MEET_TOL)
            hi = np.floor((delta + r + shift) / mu + 0.5 + MEET_TOL)
            fine = np.isfinite(lo) & np.isfinite(hi)
            return k + np.where(fine, lo, 0).astype(np.int64), k + np.where(fine, hi, 0).astype(np.int64), fine
        lo, hi, finite = meets(0.0)
        n, P = ax.n, ax.period
        empty = np.zeros_like(lo), np.full_like(lo, -1)
        if ax.fold is None:  # the wrap: modulo n
            full = hi - lo + 1 >= n
            lo_m, hi_m = lo % n, hi % n
            split = ~full & (lo_m > hi_m)
            out = (np.where(full, 0, lo_m), np.where(full, n - 1, np.where(split, n - 1, hi_m)),
                   np.where(split, 0, empty[0]), np.where(split, hi_m, empty[1]))
            ok = finite
        else:
            a, b = ax.fold
            point = (k + k_lo) * mu
            left, right = point + delta - r, point + delta + r
            # SCOTS compares the box with the grid's edges inclusively: a box that touches an edge
            # lies within (its cells clipped to the grid), one from edge to edge covers it
            eps = MEET_TOL * mu
            within = (left >= ax.low - eps) & (right <= ax.high + eps)
            cover = (left <= ax.low + eps) & (right >= ax.high - eps)
            within &= ~cover
            lo_in, hi_in = np.maximum(lo, 0), np.minimum(hi, n - 1)
            up = (right > b) & (right - P <= ax.high)
            down = (left < a) & (left + P >= ax.low)
            cover |= ~within & ((up & (lo < 0)) | (down & (hi > n - 1)))  # SCOTS's bounds off the grid
            hi_p = meets(-P)[1]
            lo_p = meets(P)[0]
            s0, e0 = ax.first, ax.last
            l_hi = np.minimum(np.maximum(np.where(up, hi_p, -1), np.where(down, hi, -1)), n - 1)
            l_ok = (up | down) & (l_hi >= s0)
            h_lo = np.maximum(np.minimum(np.where(up, lo, BIG), np.where(down, lo_p, BIG)), 0)
            h_ok = (up | down) & (h_lo <= e0)
            merged = l_ok & h_ok & (h_lo <= l_hi + 1)
            two = l_ok & h_ok & ~merged
            f_lo = np.where(merged, np.minimum(s0, h_lo), np.where(l_ok, s0, h_lo))
            f_hi = np.where(merged, np.maximum(l_hi, e0), np.where(l_ok, l_hi, e0))
            out = (np.where(within, lo_in, f_lo), np.where(within, hi_in, f_hi),
                   np.where(within | ~two, empty[0], h_lo), np.where(within | ~two, empty[1], e0))
            ok = finite & ~cover & (within | l_ok | h_ok)
    lo1, hi1, lo2, hi2 = (np.broadcast_to(v, ok.shape) for v in out)
    return (np.where(ok, lo1, BIG), np.where(ok, hi1, BIG), np.where(ok, lo2, 0), np.where(ok, hi2, -1), ok)


def apply_periodic(arrays, problem) -> None:
    """Fold `arrays` (`GrowthArrays`, just computed or loaded) along the problem's periodic
    coordinates: the main box's corners on them, the second intervals in `arrays.wrap`, and a
    pair with no successors far off the grid on every coordinate (not admissible)."""
    found = axes(problem)
    if not found:
        return
    if not arrays.ideal:
        refuse_periodic(problem, "growth-bound model (NCS network)")
    gx = problem.grid_x
    z = problem.plant.measurement_error
    n_r = arrays.lo_off.shape[0]
    read = ~np.asarray(arrays.free, dtype=bool)
    sub = tuple(int(s) for s in np.asarray(gx.shape)[read]) or (1,)
    r_k = np.stack(np.unravel_index(np.arange(n_r), sub), axis=-1) if read.any() else np.zeros((n_r, 0), np.int64)
    col = {d: i for i, d in enumerate(np.flatnonzero(read))}
    wrap = {}
    for ax in found:
        d = ax.d
        k = r_k[:, col[d]][:, None, None]  # periodic coordinates are read (`free_coordinates`)
        r = (arrays.radius[None, :, 1:, d] + z[d])
        lo, hi, lo2, hi2, ok = fold_axis(ax, k, int(gx.k_lo[d]), float(gx.mu[d]), arrays.delta[..., d], r)
        bad = ~ok
        arrays.lo_off[..., d] = np.where(ok, lo - k, BIG)
        arrays.hi_off[..., d] = np.where(ok, hi - k, BIG)
        if bad.any():  # not admissible: off the grid on every coordinate
            arrays.lo_off[bad] = BIG
            arrays.hi_off[bad] = BIG
        wrap[d] = (np.where(ok, lo2 - k, 0).astype(np.int32), np.where(ok, hi2 - k, -1).astype(np.int32))
    for d, (lo2, hi2) in wrap.items():  # a pair made inadmissible on one axis has no second box on any
        bad = arrays.lo_off[..., d] >= BIG
        lo2[bad], hi2[bad] = 0, -1
    arrays.wrap = wrap
