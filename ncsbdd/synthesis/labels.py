"""Spec labels, the state domain and `X0` as interval predicates over the grid's bit vectors.

A grid point is `k * mu` per coordinate, and every label of DESIGN.md Sec. 5 is a product of
per-coordinate conditions: a box `lo - 1e-9 <= x <= hi + 1e-9` (minus its closed avoid boxes),
a point label `|x - q| <= theta_s + 1e-9` on its coordinates. So each is decided on the grid's
axes alone (a few thousand numbers, the very float products `Grid.points` forms), and becomes
an integer interval per coordinate: a `Manager.box` of O(bits) nodes, never a list of cells.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..bdd import BDD, BitVector, Manager
from ..errors import SpecError
from ..grid import Grid
from ..spec.labels import TOLERANCE

__all__ = ["axis_points", "label_bdd", "domain_bdd", "initial_bdd", "label_columns"]


def axis_points(grid: Grid, d: int) -> np.ndarray:
    """Coordinate `d` of the grid points along axis `d`, index `j` for `k = k_lo + j`."""
    k = np.arange(grid.shape[d], dtype=np.int64) + grid.k_lo[d]
    return k.astype(float) * grid.mu[d]


def label_columns(problem, automaton) -> list[int]:
    """The plant coordinates the automaton's labels are over (a `SpecError` for unknown ones)."""
    names = problem.plant.state_names
    unknown = [c for c in automaton.coords if c not in names]
    if unknown:
        raise SpecError(f"spec {automaton.name!r} is over {', '.join(unknown)}, "
                        f"not a state of the plant ({', '.join(names)})")
    return [names.index(c) for c in automaton.coords]


def _axis_box(mgr: Manager, x: Sequence[BitVector], grid: Grid, cols: Sequence[int], lo, hi) -> BDD:
    """Grid points with `lo - tol <= x[cols] <= hi + tol` (a closed box on some coordinates)."""
    u = mgr.true
    for c, a, b in zip(cols, lo, hi):
        pts = axis_points(grid, c)
        u &= mgr.runs(x[c], (pts >= a - TOLERANCE) & (pts <= b + TOLERANCE))
    return u


def label_bdd(mgr: Manager, x: Sequence[BitVector], grid: Grid, cols: Sequence[int], label,
              theta_s: float) -> BDD:
    """The grid points satisfying `label` (a `PointLabel` within `theta_s`, or a `BoxLabel`)."""
    if label.is_point:
        u = mgr.true
        for c, q in zip(cols, label.point):  # |x - q| <= theta_s + tol, as PointLabel.contains
            pts = axis_points(grid, c)
            u &= mgr.runs(x[c], np.abs(pts - q) <= theta_s + TOLERANCE)
        return u
    u = _axis_box(mgr, x, grid, cols, label.lo, label.hi)
    for a_lo, a_hi in label.avoid:
        u &= ~_axis_box(mgr, x, grid, cols, a_lo, a_hi)
    return u


def domain_bdd(mgr: Manager, x: Sequence[BitVector], grid: Grid) -> BDD:
    """The grid's points: every coordinate's code a valid index."""
    return mgr.box(x, [0] * grid.dim, [s - 1 for s in grid.shape])


def initial_bdd(mgr: Manager, x: Sequence[BitVector], problem) -> BDD:
    """`[X0]_mu_x` (all of the grid when the problem gives no `X0`)."""
    grid, box = problem.grid_x, problem.initial_states
    u = domain_bdd(mgr, x, grid)
    if box is None:
        return u
    for d in range(grid.dim):  # Box.contains, per axis: lower bound closed, upper as given
        pts = axis_points(grid, d)
        upper = pts <= box.hi[d] if box.closed[d] else pts < box.hi[d]
        u &= mgr.runs(x[d], (pts >= box.lo[d]) & upper)
    return u
