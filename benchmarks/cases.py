"""The benchmark cases, each run in a fresh process by `benchmarks.__main__`."""

from __future__ import annotations

import json
import resource
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"


def isolated(fn, *args):
    """`fn(*args)` in a fresh process, so that its peak memory (CUDD's included) is its own."""
    with ProcessPoolExecutor(max_workers=1, mp_context=get_context("spawn")) as pool:
        return pool.submit(fn, *args).result()


def save_results(name: str, data) -> Path:
    """Write `benchmarks/results/NAME.json`."""
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / f"{name}.json"
    path.write_text(json.dumps(data, indent=1))
    return path


def rss_mib() -> float:
    """This process's peak RSS so far, MiB."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def best_of(fn, repeat: int) -> tuple[float, object]:
    """The least wall seconds of `repeat` calls of `fn`, and the last call's result."""
    best, out = float("inf"), None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


#: grids up to this many (cell, a, b) blocks also compose the relation whole and build it row
#: by row (the construction before the factors), asserted equal
ROWS_CHECK_BLOCKS = 1 << 22
#: rounds of the flow pass against the BDD model in `abstraction_case`
ROUNDS = 3


def abstraction_case(spec: str, mu_x: float, mu_u: float) -> dict:
    """Bare flow pass (baseline), the whole array abstraction, and the BDD model per variable
    order: its factors and states (`bdd_*_seconds`, the model the solver uses); in the
    interleaved order, on grids of at most `ROWS_CHECK_BLOCKS` blocks, also the relation
    composed whole from them (`bdd_relation_seconds`), asserted equal to the row by row
    construction. ``dd`` is imported before the clock, as numpy is for the flow pass; the flow
    pass and the interleaved model alternate `ROUNDS` times, the least of each kept."""
    import ncsbdd as nb
    from ncsbdd.abstraction import flow_table
    from ncsbdd.bdd import Manager

    Manager()  # import dd (and networkx through it) outside the timings
    problem = nb.load(ROOT / spec).with_quantization(mu_x=mu_x, mu_u=mu_u)
    base_rss = rss_mib()
    arrays = nb.compute_arrays(problem)
    arrays_rss = rss_mib()
    # the flow pass and the BDD model (interleaved order) alternated, ROUNDS times: the least of each
    flow = build = float("inf")
    for _ in range(ROUNDS):
        t0 = time.perf_counter()
        flow_table(problem)
        flow = min(flow, time.perf_counter() - t0)
        t0 = time.perf_counter()
        nb.ConciseModel(problem, arrays, "bdd", order="interleaved")
        build = min(build, time.perf_counter() - t0)
    out = {"spec": spec, "mu_x": mu_x, "mu_u": mu_u, "grid": list(problem.grid_x.shape),
           "inputs": problem.grid_u.size, "flow_seconds": flow, "arrays_seconds": arrays.seconds,
           "arrays_over_flow": arrays.seconds / flow, "arrays_peak_mib": arrays_rss - base_rss, "rounds": ROUNDS}
    for order in ("interleaved", "blocked"):
        t0 = time.perf_counter()
        model = nb.ConciseModel(problem, arrays, "bdd", order=order)
        out[f"bdd_{order}_seconds"] = min(time.perf_counter() - t0, build if order == "interleaved" else float("inf"))
        out[f"bdd_{order}_nodes"] = model.bdd_nodes
        small = arrays.n_x * arrays.n_u ** 2 <= ROWS_CHECK_BLOCKS
        if order == "interleaved" and small:  # the relation whole, composed from the factors
            t0 = time.perf_counter()
            relation = model.relation
            out["bdd_relation_seconds"] = time.perf_counter() - t0
            out["bdd_relation_nodes"] = model.manager.node_count(relation)
            assert relation == model.rows_to_bdd(model.holds, "successor")
            assert model.valid == model.rows_to_bdd(model.holds, "state")
        out["states"], out["transitions"] = model.states, model.transitions
        out[f"bdd_{order}_count_seconds"] = model.count_seconds
    out["bdd_build_over_flow"] = out["bdd_interleaved_seconds"] / flow
    if "bdd_relation_seconds" in out:
        out["bdd_relation_over_flow"] = out["bdd_relation_seconds"] / flow
    out["peak_mib"] = rss_mib() - base_rss
    out["load_average"] = open("/proc/loadavg").read().split()[:3]
    return out


def synthesis_case(spec: str, mu_x: float, mu_u: float, backend: str, name: str | None = None) -> dict:
    """Abstraction plus synthesis of the file's spec (or the one named) on one backend (``dd``
    imported before the clock on both, as numpy and scipy are)."""
    import ncsbdd as nb
    from ncsbdd.bdd import Manager

    Manager()

    problem = nb.load(ROOT / spec).with_quantization(mu_x=mu_x, mu_u=mu_u)
    base_rss = rss_mib()
    model = nb.abstract(problem, backend=backend)
    t0 = time.perf_counter()
    ctrl = nb.synthesize(model, name)
    return {"spec": spec, "spec_name": ctrl.spec_name, "game": ctrl.kind, "mu_x": mu_x, "mu_u": mu_u, "backend": backend,
            "grid": list(problem.grid_x.shape), "inputs": problem.grid_u.size,
            "abstraction_seconds": model.abstraction_seconds,
            "synthesis_seconds": time.perf_counter() - t0, "winning": ctrl.winning,
            "initial_winning": ctrl.initial_winning, "iterations": ctrl.info["iterations"],
            "controller_bdd_nodes": ctrl.bdd_nodes, "peak_mib": rss_mib() - base_rss}




def controller_build(spec: str, mu_x: float, mu_u: float, backend: str, directory: str) -> str:
    """Synthesize the file's spec on one backend and save the controller to `directory`."""
    import ncsbdd as nb

    problem = nb.load(ROOT / spec).with_quantization(mu_x=mu_x, mu_u=mu_u)
    nb.synthesize(nb.abstract(problem, backend=backend)).save(directory)
    return directory


def controller_use(spec: str, mu_x: float, mu_u: float, directory: str) -> dict:
    """Load a saved controller and answer `enabled_inputs` for 200 entries: peak memory net of
    the process after `import ncsbdd` and loading the problem; a BDD controller then exports its
    table (`enabled_table`), measured again."""
    import ncsbdd as nb
    import numpy as np
    from ncsbdd.controller import Controller

    problem = nb.load(ROOT / spec).with_quantization(mu_x=mu_x, mu_u=mu_u)
    base_rss = rss_mib()
    ctrl = Controller.load(directory, problem)
    entries = np.random.default_rng(0).permutation(ctrl.key.size)[:200]
    t0 = time.perf_counter()
    answers = [ctrl.enabled_inputs(int(i)).tolist() for i in entries]
    query = (time.perf_counter() - t0) / entries.size
    out = {"spec": spec, "mu_x": mu_x, "mu_u": mu_u, "representation": type(ctrl).__name__,
           "entries": int(ctrl.key.size), "inputs": problem.grid_u.size, "peak_mib": rss_mib() - base_rss,
           "seconds_per_query": query, "answers": answers, "bdd_nodes": ctrl.bdd_nodes}
    if type(ctrl).__name__ == "BddController":
        out["table_bytes"] = int(ctrl.enabled_table.nbytes)
        out["peak_after_export_mib"] = rss_mib() - base_rss
    return out
