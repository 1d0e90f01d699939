"""Closed-loop simulation: timing semantics on exact plants, the paper's loops, negative controls."""

from __future__ import annotations

import json
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ncsbdd.controller import Controller
from ncsbdd.errors import ParameterError, SpecError
from ncsbdd.grid import Box
from ncsbdd.api import abstract
from ncsbdd.network import Network
from ncsbdd.plant import Plant
from ncsbdd.problem import Problem, load
from ncsbdd.api import simulate
from ncsbdd.simulate import (DISTRIBUTIONS, Draws, SimulationWarning, hops,
                             simulate_shared)
from ncsbdd.spec import reach
from ncsbdd.stability import certify
from ncsbdd.api import synthesize
from conftest import LOOPS

#: one xdist worker solves the shipped loops (conftest) for this module and the others that use them
pytestmark = LOOPS

SPECS = Path(__file__).resolve().parent.parent / "specs"
#: the spec precision of specs/borri2012_loop_a_coarse.ncs (its `spec_precision`)
THETA_S_A = 0.15


def _problem(path: str, name: str, **quantization) -> Problem:
    """A shipped problem file (the ones the README and benchmarks use), renamed for reports."""
    problem = load(SPECS / path)
    return replace(problem.with_quantization(**quantization) if quantization else problem, name=name)


@pytest.fixture(scope="module")
def loop_a(coarse_a):
    """The paper's loop a at mu_x = 0.05, mu_u = 1, theta_s = 0.15: N = 1..3 (the shipped file's
    controller, solved once in conftest)."""
    problem = replace(coarse_a[0], name="a")
    ctrl = coarse_a[1]
    assert (problem.n_min, problem.n_max) == (1, 3) and ctrl.initial_winning > 0
    assert problem.theta_s == THETA_S_A
    return problem, ctrl


@pytest.fixture(scope="module")
def loop_b():
    """The paper's loop b at mu_x = 0.05, mu_u = 1, theta_s = 0.25: N = 2..4."""
    problem = _problem("borri2012_loop_b_coarse.ncs", "b", mu_u=1.0)  # coarser inputs: faster tests
    ctrl = synthesize(abstract(problem, backend="explicit"))
    assert (problem.n_min, problem.n_max) == (2, 4) and ctrl.initial_winning > 0
    return problem, ctrl


class _Cert:
    """A stand-in certificate (the real one is tested in test_stability)."""

    def __init__(self, theta):
        self.theta, self.certified, self.failure = theta, theta is not None, None if theta else "stub"


# ---- exact plants: x' = u on a unit grid with tau = 1, so [phi(x, u)] = x + u exactly ----------

def integrator(delay_min: float, dropouts: int = 0) -> tuple[Problem, Controller]:
    """Reach x in [9, 12] on x' = u, u in {-1, 0, 1}; delay_min 0.6 gives N = 2..3, 0.3 N = 1..3."""
    plant = Plant(lambda x, u: np.broadcast_to(u, x.shape).copy(), Box([0], [12]), Box([-1], [1]),
                  ("x",), ("u",))
    net = Network(sampling=1.0, bandwidth=1e6, compute=(0.01, 0.01), delay=(delay_min, 1.2),
                  wait_max=0.0, dropouts_max=dropouts)
    spec = reach("x", [9], [12], name="far")
    problem = Problem(plant, net, 1.0, 1.0, specs={"far": spec}, name="integrator")
    return problem, synthesize(abstract(problem, backend="explicit"), spec)


def test_timing_semantics_match_the_tubes_exactly():
    problem, ctrl = integrator(0.6)
    assert (problem.n_min, problem.n_max) == (2, 3)
    rep = simulate(problem, ctrl, runs=40, seed=1, jitter=False, certificate=False)
    for r in rep.runs:
        # the plant integrates the ZoH: x(j+1) - x(j) is the input held on [j, j+1]
        held = [r.inputs[np.searchsorted(r.switch_at, j, side="right") - 1, 0] for j in range(r.samples - 1)]
        np.testing.assert_allclose(np.diff(r.x[:, 0]), held, atol=1e-9)
        # a0 was applied at -tau; each input is applied when its iteration's hold count ends
        assert r.switch_at[0] == -1
        np.testing.assert_array_equal(np.diff(r.switch_at), r.holds)
        # and the controller's symbolic tube is the real trajectory (the quantizer is exact here)
        assert r.max_tube_deviation < 1e-9 and r.max_deviation < 1e-9
        # each block's hold count is the realized count of the input its predecessor switched to
        np.testing.assert_array_equal(r.block_n[1:], r.holds[: r.block_n.size - 1])
        np.testing.assert_array_equal(r.block_start[1:], np.cumsum(r.block_n)[:-1])
    # least-rank path tracking: every reach run reaches the target
    assert rep.summary()["ends"] == {"reached": 40}


