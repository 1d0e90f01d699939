"""The growth-bound game on BDDs (`ncsbdd.growth.bdd`) against the explicit one: layer by layer,
and the controllers `ncsbdd.synthesize` makes on both backends (`--backend bdd`), table for table."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import ncsbdd as nb
from ncsbdd.cli import main
from ncsbdd.growth.abstraction import compute_growth_arrays
from ncsbdd.growth.bdd import ORDERS, BddGrowthGame
from ncsbdd.growth.game import GrowthGame
from ncsbdd.spec.parser import parse_problem
from ncsbdd.synthesis import fixpoint
from test_growth import tiny

ROOT = Path(__file__).resolve().parent.parent
NCS = "network {\n    sampling = 0.3; bandwidth = 1e6; compute = [0, 0]\n    delay = [0.2, 0.4]\n}"


def same_game(problem, spec, order="interleaved"):
    arrays = compute_growth_arrays(problem)
    kind = spec.kind
    explicit = GrowthGame(arrays, problem, spec, problem.theta_s)
    bdd = BddGrowthGame(arrays, problem, spec, problem.theta_s, order)
    win_e, layers_e = fixpoint.solve(explicit, kind)
    win_b, layers_b = fixpoint.solve(bdd, kind)
    assert np.array_equal(np.flatnonzero(win_e.bits), bdd.dense(win_b))
    assert len(layers_e) == len(layers_b)
    for le, lb in zip(layers_e, layers_b):
        assert np.array_equal(np.flatnonzero(le.bits), bdd.dense(lb))
    return int(win_e.bits.sum())


@settings(max_examples=10, deadline=None)
@given(a=st.floats(-2.0, 1.0), network=st.sampled_from([None, NCS]), spec=st.sampled_from(["box", "home"]))
def test_bdd_growth_game_matches_the_explicit_one_on_tiny_plants(a, network, spec):
    p = tiny(a, network)
    same_game(p, p.specs[spec])


@pytest.mark.parametrize("order", ORDERS)
def test_every_variable_order_gives_the_same_game(order):
    p = tiny(-0.5, NCS)
    assert same_game(p, p.specs["home"], order) > 0


def frontier_and_full(problem, spec, order="factored"):
    """The BDD game by frontier (`touching`, every loop of `fixpoint.LOOPS`, `cpre` restricted)
    and with the full `among` (no `touching`, no restriction): the same winning set, layers
    and controller pairs; each layer from the second on touches the one before."""
    arrays = compute_growth_arrays(problem)
    kind = spec.kind
    out = []
    for frontier in (True, False):
        game = BddGrowthGame(arrays, problem, spec, problem.theta_s, order)
        game.frontier, game.restrict = (fixpoint.LOOPS, True) if frontier else ((), False)
        win, layers = fixpoint.solve(game, kind)
        pairs = game.strategy(fixpoint.rules(layers, kind))
        if frontier and kind != "persist":
            for prev, layer in zip(layers[1:], layers[2:]):
                assert (layer & ~game.touching(prev)) == game.false
        out.append([game.dense(win), *map(game.dense, layers), None,
                    *(game.entries_of_input(pairs, v) for v in range(arrays.n_u))])
    assert len(out[0]) == len(out[1]) and all(np.array_equal(a, b) for a, b in zip(*out) if a is not None)
    return out[0][0].size


def test_frontier_is_the_full_game_on_a_tiny_plant():
    """A reach game (the default suite's one case; hold counts in the heavy ones)."""
    p = tiny(-0.5, None)
    assert frontier_and_full(p, p.specs["home"]) > 0


@pytest.mark.heavy
@settings(max_examples=10, deadline=None)
@given(a=st.floats(-2.0, 1.0), network=st.sampled_from([None, NCS]), spec=st.sampled_from(["box", "home"]))
def test_frontier_is_the_full_game_on_tiny_plants(a, network, spec):
    p = tiny(a, network)
    frontier_and_full(p, p.specs[spec])


def coarse(name: str, *replace) -> nb.Problem:
    """A shipped problem file with its grids widened (`replace`: (old, new) text pairs)."""
    text = (ROOT / "specs" / name).read_text()
    for old, new in replace:
        assert old in text
        text = text.replace(old, new)
    return nb.problem.from_problem_file(parse_problem(text, name))


SENSE = ("sense_vehicle_ncs.ncs", ("state = 0.2", "state = (1, 1, 0.85)"), ("input = 0.3", "input = 0.9"))
VEHICLE = (("state = 0.2", "state = (0.2, 0.2, 0.4)"), ("input = 0.3", "input = 0.45"))
SHIPPED = {  # every shipped growth-bound problem, coarsened to run in well under a second (and win)
    "scots_vehicle": ("scots_vehicle.ncs", *VEHICLE),
    "scots_dcdc": ("scots_dcdc.ncs", ("state = 0.0005", "state = 0.005")),
    "sense_vehicle_ncs": ("sense_vehicle_ncs.ncs", ("state = 0.2", "state = (0.4, 0.4, 0.85)"),
                          ("input = 0.3", "input = 0.9")),
}


def test_free_coordinates_and_hold_counts_on_a_coarse_vehicle():
    """The SENSE vehicle coarsened: x, y free (the flow translates them), N = 4."""
    p = coarse(*SENSE)
    same_game(p, p.specs[p.spec or next(iter(p.specs))])


def same_controller(problem, spec=None) -> nb.GrowthController:
    """`nb.synthesize` on both backends: the same entries, ranks, enabled inputs, paths."""
    ctrl = {b: nb.synthesize(nb.abstract(problem, backend=b), spec) for b in ("explicit", "bdd")}
    for key in ("entries", "rank", "words", "path_bits"):
        assert np.array_equal(getattr(ctrl["explicit"], key), getattr(ctrl["bdd"], key)), key
    assert ctrl["bdd"].backend == "bdd" and ctrl["bdd"].bdd_nodes > 0
    return ctrl["bdd"]


@pytest.mark.heavy
@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_frontier_is_the_full_game_on_the_shipped_problems(name):
    p = coarse(*SHIPPED[name])
    assert frontier_and_full(p, p.specs[p.spec or next(iter(p.specs))]) > 0


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_growth_problems_give_the_same_controller_on_both_backends(name):
    assert same_controller(coarse(*SHIPPED[name])).winning > 0


@settings(max_examples=10, deadline=None)
@given(a=st.floats(-2.0, 1.0), network=st.sampled_from([None, NCS]), spec=st.sampled_from(["box", "home"]))
def test_bdd_growth_controller_is_the_explicit_one_on_tiny_plants(a, network, spec):
    same_controller(tiny(a, network), spec)


def test_cli_synth_backend_bdd_saves_loads_and_simulates(tmp_path, capsys):
    """`ncsbdd synth --backend bdd` on a growth-bound plant: the explicit controller's tables."""
    p = coarse(*SHIPPED["scots_vehicle"])
    path = tmp_path / "v.ncs"
    text = (ROOT / "specs/scots_vehicle.ncs").read_text()
    for old, new in VEHICLE:
        text = text.replace(old, new)
    path.write_text(text)
    for backend in ("bdd", "explicit"):
        assert main(["synth", str(path), "--backend", backend, "--out", str(tmp_path / backend), "--quiet"]) == 0
    back = {b: nb.Controller.load(tmp_path / b, p) for b in ("bdd", "explicit")}
    assert back["bdd"].backend == "bdd" and back["explicit"].backend == "explicit"
    for key in ("entries", "rank", "words", "path_bits"):
        assert np.array_equal(getattr(back["bdd"], key), getattr(back["explicit"], key))
    capsys.readouterr()
    assert main(["simulate", str(path), "--controller", str(tmp_path / "bdd"), "--runs", "5", "--json",
                 "--quiet"]) == 0
    out = capsys.readouterr().out
    assert '"violations": 0' in out


@pytest.mark.heavy
def test_scots_vehicle_on_bdds_is_the_explicit_game():
    """SCOTS v0.2's vehicle (91,035 cells, 49 inputs): the same 48,158 winning cells."""
    p = nb.load(ROOT / "specs/scots_vehicle.ncs")
    assert same_game(p, p.specs["park"]) >= 48_158


def test_bdd_controller_answers_as_the_table_one():
    """`BddGrowthController` (answered from the BDDs, no table) against the explicit table on the
    coarse SENSE vehicle (N = 4, a held input per state) and the 10^6-cell grid's reach-avoid
    at 101 x 101 (ranks to 41): membership, enabled inputs, choice, rank, matched paths and
    the next entry of sampled entries; then the table it builds, array for array."""
    from ncsbdd.controller import BddGrowthController

    cases = [(coarse(*SHIPPED["sense_vehicle_ncs"]), None),
             (coarse("double_integrator_1m.ncs", ("state = 0.002", "state = 0.02")), "park")]
    rng = np.random.default_rng(0)
    for p, spec in cases:
        table = nb.synthesize(nb.abstract(p, backend="explicit"), spec)
        bdd = nb.synthesize(nb.abstract(p, backend="bdd"), spec)
        assert isinstance(bdd, BddGrowthController) and "_table" not in bdd.__dict__
        assert (bdd.winning, bdd.initial_winning) == (table.winning, table.initial_winning) != (0, 0)
        assert np.array_equal(bdd.initial_points(), table.initial_points())
        keys = np.concatenate([rng.choice(table.entries, 150), rng.integers(0, (table.n_q + 1) * table.n_s, 50)])
        step = p.grid_x.shape[-1]
        for key in keys.tolist():
            q, s = divmod(key, table.n_s)
            i, j = table.entry(q, s), bdd.entry(q, s)
            assert (i < 0) == (j < 0)
            if i < 0:
                continue
            assert j == key and bdd._rank(j) == table.rank[i]
            assert np.array_equal(bdd.enabled_inputs(j), table.enabled_inputs(i))
            held = int(rng.integers(p.grid_u.size))
            u = table.choose(i, held)
            assert bdd.choose(j, held) == u
            xi = s if table.ideal else s // p.grid_u.size
            for n in range(table.n_min, table.n_max + 1):
                assert bdd._path_bits(j, n) == table._path_bits(i, n)
                for nxt in (xi, xi + 1, xi - 1, xi + step, xi - step, -1):
                    e_t, path_t, done_t = table.advance(i, u, n, nxt if nxt < p.grid_x.size else -1)
                    e_b, path_b, done_b = bdd.advance(j, u, n, nxt if nxt < p.grid_x.size else -1)
                    assert (path_b, done_b) == (path_t, done_t)
                    assert e_b == (table.entries[e_t] if e_t >= 0 else -1)
        assert "_table" not in bdd.__dict__  # all answered without the table
        for key in ("entries", "rank", "words", "path_bits"):
            assert np.array_equal(getattr(bdd, key), getattr(table, key)), key


def test_abstract_defaults_to_explicit_for_growth_bound_plants_and_bdd_otherwise(tiny_b):
    """`nb.abstract(problem)` with no backend: the CLI's default (explicit for a growth-bound
    plant, where it is faster; BDDs for the concise model); a backend given is kept."""
    p = tiny(-0.5, None)
    assert nb.abstract(p).backend == "explicit"
    assert nb.abstract(p, backend="bdd").backend == "bdd"
    assert nb.abstract(tiny_b).backend == "bdd"
    assert nb.abstract(tiny_b, backend="explicit").backend == "explicit"
