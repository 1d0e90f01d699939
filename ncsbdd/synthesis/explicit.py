"""The explicit backend's set algebra and CPre: masks over the product entries, numpy only.

It is the reference for the BDD backend: same product, same fixed points (`fixpoint.py`),
no BDDs.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..entries import InputMemo, find_sorted
from ..memory import guard
from .fixpoint import EntryMarks
from .product import Product

__all__ = ["ExplicitGame", "Mask"]


class Mask:
    """A set of entries (shape (M,)) or of pairs (entry, input) (shape (M, n_u)) as booleans.

    `&`, `|`, `~` as sets; `==` is set equality. A set of entries `&` a set of pairs keeps the
    pairs of those entries.
    """

    __slots__ = ("bits",)

    def __init__(self, bits: np.ndarray):
        self.bits = bits

    @staticmethod
    def _align(a: np.ndarray, b: np.ndarray):
        if a.ndim < b.ndim:
            return a[:, None], b
        if b.ndim < a.ndim:
            return a, b[:, None]
        return a, b

    def __and__(self, other: "Mask") -> "Mask":
        if isinstance(other, _Enabled):
            return other & self
        return Mask(np.logical_and(*self._align(self.bits, other.bits)))

    def __or__(self, other: "Mask") -> "Mask":
        return Mask(np.logical_or(*self._align(self.bits, other.bits)))

    def __invert__(self) -> "Mask":
        return Mask(~self.bits)

    def __eq__(self, other) -> bool:
        return isinstance(other, Mask) and np.array_equal(self.bits, other.bits)

    __hash__ = None


def _ranges(lo: np.ndarray, count: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The indices `lo[k] .. lo[k] + count[k] - 1` of every `k`, concatenated, and where each
    range starts in them."""
    first = np.cumsum(count) - count
    return np.repeat(lo - first, count) + np.arange(int(count.sum())), first


def _pack(hits: np.ndarray, words: int) -> np.ndarray:
    """`(K, n_u)` booleans -> `(K, words)` uint64, bit `u % 64` of word `u // 64`."""
    packed = np.packbits(hits, axis=1, bitorder="little")
    out = np.zeros((hits.shape[0], words * 8), dtype=np.uint8)
    out[:, :packed.shape[1]] = packed
    return out.view("<u8").astype(np.uint64)


