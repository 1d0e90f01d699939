"""The explicit growth-bound game's sets, for the set protocol of `synthesis/fixpoint.py`.

`EntrySet`: product entries as a boolean mask. `PairSet`: pairs (entry, input) as 64-bit words
of inputs per entry. `LazyPairs`: `enabled(z)` not yet evaluated (`entries & it` evaluates it
at those entries only, through the game). `SparsePairs`: the strategy's union of layers, one
part per layer, dense only when asked (`.words`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["EntrySet", "PairSet", "LazyPairs", "SparsePairs"]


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
        if isinstance(other, (LazyPairs, SparsePairs)):
            other = PairSet(other.words)
        return PairSet(self.words | other.words)

    def __eq__(self, other) -> bool:
        return isinstance(other, PairSet) and np.array_equal(self.words, other.words)

    __hash__ = None


class LazyPairs:
    """`enabled(z)` not yet evaluated: `entries & it` evaluates it at those entries only (`zm`:
    the target of the marked paths, None when they have none of their own)."""

    __slots__ = ("game", "z", "zm")

    def __init__(self, game, z: np.ndarray, zm: np.ndarray | None = None):
        self.game, self.z, self.zm = game, z, zm

    @property
    def words(self) -> np.ndarray:
        """Every entry's input words (M, W)."""
        g = self.game
        return g.words_at(self.z, np.arange(g.n_s), self.zm).reshape(g.size, g.words)

    def at(self, entries: np.ndarray) -> np.ndarray:
        """Input words (len(entries), W) of the entries of flat indices `entries`."""
        g = self.game
        entries = np.asarray(entries, dtype=np.int64)
        words = g.memo.get(g.memo_key(self.z, self.zm), entries)
        if words is not None:  # the attractor's layer: computed by cpre already
            return words
        q, s = np.divmod(entries, g.n_s)
        states, inverse = np.unique(s, return_inverse=True)
        return g.words_at(self.z, states, self.zm)[q, inverse]

    def __and__(self, other):
        if isinstance(other, EntrySet):
            idx = np.flatnonzero(other.bits)
            return SparsePairs(other.bits.size, [(idx, self.at(idx))])
        return PairSet(self.words) & other

    __rand__ = __and__

    def __or__(self, other):
        return PairSet(self.words) | other


class SparsePairs:
    """A set of pairs (entry, input) held as parts `(entries, words)`: the strategy's union of
    one part per attractor layer, without a dense array per layer; `.words` is dense."""

    __slots__ = ("size", "parts")

    def __init__(self, size: int, parts: list):
        self.size, self.parts = size, parts

    @property
    def words(self) -> np.ndarray:
        width = max((w.shape[1] for _, w in self.parts), default=1)
        out = np.zeros((self.size, width), dtype=np.uint64)
        for idx, w in self.parts:  # each part's entries are distinct
            out[idx] |= w
        return out

    def __or__(self, other):
        if isinstance(other, SparsePairs):
            return SparsePairs(self.size, self.parts + other.parts)
        return PairSet(self.words) | other

    __ror__ = __or__

    def __and__(self, other):
        return PairSet(self.words) & other
