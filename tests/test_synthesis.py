"""Games on hand-made tiny models with answers derived by hand, and the two solvers cross-checked."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import ncsbdd as nb
from ncsbdd.abstraction import tubes_from_step
from ncsbdd.spec import Automaton, BoxLabel, reach, safe, trajectory
from conftest import loop_a_problem, loop_b_problem

INF = math.inf


def line_problem(delay_max=0.6):
    """x in {0..4}, u in {0, 1}, tau = 1 and N in {1, 2} (N = 1 only for `delay_max < 0.49`)."""
    plant = nb.Plant(lambda x, u: np.zeros_like(x), nb.Box([0], [4]), nb.Box([0], [1]), ("x",), ("u",))
    net = nb.Network(sampling=1.0, bandwidth=1000, compute=(0.01, 0.01), delay=(0.0, delay_max))
    problem = nb.Problem(plant, net, mu_x=1.0, mu_u=1.0, initial_input=[0])
    assert (problem.n_min, problem.n_max) == ((1, 2) if delay_max >= 0.5 else (1, 1))
    return problem


def line_model(move, backend, delay_max=0.6):
    """The model of `F(x, u) = move(x, u)` (flat indices; -1 outside), on a backend."""
    problem = line_problem(delay_max)
    x, u = np.meshgrid(np.arange(5), np.arange(2), indexing="ij")
    step = np.asarray(move(x, u))
    step = np.where((step >= 0) & (step <= 4), step, -1).astype(np.int32)
    return nb.ConciseModel(problem, tubes_from_step(problem, step, 0.0), backend)


STAY_OR_RIGHT = staticmethod(lambda x, u: x + u)
ALWAYS_RIGHT = staticmethod(lambda x, u: x + 1 + u)


def entries(ctrl):
    n, xi, a, b, p = ctrl.decode(ctrl.key)
    return {(int(x), int(aa), int(bb), int(nn), ctrl.path_name(int(pp))) for x, aa, bb, nn, pp in zip(xi, a, b, n, p)}


def tube_end(xi, b, n):  # F(x, u) = x + u
    return xi if n == 1 else xi + b


def all_states():
    return [(xi, a, b, n) for xi in range(5) for a in range(2) for b in range(2) for n in (1, 2)
            if tube_end(xi, b, n) <= 4]


BACKENDS = ["explicit", "bdd"]


@pytest.mark.parametrize("backend", BACKENDS)
def test_safety_hand_solved(backend):
    model = line_model(lambda x, u: x + u, backend)
    ctrl = nb.synthesize(model, safe("x", [0], [3]))
    # winning: tube inside [0, 3] and the next first sample x_N + b inside too (then u = 0 holds)
    expected = {(xi, a, b, n, ",".join(["safe"] * n)) for xi, a, b, n in all_states()
                if tube_end(xi, b, n) <= 3 and tube_end(xi, b, n) + b <= 3}
    assert entries(ctrl) == expected
    assert ctrl.initial_winning == 4  # x0 in 0..3 with a0 = 0


@pytest.mark.parametrize("backend", BACKENDS)
def test_safety_hand_solved_empty(backend):
    ctrl = nb.synthesize(line_model(lambda x, u: x + 1 + u, backend), safe("x", [0], [3]))
    assert entries(ctrl) == set() and ctrl.initial_winning == 0


@pytest.mark.parametrize("backend", BACKENDS)
def test_robustness_an_input_good_for_one_hold_count_only_is_not_enabled(backend):
    ctrl = nb.synthesize(line_model(lambda x, u: x + u, backend), safe("x", [0], [3]))
    # at (2, 0, 0, 1): u = 1 leads to (3, 0, 1, 1) when N' = 1 (xi' = x_N + u = 3, then 3 + 1
    # leaves with N'' = 2), and to (2, 0, 1, 2), whose tube (2, 3) is followed by 4, when N' = 2
    assert (2, 0, 1, 1, "safe") in entries(ctrl)
    assert (2, 0, 1, 2, "safe,safe") not in entries(ctrl)
    i = ctrl.entry(2, 0, 0, 1, ctrl.path_index("safe"))
    assert i >= 0
    assert ctrl.enabled_table[i].tolist() == [True, False]
    assert ctrl.inputs([2.0], [0.0], [0.0], 1, "safe").tolist() == [[0.0]]


@pytest.mark.parametrize("backend", BACKENDS)
def test_hold_count_one_the_input_acts_at_once(backend):
    # N = 1 only: xi' = F(xi, u) = xi + u (DESIGN.md Sec. 4), so u = 0 keeps every xi <= 3, whatever
    # b is. The paper's rule xi' = xi + b would also need xi + b <= 3 (10 of these 16 entries).
    ctrl = nb.synthesize(line_model(lambda x, u: x + u, backend, delay_max=0.3), safe("x", [0], [3]))
    assert entries(ctrl) == {(xi, a, b, 1, "safe") for xi in range(4) for a in range(2) for b in range(2)}
    i = ctrl.entry(3, 0, 1, 1, ctrl.path_index("safe"))
    assert ctrl.enabled_table[i].tolist() == [True, False]  # at 3: u = 1 would step to 4 at once
    assert ctrl.next_entry(i, 0, 1) == ctrl.entry(3, 1, 0, 1, ctrl.path_index("safe"))


def reach_three():
    return reach("x", [2.9], [3.1])


@pytest.mark.parametrize("backend", BACKENDS)
def test_final_hand_solved(backend):
    ctrl = nb.synthesize(line_model(lambda x, u: x + u, backend), reach_three())
    won = entries(ctrl)
    for xi, a, b, n in all_states():
        tube = [xi] if n == 1 else [xi, xi + b]
        can = tube[-1] + b <= 3  # move right to 3, then stop
        for path in ("go", "target") if n == 1 else ("go,go", "go,target", "target,target"):
            labels = path.split(",")
            in_product = all(q == "go" or x == 3 for q, x in zip(labels, tube))
            if not in_product:
                continue
            final = "target" in labels
            assert ((xi, a, b, n, path) in won) == (final or can), (xi, a, b, n, path)
    assert ctrl.initial_winning == 4


@pytest.mark.parametrize("backend", BACKENDS)
def test_final_hand_solved_empty(backend):
    ctrl = nb.synthesize(line_model(lambda x, u: x + u, backend), reach("x", [10], [11]))
    assert entries(ctrl) == set()


def visit_three_forever():
    go, target = BoxLabel((-INF,), (INF,)), BoxLabel((2.9,), (3.1,))
    return Automaton("visit", ("x",), ("go", "target"), (go, target), frozenset(["go", "target"]),
                     (("go", "go"), ("go", "target"), ("target", "target"), ("target", "go")),
                     accept=frozenset(["target"]))


@pytest.mark.parametrize("backend", BACKENDS)
def test_accept_hand_solved(backend):
    ctrl = nb.synthesize(line_model(lambda x, u: x + u, backend), visit_three_forever())
    won = entries(ctrl)
    assert won  # not empty
    # winning iff 3 can still be reached and kept: x_N + b <= 3 (reaching 3 and moving on loses)
    for xi, a, b, n, path in won:
        assert tube_end(xi, b, n) + b <= 3
    assert (3, 0, 1, 1, "target") not in won  # visits 3 once, then is pushed to 4 forever
    assert (3, 0, 0, 1, "target") in won
    # final would accept the former: the Buchi game is stricter than reachability
    reach_ctrl = nb.synthesize(line_model(lambda x, u: x + u, backend), reach_three())
    assert (3, 0, 1, 1, "target") in entries(reach_ctrl)


@pytest.mark.parametrize("backend", BACKENDS)
def test_accept_hand_solved_empty(backend):
    ctrl = nb.synthesize(line_model(lambda x, u: x + 1 + u, backend), visit_three_forever())
    assert entries(ctrl) == set()


def same_controller(c1, c2):
    assert np.array_equal(c1.key, c2.key)
    assert np.array_equal(c1.enabled_table, c2.enabled_table)
    assert np.array_equal(c1.rank, c2.rank)
    assert c1.initial_winning == c2.initial_winning


@pytest.mark.parametrize("make,spec,theta", [
    (loop_a_problem, trajectory("x1", [0.5, 0.4, 0.3, 0.2, 0.1, 0, -0.2, -0.35, -0.5]), 0.1),
    (loop_a_problem, safe(("x1", "x2"), [-0.8, -0.6], [0.8, 0.6]), None),
    (loop_b_problem, trajectory(("z1", "z2"), [(0.5, 0.5), (0.4, 0.3), (0.3, 0.2), (0.2, 0.1)]), 0.15),
])
def test_backends_agree_on_coarse_loops(make, spec, theta):
    problem = make(mu_x=0.1, mu_u=2.5)
    c = [nb.synthesize(nb.abstract(problem, backend=b), spec, spec_precision=theta) for b in BACKENDS]
    same_controller(*c)
    assert c[0].winning > 0


@st.composite
def small_games(draw):
    dim = draw(st.integers(1, 2))
    A = np.array(draw(st.lists(st.floats(-1.5, 0.5), min_size=dim * dim, max_size=dim * dim))).reshape(dim, dim)
    plant = nb.Plant(lambda x, u: x @ A.T + u[:, :1], nb.Box([-1] * dim, [1] * dim), nb.Box([-1], [1]))
    net = nb.Network(sampling=draw(st.sampled_from([0.2, 0.3])), bandwidth=1000, compute=(0.01, 0.02),
                     delay=(0.0, draw(st.floats(0.0, 0.35))), wait_max=0.05)
    problem = nb.Problem(plant, net, mu_x=draw(st.sampled_from([0.25, 0.4])), mu_u=0.5)
    coords = tuple(f"x{i + 1}" for i in range(dim))
    kind = draw(st.sampled_from(["safe", "reach", "track", "visit"]))
    lo = [draw(st.floats(-1, 0)) for _ in coords]
    hi = [draw(st.floats(0, 1)) for _ in coords]
    if kind == "safe":
        spec = safe(coords, lo, hi)
    elif kind == "reach":
        spec = reach(coords, [v / 2 for v in lo], [v / 2 for v in hi], avoid=[([0.5] * dim, [0.9] * dim)])
    elif kind == "track":
        spec = trajectory(coords, [tuple(draw(st.floats(-0.8, 0.8)) for _ in coords) for _ in range(3)])
    else:
        box, anywhere = BoxLabel(tuple(lo), tuple(hi)), BoxLabel((-INF,) * dim, (INF,) * dim)
        spec = Automaton("visit", coords, ("a", "b"), (anywhere, box), frozenset(["a"]),
                         (("a", "a"), ("a", "b"), ("b", "a")), accept=frozenset(["b"]))
    return problem, spec, draw(st.sampled_from([None, 0.3, 0.5]))


@settings(max_examples=24, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(small_games())
def test_backends_agree_on_random_small_games(game):
    problem, spec, theta = game
    c = [nb.synthesize(nb.abstract(problem, backend=b), spec, spec_precision=theta) for b in BACKENDS]
    same_controller(*c)


def test_controller_save_load_and_export(tmp_path):
    problem = loop_a_problem(mu_x=0.1, mu_u=2.5)
    ctrl = nb.synthesize(nb.abstract(problem, backend="explicit"), safe(("x1", "x2"), [-0.8, -0.6], [0.8, 0.6]))
    ctrl.save(tmp_path / "c")
    again = nb.Controller.load(tmp_path / "c")
    same_controller(ctrl, again)
    n, xi, a, b, p = ctrl.decode(ctrl.key[:50])
    for i in range(50):
        x = ctrl.grid_x.points(ctrl.grid_x.unflat(np.array([xi[i]])))[0]
        ua, ub = (ctrl.grid_u.points(ctrl.grid_u.unflat(np.array([v])))[0] for v in (a[i], b[i]))
        assert np.array_equal(ctrl.inputs(x, ua, ub, int(n[i]), "safe"), again.inputs(x, ua, ub, int(n[i]), "safe"))
    out = ctrl.export_winning(tmp_path / "w.npz")
    data = np.load(out)
    assert data["x"].shape == (ctrl.winning, 2) and data["u_prev"].shape == (ctrl.winning, 1)
    assert data["n"].shape == (ctrl.winning,)
    assert all(s.split(",") == ["safe"] * k for s, k in zip(data["spec"], data["n"]))
    assert data["initial"].shape == (ctrl.initial_winning, 2)
    # grid integers: point = k * mu lies in the safe box
    pts = data["x"] * ctrl.grid_x.mu
    assert np.all(np.abs(pts) <= np.array([0.8, 0.6]) + 1e-9)


def test_controller_keeps_its_spec_through_save_and_load(tmp_path):
    spec = reach(("x1", "x2"), [0.2, -0.2], [0.4, 0.2], avoid=[([-0.2, -1], [0.0, 1])])
    ctrl = nb.synthesize(nb.abstract(loop_a_problem(mu_x=0.1, mu_u=2.5), backend="explicit"), spec)
    again = nb.Controller.load(ctrl.save(tmp_path / "c"))
    assert again.spec == spec and again.kind == "final"


def test_backends_agree_with_more_than_64_inputs():
    # the explicit solver packs inputs 64 to a word: cross a word boundary with 65 inputs; a
    # 3 x 3 grid and N = 1..2 (a shorter delay) keep successors with N' = 1 and N' = 2
    base = loop_a_problem(mu_x=0.7, mu_u=10 / 64)
    problem = dataclasses.replace(base, network=dataclasses.replace(base.network, delay=(0.05, 0.05)))
    assert problem.grid_u.size == 65 and (problem.n_min, problem.n_max) == (1, 2)
    assert problem.grid_x.shape == (3, 3)
    spec = safe(("x1", "x2"), [-0.8, -0.6], [0.8, 0.6])
    c = [nb.synthesize(nb.abstract(problem, backend=b), spec) for b in BACKENDS]
    same_controller(*c)
    table = c[0].enabled_table
    assert table[:, 64:].any() and table[:, :64].any() and not table.all()  # both words, a real game


@pytest.mark.parametrize("make", [
    lambda: loop_a_problem(mu_x=0.2, mu_u=2.5),  # N = 1..3
    lambda: loop_b_problem(mu_x=0.25, mu_u=5.0),  # N = 2..4
    lambda: nb.Problem(loop_a_problem().plant, nb.Network(sampling=0.5, bandwidth=1000, compute=(0.001, 0.01),
                                                          delay=(0.01, 0.05), wait_max=0.05),
                       mu_x=0.2, mu_u=2.5),  # N = 1..1
], ids=["N=1..3", "N=2..4", "N=1..1"])
def test_safety_winning_sets_match_the_naive_construction(make):
    from naive import naive_model, naive_safety

    problem = make()
    names = problem.plant.state_names
    lo, hi = [-0.6, -0.6], [0.6, 0.6]
    states, transitions = naive_model(problem)
    expected = naive_safety(problem, states, transitions, lo, hi)
    assert expected  # a real game: something wins, something loses
    assert len(expected) < len(states)
    gx, gu = problem.grid_x, problem.grid_u
    for backend in BACKENDS:
        ctrl = nb.synthesize(nb.abstract(problem, backend=backend), safe(names, lo, hi))
        n, xi, a, b, _ = ctrl.decode(ctrl.key[ctrl.in_range])
        got = {(tuple(x), tuple(ua), tuple(ub), int(k))
               for x, ua, ub, k in zip(gx.unflat(xi), gu.unflat(a), gu.unflat(b), n)}
        assert got == expected, backend


def test_explicit_game_too_big_for_memory_is_refused_before_the_fixed_point(monkeypatch):
    # the coarse loop b at mu_u 0.05 has 57 M product states x 201 inputs: the game and its
    # table need about 32 GiB. Here a small problem against a machine with 1 KiB free.
    from ncsbdd import memory
    model = nb.abstract(loop_b_problem(mu_x=0.25, mu_u=2.5), backend="explicit")
    spec = trajectory(("z1", "z2"), [(0.5, 0.5), (0.25, 0.25)])
    monkeypatch.setattr(memory, "available_bytes", lambda: 1 << 10)
    monkeypatch.setattr("ncsbdd.synthesis.product.guard", lambda *args: None)  # past the product's
    with pytest.raises(nb.ModelTooLargeError, match="explicit game and its controller's table"):
        nb.synthesize(model, spec, spec_precision=0.25)


@pytest.mark.parametrize("make,spec", [
    (loop_a_problem, trajectory("x1", [0.5, 0.4, 0.3, 0.2])),  # N = 1..3: a dense N = 1 block
    (loop_a_problem, reach(("x1", "x2"), [-0.2, -0.2], [0.2, 0.2], avoid=[([0.3, -0.1], [0.5, 0.2])])),
    (loop_b_problem, trajectory(("z1", "z2"), [(0.5, 0.5), (0.4, 0.3)])),  # N = 2..4: initial blocks only
])
def test_hold_count_one_entries_by_arithmetic_are_the_searched_ones(make, spec):
    from ncsbdd.synthesis import build_product

    problem = make(mu_x=0.1, mu_u=2.5)
    product = build_product(problem, nb.abstract(problem, backend="explicit").arrays, spec, 0.1)
    rng = np.random.default_rng(0)
    picks = rng.choice(product.size, 500)  # the entries themselves, and random tuples
    xi = np.r_[product.xi[picks], rng.integers(-1, product.arrays.n_x, 5000)]
    a, b = (np.r_[v[picks], rng.integers(0, product.arrays.n_u, 5000)] for v in (product.a, product.b))
    p = np.r_[product.p[picks], rng.integers(0, product.paths.size, 5000)]
    searched = np.where(xi >= 0, product.lookup(product.encode(1, np.maximum(xi, 0), a, b, p)), -1)
    assert np.array_equal(product.one_entries(xi, a, b, p), searched)
    assert (searched >= 0).sum() > (0 if make is loop_b_problem else 100)
    assert (product._one_block is None) == (make is loop_b_problem)


def test_input_memo_answers_the_entries_it_kept_and_forgets_the_oldest_set():
    from ncsbdd.entries import InputMemo

    memo = InputMemo(limit=5)
    z1, z2 = np.array([True, False, True, False]), np.array([False, True, True, True])
    memo.keep(z1, np.array([3, 0, 2]), np.array([[30], [0], [20]], dtype=np.uint64))  # unsorted
    np.testing.assert_array_equal(memo.get(z1, np.array([0, 3])), [[0], [30]])  # a subset
    assert memo.get(z1, np.array([1])) is None and memo.get(z2, np.array([0])) is None
    assert memo.get(z1, np.array([], dtype=np.int64)).shape == (0, 1)
    memo.keep(z2, np.array([1, 2, 3]), np.ones((3, 1), dtype=np.uint64))  # 6 entries > 5: z1 goes
    assert memo.get(z1, np.array([0])) is None and memo.get(z2, np.array([2])) is not None


def test_winning_counts_the_keys_whose_hold_count_is_in_range():
    """`ConciseController.winning` counts between two sorted bounds on the keys (N leads a key):
    with keys of hold counts below and above the range added, it is still the decoded count."""
    from ncsbdd.entries import encode_entry
    problem = nb.load("specs/borri2012_loop_b_coarse.ncs").with_quantization(mu_x=0.2, mu_u=0.5)
    ctrl = nb.synthesize(nb.abstract(problem, backend="explicit"))
    lo, hi = ctrl.holds.lo, ctrl.holds.hi
    assert lo > 1  # so that N = lo - 1 is a hold count outside the range
    n_x, n_u = ctrl.grid_x.size, ctrl.grid_u.size
    extra = encode_entry(np.array([lo - 1, lo - 1, hi + 1]), np.array([0, n_x - 1, 3]), np.array([0, 1, 0]),
                         np.array([1, 0, 0]), np.array([0, 0, 0]), n_x, n_u, ctrl.n_paths)
    moved = dataclasses.replace(ctrl, key=np.union1d(ctrl.key, extra))
    decoded = int(moved.holds.contains(moved.decode(moved.key)[0]).sum())
    assert moved.key.size == ctrl.key.size + 3 and moved.winning == decoded == ctrl.winning
    assert np.array_equal(moved.in_range, moved.holds.contains(moved.decode(moved.key)[0]))
