"""`ConciseModel`: the concise model S*(Sigma) of DESIGN.md Sec. 4, one class per backend behind
the `SymbolicModel` interface.

`ExplicitModel` is the arrays of `abstraction.py` alone; `BddModel` adds the BDDs the BDD
solver quantifies over: the valid states, the relation `xi' = G(s)` of the successors with
`N' >= 2` and, when `N_min = 1`, the tube ends `x_N(s)` and the one-step map `F(x, u)` that
give the successors with `N' = 1` (`xi' = F(x_N, u)`, DESIGN.md Sec. 4).

The relation is held partitioned (`BddModel.factors`): with `y = x_{N-1}` the tube point
before the last, `G(s) = F2(y, b)` and `x_N = F(y, b)`, `y = F^{N-2}(xi, a)`: three kinds of
BDD over `n_x * n_u` rows each, built in bulk, where the relation whole has one row per
`(xi, a, b, N)`. The solver takes its pre-images through them (`BddModel.compose`); the
relation and the tube ends are composed whole only when asked (`relation`, `end`).
"""

from __future__ import annotations

import io
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import store
from .abstraction import ConciseArrays, compute_arrays, estimate_bytes, tubes_from_step
from .bdd import BitVector, Manager
from .errors import ParameterError
from .fingerprint import check_fingerprint, fingerprint
from .memory import guard
from .network import HeldCounts, HoldRange
from .problem import Problem
from .symbolic import SymbolicModel

__all__ = ["ConciseModel", "ExplicitModel", "BddModel", "abstract_concise", "inputs_first", "ORDERS",
           "MODEL_FORMAT_VERSION"]

BACKENDS = ("bdd", "explicit")
#: "interleaved": each state dimension's current and next bits alternate; "blocked": all
#: current bits above all next bits
ORDERS = ("interleaved", "blocked")
#: the format of a saved model (`ncsbdd.store`: 3, every file's sha256; 2, a problem fingerprint)
MODEL_FORMAT_VERSION = store.FORMAT_VERSION
#: what a saved concise model's manifest says it holds
MODEL_ARTEFACT = "concise_model"
#: rows handed to `Manager.from_tuples` per call: its sort and unique take a few 8-byte words
#: per row, so a call's scratch stays near 100-200 MB however large the model
ROWS_PER_CALL = 1 << 22


@dataclass(frozen=True)
class ModelVars:
    """The model's bit vectors: per state dimension `x`, inputs held `a`, `b`, hold count `n`;
    `y` (per dimension) the tube point `x_{N-1}` the factors of the relation meet at."""

    x: tuple[BitVector, ...]
    x_next: tuple[BitVector, ...]
    a: BitVector
    a_next: BitVector
    b: BitVector
    b_next: BitVector
    n: BitVector
    n_next: BitVector
    y: tuple[BitVector, ...] = ()

    @property
    def state(self) -> tuple[BitVector, ...]:
        return (*self.x, self.a, self.b, self.n)

    @property
    def state_next(self) -> tuple[BitVector, ...]:
        return (*self.x_next, self.a_next, self.b_next, self.n_next)

    def prime(self) -> dict:
        return dict(zip(self.state, self.state_next))


def inputs_first(problem: Problem) -> bool:
    """Whether the model declares the hold count and the inputs above the states: when the
    pairs of held inputs `(a, b)` are fewer than the grid's cells.

    Every BDD of the game then splits first on `(N, a, b)` into `n_u**2` functions of the
    states, rather than ending each of the grid's paths in a function of the inputs. Measured
    (`benchmarks/README.md`): on top, the coarse loops' games (11 and 21 inputs, 2,650 and
    2,500 cells) ran 1.5x-2x faster; at 201 inputs on 1,600 cells, 3x slower.
    """
    return problem.grid_u.size ** 2 < problem.grid_x.size


