"""The game of DESIGN.md Sec. 4b on the explicit backend: sets, matched paths and CPre.

A product entry is `(q, s)`: `s` a state of the growth-bound model (`xi`, or `(xi, b)`) and `q`
the spec state the last block ended in (`q = n_q`: the virtual `q_init` whose successors are
`init`). Entries are dense: index `q * n_s + s`. For every hold count `N`, `Paths_N(q)` are the
paths of length `N` starting at a successor of `q`; a path is *matched* at `s` when every tube
box `B_i` lies inside the label of its `i`-th state (a box label: inside the box and meeting
no avoid box; a point label: within `theta_s`) and inside the union of the cells. Then

    CPre(Z)(q, s) = exists u: forall N: exists p in Paths_N(q) matched at s:
                    final(p) or (the step of B_N is inside the cells and
                                 forall successors s' of (s, N, u): Z(last(p), s'))

(`final(p)`: `p` visits a final state: the game ends won). `enabled(Z)` is the same before
`exists u`: a `PairSet` of 64-bit words of inputs per entry. "Every successor in Z" is one
query per box: a summed-area table of `Z` (ideal network: `Z` per cell) or the AND of packed
input words over the box (NCS: the successor `(xi', u)` carries the input). Both are
computed for every entry once and then only where `Z` changed nearby (`cpre`): the
fixed points of `synthesis/fixpoint.py` add or remove thin layers, so an iteration costs what
its layer touches.
"""

from __future__ import annotations

import hashlib

import numpy as np

from ..errors import SpecError
from .abstraction import GrowthArrays

__all__ = ["EntrySet", "PairSet", "LazyPairs", "GrowthGame", "spec_paths"]

ALL = np.uint64(0xFFFFFFFFFFFFFFFF)
#: entries per chunk of a full refresh
CHUNK = 1 << 16


class EntrySet:
    """A set of entries (booleans, shape (M,)); `&`, `|`, `~`, `==` as sets."""

    __slots__ = ("bits",)

    def __init__(self, bits: np.ndarray):
        self.bits = bits

    def __and__(self, other):
        if isinstance(other, (PairSet, LazyPairs)):
            return other & self
        return EntrySet(self.bits & other.bits)

    def __or__(self, other):
        return EntrySet(self.bits | other.bits)

    def __invert__(self):
        return EntrySet(~self.bits)

    def __eq__(self, other) -> bool:
        return isinstance(other, EntrySet) and np.array_equal(self.bits, other.bits)

    __hash__ = None


class PairSet:
    """A set of pairs (entry, input): words (M, W) of input bits, bit `u % 64` of word `u // 64`."""

    __slots__ = ("words",)

    def __init__(self, words: np.ndarray):
        self.words = words

    def __and__(self, other):
        if isinstance(other, EntrySet):
            return PairSet(np.where(other.bits[:, None], self.words, np.uint64(0)))
        return PairSet(self.words & other.words)

    def __or__(self, other):
        if isinstance(other, LazyPairs):
            other = PairSet(other.words)
        return PairSet(self.words | other.words)

    def __eq__(self, other) -> bool:
        return isinstance(other, PairSet) and np.array_equal(self.words, other.words)

    __hash__ = None


def _key(z: np.ndarray) -> bytes:
    """A digest of an entry set, to recognize the same set again."""
    return hashlib.blake2b(np.packbits(z).tobytes(), digest_size=16).digest()


