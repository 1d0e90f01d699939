"""The hold-count-1 correction, measured: runs in which the network realizes a hold count of 1
agree with the symbolic tube as well as the runs in which it does not (DESIGN.md Sec. 4).

The plants drift toward the edge of the safe box, so the controller must move its input away
from the held one: that is where the paper's rule `xi' = [phi(x_N, b)]` and the plant part ways
after a hold count of 1 (on the old rule this test fails on almost every example, by 2x to 4x).
"""

import numpy as np
from hypothesis import HealthCheck, assume, given, settings, strategies as st

import ncsbdd as nb
from ncsbdd.spec import safe


@st.composite
def drifting_stable_loops(draw):
    """x' = A x + drift + g u, A Hurwitz (delta-GAS), the drift pushing x out of the safe box."""
    dim = draw(st.integers(1, 2))
    decay, gain = draw(st.floats(1.0, 3.0)), draw(st.floats(1.0, 2.0))
    A = -decay * np.eye(dim) + draw(st.floats(-0.3, 0.3)) * np.eye(dim, k=1)
    drift = draw(st.floats(0.5, 0.9)) * decay

    def f(x, u):
        return x @ A.T + drift + gain * u[:, :1]

    plant = nb.Plant(f, nb.Box([-1] * dim, [1] * dim, closed=False), nb.Box([-2], [2]))
    net = nb.Network(sampling=0.2, bandwidth=1000, compute=(0.001, 0.01),
                     delay=(0.01, draw(st.floats(0.1, 0.2))), wait_max=0.05)
    return nb.Problem(plant, net, mu_x=0.1 if dim == 2 else 0.05, mu_u=0.5), dim


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(drifting_stable_loops(), st.integers(0, 2**16))
def test_runs_with_hold_count_one_stay_as_close_to_the_tube_as_the_others(loop, seed):
    problem, dim = loop
    assert problem.n_min == 1 and problem.n_max >= 2
    ctrl = nb.synthesize(nb.abstract(problem, backend="explicit"),
                         safe(problem.plant.state_names, [-0.5] * dim, [0.5] * dim))
    assume(ctrl.initial_winning > 0)
    # a short horizon, so that some runs see no hold count of 1 after the start; the tube
    # deviations need no Thm 5.4 certificate
    s = nb.simulate(problem, ctrl, runs=60, seed=seed, horizon=6, certificate=False).summary()
    assume(15 <= s["runs_with_n1_blocks"] <= 45)  # maxima over samples of comparable size
    with_n1, without = s["max_tube_deviation"], s["max_tube_deviation_without_n1"]
    assert with_n1 <= 1.5 * without + 1e-9, (with_n1, without)
