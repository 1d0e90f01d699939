"""Tests of `ncsbdd.stability`: the delta-GAS check and the Thm 5.4 bound.

The paper's loops (Sec. 7) are built from expression trees here (and cross-checked against the
shipped problem files); every figure asserted is
derived in the comment beside it or compared against an independent brute-force computation.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import ncsbdd as nb
from ncsbdd.errors import ParameterError
from ncsbdd.expr import Binary, Call, Expr, Num, Unary, Var
from ncsbdd.grid import Box
from ncsbdd.plant import Plant
from ncsbdd.stability import (DeltaGasBound, alpha_coefficients, certify, decrease_rate,
                              fail_fraction, gamma_coefficient, interval_eval)

TAU, MU_X = 0.2, 2e-4


def add(*terms: Expr) -> Expr:
    out = terms[0]
    for t in terms[1:]:
        out = Binary("+", out, t)
    return out


def mul(c: float, e: Expr) -> Expr:
    return Binary("*", Num(float(c)), e)


def loop_a() -> Plant:
    """f(x, u) = (x2, -5 sin x1 - 4 x2 + u) on [-pi/3, pi/3) x [-1, 1), u in [-5, 5]."""
    x1, x2, u = Var("x1"), Var("x2"), Var("u")
    exprs = (x2, add(mul(-5, Call("sin", (x1,))), mul(-4, x2), u))
    return Plant.from_exprs(exprs, Box([-math.pi / 3, -1], [math.pi / 3, 1], closed=False),
                            Box([-5], [5]), ("x1", "x2"), ("u",))


def loop_b() -> Plant:
    """g(z, v) = (-2.5 z1 + z2^2, 2 z1 - 6 exp(z2) + v + 6) on [-1, 1)^2, v in [-5, 5]."""
    z1, z2, v = Var("z1"), Var("z2"), Var("v")
    exprs = (add(mul(-2.5, z1), Binary("^", z2, Num(2.0))),
             add(mul(2, z1), mul(-6, Call("exp", (z2,))), v, Num(6.0)))
    return Plant.from_exprs(exprs, Box([-1, -1], [1, 1], closed=False), Box([-5], [5]),
                            ("z1", "z2"), ("v",))


def generalized_rate(J: np.ndarray, M: np.ndarray) -> np.ndarray:
    """-lambda_max(M^-1/2 (J^T M + M J) M^-1/2) for Jacobians (K, n, n), by eigh of M."""
    w, Q = np.linalg.eigh(M)
    R = Q @ np.diag(w ** -0.5) @ Q.T
    S = R @ (np.swapaxes(J, -1, -2) @ M + M @ J) @ R
    return -np.linalg.eigvalsh(S)[..., -1]


def jacobian_a(x1: np.ndarray) -> np.ndarray:
    J = np.zeros((x1.size, 2, 2))
    J[:, 0, 1], J[:, 1, 0], J[:, 1, 1] = 1.0, -5 * np.cos(x1), -4.0
    return J


def jacobian_b(z2: np.ndarray) -> np.ndarray:
    J = np.zeros((z2.size, 2, 2))
    J[:, 0, 0], J[:, 0, 1], J[:, 1, 0], J[:, 1, 1] = -2.5, 2 * z2, 2.0, -6 * np.exp(z2)
    return J


@pytest.fixture(scope="module")
def cert_b():
    return certify(loop_b(), TAU, MU_X, epsilon=0.2, metric="identity")


@pytest.fixture(scope="module")
def cert_a_identity():
    return certify(loop_a(), TAU, MU_X, epsilon=math.pi / 20, metric="identity")


@pytest.fixture(scope="module")
def cert_a_search():
    return certify(loop_a(), TAU, MU_X, epsilon=math.pi / 20)


# --- the paper's loops --------------------------------------------------------------------

def test_loop_b_identity_certified(cert_b):
    c = cert_b
    assert c.certified and c.failure is None and not c.metric_searched
    assert c.lambda_sound >= 0.2  # the paper's lambda_b holds (with room to spare)
    assert c.lambda_sound <= c.lambda_sampled
    assert c.lambda_sampled - c.lambda_sound <= 1e-3 * c.lambda_sampled  # converged, tol 1e-3
    # brute force: J depends on z2 only; scan it finely
    exact = generalized_rate(jacobian_b(np.linspace(-1, 1, 200001)), np.eye(2) / 2).min()
    assert c.lambda_sound <= exact <= c.lambda_sound + 1e-3 * exact
    # V = |e|^2/2 in 2-D: alpha_lo = 0.5 r^2, alpha_hi = r^2 (the paper's); gamma = sum of
    # the widths (dual 1-norm of dV/dy = y - x) = 2 + 2
    assert (c.alpha_lo, c.alpha_hi, c.gamma) == (0.5, 1.0, 4.0)
    assert c.mu_x_ok and c.mu_x <= c.mu_x_bound
    assert c.theta == c.epsilon_min <= 0.2
    json.dumps(c.to_dict())


def test_loop_a_identity_fails_and_says_where(cert_a_identity):
    c = cert_a_identity
    assert not c.certified and c.theta is None and c.mu_x_bound is None
    # J + J^T = [[0, 1 - 5 cos x1], [., -8]]: worst at x1 = 0, lambda_max = -4 + sqrt(32)
    assert c.lambda_sound == pytest.approx(4 - 4 * math.sqrt(2), abs=1e-9)
    assert c.lambda_sound <= c.lambda_sampled < 0
    assert "x1 = 0" in c.failure and "sub-box" in c.failure and "fails" in c.failure
    assert c.where["point"]["x1"] == pytest.approx(0.0, abs=1e-12)
    assert set(c.where["box"]) == {"x1", "x2", "u"}
    assert 0.2 < c.fail_fraction < 0.4 and c.fail_lambda == 0.0
    json.dumps(c.to_dict())


def test_paper_claim_lambda_a_refuted_for_identity():
    # DESIGN.md sec. 7: about 30% of random pairs violate dV <= -0.75 V for V = |x-y|^2/2
    assert 0.27 < fail_fraction(loop_a(), lam=0.75, pairs=40000) < 0.33
    c = certify(loop_a(), TAU, MU_X, metric="identity", lambda_claim=0.75)
    assert any("claim lambda = 0.75" in note and "refuted" in note for note in c.notes)
    assert c.fail_lambda == 0.75 and 0.25 < c.fail_fraction < 0.35


def test_loop_a_metric_search(cert_a_search):
    c = cert_a_search
    assert c.metric_searched and any("metric search" in note for note in c.notes)
    # I/2 fails on loop a (test above); the searched metric certifies it at the paper's
    # epsilon_a = pi/20 (an honest failure of the search is tested on the upright pendulum)
    assert c.certified and c.failure is None and c.theta == c.epsilon_min
    assert 0 < c.lambda_sound <= c.lambda_sampled
    M = np.array(c.metric)
    # brute force over the only variable the Jacobian reads
    exact = generalized_rate(jacobian_a(np.linspace(-math.pi / 3, math.pi / 3, 200001)), M).min()
    assert c.lambda_sound <= exact + 1e-12
    # no metric beats twice the slowest decay rate of J at cos x1 = 1/2: 2 (2 - sqrt 1.5)
    assert c.lambda_sound <= 2 * (2 - math.sqrt(1.5)) + 1e-9
    # the decrease holds on random pairs for the metric found
    assert fail_fraction(loop_a(), M, lam=0.999 * c.lambda_sound, pairs=20000) == 0.0
    assert c.mu_x_ok and c.epsilon_min <= math.pi / 20


def test_loop_a_given_metric_reproduces_the_search(cert_a_search):
    c = certify(loop_a(), TAU, MU_X, epsilon=math.pi / 20, metric=cert_a_search.metric)
    assert not c.metric_searched and c.certified == cert_a_search.certified
    assert c.lambda_sound == pytest.approx(cert_a_search.lambda_sound, rel=1e-9)
    # any metric: J^T M + M J <= -lambda M needs Re eig J <= -lambda/2; at cos x1 = 1/2 the
    # slowest eigenvalue of [[0, 1], [-2.5, -4]] is -(2 - sqrt 1.5)
    limit = [n for n in cert_a_search.notes if "no quadratic metric can prove more" in n]
    assert limit and f"{2 * (2 - math.sqrt(1.5)):.6g}" in limit[0]


def test_unstable_plant_fails_honestly():
    # the upright pendulum: J = [[0, 1], [cos x1, -1]] has an eigenvalue > 0 near x1 = 0
    x1, x2, u = Var("x1"), Var("x2"), Var("u")
    plant = Plant.from_exprs((x2, add(Call("sin", (x1,)), mul(-1, x2), u)), Box([-1, -1], [1, 1]),
                             Box([-1], [1]), ("x1", "x2"), ("u",))
    c = certify(plant, TAU, 1e-3, epsilon=0.2)
    assert not c.certified and not c.metric_searched and c.lambda_sound < 0
    assert "no quadratic V works" in c.failure and "eigenvalue" in c.failure


def test_shipped_problem_files_give_the_same_certificates(cert_a_search, cert_b):
    # the loops as the parser reads them from specs/ (tau and mu_x from the files)
    root = Path(__file__).resolve().parent.parent
    for spec, eps, ref in (("borri2012_loop_a.ncs", math.pi / 20, cert_a_search),
                           ("borri2012_loop_b.ncs", 0.2, cert_b)):
        problem = nb.load(root / "specs" / spec)
        assert (problem.tau, problem.mu_x) == (TAU, MU_X)
        c = certify(problem.plant, problem.tau, problem.mu_x, epsilon=eps, metric=ref.metric)
        assert c.certified == ref.certified is True
        assert c.lambda_sound == pytest.approx(ref.lambda_sound, rel=1e-9)


def test_certify_takes_a_problem(cert_b):
    # a Problem stands for its plant, tau and mu_x (grid_x.mu, the largest entry used)
    root = Path(__file__).resolve().parent.parent
    problem = nb.load(root / "specs" / "borri2012_loop_b.ncs")
    c = nb.certify(problem, epsilon=0.2, metric="identity")
    assert (c.tau, c.mu_x) == (TAU, MU_X)
    ref = certify(problem.plant, problem.tau, problem.grid_x.mu, epsilon=0.2, metric="identity")
    assert c.to_dict() == ref.to_dict()
    assert c.certified and c.lambda_sound == pytest.approx(cert_b.lambda_sound, rel=1e-9)
    # what is given wins over the problem's; a per-dimension mu_x enters as its largest value
    finer = problem.with_quantization(mu_x=[MU_X / 2, MU_X])
    c2 = certify(finer, tau=TAU / 2, epsilon=0.2, metric="identity")
    assert (c2.tau, c2.mu_x) == (TAU / 2, MU_X)
    assert c2.epsilon_min > c.epsilon_min  # a shorter tau contracts less per sample
    assert certify(problem, mu_x=2 * MU_X, epsilon=0.2, metric="identity").mu_x == 2 * MU_X
    for args, parameter in (((), "tau"), ((TAU,), "mu_x")):  # a Plant has neither
        with pytest.raises(ParameterError) as info:
            certify(problem.plant, *args)
        assert info.value.parameter == parameter


def test_mu_x_too_coarse_is_reported(cert_b):
    eps = 0.5 * cert_b.epsilon_min
    c = certify(loop_b(), TAU, MU_X, epsilon=eps, metric="identity")
    assert c.lambda_sound > 0 and c.mu_x_ok is False and not c.certified and c.theta is None
    assert "inequality (20)" in c.failure and f"{c.epsilon_min:.6g}" in c.failure


def test_callable_plant_is_sampled_only():
    pb = loop_b()
    plain = Plant(pb.f, pb.states, pb.inputs, pb.state_names, pb.input_names)
    c = certify(plain, TAU, MU_X, epsilon=0.2, metric="identity")
    assert c.lambda_sound is None and not c.certified
    assert "callable" in c.failure and any("finite differences" in n for n in c.notes)
    exact = generalized_rate(jacobian_b(np.linspace(-1, 1, 20001)), np.eye(2) / 2).min()
    assert exact <= c.lambda_sampled <= exact + 1e-2
    # no metric can be proven from samples: the default (search) keeps I/2 and says why
    searched = certify(plain, TAU, MU_X, epsilon=0.2)
    assert np.array_equal(searched.metric, np.eye(2) / 2) and not searched.certified
    assert any("metric search skipped" in n for n in searched.notes)


@pytest.mark.parametrize("kwargs, parameter", [
    ({"tau": 0.0}, "tau"), ({"tau": -1.0}, "tau"), ({"epsilon": 0.0}, "epsilon"),
    ({"mu_x": -1e-4}, "mu_x"), ({"metric": np.eye(3)}, "metric"),
    ({"metric": [[1.0, 0.5], [0.0, 1.0]]}, "metric"), ({"metric": [[1.0, 2.0], [2.0, 1.0]]}, "metric"),
    ({"metric": "diagonal"}, "metric"),
])
def test_bad_parameters(kwargs, parameter):
    args = {"tau": TAU, "mu_x": MU_X, **kwargs}
    with pytest.raises(ParameterError) as info:
        certify(loop_b(), **args)
    assert info.value.parameter == parameter


# --- Thm 5.4 bound ---------------------------------------------------------------------------

def test_epsilon_min_and_mu_x_bound_are_inverse(cert_b):
    bnd = cert_b.bound
    assert isinstance(bnd, DeltaGasBound)
    for mu in (1e-6, 2e-4, 1e-2, 0.5):
        eps = bnd.epsilon_min(mu, TAU)
        assert bnd.mu_x_bound(eps, TAU) == pytest.approx(mu, rel=1e-12)
        lo, hi = 1e-12, 100.0  # bisection on the monotone predicate mu <= bound(eps)
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if mu <= bnd.mu_x_bound(mid, TAU) else (mid, hi)
        assert hi == pytest.approx(eps, rel=1e-9)
    for eps in (1e-3, 0.2, 1.0):
        assert bnd.epsilon_min(bnd.mu_x_bound(eps, TAU), TAU) == pytest.approx(eps, rel=1e-12)
    assert bnd.epsilon_min(1.01 * bnd.mu_hat, TAU) == math.inf
    with pytest.raises(ParameterError):
        bnd.mu_x_bound(-1.0, TAU)


def test_comparison_functions_hold_and_are_tight():
    rng = np.random.default_rng(3)
    box = Box([-1.0, 0.0, 2.0], [0.5, 3.0, 2.5])
    for _ in range(5):
        R = rng.normal(size=(3, 3))
        M = R @ R.T + 0.1 * np.eye(3)
        c_lo, c_hi = alpha_coefficients(M)
        e = rng.normal(size=(20000, 3))
        ratio = np.einsum("ki,ij,kj->k", e, M, e) / np.max(np.abs(e), axis=1) ** 2
        assert c_lo * (1 - 1e-12) <= ratio.min() and ratio.max() <= c_hi * (1 + 1e-12)
        assert c_lo >= np.linalg.eigvalsh(M)[0] * (1 - 1e-12)
        assert c_hi <= 3 * np.linalg.eigvalsh(M)[-1] * (1 + 1e-12)
        g = gamma_coefficient(M, box)
        x, y1 = (box.lo + (box.hi - box.lo) * rng.random((2, 20000, 3)))
        y2 = np.clip(y1 + rng.uniform(-0.1, 0.1, size=y1.shape), box.lo, box.hi)
        V = lambda a, b: np.einsum("ki,ij,kj->k", a - b, M, a - b)
        gap = np.max(np.abs(y1 - y2), axis=1)
        assert np.all(V(x, y1) - V(x, y2) <= g * gap * (1 + 1e-9) + 1e-15)
    # tightness for I/2 on loop a's box: x at a corner, y' at the other, y'' = y' + r
    w = np.array([2 * math.pi / 3, 2.0])
    g = gamma_coefficient(np.eye(2) / 2, loop_a().states)
    assert g == pytest.approx(w.sum())
    r = 1e-6  # (|w|^2 - |w - r|^2) / 2 / r = sum(w) - n r / 2
    assert (w @ w - (w - r) @ (w - r)) / 2 / r >= g * (1 - 1e-5)


# --- sound bound vs exact and sampled ----------------------------------------------------------

def linear_plant(A: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> Plant:
    n = A.shape[0]
    xs = [Var(f"x{i + 1}") for i in range(n)]
    exprs = tuple(add(*(mul(A[i, j], xs[j]) for j in range(n)), mul(b[i], Var("u")))
                  for i in range(n))
    return Plant.from_exprs(exprs, Box(lo, hi), Box([-1], [1]), [f"x{i + 1}" for i in range(n)], ("u",))


def spd(rng: np.random.Generator, n: int) -> np.ndarray:
    R = rng.normal(size=(n, n))
    return R @ R.T + 0.2 * np.eye(n)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(2, 3), seed=st.integers(0, 2 ** 32 - 1), identity=st.booleans())
def test_linear_plants_sound_equals_log_norm(n, seed, identity):
    rng = np.random.default_rng(seed)
    A = rng.uniform(-3, 3, size=(n, n))
    lo = rng.uniform(-2, 0, size=n)
    plant = linear_plant(A, rng.uniform(-1, 1, size=n), lo, lo + rng.uniform(0.1, 2, size=n))
    M = np.eye(n) / 2 if identity else spd(rng, n)
    rate = decrease_rate(plant, M, samples=256)
    exact = float(generalized_rate(A[None], M)[0])
    assert rate.lambda_sound <= rate.lambda_sampled
    assert rate.lambda_sound == pytest.approx(exact, rel=1e-8, abs=1e-8)
    assert rate.lambda_sampled == pytest.approx(exact, rel=1e-10, abs=1e-10)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(2, 3), seed=st.integers(0, 2 ** 32 - 1))
def test_nonlinear_plants_sound_below_sampled(n, seed):
    rng = np.random.default_rng(seed)
    xs = [Var(f"x{i + 1}") for i in range(n)]
    A = rng.uniform(-3, 1, size=(n, n))
    c = rng.uniform(-2, 2, size=n)
    exprs = tuple(add(*(mul(A[i, j], xs[j]) for j in range(n)),
                      mul(c[i], Call("sin", (xs[(i + 1) % n],))),
                      mul(0.5, Binary("*", xs[i], Call("tanh", (Binary("+", xs[(i + 2) % n], Var("u")),)))))
                  for i in range(n))
    plant = Plant.from_exprs(exprs, Box([-1] * n, [1] * n), Box([-1], [1]),
                             [f"x{i + 1}" for i in range(n)], ("u",))
    M = np.eye(n) / 2 if seed % 2 else spd(rng, n)
    rate = decrease_rate(plant, M, samples=256, max_boxes=3000)
    assert rate.lambda_sound <= rate.lambda_sampled
    # fresh points, Jacobian by central differences of f (independent of the symbolic diff)
    pts = rng.uniform(-1, 1, size=(400, n + 1))
    x, u = pts[:, :n], pts[:, n:]
    h = 1e-6
    J = np.stack([(plant.f(x + h * np.eye(n)[j], u) - plant.f(x - h * np.eye(n)[j], u)) / (2 * h)
                  for j in range(n)], axis=2)
    assert rate.lambda_sound <= generalized_rate(J, M).min() + 1e-5


def test_many_varying_entries_use_the_interval_matrix_bound():
    # 3 states, all 9 Jacobian entries vary: Rohn / Weyl on the interval matrix instead of vertices
    xs = [Var(f"x{i + 1}") for i in range(3)]
    exprs = tuple(add(mul(-3, xs[i]), mul(0.4, Call("sin", (Binary("*", xs[(i + 1) % 3], xs[(i + 2) % 3]),))),
                      mul(0.3, Call("cos", (add(xs[0], xs[1], xs[2]),))))
                  for i in range(3))
    plant = Plant.from_exprs(exprs, Box([-1] * 3, [1] * 3), Box([0], [0]), ["x1", "x2", "x3"], ("u",))
    rate = decrease_rate(plant, max_boxes=4000)
    assert 0 < rate.lambda_sound <= rate.lambda_sampled
    assert rate.lambda_sampled - rate.lambda_sound < 0.1 * rate.lambda_sampled


# --- interval arithmetic -------------------------------------------------------------------------

UNARY = ["sin", "cos", "tan", "exp", "log", "sqrt", "abs", "tanh", "atan", "sign", "step"]
leaves = st.one_of(st.floats(-3, 3).map(Num), st.sampled_from([Var("x"), Var("y")]))


def extend(children):
    return st.one_of(
        children.map(lambda a: Unary("-", a)),
        st.tuples(st.sampled_from("+-*/"), children, children).map(lambda t: Binary(*t)),
        st.tuples(children, st.sampled_from([0.0, 1.0, 2.0, 3.0, 4.0, -1.0, -2.0, 0.5, 1.5, -0.5]))
        .map(lambda t: Binary("^", t[0], Num(t[1]))),
        st.tuples(children, children).map(lambda t: Binary("^", *t)),
        st.tuples(st.sampled_from(UNARY), children).map(lambda t: Call(t[0], (t[1],))),
        st.tuples(st.sampled_from(["min", "max", "atan2"]), children, children)
        .map(lambda t: Call(t[0], (t[1], t[2]))),
    )


expressions = st.recursive(leaves, extend, max_leaves=8)


def defined_values(expr: Expr, env: dict) -> tuple[np.ndarray, np.ndarray]:
    """Values of ``expr`` and where every subexpression is defined (``step(nan)`` is 0)."""
    shape = np.broadcast(*env.values()).shape
    children = {Unary: lambda e: (e.arg,), Binary: lambda e: (e.left, e.right),
                Call: lambda e: e.args}.get(type(expr), lambda e: ())(expr)
    defined = np.ones(shape, dtype=bool)
    for child in children:
        defined &= defined_values(child, env)[1]
    vals = np.broadcast_to(np.asarray(expr.evaluate(env), dtype=float), shape)
    return vals, defined & ~np.isnan(vals)


@pytest.mark.filterwarnings("ignore::hypothesis.errors.HypothesisWarning")
@settings(max_examples=150, deadline=None)
@given(expr=expressions, seed=st.integers(0, 2 ** 32 - 1))
def test_interval_eval_encloses_samples(expr, seed):
    rng = np.random.default_rng(seed)
    k = 4  # boxes, evaluated together
    lo = rng.uniform(-3, 3, size=(k, 2))
    hi = lo + rng.choice([0.0, 1e-3, 0.5, 3.0], size=(k, 2))
    ilo, ihi = interval_eval(expr, {"x": (lo[:, 0], hi[:, 0]), "y": (lo[:, 1], hi[:, 1])})
    assert ilo.shape == ihi.shape == (k,)
    t = rng.random((200, k, 2))
    t[:2] = [0.0, 1.0]  # the corners
    pts = lo + (hi - lo) * t
    with np.errstate(all="ignore"):
        try:  # constant subtrees evaluate as Python floats, which raise instead of giving inf
            vals, defined = defined_values(expr, {"x": pts[..., 0], "y": pts[..., 1]})
        except (ZeroDivisionError, OverflowError):
            assume(False)
    ok = np.isfinite(vals) & defined
    assert not np.any(np.isnan(ilo) | np.isnan(ihi))
    assert np.all(ilo[None, :] <= np.where(ok, vals, np.inf))
    assert np.all(np.where(ok, vals, -np.inf) <= ihi[None, :])


def test_interval_eval_known_enclosures():
    x = Var("x")
    box = {"x": (np.array([-1.0, 0.5, 3.0]), np.array([2.0, 1.0, 3.5]))}
    lo, hi = interval_eval(Call("sin", (x,)), box)
    # [-1, 2] holds pi/2: max 1, min sin(-1); [0.5, 1] increasing; [3, 3.5] decreasing
    np.testing.assert_allclose(lo, [math.sin(-1), math.sin(0.5), math.sin(3.5)], rtol=1e-14)
    np.testing.assert_allclose(hi, [1.0, math.sin(1.0), math.sin(3.0)], rtol=1e-14)
    lo, hi = interval_eval(Binary("^", x, Num(2.0)), box)
    np.testing.assert_allclose(lo, [0.0, 0.25, 9.0], rtol=1e-14)
    np.testing.assert_allclose(hi, [4.0, 1.0, 12.25], rtol=1e-14)
    lo, hi = interval_eval(Binary("/", Num(1.0), x), box)
    assert lo[0] == -np.inf and hi[0] == np.inf and hi[1] == pytest.approx(2.0)
    lo, hi = interval_eval(Call("sqrt", (x,)), box)  # undefined on part of [-1, 2]: unbounded
    assert (lo[0], hi[0]) == (-np.inf, np.inf) and lo[1] == pytest.approx(math.sqrt(0.5))
    with pytest.raises(ParameterError):
        interval_eval(Var("z"), box)
