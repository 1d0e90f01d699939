"""The entry points: `simulate` (one loop) and `simulate_shared` (several loops on one medium).

`simulate` runs one loop of paper Sec. 3 many times, `simulate_shared` runs several loops on
one medium and one controller CPU (Sec. 7). Each run draws its network (and its random
initial state) from its own `numpy.random.Generator`, child `r` of `SeedSequence(seed)`, so run
`r` sees the same network whatever the number of runs, the chunking or the number of
processes.

Monte Carlo: runs are simulated in chunks (up to 250 runs stacked in one `solve_ivp` system,
`closed_loop._simulate_chunk`); `workers > 1` spreads the chunks over a `fork` process pool
(`PARALLEL_MIN_RUNS` says why one process is the default). The guarantee `theta` comes from
`stability.certify` unless a certificate is given (`report` says what it means).
"""

from __future__ import annotations

import math
import multiprocessing
import os
import time
import warnings
from typing import Sequence

import numpy as np

from ..controller import Controller
from ..errors import ParameterError
from ..executor import Executor
from ..network import Network
from ..problem import Problem
from ..progress import progress
from ..stability import problem_certificate
from .closed_loop import _Loop, _simulate_chunk
from .network import Draws, shared_timelines
from .report import RunResult, SharedReport, SimulationReport, SimulationWarning

__all__ = ["simulate_concise", "simulate_shared", "PARALLEL_MIN_RUNS"]

def _prepare(loops: Sequence[_Loop], run_ids: Sequence[int], seed: int, x0s, jitter: bool,
             bandwidth: float | None):
    """Per run: initial states and network timelines of every loop, from the run's generator."""
    per_loop = [([], [], []) for _ in loops]  # x0, index, timeline
    for r in run_ids:
        # child r of SeedSequence(seed), whatever the chunking
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(r,)))
        starts = [lp.initial_state(x0s[i], rng, jitter) for i, lp in enumerate(loops)]
        if bandwidth is None:
            tls = [lp.link.timeline(rng) for lp in loops]
        else:
            tls = shared_timelines([lp.link for lp in loops], rng, bandwidth)
        for i in range(len(loops)):
            per_loop[i][0].append(starts[i][0])
            per_loop[i][1].append(starts[i][1])
            per_loop[i][2].append(tls[i])
    return per_loop


