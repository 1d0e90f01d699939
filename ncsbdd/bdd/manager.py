"""The BDD manager over the ``dd`` package: the only module of ncsbdd that imports ``dd``.

`Manager` declares `BitVector` s as BDD variables, builds predicates and relations on them
(in bulk from rows of tuples, with `rows`), quantifies and renames, reads BDDs back as rows or
counts (with `rows` and `count`), and saves and loads them.

Backends
--------
``dd.cudd`` by default; when CUDD is unavailable, ``dd.autoref`` (pure Python, much slower)
with a warning.  `_import_backend` is the one place that chooses.

Variable order
--------------
`Manager.declare` lays groups of vectors one after the other; inside a group the bits are
interleaved round-robin from the MSB: ``a_0, b_0, a_1, b_1, ...``.  Vectors of unequal width
are thus aligned at the MSB end: once a short vector has run out of bits, the longer ones go on
alone (``a_0, b_0, a_1, b_1, a_2, a_3``).  Dynamic reordering is off unless asked for (with it
on, building a large relation in CUDD was 35 times slower, DESIGN.md section 10); `Manager.reorder`
sifts once on demand.

Complement edges
----------------
CUDD (and ``dd.autoref``) use complemented edges: an edge ``e`` denotes
``NOT f(node)`` when ``e.negated``, and ``e.low`` / ``e.high`` are the children of the regular
node.  The traversals here (`Manager.to_tuples`, `Manager.count`, `Manager.dump`) read nodes
through that high-level API and carry the complement flag along; the saved node table keeps it
(``node_low_neg``, ``node_high_neg``, ``root_neg``; the layout is in `dump`), so a file is
portable between backends.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from ..errors import ParameterError
from . import dump
from .count import _count
from .rows import _decode, _encode, _expand, _expand_flat, _int_matrix, _reduce, _unique_rows, flat_weights
from .predicates import Predicates
from .stats import Statistics
from .vector import BitVector

__all__ = ["BDD", "Manager"]

#: A BDD as the backend gives it (a ``dd.cudd.Function`` or ``dd.autoref.Function``); supports
#: ``& | ~``, ``==``, ``u.implies(v)`` and ``u.equiv(v)``.  Only this module makes or inspects them.
BDD = Any

# --------------------------------------------------------------------------------------------
# Backends


def _import_backend(backend: str | None) -> tuple[str, Any]:
    """Return ``(name, module)`` for the requested backend."""
    if backend not in (None, "cudd", "autoref"):
        raise ParameterError("Manager", "backend", f"must be None, 'cudd' or 'autoref', got {backend!r}")
    if backend in (None, "cudd"):
        try:
            import dd.cudd as cudd
        except ImportError as exc:
            if backend == "cudd":
                raise ParameterError("Manager", "backend", f"dd.cudd is unavailable: {exc}") from exc
            warnings.warn(
                f"dd.cudd is unavailable ({exc}); falling back to the pure-Python dd.autoref "
                "backend, which is much slower (install dd with its CUDD extension)",
                RuntimeWarning,
                stacklevel=3,
            )
        else:
            return "cudd", cudd
    import dd.autoref as autoref

    return "autoref", autoref



# --------------------------------------------------------------------------------------------
# The manager

#: entries of CUDD's computed table when a manager starts (it grows on demand)
INITIAL_CACHE = 1 << 16


class Manager(Predicates, Statistics):
    """A BDD manager whose variables are the bits of declared `BitVector` s.

    Parameters
    ----------
    reordering : bool, default False
        Turn CUDD's dynamic variable reordering on.  Off by default: building with it on was far
        slower (DESIGN.md section 10); call `reorder` to sift once instead.
    backend : {None, "cudd", "autoref"}
        ``None``: ``dd.cudd``, falling back to ``dd.autoref`` with a warning when CUDD is
        unavailable.  ``"cudd"``: CUDD or a `ParameterError`.  ``"autoref"``: the pure-Python
        backend (slow; for tests).
    """

    def __init__(self, reordering: bool = False, backend: str | None = None):
        self._backend, self._dd = _import_backend(backend)
        # CUDD grows its computed table while the hit rate is high; starting at 2**16 entries
        # rather than 2**18 makes a manager 3x cheaper to create (9 ms -> 3 ms)
        self._bdd = self._dd.BDD(initial_cache_size=INITIAL_CACHE) if self._backend == "cudd" else self._dd.BDD()
        self._bdd.configure(reordering=bool(reordering))
        self._vectors: dict[str, BitVector] = {}
        self._bits: dict[str, BitVector] = {}  # bit name -> owning vector

    # ---- basics ------------------------------------------------------------------------------

    @property
    def backend(self) -> str:
        """The backend in use, ``"cudd"`` or ``"autoref"``."""
        return self._backend

    @property
    def true(self) -> BDD:
        """The constant true BDD."""
        return self._bdd.true

    @property
    def false(self) -> BDD:
        """The constant false BDD."""
        return self._bdd.false

    @property
    def vectors(self) -> tuple[BitVector, ...]:
        """The declared vectors, in declaration order."""
        return tuple(self._vectors.values())

    def vector(self, name: str) -> BitVector:
        """Return the declared vector called `name`.

        Raises
        ------
        ParameterError
            If no vector of that name is declared.
        """
        try:
            return self._vectors[name]
        except (KeyError, TypeError):
            raise ParameterError("Manager.vector", "name", f"no vector {name!r} is declared") from None

    def var(self, bit: str) -> BDD:
        """Return the BDD of the single bit `bit` (true where the bit is 1)."""
        self._check_bit("Manager.var", bit)
        return self._bdd.var(bit)

    def level_of(self, bit: str) -> int:
        """Return the current level of bit `bit` (0 is the top)."""
        self._check_bit("Manager.level_of", bit)
        return self._bdd.level_of_var(bit)

    def var_order(self) -> list[str]:
        """Return all bit names, sorted by level (top first)."""
        levels = self._bdd.var_levels
        return sorted(levels, key=levels.__getitem__)

    def reorder(self) -> None:
        """Sift the variable order once (can take long on large BDDs; measure before use)."""
        self._bdd.reorder(None)

    def support(self, u: BDD) -> set[str]:
        """Return the names of the bits `u` depends on."""
        return set(self._bdd.support(u))

    # ---- declaring ---------------------------------------------------------------------------

    def declare(self, groups: Sequence[Sequence[tuple[str, int]]],
                above: BitVector | None = None) -> list[BitVector]:
        """Declare bit vectors, below all variables declared so far (or right above `above`).

        Parameters
        ----------
        groups : sequence of sequences of (name, size)
            Groups are laid out one after the other, in order.  Inside a group the bits are
            interleaved round-robin from the most significant bit (``a_0, b_0, a_1, b_1, ...``);
            a vector with fewer bits drops out once its bits are used up (MSB alignment).
        above : BitVector, optional
            A declared vector: the new bits go right above its topmost bit, the BDDs made so
            far unchanged (CUDD inserts the levels; ``dd.autoref`` declares at the bottom and
            moves them).

        Returns
        -------
        list of BitVector
            The new vectors, in the order given.

        Raises
        ------
        ParameterError
            On a malformed group, a size below 1, or a name already declared.
        """
        owner = "Manager.declare"
        level = None if above is None else min(map(self._bdd.level_of_var, self._vecs(owner, "above", above)[0].bits))
        if isinstance(groups, (str, bytes)) or not isinstance(groups, Iterable):
            raise ParameterError(owner, "groups", "must be a list of groups of (name, size) pairs")
        planned: list[list[BitVector]] = []
        seen: set[str] = set()
        existing = set(self._bdd.vars)
        for group in groups:
            if isinstance(group, (str, bytes)) or not isinstance(group, Iterable):
                raise ParameterError(owner, "groups", f"a group must be a list of (name, size), got {group!r}")
            vecs = []
            for item in group:
                try:
                    name, size = item
                except (TypeError, ValueError):
                    raise ParameterError(owner, "groups", f"expected a (name, size) pair, got {item!r}") from None
                vec = BitVector(name, size)
                if name in self._vectors or name in seen:
                    raise ParameterError(owner, "groups", f"vector {name!r} is declared twice")
                for b in vec.bits:
                    if b in self._bits or b in existing:
                        raise ParameterError(owner, "groups", f"bit {b!r} of {name!r} is already declared")
                seen.add(name)
                vecs.append(vec)
            planned.append(vecs)
        out = []
        for vecs in planned:
            order = [v.bits[k] for k in range(max((v.width for v in vecs), default=0))
                     for v in vecs if k < v.width]
            self._declare_bits(order, level)
            if level is not None:
                level += len(order)
            for v in vecs:
                self._register(v)
                out.append(v)
        return out

    def _declare_bits(self, bits: Sequence[str], level: int | None = None) -> None:
        """New variables `bits`, in this order, at the bottom or from `level` down."""
        if level is not None and self._backend == "cudd":
            for k, b in enumerate(bits):
                self._bdd.insert_var(b, level + k)
            return
        before = None if level is None else self.var_order()
        for b in bits:  # dd appends each new variable at the bottom level
            self._bdd.add_var(b)
        if before is not None:
            order = before[:level] + list(bits) + before[level:]
            self._bdd.reorder({b: k for k, b in enumerate(order)})

    def _register(self, vec: BitVector) -> None:
        self._vectors[vec.name] = vec
        for b in vec.bits:
            self._bits[b] = vec

    def _check_bit(self, owner: str, bit: str) -> None:
        if not isinstance(bit, str) or bit not in self._bits:
            raise ParameterError(owner, "bit", f"no bit {bit!r} is declared")

    def _vecs(self, owner: str, param: str, vectors: Any) -> list[BitVector]:
        """Normalize a vector, a name, or a sequence of them, to declared `BitVector` s."""
        if isinstance(vectors, (BitVector, str)):
            vectors = [vectors]
        try:
            items = list(vectors)
        except TypeError:
            raise ParameterError(owner, param, f"must be a BitVector or a list of them, got {vectors!r}") from None
        out = []
        for v in items:
            have = self._vectors.get(v if isinstance(v, str) else getattr(v, "name", None))
            # A BitVector must be the very one declared here (same name and size).
            if have is None or not isinstance(v, (str, BitVector)) or (isinstance(v, BitVector) and v != have):
                raise ParameterError(owner, param, f"{v!r} is not a vector declared in this manager")
            out.append(have)
        if len({v.name for v in out}) != len(out):
            raise ParameterError(owner, param, "lists a vector twice")
        return out

    def _bits_of(self, vecs: Sequence[BitVector]) -> list[str]:
        return [b for v in vecs for b in v.bits]

    # ---- quantifiers and renaming ------------------------------------------------------------

    def exist(self, vectors: Sequence[BitVector], u: BDD) -> BDD:
        """Return ``exists vectors: u``."""
        bits = self._bits_of(self._vecs("Manager.exist", "vectors", vectors))
        return self._bdd.exist(bits, u) if bits else u

    def forall(self, vectors: Sequence[BitVector], u: BDD) -> BDD:
        """Return ``forall vectors: u``."""
        bits = self._bits_of(self._vecs("Manager.forall", "vectors", vectors))
        return self._bdd.forall(bits, u) if bits else u

    def and_exists(self, u: BDD, v: BDD, vectors: Sequence[BitVector]) -> BDD:
        """Return ``exists vectors: u & v``, in one pass where the backend offers it (CUDD)."""
        bits = self._bits_of(self._vecs("Manager.and_exists", "vectors", vectors))
        if not bits:
            return u & v
        fused = getattr(self._dd, "and_exists", None)
        if fused is not None:
            return fused(u, v, bits)
        return self._bdd.exist(bits, u & v)

    def rename(self, u: BDD, mapping: Mapping[BitVector, BitVector]) -> BDD:
        """Substitute vectors for vectors, simultaneously (so swaps work).

        Parameters
        ----------
        u : BDD
        mapping : mapping of BitVector to BitVector
            ``{vec_from: vec_to}``; each pair must have the same width.
        """
        d = self._bit_pairs("Manager.rename", mapping)
        return self._bdd.let(d, u) if d else u

    def _bit_pairs(self, owner: str, mapping: Mapping[BitVector, BitVector]) -> dict[str, str]:
        """`{bit of a: bit of b}` for each pair of equally wide vectors of `mapping`."""
        d: dict[str, str] = {}
        for a, b in dict(mapping).items():
            (a,) = self._vecs(owner, "mapping", a)
            (b,) = self._vecs(owner, "mapping", b)
            if a.width != b.width:
                raise ParameterError(owner, "mapping", f"{a.name!r} has {a.width} bits, {b.name!r} {b.width}")
            d.update((x, y) for x, y in zip(a.bits, b.bits) if x != y)
        return d

    def swap(self, u: BDD, mapping: Mapping[BitVector, BitVector]) -> BDD:
        """Exchange vectors with vectors (``{a: b}``: `a`'s bits and `b`'s trade places).

        The same as `rename` when `u` does not depend on the targets (a set over `x` moved to
        `x'`), and several times faster in CUDD (a permutation, not a vector composition).
        """
        d = self._bit_pairs("Manager.swap", mapping)
        if not d:
            return u
        if self._backend == "cudd":
            return self._bdd._swap(u, d)
        return self._bdd.let({**d, **{y: x for x, y in d.items()}}, u)

    # ---- bulk construction -------------------------------------------------------------------

    def _layout(self, vecs: Sequence[BitVector]) -> tuple[list[tuple[int, int, str]], int]:
        """The bits of `vecs` by current level: ``[(vector column, bit index, bit name)]``."""
        items = [(self._bdd.level_of_var(b), j, k, b)
                 for j, v in enumerate(vecs) for k, b in enumerate(v.bits)]
        items.sort()
        return [(j, k, b) for _, j, k, b in items], len(items)

    def from_tuples(self, vectors: Sequence[BitVector], values: Any, *, check_valid: bool = True) -> BDD:
        """Return the BDD of a set of tuples, built in bulk.

        Parameters
        ----------
        vectors : sequence of BitVector
            The vectors the columns of `values` stand for.
        values : array_like of int, shape (M, len(vectors))
            The tuples, one per row; duplicates are allowed, ``M = 0`` gives false.  A 1-D
            array is taken as one column when there is one vector.
        check_valid : bool, default True
            Reject values ``>= size``; when False, any code that fits in the bits is accepted.

        Returns
        -------
        BDD
            True exactly where the vectors' bits spell one of the rows; all other bits are
            unconstrained (the BDD depends on these vectors' bits only).

        Notes
        -----
        No Python loop over the tuples: each row becomes a bit string in level order (packed
        in uint64 words), the rows are sorted and made unique, and the BDD is reduced level
        by level from the bottom with ``numpy.unique`` on (low, high) child pairs, a pair with
        ``low == high`` collapsing to its child.  Only the distinct nodes are then created in
        the backend, one ``ite(var, high, low)`` each, children first.
        """
        owner = "Manager.from_tuples"
        vecs = self._vecs(owner, "vectors", vectors)
        vals = _int_matrix(owner, "values", values, len(vecs))
        m = vals.shape[0]
        for j, v in enumerate(vecs):
            limit = v.size if check_valid else 1 << v.width
            if m and (vals[:, j].min() < 0 or vals[:, j].max() >= limit):
                bad = vals[:, j][(vals[:, j] < 0) | (vals[:, j] >= limit)][0]
                raise ParameterError(owner, "values", f"column {j} ({v.name!r}) holds {bad}, outside 0..{limit - 1}")
        if m == 0 or not vecs:
            return self.false if m == 0 else self.true
        layout, n = self._layout(vecs)
        words = _encode(vals, vecs, layout, n)
        words = _unique_rows(words)
        levels, lows, highs, root = _reduce(words, n)
        return self._build(levels, lows, highs, root, [b for _, _, b in layout])

    def _build(self, levels: np.ndarray, lows: np.ndarray, highs: np.ndarray, root: int,
               names: Sequence[str]) -> BDD:
        # Local ids: 0 false, 1 true, then the nodes in creation order (children first).
        nodes = [self._bdd.false, self._bdd.true]
        ite, var = self._bdd.ite, self._bdd.var
        bits = [var(b) for b in names]
        for lv, lo, hi in zip(levels.tolist(), lows.tolist(), highs.tolist()):
            nodes.append(ite(bits[lv], nodes[hi], nodes[lo]))
        return nodes[root]

    def from_function(self, inputs: Sequence[BitVector], outputs: Sequence[BitVector],
                      table_inputs: Any, table_outputs: Any, *, check_valid: bool = True) -> BDD:
        """Return the BDD of a relation given as a table ``input row -> output row``.

        The same as ``from_tuples(inputs + outputs, hstack(table_inputs, table_outputs))``;
        1-D tables stand for one column each.
        """
        owner = "Manager.from_function"
        ins = self._vecs(owner, "inputs", inputs)
        outs = self._vecs(owner, "outputs", outputs)
        ti = _int_matrix(owner, "table_inputs", table_inputs, len(ins))
        to = _int_matrix(owner, "table_outputs", table_outputs, len(outs))
        if ti.shape[0] != to.shape[0]:
            raise ParameterError(owner, "table_outputs", f"has {to.shape[0]} rows, table_inputs {ti.shape[0]}")
        return self.from_tuples(ins + outs, np.hstack([ti, to]), check_valid=check_valid)

    # ---- reading BDDs back -------------------------------------------------------------------

    def _node_table(self, roots: Sequence[BDD]):
        """Read the nodes under `roots` through the high-level API.

        Returns ``(level, low, low_neg, high, high_neg, root_idx, root_neg)``: per node its
        current level, and child edges as (node index, complemented); index 0 is the constant
        true node (level -1).  A node's function is ``ite(var, f(high), f(low))``, negated
        along a complemented edge.
        """
        cudd = self._backend == "cudd"
        # A key for the regular node under an edge e: cudd gives int(e) = pointer + 2 with the
        # complement in bit 0, autoref +-node.
        index = {}
        level, lo_i, lo_n, hi_i, hi_n = [-1], [0], [False], [0], [False]
        tk = int(self._bdd.true)
        index[tk >> 1 if cudd else abs(tk)] = 0
        stack = []
        append = stack.append

        def child(c) -> int:
            """Table index of edge `c`'s node, queued the first time the node is seen."""
            k = int(c)
            k = k >> 1 if cudd else abs(k)
            j = index.get(k)
            if j is None:
                j = index[k] = len(level)
                level.append(0); lo_i.append(0); lo_n.append(False); hi_i.append(0); hi_n.append(False)
                append((c, j))
            return j

        root_idx = [child(r) for r in roots]
        root_neg = [bool(r.negated) for r in roots]
        while stack:
            e, i = stack.pop()
            level[i] = e.level
            lo, hi = e.low, e.high
            lo_i[i], lo_n[i] = child(lo), lo.negated
            hi_i[i], hi_n[i] = child(hi), hi.negated
        return (np.array(level, dtype=np.int64), np.array(lo_i, dtype=np.int64), np.array(lo_n, dtype=bool),
                np.array(hi_i, dtype=np.int64), np.array(hi_n, dtype=bool),
                np.array(root_idx, dtype=np.int64), np.array(root_neg, dtype=bool))

    def _check_support(self, owner: str, u: BDD, vecs: Sequence[BitVector]) -> None:
        extra = set(self._bdd.support(u)) - set(self._bits_of(vecs))
        if extra:
            raise ParameterError(owner, "u", f"depends on bits outside the vectors given: {sorted(extra)}")

    def _ranks(self, table_level: np.ndarray, layout) -> tuple[np.ndarray, int]:
        # Node -> position of its bit among the vectors' bits (by level); constants -> n.
        n = len(layout)
        levels = np.array([self._bdd.level_of_var(b) for _, _, b in layout], dtype=np.int64)
        rank = np.full(table_level.shape, n, dtype=np.int64)
        inner = table_level >= 0
        rank[inner] = np.searchsorted(levels, table_level[inner])
        return rank, n

    def to_tuples(self, u: BDD, vectors: Sequence[BitVector]) -> np.ndarray:
        """Return the satisfying assignments of `u`, projected to `vectors`, as rows.

        Parameters
        ----------
        u : BDD
            Must depend on the bits of `vectors` only.
        vectors : sequence of BitVector

        Returns
        -------
        numpy.ndarray of int64, shape (M, len(vectors))
            One row per satisfying assignment, sorted lexicographically.  Codes ``>= size``
            come back as they are (intersect `u` with `valid` to drop them).

        Raises
        ------
        ParameterError
            If `u` depends on other bits.

        Notes
        -----
        The nodes are read once; the assignments are then expanded level by level, top down,
        with numpy: a path at a node of this level splits into its low and high children, a
        path that skips the level is doubled.
        """
        owner = "Manager.to_tuples"
        vecs = self._vecs(owner, "vectors", vectors)
        self._check_support(owner, u, vecs)
        k = len(vecs)
        if u == self.false:
            return np.zeros((0, k), dtype=np.int64)
        layout, n = self._layout(vecs)
        level, lo_i, lo_n, hi_i, hi_n, root_idx, root_neg = self._node_table([u])
        rank, _ = self._ranks(level, layout)
        words = _expand(rank, lo_i, lo_n, hi_i, hi_n, root_idx, root_neg, n)
        return _decode(words, vecs, layout)

    def to_indices(self, u: BDD, vectors: Sequence[BitVector]) -> np.ndarray:
        """The satisfying assignments of `u` over `vectors` as flat indices, sorted: as
        `to_tuples`, each row read as a mixed-radix number (first vector most significant,
        radices the vectors' sizes; codes must be valid), without the (M, k) rows: each path
        of the BDD carries its partial index (`rows._expand_flat`), so the memory is the
        int64 output and pieces of paths."""
        vecs = self._vecs("Manager.to_indices", "vectors", vectors)
        self._check_support("Manager.to_indices", u, vecs)
        if u == self.false:
            return np.zeros(0, dtype=np.int64)
        layout, n = self._layout(vecs)
        weights = flat_weights(vecs, layout)
        table = self._node_table([u])
        rank, _ = self._ranks(table[0], layout)
        total = _count(rank, *table[1:], n)
        return _expand_flat(rank, *table[1:], weights, total)

    def count(self, u: BDD, vectors: Sequence[BitVector]) -> int:
        """Return the exact number of assignments to the bits of `vectors` that satisfy `u`.

        CUDD's own count is a double: it is taken when below 2**52, where every partial sum of
        powers of two is still exact; beyond, the count is computed with Python integers.

        Raises
        ------
        ParameterError
            If `u` depends on other bits.
        """
        owner = "Manager.count"
        vecs = self._vecs(owner, "vectors", vectors)
        self._check_support(owner, u, vecs)
        layout, n = self._layout(vecs)
        if self.backend == "cudd":
            fast = self._bdd.count(u, nvars=n) if n else float(u == self.true)
            if fast < 2.0 ** 52:
                return int(fast)
        level, lo_i, lo_n, hi_i, hi_n, root_idx, root_neg = self._node_table([u])
        rank, _ = self._ranks(level, layout)
        return _count(rank, lo_i, lo_n, hi_i, hi_n, root_idx, root_neg, n)

    # ---- saving and loading ------------------------------------------------------------------

    def dump(self, path: str | os.PathLike, roots: Mapping[str, BDD]) -> None:
        """Save BDDs, the variable order and the vector table to an ``.npz`` file.

        Parameters
        ----------
        path : str or path-like
            Written exactly there (no ``.npz`` is appended).
        roots : mapping of str to BDD
            The BDDs to save, by name.

        Notes
        -----
        The arrays are described in `ncsbdd.bdd.dump`.
        """
        names = list(roots)
        if any(not isinstance(s, str) for s in names):
            raise ParameterError("Manager.dump", "roots", "names must be strings")
        table = self._node_table([roots[s] for s in names])
        dump.write(path, self.var_order(), list(self._vectors.values()), names, *table)

    def load(self, path: str | os.PathLike) -> dict[str, BDD]:
        """Load BDDs saved by `dump` into this manager.

        Vectors not yet declared here are declared (in a fresh manager: in the saved order,
        so the functions are rebuilt node for node); vectors already declared must have the
        same size.  In a manager with another order the functions are still the same, built
        with ``ite``.

        Returns
        -------
        dict of str to BDD
            The saved BDDs by name.

        Raises
        ------
        ParameterError
            If the file is not a dump of a known format version, or a saved vector conflicts
            with a declared one.
        """
        owner = "Manager.load"
        saved = dump.read(path, owner)
        for v in saved.vectors:
            have = self._vectors.get(v.name)
            if have is not None and have != v:
                raise ParameterError(owner, "path", f"vector {v.name!r} has size {v.size} there, {have.size} here")
        existing = set(self._bdd.vars)
        for b in saved.var_order:
            if b not in self._bits and b in existing:
                raise ParameterError(owner, "path", f"bit {b!r} is declared here outside any vector")
        self._declare_bits([b for b in saved.var_order if b not in self._bits])
        for v in saved.vectors:
            if v.name not in self._vectors:
                self._register(v)
        var, ite = self._bdd.var, self._bdd.ite
        bits = [var(b) for b in saved.var_order]
        nodes: list[BDD] = [self._bdd.true]
        for lv, lo, lon, hi, hin in saved.nodes:
            lo_f, hi_f = nodes[lo], nodes[hi]
            nodes.append(ite(bits[lv], ~hi_f if hin else hi_f, ~lo_f if lon else lo_f))
        return {name: ~nodes[idx] if neg else nodes[idx] for name, idx, neg in saved.roots}

    @classmethod
    def from_file(cls, path: str | os.PathLike, *, reordering: bool = False,
                  backend: str | None = None) -> tuple["Manager", dict[str, BDD]]:
        """Make a fresh manager with the saved variables, vectors and order, and load `path`."""
        mgr = cls(reordering=reordering, backend=backend)
        return mgr, mgr.load(path)
