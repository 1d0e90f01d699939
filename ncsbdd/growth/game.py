"""The game of DESIGN.md Sec. 4b on the explicit backend: sets, matched paths and CPre.

A product entry is `(q, s)`: `s` a state of the growth-bound model (`xi`, or `(xi, b)`) and `q`
the spec state the last block ended in (`q = n_q`: the virtual `q_init` whose successors are
`init`). Entries are dense: index `q * n_s + s`. For every hold count `N`, `Paths_N(q)` are the
paths of length `N` starting at a successor of `q`; a path is *matched* at `s` when every tube
box `B_i` lies inside the label of its `i`-th state (`labels.py`: a box label: inside the box,
meeting no avoid box, its where conditions holding; a point label: within `theta_s`; `B_1` is
the cell widened by the measurement error) and inside the union of the cells. Then

    CPre(Z)(q, s) = exists u: forall N: exists p in Paths_N(q) matched at s:
                    final(p) or (the step of B_N is inside the cells and
                                 forall successors s' of (s, N, u): Z(last(p), s'))

(`final(p)`: `p` visits a final state: the game ends won). With `marked` (Buchi, persistence:
`fixpoint`), a marked path (`Automaton.marked`: it visits an accepting state, or stays in
persist states) may instead have its successors in `Z | marked`: the mark is the move's, since
the entry keeps only the path's last state. `enabled(Z)` is the same before
`exists u`: a `PairSet` of 64-bit words of inputs per entry. "Every successor in Z" is one
query per box: a summed-area table of `Z` (ideal network: `Z` per cell) or the AND of packed
input words over the box (NCS: the successor `(xi', u)` carries the input). Both are
computed for every entry once and then only where `Z` changed nearby (`cpre`): the
fixed points of `synthesis/fixpoint.py` add or remove thin layers, so an iteration costs what
its layer touches. "Nearby": the cells whose window (the box of every successor box's
offsets) holds a changed cell; for the NCS each such state's own boxes are then tested, and
for the ideal network with a loose window the pre-images are stored (`_preimage`).
Everything here is a speed-up of the one formula: the tests compare it with a naive fixed
point entry by entry.
"""

from __future__ import annotations

import numpy as np

from ..entries import InputMemo, set_digest
from ..errors import SpecError
from ..spec.resolve import spec_columns
from .abstraction import GrowthArrays
from .labels import cells_inside, inside_label
from .sets import EntrySet, LazyPairs, PairSet, SparsePairs

__all__ = ["EntrySet", "PairSet", "LazyPairs", "SparsePairs", "GrowthGame", "spec_paths"]

ALL = np.uint64(0xFFFFFFFFFFFFFFFF)
#: entries per chunk of a full refresh
CHUNK = 1 << 16
#: the ideal network stores pre-images (`GrowthGame._preimage`) when the window of a cell's
#: successor boxes holds more cells than this and the model has at most `PREIMAGE_MAX`
#: transitions (8 bytes each while built)
PREIMAGE_WINDOW = 512
PREIMAGE_MAX = 1 << 24


def _walks(automaton, length: int) -> np.ndarray:
    """Every path of `length` states along the automaton's edges, (P, length)."""
    index = {q: i for i, q in enumerate(automaton.states)}
    succ = [[index[t] for s, t in automaton.edges if s == q] for q in automaton.states]
    paths = np.arange(len(automaton.states))[:, None]
    for _ in range(length - 1):
        rows = [np.append(p, t) for p in paths for t in succ[p[-1]]]  # spec-sized, not grid-sized
        paths = np.array(rows, dtype=np.int64).reshape(-1, paths.shape[1] + 1)
    return paths


def spec_paths(automaton, n_range) -> dict:
    """Per hold count `N`: the paths (P, N), their final flags, the index of each one's first
    final state (`N` if none), their marks (`Automaton.marked`: the block is accepting, or
    stays in persist states), and per entry state `q` (`n_q` = `q_init`) the indices of
    `Paths_N(q)`."""
    n_q = len(automaton.states)
    index = {q: i for i, q in enumerate(automaton.states)}
    adj = np.zeros((n_q + 1, n_q), dtype=bool)
    for s, t in automaton.edges:
        adj[index[s], index[t]] = True
    adj[n_q, [index[q] for q in automaton.init]] = True
    final = np.array([q in automaton.final for q in automaton.states])
    out = {}
    for n in n_range:
        walks = _walks(automaton, n)
        starts = [np.flatnonzero(adj[q, walks[:, 0]]) for q in range(n_q + 1)]
        if max(len(s) for s in starts) > 64:
            raise SpecError(f"spec {automaton.name!r}: more than 64 paths of length {n} start at one "
                            "state's successors; the growth-bound controller keeps them in one word")
        hits = final[walks]
        out[n] = {"states": walks, "final": hits.any(axis=1), "starts": starts,
                  "marked": automaton.marked(walks),
                  "first_final": np.where(hits.any(axis=1), hits.argmax(axis=1), n)}
    return out


