import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import ncsbdd as nb
from conftest import loop_a_problem, loop_b_problem
from naive import naive_model


def array_states(problem, arrays):
    gx, gu = problem.grid_x, problem.grid_u
    out = set()
    for n in arrays.n_range:
        xi, a, b = np.nonzero(arrays.valid(n))
        for row in zip(map(tuple, gx.unflat(xi)), map(tuple, gu.unflat(a)), map(tuple, gu.unflat(b))):
            out.add((*row, n))
    return out


def check_against_naive(problem):
    states, transitions = naive_model(problem)
    arrays = nb.compute_arrays(problem)
    assert array_states(problem, arrays) == set(states)
    assert arrays.counts() == (len(states), len(transitions))
    # the tube end of every state, as the naive tuples give it
    gx, gu = problem.grid_x, problem.grid_u
    for n in arrays.n_range:
        keys = [key for key in states if key[3] == n]
        if not keys:
            continue
        xi, a, b = (np.array([key[j] for key in keys]) for j in range(3))
        ends = gx.unflat(arrays.tube_end_at(n, gx.flat(xi), gu.flat(a), gu.flat(b)))
        assert list(map(tuple, ends.tolist())) == [states[key][-1] for key in keys]
        both = arrays.successor_and_end_at(n, gx.flat(xi), gu.flat(a), gu.flat(b))
        assert np.array_equal(gx.unflat(both[1]), ends)
        assert np.array_equal(both[0], arrays.successor_at(n, gx.flat(xi), gu.flat(a), gu.flat(b)))
    for backend in ("explicit", "bdd"):
        model = nb.abstract(problem, backend=backend)
        assert (model.states, model.transitions) == (len(states), len(transitions))
    assert model.bdd_counts() == (len(states), len(transitions))  # counted on the BDDs themselves
    return states, transitions, model


@pytest.fixture(scope="module")
def checked_a():
    """Loop a at 0.3 x 2.5 (7 x 7 states, 5 inputs, N = 1..3; coarser than `tiny_a`: the two
    tests below compare every transition as a Python tuple), checked against the naive model
    once for the two tests that read its BDD model back."""
    problem = loop_a_problem(mu_x=0.3, mu_u=2.5)
    assert problem.grid_x.shape == (7, 7) and (problem.n_min, problem.n_max) == (1, 3)
    return (problem, *check_against_naive(problem))


def test_loop_a_tiny_matches_naive(checked_a):
    tiny_a, states, transitions, model = checked_a
    assert len(transitions) > 1000  # a real case, not an empty model
    # the BDD enumerated back is the naive set of states
    v = model.vars
    rows = model.manager.to_tuples(model.valid, v.state)
    gx, gu = tiny_a.grid_x, tiny_a.grid_u
    back = {(tuple(r[:2] + gx.k_lo), tuple(r[2:3] + gu.k_lo), tuple(r[3:4] + gu.k_lo), int(r[4])) for r in rows}
    assert back == set(states)


def test_loop_b_tiny_matches_naive(tiny_b):
    assert (tiny_b.n_min, tiny_b.n_max) == (2, 4)
    check_against_naive(tiny_b)


def test_bdd_transitions_enumerated_back(checked_a):
    tiny_a, states, transitions, model = checked_a
    gx, gu = tiny_a.grid_x, tiny_a.grid_u
    rows = model.manager.to_tuples(model.transition_bdd(), model.transition_vectors)
    rows[:, [0, 1, 5, 6]] += np.tile(gx.k_lo, 2)  # grid coordinates, as the naive tuples hold them
    rows[:, [2, 3, 7]] += gu.k_lo[0]

    # rows (s, x', b' = u, N' >= 2); the successor's a' is s's b
    back = {(((x0, x1), (a,), (b,), n), (u,), ((y0, y1), (b,), (u,), n_next))
            for x0, x1, a, b, n, y0, y1, u, n_next in rows.tolist()}
    assert back == {t for t in transitions if t[2][3] >= 2}
    # N' = 1: rows (s, b' = u) of the pairs whose successor (F(x_N, u), b, u, 1) is a state
    ones = model.manager.to_tuples(model.one_transition_bdd(), (*model.vars.state, model.vars.b_next))
    ones[:, :2] += gx.k_lo
    ones[:, [2, 3, 5]] += gu.k_lo[0]
    assert {(((x0, x1), (a,), (b,), n), (u,)) for x0, x1, a, b, n, u in ones.tolist()} == \
        {(s, u) for s, u, s_next in transitions if s_next[3] == 1}


