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
`A` and `B` are pre-images under `G` and `End`, taken through the model's factors and never the
relation whole: with `y = x_{N-1}` the tube point before the last, `G = F2(y, b)`,
`End = F(y, b)` and `y = P_N(xi, a)` a function of `(xi, a)`, so `A and B` meet at `y`:

    AB(y, b, b', p) = (exists x'. F2(y, b, x') and H') and (exists x'. F(y, b, x') and M')
    CPre(s, p)      = OR_N [N] and exists y. P_N(xi, a, y) and (exists b'. AB)

(`H'`, `M'`: `a' := b`, `x := x'`; `y := xi` for `N = 2`; the blocks of one sample apart,
`_one_block`). `exists b'` is thus taken over `(y, b, b', p)` before the states are read back
through `P_N` once (`BddModel.compose`); `cpre(Z, among)` restricts each hold count's `P_N`
to the entries of `among`, states and spec paths, before that product: a path's labels pin the
first points of its tubes (without `p` the coarse loops' syntheses took 1.2x-1.45x longer). The
strategy's pairs keep `b'` (`_pairs`).

The product is formed by BDD operations, never enumerated (`build`): with `R_i(p, q)` "the
`i`-th state of path `p` is `q`" (the path table `Q^e` as a relation), `L(q, x)` the labels
(`labels.py`: interval predicates), `P_i(xi, a, x')` the tube point `x_i = F^{i-1}(xi, a)`
(the model's prefix tables) and `F(y, b, x')` the one-step map::

    Pos_i(p, xi, a)     = exists q. R_i(p, q) and exists x'. P_i(xi, a, x') and L(q, x')
    Last_N(p, y, b)     = (exists q. R_{N-1}(p, q) and L(q, y)) and
                          (exists q. R_N(p, q) and exists x'. F(y, b, x') and L(q, x'))
    Close_N(s, p)       = exists y. P_N(xi, a, y) and Pos_1 and ... and Pos_{N-2} and Last_N

for `N >= 3`: the last two labels are read at the tube point `y = x_{N-1}` and the one step
from it, over `n_x * n_u` rows per path, and composed through the model's factor `P_N` once
(as `cpre` is, `BddModel.compose`), the earlier positions restricting `P_N` first (at `N = 3`
`Pos_2` too when `N = 4` builds it: the label at `y` again, on `P_3`'s side). `N = 2` reads
`Last_2` at `y := xi`, and `N = 1` is `Pos_1` (`x_1 = xi`). `Close` is the union of
`[N] and [|p| = N] and Close_N`. A label holds only at an existing tube point, so `Close` holds
only at states, every tube point in X. (Composing the tube end's labels over `(xi, a, b, q)`
first and the paths after was 3.5x slower on the coarse loop b: that set is the larger.)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..bdd import BDD, BitVector, Manager
from ..entries import encode_entry
from ..model import BddModel
from ..spec.paths import PathTable, path_table
from .fixpoint import EntryMarks
from .labels import domain_bdd, initial_bdd, label_bdd, label_columns

__all__ = ["BddGame", "SymbolicProduct"]


@dataclass
class SymbolicProduct:
    """What the controller needs of the product, without its entries: the paths, and the
    per-entry data (`xi_next`, `tube_end`, initial) computed for the rows asked (winning ones)."""

    arrays: object
    paths: PathTable
    theta_s: float
    a0: int
    x0_ok: np.ndarray  # (n_x,) the grid points of X0

    def encode(self, n, xi, a, b, p) -> np.ndarray:
        return encode_entry(n, xi, a, b, p, self.arrays.n_x, self.arrays.n_u, self.paths.size)

    def per_entry(self, n, xi, a, b, p):
        """`(xi_next, tube_end, initial)` of entries given as columns (each an int array)."""
        arr = self.arrays
        xi_next, tube_end = np.empty(n.size, np.int64), np.empty(n.size, np.int64)
        for hold in range(arr.n_max + 1):
            sel = np.flatnonzero(n == hold)
            if sel.size:
                xi_next[sel], tube_end[sel] = arr.successor_and_end_at(hold, xi[sel], a[sel], b[sel])
        initial = np.zeros(n.size, bool)
        one = np.flatnonzero(n == 1)
        initial[one] = (np.isin(p[one], self.paths.initial) & (a[one] == self.a0) & (b[one] == self.a0)
                        & self.x0_ok[xi[one]])
        return xi_next, tube_end, initial


def _product_bdds(model: BddModel, automaton, paths: PathTable, theta_s: float, p: BitVector):
    """`(close, final, accept, marked)` over the model's state vectors and `p`, by BDD operations
    (the module docstring; `marked`: the entries whose block the spec marks, `Automaton.marked`)."""
    mgr, v, arr = model.manager, model.vars, model.arrays
    problem = model.problem
    gx = problem.grid_x
    cols = label_columns(problem, automaton)
    n_q = len(automaton.states)
    (q,) = mgr.declare([[(f"q{len(mgr.vectors)}", max(n_q, 1))]])
    labels_y = mgr.false  # L(q, y)
    for k, label in enumerate(automaton.labels):
        labels_y |= mgr.equal_const(q, k) & label_bdd(mgr, v.y, gx, cols, label, theta_s)
    labels_next = mgr.swap(labels_y, dict(zip(v.y, v.x_next)))  # L(q, x')
    x_rows = gx.unflat(np.arange(arr.n_x)) - gx.k_lo

    def table(values: np.ndarray, vectors) -> BDD:
        """`x' = values[x, u]` over `(x, u-vector, x')`, where defined, in bulk."""
        x, u = np.nonzero(values >= 0)
        return mgr.from_tuples((*v.x, *vectors, *v.x_next),
                               np.hstack([x_rows[x], u[:, None], x_rows[values[x, u]]]))

    def tube_point(i: int) -> BDD:
        """`P_i(xi, a, x')`: `x' = F^{i-1}(xi, a)`, the model's factor `y = P_{i+1}` where it has it."""
        if i + 1 in model.before_last:
            return mgr.swap(model.before_last[i + 1], dict(zip(v.y, v.x_next)))
        return table(arr.prefix[i - 1], (v.a,))

    def at(i: int) -> BDD:
        """`R_i(p, q)`: position `i` (1-based) of the paths that have one."""
        rows = np.flatnonzero(paths.length >= i)
        return mgr.from_tuples((p, q), np.stack([rows, paths.states[rows, i - 1]], axis=1))

    def position(i: int) -> BDD:
        """`Pos_i(p, xi, a)`, kept: the paths whose `i`-th label holds at the tube point `x_i`."""
        if i not in pos:
            if i == 2:  # x_2 = F(xi, a): the one-step labels, y := xi and b := a
                lab = mgr.swap(step_label, {**dict(zip(v.y, v.x)), v.b: v.a})
            else:
                lab = mgr.and_exists(tube_point(i), labels_next, list(v.x_next))
            pos[i] = mgr.and_exists(at(i), lab, [q])
        return pos[i]

    step_label = mgr.and_exists(model.maps[1], labels_next, list(v.x_next))  # L(q, F(y, b))
    pos = {1: mgr.and_exists(at(1), mgr.swap(labels_y, dict(zip(v.y, v.x))), [q])}
    domain = domain_bdd(mgr, v.x, gx) & mgr.valid(v.a) & mgr.valid(v.b)
    x0 = initial_bdd(mgr, v.x, problem)
    close = mgr.false
    for n in sorted(set(arr.n_range) | {1}):
        length = mgr.from_tuples([p], np.flatnonzero(paths.length == n))
        if length == mgr.false:
            continue
        if n == 1:
            block = pos[1]
            if arr.n_min > 1:  # initial blocks only: (x0, a0, a0, 1)
                block &= x0 & mgr.equal_const(v.a, model.problem.a0) & mgr.equal_const(v.b, model.problem.a0)
        else:
            last = mgr.and_exists(at(n), step_label, [q])  # Last_N at y: its label p_N one step on
            if n == 2:  # y = xi, whose label is Pos_1
                block = pos[1] & mgr.swap(last, dict(zip(v.y, v.x)))
            else:
                last &= length & mgr.and_exists(at(n - 1), labels_y, [q])
                earlier = length & pos[1]
                # with N = 4 present `Pos_2` is built anyway: at N = 3 it is the label at y, already
                # in `Last_3`, but it restricts `P_3` before the product too (loop b: 0.09 -> 0.06 s)
                upto = n if n == 3 and arr.n_max >= 4 else n - 1
                for i in range(2, upto):
                    earlier &= position(i)
                block = mgr.and_exists(model.before_last[n] & earlier, last, list(v.y))
        close |= mgr.equal_const(v.n, n) & length & block & domain
    final = mgr.from_tuples([p], np.flatnonzero(paths.contains_state(automaton.final)))
    accept = mgr.from_tuples([p], np.flatnonzero(paths.contains_state(automaton.accept)))
    marked = mgr.from_tuples([p], np.flatnonzero(automaton.marked(paths.states)))
    return close, close & final, close & accept, close & marked


@dataclass
class BddGame:
    """The product as BDDs over the model's variables plus the spec path `p`, `p'`."""

    model: BddModel
    product: SymbolicProduct
    p: BitVector
    p_next: BitVector
    close: BDD
    #: the hold counts the successor relation is taken at: the model's, and 1 for the initial
    #: blocks when `N_min > 1`
    n_values: tuple
    step: BDD | None
    post: BDD
    hold_range: BDD
    final: BDD
    accept: BDD
    #: the entries whose block the spec marks: the moves from them are `fixpoint`'s marked moves
    marked: BDD | None = None
    #: `(z, {name: piece})` of the last `_piece`
    _last_parts: tuple | None = field(default=None, init=False, repr=False)
    #: `[(z, layer, enabled(z, layer))]` of the attractor steps that continue one another: the
    #: strategy asks for each layer's pairs at the `z` that found it
    _layers: list = field(default_factory=list, init=False, repr=False)

    @classmethod
    def build(cls, model: BddModel, automaton, theta_s: float) -> "BddGame":
        """The game of `automaton` at spec precision `theta_s` on `model`, never enumerating
        the product (see the module docstring)."""
        mgr, v = model.manager, model.vars
        paths = path_table(automaton, model.n_min, model.n_max)
        name = f"p{len(mgr.vectors)}"  # fresh names: a model may host several games
        p, p_next = mgr.declare([[(name, max(paths.size, 1)), (name + "'", max(paths.size, 1))]],
                                above=model.path_above)
        product = SymbolicProduct(model.arrays, paths, theta_s, model.problem.a0, model.problem.initial_mask())
        post = mgr.from_tuples((p, p_next), paths.post)
        close, final, accept, marked = _product_bdds(model, automaton, paths, theta_s, p)
        n_values = tuple(sorted(set(model.holds) | {1}))
        hold_range = mgr.range(v.n_next, max(2, model.n_min), model.n_max) if model.n_max >= 2 else mgr.false
        return cls(model, product, p, p_next, close, n_values, model.step, post, hold_range,
                   final, accept, marked)

    @property
    def entry_vectors(self) -> tuple:
        v = self.model.vars
        return (*v.x, v.a, v.b, v.n, self.p)

    def product_states(self) -> int:
        """Product states with `N` in `[N_min..N_max]` (initial blocks not counted)."""
        mgr, v = self.manager, self.model.vars
        return mgr.count(self.close & mgr.range(v.n, self.model.n_min, self.model.n_max), self.entry_vectors)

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
        z_next = mgr.swap(z, {**v.prime(), self.p: self.p_next})  # z reads no primed vector
        return mgr.and_exists(self.post, z_next, [self.p_next])

    def _h(self, k: BDD) -> BDD:
        """`H(x', a', b', p)`: input `b'` keeps the successor of every hold count `N' >= 2` in `z`."""
        v = self.model.vars
        return self.manager.forall([v.n_next], ~self.hold_range | k)

    def _piece(self, z: BDD, name: str) -> BDD:
        """A piece of `A and B` of `z` at the tube point, kept for the last `z` (the strategy
        asks again for the `z` of a `cpre`):

        - `h`: `H'(x', b, b', p)`, `H` with `a' := b`; `m`: `M(x', b, b', p)`, the successor
          with `N' = 1` under `b'` in `z` (from the tube end `x_N`);
        - `h_e`: `exists b'. H'`; `two`, `two_e`: `exists x'. F2(y, b, x') and H'` (`H'_e`);
          `one`, `one1`: `exists x'. F(y, b, x') and M`, and `M(x' := x)` (the blocks of one
          sample: `_one_block`).

        `A = exists x'. G(s, x') and H'` and `B = exists x'. End(s, x') and M` with `G = F2(y, b)`
        and `End = F(y, b)` at the one `y = P_N(xi, a)` of a state: `A and B` is `P_N` composed
        with `two and one` (`BddModel.compose`).
        """
        if self._last_parts is None or not self._last_parts[0] == z:
            self._last_parts = (z, {})
        kept = self._last_parts[1]
        if name in kept:
            return kept[name]
        mgr, v, maps = self.manager, self.model.vars, self.model.maps
        x_next = list(v.x_next)
        if name == "k":
            out = self._k(z)
        elif name == "h":
            out = mgr.swap(self._h(self._piece(z, "k")), {v.a_next: v.b})  # H reads no b
        elif name == "m":
            out = self._m(self._piece(z, "k"))
        elif name == "h_e":  # exists b' first: nothing else depends on it (N_min >= 2)
            out = mgr.exist([v.b_next], self._piece(z, "h"))
        elif name in ("two", "two_e"):
            out = mgr.true if self.model.n_max < 2 else mgr.and_exists(
                maps[2], self._piece(z, "h" if name == "two" else "h_e"), x_next)
        elif name == "one":
            out = mgr.and_exists(maps[1], self._piece(z, "m"), x_next)
        else:  # one1
            out = mgr.swap(self._piece(z, "m"), dict(zip(v.x_next, v.x)))
        kept[name] = out
        return out

    def _m(self, k: BDD) -> BDD:
        """`M(x', b, b', p)` of `K`: the successor with `N' = 1` under `b'` (`F(x_N, b')`, the
        tube end `x_N` as `x'`) has `K`."""
        mgr, v = self.manager, self.model.vars
        k1 = mgr.exist([v.n_next], k & mgr.equal_const(v.n_next, 1))
        return mgr.swap(mgr.and_exists(self.step, k1, list(v.x_next)), {**dict(zip(v.x, v.x_next)), v.a_next: v.b})

    def _one_block(self, z: BDD, at: BDD | None, pairs: bool) -> BDD:
        """`A and B` at the blocks of one sample `at` (over `x, a, b, p`; all when None), `b'` kept
        (`pairs`) or quantified: `exists x'. F(x, b, x') and H'`, restricted to `at` before the
        product (with `N_min > 1` they are the initial blocks only), and `M(x' := x)`."""
        mgr, v = self.manager, self.model.vars
        if self.model.n_max < 2:
            two = mgr.true if at is None else at
        else:
            if at is None or self.step is not None:
                one_step = self.model.map_from_x(1)  # F(x, b, x')
            else:  # N_min > 1: `at` is the initial blocks, few: restricted at y before the swap
                y_at = mgr.swap(mgr.exist([v.a], at), dict(zip(v.x, v.y)))
                one_step = mgr.swap(self.model.maps[1] & y_at, dict(zip(v.y, v.x)))
            h = self._piece(z, "h" if pairs or self.step is not None else "h_e")
            two = mgr.and_exists(one_step if at is None else one_step & at, h, list(v.x_next))
        if self.step is None:
            return two
        one = self._piece(z, "one1")
        return two & one if pairs else mgr.and_exists(two, one, [v.b_next])

    def _pairs(self, z: BDD, among: BDD | None) -> BDD:
        """`A and B` at the entries of `among` (of `Close` when None): `(s, p, b')`."""
        mm = self._piece(z, "two")
        if self.step is not None:
            mm = mm & self._piece(z, "one")
        within = self.close if among is None else among  # each part restricted to it (compose)
        return self.model.compose(mm, self.n_values, within, lambda at: self._one_block(z, at, True))

    @cached_property
    def _marks(self) -> EntryMarks:
        """`cpre` and `enabled` with marked moves: the marks lie on the entries."""
        return EntryMarks(self.cpre, self.enabled, self.marked, self.close, self.false)

    def enabled(self, z: BDD, among: BDD | None = None, marked: BDD | None = None) -> BDD:
        """`(s, p, u)` with `u` as `b'`: the inputs whose every successor stays in `z` (or, from
        a marked entry, in `marked`), at the entries of `among` only (all when None)."""
        if marked is not None:
            return self._marks.enabled(z, among, marked)
        if among is not None:
            for z_k, layer, pairs in self._layers:
                if z_k == z and layer == among:
                    return pairs
        return self._pairs(z, among)

    def cpre(self, z: BDD, among: BDD | None = None, marked: BDD | None = None) -> BDD:
        """The robust controllable predecessor of `z` (see the module docstring), within
        `among` when given. With `marked`, the successors of a marked entry may lie in `marked`
        (`fixpoint`).

        `exists b'` is taken at the tube point, before the states are read back
        (`BddModel.compose`): `exists b'. (A and B)` is `P_N` composed with `exists b'. MM`.
        At an attractor's step (`among` outside `z`) the pairs of the entries it adds are kept
        for the strategy.
        """
        if marked is not None:
            return self._marks.cpre(z, among, marked)
        mgr, v = self.manager, self.model.vars
        if self.step is None:
            c = self._piece(z, "two_e")
        else:
            c = mgr.and_exists(self._piece(z, "two"), self._piece(z, "one"), [v.b_next])
        # CPre is taken inside Close (the initial blocks (x0, a0, a0, 1) when N_min > 1 among it):
        # compose restricts each hold count's part to `among`, its spec paths too
        within = self.close if among is None else among
        out = self.model.compose(c, self.n_values, within, lambda at: self._one_block(z, at, False))
        if among is None or out == mgr.false or (among & z) != mgr.false:
            return out
        if not (self._layers and (self._layers[-1][0] | self._layers[-1][1]) == z):
            self._layers = []  # not the next step of the same attractor: start again
        self._layers.append((z, out, self._pairs(z, out)))
        return out

    #: the loops `fixpoint` runs by frontier with `touching`: none, measured slower on the coarse
    #: loops a and b's safety games (1.3x-2.2x) and the pendulum's reach (1.1x-1.4x) and Buchi
    #: (1.0x-1.1x) games: its pre-image costs more than the smaller `among` saves, `cpre`'s
    #: pieces at the tube point being the images of all of `z` either way
    frontier = ()

    def touching(self, s: BDD) -> BDD:
        """The entries of `Close` with a move (some input `b'`, hold count `N'` and spec path
        `p'` in `Post(p)`) whose successor lies in `s`: `fixpoint`'s frontier. `CPre`'s pieces
        with `exists N' >= 2` for `forall` and `exists b'` taken on each of `A`, `B` apart
        (`exists b'. A or B`), composed at the tube point as `cpre` is."""
        mgr, v, maps = self.manager, self.model.vars, self.model.maps
        x_next = list(v.x_next)
        k = self._k(s)
        c = c1 = mgr.false
        if self.model.n_max >= 2:  # A: a successor with N' >= 2 (H with exists N')
            h = mgr.exist([v.b_next], mgr.swap(mgr.exist([v.n_next], self.hold_range & k), {v.a_next: v.b}))
            c = mgr.and_exists(maps[2], h, x_next)
            c1 = mgr.and_exists(self.model.map_from_x(1), h, x_next)
        if self.step is not None:  # B: the successor with N' = 1, from the tube end
            m = mgr.exist([v.b_next], self._m(k))
            c |= mgr.and_exists(maps[1], m, x_next)
            c1 |= mgr.swap(m, dict(zip(v.x_next, v.x)))
        return self.model.compose(c, self.n_values, None, c1) & self.close
