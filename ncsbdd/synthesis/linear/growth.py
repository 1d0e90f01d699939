"""The growth-bound model's linear-time games: the ideal network by counters over stored pre-images,
the NCS by box ANDs of packed input words, layer by layer over the states still open."""

from __future__ import annotations

from typing import Callable

import numpy as np

from ...errors import ParameterError
from .common import _BIG, _noop, _pack, _ranges


class GrowthIdealSolver:
    """The ideal network's game of `growth.game.GrowthGame` (DESIGN.md Sec. 4b, `N = 1`) solved
    in time linear in its transitions.

    The entry `(q, xi)` is won at rank `k` by an input `u` when some successor `q'` of `q` has
    the cell of `xi` inside its label and either is final or the successor box of `(xi, u)` lies
    in the grid with every cell in `Y_{<k}` at `q'`.

    Parameters
    ----------
    game : GrowthGame
        Its arrays, spec paths and matched paths (the sets are not used).
    """

    def __init__(self, game):
        a = game.arrays
        if not a.ideal:
            raise ParameterError("synthesize", "solver", "the linear growth solver takes the ideal "
                                 "network only; use solver='sweep'")
        self.game, self.arrays = game, a
        self.n_q, self.n_s, self.n_u, self.words = game.n_q, game.n_s, game.n_u, game.words
        paths = game.paths[1]
        self.last = paths["states"][:, -1].astype(np.int64)
        self.final = np.asarray(paths["final"], dtype=bool)
        self.matched = game.matched[1]  # (P, n_x)
        self.in_start = np.zeros((self.n_q + 1, self.last.size), dtype=bool)
        for q, starts in enumerate(paths["starts"]):
            self.in_start[q, starts] = True
        #: spec states whose sets a non-final path's successors must lie in: one counter each
        self.counted = sorted({int(self.last[p]) for p in range(self.last.size) if not self.final[p]})
        self._grid()
        self._stencil()
        self._counters()

    # ---- construction ------------------------------------------------------------------------

    def _grid(self) -> None:
        """The move space: cells on a grid padded along the free coordinates, so that a source
        `target - offset` is never off the grid (padding moves never qualify); per (read point,
        input) whether the box can lie in the grid at all, and its volume."""
        a = self.arrays
        shape = np.asarray(a.grid_x.shape, dtype=np.int64)
        lo, hi = a.lo_off[:, :, 0], a.hi_off[:, :, 0]  # (n_r, n_u, n) int32
        read = ~np.asarray(a.free, dtype=bool)
        if read.all():  # every cell is its own read point
            k_read = a.k_cells
        else:
            k_read = np.zeros((lo.shape[0], shape.size), dtype=np.int32)
            k_read[a.r_index] = a.k_cells  # each read point's read coordinates (free ones unused)
        ok = np.ones(lo.shape[:2], dtype=bool)
        volume = np.ones(lo.shape[:2], dtype=np.int64)
        for d in range(shape.size):  # a flow that is not finite has corners far out (abstraction)
            lo_d, hi_d = lo[:, :, d], hi[:, :, d]
            ok &= (lo_d > -_BIG) & (hi_d < _BIG) & (lo_d <= hi_d)
            if read[d]:  # off the grid along a read coordinate: so for every cell of the read point
                ok &= (k_read[:, d:d + 1] + lo_d >= 0) & (k_read[:, d:d + 1] + hi_d <= shape[d] - 1)
            volume *= hi_d - lo_d + 1 + (np.maximum(a.wrap[d][1][:, :, 0] - a.wrap[d][0][:, :, 0] + 1, 0)
                                          if d in a.wrap else 0)  # a periodic coordinate's second interval
        margin = np.zeros((2, shape.size), dtype=np.int64)  # padding before and after, per dimension
        for d in np.flatnonzero(~read):
            if ok.any():
                margin[0, d] = max(int(np.where(ok, hi[:, :, d], 0).max()), 0)
                margin[1, d] = max(int(-np.where(ok, lo[:, :, d], 0).min()), 0)
        padded = shape + margin.sum(axis=0)
        self.strides = np.cumprod((1,) + tuple(padded[:0:-1]))[::-1].astype(np.int64)
        self.n_p = int(np.prod(padded))
        if read.all():  # no padding: the padded index is the cell's own
            self.pad = self.unpad = np.arange(a.n_x, dtype=np.int64)
        else:
            self.pad = (a.k_cells + margin[0].astype(np.int32)) @ self.strides  # (n_x,) padded index
            self.unpad = np.full(self.n_p, -1, dtype=np.int64)
            self.unpad[self.pad] = np.arange(a.n_x)
        self.lo, self.hi, self.ok, self.k_read, self.read, self.shape = lo, hi, ok, k_read, read, shape
        self.volume = np.where(ok, volume, 0)  # (n_r, n_u)

    def _stencil(self) -> None:
        """Per read point of a target, the moves whose box holds it, as `move - target * n_u`
        (`rel`, CSR by `indptr`): from every (read point, input, offset in its box), listed per
        box shape and offset, so that each numpy call is a whole array of pairs."""
        a, n = self.arrays, self.shape.size
        read_shape = tuple(int(s) for s in self.shape[self.read]) or (1,)
        read_strides = np.zeros(n, dtype=np.int64)
        read_strides[self.read] = np.cumprod((1,) + read_shape[:0:-1])[::-1]
        pairs = np.flatnonzero(self.ok.ravel())
        lo, ext, rows = [], [], []
        for b_lo, b_hi, present in a.boxes(0, wide=False):  # one, or more on periodic coordinates
            p = pairs if present is None else pairs[present.ravel()[pairs]]
            lo.append(b_lo.reshape(-1, n)[p])
            ext.append(b_hi.reshape(-1, n)[p] - lo[-1])
            rows.append(p)
        pairs, lo, ext = (rows[0], lo[0], ext[0]) if len(rows) == 1 else \
            (np.concatenate(rows), np.concatenate(lo), np.concatenate(ext))  # (rows, n)
        r, u = np.divmod(pairs, self.n_u)
        base_key = np.zeros(pairs.size, dtype=np.int64)  # the target read point of the box's first cell
        base_rel = u.copy()  # and the move relative to it
        shape_key = np.zeros(pairs.size, dtype=np.int64)
        dims = ext.max(axis=0, initial=0).astype(np.int64) + 1
        for d in range(n):
            if self.read[d]:
                base_key += (self.k_read[r, d] + lo[:, d]) * read_strides[d]
            base_rel -= lo[:, d] * (self.strides[d] * self.n_u)
            shape_key = shape_key * dims[d] + ext[:, d]
        del lo, ext, r, u
        order = np.argsort(shape_key.astype(np.uint16) if dims.prod() < 1 << 16 else shape_key, kind="stable")
        cuts = np.flatnonzero(np.diff(shape_key[order])) + 1
        # (key, rel) packed in one int64 each, written in place: one array of the transitions
        packed = np.empty(int(self.volume.sum()), dtype=np.int64)
        at = 0
        for rows in np.split(order, cuts) if order.size else []:  # a few box shapes
            e = np.array(np.unravel_index(int(shape_key[rows[0]]), tuple(dims))) + 1
            bk, br = base_key[rows] << 32, base_rel[rows]
            for off in np.ndindex(*e):
                off = np.asarray(off, dtype=np.int64)
                out = packed[at:at + rows.size]
                np.bitwise_and(br - int(off @ self.strides) * self.n_u, 0xFFFFFFFF, out=out)
                out |= bk + (int(off @ read_strides) << 32)
                at += rows.size
        del base_key, base_rel, shape_key, order
        packed.sort()  # grouped by key, in place (4x a stable argsort of the keys)
        low = 0 if np.little_endian else 1  # the rel half of each int64
        self.rel = packed.view(np.int32)[low::2].copy()
        keys = np.arange(int(np.prod(read_shape)) + 1, dtype=np.int64) << 32
        self.indptr = np.searchsorted(packed, keys)  # where each key's run starts
        self.key = a.r_index  # a cell's read point is its stencil's key

    def _counters(self) -> None:
        """`start[x_p, u]`: the box's cell count, or past any count where the move never
        qualifies (padding, a box off the grid); the games copy it per counted spec state."""
        a = self.arrays
        vmax = int(self.volume.max(initial=0))
        self.dtype = np.int16 if vmax < (1 << 14) else np.int32
        self.never = vmax + 1
        start = np.full((self.n_p, self.n_u), self.never, dtype=self.dtype)
        k, r = a.k_cells, a.r_index
        inside = self.ok[r]
        for d in np.flatnonzero(~self.read):  # along a free coordinate: k + lo >= 0, k + hi <= shape - 1
            kd = k[:, d:d + 1]
            inside &= (kd >= np.ascontiguousarray(-self.lo[:, :, d])[r]) & \
                (kd <= np.ascontiguousarray(self.shape[d] - 1 - self.hi[:, :, d])[r])
        start[self.pad] = np.where(inside, self.volume.astype(self.dtype)[r], self.dtype(self.never))
        self.start = start
        self._ones = np.ones(0, dtype=self.dtype)

    def _one(self, n: int) -> np.ndarray:
        """`n` ones of the counters' type, for `ufunc.at` (a typed array takes its fast loop)."""
        if self._ones.size < n:
            self._ones = np.ones(max(n, 2 * self._ones.size), dtype=self.dtype)
        return self._ones[:n]

    def _distinct(self, idx: np.ndarray, size: int) -> np.ndarray:
        """The distinct values of `idx` (in `[0, size)`), sorted: a mask, not a sort."""
        mask = np.zeros(size, dtype=bool)
        mask[idx] = True
        return np.flatnonzero(mask)

    # ---- the two passes ----------------------------------------------------------------------

    def preimage(self, cells: np.ndarray) -> np.ndarray:
        """Padded moves `x_p * n_u + u` whose box holds one of `cells`, once per (cell, move)."""
        key = self.key[cells]
        if cells.size > 4 * self.indptr.size:  # few stencils, many cells: one broadcast sum per stencil
            order = np.argsort(key, kind="stable")
            bounds = np.flatnonzero(np.diff(key[order])) + 1
            base = self.pad[cells] * self.n_u
            parts = []
            for rows in np.split(order, bounds):
                k = int(key[rows[0]])
                parts.append((base[rows, None] + self.rel[self.indptr[k]:self.indptr[k + 1]]).ravel())
            return np.concatenate(parts)
        start, lengths = self.indptr[key], self.indptr[key + 1] - self.indptr[key]
        base = np.repeat(self.pad[cells] * self.n_u, lengths)
        return base + self.rel[_ranges(start, lengths)]

    def evaluate(self, q: np.ndarray, xi: np.ndarray, counts: dict) -> np.ndarray:
        """`(K, n_u)`: the inputs that satisfy the formula at entries `(q, xi)`, a spec state's
        successors counted as in `counts[q']` ((n_p, n_u): 0 when every successor qualifies)."""
        out = np.zeros((q.size, self.n_u), dtype=bool)
        xp = self.pad[xi]
        for p in range(self.last.size):
            rows = np.flatnonzero(self.in_start[q, p] & self.matched[p, xi])
            if not rows.size:
                continue
            if self.final[p]:  # the game ends won: every input
                out[rows] = True
            else:
                out[rows] |= counts[int(self.last[p])][xp[rows]] == 0
        return out

    def _sources(self, moves: np.ndarray, qc: int) -> np.ndarray:
        """Entries `(q, xi)` (flat) that a change of `qc`'s count at `moves` may change."""
        xi = self.unpad[self._distinct(moves // self.n_u, self.n_p)]
        xi = xi[xi >= 0]
        out = []
        for p in np.flatnonzero((self.last == qc) & ~self.final):
            for q in np.flatnonzero(self.in_start[:, p]):
                out.append(q * self.n_s + xi[self.matched[p, xi]])
        return np.concatenate(out) if out else np.zeros(0, np.int64)

    def attractor(self, base: np.ndarray, close: np.ndarray, step: Callable[[], None] = _noop):
        """`mu Y. Close and (base or CPre(Y))`.

        Returns
        -------
        rank, words, iterations
            `rank` (n_q + 1) * n_s: the layer of each entry (-1: not won); `words` the enabled
            input words of the entries of rank > 0 (0 elsewhere; rank 0 is `fixpoint`'s
            `enabled(win, layers[0])`, see `enabled`); the sweeping fixed point's iteration count.
        """
        size = (self.n_q + 1) * self.n_s
        counts = {qc: self.start.copy() for qc in self.counted}
        rank = np.full(size, -1, dtype=np.int64)
        words = np.zeros((size, self.words), dtype=np.uint64)
        first = np.flatnonzero(close & base)
        rank[first] = 0
        self._after(first, counts, rank, close, attract=True)  # the counters follow Y
        cand = np.flatnonzero(close & ~base)  # the first CPre is evaluated everywhere
        k = iterations = 0
        while True:
            step()
            iterations += 1
            new = cand[:0]
            if cand.size:
                q, xi = np.divmod(cand, self.n_s)
                bits = self.evaluate(q, xi, counts)
                joins = bits.any(axis=1)
                new = cand[joins]
            if not new.size:
                return rank, words, iterations
            k += 1
            rank[new] = k
            words[new] = _pack(bits[joins], self.words)
            cand = self._after(new, counts, rank, close, attract=True)

    def _after(self, changed: np.ndarray, counts: dict, rank: np.ndarray, close: np.ndarray,
               attract: bool) -> np.ndarray:
        """Step the counters for the entries `changed` (joined `Y`, or left `Z`) and return the
        entries to evaluate again: sources of a move whose count reached (left) 0, in `Close`,
        not yet won (attractor) or still in `Z` (safety)."""
        def step(flat: np.ndarray, moves: np.ndarray) -> np.ndarray:
            if attract:
                np.subtract.at(flat, moves, self._one(moves.size))
                return moves[flat[moves] == 0]
            before = flat[moves]
            np.add.at(flat, moves, self._one(moves.size))
            return moves[before == 0]

        e = self._touched(changed, counts, step, rank.size)
        return e[close[e] & ((rank[e] < 0) if attract else (rank[e] == 0))]

    def _touched(self, changed: np.ndarray, tables: dict, update: Callable, size: int) -> np.ndarray:
        """The distinct sources of the moves `update(table, moves)` returns, over the pre-images
        of the entries `changed` at each counted spec state (`update` steps the spec state's
        flat table of moves and returns the moves whose status changed)."""
        q, xi = np.divmod(changed, self.n_s)
        out = []
        for qc in self.counted:
            cells = xi[q == qc]
            if not cells.size:
                continue
            hit = update(tables[qc].reshape(-1), self.preimage(cells))
            if hit.size:
                out.append(self._sources(hit, qc))
        return self._distinct(np.concatenate(out), size) if out else np.zeros(0, np.int64)

    def safety(self, close: np.ndarray, step: Callable[[], None] = _noop):
        """`nu Z. Close and CPre(Z)`: `(rank, words, iterations)`, rank 0 on `Z`, -1 elsewhere;
        `words` the inputs that keep every successor in `Z` (rank 0's strategy)."""
        size = (self.n_q + 1) * self.n_s
        # counters of the successors out of Z: 0 for a valid move (Z starts as Close), never
        # 0 for the others; then the entries out of Close
        zero = np.where(self.start == self.never, self.never, 0).astype(self.dtype)
        counts = {qc: zero.copy() for qc in self.counted}
        rank = np.where(close, 0, -1).astype(np.int64)
        gone = np.flatnonzero(~close)
        cand = np.flatnonzero(close)
        if gone.size:
            self._after(gone, counts, rank, close, attract=False)
        iterations = 0
        while True:
            step()
            iterations += 1
            if not cand.size:
                break
            q, xi = np.divmod(cand, self.n_s)
            lost = cand[~self.evaluate(q, xi, counts).any(axis=1)]
            if not lost.size:
                break
            rank[lost] = -1
            cand = self._after(lost, counts, rank, close, attract=False)
        win = np.flatnonzero(rank == 0)
        words = np.zeros((size, self.words), dtype=np.uint64)
        q, xi = np.divmod(win, self.n_s)
        words[win] = _pack(self.evaluate(q, xi, counts), self.words)
        return rank, words, iterations

    def enabled(self, entries: np.ndarray, rank: np.ndarray) -> np.ndarray:
        """Input words of `entries` for `win` (rank >= 0): every successor winning (the
        strategy of an attractor's rank 0)."""
        counts = {}
        won = rank >= 0
        for qc in self.counted:
            c = self.start.copy()
            cells = np.flatnonzero(won[qc * self.n_s:(qc + 1) * self.n_s])
            if cells.size:
                moves = self.preimage(cells)
                np.subtract.at(c.reshape(-1), moves, self._one(moves.size))
            counts[qc] = c
        q, xi = np.divmod(entries, self.n_s)
        return _pack(self.evaluate(q, xi, counts), self.words)


class GrowthNcsSolver:
    """The NCS game of `growth.game.GrowthGame` (DESIGN.md Sec. 4b, states `(xi, b)`) solved
    layer by layer on packed input words.

    The successors of `((xi, b), N, u)` are `(xi', u)`, `xi'` a cell of one box that does not
    depend on `u`: "every successor in `Z` at `q'`" is bit `u` of the AND of `Z`'s input words
    over that box (`growth.game._all_in_ncs`). Counting per input would touch
    `|[U]|` times the transitions; instead each layer ANDs the words over every box shape the
    model uses once on the grid (separable sliding ANDs, a few grid-sized passes) and reads a
    box's AND with one gather at its first cell, for the states whose entries are still open.
    Only the entries whose boxes' ANDs changed are evaluated again: they join (leave) with the
    inputs of that evaluation.

    Parameters
    ----------
    game : GrowthGame
    """

    def __init__(self, game):
        a = game.arrays
        if a.ideal:
            raise ParameterError("synthesize", "solver", "the NCS growth solver takes (xi, b) states")
        self.game, self.arrays = game, a
        self.n_q, self.n_s, self.n_u, self.words = game.n_q, game.n_s, game.n_u, game.words
        self.shape = tuple(int(x) for x in a.grid_x.shape)
        self.n_range = list(a.n_range)
        self.all_u = game.valid_u[None, :]
        shape = np.asarray(self.shape, dtype=np.int64)
        strides = np.cumprod((1,) + self.shape[:0:-1])[::-1].astype(np.int64)
        xi = np.repeat(np.arange(a.n_x), self.n_u)
        rb = a.r_index.astype(np.int64)[xi] * self.n_u + np.tile(np.arange(self.n_u), a.n_x)  # (r, b) per state
        k = a.k_cells
        lo_all, hi_all = a.lo_off.astype(np.int64), a.hi_off.astype(np.int64)  # (n_r, n_u, steps, n)
        ext_all = np.where((lo_all <= hi_all) & (hi_all < _BIG), hi_all - lo_all, 0)
        dims = tuple(int(x) + 1 for x in ext_all.reshape(-1, shape.size).max(axis=0))
        shape_keys, self.inside, first = [], {}, {}
        for n in self.n_range:  # the successor box B_{n+1} of every state, from (r, b) tables
            lo, hi = lo_all[:, :, n - 1].reshape(-1, shape.size), hi_all[:, :, n - 1].reshape(-1, shape.size)
            inside = np.ones(self.n_s, dtype=bool)
            for d in range(shape.size):  # k + lo >= 0 and k + hi <= shape - 1
                kd = np.repeat(k[:, d], self.n_u)
                inside &= (kd >= -lo[:, d][rb]) & (kd <= (shape[d] - 1 - hi[:, d])[rb])
            self.inside[n] = inside
            first[n] = np.where(inside, xi + (lo @ strides)[rb], 0)
            key = np.ravel_multi_index(tuple(ext_all[:, :, n - 1].reshape(-1, shape.size).T), dims)
            shape_keys.append(key[rb])
        keys = np.concatenate(shape_keys)
        used = np.flatnonzero(np.bincount(keys, minlength=int(np.prod(dims))))  # the box shapes in use
        self.box_shapes = np.stack(np.unravel_index(used, dims), axis=-1) + 1
        lookup = np.zeros(int(np.prod(dims)), dtype=np.int64)
        lookup[used] = np.arange(used.size)
        zero_row = used.size * a.n_x  # the tables end with a row of zeros
        self.at = {n: np.where(self.inside[n], lookup[shape_keys[i]] * a.n_x + first[n], zero_row)
                   for i, n in enumerate(self.n_range)}  # where each state's box AND is read
        paths = game.paths
        self.counted = sorted({int(paths[n]["states"][p, -1]) for n in self.n_range
                               for p in range(len(paths[n]["final"])) if not paths[n]["final"][p]})

    def _ands(self, z: np.ndarray, states: np.ndarray | None = None) -> dict:
        """Per counted spec state `q'` and hold count: the AND of `z`'s input words over the
        successor box of each state (of `states` only, when given), `(n_s or K, W)` (0 where
        the box leaves the grid)."""
        out = {}
        zq = z.reshape(self.n_q + 1, self.arrays.n_x, self.n_u)
        for qc in self.counted:
            words = _pack(zq[qc], self.words).reshape(self.shape + (self.words,))
            table = np.concatenate([_box_and(words, tuple(e)).reshape(-1, self.words)
                                    for e in self.box_shapes] + [np.zeros((1, self.words), np.uint64)])
            for n in self.n_range:
                out[qc, n] = table[self.at[n] if states is None else states[n]]
        return out

    def evaluate(self, q: np.ndarray, s: np.ndarray, ands: dict, rows: np.ndarray | None = None) -> np.ndarray:
        """Input words `(K, W)` of entries `(q, s)` from the boxes' ANDs `ands` (their rows
        `rows` there; default `s`)."""
        g = self.game
        rows = s if rows is None else rows
        acc = np.full((q.size, self.words), np.uint64(0xFFFFFFFFFFFFFFFF), dtype=np.uint64)
        for n in self.n_range:
            info, matched = g.paths[n], g.matched[n]
            hold = np.zeros_like(acc)
            for qq in range(self.n_q + 1):
                at = np.flatnonzero(q == qq)
                if not at.size:
                    continue
                for p in info["starts"][qq]:
                    m = matched[p][s[at]]
                    if not m.any():
                        continue
                    bits = self.all_u if info["final"][p] else ands[int(info["states"][p, -1]), n][rows[at]]
                    hold[at] |= np.where(m[:, None], bits, np.uint64(0))
            acc &= hold
        return acc

    def _layers(self, z: np.ndarray, open_: np.ndarray, step: Callable[[], None], attract: bool):
        """The loop of both games over `z` (Y growing, or Z shrinking) and the entries `open_`
        that can still join (leave): each iteration evaluates the open entries at which a box's
        AND changed, on a compact list of the states that still have one (whose `at` indices
        and ANDs are kept aligned with it). Returns `(rank, words, iterations)`."""
        size = (self.n_q + 1) * self.n_s
        rank = np.where(z, 0, -1).astype(np.int64)
        words = np.zeros((size, self.words), dtype=np.uint64)
        cand = np.flatnonzero(open_)
        states = np.arange(self.n_s)
        left = np.bincount(cand % self.n_s, minlength=self.n_s).astype(np.int32)  # open entries per state
        ands = self._ands(z)
        at = self.at
        pos = cand % self.n_s  # rows of the candidates' states in `states`
        k = iterations = 0
        while True:
            step()
            iterations += 1
            if not cand.size:
                break
            q, s = np.divmod(cand, self.n_s)
            w = self.evaluate(q, s, ands, pos)
            moved = _any_bit(w) if attract else ~_any_bit(w)
            new = cand[moved]
            if attract:
                words[new] = w[moved]
            else:
                words[cand] = w
            if not new.size:
                break
            k += 1
            z[new] = attract
            open_[new] = False
            if attract:
                rank[new] = k
            np.subtract.at(left, new % self.n_s, np.ones(new.size, dtype=np.int32))
            keep = left[states] > 0
            if keep.size - np.count_nonzero(keep) > keep.size // 8:  # compact the states, their indices and ANDs
                states = states[keep]
                at = {n: v[keep] for n, v in at.items()}
                ands = {key: v[keep] for key, v in ands.items()}
            old = ands
            ands = self._ands(z, at)
            changed = np.zeros(states.size, dtype=bool)
            for key, v in ands.items():
                changed |= _any_bit(v ^ old[key])
            rows = np.flatnonzero(changed)
            cand = (np.arange(self.n_q + 1)[:, None] * self.n_s + states[rows]).ravel()
            pos = np.tile(rows, self.n_q + 1)
            hit = open_[cand]
            cand, pos = cand[hit], pos[hit]
        if not attract:
            rank = np.where(z, 0, -1).astype(np.int64)
            words[~z] = 0
        return rank, words, iterations

    def attractor(self, base: np.ndarray, close: np.ndarray, step: Callable[[], None] = _noop):
        """`mu Y. Close and (base or CPre(Y))`: `(rank, words, iterations)` as
        `GrowthIdealSolver.attractor` (only the entries some hold count's paths all can match
        are open: `GrowthGame.possible`)."""
        y = close & base
        open_ = close & ~y & self.game.possible.ravel()
        return self._layers(y.copy(), open_, step, attract=True)

    def safety(self, close: np.ndarray, step: Callable[[], None] = _noop):
        """`nu Z. Close and CPre(Z)`: `(rank, words, iterations)` as `GrowthIdealSolver.safety`."""
        return self._layers(close.copy(), close.copy(), step, attract=False)

    def enabled(self, entries: np.ndarray, rank: np.ndarray) -> np.ndarray:
        """Input words of `entries` keeping every successor winning (rank >= 0)."""
        q, s = np.divmod(entries, self.n_s)
        return self.evaluate(q, s, self._ands(rank >= 0))


def _any_bit(words: np.ndarray) -> np.ndarray:
    """Rows `(K, W)` of input words with some bit set (one compare when `W = 1`)."""
    return words[:, 0] != 0 if words.shape[1] == 1 else np.any(words != 0, axis=1)


def _box_and(words: np.ndarray, extent: tuple) -> np.ndarray:
    """`out[c] = AND of words[c + o]` over the box `0 <= o < extent` (0 past the grid's end):
    one sliding AND per dimension."""
    out = words
    for d, e in enumerate(extent):
        if e == 1:
            continue
        acc = out.copy()
        size = out.shape[d]
        for o in range(1, e):  # acc[k] &= out[k + o]
            dst = [slice(None)] * out.ndim
            src = [slice(None)] * out.ndim
            dst[d], src[d] = slice(0, max(size - o, 0)), slice(o, size)
            tail = [slice(None)] * out.ndim
            tail[d] = slice(max(size - o, 0), size)
            acc[tuple(dst)] &= out[tuple(src)]
            acc[tuple(tail)] = 0
        out = acc
    return out
