"""The BDD backend's set algebra and CPre: CUDD quantification, never enumerating.

The robust controllable predecessor, in the quantifier order of its formula::

    CPre(Z)(s, p) = exists u. forall N'. exists p' in Post(p), |p'| = N':
                    (xi', b, u, N') is a state and Z((xi', b, u, N'), p')

becomes, with `b'` standing for `u`, `G(s, x')` the relation of the successors with `N' >= 2`
and, when `N_min = 1`, `End(s, x')` (the tube end) and `F(x, b', x')` (the one-step map) for
the successor `xi' = F(x_N, u)` with `N' = 1`::

    K(x', a', b', N', p) = exists p'. Post(p, p') and Z'(x', a', b', N', p')
    H(x', a', b', p)     = forall N' >= 2. range(N') -> K
    A(s, b', p)          = exists x'. G(s, x') and H(x', a' := b, b', p)
    M(x, a', b', p)      = exists x'. F(x, b', x') and K(x', a', b', 1, p)
    B(s, b', p)          = exists x'. End(s, x') and M(x := x', a' := b, b', p)
    CPre(s, p)           = exists b'. A and B

With `N_min >= 2`, `B` is true and `exists b'` moves inside: `CPre = exists x'. G and (exists b'. H)`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..bdd import BDD, BitVector, Manager
from ..model import BddModel
from .product import Product

__all__ = ["BddGame"]


@dataclass
class BddGame:
    """The product as BDDs over the model's variables plus the spec path `p`, `p'`."""

    model: BddModel
    product: Product
    p: BitVector
    p_next: BitVector
    close: BDD
    relation: BDD
    end: BDD | None
    step: BDD | None
    post: BDD
    hold_range: BDD
    final: BDD
    accept: BDD

    @classmethod
    def build(cls, model: BddModel, product: Product) -> "BddGame":
        mgr, v = model.manager, model.vars
        name = f"p{len(mgr.vectors)}"  # fresh names: a model may host several games
        p, p_next = mgr.declare([[(name, max(product.paths.size, 1)), (name + "'", max(product.paths.size, 1))]])
        gx = model.problem.grid_x
        vectors = (*v.state, p)

        def entries(mask: np.ndarray) -> BDD:
            rows = np.hstack([gx.unflat(product.xi[mask]) - gx.k_lo, product.a[mask, None],
                              product.b[mask, None], product.n[mask, None], product.p[mask, None]])
            return mgr.from_tuples(vectors, rows)

        relation = model.relation
        if model.n_min > 1:  # initial blocks (x0, a0, a0, 1) are not model states: add their rows
            first_blocks = model.rows_to_bdd([1], "successor")
            relation = relation | (first_blocks & mgr.equal_const(v.a, product.a0)
                                   & mgr.equal_const(v.b, product.a0))
        post = mgr.from_tuples((p, p_next), product.paths.post)
        close = entries(np.ones(product.size, dtype=bool))
        # CPre is always taken inside Close: keep only the relation rows of product states
        states = mgr.exist([p], close)
        end = None if model.end is None else model.end & states
        hold_range = mgr.range(v.n_next, max(2, model.n_min), model.n_max) if model.n_max >= 2 else mgr.false
        return cls(model, product, p, p_next, close, relation & states, end, model.step, post, hold_range,
                   entries(product.final), entries(product.accept))

    # ---- the set protocol ------------------------------------------------------------------

    @property
    def manager(self) -> Manager:
        return self.model.manager

    @property
    def false(self) -> BDD:
        return self.manager.false

    def _k(self, z: BDD) -> BDD:
        """`K(x', a', b', N', p)`: some `p'` in `Post(p)` keeps the successor inside `z`."""
        mgr, v = self.manager, self.model.vars
        z_next = mgr.rename(z, {**v.prime(), self.p: self.p_next})
        return mgr.and_exists(self.post, z_next, [self.p_next])

    def _h(self, k: BDD) -> BDD:
        """`H(x', a', b', p)`: input `b'` keeps the successor of every hold count `N' >= 2` in `z`."""
        v = self.model.vars
        return self.manager.forall([v.n_next], ~self.hold_range | k)

    def _one(self, k: BDD) -> BDD:
        """`B(s, b', p)`: the successor with `N' = 1` under `b'` is in `z`."""
        mgr, v = self.manager, self.model.vars
        k1 = mgr.exist([v.n_next], k & mgr.equal_const(v.n_next, 1))
        m = mgr.and_exists(self.step, k1, list(v.x_next))
        m = mgr.rename(m, {**dict(zip(v.x, v.x_next)), v.a_next: v.b})
        return mgr.and_exists(self.end, m, list(v.x_next))

    def _two(self, h: BDD) -> BDD:
        """`A`: relational product of `G` with `H(a' := b)` (any free `b'` stays free)."""
        mgr, v = self.manager, self.model.vars
        return mgr.and_exists(self.relation, mgr.rename(h, {v.a_next: v.b}), list(v.x_next))

    def enabled(self, z: BDD) -> BDD:
        """`(s, p, u)` with `u` as `b'`: the inputs whose every successor stays in `z`."""
        mgr = self.manager
        k = self._k(z)
        two = self._two(self._h(k)) if self.model.n_max >= 2 else mgr.true
        return two if self.end is None else two & self._one(k)

    def cpre(self, z: BDD) -> BDD:
        """The robust controllable predecessor of `z` (see the module docstring)."""
        mgr, v = self.manager, self.model.vars
        if self.end is None:  # N_min >= 2: nothing depends on b' but H
            return self._two(mgr.exist([v.b_next], self._h(self._k(z))))
        return mgr.exist([v.b_next], self.enabled(z))
