"""The `ncsbdd` command, run in-process through `ncsbdd.cli.main` (one test runs `ncsbdd.cli` as `python -m` does)."""

import json
import runpy
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from ncsbdd.cli import main
from conftest import LOOPS

ROOT = Path(__file__).resolve().parent.parent
SPECS = sorted((ROOT / "specs").glob("*.ncs"))
MALFORMED = sorted((ROOT / "tests" / "data" / "malformed").glob("*.ncs"))


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


# (|[X]|, |[U]|, N_min, N_max, concise_states) counted by hand from each shipped file, with the
# grid [A]_mu = {k mu in A} (DESIGN.md Sec. 1) and the timing of Sec. 2.
#
# Coarse pendulum (borri2012_loop_a_coarse, pendulum_safe, pendulum_reach: same plant, network,
# quantize): x1 in [-pi/3, pi/3) at 0.05: pi/3 / 0.05 = 20.94, k = -20..20, 41 points; x2 in
# [-1, 1) at 0.05: k = -20..19 (1 excluded), 40 points; |[X]| = 1,640. u in [-5, 5] at 1: 11.
# bits 11 (2^11 = 2048 >= 1640) and 4; send 0.011 + 0.004 s at 1000 bit/s.
# Delta_min = 0.011 + 0.001 + 0.004 + 2*0.05 = 0.116 s, /0.2 = 0.58: N_min = 1.
# Delta_max = 0.011 + 0.01 + 0.004 + 2*0.1 + 2*0.12 = 0.465 s, /0.2 = 2.325: N_max = 3.
# Concise: 1,640 * 11^2 * 3 = 595,320.
#
# Coarse loop b: z1, z2 in [-1, 1) at 0.05: 40 x 40 = 1,600; v in [-5, 5] at 0.5: k = -10..10, 21.
# bits 11 and 5 (2^5 = 32 >= 21); send 0.011 + 0.005 s.
# Delta_min = 0.011 + 0.001 + 0.005 + 2*0.1 = 0.217 s, /0.2 = 1.085: N_min = 2.
# Delta_max = 0.011 + 0.01 + 0.005 + 2*0.1 + 2*0.24 = 0.706 s, /0.2 = 3.53: N_max = 4.
# Concise: 1,600 * 21^2 * 3 = 2,116,800.
#
# Paper's loop a: x1 at 2e-4: pi/3 / 2e-4 = 5235.99, k = -5235..5235, 10,471; x2: k = -5000..4999,
# 10,000; |[X]| = 104,710,000. u at 0.0024: 5 / 0.0024 = 2083.3, k = -2083..2083, 4,167.
# bits 27 (2^27 = 134,217,728) and 13 (2^13 = 8192); send 0.027 + 0.013 s.
# Delta_min = 0.027 + 0.001 + 0.013 + 0.1 = 0.141 s: N_min = 1; Delta_max = 0.027 + 0.01 + 0.013
# + 0.2 + 0.24 = 0.49 s, /0.2 = 2.45: N_max = 3 (the paper's Sec. 7: N = 1..3).
#
# Paper's loop b: z1, z2 at 2e-4: 10,000 each, 10^8; v at 2e-4: k = -25000..25000, 50,001.
# bits 27 and 16 (2^16 = 65,536); send 0.027 + 0.016 s.
# Delta_min = 0.027 + 0.001 + 0.016 + 0.2 = 0.244 s, /0.2 = 1.22: N_min = 2; Delta_max = 0.027
# + 0.01 + 0.016 + 0.2 + 0.48 = 0.733 s, /0.2 = 3.665: N_max = 4 (the paper's N = 2..4).
_COARSE_PENDULUM = (1_640, 11, 1, 3, 595_320)
BY_HAND = {
    "borri2012_loop_a_coarse.ncs": _COARSE_PENDULUM,
    "pendulum_safe.ncs": _COARSE_PENDULUM,
    "pendulum_reach.ncs": _COARSE_PENDULUM,
    "borri2012_loop_b_coarse.ncs": (1_600, 21, 2, 4, 2_116_800),
    "borri2012_loop_a.ncs": (104_710_000, 4_167, 1, 3, 104_710_000 * 4_167 ** 2 * 3),
    "borri2012_loop_b.ncs": (100_000_000, 50_001, 2, 4, 100_000_000 * 50_001 ** 2 * 3),
}


def test_hand_counts_are_of_shipped_files():
    assert set(BY_HAND) <= {p.name for p in SPECS}


@pytest.mark.parametrize("path", SPECS, ids=lambda p: p.name)
def test_check_every_shipped_file(capsys, path):
    code, out, err = run(capsys, "check", path, "--json")
    assert code == 0, err
    data = json.loads(out)
    for key in ("states_grid", "inputs_grid", "bits_x", "bits_u", "send_sc", "send_ca", "delta_min",
                "delta_max", "n_min", "n_max", "concise_states", "flow_error"):
        assert key in data
    if path.name in BY_HAND:
        assert (data["states_grid"], data["inputs_grid"], data["n_min"], data["n_max"],
                data["concise_states"]) == BY_HAND[path.name]


