"""Entry keys: `decode_entry` inverts `encode_entry` on both key types (int64, Python ints)."""

import numpy as np
from hypothesis import given, strategies as st

from ncsbdd.entries import decode_entry, encode_entry


@given(st.integers(1, 40), st.integers(1, 9), st.integers(1, 7), st.booleans(), st.integers(0, 2**32 - 1))
def test_decode_inverts_encode(n_x, n_u, n_paths, huge, seed):
    if huge:  # keys past int64: object arrays of Python ints (the on-the-fly search's sizes)
        n_x += 10**18
    rng = np.random.default_rng(seed)
    cols = (rng.integers(0, 6, 50), rng.integers(0, n_x, 50), rng.integers(0, n_u, 50),
            rng.integers(0, n_u, 50), rng.integers(0, n_paths, 50))
    key = encode_entry(*cols, n_x, n_u, n_paths)
    assert (key.dtype == object) == huge
    out = decode_entry(key, n_x, n_u, n_paths)
    for got, want in zip(out, cols):
        assert got.dtype == np.int64 and np.array_equal(got, want)
    assert all(np.ndim(v) == 0 and int(v) == int(c[0]) for v, c in zip(decode_entry(key[0], n_x, n_u, n_paths), cols))
