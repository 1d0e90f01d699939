"""Controllers that leave the lab (issue 26): determinization, the exact tree, the determinized
BDD, the generated C and Python, SCOTS's .scs, the `export` verb.

Each compact form is checked against the library on every winning entry, and against a
brute-force reading where one is cheap (the rules by their definitions, the tree by a walk in
plain Python, the C's state update by `next_entry` at every entry, input and hold count).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import ncsbdd as nb
from ncsbdd.controller import codegen, scots
from ncsbdd.controller.determinize import determinize
from ncsbdd.controller.export import choose, determinized_bdd, export, maximal_bdd, table
from ncsbdd.controller.tree import LEAF, build_tree
from ncsbdd.errors import NcsbddError, ParameterError, ProblemFileError
from conftest import LOOPS

ROOT = Path(__file__).resolve().parent.parent

GROWTH = """
plant lin {
    state x1 in [-1, 1]
    state x2 in [-1, 1]
    input u1 in [-1, 1]
    input u2 in [-0.5, 0.5]
    der x1 = x2 + 0.2*u2
    der x2 = -x1 - 0.5*x2 + u1
    abstraction = growth_bound
}
NETWORK
quantize {
    state = 0.2
    input = 0.5
}
reach home over x1, x2 { target [-0.5, 0.5] x [-0.5, 0.5] }
synthesize { spec = home }
"""
IDEAL = "network {\n    ideal\n    sampling = 0.3\n}"
NCS = """network {
    sampling  = 0.3
    bandwidth = 1000
    compute   = [0.01, 0.02]
    delay     = [0.1, 0.2]
    wait_max  = 0.02
}"""


def _growth(network: str):
    from ncsbdd.spec.parser import parse_problem
    problem = nb.problem.from_problem_file(parse_problem(GROWTH.replace("NETWORK", network), "lin.ncs"))
    return problem, nb.synthesize(nb.abstract(problem, backend="explicit"))


@pytest.fixture(scope="module")
def concise():
    """Loop a at 0.1 x 2.5 tracking three points (DESIGN.md Sec. 9's example): N = 1..3, 5 inputs."""
    f = lambda x, u: np.stack([x[:, 1], -5 * np.sin(x[:, 0]) - 4 * x[:, 1] + u[:, 0]], axis=1)
    plant = nb.Plant(f, states=nb.Box([-math.pi / 3, -1], [math.pi / 3, 1], closed=False),
                     inputs=nb.Box([-5], [5]), state_names=("x1", "x2"), input_names=("u",))
    net = nb.Network(sampling=0.2, bandwidth=1000, compute=(0.001, 0.01), delay=(0.05, 0.12), wait_max=0.1)
    problem = nb.Problem(plant, net, mu_x=0.1, mu_u=2.5)
    ctrl = nb.synthesize(nb.abstract(problem, backend="explicit"), nb.trajectory("x1", [0.5, 0.4, 0.3]),
                         spec_precision=0.15)
    assert ctrl.winning > 0
    return problem, ctrl


@pytest.fixture(scope="module")
def ideal():
    return _growth(IDEAL)


@pytest.fixture(scope="module")
def ncs():
    return _growth(NCS)


# ---- the table and the rules ------------------------------------------------------------------

def test_table_rows_are_the_entries_with_their_inputs(concise, ideal):
    _, ctrl = concise
    tab = table(ctrl)
    assert tab.rows == tab.entries == ctrl.key.size and tab.names == ("n", "x0", "x1", "a0", "b0", "p")
    for i in np.random.default_rng(0).choice(tab.rows, 50, replace=False):
        n, xi, a, b, p = (int(v) for v in ctrl.decode(ctrl.key[i]))
        k = ctrl.grid_x.unflat(np.array([xi]))[0] - ctrl.grid_x.k_lo
        assert tab.x[i].tolist() == [n, *k, a, b, p]
        assert np.array_equal(np.flatnonzero(tab.enabled[i]), ctrl.enabled_inputs(int(i)))
    _, g = ideal
    gt = table(g)
    # a reach game's inputs do not depend on the spec state: one row per cell, the inputs
    # enabled at every entry of the cell
    assert gt.dropped_q and gt.names == ("x0", "x1") and gt.entries == g.entries.size
    assert gt.rows == np.unique(g.entries % g.n_s).size > 100
    for e in range(0, g.entries.size, 7):
        assert set(np.flatnonzero(gt.enabled[gt.row_of[e]])) <= set(g.enabled_inputs(e))


def test_rules_by_their_definitions(concise):
    _, ctrl = concise
    tab = table(ctrl)
    uk, up = tab.u_k(), tab.u_points()
    first, near = choose(tab, "first"), choose(tab, "nearest-held")
    norm, shared = choose(tab, "min-norm"), choose(tab, "most-shared")
    for i in range(0, tab.rows, 97):
        opts = np.flatnonzero(tab.enabled[i])
        assert first[i] == opts[0]
        assert near[i] == ctrl.choose(i)  # the library's own deterministic choice
        assert norm[i] == min(opts, key=lambda u: (np.linalg.norm(up[u]), u))
    assert np.all(tab.enabled[np.arange(tab.rows), shared])
    # the greedy cover: the first input serves the most rows
    top = np.argmax(tab.enabled.sum(axis=0))
    assert np.all(shared[tab.enabled[:, top]] == top)
    assert np.unique(shared).size <= np.unique(first).size
    with pytest.raises(ParameterError, match="rule"):
        determinize(tab.enabled, "random")
    assert uk.shape == (ctrl.grid_u.size, 1)


def test_nearest_held_needs_a_held_input(ideal):
    with pytest.raises(ParameterError, match="held"):
        choose(table(ideal[1]), "nearest-held")



def test_any_representation_exports_the_same_table(concise, tmp_path):
    """The BDD backend's controller gives the explicit one's table; an on-the-fly strategy
    (one input per explored entry) exports too, checked the same way."""
    problem, ctrl = concise
    bdd = nb.synthesize(nb.abstract(problem, backend="bdd"), ctrl.spec, spec_precision=ctrl.theta_s)
    a, b = table(ctrl), table(bdd)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.enabled, b.enabled)
    assert export(bdd, "bdd", tmp_path / "bdd.npz").mismatches == 0
    x0 = ctrl.grid_x.points(ctrl.initial_points()[:1])[0]
    lazy = nb.synthesize(problem, ctrl.spec, spec_precision=ctrl.theta_s, lazy=True, x0=x0)
    lt = table(lazy)
    assert lt.rows > 0 and lt.entries + lt.idle == lazy.key.size
    assert np.array_equal(np.argmax(lt.enabled, axis=1), lazy.choice[lazy.choice >= 0])
    assert export(lazy, "python", tmp_path / "lazy.py").mismatches == 0

