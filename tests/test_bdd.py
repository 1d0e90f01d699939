"""Tests of ncsbdd.bdd: bit-vector BDDs, bulk construction, read-back, save/load."""

from __future__ import annotations

import sys
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ncsbdd.bdd import BitVector, Manager
from ncsbdd.errors import NcsbddError, ParameterError

SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# ---- helpers -------------------------------------------------------------------------------


def naive(mgr: Manager, vecs, rows) -> object:
    """The set of rows, one cube at a time (the slow reference)."""
    u = mgr.false
    for row in rows:
        cube = mgr.true
        for v, x in zip(vecs, row):
            cube = cube & mgr.equal_const(v, int(x))
        u = u | cube
    return u


def random_rows(rng, sizes, m):
    if not sizes:
        return np.zeros((m, 0), dtype=np.int64)
    return np.stack([rng.integers(0, s, m) for s in sizes], axis=1) if m else np.zeros((0, len(sizes)), dtype=np.int64)


@st.composite
def problems(draw, max_vecs=4, max_size=20, max_rows=30):
    """Random vector sizes, a random grouping, and random rows (duplicates likely)."""
    k = draw(st.integers(1, max_vecs))
    sizes = draw(st.lists(st.integers(1, max_size), min_size=k, max_size=k))
    cuts = sorted(draw(st.sets(st.integers(1, k - 1), max_size=k - 1))) if k > 1 else []
    bounds = [0, *cuts, k]
    groups = [[(f"v{i}", sizes[i]) for i in range(a, b)] for a, b in zip(bounds, bounds[1:])]
    seed = draw(st.integers(0, 2**32 - 1))
    m = draw(st.integers(0, max_rows))
    rows = random_rows(np.random.default_rng(seed), sizes, m)
    return groups, rows


def table(mgr: Manager, u, vecs) -> np.ndarray:
    """Truth table of u over the full code space of vecs, as a boolean array."""
    shape = tuple(1 << v.width for v in vecs)
    out = np.zeros(shape, dtype=bool)
    rows = mgr.to_tuples(u, vecs)
    if len(rows):  # with no vectors, indexing by () would set the 0-d table even for `false`
        out[tuple(rows.T)] = True
    return out


# ---- declaring -----------------------------------------------------------------------------


def test_bitvector_bits_and_width():
    assert BitVector("x", 1).bits == ("x_0",)
    assert BitVector("x", 2).width == 1
    assert BitVector("x", 5).bits == ("x_0", "x_1", "x_2")
    assert BitVector("x", 8).width == 3
    assert BitVector("x", 9).width == 4
    assert BitVector("xi0'", 4).bits == ("xi0'_0", "xi0'_1")
    with pytest.raises(ParameterError):
        BitVector("x", 0)
    with pytest.raises(ParameterError):
        BitVector("x", 4, ("a", "b"))


@pytest.mark.parametrize("backend", ["cudd", "autoref"])
def test_declare_above_inserts_the_levels_and_keeps_every_bdd(backend):
    mgr = Manager(backend=backend)
    x, y = mgr.declare([[("x", 8)], [("y", 4)]])
    u = mgr.equal_const(x, 5) | (mgr.equal_const(y, 2) & ~mgr.equal_const(x, 1))
    rows = mgr.to_tuples(u, [x, y])
    p, r = mgr.declare([[("p", 4)], [("r", 2)]], above=y)
    assert mgr.var_order() == ["x_0", "x_1", "x_2", "p_0", "p_1", "r_0", "y_0", "y_1"]
    assert np.array_equal(mgr.to_tuples(u, [x, y]), rows)  # the same function after the move
    assert mgr.count(u & mgr.equal_const(p, 3), [x, y, p, r]) == 2 * len(rows)
    with pytest.raises(ParameterError):
        mgr.declare([[("s", 2)]], above="nope")


