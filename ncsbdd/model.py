"""`SymbolicModel`: the concise model S*(Sigma) on the BDD or the explicit backend."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .abstraction import ConciseArrays, compute_arrays, estimate_bytes, tubes_from_step
from .bdd import BitVector, Manager
from .errors import NcsbddError, ParameterError
from .memory import guard
from .problem import Problem

__all__ = ["SymbolicModel", "abstract", "ORDERS", "MODEL_FORMAT_VERSION"]

BACKENDS = ("bdd", "explicit")
#: "interleaved": each state dimension's current and next bits alternate; "blocked": all
#: current bits above all next bits
ORDERS = ("interleaved", "blocked")
MODEL_FORMAT_VERSION = 1
#: rows handed to `Manager.from_tuples` per call
ROWS_PER_CALL = 1 << 22


@dataclass(frozen=True)
class ModelVars:
    """The model's bit vectors: per state dimension `x`, inputs held `a`, `b`, hold count `n`."""

    x: tuple[BitVector, ...]
    x_next: tuple[BitVector, ...]
    a: BitVector
    a_next: BitVector
    b: BitVector
    b_next: BitVector
    n: BitVector
    n_next: BitVector

    @property
    def state(self) -> tuple[BitVector, ...]:
        return (*self.x, self.a, self.b, self.n)

    @property
    def state_next(self) -> tuple[BitVector, ...]:
        return (*self.x_next, self.a_next, self.b_next, self.n_next)

    def prime(self) -> dict:
        return dict(zip(self.state, self.state_next))


def declare_model_vars(manager: Manager, problem: Problem, order: str) -> ModelVars:
    shape, n_u, n_max = problem.grid_x.shape, problem.grid_u.size, problem.n_max
    names = [f"x{d}" for d in range(len(shape))]
    if order == "interleaved":
        groups = [[(nm, s), (nm + "'", s)] for nm, s in zip(names, shape)]
    else:
        groups = [[(nm, s)] for nm, s in zip(names, shape)] + [[(nm + "'", s)] for nm, s in zip(names, shape)]
    groups += [[("a", n_u), ("a'", n_u), ("b", n_u), ("b'", n_u)], [("N", n_max + 1), ("N'", n_max + 1)]]
    manager.declare(groups)
    v = manager.vector
    return ModelVars(tuple(v(nm) for nm in names), tuple(v(nm + "'") for nm in names), v("a"), v("a'"),
                     v("b"), v("b'"), v("N"), v("N'"))


