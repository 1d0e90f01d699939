import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ncsbdd.cli import main

ROOT = Path(__file__).resolve().parent.parent
SPECS = sorted((ROOT / "specs").glob("*.ncs"))
MALFORMED = sorted((ROOT / "tests" / "data" / "malformed").glob("*.ncs"))


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("path", SPECS, ids=lambda p: p.name)
def test_check_every_shipped_file(capsys, path):
    code, out, err = run(capsys, "check", path, "--json")
    assert code == 0, err
    data = json.loads(out)
    for key in ("states_grid", "inputs_grid", "bits_x", "bits_u", "send_sc", "send_ca", "delta_min",
                "delta_max", "n_min", "n_max", "concise_states", "flow_error"):
        assert key in data
    assert data["concise_states"] == data["states_grid"] * data["inputs_grid"] ** 2 * (data["n_max"] - data["n_min"] + 1)


def test_check_paper_numbers(capsys):
    a = json.loads(run(capsys, "check", ROOT / "specs/borri2012_loop_a.ncs", "--json")[1])
    b = json.loads(run(capsys, "check", ROOT / "specs/borri2012_loop_b.ncs", "--json")[1])
    assert (a["states_grid"], a["inputs_grid"], a["bits_x"], a["bits_u"], a["n_min"], a["n_max"]) == \
        (104_710_000, 4_167, 27, 13, 1, 3)
    assert (b["states_grid"], b["inputs_grid"], b["bits_x"], b["bits_u"], b["n_min"], b["n_max"]) == \
        (100_000_000, 50_001, 27, 16, 2, 4)


@pytest.mark.parametrize("path", MALFORMED, ids=lambda p: p.name)
def test_malformed_files_exit_2_without_traceback(path):
    proc = subprocess.run([sys.executable, "-m", "ncsbdd.cli", "check", str(path)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    expect = path.read_text().splitlines()[0].split("expect:")[1].strip()
    assert f"{path.name}:{expect}" in proc.stderr.replace(str(path.parent) + "/", "")
    assert "^" in proc.stderr


def test_missing_file_and_model_too_large_exit_2(capsys, tmp_path):
    code, _, err = run(capsys, "check", tmp_path / "nope.ncs")
    assert code == 2 and "nope.ncs" in err
    code, _, err = run(capsys, "abstract", ROOT / "specs/borri2012_loop_a.ncs", "--quiet")
    assert code == 2 and "GiB" in err and "mu_x" in err


def test_abstract_json_keys(capsys, tmp_path):
    code, out, err = run(capsys, "abstract", ROOT / "specs/borri2012_loop_a_coarse.ncs", "--json", "--quiet",
                         "--save", tmp_path / "model")
    assert code == 0, err
    data = json.loads(out)
    for key in ("n_min", "n_max", "states", "transitions", "bdd_nodes", "flow_seconds", "abstraction_seconds", "backend"):
        assert key in data
    assert data["backend"] == "bdd" and data["bdd_nodes"] > 0
    explicit = json.loads(run(capsys, "abstract", ROOT / "specs/borri2012_loop_a_coarse.ncs", "--json",
                              "--quiet", "--backend", "explicit")[1])
    assert (explicit["states"], explicit["transitions"]) == (data["states"], data["transitions"])
    assert explicit["bdd_nodes"] is None
    # the saved model is not overwritten without --force
    code, _, err = run(capsys, "abstract", ROOT / "specs/borri2012_loop_a_coarse.ncs", "--quiet",
                       "--save", tmp_path / "model")
    assert code == 2 and "--force" in err


@pytest.mark.slow
def test_synth_json_and_winning_npz(capsys, tmp_path):
    spec = ROOT / "specs/borri2012_loop_a_coarse.ncs"
    code, out, err = run(capsys, "synth", spec, "--json", "--quiet", "--out", tmp_path / "c",
                         "--winning-out", tmp_path / "w.npz")
    assert code == 0, err
    data = json.loads(out)
    for key in ("n_min", "n_max", "states", "transitions", "winning", "initial_winning",
                "abstraction_seconds", "synthesis_seconds", "controller_bdd_nodes", "backend"):
        assert key in data
    assert data["initial_winning"] > 0
    w = np.load(tmp_path / "w.npz")
    assert w["x"].shape == (data["winning"], 2) and w["initial"].shape == (data["initial_winning"], 2)
    assert set(w["n"]) <= {1, 2, 3}
    assert all(s.startswith("q") for s in w["spec"])
    code, _, err = run(capsys, "synth", spec, "--quiet", "--out", tmp_path / "c")
    assert code == 2 and "--force" in err


def test_check_certify_json_keys(capsys):
    code, out, err = run(capsys, "check", ROOT / "specs/borri2012_loop_b.ncs", "--certify", "--epsilon", "0.2", "--json")
    assert code == 0, err
    data = json.loads(out)
    for key in ("lambda_sound", "lambda_sampled", "metric", "gamma", "mu_x_bound", "mu_x_ok", "epsilon_min",
                "certified", "theta"):
        assert key in data
    assert data["certified"] and data["mu_x_ok"] and data["lambda_sound"] >= 0.2
    code, out, err = run(capsys, "check", ROOT / "specs/borri2012_loop_a.ncs", "--certify", "--metric", "identity", "--json")
    data = json.loads(out)
    assert code == 0 and not data["certified"] and "fails" in data["failure"]


def test_synth_on_an_uncertified_plant_says_so(capsys, tmp_path):
    text = (ROOT / "specs/pendulum_safe.ncs").read_text().replace("-5*sin(x1)", "+5*sin(x1)")
    (tmp_path / "upright.ncs").write_text(text)
    code, out, err = run(capsys, "synth", tmp_path / "upright.ncs", "--json", "--quiet", "--out", tmp_path / "c",
                         "--backend", "explicit")
    assert code == 0, err
    data = json.loads(out)
    assert data["certified"] is False and data["guarantee"] is None
    assert "no real-plant guarantee" in err


def test_simulate_cli_json_and_plot(capsys, tmp_path):
    spec = ROOT / "specs/borri2012_loop_b_coarse.ncs"
    assert run(capsys, "synth", spec, "--quiet", "--out", tmp_path / "c", "--backend", "explicit")[0] == 0
    code, out, err = run(capsys, "simulate", spec, "--controller", tmp_path / "c", "--runs", "50", "--json",
                         "--quiet", "--plot", tmp_path / "b.png")
    assert code == 0, err
    data = json.loads(out)
    for key in ("runs", "violations", "max_deviation", "guarantee", "n_realized_min", "n_realized_max"):
        assert key in data
    assert data["runs"] == 50 and (tmp_path / "b.png").stat().st_size > 10_000
    code, out, err = run(capsys, "simulate-shared", ROOT / "specs/borri2012_loop_b_coarse.ncs", spec,
                         "--controllers", tmp_path / "c", tmp_path / "c", "--runs", "20", "--json", "--quiet")
    assert code == 0, err
    assert json.loads(out)["runs"] == 20