def test_declare_interleaves_groups_in_order():
    mgr = Manager()
    a, b, c = mgr.declare([[("a", 8), ("b", 3)], [("c", 4)]])
    assert [a.name, b.name, c.name] == ["a", "b", "c"]
    # MSB-aligned round robin; the 2-bit b drops out after its bits.
    assert mgr.var_order() == ["a_0", "b_0", "a_1", "b_1", "a_2", "c_0", "c_1"]
    (d,) = mgr.declare([[("xi0'", 3)]])
    assert mgr.var_order()[-2:] == ["xi0'_0", "xi0'_1"]
    assert mgr.level_of("xi0'_1") == 8
    assert mgr.vector("xi0'") == d
    assert mgr.vectors == (a, b, c, d)
    with pytest.raises(ParameterError):
        mgr.declare([[("a", 3)]])
    with pytest.raises(ParameterError):
        mgr.vector("nope")
    with pytest.raises(ParameterError):
        mgr.declare([[("e", 0)]])
    with pytest.raises(ParameterError):
        mgr.declare([[("e", 3), ("e", 3)]])


def test_foreign_vector_rejected():
    mgr = Manager()
    (a,) = mgr.declare([[("a", 4)]])
    with pytest.raises(ParameterError):
        mgr.valid(BitVector("a", 5))
    with pytest.raises(ParameterError):
        mgr.valid(BitVector("b", 4))
    assert mgr.valid("a") == mgr.valid(a)


# ---- bulk construction ---------------------------------------------------------------------


@SETTINGS
@given(problems())
def test_from_tuples_matches_naive_and_round_trips(problem):
    groups, rows = problem
    mgr = Manager()
    vecs = mgr.declare(groups)
    u = mgr.from_tuples(vecs, rows)
    assert u == naive(mgr, vecs, rows)
    ref = np.unique(rows, axis=0) if len(rows) else rows.reshape(0, len(vecs))
    got = mgr.to_tuples(u, vecs)
    assert got.dtype == np.int64
    np.testing.assert_array_equal(got, ref)
    assert mgr.count(u, vecs) == len(ref)
    assert mgr.count(~u, vecs) == (1 << sum(v.width for v in vecs)) - len(ref)


@SETTINGS
@given(problems(max_vecs=3, max_size=12))
def test_from_tuples_column_order_and_subsets(problem):
    # The columns may name the vectors in any order, and other vectors stay unconstrained.
    groups, rows = problem
    mgr = Manager()
    vecs = mgr.declare(groups)
    (extra,) = mgr.declare([[("extra", 3)]])
    perm = list(reversed(range(len(vecs))))
    u = mgr.from_tuples([vecs[i] for i in perm], rows[:, perm])
    assert u == mgr.from_tuples(vecs, rows)
    assert not (mgr.support(u) & set(extra.bits))
    distinct = len(np.unique(rows, axis=0)) if len(rows) else 0
    assert mgr.count(u, [*vecs, extra]) == distinct * 4  # `extra` free: its 4 values each


def test_from_tuples_empty_and_errors():
    mgr = Manager()
    a, b = mgr.declare([[("a", 5), ("b", 3)]])
    assert mgr.from_tuples([a, b], np.zeros((0, 2), dtype=np.int64)) == mgr.false
    assert mgr.from_tuples([a], np.array([], dtype=np.int64)) == mgr.false
    assert mgr.from_tuples([a], np.array([4, 4, 0])) == mgr.equal_const(a, 4) | mgr.equal_const(a, 0)
    with pytest.raises(ParameterError):
        mgr.from_tuples([a, b], np.array([[5, 0]]))  # 5 is not a value of a
    with pytest.raises(ParameterError):
        mgr.from_tuples([a, b], np.array([[-1, 0]]))
    with pytest.raises(ParameterError):
        mgr.from_tuples([a, b], np.array([[1, 0, 0]]))
    with pytest.raises(ParameterError):
        mgr.from_tuples([a, b], np.array([[1.0, 0.0]]))
    with pytest.raises(ParameterError):
        mgr.from_tuples([a, a], np.array([[1, 1]]))
    # invalid codes on request
    u = mgr.from_tuples([a], np.array([[7]]), check_valid=False)
    assert u == mgr.equal_const(a, 7)
    with pytest.raises(ParameterError):
        mgr.from_tuples([a], np.array([[8]]), check_valid=False)


