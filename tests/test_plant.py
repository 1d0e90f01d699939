import numpy as np
import pytest
from scipy.integrate import solve_ivp

from conftest import loop_a_problem, loop_b_problem


@pytest.mark.parametrize("make,substeps", [(loop_a_problem, 10), (loop_b_problem, 20)])
def test_rk4_against_solve_ivp_far_below_mu_x(make, substeps):
    # loop b is stiffer (exp(z2)): its shipped file asks for 20 substeps
    problem = make(mu_x=2e-4, mu_u=0.0024)
    problem.plant.substeps = substeps
    acc = problem.plant.flow_accuracy(problem.tau, 2e-4, samples=16)
    assert acc.ratio < 0.01  # the paper's mu_x: error under 1% of a cell


def test_flow_matches_reference_pointwise():
    plant = loop_a_problem().plant
    x, u = np.array([[0.3, -0.2]]), np.array([[1.5]])
    ref = solve_ivp(lambda t, y: plant.f(y[None], u)[0], (0, 0.2), x[0], rtol=1e-12, atol=1e-12).y[:, -1]
    assert np.max(np.abs(plant.flow(0.2, x, u)[0] - ref)) < 1e-7


def test_coarse_substeps_warn():
    plant = loop_a_problem().plant
    plant.substeps = 1
    with pytest.warns(UserWarning, match="substeps"):
        plant.flow_accuracy(0.2, 1e-6, samples=4)


def test_non_finite_derivative_is_refused_naming_it():
    import ncsbdd as nb
    plant = nb.Plant(lambda x, u: np.stack([x[:, 0] / 0.0 * 0.0, u[:, 0]], axis=1),
                     nb.Box([0, 0], [1, 1]), nb.Box([0], [1]), ("p", "q"))
    with np.errstate(all="ignore"), pytest.raises(nb.ParameterError, match="der p"):
        nb.Problem(plant, nb.Network(0.2, 1000, delay=(0.01, 0.02)), 0.1, 0.5)