# ---- the tree ---------------------------------------------------------------------------------

def _walk(tree, row) -> int:
    """The tree walked in plain Python, node by node (the check of `predict`)."""
    i = 0
    while tree.feature[i] != LEAF:
        i = i + 1 if row[tree.feature[i]] <= tree.threshold[i] else tree.right[i]
    return int(tree.threshold[i])


def test_tree_is_exact_on_every_row(concise, ideal):
    for ctrl in (concise[1], ideal[1]):
        tab = table(ctrl)
        tree = build_tree(tab.x, tab.enabled, tab.names, keep_options=True)
        answer = tree.predict(tab.x)
        assert np.all(tab.enabled[np.arange(tab.rows), answer])
        assert [_walk(tree, r) for r in tab.x[::11].tolist()] == answer[::11].tolist()
        leaves = tree.feature == LEAF
        assert tree.leaves + tree.inner == tree.nodes and leaves.sum() == tree.inner + 1
        assert np.all(tree.options[leaves].any(axis=1))
        # determinized labels: the tree answers exactly the chosen input
        pick = choose(tab, "most-shared")
        one = np.zeros_like(tab.enabled)
        one[np.arange(tab.rows), pick] = True
        assert np.array_equal(build_tree(tab.x, one, tab.names).predict(tab.x), pick)


