"""Shared problems: the paper's two plants, at grids small enough for brute force, and the shipped
coarse loops solved once per session."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import pytest
from hypothesis import settings

if TYPE_CHECKING:  # numpy and ncsbdd are imported on use: the xdist controller, which imports this
    import ncsbdd as nb  # file too, starts the workers 0.5 s sooner

# The same examples on every run (a suite's time and verdict should not depend on the draw); for
# fresh random examples: `python -m pytest --hypothesis-profile=explore`.
settings.register_profile("ci", derandomize=True, database=None)
settings.register_profile("explore", derandomize=False)
settings.load_profile("ci")


def pytest_collection_finish(session):
    """Freeze what import and collection made (modules, test functions, strategies: it lives
    all session) out of the cyclic collector's reach, and collect the young generation 14x
    less often: the collector took 3.5 s of the suite's CPU, 1.3 s after this."""
    import gc

    gc.freeze()
    gc.set_threshold(10_000, 10, 10)


def pendulum(x, u):
    import numpy as np

    return np.stack([x[:, 1], -5 * np.sin(x[:, 0]) - 4 * x[:, 1] + u[:, 0]], axis=1)


def loop_b_field(z, v):
    import numpy as np

    return np.stack([-2.5 * z[:, 0] + z[:, 1] ** 2, 2 * z[:, 0] - 6 * np.exp(z[:, 1]) + v[:, 0] + 6], axis=1)


def loop_a_problem(mu_x=0.05, mu_u=1.0, **kw) -> nb.Problem:
    import ncsbdd as nb

    plant = nb.Plant(pendulum, nb.Box([-math.pi / 3, -1], [math.pi / 3, 1], closed=False),
                     nb.Box([-5], [5]), ("x1", "x2"), ("u",))
    net = nb.Network(sampling=0.2, bandwidth=1000, compute=(0.001, 0.01), delay=(0.05, 0.12), wait_max=0.1)
    return nb.Problem(plant, net, mu_x=mu_x, mu_u=mu_u, name="loop a", **kw)


def loop_b_problem(mu_x=0.1, mu_u=2.5, **kw) -> nb.Problem:
    import ncsbdd as nb

    plant = nb.Plant(loop_b_field, nb.Box([-1, -1], [1, 1], closed=False), nb.Box([-5], [5]), ("z1", "z2"), ("v",))
    net = nb.Network(sampling=0.2, bandwidth=1000, compute=(0.001, 0.01), delay=(0.1, 0.24), wait_max=0.1)
    return nb.Problem(plant, net, mu_x=mu_x, mu_u=mu_u, name="loop b", **kw)


@pytest.fixture
def tiny_a():
    """Loop a at 0.2 x 2.5: 11 x 10 states, 5 inputs, N = 1..3."""
    return loop_a_problem(mu_x=0.2, mu_u=2.5)


@pytest.fixture
def tiny_b():
    """Loop b at 0.25 x 5: 8 x 8 states, 3 inputs, N = 2..4."""
    return loop_b_problem(mu_x=0.25, mu_u=5.0)


ROOT = Path(__file__).resolve().parent.parent


def _shipped_explicit(name: str):
    import ncsbdd as nb

    problem = nb.load(ROOT / "specs" / name)
    return problem, nb.synthesize(nb.abstract(problem, backend="explicit"))


#: xdist groups: the tests that use the shipped loops' controllers (`coarse_a`, `coarse_b`,
#: `coarse_b_bdd`) run on one worker, those that use `pendulum_safe` on one, so each is solved once;
#: the tests that draw join the first (they import matplotlib, 0.7 s, on that worker only)
LOOPS = pytest.mark.xdist_group("shipped_loops")
PENDULUM_SAFE = pytest.mark.xdist_group("pendulum_safe")


@pytest.fixture(scope="session")
def coarse_a():
    """`specs/borri2012_loop_a_coarse.ncs` and its explicit controller (its own spec), solved once
    for every test module that needs them."""
    return _shipped_explicit("borri2012_loop_a_coarse.ncs")


@pytest.fixture(scope="session")
def coarse_b():
    """`specs/borri2012_loop_b_coarse.ncs` and its explicit controller (its own spec), solved once."""
    return _shipped_explicit("borri2012_loop_b_coarse.ncs")


@pytest.fixture(scope="session")
def coarse_b_bdd(coarse_b):
    """The BDD controller of `specs/borri2012_loop_b_coarse.ncs` (its own spec), solved once:
    test_bdd_product compares it with `coarse_b`'s, test_fingerprint queries it entry by entry."""
    import ncsbdd as nb

    return nb.synthesize(nb.abstract(coarse_b[0], backend="bdd"))


@pytest.fixture(scope="session")
def pendulum_safe():
    """`specs/pendulum_safe.ncs`, its explicit model (serial, default chunks) and controller (its
    own spec), solved once: test_executor's reference, test_bdd_product's explicit side and
    test_lazy's full synthesis."""
    import ncsbdd as nb

    problem = nb.load(ROOT / "specs" / "pendulum_safe.ncs")
    model = nb.abstract(problem, backend="explicit")
    return problem, model, nb.synthesize(model)
