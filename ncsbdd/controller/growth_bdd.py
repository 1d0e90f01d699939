"""`BddGrowthController`: the growth-bound controller answered from the BDD game's sets.

`GrowthController` keeps four arrays per winning entry (entries, rank, input words, path
bits: 32 bytes an entry, 48 MB on the 10^6-cell grid). This one keeps what the BDD game
computed: the winning set, its attractor layers and the enabled pairs `(q, x, b, u)`, and
answers `entry`, `enabled_inputs`, `choose`, `inputs`, `advance` one entry at a time by
cofactoring them (`Manager.cofactor`). Its entry ids are the keys `q * n_s + s` (the table's
`entries[i]`), not row numbers. The table is built only when asked for (`entries`, `rank`,
`words`, `path_bits`: `save`, `export_winning`), and is then the explicit backend's, entry
for entry (`read_table`).
"""

from __future__ import annotations

import numpy as np

from ..memory import guard
from .growth import GrowthController

__all__ = ["BddGrowthController", "read_table", "rank_bits"]


def rank_bits(mgr, layers: list) -> list:
    """`R_j`: the union of the (disjoint) layers whose rank has bit `j` (`ceil(log2)` BDDs)."""
    return [_union(mgr, [lay for k, lay in enumerate(layers) if k >> j & 1])
            for j in range(max(1, (len(layers) - 1).bit_length()))]


