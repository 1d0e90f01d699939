"""The ideal network's growth game when every coordinate is read (no translation to factor):
pre-images indexed by each box's first cell, safety by a frontier of lost entries.

`GrowthIdealSolver` stores one pre-image per read point of a target, as offsets: compact when a
few read points stand for the whole grid (the vehicle's 35), but on a model whose every cell is
its own read point (the DC-DC converter) it lists every transition (3.8 M, sorted: most of
its time). Here the moves `(xi, u)` are sorted by the first cell of their successor box (one
entry per move, not per transition: one sort of packed codes, `_index`); the moves whose box
holds a cell `y` are those whose first cell is `y - o` for an offset `o` inside the largest box
extent, and whose own extent passes `o`: each (cell, move) pair is found once, as by a stored
pre-image.

Safety keeps one flag per (counted spec state, move), "every successor still in `Z`" (a
counter's `== 0`: it only ever flips once), and a layer that leaves `Z` clears the flags of its
pre-images; only the entries of a move whose flag just cleared are evaluated again. The first
evaluation, and the last one (the strategy), are done for every entry at once as dense masks.
Attractors use `GrowthIdealSolver`'s counters over the same pre-images.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ...errors import ParameterError
from .common import _BIG, _any_input, _dedupe, _noop, _pack, _ranges
from .growth import GrowthIdealSolver

__all__ = ["GrowthCellSolver", "takes"]


#: the largest table of `GrowthCellSolver._passes` (offsets x packed extents); past it the
#: extents are compared dimension by dimension
PASSES_MAX = 1 << 16


class _Identity:
    """`pad` and `unpad` of a grid without padding: a cell's move-space index is its own."""

    def __getitem__(self, idx):
        return np.asarray(idx)


_IDENTITY = _Identity()


def takes(game) -> bool:
    """Whether `GrowthCellSolver` fits `game`: the ideal network, every coordinate read, one
    box per move (no periodic coordinate's second interval)."""
    a = game.arrays
    return bool(a.ideal and not np.any(a.free) and a.lo_off.shape[0] == a.n_x and not getattr(a, "wrap", None))


