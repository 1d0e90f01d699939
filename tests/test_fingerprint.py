"""Saved models and controllers know their problem: a mismatch is refused, naming the field."""

import dataclasses
import json

import numpy as np
import pytest

import ncsbdd as nb
from ncsbdd.cli import main
from ncsbdd.fingerprint import FingerprintError
from ncsbdd.spec import safe
from conftest import LOOPS, loop_b_field, loop_b_problem

SPEC = safe(("z1", "z2"), [-0.5, -0.5], [0.5, 0.5])


def variants(base):
    """(field named in the refusal, a problem that differs from `base` there only)."""
    slower = dataclasses.replace(base.network, delay=(0.1, 0.3))  # N = 2..4 -> 2..5
    quicker = dataclasses.replace(base.network, delay=(0.0, 0.24))  # N = 2..4 -> 1..4
    other_plant = nb.Plant(lambda z, v: loop_b_field(z, v) * 1.01, base.plant.states, base.plant.inputs,
                           base.plant.state_names, base.plant.input_names)
    return [
        ("n_max", dataclasses.replace(base, network=slower)),
        ("n_min", dataclasses.replace(base, network=quicker)),
        ("flow_at_probes", dataclasses.replace(base, plant=other_plant)),
        ("grid_x.mu", base.with_quantization(mu_x=0.2)),
        ("tau", dataclasses.replace(base, network=dataclasses.replace(base.network, sampling=0.21))),
    ]


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    base = loop_b_problem(mu_x=0.25, mu_u=5.0)
    root = tmp_path_factory.mktemp("saved")
    model = nb.abstract(base, backend="bdd")
    model.save(root / "model")
    nb.synthesize(model, SPEC).save(root / "ctrl")
    return base, root


def test_model_loads_for_its_own_problem_and_no_other(saved):
    base, root = saved
    again = nb.SymbolicModel.load(root / "model", base)
    assert again.states == nb.abstract(base, backend="explicit").states
    for field, other in variants(base):
        with pytest.raises(FingerprintError, match=rf"{field}.* there and .* here"):
            nb.SymbolicModel.load(root / "model", other)


def test_controller_loads_for_its_own_problem_and_no_other(saved):
    base, root = saved
    ctrl = nb.Controller.load(root / "ctrl", base)
    assert ctrl.winning > 0
    for field, other in variants(base):
        with pytest.raises(FingerprintError, match=field):
            nb.Controller.load(root / "ctrl", other)
        with pytest.raises(FingerprintError, match=field):
            ctrl.check_problem(other)


def test_files_saved_before_fingerprints_are_refused_with_re_run(saved, tmp_path):
    base, root = saved
    for what, name in (("model", "model.json"), ("ctrl", "controller.json")):
        folder = tmp_path / what
        folder.mkdir()
        for f in (root / what).iterdir():
            (folder / f.name).write_bytes(f.read_bytes())
        meta = json.loads((folder / name).read_text())
        meta.pop("fingerprint")
        meta["format_version"] = 1
        (folder / name).write_text(json.dumps(meta))
    with pytest.raises(nb.NcsbddError, match="re-run"):
        nb.SymbolicModel.load(tmp_path / "model", base)
    with pytest.raises(nb.NcsbddError, match="re-run"):
        nb.Controller.load(tmp_path / "ctrl")


def test_cli_refuses_a_model_or_controller_of_another_problem(tmp_path, capsys):
    coarse, other = "specs/borri2012_loop_b_coarse.ncs", "specs/borri2012_loop_a_coarse.ncs"
    assert main(["abstract", coarse, "--backend", "explicit", "--save", str(tmp_path / "m"), "--quiet"]) == 0
    assert main(["synth", coarse, "--model", str(tmp_path / "m"), "--out", str(tmp_path / "c"), "--quiet"]) == 0
    capsys.readouterr()
    assert main(["synth", other, "--model", str(tmp_path / "m"), "--out", str(tmp_path / "c2"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "saved for another problem" in err and "Traceback" not in err
    assert main(["simulate", other, "--controller", str(tmp_path / "c"), "--runs", "2", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "saved for another problem" in err and "there and" in err


def test_bdd_controller_answers_every_query_as_the_table(saved):
    base, root = saved
    bdd = nb.Controller.load(root / "ctrl", base)
    table = nb.synthesize(nb.abstract(base, backend="explicit"), SPEC)
    assert type(bdd).__name__ == "BddController" and type(table).__name__ == "TableController"
    assert np.array_equal(bdd.key, table.key) and np.array_equal(bdd.enabled_table, table.enabled_table)
    for i in range(bdd.key.size):
        assert np.array_equal(bdd.enabled_inputs(i), table.enabled_inputs(i))
        assert bdd.choose(i) == table.choose(i)


def test_bdd_table_export_by_rows_is_the_export_by_indices(saved, monkeypatch):
    import ncsbdd.controller.concise as controller  # keys that would overflow int64 go row by row

    base, root = saved
    bdd = nb.Controller.load(root / "ctrl", base)
    by_indices = bdd.enabled_table
    monkeypatch.setattr(controller, "_INDEX_LIMIT", 0)
    assert by_indices.any() and np.array_equal(bdd.enabled_table, by_indices)


@LOOPS  # one xdist worker builds coarse_b_bdd, for test_bdd_product too
def test_bdd_controller_of_the_coarse_loop_b_matches_the_table(coarse_b, coarse_b_bdd):
    problem, table = coarse_b  # the explicit controller of the shipped file (conftest)
    bdd = coarse_b_bdd  # its BDD controller (conftest; test_bdd_product compares it too)
    assert type(bdd).__name__ == "BddController" and bdd.spec == table.spec
    assert bdd.winning > 0 and bdd.initial_winning > 0
    assert np.array_equal(bdd.key, table.key) and np.array_equal(bdd.rank, table.rank)
    # every (entry, input) pair of these two controllers: test_bdd_product (enabled_table)
    for i in np.random.default_rng(0).choice(bdd.key.size, 100, replace=False):  # the one-entry queries
        assert np.array_equal(bdd.enabled_inputs(i), table.enabled_inputs(i)) and bdd.choose(i) == table.choose(i)
