"""SCOTS's extras in the problem file and the growth-bound model (DESIGN.md Sec. 4c):
disturbances, measurement errors, predicate sets (`where`), avoid boxes in automata, the
adaptive integrator, and the `specs/scots_*.ncs` files. Each model feature is checked against a
construction that does not use the code under test (closed forms, cell-by-cell loops, samples).
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

import ncsbdd as nb
from ncsbdd.errors import ParameterError
from ncsbdd.expr import Binary, Call, Num, Var
from ncsbdd.growth.abstraction import compute_growth_arrays, free_coordinates
from ncsbdd.growth.game import GrowthGame
from ncsbdd.growth.labels import inside_label, where_holds
from ncsbdd.plant import Plant
from ncsbdd.grid import Box
from ncsbdd.spec.automaton import BoxLabel, label_from_dict
from ncsbdd.spec.parser import parse_problem

ROOT = Path(__file__).resolve().parent.parent

# x' = a x + u per coordinate: the flow and the growth bound have closed forms
DECOUPLED = """
plant lin {
    state x1 in [-1, 1]
    state x2 in [-1, 1]
    input u in [-1, 1]
    der x1 = -0.5*x1 + u
    der x2 = -0.2*x2
    abstraction = growth_bound
    EXTRA
}
network {
    ideal
    sampling = 0.3
}
quantize {
    state = 0.1
    input = 0.5
}
SPEC
"""
REACH = "reach home over x1, x2 {\n    target [-0.3, 0.3] x [-0.3, 0.3]\n}"


def problem(extra: str = "", spec: str = REACH) -> nb.Problem:
    text = DECOUPLED.replace("EXTRA", extra).replace("SPEC", spec)
    return nb.problem.from_problem_file(parse_problem(text, "decoupled.ncs"))


def test_the_plant_keys_parse_into_the_plant():
    p = problem("disturbance = (0.01, 0)\n    measurement_error = 0.02\n"
                "    integrator = dopri5(1e-10, 1e-12)\n    flow_error = 0")
    assert p.plant.disturbance.tolist() == [0.01, 0.0]
    assert p.plant.measurement_error.tolist() == [0.02, 0.02]  # one number: every state
    assert p.plant.integrator == ("dopri5", 1e-10, 1e-12)
    assert p.plant.flow_error.tolist() == [0.0, 0.0]
    plain = problem()
    assert plain.plant.integrator == ("rk4",) and plain.plant.flow_error is None
    assert plain.plant.disturbance.tolist() == plain.plant.measurement_error.tolist() == [0.0, 0.0]


@pytest.mark.parametrize("kwargs, says", [
    ({"disturbance": (0.1, -1)}, "disturbance"),
    ({"measurement_error": (0.1, 0.1, 0.1)}, "measurement_error"),
    ({"integrator": ("dopri5", 0, 1e-9)}, "integrator"),
    ({"integrator": ("euler",)}, "integrator"),
    ({"flow_error": (np.inf, 0)}, "flow_error"),
])
def test_the_plant_refuses_impossible_uncertainty(kwargs, says):
    with pytest.raises(ParameterError, match=says):
        Plant(lambda x, u: -x, Box([-1, -1], [1, 1]), Box([-1], [1]), **kwargs)


def test_boxes_with_disturbance_and_measurement_error_match_closed_forms():
    """r(tau) of r' = a r + w from r(0) = mu/2 + z is e^{a tau} r0 + w (e^{a tau} - 1) / a; the
    successors are the cells within mu/2 + r + z of the centre, found here by testing every cell."""
    w, z = np.array([0.01, 0.003]), np.array([0.02, 0.01])
    p = problem("disturbance = (0.01, 0.003)\n    measurement_error = (0.02, 0.01)\n    flow_error = 0")
    arr = compute_growth_arrays(p)
    a, tau, mu = np.array([-0.5, -0.2]), p.tau, p.grid_x.mu
    e = np.exp(a * tau)
    r0 = mu / 2 + z
    assert np.allclose(arr.radius[:, 0], r0)
    assert np.allclose(arr.radius[:, 1], e * r0 + w * (e - 1) / a, rtol=1e-9, atol=1e-12)
    gx, gu = p.grid_x, p.grid_u
    cells = gx.points(gx.all_k())
    for xi, v in itertools.product(range(0, gx.size, 7), range(gu.size)):
        u = gu.points(gu.unflat(np.array([v])))[0, 0]
        x = cells[xi]
        c = e * x + np.array([u, 0.0]) * (e - 1) / a  # the exact flow
        assert np.allclose(arr.centres(2, xi, v), c, atol=1e-6)
        reach = arr.radius[v, 1] + z
        centre = arr.centres(2, xi, v)
        met = np.all(np.abs(cells - centre) <= mu / 2 + reach + 1e-9, axis=1)
        lo, hi, inside = arr.box(1, xi, v)
        k = gx.all_k() - gx.k_lo
        boxed = np.all((k >= lo) & (k <= hi), axis=1)
        if inside:
            assert np.array_equal(boxed, met)
        else:  # the widened step pokes out of the grid's cells
            assert np.any(centre - reach < cells.min(axis=0) - mu / 2 - 1e-9) or \
                np.any(centre + reach > cells.max(axis=0) + mu / 2 + 1e-9)


def test_measurement_error_widens_the_label_test():
    """The target cells of a reach game are those whose cell widened by z lies in the target."""
    p = problem("measurement_error = (0.06, 0)")
    arr = compute_growth_arrays(p)
    game = GrowthGame(arr, p, p.specs["home"], p.theta_s)
    target = p.specs["home"].index("target")
    paths = game.paths[1]["states"][:, 0]
    matched = game.matched[1][np.flatnonzero(paths == target)[0]]
    pts = p.grid_x.points(p.grid_x.all_k())
    half = p.grid_x.mu / 2 + np.array([0.06, 0])
    expect = np.all((pts - half >= -0.3 - 1e-9) & (pts + half <= 0.3 + 1e-9), axis=1)
    assert np.array_equal(matched, expect) and 0 < expect.sum() < np.all(np.abs(pts) <= 0.25 + 1e-9, axis=1).sum()


def _sink():
    """g(v, gamma) = v sin(gamma) + 0.3 (the aircraft's sink-rate bound, scaled)."""
    return Binary("+", Binary("*", Var("v"), Call("sin", (Var("gamma"),))), Num(0.3))


def test_where_over_a_box_is_sound_and_at_the_centre_pointwise():
    rng = np.random.default_rng(1)
    c = np.column_stack([rng.uniform(0.5, 1.5, 400), rng.uniform(-0.6, 0.1, 400)])
    r = rng.uniform(0.0, 0.2, (400, 2))
    box = BoxLabel((-10, -10), (10, 10), (), (_sink(),), ("v", "gamma"), "box")
    centre = BoxLabel((-10, -10), (10, 10), (), (_sink(),), ("v", "gamma"), "centre")
    inside = inside_label(box, c, r, 0.0)
    samples = c[:, None, :] + r[:, None, :] * rng.uniform(-1, 1, (400, 64, 2))
    holds = samples[..., 0] * np.sin(samples[..., 1]) + 0.3 >= 0
    assert np.all(holds[inside].all(axis=1))  # sound: inside means every sample satisfies g >= 0
    assert inside.sum() > 100 and (~inside & holds.all(axis=1)).sum() < 60  # and not much lost
    assert np.array_equal(where_holds(centre, c, r), c[:, 0] * np.sin(c[:, 1]) + 0.3 >= -1e-9)
    points = samples[:, 0]
    assert np.array_equal(box.contains(points), points[:, 0] * np.sin(points[:, 1]) + 0.3 >= -1e-9)


def test_a_label_with_conditions_round_trips_through_its_dict():
    label = BoxLabel((0, -1), (2, 1), (((0.5, 0.5), (0.6, 0.6)),), (_sink(),), ("v", "gamma"), "centre")
    again = label_from_dict(label.to_dict())
    assert again == label


WHERE_REACH = """reach home over x1, x2 {
    target [-0.3, 0.3] x [-0.3, 0.3] where x1^2 + x2^2 <= 0.06
}"""


def test_a_predicate_target_is_the_box_target_cut_by_the_condition():
    """Target cells: the cells whose whole box lies in the disc (a cell's farthest corner)."""
    p = problem(spec=WHERE_REACH)
    arr = compute_growth_arrays(p)
    game = GrowthGame(arr, p, p.specs["home"], p.theta_s)
    paths = game.paths[1]["states"][:, 0]
    matched = game.matched[1][np.flatnonzero(paths == p.specs["home"].index("target"))[0]]
    pts = p.grid_x.points(p.grid_x.all_k())
    far = np.abs(pts) + p.grid_x.mu / 2
    expect = np.all(far <= 0.3 + 1e-9, axis=1) & ((far ** 2).sum(axis=1) <= 0.06 + 1e-9)
    assert np.array_equal(matched, expect) and expect.sum() > 4


@pytest.mark.parametrize("spec", [WHERE_REACH, REACH])
def test_both_backends_solve_the_uncertain_predicate_game_alike(spec):
    p = problem("disturbance = (0.005, 0.002)\n    measurement_error = (0.01, 0.005)", spec)
    wins = []
    for backend in ("explicit", "bdd"):
        ctrl = nb.synthesize(nb.abstract(p, backend=backend), "home")
        wins.append(np.sort(p.grid_x.flat(ctrl.initial_points())))
    assert np.array_equal(wins[0], wins[1]) and wins[0].size > 10


AVOIDED = """automaton dodge over x1, x2 {
    avoid [0.35, 0.45] x [-0.2, 1]
    state go in [-1, 1] x [-1, 1] avoid [-0.55, -0.45] x [-1, 0.2]
    state home in [-0.3, 0.3] x [-0.3, 0.3]
    init go, home
    go -> go, home
    home -> home
    final home
}"""
PATTERN = """reach dodge over x1, x2 {
    target [-0.3, 0.3] x [-0.3, 0.3]
    avoid [0.35, 0.45] x [-0.2, 1], [-0.55, -0.45] x [-1, 0.2]
}"""


def test_avoid_lines_of_an_automaton():
    """An automaton's own avoid line cuts every box label, a state's avoid its label only; the
    game on it solves as the reach pattern with both boxes avoided (the home label here lies
    clear of the state's own avoid box)."""
    p = problem(spec=AVOIDED)
    aut = p.specs["dodge"]
    go, home = aut.label("go"), aut.label("home")
    assert len(go.avoid) == 2 and len(home.avoid) == 1
    assert go.contains(np.array([[0.4, 0.5], [-0.5, 0.0], [0.0, 0.9]])).tolist() == [False, False, True]
    wins = [nb.synthesize(nb.abstract(q, backend="explicit"), "dodge").initial_points()
            for q in (p, problem(spec=PATTERN))]
    assert wins[0].shape[0] > 0 and np.array_equal(np.sort(p.grid_x.flat(wins[0])),
                                                   np.sort(p.grid_x.flat(wins[1])))


def test_dopri5_flow_is_the_exact_flow_and_isolates_failing_points():
    plant = Plant(lambda x, u: np.column_stack([-0.5 * x[:, 0] + u[:, 0], np.sqrt(x[:, 1])]),
                  Box([-1, -1], [1, 1]), Box([-1], [1]), integrator=("dopri5", 1e-11, 1e-12))
    x = np.column_stack([np.linspace(-1, 1, 300), np.linspace(0.1, 1, 300)])
    x[17, 1] = -0.5  # sqrt of a negative number: this point's flow fails, and it alone
    u = np.linspace(-1, 1, 300)[:, None]
    y = plant.flow(0.3, x, u)
    e = math.exp(-0.15)
    exact0 = e * x[:, 0] + u[:, 0] * (e - 1) / -0.5
    exact1 = (np.sqrt(np.abs(x[:, 1])) + 0.15) ** 2  # d sqrt(x)/dt = 1/2
    ok = np.arange(300) != 17
    assert np.isnan(y[17]).all() and np.isfinite(y[ok]).all()
    assert np.max(np.abs(y[ok, 0] - exact0[ok])) < 1e-9 and np.max(np.abs(y[ok, 1] - exact1[ok])) < 1e-9


SCOTS = sorted(ROOT.glob("specs/scots_*.ncs"))


@pytest.mark.parametrize("path", SCOTS, ids=lambda p: p.name)
def test_every_scots_file_loads_and_names_its_source(path):
    p = nb.load(path)
    head = path.read_text().splitlines()[0]
    assert head.startswith("# SCOTS v0.2's") and "examples/" in head
    assert p.plant.abstraction == "growth_bound" and p.network.ideal


def test_the_aircraft_is_scots_grid_and_reads_no_altitude():
    p = nb.load(ROOT / "specs/scots_aircraft.ncs")
    assert p.grid_x.shape == (362, 67, 335) and p.grid_u.size == 16
    assert free_coordinates(p.plant).tolist() == [False, False, True]
    assert p.plant.disturbance.tolist() == [0.108, 0.002, 0.0]
    assert np.allclose(p.plant.measurement_error, [0.0125, 0.0025 * math.pi / 180, 0.05])


def _scots_aircraft_target(p) -> np.ndarray:
    """SCOTS's `target` of examples/aircraft/aircraft.cc, transcribed cell by cell in numpy."""
    eta = p.grid_x.mu
    z = np.array([0.0125, 0.0025 / 180 * math.pi, 0.05])
    x = p.grid_x.points(p.grid_x.all_k())
    c_lb, c_ub = x - eta / 2 - z, x + eta / 2 + z
    t_lb, t_ub = np.array([63, -3 * math.pi / 180, 0]), np.array([75, 0, 2.5])
    box = np.all((t_lb <= c_lb) & (c_ub <= t_ub), axis=1)
    sink = x[:, 0] * np.sin(x[:, 1]) - eta[0] / 2 - z[0] - c_ub[:, 0] * (eta[1] / 2 - z[1])
    return box & (-0.91 <= sink)


@pytest.mark.heavy
def test_the_aircraft_target_is_scots_target():
    p = nb.load(ROOT / "specs/scots_aircraft.ncs")
    label = p.specs["land"].label("target")
    x = p.grid_x.points(p.grid_x.all_k())
    ours = inside_label(label, x, p.grid_x.mu / 2 + p.plant.measurement_error, 0.0)
    assert np.array_equal(ours, _scots_aircraft_target(p)) and ours.sum() > 1000


@pytest.mark.heavy
@pytest.mark.parametrize("name, winning", [
    ("scots_aircraft", 2_171_092),             # SCOTS v0.2 on this machine: 285 s, 22 GB
    ("scots_dcdc_bdd", 37_816),                # its BDD engine: reach and stay
    ("scots_dcdc_bdd_recurrence", 37_816),     # its BDD engine: two targets infinitely often
])
def test_scots_examples_win_scots_domain(name, winning):
    p = nb.load(ROOT / f"specs/{name}.ncs")
    ctrl = nb.synthesize(nb.abstract(p, backend="explicit"))
    assert ctrl.initial_winning == winning


def test_a_saved_record_names_the_uncertainty_it_was_made_for():
    """A controller made for one measurement error (or disturbance, flow error bound,
    integrator) is refused for another; plants without them record what they did before."""
    from ncsbdd.errors import NcsbddError
    from ncsbdd.fingerprint import check_fingerprint, fingerprint

    base = problem("measurement_error = (0.01, 0)")
    record = fingerprint(base)
    check_fingerprint(record, problem("measurement_error = (0.01, 0)"), "controller", "saved")
    z = "measurement_error = (0.01, 0)\n    "
    for extra in ("measurement_error = (0.02, 0)", z + "disturbance = 0.01", z + "flow_error = 0",
                  z + "integrator = dopri5(1e-9, 1e-9)", ""):
        other = problem(extra)
        with pytest.raises(NcsbddError, match="saved for another problem"):
            check_fingerprint(record, other, "controller", "saved")
    assert set(fingerprint(problem())) == {"semantics", "grid_x", "grid_u", "tau", "n_min", "n_max",
                                           "substeps", "flow_at_probes"}


NCS_NETWORK = """network {
    sampling  = 0.1
    bandwidth = 1000000
    compute   = [0, 0]
    delay     = [0.08, 0.12]
    wait_max  = 0
}"""


def test_both_backends_agree_on_a_predicate_safe_set_behind_a_real_network():
    """N = 2..3: the tube's later boxes (under the held input) meet the condition too."""
    text = DECOUPLED.replace("EXTRA", "measurement_error = 0.01").replace(
        "network {\n    ideal\n    sampling = 0.3\n}", NCS_NETWORK).replace(
        "SPEC", "safe keep over x1, x2 { [-0.9, 0.9] x [-0.9, 0.9] where x1 + x2 <= 0.9 and x1 - x2 >= -1.2 }")
    p = nb.problem.from_problem_file(parse_problem(text, "ncs.ncs"))
    assert (p.n_min, p.n_max) == (2, 3)
    wins = [np.sort(p.grid_x.flat(nb.synthesize(nb.abstract(p, backend=b), "keep").initial_points()))
            for b in ("explicit", "bdd")]
    assert np.array_equal(wins[0], wins[1]) and wins[0].size > 20
    plain = nb.problem.from_problem_file(parse_problem(text.replace(
        " where x1 + x2 <= 0.9 and x1 - x2 >= -1.2", ""), "ncs.ncs"))
    free = nb.synthesize(nb.abstract(plain, backend="explicit"), "keep").initial_points()
    assert wins[0].size < free.shape[0]  # the conditions cut the set
