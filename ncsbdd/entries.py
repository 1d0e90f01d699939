"""Keys of product entries `(s, p)`, `s = (xi, a, b, N)`: one integer each, sorted = entry order;
a digest of a set of entries, and the input words `cpre` found at a set (`InputMemo`).

Below the solvers and the controllers, which all index entries the same way.
"""

from __future__ import annotations

import hashlib

import numpy as np

__all__ = ["encode_entry", "decode_entry", "find_sorted", "set_digest", "InputMemo"]


#: hold counts a key can hold in int64; beyond, keys are Python integers (object arrays)
_N_BOUND = 64


def _dtype(n_x: int, n_u: int, n_paths: int):
    """int64 while every key fits (always, for models held in memory), else exact Python ints
    (on-the-fly synthesis at the paper's grids: 1e8 points x 50,001^2 inputs x paths)."""
    return np.int64 if _N_BOUND * n_x * n_u * n_u * max(n_paths, 1) < 2 ** 63 else object


def encode_entry(n, xi, a, b, p, n_x: int, n_u: int, n_paths: int) -> np.ndarray:
    """The key of product entries `(s, p)`, `s = (xi, a, b, N)`: sorted keys are the entry order."""
    dtype = _dtype(n_x, n_u, n_paths)
    if dtype is object:
        xi, a, b, p = (np.asarray(v).astype(np.int64).astype(object) for v in (xi, a, b, p))
    return (((np.asarray(n, np.int64).astype(dtype) * n_x + xi) * n_u + a) * n_u + b) * n_paths + p


def decode_entry(key, n_x: int, n_u: int, n_paths: int):
    """`(n, xi, a, b, p)` of keys made by `encode_entry` (int64 arrays)."""
    dtype = _dtype(n_x, n_u, n_paths)
    key = np.asarray(key, dtype)
    if dtype is object:  # np.divmod has no object loop
        key, p = key // n_paths, key % n_paths
        key, b = key // n_u, key % n_u
        key, a = key // n_u, key % n_u
        n, xi = key // n_x, key % n_x
        return tuple(np.asarray(v).astype(np.int64) for v in (n, xi, a, b, p))
    key, p = np.divmod(key, n_paths)  # one pass for both, and no copies after
    key, b = np.divmod(key, n_u)
    key, a = np.divmod(key, n_u)
    n, xi = np.divmod(key, n_x)
    return n, xi, a, b, p


def find_sorted(sorted_keys: np.ndarray, keys) -> np.ndarray:
    """Index of each key in the sorted array `sorted_keys`, -1 where it is absent."""
    if not sorted_keys.size:
        return np.full(np.shape(keys), -1, dtype=np.int64)
    pos = np.minimum(np.searchsorted(sorted_keys, keys), sorted_keys.size - 1)
    return np.where(sorted_keys[pos] == keys, pos, -1)


def set_digest(mask: np.ndarray) -> bytes:
    """A digest of a set of entries (a boolean mask), to recognize the same set again."""
    return hashlib.blake2b(np.packbits(mask).tobytes(), digest_size=16).digest()


class InputMemo:
    """The entries a game's `cpre` found at a set `z`, with their input words, for the strategy:
    it asks for them again at the same `z` (an attractor's layer, a safety game's fixed point).

    At most `limit` entries are kept over all sets, the oldest set dropped first: an attractor
    keeps all its layers, a safety game its last iterate.
    """

    def __init__(self, limit: int):
        self.limit = limit
        self._known: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

    def keep(self, z: np.ndarray, entries: np.ndarray, words: np.ndarray) -> None:
        """`cpre` at the set `z` (a mask) found `entries` (flat indices), with these input words."""
        if entries.size > 1 and np.any(entries[1:] < entries[:-1]):
            order = np.argsort(entries)
            entries, words = entries[order], words[order]
        self._known[set_digest(z)] = (entries, words)
        while sum(e.size for e, _ in self._known.values()) > self.limit and len(self._known) > 1:
            del self._known[next(iter(self._known))]

    def get(self, z: np.ndarray, entries: np.ndarray) -> np.ndarray | None:
        """The input words of `entries` at `z`, or None unless a `cpre` at `z` found them all."""
        known = self._known.get(set_digest(z))
        if known is None:
            return None
        found, words = known
        pos = find_sorted(found, entries)
        return words[pos] if (pos >= 0).all() else None