def test_hold_count_one_after_the_start_agrees_with_the_model():
    """N' = 1 switches to u at T' - 1, and the model's xi' = [phi(x_N, u)] (DESIGN.md Sec. 4) says so."""
    problem, ctrl = integrator(0.3)
    assert (problem.n_min, problem.n_max) == (1, 3)
    rep = simulate(problem, ctrl, runs=60, seed=2, jitter=False, certificate=False)
    with_n1 = [r for r in rep.runs if r.n1_blocks]
    assert with_n1 and len(with_n1) < len(rep.runs)
    switched = 0
    for r in with_n1:
        for k in np.flatnonzero(r.block_n[1:] == 1) + 1:
            t, (b, u) = r.block_start[k], r.inputs[k - 1: k + 1, 0]  # block k is (xi', b, u, 1)
            # x' = u on a unit grid: the step into the block adds the input chosen before it, u
            assert r.tube[t, 0] == pytest.approx(r.tube[t - 1, 0] + u, abs=1e-9)
            switched += u != b
    assert switched > 0  # some of those blocks changed the input, where [phi(x_N, b)] would be off
    s = rep.summary()
    assert s["runs_with_n1_blocks"] == len(with_n1)
    assert s["max_tube_deviation"] < 1e-9 and s["max_tube_deviation_without_n1"] < 1e-9


def test_dropouts_per_iteration_fit_the_model_and_consecutive_ones_do_not():
    problem, ctrl = integrator(0.6, dropouts=1)
    t = problem.timing
    lossy = Draws(loss_probability=0.6)
    rep = simulate(problem, ctrl, runs=40, seed=3, jitter=False, certificate=False, draws=lossy)
    it = np.concatenate([r.iterations["losses"] for r in rep.runs])
    rtt = np.concatenate([r.iterations["round_trip"] for r in rep.runs])
    assert it.max() == 1 and rtt.max() <= t.delta_max + 1e-9
    assert rep.summary()["network_inside_model"]
    with pytest.warns(SimulationWarning):  # 2 T_loss in one round trip can exceed N_max
        literal = simulate(problem, ctrl, runs=40, seed=3, jitter=False, certificate=False,
                           draws=replace(lossy, dropout_rule="consecutive"))
    delays = literal.summary()["delays"]
    assert delays["losses_per_iteration"]["realized"][1] == 2
    assert not delays["round_trip"]["inside"]


# ---- the paper's loop a ------------------------------------------------------------------------

def test_loop_a_inside_the_model_and_certified(loop_a):
    problem, ctrl = loop_a
    cert = certify(problem.plant, problem.tau, 0.05)  # the default certificate, held by the test
    assert cert.certified
    rep = simulate(problem, ctrl, runs=150, seed=0, certificate=cert)
    s = rep.summary()
    json.dumps(s)  # JSON-ready as it is
    assert {"runs", "violations", "max_deviation", "guarantee", "n_realized_min", "n_realized_max"} <= set(s)
    assert s["runs"] == 150 and s["certified"]
    assert s["theta"] == cert.theta and s["theta_s"] == THETA_S_A
    assert s["guarantee"] == pytest.approx(cert.theta + THETA_S_A)
    assert s["violations"] == 0 and s["max_deviation"] <= s["guarantee"]
    assert problem.n_min <= s["n_realized_min"] <= s["n_realized_max"] <= problem.n_max
    assert s["network_inside_model"] and not s["model_mismatch"]
    assert s["ends"] == {"horizon": 150}
    assert rep.horizon == 15 + 3 * 3
    for r in rep.runs:
        # the chain spec assigns q_j to sample j (the last state repeats)
        np.testing.assert_array_equal(r.spec_state, np.minimum(np.arange(r.samples), 14))
        assert problem.grid_x.locate(r.x0[None, :])[0] == r.x0_index


