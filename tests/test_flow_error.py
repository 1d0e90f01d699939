"""The growth bound's flow-error term is an *estimate* (step doubling on a sample, times
`FLOW_ERROR_SAFETY`), not a derived bound: this checks it against the error RK4 really makes,
measured against a tight reference integrator at points the estimate never sampled. An
estimate too small anywhere (a smaller safety factor, a sample that misses the worst region)
fails here."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import ncsbdd as nb
from ncsbdd.growth import bound
from ncsbdd.growth.abstraction import growth_parameters

ROOT = Path(__file__).resolve().parent.parent


def _reference(plant, tau: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The flow at each point by DOP853 at rtol = atol = 1e-12, one point at a time."""
    out = np.empty_like(x)
    for i in range(x.shape[0]):
        sol = solve_ivp(lambda t, y: plant.f(y[None, :], u[i][None, :])[0], (0.0, tau), x[i],
                        method="DOP853", rtol=1e-12, atol=1e-12)
        out[i] = sol.y[:, -1]
    return out


def _worst_ratio(problem, points: int = 120, seed: int = 7) -> float:
    """max over random (x, u) of RK4's true error over the model's estimate for that input."""
    plant, gu = problem.plant, problem.grid_u
    _, error = growth_parameters(problem)  # (n_u, n): what the abstraction adds to every radius
    rng = np.random.default_rng(seed)
    x = rng.uniform(plant.states.lo, plant.states.hi, size=(points, plant.n))
    ui = rng.integers(0, gu.size, size=points)
    u = gu.points(gu.unflat(ui))
    true = np.abs(plant.flow(problem.tau, x, u) - _reference(plant, problem.tau, x, u))
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(true > 1e-13, true / error[ui], 0.0)  # below the reference's own error: 0
    return float(ratio.max())


@pytest.mark.parametrize("spec", ["scots_vehicle.ncs", "scots_dcdc.ncs"])
def test_the_flow_error_estimate_covers_the_error_rk4_makes(spec):
    problem = nb.load(ROOT / "specs" / spec)
    assert problem.plant.flow_error is None  # the file leaves the term to the estimate
    assert _worst_ratio(problem) <= 1.0  # measured: 0.27 (vehicle) and 0.26 (DC-DC) at a factor of 4


def test_a_flow_error_estimate_too_small_is_caught(monkeypatch):
    # the step-doubling difference alone (factor 1) is about 15/16 of RK4's error (a 4th-order
    # method): measured 1.07 times too small on the vehicle; at 0.5, 2.1 times
    monkeypatch.setattr(bound, "FLOW_ERROR_SAFETY", 0.5)
    problem = nb.load(ROOT / "specs" / "scots_vehicle.ncs")
    assert _worst_ratio(problem) > 1.0