def declare_model_vars(manager: Manager, problem: Problem, order: str) -> ModelVars:
    shape, n_u, n_max = problem.grid_x.shape, problem.grid_u.size, problem.n_max
    names = [f"x{d}" for d in range(len(shape))]
    if order == "interleaved":  # y beside x and x': the factors' products meet there
        states = [[(nm, s), (nm + "'", s), ("y" + nm[1:], s)] for nm, s in zip(names, shape)]
    else:
        states = [[(nm, s)] for nm, s in zip(names, shape)] + [[(nm + "'", s)] for nm, s in zip(names, shape)]
        states += [[("y" + nm[1:], s)] for nm, s in zip(names, shape)]
    inputs = [("a", n_u), ("a'", n_u), ("b", n_u), ("b'", n_u)]
    holds = [("N", n_max + 1), ("N'", n_max + 1)]
    if inputs_first(problem):
        manager.declare([holds, inputs, *states])
    else:
        manager.declare([*states, inputs, holds])
    v = manager.vector
    return ModelVars(tuple(v(nm) for nm in names), tuple(v(nm + "'") for nm in names), v("a"), v("a'"),
                     v("b"), v("b'"), v("N"), v("N'"), tuple(v("y" + nm[1:]) for nm in names))


class ConciseModel(HeldCounts, SymbolicModel):
    """The concise symbolic model of a problem (DESIGN.md Sec. 4), on one backend.

    `ConciseModel(problem, arrays, backend)` makes the backend's class (`ExplicitModel` or
    `BddModel`); `ConciseModel.load(path, problem)` reads either.

    Attributes
    ----------
    states, transitions : int
        Exact counts over `N` in `[N_min..N_max]` (DESIGN.md Sec. 4).
    bdd_nodes : int or None
        Nodes of the transition relation as the BDD backend holds it (its factors, summed).
    """

    abstraction = "delta_gas"

    def __new__(cls, problem=None, arrays=None, backend: str = "bdd", *args, **kwargs):
        if cls is ConciseModel:
            if backend not in BACKENDS:
                raise ParameterError("abstract", "backend", f"expected one of {BACKENDS}, got {backend!r}")
            cls = BddModel if backend == "bdd" else ExplicitModel
        return super().__new__(cls)

    def __init__(self, problem: Problem, arrays: ConciseArrays, backend: str = "", order: str = "interleaved",
                 reordering: bool = False):
        if order not in ORDERS:
            raise ParameterError("abstract", "order", f"expected one of {ORDERS}, got {order!r}")
        self.problem, self.arrays, self.order = problem, arrays, order
        self.flow_seconds, self.abstraction_seconds = arrays.flow_seconds, arrays.seconds
        self._counts, self.count_seconds = None, None
        t0 = time.perf_counter()
        self._build(reordering)
        self.backend_seconds = time.perf_counter() - t0
        self.abstraction_seconds += self.backend_seconds

    def _build(self, reordering: bool) -> None:
        """The backend's own representation, from `self.arrays`."""

    @property
    def holds(self) -> HoldRange:
        """The hold counts `[N_min..N_max]` of the model."""
        return self.arrays.holds

    @property
    def bdd_nodes(self) -> int | None:
        return None

    def summary(self) -> dict:
        return {
            "n_min": self.n_min, "n_max": self.n_max, "states": self.states,
            "transitions": self.transitions, "count_seconds": self.count_seconds, "bdd_nodes": self.bdd_nodes,
            "flow_seconds": self.flow_seconds, "abstraction_seconds": self.abstraction_seconds,
            "backend": self.backend, "variable_order": self.order,
            "states_grid": self.problem.grid_x.size, "inputs_grid": self.problem.grid_u.size,
        }

    # ---- persistence ---------------------------------------------------------------------------

    def save(self, path: str | Path) -> Path:
        """Write the model to a folder (`ncsbdd.store`): the manifest `model.json` (the
        problem's fingerprint, the counts, each file's sha256), `arrays.npz` (the step table
        `F`) and, on the BDD backend, `bdds.npz`."""
        arr = self.arrays
        meta = {"abstraction": "delta_gas", "backend": self.backend, "order": self.order,
                "fingerprint": fingerprint(self.problem), "states": self.states,
                "transitions": self.transitions, "flow_seconds": arr.flow_seconds, "seconds": arr.seconds}
        files = {"arrays.npz": store.npz_bytes(step=arr.step), **self._backend_files()}
        return store.write(path, "model.json", MODEL_ARTEFACT, meta, files)

    def _backend_files(self) -> dict[str, bytes]:
        """Files of the backend's own representation, by name."""
        return {}

    @classmethod
    def load(cls, path: str | Path, problem: Problem) -> "ConciseModel":
        """Read a model saved by `save`, for the problem it was saved for.

        Raises
        ------
        StoreError
            When a file is missing, changed since it was saved, of another format version
            (older ones are refused: re-run) or malformed; the message names the file.
        FingerprintError
            When the problem differs from the saved one (the message names the field).
        """
        stored = store.open_artefact(path, "model.json", MODEL_ARTEFACT, "model")
        check_fingerprint(stored.field("fingerprint", dict), problem, "model", stored.manifest_path)
        backend = stored.field("backend", str, choices=BACKENDS)
        order = stored.field("order", str, choices=ORDERS)
        flow_seconds, seconds = (stored.field(k, float, lo=0) for k in ("flow_seconds", "seconds"))
        n_x, n_u = problem.grid_x.size, problem.grid_u.size
        step = stored.arrays("arrays.npz", {"step": store.ArraySpec("i", (n_x, n_u), lo=-1, hi=n_x - 1)})["step"]
        arrays = tubes_from_step(problem, step, flow_seconds)
        arrays.seconds = seconds
        kind = BddModel if backend == "bdd" else ExplicitModel
        model = object.__new__(kind)
        model.problem, model.arrays, model.order = problem, arrays, order
        model.flow_seconds, model.abstraction_seconds = flow_seconds, seconds
        model._counts, model.count_seconds = None, None  # recounted from what was loaded
        model.backend_seconds = 0.0
        model._load_backend(stored)
        return model

    def _load_backend(self, stored: store.Stored) -> None:
        """Read the files `_backend_files` wrote."""


