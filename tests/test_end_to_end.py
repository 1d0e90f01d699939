"""The shipped coarse problems, end to end: file -> model -> controller -> 1000 closed-loop runs."""

import pytest

import ncsbdd as nb
from ncsbdd.api import simulate
from ncsbdd.simulate import simulate_shared
from ncsbdd.stability import certify
from conftest import LOOPS

#: one xdist worker solves the shipped loops (conftest) for this module and the others that use them
pytestmark = LOOPS


@pytest.fixture(scope="module")
def solved(coarse_a, coarse_b):
    """specs/borri2012_loop_{a,b}_coarse.ncs with their explicit controllers (conftest)."""
    return {"a": coarse_a, "b": coarse_b}


@pytest.mark.slow
@pytest.mark.parametrize("name", ["a", "b"])
def test_thousand_runs_certified_no_violation(solved, name):
    problem, ctrl = solved[name]
    assert ctrl.initial_winning > 0
    s = simulate(problem, ctrl, runs=1000, seed=0).summary()
    assert s["runs"] == 1000 and s["certified"]
    assert s["violations"] == 0 and s["max_deviation"] <= s["guarantee"]
    assert problem.n_min <= s["n_realized_min"] <= s["n_realized_max"] <= problem.n_max
    assert s["network_inside_model"]


@pytest.mark.slow
def test_uncertified_metric_reports_deviations_only(solved):
    problem, ctrl = solved["a"]
    identity = certify(problem.plant, problem.tau, float(max(problem.grid_x.mu)), metric="identity")
    assert not identity.certified
    s = simulate(problem, ctrl, runs=200, seed=0, certificate=identity).summary()
    assert s["guarantee"] is None and s["violations"] is None
    assert s["max_deviation"] > 0 and "no guarantee" in s["note"]


@pytest.mark.slow
def test_over_delayed_network_is_outside_the_model(solved):
    problem, ctrl = solved["b"]
    slow = nb.Network(sampling=0.2, bandwidth=1000, compute=(0.001, 0.01), delay=(0.1, 0.42), wait_max=0.1)
    with pytest.warns(UserWarning):
        s = simulate(problem, ctrl, runs=200, seed=0, network=slow).summary()
    assert s["n_realized_max"] > problem.n_max
    assert s["runs_outside_hold_range"] > 0 and s["model_mismatch"]


@pytest.mark.slow
def test_two_loops_on_one_medium(solved):
    report = simulate_shared([solved["a"], solved["b"]], runs=50, seed=0)
    summary = report.summary()
    assert len(summary["loops"]) == 2 and summary["runs"] == 50
    for name, loop in summary["loops"].items():
        assert set(loop["delays"]) >= {"wait", "delay", "compute", "round_trip", "hold_count"}
        assert loop["delays"]["hold_count"]["inside"] == summary["hold_counts_inside"][name]
        # two computations of one verdict: per-iteration bound checks (delays_inside_model)
        # against the realized ranges of every network time (each "inside" flag)
        inside = [value["inside"] for value in loop["delays"].values() if "inside" in value]
        assert len(inside) >= 6  # wait, delay, compute, losses, round trip, hold count
        assert summary["delays_inside_model"][name] == all(inside)
        # queueing on the shared medium may stretch a wait past wait_max, but at B = 1000 the
        # round trips, hence the hold counts, stay inside each loop's model
        assert summary["hold_counts_inside"][name] and loop["delays"]["round_trip"]["inside"]