class LazyPairs:
    """`enabled(z)` not yet evaluated: `entries & it` evaluates it at those entries only."""

    __slots__ = ("game", "z")

    def __init__(self, game, z: np.ndarray):
        self.game, self.z = game, z

    @property
    def words(self) -> np.ndarray:
        """Every entry's input words (M, W)."""
        g = self.game
        return g.words_at(self.z, np.arange(g.n_s)).reshape(g.size, g.words)

    def at(self, entries: np.ndarray) -> np.ndarray:
        """Input words (len(entries), W) of the entries of flat indices `entries`."""
        g = self.game
        entries = np.asarray(entries, dtype=np.int64)
        memo = g._memo.get(_key(self.z))
        if memo is not None and entries.size:  # the attractor's layer: computed by cpre already
            known, words = memo
            order = np.argsort(known)
            pos = np.searchsorted(known[order], entries)
            pos = np.minimum(pos, known.size - 1) if known.size else pos
            if known.size and np.array_equal(known[order][pos], entries):
                return words[order][pos]
        q, s = np.divmod(entries, g.n_s)
        states, inverse = np.unique(s, return_inverse=True)
        return g.words_at(self.z, states)[q, inverse]

    def __and__(self, other):
        if isinstance(other, EntrySet):
            words = np.zeros((other.bits.size, self.game.words), dtype=np.uint64)
            idx = np.flatnonzero(other.bits)
            words[idx] = self.at(idx)
            return PairSet(words)
        return PairSet(self.words) & other

    __rand__ = __and__

    def __or__(self, other):
        return PairSet(self.words) | other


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
    final state (`N` if none), and per entry state `q` (`n_q` = `q_init`) the indices of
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
                  "first_final": np.where(hits.any(axis=1), hits.argmax(axis=1), n)}
    return out


def _box_labels(automaton, theta_s: float):
    """Per spec state: (lo, hi, avoid) bounds a box must lie in, on the spec coordinates."""
    out = []
    for label in automaton.labels:
        if label.is_point:
            p = np.asarray(label.point)
            out.append((p - theta_s, p + theta_s, ()))
        else:
            out.append((np.asarray(label.lo), np.asarray(label.hi), label.avoid))
    return out


def _inside_label(c: np.ndarray, r: np.ndarray, bounds, tol: float = 1e-9) -> np.ndarray:
    """Boxes `(c, r)` (..., d) inside `[lo, hi]` and meeting no avoid box (closed, `tol`)."""
    lo, hi, avoid = bounds
    ok = np.all((c - r >= lo - tol) & (c + r <= hi + tol), axis=-1)
    for a_lo, a_hi in avoid:
        ok &= ~np.all((c - r <= np.asarray(a_hi) + tol) & (c + r >= np.asarray(a_lo) - tol), axis=-1)
    return ok


def _sat(mask: np.ndarray, shape) -> np.ndarray:
    """Summed-area table of a grid mask, zero-padded in front: `sat[k + 1]` sums `mask[: k + 1]`."""
    out = np.zeros(tuple(s + 1 for s in shape), dtype=np.int32)
    acc = mask.reshape(shape).astype(np.int32)
    for d in range(len(shape)):
        acc = np.cumsum(acc, axis=d, dtype=np.int32)
    out[(slice(1, None),) * len(shape)] = acc
    return out


