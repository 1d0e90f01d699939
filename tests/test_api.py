"""The public API: everything in `__all__` exists and documents itself (numpydoc sections)."""

import inspect

import pytest

import ncsbdd as nb


@pytest.mark.parametrize("name", nb.__all__)
def test_public_names_have_docstrings(name):
    obj = getattr(nb, name)
    if inspect.isfunction(obj) or inspect.isclass(obj):
        assert inspect.getdoc(obj), f"{name} has no docstring"


@pytest.mark.parametrize("name", [n for n in nb.__all__ if inspect.isfunction(getattr(nb, n))])
def test_public_functions_with_parameters_document_them(name):
    fn = getattr(nb, name)
    params = [p for p in inspect.signature(fn).parameters if p not in ("self", "cls")]
    if params:
        assert "Parameters" in inspect.getdoc(fn), f"{name}: no numpydoc Parameters section"


def test_the_design_api_shape_runs():
    # DESIGN.md Sec. 9, at a grid that solves in a second
    import math
    import numpy as np
    f = lambda x, u: np.stack([x[:, 1], -5 * np.sin(x[:, 0]) - 4 * x[:, 1] + u[:, 0]], axis=1)
    plant = nb.Plant(f, states=nb.Box([-math.pi / 3, -1], [math.pi / 3, 1], closed=False),
                     inputs=nb.Box([-5], [5]), state_names=("x1", "x2"), input_names=("u",))
    net = nb.Network(sampling=0.2, bandwidth=1000, compute=(0.001, 0.01), delay=(0.05, 0.12), wait_max=0.1)
    problem = nb.Problem(plant, net, mu_x=0.1, mu_u=2.5)
    spec = nb.trajectory("x1", [0.5, 0.4, 0.3])
    model = nb.abstract(problem, backend="bdd")
    ctrl = nb.synthesize(model, spec, spec_precision=0.15)
    report = nb.simulate(problem, ctrl, runs=20, seed=0)
    assert ctrl.initial_winning > 0 and report.summary()["runs"] == 20