def test_symbolic_mode_follows_the_controller(loop_a):
    problem, ctrl = loop_a
    rep = simulate(problem, ctrl, runs=25, seed=4, certificate=False)
    for r in rep.runs:
        entries = r.block_entry
        assert entries[0] == ctrl.initial_entry(r.x0_index)
        for k in range(1, entries.size):
            u = ctrl.choose(entries[k - 1])
            assert entries[k] == ctrl.next_entry(entries[k - 1], u, r.block_n[k])
            assert r.inputs[k, 0] == pytest.approx(problem.grid_u.points(problem.grid_u.unflat([u]))[0, 0])
            # the block is the successor's: its hold count, and its first sample as the tube's
            n, xi = (int(v[0]) for v in ctrl.decode(ctrl.key[entries[k: k + 1]])[:2])
            assert r.block_n[k] == n
            np.testing.assert_allclose(r.tube[r.block_start[k]], ctrl.grid_x.points(ctrl.grid_x.unflat([xi]))[0])


def test_uncertified_reports_deviations_without_a_verdict(loop_a):
    problem, ctrl = loop_a
    rep = simulate(problem, ctrl, runs=20, seed=0, certificate=False)
    s = rep.summary()
    assert s["guarantee"] is None and s["violations"] is None and not s["certified"]
    assert s["max_deviation"] > 0 and "no guarantee is established" in s["note"]
    # a notebook shows a few lines, not the runs' arrays
    text = repr(rep)
    assert len(text.splitlines()) <= 4 and len(text) < 600
    assert "20 runs" in text and "no guarantee" in text and f"{s['max_deviation']:.4g}" in text
    assert "horizon 20" in text and "model [1, 3]" in text
    assert repr(rep.runs[0]).count("\n") == 0 and len(repr(rep.runs[0])) < 200


def test_tight_guarantee_counts_violations(loop_a):
    problem, ctrl = loop_a
    rep = simulate(problem, ctrl, runs=40, seed=0, certificate=_Cert(0.0))
    s = rep.summary()
    assert s["guarantee"] == pytest.approx(0.0 + THETA_S_A) and s["violations"] > 0
    assert sum(p["violated"] for p in rep.per_run()) == s["violations"]
    loose = simulate(problem, ctrl, runs=40, seed=0, certificate=_Cert(0.3)).summary()
    assert loose["guarantee"] == pytest.approx(0.3 + THETA_S_A) and loose["violations"] == 0


def test_a_run_violates_when_a_deviation_exceeds_the_guarantee(loop_a):
    """Runs with known deviations against theta + theta_s = 0.05 + 0.1, tolerance 1e-9."""
    problem, ctrl = loop_a
    rep = replace(simulate(problem, ctrl, runs=1, seed=0, certificate=False), theta=0.05, theta_s=0.1)
    assert rep.guarantee == pytest.approx(0.15)
    peaks = {0.0: False, 0.1: False, 0.15: False, 0.15 + 5e-10: False, 0.15 + 1e-6: True, 0.4: True}
    runs = [replace(rep.runs[0], run=i, deviation=np.array([0.0, peak, 0.01]))
            for i, peak in enumerate(peaks)]
    made = replace(rep, runs=runs)
    assert [made.violated(r) for r in runs] == list(peaks.values())
    assert [p["violated"] for p in made.per_run()] == list(peaks.values())
    assert made.violations == 2 and made.summary()["violations"] == 2
    unknown = replace(made, theta=None)
    assert unknown.guarantee is None and unknown.violations is None and unknown.violated(runs[-1]) is None


def test_delays_beyond_the_model_are_reported_not_passed(loop_a):
    problem, ctrl = loop_a
    slow = replace(problem.network, delay=(0.05, 0.3))
    with pytest.warns(SimulationWarning, match="outside"):
        rep = simulate(problem, ctrl, runs=60, seed=5, network=slow, certificate=_Cert(0.05))
    s = rep.summary()
    assert s["model_mismatch"] and not s["network_inside_model"] and s["network_overridden"]
    assert s["n_realized_max"] > problem.n_max and s["runs_outside_hold_range"] > 0
    assert s["ends"]["outside_model"] == s["runs_outside_hold_range"]
    assert not s["delays"]["delay"]["inside"] and not s["delays"]["hold_count"]["inside"]
    assert isinstance(s["violations"], int) and s["note"].startswith("OUTSIDE THE MODEL")
    for r in rep.runs:
        if r.end == "outside_model":
            assert r.holds[-1] > problem.n_max and (r.holds[:-1] <= problem.n_max).all()