def test_pruning_keeps_the_tree_exact_and_never_larger(ideal, concise, monkeypatch):
    import ncsbdd.controller.tree as tree_module
    for ctrl in (ideal[1], concise[1]):
        tab = table(ctrl)
        pruned = build_tree(tab.x, tab.enabled, tab.names, keep_options=True)
        monkeypatch.setattr(tree_module, "LIFT_MAX", 0)
        grown = build_tree(tab.x, tab.enabled, tab.names)
        monkeypatch.undo()
        assert pruned.nodes <= grown.nodes
        for tree in (pruned, grown):
            assert np.all(tab.enabled[np.arange(tab.rows), tree.predict(tab.x)])
        # a leaf's inputs serve every row that reaches it
        leaf_of = np.zeros(tab.rows, dtype=np.int64)
        for r, row in enumerate(tab.x.tolist()):
            i = 0
            while pruned.feature[i] != LEAF:
                i = i + 1 if row[pruned.feature[i]] <= pruned.threshold[i] else pruned.right[i]
            leaf_of[r] = i
        assert np.all(tab.enabled >= pruned.options[leaf_of]) and pruned.options[leaf_of].any(axis=1).all()


def test_lookahead_keeps_the_tree_exact_and_never_larger_than_the_greedy(ideal, concise):
    for ctrl in (ideal[1], concise[1]):
        tab = table(ctrl)
        greedy = build_tree(tab.x, tab.enabled, tab.names, lookahead=0)
        looked = build_tree(tab.x, tab.enabled, tab.names)
        assert looked.nodes <= greedy.nodes
        for tree in (greedy, looked):
            got = [_walk(tree, r) for r in tab.x.tolist()]  # every row, walked in plain Python
            assert np.all(tab.enabled[np.arange(tab.rows), got])


def _brute_min_leaves(x, allowed) -> int:
    """1, 2 or 3 (meaning more): the fewest leaves of an exact tree, by trying every split."""
    def leaf(rows):
        return allowed[rows].all(axis=0).any()
    rows = np.arange(x.shape[0])
    if leaf(rows):
        return 1
    for f in range(x.shape[1]):
        for t in np.unique(x[:, f])[:-1]:
            left = x[:, f] <= t
            if leaf(rows[left]) and leaf(rows[~left]):
                return 2
    return 3


def test_tree_on_random_tables_with_dont_cares_is_exact_and_finds_the_small_optimum():
    """Random sparse tables (the cells absent are don't-cares) and admissible sets: the tree
    answers an admissible input at every row (a walk in plain Python), and where one leaf or
    one split suffices (brute force over every split) the tree is that small."""
    rng = np.random.default_rng(7)
    small = 0
    for trial in range(20):
        f, n_u = int(rng.integers(1, 4)), int(rng.integers(2, 9))
        x = np.unique(rng.integers(0, 7, size=(int(rng.integers(2, 60)), f)), axis=0)
        allowed = rng.random((x.shape[0], n_u)) < rng.uniform(0.2, 0.9)
        if trial % 3 == 0:  # regions: the inputs follow a threshold on one coordinate
            allowed[:] = False
            allowed[:, 0] = x[:, 0] <= 3
            allowed[:, 1] = x[:, 0] >= 2
        allowed[np.arange(x.shape[0]), rng.integers(0, n_u, x.shape[0])] |= ~allowed.any(axis=1)
        tree = build_tree(x, allowed, [f"c{i}" for i in range(f)], keep_options=True)
        got = np.array([_walk(tree, r) for r in x.tolist()])
        assert np.all(allowed[np.arange(x.shape[0]), got]) and np.array_equal(got, tree.predict(x))
        best = _brute_min_leaves(x, allowed)
        if best < 3:
            small += 1
            assert tree.leaves == best
    assert small >= 5  # the optimum check ran


def test_tree_refuses_rows_without_a_common_input():
    x = np.array([[0, 0], [0, 0]])
    with pytest.raises(ParameterError, match="common input"):
        build_tree(x, np.array([[True, False], [False, True]]), ("a", "b"))


