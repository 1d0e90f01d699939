"""On-the-fly synthesis against the full fixed points: same verdicts, inputs the full game allows."""

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings, strategies as st

import ncsbdd as nb
from ncsbdd.cli import main
from ncsbdd.spec import Automaton, BoxLabel
from conftest import LOOPS, PENDULUM_SAFE
from test_synthesis import small_games

#: the file and the conftest fixture that holds its full controller (None: solved here)
SHIPPED = [pytest.param("specs/borri2012_loop_b_coarse.ncs", "coarse_b", marks=LOOPS),
           pytest.param("specs/pendulum_safe.ncs", "pendulum_safe", marks=PENDULUM_SAFE),
           ("specs/pendulum_reach.ncs", None)]


def agree(problem, spec, theta, x0_indices, full=None):
    """Lazy and full synthesis agree at every x0; every played input keeps the full game won."""
    if full is None:
        full = nb.synthesize(nb.abstract(problem, backend="explicit"), spec, spec_precision=theta)
    won = set(map(tuple, full.initial_points().tolist()))
    gx = problem.grid_x
    for idx in x0_indices:
        k = gx.unflat(np.array([idx]))[0]
        lazy = nb.synthesize(problem, spec, spec_precision=theta, lazy=True, x0=gx.points(k[None])[0])
        assert (lazy.info["verdict"] == "winning") == (tuple(k.tolist()) in won), k
        at = full.lookup(lazy.key)
        assert (at >= 0).all()  # every state the lazy controller wins from, the full one does
        table = full.enabled_table if full.kind == "safety" else None
        for i in np.random.default_rng(idx).permutation(at.size)[:150]:
            fi, u = at[i], int(lazy.choice[i])
            if u < 0:  # a final state: the run ends there
                continue
            if table is not None:
                assert table[fi, u]  # safety: the maximal controller enables it
            for n_next in range(problem.n_min, problem.n_max + 1):  # final: every successor stays won
                assert full.next_entry(fi, u, n_next, lazy.next_sample(i, u, n_next)) >= 0
    return full


@pytest.mark.parametrize("path,solved", SHIPPED)
def test_shipped_coarse_files_agree_with_the_full_synthesis(path, solved, request):
    if solved is None:
        problem = nb.load(path)
        full = nb.synthesize(nb.abstract(problem, backend="explicit"))
    else:
        fixture = request.getfixturevalue(solved)  # (problem, [model,] controller)
        problem, full = fixture[0], fixture[-1]
    rng = np.random.default_rng(1)
    winners = problem.grid_x.flat(full.initial_points())
    picks = np.concatenate([rng.permutation(winners)[:3], rng.choice(problem.grid_x.size, 4, replace=False)])
    agree(problem, None, None, picks, full)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(small_games(), st.data())
def test_random_small_games_agree_with_the_full_synthesis(game, data):
    problem, spec, theta = game
    assume(not spec.accept)  # Buchi games are refused on the fly (tested below)
    picks = data.draw(st.lists(st.integers(0, problem.grid_x.size - 1), min_size=2, max_size=3, unique=True))
    agree(problem, spec, theta, picks)


def test_lazy_controller_saves_loads_and_simulates(tmp_path):
    problem = nb.load("specs/borri2012_loop_b_coarse.ncs")
    ctrl = nb.synthesize(problem, lazy=True, x0=[0.5, 0.5])
    assert ctrl.info["verdict"] == "winning" and ctrl.initial_winning == 1
    again = nb.Controller.load(ctrl.save(tmp_path / "c"), problem)
    assert np.array_equal(again.key, ctrl.key) and np.array_equal(again.choice, ctrl.choice)
    report = nb.simulate(problem, again, runs=40, seed=3)
    s = report.summary()
    assert s["violations"] == 0 and s["controller_lost"] == 0