class ExplicitModel(ConciseModel):
    """The concise model as the arrays of `abstraction.py`: the explicit solver's input."""

    backend = "explicit"


class BddModel(ConciseModel):
    """The concise model with its BDDs (see the module docstring)."""

    backend = "bdd"

    def _build(self, reordering: bool) -> None:
        self.manager = Manager(reordering=reordering)
        self.vars = declare_model_vars(self.manager, self.problem, self.order)
        arr, v = self.arrays, self.vars
        # the relation held partitioned, each factor a table of n_x * n_u rows built in bulk:
        # G(s) = F2(x_{N-1}, b) and x_N = F(x_{N-1}, b), x_{N-1} = F^{N-2}(xi, a) (y = x_{N-1})
        self.maps = {1: self._table(arr.step, v.y, v.b), 2: self._table(arr.step2, v.y, v.b)}
        self.before_last = {n: self._table(arr.prefix[n - 2], v.x, v.a, v.y) for n in self.holds if n >= 3}
        self.valid = self._states()
        self._relation, self._end, self._step, self._from_x = None, None, None, {}

    @property
    def path_above(self):
        """Where a game declares its spec path (`Manager.declare`'s `above`): right below the
        inputs and the hold count, so above the states when those are on top (`inputs_first`),
        and at the bottom otherwise; read from the manager's order (a loaded model keeps its
        saved one). At the bottom below inputs on top, or among the states, the coarse loops'
        games ran 1.1x-3x slower."""
        v, level = self.vars, self.manager.level_of
        return v.x[0] if level(v.n.bits[0]) < level(v.x[0].bits[0]) else None

    def map_from_x(self, k: int):
        """The map `k` (`F` for 1, `F2` for 2) from `x` rather than the tube point `y`:
        `F(x, b, x')`, the successors of the blocks of one sample; swapped on first use."""
        if k not in self._from_x:
            v = self.vars
            self._from_x[k] = self.manager.swap(self.maps[k], dict(zip(v.y, v.x)))
        return self._from_x[k]

    @property
    def step(self):
        """`F(x, b', x')`: the one-step map, the input as `b'` (the successor's input `u`), for
        the successors with `N' = 1` (None unless `N_min = 1`): the factor `F(y, b, x')` with
        its vectors swapped, on first use."""
        if 1 not in self.holds:
            return None
        if self._step is None:
            v = self.vars
            self._step = self.manager.swap(self.maps[1], {**dict(zip(v.y, v.x)), v.b: v.b_next})
        return self._step

    def _table(self, values: np.ndarray, source, vector, target=None):
        """`target = values[source, vector]` where defined, in bulk (`target` default `x'`)."""
        gx = self.problem.grid_x
        x, u = np.nonzero(values >= 0)
        cells = gx.unflat(np.arange(gx.size)).astype(np.int64) - gx.k_lo
        target = self.vars.x_next if target is None else target
        return self.manager.from_tuples((*source, vector, *target),
                                        np.hstack([cells[x], u[:, None], cells[values[x, u]]]))

    def _states(self):
        """The valid states: every tube point in X, i.e. `F(x_{N-1}, b)` defined, from the factors."""
        mgr, v, gx = self.manager, self.vars, self.problem.grid_x
        x, u = np.nonzero(self.arrays.step >= 0)  # D(x, b): F(x, b) in X
        defined = mgr.from_tuples((*v.x, v.b), np.hstack([gx.unflat(x) - gx.k_lo, u[:, None]]))
        defined_y = mgr.swap(defined, dict(zip(v.x, v.y))) if len(self.before_last) else None
        out = mgr.false
        for n in self.holds:
            if n == 1:
                part = mgr.box((*v.x, v.b), [0] * (len(v.x) + 1), [*(x.size - 1 for x in v.x), v.b.size - 1])
            elif n == 2:
                part = defined
            else:
                part = mgr.and_exists(self.before_last[n], defined_y, list(v.y))
            out |= mgr.equal_const(v.n, n) & part & mgr.valid(v.a)
        return out

    def _part(self, column: str, n: int):
        """`x' = G(s)` (`column="successor"`) or `x' = x_N(s)` (`"tube_end"`) at hold count `n`,
        composed from the factors (a free for `n <= 2`, but a valid input)."""
        mgr, v = self.manager, self.vars
        if column == "tube_end" and n == 1:
            part = mgr.valid(v.b)
            for x, x_next in zip(v.x, v.x_next):
                part &= mgr.equal(x, x_next) & mgr.valid(x)
            return part & mgr.valid(v.a)
        k = 1 if column == "tube_end" or n == 1 else 2
        if n <= 2:
            return self.map_from_x(k) & mgr.valid(v.a)
        return mgr.and_exists(self.before_last[n], self.maps[k], list(v.y))

    def _composed(self, column: str):
        mgr, v = self.manager, self.vars
        out = mgr.false
        for n in self.holds:
            out |= mgr.equal_const(v.n, n) & self._part(column, n)
        return out

    @property
    def relation(self):
        """`G(s, x')`: the successors' first sample for `N' >= 2`, one BDD over
        `(x, a, b, N, x')`, composed from the factors on first use (the solver never needs it
        whole: `compose`)."""
        if self._relation is None:
            self._relation = self._composed("successor")
        return self._relation

    @property
    def end(self):
        """`End(s, x')`: the tube end `x_N(s)`, when `N_min = 1` (else None), composed on first use."""
        if 1 not in self.holds:
            return None
        if self._end is None:
            self._end = self._composed("tube_end")
        return self._end

    def preimage(self, w, column: str = "successor", n_values=None, within=None):
        """`exists x'. R(s, x') and w` for `R` the relation `x' = G(s)` (`column="successor"`) or
        `x' = x_N(s)` (`"tube_end"`), at the hold counts `n_values` (default the model's).

        Taken through the factors, never the relation whole: with `T` the map of `column`
        (`F2`, or `F` for the tube end and for `N = 1`), `M(y, ...) = exists x'. T(y, b, x')
        and w` once, read back at the states by `compose`. `w` must not depend on `x`, `y`, `a`
        or `N`; the result is over `x, a, b, N` and `w`'s other vectors, with `a` left free for
        `N <= 2` unless `within` (a set over the states and any other vectors) is given: each
        hold count's part is then restricted to it before the parts are joined.
        """
        mgr, v = self.manager, self.vars
        n_values = self.holds if n_values is None else n_values
        x_next = list(v.x_next)
        c = mgr.and_exists(self.maps[1 if column == "tube_end" else 2], w, x_next)
        one = None
        if 1 in n_values:  # N = 1: the tube end is xi itself, and G = F(xi, b)
            one = (mgr.swap(w, dict(zip(v.x_next, v.x))) if column == "tube_end"
                   else mgr.swap(mgr.and_exists(self.maps[1], w, x_next), dict(zip(v.y, v.x))))
        return self.compose(c, n_values, within, one)

    def compose(self, c, n_values=None, within=None, at_one=None):
        """`OR_N [N] and exists y. P_N(xi, a, y) and c(y, ...)`: a set `c` over the tube point
        `y = x_{N-1}` (and vectors other than `x`, `a`, `N`) read back at the states, `y := xi`
        for `N = 2`; for `N = 1` the set `at_one` (over `x`, default false; a callable is given
        the restriction at `N = 1`, or None, and returns the part). Each hold count's
        part is restricted to `within` (a set over the states and other vectors) when given.

        `P_N` is a function of `(xi, a)`, so the conjunction of two such sets is the set of the
        conjunction of their `c`: a solver conjoins and quantifies at the tube point, over
        `n_x * n_u` rows, and reads back once (`synthesis.bdd`).
        """
        mgr, v = self.manager, self.vars
        n_values = self.holds if n_values is None else n_values
        out = mgr.false
        for n in n_values:
            at = None if within is None else mgr.cofactor(within, {v.n: n})
            if at is not None and at == mgr.false:
                continue
            if n == 1:
                part = mgr.false if at_one is None else at_one(at) if callable(at_one) else at_one
            elif n == 2:
                part = mgr.swap(c, dict(zip(v.y, v.x)))
            elif at is not None:  # `at` reads no y: P_N restricted to its (xi, a) and other vectors
                # (a spec path) first is cheaper; with `b` too, P_N grows by the inputs on top (1.1x
                # slower on the coarse loop b)
                part = mgr.and_exists(self.before_last[n] & mgr.exist([v.b], at), c, list(v.y))
            else:
                part = mgr.and_exists(self.before_last[n], c, list(v.y))
            out |= mgr.equal_const(v.n, n) & (part if at is None else part & at)
        return out

    @property
    def factors(self) -> dict:
        """The BDDs the relation is held as, by name: `map1` (`F(y, b, x')`), `map2`
        (`F2(y, b, x')`) and `before_last{N}` (`y = F^{N-2}(xi, a)`, `N >= 3`)."""
        return {"map1": self.maps[1], "map2": self.maps[2],
                **{f"before_last{n}": u for n, u in self.before_last.items()}}

    @property
    def bdd_nodes(self) -> int:
        """Nodes of the relation as held: its factors `F2` and `P_N`, summed."""
        return sum(self.manager.node_count(u) for u in (self.maps[2], *self.before_last.values()))

    @property
    def var_order(self) -> list[str]:
        return self.manager.var_order()

    def state_rows(self, n: int, column: str):
        """Chunks `(vectors, rows)` of the valid states of hold count `n`, as rows
        `(x per dim, [a,] b, N[, x' per dim])`, `x'` the successor's first sample `G(s)`
        (`column="successor"`, states whose `G(s)` is in X) or the tube end `x_N`
        (`column="tube_end"`); `column="state"`: no `x'`.

        Blocks of one or two samples do not depend on `a` (their tube and successor are
        functions of `xi` and `b`), so their rows leave `a` out: `n_u` times fewer rows, and
        the BDD leaves `a` free.
        """
        yield from self._chunks(n, column, self._rows_mask(n, column))

    def _rows_mask(self, n: int, column: str) -> np.ndarray:
        """Which blocks `(xi, a, b)` of hold count `n` have a row, `(xi, b)` for `n <= 2`."""
        arr = self.arrays
        if n <= 2:
            xi, b = np.arange(arr.n_x)[:, None], np.arange(arr.n_u)[None, :]
            mask = arr.tube_end_at(n, xi, 0, b) >= 0
            if column == "successor":
                mask &= arr.successor_at(n, xi, 0, b) >= 0
        else:
            mask = arr.valid(n)
            if column == "successor":
                mask &= arr.successor(n) >= 0
        return mask

    def _row_vectors(self, n: int, column: str) -> tuple:
        v = self.vars
        return (*v.x, *(() if n <= 2 else (v.a,)), v.b, v.n, *(v.x_next if column != "state" else ()))

    def _chunks(self, n: int, column: str, mask: np.ndarray):
        """`state_rows` of the blocks of `mask`, `ROWS_PER_CALL` rows at a time."""
        arr, gx = self.arrays, self.problem.grid_x
        free_a = n <= 2
        of = {"successor": arr.successor_at, "tube_end": arr.tube_end_at}.get(column)
        if free_a:  # rows over (xi, b) only
            xi, b = np.nonzero(mask)
            a = np.zeros_like(xi)
        else:
            xi, a, b = np.nonzero(mask)
        vectors = self._row_vectors(n, column)
        for start in range(0, xi.size, ROWS_PER_CALL):
            sl = slice(start, start + ROWS_PER_CALL)
            cols = [gx.unflat(xi[sl]) - gx.k_lo, *(() if free_a else (a[sl, None],)), b[sl, None],
                    np.full((xi[sl].size, 1), n)]
            if of:
                cols.append(gx.unflat(of(n, xi[sl], a[sl], b[sl])) - gx.k_lo)
            yield vectors, np.hstack(cols)

    def rows_to_bdd(self, n_values, column: str):
        """The union of `state_rows` over `n_values`, as one BDD: the row-by-row construction
        (one row per block), the reference the factors are checked against (tests, benchmarks).

        The states alone (`column="state"`) are most of the grid's blocks at a fine grid: they
        are built as the grid's box less the rows of the blocks that are not states, when
        those are fewer (the same BDD from fewer rows).
        """
        mgr, v = self.manager, self.vars
        u = mgr.false
        for n in n_values:
            mask = self._rows_mask(n, column)
            invert = column == "state" and 2 * int(mask.sum()) > mask.size
            part = mgr.false
            for vectors, rows in self._chunks(n, column, ~mask if invert else mask):
                part |= mgr.from_tuples(vectors, rows)
            vectors = self._row_vectors(n, column)
            if invert:  # the grid's box at this hold count, less the blocks that are not states
                lo = [n if vec is v.n else 0 for vec in vectors]
                hi = [n if vec is v.n else vec.size - 1 for vec in vectors]
                part = mgr.box(vectors, lo, hi) & ~part
            u |= part if v.a in vectors else part & mgr.valid(v.a)  # a free, but a valid input
        return u

    def _valid_next(self):
        mgr, v = self.manager, self.vars
        return mgr.rename(self.valid, {**dict(zip(v.x, v.x_next)), v.a: v.b, v.b: v.b_next, v.n: v.n_next})

    def transition_bdd(self):
        """`T(s, x', b', N')` for `N' >= 2`: `Valid(s) and x' = G(s) and Valid(x', b, b', N')`.

        The successor `(x', a', b', N')` has `a' = b`, so `a'` is substituted rather than
        constrained, and `b'` is the input `u`: `T` has one satisfying row per transition.
        The transitions with `N' = 1` are `one_transition_bdd`.
        """
        mgr, v = self.manager, self.vars
        return self.relation & self._valid_next() & mgr.range(v.n_next, max(2, self.n_min), self.n_max)

    def one_transition_bdd(self):
        """`T1(s, b')`: `Valid(s)` and the successor `(F(x_N, b'), b, b', 1)` is a state (N_min = 1).

        A block of one sample is a state wherever its sample is in X, so `T1` holds where the
        one-step map is defined at the tube end: `exists x'. End(s, x') and Def(x', b')`.
        """
        mgr, v = self.manager, self.vars
        if self.end is None:
            return mgr.false
        defined = mgr.rename(mgr.exist(list(v.x_next), self.step), dict(zip(v.x, v.x_next)))
        return mgr.and_exists(self.end, defined, list(v.x_next))

    @property
    def transition_vectors(self) -> tuple:
        """The vectors `transition_bdd` is over."""
        v = self.vars
        return (*v.state, *v.x_next, v.b_next, v.n_next)

    def _count(self) -> tuple[int, int]:
        """The arrays' exact counts (`ConciseArrays.counts`): the BDDs are built from the same
        arrays, and counting the transitions on them needs the relation whole (`bdd_counts`,
        the cross-check of the tests)."""
        return self.arrays.counts()

    def bdd_counts(self) -> tuple[int, int]:
        """`(states, transitions)` counted on the BDDs: the relation composed whole."""
        mgr, v = self.manager, self.vars
        return (mgr.count(self.valid, v.state),
                mgr.count(self.transition_bdd(), self.transition_vectors)
                + mgr.count(self.one_transition_bdd(), (*v.state, v.b_next)))

    def _backend_files(self) -> dict[str, bytes]:
        roots = {"valid": self.valid, **self.factors}
        buf = io.BytesIO()
        self.manager.dump(buf, roots)
        return {"bdds.npz": buf.getvalue()}

    def _load_backend(self, stored: store.Stored) -> None:
        # A fresh manager in the saved order (one `ite` per saved node; the order may have been
        # reordered, and a synthesis may have declared its own vectors beside the model's),
        # refused unless it declares the model's vectors at this problem's sizes.
        self.vars = declare_model_vars(Manager(), self.problem, self.order)
        self.manager, roots = stored.parse("the BDD dump", Manager.from_file, io.BytesIO(stored.bytes("bdds.npz")),
                                           file="bdds.npz")
        have = {v.name: v for v in self.manager.vectors}
        wrong = [v.name for v in (*self.vars.state, *self.vars.state_next) if have.get(v.name) != v]
        stored.require(not wrong, f"its vectors {wrong} are not those of this problem's model", "bdds.npz")
        missing = [v.name for v in self.vars.y if have.get(v.name) != v]
        stored.require(not missing, f"its vectors {missing} are not those of this problem's model", "bdds.npz")
        lasts = [n for n in self.holds if n >= 3]
        names = {"valid", "map1", "map2", *(f"before_last{n}" for n in lasts)}
        stored.require(set(roots) == names, f"holds the BDDs {sorted(roots)}, expected {sorted(names)}", "bdds.npz")
        self.valid = roots["valid"]
        self.maps = {1: roots["map1"], 2: roots["map2"]}
        self.before_last = {n: roots[f"before_last{n}"] for n in lasts}
        self._relation, self._end, self._step, self._from_x = None, None, None, {}


