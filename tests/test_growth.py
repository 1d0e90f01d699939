"""The growth-bound model (DESIGN.md Sec. 4b): parsing, boxes, the game, the controller."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import ncsbdd as nb
from ncsbdd.errors import ProblemFileError
from ncsbdd.growth.abstraction import compute_growth_arrays, free_coordinates
from ncsbdd.growth.bound import growth_matrix
from ncsbdd.controller import GrowthController
from ncsbdd.spec.parser import parse_problem

ROOT = Path(__file__).resolve().parent.parent

TINY = """
plant lin {
    state x1 in [-1, 1]
    state x2 in [-1, 1]
    input u in [-1, 1]
    der x1 = x2
    der x2 = -x1 + A*x2 + u
    abstraction = growth_bound
}
network {
    ideal
    sampling = 0.3
}
quantize {
    state = 0.2
    input = 0.5
}
safe box over x1, x2 { [-0.8, 0.8] x [-0.8, 0.8] }
reach home over x1, x2 { target [-0.2, 0.2] x [-0.2, 0.2] }
synthesize { spec = box }
"""


def tiny(a: float = -0.5, network: str | None = None, flow_error: bool = False) -> nb.Problem:
    text = TINY.replace("A*", f"({a})*")
    if flow_error:  # SCOTS's semantics: no term for the integrator's own error
        text = text.replace("    abstraction = growth_bound\n", "    abstraction = growth_bound\n    flow_error = 0\n")
    if network:
        text = text.replace("network {\n    ideal\n    sampling = 0.3\n}", network)
    return nb.problem.from_problem_file(parse_problem(text, "tiny.ncs"))


# ---- the problem file ------------------------------------------------------------------------

def test_growth_block_let_and_ideal_network_parse():
    pf = nb.spec.load_problem_file(ROOT / "specs/scots_vehicle.ncs")
    assert pf.plant.abstraction == "growth_bound" and pf.network.ideal
    L = growth_matrix(nb.load(ROOT / "specs/scots_vehicle.ncs").plant, np.array([[0.6, 0.3]]))
    c = 0.6 * np.sqrt(np.tan(0.3) ** 2 / 4 + 1)
    assert np.allclose(L[0], [[0, 0, c], [0, 0, c], [0, 0, 0]])


@pytest.mark.parametrize("body, says", [
    ("growth {\n [0, 1]\n}", "growth has 1 rows; expected 2"),
    ("growth {\n [0, 1, 2]\n [0, 0]\n}", "row 1 has 3 entries; expected 2"),
    ("growth {\n [x1, 0]\n [0, 0]\n}", "'x1' is a state of plant lin"),
    ("abstraction = sometimes", "abstraction expects one of growth_bound, delta_gas"),
])
def test_growth_block_errors(body, says):
    text = TINY.replace("A*", "(-0.5)*").replace("    abstraction = growth_bound\n", f"    {body}\n")
    with pytest.raises(ProblemFileError, match=says):
        parse_problem(text, "bad.ncs")


def test_ideal_network_takes_sampling_only():
    text = TINY.replace("A*", "").replace("    ideal\n", "    ideal\n    bandwidth = 100\n")
    with pytest.raises(ProblemFileError, match="an ideal network has no bandwidth"):
        parse_problem(text, "bad.ncs")
    p = tiny()
    assert (p.n_min, p.n_max) == (1, 1) and p.network.ideal


# ---- boxes ------------------------------------------------------------------------------------

def test_free_coordinates_of_the_vehicle():
    p = nb.load(ROOT / "specs/scots_vehicle.ncs")
    assert free_coordinates(p.plant).tolist() == [True, True, False]


def _naive_boxes(p, a: float, j_max: int):
    """Boxes stepped from every cell by plain loops over cells and inputs (the reference), with
    nothing of the growth-bound code: TINY is linear, `x' = A x + B u` with `A = [[0, 1], [-1, a]]`,
    so its growth bound is `L = [[0, 1], [1, a]]` (A with its off-diagonal made non-negative)
    and the radius after `tau` is exactly `expm(L tau) r` (the model integrates `r' = L r` by
    RK4); the flow error is 0 by the file (`flow_error = 0`); a box's cells are the grid points
    `k` with `|k mu - c| <= r + mu / 2`."""
    from scipy.linalg import expm

    gx, gu = p.grid_x, p.grid_u
    grow = expm(np.array([[0.0, 1.0], [1.0, a]]) * p.tau)
    out = {}
    for xi, v in itertools.product(range(gx.size), range(gu.size)):
        c = gx.points(gx.unflat(np.array([xi])))
        r = 0.5 * gx.mu
        u = gu.points(gu.unflat(np.array([v])))
        for j in range(1, j_max + 1):
            c = p.plant.flow(p.tau, c, u)
            r = grow @ r
            lo = np.ceil((c[0] - r - 0.5 * gx.mu) / gx.mu - 1e-6).astype(int) - gx.k_lo
            hi = np.floor((c[0] + r + 0.5 * gx.mu) / gx.mu + 1e-6).astype(int) - gx.k_lo
            out[xi, v, j] = (lo, hi)
    return out


def test_factored_boxes_match_a_cell_by_cell_construction():
    p = tiny(flow_error=True)
    arr = compute_growth_arrays(p)
    naive = _naive_boxes(p, -0.5, 1)
    for (xi, v, j), (lo, hi) in naive.items():
        got_lo, got_hi, _ = arr.box(j, xi, v)
        assert np.array_equal(got_lo, lo) and np.array_equal(got_hi, hi), (xi, v, lo, hi, got_lo, got_hi)


@pytest.mark.parametrize("network", [None, "network {\n    sampling = 0.1\n    bandwidth = 1000000\n"
                                     "    compute = [0, 0]\n    delay = [0.08, 0.12]\n    wait_max = 0\n}"])
def test_corners_rounded_by_columns_are_those_rounded_by_blocks(monkeypatch, network):
    """The two roundings of `compute_growth_arrays` (by blocks of read points, by columns in
    place past `COLUMN_ROWS` read points) give the same integer corners, on both networks."""
    from ncsbdd.growth import abstraction
    p = tiny(-0.5, network)
    monkeypatch.setattr(abstraction, "COLUMN_ROWS", 1 << 30)
    blocks = compute_growth_arrays(p)
    monkeypatch.setattr(abstraction, "COLUMN_ROWS", 1)
    columns = compute_growth_arrays(p)
    assert np.array_equal(blocks.lo_off, columns.lo_off) and np.array_equal(blocks.hi_off, columns.hi_off)
    assert np.array_equal(blocks.delta, columns.delta) and np.ptp(blocks.lo_off) > 0


def test_column_rounding_marks_a_flow_that_is_not_finite_as_blocks_do():
    from ncsbdd.growth.abstraction import _round_blocks, _round_columns
    rng = np.random.default_rng(0)
    delta = rng.normal(0, 3, (50, 3, 2, 2))
    delta[3, 1, 0, 0], delta[7, 2, 1, 1], delta[9, 0, 0, 1] = np.nan, np.inf, 1e300
    r_step = rng.uniform(0.1, 1.0, (1, 3, 2, 2))
    mu = np.array([0.2, 0.5])
    out = [np.empty(delta.shape, dtype=np.int32) for _ in range(4)]
    _round_blocks(delta, r_step, mu, out[0], out[1])
    _round_columns(delta, r_step, mu, out[2], out[3])
    assert np.array_equal(out[0], out[2]) and np.array_equal(out[1], out[3])
    big = np.iinfo(np.int32).max // 4
    assert out[0][3, 1, 0, 0] == out[1][3, 1, 0, 0] == big and out[1][9, 0, 0, 1] == big


@settings(max_examples=15, deadline=None)
@given(a=st.floats(-2.0, 1.0), b=st.floats(-1.0, 1.0))
def test_growth_successors_contain_the_delta_gas_successors(a, b):
    """On plants that have both: [phi(xi, u)] (the concise model's successor) is a cell of
    the growth-bound successor box, and every real successor of the cell is inside the box."""
    text = TINY.replace("-x1 + A*x2 + u", f"({b})*x1 + ({a})*x2 + u")
    p = nb.problem.from_problem_file(parse_problem(text, "t.ncs"))
    arr = compute_growth_arrays(p)
    gx, gu = p.grid_x, p.grid_u
    xi, v = np.meshgrid(np.arange(gx.size), np.arange(gu.size), indexing="ij")
    lo, hi, inside = arr.box(1, xi, v)
    step = nb.abstraction.flow_table(p)  # the delta-GAS model's F(x, u)
    k = gx.unflat(np.where(step >= 0, step, 0)) - gx.k_lo
    ok = step >= 0
    assert np.all(((k >= lo) & (k <= hi)).all(axis=-1)[ok & inside])
    rng = np.random.default_rng(0)
    x = gx.points(gx.unflat(xi.ravel())) + rng.uniform(-0.5, 0.5, (xi.size, 2)) * gx.mu
    real = p.plant.flow(p.tau, x, gu.points(gu.unflat(v.ravel())), substeps=200)
    c = arr.centres(2, xi.ravel(), v.ravel())
    r = arr.radius[v.ravel(), 1]
    assert np.all(np.abs(real - c) <= r + 1e-9)


# ---- the game and the controller ----------------------------------------------------------------

def _naive_safety(p, boxes, lo_b, hi_b):
    """Greatest fixed point by plain loops over `_naive_boxes`: cells inside the box with an
    input whose successor box lies in the grid's cells and whose cells all stay winning."""
    gx, gu = p.grid_x, p.grid_u
    shape = np.array(gx.shape)
    pts = gx.points(gx.all_k())
    win = np.all((pts - gx.mu / 2 >= np.array(lo_b) - 1e-9) & (pts + gx.mu / 2 <= np.array(hi_b) + 1e-9), axis=1)
    while True:
        nxt = win.copy()
        for xi in np.flatnonzero(win):
            good = False
            for v in range(gu.size):
                lo, hi = boxes[xi, v, 1]
                inside = bool(np.all(lo >= 0) and np.all(hi < shape))
                if inside and all(win[gx.flat(np.array(k) + gx.k_lo)[0]]
                                  for k in itertools.product(*(range(a, b + 1) for a, b in zip(lo, hi)))):
                    good = True
                    break
            nxt[xi] = good
        if np.array_equal(nxt, win):
            return win
        win = nxt


def test_safety_game_matches_a_naive_fixed_point():
    p = tiny(flow_error=True)
    ctrl = nb.synthesize(nb.abstract(p, backend="explicit"), "box")
    naive = _naive_safety(p, _naive_boxes(p, -0.5, 1), (-0.8, -0.8), (0.8, 0.8))
    assert ctrl.initial_winning == int(naive.sum()) > 0
    assert np.array_equal(np.sort(p.grid_x.flat(ctrl.initial_points() )), np.flatnonzero(naive))


def test_controller_save_load_and_refuse_another_problem(tmp_path):
    p = tiny()
    ctrl = nb.synthesize(nb.abstract(p, backend="explicit"), "home")
    ctrl.save(tmp_path / "c")
    back = nb.Controller.load(tmp_path / "c", p)
    assert isinstance(back, GrowthController)
    assert back.initial_winning == ctrl.initial_winning and np.array_equal(back.words, ctrl.words)
    with pytest.raises(nb.NcsbddError, match="another problem"):
        GrowthController.load(tmp_path / "c", tiny(a=-0.7))


def test_bdd_backend_counts_the_explicit_model():
    """The BDD backend of the growth-bound model (it was refused before issue 13; test_growth_bdd
    compares its controllers): the same states and transitions as the explicit arrays."""
    p = tiny()
    bdd, explicit = nb.abstract(p, backend="bdd"), nb.abstract(p, backend="explicit")
    assert (bdd.states, bdd.transitions) == (explicit.states, explicit.transitions)
    assert bdd.transitions == compute_growth_arrays(p).counts()[1] > 0


@pytest.mark.slow
def test_scots_vehicle_winning_domain_is_scots_size():
    """SCOTS v0.2's vehicle: 91,035 cells, 49 inputs, and 48,158 winning cells with the 140
    target cells (its BDD engine's figure; its sparse engine leaves the target out: 48,018)."""
    p = nb.load(ROOT / "specs/scots_vehicle.ncs")
    assert (p.grid_x.size, p.grid_u.size) == (91_035, 49)
    ctrl = nb.synthesize(nb.abstract(p, backend="explicit"))
    assert ctrl.initial_winning == 48_158
    target = nb.spec.BoxLabel((9, 0), (9.5, 0.5))
    pts = p.grid_x.points(ctrl.initial_points())
    inside = np.all((pts[:, :2] - 0.1 >= [9 - 1e-9, -1e-9]) & (pts[:, :2] + 0.1 <= [9.5 + 1e-9, 0.5 + 1e-9]), axis=1)
    assert inside.sum() == 140 and target.dim == 2


@pytest.mark.parametrize("dlo, dhi", [((-2, -1), (1, 2)), ((-12, -3), (10, 1)), ((0, 0), (0, 0))])
def test_near_cells_is_the_window_preimage(dlo, dhi):
    """`_near_cells` (a separable dilation: shifted ORs, or prefix sums for wide windows) gives
    exactly the cells whose window `[k + dlo, k + dhi]` holds a marked cell."""
    from ncsbdd.growth.game import GrowthGame
    p = tiny()
    game = GrowthGame(compute_growth_arrays(p), p, p.specs["box"], p.theta_s)
    game.dlo, game.dhi = np.array(dlo), np.array(dhi)
    shape = p.grid_x.shape
    rng = np.random.default_rng(0)
    for frac in (0.02, 0.3):
        cells = rng.random(p.grid_x.size) < frac
        marked = np.argwhere(cells.reshape(shape))
        want = np.zeros(shape, dtype=bool)
        for k in itertools.product(*(range(s) for s in shape)):
            d = marked - np.array(k)
            want[k] = bool(np.any(np.all((d >= dlo) & (d <= dhi), axis=1)))
        assert np.array_equal(game._near_cells(cells), want.ravel())


def _counts_by_cells(arr):
    """Transitions cell by cell: per state, hold count, input, one per successor cell."""
    n_u, total = arr.n_u, 0
    for xi in range(arr.n_x):
        for v in range(n_u):
            ok = True
            for n in range(1, arr.n_max + 1):
                lo, hi, inside = arr.box(n, xi, v)
                if n >= arr.n_min and ok and inside:
                    total += int(np.prod(hi - lo + 1)) * (1 if arr.ideal else n_u)
                ok &= bool(inside)
    return total


@pytest.mark.parametrize("network", [None, "network {\n    sampling = 0.3; bandwidth = 1e6; compute = [0, 0]\n"
                                           "    delay = [0.2, 0.4]\n}"])
def test_transition_count_matches_a_cell_by_cell_count(network):
    p = tiny(network=network)
    arr = compute_growth_arrays(p)
    assert arr.counts() == (arr.n_states, _counts_by_cells(arr)) and arr.counts()[1] > 0


def test_transition_count_with_free_coordinates():
    """A vehicle on a coarse grid: x and y are free (the flow translates them)."""
    text = (ROOT / "specs/sense_vehicle_ncs.ncs").read_text().replace("state = 0.2", "state = (1, 1, 0.85)") \
        .replace("input = 0.3", "input = 0.9")
    p = nb.problem.from_problem_file(parse_problem(text, "v.ncs"))
    arr = compute_growth_arrays(p)
    assert arr.free.tolist() == [True, True, False] and arr.n_min == 4
    assert arr.counts()[1] == _counts_by_cells(arr) > 0


_box_labels = st.builds(
    lambda lo, w, av: nb.spec.BoxLabel(tuple(lo), tuple(l + x for l, x in zip(lo, w)),
                                       avoid=((tuple(av), tuple(v + 0.3 for v in av)),)),
    st.lists(st.floats(-1.2, 1.0), min_size=2, max_size=2), st.lists(st.floats(0.0, 2.0), min_size=2, max_size=2),
    st.lists(st.floats(-1.0, 1.0), min_size=2, max_size=2))
_point_labels = st.builds(lambda p: nb.spec.PointLabel(tuple(p)), st.lists(st.floats(-1, 1), min_size=2, max_size=2))


@settings(max_examples=40, deadline=None)
@given(st.one_of(_box_labels, _point_labels), st.sampled_from([0.05, 0.1, 0.25]), st.sampled_from([0.0, 0.1]),
       st.sampled_from([[0, 1], [1, 0], [1, 2]]))
def test_cells_inside_is_inside_label_at_every_cell(label, mu, theta_s, cols):
    """`cells_inside` (decided on the grid's axes) is `inside_label` at every cell's box."""
    from ncsbdd.growth.labels import cells_inside, inside_label

    grid = nb.Grid(nb.Box([-1, -0.7, 0.0], [1, 0.9, 0.5]), mu)
    cols = np.asarray(cols)
    r = np.array([mu / 2, mu / 3])
    c = grid.points(grid.all_k())[:, cols]
    want = inside_label(label, c, np.broadcast_to(r, c.shape), theta_s)
    got = cells_inside(label, grid, cols, r, theta_s)
    assert got is not None and np.array_equal(got, want)
