"""The executors (ncsbdd/executor.py): serial, process-parallel and Dask abstractions agree bit for bit."""

import importlib.util
import json
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import ncsbdd as nb
import ncsbdd.abstraction as abstraction
import ncsbdd.executor as executor
from ncsbdd.abstraction import flow_chunks, flow_table
from ncsbdd.cli import main
from conftest import PENDULUM_SAFE

pytestmark = PENDULUM_SAFE  # one xdist worker solves it (conftest), for test_bdd_product too

ROOT = Path(__file__).resolve().parent.parent
SAFE = ROOT / "specs" / "pendulum_safe.ncs"  # 41 x 40 grid points, 11 inputs: 18,040 pairs
#: pairs per chunk in these tests: 1,991 (181 whole rows of 11 inputs), so 10 chunks, the last of 121
SMALL_CHUNK = 2000

# found, not imported (a second each worker otherwise): in the dev extra, so CI runs the Dask tests
HAVE_DASK = importlib.util.find_spec("distributed") is not None
needs_dask = pytest.mark.skipif(not HAVE_DASK, reason="pip install -e '.[dask]'")


def same_arrays(a, b):
    """Every table of the model, dtypes included: the explicit solver reads the problem and
    these only, so equal arrays give the same controller (synthesized from a parallel model by
    `test_cli_workers_give_the_serial_controller`)."""
    for name in ("step", "step2"):
        x, y = getattr(a, name), getattr(b, name)
        assert np.array_equal(x, y) and x.dtype == y.dtype, name
    assert len(a.prefix) == len(b.prefix)
    assert all(np.array_equal(p, q) and p.dtype == q.dtype for p, q in zip(a.prefix, b.prefix))
    assert (a.holds, a.grid_x, a.grid_u) == (b.holds, b.grid_x, b.grid_u)
    assert a.counts() == b.counts()


def same_controller(c1, c2):
    assert np.array_equal(c1.key, c2.key)
    assert np.array_equal(c1.enabled_table, c2.enabled_table)
    assert np.array_equal(c1.rank, c2.rank)
    assert (c1.winning, c1.initial_winning) == (c2.winning, c2.initial_winning)


@pytest.fixture(scope="module")
def problem(pendulum_safe):
    return pendulum_safe[0]  # nb.load(SAFE), once per session (conftest)


@pytest.fixture(scope="module")
def serial(pendulum_safe):
    """The reference: serial, with the default chunks (one chunk for this grid); built once per
    session in conftest (test_bdd_product compares it with the BDD backend's)."""
    problem, model, ctrl = pendulum_safe
    assert len(flow_chunks(problem)) == 1
    return model, ctrl


def test_small_chunks_are_whole_rows(problem):
    chunks = flow_chunks(problem, SMALL_CHUNK)
    assert len(chunks) == 10 and chunks[0] == (0, 1991) and chunks[-1] == (17919, 18040)
    assert all(a % 11 == 0 and stop == b for (a, stop), (b, _) in zip(chunks, chunks[1:]))


@pytest.mark.parametrize("options", [{"workers": 2}, pytest.param({"dask_local": 2}, marks=needs_dask)],
                         ids=["processes", "dask-local"])
def test_parallel_models_identical_to_serial(problem, serial, monkeypatch, options):
    monkeypatch.setattr(abstraction, "CHUNK_PAIRS", SMALL_CHUNK)  # 10 chunks to share out
    model = nb.abstract(problem, backend="explicit", **options)
    ref_model = serial[0]
    same_arrays(model.arrays, ref_model.arrays)
    assert (model.states, model.transitions) == (ref_model.states, ref_model.transitions)


@needs_dask
def test_dask_threads_and_serial_with_the_same_chunks(problem, serial):
    with nb.Executor.dask(local=2, processes=False) as ex:
        assert (ex.kind, ex.workers) == ("dask", 2)
        table = flow_table(problem, executor=ex, chunk_pairs=SMALL_CHUNK)
    assert np.array_equal(table, flow_table(problem, chunk_pairs=SMALL_CHUNK))
    assert np.array_equal(table, serial[0].arrays.step)


