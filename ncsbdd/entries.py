"""Keys of product entries `(s, p)`, `s = (xi, a, b, N)`: one integer each, sorted = entry order.

Below the solvers and the controllers, which all index entries the same way.
"""

from __future__ import annotations

import numpy as np

__all__ = ["encode_entry", "decode_entry", "find_sorted"]


def encode_entry(n, xi, a, b, p, n_x: int, n_u: int, n_paths: int) -> np.ndarray:
    """The key of product entries `(s, p)`, `s = (xi, a, b, N)`: sorted keys are the entry order."""
    return (((np.asarray(n, np.int64) * n_x + xi) * n_u + a) * n_u + b) * n_paths + p


def decode_entry(key, n_x: int, n_u: int, n_paths: int):
    """`(n, xi, a, b, p)` of keys made by `encode_entry`."""
    key, p = np.divmod(np.asarray(key, np.int64), n_paths)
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
