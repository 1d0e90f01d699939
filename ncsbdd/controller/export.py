"""Controllers that leave the lab: the export table, its compact forms, and one verified export.

`table(ctrl)` is the one place that reads a controller's interface: it turns any controller
(concise or growth-bound, table or BDD) into rows of grid-integer coordinates with the inputs
the maximal controller enables at each. Everything else here works on that table:
`determinize` picks one input per row, `tree.build_tree` grows the exact decision tree,
`determinized_bdd` builds the BDD of the chosen inputs, `codegen` writes C99 and Python,
`scots` writes SCOTS's `.scs`. `export` writes one of them and checks it on every winning
entry: it reads back what it wrote (compiles and calls the C, imports the Python, parses the
`.scs`, loads the BDD) and counts the entries where it answers other than the library.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import json
import math
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..bdd import Manager
from ..errors import NcsbddError, ParameterError
from ..grid import Grid
from . import codegen, scots
from .determinize import RULES, determinize
from .tree import DecisionTree, build_tree

__all__ = ["Table", "table", "choose", "determinized_bdd", "maximal_bdd", "export", "ExportResult", "FORMATS",
           "in_the_loop"]

FORMATS = ("c", "python", "scs", "tree", "bdd")
_SUFFIX = {"c": ".c", "python": ".py", "scs": ".scs", "tree": ".json", "bdd": ".npz"}


@dataclass(frozen=True, repr=False)
class Table:
    """A controller as rows of coordinates and enabled inputs.

    Attributes
    ----------
    names : tuple of str
        The coordinates of a row: `n, x0.., a0.., b0.., p` (concise; `a`, `b` per input
        dimension), `[q,] x0.. [, b0..]` (growth-bound; `q` only where the inputs depend on it).
    x : ndarray of int64 (R, F)
        Each row's coordinates, grid indices from 0.
    radix : ndarray (F,)
        The number of values of each coordinate.
    enabled : ndarray of bool (R, n_u)
        The inputs enabled at every winning entry of the row.
    held : ndarray of int64 (R,)
        The input held at the row (`b`), -1 where the state holds none (ideal network).
    row_of : ndarray of int64 (E,)
        The row of each winning entry of the controller (its own order), -1 where it enables
        no input.
    entry_enabled : ndarray of bool (E, n_u)
        The controller's own table, for the exhaustive check.
    """

    names: tuple
    x: np.ndarray
    radix: np.ndarray
    enabled: np.ndarray
    held: np.ndarray
    row_of: np.ndarray
    entry_enabled: np.ndarray
    grid_x: Grid
    grid_u: Grid
    model: str  # "concise" or "growth"
    ideal: bool
    dropped_q: bool = False
    meta: dict = field(default_factory=dict)

    def __repr__(self) -> str:
        return f"Table({self.model}, rows={self.rows:,}, entries={self.entries:,}, coords={self.names})"

    @property
    def rows(self) -> int:
        return int(self.x.shape[0])

    @property
    def entries(self) -> int:
        """Winning entries the table answers (those that enable an input)."""
        return int(np.sum(self.row_of >= 0))

    @property
    def idle(self) -> int:
        """Winning entries that enable no input (no row: nothing is asked there)."""
        return int(np.sum(self.row_of < 0))

    @property
    def nbytes(self) -> int:
        """The maximal controller as a plain table: the coordinates packed to their bits, and
        one bit per (row, input)."""
        bits = sum(max(1, (int(r) - 1).bit_length()) for r in self.radix)
        return math.ceil(self.rows * (bits + self.grid_u.size) / 8)

    def u_k(self) -> np.ndarray:
        """Grid integers (n_u, m) of every input."""
        return self.grid_u.unflat(np.arange(self.grid_u.size))

    def u_points(self) -> np.ndarray:
        return self.grid_u.points(self.u_k())


def _dims(prefix: str, d: int) -> list[str]:
    return [f"{prefix}{i}" for i in range(d)]


def table(ctrl) -> Table:
    """The export table of a controller (the one function that reads controllers).

    Parameters
    ----------
    ctrl : ConciseController or GrowthController (any representation)

    Returns
    -------
    Table
        On the concise model one row per winning entry `(n, xi, a, b, p)`. On the growth-bound
        model one row per state `s` (`xi` or `(xi, b)`) when some input is enabled at every
        winning entry `(q, s)` of it, whatever `q` (then the inputs do not depend on the spec
        state, as in a reach game), else one row per entry `(q, s)`. Entries that enable no
        input (where an on-the-fly strategy's run ends) have no row (`row_of` -1): nothing is
        asked there.
    """
    gx, gu = ctrl.grid_x, ctrl.grid_u
    enabled = _enabled(ctrl)
    live = enabled.any(axis=1)
    ux = gu.unflat(np.arange(gu.size)) - gu.k_lo  # (n_u, m) from 0
    if hasattr(ctrl, "key"):  # the concise model
        n, xi, a, b, p = ctrl.decode(ctrl.key)
        x = np.column_stack([n, gx.unflat(xi) - gx.k_lo, ux[a], ux[b], p]).astype(np.int64)
        radix = np.array([ctrl.n_max + 1, *gx.shape, *gu.shape, *gu.shape, max(ctrl.n_paths, 1)], dtype=np.int64)
        names = ("n", *_dims("x", gx.dim), *_dims("a", gu.dim), *_dims("b", gu.dim), "p")
        meta = {"n_min": ctrl.n_min, "n_max": ctrl.n_max, "a0": int(ctrl.a0), "kind": ctrl.kind,
                "n_paths": int(ctrl.n_paths), "path_length": np.asarray(ctrl.path_length),
                "post": np.asarray(ctrl.post), "key": np.asarray(ctrl.key), "rank": np.asarray(ctrl.rank),
                "coords": x}
        row_of = np.where(live, np.cumsum(live) - 1, -1)
        return Table(names, x[live], radix, enabled[live], b[live].astype(np.int64), row_of, enabled, gx, gu,
                     "concise", False, meta=meta)
    # the growth-bound model: entries q * n_s + s
    entries = np.asarray(ctrl.entries)
    q, s = np.divmod(entries, ctrl.n_s)
    xi, b = (s, np.full(s.shape, -1)) if ctrl.ideal else np.divmod(s, gu.size)
    cols = [gx.unflat(xi) - gx.k_lo] + ([] if ctrl.ideal else [ux[b]])
    names = (*_dims("x", gx.dim), *([] if ctrl.ideal else _dims("b", gu.dim)))
    radix = [*gx.shape, *([] if ctrl.ideal else gu.shape)]
    meta = {"n_min": ctrl.n_min, "n_max": ctrl.n_max, "a0": int(ctrl.a0), "kind": ctrl.kind, "entries": entries}
    # one row per state where the (live) entries sharing it have an input in common
    at = np.flatnonzero(live)
    states, inverse = np.unique(s[at], return_inverse=True)
    order = np.argsort(inverse, kind="stable")
    starts = np.searchsorted(inverse[order], np.arange(states.size))
    common = np.logical_and.reduceat(enabled[at][order], starts, axis=0) if at.size else enabled[:0]
    row_of = np.full(entries.size, -1, dtype=np.int64)
    if common.any(axis=1).all():
        row_of[at] = inverse
        first = at[order[starts]]
        x = np.column_stack([c[first] for c in cols]).astype(np.int64)
        return Table(names, x, np.array(radix, dtype=np.int64), common, b[first].astype(np.int64),
                     row_of, enabled, gx, gu, "growth", bool(ctrl.ideal), True, meta)
    row_of[at] = np.arange(at.size)
    x = np.column_stack([q] + cols).astype(np.int64)[at]
    return Table(("q", *names), x, np.array([ctrl.n_q + 1, *radix], dtype=np.int64), enabled[at],
                 b[at].astype(np.int64), row_of, enabled, gx, gu, "growth", bool(ctrl.ideal), False, meta)


def _enabled(ctrl) -> np.ndarray:
    """`(W, n_u)` booleans of the controller's enabled inputs."""
    table = getattr(ctrl, "enabled_table", None)
    if table is None:  # a growth-bound table that predates `enabled_table`: its input words
        bits = np.unpackbits(np.ascontiguousarray(ctrl.words).view(np.uint8), axis=1, bitorder="little")
        table = bits[:, : ctrl.grid_u.size]
    return np.asarray(table, dtype=bool)


def choose(tab: Table, rule: str) -> np.ndarray | None:
    """The input of each row by `rule` (`determinize.RULES`); None for `none` (keep them all)."""
    if rule == "none":
        return None
    held = tab.held if rule == "nearest-held" and not tab.ideal else None
    return determinize(tab.enabled, rule, held=held, u_points=tab.u_points(), u_k=tab.u_k())


def _allowed(tab: Table, choice: np.ndarray | None) -> np.ndarray:
    if choice is None:
        return tab.enabled
    out = np.zeros_like(tab.enabled)
    out[np.arange(choice.size), choice] = True
    return out


# ---- BDDs ----------------------------------------------------------------------------------

def _bdd_vectors(tab: Table):
    mgr = Manager()
    vecs = mgr.declare([[(name, int(r))] for name, r in zip(tab.names, tab.radix)] + [[("u", tab.grid_u.size)]])
    return mgr, vecs[:-1], vecs[-1]


def determinized_bdd(tab: Table, choice: np.ndarray, reorder: bool = True):
    """The BDD of the pairs `(row, chosen input)`, sifted once.

    Returns
    -------
    (Manager, BDD, coordinate vectors, input vector)
    """
    mgr, vecs, u = _bdd_vectors(tab)
    f = mgr.from_tuples([*vecs, u], np.column_stack([tab.x, choice]))
    if reorder:
        mgr.reorder()
    return mgr, f, vecs, u


def maximal_bdd(tab: Table, reorder: bool = True) -> int:
    """Nodes of the BDD of every enabled pair `(row, input)`, on the same variables, sifted once."""
    mgr, vecs, u = _bdd_vectors(tab)
    r, v = np.nonzero(tab.enabled)
    f = mgr.from_tuples([*vecs, u], np.column_stack([tab.x[r], v]))
    if reorder:
        mgr.reorder()
    return mgr.node_count(f)


# ---- the export ----------------------------------------------------------------------------

@dataclass
class ExportResult:
    """What `export` wrote and what its check found."""

    format: str
    path: Path
    files: list
    entries: int
    rows: int
    nodes: int
    bytes: int
    mismatches: int
    rule: str
    info: dict = field(default_factory=dict)

    def summary(self) -> dict:
        return {"format": self.format, "path": str(self.path), "files": [str(f) for f in self.files],
                "entries": self.entries, "rows": self.rows, "nodes": self.nodes, "bytes": self.bytes,
                "mismatches": self.mismatches, "determinize": self.rule, **self.info}


def _mismatches(tab: Table, answer: np.ndarray, choice: np.ndarray | None) -> int:
    """Winning entries where `answer` (per row) is not the library's: the chosen input when
    determinized, else not an input the controller enables at the entry."""
    answer = np.asarray(answer, dtype=np.int64)
    if answer.shape != (tab.rows,):
        return tab.entries
    at = np.flatnonzero(tab.row_of >= 0)
    rows = tab.row_of[at]
    if choice is not None:
        return int(np.sum(answer[rows] != choice[rows]))
    a = answer[rows]
    valid = (a >= 0) & (a < tab.grid_u.size)
    ok = np.zeros(at.size, dtype=bool)
    ok[valid] = tab.entry_enabled[at[valid], a[valid]]
    return int(np.sum(~ok))


def _import(path: Path):
    name = f"_ncsbdd_export_{abs(hash(str(path.resolve())))}"
    # the loader named: the file need not end in .py
    spec = importlib.util.spec_from_loader(name, importlib.machinery.SourceFileLoader(name, str(path)))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    sys.modules.pop(name, None)
    return mod


def export(ctrl, fmt: str, out: str | Path, *, rule: str | None = None, force: bool = False,
           name: str = "ncs_controller", check: bool = True, tree: DecisionTree | None = None) -> ExportResult:
    """Write `ctrl` in format `fmt` to `out` and check it on every winning entry.

    Parameters
    ----------
    ctrl : controller
        Any controller (`table` reads it).
    fmt : {"c", "python", "scs", "tree", "bdd"}
        `c`: C99 source and header (`out` the `.c`, the header beside it); `python`: a
        dependency-free module; `scs`: SCOTS v0.2's `StaticController` text (ideal-network
        growth-bound controllers); `tree`: the decision tree as JSON; `bdd`: the determinized
        BDD (`Manager.dump`).
    out : path
        The file to write.
    rule : str, optional
        A `determinize.RULES` rule; default `none` (the maximal controller: the tree picks an
        input per leaf; `.scs` lists every enabled input) except `bdd`, which needs one
        (default `most-shared`).
    force : bool
        Overwrite existing files.
    name : str
        The C identifier prefix and header name.
    check : bool
        Read back and count mismatches (always done by the CLI).
    tree : DecisionTree, optional
        The tree of `build_tree(table(ctrl).x, ...)` under `rule`, if already grown (c,
        python, tree); it is checked like a fresh one.

    Returns
    -------
    ExportResult
        `nodes`: of the tree (c, python, tree), the BDD (bdd), 0 (scs); `bytes`: of the files
        written; `mismatches`: winning entries where the export answers otherwise than the library.
    """
    if fmt not in FORMATS:
        raise ParameterError("export", "format", f"expected one of {', '.join(FORMATS)}, got {fmt!r}")
    rule = ("most-shared" if fmt == "bdd" else "none") if rule is None else rule
    if rule not in RULES:
        raise ParameterError("export", "determinize", f"expected one of {', '.join(RULES)}, got {rule!r}")
    if fmt == "bdd" and rule == "none":
        raise ParameterError("export", "determinize", "a determinized BDD needs a rule other than none")
    out = Path(out)
    files = [out] + ([out.with_suffix(".h")] if fmt == "c" else [])
    existing = [f for f in files if f.exists()]
    if existing and not force:
        raise NcsbddError(f"{existing[0]} exists (use --force to overwrite)")
    tab = table(ctrl)
    if fmt == "scs" and (tab.model != "growth" or not tab.ideal or not tab.dropped_q):
        raise ParameterError("export", "format", "SCOTS's .scs holds a state feedback: an ideal-network "
                             "growth-bound controller whose inputs do not depend on the spec state")
    choice = choose(tab, rule)
    out.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    info: dict = {}
    if fmt == "bdd":
        mgr, f, vecs, u = determinized_bdd(tab, choice)
        mgr.dump(out, {"controller": f})
        nodes = mgr.node_count(f)
        seconds = time.perf_counter() - t0
        answer = None
        if check:
            mgr2, roots = Manager.from_file(out)
            rows = mgr2.to_tuples(roots["controller"], [mgr2.vector(v.name) for v in (*vecs, u)])
            answer = _answer_from_rows(tab, rows)
    elif fmt == "scs":
        scots.write_scs(out, tab, choice)
        nodes, seconds = 0, time.perf_counter() - t0
        answer = None
        if check:
            answer = _answer_from_scs(tab, scots.read_scs(out), choice)
    else:
        if tree is None:
            tree = build_tree(tab.x, _allowed(tab, choice), tab.names, keep_options=fmt == "tree")
        nodes = tree.nodes
        info.update(depth=tree.depth, leaves=tree.leaves, tree_bytes=tree.nbytes)
        answer = None
        if fmt == "tree":
            doc = {"format": "ncsbdd-tree", "determinize": rule, **tree.to_dict()}
            out.write_text(json.dumps(doc))
            seconds = time.perf_counter() - t0
            if check:
                answer = DecisionTree.from_dict(json.loads(out.read_text())).predict(tab.x)
        elif fmt == "python":
            out.write_text(codegen.python_source(tree, tab))
            seconds = time.perf_counter() - t0
            if check:
                mod = _import(out)
                answer = np.array([mod.control(row) for row in tab.x.tolist()], dtype=np.int64)
        else:
            source, header = codegen.c_source(tree, tab, name, header_name=files[1].name)
            out.write_text(source)
            files[1].write_text(header)
            seconds = time.perf_counter() - t0
            if check:
                with tempfile.TemporaryDirectory() as tmp:  # the library is loaded, then its file goes
                    answer = codegen.compile_c(out, Path(tmp) / f"{out.stem}.so").control_all(tab.x)
                info["object_bytes"] = codegen.object_size(out)
    info["seconds"] = seconds
    mism = -1 if not check else _mismatches(tab, answer, choice) if answer is not None else tab.entries
    info["idle_entries"] = tab.idle
    return ExportResult(fmt, out, files, tab.entries, tab.rows, int(nodes), sum(f.stat().st_size for f in files),
                        mism, rule, info)


def _answer_from_rows(tab: Table, rows: np.ndarray) -> np.ndarray | None:
    """Per table row, the input of the pairs `(coordinates, u)` read back; -1 where none, and
    None when some row has two (not a function)."""
    answer = np.full(tab.rows, -1, dtype=np.int64)
    if not rows.size:
        return answer
    key_rows = _row_keys(tab, tab.x)
    key_read = _row_keys(tab, rows[:, :-1])
    order = np.argsort(key_rows)
    pos = np.searchsorted(key_rows[order], key_read)
    pos = np.minimum(pos, tab.rows - 1)
    hit = key_rows[order][pos] == key_read
    at = order[pos[hit]]
    if np.unique(at).size != at.size:
        return None
    answer[at] = rows[hit, -1]
    return answer


def _row_keys(tab: Table, x: np.ndarray) -> np.ndarray:
    key = np.zeros(x.shape[0], dtype=np.int64)
    for j, r in enumerate(tab.radix):
        key = key * int(r) + x[:, j]
    return key


def _answer_from_scs(tab: Table, sc: "scots.ScotsController", choice) -> np.ndarray | None:
    """The `.scs` read back against the table: same grids, same cells, and per row the input
    (determinized) or, keeping every input, the first listed where the lists equal the table's."""
    if not (np.array_equal(sc.grid_x.shape, tab.grid_x.shape) and np.array_equal(sc.grid_x.k_lo, tab.grid_x.k_lo)
            and np.array_equal(sc.grid_u.shape, tab.grid_u.shape) and np.array_equal(sc.grid_u.k_lo, tab.grid_u.k_lo)):
        return None
    cells = tab.grid_x.flat(tab.x + tab.grid_x.k_lo)
    at = np.searchsorted(sc.cells, cells)
    at = np.minimum(at, max(sc.cells.size - 1, 0))
    found = sc.cells.size > 0
    answer = np.full(tab.rows, -1, dtype=np.int64)
    if not found or sc.cells.size != tab.rows:
        return answer
    ok = sc.cells[at] == cells
    got = sc.inputs[at]
    if choice is not None:
        single = got.sum(axis=1) == 1
        answer[ok & single] = np.argmax(got, axis=1)[ok & single]
        return answer
    same = ok & np.all(got == tab.enabled, axis=1)
    answer[same] = np.argmax(tab.enabled[same], axis=1)
    return answer


# ---- an exported controller in the closed loop ---------------------------------------------

class _Exported:
    """Mixin over a library controller's class: `choose` (and, on the concise model,
    `next_entry`) answered by an exported artefact; everything else (grids, spec, entry keys: the
    simulation's bookkeeping) is the library controller's. Made by `in_the_loop`."""

    representation = "exported"

    def choose(self, i: int, held: int | None = None) -> int:
        ex = self.__dict__["_exported"]
        tab = self.__dict__["_export_table"]
        if tab.model == "growth":  # entry ids: row numbers of the table, or keys (BDD controller)
            row = int(tab.row_of[np.searchsorted(tab.meta["entries"], self._key(i))])
        else:
            row = int(tab.row_of[i])
        if row < 0:  # no input enabled here: the run ends (as the library's choice says)
            return -1
        if isinstance(ex, scots.ScotsController):
            cell = int(tab.grid_x.flat(tab.x[row: row + 1] + tab.grid_x.k_lo)[0])
            options = ex.inputs_at(cell)
            if not options.size:
                # outside SCOTS's domain: a target cell (SCOTS leaves them out; the block that
                # reached it ends the run whatever it plays): the library's choice, recorded
                self.__dict__.setdefault("_fallback_cells", set()).add(cell)
                return super().choose(i, held)
            held = self.held_input(i) if held is None else int(held)
            if held < 0:
                return int(options[0])
            k = tab.u_k()
            return int(options[np.argmin(np.abs(k[options] - k[held]).max(axis=1))])
        return int(ex.control(tab.x[row]))

    def initial_points(self) -> np.ndarray:
        """The controller's winning initial points; a SCOTS file's only where it has inputs."""
        pts = super().initial_points()
        ex = self.__dict__["_exported"]
        if isinstance(ex, scots.ScotsController):
            pts = pts[np.isin(self.grid_x.flat(pts), ex.cells)]
        return pts

    def initial_entry(self, x0_index: int) -> int:
        ex = self.__dict__["_exported"]
        if isinstance(ex, scots.ScotsController) and not ex.inputs_at(int(x0_index)).size:
            return -1  # outside SCOTS's domain (it leaves the target out)
        return super().initial_entry(x0_index)

    def next_entry(self, i: int, u: int, n_next: int, xi: int | None = None) -> int:
        ex, tab = self.__dict__["_exported"], self.__dict__["_export_table"]
        if not isinstance(ex, codegen.CompiledController):
            return super().next_entry(i, u, n_next, xi)
        if xi is None:  # the sample the symbolic model predicts (the simulation's symbolic mode)
            if n_next not in self.holds:
                return -1
            xi = self.next_sample(i, u, n_next)
        if xi < 0:
            return -1
        gx, gu = tab.grid_x, tab.grid_u
        nxt = ex.next(tab.meta["coords"][i], gx.unflat(np.array([xi]))[0] - gx.k_lo, int(u), int(n_next))
        if nxt is None:
            return -1
        lay = codegen._layout(tab)
        d, m = gx.dim, gu.dim
        v = np.array(nxt, dtype=np.int64)
        a = gu.flat(v[lay["a"]: lay["a"] + m][None] + gu.k_lo)[0]
        b = gu.flat(v[lay["b"]: lay["b"] + m][None] + gu.k_lo)[0]
        x = gx.flat(v[1: 1 + d][None] + gx.k_lo)[0]
        return int(self.lookup(self.encode(v[0], x, a, b, v[lay["p"]])))


def in_the_loop(ctrl, exported, tab: Table | None = None):
    """`ctrl` with its choices (and concise state updates) made by `exported`, for `simulate`.

    Parameters
    ----------
    ctrl : controller
        The library controller the artefact was exported from (or, for a `.scs` read back, the
        one of the same problem: its entries and spec drive the simulation's bookkeeping).
    exported : codegen.CompiledController or scots.ScotsController
        The compiled C (`codegen.compile_c`), or a SCOTS controller (`scots.read_scs`): then the
        input is, among SCOTS's valid inputs at the cell, the one nearest the input held; at a
        cell SCOTS leaves out (its target) the library's, and the cell is recorded in
        `_fallback_cells`. The runs start in SCOTS's domain.
    tab : Table, optional
        `table(ctrl)`, if already made.

    Returns
    -------
    controller
        An instance of a subclass of `type(ctrl)` sharing `ctrl`'s state: `simulate` takes it
        as it takes `ctrl`; every choice it makes is the artefact's.
    """
    tab = table(ctrl) if tab is None else tab
    if isinstance(exported, scots.ScotsController) and not (tab.model == "growth" and tab.ideal):
        raise ParameterError("in_the_loop", "exported", "a SCOTS controller serves an ideal-network growth-bound problem")
    cls = type(f"Exported{type(ctrl).__name__}", (_Exported, type(ctrl)), {})
    out = object.__new__(cls)
    out.__dict__.update(ctrl.__dict__)
    out.__dict__["_exported"], out.__dict__["_export_table"] = exported, tab
    return out