def test_from_tuples_more_than_64_bits():
    mgr = Manager()
    vecs = mgr.declare([[("p", 2**25), ("q", 2**25 - 3)], [("r", 2**26)]])  # 76 bits
    rng = np.random.default_rng(7)
    rows = random_rows(rng, [v.size for v in vecs], 200)
    rows = np.vstack([rows, rows[:50], [[0, 0, 0]], [[2**25 - 1, 2**25 - 4, 2**26 - 1]]])
    u = mgr.from_tuples(vecs, rows)
    np.testing.assert_array_equal(mgr.to_tuples(u, vecs), np.unique(rows, axis=0))
    assert mgr.count(u, vecs) == len(np.unique(rows, axis=0))
    assert mgr.count(~u, vecs) == 2**76 - len(np.unique(rows, axis=0))
    assert u == naive(mgr, vecs, np.unique(rows, axis=0))


def test_from_function():
    mgr = Manager()
    x, y, z = mgr.declare([[("x", 6), ("y", 6)], [("z", 3)]])
    xs = np.arange(6)
    u = mgr.from_function([x], [y, z], xs, np.stack([(xs + 1) % 6, xs % 3], axis=1))
    np.testing.assert_array_equal(mgr.to_tuples(u, [x, y, z]), np.stack([xs, (xs + 1) % 6, xs % 3], axis=1))
    with pytest.raises(ParameterError):
        mgr.from_function([x], [y], xs, xs[:3])


def test_dense_relation_is_small():
    # A structured relation (a shift map) must reduce: O(width) nodes per state bit, not per pair.
    mgr = Manager()
    x, xn = mgr.declare([[("x", 1024), ("x'", 1024)]])
    xs = np.arange(1024)
    u = mgr.from_tuples([x, xn], np.stack([xs, xs], axis=1))
    assert u == mgr.equal(x, xn)
    assert mgr.node_count(u) <= 3 * 10 + 2


# ---- read-back -----------------------------------------------------------------------------


def test_to_tuples_requires_support_inside_vectors():
    mgr = Manager()
    a, b = mgr.declare([[("a", 4), ("b", 4)]])
    u = mgr.equal_const(a, 1) & mgr.equal_const(b, 2)
    with pytest.raises(ParameterError):
        mgr.to_tuples(u, [a])
    with pytest.raises(ParameterError):
        mgr.count(u, [b])
    np.testing.assert_array_equal(mgr.to_tuples(mgr.equal_const(a, 1), [a, b]), [[1, 0], [1, 1], [1, 2], [1, 3]])
    assert mgr.to_tuples(mgr.true, []).shape == (1, 0)
    assert mgr.to_tuples(mgr.false, [a]).shape == (0, 1)
    assert mgr.count(mgr.true, []) == 1
    assert mgr.count(mgr.false, [a, b]) == 0


def test_count_exact_beyond_2_63():
    mgr = Manager()
    vecs = mgr.declare([[("a", 2**30), ("b", 2**30)], [("c", 2**30)]])
    lo = [3, 10**6, 0]
    hi = [2**30 - 2, 2**29 + 12345, 2**30 - 1]
    u = mgr.true
    for v, l, h in zip(vecs, lo, hi):
        u = u & mgr.range(v, l, h)
    expect = 1
    for l, h in zip(lo, hi):
        expect *= h - l + 1
    assert expect > 2**63
    assert mgr.count(u, vecs) == expect
    assert mgr.count(~u, vecs) == 2**90 - expect
    assert mgr.count(mgr.true, vecs) == 2**90


# ---- predicates ----------------------------------------------------------------------------


