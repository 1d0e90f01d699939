"""The linear-time explicit solvers (`synthesis/linear/`) against the sweeping fixed points of
`fixpoint.py`: the same winning entries, ranks, enabled inputs (matched paths) and iteration
counts, on random small growth-bound games (ideal network and NCS, safety and reach-avoid), on
small concise products (safety, reach, Buchi) and on the shipped problems (heavy)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import ncsbdd as nb
from ncsbdd.errors import ParameterError
from ncsbdd.growth.game import GrowthGame
from ncsbdd.synthesis import synthesize_concise
from ncsbdd.spec.parser import parse_problem
from ncsbdd.synthesis.growth import synthesize_growth
from ncsbdd.synthesis.linear import GrowthIdealSolver, frontier
from test_growth_simulate import NCS, problem

ROOT = Path(__file__).resolve().parent.parent

def _problem(a: float, b: float, mu: float, delay, free: bool = False) -> nb.Problem:
    """`test_growth_simulate`'s 2-D linear plant (9 x 9 to 21 x 21 cells), on the ideal network at
    tau = 0.2 (`delay` None) or behind `delay`; with `free`, `x2'` does not read `x1`: the flow
    translates `x1` (factored arrays)."""
    text = NCS.replace("A*x1 + ", "") if free else NCS
    return problem(a=a, b=b, delay=delay or (0.0, 0.0), mu=mu, ideal=delay is None, text=text, ideal_tau=0.2)


def _both(problem: nb.Problem, spec: str):
    """The controllers of both solvers on one model."""
    model = nb.abstract(problem, backend="explicit")
    automaton = problem.specs[spec]
    return [synthesize_growth(model, automaton, problem.theta_s, solver=s) for s in ("linear", "sweep")]


def _same(linear, sweep) -> None:
    assert np.array_equal(linear.entries, sweep.entries)
    assert np.array_equal(linear.rank, sweep.rank)
    assert np.array_equal(linear.words, sweep.words)
    assert np.array_equal(linear.path_bits, sweep.path_bits)
    assert linear.info["iterations"] == sweep.info["iterations"]
    assert linear.initial_winning == sweep.initial_winning


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(a=st.floats(-1.0, 1.0), b=st.floats(-1.5, 0.5), mu=st.sampled_from([0.1, 0.125, 0.2, 0.25]),
       delay=st.sampled_from([None, (0.08, 0.12), (0.11, 0.14)]), spec=st.sampled_from(["box", "home"]),
       free=st.booleans())
def test_linear_solvers_match_the_sweeping_fixed_points(a, b, mu, delay, spec, free):
    """Random small games: unstable or stable plants, both networks, safety and reach-avoid,
    with and without a free coordinate; identical controllers entry by entry (and not all of
    them empty: see the next test)."""
    linear, sweep = _both(_problem(a, b, mu, delay, free), spec)
    _same(linear, sweep)


@pytest.mark.parametrize("delay", [None, (0.08, 0.12)])
@pytest.mark.parametrize("spec", ["box", "home"])
def test_the_compared_games_have_layers(delay, spec):
    """The comparison is not vacuous: these games are won somewhere, not everywhere, and the
    reach games have several ranks."""
    linear, sweep = _both(_problem(0.5, -1.0, 0.1, delay), spec)
    _same(linear, sweep)
    assert 0 < linear.winning < linear.info["product_states"]
    if spec == "home":
        assert linear.rank.max() >= 5


def _boxes(arrays):
    """Every move's successor box `(lo, hi, inside)`, (n_x, n_u, n), from the arrays' own
    `box` (cell coordinates, no padding, no stencil)."""
    xi, u = np.meshgrid(np.arange(arrays.n_x), np.arange(arrays.n_u), indexing="ij")
    return arrays.box(1, xi, u)


@pytest.mark.parametrize("a, free", [(0.5, False), (-1.0, False), (0.0, True)])
def test_stored_preimages_are_the_boxes_that_hold_a_cell(a, free):
    """The CSR pre-images (offsets per read point of the target, padded grid) give exactly the
    moves whose box lies in the grid and holds the cell, once each, for every cell; with a
    free coordinate the read grid has one point per `x2` (9, not 81)."""
    problem = _problem(a, -0.3, 0.25, None, free)
    model = nb.abstract(problem, backend="explicit")
    assert model.arrays.lo_off.shape[0] == (9 if free else 81)
    game = GrowthGame(model.arrays, problem, problem.specs["box"], problem.theta_s)
    solver = GrowthIdealSolver(game)
    lo, hi, inside = _boxes(model.arrays)
    for cell in range(model.arrays.n_x):
        moves = solver.preimage(np.array([cell]))
        got = moves[solver.start.reshape(-1)[moves] != solver.never]
        pairs = list(zip(solver.unpad[got // solver.n_u].tolist(), (got % solver.n_u).tolist()))
        k = model.arrays.k_cells[cell]
        holds = inside & np.all((lo <= k) & (k <= hi), axis=-1)
        assert len(pairs) == len(set(pairs))
        assert set(pairs) == set(zip(*(c.tolist() for c in np.nonzero(holds))))


@pytest.mark.parametrize("a", [0.5, -1.0])
def test_first_cell_preimages_are_the_boxes_that_hold_a_cell(a):
    """`frontier.GrowthCellSolver` (every coordinate read): its pre-images by first cell give
    exactly the moves whose box lies in the grid and holds the cell, once each, for every cell,
    and its counters are the stencil solver's."""
    problem = _problem(a, -0.3, 0.25, None)
    model = nb.abstract(problem, backend="explicit")
    game = GrowthGame(model.arrays, problem, problem.specs["box"], problem.theta_s)
    assert frontier.takes(game)
    solver = frontier.GrowthCellSolver(game)
    lo, hi, inside = _boxes(model.arrays)
    for cell in range(model.arrays.n_x):
        moves = solver.preimage(np.array([cell]))
        pairs = list(zip((moves // solver.n_u).tolist(), (moves % solver.n_u).tolist()))
        k = model.arrays.k_cells[cell]
        holds = inside & np.all((lo <= k) & (k <= hi), axis=-1)
        assert len(pairs) == len(set(pairs))
        assert set(pairs) == set(zip(*(c.tolist() for c in np.nonzero(holds))))
    reference = GrowthIdealSolver(game)
    assert np.array_equal(solver.start, reference.start[reference.pad])


@pytest.mark.parametrize("spec", ["box", "home"])
@pytest.mark.parametrize("packed", [True, False])
def test_first_cell_solver_matches_the_stencil_solver(spec, packed, monkeypatch):
    """Both linear solvers of the ideal network, on a model every coordinate of which is read:
    the same ranks, input words and iteration counts (and the first-cell one is the default);
    also with the index built by its fallbacks (the keys sorted apart from the codes, the
    extents tested per dimension)."""
    if not packed:  # and the extents compared dimension by dimension
        build = frontier.GrowthCellSolver._index
        monkeypatch.setattr(frontier.GrowthCellSolver, "_index",
                            lambda self, *args, fits: build(self, *args, fits=False) if not fits else False)
        monkeypatch.setattr(frontier, "PASSES_MAX", 0)
    problem = _problem(0.5, -1.0, 0.1, None)
    model = nb.abstract(problem, backend="explicit")
    game = GrowthGame(model.arrays, problem, problem.specs[spec], problem.theta_s)
    assert frontier.takes(game)
    close = np.ones((game.n_q + 1) * game.n_s, dtype=bool)
    run = ("safety", (close,)) if spec == "box" else ("attractor", (np.zeros_like(close), close))
    got = getattr(frontier.GrowthCellSolver(game), run[0])(*run[1])
    want = getattr(GrowthIdealSolver(game), run[0])(*run[1])
    for g, w in zip(got, want):
        assert np.array_equal(g, w)
    assert packed == (frontier.GrowthCellSolver(game).code.dtype == np.uint32)
    assert (got[0] >= 0).any() and (got[0] < 0).any()


@pytest.mark.heavy
@pytest.mark.parametrize("kind", ["safety", "final"])
def test_first_cell_solver_on_a_four_state_automaton_matches_the_sweep(kind):
    """The shipped recurrence DC-DC's automaton (four states, q_init's two successors) as a
    safety game (every label a large box, no accepting state) and as a reach game (`final at2`):
    the first-cell solver's controller is the sweep's, entry by entry, and wins somewhere."""
    text = (ROOT / "specs" / "scots_dcdc_bdd_recurrence.ncs").read_text()
    if kind == "final":
        text = text.replace("    accept at2\n", "    final at2\n")
    else:
        text = text.replace("    accept at2\n", "")
        for old, new in (("to1 in [0, 2] x [4, 7]", "to1 in [1.15, 1.55] x [5.45, 5.85]"),
                         ("to2 in [0, 2] x [4, 7]", "to2 in [1.15, 1.5] x [5.45, 5.85]"),
                         ("at1 in [1.3, 1.6] x [5.7, 5.9]", "at1 in [1.2, 1.55] x [5.5, 5.85]"),
                         ("at2 in [0.8, 1.1] x [5, 5.2]", "at2 in [1.15, 1.5] x [5.45, 5.8]")):
            text = text.replace(old, new)
    problem = nb.problem.from_problem_file(parse_problem(text, "cycle.ncs"))
    linear, sweep = _both(problem, "cycle")
    _same(linear, sweep)
    assert linear.kind == kind and linear.initial_winning > 0 and len(problem.specs["cycle"].states) == 4


def test_the_first_cell_solver_refuses_a_free_coordinate():
    problem = _problem(0.0, -0.3, 0.25, None, free=True)
    model = nb.abstract(problem, backend="explicit")
    game = GrowthGame(model.arrays, problem, problem.specs["box"], problem.theta_s)
    assert not frontier.takes(game)
    with pytest.raises(ParameterError, match="every coordinate read"):
        frontier.GrowthCellSolver(game)


def test_an_unknown_solver_is_refused():
    problem = _problem(0.5, -1.0, 0.25, None)
    model = nb.abstract(problem, backend="explicit")
    with pytest.raises(ParameterError, match="solver"):
        synthesize_growth(model, problem.specs["box"], problem.theta_s, solver="queue")


@pytest.mark.heavy
@pytest.mark.parametrize("name", ["scots_vehicle", "scots_dcdc", "sense_vehicle_ncs"])
def test_shipped_growth_problems_match_the_sweep(name):
    """Every shipped growth-bound problem: the same controller from both solvers (and the
    vehicle's winning domain is SCOTS's)."""
    problem = nb.load(ROOT / "specs" / f"{name}.ncs")
    linear, sweep = _both(problem, problem.spec if isinstance(problem.spec, str) else problem.spec.name)
    _same(linear, sweep)
    if name == "scots_vehicle":
        assert linear.initial_winning == 48158


# ---- the concise model (ExplicitGame) --------------------------------------------------------

def _concise_both(name: str, spec: str, mu_x: float, mu_u: float, theta_s: float | None = None):
    problem = nb.load(ROOT / "specs" / f"{name}.ncs").with_quantization(mu_x=mu_x, mu_u=mu_u)
    model = nb.abstract(problem, backend="explicit")
    theta = problem.theta_s if theta_s is None else theta_s
    return [synthesize_concise(model, problem.specs[spec], theta, solver=s) for s in ("linear", "sweep")]


def _same_concise(linear, sweep) -> None:
    assert np.array_equal(linear.key, sweep.key)
    assert np.array_equal(linear.rank, sweep.rank)
    assert np.array_equal(linear.table, sweep.table)
    assert linear.info["iterations"] == sweep.info["iterations"]
    assert linear.initial_winning == sweep.initial_winning


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=st.sampled_from([("pendulum_reach", "park"), ("pendulum_safe", "stay"),
                             ("borri2012_loop_a_coarse", "track_a")]),
       mu_x=st.sampled_from([0.2, 0.25]), precision=st.floats(0.5, 2.0))
def test_concise_linear_solver_matches_the_sweep(case, mu_x, precision):
    """Small concise products (reach, safety, a trajectory; hold counts 1..3) at random spec
    precisions: the same winning entries, ranks, enabled inputs and iterations."""
    linear, sweep = _concise_both(*case, mu_x, 2.0, precision * mu_x)
    _same_concise(linear, sweep)


def test_concise_buchi_by_attractors_matches_the_sweep():
    """The Buchi game (`swing`: 14 ranks in its last attractor) as nested attractors."""
    linear, sweep = _concise_both("pendulum_reach", "swing", 0.2, 2.0)
    _same_concise(linear, sweep)
    assert linear.rank.max() >= 10 and 0 < linear.winning


@pytest.mark.heavy
@pytest.mark.parametrize("name, spec", [("borri2012_loop_a_coarse", "track_a"), ("borri2012_loop_b_coarse", "track_b"),
                                        ("pendulum_reach", "park"), ("pendulum_reach", "swing"),
                                        ("pendulum_safe", "stay")])
def test_shipped_concise_problems_match_the_sweep(name, spec):
    """The shipped concise problems at their own grids: the same controller from both solvers."""
    problem = nb.load(ROOT / "specs" / f"{name}.ncs")
    model = nb.abstract(problem, backend="explicit")
    linear, sweep = (synthesize_concise(model, problem.specs[spec], problem.theta_s, solver=s)
                     for s in ("linear", "sweep"))
    _same_concise(linear, sweep)