@st.composite
def small_problems(draw):
    dim = draw(st.integers(1, 2))
    a = draw(st.lists(st.floats(-2, 0.5), min_size=dim * dim, max_size=dim * dim))
    c = draw(st.floats(-1, 1))
    A = np.array(a).reshape(dim, dim)

    def f(x, u):
        return x @ A.T + c * np.sin(x) + u[:, :1]

    plant = nb.Plant(f, nb.Box([-1] * dim, [1] * dim, closed=draw(st.booleans())), nb.Box([-1], [1]))
    tau = draw(st.sampled_from([0.1, 0.2, 0.3]))
    delay_hi = draw(st.floats(0.0, 0.4))
    net = nb.Network(sampling=tau, bandwidth=1000, compute=(0.01, 0.02), delay=(0.0, delay_hi), wait_max=0.05)
    mu_x = draw(st.sampled_from([0.25, 0.4, 0.5]))
    mu_u = draw(st.sampled_from([0.5, 1.0]))
    return nb.Problem(plant, net, mu_x=mu_x, mu_u=mu_u)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(small_problems())
def test_random_small_problems_match_naive(problem):
    check_against_naive(problem)


def test_memory_guard_refuses_the_paper_grid_before_work():
    problem = loop_a_problem(mu_x=2e-4, mu_u=0.0024)
    with pytest.raises(nb.ModelTooLargeError, match="mu_x"):
        nb.abstract(problem)
    with pytest.raises(nb.ModelTooLargeError):
        nb.abstract(problem, backend="explicit")


def test_save_and_load_give_the_same_model(tiny_b, tmp_path):
    model = nb.abstract(tiny_b)
    model.save(tmp_path / "m")
    again = nb.SymbolicModel.load(tmp_path / "m", tiny_b)
    assert (again.states, again.transitions, again.bdd_nodes) == (model.states, model.transitions, model.bdd_nodes)
    v = model.vars
    assert np.array_equal(again.manager.to_tuples(again.relation, (*v.state, *v.x_next)),
                          model.manager.to_tuples(model.relation, (*v.state, *v.x_next)))


def test_concise_count_is_exact_integer():
    problem = loop_b_problem(mu_x=2e-4, mu_u=2e-4)
    assert (problem.n_min, problem.n_max) == (2, 4)
    assert problem.concise_states == 100_000_000 * 50_001 ** 2 * 3
    assert isinstance(problem.concise_states, int)


@pytest.mark.parametrize("order,reordering", [("blocked", False), ("interleaved", True)])
def test_variable_orders_and_reordering_give_the_same_model(tiny_b, order, reordering):
    base = nb.abstract(tiny_b)
    other = nb.abstract(tiny_b, order=order, reordering=reordering)
    assert (other.states, other.transitions) == (base.states, base.transitions)
    v = base.vars
    rows = base.manager.to_tuples(base.relation, (*v.state, *v.x_next))
    assert np.array_equal(other.manager.to_tuples(other.relation, (*other.vars.state, *other.vars.x_next)), rows)
    if order == "blocked":
        names = other.var_order
        assert names.index("x1_0") < names.index("x0'_0")  # all current bits above the next ones
    else:
        other.manager.reorder()  # sifting once keeps the functions
        assert other.manager.count(other.valid, other.vars.state) == base.states


def one_sample_problem():
    """Loop a with a network whose round trip stays below tau: N = 1..1."""
    problem = loop_a_problem(mu_x=0.2, mu_u=2.5)
    net = nb.Network(sampling=0.5, bandwidth=1000, compute=(0.001, 0.01), delay=(0.01, 0.05), wait_max=0.05)
    return nb.Problem(problem.plant, net, mu_x=0.2, mu_u=2.5, name="loop a, N = 1")


