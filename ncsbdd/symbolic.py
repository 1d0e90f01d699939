"""`SymbolicModel`: what every symbolic model offers, whichever model and backend (DESIGN.md Sec. 9).

The concise model of Sec. 4 (`model.ConciseModel`) and the growth-bound model of Sec. 4b
(`growth.GrowthModel`) implement this interface, each on the explicit and the BDD backend; the
front door (`api.py`) builds them, the synthesis reads `problem`, `arrays` and `backend`, and
`SymbolicModel.load` reads back whichever kind a folder holds. A kind registers itself by its
`abstraction` name, and `KIND_MODULES` says where each is defined, so that this module imports
neither of them until a folder asks for one.
"""

from __future__ import annotations

import abc
import importlib
import time
from pathlib import Path

from . import store
from .errors import StoreError

__all__ = ["SymbolicModel", "MODEL_FILE", "GUARANTEE_KINDS"]

#: the file of a saved model that names its kind (and holds its manifest)
MODEL_FILE = "model.json"

#: what a model's guarantee is, by its abstraction (the `guarantee_kind` of reports and of synth)
GUARANTEE_KINDS = {"delta_gas": "theta + theta_s (Thm 5.4)", "growth_bound": "exact (alternating simulation)"}

#: the module that defines each kind, imported by `load` when a folder holds that kind
KIND_MODULES = {"delta_gas": "ncsbdd.model", "growth_bound": "ncsbdd.growth.model"}


class SymbolicModel(abc.ABC):
    """A finite symbolic model of a problem, on one backend.

    Attributes
    ----------
    abstraction : {"delta_gas", "growth_bound"}
        Which model (DESIGN.md Sec. 4 or Sec. 4b).
    backend : {"explicit", "bdd"}
        Which set algebra solves its games.
    problem : Problem
    arrays
        The arrays every backend consumes (`ConciseArrays` or `GrowthArrays`).
    states, transitions : int
        Exact counts, counted once on the backend's own representation.
    """

    abstraction: str = ""
    backend: str = ""
    #: the kinds by their `abstraction` name, for `load`
    _kinds: dict[str, type] = {}

    _counts: tuple[int, int] | None = None
    count_seconds: float | None = None

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "abstraction" in cls.__dict__:  # the kind's base class, not each backend's
            SymbolicModel._kinds[cls.abstraction] = cls

    # ---- what every model offers -------------------------------------------------------------

    @property
    @abc.abstractmethod
    def n_min(self) -> int:
        """The least hold count of the model."""

    @property
    @abc.abstractmethod
    def n_max(self) -> int:
        """The greatest hold count of the model."""

    @property
    def bdd_nodes(self) -> int | None:
        """Nodes of the transition relation on the BDD backend, else None."""
        return None

    @abc.abstractmethod
    def summary(self) -> dict:
        """What `ncsbdd abstract --json` prints."""

    @abc.abstractmethod
    def save(self, path: str | Path) -> Path:
        """Write the model to a folder, with the problem's fingerprint."""

    def _count(self) -> tuple[int, int]:
        return self.arrays.counts()

    def counts(self) -> tuple[int, int]:
        """Exact `(states, transitions)`, counted once on the backend's own representation."""
        if self._counts is None:
            t0 = time.perf_counter()
            self._counts = self._count()
            self.count_seconds = time.perf_counter() - t0
        return self._counts

    @property
    def states(self) -> int:
        return self.counts()[0]

    @property
    def transitions(self) -> int:
        return self.counts()[1]

    @classmethod
    def load(cls, path: str | Path, problem) -> "SymbolicModel":
        """Read a model written by `save`, of whichever kind (`SymbolicModel.load`) or of this
        kind (`ConciseModel.load`, ...), for the problem it was saved for.

        Raises
        ------
        StoreError
            When the folder holds no saved model, or (`FingerprintError`) one of another problem.
        """
        path = Path(path)
        abstraction = store.peek(path, MODEL_FILE).get("abstraction", "delta_gas")
        if isinstance(abstraction, str) and abstraction in KIND_MODULES:
            importlib.import_module(KIND_MODULES[abstraction])  # registers the kind
        kind = SymbolicModel._kinds.get(abstraction) if isinstance(abstraction, str) else None
        if kind is None:
            raise StoreError(path / MODEL_FILE, f"unknown model kind {abstraction!r} "
                                                f"(known: {', '.join(sorted(KIND_MODULES))})")
        return kind.load(path, problem)  # each kind overrides `load` with its own reader