def test_a_wrong_tree_is_caught_by_the_check(concise, tmp_path):
    """The export's check is not vacuous: a tree with one leaf changed answers wrongly."""
    _, ctrl = concise
    tab = table(ctrl)
    tree = build_tree(tab.x, tab.enabled, tab.names)
    leaf = int(np.flatnonzero(tree.feature == LEAF)[0])
    bad_thr = tree.threshold.copy()
    served = tree.predict(tab.x) == tree.threshold[leaf]
    bad_thr[leaf] = next(u for u in range(ctrl.grid_u.size)
                         if not tab.enabled[np.flatnonzero(served)[:1], u].all())
    bad = type(tree)(tree.names, tree.feature, bad_thr, tree.right)
    answer = bad.predict(tab.x)
    assert np.sum(~tab.enabled[np.arange(tab.rows), answer]) > 0


# ---- BDDs -------------------------------------------------------------------------------------

def test_determinized_bdd_holds_exactly_the_chosen_pairs(concise):
    _, ctrl = concise
    tab = table(ctrl)
    pick = choose(tab, "first")
    mgr, f, vecs, u = determinized_bdd(tab, pick)
    rows = mgr.to_tuples(f, [*vecs, u])
    assert rows.shape[0] == tab.rows
    want = np.column_stack([tab.x, pick])
    assert np.array_equal(np.unique(rows, axis=0), np.unique(want, axis=0))
    assert maximal_bdd(tab) >= 1 and mgr.node_count(f) >= 1


# ---- C and Python -----------------------------------------------------------------------------

def _compiled(tmp_path, ctrl, rule="none", name="ctl"):
    tab = table(ctrl)
    pick = choose(tab, rule)
    allowed = tab.enabled if pick is None else np.eye(tab.grid_u.size, dtype=bool)[pick]
    tree = build_tree(tab.x, allowed, tab.names)
    src, hdr = codegen.c_source(tree, tab, name, header_name=f"{name}.h")
    (tmp_path / f"{name}.c").write_text(src)
    (tmp_path / f"{name}.h").write_text(hdr)
    return tab, tree, codegen.compile_c(tmp_path / f"{name}.c", tmp_path / f"{name}.so")


def test_generated_c_compiles_warning_free_and_answers_as_the_tree(concise, ideal, tmp_path):
    assert "-Werror" in codegen.CFLAGS and "-std=c99" in codegen.CFLAGS
    for j, (_, ctrl) in enumerate((concise, ideal)):
        tab, tree, lib = _compiled(tmp_path, ctrl, name=f"ctl{j}")
        got = lib.control_all(tab.x)
        assert np.array_equal(got, tree.predict(tab.x))
        assert np.all(tab.enabled[np.arange(tab.rows), got])
        assert lib.control(tab.x[0]) == got[0]


def test_generated_c_state_update_is_next_entry(concise, tmp_path):
    """At every fifth winning entry, for every enabled input and hold count: the C's next
    state is the library's `next_entry`, the first sample given as the library predicts it."""
    _, ctrl = concise
    tab, _, lib = _compiled(tmp_path, ctrl, rule="nearest-held")
    gx = ctrl.grid_x
    checked = lost = 0
    for i in range(0, tab.rows, 5):
        for u in np.flatnonzero(tab.enabled[i]):
            for n in range(ctrl.n_min, ctrl.n_max + 1):
                xi = ctrl.next_sample(i, int(u), n)
                want = ctrl.next_entry(i, int(u), n, xi) if xi >= 0 else -1
                k = (gx.unflat(np.array([xi]))[0] - gx.k_lo) if xi >= 0 else np.full(gx.dim, -1)
                got = lib.next(tab.x[i], k, int(u), n)
                if want < 0:
                    assert got is None
                    lost += 1
                else:
                    assert got == tab.x[want].tolist()
                checked += 1
    assert checked > 300 and lost < checked
    assert lib.next(tab.x[0], [0] * gx.dim, 0, ctrl.n_max + 1) is None


