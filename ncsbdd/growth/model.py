"""`GrowthModel`: the growth-bound model of DESIGN.md Sec. 4b on the explicit backend.

The model is the factored box arrays of `abstraction.py`; its states are the cells (ideal
network) or the pairs `(xi, b)`, its transitions counted from the successor boxes. The arrays
are the same for both backends; `backend` says which one solves its games
(`growth/game.py` explicit, `growth/bdd.py` on BDDs, built from the arrays by the synthesis).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import NcsbddError, ParameterError
from ..fingerprint import fingerprint
from ..symbolic import SymbolicModel
from .abstraction import GrowthArrays, compute_growth_arrays, growth_parameters

__all__ = ["GrowthModel", "abstract_growth", "growth_fingerprint"]


def growth_fingerprint(problem) -> dict:
    """The problem's fingerprint plus what the growth-bound model adds: the network kind and
    `L(u)` at every input grid point."""
    L, _ = growth_parameters(problem)
    return {"base": fingerprint(problem), "ideal": bool(problem.network.ideal),
            "growth": np.round(L, 12).tolist()}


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
        }

    def save(self, path) -> Path:
        raise NcsbddError("saving a growth-bound model is not supported yet: `ncsbdd synth` rebuilds it "
                          "(it takes about as long as loading would)")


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