def abstract_concise(problem: Problem, backend: str = "bdd", order: str = "interleaved",
                     reordering: bool = False, quiet: bool = True, workers: int | None = None,
                     scheduler: str | None = None, dask_local: int | None = None) -> ConciseModel:
    """Build the concise symbolic model of `problem` (DESIGN.md Sec. 4); `ncsbdd.abstract` documents
    the parameters.

    Raises
    ------
    ModelTooLargeError
        Before any work, when the model would not fit in memory.
    ParameterError, ExecutorError
        For impossible executor options, a missing Dask or a scheduler out of reach.
    """
    if backend not in BACKENDS:
        raise ParameterError("abstract", "backend", f"expected one of {BACKENDS}, got {backend!r}")
    if backend == "bdd":  # the factors' rows, a few BDD nodes per row at ~40 bytes a node
        rows = problem.grid_x.size * problem.grid_u.size * (problem.n_max + 2)
        guard(estimate_bytes(problem) + 16 * rows, f"the BDD model of {problem.name}",
              "coarsen mu_x or mu_u, shrink the state domain, or decide it on the fly from x0 (ncsbdd synth --lazy)")
    arrays = compute_arrays(problem, quiet=quiet, workers=workers, scheduler=scheduler, dask_local=dask_local)
    return ConciseModel(problem, arrays, backend, order, reordering)
