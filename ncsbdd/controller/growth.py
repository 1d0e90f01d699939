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

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import store
from ..errors import ParameterError
from ..grid import Grid
from ..growth.game import spec_paths
from ..growth.model import check_growth_fingerprint
from .base import Controller, Step, automaton_from, automaton_meta, grid_from, grid_meta

__all__ = ["GrowthController", "FORMAT_VERSION", "CONTROLLER_ARTEFACT"]

#: the format of a saved controller (`ncsbdd.store`: 4, the table packed; 3, every file's sha256; 1, a
#: problem fingerprint)
FORMAT_VERSION = store.FORMAT_VERSION
#: what a saved growth-bound controller's manifest says it holds
CONTROLLER_ARTEFACT = "growth_controller"
_ARRAYS = ("entries", "rank", "words", "path_bits")


@dataclass(kw_only=True, repr=False)
class GrowthController(Controller):
    """Winning entries `(q, s)` (flat `q * n_s + s`, sorted), their attractor rank, enabled input
    words and matched paths per hold count (`path_bits[i, N - n_min]`, bit `j`: path
    `spec_paths(...)[N]["starts"][q][j]`).

    The words hold bit `u % 64` of word `u // 64` (uint64; from `synthesize` and `load`, one
    uint8 column when there are at most 8 inputs, the same bits); `synthesize` and `load` give
    entries, ranks and paths in their narrowest integer types (`narrow_entries`, ...): a table
    of millions of entries, several times smaller."""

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
        return int(np.searchsorted(self.entries, self.n_q * self.n_s))  # sorted: q_init's run is last

    def _initial_cells(self) -> np.ndarray:
        start = self.q_init * self.n_s
        s = self.entries[np.searchsorted(self.entries, start):] - start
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
            return Step(int(i), int(min(done, key=lambda p: info["first_final"][p])), True)
        if xi_next < 0:
            return Step(-1, -1, False)
        s_next = int(self.state_of(xi_next, u))
        best, best_key, here = (-1, -1), None, self._rank(i)
        for p in matched:
            e = self.entry(int(info["states"][p, -1]), s_next)
            key = None if e < 0 else self._choice(here, self._rank(e), bool(info["marked"][p]))
            if key is not None and (best_key is None or key < best_key):
                best, best_key = (e, int(p)), key
        return Step(best[0], best[1], False)

    def _choice(self, here: int, there: int, marked: bool):
        """How good a path is whose next entry has rank `there` (from rank `here`), as a sort
        key, None where it breaks the strategy's promise (`fixpoint.rules`): Buchi moves below
        its rank or by an accepting path; persistence below its layer or by a staying path
        within it (the path names the spec's run, so a mark counts only on the path taken)."""
        if self.kind == "accept":
            return (not marked, there) if marked or there < here else None
        if self.kind == "persist":
            return (there, not marked) if there < here or (marked and there <= here) else None
        return (there,)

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
        check_growth_fingerprint(self.fingerprint, problem, "controller", self.info.get("saved_to", "controller"))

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
        """Write the controller to a folder (`ncsbdd.store`): the manifest `controller.json`
        (grids, spec, the fingerprints, each file's sha256) and `controller.npz` (the table)."""
        meta = {"abstraction": "growth_bound", "representation": self.representation,
                "fingerprint": self.fingerprint, "grid_x": grid_meta(self.grid_x), "grid_u": grid_meta(self.grid_u),
                "ideal": self.ideal, "n_min": self.n_min, "n_max": self.n_max, "kind": self.kind,
                "theta_s": self.theta_s, "a0": self.a0, "spec": automaton_meta(self.spec),
                "info": {k: v for k, v in self.info.items() if k != "saved_to"}}
        files = {"controller.npz": store.npz_fast(**_packed_table(self))}
        return store.write(directory, "controller.json", CONTROLLER_ARTEFACT, meta, files)

    @classmethod
    def load(cls, directory, problem=None) -> "GrowthController":
        """Read a controller written by `save`; with `problem`, check it was made for it.

        Raises
        ------
        StoreError
            When a file is missing, changed since it was saved, of another format version or
            malformed; the message names the file.
        FingerprintError
            With `problem`, when it was saved for another problem.
        """
        stored = store.open_artefact(directory, "controller.json", CONTROLLER_ARTEFACT, "growth-bound controller")
        f = stored.field
        grid_x, grid_u = (stored.parse(g, grid_from, f(g, dict)) for g in ("grid_x", "grid_u"))
        ideal, n_min = f("ideal", bool), f("n_min", int, lo=1)
        n_max = f("n_max", int, lo=n_min)
        spec = stored.parse("spec", automaton_from, f("spec", dict))
        n_s = grid_x.size if ideal else grid_x.size * grid_u.size
        arrays = _unpacked_table(stored, (len(spec.states) + 1) * n_s, grid_u.size, n_max - n_min + 1)
        saved_for = f("fingerprint", dict)
        if problem is not None:  # before the spec's paths of up to N_max blocks are enumerated for it
            check_growth_fingerprint(saved_for, problem, "controller", str(directory))
        return stored.parse("the controller", lambda: cls(
            grid_x=grid_x, grid_u=grid_u, ideal=ideal, n_min=n_min, n_max=n_max,
            kind=f("kind", str, choices=("safety", "final", "accept", "persist")), spec=spec,
            theta_s=f("theta_s", float, lo=0), a0=f("a0", int, lo=0, hi=grid_u.size - 1),
            fingerprint=saved_for, info=dict(f("info", dict), saved_to=str(directory)), **arrays))


