"""The explicit solver: the games of DESIGN.md Sec. 6 with numpy over the product entries.

It is the reference for the BDD solver: same product, same fixed points, no BDDs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..progress import progress
from ..controller import find_sorted
from .product import Product

__all__ = ["ExplicitGame", "solve_explicit"]


#: rank of a losing or missing successor
LOST = np.iinfo(np.int32).max


@dataclass
class ExplicitGame:
    """Successor table of the product, built once.

    A successor of entry `i` under input `u` and spec path `p'` in `Post(p)` is the entry
    `(xi', b, u, |p'|, p')`. Its *class* `(xi', a' = b, p')` does not depend on `u`, and a
    class with an input is one entry at most; so the table lists the pairs `(i, p')` with the
    class they lead to, sorted by `(i, |p'|)`, and a value per entry is looked up as
    `table[class, u]` for all inputs at once.

    Attributes
    ----------
    pair_class : ndarray (E,)
        Class reached by each pair, -1 when no entry has it.
    starts : ndarray (G,)
        First pair of each group `(i, N')`; entry `full[k]` owns groups `k*n_hold..`.
    full : ndarray (F,)
        Entries whose `Post(p)` offers every hold count (the others lose at once).
    entry_class : ndarray (M,)
        Class of each entry (its `(xi, a, p)`).
    """

    product: Product
    pair_class: np.ndarray
    starts: np.ndarray
    full: np.ndarray
    entry_class: np.ndarray
    n_classes: int
    n_u: int
    n_hold: int

    @classmethod
    def build(cls, product: Product) -> "ExplicitGame":
        arr, paths = product.arrays, product.paths
        n_u, n_hold, n_p = arr.n_u, arr.n_max - arr.n_min + 1, paths.size
        xi_next = product.xi_next
        # classes (xi, a, p) of the entries
        class_keys, entry_class = np.unique((product.xi * n_u + product.a) * n_p + product.p,
                                            return_inverse=True)
        # pairs (i, p'), p' in Post(p_i), sorted by (i, |p'|): Post(p) as CSR over p
        post = paths.post[np.lexsort((paths.length[paths.post[:, 1]], paths.post[:, 0]))]
        first = np.searchsorted(post[:, 0], np.arange(n_p + 1))
        fan = (first[product.p + 1] - first[product.p]) * (xi_next >= 0)
        entry = np.repeat(np.arange(product.size), fan)
        offset = np.arange(entry.size) - np.repeat(np.cumsum(fan) - fan, fan)
        p_next = post[first[product.p][entry] + offset, 1]
        n_next = paths.length[p_next]
        # an entry wins only if Post(p) has paths of every hold count
        holds = np.zeros((product.size, n_hold), dtype=bool)
        holds[entry, n_next - arr.n_min] = True
        full = np.flatnonzero(holds.all(axis=1))
        keep = np.isin(entry, full)
        entry, p_next, n_next = entry[keep], p_next[keep], n_next[keep]
        keys = (xi_next[entry] * n_u + product.b[entry]) * n_p + p_next
        pair_class = find_sorted(class_keys, keys)
        group = entry * n_hold + (n_next - arr.n_min)
        starts = np.flatnonzero(np.r_[True, group[1:] != group[:-1]]) if group.size else group
        return cls(product, pair_class, starts, full, entry_class, int(class_keys.size), n_u, n_hold)

    def worst(self, value: np.ndarray) -> np.ndarray:
        """`(M, n_u)`: `max over N' of min over p' in Post(p), |p'| = N', of value(successor)`.

        `value` is an int per entry (`LOST` for entries outside the set at hand); entries
        without every hold count get `LOST`.
        """
        table = np.full((self.n_classes + 1, self.n_u), LOST, dtype=np.int32)  # row -1: no entry
        table[self.entry_class, self.product.b] = value
        out = np.full((self.product.size, self.n_u), LOST, dtype=np.int32)
        if self.starts.size:
            best = table[self.pair_class]
            if self.starts.size < best.shape[0]:  # some hold count has several paths p'
                best = np.minimum.reduceat(best, self.starts, axis=0)
            out[self.full] = best.reshape(self.full.size, self.n_hold, self.n_u).max(axis=1)
        return out

    def _input_bits(self, z: np.ndarray) -> np.ndarray:
        """`(M, W)` uint64: bit `u` set when input `u` keeps every successor inside `z`.

        The same quantifiers as `worst`, on bit sets of inputs (64 to a word): one word per
        pair instead of `n_u` values.
        """
        m, words = self.product.size, (self.n_u + 63) // 64
        b = self.product.b
        table = np.zeros((self.n_classes + 1) * words, dtype=np.uint64)  # last row: no entry
        slot = self.entry_class * words + b // 64
        order = np.argsort(slot, kind="stable")
        vals = z[order].astype(np.uint64) << (b[order] % 64).astype(np.uint64)
        if order.size:
            first = np.flatnonzero(np.r_[True, slot[order][1:] != slot[order][:-1]])
            table[slot[order][first]] = np.bitwise_or.reduceat(vals, first)
        table = table.reshape(self.n_classes + 1, words)
        out = np.zeros((m, words), dtype=np.uint64)
        if self.starts.size:
            hit = table[self.pair_class]
            if self.starts.size < hit.shape[0]:
                hit = np.bitwise_or.reduceat(hit, self.starts, axis=0)
            out[self.full] = np.bitwise_and.reduce(hit.reshape(self.full.size, self.n_hold, words), axis=1)
        return out

    def enabled(self, z: np.ndarray) -> np.ndarray:
        """`(M, n_u)`: `forall N': exists p' in Post(p), |p'| = N': z(successor, p')`."""
        u = np.arange(self.n_u)
        bits = self._input_bits(z)[:, u // 64] >> (u % 64).astype(np.uint64)
        return (bits & np.uint64(1)).astype(bool)

    def cpre(self, z: np.ndarray) -> np.ndarray:
        """The robust controllable predecessor of the entry set `z`."""
        return (self._input_bits(z) != 0).any(axis=1)


def solve_explicit(product: Product, kind: str, quiet: bool = True):
    """Winning entries and ranks for `kind` in {"safety", "final", "accept"}.

    Returns
    -------
    win : ndarray (M,) bool
    rank : ndarray (M,) int
        For `final`/`accept`: the attractor iteration at which an entry joined (0 for final /
        accepting entries); 0 everywhere for safety. -1 where losing.
    game : ExplicitGame
    iterations : int
    """
    game = ExplicitGame.build(product)
    close = np.ones(product.size, dtype=bool)  # every entry satisfies Close by construction
    bar = progress(desc=f"fixed point ({kind}, explicit)", quiet=quiet, unit="iter")
    iterations = 0

    def attractor(base: np.ndarray):
        """mu Y. close and (base or CPre(Y)), with the iteration each entry joined."""
        nonlocal iterations
        y = close & base
        rank = np.where(y, 0, -1)
        k = 0
        while True:
            k += 1
            iterations += 1
            bar.update()
            y_next = close & (base | game.cpre(y))
            if not (y_next & ~y).any():
                return y, rank
            rank[y_next & ~y] = k
            y = y_next

    if kind == "safety":  # nu Z. close and CPre(Z)
        z = close.copy()
        while True:
            iterations += 1
            bar.update()
            z_next = close & game.cpre(z)
            if (z_next == z).all():
                break
            z = z_next
        rank = np.where(z, 0, -1)
    elif kind == "final":  # mu Y. close and (final or CPre(Y))
        z, rank = attractor(product.final)
    else:  # nu Z. mu Y. close and ((accept and CPre(Z)) or CPre(Y))
        z = close.copy()
        while True:
            y, rank = attractor(product.accept & game.cpre(z))
            if (y == z).all():
                break
            z = y
    bar.close()
    return z, rank, game, iterations


def enabled_ranked(game: ExplicitGame, win: np.ndarray, rank: np.ndarray) -> np.ndarray:
    """`(M, n_u)` inputs of the controller: every successor winning and, above rank 0, of lower rank."""
    worst = game.worst(np.where(win, rank, LOST))
    return win[:, None] & np.where(rank[:, None] == 0, worst < LOST, worst < rank[:, None])