def test_generated_c_update_of_a_growth_ncs(ncs, tmp_path):
    _, ctrl = ncs
    tab, _, lib = _compiled(tmp_path, ctrl)
    assert tab.names == ("x0", "x1", "b0", "b1")
    row = tab.x[0]
    got = lib.next(row, [1, 2], 7, ctrl.n_min)
    assert got == [1, 2, *(tab.grid_u.unflat(np.array([7]))[0] - tab.grid_u.k_lo)]
    assert lib.next(row, [1, 99], 7, ctrl.n_min) is None


def test_generated_python_is_the_c(concise, tmp_path):
    _, ctrl = concise
    r = export(ctrl, "python", tmp_path / "ctl.py")
    assert r.mismatches == 0 and r.entries == ctrl.key.size
    from ncsbdd.controller.export import _import
    mod = _import(tmp_path / "ctl.py")
    tab, _, lib = _compiled(tmp_path, ctrl)
    rng = np.random.default_rng(1)
    for i in rng.choice(tab.rows, 200, replace=False):
        e = tab.x[i].tolist()
        assert mod.control(e) == lib.control(e)
        u = mod.control(e)
        for n in range(ctrl.n_min, ctrl.n_max + 1):
            k = mod.quantize(list(ctrl.grid_x.points(ctrl.grid_x.unflat(np.array([ctrl.next_sample(i, u, n)])))[0]))
            assert mod.next_state(e, k, u, n) == lib.next(e, k, u, n)
    assert mod.quantize([10.0, 0.0]) is None
    assert mod.input_value(0) == [-5.0]


# ---- SCOTS's .scs -----------------------------------------------------------------------------

def test_scots_ids_run_the_first_coordinate_fastest():
    g = nb.Grid(nb.Box([0, -1, 2], [1, 1, 2.5]), [0.5, 1, 0.5])
    flat = np.arange(g.size)
    k = g.unflat(flat) - g.k_lo
    want = k[:, 0] + g.shape[0] * (k[:, 1] + g.shape[1] * k[:, 2])
    assert np.array_equal(scots.scots_index(g, flat), want)
    assert np.array_equal(scots.ncsbdd_index(g, want), flat)


def test_scs_round_trip_and_scots_layout(ideal, tmp_path):
    _, ctrl = ideal
    for rule in ("none", "min-norm"):
        r = export(ctrl, "scs", tmp_path / f"c_{rule}.scs", rule=rule)
        assert r.mismatches == 0
        text = (tmp_path / f"c_{rule}.scs").read_text().splitlines()
        assert text[:3] == ["#SCOTS:v0.2", "#TYPE:STATICCONTROLLER", "#SCOTS:STATE_SPACE"]
        tab = table(ctrl)
        begin = text[text.index("#MATRIX:DATA") + 1]
        assert begin == f"#BEGIN:{ctrl.grid_x.size} {1 if rule != 'none' else ctrl.grid_u.size}"
        back = scots.read_scs(tmp_path / f"c_{rule}.scs")
        assert np.array_equal(back.cells, np.sort(ctrl.grid_x.flat(tab.x + ctrl.grid_x.k_lo)))
        order = np.argsort(ctrl.grid_x.flat(tab.x + ctrl.grid_x.k_lo))
        want = tab.enabled[order] if rule == "none" else np.eye(tab.grid_u.size, dtype=bool)[choose(tab, rule)[order]]
        assert np.array_equal(back.inputs, want)
    assert text[4:7] == ["#MEMBER:DIM", "2", "#VECTOR:ETA"] and text[8] == "0.20000000000000001"


