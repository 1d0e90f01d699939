"""The product `S* ||_theta_s Q^e` (DESIGN.md Sec. 5) as sorted arrays, shared by both solvers.

An entry is a pair `(s, p)`, `s = (xi, a, b, N)`, `|p| = N`, every tube point `x_i` of `s`
satisfying the label of `q_i`. Initial blocks `(x0, a0, a0, 1)` with `(q0)` are entries too:
nothing leads into them when `N_min > 1`, so they never change the others' fate.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..abstraction import ConciseArrays
from ..entries import encode_entry, find_sorted
from ..memory import guard
from ..problem import Problem
from ..spec.paths import PathTable, path_table
from ..spec.resolve import spec_columns

__all__ = ["Product", "build_product"]


def label_masks(problem: Problem, automaton, theta_s: float) -> np.ndarray:
    """`(n_q, n_x + 1)` booleans: grid point satisfies the label of `q`; column -1 (outside) False."""
    cols = spec_columns(automaton, problem.plant.state_names)
    pts = problem.grid_x.points(problem.grid_x.all_k())[:, cols]
    masks = np.zeros((len(automaton.states), problem.grid_x.size + 1), dtype=bool)
    for q, label in enumerate(automaton.labels):  # a loop over spec states, not grid points
        masks[q, :-1] = label.contains(pts, theta_s)
    return masks


@dataclass
class Product:
    """Product entries, sorted by `key`, with what the games need."""

    arrays: ConciseArrays
    paths: PathTable
    theta_s: float
    a0: int
    n: np.ndarray
    xi: np.ndarray
    a: np.ndarray
    b: np.ndarray
    p: np.ndarray
    key: np.ndarray
    xi_next: np.ndarray  # G(s): the first sample of the successors with N' >= 2, -1 when it leaves X
    tube_end: np.ndarray  # x_N: the successor with N' = 1 under u starts at F(x_N, u)
    initial: np.ndarray
    final: np.ndarray
    accept: np.ndarray
    #: entries whose block the spec marks (`Automaton.marked`: Buchi's accepting, persistence's
    #: staying blocks); the moves from them are the marked moves of `fixpoint`
    marked: np.ndarray | None = None

    @property
    def size(self) -> int:
        return int(self.key.size)

    @property
    def in_range(self) -> np.ndarray:
        """Entries whose `N` is in `[N_min..N_max]` (the others are initial blocks)."""
        return self.arrays.holds.contains(self.n)

    def encode(self, n, xi, a, b, p) -> np.ndarray:
        return encode_entry(n, xi, a, b, p, self.arrays.n_x, self.arrays.n_u, self.paths.size)

    def lookup(self, keys: np.ndarray) -> np.ndarray:
        """Entry index of each key, -1 where it is not an entry."""
        return find_sorted(self.key, keys)

    def one_entries(self, xi, a, b, p) -> np.ndarray:
        """Entry index of `(1, xi, a, b, p)` (arrays that broadcast; -1 where it is no entry).

        The entries with `N = 1` hold every `(a, b)` for each `(xi, p)` whose label holds at
        `xi`, sorted by `(xi, a, b, p)`: the index is arithmetic on that block, not a search
        (checked once against every entry; `lookup` where the block is not so).
        """
        block = self._one_block
        if block is None:
            return self.lookup(self.encode(1, xi, a, b, p))
        base, count, column = block
        xi = np.asarray(xi)
        at = np.maximum(xi, 0)
        first = np.where(xi >= 0, base[at, column[p]], -1)  # the (xi, p) run at (a, b) = (0, 0)
        index = first + (np.asarray(a) * self.arrays.n_u + np.asarray(b)) * count[at]
        return np.where(first >= 0, index, -1)

    @cached_property
    def _one_block(self):
        """`(first entry of each (xi, p) or -1, paths per xi, column of p)`, or None; the column
        of a path not of length 1 is the last, all -1."""
        e = np.flatnonzero(self.n == 1)
        if not e.size or e[-1] - e[0] + 1 != e.size:
            return None
        n_x, n_u = self.arrays.n_x, self.arrays.n_u
        ones = np.flatnonzero(self.paths.length == 1)
        column = np.full(self.paths.size, ones.size, dtype=np.int64)
        column[ones] = np.arange(ones.size)
        if (column[self.p[e]] == ones.size).any():
            return None
        valid = np.zeros((n_x, ones.size + 1), dtype=bool)
        valid[self.xi[e], column[self.p[e]]] = True
        count = valid.sum(axis=1)
        start = e[0] + n_u * n_u * (np.cumsum(count) - count)
        base = np.where(valid, start[:, None] + np.cumsum(valid, axis=1) - 1, -1)
        xi = self.xi[e]
        index = base[xi, column[self.p[e]]] + (self.a[e] * n_u + self.b[e]) * count[xi]
        if e.size != n_u * n_u * int(count.sum()) or not np.array_equal(index, e):
            return None
        return base, count, column

    def next_sample(self, i: np.ndarray, u, n_next: int) -> np.ndarray:
        """First sample of the successors of entries `i` under `u` with hold count `n_next`."""
        if n_next == 1:
            return self.arrays.step_at(self.tube_end[i], u)
        return np.broadcast_to(self.xi_next[i], np.broadcast_shapes(np.shape(i), np.shape(u)))


def build_product(problem: Problem, arrays: ConciseArrays, automaton, theta_s: float) -> Product:
    """Every entry `(s, p)` of `S* ||_theta_s Q^e`, vectorized per path."""
    paths = path_table(automaton, arrays.n_min, arrays.n_max)
    masks = label_masks(problem, automaton, theta_s)
    n_x, n_u, a0 = arrays.n_x, arrays.n_u, problem.a0
    x0_ok = np.append(problem.initial_mask(), False)
    guard(8 * 6 * n_x * n_u * n_u, "the product with the specification", "coarsen mu_x or mu_u")
    initial_path = np.zeros(paths.size, dtype=bool)
    initial_path[paths.initial] = True
    parts = []
    for p in range(paths.size):  # a loop over spec paths; each is vectorized over states
        length, qs = int(paths.length[p]), paths.states[p]
        xi = np.flatnonzero(masks[qs[0], :-1])  # x_1 = xi must satisfy q_1 first
        ok = np.ones((xi.size, n_u, n_u), dtype=bool)
        for i in range(2, length + 1):
            ok &= masks[qs[i - 1]][arrays.tube(length, i, xi)]
        in_range = length in arrays.holds
        init = np.zeros_like(ok)
        if initial_path[p]:
            init[:, a0, a0] = x0_ok[xi]
            init &= ok
        keep = ok if in_range else init
        e_xi, e_a, e_b = np.nonzero(keep)
        parts.append((np.full(e_xi.size, length), xi[e_xi], e_a, e_b, np.full(e_xi.size, p),
                      init[e_xi, e_a, e_b]))
    n, xi, a, b, p, init = (np.concatenate([part[k] for part in parts]) if parts else
                            np.zeros(0, np.int64) for k in range(6))
    n, xi, a, b, p = (v.astype(np.int64) for v in (n, xi, a, b, p))
    key = encode_entry(n, xi, a, b, p, n_x, n_u, paths.size)
    order = np.argsort(key, kind="stable")
    n, xi, a, b, p, init = (v[order] for v in (n, xi, a, b, p, init))
    xi_next, tube_end = np.empty(key.size, dtype=np.int64), np.empty(key.size, dtype=np.int64)
    for hold in np.unique(n):  # per hold count, vectorized over its entries
        sel = n == hold
        xi_next[sel] = arrays.successor_at(int(hold), xi[sel], a[sel], b[sel])
        tube_end[sel] = arrays.tube_end_at(int(hold), xi[sel], a[sel], b[sel])
    return Product(arrays, paths, theta_s, a0, n, xi, a, b, p, key[order], xi_next, tube_end,
                   init.astype(bool),
                   paths.contains_state(automaton.final)[p], paths.contains_state(automaton.accept)[p],
                   marked=automaton.marked(paths.states)[p])
