"""Exact model counting over a BDD node table: pure numpy.

The table is the one `Manager` reads from the backend: per node its bit position ``rank``
(``n`` for the constant true node 0) and its child edges as (node index, complemented).
"""

from __future__ import annotations

import numpy as np


def _count(rank: np.ndarray, lo_i: np.ndarray, lo_n: np.ndarray, hi_i: np.ndarray,
           hi_n: np.ndarray, root_idx: np.ndarray, root_neg: np.ndarray, n: int) -> int:
    """The exact number of assignments to ``n`` bits that satisfy the root's function.

    Counts fit in uint64 up to ``n = 63`` bits; beyond, numpy object arrays of Python ints.
    """
    dtype = np.uint64 if n <= 63 else object
    pow2 = np.array([1 << e for e in range(n + 1)], dtype=dtype)
    c = np.zeros(rank.size, dtype=dtype)
    c[0] = 1  # true, over no bits

    def edge(j: np.ndarray, neg: np.ndarray, p: int) -> np.ndarray:
        # Models over bits p..n-1 of the edges' functions: complement w.r.t. the bits below
        # the child where the edge is complemented, then each skipped bit doubles.
        r = rank[j]
        cj = c[j]
        cj = np.where(neg, pow2[n - r] - cj, cj)
        return cj * pow2[r - p]

    # Children sit at larger ranks, so deepest rank first is a topological order.
    order = np.argsort(rank, kind="stable")
    bounds = np.searchsorted(rank[order], np.arange(n + 1))
    for r in range(n - 1, -1, -1):
        sel = order[bounds[r]:bounds[r + 1]]
        if sel.size:
            c[sel] = edge(lo_i[sel], lo_n[sel], r + 1) + edge(hi_i[sel], hi_n[sel], r + 1)
    return int(edge(root_idx, root_neg, 0)[0])
