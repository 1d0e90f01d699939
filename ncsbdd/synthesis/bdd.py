"""The BDD solver: the games of DESIGN.md Sec. 6 with CUDD quantification, never enumerating.

The robust controllable predecessor, in the quantifier order of its formula::

    CPre(Z)(s, p) = exists u. forall N'. exists p' in Post(p), |p'| = N':
                    (xi', b, u, N') is a state and Z((xi', b, u, N'), p')

becomes, with `b'` standing for `u` and `xi' = G(s)` the model relation::

    K(x', a', b', N', p) = exists p'. Post(p, p') and Z'(x', a', b', N', p')
    H(x', a', b', p)     = forall N'. range(N') -> K
    E(x', a', p)         = exists b'. H
    CPre(s, p)           = exists x'. G(s, x') and E(x', a' := b, p)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..bdd import BDD, BitVector, Manager
from ..model import SymbolicModel
from ..progress import progress
from .product import Product

__all__ = ["BddGame", "solve_bdd"]


@dataclass
class BddGame:
    """The product as BDDs over the model's variables plus the spec path `p`, `p'`."""

    model: SymbolicModel
    product: Product
    p: BitVector
    p_next: BitVector
    close: BDD
    relation: BDD
    post: BDD
    hold_range: BDD
    final: BDD
    accept: BDD

    @classmethod
    def build(cls, model: SymbolicModel, product: Product) -> "BddGame":
        mgr, v = model.manager, model.vars
        name = f"p{len(mgr.vectors)}"  # fresh names: a model may host several games
        p, p_next = mgr.declare([[(name, max(product.paths.size, 1)), (name + "'", max(product.paths.size, 1))]])
        gx = model.problem.grid_x
        vectors = (*v.state, p)

        def entries(mask: np.ndarray) -> BDD:
            rows = np.hstack([gx.unflat(product.xi[mask]) - gx.k_lo, product.a[mask, None],
                              product.b[mask, None], product.n[mask, None], product.p[mask, None]])
            return mgr.from_tuples(vectors, rows)

        everything = np.ones(product.size, dtype=bool)
        relation = model.relation
        if model.n_min > 1:  # initial blocks (x0, a0, a0, 1) are not model states: add their rows
            first_blocks = model.rows_to_bdd([1], with_successor=True)
            relation = relation | (first_blocks & mgr.equal_const(v.a, product.a0)
                                   & mgr.equal_const(v.b, product.a0))
        post = mgr.from_tuples((p, p_next), product.paths.post)
        close = entries(everything)
        # CPre is always taken inside Close: keep only the relation rows of product states
        relation = relation & mgr.exist([p], close)
        return cls(model, product, p, p_next, close, relation, post,
                   mgr.range(v.n_next, model.n_min, model.n_max), entries(product.final),
                   entries(product.accept))

    @property
    def manager(self) -> Manager:
        return self.model.manager

    def _h(self, z: BDD) -> BDD:
        """`H(x', a', b', p)`: input `b'` keeps every hold count's successor inside `z`."""
        mgr, v = self.manager, self.model.vars
        z_next = mgr.rename(z, {**v.prime(), self.p: self.p_next})
        k = mgr.and_exists(self.post, z_next, [self.p_next])
        return mgr.forall([v.n_next], ~self.hold_range | k)

    def enabled(self, z: BDD) -> BDD:
        """`(s, p, u)` with `u` as `b'`: the inputs whose every successor stays in `z`."""
        mgr, v = self.manager, self.model.vars
        h = mgr.rename(self._h(z), {v.a_next: v.b})
        return mgr.and_exists(self.relation, h, list(v.x_next))

    def cpre(self, z: BDD) -> BDD:
        """The robust controllable predecessor of `z` (see the module docstring)."""
        mgr, v = self.manager, self.model.vars
        e = mgr.rename(mgr.exist([v.b_next], self._h(z)), {v.a_next: v.b})
        return mgr.and_exists(self.relation, e, list(v.x_next))


def solve_bdd(model: SymbolicModel, product: Product, kind: str, quiet: bool = True):
    """Winning set and attractor iterants for `kind` in {"safety", "final", "accept"}.

    Returns
    -------
    win : BDD
    layers : list of BDD
        `layers[k]`: entries that joined at attractor iteration `k` (final/accept);
        `[win]` for safety.
    game : BddGame
    iterations : int
    """
    game = BddGame.build(model, product)
    close = game.close
    bar = progress(desc=f"fixed point ({kind}, bdd)", quiet=quiet, unit="iter")
    iterations = 0

    def attractor(base: BDD):
        """mu Y. close and (base or CPre(Y)), with its layers."""
        nonlocal iterations
        y = close & base
        layers = [y]
        while True:
            iterations += 1
            bar.update()
            y_next = close & (base | game.cpre(y))
            if y_next == y:
                return y, layers
            layers.append(y_next & ~y)
            y = y_next

    if kind == "safety":  # nu Z. close and CPre(Z)
        z = close
        while True:
            iterations += 1
            bar.update()
            z_next = close & game.cpre(z)
            if z_next == z:
                break
            z = z_next
        layers = [z]
    elif kind == "final":
        z, layers = attractor(game.final)
    else:  # nu Z. mu Y. close and ((accept and CPre(Z)) or CPre(Y))
        z = close
        while True:
            y, layers = attractor(game.accept & game.cpre(z))
            if y == z:
                break
            z = y
    bar.close()
    return z, layers, game, iterations