def _sat(mask: np.ndarray, shape) -> np.ndarray:
    """Summed-area table of a grid mask, zero-padded in front: `sat[k + 1]` sums `mask[: k + 1]`."""
    out = np.zeros(tuple(s + 1 for s in shape), dtype=np.int32)
    acc = mask.reshape(shape).astype(np.int32)
    for d in range(len(shape)):
        acc = np.cumsum(acc, axis=d, dtype=np.int32)
    out[(slice(1, None),) * len(shape)] = acc
    return out


class GrowthGame:
    """Sec. 4b's game on the growth-bound arrays, with the set protocol of `fixpoint.py`.

    Parameters
    ----------
    arrays : GrowthArrays
    problem : Problem
    automaton : Automaton
    theta_s : float
        Point labels hold within `theta_s` (box labels are their own precision).
    """

    def __init__(self, arrays: GrowthArrays, problem, automaton, theta_s: float):
        self.arrays, self.automaton, self.theta_s = arrays, automaton, float(theta_s)
        cols = spec_columns(automaton, problem.plant.state_names)
        self.cols = cols
        a = arrays
        self.n_q = len(automaton.states)
        self.n_s, self.n_u, self.words = a.n_states, a.n_u, (a.n_u + 63) // 64
        self.size = (self.n_q + 1) * self.n_s
        self.paths = spec_paths(automaton, a.n_range)
        self.valid_u = np.zeros(self.words, dtype=np.uint64)
        for u in range(self.n_u):
            self.valid_u[u // 64] |= np.uint64(1) << np.uint64(u % 64)
        self.matched = {n: self._match(n) for n in a.n_range}  # n -> (P, n_s) bool
        self._cpre = None
        self._tables: dict = {}  # (kind, q) -> (digest of z_q, its table), see `_table`
        self.memo = InputMemo(self.size)  # the entries that joined a cpre, their input words
        # entries with a hold count that no path matches can never be in a CPre
        possible = np.ones((self.n_q + 1, self.n_s), dtype=bool)
        for n in a.n_range:
            info = self.paths[n]
            possible &= np.stack([self.matched[n][info["starts"][q]].any(axis=0)
                                  for q in range(self.n_q + 1)])
        self.possible = possible

    # ---- model structure ---------------------------------------------------------------------

    def _states(self, s: np.ndarray):
        """`(xi, b)` of states `s` (`b` is None for the ideal network)."""
        if self.arrays.ideal:
            return s, None
        return s // self.n_u, s % self.n_u

    def _match(self, n: int) -> np.ndarray:
        """(P, n_s): path `p` of length `n` matched by the tube of every state."""
        a, paths = self.arrays, self.paths[n]["states"]
        labels = self.automaton.labels
        out = np.ones((paths.shape[0], self.n_s), dtype=bool)
        per = 1 if a.ideal else self.n_u  # states per cell: s = xi * n_u + b
        step = max(1, CHUNK // per)
        shape, d = np.asarray(a.grid_x.shape), a.grid_x.dim
        # the cell itself (B_1, the same for every b): decided on the grid's axes where it can be
        cell_ok = {q: cells_inside(labels[q], a.grid_x, self.cols, a.radius[0, 0][self.cols], self.theta_s)
                   for q in set(paths[:, 0].tolist())}
        points = n > 1 or any(m is None for m in cell_ok.values())
        for first in range(0, a.n_x, step):  # a block of cells and all their states, by (cell, b)
            xi = np.arange(first, min(first + step, a.n_x))
            span = slice(first * per, (first + xi.size) * per)
            point = a.centres(1, xi, 0) if points else None
            k, rr = (a.k_cells[xi], a.r_index[xi]) if n > 1 else (None, None)  # B_2 on: offsets
            for i in range(n):  # tube box B_{i+1}
                if i == 0:
                    if points:
                        c = np.asfortranarray(point[:, self.cols])
                        r = np.broadcast_to(a.radius[0, 0][self.cols], (xi.size, self.cols.size))
                    ok = {q: np.repeat(inside_label(labels[q], c, r, self.theta_s) if m is None else m[xi], per)
                          for q, m in cell_ok.items()}
                else:
                    # column-major: the label tests reduce over the coordinates, as whole columns
                    c = np.asfortranarray((point[:, None, :] + a.delta[rr, :, i - 1]).reshape(-1, d)[:, self.cols])
                    r = np.broadcast_to(a.radius[:, i][:, self.cols], (xi.size, self.n_u, self.cols.size))
                    r = np.asfortranarray(r.reshape(-1, self.cols.size))
                    inside = np.ones((xi.size, self.n_u), dtype=bool)
                    for e in range(d):  # per coordinate: a reduction over 2-3 of them is slow
                        inside &= (k[:, None, e] + a.lo_off[rr, :, i - 1, e] >= 0) & \
                            (k[:, None, e] + a.hi_off[rr, :, i - 1, e] < shape[e])
                    inside = inside.ravel()
                    ok = {q: inside_label(labels[q], c, r, self.theta_s) & inside for q in set(paths[:, i].tolist())}
                for p in range(paths.shape[0]):
                    out[p, span] &= ok[paths[p, i]]
        return out

    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """`(dlo, dhi)` of `_window`, made on first use: only the sweeping CPre reads them."""
        if "dlo" not in self.__dict__:
            self._window()
        return self.dlo, self.dhi

    def _window(self) -> None:
        """Offsets `[dlo, dhi]` that hold every successor box of a cell (the reverse window)."""
        a = self.arrays
        js = [0] if a.ideal else [n - 1 for n in a.n_range]
        lo, hi = a.lo_off[:, :, js], a.hi_off[:, :, js]
        big = np.iinfo(np.int32).max // 4
        ok = (lo < big) & (hi < big)
        self.dlo = np.where(ok, lo, big).min(axis=(0, 1, 2))
        self.dhi = np.where(ok, hi, -big).max(axis=(0, 1, 2))
        for d, (lo2, hi2) in a.wrap.items():  # a periodic coordinate's second intervals (ideal only)
            has = (lo2 <= hi2) & ok[..., d]
            if has.any():
                self.dlo[d] = min(self.dlo[d], int(lo2[has].min()))
                self.dhi[d] = max(self.dhi[d], int(hi2[has].max()))
        if np.any(self.dlo > self.dhi):  # no successor box anywhere
            self.dlo = self.dhi = np.zeros(a.grid_x.dim, dtype=np.int64)

    # ---- the set protocol --------------------------------------------------------------------

    @property
    def close(self) -> EntrySet:
        return EntrySet(np.ones(self.size, dtype=bool))

    @property
    def false(self) -> EntrySet:
        return EntrySet(np.zeros(self.size, dtype=bool))

    @property
    def final(self) -> EntrySet:
        """No entry is final: a matched final path ends the game inside `cpre` (Sec. 4b)."""
        return self.false

    @property
    def accept(self) -> EntrySet:
        """No entry is accepting: a matched path that is accepting marks its move (Sec. 4b), the
        `marked` of `cpre`."""
        return self.false

    def enabled(self, z: EntrySet, among: EntrySet | None = None,
                marked: EntrySet | None = None) -> "LazyPairs":
        """The pairs `(entry, u)` of the formula before `exists u`, for `z` (and a marked path's
        successors in `z | marked`): evaluated only for the entries of `among`, or that a set
        of entries keeps (`entries & enabled(z)`), or all by `.words`."""
        zm = None if marked is None else z.bits | marked.bits
        pairs = LazyPairs(self, z.bits.copy(), zm)
        return pairs if among is None else among & pairs

    def memo_key(self, z: np.ndarray, zm: np.ndarray | None) -> np.ndarray:
        """The mask the memo of joined entries knows a `cpre` by: `z`, with `zm` beside it."""
        return z if zm is None else np.concatenate([z, zm])

    def cpre(self, z: EntrySet, among: EntrySet | None = None, marked: EntrySet | None = None) -> EntrySet:
        """The robust controllable predecessor of `z` (the module's formula), within `among`
        when given; with `marked`, a marked path's successors may lie in `z | marked`.

        Evaluated in full once; then, for the next `z`, only at states near the cells where
        `z` (or `z | marked`) lost an entry, and at states near new entries that are not yet in
        it (adding to either never disables an input).
        """
        z = z.bits
        zm = None if marked is None else z | marked.bits
        if self._cpre is None:
            result = (self.words_at(z, np.arange(self.n_s), zm) != 0).any(axis=-1).ravel()
        else:
            z_old, zm_old, result = self._cpre
            result = result.copy()
            states = lambda m: m.reshape(self.n_q + 1, self.n_s).any(axis=0)
            zm_new = z if zm is None else zm
            removed = states(z_old & ~z) | states(zm_old & ~zm_new)
            added = states(z & ~z_old) | states(zm_new & ~zm_old)
            todo = self._near_states(removed) if removed.any() else np.zeros(self.n_s, dtype=bool)
            if added.any():
                unsatisfied = (~result.reshape(self.n_q + 1, self.n_s) & self.possible).any(axis=0)
                todo |= self._near_states(added) & unsatisfied
            s = np.flatnonzero(todo)
            if s.size and not self.arrays.ideal:  # NCS: the window is loose; test each state's boxes
                s = s[self._touches(s, self._cells(removed | added))]
            if s.size:
                words = self.words_at(z, s, zm)
                hit = (words != 0).any(axis=-1)  # (n_q + 1, |s|)
                view = result.reshape(self.n_q + 1, self.n_s)
                new_q, new_s = np.nonzero(hit & ~view[:, s])
                view[:, s] = hit
                # the entries that join: the strategy asks for their inputs at this same z
                self.memo.keep(self.memo_key(z, zm), new_q * self.n_s + s[new_s], words[new_q, new_s])
        self._cpre = (z.copy(), (z if zm is None else zm).copy(), result)
        return EntrySet(result.copy() if among is None else result & among.bits)

    # ---- evaluation --------------------------------------------------------------------------

    def _cells(self, states: np.ndarray) -> np.ndarray:
        """Cells (n_x,) of a mask of states."""
        a = self.arrays
        return states if a.ideal else states.reshape(a.n_x, a.n_u).any(axis=1)

    def _near_states(self, changed_states: np.ndarray) -> np.ndarray:
        """States (n_s,) of the cells some successor box of which may hold a changed state's cell."""
        cells = self._cells(changed_states)
        if self.arrays.ideal and self._preimage() is not None:
            return self._predecessors(cells)
        near = self._near_cells(cells)
        return near if self.arrays.ideal else np.repeat(near, self.arrays.n_u)

    def _preimage(self):
        """Ideal network, when the window is loose and the transitions few (`PREIMAGE_MAX`):
        per cell, the cells with a successor box (some input, inside the grid) that holds it,
        as `(indptr, cells)` (SCOTS's stored pre-images). None otherwise; built once."""
        if "_pre" in self.__dict__:
            return self._pre
        a = self.arrays
        self._pre = None
        dlo, dhi = self._bounds()
        if int(np.prod(dhi - dlo + 1)) <= PREIMAGE_WINDOW:
            return None
        t = self._ideal_static()
        shape = np.asarray(a.grid_x.shape, dtype=np.int64)
        strides = np.cumprod((1,) + tuple(shape[:0:-1]))[::-1].astype(np.int64)
        succ, pred, total = [], [], 0
        step = max(1, CHUNK // self.n_u)
        for first in range(0, a.n_x, step):  # every box's cells: a box's j-th cell by divmod of j
            xi = np.arange(first, min(first + step, a.n_x))
            r, k = a.r_index[xi], a.k_cells[xi]
            inside = np.ones((xi.size, self.n_u), dtype=bool)
            for d in range(k.shape[1]):
                kd = k[:, d:d + 1]
                inside &= (kd >= t["k_min"][d][r]) & (kd <= t["k_max"][d][r])
            for lo, hi, present in a.boxes(0):  # a periodic coordinate's pairs have more boxes
                ext = np.maximum(hi - lo + 1, 1)
                row, u = np.nonzero(inside if present is None else inside & present[r])
                e = ext[r[row], u]
                vol = np.prod(e, axis=1)
                total += int(vol.sum())
                if total > PREIMAGE_MAX:  # too many to store: the window stays
                    return None
                start = np.repeat(k[row].astype(np.int64) @ strides + lo[r[row], u] @ strides, vol)
                j = np.arange(int(vol.sum())) - np.repeat(np.cumsum(vol) - vol, vol)
                for d in range(k.shape[1] - 1, -1, -1):
                    j, off = np.divmod(j, np.repeat(e[:, d], vol))
                    start += off * strides[d]
                succ.append(start.astype(np.int32))
                pred.append(np.repeat(xi[row], vol).astype(np.int32))
        succ = np.concatenate(succ) if succ else np.zeros(0, np.int32)
        pred = np.concatenate(pred).astype(np.int32) if pred else np.zeros(0, np.int32)
        order = np.argsort(succ, kind="stable")
        indptr = np.zeros(a.n_x + 1, dtype=np.int64)
        np.cumsum(np.bincount(succ, minlength=a.n_x), out=indptr[1:])
        self._pre = (indptr, pred[order])
        return self._pre

    def _predecessors(self, cells: np.ndarray) -> np.ndarray:
        """Cells (n_x,) with a successor box that holds one of `cells` (from `_preimage`)."""
        indptr, pred = self._pre
        idx = np.flatnonzero(cells)
        lo, hi = indptr[idx], indptr[idx + 1]
        lengths = hi - lo
        out = np.zeros(self.arrays.n_x, dtype=bool)
        if lengths.sum():
            at = np.repeat(lo - np.concatenate([[0], np.cumsum(lengths)[:-1]]), lengths) + np.arange(lengths.sum())
            out[pred[at]] = True
        return out

    def _touches(self, s: np.ndarray, cells: np.ndarray) -> np.ndarray:
        """NCS: which states `s` have, for some hold count, a successor box that holds one of
        `cells` (a summed-area count per box): the others' inputs cannot change. (A box that
        pokes out of the grid counts too: its state is evaluated, and finds no input there.)"""
        a, t = self.arrays, self._ncs_static()
        sat = _sat(cells, a.grid_x.shape).ravel()
        xi, b = self._states(s)
        base = t["padded_base"][xi]
        rb = (a.r_index[xi].astype(np.int32) * self.n_u + b.astype(np.int32)) * a.steps
        hit = np.zeros(s.size, dtype=bool)
        for n in a.n_range:
            rbj = rb + (n - 1)
            count = None
            for c, positive in enumerate(t["signs"]):
                v = np.take(sat, base + t["corners"][c].take(rbj), mode="clip")
                count = (v if positive else -v) if count is None else (count + v if positive else count - v)
            hit |= count > 0
        return hit

    def _near_cells(self, cells: np.ndarray) -> np.ndarray:
        """Cells `xi` whose window `[k + dlo, k + dhi]` holds one of `cells`: the window is a box,
        so a dilation one dimension at a time (a shifted OR per offset, or prefix sums when the
        window is wide)."""
        out = cells.reshape(self.arrays.grid_x.shape)
        for d, (lo, hi) in enumerate(zip(*self._bounds())):
            lo, hi, size = int(lo), int(hi), out.shape[d]
            if hi - lo > 8:  # acc[k] = any(out[k + lo .. k + hi]) from prefix sums along d
                c = np.concatenate([np.zeros_like(out.take([0], axis=d), dtype=np.int32),
                                    np.cumsum(out, axis=d, dtype=np.int32)], axis=d)
                k = np.arange(size)
                top = np.take(c, np.clip(k + hi, -1, size - 1) + 1, axis=d)
                bottom = np.take(c, np.clip(k + lo, 0, size), axis=d)
                out = top > bottom
                continue
            acc = np.zeros_like(out)
            for off in range(lo, hi + 1):  # acc[k] |= out[k + off]
                if abs(off) >= size:
                    continue
                dst = [slice(None)] * out.ndim
                src = [slice(None)] * out.ndim
                dst[d], src[d] = (slice(0, size - off), slice(off, size)) if off >= 0 else \
                    (slice(-off, size), slice(0, size + off))
                acc[tuple(dst)] |= out[tuple(src)]
            out = acc
        return out.ravel()

    def words_at(self, z: np.ndarray, s_all: np.ndarray, zm: np.ndarray | None = None) -> np.ndarray:
        """Input words (n_q + 1, len(s_all), W) of the entries `(q, s)`, `s` in `s_all`, for `z`
        (a marked path's successors in `zm` when given)."""
        s_all = np.asarray(s_all, dtype=np.int64)
        out = np.empty((self.n_q + 1, s_all.size, self.words), dtype=np.uint64)
        step = max(1, CHUNK // (self.n_u if self.arrays.ideal else 1))
        cache: dict = {}
        for start in range(0, s_all.size, step):
            s = s_all[start:start + step]
            out[:, start:start + s.size] = self._evaluate(z, s, cache, zm)
        return out

    def _evaluate(self, z: np.ndarray, s: np.ndarray, cache: dict, zm: np.ndarray | None = None) -> np.ndarray:
        """Input words (n_q + 1, len(s), W) for states `s`; `cache` keeps per-`z` tables (a
        marked path's target `zm` is known by `q + n_q + 1`)."""
        zq = z.reshape(self.n_q + 1, self.n_s)
        zmq = None if zm is None else zm.reshape(self.n_q + 1, self.n_s)
        acc = np.full((self.n_q + 1, s.size, self.words), ALL, dtype=np.uint64)
        for n in self.arrays.n_range:
            info, matched = self.paths[n], self.matched[n][:, s]
            ok = {}
            hold = np.zeros((self.n_q + 1, s.size, self.words), dtype=np.uint64)
            for q in range(self.n_q + 1):
                for p in info["starts"][q]:
                    if info["final"][p]:
                        bits = self.valid_u[None, :]
                    else:
                        last = int(info["states"][p, -1])
                        at, key = (zq, last) if zmq is None or not info["marked"][p] else (zmq, last + self.n_q + 1)
                        if key not in ok:
                            ok[key] = self._successors_in(at[last], s, n, cache, key)
                        bits = ok[key]
                    hold[q] |= np.where(matched[p][:, None], bits, np.uint64(0))
            acc &= hold
        return acc

    def _successors_in(self, zq: np.ndarray, s: np.ndarray, n: int, cache: dict, q: int) -> np.ndarray:
        """(len(s), W) words: inputs whose every successor of `(s, n)` is in `zq` (spec state `q`)."""
        if ("empty", q) not in cache:
            cache["empty", q] = not zq.any()
        if cache["empty", q]:  # no successor box lies in an empty set
            return np.zeros((s.size, self.words), dtype=np.uint64)
        if self.arrays.ideal:
            if s.size * self.n_u * self._ideal_static()["mean_volume"] < self.arrays.n_x:
                return self._all_in_ideal_direct(zq, s)  # fewer cells to read than a table costs
            return self._all_in_ideal(self._table("sat", q, zq, cache), s)
        return self._all_in_ncs(self._table("packed", q, zq, cache), s, n)

    def _table(self, kind: str, q: int, zq: np.ndarray, cache: dict) -> np.ndarray:
        """The summed-area table (`"sat"`) or the packed input words (`"packed"`) of `zq`, kept
        across calls while `zq` stays the same (in an attractor most spec states' sets do)."""
        if (kind, q) in cache:
            return cache[kind, q]
        digest = set_digest(zq)
        known = self._tables.get((kind, q))
        if known is not None and known[0] == digest:
            table = known[1]
        elif kind == "sat":
            table = _sat(zq, self.arrays.grid_x.shape).ravel()
        else:
            table = _pack(zq.reshape(self.arrays.n_x, self.n_u), self.words)
        self._tables[kind, q] = (digest, table)
        cache[kind, q] = table
        return table

    def _ideal_static(self) -> dict:
        """Per read-grid point and input: the summed-area offsets of the successor box's `2^n`
        corners (relative to the cell's own corner), its volume, and per dimension the cell
        indices for which the box lies in the grid; per cell its corner. Computed once."""
        t = self.__dict__.get("_ideal_t")
        if t is not None:
            return t
        a = self.arrays
        dim, shape = a.grid_x.dim, np.asarray(a.grid_x.shape, dtype=np.int64)
        padded = tuple(int(x) + 1 for x in shape)
        strides = np.cumprod((1,) + padded[:0:-1])[::-1].astype(np.int64)
        signs = [(dim - sum(c >> d & 1 for d in range(dim))) % 2 == 0 for c in range(1 << dim)]
        big = np.iinfo(np.int32).max
        boxes = []
        for lo, hi, present in a.boxes(0):  # (n_r, n_u, n); more than one on a periodic coordinate
            k_min, k_max = -lo, shape - 1 - hi  # the box lies in the grid for k in [k_min, k_max]
            valid = np.all(k_min <= k_max, axis=-1) if present is None else present
            corners = np.zeros((1 << dim,) + lo.shape[:2], dtype=np.int64)
            for c in range(1 << dim):  # inclusion-exclusion: sat[hi + 1] on upper sides, sat[lo] else
                upper = [c >> d & 1 for d in range(dim)]
                corners[c] = sum((hi[..., d] + 1 if upper[d] else lo[..., d]) * strides[d] for d in range(dim))
            # a second box that a pair has not: no cells, no bound (the main box bounds the pair)
            none = -1 if present is None else 0
            boxes.append({
                "corners": np.where(valid, corners, 0).astype(np.int32),
                "volume": np.where(valid, np.prod(hi - lo + 1, axis=-1), none).astype(np.int32),
                "k_min": np.moveaxis(np.clip(np.where(valid[..., None] | (present is None), k_min, -big),
                                             -big, big), -1, 0).astype(np.int32),
                "k_max": np.moveaxis(np.clip(np.where(valid[..., None] | (present is None), k_max, big),
                                             -big, big), -1, 0).astype(np.int32),
                "extent": np.where(valid[..., None], hi - lo + 1, 1), "present": present,
                "offset": np.where(valid, lo @ np.cumprod((1,) + tuple(shape[:0:-1]))[::-1].astype(np.int64), 0)})
        t = self.__dict__["_ideal_t"] = {**boxes[0], "boxes": boxes, "signs": signs,
                                         "base": (a.k_cells.astype(np.int64) @ strides).astype(np.int32)}
        valid = boxes[0]["volume"] >= 0
        total = sum(np.maximum(b["volume"], 0) for b in boxes)
        t["mean_volume"] = float(np.mean(total[valid])) if valid.any() else 1.0
        return t

    def _all_in_ideal_direct(self, zq: np.ndarray, xi: np.ndarray) -> np.ndarray:
        """As `_all_in_ideal`, reading every cell of each box in `zq` (for few states: no
        table to build); a box's `j`-th cell by `divmod` of `j` over its extents."""
        t, a = self._ideal_static(), self.arrays
        r, k = a.r_index[xi], a.k_cells[xi]
        full = np.ones((xi.size, self.n_u), dtype=bool)
        for d in range(k.shape[1]):
            kd = k[:, d:d + 1]
            full &= (kd >= t["k_min"][d][r]) & (kd <= t["k_max"][d][r])
        for tb in t["boxes"]:  # every successor box of the pair in zq (one, off periodic coordinates)
            row, u = np.nonzero(full if tb["present"] is None else full & tb["present"][r])
            if not row.size:
                continue
            e = tb["extent"][r[row], u]
            vol = np.prod(e, axis=1)
            cell = np.repeat(xi[row] + tb["offset"][r[row], u], vol)
            j = np.arange(int(vol.sum())) - np.repeat(np.cumsum(vol) - vol, vol)
            stride = 1
            for d in range(k.shape[1] - 1, -1, -1):
                j, off = np.divmod(j, np.repeat(e[:, d], vol))
                cell += off * stride
                stride *= a.grid_x.shape[d]
            full[row, u] = np.logical_and.reduceat(zq[cell], np.cumsum(vol) - vol)
        return _pack(full, self.words)

    def _all_in_ideal(self, sat: np.ndarray, xi: np.ndarray) -> np.ndarray:
        """Ideal network: the successors of `(xi, u)` are the cells of `B_2` under `u`; each
        box is counted in the summed-area table `sat` (flat), `2^n` lookups."""
        t = self._ideal_static()
        r = self.arrays.r_index[xi]
        base = t["base"][xi][:, None]
        full = None
        for tb in t["boxes"]:  # every successor box of the pair (one, off periodic coordinates)
            count = None
            for c, positive in enumerate(t["signs"]):
                v = np.take(sat, base + tb["corners"][c][r], mode="clip")  # clip: boxes outside, masked below
                count = (v if positive else -v) if count is None else (count + v if positive else count - v)
            ok = count == tb["volume"][r]
            full = ok if full is None else full & ok
        k = self.arrays.k_cells[xi]
        for d in range(k.shape[1]):
            kd = k[:, d:d + 1]
            full &= (kd >= t["k_min"][d][r]) & (kd <= t["k_max"][d][r])
        return _pack(full, self.words)

    def _ncs_static(self) -> dict:
        """Per read-grid point, input and step: the successor box's shape (a key), its first
        cell's flat offset from the cell's own, and per dimension the cell indices for which
        the box lies in the grid; per cell its flat index. Computed once."""
        t = self.__dict__.get("_ncs_t")
        if t is not None:
            return t
        a = self.arrays
        shape = np.asarray(a.grid_x.shape, dtype=np.int64)
        strides = np.cumprod((1,) + tuple(shape[:0:-1]))[::-1].astype(np.int64)
        lo, hi = a.lo_off.astype(np.int64), a.hi_off.astype(np.int64)  # (n_r, n_u, steps, n)
        k_min, k_max = -lo, shape - 1 - hi
        valid = np.all(k_min <= k_max, axis=-1)
        ext = np.where(valid[..., None], hi - lo, 0)
        dims = tuple(int(e) + 1 for e in ext.reshape(-1, ext.shape[-1]).max(axis=0))
        big = np.iinfo(np.int32).max
        dim = shape.size
        padded = np.cumprod((1,) + tuple(shape[:0:-1] + 1))[::-1].astype(np.int64)
        corners = np.zeros((1 << dim,) + lo.shape[:3], dtype=np.int64)
        signs = []
        for c in range(1 << dim):  # summed-area corners of the box, as in `_ideal_static`
            upper = [c >> d & 1 for d in range(dim)]
            corners[c] = sum((hi[..., d] + 1 if upper[d] else lo[..., d]) * padded[d] for d in range(dim))
            signs.append((dim - sum(upper)) % 2 == 0)
        t = self.__dict__["_ncs_t"] = {
            "dims": dims, "strides": strides, "padded_strides": padded, "signs": signs,
            "corners": np.where(valid, corners, 0).reshape(1 << dim, -1).astype(np.int32),
            "padded_base": (a.k_cells.astype(np.int64) @ padded).astype(np.int32),
            "key": np.ravel_multi_index(tuple(np.moveaxis(ext, -1, 0)), dims),
            "offset": np.where(valid, lo @ strides, 0),
            "k_min": np.moveaxis(np.where(valid[..., None], k_min, big), -1, 0).clip(-big, big).astype(np.int32),
            "k_max": np.moveaxis(np.where(valid[..., None], k_max, -big), -1, 0).clip(-big, big).astype(np.int32)}
        return t

    def _all_in_ncs(self, words: np.ndarray, s: np.ndarray, n: int) -> np.ndarray:
        """NCS: the successors of `(xi, b)`, hold count `n`, under `u` are `(xi', u)`, `xi'` a
        cell of `B_{n+1}`: the AND of the packed input words of those cells. The states are
        grouped by the shape of their box, so each box costs its own cells only."""
        a, t = self.arrays, self._ncs_static()
        xi, b = self._states(s)
        r, j = a.r_index[xi], n - 1
        k = a.k_cells[xi]
        inside = np.ones(s.size, dtype=bool)
        for d in range(k.shape[1]):
            inside &= (k[:, d] >= t["k_min"][d][r, b, j]) & (k[:, d] <= t["k_max"][d][r, b, j])
        acc = np.zeros((s.size, self.words), dtype=np.uint64)
        ok = np.flatnonzero(inside)
        if not ok.size:
            return acc
        r, b = r[ok], b[ok]
        start = k[ok].astype(np.int64) @ t["strides"] + t["offset"][r, b, j]
        key = t["key"][r, b, j]
        small = np.int16 if int(np.prod(t["dims"])) < 1 << 15 else np.int64  # radix sort when it fits
        order = np.argsort(key.astype(small), kind="stable")
        cuts = np.flatnonzero(np.diff(key[order])) + 1
        for rows in np.split(order, cuts):
            extent = np.unravel_index(int(key[rows[0]]), t["dims"])
            at = start[rows]
            w = None
            for off in np.ndindex(*(int(e) + 1 for e in extent)):  # the box's own cells
                cell = words[at + int(np.dot(off, t["strides"]))]
                w = cell if w is None else w & cell
            acc[ok[rows]] = w
        return acc


def _pack(bits: np.ndarray, words: int) -> np.ndarray:
    """`(K, n_u)` booleans -> `(K, words)` uint64, bit `u % 64` of word `u // 64`."""
    packed = np.packbits(bits, axis=1, bitorder="little")
    out = np.zeros((bits.shape[0], words * 8), dtype=np.uint8)
    out[:, :packed.shape[1]] = packed
    return out.view("<u8").astype(np.uint64)
