"""Benchmark of `Manager.from_tuples` on few rows: the trie walk against the levels.

A BDD of up to `FEW_BITS` rows x bits is reduced by a walk over the rows' trie (`_reduce_few`),
a larger one level by level in numpy (`_reduce`). Each row times `from_tuples` on random rows of
three vectors (the growth game's small builds: a read cell, an input, a free axis) and of two
wide ones, and reports it as a ratio to the baseline: the level-by-level reduction of the same
rows in the same run (the BDDs asserted equal). Mirrors `tests/test_bdd.py`
(`test_every_way_of_reducing_gives_the_same_bdd`). Run ``python -m benchmarks.bench_rows``; the
figures are printed and written to ``benchmarks/results/rows.json``.
"""

from __future__ import annotations

import numpy as np

from .cases import best_of, save_results

import ncsbdd.bdd.rows as bulk
from ncsbdd.bdd import Manager

#: (vector sizes, rows) of each case
CASES = [((40, 40, 7), m) for m in (1, 10, 40, 60, 200)] + [((2 ** 40, 2 ** 30), m) for m in (2, 8, 30)]


def run(repeat: int = 200) -> list[dict]:
    """One row per case: bits, rows, nodes, the two reductions' microseconds and their ratio."""
    rng = np.random.default_rng(0)
    rows = []
    for sizes, m in CASES:
        mgr = Manager()
        vecs = mgr.declare([[(f"v{j}", s) for j, s in enumerate(sizes)]])
        values = rng.integers(0, sizes, size=(m, len(sizes)))
        build = lambda: mgr.from_tuples(vecs, values)
        few_bits = bulk.FEW_BITS
        try:
            bulk.FEW_BITS = 0  # the baseline: level by level
            base_s, base = best_of(build, repeat)
            bulk.FEW_BITS = 1 << 40  # the trie walk
            walk_s, walk = best_of(build, repeat)
        finally:
            bulk.FEW_BITS = few_bits
        assert walk == base
        bits = sum(v.width for v in vecs)
        rows.append({"sizes": list(sizes), "bits": bits, "rows": m, "nodes": mgr.node_count(base),
                     "default": "trie walk" if bulk.walks(m, bits) else "levels",
                     "levels_us": 1e6 * base_s, "walk_us": 1e6 * walk_s, "walk_over_levels": walk_s / base_s})
    return rows


def main() -> None:
    rows = run()
    print("from_tuples on few rows: the trie walk against the level-by-level reduction (baseline)")
    print(f"{'bits':>4} {'rows':>5} {'nodes':>6} {'levels us':>10} {'walk us':>8} {'walk/levels':>11}  default")
    for r in rows:
        print(f"{r['bits']:>4} {r['rows']:>5} {r['nodes']:>6} {r['levels_us']:>10.0f} {r['walk_us']:>8.0f} "
              f"{r['walk_over_levels']:>11.2f}  {r['default']}")
    save_results("rows", rows)


if __name__ == "__main__":
    main()
