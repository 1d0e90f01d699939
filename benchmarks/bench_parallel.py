"""Benchmark of the parallel flow pass (`ncsbdd.executor`; mirrors tests/test_executor.py).

The flow table `F(x, u)` of the coarse loop a (`specs/borri2012_loop_a_coarse.ncs`) on a grid
where one serial pass takes a few seconds, computed serially (the baseline), on a process pool
of K workers for K = 2 and this machine's cores, and on a local Dask cluster of K worker
processes when Dask is installed; every table is checked identical to the serial one. Five
rounds (one with `--quick`), each running every configuration once: `seconds` is the best
round, `speedup` the median over rounds of `serial seconds / seconds` within a round (the
configurations of one round run moments apart, so a busy spell of a shared machine hits them
alike). The Dask cluster's start (and its workers' first import of ncsbdd) is timed apart: it
is paid once per abstraction. The load average is recorded with the rows: on a shared machine
a busy core takes its share of every speedup. So is the CPU time of the pass (this process and
its joined pool workers; not for Dask, whose workers are not its children): `cpu/serial` is
the work the pool adds, whatever else runs. A last pair of rows times the whole array
abstraction (`compute_arrays`: the flow pass, then the tubes gathered here; best of three),
serial and on the process pool.

Run ``python -m benchmarks.bench_parallel [--quick]``; the rows are printed as a table and
written to ``benchmarks/results/parallel.json``.
"""

from __future__ import annotations

import argparse
import math
import os
import resource
import time
from pathlib import Path

from .cases import best_of, save_results

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SPEC = "specs/borri2012_loop_a_coarse.ncs"
#: (mu_x, mu_u): 419 x 400 grid points x 21 inputs = 3,519,600 pairs (quick: 209 x 200 x 21 = 877,800)
GRID, QUICK_GRID = (0.005, 0.5), (0.01, 0.5)



def _cpu() -> float:
    """CPU seconds of this process and of its reaped children (a pool's workers, once joined)."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def run(quick: bool = False) -> list[dict]:
    """One row per executor: flow-pass seconds, speedup over serial, tables checked equal.

    Returns
    -------
    list of dict
        Keys `executor`, `workers`, `seconds`, `speedup` (serial seconds / seconds, same run),
        `identical`, and the problem's size; Dask rows add `startup_seconds`.
    """
    import ncsbdd as nb
    from ncsbdd.abstraction import _FlowChunk, flow_table
    from ncsbdd.executor import default_workers

    mu_x, mu_u = QUICK_GRID if quick else GRID
    problem = nb.load(ROOT / SPEC).with_quantization(mu_x=mu_x, mu_u=mu_u)
    repeat = 1 if quick else 5
    cores = default_workers()
    counts = sorted({2, cores})
    common = {"spec": SPEC, "mu_x": mu_x, "mu_u": mu_u, "grid": list(problem.grid_x.shape),
              "inputs": problem.grid_u.size, "pairs": problem.grid_x.size * problem.grid_u.size,
              "cores": cores, "load_average_1min": os.getloadavg()[0], "baseline": "serial, same run"}

    executors = [("serial", 1, nb.Executor.serial())] + [("processes", k, nb.Executor.processes(k))
                                                        for k in counts]
    startup = {}
    try:
        import distributed  # noqa: F401
        for k in counts:  # the start: the cluster, and each worker importing ncsbdd for one row of inputs
            t = time.perf_counter()
            ex = nb.Executor.dask(local=k)
            ex.map(_FlowChunk(problem), [(0, problem.grid_u.size)] * k)
            executors.append(("dask-local", k, ex))
            startup[k] = time.perf_counter() - t
    except ImportError:
        pass
    rounds = {(kind, k): [] for kind, k, _ in executors}
    cpu = {key: math.inf for key in rounds}
    tables = {}
    try:
        for _ in range(repeat):  # rounds: every executor once, so that a busy moment hits a round's rows alike
            for kind, k, ex in executors:
                c = _cpu()
                secs, tables[kind, k] = best_of(lambda: flow_table(problem, executor=ex), 1)
                rounds[kind, k].append(secs)
                cpu[kind, k] = min(cpu[kind, k], _cpu() - c)
    finally:
        for _, _, ex in executors:
            ex.close()
    serial = rounds["serial", 1]
    reference = tables["serial", 1]
    rows = []
    for kind, k, _ in executors:
        # the speedup of each round (serial seconds / these seconds, measured moments apart), median
        speedup = float(np.median([s / t for s, t in zip(serial, rounds[kind, k])]))
        row = {**common, "what": "flow pass", "executor": kind, "workers": k, "seconds": min(rounds[kind, k]),
               "round_seconds": rounds[kind, k], "speedup": speedup,
               "identical": bool(np.array_equal(tables[kind, k], reference))}
        if kind == "dask-local":  # its workers are not children of this process: no CPU figure
            row["startup_seconds"] = startup[k]
        else:
            row.update(cpu_seconds=cpu[kind, k], cpu_over_serial=cpu[kind, k] / cpu["serial", 1])
        rows.append(row)
    del tables

    # the whole array abstraction: flow pass on the pool, then the tube gathers in this process
    secs_serial, a = best_of(lambda: nb.compute_arrays(problem), min(repeat, 3))
    secs_pool, b = best_of(lambda: nb.compute_arrays(problem, workers=cores), min(repeat, 3))
    same = bool(np.array_equal(a.step, b.step) and np.array_equal(a.step2, b.step2)
                and all(np.array_equal(p, q) for p, q in zip(a.prefix, b.prefix)))
    for kind, k, secs in (("serial", 1, secs_serial), ("processes", cores, secs_pool)):
        rows.append({**common, "what": "compute_arrays", "executor": kind, "workers": k, "seconds": secs,
                     "speedup": secs_serial / secs, "identical": same})
    return rows


def table(rows: list[dict]) -> None:
    """Print the rows as the benchmark table."""
    r0 = rows[0]
    print(f"parallel flow pass, coarse loop a at mu_x = {r0['mu_x']}, mu_u = {r0['mu_u']}: "
          f"{'x'.join(map(str, r0['grid']))} grid points x {r0['inputs']} inputs = {r0['pairs']:,} pairs, "
          f"{r0['cores']} cores, load {r0['load_average_1min']:.1f} (baseline: serial, same run)")
    print(f"{'what':>15} {'executor':>11} {'workers':>7} {'seconds':>8} {'speedup':>8} {'cpu s':>7} "
          f"{'cpu/serial':>10} {'identical':>9} {'startup s':>9}")
    for r in rows:
        start = f"{r['startup_seconds']:.2f}" if "startup_seconds" in r else "-"
        cpu = (f"{r['cpu_seconds']:>7.2f} {r['cpu_over_serial']:>10.2f}" if "cpu_seconds" in r
               else f"{'-':>7} {'-':>10}")
        print(f"{r['what']:>15} {r['executor']:>11} {r['workers']:>7} {r['seconds']:>8.3f} {r['speedup']:>8.2f} "
              f"{cpu} {str(r['identical']):>9} {start:>9}")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a smaller grid, one repetition")
    args = parser.parse_args(argv)
    rows = run(args.quick)
    table(rows)
    print(f"wrote {save_results('parallel', rows)}")


if __name__ == "__main__":
    main()
