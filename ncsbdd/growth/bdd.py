"""The growth-bound game (DESIGN.md Sec. 4b) on BDDs: successor boxes as interval relations.

Variables: per state dimension `x_d` and `x'_d` (interleaved), the held input `b` and the
chosen input `u` (NCS only: the ideal network's state is `x`), and the entry's spec state `q`
with `q'` (`q = n_q`: the virtual `q_init`). With `Succ_N(x, b, x')` "the cell `x'` meets the
step of `B_N` under `b`" and `In_N(x, b)` "that step lies inside the grid's cells",

    Succ_N = AND_d R_{N,d},  R_{N,d} = OR_{(l, h)} Sel_{d,l,h}(x, b) and l <= x'_d - x_d <= h and
                                                 -l <= x_d <= shape_d - 1 - h

built from the integer corners of `abstraction.py` in bulk: `Sel` is the set of read-grid
points and inputs whose offsets are `(l, h)` (a few distinct pairs per dimension), the
difference interval a relation on one axis. No successor cell of any state is listed, and the
conjunction is never formed: `R_{N,d}` reads `x_d, x'_d` and the read coordinates and input
only, so `exists x'. Succ_N and B(x')` is a chain of relational products (`and_exists`), one
axis at a time, top axis first (measured on SCOTS's vehicle: 4.4x faster than one product
with the monolithic relation). The tube boxes' label conditions are per-coordinate conditions
too, decided on the factored arrays (per read-grid point, input and free-axis index). Then,
in the quantifier order of Sec. 4b, with `Z_{q'}(x, b)` the entries of `Z` at spec state `q'`,

    W_N^{q',m}(q, x, b) = OR_{p in Paths_N(q), not final, last(p) = q', marked(p) = m} matched_p(x, b)
    F_N(q, x, b)        = OR_{p in Paths_N(q), final} matched_p(x, b)
    Good_N^{q',m}(x, b, u) = In_N and not exists x'. Succ_N and not T^m_{q'}(x', u)
    enabled(Z, marked)  = AND_N F_N or OR_{q',m} W_N^{q',m} and Good_N^{q',m}
    CPre(Z, marked)     = exists u. enabled(Z, marked)

(`T^m = Z`, or `Z | marked` for the marked paths `m` when `marked` is given: `fixpoint`'s
marked moves, Buchi's accepting and persistence's staying paths.) (ideal network: `N = 1`, the
successor box under `u`, `Z_{q'}(x')`; with one hold count `exists u` goes inside:
`CPre = F or OR_{q',m} W^{q',m} and exists u. Good^{q',m}`, and the `(q, x, u)` set is formed
only for the entries that join, for the controller).
"""

from __future__ import annotations

import numpy as np

from ..bdd import BDD, Manager
from ..spec.resolve import spec_columns
from ..spec.labels import TOLERANCE
from .abstraction import GrowthArrays
from .labels import where_holds
from .game import spec_paths

__all__ = ["BddGrowthGame", "ORDERS"]


def _same(a: BDD | None, b: BDD | None) -> bool:
    """Two optional sets are the same (None only as None)."""
    return a is None and b is None or a is not None and b is not None and a == b

#: "factored" (the default): the inputs `b, u`, then the coordinates the flow reads, then the
#: free ones (`x_d, x'_d` interleaved per dimension), then `q, q'`: the offsets of a box depend
#: on the inputs and the read coordinates only; "interleaved": every dimension in its own
#: order, inputs and spec states below; "inputs_first": as "interleaved" with the inputs on
#: top; "blocked": all x above all x'
ORDERS = ("factored", "interleaved", "inputs_first", "blocked")
#: CUDD's computed table at most 2**18 entries (8 MB); garbage collected once the unique table
#: holds 50,000 slots (`Manager.limit_memory`)
CACHE_ENTRIES, LOOSE_UP_TO = 1 << 18, 50_000


