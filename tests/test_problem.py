"""`ncsbdd.problem`: an immutable Problem, its grids and timing, and the values it refuses."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

import ncsbdd as nb
from ncsbdd.stability import problem_certificate
from conftest import loop_a_problem

ROOT = Path(__file__).resolve().parent.parent


def test_fields_cannot_be_assigned():
    problem = loop_a_problem(mu_x=0.2, mu_u=2.5)
    grid = problem.grid_x
    for field, value in (("mu_x", 0.1), ("mu_u", 1.0), ("network", problem.network),
                         ("spec_precision", 0.1), ("name", "other")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(problem, field, value)
    assert problem.mu_x == 0.2 and problem.grid_x is grid  # nothing changed, nothing went stale


def test_replace_gives_a_copy_with_its_own_grids():
    problem = loop_a_problem(mu_x=0.2, mu_u=2.5)
    assert problem.grid_x.shape == (11, 10)  # [-pi/3, pi/3) / 0.2: k = -5..5; [-1, 1) / 0.2: -5..4
    finer = dataclasses.replace(problem, mu_x=0.1)
    # [-pi/3, pi/3) / 0.1: k = -10..10; [-1, 1) / 0.1: k = -10..9
    assert finer.grid_x.shape == (21, 20) and finer.mu_x == 0.1
    assert problem.grid_x.shape == (11, 10) and problem.mu_x == 0.2
    assert finer.grid_u is not problem.grid_u and finer.grid_u.shape == problem.grid_u.shape
    # the message bits change with the grid: 11*10 = 110 points take 7 bits, 21*20 = 420 take 9
    assert (problem.timing.send_sc, finer.timing.send_sc) == (7 / 1000, 9 / 1000)
    assert problem.with_quantization(mu_u=1.0).grid_u.shape == (11,)  # [-5, 5] / 1


@pytest.mark.parametrize("kwargs, field", [
    (dict(mu_x=math.inf), "mu_x"),
    (dict(mu_x=[0.2, math.nan]), "mu_x"),
    (dict(mu_u=math.nan), "mu_u"),
    (dict(spec_precision=math.inf), "spec_precision"),
    (dict(spec_precision=math.nan), "spec_precision"),
    (dict(initial_input=[math.inf]), "initial_input"),
    (dict(initial_input=[-math.inf]), "initial_input"),
])
def test_non_finite_values_are_refused(kwargs, field):
    args = dict(mu_x=0.2, mu_u=2.5)
    args.update(kwargs)
    with pytest.raises(nb.ParameterError, match="finite") as caught:
        loop_a_problem(**args)
    assert (caught.value.owner, caught.value.parameter) == ("Problem", field)


def test_loaded_problem_is_frozen_and_keeps_plant_params():
    problem = nb.load(ROOT / "specs" / "pendulum_reach.ncs")
    assert problem.plant.params == {"half_width": 0.1}
    with pytest.raises(dataclasses.FrozenInstanceError):
        problem.spec = None
    np.testing.assert_array_equal(dataclasses.replace(problem).grid_x.all_k(), problem.grid_x.all_k())


def test_certificate_is_computed_once_and_follows_a_changed_grid():
    problem = nb.load(ROOT / "specs" / "borri2012_loop_b_coarse.ncs")  # certified in milliseconds
    cert = problem_certificate(problem)
    assert problem_certificate(problem) is cert  # simulations of one problem share it
    assert cert.certified
    assert cert.to_dict() == nb.certify(problem.plant, problem.tau, 0.05).to_dict()
    finer = problem.with_quantization(mu_x=0.025)  # a new problem: its own certificate
    assert problem_certificate(finer).mu_x == 0.025 and problem_certificate(problem).mu_x == 0.05