@SETTINGS
@given(st.integers(1, 40), st.integers(-3, 70), st.integers(-3, 70))
def test_range_equal_const_valid(size, lo, hi):
    mgr = Manager()
    (v,) = mgr.declare([[("v", size)]])
    codes = np.arange(1 << v.width)
    got = mgr.to_tuples(mgr.range(v, lo, hi), [v]).ravel()
    np.testing.assert_array_equal(got, codes[(codes >= lo) & (codes <= hi)])
    assert mgr.node_count(mgr.range(v, lo, hi)) <= 2 * v.width + 2
    np.testing.assert_array_equal(mgr.to_tuples(mgr.valid(v), [v]).ravel(), np.arange(size))
    c = min(max(lo, 0), (1 << v.width) - 1)
    np.testing.assert_array_equal(mgr.to_tuples(mgr.equal_const(v, c), [v]).ravel(), [c])


def test_equal_const_and_equal_errors():
    mgr = Manager()
    a, b, c = mgr.declare([[("a", 5), ("b", 6)], [("c", 9)]])
    with pytest.raises(ParameterError):
        mgr.equal_const(a, 8)
    with pytest.raises(ParameterError):
        mgr.equal_const(a, -1)
    with pytest.raises(ParameterError):
        mgr.equal_const(a, 1.0)
    with pytest.raises(ParameterError):
        mgr.equal(a, c)
    e = mgr.equal(a, b)
    np.testing.assert_array_equal(mgr.to_tuples(e, [a, b]), np.stack([np.arange(8)] * 2, axis=1))
    with pytest.raises(ParameterError):
        mgr.range(a, 0.5, 3)


# ---- quantifiers and renaming --------------------------------------------------------------


@SETTINGS
@given(st.integers(1, 6), st.integers(1, 6), st.integers(1, 6), st.integers(0, 2**32 - 1))
def test_quantifiers_vs_numpy(sa, sb, sc, seed):
    rng = np.random.default_rng(seed)
    mgr = Manager()
    a, b, c = mgr.declare([[("a", sa), ("b", sb)], [("c", sc)]])
    vecs = [a, b, c]
    full = [1 << v.width for v in vecs]
    # random sets over the whole code space, invalid codes included
    tu = rng.random(full) < 0.5
    tv = rng.random(full) < 0.5
    u = mgr.from_tuples(vecs, np.argwhere(tu), check_valid=False)
    v = mgr.from_tuples(vecs, np.argwhere(tv), check_valid=False)
    np.testing.assert_array_equal(table(mgr, u, vecs), tu)
    np.testing.assert_array_equal(table(mgr, mgr.exist([b], u), [a, c]), tu.any(axis=1))
    np.testing.assert_array_equal(table(mgr, mgr.forall([b], u), [a, c]), tu.all(axis=1))
    np.testing.assert_array_equal(table(mgr, mgr.and_exists(u, v, [b]), [a, c]), (tu & tv).any(axis=1))
    np.testing.assert_array_equal(table(mgr, mgr.exist([a, c], u), [b]), tu.any(axis=(0, 2)))
    np.testing.assert_array_equal(table(mgr, mgr.and_exists(u, v, [a, b, c]), []), (tu & tv).any())
    assert mgr.exist([], u) == u and mgr.forall([], u) == u and mgr.and_exists(u, v, []) == u & v


def test_rename_and_swap():
    mgr = Manager()
    x, xn, y, z = mgr.declare([[("x", 7), ("x'", 7)], [("y", 5), ("z", 4)]])
    rows = np.array([[0, 1, 2], [3, 6, 4], [6, 6, 0]])
    u = mgr.from_tuples([x, xn, y], rows)
    swapped = mgr.rename(u, {x: xn, xn: x})
    np.testing.assert_array_equal(mgr.to_tuples(swapped, [x, xn, y]), np.unique(rows[:, [1, 0, 2]], axis=0))
    only = mgr.from_tuples([x], rows[:, :1])
    moved = mgr.rename(only, {x: xn})
    assert moved == mgr.from_tuples([xn], rows[:, :1])
    with pytest.raises(ParameterError):
        mgr.rename(u, {x: z})


