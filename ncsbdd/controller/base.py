"""`Controller`: the one interface of every controller, whichever model and representation.

A controller holds the winning entries of a solved game and the inputs the maximal controller
enables at each; an entry is named by the id `initial_entry` and `advance` return. An entry is the controller's symbolic state: `(xi, a, b,
N, p)` on the concise model (DESIGN.md Sec. 4), `(q, (xi, b))` or `(q, xi)` on the
growth-bound model (Sec. 4b). The queries below mean the same on both; `Controller.load`
reads back whichever kind a folder holds (each kind registers itself by its `abstraction`).
"""

from __future__ import annotations

import abc
import importlib
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .. import store
from ..errors import ParameterError, StoreError
from ..grid import Box, Grid
from ..network import HoldRange
from ..spec import Automaton, label_from_dict

__all__ = ["Controller", "CONTROLLER_FILE", "Step"]

#: the file of a saved controller that names its kind (and holds its manifest)
CONTROLLER_FILE = "controller.json"

#: the module (in this package) that defines each kind, imported by `Controller.load` when a
#: folder holds that kind
KIND_MODULES = {"delta_gas": ".concise", "growth_bound": ".growth"}


class Step(NamedTuple):
    """Where `Controller.advance` took the controller."""

    entry: int  # the next winning entry, -1 if none
    path: int  # the spec path matched by the block just played, -1 if unknown
    reached: bool  # that path ended a `final` game won


