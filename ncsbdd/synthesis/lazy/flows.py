"""`F(x, u) = [phi(tau, x, u)]` on flat grid indices, on demand, each pair integrated once.

Where the grid has up to `DENSE_PAIRS` pairs `(x, u)`, every flow is kept in one int32 array
(the search revisits the same pairs from many states: on a 25-point grid with 5 inputs it asked
for 59,691 flows of 125 pairs). On larger grids, whole rows over the inputs are cached (LRU) and
single steps too (the orbits under a held input are shared)."""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

__all__ = ["Flows"]

#: bytes of cached flow rows `F(x, .)`
ROW_CACHE_BYTES = 256 << 20
#: batches of at most this many pairs are looked up in (and added to) the single-step cache
SMALL = 8
#: grids with at most this many pairs `(x, u)` keep every flow (4 bytes a pair: 64 MiB)
DENSE_PAIRS = 1 << 24
_UNKNOWN = -2


class Flows:
    """`F(x, u) = [phi(tau, x, u)]` on flat grid indices: whole rows over the inputs, cached."""

    def __init__(self, problem):
        self.problem, self.gx, self.gu = problem, problem.grid_x, problem.grid_u
        self.inputs = self.gu.points(self.gu.all_k())
        self.rows: OrderedDict[int, np.ndarray] = OrderedDict()
        self.max_rows = max(256, ROW_CACHE_BYTES // (8 * self.gu.size))
        self.single: dict[tuple[int, int], int] = {}  # single steps (orbits under a held input)
        n_pairs = self.gx.size * self.gu.size
        # one more row of -1 at the end: x = -1 indexes it (x * n_u + u = u - n_u), unmasked
        self.memo = None
        if n_pairs <= DENSE_PAIRS:
            self.memo = np.full(n_pairs + self.gu.size, _UNKNOWN, dtype=np.int32)
            self.memo[n_pairs:] = -1
        self.count = 0  # flows integrated

    def point(self, x) -> np.ndarray:
        return self.gx.points(self.gx.unflat(np.atleast_1d(np.asarray(x, np.int64))))

    def pairs(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """`F(x_k, u_k)` for index arrays (x = -1 gives -1); a few pairs go through a cache."""
        x, u = np.asarray(x, np.int64), np.asarray(u, np.int64)
        if self.memo is not None:
            return self._dense(x, u)
        if x.size <= SMALL:
            return self._few(x, u)
        return self._integrate(x, u)

    def _dense(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        flat = x * self.gu.size + u
        got = self.memo[flat]
        miss = got == _UNKNOWN
        if miss.any():
            need = np.unique(flat[miss])
            self.memo[need] = self._integrate(need // self.gu.size, need % self.gu.size)
            got = self.memo[flat]
        return got.astype(np.int64)

    def _few(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        out = np.full(x.shape, -1, dtype=np.int64)
        todo = []
        for k, (xk, uk) in enumerate(zip(x.tolist(), u.tolist())):
            if xk < 0:
                continue
            row = self.rows.get(xk)
            hit = int(row[uk]) if row is not None else self.single.get((xk, uk))
            if hit is None:
                todo.append(k)
            else:
                out[k] = hit
        if todo:
            todo = np.array(todo)
            out[todo] = self._integrate(x[todo], u[todo])
            self.single.update(zip(zip(x[todo].tolist(), u[todo].tolist()), out[todo].tolist()))
            if len(self.single) > 1 << 22:
                self.single.clear()
        return out

    def _integrate(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        out = np.full(x.shape, -1, dtype=np.int64)
        ok = x >= 0
        if ok.any():
            nxt = self.problem.plant.flow(self.problem.tau, self.point(x[ok]), self.inputs[u[ok]])
            out[ok] = self.gx.locate(nxt)
            self.count += int(ok.sum())
        return out

    def row(self, x: int) -> np.ndarray:
        """`F(x, u)` for every input `u` (all -1 when `x = -1`)."""
        return self.fetch([x])[0]

    def fetch(self, xs) -> list[np.ndarray]:
        """The rows of several grid points, the missing ones integrated in one call."""
        n_u = self.gu.size
        if self.memo is not None:
            flat = self._dense(np.repeat(np.asarray(xs, np.int64), n_u), np.tile(np.arange(n_u), len(xs)))
            return list(flat.reshape(len(xs), n_u))
        missing = sorted({int(x) for x in xs if x >= 0 and int(x) not in self.rows})
        if missing:
            flat = self._integrate(np.repeat(missing, n_u), np.tile(np.arange(n_u), len(missing)))
            for k, x in enumerate(missing):
                self.rows[x] = flat[k * n_u:(k + 1) * n_u]
        out = []
        for x in xs:
            if x < 0:
                out.append(np.full(n_u, -1, dtype=np.int64))
            else:
                self.rows.move_to_end(int(x))
                out.append(self.rows[int(x)])
        while len(self.rows) > self.max_rows:
            self.rows.popitem(last=False)
        return out

    def step(self, x: int, u: int) -> int:
        return int(self.pairs(np.array([x]), np.array([u]))[0])