class SymbolicModel:
    """The concise symbolic model of a problem, on one backend.

    Attributes
    ----------
    states, transitions : int
        Exact counts over `N` in `[N_min..N_max]` (DESIGN.md Sec. 4).
    bdd_nodes : int or None
        Nodes of the transition relation `xi' = G(s)` (BDD backend).
    """

    def __init__(self, problem: Problem, arrays: ConciseArrays, backend: str = "bdd",
                 order: str = "interleaved", reordering: bool = False):
        if backend not in BACKENDS:
            raise ParameterError("abstract", "backend", f"expected one of {BACKENDS}, got {backend!r}")
        if order not in ORDERS:
            raise ParameterError("abstract", "order", f"expected one of {ORDERS}, got {order!r}")
        self.problem, self.arrays, self.backend, self.order = problem, arrays, backend, order
        self.flow_seconds, self.abstraction_seconds = arrays.flow_seconds, arrays.seconds
        self.manager = self.vars = self.valid = self.relation = None
        t0 = time.perf_counter()
        if backend == "bdd":
            self.manager = Manager(reordering=reordering)
            self.vars = declare_model_vars(self.manager, problem, order)
            self.valid, self.relation = self._build_bdds()
        self.backend_seconds = time.perf_counter() - t0
        self.abstraction_seconds += self.backend_seconds
        self._counts, self.count_seconds = None, None

    def counts(self) -> tuple[int, int]:
        """Exact `(states, transitions)`, counted once on the backend's own representation."""
        if self._counts is None:
            t0 = time.perf_counter()
            if self.backend == "bdd":
                self._counts = (self.manager.count(self.valid, self.vars.state),
                                self.manager.count(self.transition_bdd(), self.transition_vectors))
            else:
                self._counts = self.arrays.counts()
            self.count_seconds = time.perf_counter() - t0
        return self._counts

    @property
    def states(self) -> int:
        return self.counts()[0]

    @property
    def transitions(self) -> int:
        return self.counts()[1]

    @property
    def n_min(self) -> int:
        return self.arrays.n_min

    @property
    def n_max(self) -> int:
        return self.arrays.n_max

    @property
    def bdd_nodes(self) -> int | None:
        return None if self.relation is None else self.manager.node_count(self.relation)

    @property
    def var_order(self) -> list[str] | None:
        return None if self.manager is None else self.manager.var_order()

    def state_rows(self, n: int, with_successor: bool):
        """Chunks `(vectors, rows)` of the valid states of hold count `n`, as rows
        `(x per dim, [a,] b, N[, x' per dim])`.

        Blocks of one or two samples do not depend on `a` (their tube and successor are
        functions of `xi` and `b`), so their rows leave `a` out: `n_u` times fewer rows, and
        the BDD leaves `a` free.
        """
        arr, gx, v = self.arrays, self.problem.grid_x, self.vars
        free_a = n <= 2
        if free_a:  # rows over (xi, b) only
            valid = arr.tube_end_at(n, np.arange(arr.n_x)[:, None], 0, np.arange(arr.n_u)[None, :]) >= 0
            if with_successor:
                valid &= arr.successor_at(n, np.arange(arr.n_x)[:, None], 0, np.arange(arr.n_u)[None, :]) >= 0
            xi, b = np.nonzero(valid)
            a = np.zeros_like(xi)
        else:
            valid = arr.valid(n)
            if with_successor:
                valid &= arr.successor(n) >= 0
            xi, a, b = np.nonzero(valid)
        vectors = (*v.x, *(() if free_a else (v.a,)), v.b, v.n, *(v.x_next if with_successor else ()))
        for start in range(0, xi.size, ROWS_PER_CALL):
            sl = slice(start, start + ROWS_PER_CALL)
            cols = [gx.unflat(xi[sl]) - gx.k_lo, *(() if free_a else (a[sl, None],)), b[sl, None],
                    np.full((xi[sl].size, 1), n)]
            if with_successor:
                cols.append(gx.unflat(arr.successor_at(n, xi[sl], a[sl], b[sl])) - gx.k_lo)
            yield vectors, np.hstack(cols)

    def rows_to_bdd(self, n_values, with_successor: bool):
        """The union of `state_rows` over `n_values`, as one BDD."""
        mgr, a = self.manager, self.vars.a
        u = mgr.false
        for n in n_values:
            for vectors, rows in self.state_rows(n, with_successor):
                part = mgr.from_tuples(vectors, rows)
                u |= part if a in vectors else part & mgr.valid(a)  # a free, but a valid input
        return u

    def _build_bdds(self):
        valid = self.rows_to_bdd(self.arrays.n_range, with_successor=False)
        relation = self.rows_to_bdd(self.arrays.n_range, with_successor=True)
        return valid, relation

    def transition_bdd(self):
        """`T(s, x', b', N') = Valid(s) and x' = G(s) and Valid(x', b, b', N')`.

        The successor `(x', a', b', N')` has `a' = b`, so `a'` is substituted rather than
        constrained, and `b'` is the input `u`: `T` has one satisfying row per transition.
        """
        mgr, v = self.manager, self.vars
        valid_next = mgr.rename(self.valid, {**dict(zip(v.x, v.x_next)), v.a: v.b, v.b: v.b_next,
                                             v.n: v.n_next})
        return self.relation & valid_next

    @property
    def transition_vectors(self) -> tuple:
        """The vectors `transition_bdd` is over."""
        v = self.vars
        return (*v.state, *v.x_next, v.b_next, v.n_next)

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
        """Write the model to a folder: `model.json`, `arrays.npz` and, for BDDs, `bdds.npz`."""
        path = Path(path)
        path.mkdir(parents=True, exist_ok=True)
        arr = self.arrays
        meta = {"format_version": MODEL_FORMAT_VERSION, "backend": self.backend, "order": self.order,
                "n_min": arr.n_min, "n_max": arr.n_max, "states": self.states,
                "transitions": self.transitions, "grid_x_shape": list(arr.grid_x.shape),
                "grid_u_shape": list(arr.grid_u.shape), "flow_seconds": arr.flow_seconds,
                "seconds": arr.seconds}
        (path / "model.json").write_text(json.dumps(meta, indent=1))
        np.savez_compressed(path / "arrays.npz", step=arr.step)
        if self.manager is not None:
            self.manager.dump(path / "bdds.npz", {"valid": self.valid, "relation": self.relation})
        return path

    @classmethod
    def load(cls, path: str | Path, problem: Problem) -> "SymbolicModel":
        """Read a model saved by `save`, for the same problem (grids are checked)."""
        path = Path(path)
        try:
            meta = json.loads((path / "model.json").read_text())
        except (OSError, ValueError) as exc:
            raise NcsbddError(f"{path}: not a saved model ({exc})") from None
        if meta.get("format_version") != MODEL_FORMAT_VERSION:
            raise NcsbddError(f"{path}: model format {meta.get('format_version')}, "
                              f"this ncsbdd reads {MODEL_FORMAT_VERSION}")
        if meta["grid_x_shape"] != list(problem.grid_x.shape) or meta["grid_u_shape"] != list(problem.grid_u.shape):
            raise NcsbddError(f"{path}: saved for other grids than this problem's")
        step = np.load(path / "arrays.npz")["step"]
        arrays = tubes_from_step(problem, step, meta["flow_seconds"])
        arrays.seconds = meta["seconds"]
        model = cls.__new__(cls)
        model.problem, model.arrays, model.backend, model.order = problem, arrays, meta["backend"], meta["order"]
        model.flow_seconds, model.abstraction_seconds = meta["flow_seconds"], meta["seconds"]
        model.manager = model.vars = model.valid = model.relation = None
        model._counts, model.count_seconds = None, None  # recounted from what was loaded
        model.backend_seconds = 0.0
        if model.backend == "bdd":
            model.manager = Manager()
            model.vars = declare_model_vars(model.manager, problem, model.order)
            roots = model.manager.load(path / "bdds.npz")
            model.valid, model.relation = roots["valid"], roots["relation"]
        return model


def abstract(problem: Problem, backend: str = "bdd", order: str = "interleaved",
             reordering: bool = False, quiet: bool = True) -> SymbolicModel:
    """Build the concise symbolic model of `problem`.

    Parameters
    ----------
    problem : Problem
    backend : {"bdd", "explicit"}
    order : {"interleaved", "blocked"}
        BDD variable order (see `ORDERS`).
    reordering : bool
        Let CUDD reorder dynamically (off: DESIGN.md Sec. 10).
    quiet : bool
        No progress bars.

    Raises
    ------
    ModelTooLargeError
        Before any work, when the model would not fit in memory.
    """
    if backend not in BACKENDS:
        raise ParameterError("abstract", "backend", f"expected one of {BACKENDS}, got {backend!r}")
    if backend == "bdd":  # relation tuples, about 0.4 BDD nodes per pair at ~40 bytes a node
        rows = problem.grid_x.size * problem.grid_u.size ** 2 * problem.n_max
        guard(estimate_bytes(problem) + 16 * rows, f"the BDD model of {problem.name}",
              "coarsen mu_x or mu_u, or shrink the state domain")
    arrays = compute_arrays(problem, quiet=quiet)
    return SymbolicModel(problem, arrays, backend, order, reordering)
