"""The BDD backend's labels and product, built symbolically, against the enumerated product."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import ncsbdd as nb
from ncsbdd.bdd import Manager
from ncsbdd.spec import BoxLabel, PointLabel, persist, reach, safe, trajectory
from ncsbdd.synthesis import BddGame, build_product
from ncsbdd.synthesis.labels import domain_bdd, initial_bdd, label_bdd
from conftest import LOOPS, PENDULUM_SAFE, loop_a_problem, loop_b_problem
from test_synthesis import small_games

INF = math.inf


def grid_rows(grid):
    k = grid.all_k()
    return k - grid.k_lo


def test_box_is_the_conjunction_of_ranges():
    mgr = Manager()
    x, y = mgr.declare([[("x", 11), ("y", 6)]])
    u = mgr.box([x, y], [2, 1], [9, 4])
    rows = mgr.to_tuples(u, [x, y])
    expected = [[i, j] for i in range(2, 10) for j in range(1, 5)]
    assert rows.tolist() == expected
    assert mgr.box([x, y], [5, 1], [4, 4]) == mgr.false


def test_runs_is_the_mask():
    mgr = Manager()
    (x,) = mgr.declare([[("x", 13)]])
    mask = np.array([1, 1, 0, 1, 0, 0, 1, 1, 1, 0, 0, 0, 1], dtype=bool)
    assert mgr.to_tuples(mgr.runs(x, mask), [x])[:, 0].tolist() == np.flatnonzero(mask).tolist()
    assert mgr.runs(x, np.zeros(13, bool)) == mgr.false


labels = st.one_of(
    st.builds(lambda c, lo, w: BoxLabel(tuple(lo), tuple(l + v for l, v in zip(lo, w)),
                                        avoid=(((c, c), (c + 0.3, c + 0.2)),)),
              st.floats(-1, 1), st.lists(st.floats(-1.2, 1), min_size=2, max_size=2),
              st.lists(st.floats(0, 2), min_size=2, max_size=2)),
    st.builds(lambda p: PointLabel(tuple(p)), st.lists(st.floats(-1, 1), min_size=2, max_size=2)),
    st.just(BoxLabel((-INF, -INF), (INF, 0.0))),
)


@settings(max_examples=40, deadline=None)
@given(labels, st.sampled_from([0.1, 0.2, 0.25]), st.sampled_from([0.05, 0.1, 0.3]))
def test_label_bdd_is_label_contains_on_the_grid(label, mu, theta_s):
    grid = nb.Grid(nb.Box([-1, -0.7], [1, 0.9]), mu)
    mgr = Manager()
    x = mgr.declare([[("x0", grid.shape[0]), ("x1", grid.shape[1])]])
    got = mgr.to_tuples(label_bdd(mgr, x, grid, [0, 1], label, theta_s) & domain_bdd(mgr, x, grid), x)
    inside = label.contains(grid.points(grid.all_k()), theta_s)
    assert got.tolist() == grid_rows(grid)[inside].tolist()


def test_initial_bdd_is_the_initial_mask():
    problem = loop_a_problem(mu_x=0.1, mu_u=2.5)
    mgr = Manager()
    gx = problem.grid_x
    x = mgr.declare([[(f"x{d}", s)] for d, s in enumerate(gx.shape)])
    got = mgr.to_tuples(initial_bdd(mgr, x, problem), x)
    assert got.tolist() == grid_rows(gx)[problem.initial_mask()].tolist()


def entry_keys(game, u):
    gx, d = game.model.problem.grid_x, game.model.problem.grid_x.dim
    rows = game.manager.to_tuples(u, game.entry_vectors)
    return np.sort(game.product.encode(rows[:, d + 2], gx.flat(rows[:, :d] + gx.k_lo), rows[:, d],
                                       rows[:, d + 1], rows[:, d + 3]))


def same_product(problem, spec, theta_s):
    model = nb.abstract(problem, backend="bdd")
    product = build_product(problem, model.arrays, spec, theta_s)
    game = BddGame.build(model, spec, theta_s)
    assert np.array_equal(entry_keys(game, game.close), product.key)
    assert np.array_equal(entry_keys(game, game.final), product.key[product.final])
    assert np.array_equal(entry_keys(game, game.accept), product.key[product.accept])
    assert game.product_states() == int(product.in_range.sum())
    n, xi, a, b, p = (np.asarray(c) for c in (product.n, product.xi, product.a, product.b, product.p))
    xi_next, tube_end, initial = game.product.per_entry(n, xi, a, b, p)
    assert np.array_equal(xi_next, product.xi_next) and np.array_equal(tube_end, product.tube_end)
    assert np.array_equal(initial, product.initial)
    return product.size


@pytest.mark.parametrize("make,spec,theta", [
    (loop_a_problem, trajectory("x1", [0.5, 0.4, 0.3, 0.2, 0.1, 0, -0.2]), 0.1),
    (loop_a_problem, reach(("x1", "x2"), [-0.2, -0.2], [0.2, 0.2], avoid=[([0.3, -0.1], [0.5, 0.2])]), 0.1),
    (loop_b_problem, trajectory(("z1", "z2"), [(0.5, 0.5), (0.4, 0.3), (0.3, 0.2)]), 0.15),
    (loop_b_problem, safe(("z1",), [-0.5], [0.6]), 0.1),
])
def test_symbolic_product_is_the_enumerated_one_on_coarse_loops(make, spec, theta):
    assert same_product(make(mu_x=0.1, mu_u=2.5), spec, theta) > 0


@pytest.mark.parametrize("first", [True, False])
def test_both_placements_of_the_inputs_give_the_enumerated_product_and_controller(first, monkeypatch):
    """`model.inputs_first` chooses where the hold count and inputs go (on top, the spec path
    right below them; else below the states, the spec path at the bottom): the product, the
    winning set and the strategy are the explicit backend's either way."""
    import ncsbdd.model

    monkeypatch.setattr(ncsbdd.model, "inputs_first", lambda problem: first)
    problem = loop_a_problem(mu_x=0.1, mu_u=2.5)
    spec = trajectory("x1", [0.5, 0.4, 0.3, 0.2, 0.1, 0, -0.2])
    assert same_product(problem, spec, 0.1) > 0
    model = nb.abstract(problem, backend="bdd")
    v, level = model.vars, model.manager.level_of
    assert (level(v.n.bits[0]) < level(v.x[0].bits[0])) == first
    assert (model.path_above is not None) == first
    bdd = nb.synthesize(model, spec, 0.1)
    table = nb.synthesize(nb.abstract(problem, backend="explicit"), spec, 0.1)
    assert np.array_equal(bdd.key, table.key) and bdd.winning > 0
    rows = np.arange(0, bdd.winning, max(1, bdd.winning // 300))
    assert all(np.array_equal(bdd.enabled_inputs(int(i)), table.enabled_inputs(int(i))) for i in rows)


def test_inputs_go_on_top_when_their_pairs_are_fewer_than_the_cells():
    from ncsbdd.model import inputs_first

    assert inputs_first(loop_a_problem(mu_x=0.04, mu_u=1.0))  # 11**2 < 53 * 50
    assert not inputs_first(loop_b_problem(mu_x=0.05, mu_u=0.05))  # 201**2 > 40 * 40


@settings(max_examples=16, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(small_games())
def test_symbolic_product_is_the_enumerated_one_on_random_games(game):
    problem, spec, theta = game
    same_product(problem, spec, problem.theta_s if theta is None else theta)


HEAVY = pytest.mark.heavy  # minutes each on 2 cores: `python -m pytest -m heavy`
SHIPPED = [pytest.param("borri2012_loop_a_coarse.ncs", "track_a", marks=HEAVY),
           pytest.param("borri2012_loop_b_coarse.ncs", "track_b", marks=LOOPS),
           pytest.param("pendulum_reach.ncs", "park", marks=HEAVY),
           pytest.param("pendulum_reach.ncs", "swing", marks=HEAVY),
           # heavy since this stop, for the default suite's 60 s: BDD == explicit stays in it on loop b
           # and on random small games (test_synthesis)
           pytest.param("pendulum_safe.ncs", "stay", marks=[PENDULUM_SAFE, HEAVY])]


#: the explicit side of the non-heavy entries, solved once per session (conftest): the same
#: controllers test_end_to_end, test_cli, test_fingerprint and test_executor use
SOLVED = {"borri2012_loop_b_coarse.ncs": "coarse_b", "pendulum_safe.ncs": "pendulum_safe"}


@pytest.mark.slow
@pytest.mark.parametrize("name,spec", SHIPPED)
def test_backends_agree_on_the_shipped_delta_gas_problems(name, spec, request):
    """Every shipped delta-GAS problem small enough for a full model (the paper's 1e8-point grids
    are for on-the-fly synthesis): same winning entries, ranks and inputs on both backends."""
    from pathlib import Path
    if name in SOLVED:
        solved = request.getfixturevalue(SOLVED[name])
        problem, explicit = solved[0], solved[-1]
        assert explicit.spec == problem.specs[spec]  # the file's own spec, as solved there
        bdd = (request.getfixturevalue("coarse_b_bdd") if name == "borri2012_loop_b_coarse.ncs"
               else nb.synthesize(nb.abstract(problem, backend="bdd"), spec))
        c = [explicit, bdd]
    else:
        problem = nb.load(Path(__file__).parent.parent / "specs" / name)
        c = [nb.synthesize(nb.abstract(problem, backend=b), spec) for b in ("explicit", "bdd")]
    assert type(c[0]).__name__ == "TableController" and type(c[1]).__name__ == "BddController"
    assert np.array_equal(c[0].key, c[1].key) and np.array_equal(c[0].rank, c[1].rank)
    assert np.array_equal(c[0].enabled_table, c[1].enabled_table)
    assert c[0].initial_winning == c[1].initial_winning
    assert c[0].info["product_states"] == c[1].info["product_states"]


def frontier_and_full(problem, spec, theta_s):
    """The concise BDD game by frontier (`BddGame.touching`, every loop of `fixpoint.LOOPS`)
    and with the full `among`, on the same game: the same winning set, layers and controller;
    each attractor layer from the second on touches the one before."""
    from ncsbdd.synthesis import fixpoint

    game, kind = BddGame.build(nb.abstract(problem, backend="bdd"), spec, theta_s), spec.kind
    out = []
    for frontier in ((), fixpoint.LOOPS):
        game.frontier = frontier
        win, layers = fixpoint.solve(game, kind)
        out.append((win, layers, fixpoint.strategy(game, layers, kind)))
        if frontier and kind in ("final", "accept"):
            for prev, layer in zip(layers[1:], layers[2:]):
                assert (layer & ~game.touching(prev)) == game.false
    (win, layers, ctrl), (win_f, layers_f, ctrl_f) = out
    assert win == win_f and ctrl == ctrl_f and len(layers) == len(layers_f)
    assert all(a == b for a, b in zip(layers, layers_f))
    return game.manager.count(win, game.entry_vectors)


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(small_games())
def test_frontier_is_the_full_game_on_random_concise_games(game):
    problem, spec, theta = game
    frontier_and_full(problem, spec, problem.theta_s if theta is None else theta)


@HEAVY
@pytest.mark.parametrize("make,spec,theta", [
    (loop_a_problem, reach(("x1", "x2"), [-0.2, -0.2], [0.2, 0.2], avoid=[([0.3, -0.1], [0.5, 0.2])]), 0.1),
    (loop_b_problem, safe(("z1",), [-0.5], [0.6]), 0.1),
    (loop_b_problem, persist(("z1", "z2"), (-0.6, -0.6), (0.6, 0.6)), 0.1),
])
def test_frontier_is_the_full_game_on_coarse_loops(make, spec, theta):
    assert frontier_and_full(make(mu_x=0.1, mu_u=2.5), spec, theta) > 0


def old_readback(game, layers):
    """The BDD controller's entries read back as rows (`to_tuples` per layer, keys, a sort)
    and their per-entry data from the columns: what `_bdd_entries` did before it read keys."""
    gx, d = game.model.problem.grid_x, game.model.problem.grid_x.dim
    per_layer = [game.manager.to_tuples(layer, game.entry_vectors) for layer in layers]
    rows = np.concatenate(per_layer)
    n, xi, a, b, p = rows[:, d + 2], gx.flat(rows[:, :d] + gx.k_lo), rows[:, d], rows[:, d + 1], rows[:, d + 3]
    key = game.product.encode(n, xi, a, b, p)
    rank = np.concatenate([np.full(len(r), k, dtype=np.int64) for k, r in enumerate(per_layer)])
    order = np.argsort(key)
    xi_next, tube_end, initial = game.product.per_entry(*(c[order] for c in (n, xi, a, b, p)))
    ends, one_row = np.unique(tube_end, return_inverse=True)
    return key[order], rank[order], xi_next, tube_end, np.flatnonzero(initial), ends, one_row


def same_readback(problem, spec, theta_s, chunk=None, explicit=False):
    """The read-back by keys (`_bdd_entries`, `_per_entry` in pieces of `chunk`) against the old
    one by rows, and (`explicit`) the BDD controller's arrays against the explicit one's."""
    from ncsbdd.synthesis import concise, fixpoint

    model = nb.abstract(problem, backend="bdd")
    game = BddGame.build(model, spec, theta_s)
    win, layers, enabled, _ = fixpoint.run(game, spec.kind, "", True)
    key, rank, _ = concise._bdd_entries(game, layers, enabled)
    saved = concise.ENTRY_CHUNK
    try:
        concise.ENTRY_CHUNK = chunk or saved
        xi_next, tube_end, initial = concise._per_entry(game.product, key)
    finally:
        concise.ENTRY_CHUNK = saved
    ends, one_row = concise._unique_inverse(tube_end, model.arrays.n_x)
    for got, want in zip((key, rank, xi_next, tube_end, initial, ends, one_row), old_readback(game, layers)):
        assert np.array_equal(got, want)
    assert key.dtype == np.int64 and all(c.dtype == concise.INDEX for c in (rank, xi_next, tube_end, one_row))
    if not explicit:
        return len(layers), key.size
    c = [nb.synthesize(nb.abstract(problem, backend=b), spec, theta_s) for b in ("explicit", "bdd")]
    for name in ("key", "rank", "xi_next", "one_row", "one_rows", "initial_entries"):
        x, y = getattr(c[0], name), getattr(c[1], name)
        assert x.dtype == y.dtype and np.array_equal(x, y), name
    assert c[0].info["winning"] == c[0].winning == c[1].winning == c[1].info["winning"]
    return len(layers), key.size


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(small_games(), st.sampled_from([None, 7]))
def test_readback_by_keys_is_the_readback_by_rows_on_random_games(game, chunk):
    problem, spec, theta = game
    same_readback(problem, spec, problem.theta_s if theta is None else theta, chunk)


def test_readback_by_keys_is_the_readback_by_rows_on_a_reach_game():
    spec = reach(("x1", "x2"), [-0.2, -0.2], [0.2, 0.2], avoid=[([0.3, -0.1], [0.5, 0.2])])
    layers, winning = same_readback(loop_a_problem(mu_x=0.1, mu_u=2.5), spec, 0.1, chunk=1000, explicit=True)
    assert layers > 2 and winning > 1000