class GrowthCellSolver(GrowthIdealSolver):
    """`GrowthIdealSolver`'s games on a model without free coordinates (`takes`), with
    pre-images indexed by first cell (`preimage`) and a frontier safety game (`safety`).

    Parameters
    ----------
    game : GrowthGame
        Its arrays, spec paths and matched paths (the sets are not used).
    """

    def __init__(self, game):
        if not takes(game):
            raise ParameterError("synthesize", "solver", "the first-cell growth solver takes the ideal "
                                 "network with every coordinate read")
        super().__init__(game)

    # ---- construction (replaces the parent's padded grid and per-read-point stencil) -----------

    def _grid(self) -> None:
        """Per move `(xi, u)`: whether its box is finite and inside the grid, and the index of
        `preimage` (`_index`): each move `xi * n_u + u` with its box's extent in one integer
        (`_bits` bits per dimension) and its first cell in the high half, sorted (one sort of
        nearly sorted runs, built by blocks on grid-shaped views: no (moves, n) array)."""
        a = self.arrays
        shape = tuple(int(s) for s in a.grid_x.shape)
        n, n_x, n_u = len(shape), a.n_x, self.n_u
        self.shape = np.asarray(shape, dtype=np.int64)
        self.read = np.ones(n, dtype=bool)
        self.strides = np.cumprod((1,) + shape[:0:-1])[::-1].astype(np.int64)
        itype = np.int32 if n_x < 1 << 30 else np.int64
        axes = []
        for d in range(n):
            axis = [1] * n
            axis[d] = shape[d]
            axes.append(np.arange(shape[d], dtype=itype).reshape(axis))
        lo_all, hi_all = a.lo_off[:, :, 0], a.hi_off[:, :, 0]  # (n_x, n_u, n) int32 views
        # extents take the bits the high half leaves (4 per dimension at most); a box wider
        # than that (seen while packing) sends the build to the sort of the keys
        room = 32 - int(n_x * n_u - 1).bit_length()
        self._bits = min(4, room // n) if n_x < 1 << 31 else 0
        if self._bits < 1 or not self._index(axes, lo_all, hi_all, fits=True):
            wide = max(int(np.where((lo_all[..., d] > -_BIG) & (hi_all[..., d] < _BIG),
                                    hi_all[..., d] - lo_all[..., d], 0).max(initial=0)) for d in range(n))
            self._bits = max(1, wide.bit_length())
            self._index(axes, lo_all, hi_all, fits=False)
        self._offs = np.stack(np.unravel_index(np.arange(int(np.prod(self.extent))), tuple(self.extent)), axis=-1)
        self.n_p = n_x
        self.pad = self.unpad = _IDENTITY

    def _index(self, axes, lo_all, hi_all, fits: bool) -> bool:
        """`_grid`'s index: the moves' codes, `ok`, `indptr`, `extent`; with `fits`, the first
        cell rides in the high half of each code (one sort), and False is returned (nothing
        kept) if a box is wider than `_bits` allow; else the keys are sorted apart."""
        a = self.arrays
        shape = tuple(int(s) for s in self.shape)
        n, n_x, n_u = len(shape), a.n_x, self.n_u
        itype = axes[0].dtype
        self.ok = np.zeros((n_x, n_u), dtype=bool)
        code = np.empty(n_x * n_u, dtype=np.int64)  # trimmed below
        keys = None if fits else np.empty(n_x * n_u, dtype=np.int64)
        counts = np.zeros(n_x, dtype=np.int32 if n_x * n_u < 1 << 31 else np.int64)
        extent = np.zeros(n, dtype=np.int64)
        rows = max(1, (1 << 16) // max(1, n_x // shape[0]))  # blocks of the first axis: small temporaries
        at = 0
        for u in range(n_u):
            for r0 in range(0, shape[0], rows):
                block = slice(r0, min(r0 + rows, shape[0]))
                part = (block.stop - block.start,) + shape[1:]
                ok = np.ones(part, dtype=bool)
                first = np.zeros(part, dtype=itype)
                ext = []
                for d in range(n):  # a flow that is not finite has corners far out (abstraction)
                    lo = lo_all[:, u, d].reshape(shape)[block]
                    hi = hi_all[:, u, d].reshape(shape)[block]
                    k_lo = (axes[d][block] if d == 0 else axes[d]) + lo
                    e = hi - lo
                    ok &= (k_lo >= 0) & (k_lo + e <= shape[d] - 1) & (e >= 0)
                    k_lo *= int(self.strides[d])
                    first += k_lo  # wraps only where not ok
                    ext.append(e)
                ok = ok.ravel()
                base = r0 * (n_x // shape[0])  # the block's first cell
                self.ok[base:base + ok.size, u] = ok
                xi = np.flatnonzero(ok)
                out = code[at:at + xi.size]
                np.add(xi, base, out=out)
                out *= n_u
                out += u
                out <<= self._bits * n
                for d in range(n):
                    tmp = ext[d].ravel()[xi].astype(np.int64)
                    extent[d] = max(extent[d], int(tmp.max(initial=-1)) + 1)
                    if extent[d] > 1 << self._bits:
                        return False
                    tmp <<= self._bits * (n - 1 - d)
                    out |= tmp
                key = first.ravel()[xi]
                if key.size:
                    k0 = int(key.min())
                    band = np.bincount(key - k0)
                    counts[k0:k0 + band.size] += band.astype(counts.dtype, copy=False)
                if fits:
                    tmp = key.astype(np.int64)
                    tmp <<= 32
                    out |= tmp
                else:
                    keys[at:at + key.size] = key
                at += key.size
        self.extent = extent  # the largest box, per dimension
        self.indptr = np.zeros(n_x + 1, dtype=counts.dtype)
        np.cumsum(counts, out=self.indptr[1:])
        del counts
        code = code[:at]
        if fits:
            code.sort()  # the keys' runs are nearly sorted; each value is distinct
            code &= 0xFFFFFFFF
            self.code = code.astype(np.uint32)  # half the bytes kept
        else:
            self.code = code[np.argsort(keys[:at], kind="stable")]
        return True

    def _stencil(self) -> None:
        """No stencil: `preimage` reads the first-cell index of `_grid`."""
        self.key = None

    def _counters(self) -> None:
        """The attractor's counters are made on first use (`start`): safety uses flags."""
        self._ones = np.ones(0, dtype=np.int16)

    @property
    def volume(self) -> np.ndarray:
        """`(n_x, n_u)`: the box's cell count where it qualifies, else 0."""
        a, vol = self.arrays, np.ones((self.arrays.n_x, self.n_u), dtype=np.int64)
        for d in range(self.shape.size):
            vol *= a.hi_off[:, :, 0, d].astype(np.int64) - a.lo_off[:, :, 0, d] + 1
        return np.where(self.ok, vol, 0)

    @property
    def start(self) -> np.ndarray:
        """`start[xi, u]`: the box's cell count, past any count where it never qualifies
        (`GrowthIdealSolver._counters`), made once."""
        if "_start" not in self.__dict__:
            volume = self.volume
            vmax = int(volume.max(initial=0))
            self.dtype = np.int16 if vmax < (1 << 14) else np.int32
            self.never = vmax + 1
            self._start = np.where(self.ok, volume, self.never).astype(self.dtype)
            self._ones = np.ones(0, dtype=self.dtype)
        return self._start

    # ---- pre-images -------------------------------------------------------------------------

    def preimage(self, cells: np.ndarray) -> np.ndarray:
        """Moves `xi * n_u + u` whose box holds one of `cells`, once per (cell, move): those
        whose first cell is `y - o` and whose extent passes `o`, for each offset `o`."""
        cells = np.asarray(cells, dtype=np.int64)
        n, offs = self.shape.size, self._offs
        k = np.unravel_index(cells, tuple(self.shape))
        key = (cells[None, :] - (offs @ self.strides)[:, None]).ravel()  # first cells y - o, per o
        valid = np.ones((offs.shape[0], cells.size), dtype=bool)
        for d in range(n):
            if offs[:, d].any():  # y - o stays on the grid along d
                valid &= k[d][None, :] >= offs[:, d:d + 1]
        valid = valid.ravel()
        key = key[valid]
        start = self.indptr[key]
        lengths = self.indptr[key + 1] - start
        at = _ranges(start, lengths)
        code = self.code[at].astype(np.int64)
        which = np.repeat(self._which(cells.size)[valid], lengths)  # the offset each was looked up by
        b = self._bits
        if offs.shape[0] << (b * n) <= PASSES_MAX:  # one lookup per candidate
            keep = self._passes[which, code & ((1 << (b * n)) - 1)]
        else:
            keep = np.ones(at.size, dtype=bool)
            for d in range(n):
                keep &= (code >> (b * (n - 1 - d))) & ((1 << b) - 1) >= offs[which, d]
        return code[keep] >> (b * n)

    def _which(self, size: int) -> np.ndarray:
        """`repeat(arange(len(offs)), size)`, narrow, kept for the largest `size` asked."""
        w = self.__dict__.get("_which_cache")
        if w is None or w.shape[1] < size:
            w = self._which_cache = np.repeat(np.arange(self._offs.shape[0], dtype=np.int16)[:, None],
                                              max(size, 2 * (0 if w is None else w.shape[1])), axis=1)
        return w[:, :size].ravel()

    @property
    def _passes(self) -> np.ndarray:
        """`(offsets, 2 ** (bits n))` bool: the packed extent `e` passes offset `o` (`e >= o`
        on every dimension), made once."""
        t = self.__dict__.get("_passes_table")
        if t is None:
            n, b = self.shape.size, self._bits
            e = np.arange(1 << (b * n), dtype=np.int64)
            t = np.ones((self._offs.shape[0], e.size), dtype=bool)
            for d in range(n):
                t &= ((e >> (b * (n - 1 - d))) & ((1 << b) - 1))[None, :] >= self._offs[:, d:d + 1]
            self._passes_table = t
        return t

    # ---- safety by a frontier ---------------------------------------------------------------

    def _dense(self, good: dict) -> np.ndarray:
        """`(n_q + 1, n_s, n_u)`: the inputs of every entry whose successors, at each counted
        spec state `q'`, are as `good[q']` ((n_x, n_u) bool) says."""
        out = np.zeros((self.n_q + 1, self.n_s, self.n_u), dtype=bool)
        for p in range(self.last.size):
            m = self.matched[p]
            bits = m[:, None] if self.final[p] else m[:, None] & good[int(self.last[p])]
            for q in np.flatnonzero(self.in_start[:, p]):
                out[q] |= bits
        return out

    def _evaluate_good(self, q: np.ndarray, xi: np.ndarray, good: dict) -> np.ndarray:
        """`(K, n_u)`: `evaluate` with flags in place of counters."""
        out = np.zeros((q.size, self.n_u), dtype=bool)
        for p in range(self.last.size):
            rows = np.flatnonzero(self.in_start[q, p] & self.matched[p, xi])
            if not rows.size:
                continue
            if self.final[p]:
                out[rows] = True
            else:
                out[rows] |= good[int(self.last[p])][xi[rows]]
        return out

    def safety(self, close: np.ndarray, step: Callable[[], None] = _noop):
        """`nu Z. Close and CPre(Z)`: `(rank, words, iterations)` as `GrowthIdealSolver.safety`
        (`rank` int8; `words` uint8 when there are at most 8 inputs: the same bits)."""
        size = (self.n_q + 1) * self.n_s
        good = {qc: self.ok.copy() for qc in self.counted}  # Z starts as Close: every valid move
        rank = np.zeros(size, dtype=np.int8)  # 0 on Z, -1 elsewhere: a byte each
        rank[~close] = -1
        gone = np.flatnonzero(~close)
        cand = None  # None: every entry of Close, evaluated densely
        if gone.size:
            cand = np.concatenate([self._clear(gone, good, rank, close), np.flatnonzero(close)])
            cand = np.unique(cand)
        iterations = 0
        while True:
            step()
            iterations += 1
            if cand is None:
                ok = _any_input(self._dense(good)).ravel()
                lost = np.flatnonzero(close & ~ok)
            else:
                if not cand.size:
                    break
                q, xi = np.divmod(cand, self.n_s)
                lost = cand[~_any_input(self._evaluate_good(q, xi, good))]
            if not lost.size:
                break
            rank[lost] = -1
            cand = self._clear(lost, good, rank, close)
        bits = self._dense(good).reshape(size, self.n_u)
        bits &= (rank == 0)[:, None]
        return rank, _pack(bits, self.words, narrow=True), iterations

    def _clear(self, lost: np.ndarray, good: dict, rank: np.ndarray, close: np.ndarray) -> np.ndarray:
        """Clear the flags of the moves whose box holds a cell of `lost` (entries that left `Z`)
        at its spec state; the entries still in `Z` to evaluate again (sources of a cleared move)."""
        def clear(flat: np.ndarray, moves: np.ndarray) -> np.ndarray:
            hit = moves[flat[moves]]
            flat[hit] = False
            return hit

        e = self._touched(lost, good, clear, rank.size)
        return e[close[e] & (rank[e] == 0)]

    def _distinct(self, idx: np.ndarray, size: int) -> np.ndarray:
        """The distinct values of `idx`, sorted: by a sort when they are few beside `size`."""
        return _dedupe(idx, size)