def test_scs_reader_reads_scots_one_input_form_and_refuses_garbage(tmp_path):
    grid = ["#TYPE:UNIFORMGRID", "#MEMBER:DIM", "1", "#VECTOR:ETA", "#BEGIN:1", "0.5", "#END",
            "#VECTOR:LOWER_LEFT", "#BEGIN:1", "-1", "#END", "#VECTOR:UPPER_RIGHT", "#BEGIN:1", "1", "#END"]
    lines = ["#SCOTS:v0.2", "#TYPE:STATICCONTROLLER", "#SCOTS:STATE_SPACE", *grid, "#SCOTS:INPUT_SPACE", *grid,
             "#TYPE:WINNINGDOMAIN", "#SCOTS:i (state) j_0 ... j_n (valid inputs)", "#MATRIX:DATA", "#BEGIN:5 1",
             "1 4", "3 0", "#END"]
    (tmp_path / "a.scs").write_text("\n".join(lines) + "\n")
    sc = scots.read_scs(tmp_path / "a.scs")
    assert sc.grid_x.shape == (5,) and sc.cells.tolist() == [1, 3]
    assert sc.inputs_at(1).tolist() == [4] and sc.inputs_at(3).tolist() == [0] and sc.inputs_at(2).size == 0
    (tmp_path / "b.scs").write_text("\n".join(lines).replace("#BEGIN:5 1", "#BEGIN:7 1") + "\n")
    with pytest.raises(ProblemFileError, match="b.scs.*5 states|7 states"):
        scots.read_scs(tmp_path / "b.scs")
    (tmp_path / "c.scs").write_text("hello\n")
    with pytest.raises(ProblemFileError, match="c.scs:1:1"):
        scots.read_scs(tmp_path / "c.scs")


# ---- export() and the CLI ---------------------------------------------------------------------

def test_export_every_format_checks_out(concise, ideal, tmp_path):
    for ctrl, formats in ((concise[1], ("python", "tree", "bdd")), (ideal[1], ("c", "tree", "bdd", "scs"))):
        for fmt in formats:
            r = export(ctrl, fmt, tmp_path / f"{id(ctrl)}.{fmt}")
            assert r.mismatches == 0 and r.bytes > 0 and r.entries == table(ctrl).entries, (fmt, r.summary())
            assert r.nodes > 0 or fmt == "scs"
    r = export(concise[1], "c", tmp_path / "x.c", rule="nearest-held")
    assert r.mismatches == 0 and r.info["object_bytes"] > 0
    with pytest.raises(NcsbddError, match="exists"):
        export(concise[1], "c", tmp_path / "x.c")
    with pytest.raises(ParameterError, match="state feedback"):
        export(concise[1], "scs", tmp_path / "x.scs")
    with pytest.raises(ParameterError, match="format"):
        export(concise[1], "xml", tmp_path / "x.xml")
    with pytest.raises(ParameterError, match="rule other than none"):
        export(concise[1], "bdd", tmp_path / "y.npz", rule="none")