def test_requantize_mode(loop_a):
    problem, ctrl = loop_a
    rep = simulate(problem, ctrl, runs=60, seed=6, mode="requantize", certificate=False)
    s = rep.summary()
    assert s["mode"] == "requantize" and s["controller_lost"] == s["ends"].get("lost", 0)
    gx = problem.grid_x
    for r in rep.runs:
        for t0 in r.block_start:  # each block starts from the quantized measured sample
            np.testing.assert_allclose(r.tube[t0], gx.points(gx.quantize(r.x[t0][None, :]))[0])
    assert "state feedback" in s["note"]


def test_runs_are_reproducible_and_independent_of_chunking(loop_a):
    problem, ctrl = loop_a
    one = simulate(problem, ctrl, runs=20, seed=7, certificate=False)
    again = simulate(problem, ctrl, runs=40, seed=7, certificate=False, workers=2)
    for r, q in zip(one.runs, again.runs[:20]):
        np.testing.assert_array_equal(r.holds, q.holds)
        np.testing.assert_array_equal(r.x0, q.x0)
        np.testing.assert_allclose(r.x, q.x, atol=1e-7)
    other = simulate(problem, ctrl, runs=20, seed=8, certificate=False)
    assert any(not np.array_equal(r.holds, q.holds) for r, q in zip(one.runs, other.runs))


def test_plant_integration_matches_a_run_by_run_reference(loop_a):
    problem, ctrl = loop_a
    rep = simulate(problem, ctrl, runs=5, seed=9, certificate=False)
    f, tau = problem.plant.f, problem.tau
    for r in rep.runs:
        x = r.x0.copy()
        for j in range(r.samples - 1):
            u = r.inputs[np.searchsorted(r.switch_at, j, side="right") - 1]
            sol = solve_ivp(lambda t, y: f(y[None, :], u[None, :])[0], (0, tau), x, method="DOP853",
                            rtol=1e-12, atol=1e-12)
            x = sol.y[:, -1]
            np.testing.assert_allclose(r.x[j + 1], x, atol=1e-7)


def test_x0_and_controller_checks(loop_a, loop_b):
    problem, ctrl = loop_a
    point = problem.grid_x.points(ctrl.initial_points()[:1])[0]
    rep = simulate(problem, ctrl, runs=3, x0=point + 0.01, certificate=False)
    assert all(np.allclose(r.x0, point + 0.01) for r in rep.runs)
    with pytest.raises(ParameterError, match="not a winning initial state"):
        simulate(problem, ctrl, runs=1, x0=[-1.0, 0.9], certificate=False)
    with pytest.raises(ParameterError, match="expected 2 values"):
        simulate(problem, ctrl, runs=1, x0=[0.5], certificate=False)
    with pytest.raises(ParameterError, match="another problem"):
        simulate(problem.with_quantization(mu_x=0.1), ctrl, runs=1, certificate=False)
    with pytest.raises(ParameterError, match="mode"):
        simulate(problem, ctrl, runs=1, mode="feedback", certificate=False)
    with pytest.raises(SpecError, match="not a state of the plant"):
        simulate(problem, ctrl, runs=1, spec=loop_b[0].specs["track_b"], certificate=False)


def test_draws():
    rng = np.random.default_rng(0)
    with pytest.raises(ParameterError, match="wait"):
        Draws(wait="normal")
    with pytest.raises(ParameterError, match="loss_probability"):
        Draws(loss_probability=1.0)
    omnet = hops((4, 6), (0.0125, 0.02))(rng, 0.0, 0.0, 5000)
    assert omnet.min() >= 4 * 0.0125 and omnet.max() <= 6 * 0.02


def test_each_named_distribution_draws_as_named():
    """Delays on [0.6, 1.2]: the variance of uniform is 0.6^2/12 = 0.03, of triangular 0.6^2/24."""
    problem, ctrl = integrator(0.6)
    seen = {}
    for name in DISTRIBUTIONS:
        rep = simulate(problem, ctrl, runs=40, seed=0, x0=[0.0], certificate=False, draws=Draws(delay=name))
        delay = np.concatenate([np.r_[r.iterations["delay_sc"], r.iterations["delay_ca"]] for r in rep.runs])
        assert delay.size > 300 and delay.min() >= 0.6 and delay.max() <= 1.2
        seen[name] = delay
    assert (seen["low"] == 0.6).all() and (seen["high"] == 1.2).all()
    assert set(np.round(seen["extremes"], 12)) == {0.6, 1.2}
    for name, variance in (("uniform", 0.03), ("triangular", 0.015)):
        assert len(np.unique(seen[name])) == seen[name].size  # continuous
        assert seen[name].mean() == pytest.approx(0.9, abs=0.03)
        assert seen[name].var() == pytest.approx(variance, rel=0.25)


