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

__all__ = ["inside_label", "where_holds"]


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


def inside_label(label, c: np.ndarray, r: np.ndarray, theta_s: float) -> np.ndarray:
    """Boxes `(c, r)` (..., d) inside `label` (the module's rule)."""
    c, r = np.broadcast_arrays(np.asarray(c, dtype=float), np.asarray(r, dtype=float))
    if label.is_point:
        p = np.asarray(label.point)
        lo, hi, avoid = p - theta_s, p + theta_s, ()
    else:
        lo, hi, avoid = np.asarray(label.lo), np.asarray(label.hi), label.avoid
    ok = np.all((c - r >= lo - TOLERANCE) & (c + r <= hi + TOLERANCE), axis=-1)
    for a_lo, a_hi in avoid:
        ok &= ~np.all((c - r <= np.asarray(a_hi) + TOLERANCE) & (c + r >= np.asarray(a_lo) - TOLERANCE),
                      axis=-1)
    if not label.is_point and label.where:
        ok &= where_holds(label, c, r)
    return ok