def test_buchi_is_refused_and_x0_is_required():
    problem = nb.load("specs/borri2012_loop_b_coarse.ncs")
    anywhere = BoxLabel((-np.inf,) * 2, (np.inf,) * 2)
    visit = Automaton("visit", ("z1", "z2"), ("a", "b"), (anywhere, BoxLabel((-0.2, -0.2), (0.2, 0.2))),
                      frozenset(["a"]), (("a", "a"), ("a", "b"), ("b", "a")), accept=frozenset(["b"]))
    with pytest.raises(nb.SpecError, match="Buchi"):
        nb.synthesize(problem, visit, lazy=True, x0=[0.5, 0.5])
    with pytest.raises(nb.ParameterError, match="x0"):
        nb.synthesize(problem, lazy=True)
    with pytest.raises(nb.ParameterError, match="outside X"):
        nb.synthesize(problem, lazy=True, x0=[3.0, 0.0])


def test_paper_loop_a_at_mu_x_loses_at_the_first_block():
    # x0 = (0.5, -0.4726) holding u = 0: x_1 = 0.4 after one sample (Q_a's second point), and
    # when the network realizes N' = 3 first, the second sample is forced under the held input
    # to [phi(F(x0, 0), 0)] with x1 = 0.3024, 0.0024 from Q_a's 0.3: theta_s >= 0.0024 is needed
    problem = nb.load("specs/borri2012_loop_a.ncs")
    gx = problem.grid_x
    step = lambda x, u: gx.points(gx.quantize(problem.plant.flow(problem.tau, x, np.array([[u]]))))
    x1 = step(np.array([[0.5, -0.4726]]), 0.0)
    assert x1[0, 0] == pytest.approx(0.4, abs=1e-9)
    assert step(x1, 0.0)[0, 0] == pytest.approx(0.3024, abs=1e-9)
    ctrl = nb.synthesize(problem, lazy=True, x0=[0.5, -0.4726])  # theta_s = mu_x = 2e-4
    assert ctrl.info["verdict"] == "losing" and ctrl.info["explored_states"] == 1


def test_cli_lazy_json(tmp_path, capsys):
    import json
    assert main(["synth", "specs/borri2012_loop_b_coarse.ncs", "--lazy", "--x0", "0.5", "0.5",
                 "--out", str(tmp_path / "c"), "--json", "--quiet"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["verdict"] == "winning" and data["explored_states"] > 1
    assert {"seconds", "peak_memory_mb", "depth"} <= set(data)
    assert main(["synth", "specs/borri2012_loop_b_coarse.ncs", "--lazy", "--out", str(tmp_path / "d"),
                 "--quiet"]) == 2  # no x0 in the file, none given


def wins_and_loses_at_half(problem):
    """The file's theta_s wins from its x0 (40 simulated runs, no violation); theta_s / 2 loses."""
    import dataclasses
    won = nb.synthesize(problem, lazy=True)
    assert won.info["verdict"] == "winning"
    half = nb.synthesize(dataclasses.replace(problem, spec_precision=problem.spec_precision / 2), lazy=True)
    assert half.info["verdict"] == "losing"
    report = nb.simulate(problem, won, runs=40, seed=1)
    assert report.violations == 0 and report.summary()["max_deviation"] <= report.guarantee


def test_paper_loop_b_full_precision_wins_at_its_theta_and_loses_at_half():
    from ncsbdd.synthesis.lazy.start import best_initial_input, forced_samples
    problem = nb.load("specs/borri2012_loop_b_full.ncs")
    spec = problem.specs["track_b"]
    # the shipped a0 is the derived one: its three forced samples come within 0.093 of Q_b's
    # next three points, and no input of the grid comes nearer (checked on a stride of inputs)
    a0, margin = best_initial_input(problem, spec, problem.x0)
    assert a0 == pytest.approx(problem.initial_input) and margin == pytest.approx(0.093, abs=1e-3)
    gu, gx = problem.grid_u, problem.grid_x
    some = np.arange(0, gu.size, 97)
    pts = gx.points(gx.unflat(forced_samples(problem, problem.x0, some).ravel())).reshape(some.size, 3, 2)
    targets = np.array([[0.4, 0.3], [0.3, 0.2], [0.2, 0.1]])
    assert np.abs(pts - targets).max(axis=(1, 2)).min() >= margin - 1e-9
    wins_and_loses_at_half(problem)


@pytest.mark.heavy
def test_paper_loop_a_full_precision_wins_at_its_theta_and_loses_at_half():
    # about half a minute: python -m pytest -m heavy tests/test_lazy.py
    wins_and_loses_at_half(nb.load("specs/borri2012_loop_a_full.ncs"))