def _box_count(sat: np.ndarray, lo, hi) -> np.ndarray:
    """Cells of the mask inside boxes `[lo, hi]` that lie in the grid: inclusion-exclusion over
    the `2^n` corners of each box in the summed-area table. `lo`, `hi`: one array per dimension
    (or arrays (..., n))."""
    if isinstance(lo, np.ndarray):
        lo, hi = [lo[..., d] for d in range(lo.shape[-1])], [hi[..., d] for d in range(hi.shape[-1])]
    n = len(lo)
    strides = np.cumprod((1,) + sat.shape[:0:-1])[::-1]
    base = sum(lo[d].astype(np.int64) * int(strides[d]) for d in range(n))  # the all-lower corner
    span = [(hi[d].astype(np.int64) + 1 - lo[d]) * int(strides[d]) for d in range(n)]
    flat = sat.ravel()
    total = np.zeros(np.shape(base), dtype=np.int64)
    for corner in range(1 << n):
        idx, lower = base, n
        for d in range(n):
            if corner >> d & 1:
                idx = idx + span[d]
                lower -= 1
        if lower % 2 == 0:
            total += flat[idx]
        else:
            total -= flat[idx]
    return total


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
        if automaton.accept:
            raise SpecError(f"spec {automaton.name!r}: accept (Buchi) specs are not supported by the "
                            "growth-bound model yet; use final states (reach) or a safety spec")
        self.arrays, self.automaton, self.theta_s = arrays, automaton, float(theta_s)
        names = problem.plant.state_names
        unknown = [c for c in automaton.coords if c not in names]
        if unknown:
            raise SpecError(f"spec {automaton.name!r} is over {', '.join(unknown)}, not a state of the "
                            f"plant ({', '.join(names)})")
        self.cols = np.array([names.index(c) for c in automaton.coords])
        a = arrays
        self.n_q = len(automaton.states)
        self.n_s, self.n_u, self.words = a.n_states, a.n_u, (a.n_u + 63) // 64
        self.size = (self.n_q + 1) * self.n_s
        self.paths = spec_paths(automaton, a.n_range)
        self.valid_u = np.zeros(self.words, dtype=np.uint64)
        for u in range(self.n_u):
            self.valid_u[u // 64] |= np.uint64(1) << np.uint64(u % 64)
        self._matched = {n: self._match(n) for n in a.n_range}  # n -> (P, n_s) bool
        self._window()
        self._shape = np.asarray(a.grid_x.shape, dtype=np.int32)
        if a.ideal:  # successor corners of (read-grid point, input), flat over both
            self._lo1 = np.ascontiguousarray(a.lo_off[:, :, 0].reshape(-1, a.grid_x.dim).T)
            self._hi1 = np.ascontiguousarray(a.hi_off[:, :, 0].reshape(-1, a.grid_x.dim).T)
        self._k_t = np.ascontiguousarray(a.k_cells.T)
        self._cpre = None
        self._memo: dict = {}  # key of z -> (entries that joined cpre(z), their input words)
        # entries with a hold count that no path matches can never be in a CPre
        possible = np.ones((self.n_q + 1, self.n_s), dtype=bool)
        for n in a.n_range:
            info = self.paths[n]
            possible &= np.stack([self._matched[n][info["starts"][q]].any(axis=0)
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
        labels = _box_labels(self.automaton, self.theta_s)
        out = np.ones((paths.shape[0], self.n_s), dtype=bool)
        s_all = np.arange(self.n_s)
        for start in range(0, self.n_s, CHUNK):
            s = s_all[start:start + CHUNK]
            xi, b = self._states(s)
            for i in range(n):  # tube box B_{i+1}
                if i == 0:
                    c, r = a.centres(1, xi, 0), np.broadcast_to(0.5 * a.grid_x.mu, (s.size, a.grid_x.dim))
                    inside = np.ones(s.size, dtype=bool)
                else:
                    c, r = a.centres(i + 1, xi, b), a.radius[b, i]
                    inside = a.box(i, xi, b)[2]
                c, r = c[:, self.cols], r[:, self.cols]
                ok = {q: _inside_label(c, r, labels[q]) & inside for q in np.unique(paths[:, i])}
                for p in range(paths.shape[0]):
                    out[p, start:start + s.size] &= ok[paths[p, i]]
        return out

    def _window(self) -> None:
        """Offsets `[dlo, dhi]` that hold every successor box of a cell (the reverse window)."""
        a = self.arrays
        js = [0] if a.ideal else [n - 1 for n in a.n_range]
        lo, hi = a.lo_off[:, :, js], a.hi_off[:, :, js]
        big = np.iinfo(np.int32).max // 4
        ok = (lo < big) & (hi < big)
        self.dlo = np.where(ok, lo, big).min(axis=(0, 1, 2))
        self.dhi = np.where(ok, hi, -big).max(axis=(0, 1, 2))
        if np.any(self.dlo > self.dhi):  # no successor box anywhere
            self.dlo = self.dhi = np.zeros(a.grid_x.dim, dtype=np.int64)
        self.window = np.stack(np.meshgrid(*(np.arange(l, h + 1) for l, h in zip(self.dlo, self.dhi)),
                                           indexing="ij"), axis=-1).reshape(-1, a.grid_x.dim)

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
        return self.false

    def enabled(self, z: EntrySet) -> "LazyPairs":
        """The pairs `(entry, u)` of the formula before `exists u`, for `z`: evaluated only for
        the entries a set of entries keeps (`entries & enabled(z)`), or all by `.words`."""
        return LazyPairs(self, z.bits.copy())

    def cpre(self, z: EntrySet) -> EntrySet:
        """The robust controllable predecessor of `z` (the module's formula).

        Evaluated in full once; then, for the next `z`, only at states near the cells where
        `z` lost an entry, and at states near new entries that are not yet in it (adding to `z`
        never disables an input).
        """
        z = z.bits
        if self._cpre is None:
            result = (self.words_at(z, np.arange(self.n_s)) != 0).any(axis=-1).ravel()
        else:
            z_old, result = self._cpre
            result = result.copy()
            states = lambda m: m.reshape(self.n_q + 1, self.n_s).any(axis=0)
            removed, added = states(z_old & ~z), states(z & ~z_old)
            todo = self._near_states(removed) if removed.any() else np.zeros(self.n_s, dtype=bool)
            if added.any():
                unsatisfied = (~result.reshape(self.n_q + 1, self.n_s) & self.possible).any(axis=0)
                todo |= self._near_states(added) & unsatisfied
            s = np.flatnonzero(todo)
            if s.size:
                words = self.words_at(z, s)
                hit = (words != 0).any(axis=-1)  # (n_q + 1, |s|)
                view = result.reshape(self.n_q + 1, self.n_s)
                new_q, new_s = np.nonzero(hit & ~view[:, s])
                view[:, s] = hit
                # the entries that join: the strategy asks for their inputs at this same z
                self._memo[_key(z)] = (new_q * self.n_s + s[new_s], words[new_q, new_s])
        self._cpre = (z.copy(), result)
        return EntrySet(result.copy())

    # ---- evaluation --------------------------------------------------------------------------

    def _near_states(self, changed_states: np.ndarray) -> np.ndarray:
        """States (n_s,) of the cells some successor box of which may hold a changed state's cell."""
        a = self.arrays
        cells = changed_states if a.ideal else changed_states.reshape(a.n_x, a.n_u).any(axis=1)
        near = self._near_cells(cells)
        return near if a.ideal else np.repeat(near, a.n_u)

    def _near_cells(self, cells: np.ndarray) -> np.ndarray:
        """Cells `xi` whose window `[k + dlo, k + dhi]` holds one of `cells`."""
        a = self.arrays
        shape = np.asarray(a.grid_x.shape)
        idx = np.flatnonzero(cells)
        out = np.zeros(a.n_x, dtype=bool)
        if idx.size * self.window.shape[0] <= a.n_x:  # few changes: enumerate their windows
            k = a.k_cells[idx][:, None, :] - self.window[None, :, :]
            ok = np.all((k >= 0) & (k < shape), axis=-1)
            out[np.ravel_multi_index(tuple(k[ok].T), a.grid_x.shape)] = True
            return out
        sat = _sat(cells, a.grid_x.shape)
        k = a.k_cells
        lo = np.clip(k + self.dlo, 0, shape - 1)
        hi = np.clip(k + self.dhi, 0, shape - 1)
        empty = np.any((k + self.dhi < 0) | (k + self.dlo > shape - 1), axis=1)
        return (_box_count(sat, lo, hi) > 0) & ~empty

    def words_at(self, z: np.ndarray, s_all: np.ndarray) -> np.ndarray:
        """Input words (n_q + 1, len(s_all), W) of the entries `(q, s)`, `s` in `s_all`, for `z`."""
        s_all = np.asarray(s_all, dtype=np.int64)
        out = np.empty((self.n_q + 1, s_all.size, self.words), dtype=np.uint64)
        step = max(1, CHUNK // (self.n_u if self.arrays.ideal else 1))
        cache: dict = {}
        for start in range(0, s_all.size, step):
            s = s_all[start:start + step]
            out[:, start:start + s.size] = self._evaluate(z, s, cache)
        return out

    def _evaluate(self, z: np.ndarray, s: np.ndarray, cache: dict) -> np.ndarray:
        """Input words (n_q + 1, len(s), W) for states `s`; `cache` keeps per-`z` tables."""
        zq = z.reshape(self.n_q + 1, self.n_s)
        acc = np.full((self.n_q + 1, s.size, self.words), ALL, dtype=np.uint64)
        for n in self.arrays.n_range:
            info, matched = self.paths[n], self._matched[n][:, s]
            ok = {}
            hold = np.zeros((self.n_q + 1, s.size, self.words), dtype=np.uint64)
            for q in range(self.n_q + 1):
                for p in info["starts"][q]:
                    if info["final"][p]:
                        bits = self.valid_u[None, :]
                    else:
                        last = int(info["states"][p, -1])
                        if last not in ok:
                            ok[last] = self._successors_in(zq[last], s, n, cache, last)
                        bits = ok[last]
                    hold[q] |= np.where(matched[p][:, None], bits, np.uint64(0))
            acc &= hold
        return acc

    def _successors_in(self, zq: np.ndarray, s: np.ndarray, n: int, cache: dict, q: int) -> np.ndarray:
        """(len(s), W) words: inputs whose every successor of `(s, n)` is in `zq` (spec state `q`)."""
        a = self.arrays
        if ("empty", q) not in cache:
            cache["empty", q] = not zq.any()
        if cache["empty", q]:  # no successor box lies in an empty set
            return np.zeros((s.size, self.words), dtype=np.uint64)
        xi, b = self._states(s)
        if a.ideal:  # successors of (xi, u) are the cells of B_2 under u: a summed-area query per u
            if ("sat", q) not in cache:
                cache["sat", q] = _sat(zq, a.grid_x.shape)
            k = self._k_t[:, xi]
            ru = a.r_index[xi][:, None] * self.n_u + np.arange(self.n_u)[None, :]
            inside = np.ones(ru.shape, dtype=bool)
            lo, hi = [], []
            for d in range(a.grid_x.dim):  # per dimension: arrays (K, n_u)
                lo.append(k[d][:, None] + self._lo1[d][ru])
                hi.append(k[d][:, None] + self._hi1[d][ru])
                inside &= (lo[d] >= 0) & (hi[d] < self._shape[d])
            volume = np.ones(ru.shape, dtype=np.int64)
            for d in range(a.grid_x.dim):
                lo[d] = np.where(inside, lo[d], 0)
                hi[d] = np.where(inside, hi[d], 0)
                volume *= hi[d] - lo[d] + 1
            full = _box_count(cache["sat", q], lo, hi) == volume
            return _pack(full & inside, self.words)
        # NCS: successors (xi', u), xi' in the box of (xi, b, n): AND of packed input words
        if ("packed", q) not in cache:
            cache["packed", q] = _pack(zq.reshape(a.n_x, self.n_u), self.words)
        words = cache["packed", q]
        lo, hi, inside = a.box(n, xi, b)
        ok = inside.copy()
        shape = np.array(a.grid_x.shape)
        lo = np.clip(lo, 0, shape - 1)
        hi = np.clip(hi, lo, shape - 1)
        ext = (hi - lo)[ok].max(axis=0) + 1 if ok.any() else np.ones(len(shape), np.int64)
        acc = np.where(ok[:, None], ALL, np.uint64(0)).astype(np.uint64)
        strides = np.cumprod((1,) + tuple(shape[:0:-1]))[::-1]
        base = (lo * strides).sum(axis=1)
        for off in np.ndindex(*ext):  # offsets within the largest box (a handful), not cells
            off = np.asarray(off)
            within = np.all(lo + off <= hi, axis=1)
            cell = base + int((off * strides).sum())
            acc &= np.where(within[:, None], words[np.where(within, cell, 0)], ALL)
        return acc


def _pack(bits: np.ndarray, words: int) -> np.ndarray:
    """`(K, n_u)` booleans -> `(K, words)` uint64, bit `u % 64` of word `u // 64`."""
    packed = np.packbits(bits, axis=1, bitorder="little")
    out = np.zeros((bits.shape[0], words * 8), dtype=np.uint8)
    out[:, :packed.shape[1]] = packed
    return out.view("<u8").astype(np.uint64)