# ---- save / load, reorder, backends --------------------------------------------------------


def build_sample(mgr):
    a, b, c = mgr.declare([[("a", 11), ("a'", 11)], [("c", 6)]])
    rng = np.random.default_rng(3)
    rows = random_rows(rng, [11, 11, 6], 60)
    u = mgr.from_tuples([a, b, c], rows)
    return [a, b, c], rows, {"u": u, "not_u": ~u, "eq": mgr.equal(a, b), "t": mgr.true, "f": mgr.false}


@pytest.mark.parametrize("backend_out,backend_in", [(None, None), (None, "autoref"), ("autoref", None)])
def test_dump_load_round_trip(tmp_path, backend_out, backend_in):
    mgr = Manager(backend=backend_out)
    vecs, rows, roots = build_sample(mgr)
    path = tmp_path / "sample.bdd"
    mgr.dump(path, roots)
    assert path.exists()
    mgr2, loaded = Manager.from_file(path, backend=backend_in)
    assert mgr2.var_order() == mgr.var_order()
    assert mgr2.vectors == mgr.vectors
    assert set(loaded) == set(roots)
    for name, u in roots.items():
        assert mgr2.count(loaded[name], vecs) == mgr.count(u, vecs)
        np.testing.assert_array_equal(mgr2.to_tuples(loaded[name], vecs), mgr.to_tuples(u, vecs))
        assert mgr2.node_count(loaded[name]) == mgr.node_count(u)
    assert loaded["t"] == mgr2.true and loaded["f"] == mgr2.false


def test_load_into_manager_with_other_order(tmp_path):
    mgr = Manager()
    vecs, rows, roots = build_sample(mgr)
    mgr.dump(tmp_path / "s.npz", roots)
    other = Manager()
    c, a = other.declare([[("c", 6)], [("a", 11)]])  # different order, a' missing
    loaded = other.load(tmp_path / "s.npz")
    assert other.var_order()[:4] == ["c_0", "c_1", "c_2", "a_0"]
    vecs2 = [other.vector("a"), other.vector("a'"), other.vector("c")]
    np.testing.assert_array_equal(other.to_tuples(loaded["u"], vecs2), np.unique(rows, axis=0))
    bad = Manager()
    bad.declare([[("a", 12)]])
    with pytest.raises(ParameterError):
        bad.load(tmp_path / "s.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a file")
    with pytest.raises(ParameterError):
        Manager().load(tmp_path / "junk.npz")
    np.savez(tmp_path / "partial.npz", format_version=np.int64(1))
    with pytest.raises(ParameterError):
        Manager().load(tmp_path / "partial.npz")
    np.savez(tmp_path / "future.npz", format_version=np.int64(99))
    with pytest.raises(ParameterError):
        Manager().load(tmp_path / "future.npz")


def test_dump_layout(tmp_path):
    # the saved node table lists children before parents (load builds in one forward pass)
    from ncsbdd.bdd import FORMAT_VERSION, dump

    mgr = Manager()
    vecs, rows, roots = build_sample(mgr)
    mgr.dump(tmp_path / "s.npz", roots)
    with np.load(tmp_path / "s.npz") as z:
        data = {k: z[k] for k in z.files}
    assert int(data["format_version"]) == FORMAT_VERSION
    assert data["var_order"].tolist() == mgr.var_order()
    assert data["node_var"][0] == -1 and (data["node_var"][1:] >= 0).all()
    later = np.arange(1, len(data["node_var"]))
    assert (data["node_low"][1:] < later).all() and (data["node_high"][1:] < later).all()
    saved = dump.read(tmp_path / "s.npz")
    assert [v.name for v in saved.vectors] == ["a", "a'", "c"] and len(saved.nodes) == len(later)
    data["vector_bits"] = data["vector_bits"][::-1]
    np.savez(tmp_path / "corrupt.npz", **data)
    with pytest.raises(ParameterError, match="corrupt vector table"):
        Manager().load(tmp_path / "corrupt.npz")


