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
