"""The concise product's linear-time games: per group and input a bit or a count, per entry and input
the groups still lacking."""

from __future__ import annotations

from typing import Callable

import numpy as np

from .common import _dedupe, _noop, _ranges


class ConciseSolver:
    """The concise product's game (`explicit.ExplicitGame`, DESIGN.md Sec. 6) in time linear in
    its pairs.

    Entry `i` (of `full`) and input `u` qualify when every hold-count group of its pairs
    `(i, p')` has one whose successor qualifies: for `N' >= 2` the entry of the pair's class
    with input `u`, for `N' = 1` the pair's own successor under `u`. Each group keeps a bit per
    input (attractor: some pair's successor is in `Y`; safety: a count of the successors still
    in `Z`) and each entry a count per input of its groups still lacking: a layer of entries
    steps the groups that list their class (or them, for `N' = 1`) through two stored
    pre-indices, and only the entries whose count reaches 0 (loses a group) are looked at.

    Parameters
    ----------
    game : ExplicitGame
    """

    def __init__(self, game):
        product = game.product
        self.game, self.m, self.n_u = game, product.size, game.n_u
        self.full, self.n_hold2 = game.full, game.n_hold2
        f = self.full.size
        self.pos = game._full_pos  # entry -> its row of `full` (-1: loses at once)
        self.b, self.entry_class = product.b, game.entry_class
        e2 = game.pair_class.size
        bounds = np.r_[game.starts, e2]
        group = np.repeat(np.arange(game.starts.size), np.diff(bounds)) if e2 else np.zeros(0, np.int64)
        valid = np.flatnonzero(game.pair_class >= 0)  # pairs whose class has entries
        order = valid[np.argsort(game.pair_class[valid], kind="stable")]
        self.class_ptr = np.zeros(game.n_classes + 1, dtype=np.int64)
        np.cumsum(np.bincount(game.pair_class[valid], minlength=game.n_classes), out=self.class_ptr[1:])
        self.class_groups = group[order]  # per class, the groups of its pairs
        self.n_groups = game.starts.size
        e1 = game.one_entry.shape[0]
        self.ones = e1 > 0
        if self.ones:  # per successor entry, the (pair, input) that lead to it, N' = 1
            owner = np.repeat(np.arange(f), np.diff(np.r_[game.one_starts, e1]))
            flat = game.one_entry.reshape(-1).astype(np.int64)
            hit = np.flatnonzero(flat < self.m)
            order = hit[np.argsort(flat[hit], kind="stable")]
            self.one_ptr = np.zeros(self.m + 1, dtype=np.int64)
            np.cumsum(np.bincount(flat[hit], minlength=self.m), out=self.one_ptr[1:])
            self.one_key = owner[order // self.n_u] * self.n_u + order % self.n_u  # (full row, u)
        self.needs = self.n_hold2 + (1 if self.ones else 0)  # groups per entry

    # ---- attractor -------------------------------------------------------------------------

    def _groups_of(self, entries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`(group, u)` of the pairs (N' >= 2) whose successor under `u` is one of `entries`."""
        c = self.entry_class[entries]
        start, lengths = self.class_ptr[c], self.class_ptr[c + 1] - self.class_ptr[c]
        return self.class_groups[_ranges(start, lengths)], np.repeat(self.b[entries], lengths)

    def _ones_of(self, entries: np.ndarray) -> np.ndarray:
        """Keys `row * n_u + u` of the entries of `full` with a pair (N' = 1) whose successor
        under `u` is one of `entries`."""
        start, lengths = self.one_ptr[entries], self.one_ptr[entries + 1] - self.one_ptr[entries]
        return self.one_key[_ranges(start, lengths)]

    def attractor(self, base: np.ndarray, open_: np.ndarray, step: Callable[[], None] = _noop):
        """`mu Y. base or CPre(Y)` where only the entries of `open_` may join by a CPre.

        Returns
        -------
        rank, bits, iterations
            Each entry's layer (-1: not won); `(M, n_u)` the enabled inputs of the entries of
            rank > 0 (every successor below their rank); `fixpoint.attractor`'s iterations.
        """
        n_u = self.n_u
        need = np.full(self.full.size * n_u, self.needs, dtype=np.int8)
        sat2 = np.zeros(self.n_groups * n_u, dtype=bool)
        sat1 = np.zeros(self.full.size * n_u, dtype=bool)
        rank = np.where(base, 0, -1).astype(np.int64)
        bits = np.zeros((self.m, n_u), dtype=bool)
        new, k, iterations = np.flatnonzero(base), 0, 0
        while True:
            done = []  # keys (row, u) whose count reached 0
            if new.size and self.n_hold2:
                g, u = self._groups_of(new)
                key = _dedupe(g * n_u + u, sat2.size)
                key = key[~sat2[key]]
                sat2[key] = True
                rows = (key // n_u) // self.n_hold2 * n_u + key % n_u
                np.subtract.at(need, rows, np.ones(rows.size, dtype=np.int8))
                done.append(rows[need[rows] == 0])
            if new.size and self.ones:
                key = _dedupe(self._ones_of(new), sat1.size)
                key = key[~sat1[key]]
                sat1[key] = True
                np.subtract.at(need, key, np.ones(key.size, dtype=np.int8))
                done.append(key[need[key] == 0])
            step()
            iterations += 1
            rows = _dedupe(np.concatenate(done) // n_u, self.full.size) if done else np.zeros(0, np.int64)
            cand = self.full[rows]
            keep = open_[cand] & (rank[cand] < 0)
            new, rows = cand[keep], rows[keep]
            if not new.size:
                return rank, bits, iterations
            k += 1
            rank[new] = k
            bits[new] = need.reshape(-1, n_u)[rows] == 0

    # ---- safety ----------------------------------------------------------------------------

    def safety(self, close: np.ndarray, step: Callable[[], None] = _noop):
        """`nu Z. Close and CPre(Z)`: `(rank, bits, iterations)`, rank 0 on `Z`; `bits` the
        inputs that keep every successor in `Z` at its entries."""
        n_u, game = self.n_u, self.game
        z = close.copy()
        # per group and input, its pairs whose successor is an entry in Z; per entry and input,
        # its groups with none (Z = Close: what exists and is in Close)
        lacking = np.zeros(self.full.size * n_u, dtype=np.int8)
        if self.n_hold2:
            slots = np.zeros((game.n_classes + 1, n_u), dtype=bool)  # last row: no entry
            slots[self.entry_class, self.b] = z
            per_pair = slots[game.pair_class]  # -1 reads the last row
            count2 = np.add.reduceat(per_pair.astype(np.int32), game.starts, axis=0) if per_pair.size else \
                np.zeros((0, n_u), np.int32)
            lacking += (count2 == 0).reshape(self.full.size, self.n_hold2, n_u).sum(axis=1).ravel().astype(np.int8)
            count2 = count2.ravel()
        if self.ones:
            inz = np.append(z, False)[game.one_entry]
            count1 = np.add.reduceat(inz.astype(np.int32), game.one_starts, axis=0)
            lacking += (count1 == 0).ravel().astype(np.int8)
            count1 = count1.ravel()
        alive = (lacking == 0).reshape(-1, n_u)
        rank = np.where(z, 0, -1).astype(np.int64)
        entry_ok = np.zeros(self.m, dtype=bool)
        entry_ok[self.full] = alive.any(axis=1)
        lost = np.flatnonzero(z & ~entry_ok)
        iterations = 0
        while True:
            step()
            iterations += 1
            if not lost.size:
                break
            z[lost] = False
            hit = []
            if self.n_hold2:
                g, u = self._groups_of(lost)
                key = g * n_u + u
                np.subtract.at(count2, key, np.ones(key.size, dtype=np.int32))
                dead = _dedupe(key[count2[key] == 0], count2.size)
                rows = (dead // n_u) // self.n_hold2 * n_u + dead % n_u
                hit.append(rows)
            if self.ones:
                key = self._ones_of(lost)
                np.subtract.at(count1, key, np.ones(key.size, dtype=np.int32))
                hit.append(_dedupe(key[count1[key] == 0], count1.size))
            rows = np.concatenate(hit) if hit else np.zeros(0, np.int64)
            alive.reshape(-1)[rows] = False
            touched = _dedupe(rows // n_u, self.full.size)
            cand = self.full[touched]
            lost = cand[z[cand] & ~alive[touched].any(axis=1)]
        rank = np.where(z, 0, -1).astype(np.int64)
        bits = np.zeros((self.m, n_u), dtype=bool)
        bits[self.full] = alive
        bits[~z] = False
        return rank, bits, iterations

    def bits_at(self, target: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """`(len(rows), n_u)`: the inputs that keep every successor of the entries `rows`
        (sorted) in `target` (one pass of the game's own CPre)."""
        words = self.game._input_bits(target, rows)
        unpacked = np.unpackbits(words.view(np.uint8), axis=1, bitorder="little")
        return unpacked[:, :self.n_u].astype(bool)
