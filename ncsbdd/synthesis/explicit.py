"""The explicit solver: the games of DESIGN.md Sec. 6 with numpy over the product entries.

It is the reference for the BDD solver: same product, same fixed points, no BDDs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..progress import progress
from .product import Product

__all__ = ["ExplicitGame", "solve_explicit"]


@dataclass
class ExplicitGame:
    """Successor table of the product, built once: entry `i`, input `u`, hold count `N'`.

    `group[k] = (i * n_u + u) * n_hold + (N' - N_min)` and `target[k]` the entry reached
    (one per `p'` in `Post(p)` of that length that is an entry).
    """

    product: Product
    group: np.ndarray
    target: np.ndarray
    n_u: int
    n_hold: int

    @classmethod
    def build(cls, product: Product) -> "ExplicitGame":
        arr, paths = product.arrays, product.paths
        n_u, n_hold = arr.n_u, arr.n_max - arr.n_min + 1
        xi_next = np.empty(product.size, dtype=np.int64)
        for n in np.unique(product.n):  # per hold count, vectorized over its entries
            sel = product.n == n
            xi_next[sel] = arr.succ[n][product.xi[sel], product.a[sel], product.b[sel]]
        # Post(p) as CSR over p
        post = paths.post[np.argsort(paths.post[:, 0], kind="stable")]
        starts = np.searchsorted(post[:, 0], np.arange(paths.size + 1))
        fan = (starts[product.p + 1] - starts[product.p]) * (xi_next >= 0)
        entry = np.repeat(np.arange(product.size), fan)
        offset = np.arange(entry.size) - np.repeat(np.cumsum(fan) - fan, fan)
        p_next = post[starts[product.p][entry] + offset, 1]
        n_next = paths.length[p_next]
        # every input u for each (entry, p')
        entry_u = np.repeat(entry, n_u)
        u = np.tile(np.arange(n_u), entry.size)
        p_next, n_next = np.repeat(p_next, n_u), np.repeat(n_next, n_u)
        target = product.lookup(product.encode(n_next, xi_next[entry_u], product.b[entry_u], u, p_next))
        found = target >= 0
        group = (entry_u * n_u + u) * n_hold + (n_next - arr.n_min)
        return cls(product, group[found], target[found], n_u, n_hold)

    def enabled(self, z: np.ndarray) -> np.ndarray:
        """`(M, n_u)`: `forall N': exists p' in Post(p), |p'| = N': z(successor, p')`."""
        m = self.product.size
        hit = np.bincount(self.group, weights=z[self.target], minlength=m * self.n_u * self.n_hold) > 0
        return hit.reshape(m, self.n_u, self.n_hold).all(axis=2)

    def cpre(self, z: np.ndarray) -> np.ndarray:
        """The robust controllable predecessor of the entry set `z`."""
        return self.enabled(z).any(axis=1)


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
    close = np.ones(product.size, dtype=bool)
    bar = progress(desc=f"fixed point ({kind}, explicit)", quiet=quiet, unit="iter")
    iterations = 0

    def attractor(z: np.ndarray, base: np.ndarray):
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
        z, rank = attractor(None, product.final)
    else:  # nu Z. mu Y. close and ((accept and CPre(Z)) or CPre(Y))
        z = close.copy()
        while True:
            y, rank = attractor(z, product.accept & game.cpre(z))
            if (y == z).all():
                break
            z = y
    bar.close()
    return z, rank, game, iterations


def enabled_ranked(game: ExplicitGame, win: np.ndarray, rank: np.ndarray) -> np.ndarray:
    """`(M, n_u)` inputs of the controller: every successor winning and, above rank 0, of lower rank."""
    m, per_entry = game.product.size, game.n_u * game.n_hold
    source_rank = rank[game.group // per_entry]
    good = win[game.target] & ((source_rank == 0) | (rank[game.target] < source_rank))
    hit = np.bincount(game.group, weights=good, minlength=m * per_entry) > 0
    return hit.reshape(m, game.n_u, game.n_hold).all(axis=2) & win[:, None]