def test_check_paper_numbers(capsys):
    a = json.loads(run(capsys, "check", ROOT / "specs/borri2012_loop_a.ncs", "--json")[1])
    b = json.loads(run(capsys, "check", ROOT / "specs/borri2012_loop_b.ncs", "--json")[1])
    assert (a["states_grid"], a["inputs_grid"], a["bits_x"], a["bits_u"], a["n_min"], a["n_max"]) == \
        (104_710_000, 4_167, 27, 13, 1, 3)
    assert (b["states_grid"], b["inputs_grid"], b["bits_x"], b["bits_u"], b["n_min"], b["n_max"]) == \
        (100_000_000, 50_001, 27, 16, 2, 4)


def _location(path: Path) -> str:
    """`LINE:COL` from the malformed file's first line, `# expect: LINE:COL`."""
    return path.read_text().splitlines()[0].split("expect:")[1].strip()


def _assert_reported(err: str, path: Path) -> None:
    """`err` names `path` at its expected line and column and puts the caret under that column."""
    assert "Traceback" not in err
    location = _location(path)
    assert f"{path}:{location}: " in err
    lines = err.splitlines()
    carets = [i for i, line in enumerate(lines) if line.strip() == "^"]
    assert carets, err
    column = int(location.split(":")[1])
    # the error shows the line indented by 4, then the caret under column `column`
    assert lines[carets[0]].index("^") == 4 + column - 1, err


@pytest.mark.parametrize("path", MALFORMED, ids=lambda p: p.name)
def test_malformed_files_exit_2_without_traceback(capsys, path):
    code, out, err = run(capsys, "check", path)
    assert code == 2 and out == ""
    assert err.startswith("ncsbdd check: error: ")
    _assert_reported(err, path)


def test_the_installed_command_on_a_malformed_file(capsys, monkeypatch):
    """`python -m ncsbdd.cli` (the module run as __main__, with sys.argv, as the interpreter runs
    it, without starting one) exits 2, located, with a caret, no traceback."""
    path = MALFORMED[0]
    monkeypatch.setattr(sys, "argv", ["ncsbdd", "check", str(path)])
    with warnings.catch_warnings():  # ncsbdd.cli is imported already: runpy says so
        warnings.simplefilter("ignore", RuntimeWarning)
        with pytest.raises(SystemExit) as exit_:
            runpy.run_module("ncsbdd.cli", run_name="__main__", alter_sys=True)
    out, err = capsys.readouterr()
    assert exit_.value.code == 2, err
    assert out == ""
    _assert_reported(err, path)


def test_usage_errors_exit_2_through_argparse(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["check"])
    assert exit_.value.code == 2
    assert "the following arguments are required: file" in capsys.readouterr().err


def test_missing_file_and_model_too_large_exit_2(capsys, tmp_path):
    code, _, err = run(capsys, "check", tmp_path / "nope.ncs")
    assert code == 2 and "nope.ncs" in err
    code, _, err = run(capsys, "abstract", ROOT / "specs/borri2012_loop_a.ncs", "--quiet")
    assert code == 2 and "GiB" in err and "mu_x" in err


def coarser_loop_a(tmp_path: Path) -> Path:
    """The shipped loop a at mu_x = 0.1, mu_u = 2.5, theta_s = 0.25 (21 x 20 states, 5 inputs:
    the file's own grid takes seconds to save and count on the BDD backend, about 10 s to solve;
    the BDD controller of a shipped file is test_fingerprint's and test_bdd_product's)."""
    text = (ROOT / "specs/borri2012_loop_a_coarse.ncs").read_text()
    for old, new in (("state = 0.05", "state = 0.1"), ("input = 1 ", "input = 2.5 "),
                     ("spec_precision = 0.15", "spec_precision = 0.25")):
        assert old in text
        text = text.replace(old, new)
    spec = tmp_path / "loop_a.ncs"
    spec.write_text(text)
    return spec


def test_abstract_json_keys(capsys, tmp_path):
    spec = coarser_loop_a(tmp_path)
    code, out, err = run(capsys, "abstract", spec, "--json", "--quiet", "--save", tmp_path / "model")
    assert code == 0, err
    data = json.loads(out)
    for key in ("n_min", "n_max", "states", "transitions", "bdd_nodes", "flow_seconds", "abstraction_seconds", "backend"):
        assert key in data
    assert data["backend"] == "bdd" and data["bdd_nodes"] > 0
    assert (data["n_min"], data["n_max"]) == (1, 3) and data["transitions"] > data["states"] > 0
    explicit = json.loads(run(capsys, "abstract", spec, "--json", "--quiet", "--backend", "explicit")[1])
    assert (explicit["states"], explicit["transitions"]) == (data["states"], data["transitions"])
    assert explicit["bdd_nodes"] is None
    # the saved model is not overwritten without --force
    code, _, err = run(capsys, "abstract", spec, "--quiet", "--save", tmp_path / "model")
    assert code == 2 and "--force" in err


@pytest.mark.slow
def test_synth_json_and_winning_npz(capsys, tmp_path):
    spec = coarser_loop_a(tmp_path)  # the BDD backend, as synth's default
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


@LOOPS
def test_simulate_cli_json_and_plot(capsys, tmp_path, coarse_b):
    spec = ROOT / "specs/borri2012_loop_b_coarse.ncs"
    coarse_b[1].save(tmp_path / "c")  # what `synth` writes (synth itself is tested above)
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
