"""Benchmark of the growth-bound model on SCOTS's and SENSE's own examples (issue 12).

Each case runs in a fresh process (its peak memory is its own): abstraction and synthesis on
the explicit backend, the winning domain, beside the tool's figures measured on this machine
(the baseline each row is a ratio to). The BDD backend of this model is issue 13: its column
says so. Run ``python -m benchmarks.bench_growth [--quick]`` (quick: the two SCOTS examples);
the figures go to ``benchmarks/results/growth.json``. Mirrors ``tests/test_growth.py``.
"""

from __future__ import annotations

import argparse
import json
import resource
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: the other tool's figures on this machine (issue 12): seconds of abstraction + synthesis,
#: wall seconds, peak MB, winning domain
CASES = [
    ("specs/scots_vehicle.ncs", "SCOTS sparse", {"seconds": 2.67, "wall": 2.7, "mb": 266, "winning": 48158}),
    ("specs/scots_dcdc.ncs", "SCOTS sparse", {"seconds": 0.307, "wall": 0.4, "mb": 49, "winning": 593089}),
    ("specs/sense_vehicle_ncs.ncs", "SENSE", {"seconds": None, "wall": None, "mb": None, "winning": None,
                                             "note": "relation 113 s; no controller in 32 min"}),
]


def growth_case(spec: str) -> dict:
    """Abstraction + synthesis of the file's spec on the explicit backend, in this process."""
    t0 = time.perf_counter()
    import ncsbdd as nb
    t_import = time.perf_counter() - t0
    problem = nb.load(ROOT / spec)
    t1 = time.perf_counter()
    model = nb.abstract(problem, backend="explicit")
    t2 = time.perf_counter()
    ctrl = nb.synthesize(model)
    t3 = time.perf_counter()
    return {"spec": spec, "cells": problem.grid_x.size, "inputs": problem.grid_u.size,
            "n_min": problem.n_min, "n_max": problem.n_max, "abstraction_seconds": t2 - t1,
            "synthesis_seconds": t3 - t2, "seconds": t3 - t1, "import_seconds": t_import,
            "winning_domain": ctrl.initial_winning, "winning_entries": ctrl.winning,
            "iterations": ctrl.info["iterations"],
            "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def main(argv=None) -> int:
    from .__main__ import isolated

    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_growth")
    parser.add_argument("--quick", action="store_true", help="the two SCOTS examples only")
    args = parser.parse_args(argv)
    cases = CASES[:2] if args.quick else CASES
    print("growth-bound model, explicit backend (baseline: the other tool on this machine); "
          "bdd backend: issue 13")
    print(f"{'problem':>22} {'cells':>9} {'abstr s':>8} {'synth s':>8} {'total s':>8} {'peak MB':>8} "
          f"{'winning':>9} | {'tool':>12} {'tool s':>7} {'tool MB':>7} {'tool win':>9} {'time x':>7}")
    rows = []
    for spec, tool, ref in cases:
        r = isolated(growth_case, spec)
        ratio = r["seconds"] / ref["seconds"] if ref["seconds"] else None
        rows.append({**r, "tool": tool, "tool_figures": ref, "time_over_tool": ratio, "bdd": "issue 13"})
        name = Path(spec).stem
        fmt = lambda v, f: "-" if v is None else format(v, f)
        print(f"{name:>22} {r['cells']:>9,} {r['abstraction_seconds']:>8.2f} {r['synthesis_seconds']:>8.2f} "
              f"{r['seconds']:>8.2f} {r['peak_mb']:>8.0f} {r['winning_domain']:>9,} | {tool:>12} "
              f"{fmt(ref['seconds'], '7.2f'):>7} {fmt(ref['mb'], '7.0f'):>7} {fmt(ref['winning'], ','):>9} "
              f"{fmt(ratio, '7.2f'):>7}")
    out = ROOT / "benchmarks" / "results" / "growth.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(rows, indent=1))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