def narrow_rank(rank: np.ndarray) -> np.ndarray:
    """`rank` in the narrowest signed type that holds it (the table's ranks, a byte each on a
    safety game)."""
    rank = np.asarray(rank)
    top, low = int(rank.max(initial=0)), int(rank.min(initial=0))
    t = next(t for t in (np.int8, np.int16, np.int32, np.int64) if np.iinfo(t).min <= low and top <= np.iinfo(t).max)
    return rank.astype(t, copy=False)


def narrow_entries(entries: np.ndarray, size: int) -> np.ndarray:
    """Sorted entry keys in `[0, size)` as int32 when they fit (int64 otherwise)."""
    return np.asarray(entries).astype(np.int32 if size <= np.iinfo(np.int32).max else np.int64, copy=False)


def narrow_words(words: np.ndarray, n_u: int) -> np.ndarray:
    """Input words `(K, W)`: one uint8 column when `n_u <= 8` (bit `u` of it, as of the
    uint64 word), else uint64."""
    words = np.asarray(words)
    if n_u <= 8:
        return np.ascontiguousarray(words[:, :1]).astype(np.uint8)
    return words.astype(np.uint64, copy=False)


def path_dtype(paths: int) -> np.dtype:
    """The unsigned type of `path_bits` for at most `paths` paths per entry state (1..64)."""
    return np.dtype(next(t for t, bits in ((np.uint8, 8), (np.uint16, 16), (np.uint32, 32), (np.uint64, 64))
                         if paths <= bits))


def _packed_table(ctrl: GrowthController) -> dict:
    """The table as `controller.npz` holds it (format 4): `winning`, a bit per entry `(q, s)`
    (little-endian bit order); per winning entry in key order its `rank` (the narrowest signed
    type), the bytes of its input words that inputs use (`words`, (K, ceil(n_u / 8)) uint8) and
    of its matched paths (`path_bits`, (K, holds, B) uint8, `B` bytes hold the largest)."""
    size = (ctrl.n_q + 1) * ctrl.n_s
    mask = np.zeros(size, dtype=bool)
    mask[ctrl.entries] = True
    rank = np.asarray(ctrl.rank)
    top = int(rank.max(initial=0))
    narrow = next(t for t in (np.int8, np.int16, np.int32, np.int64) if top <= np.iinfo(t).max)
    k = len(ctrl.entries)
    words = _little(ctrl.words).view(np.uint8).reshape(k, -1)  # little-endian bytes of the words
    paths = _little(ctrl.path_bits)
    width = max(1, (int(paths.max(initial=0)).bit_length() + 7) // 8)
    paths = paths.view(np.uint8).reshape(k, paths.shape[1], -1)
    return {"winning": np.packbits(mask, bitorder="little"), "rank": rank.astype(narrow),
            "words": np.ascontiguousarray(words[:, :(ctrl.grid_u.size + 7) // 8]),
            "path_bits": np.ascontiguousarray(paths[:, :, :width])}


def _little(a: np.ndarray) -> np.ndarray:
    """`a` contiguous and little-endian (its bytes, lowest first)."""
    a = np.ascontiguousarray(a)
    return a.astype(a.dtype.newbyteorder("<"), copy=False)


def _unpacked_table(stored, size: int, n_u: int, holds: int) -> dict:
    """`_packed_table` read back and checked: the four arrays of `GrowthController`, as narrow
    as `synthesize` makes them (`narrow_entries`, `narrow_rank`, `narrow_words`, `path_dtype`)."""
    file, a = "controller.npz", store.ArraySpec
    got = stored.arrays(file, {"winning": a("u", ((size + 7) // 8,)), "rank": a("i", (None,), lo=0),
                               "words": a("u", (None, (n_u + 7) // 8)), "path_bits": a("u", (None, holds, None))})
    for name in ("winning", "words", "path_bits"):
        stored.require(got[name].dtype == np.uint8, f"{name!r} has dtype {got[name].dtype}, expected uint8", file)
    bits = np.unpackbits(got["winning"], bitorder="little")
    stored.require(not bits[size:].any(), "'winning' sets a bit past the last entry", file)
    entries = np.flatnonzero(bits[:size])
    k = entries.size
    for name in ("rank", "words", "path_bits"):
        stored.require(got[name].shape[0] == k, f"{name!r} has {got[name].shape[0]} rows, 'winning' {k} entries", file)
    stored.require(1 <= got["path_bits"].shape[2] <= 8, "'path_bits' rows are not 1 to 8 bytes wide", file)

    def wide(b: np.ndarray, shape: tuple) -> np.ndarray:  # little-endian bytes -> uint64
        out = np.zeros(shape + (8,), dtype=np.uint8)
        out[..., :b.shape[-1]] = b
        return out.view("<u8").reshape(shape).astype(np.uint64, copy=False)

    words = got["words"]
    if n_u > 8:
        padded = np.zeros((k, (n_u + 63) // 64 * 8), dtype=np.uint8)
        padded[:, :words.shape[1]] = words
        words = padded.view("<u8").astype(np.uint64, copy=False)
    bits = wide(got["path_bits"], (k, holds))
    return {"entries": narrow_entries(entries, size), "rank": narrow_rank(got["rank"]), "words": words,
            "path_bits": bits.astype(path_dtype(max(1, int(bits.max(initial=0)).bit_length())))}


def check_held(ctrl: GrowthController, u) -> None:
    if not 0 <= int(u) < ctrl.grid_u.size:
        raise ParameterError("GrowthController", "input", f"{u} is not an input index")
