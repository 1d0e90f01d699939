"""The growth-bound game on BDDs (`ncsbdd.growth.bdd`) against the explicit one, layer by layer."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import ncsbdd as nb
from ncsbdd.growth.abstraction import compute_growth_arrays
from ncsbdd.growth.bdd import ORDERS, BddGrowthGame
from ncsbdd.growth.game import GrowthGame
from ncsbdd.spec.parser import parse_problem
from ncsbdd.synthesis import fixpoint
from ncsbdd.synthesis.product import game_kind
from test_growth import tiny

ROOT = Path(__file__).resolve().parent.parent
NCS = "network {\n    sampling = 0.3; bandwidth = 1e6; compute = [0, 0]\n    delay = [0.2, 0.4]\n}"


def same_game(problem, spec, order="interleaved"):
    arrays = compute_growth_arrays(problem)
    kind = game_kind(spec)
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


def test_free_coordinates_and_hold_counts_on_a_coarse_vehicle():
    """The SENSE vehicle coarsened: x, y free (the flow translates them), N = 4."""
    text = (ROOT / "specs/sense_vehicle_ncs.ncs").read_text().replace("state = 0.2", "state = (1, 1, 0.85)") \
        .replace("input = 0.3", "input = 0.9")
    p = nb.problem.from_problem_file(parse_problem(text, "v.ncs"))
    same_game(p, p.specs[p.spec or next(iter(p.specs))])


@pytest.mark.slow
def test_scots_vehicle_on_bdds_is_the_explicit_game():
    """SCOTS v0.2's vehicle (91,035 cells, 49 inputs): the same 48,158 winning cells."""
    p = nb.load(ROOT / "specs/scots_vehicle.ncs")
    assert same_game(p, p.specs["park"]) >= 48_158
