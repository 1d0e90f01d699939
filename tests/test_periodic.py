"""Periodic state coordinates of the growth-bound model (DESIGN.md Sec. 4c, `growth/periodic.py`):
the two rules against brute-force constructions written from their statements (SCOTS's fold
transcribed from its vehicle_recurrence SymbolicModel.hh, the wrap modulo the cell count), the
model's successor boxes and transition count against the same, the sweep, the linear solver
and the BDD relation against each other, the closed loop's representative, and what is refused."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import ncsbdd as nb
from ncsbdd.errors import ParameterError
from ncsbdd.growth.bdd import BddGrowthGame
from ncsbdd.growth.periodic import fold_axis
from ncsbdd.plant import PeriodicAxis, periodic_axes
from ncsbdd.simulate import feedback
from ncsbdd.spec.parser import parse_problem
from ncsbdd.synthesis.growth import synthesize_growth

ROOT = Path(__file__).resolve().parent.parent

# a unicycle in a small room (SCOTS's khepera, shrunk): theta read by the flow, x and y free
TEXT = """
plant uni {
    state x     in [0, 1.2]
    state y     in [0, 1.2]
    state theta in THETA
    input v     in [-1, 1]
    input w     in [-3, 3]
    der x     = v * cos(theta)
    der y     = v * sin(theta)
    der theta = w
    periodic theta = PERIODIC
    abstraction = growth_bound
    flow_error = 0
    growth {
        [0, 0, abs(v)]
        [0, 0, abs(v)]
        [0, 0, 0]
    }
}
network {
    ideal
    sampling = 0.5
}
quantize {
    state = (0.2, 0.2, MU)
    input = (0.5, 1)
}
automaton patrol over x, y {
    state to1 in [-1, 3] x [-1, 3]
    state at1 in [0.7, 1.2] x [0.7, 1.2]
    state to2 in [-1, 3] x [-1, 3]
    state at2 in [0, 0.5] x [0, 0.5]
    init to1, at1
    to1 -> to1, at1
    at1 -> to2, at2
    to2 -> to2, at2
    at2 -> to1, at1
    accept at2
}
safe box over x, y { [0.1, 1.1] x [0.1, 1.1] }
synthesize { spec = patrol }
"""
MODES = {"fold": ("[-3.5, 3.5]", "2*pi fold [-pi, pi]", "0.2"),   # SCOTS's grid: +-3.4, cells to +-3.5
         "wrap": ("[-pi, pi)", "2*pi", "2*pi/24"),                # 24 cells tile one period
         "none": ("[-3.5, 3.5]", None, "0.2")}


def problem(mode: str, text: str = TEXT) -> nb.Problem:
    theta, periodic, mu = MODES[mode]
    text = text.replace("THETA", theta).replace("MU", mu)
    text = text.replace("PERIODIC", periodic) if periodic else text.replace("    periodic theta = PERIODIC\n", "")
    return nb.problem.from_problem_file(parse_problem(text, f"{mode}.ncs"))


# ---- the rules, cell by cell -------------------------------------------------------------------

def scots_fold(left: float, right: float, ll: float, ur: float, eta: float, n: int):
    """SCOTS v0.2's rule (examples/vehicle_recurrence/SymbolicModel.hh), statement by statement:
    the cells of the successor box `[left, right]` on theta, or None (no transitions; also where
    an interval's bound leaves the grid, SCOTS's unsigned cast of a negative index or cells that
    do not exist: `growth/periodic.py`)."""
    low, high = ll - eta / 2, ur + eta / 2
    tol = 1e-9 * eta  # the cells are closed: a box that touches one meets it (as in the model)
    first = lambda t: math.ceil((t - ll) / eta - 0.5 - 1e-9)  # SCOTS: floor((t - ll + eta / 2) / eta)
    idx = lambda t: math.floor((t - ll) / eta + 0.5 + 1e-9)
    if left <= low + tol and right >= high - tol:
        return None
    if left >= low - tol and right <= high + tol:
        return set(range(max(first(left), 0), min(idx(right), n - 1) + 1))
    cells = set()
    if right > math.pi and right - 2 * math.pi <= high:
        if first(left) < 0:
            return None
        cells |= set(range(first(left), idx(math.pi) + 1)) | set(range(idx(-math.pi), idx(right - 2 * math.pi) + 1))
    if left < -math.pi and left + 2 * math.pi >= low:
        if idx(right) >= n:
            return None
        cells |= set(range(idx(-math.pi), idx(right) + 1)) | set(range(first(left + 2 * math.pi), idx(math.pi) + 1))
    assert all(0 <= c < n for c in cells)
    return cells or None


def wrapped(left: float, right: float, low: float, eta: float, n: int):
    """The closed cells `[low + i eta, low + (i + 1) eta]` met by `[left, right]`, modulo `n`."""
    first, last = math.ceil((left - low) / eta - 1 - 1e-9), math.floor((right - low) / eta + 1e-9)
    return set(range(n)) if last - first + 1 >= n else {i % n for i in range(first, last + 1)}


def _cells(lo, hi, lo2, hi2, ok, i):
    return set(range(lo[i], hi[i] + 1)) | set(range(lo2[i], hi2[i] + 1)) if ok[i] else None


def test_the_fold_is_scots_rule():
    """SCOTS's theta grid (-3.4..3.4 at 0.2, cells to +-3.5) and random boxes of every kind: inside
    the grid past +-pi (kept), poking past either edge (folded), covering the grid (none)."""
    ax = PeriodicAxis(0, 2 * math.pi, (-math.pi, math.pi), 35, -3.5, 3.5, 1, 33)
    rng = np.random.default_rng(1)
    k = rng.integers(0, 35, 4000)
    delta = rng.uniform(-1.2, 1.2, k.size)
    r = rng.uniform(0.05, 0.6, k.size)
    r[:40] = rng.uniform(3.2, 3.8, 40)  # as wide as the grid: SCOTS's union, or none
    lo, hi, lo2, hi2, ok = fold_axis(ax, k, -17, 0.2, delta, r)
    kinds = set()
    for i in range(k.size):
        centre = (k[i] - 17) * 0.2 + delta[i]
        want = scots_fold(centre - r[i], centre + r[i], -3.4, 3.4, 0.2, 35)
        assert _cells(lo, hi, lo2, hi2, ok, i) == want, (centre, r[i])
        if ok[i]:
            assert hi[i] < lo2[i] - 1 or lo2[i] > hi2[i]  # disjoint, not touching: one count per cell
        kinds.add("none" if want is None else "split" if lo2[i] <= hi2[i] else
                  "past pi" if centre + r[i] > math.pi and centre + r[i] < 3.5 else "one")
    assert kinds == {"none", "split", "past pi", "one"}


def test_the_wrap_is_modulo_the_cells():
    """24 cells tiling [-pi - mu/2, pi - mu/2): the cells met, modulo 24; a box of 24 cells or more
    meets them all."""
    n, mu = 24, 2 * math.pi / 24
    ax = PeriodicAxis(0, 2 * math.pi, None, n, -12.5 * mu, 11.5 * mu, 0, n - 1)
    rng = np.random.default_rng(2)
    k = rng.integers(0, n, 3000)
    delta = rng.uniform(-8, 8, k.size)
    r = rng.uniform(0.01, 4, k.size)
    lo, hi, lo2, hi2, ok = fold_axis(ax, k, -12, mu, delta, r)
    assert ok.all()
    for i in range(k.size):
        centre = (k[i] - 12) * mu + delta[i]
        assert _cells(lo, hi, lo2, hi2, ok, i) == wrapped(centre - r[i], centre + r[i], ax.low, mu, n)


@pytest.mark.parametrize("mode", ["fold", "wrap"])
def test_the_model_successors_are_the_rule_pair_by_pair(mode):
    """Every (read point, input) of the small unicycle: the union of its successor boxes on theta
    is the rule's set, the boxes agree on x and y, and the model's transition count is the
    brute-force one (per cell whose x, y box lies in the grid, the theta set's size times the
    x, y box's cells)."""
    p = problem(mode)
    model = nb.abstract(p)
    a, gx = model.arrays, p.grid_x
    boxes = a.boxes(0)
    assert len(boxes) == 2
    (lo, hi, _), (lo2, hi2, has) = boxes
    n_t = gx.shape[2]
    z = p.plant.measurement_error[2]
    total = 0
    for r in range(a.lo_off.shape[0]):
        for v in range(a.n_u):
            centre = (r + gx.k_lo[2]) * gx.mu[2] + a.delta[r, v, 0, 2]
            rad = a.radius[v, 1, 2] + z
            if mode == "fold":
                want = scots_fold(centre - rad, centre + rad, gx.k_lo[2] * gx.mu[2], gx.k_hi[2] * gx.mu[2],
                                  gx.mu[2], n_t)
            else:
                want = wrapped(centre - rad, centre + rad, (gx.k_lo[2] - 0.5) * gx.mu[2], gx.mu[2], n_t)
            if want is None:
                assert a.lo_off[r, v, 0, 2] > 10 ** 8  # not admissible
                continue
            got = set(range(r + lo[r, v, 2], r + hi[r, v, 2] + 1))
            if has[r, v]:
                got |= set(range(r + lo2[r, v, 2], r + hi2[r, v, 2] + 1))
                assert np.array_equal(lo[r, v, :2], lo2[r, v, :2]) and np.array_equal(hi[r, v, :2], hi2[r, v, :2])
            assert got == want
            cells = 1
            for d in (0, 1):  # free: the cells whose box lies in the grid along d
                cells *= max(0, min(gx.shape[d] - 1 - hi[r, v, d], gx.shape[d] - 1) - max(-lo[r, v, d], 0) + 1)
            total += cells * len(want) * int(np.prod(hi[r, v, :2] - lo[r, v, :2] + 1))
    assert model.transitions == total > 0


def test_the_bdd_relation_is_the_union_of_the_boxes():
    """The BDD backend's successor relation: as many (x, u, x') as the arrays count, and for a
    sample of pairs exactly the cells of their boxes."""
    p = problem("fold")
    a = nb.abstract(p).arrays
    game = BddGrowthGame(a, p, p.specs["box"], p.theta_s)
    mgr = game.mgr
    succ = game.successors(1) & game.inside[1] & game.domain
    assert mgr.count(succ, [*game.x, game.u, *game.x_next]) == a.counts()[1]
    rng = np.random.default_rng(3)
    shape = np.asarray(p.grid_x.shape)
    for xi, v in zip(rng.integers(0, a.n_x, 40), rng.integers(0, a.n_u, 40)):
        k = a.k_cells[xi]
        at = mgr.from_tuples([*game.x, game.u], [[*k.tolist(), int(v)]])
        got = {tuple(t) for t in mgr.to_tuples(mgr.exist([*game.x, game.u], succ & at), game.x_next)}
        want = set()
        for lo, hi, present in a.boxes(0):
            r = a.r_index[xi]
            blo, bhi = k + lo[r, v], k + hi[r, v]
            if (present is not None and not present[r, v]) or np.any(blo < 0) or np.any(bhi >= shape):
                continue
            want |= set(np.ndindex(*(bhi - blo + 1)) and
                        (tuple(int(c) for c in blo + np.array(o)) for o in np.ndindex(*(bhi - blo + 1))))
        assert got == want


@pytest.mark.parametrize("mode, spec", [("fold", "box"), ("wrap", "box"),
                                        pytest.param("fold", "patrol", marks=pytest.mark.heavy),
                                        pytest.param("wrap", "patrol", marks=pytest.mark.heavy)])
def test_the_sweep_and_the_linear_solver_agree(mode, spec):
    """One algorithm per game, the boxes as data: the same controller from both explicit solvers,
    and the periodic coordinate wins more than the grid without it (fold mode)."""
    p = problem(mode)
    model = nb.abstract(p)
    linear, sweep = (synthesize_growth(model, p.specs[spec], p.theta_s, solver=s) for s in ("linear", "sweep"))
    assert np.array_equal(linear.entries, sweep.entries) and np.array_equal(linear.words, sweep.words)
    assert np.array_equal(linear.rank, sweep.rank)
    if spec == "box" or mode == "fold":  # the wrap's coarser heading (24 cells) wins no patrol here
        assert linear.initial_winning > 0
    if mode == "fold":
        plain = nb.synthesize(nb.abstract(problem("none")), p.specs[spec])
        assert linear.initial_winning > plain.initial_winning


@pytest.mark.heavy
@pytest.mark.parametrize("mode", ["fold", "wrap"])
@pytest.mark.parametrize("spec", ["box", "patrol"])
def test_the_bdd_backend_agrees(mode, spec):
    p = problem(mode)
    explicit = nb.synthesize(nb.abstract(p), p.specs[spec])
    bdd = nb.synthesize(nb.abstract(p, backend="bdd"), p.specs[spec])
    assert bdd.initial_winning == explicit.initial_winning
    assert bdd.winning == explicit.winning


def test_the_closed_loop_tracks_the_representative(monkeypatch):
    """The real heading leaves the grid's +-3.5 (the model folded it): at each sample the loop
    moves it to the representative in the claimed cells, and no sample is outside its box;
    without that move, samples are (the score can fail)."""
    p = problem("fold")
    ctrl = nb.synthesize(nb.abstract(p), p.specs["box"])
    report = nb.simulate(p, ctrl, runs=10, seed=0, horizon=30)
    assert report.violations == 0 and report.soundness_failures == 0
    assert any(np.abs(r.x[:, 2]).max() > 3.5 for r in report.runs)  # the fold was exercised
    monkeypatch.setattr(feedback._Setup, "represent", lambda self, states, due, j, x: None)
    unmoved = nb.simulate(p, ctrl, runs=10, seed=0, horizon=30)
    assert unmoved.violations > 0 or unmoved.soundness_failures > 0


def test_a_saved_model_keeps_its_second_intervals(tmp_path):
    p = problem("fold")
    model = nb.abstract(p)
    model.save(tmp_path / "m")
    back = nb.SymbolicModel.load(tmp_path / "m", p) if hasattr(nb, "SymbolicModel") else None
    back = back or type(model).load(tmp_path / "m", p)
    assert set(back.arrays.wrap) == {2}
    for mine, theirs in zip(model.arrays.wrap[2], back.arrays.wrap[2]):
        assert np.array_equal(mine, theirs)
    assert np.array_equal(back.arrays.lo_off, model.arrays.lo_off)


def test_the_plant_and_the_grid_checks():
    p = problem("fold")
    assert p.plant.periodic == {"theta": (2 * math.pi, (-math.pi, math.pi))}
    (ax,) = periodic_axes(p.plant.periodic, p.plant.state_names, p.grid_x)
    assert (ax.d, ax.n, ax.first, ax.last) == (2, 35, 1, 33)
    with pytest.raises(ParameterError, match="not one period"):
        periodic_axes({"theta": (2 * math.pi, None)}, p.plant.state_names, p.grid_x)
    with pytest.raises(ParameterError, match="periodic q"):
        nb.Plant(p.plant.f, p.plant.states, p.plant.inputs, p.plant.state_names, periodic={"q": 1.0})
    with pytest.raises(ParameterError, match="one period"):
        nb.Plant(p.plant.f, p.plant.states, p.plant.inputs, p.plant.state_names,
                 periodic={"theta": (2 * math.pi, (-3, 3))})


def test_what_cannot_honour_it_is_refused_by_name():
    """The NCS network's growth game and the concise model (abstract, lazy) refuse `periodic`."""
    ncs = problem("fold", TEXT.replace("    ideal\n", "    bandwidth = 1000\n    compute = [0.001, 0.002]\n"
                                       "    delay = [0.01, 0.02]\n"))
    with pytest.raises(ParameterError, match="periodic"):
        nb.abstract(ncs)
    concise = problem("fold", TEXT.replace("    abstraction = growth_bound\n", ""))
    with pytest.raises(ParameterError, match="periodic"):
        nb.abstract(concise)
    with pytest.raises(ParameterError, match="periodic"):
        nb.synthesize(concise, lazy=True)


@pytest.mark.heavy
def test_the_recurrence_vehicle_wins_scots_domain():
    """SCOTS's recurrence vehicle with SCOTS's fold: SCOTS's 65,147 cells (its BDD engine, 398 s
    here), on the BDD backend (47 s here; the explicit solvers agree, benchmarks/README)."""
    p = nb.load(ROOT / "specs" / "scots_vehicle_recurrence.ncs")
    assert nb.synthesize(nb.abstract(p, backend="bdd")).initial_winning == 65147