def test_hold_count_one_only_matches_naive_and_reads_xi_prime_from_u():
    problem = one_sample_problem()
    assert (problem.n_min, problem.n_max) == (1, 1)
    states, transitions, _ = check_against_naive(problem)
    # DESIGN.md Sec. 4 for N_min = N_max = 1: xi' = [phi(xi, u)], whatever b is
    gx, gu = problem.grid_x, problem.grid_u
    x = gx.points(np.array([s[0] for s, _, _ in transitions]))
    u = gu.points(np.array([u for _, u, _ in transitions]))
    expected = gx.quantize(problem.plant.flow(problem.tau, x, u))
    assert np.array_equal(expected, np.array([s_next[0] for _, _, s_next in transitions]))
    assert len({s[2] for s, _, _ in transitions}) == gu.size  # and b varies: it is not what drives xi'


@pytest.mark.parametrize("make", [loop_a_problem, loop_b_problem])
def test_valid_states_from_the_complement_are_those_from_their_rows(make):
    """Where most blocks are states, `Valid` is built as the grid's box less the blocks that are
    not: the same BDD as the union of the states' own rows, and the rows split the grid."""
    model = nb.abstract(make(mu_x=0.1, mu_u=2.5), backend="bdd")
    mgr, v = model.manager, model.vars
    from_rows, inverted = mgr.false, 0

    def rows_of(chunks, width):
        chunks = [rows for _, rows in chunks]
        return np.concatenate(chunks) if chunks else np.zeros((0, width), np.int64)

    for n in model.holds:
        vectors = model._row_vectors(n, "state")
        rows = rows_of(model.state_rows(n, "state"), len(vectors))
        # the blocks that are not states: what Valid inverts
        others = rows_of(model._chunks(n, "state", ~model._rows_mask(n, "state")), len(vectors))
        grid = np.prod([vec.size for vec in vectors if vec is not v.n])
        assert len(rows) + len(others) == grid and not set(map(tuple, rows)) & set(map(tuple, others))
        inverted += len(rows) > len(others)
        part = mgr.from_tuples(vectors, rows)
        from_rows |= part if v.a in vectors else part & mgr.valid(v.a)
    assert inverted and model.valid == from_rows


@pytest.mark.parametrize("make,order", [(loop_a_problem, "interleaved"), (loop_a_problem, "blocked"),
                                        (loop_b_problem, "interleaved")])
def test_relation_from_the_factors_is_the_one_built_row_by_row(make, order):
    """The model holds `G` as its factors (`F2(y, b)`, `y = F^{N-2}(xi, a)`): the relation and
    the tube ends composed from them, and the states, are the BDDs of the rows of every block,
    and the pre-image through the factors is the relational product with the whole relation."""
    model = nb.abstract(make(mu_x=0.15, mu_u=2.5), backend="bdd", order=order)
    mgr, v = model.manager, model.vars
    assert model.relation == model.rows_to_bdd(model.holds, "successor") != mgr.false
    assert model.valid == model.rows_to_bdd(model.holds, "state")
    if 1 in model.holds:
        assert model.end == model.rows_to_bdd(model.holds, "tube_end")
    assert model.bdd_counts() == model.arrays.counts()
    # a set over (x', b, b'): the pre-image of its even cells, by both routes
    w = mgr.from_tuples((*v.x_next, v.b, v.b_next), np.array(
        [[i, j, u, u2] for i in range(0, v.x_next[0].size, 2) for j in range(v.x_next[1].size)
         for u in (0, 1) for u2 in (1, 2)]))
    for column, whole in (("successor", model.relation), ("tube_end", model.end)):
        if whole is not None:
            # a is left free for N <= 2 (the relation says a valid input)
            assert model.preimage(w, column) & mgr.valid(v.a) == mgr.and_exists(whole, w, list(v.x_next)) != mgr.false
            assert model.preimage(w, column, within=model.valid) == mgr.and_exists(whole, w, list(v.x_next)) & model.valid
