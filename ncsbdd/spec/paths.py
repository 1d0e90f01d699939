"""`Q^e` (paper eq. (10)): the paths `p = (q_1..q_N)` of a spec automaton, and their successors."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..network import HoldRange

__all__ = ["PathTable", "path_table"]


@dataclass
class PathTable:
    """Paths of an automaton for the hold counts a model needs.

    Attributes
    ----------
    states : ndarray (P, L) int
        State indices of each path, padded with -1 beyond its length.
    length : ndarray (P,) int
    post : ndarray (E, 2) int
        Pairs `(p, p')` with `q_N(p) -> q'_1(p')` and `|p'|` in `[n_min..n_max]`.
    initial : ndarray (K,) int
        The one-state paths `(q0)`, `q0` initial.
    """

    automaton: object
    states: np.ndarray
    length: np.ndarray
    post: np.ndarray
    initial: np.ndarray

    @property
    def size(self) -> int:
        return int(self.length.size)

    def name(self, p: int) -> str:
        """The path's state names joined by `,`."""
        names = self.automaton.states
        return ",".join(names[q] for q in self.states[p, : self.length[p]])

    def names(self) -> np.ndarray:
        return np.array([self.name(p) for p in range(self.size)], dtype=object)

    def contains_state(self, which: frozenset[str]) -> np.ndarray:
        """Paths that visit one of the named automaton states (`final`, `accept`)."""
        marks = np.array([name in which for name in self.automaton.states] + [False])
        return marks[self.states].any(axis=1)


def _edges(automaton) -> np.ndarray:
    index = {name: i for i, name in enumerate(automaton.states)}
    pairs = [(index[s], index[t]) for s, t in automaton.edges]
    return np.array(sorted(set(pairs)), dtype=np.int64).reshape(-1, 2)


def _extend(paths: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """All one-edge extensions of `paths` (rows of state indices)."""
    n_states = int(max(edges.max(initial=-1), paths.max(initial=-1))) + 1
    starts = np.searchsorted(edges[:, 0], np.arange(n_states + 1))
    last = paths[:, -1]
    fan = starts[last + 1] - starts[last]
    rows = np.repeat(np.arange(len(paths)), fan)
    offsets = np.arange(rows.size) - np.repeat(np.cumsum(fan) - fan, fan)
    nxt = edges[starts[last][rows] + offsets, 1]
    return np.hstack([paths[rows], nxt[:, None]])


def path_table(automaton, n_min: int, n_max: int) -> PathTable:
    """Enumerate `Q^e`: paths with `N` in `[n_min..n_max]`, plus the initial one-state paths.

    Parameters
    ----------
    automaton : Automaton
    n_min, n_max : int
        The model's hold-count range (`HoldRange(n_min, n_max)`).
    """
    holds = HoldRange(n_min, n_max)
    edges = _edges(automaton)
    n_q = len(automaton.states)
    init = np.array(sorted(automaton.states.index(q) for q in automaton.init), dtype=np.int64)
    blocks = []
    paths = np.arange(n_q, dtype=np.int64)[:, None]
    for n in range(1, n_max + 1):
        if n in holds:
            blocks.append(paths)
        elif n == 1:
            blocks.append(init[:, None])  # initial blocks only
        if n < n_max:
            paths = _extend(paths, edges)
    n_rows = sum(len(b) for b in blocks)
    states = np.full((n_rows, n_max), -1, dtype=np.int64)
    length = np.empty(n_rows, dtype=np.int64)
    row = 0
    for blk in blocks:
        states[row: row + len(blk), : blk.shape[1]] = blk
        length[row: row + len(blk)] = blk.shape[1]
        row += len(blk)
    initial = np.flatnonzero((length == 1) & np.isin(states[:, 0], init))
    # post: q_last(p) -> q_first(p'), |p'| in range
    last = states[np.arange(n_rows), length - 1]
    first = states[:, 0]
    adjacency = np.zeros((n_q, n_q), dtype=bool)
    adjacency[edges[:, 0], edges[:, 1]] = True
    target_ok = holds.contains(length)
    src, dst = np.nonzero(adjacency[last][:, first] & target_ok[None, :])
    return PathTable(automaton, states, length, np.stack([src, dst], axis=1), initial)
