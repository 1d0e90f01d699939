"""`GrowthModel`: the growth-bound model of DESIGN.md Sec. 4b on the explicit backend.

The model is the factored box arrays of `abstraction.py`; its states are the cells (ideal
network) or the pairs `(xi, b)`, its transitions counted from the successor boxes. The arrays
are the same for both backends; `backend` says which one solves its games
(`growth/game.py` explicit, `growth/bdd.py` on BDDs, built from the arrays by the synthesis).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import store
from ..tolerance import RECORD_ATOL, RECORD_RTOL
from ..errors import ParameterError
from ..fingerprint import FingerprintError, check_fingerprint, fingerprint
from ..symbolic import SymbolicModel
from .abstraction import GrowthArrays, compute_growth_arrays, free_coordinates
from .bound import growth_matrix
from .periodic import apply_periodic

__all__ = ["GrowthModel", "abstract_growth", "growth_fingerprint", "check_growth_fingerprint", "MODEL_ARTEFACT"]

#: what a saved growth-bound model's manifest says it holds
MODEL_ARTEFACT = "growth_model"


def growth_fingerprint(problem) -> dict:
    """The problem's fingerprint plus what the growth-bound model adds: the network kind and
    `L(u)` at every input grid point."""
    gu = problem.grid_u
    L = growth_matrix(problem.plant, gu.points(gu.all_k()))  # growth_parameters' L, not its flow error
    return {"base": fingerprint(problem), "ideal": bool(problem.network.ideal),
            "growth": np.round(L, 12).tolist()}


def check_growth_fingerprint(saved, problem, what: str, where) -> None:
    """Refuse a saved growth-bound model or controller unless `saved` is `problem`'s
    `growth_fingerprint` (`FingerprintError` naming the field that differs)."""
    saved = saved if isinstance(saved, dict) else {}
    check_fingerprint(saved.get("base"), problem, what, where)
    current = growth_fingerprint(problem)
    for key, name in (("ideal", "network kind"), ("growth", "growth bound L(u)")):
        mine = np.asarray(current[key], float)
        try:
            theirs = np.asarray(saved.get(key), float)
        except (TypeError, ValueError):
            theirs = None
        if theirs is None or theirs.shape != mine.shape or not np.allclose(theirs, mine, rtol=RECORD_RTOL, atol=RECORD_ATOL):
            raise FingerprintError(f"{where}: this {what} was saved for another problem: its {name} differs")


class GrowthModel(SymbolicModel):
    """The growth-bound symbolic model of a problem.

    Attributes
    ----------
    problem : Problem
    arrays : GrowthArrays
    states, transitions : int
        Exact counts (`GrowthArrays.counts`).
    backend : {"explicit", "bdd"}
        Which game the synthesis solves.
    """

    backend = "explicit"
    abstraction = "growth_bound"
    order = "interleaved"
    bdd_nodes = None

    def __init__(self, problem, arrays: GrowthArrays, backend: str = "explicit"):
        self.problem, self.arrays, self.backend = problem, arrays, backend
        self.flow_seconds, self.abstraction_seconds = arrays.flow_seconds, arrays.seconds
        self._counts, self.count_seconds = None, None

    def __repr__(self) -> str:
        net = "ideal network" if self.arrays.ideal else f"N = {self.n_min}..{self.n_max}"
        return (f"GrowthModel({self.problem.name!r}: {self.arrays.n_x:,} cells x {self.arrays.n_u:,} inputs, "
                f"{net}, {self.backend})")

    @property
    def n_min(self) -> int:
        return self.arrays.n_min

    @property
    def n_max(self) -> int:
        return self.arrays.n_max

    def summary(self) -> dict:
        return {
            "abstraction": self.abstraction, "ideal_network": self.arrays.ideal,
            "n_min": self.n_min, "n_max": self.n_max, "states": self.states,
            "transitions": self.transitions, "count_seconds": self.count_seconds, "bdd_nodes": None,
            "flow_seconds": self.flow_seconds, "abstraction_seconds": self.abstraction_seconds,
            "backend": self.backend, "states_grid": self.problem.grid_x.size,
            "inputs_grid": self.problem.grid_u.size,
            "free_coordinates": [n for n, f in zip(self.problem.plant.state_names, self.arrays.free) if f],
            # what the radii add for the integrator's own error: the file's bound, or an estimate
            "flow_error": ("step-doubling estimate (growth.bound.FLOW_ERROR_SAFETY), not a derived bound"
                           if self.problem.plant.flow_error is None else "given in the problem file"),
        }

    def save(self, path: str | Path) -> Path:
        """Write the model to a folder (`ncsbdd.store`): the manifest `model.json` (the
        problem's and the growth bound's fingerprint, each file's sha256) and `arrays.npz`
        (the factored boxes of `GrowthArrays`)."""
        arr = self.arrays
        meta = {"abstraction": "growth_bound", "backend": self.backend,
                "fingerprint": growth_fingerprint(self.problem), "ideal": arr.ideal, "n_min": arr.n_min,
                "n_max": arr.n_max, "steps": arr.steps, "states": self.states, "transitions": self.transitions,
                "flow_seconds": arr.flow_seconds, "seconds": arr.seconds}
        files = {"arrays.npz": store.npz_bytes(free=arr.free, delta=arr.delta, radius=arr.radius,
                                               lo_off=arr.lo_off, hi_off=arr.hi_off)}
        return store.write(path, "model.json", MODEL_ARTEFACT, meta, files)

    @classmethod
    def load(cls, path: str | Path, problem) -> "GrowthModel":
        """Read a model saved by `save`, for the problem it was saved for.

        Raises
        ------
        StoreError
            When a file is missing, changed since it was saved, of another format version or
            malformed; the message names the file.
        FingerprintError
            When the problem differs from the saved one (the message names the field).
        """
        stored = store.open_artefact(path, "model.json", MODEL_ARTEFACT, "growth-bound model")
        f = stored.field
        check_growth_fingerprint(f("fingerprint", dict), problem, "model", stored.manifest_path)
        ideal = bool(problem.network.ideal)
        holds = (1, 1) if ideal else (problem.n_min, problem.n_max)
        saved = f("ideal", bool), f("n_min", int), f("n_max", int), f("steps", int)
        stored.require(saved == (ideal, *holds, holds[1]),
                       f"its network ({'ideal' if saved[0] else 'NCS'}, N = {saved[1]}..{saved[2]}, {saved[3]} "
                       f"steps) is not this problem's")
        free = free_coordinates(problem.plant)
        shape = np.asarray(problem.grid_x.shape)
        n_r, n_u, n, steps = int(np.prod(shape[~free])), problem.grid_u.size, problem.plant.n, holds[1]
        spec = store.ArraySpec
        box = (n_r, n_u, steps, n)
        a = stored.arrays("arrays.npz", {"free": spec("b", (n,)), "delta": spec("f", box, allow_nan=True),
                                         "radius": spec("f", (n_u, steps + 1, n), lo=0),
                                         "lo_off": spec("i", box), "hi_off": spec("i", box)})
        stored.require(np.array_equal(a["free"], free), "its free coordinates are not this plant's", "arrays.npz")
        stored.require(bool(np.all(a["lo_off"] <= a["hi_off"])), "a box has its low corner above its high one",
                       "arrays.npz")
        arrays = GrowthArrays(problem.grid_x, problem.grid_u, holds[0], holds[1], ideal, steps, a["free"],
                              a["delta"], a["radius"], a["lo_off"], a["hi_off"],
                              f("flow_seconds", float, lo=0), f("seconds", float, lo=0))
        apply_periodic(arrays, problem)  # the second intervals of periodic coordinates, from delta
        return cls(problem, arrays, f("backend", str, choices=("explicit", "bdd")))


def abstract_growth(problem, backend: str = "explicit", quiet: bool = True) -> GrowthModel:
    """Build the growth-bound model of `problem` (DESIGN.md Sec. 4b).

    Parameters
    ----------
    problem : Problem
    backend : {"explicit", "bdd"}
        The backend that solves the model's games (`ncsbdd.synthesize`).
    quiet : bool
        No progress bars.

    Raises
    ------
    ParameterError
        For another backend, or a plant without a usable growth bound.
    ModelTooLargeError
        Before any work, when the arrays would not fit in memory.
    """
    if backend not in ("explicit", "bdd"):
        raise ParameterError("abstract", "backend", f"must be 'explicit' or 'bdd', got {backend!r}")
    return GrowthModel(problem, compute_growth_arrays(problem, quiet=quiet), backend)