def read_table(game, win, layers: list, pairs, bits: list | None = None):
    """`(entries, rank, words, path_bits)` of `GrowthController` from the BDD game's sets.

    The winning set gives the entries, the rank bits (`rank_bits`, or `bits`) their rank, the
    pairs the input words (one input at a time), the matched-path BDDs the path bits.
    """
    arrays, mgr = game.arrays, game.mgr
    idx = game.dense(win)
    rank = np.zeros(idx.size, dtype=np.int64)
    for j, r in enumerate(rank_bits(mgr, layers) if bits is None else bits):
        rank[np.searchsorted(idx, game.dense(win & r))] |= 1 << j
    words = np.zeros((idx.size, (arrays.n_u + 63) // 64), dtype=np.uint64)
    for v in range(arrays.n_u):  # per input: the entries that enable it
        at = np.searchsorted(idx, game.entries_of_input(pairs, v))
        words[at, v // 64] |= np.uint64(1) << np.uint64(v % 64)
    path_bits = np.zeros((idx.size, arrays.n_max - arrays.n_min + 1), dtype=np.uint64)
    for n in arrays.n_range:
        info = game.paths[n]
        for qq in range(game.n_q + 1):
            at_q = win & mgr.equal_const(game.q, qq)
            for j, p in enumerate(info["starts"][qq]):
                hit = game.dense(at_q & game.path_bdd(n, int(p)))
                path_bits[np.searchsorted(idx, hit), n - arrays.n_min] |= np.uint64(1) << np.uint64(j)
    return idx, rank, words, path_bits


class BddGrowthController(GrowthController):
    """The maximal growth-bound controller over the BDDs of a solved `BddGrowthGame`.

    Parameters
    ----------
    game : BddGrowthGame
        Solved; its manager holds the sets below.
    win : BDD
        The winning entries `(q, x, b)`.
    layers : list of BDD
        The attractor's layers (`layers[k]`: the entries of rank `k`).
    pairs : BDD
        The controller's pairs `(q, x, b, u)` (`BddGrowthGame.strategy`).
    **meta
        The `GrowthController` fields other than the four arrays (`grid_x`, `grid_u`, `ideal`,
        `n_min`, `n_max`, `kind`, `spec`, `theta_s`, `a0`, `fingerprint`, `info`).

    Notes
    -----
    Entry ids are the keys `q * n_s + s`; `entries`, `rank`, `words`, `path_bits` are the
    table's arrays, built on first access (then held).
    """

    def __init__(self, game, win, layers: list, pairs, *, info: dict | None = None, **meta):
        for k, v in meta.items():
            setattr(self, k, v)
        self.info = {} if info is None else info
        self.game, self.win, self.layers, self.pairs = game, win, list(layers), pairs
        self._bits_of_rank = None
        self.__post_init__()

    # ---- the table, on demand ---------------------------------------------------------------

    def table(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """`(entries, rank, words, path_bits)`, read from the BDDs once and held."""
        t = self.__dict__.get("_table")
        if t is None:
            g = self.game
            size = g.mgr.count(self.win, g.entry_vectors)
            guard(size * (8 * 3 + 8 * (self.grid_u.size + 63) // 64 + 8 * (self.n_max - self.n_min + 1)),
                  f"the growth-bound controller's table ({size:,} entries)", "coarsen mu_x or mu_u, or shrink X")
            t = self.__dict__["_table"] = read_table(g, self.win, self.layers, self.pairs, self._rank_bits())
        return t

    entries = property(lambda self: self.table()[0], doc="Winning entries `q * n_s + s`, sorted (the table).")
    rank = property(lambda self: self.table()[1], doc="Attractor rank per winning entry (the table).")
    words = property(lambda self: self.table()[2], doc="Enabled input words per winning entry (the table).")
    path_bits = property(lambda self: self.table()[3], doc="Matched paths per winning entry (the table).")

    # ---- one entry at a time ----------------------------------------------------------------

    def _values(self, key: int, with_q: bool = True) -> dict:
        """The vectors' values `(q, x, b)` of entry `key`."""
        g = self.game
        q, s = divmod(int(key), self.n_s)
        xi, b = (s, None) if self.ideal else divmod(s, self.grid_u.size)
        k = self.grid_x.unflat(np.array([xi]))[0] - self.grid_x.k_lo
        out = {x: int(v) for x, v in zip(g.x, k)}
        if b is not None:
            out[g.b] = int(b)
        if with_q:
            out[g.q] = q
        return out

    def _holds(self, u, key: int, with_q: bool = True) -> bool:
        return self.game.mgr.cofactor(u, self._values(key, with_q)) == self.game.mgr.true

    @property
    def winning(self) -> int:
        """Winning entries `(q, s)` with a spec state `q` (the virtual `q_init` left out)."""
        g = self.game
        return g.mgr.count(self.win & g.mgr.range(g.q, 0, self.n_q - 1), g.entry_vectors)

    def _initial(self):
        """The winning cells' BDD over `x` (entries `(q_init, (x, a0))`)."""
        g = self.game
        fixed = {g.q: self.q_init} if self.ideal else {g.q: self.q_init, g.b: self.a0}
        return g.mgr.cofactor(self.win, fixed)

    @property
    def initial_winning(self) -> int:
        """Cells `x0` from which the spec is enforced (with `a0` held): the winning domain."""
        return self.game.mgr.count(self._initial(), self.game.x)

    def _initial_cells(self) -> np.ndarray:
        rows = self.game.mgr.to_tuples(self._initial(), self.game.x)
        return self.grid_x.flat(rows + self.grid_x.k_lo)

    def entry(self, q: int, s: int) -> int:
        """The id (`q * n_s + s`) of the winning entry `(q, s)`, -1 if it is not winning."""
        q, s = int(q), int(s)
        if not (0 <= q <= self.n_q and 0 <= s < self.n_s):
            return -1
        key = q * self.n_s + s
        return key if self._holds(self.win, key) else -1

    def enabled_inputs(self, i: int) -> np.ndarray:
        """Flat indices of the inputs enabled at winning entry `i` (an id), ascending."""
        g = self.game
        rows = g.mgr.to_tuples(g.mgr.cofactor(self.pairs, self._values(i)), [g.u])
        return rows[:, 0]

    def _key(self, i: int) -> int:
        return int(i)

    def _rank_bits(self) -> list:
        if self._bits_of_rank is None:
            self._bits_of_rank = rank_bits(self.game.mgr, self.layers)
        return self._bits_of_rank

    def _rank(self, i: int) -> int:
        """The rank from its bits (`rank_bits`)."""
        return sum(1 << j for j, r in enumerate(self._rank_bits()) if self._holds(r, i))

    def _path_bits(self, i: int, n: int) -> int:
        q = int(i) // self.n_s
        out = 0
        for j, p in enumerate(self.paths[n]["starts"][q]):
            if self._holds(self.game.path_bdd(n, int(p)), i, with_q=False):
                out |= 1 << j
        return out


def _union(mgr, parts: list):
    """The union of `parts`, pairwise in a balanced tree."""
    while len(parts) > 1:
        parts = [a | b for a, b in zip(parts[::2], parts[1::2])] + parts[len(parts) // 2 * 2:]
    return parts[0] if parts else mgr.false
