"""Node counts, CUDD's counters and memory bounds of a `Manager`.

A mixin of `Manager` (`manager.py`) that needs no `dd` import of its own (the one stays in
`manager.py`): it reads the manager's backend object only.
"""

from __future__ import annotations

import warnings
from typing import Any

__all__ = ["Statistics"]

BDD = Any


class Statistics:
    """`node_count`, `total_nodes`, `statistics`, `limit_memory` for `Manager`."""

    def node_count(self, u: BDD) -> int:
        """Return the number of nodes of `u` (its DAG size, constant node included)."""
        return int(u.dag_size)

    def total_nodes(self) -> int:
        """Return the number of live nodes in the manager."""
        return int(self.statistics()["n_nodes"])

    def limit_memory(self, cache_entries: int | None = None, loose_up_to: int | None = None) -> None:
        """Bound CUDD's computed table and its eager node table growth (no-op on autoref).

        Parameters
        ----------
        cache_entries : int, optional
            The most entries (32 bytes each) the computed table may grow to; CUDD doubles it
            while its hit rate is high, without bound by default.
        loose_up_to : int, optional
            Below this many unique-table slots CUDD grows the table rather than collect dead
            nodes (default about 6.7 million); smaller collects sooner, holding fewer.
        """
        opts = {"max_cache_hard": cache_entries, "loose_up_to": loose_up_to}
        opts = {k: int(v) for k, v in opts.items() if v is not None}
        if self._backend == "cudd" and opts:
            self._bdd.configure(**opts)

    def statistics(self) -> dict:
        """CUDD's counters (`n_nodes`, `peak_nodes`, `mem` in bytes, `cache_size`, ...); on
        autoref only `n_nodes`."""
        if self._backend != "cudd":
            return {"n_nodes": len(self._bdd)}
        with warnings.catch_warnings():  # dd warns about an unrelated key's unit
            warnings.simplefilter("ignore")
            return dict(self._bdd.statistics())
