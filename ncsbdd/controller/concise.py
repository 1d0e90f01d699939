"""`Controller`: the maximal robust controller C* over its winning product states.

One interface, two representations of the enabled inputs: `TableController` (a boolean table,
winning entries x inputs) and `BddController` (the BDD the BDD solver computed, queried one
entry at a time; a table is built only on export). Both keep the winning entries as sorted
keys with their attractor rank, and what the next symbolic state needs: `G(s)` for hold counts
`N' >= 2`, and for `N' = 1` the rows `F(x_N, .)` of the tube ends (DESIGN.md Sec. 4).
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import store
from ..bdd import Manager
from ..entries import decode_entry, encode_entry, find_sorted
from ..errors import ParameterError
from ..fingerprint import check_fingerprint
from ..grid import Grid
from .base import Controller, Step, automaton_from, automaton_meta, grid_from, grid_meta

__all__ = ["ConciseController", "TableController", "BddController", "ChoiceController", "CONTROLLER_FORMAT_VERSION"]

#: a BDD controller exports its table through one int64 index per (entry, input) up to this
_INDEX_LIMIT = 2 ** 63 - 1

#: the format of a saved controller (`ncsbdd.store`: 3, every file's sha256; 2, a problem fingerprint)
CONTROLLER_FORMAT_VERSION = store.FORMAT_VERSION
#: what a saved concise controller's manifest says it holds
CONTROLLER_ARTEFACT = "concise_controller"


#: arrays every controller saves, by name
_ARRAYS = ("path_states", "path_length", "post", "key", "rank", "xi_next", "one_row", "one_rows",
           "initial_entries")


@dataclass(kw_only=True, repr=False)
class ConciseController(Controller):
    """The maximal controller of the concise model: every admissible input at each winning
    product state.

    A product state is `(xi, a, b, N, p)`: first sample `xi`, inputs `a = u^-`, `b = u^+`,
    hold count `N` (grid indices) and spec path `p`. For `final` and `accept` games an input
    is enabled only when it brings every successor strictly closer (in attractor rank) to a
    final or accepting state; at rank 0 it must keep every successor winning.

    Deterministic choice (`choose`): among the enabled inputs, the one nearest the input
    now held (`b`, infinity norm on grid integers), ties to the smallest flat index.

    `ConciseController.load(path)` reads any representation.
    """

    grid_x: Grid
    grid_u: Grid
    n_min: int
    n_max: int
    kind: str
    spec_name: str
    spec_states: tuple[str, ...]
    path_states: np.ndarray  # (P, n_max) automaton state indices, -1 padded
    path_length: np.ndarray  # (P,)
    post: np.ndarray  # (E, 2)
    key: np.ndarray  # (W,) sorted keys of winning entries, over (n, xi, a, b, p)
    rank: np.ndarray  # (W,)
    xi_next: np.ndarray  # (W,) G(s): first sample of the successors with N' >= 2
    one_row: np.ndarray  # (W,) row of one_rows for the successor with N' = 1 (empty if N_min > 1)
    one_rows: np.ndarray  # (R, n_u) F(x_N, u) of the tube ends x_N
    initial_entries: np.ndarray  # indices into key of winning initial entries
    a0: int
    theta_s: float
    backend: str
    fingerprint: dict
    bdd_nodes: int | None = None
    info: dict = field(default_factory=dict)
    spec: object = None  # the Automaton enforced (labels included), saved with the controller

    abstraction = "delta_gas"
    representation = ""

    # ---- the representation's part -----------------------------------------------------------

    def enabled_inputs(self, i: int) -> np.ndarray:
        """Flat indices of the inputs enabled at winning entry `i`, ascending."""
        raise NotImplementedError

    @property
    def enabled_table(self) -> np.ndarray:
        """`(W, n_u)` booleans: input `u` is enabled at winning entry `i`."""
        raise NotImplementedError

    def _save_enabled(self) -> dict:
        """The representation's files by name (`ncsbdd.store.write`: archive bytes or JSON dicts)."""
        raise NotImplementedError

    # ---- decoding --------------------------------------------------------------------------

    @property
    def n_paths(self) -> int:
        return int(self.path_length.size)

    def encode(self, n, xi, a, b, p) -> np.ndarray:
        return encode_entry(n, xi, a, b, p, self.grid_x.size, self.grid_u.size, self.n_paths)

    def decode(self, key: np.ndarray):
        """`(n, xi, a, b, p)` of keys."""
        return decode_entry(key, self.grid_x.size, self.grid_u.size, self.n_paths)

    def lookup(self, keys: np.ndarray) -> np.ndarray:
        """Winning-entry index of each key, -1 where it is not winning."""
        return find_sorted(self.key, keys)

    def path_name(self, p: int) -> str:
        return ",".join(self.spec_states[q] for q in self.path_states[p, : self.path_length[p]])

    def path_index(self, spec_path) -> int:
        """Index of a path given as an index, `"q0,q1"` or a sequence of state names."""
        if isinstance(spec_path, (int, np.integer)):
            return int(spec_path)
        names = spec_path.split(",") if isinstance(spec_path, str) else list(spec_path)
        names = [s.strip() for s in names]
        try:
            qs = [self.spec_states.index(s) for s in names]
        except ValueError:
            raise ParameterError("Controller", "spec_path", f"unknown spec state in {spec_path!r}") from None
        hits = np.flatnonzero((self.path_length == len(qs)) &
                              np.all(self.path_states[:, : len(qs)] == qs, axis=1))
        if not hits.size:
            raise ParameterError("Controller", "spec_path", f"{spec_path!r} is not a path of the spec")
        return int(hits[0])

    @property
    def _per_hold_count(self) -> int:
        """Keys per hold count: `N` is a key's leading field (`encode_entry`)."""
        return self.grid_x.size * self.grid_u.size ** 2 * self.n_paths

    @property
    def in_range(self) -> np.ndarray:
        return self.holds.contains(self.key // self._per_hold_count)

    @property
    def winning(self) -> int:
        """Winning product states with `N` in `[N_min..N_max]`: the sorted keys between two
        bounds (no key decoded: 31.7 M keys of loop b at mu_u 0.05 took 2.4 GB that way)."""
        stride = self._per_hold_count
        lo, hi = np.searchsorted(self.key, [self.holds.lo * stride, (self.holds.hi + 1) * stride])
        return int(hi - lo)

    @property
    def initial_winning(self) -> int:
        """Winning initial grid points `x0`."""
        xi = self.decode(self.key[self.initial_entries])[1]
        return int(np.count_nonzero(np.bincount(xi, minlength=1)))  # distinct points, no sort (nor numpy.ma)

    def initial_points(self) -> np.ndarray:
        """Grid integers `k` (K, n) of the winning `x0`."""
        xi = np.unique(self.decode(self.key[self.initial_entries])[1])
        return self.grid_x.unflat(xi)

    def check_problem(self, problem) -> None:
        """Refuse `problem` unless this controller was synthesized for it (`FingerprintError`)."""
        check_fingerprint(self.fingerprint, problem, "controller", self.info.get("saved_to", "controller"))

    # ---- queries ---------------------------------------------------------------------------

    def entry(self, xi: int, a: int, b: int, n: int, p: int) -> int:
        """Index of a winning entry from grid indices, -1 if not winning."""
        return int(self.lookup(self.encode(n, xi, a, b, p)))

    def inputs(self, xi, u_prev=None, u_next=None, n: int | None = None, spec_path=None) -> np.ndarray:
        """Admissible inputs (real units, shape (k, m)) at a product state given in real units:
        the block's first sample `xi`, `u^-` and `u^+` (quantized here), its hold count `n` and
        spec path (an index, `"q3,q4"` or a sequence of state names); all required here."""
        missing = [name for name, v in (("u_prev", u_prev), ("u_next", u_next), ("n", n), ("spec_path", spec_path))
                   if v is None]
        if missing:
            raise ParameterError("Controller.inputs", missing[0], "a concise controller's entry is "
                                 "(xi, u_prev, u_next, n, spec_path): give all five")
        i = self.entry(self._locate(self.grid_x, xi, "xi"), self._locate(self.grid_u, u_prev, "u_prev"),
                       self._locate(self.grid_u, u_next, "u_next"), n, self.path_index(spec_path))
        if i < 0:
            return np.zeros((0, self.grid_u.dim))
        return self.grid_u.points(self.grid_u.unflat(self.enabled_inputs(i)))

    def held_input(self, i: int) -> int:
        """`b = u^+` of entry `i`: the input held when the block's successor begins."""
        return int(self.decode(self.key[i])[3])

    def next_sample(self, i: int, u: int, n_next: int) -> int:
        """First sample of the successor of winning entry `i` under `u` with hold count `n_next`:
        `G(s)` for `n_next >= 2`, `F(x_N, u)` for `n_next = 1` (flat index, -1 outside X)."""
        if n_next == 1:
            return int(self.one_rows[self.one_row[i], u])
        return int(self.xi_next[i])

    def next_entry(self, i: int, u: int, n_next: int, xi: int | None = None) -> int:
        """Winning entry after playing `u` at entry `i` and observing hold count `n_next`.

        The next symbolic state is `(xi', b, u, n_next)` with `xi' = next_sample(i, u, n_next)`,
        or `(xi, b, u, n_next)` when a measured first sample `xi` (flat grid index; -1
        outside) is given; the spec path is the `p'` in `Post(p)` of length `n_next` that keeps
        the pair winning with the least attractor rank (the one an enabled input of a `final`
        or `accept` game brought closer), ties to the smallest index. -1 if there is none.
        """
        _, _, _, b, p = self.decode(self.key[i])
        cand = self.post[self.post[:, 0] == p, 1]
        cand = cand[self.path_length[cand] == n_next]
        if xi is None:
            if n_next not in self.holds:
                return -1
            xi = self.next_sample(i, u, n_next)
        if xi < 0:
            return -1
        hits = self.lookup(self.encode(n_next, xi, b, u, cand))
        return self._least_rank(hits[hits >= 0])

    def advance(self, i: int, u: int, n_next: int, xi: int | None = None) -> Step:
        """`next_entry` as a `Step`: the next entry, its spec path, and whether that path visits
        a final state of a `final` game (the run may end there)."""
        e = self.next_entry(i, u, n_next, xi)
        if e < 0:
            return Step(-1, -1, False)
        p = int(self.decode(self.key[e])[4])
        final = self.kind == "final" and any(self.spec_states[q] in self.spec.final
                                             for q in self.path_states[p, : self.path_length[p]])
        return Step(e, p, final)

    def _least_rank(self, entries: np.ndarray) -> int:
        if not entries.size:
            return -1
        return int(entries[np.lexsort((entries, self.rank[entries]))[0]])

    def initial_entry(self, x0_index: int) -> int:
        """The winning initial entry `(x0, a0, a0, 1, (q0))` of least rank, or -1."""
        xi = self.decode(self.key[self.initial_entries])[1]
        return self._least_rank(self.initial_entries[xi == x0_index])

    # ---- persistence -----------------------------------------------------------------------

    def export_winning(self, path: str | Path) -> Path:
        """Write the winning product states (`N` in range) and initial points to `.npz`."""
        path = Path(path)
        sel = self.in_range
        n, xi, a, b, p = self.decode(self.key[sel])
        names = np.array([self.path_name(q) for q in range(self.n_paths)], dtype=str)
        np.savez_compressed(path, x=self.grid_x.unflat(xi), u_prev=self.grid_u.unflat(a),
                            u_next=self.grid_u.unflat(b), n=n,
                            spec=names[p] if p.size else np.zeros(0, dtype=str),
                            initial=self.initial_points())
        return path

    def save(self, directory: str | Path) -> Path:
        """Write the controller to a folder (`ncsbdd.store`): the manifest `controller.json`
        (grids, spec, the problem's fingerprint, each file's sha256), `controller.npz` and the
        enabled inputs (`enabled.npz`, `enabled_bdd.npz` and `enabled_bdd.json`, or `choice.npz`)."""
        meta = {"abstraction": "delta_gas", "representation": self.representation,
                "fingerprint": self.fingerprint, "grid_x": grid_meta(self.grid_x),
                "grid_u": grid_meta(self.grid_u), "n_min": self.n_min, "n_max": self.n_max,
                "kind": self.kind, "spec_name": self.spec_name, "spec_states": list(self.spec_states),
                "a0": self.a0, "theta_s": self.theta_s, "backend": self.backend,
                "bdd_nodes": self.bdd_nodes, "info": {k: v for k, v in self.info.items() if k != "saved_to"},
                "spec": None if self.spec is None else automaton_meta(self.spec)}
        arrays = {k: getattr(self, k) for k in _ARRAYS}
        if arrays["key"].dtype == object:  # keys past int64 (on-the-fly, paper grids): decimal text
            arrays["key"] = arrays["key"].astype(str)
        files = {"controller.npz": store.npz_bytes(**arrays), **self._save_enabled()}
        return store.write(directory, "controller.json", CONTROLLER_ARTEFACT, meta, files)

    @classmethod
    def load(cls, directory: str | Path, problem=None) -> "ConciseController":
        """Read a controller written by `save`; with `problem`, check it was made for it.

        Raises
        ------
        StoreError
            When a file is missing, changed since it was saved, of another format version
            (older ones are refused: re-run) or malformed; the message names the file.
        FingerprintError
            With `problem`, when it was saved for another problem: the message names the field
            that differs.
        """
        stored = store.open_artefact(directory, "controller.json", CONTROLLER_ARTEFACT, "controller")
        f = stored.field
        readers = {c.representation: c for c in (TableController, BddController, ChoiceController)}
        kind = readers[f("representation", str, choices=tuple(readers))]
        grid_x, grid_u = (stored.parse(g, grid_from, f(g, dict)) for g in ("grid_x", "grid_u"))
        n_min = f("n_min", int, lo=1)
        n_max = f("n_max", int, lo=n_min)
        spec_states = tuple(f("spec_states", list))
        stored.require(all(isinstance(s, str) for s in spec_states), "'spec_states' are not names")
        spec = f("spec", (dict, type(None)))
        common = dict(grid_x=grid_x, grid_u=grid_u, n_min=n_min, n_max=n_max,
                      kind=f("kind", str, choices=("safety", "final", "accept", "persist")),
                      spec_name=f("spec_name", str),
                      spec_states=spec_states, a0=f("a0", int, lo=0, hi=grid_u.size - 1),
                      theta_s=f("theta_s", float, lo=0), backend=f("backend", str),
                      fingerprint=f("fingerprint", dict), bdd_nodes=f("bdd_nodes", (int, type(None)), lo=0),
                      info=dict(f("info", dict), saved_to=str(directory)),
                      spec=None if spec is None else stored.parse("spec", automaton_from, spec),
                      **_read_arrays(stored, grid_x.size, grid_u.size, n_min, n_max, len(spec_states)))
        ctrl = kind._load_enabled(stored, common)
        if problem is not None:
            ctrl.check_problem(problem)
        return ctrl


def _read_arrays(stored, n_x: int, n_u: int, n_min: int, n_max: int, n_q: int) -> dict:
    """The arrays of `controller.npz`, refused unless of the dtypes, shapes and ranges the
    queries index with (keys sorted, every index inside what it indexes)."""
    file, spec = "controller.npz", store.ArraySpec
    a = stored.arrays(file, {"path_states": spec("i", (None, n_max), lo=-1, hi=n_q - 1),
                             "path_length": spec("i", (None,), lo=1, hi=n_max), "post": spec("i", (None, 2), lo=0),
                             "key": spec("iU", (None,)), "rank": spec("i", (None,), lo=0),
                             "xi_next": spec("i", (None,), lo=-1, hi=n_x - 1), "one_row": spec("i", (None,), lo=0),
                             "one_rows": spec("i", (None, n_u), lo=-1, hi=n_x - 1),
                             "initial_entries": spec("i", (None,), lo=0)})
    n_paths, w = a["path_states"].shape[0], a["key"].size
    stored.require(a["path_length"].size == n_paths, "'path_length' and 'path_states' differ in length", file)
    stored.require(a["post"].size == 0 or a["post"].max() < n_paths, "'post' names a path that is not saved", file)
    if a["key"].dtype.kind == "U":  # decimal text of keys past int64
        stored.require(all(k.isdigit() and len(k) < 400 for k in a["key"].tolist()), "'key' is not decimal text", file)
        a["key"] = np.array([int(k) for k in a["key"].tolist()], dtype=object)
    limit = (n_max + 1) * n_x * n_u * n_u * n_paths  # encode_entry's keys lie below
    stored.require(w == 0 or (a["key"].min() >= 0 and a["key"].max() < limit),
                   "'key' holds keys outside the entries", file)
    stored.sorted_unique(file, "key", a["key"])
    for name in ("rank", "xi_next"):
        stored.require(a[name].size == w, f"{name!r} has {a[name].size} entries, 'key' {w}", file)
    stored.require(a["one_row"].size == w or a["one_row"].size == 0 == a["one_rows"].shape[0],
                   f"'one_row' has {a['one_row'].size} entries, 'key' {w}", file)
    stored.require(a["one_row"].size == 0 or a["one_row"].max() < a["one_rows"].shape[0],
                   "'one_row' names a row of 'one_rows' that is not saved", file)
    stored.require(a["initial_entries"].size == 0 or a["initial_entries"].max() < w,
                   "'initial_entries' names an entry that is not saved", file)
    return a


@dataclass(kw_only=True, repr=False)
class TableController(ConciseController):
    """Enabled inputs as a `(W, n_u)` boolean table."""

    table: np.ndarray
    representation = "table"

    def enabled_inputs(self, i: int) -> np.ndarray:
        return np.flatnonzero(self.table[i])

    @property
    def enabled_table(self) -> np.ndarray:
        return self.table

    def _save_enabled(self) -> dict:
        return {"enabled.npz": store.npz_bytes(bits=np.packbits(self.table, axis=1))}

    @classmethod
    def _load_enabled(cls, stored, common: dict) -> "TableController":
        n_u, w = common["grid_u"].size, common["key"].size
        bits = stored.arrays("enabled.npz", {"bits": store.ArraySpec("u", (w, (n_u + 7) // 8))})["bits"]
        stored.require(bits.dtype == np.uint8, f"array 'bits' has dtype {bits.dtype}, expected uint8", "enabled.npz")
        return cls(table=np.unpackbits(bits, axis=1, count=n_u).astype(bool), **common)


@dataclass(kw_only=True, repr=False)
class BddController(ConciseController):
    """Enabled inputs as a BDD over the entry vectors `(x per dim, a, b, N, p)` and the input.

    `enabled_inputs` restricts the BDD to one entry's cube; nothing of size (W, n_u) is built
    but by `enabled_table` (export, tests).
    """

    manager: object
    enabled_bdd: object
    entry_vectors: tuple
    input_vector: object
    representation = "bdd"

    def _cube(self, i: int):
        n, xi, a, b, p = (int(v) for v in self.decode(self.key[i]))
        mgr, gx = self.manager, self.grid_x
        values = [*(gx.unflat(np.array([xi]))[0] - gx.k_lo), a, b, n, p]
        cube = mgr.true
        for vec, value in zip(self.entry_vectors, values):
            cube &= mgr.equal_const(vec, int(value))
        return cube

    def enabled_inputs(self, i: int) -> np.ndarray:
        mgr = self.manager
        inputs = mgr.exist(self.entry_vectors, self.enabled_bdd & self._cube(i))
        rows = mgr.to_tuples(inputs & mgr.valid(self.input_vector), (self.input_vector,))
        return rows[:, 0]

    @property
    def enabled_table(self) -> np.ndarray:
        gx, mgr, n_u = self.grid_x, self.manager, self.grid_u.size
        *x, a, b, n, p = self.entry_vectors
        radices = [v.size for v in (n, *x, a, b, p, self.input_vector)]
        if radices[1:] == [*gx.shape, n_u, n_u, self.n_paths, n_u] and math.prod(radices) <= _INDEX_LIMIT:
            # (N, x, a, b, p, u) read as one mixed-radix number is the entry's key * n_u + u:
            # one int64 per pair, not a row of seven
            keys, u = np.divmod(mgr.to_indices(self.enabled_bdd, (n, *x, a, b, p, self.input_vector)), n_u)
        else:
            rows = mgr.to_tuples(self.enabled_bdd, (*self.entry_vectors, self.input_vector))
            d = gx.dim
            keys = self.encode(rows[:, d + 2], gx.flat(rows[:, :d] + gx.k_lo), rows[:, d], rows[:, d + 1],
                               rows[:, d + 3])
            u = rows[:, -1]
        table = np.zeros((self.key.size, n_u), dtype=bool)
        hit = self.lookup(keys)
        table[hit[hit >= 0], u[hit >= 0]] = True
        return table

    def _save_enabled(self) -> dict:
        buf = io.BytesIO()
        self.manager.dump(buf, {"enabled": self.enabled_bdd})
        names = {"entry_vectors": [v.name for v in self.entry_vectors], "input_vector": self.input_vector.name}
        return {"enabled_bdd.npz": buf.getvalue(), "enabled_bdd.json": names}

    @classmethod
    def _load_enabled(cls, stored, common: dict) -> "BddController":
        file = "enabled_bdd.json"
        names = stored.json(file)
        entry = stored.field("entry_vectors", list, within=names, file=file)
        stored.field("input_vector", str, within=names, file=file)
        gx, n_u = common["grid_x"], common["grid_u"].size
        stored.require(len(entry) == gx.dim + 4 and all(isinstance(s, str) for s in entry),
                       f"expected {gx.dim + 4} vector names (x per dimension, a, b, N, p)", file)
        mgr, roots = stored.parse("the BDD dump", Manager.from_file, io.BytesIO(stored.bytes("enabled_bdd.npz")),
                                  file="enabled_bdd.npz")
        stored.require(set(roots) == {"enabled"}, f"holds the BDDs {sorted(roots)}, expected ['enabled']",
                       "enabled_bdd.npz")
        have = {v.name: v for v in mgr.vectors}
        stored.require(all(s in have for s in (*entry, names["input_vector"])),
                       "names a vector the BDD dump does not declare", file)
        vecs = [have[s] for s in entry]
        sizes = [v.size for v in vecs]
        n_paths = common["path_states"].shape[0]
        least = [*gx.shape, n_u, n_u, common["n_max"] + 1, n_paths]
        stored.require(sizes[:gx.dim + 2] == least[:gx.dim + 2] and sizes[-2] >= least[-2] and sizes[-1] >= least[-1]
                       and have[names["input_vector"]].size == n_u,
                       f"vector sizes {sizes} do not fit the grids (x, a, b: {least[:gx.dim + 2]})", file)
        return cls(manager=mgr, enabled_bdd=roots["enabled"], entry_vectors=tuple(vecs),
                   input_vector=have[names["input_vector"]], **common)


@dataclass(kw_only=True, repr=False)
class ChoiceController(ConciseController):
    """One input per winning entry: the strategy an on-the-fly search found (`synthesize(...,
    lazy=True)`), on the states it explored. `one_next` is the first sample of the successor
    with `N' = 1` under that input."""

    choice: np.ndarray  # (W,) flat input index, -1 where the run ends (a final state)
    one_next: np.ndarray  # (W,) F(x_N, choice)
    representation = "choice"

    def enabled_inputs(self, i: int) -> np.ndarray:
        return self.choice[i: i + 1][self.choice[i: i + 1] >= 0]

    @property
    def enabled_table(self) -> np.ndarray:
        table = np.zeros((self.key.size, self.grid_u.size), dtype=bool)
        played = self.choice >= 0
        table[np.flatnonzero(played), self.choice[played]] = True
        return table

    def next_sample(self, i: int, u: int, n_next: int) -> int:
        if n_next == 1:  # known for the input played only
            return int(self.one_next[i]) if u == self.choice[i] else -1
        return int(self.xi_next[i])

    def _save_enabled(self) -> dict:
        return {"choice.npz": store.npz_bytes(choice=self.choice, one_next=self.one_next)}

    @classmethod
    def _load_enabled(cls, stored, common: dict) -> "ChoiceController":
        w, n_x, n_u = common["key"].size, common["grid_x"].size, common["grid_u"].size
        data = stored.arrays("choice.npz", {"choice": store.ArraySpec("i", (w,), lo=-1, hi=n_u - 1),
                                            "one_next": store.ArraySpec("i", (w,), lo=-1, hi=n_x - 1)})
        return cls(choice=data["choice"], one_next=data["one_next"], **common)
