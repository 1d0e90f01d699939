"""`GrowthController`: the maximal controller of the growth-bound game, a state feedback.

At each iteration's start the sensor's sample is quantized to its cell `xi`; with the input
`b` just applied (ideal network: none) and the spec state `q` the last block ended in, the
entry `(q, s)` (`s = xi` or `(xi, b)`) enables a set of inputs. After the iteration, knowing
the realized hold count `N`, the controller advances `q` along a matched path of `Paths_N(q)`:
a final one ends the run won (the one that visits a final state first), else the one whose
successor entry is winning with the least rank. Saved with the problem's fingerprint and the growth bound's, and refused for another
problem.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import NcsbddError, ParameterError
from ..fingerprint import FingerprintError, check_fingerprint
from ..grid import Grid
from ..growth.game import spec_paths
from ..growth.model import growth_fingerprint
from .base import Controller, Step, automaton_from, automaton_meta, grid_from, grid_meta

__all__ = ["GrowthController", "FORMAT_VERSION"]

FORMAT_VERSION = 1
_ARRAYS = ("entries", "rank", "words", "path_bits")


@dataclass(kw_only=True, repr=False)
class GrowthController(Controller):
    """Winning entries `(q, s)` (flat `q * n_s + s`, sorted), their attractor rank, enabled input
    words and matched paths per hold count (`path_bits[i, N - n_min]`, bit `j`: path
    `spec_paths(...)[N]["starts"][q][j]`)."""

    grid_x: Grid
    grid_u: Grid
    ideal: bool
    n_min: int
    n_max: int
    kind: str
    spec: object
    theta_s: float
    a0: int
    fingerprint: dict
    entries: np.ndarray
    rank: np.ndarray
    words: np.ndarray
    path_bits: np.ndarray
    info: dict = field(default_factory=dict)

    abstraction = "growth_bound"
    representation = "growth_table"

    @property
    def backend(self) -> str:
        """The backend that solved the game ("explicit" or "bdd"; the table is the same)."""
        return self.info.get("backend", "explicit")

    @property
    def bdd_nodes(self):
        """Nodes of the controller's BDD before it was read into the table (BDD backend)."""
        return self.info.get("bdd_nodes")

    def __post_init__(self):
        self.paths = spec_paths(self.spec, range(self.n_min, self.n_max + 1))
        self.n_q = len(self.spec.states)
        self.n_s = self.grid_x.size if self.ideal else self.grid_x.size * self.grid_u.size

    @property
    def spec_name(self) -> str:
        return self.spec.name

    # ---- counts ------------------------------------------------------------------------------

    @property
    def q_init(self) -> int:
        return self.n_q

    def state_of(self, xi, b=None) -> np.ndarray:
        """The model state `s` of cells `xi` (and inputs `b` just applied)."""
        return np.asarray(xi) if self.ideal else np.asarray(xi) * self.grid_u.size + np.asarray(b)

    @property
    def winning(self) -> int:
        """Winning entries `(q, s)` with a spec state `q` (the virtual `q_init` left out)."""
        return int(np.sum(self.entries < self.n_q * self.n_s))

    def _initial_cells(self) -> np.ndarray:
        q, s = np.divmod(self.entries, self.n_s)
        s = s[q == self.q_init]
        if self.ideal:
            return s
        return s[s % self.grid_u.size == self.a0] // self.grid_u.size

    @property
    def initial_winning(self) -> int:
        """Cells `x0` from which the spec is enforced (with `a0` held): the winning domain."""
        return int(self._initial_cells().size)

    def initial_points(self) -> np.ndarray:
        """Grid integers (K, n) of the winning `x0`."""
        return self.grid_x.unflat(self._initial_cells())

    # ---- queries -----------------------------------------------------------------------------

    def entry(self, q: int, s: int) -> int:
        """Index of the winning entry `(q, s)`, -1 if it is not winning."""
        key = int(q) * self.n_s + int(s)
        i = int(np.searchsorted(self.entries, key))
        return i if i < self.entries.size and self.entries[i] == key else -1

    def enabled_inputs(self, i: int) -> np.ndarray:
        """Flat indices of the inputs enabled at winning entry `i`, ascending."""
        bits = np.unpackbits(self.words[i].view(np.uint8), bitorder="little")[: self.grid_u.size]
        return np.flatnonzero(bits)

    @property
    def enabled_table(self) -> np.ndarray:
        bits = np.unpackbits(self.words.view(np.uint8).reshape(len(self.words), -1), axis=1, bitorder="little")
        return bits[:, : self.grid_u.size].astype(bool)

    def held_input(self, i: int) -> int:
        """`b` of entry `(q, (xi, b))`: the input just applied; -1 on the ideal network."""
        return -1 if self.ideal else int(self._key(i) % self.n_s % self.grid_u.size)

    def inputs(self, xi, u_prev=None, u_next=None, n: int | None = None, spec_path=None) -> np.ndarray:
        """Admissible inputs (real units, (k, m)) at a real sample `xi`, the input `u_prev` just
        applied (NCS only) and the spec state `spec_path` (a name; default the start).
        `u_next` and `n` do not apply: the hold count is realized after the choice."""
        for name, value in (("u_next", u_next), ("n", n)):
            if value is not None:
                raise ParameterError("Controller.inputs", name, "does not apply to a growth-bound "
                                     "controller: its entry is (spec state, (xi, b)); the hold count "
                                     "is realized after the choice")
        if self.ideal and u_prev is not None:
            raise ParameterError("Controller.inputs", "u_prev", "does not apply on the ideal network: "
                                 "the entry is (spec state, xi)")
        if not self.ideal and u_prev is None:
            raise ParameterError("Controller.inputs", "u_prev", "required on a networked loop: the "
                                 "entry is (spec state, (xi, b)), b the input just applied")
        gu = self.grid_u
        xi = self._locate(self.grid_x, xi, "xi")
        b = None if self.ideal else self._locate(gu, u_prev, "u_prev")
        q = self.q_init if spec_path is None else self.spec.index(spec_path)
        if xi < 0 or (b is not None and b < 0):
            return np.zeros((0, gu.dim))
        i = self.entry(q, self.state_of(xi, b))
        return gu.points(gu.unflat(self.enabled_inputs(i))) if i >= 0 else np.zeros((0, gu.dim))

    def advance(self, i: int, u: int, n_next: int, xi: int | None = None) -> Step:
        """After playing `u` at entry `i` and the hold count `n_next`, with the next cell `xi`
        (the measured sample: required, the model has no prediction of its own)."""
        if xi is None:
            raise ParameterError("Controller.advance", "xi", "a growth-bound controller reads the "
                                 "plant: give the measured cell")
        n, xi_next = n_next, xi
        if not self.n_min <= n <= self.n_max:
            return Step(-1, -1, False)
        q, s = divmod(self._key(i), self.n_s)
        info = self.paths[n]
        starts = info["starts"][q]
        bits = self._path_bits(i, n)
        matched = [p for j, p in enumerate(starts) if bits >> j & 1]
        done = [p for p in matched if info["final"][p]]
        if done:  # the one that visits a final state first
            return Step(i, int(min(done, key=lambda p: info["first_final"][p])), True)
        if xi_next < 0:
            return Step(-1, -1, False)
        s_next = int(self.state_of(xi_next, u))
        best = (-1, -1)
        for p in matched:
            e = self.entry(int(info["states"][p, -1]), s_next)
            if e >= 0 and (best[0] < 0 or self._rank(e) < self._rank(best[0])):
                best = (e, int(p))
        return Step(best[0], best[1], False)

    def _key(self, i: int) -> int:
        """`q * n_s + s` of winning entry `i`."""
        return int(self.entries[i])

    def _rank(self, i: int) -> int:
        """The attractor rank of winning entry `i`."""
        return int(self.rank[i])

    def _path_bits(self, i: int, n: int) -> int:
        """Bit `j`: path `paths[n]["starts"][q][j]` is matched at winning entry `i`."""
        return int(self.path_bits[i, n - self.n_min])

    def initial_entry(self, xi: int) -> int:
        """The winning entry `(q_init, (x0, a0))` of cell `xi`, or -1."""
        return self.entry(self.q_init, int(self.state_of(xi, self.a0)))

    def check_problem(self, problem) -> None:
        """Refuse `problem` unless this controller was synthesized for it (`FingerprintError`)."""
        where = self.info.get("saved_to", "controller")
        check_fingerprint(self.fingerprint.get("base"), problem, "controller", where)
        current = growth_fingerprint(problem)
        for key in ("ideal", "growth"):
            if not np.allclose(np.asarray(current[key], float), np.asarray(self.fingerprint.get(key), float),
                               rtol=1e-9, atol=1e-12):
                raise FingerprintError(f"{where}: this controller was saved for another problem: its "
                                       f"{'network kind' if key == 'ideal' else 'growth bound L(u)'} differs")

    # ---- persistence -------------------------------------------------------------------------

    def export_winning(self, path) -> Path:
        """Write the winning cells (grid integers) and their spec states to `.npz`."""
        q, s = np.divmod(self.entries, self.n_s)
        xi = s if self.ideal else s // self.grid_u.size
        names = np.array(list(self.spec.states) + ["q_init"])
        np.savez_compressed(path, x=self.grid_x.unflat(xi), spec=names[q], initial=self.initial_points(),
                            u_prev=np.zeros((0,)) if self.ideal else self.grid_u.unflat(s % self.grid_u.size))
        return Path(path)

    def save(self, directory) -> Path:
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        meta = {"format_version": FORMAT_VERSION, "model": "growth_bound", "abstraction": self.abstraction,
                "representation": self.representation, "fingerprint": self.fingerprint,
                "grid_x": grid_meta(self.grid_x), "grid_u": grid_meta(self.grid_u), "ideal": self.ideal,
                "n_min": self.n_min, "n_max": self.n_max, "kind": self.kind, "theta_s": self.theta_s,
                "a0": self.a0, "spec": automaton_meta(self.spec), "info": self.info}
        (directory / "controller.json").write_text(json.dumps(meta, indent=1, default=float))
        np.savez_compressed(directory / "controller.npz", **{k: getattr(self, k) for k in _ARRAYS})
        return directory

    @classmethod
    def load(cls, directory, problem=None) -> "GrowthController":
        """Read a controller written by `save`; with `problem`, check it was made for it."""
        directory = Path(directory)
        try:
            meta = json.loads((directory / "controller.json").read_text())
            data = np.load(directory / "controller.npz")
            arrays = {k: data[k] for k in _ARRAYS}
        except (OSError, ValueError, KeyError) as exc:
            raise NcsbddError(f"{directory}: not a saved growth-bound controller ({exc})") from None
        if meta.get("format_version") != FORMAT_VERSION:
            raise NcsbddError(f"{directory}: growth-bound controller format {meta.get('format_version')}, "
                              f"this ncsbdd reads {FORMAT_VERSION}; re-run the synthesis")
        ctrl = cls(grid_x=grid_from(meta["grid_x"]), grid_u=grid_from(meta["grid_u"]), ideal=meta["ideal"],
                   n_min=meta["n_min"], n_max=meta["n_max"], kind=meta["kind"],
                   spec=automaton_from(meta["spec"]), theta_s=meta["theta_s"], a0=meta["a0"],
                   fingerprint=meta["fingerprint"], info=dict(meta["info"], saved_to=str(directory)), **arrays)
        if problem is not None:
            ctrl.check_problem(problem)
        return ctrl


def check_held(ctrl: GrowthController, u) -> None:
    if not 0 <= int(u) < ctrl.grid_u.size:
        raise ParameterError("GrowthController", "input", f"{u} is not an input index")
