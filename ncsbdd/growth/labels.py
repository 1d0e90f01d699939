"""Which boxes lie inside a spec label (DESIGN.md Sec. 4b-4c), for both growth-bound games.

A box `(c, r)` (the tube box of a cell, on the spec's coordinates) is *inside* a label when

- point label `q`: every point of the box lies within `theta_s` of `q`;
- box label: the box lies inside `[lo, hi]`, meets no avoid box (all closed, with the labels'
  tolerance), and its where conditions `g >= 0` hold on the whole box: the lower bound of `g`
  over the box by interval arithmetic (`ncsbdd.stability.interval`), never sampling, so the
  test is sound; or, for ``where_at = "centre"`` (SCOTS's convention: its conditions carry
  their own margins), `g` at the box's centre.
"""

from __future__ import annotations

import numpy as np

from ..spec.labels import TOLERANCE
from ..stability.interval import interval_eval

__all__ = ["inside_label", "cells_inside", "where_holds"]


def where_holds(label, c: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Boxes `(c, r)` (..., d) on whose whole (``where_at = "box"``) or centre (``"centre"``)
    every where condition of the box label holds; all True without conditions."""
    c, r = np.broadcast_arrays(np.asarray(c, dtype=float), np.asarray(r, dtype=float))
    ok = np.ones(c.shape[:-1], dtype=bool)
    if not getattr(label, "where", ()):
        return ok
    names = label.names
    for g in label.where:
        if label.where_at == "centre":
            with np.errstate(all="ignore"):
                value = g.evaluate({n: c[..., i] for i, n in enumerate(names)})
            low = np.broadcast_to(value, ok.shape)
        else:
            low, _ = interval_eval(g, {n: (c[..., i] - r[..., i], c[..., i] + r[..., i])
                                       for i, n in enumerate(names)})
        ok &= np.nan_to_num(low, nan=-np.inf) >= -TOLERANCE
    return ok


def _bounds(label, theta_s: float):
    """`(lo, hi, avoid)` a box must lie within (and meet none of): a point label's `theta_s`
    box, or the box label's own."""
    if label.is_point:
        p = np.asarray(label.point, dtype=float)
        return p - theta_s, p + theta_s, ()
    return np.asarray(label.lo, dtype=float), np.asarray(label.hi, dtype=float), label.avoid


def inside_label(label, c: np.ndarray, r: np.ndarray, theta_s: float) -> np.ndarray:
    """Boxes `(c, r)` (..., d) inside `label` (the module's rule)."""
    c, r = np.broadcast_arrays(np.asarray(c, dtype=float), np.asarray(r, dtype=float))
    lo, hi, avoid = _bounds(label, theta_s)
    ok = np.all((c - r >= lo - TOLERANCE) & (c + r <= hi + TOLERANCE), axis=-1)
    for a_lo, a_hi in avoid:
        ok &= ~np.all((c - r <= np.asarray(a_hi) + TOLERANCE) & (c + r >= np.asarray(a_lo) - TOLERANCE),
                      axis=-1)
    if not label.is_point and label.where:
        ok &= where_holds(label, c, r)
    return ok


def cells_inside(label, grid, cols, r: np.ndarray, theta_s: float) -> np.ndarray | None:
    """`inside_label` of every cell of `grid` as a box of radius `r` (on `cols`) around its
    point: `(grid.size,)` bool, by flat index. The test is a product of per-coordinate
    conditions (an avoid box's is the complement of one), so it is decided on the grid's axes,
    the same float products `Grid.points` forms, and broadcast: no (cells, d) array. None when
    the label has where conditions (not a product: `inside_label` decides them per box)."""
    if not label.is_point and getattr(label, "where", ()):
        return None
    lo, hi, avoid = _bounds(label, theta_s)
    shape = tuple(int(n) for n in grid.shape)

    def axis(d: int, condition) -> np.ndarray:
        """`condition(points along axis d)`, shaped to broadcast over the grid."""
        pts = (np.arange(shape[d], dtype=np.int64) + grid.k_lo[d]).astype(float) * grid.mu[d]
        return condition(pts).reshape([shape[d] if e == d else 1 for e in range(len(shape))])

    ok = np.ones(shape, dtype=bool)
    for i, d in enumerate(cols):
        ok = ok & axis(d, lambda x: (x - r[i] >= lo[i] - TOLERANCE) & (x + r[i] <= hi[i] + TOLERANCE))
    for a_lo, a_hi in avoid:
        meets = np.ones(shape, dtype=bool)
        for i, d in enumerate(cols):
            meets = meets & axis(d, lambda x: (x - r[i] <= a_hi[i] + TOLERANCE) & (x + r[i] >= a_lo[i] - TOLERANCE))
        ok &= ~meets
    return ok.ravel()
