"""`growth/affine.py`: RK4 of a field affine in the state as one affine map per input, against
RK4 point by point (the flow and the model's cell boxes)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import ncsbdd as nb
import ncsbdd.growth.abstraction as abstraction
from ncsbdd.growth.affine import affine_flow
from ncsbdd.spec.parser import parse_problem

TEXT = """
plant lin {
    state x1 in [-1, 1]
    state x2 in [-1, 1]
    input u in [-2, 2]
    der x1 = x2 - 0.3*u
    der x2 = A*x1 + B*x2 + u*u
    abstraction = growth_bound
}
network {
    ideal
    sampling = 0.2
}
quantize {
    state = 0.05
    input = 0.5
}
safe box over x1, x2 { [-0.9, 0.9] x [-0.9, 0.9] }
"""


def _problem(a: float, b: float, text: str = TEXT) -> nb.Problem:
    return nb.problem.from_problem_file(parse_problem(text.replace("A*", f"({a})*").replace("B*", f"({b})*"),
                                                      "lin.ncs"))


@settings(max_examples=10, deadline=None)
@given(a=st.floats(-3.0, 3.0), b=st.floats(-3.0, 3.0))
def test_the_affine_map_is_the_rk4_flow(a, b):
    """Random affine fields (the input enters nonlinearly: `u^2`): the map of the basis gives
    RK4's flow at every grid point and input to rounding."""
    p = _problem(a, b)
    gu = p.grid_u
    u = gu.points(gu.all_k())
    m, c = affine_flow(p.plant, p.tau, u)
    x = p.grid_x.points(p.grid_x.all_k())
    for k in range(gu.size):
        direct = p.plant.flow(p.tau, x, u[k])
        assert np.allclose(x @ m[k].T + c[k], direct, rtol=0, atol=1e-12)


def test_the_model_boxes_are_those_of_rk4(monkeypatch):
    """The growth arrays with the affine map and with RK4 point by point: the same cell boxes."""
    p = _problem(-1.0, -0.5)
    fast = abstraction.compute_growth_arrays(p)
    monkeypatch.setattr(abstraction, "affine_flow", lambda *args: None)
    slow = abstraction.compute_growth_arrays(p)
    assert np.array_equal(fast.lo_off, slow.lo_off) and np.array_equal(fast.hi_off, slow.hi_off)
    assert np.allclose(fast.delta, slow.delta, rtol=0, atol=1e-12)


@pytest.mark.parametrize("change", ["der x2 = A*x1*x2 + B*x2 + u*u", "der x2 = A*sin(x1) + B*x2 + u*u"])
def test_a_field_not_affine_in_the_state_takes_rk4(change):
    p = _problem(1.0, 1.0, TEXT.replace("der x2 = A*x1 + B*x2 + u*u", change))
    assert affine_flow(p.plant, p.tau, p.grid_u.points(p.grid_u.all_k())) is None