# ---- two loops on one medium -------------------------------------------------------------------

def test_two_loops_share_the_medium_and_the_cpu(loop_a, loop_b):
    rep = simulate_shared([loop_a, loop_b], runs=80, seed=0)
    s = rep.summary()
    json.dumps(s)
    assert set(s["loops"]) == {"a", "b"} and s["bandwidth"] == 1000
    for name, problem in (("a", loop_a[0]), ("b", loop_b[0])):
        loop = s["loops"][name]
        assert loop["hold_counts_inside"]
        assert problem.n_min <= loop["n_realized_min"] <= loop["n_realized_max"] <= problem.n_max
        assert loop["delays"]["delay"]["inside"] and loop["delays"]["round_trip"]["inside"]
        assert loop["delays"]["queue_sc"]["max"] > 0  # the loops did meet on the wire
        assert loop["violations"] == 0
    # queueing is what the shared medium adds: the realized waits are access waits + queueing
    a = rep.loops["a"].runs[0].iterations
    assert (a["queue_sc"] >= 0).all() and (a["queue_cpu"] >= 0).all()
    text = repr(rep)
    assert text.startswith("SharedReport(2 loops") and "80 runs" in text and len(text.splitlines()) == 5
    assert "a: 0 violations" in text and "b: 0 violations" in text


def test_fifo_medium_order():
    """Zero access waits: both sensors ask at -tau; loop 0 goes first, loop 1 waits one message."""
    first, second = integrator(0.6), integrator(0.6)
    still = Draws(wait="low", delay="low", compute="low")
    rep = simulate_shared([first, second], runs=2, seed=0, draws=still, certificates=[False, False],
                          x0=[[2.0], [2.0]])
    send_sc = first[0].grid_x.bits / first[0].network.bandwidth
    for r0, r1 in zip(rep.loops["integrator #1"].runs, rep.loops["integrator #2"].runs):
        assert r0.iterations["queue_sc"][0] == 0
        assert r1.iterations["queue_sc"][0] == pytest.approx(send_sc)
        # loop 1's sample reaches the CPU send_sc after loop 0's, which computes for 0.01 s
        assert r0.iterations["queue_cpu"][0] == 0
        assert r1.iterations["queue_cpu"][0] == pytest.approx(0.01 - send_sc)
    assert rep.summary()["hold_counts_inside"] == {"integrator #1": True, "integrator #2": True}


def test_a_congested_medium_leaves_the_model(loop_a, loop_b):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SimulationWarning)
        rep = simulate_shared([loop_a, loop_b], runs=20, seed=0, bandwidth=60.0,
                              certificates=[False, False])
    s = rep.summary()
    assert s["model_mismatch"] and not all(s["delays_inside_model"].values())
    assert not s["loops"]["b"]["delays"]["round_trip"]["inside"]


# ---- the figure ---------------------------------------------------------------------------------

def test_plot_returns_a_figure_and_writes_when_asked(loop_a, loop_b, tmp_path):
    pytest.importorskip("matplotlib")
    from matplotlib.figure import Figure
    from ncsbdd import plot_report
    one = simulate(loop_a[0], loop_a[1], runs=8, seed=0, certificate=False)
    fig = plot_report(one)
    assert isinstance(fig, Figure) and not list(tmp_path.iterdir())
    # loop a: x1, x2, the held u, the hold counts
    assert [ax.get_ylabel() for ax in fig.axes] == ["x1", "x2", "u (held)", "hold count N"]
    plot_report(one, tmp_path / "a.png")
    assert (tmp_path / "a.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    both = simulate_shared([loop_a, loop_b], runs=4, seed=0, certificates=[False, False])
    fig = plot_report(both, tmp_path / "ab.png")
    assert (tmp_path / "ab.png").stat().st_size > 10_000
    assert len([ax for ax in fig.axes if ax.get_visible()]) == 4 + 4  # one column per loop