class BddGrowthGame:
    """Sec. 4b's game on BDDs, with the set protocol of `synthesis/fixpoint.py`.

    Parameters
    ----------
    arrays : GrowthArrays
    problem : Problem
    automaton : Automaton
    theta_s : float
        Point labels hold within `theta_s`.
    order : str
        The variable order, one of `ORDERS`.

    Notes
    -----
    An attractor asks `cpre(Y, among)` for the entries outside `Y` only, and only those are
    computed (`_joining`). In a reach game `cpre` keeps, for the entries that join, their
    enabled inputs at that same `Z`, all layers' in one union (`strategy` reads it), so the
    controller costs no second pass and no BDD per layer. The manager's computed table is
    bounded and dead nodes are collected early (`CACHE_ENTRIES`, `LOOSE_UP_TO`).
    """

    #: the loops `fixpoint` runs by frontier with `touching`: none, measured slower on SCOTS's
    #: vehicle (reach, 475 layers: 2x) and DC-DC (safety 3x, persistence 2.2x-4.2x, recurrence
    #: 1.2x): the pre-image of the newest layer costs as much as `cpre`'s image of `not Z`,
    #: which the frontier does not shrink unless `restrict`, and CUDD's computed table makes
    #: the unrestricted image cheap from one iteration to the next (benchmarks/README.md)
    frontier = ()
    #: the spec kinds (`Automaton.kind`) whose `cpre(Z, among)` restricts its image of `not Z`
    #: to the states of `among` (`_image`; the instance's `restrict`), measured: persistence
    #: (SCOTS's DC-DC, 0.6x-0.75x); not reach (the vehicle, 14x slower), Buchi (the recurrence
    #: vehicle 2x slower, DC-DC 0.85x-1.0x) nor safety (the DC-DC, below)
    RESTRICT_KINDS = ("persist",)

    def __init__(self, arrays: GrowthArrays, problem, automaton, theta_s: float, order: str = "factored"):
        cols = spec_columns(automaton, problem.plant.state_names)
        self.arrays, self.automaton, self.theta_s = arrays, automaton, float(theta_s)
        self.cols = list(cols)
        self.n_q = len(automaton.states)
        self.paths = spec_paths(automaton, arrays.n_range)
        self.mgr = mgr = Manager()
        self._offsets: dict[tuple[int, int, int], BDD] = {}
        # a bounded computed table and a prompt garbage collection: on SCOTS's vehicle the
        # same speed, 153 -> 38 MB (benchmarks/README.md)
        mgr.limit_memory(cache_entries=CACHE_ENTRIES, loose_up_to=LOOSE_UP_TO)
        self._declare(order)
        a = arrays
        gx = a.grid_x
        self.shape = np.asarray(gx.shape, dtype=np.int64)
        self.read = ~np.asarray(a.free, dtype=bool)
        sub = tuple(int(s) for s in self.shape[self.read]) or (1,)
        n_r = a.lo_off.shape[0]
        self.r_k = np.stack(np.unravel_index(np.arange(n_r), sub), axis=-1) if self.read.any() \
            else np.zeros((n_r, 0), np.int64)  # read coordinates (0-based) of each read-grid point
        ideal = a.ideal
        self.domain = mgr.box(self.x, [0] * gx.dim, (self.shape - 1).tolist())
        self.valid_u = mgr.valid(self.u)
        self.state_ok = self.domain if ideal else self.domain & mgr.valid(self.b)
        q_ok = mgr.range(self.q, 0, self.n_q)
        self._close = self.state_ok & q_ok
        self.rel, self.inside = {}, {}
        for n in ([1] if ideal else a.n_range):
            self.rel[n], self.inside[n] = self._successor_box(n - 1, self.u if ideal else self.b)
        # the axes top first: `exists x'` one axis at a time in this order (`_good`)
        self.axes = sorted(range(gx.dim), key=lambda d: mgr.level_of(self.x_next[d].bits[0]))
        self.w, self.f, self.matched = {}, {}, {}
        self._build_paths()
        # a reach or Buchi game: keep the joining entries' inputs (an attractor's layers)
        self._record = bool(automaton.final or automaton.accept)
        self.restrict = automaton.kind in self.RESTRICT_KINDS
        # the record of one attractor run: its layers and the union of their enabled pairs
        self._chain: dict | None = None
        self._last = None  # (z, marked, goods, among they are exact at) of the last `cpre`
        # per (hold count, target) the last `Z_{q'}` and its `_bad`: the nested fixed points ask
        # again at the same target (Buchi's Z through an attractor, persistence's X through its
        # inner loop, the spec states an attractor's layer does not touch)
        self._bads: dict = {}
        self._valid_in = {n: self.valid_u & inside for n, inside in self.inside.items()}

    # ---- variables ---------------------------------------------------------------------------

    def _declare(self, order: str) -> None:
        if order not in ORDERS:
            raise ValueError(f"order must be one of {ORDERS}, got {order!r}")
        mgr, a = self.mgr, self.arrays
        shape = a.grid_x.shape
        xs = [[(f"x{d}", s), (f"x{d}'", s)] for d, s in enumerate(shape)]
        if order == "blocked":
            xs = [[(f"x{d}", s)] for d, s in enumerate(shape)] + [[(f"x{d}'", s)] for d, s in enumerate(shape)]
        inputs = [[("b", a.n_u), ("u", a.n_u)]] if not a.ideal else [[("u", a.n_u)]]
        qs = [[("q", self.n_q + 1), ("q'", self.n_q + 1)]]
        if order == "factored":
            read = ~np.asarray(a.free, dtype=bool)
            xs = [xs[d] for d in range(len(shape)) if read[d]] + [xs[d] for d in range(len(shape)) if not read[d]]
        mgr.declare(inputs + xs + qs if order in ("inputs_first", "factored") else xs + inputs + qs)
        v = mgr.vector
        self.x = [v(f"x{d}") for d in range(len(shape))]
        self.x_next = [v(f"x{d}'") for d in range(len(shape))]
        self.u, self.b = v("u"), (None if a.ideal else v("b"))
        self.q, self.q_next = v("q"), v("q'")

    @property
    def entry_vectors(self) -> list:
        return [self.q, *self.x] + ([] if self.arrays.ideal else [self.b])

    # ---- relations from the arrays, in bulk ----------------------------------------------------

    def _sel(self, mask: np.ndarray, input_vec) -> BDD:
        """`(x_read, input)` with `mask[r, v]` (shape (n_r, n_u)), over the read coordinates;
        `input_vec` None: `mask[r]` (shape (n_r,)), over the read coordinates only."""
        reads = [x for x, rd in zip(self.x, self.read) if rd]
        if input_vec is None:
            return self.mgr.from_tuples(reads, self.r_k[np.flatnonzero(mask)]) if reads else \
                (self.mgr.true if mask.any() else self.mgr.false)
        r, v = np.nonzero(mask)
        return self.mgr.from_tuples([*reads, input_vec], np.hstack([self.r_k[r], v[:, None]]))

    def _per_axis(self, cond: np.ndarray, d: int, input_vec) -> BDD:
        """`cond[r, v, k]` over `(x_read, input, x_d)` for a free coordinate `d` (k along its
        axis); `input_vec` None: `cond[r, k]`, over `(x_read, x_d)`.

        A box's label test along a free axis holds on an interval of `k` (the centre moves with
        `k`, the radius does not): the relation is built as `OR_{(f, l)} Sel_{f,l} and
        f <= x_d <= l` over the few distinct intervals, not from one row per `(r, v, k)`."""
        mgr = self.mgr
        hit = cond.any(axis=-1)
        size = cond.shape[-1]
        first = np.argmax(cond, axis=-1)
        last = size - 1 - np.argmax(cond[..., ::-1], axis=-1)
        if not np.array_equal(cond.sum(axis=-1), np.where(hit, last - first + 1, 0)):  # not intervals
            reads = [x for x, rd in zip(self.x, self.read) if rd]
            idx = np.nonzero(cond)
            cols = [self.r_k[idx[0]]] + [i[:, None] for i in idx[1:]]
            vecs = [*reads] + ([] if input_vec is None else [input_vec]) + [self.x[d]]
            return mgr.from_tuples(vecs, np.hstack(cols))
        out = mgr.false
        pairs = np.unique(np.stack([first[hit], last[hit]], axis=1), axis=0)
        for f, l in pairs.tolist():
            out |= self._sel(hit & (first == f) & (last == l), input_vec) & mgr.range(self.x[d], f, l)
        return out

    def _offset(self, d: int, lo: int, hi: int) -> BDD:
        """`lo <= x'_d - x_d <= hi` on the axis of dimension `d`, both in the grid (built once
        per band: the boxes of every sample and input share a few)."""
        band = self._offsets.get((d, lo, hi))
        if band is None:
            band = self._offsets[d, lo, hi] = self._band(d, lo, hi)
        return band

    def _band(self, d: int, lo: int, hi: int) -> BDD:
        size = int(self.shape[d])
        k = np.arange(size)
        rows = [np.stack([k, k + o], axis=1) for o in range(max(lo, -size + 1), min(hi, size - 1) + 1)]
        rows = np.concatenate(rows) if rows else np.zeros((0, 2), np.int64)
        rows = rows[(rows[:, 1] >= 0) & (rows[:, 1] < size)]
        return self.mgr.from_tuples([self.x[d], self.x_next[d]], rows)

    def _successor_box(self, j: int, input_vec) -> tuple[list, BDD]:
        """`([R_d], In)` of the boxes `B_{j+2}` (`lo_off[:, :, j]`) under `input_vec`: per
        dimension the relation of `x_d` and `x'_d` (`Succ` is their conjunction)."""
        mgr, a = self.mgr, self.arrays
        succ, inside = [], mgr.true
        for d in range(a.grid_x.dim):
            lo, hi = a.lo_off[:, :, j, d].astype(np.int64), a.hi_off[:, :, j, d].astype(np.int64)
            size = int(self.shape[d])
            pairs = np.unique(np.stack([lo.ravel(), hi.ravel()], axis=1), axis=0)
            rel, ok = mgr.false, mgr.false
            for l, h in pairs.tolist():
                k_lo, k_hi = max(0, -l), size - 1 - h
                if k_lo > k_hi or h < l:  # the box never lies in the grid (or the flow failed)
                    continue
                sel = self._sel((lo == l) & (hi == h), input_vec) & mgr.range(self.x[d], k_lo, k_hi)
                ok |= sel
                rel |= sel & self._offset(d, l, h)
            if d in a.wrap:  # a periodic coordinate: the second interval (inside by construction)
                lo2, hi2 = a.wrap[d][0][:, :, j].astype(np.int64), a.wrap[d][1][:, :, j].astype(np.int64)
                has = lo2 <= hi2
                for l, h in np.unique(np.stack([lo2[has], hi2[has]], axis=1), axis=0).tolist():
                    rel |= self._sel(has & (lo2 == l) & (hi2 == h), input_vec) & self._offset(d, l, h)
            succ.append(rel)
            inside &= ok
        return succ, inside

    def successors(self, n: int) -> BDD:
        """The monolithic `Succ_N(x, b, x')` (for inspection; the game never forms it)."""
        out = self.mgr.true
        for r in self.rel[n]:
            out &= r
        return out

    def _tube_box(self, i: int, q: int) -> BDD:
        """Box `B_i` (1-based) of `(x, b)` inside the label of `q` and inside the grid's cells."""
        key = (i, q)
        if key in self.matched:
            return self.matched[key]
        mgr, a = self.mgr, self.arrays
        gx, label = a.grid_x, self.automaton.labels[q]
        if label.is_point:
            p = np.asarray(label.point)
            lo, hi, avoid = p - self.theta_s, p + self.theta_s, ()
        else:
            lo, hi, avoid = np.asarray(label.lo), np.asarray(label.hi), label.avoid
        n_r, n_u = a.lo_off.shape[:2]
        in_vec = self.u if self.b is None else self.b
        # centre c = k mu + delta[r, v] per coordinate, radius rad[v]; evaluated per read-grid
        # point r and input v, and along the axis where the coordinate is free
        k_read = np.zeros((n_r, gx.dim), dtype=np.int64)
        k_read[:, self.read] = self.r_k

        def centre_radius(d: int):
            """(n_r, n_u, K) centres and (1, n_u, 1) radii of coordinate d; K the axis or 1."""
            k = (np.arange(self.shape[d])[None, None, :] if not self.read[d] else k_read[:, d][:, None, None])
            point = (k + gx.k_lo[d]).astype(float) * gx.mu[d]
            if i == 1:  # the cell widened by the measurement error
                return np.broadcast_to(point, (n_r if self.read[d] else 1, 1, point.shape[2])), \
                    np.full((1, 1, 1), a.radius[0, 0, d])
            return point + a.delta[:, :, i - 2, d][:, :, None], a.radius[:, i - 1, d][None, :, None]

        def conditions(test) -> BDD:
            """AND over the label coordinates of `test(c, r, j)` (j: the label's index of d)."""
            u = mgr.true
            for j, d in enumerate(self.cols):
                c, r = centre_radius(d)
                if i == 1:  # the cell itself: no input reads it
                    ok = np.broadcast_to(test(c, r, j), (n_r, 1, c.shape[2]))[:, 0]
                    u &= self._sel(ok[:, 0], None) if self.read[d] else self._per_axis(ok, d, None)
                    continue
                ok = np.broadcast_to(test(c, r, j), (n_r, n_u, c.shape[2]))
                u &= self._sel(ok[:, :, 0], in_vec) if self.read[d] else self._per_axis(ok, d, in_vec)
            return u

        u = conditions(lambda c, r, j: (c - r >= lo[j] - TOLERANCE) & (c + r <= hi[j] + TOLERANCE))
        for a_lo, a_hi in avoid:
            u &= ~conditions(lambda c, r, j: (c - r <= a_hi[j] + TOLERANCE) & (c + r >= a_lo[j] - TOLERANCE))
        if not label.is_point and label.where:
            u &= self._where_rows(i, label, u)
        if i >= 2:
            u &= self.inside_box(i - 1)
        u &= self.state_ok if self.b is not None else self.domain
        self.matched[key] = u
        return u

    def _where_rows(self, i: int, label, within: BDD) -> BDD:
        """The states `(x, b)` of `within` whose box `B_i` satisfies the label's where conditions
        (`labels.where_holds`): they read several coordinates at once, so the rows are tested
        on the arrays, only where `within` (the box part of the label) holds, and built in bulk."""
        mgr, a = self.mgr, self.arrays
        vecs = self.x if (i == 1 or self.b is None) else [*self.x, self.b]
        rows = mgr.to_tuples(within & (self.domain if i == 1 else mgr.true), vecs)
        if not rows.size:
            return mgr.false
        gx = a.grid_x
        xi = np.ravel_multi_index(tuple(rows[:, :gx.dim].T), gx.shape)
        if i == 1:
            c, r = a.centres(1, xi, 0), np.broadcast_to(a.radius[0, 0], (xi.size, gx.dim))
        else:
            v = rows[:, gx.dim] if self.b is not None else np.zeros(xi.size, np.int64)
            c, r = a.centres(i, xi, v), a.radius[v, i - 1]
        ok = where_holds(label, c[:, self.cols], r[:, self.cols])
        return mgr.from_tuples(vecs, rows[ok])

    def inside_box(self, j: int) -> BDD:
        """The step `B_{j+1}` of `(x, b)` lies inside the grid's cells."""
        if ("in", j) not in self.matched:
            self.matched["in", j] = self._successor_box(j - 1, self.b)[1]
        return self.matched["in", j]

    def path_bdd(self, n: int, p: int) -> BDD:
        """`matched_p(x, b)`: every tube box of the path's states inside its label."""
        key = ("path", n, p)
        if key not in self.matched:
            u = self.mgr.true
            for i, q in enumerate(self.paths[n]["states"][p], start=1):
                u &= self._tube_box(i, int(q))
            self.matched[key] = u
        return self.matched[key]

    def _build_paths(self) -> None:
        """`F_N(q, x, b)` and, per last spec state `q'` and mark `m` of the path, `W_N^{q', m}(q, x, b)`
        (keyed `(q', m)`: a marked path's successors may lie in `z | marked`, `cpre`)."""
        mgr = self.mgr
        for n in self.rel:
            info = self.paths[n]
            w, f = {}, mgr.false
            for q in range(self.n_q + 1):
                at_q = mgr.equal_const(self.q, q)
                for p in info["starts"][q]:
                    m = at_q & self.path_bdd(n, int(p))
                    if info["final"][p]:
                        f |= m
                    else:
                        key = (int(info["states"][p, -1]), bool(info["marked"][p]))
                        w[key] = w.get(key, mgr.false) | m
            self.w[n], self.f[n] = w, f

    # ---- the set protocol --------------------------------------------------------------------

    @property
    def manager(self) -> Manager:
        return self.mgr

    @property
    def close(self) -> BDD:
        return self._close

    @property
    def false(self) -> BDD:
        return self.mgr.false

    @property
    def final(self) -> BDD:
        """No entry is final: a matched final path ends the game inside `cpre` (Sec. 4b)."""
        return self.mgr.false

    @property
    def accept(self) -> BDD:
        """No entry is accepting: a matched accepting path marks its move (Sec. 4b)."""
        return self.mgr.false

    def _moves(self) -> dict:
        """The renaming of an entry's `(x, b)` to a successor's `(x', u)`."""
        moves = dict(zip(self.x, self.x_next))
        if self.b is not None:
            moves[self.b] = self.u
        return moves

    def _image(self, n: int, s: BDD, care: BDD | None = None) -> BDD:
        """`exists x'. Succ_N(x, b, x') and s(x', u)` over `(x, b, u)`, one axis at a time, top
        axis first, the first relation restricted to the states `care` (x, b) when given (the
        product is exact there and empty elsewhere)."""
        mgr = self.mgr
        for i, d in enumerate(self.axes):
            rel = self.rel[n][d] if care is None or i else self.rel[n][d] & care
            s = mgr.and_exists(rel, s, [self.x_next[d]])
        return s

    def _bad(self, n: int, zq: BDD, care: BDD | None = None) -> BDD:
        """`exists x'. Succ_N and not Z_{q'}(x', u)` over `(x, b, u)` of `Z_{q'}(x, b)`
        (`Good_N^{q'}` is `In_N` and not this), exact at the states `care` (all when None)."""
        return self._image(n, ~self.mgr.swap(zq, self._moves()), care)  # zq reads neither x' nor u

    def touching(self, s: BDD) -> BDD:
        """The entries `(q, x, b)` with a move (some input, hold count and path of `q` that
        does not end final) with a successor in `s` (`fixpoint`'s frontier): per hold count and
        last spec state `q'` of a path, `exists x', u. Succ_N and s_{q'}(x', u)`. A superset:
        neither the path's match nor `In_N` is asked."""
        mgr, out, at = self.mgr, self.mgr.false, {}
        for n, w in self.w.items():
            for (last, _), wl in w.items():
                if last not in at:
                    sq = mgr.and_exists(s, mgr.equal_const(self.q, last), [self.q])
                    at[last] = mgr.false if sq == mgr.false else mgr.swap(sq, self._moves())
                if at[last] != mgr.false:
                    out |= wl & mgr.exist([self.u], self._image(n, at[last]))
        return out

    def _goods(self, z: BDD, marked: BDD | None = None, among: BDD | None = None) -> dict:
        """`_bad` for every hold count and every (last spec state, mark) of a path (not yet
        `Good`): a marked path's target is `z | marked`; exact at the states of the entries of
        `among` whose paths end there (all when None): a `_bad` kept for the same target holds
        when it was made for at least those states."""
        mgr, out, at = self.mgr, {}, {}
        zm = z if marked is None else z | marked
        care: dict = {}
        for n, w in self.w.items():
            for key, wl in w.items():
                last, m = key
                target = (last, m and marked is not None)
                if target not in at:
                    at[target] = mgr.and_exists(zm if target[1] else z, mgr.equal_const(self.q, last), [self.q])
                if among is not None:
                    here = mgr.exist([self.q], wl & among)
                    care[n, target] = care.get((n, target), mgr.false) | here
        for n, w in self.w.items():
            for key in w:
                target = (key[0], key[1] and marked is not None)
                c = care.get((n, target)) if among is not None else None
                kept = self._bads.get((n, target))
                if kept is None or kept[0] != at[target] or \
                        (kept[1] is not None and (c is None or (c & ~kept[1]) != mgr.false)):
                    kept = self._bads[n, target] = (at[target], c, self._bad(n, at[target], c))
                out[n, key] = kept[2]
        return out

    def _enabled_from(self, goods: dict, entries: BDD | None = None) -> BDD:
        """`enabled(Z)` from its goods, restricted to `entries` (q, x, b) when given."""
        mgr = self.mgr
        out = self.valid_u if entries is None else self.valid_u & entries
        for n, w in self.w.items():
            f = self.f[n] if entries is None else self.f[n] & entries
            per_n = f
            for key, wl in w.items():
                wl = wl if entries is None else wl & entries
                per_n |= (wl & self.inside[n]) & ~goods[n, key]
            out &= per_n
        return out

    def enabled(self, z: BDD, among: BDD | None = None, marked: BDD | None = None) -> BDD:
        """`(q, x, b, u)`: the inputs `u` whose every hold count keeps the play in `z` (by a
        marked path, in `z | marked`), at the entries of `among` only (all when None)."""
        last = self._last
        same = last is not None and last[0] == z and (last[1] is None) == (marked is None) \
            and (marked is None or last[1] == marked) \
            and (last[3] is None or among is not None and (among & ~last[3]) == self.mgr.false)
        goods = last[2] if same else self._goods(z, marked)
        return self._enabled_from(goods, among)

    def _joining(self, goods: dict, fresh: BDD) -> tuple[BDD, BDD | None]:
        """`(cpre(z) and fresh, their enabled pairs)`: the entries of `fresh` (in `close`, none
        in `z`) that `exists u. enabled(z)` adds, every product restricted to them (on SCOTS's
        vehicle 1.3x faster than the whole `cpre`); the pairs only in a reach game."""
        mgr = self.mgr
        if len(self.w) != 1:
            pairs = self._enabled_from(goods, fresh)
            return mgr.exist([self.u], pairs), (pairs if self._record else None)
        (n, w), = self.w.items()
        joined = self.f[n] & fresh
        pairs = joined & self.valid_u if self._record else None
        for key, wl in w.items():
            wl = wl & fresh
            care = self._valid_in[n] & mgr.exist([self.q], wl)  # (x, b) that may join, u valid
            if pairs is None:
                joined |= wl & mgr.and_exists(care, ~goods[n, key], [self.u])
                continue
            ok = care & ~goods[n, key]  # (x, b, u); q, the lowest vector, joins after
            joined |= wl & mgr.exist([self.u], ok)
            pairs |= wl & ok
        return joined, pairs

    def cpre(self, z: BDD, among: BDD | None = None, marked: BDD | None = None) -> BDD:
        """`exists u. enabled(z, marked)` (within `among` when given); with one hold count without
        forming `enabled(z)`, and for an `among` outside `z` (an attractor's step) only there."""
        mgr = self.mgr
        joining = among is not None and (among & z) == mgr.false
        # the goods exact at `among` only: an attractor's step, or a game that records no
        # layers (a reach game's whole-`cpre` records the entries joining anywhere)
        within = among if self.restrict and among is not None and (joining or not self._record) else None
        goods = self._goods(z, marked, within)
        self._last = (z, marked, goods, within)
        if joining:
            out, pairs = self._joining(goods, self._close & among)
            joined = out
        else:
            if len(self.w) == 1:
                (n, w), = self.w.items()
                out = self.f[n]
                for key, wl in w.items():  # exists u. valid and In and not bad
                    wl = wl if within is None else wl & within
                    out |= wl & mgr.and_exists(self._valid_in[n], ~goods[n, key], [self.u])
            else:
                out = mgr.exist([self.u], self._enabled_from(goods, within))
            joined = self._close & out & ~z
            pairs = self._enabled_from(goods, joined) if self._record else None
            out = out if among is None else out & among
        if self._record:
            self._keep(z, marked, joined, pairs)
        return out

    def _keep(self, z: BDD, marked: BDD | None, joined: BDD, pairs: BDD) -> None:
        """Record the entries that join at `z` (and `marked`) and their enabled pairs there (the
        strategy's layer) into one union; a `z` that does not continue the record starts a new
        one."""
        mgr, chain = self.mgr, self._chain
        if chain is None or chain["top"] != z or not _same(chain["marked"], marked):
            chain = self._chain = {"start": z, "layers": [], "pairs": mgr.false, "top": z, "marked": marked}
        if joined != mgr.false:
            chain["layers"].append(joined)
            chain["pairs"] |= pairs
            chain["top"] = z | joined

    def strategy(self, rules: list) -> BDD:
        """The maximal controller as pairs `(q, x, b, u)`, as `fixpoint.strategy` defines it:
        the union of `layer & enabled(target, marked)` over the `(target, layer, marked)` of
        `rules` (`fixpoint.rules` of the solved game), the layers an attractor's steps found
        read from what `cpre` kept."""
        mgr = self.mgr
        todo = list(rules)
        controller = mgr.false
        chain = self._chain
        if chain is not None and chain["layers"]:
            tail = todo[len(todo) - len(chain["layers"]):]
            if len(tail) == len(chain["layers"]) and tail[0][0] == chain["start"] \
                    and all(a == layer and _same(m, chain["marked"])
                            for a, (_, layer, m) in zip(chain["layers"], tail)):
                todo, controller = todo[:len(todo) - len(tail)], chain["pairs"]
        for target, layer, marked in todo:
            if layer != mgr.false:
                controller |= self.enabled(target, layer, marked)
        return controller

    def entries_of_input(self, controller: BDD, v: int) -> np.ndarray:
        """Entry indices (as `dense`) of the pairs `(entry, v)` of a set of pairs, one input
        at a time (the rows of one input, not of all, are in memory at once)."""
        mgr = self.mgr
        return self.dense(mgr.and_exists(controller, mgr.equal_const(self.u, v), [self.u]))

    # ---- reading back ------------------------------------------------------------------------

    def dense(self, u: BDD) -> np.ndarray:
        """Entry indices `q * n_s + s` (the explicit game's) of a set of entries, sorted; read
        one spec state at a time (`s`: the mixed-radix index of `(x, b)`, as the grid's flat
        index times `n_u` plus `b`)."""
        mgr, n_s = self.mgr, self.arrays.n_states
        out = [mgr.to_indices(mgr.and_exists(u, mgr.equal_const(self.q, q), [self.q]), self.entry_vectors[1:])
               + q * n_s for q in range(self.n_q + 1)]
        return np.concatenate(out)
