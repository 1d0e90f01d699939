"""What the linear-time solvers share: bit packing, deduplication and index ranges in bulk."""

from __future__ import annotations

import numpy as np

#: corners of a box beyond this mark a flow that is not finite (`growth.abstraction`)
_BIG = np.iinfo(np.int32).max // 4


def _noop() -> None:
    pass


def _pack(bits: np.ndarray, words: int, narrow: bool = False) -> np.ndarray:
    """`(K, n_u)` booleans -> `(K, words)` uint64, bit `u % 64` of word `u // 64` (with
    `narrow`, uint8 when `n_u <= 8`: the same values, an eighth of the bytes)."""
    if words == 1 and bits.shape[1] <= 8:  # a few inputs: shifts of whole columns (packbits
        out = np.zeros((bits.shape[0], 1), dtype=np.uint8)  # along a short axis is slow)
        for u in range(bits.shape[1]):
            col = bits[:, u].view(np.uint8) if bits.dtype == bool else bits[:, u].astype(np.uint8)
            out[:, 0] |= col << np.uint8(u)
        return out if narrow else out.astype(np.uint64)
    packed = np.packbits(bits, axis=1, bitorder="little")
    out = np.zeros((bits.shape[0], words * 8), dtype=np.uint8)
    out[:, :packed.shape[1]] = packed
    return out.view("<u8").astype(np.uint64, copy=False)


def _any_input(bits: np.ndarray) -> np.ndarray:
    """`bits.any(axis=-1)` as an OR of the last axis's columns when it is short (a reduction
    along a short last axis is several times slower)."""
    if bits.shape[-1] > 8:
        return bits.any(axis=-1)
    out = bits[..., 0].copy()
    for u in range(1, bits.shape[-1]):
        out |= bits[..., u]
    return out


def _dedupe(keys: np.ndarray, size: int) -> np.ndarray:
    """The distinct values of `keys` (in `[0, size)`), sorted: by a sort when they are few, by a
    mask over `[0, size)` when they are many (numpy's hashed `unique` is slower than both)."""
    if keys.size * 8 < size:
        k = np.sort(keys)
        return k[np.concatenate(([True], k[1:] != k[:-1]))] if k.size else k
    mask = np.zeros(size, dtype=bool)
    mask[keys] = True
    return np.flatnonzero(mask)


def _ranges(start: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """The concatenation of `arange(s, s + l)` over the pairs, without a Python loop."""
    total = int(lengths.sum())
    shift = np.repeat(start - (np.cumsum(lengths) - lengths), lengths)
    return np.arange(total, dtype=np.int64) + shift
