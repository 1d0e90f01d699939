"""`Controller`: the maximal robust controller C* as a table over its winning product states."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import NcsbddError, ParameterError
from .grid import Box, Grid

__all__ = ["Controller", "CONTROLLER_FORMAT_VERSION"]

CONTROLLER_FORMAT_VERSION = 1


def encode_entry(n, xi, a, b, p, n_x: int, n_u: int, n_paths: int) -> np.ndarray:
    """The key of product entries `(s, p)`, `s = (xi, a, b, N)`: sorted keys are the entry order."""
    return (((np.asarray(n, np.int64) * n_x + xi) * n_u + a) * n_u + b) * n_paths + p


def decode_entry(key, n_x: int, n_u: int, n_paths: int):
    """`(n, xi, a, b, p)` of keys made by `encode_entry`."""
    key, p = np.divmod(np.asarray(key, np.int64), n_paths)
    key, b = np.divmod(key, n_u)
    key, a = np.divmod(key, n_u)
    n, xi = np.divmod(key, n_x)
    return n, xi, a, b, p


def find_sorted(sorted_keys: np.ndarray, keys) -> np.ndarray:
    """Index of each key in the sorted array `sorted_keys`, -1 where it is absent."""
    if not sorted_keys.size:
        return np.full(np.shape(keys), -1, dtype=np.int64)
    pos = np.minimum(np.searchsorted(sorted_keys, keys), sorted_keys.size - 1)
    return np.where(sorted_keys[pos] == keys, pos, -1)


def _grid_meta(grid: Grid) -> dict:
    return {"lo": grid.box.lo.tolist(), "hi": grid.box.hi.tolist(), "closed": grid.box.closed.tolist(),
            "mu": grid.mu.tolist()}


def _grid_from(meta: dict) -> Grid:
    return Grid(Box(meta["lo"], meta["hi"], meta["closed"]), meta["mu"])


def _automaton_meta(spec) -> dict:
    def label(lab):
        if hasattr(lab, "point"):
            return {"point": list(lab.point)}
        return {"lo": list(lab.lo), "hi": list(lab.hi), "avoid": [[list(lo), list(hi)] for lo, hi in lab.avoid]}

    return {"name": spec.name, "coords": list(spec.coords), "states": list(spec.states),
            "labels": [label(lab) for lab in spec.labels], "init": sorted(spec.init),
            "edges": [list(e) for e in spec.edges], "final": sorted(spec.final), "accept": sorted(spec.accept)}


def _automaton_from(meta: dict):
    from .spec import Automaton, BoxLabel, PointLabel

    def label(d):
        if "point" in d:
            return PointLabel(tuple(d["point"]))
        return BoxLabel(tuple(d["lo"]), tuple(d["hi"]), tuple((tuple(lo), tuple(hi)) for lo, hi in d["avoid"]))

    return Automaton(meta["name"], tuple(meta["coords"]), tuple(meta["states"]),
                     tuple(label(d) for d in meta["labels"]), frozenset(meta["init"]),
                     tuple(tuple(e) for e in meta["edges"]), frozenset(meta["final"]), frozenset(meta["accept"]))


@dataclass
class Controller:
    """The maximal controller: every admissible input at each winning product state.

    A product state is `(xi, a, b, N, p)`: first sample `xi`, inputs `a = u^-`, `b = u^+`,
    hold count `N` (grid indices) and spec path `p`. `enabled[i, u]` says whether input `u`
    is admissible at winning entry `i`. For `final` and `accept` games an input is enabled
    only when it brings every successor strictly closer (in attractor rank) to a final or
    accepting state; at rank 0 it must keep every successor winning.

    Deterministic choice (`choose`): among the enabled inputs, the one nearest the input
    now held (`b`, infinity norm on grid integers), ties to the smallest flat index.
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
    enabled_table: np.ndarray  # (W, n_u) bool
    rank: np.ndarray  # (W,)
    xi_next: np.ndarray  # (W,) successor first sample G(s)
    initial_entries: np.ndarray  # indices into key of winning initial entries
    a0: int
    theta_s: float
    backend: str
    bdd_nodes: int | None = None
    info: dict = field(default_factory=dict)
    spec: object = None  # the Automaton enforced (labels included), saved with the controller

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
    def in_range(self) -> np.ndarray:
        n = self.decode(self.key)[0]
        return (n >= self.n_min) & (n <= self.n_max)

    @property
    def winning(self) -> int:
        """Winning product states with `N` in `[N_min..N_max]`."""
        return int(self.in_range.sum())

    @property
    def initial_winning(self) -> int:
        """Winning initial grid points `x0`."""
        return int(np.unique(self.decode(self.key[self.initial_entries])[1]).size)

    def initial_points(self) -> np.ndarray:
        """Grid integers `k` (K, n) of the winning `x0`."""
        xi = np.unique(self.decode(self.key[self.initial_entries])[1])
        return self.grid_x.unflat(xi)

    # ---- queries ---------------------------------------------------------------------------

    def entry(self, xi: int, a: int, b: int, n: int, p: int) -> int:
        """Index of a winning entry from grid indices, -1 if not winning."""
        return int(self.lookup(self.encode(n, xi, a, b, p)))

    def inputs(self, xi, u_prev, u_next, n: int, spec_path) -> np.ndarray:
        """Admissible inputs (real units, shape (k, m)) at a product state given in real units.

        Parameters
        ----------
        xi : sequence of float
            The block's first sample (quantized here).
        u_prev, u_next : sequence of float
            `u^-` and `u^+` (quantized to the input grid).
        n : int
            Hold count of the block.
        spec_path : int, str or sequence of str
            The spec path, e.g. `"q3,q4"`.
        """
        i = self.entry(*self._indices(xi, u_prev, u_next), n, self.path_index(spec_path))
        if i < 0:
            return np.zeros((0, self.grid_u.dim))
        return self.grid_u.points(self.grid_u.unflat(np.flatnonzero(self.enabled_table[i])))

    def _indices(self, xi, u_prev, u_next) -> tuple[int, int, int]:
        out = []
        for grid, value, name in ((self.grid_x, xi, "xi"), (self.grid_u, u_prev, "u_prev"),
                                  (self.grid_u, u_next, "u_next")):
            value = np.asarray(value, dtype=float).reshape(1, -1)
            if value.shape[1] != grid.dim:
                raise ParameterError("Controller", name, f"expected {grid.dim} values, got {value.shape[1]}")
            out.append(int(grid.locate(value)[0]))
        return tuple(out)

    def choose(self, i: int) -> int:
        """The deterministic choice at winning entry `i`: flat input index, or -1 if none."""
        options = np.flatnonzero(self.enabled_table[i])
        if not options.size:
            return -1
        b = self.decode(self.key[i])[3]
        gu = self.grid_u
        dist = np.abs(gu.unflat(options) - gu.unflat(np.array([b]))).max(axis=1)
        return int(options[np.argmin(dist)])

    def next_entry(self, i: int, u: int, n_next: int, xi: int | None = None) -> int:
        """Winning entry after playing `u` at entry `i` and observing hold count `n_next`.

        The next symbolic state is `(G(s), b, u, n_next)`, or `(xi, b, u, n_next)` when a
        measured first sample `xi` (flat grid index; -1 outside) is given; the spec path is the `p'` in
        `Post(p)` of length `n_next` that keeps the pair winning with the least attractor rank
        (the one an enabled input of a `final` or `accept` game brought closer), ties to the
        smallest index. -1 if there is none.
        """
        _, _, _, b, p = self.decode(self.key[i])
        cand = self.post[self.post[:, 0] == p, 1]
        cand = cand[self.path_length[cand] == n_next]
        xi = self.xi_next[i] if xi is None else xi
        if xi < 0:
            return -1
        hits = self.lookup(self.encode(n_next, xi, b, u, cand))
        return self._least_rank(hits[hits >= 0])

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
        """Write the controller to a folder (`controller.json`, `controller.npz`)."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        meta = {"format_version": CONTROLLER_FORMAT_VERSION, "grid_x": _grid_meta(self.grid_x),
                "grid_u": _grid_meta(self.grid_u), "n_min": self.n_min, "n_max": self.n_max,
                "kind": self.kind, "spec_name": self.spec_name, "spec_states": list(self.spec_states),
                "a0": self.a0, "theta_s": self.theta_s, "backend": self.backend,
                "bdd_nodes": self.bdd_nodes, "info": self.info,
                "spec": None if self.spec is None else _automaton_meta(self.spec)}
        (directory / "controller.json").write_text(json.dumps(meta, indent=1))
        np.savez_compressed(directory / "controller.npz", path_states=self.path_states,
                            path_length=self.path_length, post=self.post, key=self.key,
                            enabled=np.packbits(self.enabled_table, axis=1), n_u=self.grid_u.size,
                            rank=self.rank, xi_next=self.xi_next, initial_entries=self.initial_entries)
        return directory

    @classmethod
    def load(cls, directory: str | Path) -> "Controller":
        """Read a controller written by `save`."""
        directory = Path(directory)
        try:
            meta = json.loads((directory / "controller.json").read_text())
            data = np.load(directory / "controller.npz")
        except (OSError, ValueError) as exc:
            raise NcsbddError(f"{directory}: not a saved controller ({exc})") from None
        if meta.get("format_version") != CONTROLLER_FORMAT_VERSION:
            raise NcsbddError(f"{directory}: controller format {meta.get('format_version')}, "
                              f"this ncsbdd reads {CONTROLLER_FORMAT_VERSION}")
        n_u = int(data["n_u"])
        enabled = np.unpackbits(data["enabled"], axis=1, count=n_u).astype(bool)
        return cls(_grid_from(meta["grid_x"]), _grid_from(meta["grid_u"]), meta["n_min"], meta["n_max"],
                   meta["kind"], meta["spec_name"], tuple(meta["spec_states"]), data["path_states"],
                   data["path_length"], data["post"], data["key"], enabled, data["rank"],
                   data["xi_next"], data["initial_entries"], meta["a0"], meta["theta_s"],
                   meta["backend"], meta["bdd_nodes"], meta["info"],
                   None if meta.get("spec") is None else _automaton_from(meta["spec"]))
