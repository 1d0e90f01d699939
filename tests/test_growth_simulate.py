"""The growth-bound model's NCS game against a naive fixed point, and its closed loop
(DESIGN.md Sec. 4b): real samples in their tube boxes, specs kept, the CLI end to end."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings, strategies as st

import ncsbdd as nb
from ncsbdd.cli import main
from ncsbdd.spec.parser import parse_problem
from conftest import LOOPS

ROOT = Path(__file__).resolve().parent.parent

#: an unstable 2-D linear plant behind a network of N = 2..3 (round trip in [0.16, 0.24] s at
#: tau = 0.1 s); 17 x 17 cells, 5 inputs
NCS = """
plant lin {
    state x1 in [-1, 1]
    state x2 in [-1, 1]
    input u in [-2, 2]
    der x1 = x2
    der x2 = A*x1 + B*x2 + u
    abstraction = growth_bound
}
network {
    sampling  = 0.1
    bandwidth = 1000000
    compute   = [0, 0]
    delay     = [DLO, DHI]
    wait_max  = 0
}
quantize {
    state = MU
    input = 1
}
safe box over x1, x2 { [-0.9, 0.9] x [-0.9, 0.9] }
reach home over x1, x2 { target [-0.3, 0.3] x [-0.3, 0.3] avoid [0.4, 0.6] x [-1, 0.2] }
synthesize { spec = box }
"""

IDEAL = "network {\n    ideal\n    sampling = TAU\n}"


def problem(a=0.5, b=-0.3, delay=(0.08, 0.12), mu=0.125, ideal=False, text=NCS,
            flow_error: bool = False, ideal_tau: float = 0.1) -> nb.Problem:
    text = problem_text(a, b, delay, mu, ideal, text, flow_error, ideal_tau)
    return nb.problem.from_problem_file(parse_problem(text, "lin.ncs"))


def problem_text(a=0.5, b=-0.3, delay=(0.08, 0.12), mu=0.125, ideal=False, text=NCS,
                 flow_error: bool = False, ideal_tau: float = 0.1) -> str:
    """The `.ncs` text of `problem`."""
    text = (text.replace("A*", f"({a})*").replace("B*", f"({b})*").replace("DLO", str(delay[0]))
            .replace("DHI", str(delay[1])).replace("MU", str(mu)))
    if flow_error:  # SCOTS's semantics: no term for the integrator's own error
        text = text.replace("    abstraction = growth_bound\n", "    abstraction = growth_bound\n    flow_error = 0\n")
    if ideal:
        start = text.index("network {")
        text = text[:start] + IDEAL.replace("TAU", str(ideal_tau)) + text[text.index("}", start) + 1:]
    return text


# ---- the NCS game against a naive cell-by-cell fixed point ------------------------------------

def _inside(c, r, label, theta_s, tol=1e-9):
    if label.is_point:
        return bool(np.all(np.abs(c - np.asarray(label.point)) + r <= theta_s + tol))
    if not np.all((c - r >= np.asarray(label.lo) - tol) & (c + r <= np.asarray(label.hi) + tol)):
        return False
    return not any(np.all((c - r <= np.asarray(hi) + tol) & (c + r >= np.asarray(lo) - tol))
                   for lo, hi in label.avoid)


def naive_game(p: nb.Problem, spec: nb.Automaton, theta_s: float, a: float, b: float) -> set:
    """Winning entries `(q, xi, b)` (`q = len(states)`: the virtual initial state) of DESIGN.md
    Sec. 4b's game, by plain loops: boxes stepped one at a time, paths enumerated, every
    successor cell looked up, and the fixed point iterated to the end. Nothing of the
    growth-bound code: the plant is linear, `x2' = a x1 + b x2 + u`, so its growth bound is
    `L = [[0, 1], [|a|, b]]` and a radius grows by `expm(L tau)` exactly; the file sets
    `flow_error = 0`."""
    from scipy.linalg import expm

    gx, gu = p.grid_x, p.grid_u
    shape, mu = np.array(gx.shape), gx.mu
    grow = expm(np.array([[0.0, 1.0], [abs(a), b]]) * p.tau)
    n_range = range(p.n_min, p.n_max + 1)
    states, n_q = list(spec.states), len(spec.states)
    succ = {i: [states.index(t) for s, t in spec.edges if s == q] for i, q in enumerate(states)}
    succ[n_q] = [states.index(q) for q in spec.init]
    final = [q in spec.final for q in states]
    cols = [p.plant.state_names.index(c) for c in spec.coords]

    def paths(q, n):
        out = [[t] for t in succ[q]]
        for _ in range(n - 1):
            out = [w + [t] for w in out for t in succ[w[-1]]]
        return out

    # centres by one flow call per step over every (xi, b); radii (the same for every input)
    pairs = list(itertools.product(range(gx.size), range(gu.size)))
    c = gx.points(gx.unflat(np.array([xi for xi, _ in pairs])))
    u = gu.points(gu.unflat(np.array([b for _, b in pairs])))
    centres = [c]
    for _ in range(p.n_max):
        centres.append(p.plant.flow(p.tau, centres[-1], u))
    rad = [[0.5 * mu] for _ in range(gu.size)]
    for v in range(gu.size):
        for _ in range(p.n_max):
            rad[v].append(grow @ rad[v][-1])
    tube = {}  # (xi, b) -> [(c, r, lo, hi) of B_1 .. B_{n_max + 1}]
    for i, (xi, b) in enumerate(pairs):
        boxes = [(centres[0][i], rad[b][0], None, None)]
        for j in range(1, p.n_max + 1):
            c, r = centres[j][i], rad[b][j]
            lo = np.ceil((c - r) / mu - 0.5 - 1e-9).astype(int) - gx.k_lo
            hi = np.floor((c + r) / mu + 0.5 + 1e-9).astype(int) - gx.k_lo
            boxes.append((c, r, lo, hi))
        tube[xi, b] = boxes

    def inside_cells(box):
        return bool(np.all(box[2] >= 0) and np.all(box[3] < shape))

    def matched(xi, b, path):
        boxes = tube[xi, b]
        return all((i == 0 or inside_cells(boxes[i])) and
                   _inside(boxes[i][0][cols], boxes[i][1][cols], spec.labels[q], theta_s)
                   for i, q in enumerate(path))

    def successors(xi, b, n):
        box = tube[xi, b][n]
        if not inside_cells(box):
            return None
        ks = itertools.product(*(range(lo, hi + 1) for lo, hi in zip(box[2], box[3])))
        return [int(gx.flat(np.array(k) + gx.k_lo)[0]) for k in ks]

    entries = [(q, xi, b) for q in range(n_q + 1) for xi in range(gx.size) for b in range(gu.size)]
    options = {}  # entry -> per N: list of (final, last state, successor cells or None)
    for q, xi, b in entries:
        options[q, xi, b] = {n: [(any(final[s] for s in w), w[-1], successors(xi, b, n))
                                 for w in paths(q, n) if matched(xi, b, w)] for n in n_range}

    def cpre(z: set) -> set:
        out = set()
        for e in entries:
            for u in range(gu.size):
                if all(any(fin or (cells is not None and all((last, c, u) in z for c in cells))
                           for fin, last, cells in options[e][n]) for n in n_range):
                    out.add(e)
                    break
        return out

    if spec.final:  # mu Y. CPre(Y) (a final path ends the game won)
        win: set = set()
        while True:
            nxt = win | cpre(win)
            if nxt == win:
                return win
            win = nxt
    win = set(entries)  # nu Z. CPre(Z)
    while True:
        nxt = cpre(win)
        if nxt == win:
            return win
        win = nxt


def _entries(ctrl) -> set:
    q, s = np.divmod(ctrl.entries, ctrl.n_s)
    return set(zip(q.tolist(), (s // ctrl.grid_u.size).tolist(), (s % ctrl.grid_u.size).tolist()))


@pytest.mark.parametrize("spec", ["box", "home"])
@pytest.mark.parametrize("delay, mu, n_range", [((0.08, 0.12), 0.2, (2, 3)), ((0.11, 0.14), 0.25, (3, 3))])
def test_ncs_game_matches_a_naive_fixed_point(delay, mu, n_range, spec):
    """The unstable plant `x2' = 0.5 x1 - x2 + u` (eigenvalue 0.37) behind N = 2..3 and
    N = 3..3, coarse grids (11 x 11 and 9 x 9 cells, 5 inputs): every winning entry of the
    safety and the reach-avoid game, and the winning set is not empty."""
    p = problem(a=0.5, b=-1.0, delay=delay, mu=mu, flow_error=True)
    assert (p.n_min, p.n_max) == n_range
    ctrl = nb.synthesize(nb.abstract(p, backend="explicit"), spec)
    naive = naive_game(p, p.specs[spec], ctrl.theta_s, 0.5, -1.0)
    assert _entries(ctrl) == naive and ctrl.initial_winning > 0


# ---- the closed loop ------------------------------------------------------------------------

@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(a=st.floats(-0.5, 1.0), b=st.floats(-1.0, 0.5), ideal=st.booleans(), spec=st.sampled_from(["box", "home"]))
def test_real_samples_lie_in_their_tube_boxes(a, b, ideal, spec):
    """Random plants of the family, ideal network or N = 2..3: every real sample lies in its
    tube box, and no run breaks the spec (the guarantee is exact)."""
    p = problem(a=a, b=b, ideal=ideal)
    ctrl = nb.synthesize(nb.abstract(p, backend="explicit"), spec)
    assume(ctrl.initial_winning > 0)
    rep = nb.simulate(p, ctrl, runs=12, seed=3, horizon=30)
    s = rep.summary()
    assert s["soundness_failures"] == 0 and s["samples_checked"] > 0
    assert s["violations"] == 0 and s["max_box_ratio"] <= 1 + 1e-6
    assert set(s["hold_counts"]) <= ({1} if ideal else {2, 3})
    for run in rep.runs:  # the check is not vacuous: the boxes are the model's, around the samples
        assert np.all(np.abs(run.x - run.box_c) <= run.box_r + 1e-6)


def test_a_growth_bound_too_small_is_caught_as_soundness_failures():
    """L(u) = 0 for the unstable plant: the boxes do not grow as the plant does, and the
    simulation says so (real samples outside their boxes) instead of passing silently."""
    text = NCS.replace("    abstraction = growth_bound\n", "    abstraction = growth_bound\n"
                       "    growth {\n        [0, 0]\n        [0, 0]\n    }\n")
    p = problem(a=1.0, b=0.5, ideal=True, text=text)
    ctrl = nb.synthesize(nb.abstract(p, backend="explicit"), "box")
    rep = nb.simulate(p, ctrl, runs=40, seed=0, horizon=40)
    assert rep.soundness_failures > 0 and rep.summary()["max_box_ratio"] > 1


def test_reach_runs_end_in_the_target_and_the_report_reads_well():
    p = problem()
    ctrl = nb.synthesize(nb.abstract(p, backend="explicit"), "home")
    rep = nb.simulate(p, ctrl, runs=30, seed=5)
    assert isinstance(rep, nb.FeedbackReport)
    s = rep.summary()
    assert s["reached"] == 30 and s["not_reached"] == 0 and s["violations"] == 0
    target = p.specs["home"].labels[1]
    for run in rep.runs:
        assert run.end == "reached" and target.contains(run.x[run.reached_at:run.reached_at + 1])[0]
    text = repr(rep)
    assert "0 violations" in text and "0 soundness failures" in text and len(text.splitlines()) == 3
    # the same runs whatever the chunking: run r draws from child r of SeedSequence(seed)
    again = nb.simulate(p, ctrl, runs=3, seed=5)
    assert all(np.allclose(a.x, b.x) for a, b in zip(again.runs, rep.runs[:3]))


def test_outside_the_timing_model_is_reported_not_counted():
    p = problem()
    ctrl = nb.synthesize(nb.abstract(p, backend="explicit"), "box")
    slow = nb.Network(sampling=0.1, bandwidth=1e6, compute=(0, 0), delay=(0.2, 0.3), wait_max=0)
    rep = nb.simulate(p, ctrl, runs=5, seed=0, network=slow)
    s = rep.summary()
    assert s["runs_outside_hold_range"] == 5 and s["ends"] == {"outside_model": 5} and s["violations"] == 0
    assert "OUTSIDE THE MODEL" in s["note"]


def test_x0_outside_the_winning_domain_is_refused():
    p = problem()
    ctrl = nb.synthesize(nb.abstract(p, backend="explicit"), "box")
    with pytest.raises(nb.ParameterError, match="not in a winning initial cell"):
        nb.simulate(p, ctrl, runs=1, x0=[0.99, 0.99])


@LOOPS  # a drawing test: matplotlib on one worker (conftest)
def test_plot_of_a_feedback_report_is_a_figure(tmp_path):
    pytest.importorskip("matplotlib")
    p = problem()
    rep = nb.simulate(p, nb.synthesize(nb.abstract(p, backend="explicit"), "home"), runs=5, seed=0)
    fig = nb.plot_report(rep, tmp_path / "f.png")
    assert type(fig).__name__ == "Figure" and (tmp_path / "f.png").stat().st_size > 0


# ---- the command ------------------------------------------------------------------------------

@LOOPS  # a drawing test: matplotlib on one worker (conftest)
def test_cli_synth_and_simulate_a_growth_bound_file(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    text = NCS.replace("A*", "(0.5)*").replace("B*", "(-0.3)*").replace("DLO", "0.08").replace("DHI", "0.12") \
        .replace("MU", "0.125").replace("spec = box", "spec = home")
    f = tmp_path / "lin.ncs"
    f.write_text(text)
    out = tmp_path / "ctrl"
    assert main(["synth", str(f), "--backend", "explicit", "--out", str(out), "--quiet", "--json"]) == 0
    synth = json.loads(capsys.readouterr().out)
    assert synth["abstraction"] == "growth_bound" and synth["initial_winning"] > 0
    png = tmp_path / "runs.png"
    assert main(["simulate", str(f), "--controller", str(out), "--runs", "20", "--json", "--quiet",
                 "--plot", str(png)]) == 0
    sim = json.loads(capsys.readouterr().out)
    assert (sim["runs"], sim["violations"], sim["soundness_failures"], sim["reached"]) == (20, 0, 0, 20)
    assert sim["hold_counts"] and set(sim["hold_counts"]) <= {"2", "3"} and png.stat().st_size > 0


# ---- SCOTS's and SENSE's examples -----------------------------------------------------------------

@pytest.mark.slow
def test_sense_vehicle_closed_loop_keeps_the_spec():
    """specs/sense_vehicle_ncs.ncs (N = 4..4) with its inputs at 0.9 (3 x 3 of them, not 7 x 7:
    seconds less to solve; its plant, network, state grid and spec as shipped): 100 network runs,
    none violating, every sample in its box (benchmarks/README.md has the file's own 1000-run
    figures)."""
    text = (ROOT / "specs/sense_vehicle_ncs.ncs").read_text()
    assert "input = 0.3" in text
    p = nb.problem.from_problem_file(parse_problem(text.replace("input = 0.3", "input = 0.9"), "v.ncs"))
    assert (p.grid_x.size, p.grid_u.size, p.n_min, p.n_max) == (28_210, 9, 4, 4)
    ctrl = nb.synthesize(nb.abstract(p, backend="explicit"))
    assert ctrl.initial_winning > 0
    s = nb.simulate(p, ctrl, runs=100, seed=0).summary()
    assert (s["violations"], s["soundness_failures"], s["reached"]) == (0, 0, 100)
    assert s["hold_counts"].keys() == {4}


def test_a_given_x0_and_the_shared_medium_refused():
    p = problem()
    ctrl = nb.synthesize(nb.abstract(p, backend="explicit"), "box")
    x0 = p.grid_x.points(ctrl.initial_points()[:1])[0]
    rep = nb.simulate(p, ctrl, runs=3, seed=0, x0=x0)
    assert all(np.allclose(r.x0, x0) for r in rep.runs) and rep.summary()["violations"] == 0
    with pytest.raises(nb.ParameterError, match="simulated alone"):
        nb.simulate_shared([(p, ctrl), (p, ctrl)], runs=1)


@pytest.mark.parametrize("spec", ["box", "home"])
def test_stored_preimages_give_the_same_controller(spec, monkeypatch):
    """Ideal network: with pre-images stored (as for SCOTS's DC-DC converter, whose window is
    loose), every winning entry and enabled input is the same as with the window."""
    from ncsbdd.growth import game
    p = problem(a=0.5, b=-1.0, ideal=True)
    model = nb.abstract(p, backend="explicit")
    plain = nb.synthesize(model, spec)
    monkeypatch.setattr(game, "PREIMAGE_WINDOW", 0)
    stored = nb.synthesize(model, spec)
    assert np.array_equal(plain.entries, stored.entries) and np.array_equal(plain.words, stored.words)
    assert plain.initial_winning > 0
    g = game.GrowthGame(model.arrays, p, p.specs[spec], p.theta_s)
    assert g._preimage() is not None and g._preimage()[1].size == model.arrays.counts()[1]
