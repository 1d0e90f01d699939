"""One input per controller state, by a named rule, always one the maximal controller enables.

The rules work on the export table (`export.table`): a boolean matrix `enabled` (rows x
inputs), the input held at each row (networked controllers) and the inputs' grid integers.
Every rule is vectorized over the rows; `most-shared` loops over inputs only.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError

__all__ = ["RULES", "determinize"]

#: the rules, by name: `none` keeps every enabled input (a tree then picks one per leaf)
RULES = ("first", "nearest-held", "min-norm", "most-shared", "none")


def determinize(enabled: np.ndarray, rule: str, *, held: np.ndarray | None = None,
                u_points: np.ndarray | None = None, u_k: np.ndarray | None = None) -> np.ndarray:
    """The input chosen at each row by `rule`.

    Parameters
    ----------
    enabled : ndarray of bool (R, n_u)
        The maximal controller: every row has at least one enabled input.
    rule : str
        `first`: the smallest flat index. `nearest-held`: the input nearest (infinity norm on
        grid integers) to the one held at the row, ties to the smallest index (the rule of
        `Controller.choose`). `min-norm`: the input of least Euclidean norm in real units,
        ties to the smallest index. `most-shared`: a greedy cover, the input enabled at the
        most rows not yet given one, then the next, so few inputs serve many rows (smaller
        trees and BDDs).
    held : ndarray of int (R,), optional
        The input held at each row (for `nearest-held`).
    u_points : ndarray (n_u, m), optional
        The inputs in real units (for `min-norm`).
    u_k : ndarray of int (n_u, m), optional
        The inputs' grid integers (for `nearest-held`).

    Returns
    -------
    ndarray of int64 (R,)
        Flat input indices, `enabled[r, out[r]]` true at every row.
    """
    enabled = np.asarray(enabled, dtype=bool)
    if rule not in RULES or rule == "none":
        raise ParameterError("determinize", "rule", f"expected one of {', '.join(RULES[:-1])}, got {rule!r}")
    if enabled.shape[0] and not enabled.any(axis=1).all():
        raise ParameterError("determinize", "enabled", "a row enables no input")
    if rule == "first":
        return np.argmax(enabled, axis=1).astype(np.int64)
    if rule == "min-norm":
        if u_points is None:
            raise ParameterError("determinize", "u_points", "min-norm needs the inputs' values")
        return _least(enabled, np.broadcast_to(np.linalg.norm(u_points, axis=1), enabled.shape))
    if rule == "nearest-held":
        if held is None or u_k is None or np.any(np.asarray(held) < 0):
            raise ParameterError("determinize", "rule", "nearest-held needs the input held in the controller's "
                                 "state (a networked controller); use first, min-norm or most-shared")
        held = np.asarray(held, dtype=np.int64)
        # the distance of every input to every distinct held input, then gathered by row
        dist = np.abs(u_k[None, :, :] - u_k[:, None, :]).max(axis=2)  # (n_u, n_u)
        return _least(enabled, dist[held])
    return _most_shared(enabled)


def _least(enabled: np.ndarray, cost: np.ndarray) -> np.ndarray:
    """Per row, the enabled input of least cost, ties to the smallest index."""
    masked = np.where(enabled, cost, np.inf)
    return np.argmin(masked, axis=1).astype(np.int64)


def _most_shared(enabled: np.ndarray) -> np.ndarray:
    out = np.full(enabled.shape[0], -1, dtype=np.int64)
    todo = np.arange(enabled.shape[0])
    while todo.size:
        counts = enabled[todo].sum(axis=0)
        u = int(np.argmax(counts))  # ties to the smallest index
        took = enabled[todo, u]
        out[todo[took]] = u
        todo = todo[~took]
    return out