def test_reorder_keeps_functions():
    mgr = Manager()
    vecs, rows, roots = build_sample(mgr)
    before = mgr.to_tuples(roots["u"], vecs)
    mgr.reorder()
    np.testing.assert_array_equal(mgr.to_tuples(roots["u"], vecs), before)
    assert mgr.count(roots["u"], vecs) == len(before)
    # building after a reorder still gives the same set
    assert mgr.from_tuples(vecs, rows) == roots["u"]
    assert mgr.total_nodes() > 0
    m2 = Manager(reordering=True)
    vecs2, rows2, roots2 = build_sample(m2)
    np.testing.assert_array_equal(m2.to_tuples(roots2["u"], vecs2), before)


@SETTINGS
@given(problems(max_vecs=3, max_size=10, max_rows=20))
def test_autoref_matches_cudd(problem):
    groups, rows = problem
    out = []
    for backend in ("cudd", "autoref"):
        mgr = Manager(backend=backend)
        assert mgr.backend == backend
        vecs = mgr.declare(groups)
        u = mgr.from_tuples(vecs, rows)
        v = mgr.exist(vecs[:1], u)
        if len(vecs) > 1:
            v = v | mgr.valid(vecs[-1])
        out.append((mgr.to_tuples(u, vecs), mgr.to_tuples(~u, vecs), mgr.to_tuples(v, vecs[1:]),
                    mgr.count(~u, vecs), mgr.node_count(u)))
    for x, y in zip(*out):
        np.testing.assert_array_equal(x, y)


def test_fallback_without_cudd(monkeypatch):
    monkeypatch.setitem(sys.modules, "dd.cudd", None)  # makes `import dd.cudd` fail
    with pytest.warns(RuntimeWarning, match="CUDD|cudd"):
        mgr = Manager()
    assert mgr.backend == "autoref"
    (a,) = mgr.declare([[("a", 5)]])
    assert mgr.count(mgr.valid(a), [a]) == 5
    with pytest.raises(ParameterError):
        Manager(backend="cudd")
    with pytest.raises(ParameterError):
        Manager(backend="buddy")


def test_cudd_is_default_and_quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert Manager().backend == "cudd"


def test_refusals_name_the_method_and_the_parameter():
    # every refusal is an NcsbddError (and a ValueError) that says which call and which argument
    mgr = Manager()
    (a,) = mgr.declare([[("a", 5)]])
    cases = [(lambda: mgr.vector("nope"), "Manager.vector", "name"),
             (lambda: mgr.var("b_0"), "Manager.var", "bit"),
             (lambda: mgr.equal_const(a, 8), "Manager.equal_const", "value"),
             (lambda: mgr.from_tuples([a], [[5]]), "Manager.from_tuples", "values"),
             (lambda: mgr.to_tuples(mgr.true, [BitVector("b", 5)]), "Manager.to_tuples", "vectors"),
             (lambda: Manager(backend="buddy"), "Manager", "backend")]
    for call, owner, parameter in cases:
        with pytest.raises(NcsbddError) as info:
            call()
        assert isinstance(info.value, ValueError)
        assert (info.value.owner, info.value.parameter) == (owner, parameter)
        assert str(info.value).startswith(f"{owner}: {parameter}: ")


def test_dd_is_imported_in_one_module():
    # STYLE.md: one module imports dd; rows and counts over node tables are plain numpy
    import ast
    import re
    from pathlib import Path

    import ncsbdd

    root = Path(ncsbdd.__file__).parent
    importers = set()
    for path in root.rglob("*.py"):
        text = path.read_text()
        if not re.search(r"\bdd\b", text):  # no import of dd without the word: skip the parse
            continue
        for node in ast.walk(ast.parse(text)):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level else []
            if any(n == "dd" or n.startswith("dd.") for n in names):
                importers.add(path.relative_to(root).as_posix())
    assert importers == {"bdd/manager.py"}