@needs_dask
def test_scheduler_address_gives_the_serial_model(problem, serial, monkeypatch):
    import distributed

    monkeypatch.setattr(abstraction, "CHUNK_PAIRS", SMALL_CHUNK)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=":0") as cluster:
        model = nb.abstract(problem, backend="explicit", scheduler=cluster.scheduler_address)
    same_arrays(model.arrays, serial[0].arrays)


def test_map_keeps_chunk_order_and_takes_closures():
    offset = 10  # a closure: sent to forked workers without pickling
    chunks = list(range(23))
    for ex in (nb.Executor.serial(), nb.Executor.processes(2)):
        seen = []
        with ex:
            assert ex.map(lambda c: c * c + offset, chunks, done=seen.append) == [c * c + offset for c in chunks]
        assert sorted(seen) == chunks


def test_an_error_in_a_worker_comes_back_as_it_was():
    def fail(c):
        if c == 3:
            raise ValueError("chunk 3 is bad")
        return c

    with pytest.raises(ValueError, match="chunk 3 is bad"):
        nb.Executor.processes(2).map(fail, range(6))


@pytest.mark.parametrize("value", [0, -1, 1.5, True, "2"])
def test_workers_must_be_a_positive_integer(problem, value):
    with pytest.raises(nb.ParameterError, match="workers: must be a positive integer"):
        nb.abstract(problem, workers=value)
    with pytest.raises(nb.ParameterError, match="dask_local: must be a positive integer"):
        nb.compute_arrays(problem, dask_local=value)


def test_one_executor_option_at_most(problem):
    with pytest.raises(nb.ParameterError, match="give one of workers, scheduler and dask_local"):
        nb.compute_arrays(problem, workers=2, scheduler="tcp://127.0.0.1:8786")


def _closed_port() -> int:
    with socket.socket() as s:  # a port that was free a moment ago, nobody listening
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@needs_dask
def test_unreachable_scheduler_names_its_address():
    address = f"tcp://127.0.0.1:{_closed_port()}"
    with pytest.raises(nb.ExecutorError, match=f"cannot reach the Dask scheduler at {address} within 0.2 s"):
        nb.Executor.dask(address, timeout=0.2)


@needs_dask
def test_cli_unreachable_scheduler_exits_2(capsys, monkeypatch):
    monkeypatch.setattr(executor, "DASK_TIMEOUT_S", 0.2)
    address = f"tcp://127.0.0.1:{_closed_port()}"
    assert main(["abstract", str(SAFE), "--quiet", "--scheduler", address]) == 2
    assert f"cannot reach the Dask scheduler at {address}" in capsys.readouterr().err


def test_dask_not_installed(problem, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed now fails
    with pytest.raises(nb.ExecutorError, match=r"pip install 'ncsbdd\[dask\]'"):
        nb.abstract(problem, dask_local=2)


def test_import_ncsbdd_does_not_import_dask():
    # nor networkx (an automaton block's check) nor scipy (certify, simulate): on use only
    code = ("import sys, ncsbdd; print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('dask', 'distributed', 'networkx', 'scipy')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_cli_workers_give_the_serial_controller(capsys, tmp_path, serial):
    code = main(["synth", str(SAFE), "--backend", "explicit", "--quiet", "--json", "--out",
                 str(tmp_path / "workers"), "--workers", "2"])
    out, err = capsys.readouterr()
    assert code == 0, err
    got = json.loads(out)
    model, ctrl = serial  # the library's serial model and controller of the same file
    assert (got["states"], got["transitions"], got["winning"], got["initial_winning"]) == \
        (model.states, model.transitions, ctrl.winning, ctrl.initial_winning)
    same_controller(nb.Controller.load(tmp_path / "workers"), ctrl)


@pytest.mark.parametrize("argv", [["--workers", "0"], ["--dask-local", "-1"]])
def test_cli_refuses_a_count_below_one(capsys, argv):
    assert main(["abstract", str(SAFE), "--quiet", *argv]) == 2
    assert "must be a positive integer" in capsys.readouterr().err
