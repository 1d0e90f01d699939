import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import ncsbdd as nb
from conftest import loop_a_problem, loop_b_problem, pendulum
from ncsbdd.expr import Binary, Call, Expr, Num, Unary, Var
from ncsbdd.problem import from_problem_file
from ncsbdd.spec import parse_problem

ROOT = Path(__file__).resolve().parent.parent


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
    plant = nb.Plant(lambda x, u: np.stack([x[:, 0] / 0.0 * 0.0, u[:, 0]], axis=1),
                     nb.Box([0, 0], [1, 1]), nb.Box([0], [1]), ("p", "q"))
    with np.errstate(all="ignore"), pytest.raises(nb.ParameterError, match="der p"):
        nb.Problem(plant, nb.Network(0.2, 1000, delay=(0.01, 0.02)), 0.1, 0.5)


# ------------------------------------------------------------- params and expressions
def pendulum_exprs(gain: Expr) -> tuple[Expr, ...]:
    """(x2, -gain*sin(x1) - 4*x2 + u): loop a's pendulum with its gain as an expression."""
    x1, x2, u = Var("x1"), Var("x2"), Var("u")
    return x2, Binary("+", Binary("-", Unary("-", Binary("*", gain, Call("sin", (x1,)))),
                                  Binary("*", Num(4.0), x2)), u)


def pendulum_plant(gain: Expr, params=None) -> nb.Plant:
    return nb.Plant.from_exprs(pendulum_exprs(gain), nb.Box([-math.pi / 3, -1], [math.pi / 3, 1], closed=False),
                               nb.Box([-5], [5]), ("x1", "x2"), ("u",), params=params)


def test_params_are_kept_on_the_plant():
    plant = pendulum_plant(Var("k"), params={"k": 5})
    assert plant.params == {"k": 5.0} and isinstance(plant.params, dict)
    literal = pendulum_plant(Num(5.0))
    assert literal.params == {}
    x = np.array([[0.3, -0.2], [-0.9, 0.7]])
    u = np.array([[1.5], [-4.0]])
    np.testing.assert_array_equal(plant.flow(0.2, x, u), literal.flow(0.2, x, u))
    # the problem file folds its params into the derivatives and still keeps them
    problem = nb.load(ROOT / "specs" / "pendulum_reach.ncs")
    assert problem.plant.params == {"half_width": 0.1}


def test_plant_with_a_param_is_certified_like_the_literal():
    # before the params were kept, certify saw the name k as unknown and only sampled the rate
    tau, mu_x, eps = 0.2, 2e-4, math.pi / 20
    literal = nb.certify(pendulum_plant(Num(5.0)), tau, mu_x=mu_x, epsilon=eps)
    named = nb.certify(pendulum_plant(Var("k"), params={"k": 5.0}), tau, mu_x=mu_x, epsilon=eps)
    assert literal.certified is True and named.certified is True
    assert named.lambda_sound == pytest.approx(literal.lambda_sound, rel=1e-9)
    assert named.lambda_sampled == pytest.approx(literal.lambda_sampled, rel=1e-9)
    np.testing.assert_allclose(named.metric, literal.metric, rtol=1e-9)
    assert not any("sampled only" in note for note in named.notes)
    # the certificate reads the param's value: k = 1 is a different pendulum
    other = nb.certify(pendulum_plant(Var("k"), params={"k": 1.0}), tau, mu_x=mu_x, epsilon=eps)
    assert other.lambda_sampled != pytest.approx(literal.lambda_sampled, rel=1e-3)


@pytest.mark.parametrize("exprs, params, words", [
    (pendulum_exprs(Var("k")), None, ("der x2", "unknown names ['k']")),
    (pendulum_exprs(Num(5.0)), {"x1": 1.0}, ("param x1", "name of a state")),
    (pendulum_exprs(Var("k")), {"k": math.inf}, ("param k", "finite")),
    (pendulum_exprs(Var("k")), {"k": math.nan}, ("param k", "finite")),
    (pendulum_exprs(Num(5.0))[:1], None, ("exprs", "expected 2 expressions")),
])
def test_plant_refuses_unknown_names_and_bad_params(exprs, params, words):
    with pytest.raises(nb.ParameterError) as caught:
        nb.Plant.from_exprs(exprs, nb.Box([-1, -1], [1, 1]), nb.Box([-5], [5]), ("x1", "x2"), ("u",),
                            params=params)
    assert all(word in str(caught.value) for word in words), str(caught.value)


@pytest.mark.parametrize("substeps", [math.inf, math.nan, 0, 2.5])
def test_substeps_must_be_a_finite_positive_integer(substeps):
    with pytest.raises(nb.ParameterError, match="substeps"):
        nb.Plant(pendulum, nb.Box([0, 0], [1, 1]), nb.Box([0], [1]), substeps=substeps)


# ------------------------------------------------------- flows that leave their domain
TANKS = """\
plant tanks {
    state h in [0, 2]
    state v in [0, 2]
    input q in [0, 1]
    der h = -0.8*sqrt(h) + q
    der v = q - v
}
network {
    sampling = 2
    bandwidth = 1000
    compute = [0.01, 0.02]
    delay = [0.01, 0.02]
}
quantize {
    state = 0.1
    input = 0.25
}
"""


def test_flow_that_leaves_the_domain_is_a_nan_row_without_warnings():
    # sqrt(h) falls at the rate 0.4 under q = 0 and reaches 0 at t = sqrt(h0) / 0.4, inside
    # tau = 2 for h0 < 0.64: RK4 then steps below h = 0, where sqrt is nan; from h0 >= 1
    # it stays above 0.04. The leak-free v is finite on its own, yet such a row is nan whole.
    problem = from_problem_file(parse_problem(TANKS))
    grid = problem.grid_x
    x = grid.points(grid.all_k())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        y = problem.plant.flow(problem.tau, x, np.zeros(1))
        located = grid.locate(y)
    nan_rows, finite_rows = np.isnan(y).all(axis=1), np.isfinite(y).all(axis=1)
    assert np.all(nan_rows | finite_rows)  # whole rows only
    assert nan_rows[(x[:, 0] > 0) & (x[:, 0] < 0.64)].any()
    assert finite_rows[(x[:, 0] >= 1) | (x[:, 0] == 0)].all()  # h = 0 stays at the fixed point 0
    assert np.array_equal(located < 0, nan_rows)  # every nan row outside X, every other inside
    # v' = -v: each RK4 step multiplies v by 1 - h + h^2/2 - h^3/6 + h^4/24, here h = 2/10
    h = problem.tau / problem.plant.substeps
    rk4 = (1 - h + h ** 2 / 2 - h ** 3 / 6 + h ** 4 / 24) ** problem.plant.substeps
    np.testing.assert_allclose(y[finite_rows, 1], x[finite_rows, 1] * rk4, rtol=1e-12)


def test_flow_accuracy_leaves_out_samples_that_leave_the_domain():
    # inflows q <= 0.1 cannot hold up a low level: some random samples run dry within tau
    problem = from_problem_file(parse_problem(TANKS.replace("q in [0, 1]", "q in [0, 0.1]")))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        acc = problem.plant.flow_accuracy(problem.tau, 0.1, samples=32, warn=False)
    assert 0 < acc.nonfinite < acc.samples
    assert math.isfinite(acc.error) and acc.ratio == pytest.approx(acc.error / 0.1)