class Controller(abc.ABC):
    """The maximal controller: every admissible input at each winning entry.

    Attributes
    ----------
    abstraction : {"delta_gas", "growth_bound"}
        The model it was synthesized on.
    representation : str
        How the enabled inputs are held ("table", "bdd", "choice", ...).
    grid_x, grid_u : Grid
    n_min, n_max : int
        The hold counts it serves.
    kind : {"safety", "final", "accept"}
        The game it solves.
    spec : Automaton
    spec_name : str
    theta_s : float
    a0 : int
        The initial held input (flat index).
    backend : {"explicit", "bdd", "lazy"}
    fingerprint : dict
        The record of the problem it was synthesized for (`check_problem`).
    info : dict
        Figures of the synthesis (`winning`, `initial_winning`, timings, ...).
    """

    abstraction: str = ""
    representation: str = ""
    _kinds: dict[str, type] = {}

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "abstraction" in cls.__dict__:
            Controller._kinds[cls.abstraction] = cls

    def __repr__(self) -> str:
        net = "ideal network" if getattr(self, "ideal", False) else f"N={self.holds}"
        return (f"{type(self).__name__}(spec={self.spec_name!r}, game={self.kind!r}, backend={self.backend!r}, "
                f"{net}, winning={self.winning:,}, initial_winning={self.initial_winning:,})")

    @property
    def holds(self) -> HoldRange:
        """The hold counts `[N_min..N_max]` the controller was synthesized for."""
        return HoldRange(self.n_min, self.n_max)

    # ---- what every controller answers -----------------------------------------------------

    @property
    @abc.abstractmethod
    def winning(self) -> int:
        """Winning entries (the concise model: with `N` in `[N_min..N_max]`)."""

    @property
    @abc.abstractmethod
    def initial_winning(self) -> int:
        """Grid points `x0` from which the spec is enforced (with `a0` held): the winning domain."""

    @abc.abstractmethod
    def initial_points(self) -> np.ndarray:
        """Grid integers `k` (K, n) of the winning `x0`."""

    @abc.abstractmethod
    def enabled_inputs(self, i: int) -> np.ndarray:
        """Flat indices of the inputs enabled at winning entry `i`, ascending."""

    @property
    @abc.abstractmethod
    def enabled_table(self) -> np.ndarray:
        """`(W, n_u)` booleans: input `u` is enabled at winning entry `i`."""

    @abc.abstractmethod
    def held_input(self, i: int) -> int:
        """The input held when entry `i` is entered (flat index; -1 where the entry keeps none)."""

    @abc.abstractmethod
    def initial_entry(self, x0_index: int) -> int:
        """The winning entry the controller starts in at grid point `x0_index`, or -1."""

    @abc.abstractmethod
    def advance(self, i: int, u: int, n_next: int, xi: int | None = None) -> Step:
        """Where the controller goes after playing `u` at entry `i` and learning the hold count
        `n_next`; `xi` is the measured first sample of the next block (flat grid index, -1
        outside X), required by the growth-bound model, optional on the concise one (default:
        its own prediction)."""

    @abc.abstractmethod
    def inputs(self, xi, u_prev=None, u_next=None, n: int | None = None, spec_path=None) -> np.ndarray:
        """Admissible inputs (real units, shape (k, m)) at a state given in real units.

        Parameters
        ----------
        xi : sequence of float
            The sample (the block's first sample on the concise model).
        u_prev : sequence of float, optional
            The input held (`u^-` on the concise model, `b` on a growth-bound NCS).
        u_next : sequence of float, optional
            `u^+` (concise model only).
        n : int, optional
            The block's hold count (concise model only).
        spec_path : int, str or sequence of str, optional
            The spec path (concise model), or the spec state (growth-bound model; default the start).
        """

    @abc.abstractmethod
    def check_problem(self, problem) -> None:
        """Refuse `problem` unless this controller was synthesized for it (`FingerprintError`)."""

    @abc.abstractmethod
    def export_winning(self, path: str | Path) -> Path:
        """Write the winning entries and initial points to `.npz`."""

    @abc.abstractmethod
    def save(self, directory: str | Path) -> Path:
        """Write the controller to a folder, with its problem's fingerprint."""

    def choose(self, i: int, held: int | None = None) -> int:
        """The deterministic choice at winning entry `i`: among the enabled inputs, the one nearest
        the input `held` (default the one the entry holds; infinity norm on grid integers), ties
        to the smallest index; -1 if none."""
        options = self.enabled_inputs(i)
        if not options.size:
            return -1
        held = self.held_input(i) if held is None else int(held)
        if held < 0:
            return int(options[0])
        k = self._input_integers()
        return int(options[np.argmin(np.abs(k[options] - k[held]).max(axis=1))])

    def _input_integers(self) -> np.ndarray:
        k = self.__dict__.get("_u_k")
        if k is None:  # every input's grid integers, once
            k = self.__dict__["_u_k"] = self.grid_u.unflat(np.arange(self.grid_u.size))
        return k

    def _locate(self, grid: Grid, value, name: str) -> int:
        value = np.asarray(value, dtype=float).reshape(1, -1)
        if value.shape[1] != grid.dim:
            raise ParameterError("Controller", name, f"expected {grid.dim} values, got {value.shape[1]}")
        return int(grid.locate(value)[0])

    @classmethod
    def load(cls, directory: str | Path, problem=None) -> "Controller":
        """Read a controller written by `save`, of whichever kind; with `problem`, check it was
        made for it.

        Raises
        ------
        StoreError
            When the folder holds no saved controller, or (`FingerprintError`) one of another problem.
        """
        directory = Path(directory)
        # saves before the growth-bound model named it "model" (refused by that kind's reader)
        meta = store.peek(directory, CONTROLLER_FILE)
        abstraction = meta.get("abstraction", meta.get("model", "delta_gas"))
        if isinstance(abstraction, str) and abstraction in KIND_MODULES:
            importlib.import_module(KIND_MODULES[abstraction], __package__)  # registers the kind
        kind = Controller._kinds.get(abstraction) if isinstance(abstraction, str) else None
        if kind is None:
            raise StoreError(directory / CONTROLLER_FILE, f"unknown controller kind {abstraction!r} "
                                                          f"(known: {', '.join(sorted(KIND_MODULES))})")
        return kind.load(directory, problem)  # each kind overrides `load` with its own reader


# ---- the metadata both kinds write ------------------------------------------------------------

def grid_meta(grid: Grid) -> dict:
    return {"lo": grid.box.lo.tolist(), "hi": grid.box.hi.tolist(), "closed": grid.box.closed.tolist(),
            "mu": grid.mu.tolist()}


def grid_from(meta: dict) -> Grid:
    return Grid(Box(meta["lo"], meta["hi"], meta["closed"]), meta["mu"])


def automaton_meta(spec) -> dict:
    return {"name": spec.name, "coords": list(spec.coords), "states": list(spec.states),
            "labels": [lab.to_dict() for lab in spec.labels], "init": sorted(spec.init),
            "edges": [list(e) for e in spec.edges], "final": sorted(spec.final), "accept": sorted(spec.accept),
            "persist": sorted(spec.persist)}


def automaton_from(meta: dict) -> Automaton:
    return Automaton(meta["name"], tuple(meta["coords"]), tuple(meta["states"]),
                     tuple(label_from_dict(d) for d in meta["labels"]), frozenset(meta["init"]),
                     tuple(tuple(e) for e in meta["edges"]), frozenset(meta["final"]), frozenset(meta["accept"]),
                     frozenset(meta.get("persist", ())))