def test_leading_zeros_are_exact_next_to_powers_of_two():
    from ncsbdd.bdd.rows import _clz64  # exact where float64 rounds up to the next power of two

    values = sorted({v % 2 ** 64 or 1 for k in range(65) for v in ((1 << k) - 1, 1 << k, (1 << k) + 1)})
    x = np.array(values, dtype=np.uint64)
    assert _clz64(x).tolist() == [64 - v.bit_length() for v in values]


def test_a_row_wider_than_the_walk_round_trips():
    import ncsbdd.bdd.rows as bulk  # the trie walk recurses per bit: wide rows go level by level

    mgr = Manager()
    vecs = mgr.declare([[(f"w{j}", 2 ** 62) for j in range(15)]])
    assert sum(v.width for v in vecs) > bulk.WALK_BITS
    values = np.random.default_rng(0).integers(0, 2 ** 62, size=(1, 15))
    np.testing.assert_array_equal(mgr.to_tuples(mgr.from_tuples(vecs, values), vecs), values)


@pytest.mark.parametrize("rows", [1, 3, 300, 30_000])
def test_every_way_of_reducing_gives_the_same_bdd(rows, monkeypatch):
    import ncsbdd.bdd.rows as bulk  # few rows: a trie walk; levels of few nodes: one sort; of many: dense tables

    mgr = Manager()
    vecs = mgr.declare([[("x", 200), ("y", 90)], [("z", 37)]])
    values = np.random.default_rng(rows).integers(0, [200, 90, 37], size=(rows, 3))
    ways = {"dense tables": (0, 0), "one sort": (0, 1 << 40)}
    if rows <= 300:
        ways["trie walk"] = (1 << 40, 0)
    built = []
    for few, small in ways.values():
        monkeypatch.setattr(bulk, "FEW_BITS", few)
        monkeypatch.setattr(bulk, "SMALL_LEVEL", small)
        built.append(mgr.from_tuples(vecs, values))
    assert all(u == built[0] for u in built)
    np.testing.assert_array_equal(mgr.to_tuples(built[0], vecs), np.unique(values, axis=0))


@given(problems(max_vecs=4, max_size=12, max_rows=40), st.sampled_from(["cudd", "autoref"]))
@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_to_indices_is_the_mixed_radix_of_to_tuples(problem, backend):
    """`to_indices` (paths carrying their partial index, in pieces) against the rows of
    `to_tuples` read as mixed-radix numbers, on a set, its complement within the valid codes
    (complemented edges, skipped levels) and the vectors reversed, in small pieces and whole,
    cut at every height (the subfunctions below the cut enumerated once)."""
    from ncsbdd.bdd import rows as rows_mod

    groups, rows = problem
    mgr = Manager(backend=backend)
    vecs = mgr.declare(groups)
    u = mgr.from_tuples(vecs, rows)
    valid = mgr.true
    for v in vecs:
        valid &= mgr.valid(v)
    chunk, limit = rows_mod.FLAT_CHUNK, rows_mod.SUFFIX_LIMIT
    try:
        for f, order, pieces in ((u, vecs, 2), (~u & valid, vecs, 300), (~u & valid, vecs[::-1], 300)):
            rad = np.cumprod([1, *[v.size for v in order[:0:-1]]])[::-1]
            want = np.sort(mgr.to_tuples(f, order) @ rad.astype(np.int64))
            for rows_mod.FLAT_CHUNK, rows_mod.SUFFIX_LIMIT in ((pieces, 0), (pieces, 20), (chunk, 200), (chunk, limit)):
                got = mgr.to_indices(f, order)
                assert got.dtype == np.int64
                np.testing.assert_array_equal(got, want)
    finally:
        rows_mod.FLAT_CHUNK, rows_mod.SUFFIX_LIMIT = chunk, limit