def test_cli_export_json(ideal, tmp_path, capsys):
    from ncsbdd.cli import main
    ideal[1].save(tmp_path / "ctrl")
    code = main(["export", str(tmp_path / "ctrl"), "--format", "c", "--json"])
    out, _ = capsys.readouterr()
    data = json.loads(out)
    assert code == 0 and data["format"] == "c" and data["mismatches"] == 0
    assert {"entries", "nodes", "bytes"} <= set(data) and Path(data["path"]).with_suffix(".h").exists()
    assert main(["export", str(tmp_path / "ctrl"), "--format", "c"]) == 2  # exists, no --force
    assert "exists" in capsys.readouterr().err
    assert main(["export", str(tmp_path / "ctrl"), "--format", "bdd", "--determinize", "min-norm", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["determinize"] == "min-norm"


@LOOPS  # the tests that draw share one worker (matplotlib imported once)
def test_plot_inputs_draws_every_state_of_the_slice_by_its_input(ideal, tmp_path):
    from ncsbdd.plot import plot_inputs
    tab = table(ideal[1])
    pick = choose(tab, "min-norm")
    fig = plot_inputs(tab, pick, tmp_path / "slice.png")
    groups = fig.axes[0].collections
    assert (tmp_path / "slice.png").stat().st_size > 0
    assert len(groups) == np.unique(pick).size and sum(len(g.get_offsets()) for g in groups) == tab.rows
    pts = np.concatenate([g.get_offsets() for g in groups])
    want = tab.grid_x.points(tab.x + tab.grid_x.k_lo)
    assert np.allclose(np.unique(pts, axis=0), np.unique(want, axis=0))
    with pytest.raises(ParameterError, match="dims"):
        plot_inputs(tab, pick, dims=(0, 5))


# ---- the figures (heavy: python -m pytest -m heavy tests/test_export.py) --------------

SCOTS_FILE = Path("/work/shared/anchors/scots/vehicle.scs")


@pytest.mark.heavy
def test_scots_vehicle_tree_and_scots_own_file(tmp_path):
    """SCOTS's vehicle: the exact tree on all 48,158 winning cells at most half dtControl's 13,235
    nodes, 6,617 (measured: 6,219; the greedy alone 7,093); SCOTS's own file: its 48,018 cells are
    ours less the 140 target cells, each of its inputs one our maximal controller enables; our
    .scs reads back."""
    from ncsbdd.api import simulate
    from ncsbdd.controller.export import in_the_loop
    problem = nb.load(ROOT / "specs/scots_vehicle.ncs")
    ctrl = nb.synthesize(nb.abstract(problem, backend="explicit"))
    tab = table(ctrl)
    r = export(ctrl, "c", tmp_path / "vehicle.c")
    assert r.mismatches == 0 and r.rows == 48_158 and r.nodes <= 13_235 // 2
    assert export(ctrl, "scs", tmp_path / "vehicle.scs").mismatches == 0
    if not SCOTS_FILE.exists():
        pytest.skip("SCOTS's vehicle.scs is not on this machine")
    sc = scots.read_scs(SCOTS_FILE)
    ours = tab.grid_x.flat(tab.x + tab.grid_x.k_lo)
    pts = tab.grid_x.points(tab.x + tab.grid_x.k_lo)[:, :2]
    target = np.all((pts - 0.1 >= [9 - 1e-9, -1e-9]) & (pts + 0.1 <= [9.5 + 1e-9, 0.5 + 1e-9]), axis=1)
    assert target.sum() == 140 and sc.cells.size == 48_018
    assert np.array_equal(np.sort(ours[~target]), sc.cells)
    order = np.argsort(ours)
    rows = order[np.searchsorted(ours[order], sc.cells)]
    assert np.all((sc.inputs & tab.enabled[rows]).any(axis=1))
    looped = in_the_loop(ctrl, sc, tab)
    s = simulate(problem, looped, runs=200, seed=0).summary()
    assert s["violations"] == 0 and s["reached"] == 200
    assert np.isin(list(looped.__dict__.get("_fallback_cells", ())), ours[target]).all()


@pytest.mark.heavy
def test_generated_c_of_the_coarse_loop_a_in_the_closed_loop(tmp_path):
    """The coarse loop a's generated C (the tree of the maximal controller: it chooses other
    inputs than the library) decides every block of 1000 simulated runs: 0 violations."""
    from ncsbdd.api import simulate
    from ncsbdd.controller.export import in_the_loop
    problem = nb.load(ROOT / "specs/borri2012_loop_a_coarse.ncs")
    ctrl = nb.synthesize(nb.abstract(problem, backend="explicit"))
    r = export(ctrl, "c", tmp_path / "loop_a.c")
    assert r.mismatches == 0
    lib = codegen.compile_c(tmp_path / "loop_a.c", tmp_path / "loop_a.so")
    tab = table(ctrl)
    differs = np.sum(lib.control_all(tab.x) != choose(tab, "nearest-held"))
    assert differs > 0  # a controller of its own, not the library's choice replayed
    s = simulate(problem, in_the_loop(ctrl, lib, tab), runs=1000, seed=0).summary()
    assert s["runs"] == 1000 and s["violations"] == 0


def test_generated_c_drives_a_growth_controller_of_either_backend(ideal, tmp_path):
    """The C of the growth-bound controller (explicit table, and the BDD game's controller whose
    entry ids are keys) decides every step of closed-loop runs: all reach the target."""
    from ncsbdd.api import simulate
    from ncsbdd.controller.export import in_the_loop
    problem, ctrl = ideal
    bdd = nb.synthesize(nb.abstract(problem, backend="bdd"))
    for c in (ctrl, bdd):
        tab, _, lib = _compiled(tmp_path, c, name=f"g{type(c).__name__}")
        s = simulate(problem, in_the_loop(c, lib, tab), runs=20, seed=0).summary()
        assert s["violations"] == 0 and s["reached"] == 20
