"""Benchmark of the growth-bound model on SCOTS's and SENSE's own examples (issue 12).

Each case runs in a fresh process (its peak memory is its own): abstraction and synthesis on
the explicit backend, the winning domain, beside the tool's figures measured on this machine
(the baseline each row is a ratio to). The BDD backend of this model is issue 13: its column
says so. Then each controller runs in closed loop (``ncsbdd.simulate``: 1000 runs, quick 100), with its
violations and its real samples outside their tube boxes. Run
``python -m benchmarks.bench_growth [--quick] [--runs R]`` (quick: the two SCOTS examples), also
part of ``python -m benchmarks``; the figures go to ``benchmarks/results/growth.json``. Mirrors
``tests/test_growth.py`` and ``tests/test_growth_simulate.py``.
"""

from __future__ import annotations

import argparse
import resource
import time
from pathlib import Path

from .cases import isolated, save_results

ROOT = Path(__file__).resolve().parent.parent
#: the other tool's figures on this machine (issue 12): seconds of abstraction + synthesis,
#: wall seconds, peak MB, winning domain
CASES = [
    ("specs/scots_vehicle.ncs", "SCOTS sparse", {"seconds": 2.67, "wall": 2.7, "mb": 266, "winning": 48158}),
    ("specs/scots_dcdc.ncs", "SCOTS sparse", {"seconds": 0.307, "wall": 0.4, "mb": 49, "winning": 593089}),
    ("specs/sense_vehicle_ncs.ncs", "SENSE", {"seconds": None, "wall": None, "mb": None, "winning": None,
                                             "note": "relation 113 s; no controller in 32 min"}),
]


def growth_case(spec: str, runs: int = 0) -> dict:
    """Abstraction + synthesis of the file's spec on the explicit backend, in this process; then
    `runs` closed-loop runs (`ncsbdd.simulate`, seed 0) when `runs > 0`."""
    t0 = time.perf_counter()
    import ncsbdd as nb
    t_import = time.perf_counter() - t0
    problem = nb.load(ROOT / spec)
    t1 = time.perf_counter()
    model = nb.abstract(problem, backend="explicit")
    t2 = time.perf_counter()
    ctrl = nb.synthesize(model)
    t3 = time.perf_counter()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # before the simulation
    sim = {}
    if runs:
        s = nb.simulate(problem, ctrl, runs=runs, seed=0).summary()
        sim = {k: s[k] for k in ("runs", "violations", "soundness_failures", "samples_checked", "reached",
                                 "max_box_ratio", "hold_counts", "seconds")}
    return {"spec": spec, "cells": problem.grid_x.size, "inputs": problem.grid_u.size,
            "n_min": problem.n_min, "n_max": problem.n_max, "abstraction_seconds": t2 - t1,
            "synthesis_seconds": t3 - t2, "seconds": t3 - t1, "import_seconds": t_import,
            "winning_domain": ctrl.initial_winning, "winning_entries": ctrl.winning,
            "iterations": ctrl.info["iterations"], "peak_mb": peak, "simulation": sim}


def run(quick: bool = False, runs: int | None = None) -> list[dict]:
    """Every case in a fresh process, its table printed; the rows (for `growth.json`)."""

    cases = CASES[:2] if quick else CASES
    runs = (100 if quick else 1000) if runs is None else runs
    print("growth-bound model, explicit backend (baseline: the other tool on this machine); "
          "bdd backend: issue 13")
    print(f"{'problem':>22} {'cells':>9} {'abstr s':>8} {'synth s':>8} {'total s':>8} {'peak MB':>8} "
          f"{'winning':>9} | {'tool':>12} {'tool s':>7} {'tool MB':>7} {'tool win':>9} {'time x':>7}")
    rows = []
    for spec, tool, ref in cases:
        r = isolated(growth_case, spec, runs)
        ratio = r["seconds"] / ref["seconds"] if ref["seconds"] else None
        rows.append({**r, "tool": tool, "tool_figures": ref, "time_over_tool": ratio, "bdd": "issue 13"})
        name = Path(spec).stem
        fmt = lambda v, f: "-" if v is None else format(v, f)
        print(f"{name:>22} {r['cells']:>9,} {r['abstraction_seconds']:>8.2f} {r['synthesis_seconds']:>8.2f} "
              f"{r['seconds']:>8.2f} {r['peak_mb']:>8.0f} {r['winning_domain']:>9,} | {tool:>12} "
              f"{fmt(ref['seconds'], '7.2f'):>7} {fmt(ref['mb'], '7.0f'):>7} {fmt(ref['winning'], ','):>9} "
              f"{fmt(ratio, '7.2f'):>7}")
    if runs:
        print(f"\nclosed loop, {runs} runs each (seed 0; the guarantee is exact: 0 violations and "
              "0 samples outside their tube boxes expected)")
        print(f"{'problem':>22} {'violations':>10} {'reached':>8} {'outside':>8} {'samples':>9} "
              f"{'box ratio':>9} {'seconds':>8}")
        for r in rows:
            s = r["simulation"]
            reached = "-" if s["reached"] is None else f"{s['reached']:,}"
            print(f"{Path(r['spec']).stem:>22} {s['violations']:>10,} {reached:>8} {s['soundness_failures']:>8,} "
                  f"{s['samples_checked']:>9,} {s['max_box_ratio']:>9.5f} {s['seconds']:>8.2f}")
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_growth")
    parser.add_argument("--quick", action="store_true", help="the two SCOTS examples only, 100 runs")
    parser.add_argument("--runs", type=int, default=None, help="closed-loop runs per case (0: none; "
                        "default 1000, quick 100)")
    args = parser.parse_args(argv)
    rows = run(args.quick, args.runs)
    print(f"wrote {save_results('growth', rows)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