@dataclass
class ExplicitGame:
    """Successor tables of the product, built once.

    A successor of entry `i` under input `u` and spec path `p'` in `Post(p)` is the entry
    `(xi', b, u, |p'|, p')`. For `|p'| >= 2`, `xi' = G(s)`: its *class* `(xi', a' = b, p')` does
    not depend on `u`, and a class with an input is one entry at most; so the table lists the
    pairs `(i, p')` with the class they lead to, sorted by `(i, |p'|)`, and a value per entry
    is looked up as `table[class, u]` for all inputs at once. For `|p'| = 1`,
    `xi' = F(x_N, u)` depends on `u`: those pairs keep their successor entry per input.

    Attributes
    ----------
    pair_class : ndarray (E,)
        Class reached by each pair with `|p'| >= 2`, -1 when no entry has it.
    starts : ndarray (G,)
        First pair of each group `(i, N')`, `N' >= 2`; entry `full[k]` owns groups
        `k * n_hold2 ..`.
    one_entry : ndarray (E1, n_u) int32
        For the pairs with `|p'| = 1`: the successor entry under each input (`M`: none).
    one_starts : ndarray (F,)
        First such pair of each entry of `full` (empty when `N_min > 1`).
    full : ndarray (F,)
        Entries whose `Post(p)` offers every hold count (the others lose at once).
    entry_class : ndarray (M,)
        Class of each entry (its `(xi, a, p)`).
    """

    product: Product
    pair_class: np.ndarray
    starts: np.ndarray
    one_entry: np.ndarray
    one_starts: np.ndarray
    full: np.ndarray
    entry_class: np.ndarray
    n_classes: int
    n_u: int
    n_hold2: int

    @classmethod
    def build(cls, product: Product) -> "ExplicitGame":
        arr, paths = product.arrays, product.paths
        n_u, n_p, m = arr.n_u, paths.size, product.size
        # before the fixed point rather than after it: the controller's table (a bool per entry
        # and input) and the game's pairs and bit sets, about 400 bytes per entry (measured: 5.0 GB
        # for the 14.4 M entries of the coarse loop b at mu_x 0.05, mu_u 0.1)
        guard(m * (n_u + 400), f"the explicit game and its controller's table ({m:,} product states x "
              f"{n_u:,} inputs)", "coarsen mu_x or mu_u, or synthesize with --backend bdd")
        holds2 = [n for n in arr.holds if n >= 2]
        xi_next = product.xi_next
        class_keys, entry_class = np.unique((product.xi * n_u + product.a) * n_p + product.p,
                                            return_inverse=True)
        # pairs (i, p'), p' in Post(p_i), sorted by (i, |p'|): Post(p) as CSR over p
        post = paths.post[np.lexsort((paths.length[paths.post[:, 1]], paths.post[:, 0]))]
        first = np.searchsorted(post[:, 0], np.arange(n_p + 1))
        fan = first[product.p + 1] - first[product.p]
        entry = np.repeat(np.arange(m), fan)
        offset = np.arange(entry.size) - np.repeat(np.cumsum(fan) - fan, fan)
        p_next = post[first[product.p][entry] + offset, 1]
        n_next = paths.length[p_next]
        # a pair with N' >= 2 leads somewhere only if G(s) is in X
        live = (n_next == 1) | (xi_next[entry] >= 0)
        entry, p_next, n_next = entry[live], p_next[live], n_next[live]
        # an entry can win only if Post(p) has paths of every hold count
        reached = np.zeros((m, len(arr.holds)), dtype=bool)
        reached[entry, arr.holds.offset(n_next)] = True
        full = np.flatnonzero(reached.all(axis=1))
        keep = np.isin(entry, full)
        entry, p_next, n_next = entry[keep], p_next[keep], n_next[keep]
        two = n_next >= 2
        e2, p2, n2 = entry[two], p_next[two], n_next[two]
        pair_class = find_sorted(class_keys, (xi_next[e2] * n_u + product.b[e2]) * n_p + p2)
        group = e2 * len(holds2) + (n2 - 2)
        starts = np.flatnonzero(np.r_[True, group[1:] != group[:-1]]) if group.size else group
        e1, p1 = entry[~two], p_next[~two]
        u = np.arange(n_u)[None, :]
        xi1 = product.next_sample(e1[:, None], u, 1)
        hit = product.one_entries(xi1, product.b[e1, None], u, p1[:, None])
        hit = np.where((xi1 >= 0) & (hit >= 0), hit, m).astype(np.int32)
        one_starts = np.flatnonzero(np.r_[True, e1[1:] != e1[:-1]]) if e1.size else e1
        return cls(product, pair_class, starts, hit, one_starts, full, entry_class,
                   int(class_keys.size), n_u, len(holds2))

    # ---- the set protocol ------------------------------------------------------------------

    @property
    def close(self) -> Mask:
        """Every entry: the product holds only entries that satisfy `Close`."""
        return Mask(np.ones(self.product.size, dtype=bool))

    @property
    def false(self) -> Mask:
        return Mask(np.zeros(self.product.size, dtype=bool))

    @property
    def final(self) -> Mask:
        return Mask(self.product.final.copy())

    @property
    def accept(self) -> Mask:
        return Mask(self.product.accept.copy())

    @cached_property
    def _marks(self) -> EntryMarks:
        """`cpre` and `enabled` with marked moves: the marks lie on the entries (`Product.marked`)."""
        marked = self.product.marked
        marks = Mask(np.zeros(self.product.size, dtype=bool) if marked is None else marked.copy())
        return EntryMarks(self.cpre, self.enabled, marks, self.close, self.false)

    @cached_property
    def _class_slots(self):
        """Where each entry's value goes in the class table `(class, u // 64)`, sorted once:
        `(order, first of each slot, the slot, bit within its word)`."""
        b = self.product.b
        slot = self.entry_class * ((self.n_u + 63) // 64) + b // 64
        order = np.argsort(slot, kind="stable")
        first = np.flatnonzero(np.r_[True, slot[order][1:] != slot[order][:-1]]) if order.size else order
        return order, first, slot[order][first], (b[order] % 64).astype(np.uint64)

    @cached_property
    def _full_pos(self) -> np.ndarray:
        """Position of each entry in `full` (-1 for the others)."""
        pos = np.full(self.product.size, -1, dtype=np.int64)
        pos[self.full] = np.arange(self.full.size)
        return pos

    def _input_bits(self, z: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """`(M, W)` uint64: bit `u` set when input `u` keeps every successor inside `z`; with
        `rows` (sorted entries), for those entries only (`(len(rows), W)`).

        `forall N': exists p' in Post(p), |p'| = N': z(successor)` on bit sets of inputs (64 to
        a word): one word per pair instead of `n_u` values.
        """
        m, words = self.product.size, (self.n_u + 63) // 64
        if rows is None:
            out, at = np.zeros((m, words), dtype=np.uint64), np.arange(self.full.size)
        else:
            out = np.zeros((rows.size, words), dtype=np.uint64)
            pos = self._full_pos[rows]
            at = pos[pos >= 0]
        if not at.size:
            return out
        acc = np.full((at.size, words), np.iinfo(np.uint64).max, dtype=np.uint64)
        whole = at.size == self.full.size
        if self.n_hold2:
            order, first, group_slot, shift = self._class_slots
            table = np.zeros((self.n_classes + 1) * words, dtype=np.uint64)  # last row: no entry
            if order.size:
                table[group_slot] = np.bitwise_or.reduceat(z[order].astype(np.uint64) << shift, first)
            table = table.reshape(self.n_classes + 1, words)
            if whole:
                pairs, starts = self.pair_class, self.starts
            else:
                groups = (at[:, None] * self.n_hold2 + np.arange(self.n_hold2)).ravel()
                bounds = np.r_[self.starts, self.pair_class.size]
                idx, starts = _ranges(bounds[groups], bounds[groups + 1] - bounds[groups])
                pairs = self.pair_class[idx]
            hit = table[pairs]
            if starts.size < hit.shape[0]:  # some hold count has several paths p'
                hit = np.bitwise_or.reduceat(hit, starts, axis=0)
            acc &= np.bitwise_and.reduce(hit.reshape(at.size, self.n_hold2, words), axis=1)
        if self.one_starts.size:
            if whole:
                one, starts = self.one_entry, self.one_starts
            else:
                bounds = np.r_[self.one_starts, self.one_entry.shape[0]]
                idx, starts = _ranges(bounds[at], bounds[at + 1] - bounds[at])
                one = self.one_entry[idx]
            hit = _pack(np.append(z, False)[one], words)  # packed first: the OR runs on words
            if starts.size < hit.shape[0]:  # some entry has several paths p' of length 1
                hit = np.bitwise_or.reduceat(hit, starts, axis=0)
            acc &= hit
        if rows is None:
            out[self.full] = acc
        else:
            out[pos >= 0] = acc
        return out

    def enabled(self, z: Mask, among: Mask | None = None, marked: Mask | None = None) -> "_Enabled | Mask":
        """`(M, n_u)`: `forall N': exists p' in Post(p), |p'| = N': z(successor, p')` (from a
        marked entry: `marked(successor, p')`); evaluated at the entries of `among` (or when
        restricted later, `entries & enabled(z)`) only."""
        if marked is not None:
            return self._marks.enabled(z, among, marked)
        pairs = _Enabled(self, z.bits)
        return pairs if among is None else among & pairs

    def cpre(self, z: Mask, among: Mask | None = None, marked: Mask | None = None) -> Mask:
        """The robust controllable predecessor of the entry set `z`, evaluated at the entries of
        `among` only (all when None); with `marked`, that of `marked` at the marked entries
        (`fixpoint.EntryMarks`).

        The input bits of the entries it finds are kept (`_memo`): the strategy asks for them
        again, at the same `z`.
        """
        if marked is not None:
            return self._marks.cpre(z, among, marked)
        rows = np.arange(self.product.size) if among is None else np.flatnonzero(among.bits)
        bits = self._input_bits(z.bits, None if among is None else rows)
        hit = (bits != 0).any(axis=1)
        self._memo.keep(z.bits, rows[hit], bits[hit])
        out = np.zeros(self.product.size, dtype=bool)
        out[rows[hit]] = True
        return Mask(out)

    @cached_property
    def _memo(self) -> InputMemo:
        return InputMemo(self.product.size)

    def input_bits_at(self, z: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """`_input_bits(z, rows)`, read from `_memo` where a `cpre` at `z` found `rows`."""
        words = self._memo.get(z, rows)
        return self._input_bits(z, rows) if words is None else words


class _Enabled:
    """`enabled(z)` not yet evaluated: `entries & it` evaluates it at those entries only (the
    strategy asks for one attractor layer at a time)."""

    __slots__ = ("game", "z")

    def __init__(self, game: ExplicitGame, z: np.ndarray):
        self.game, self.z = game, z

    def __and__(self, entries: Mask) -> Mask:
        rows = np.flatnonzero(entries.bits)
        words = self.game.input_bits_at(self.z, rows).astype("<u8")  # bit u of word u // 64
        bits = np.unpackbits(words.view(np.uint8), axis=1, bitorder="little")[:, :self.game.n_u]
        out = np.zeros((entries.bits.size, self.game.n_u), dtype=bool)
        out[rows] = bits.view(bool)
        return Mask(out)

    __rand__ = __and__
