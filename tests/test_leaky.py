"""A vector field that leaves its domain during integration (issue 9): the leaky tank.

`der h = -0.8*sqrt(h) + q`. Under `q = 0` the exact level obeys `sqrt(h(t)) = sqrt(h0) - 0.4 t`
and empties at `t = 2.5 sqrt(h0)`, before `tau = 0.2` when `h0 < 0.0064`; RK4 (steps of 0.02)
then steps below 0 and `sqrt` gives nan. From `h0 = 0` the field is 0 and the level stays. For
`q >= 0.25` the field is positive below `h = (q/0.8)^2 >= 0.0977` and the level never falls
below that equilibrium, so no other pair leaves the domain of `sqrt`. On the grid `mu_x =
0.002` (h = 0, 0.002, ..., 2: 1,001 points) and 5 inputs: the pairs `h0 in {0.002, 0.004,
0.006}` with `q = 0`, 3 of 5,005.
"""

import warnings

import numpy as np
import pytest

import ncsbdd as nb
import ncsbdd.abstraction as abstraction
from ncsbdd.cli import main

TANK = """\
# a leaky tank: the level h drains through an orifice, the inflow q fills it
plant tank {
    state h in [0, 2]
    input q in [0, 1]
    der h = -0.8*sqrt(h) + q
}

network {
    sampling     = 0.2
    bandwidth    = 1000
    compute      = [0.001, 0.01]
    delay        = [0.05, 0.12]
    wait_max     = 0.1
    dropouts_max = 0
}

quantize {
    state = 0.002
    input = 0.25
}

safe level over h { [0.5, 1.5] }

synthesize {
    spec = level
    initial_input = 0.5
}
"""
MESSAGE = "the vector field is not finite along the flow from 3 of 5,005 grid point x input pairs"


@pytest.fixture
def tank(tmp_path):
    path = tmp_path / "tank.ncs"
    path.write_text(TANK)
    return path


def leaving(problem):
    """Flat pair indices the module docstring derives: q = 0 and 0 < h0 < 0.0064."""
    h = problem.grid_x.points(problem.grid_x.all_k())[:, 0]
    q0 = int(problem.grid_u.locate(np.array([[0.0]]))[0])
    return np.flatnonzero((h > 0) & (h < 0.0064)) * problem.grid_u.size + q0


@pytest.mark.parametrize("options", [{}, {"workers": 2}], ids=["serial", "processes"])
def test_flow_warning_once_with_count_and_example(tank, monkeypatch, options):
    problem = nb.load(tank)
    monkeypatch.setattr(abstraction, "CHUNK_PAIRS", 1000)  # 6 chunks: still one warning
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        warnings.simplefilter("error", RuntimeWarning)
        model = nb.abstract(problem, backend="explicit", **options)
    flow = [w.message for w in caught if issubclass(w.category, nb.FlowWarning)]
    assert len(flow) == 1 and len(caught) == 1
    w = flow[0]
    assert (w.pairs, w.total) == (3, 5005) and len(leaving(problem)) == 3
    assert w.x.tolist() == [0.002] and w.u.tolist() == [0.0]
    assert str(w).startswith(MESSAGE) and "(e.g. from h = 0.002 under q = 0)" in str(w)
    assert "not admissible" in str(w)
    step = model.arrays.step.ravel()
    assert (step[leaving(problem)] == -1).all()  # leaves X, never a garbage grid index


def test_synth_prints_the_warning_once_and_no_numpy_warning(tank, tmp_path, capsys):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        warnings.simplefilter("error", RuntimeWarning)
        code = main(["synth", str(tank), "--backend", "explicit", "--quiet", "--out", str(tmp_path / "ctrl")])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert not [w for w in caught if issubclass(w.category, (RuntimeWarning, nb.FlowWarning))]
    assert err.count("warning: ") == 1 and err.count(MESSAGE) == 1
    assert "RuntimeWarning" not in err and "invalid value" not in err
    ctrl = nb.Controller.load(tmp_path / "ctrl")
    assert ctrl.winning > 0 and ctrl.initial_winning > 0


def test_abstract_prints_it_too(tank, capsys):
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        assert main(["abstract", str(tank), "--backend", "explicit", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert err.count(MESSAGE) == 1 and "RuntimeWarning" not in err