def _auto_workers(runs: int) -> int:
    """One process unless the runs are many (see `PARALLEL_MIN_RUNS`) and cores are free."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    if runs < PARALLEL_MIN_RUNS or cores < 2 or "fork" not in multiprocessing.get_all_start_methods():
        return 1
    return min(cores, 8)


#: `workers=None` uses a process pool from this many runs on. Measured on the 2-core machine
#: (specs/borri2012_loop_*_coarse.ncs, 1000 runs): loop a 0.6 s in one process, 1.0 s with a
#: pool of 2; loops a and b on one medium 1.6 s against 2.2 s (3000 runs: 1.4 s against 2.3 s).
#: The runs are batched (one `solve_ivp` per interval for a whole chunk), so a pool does not
#: pay at these sizes; it may for expensive plants or very many runs.
PARALLEL_MIN_RUNS = 20000


def _run_all(loops: Sequence[_Loop], runs: int, seed: int, x0s, jitter: bool, bandwidth,
             workers: int | None, quiet: bool) -> tuple[list[list[RunResult]], int]:
    if int(runs) != runs or runs < 1:
        raise ParameterError("simulate", "runs", f"must be a positive integer, got {runs}")
    runs = int(runs)
    workers = _auto_workers(runs) if workers is None else int(workers)
    if workers < 1:
        raise ParameterError("simulate", "workers", f"must be >= 1, got {workers}")
    if workers > 1 and "fork" not in multiprocessing.get_all_start_methods():
        workers = 1
    chunk = max(16, min(250, math.ceil(runs / (4 * workers))))
    chunks = [list(range(s, min(s + chunk, runs))) for s in range(0, runs, chunk)]

    def work(run_ids: Sequence[int]) -> list[list[RunResult]]:
        per_loop = _prepare(loops, run_ids, seed, x0s, jitter, bandwidth)
        return [_simulate_chunk(lp, run_ids, np.array(x0), idx, tl)
                for lp, (x0, idx, tl) in zip(loops, per_loop)]

    # forked workers inherit `work` and the loops it closes over: nothing is pickled on the way in
    executor = Executor.serial() if workers == 1 else Executor.processes(workers)
    results: list[list[RunResult]] = [[] for _ in loops]
    bar = progress(total=runs, desc="simulate", quiet=quiet, unit="run")
    try:
        for part in executor.map(work, chunks, done=lambda i: bar.update(len(chunks[i]))):
            for i, res in enumerate(part):
                results[i].extend(res)
    finally:
        bar.close()
    return results, workers


def _guarantee(problem: Problem, certificate) -> tuple[float | None, bool, str | None]:
    if certificate is False:
        return None, False, "certification skipped (certificate=False)"
    if certificate is None:
        certificate = problem_certificate(problem)
    theta = getattr(certificate, "theta", None)
    certified = bool(getattr(certificate, "certified", False)) and theta is not None
    note = None if certified else (getattr(certificate, "failure", None) or "no theta")
    return (float(theta) if certified else None), certified, note


def _report(loop: _Loop, results: list[RunResult], theta, certified, note, seed, seconds, workers,
            extra=None) -> SimulationReport:
    report = SimulationReport(
        name=loop.name, mode=loop.mode, seed=seed, horizon=loop.horizon, spec_name=loop.spec.name,
        spec_coords=tuple(loop.spec.coords), game=loop.ctrl.kind, chain=loop.chain,
        runs=sorted(results, key=lambda r: r.run), theta=theta, theta_s=float(loop.ctrl.theta_s),
        certified=certified, certificate_note=note, bounds=loop.bounds, network=loop.network,
        network_overridden=loop.network_overridden, draws=loop.draws.describe(),
        state_names=tuple(loop.problem.plant.state_names), input_names=tuple(loop.problem.plant.input_names),
        spec_labels=tuple(loop.spec.labels), seconds=seconds, workers=workers, extra=dict(extra or {}))
    outside = report.outside_message()
    if outside:
        warnings.warn(f"{loop.name}: {outside}", SimulationWarning, stacklevel=3)
    return report


def simulate_concise(problem: Problem, ctrl: Controller, runs: int = 100, seed: int = 0, x0=None,
                     mode: str = "symbolic", quiet: bool = True, *, spec=None, horizon: int | None = None,
                     network: Network | None = None, draws: Draws | None = None, certificate=None,
                     workers: int | None = None, jitter: bool = True, trace_points: int = 4,
                     rtol: float = 1e-9, atol: float = 1e-12) -> SimulationReport:
    """Monte Carlo closed-loop runs of one NCS loop with a concise controller (DESIGN.md Sec. 6):
    `ncsbdd.simulate` for a `ConciseController`, whose docstring gives the parameters.

    Returns
    -------
    SimulationReport
        Per run and in aggregate; `summary()` gives the JSON-ready figures.
    """
    t0 = time.perf_counter()
    loop = _Loop(problem, ctrl, spec, mode, horizon, network, draws or Draws(), problem.name,
                 trace_points, rtol, atol)
    if x0 is not None:
        loop.initial_state(x0, None, jitter)  # validate before any work
    theta, certified, note = _guarantee(problem, certificate)
    results, used = _run_all([loop], runs, seed, [x0], jitter, None, workers, quiet)
    return _report(loop, results[0], theta, certified, note, seed, time.perf_counter() - t0, used)


def simulate_shared(loops: Sequence[tuple[Problem, Controller]], runs: int = 100, seed: int = 0,
                    x0: Sequence | None = None, mode: str = "symbolic", quiet: bool = True, *,
                    names: Sequence[str] | None = None, bandwidth: float | None = None,
                    specs: Sequence | None = None, horizon: int | None = None,
                    draws: Draws | Sequence[Draws] | None = None, certificates: Sequence | None = None,
                    workers: int | None = None, jitter: bool = True, trace_points: int = 4,
                    rtol: float = 1e-9, atol: float = 1e-12) -> SharedReport:
    """Several loops whose messages share one medium and whose controllers share one CPU.

    Parameters
    ----------
    loops : sequence of (Problem, Controller)
        The paper's Sec. 7 has two: loops a and b.
    runs, seed, mode, quiet, horizon, workers, jitter, trace_points, rtol, atol
        As in `simulate` (one generator per run drives every loop).
    x0 : sequence, optional
        One initial state (or None) per loop.
    names : sequence of str, optional
        Loop names; default the problems' names (made unique).
    bandwidth : float, optional
        The medium's `B_max`; default the loops' common bandwidth.
    specs, certificates : sequence, optional
        Per loop, as `spec` and `certificate` of `simulate`.
    draws : Draws or sequence of Draws, optional

    Returns
    -------
    SharedReport
        One `SimulationReport` per loop (its `delays` say whether the realized waits, compute
        times, round trips and hold counts stayed inside the loop's modeled bounds).
    """
    t0 = time.perf_counter()
    L = len(loops)
    if L < 1:
        raise ParameterError("simulate_shared", "loops", "give at least one (problem, controller) pair")
    if any(getattr(c, "representation", None) == "growth_table" for _, c in loops):
        raise ParameterError("simulate_shared", "loops", "a growth-bound controller (a state feedback, "
                             "DESIGN.md Sec. 4b) is simulated alone for now: use simulate")
    problems = [p for p, _ in loops]
    if bandwidth is None:
        bws = {p.network.bandwidth for p in problems}
        if len(bws) != 1:
            raise ParameterError("simulate_shared", "bandwidth",
                                 f"the loops' bandwidths differ ({sorted(bws)}): pass the medium's")
        bandwidth = bws.pop()
    if not bandwidth > 0:
        raise ParameterError("simulate_shared", "bandwidth", f"must be positive, got {bandwidth}")
    names = list(names) if names is not None else [p.name for p in problems]
    if len(set(names)) != L:
        names = [f"{n} #{i + 1}" for i, n in enumerate(names)]
    x0 = list(x0) if x0 is not None else [None] * L
    specs = list(specs) if specs is not None else [None] * L
    certificates = list(certificates) if certificates is not None else [None] * L
    draws = list(draws) if isinstance(draws, (list, tuple)) else [draws or Draws()] * L
    for what, seq in (("x0", x0), ("specs", specs), ("certificates", certificates), ("draws", draws)):
        if len(seq) != L:
            raise ParameterError("simulate_shared", what, f"expected {L} entries, got {len(seq)}")
    built = []
    for i, (p, c) in enumerate(loops):
        lp = _Loop(p, c, specs[i], mode, horizon, None, draws[i], names[i], trace_points, rtol, atol)
        if x0[i] is not None:
            lp.initial_state(x0[i], None, jitter)
        built.append(lp)
    guarantees = [_guarantee(p, certificates[i]) for i, p in enumerate(problems)]
    results, used = _run_all(built, runs, seed, x0, jitter, float(bandwidth), workers, quiet)
    seconds = time.perf_counter() - t0
    reports = {}
    for lp, res, (theta, cert, note) in zip(built, results, guarantees):
        reports[lp.name] = _report(lp, res, theta, cert, note, seed, seconds, used,
                                   extra={"shared_medium": True, "medium_bandwidth": float(bandwidth)})
    return SharedReport(reports, float(bandwidth), seconds)
