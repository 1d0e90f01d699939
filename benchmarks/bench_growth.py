"""Benchmark of the growth-bound model on SCOTS's and SENSE's own examples (issues 12 and 24).

Every `specs/scots_<folder>.ncs` (one per folder of SCOTS v0.2's `examples/`) and SENSE's NCS
vehicle, each case in a fresh process (its peak memory is its own): abstraction and synthesis
on each backend that fits, the winning domain, beside the tool's figures measured on this
machine (the baseline each row's time is a ratio to). Where ncsbdd's model is more careful
than SCOTS's (it adds its integrator's error to every radius, and decides predicate sets soundly
over the whole cell), each SCOTS file is solved twice: with SCOTS's semantics (`flow_error =
0`, and for the aircraft SCOTS's own target condition at the cell's centre, as the shipped
aircraft files say) and with ncsbdd's (the error estimated, the sink-rate condition decided by
interval arithmetic over the widened cell). A SCOTS domain equals SCOTS's where the model is
SCOTS's. Then each controller of the shipped file runs in closed loop (``ncsbdd.simulate``:
1000 runs, quick 100), with its violations and its real samples outside their tube boxes.

Run ``python -m benchmarks.bench_growth [--quick] [--runs R] [--only NAME ...]`` (quick: the
small SCOTS examples), also part of ``python -m benchmarks``; the figures go to
``benchmarks/results/growth.json``. Mirrors ``tests/test_growth.py`` and
``tests/test_scots_format.py``.
"""

from __future__ import annotations

import argparse
import re
import resource
import time
from pathlib import Path

from .cases import isolated, save_results

ROOT = Path(__file__).resolve().parent.parent
#: a SCOTS figure that does not exist on this machine (the tool cannot produce it)
NONE = {"seconds": None, "mb": None, "winning": None}
#: (file, tool, the tool's figures on this machine: seconds of abstraction + synthesis, peak MB,
#: winning domain with its target, and a note; quick?, backends)
CASES = [
    ("specs/scots_vehicle.ncs", "SCOTS sparse", {"seconds": 2.67, "mb": 266, "winning": 48158},
     True, ("explicit", "bdd")),
    ("specs/scots_dcdc.ncs", "SCOTS sparse", {"seconds": 0.307, "mb": 49, "winning": 593089},
     True, ("explicit",)),
    ("specs/scots_dcdc_bdd.ncs", "SCOTS BDD", {"seconds": 1.6, "mb": 22, "winning": 37816},
     True, ("explicit", "bdd")),
    ("specs/scots_dcdc_bdd_recurrence.ncs", "SCOTS BDD", {"seconds": 2.5, "mb": None, "winning": 37816},
     True, ("explicit", "bdd")),
    ("specs/scots_vehicle_recurrence.ncs", "SCOTS BDD", {"seconds": 398, "mb": None, "winning": 65147,
                                                         "note": "theta folded at +-pi, both tools"},
     False, ("explicit", "bdd")),
    ("specs/scots_khepera.ncs", "SCOTS BDD", {**NONE, "note": "aborts inside CUDD"}, False, ("explicit", "bdd")),
    ("specs/scots_aircraft.ncs", "SCOTS sparse", {"seconds": 285, "mb": 22 * 1024, "winning": 2171092},
     False, ("explicit",)),
    ("specs/scots_aircraft_bdd.ncs", "SCOTS BDD", {**NONE, "note": "abstraction over an hour"},
     False, ("explicit",)),
    ("specs/scots_aircraft_boost.ncs", "SCOTS sparse", {**NONE, "note": "does not fit (23.5 GB)"},
     False, ("explicit",)),
    ("specs/sense_vehicle_ncs.ncs", "SENSE", {**NONE, "note": "relation 113 s; no controller in 32 min"},
     False, ("explicit",)),
]
#: the aircraft's target condition decided soundly over the widened cell (ncsbdd's semantics)
SOUND_SINK = "where v*sin(gamma) >= -0.91"


def with_semantics(text: str, semantics: str) -> str:
    """The problem file `text` with SCOTS's semantics (`flow_error = 0`) or ncsbdd's (the flow
    error estimated, `where_centre` conditions replaced by the aircraft's sound one)."""
    text = re.sub(r"^\s*flow_error = 0\s*\n", "", text, flags=re.M)
    if semantics == "scots":
        return re.sub(r"^(\s*)abstraction = growth_bound\n", r"\g<0>\1flow_error = 0\n", text, count=1, flags=re.M)
    return re.sub(r"where_centre [^\n]*", SOUND_SINK, text)


def growth_case(spec: str, backend: str, semantics: str | None, runs: int = 0) -> dict:
    """Abstraction + synthesis of the file's spec on `backend`, in this process, with
    `semantics` ("scots", "ncsbdd"; None: the file as shipped); then `runs` closed-loop runs
    (`ncsbdd.simulate`, seed 0) when `runs > 0`."""
    t0 = time.perf_counter()
    import ncsbdd as nb
    from ncsbdd.spec.parser import parse_problem
    t_import = time.perf_counter() - t0
    text = (ROOT / spec).read_text()
    if semantics:
        text = with_semantics(text, semantics)
    problem = nb.problem.from_problem_file(parse_problem(text, str(ROOT / spec)))
    t1 = time.perf_counter()
    model = nb.abstract(problem, backend=backend)
    t2 = time.perf_counter()
    ctrl = nb.synthesize(model)
    t3 = time.perf_counter()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # before the simulation
    sim = {}
    if runs and ctrl.initial_winning:  # a controller that wins nowhere has no closed loop
        s = nb.simulate(problem, ctrl, runs=runs, seed=0).summary()
        sim = {k: s.get(k) for k in ("runs", "violations", "soundness_failures", "samples_checked", "reached",
                                     "max_box_ratio", "hold_counts", "seconds")}
    return {"spec": spec, "backend": backend, "semantics": semantics or "as shipped",
            "cells": problem.grid_x.size, "inputs": problem.grid_u.size,
            "n_min": problem.n_min, "n_max": problem.n_max, "abstraction_seconds": t2 - t1,
            "synthesis_seconds": t3 - t2, "seconds": t3 - t1, "import_seconds": t_import,
            "winning_domain": ctrl.initial_winning, "winning_entries": ctrl.winning,
            "iterations": ctrl.info.get("iterations"), "peak_mb": peak, "simulation": sim}


def _variants(spec: str, backends) -> list[tuple[str, str | None, bool]]:
    """(backend, semantics, simulate?) of a case: the shipped file on every backend, simulated
    on the first; a SCOTS file's other semantics on the first backend."""
    out = [(b, None, i == 0) for i, b in enumerate(backends)]
    if Path(spec).name.startswith("scots_"):
        shipped = "scots" if re.search(r"^\s*flow_error = 0", (ROOT / spec).read_text(), re.M) else "ncsbdd"
        out.append((backends[0], "ncsbdd" if shipped == "scots" else "scots", False))
    return out


def run(quick: bool = False, runs: int | None = None, only=None) -> list[dict]:
    """Every case in a fresh process, its table printed; the rows (for `growth.json`)."""
    cases = [c for c in CASES if (c[3] or not quick) and (not only or any(o in c[0] for o in only))]
    runs = (100 if quick else 1000) if runs is None else runs
    print("growth-bound model (baseline: the other tool on this machine, same problem); semantics: "
          "'as shipped' is the file, 'scots' adds no flow error, 'ncsbdd' adds its estimate")
    print(f"{'problem':>26} {'backend':>8} {'semantics':>11} {'cells':>10} {'abstr s':>8} {'synth s':>8} "
          f"{'peak MB':>8} {'winning':>10} | {'tool':>12} {'tool s':>7} {'tool MB':>7} {'tool win':>10} "
          f"{'time x':>7}")
    rows = []
    fmt = lambda v, f: "-" if v is None else format(v, f)
    for spec, tool, ref, _, backends in cases:
        for backend, semantics, simulate in _variants(spec, backends):
            r = isolated(growth_case, spec, backend, semantics, runs if simulate else 0)
            ratio = r["seconds"] / ref["seconds"] if ref["seconds"] else None
            rows.append({**r, "tool": tool, "tool_figures": ref, "time_over_tool": ratio})
            print(f"{Path(spec).stem:>26} {backend:>8} {r['semantics']:>11} {r['cells']:>10,} "
                  f"{r['abstraction_seconds']:>8.2f} {r['synthesis_seconds']:>8.2f} {r['peak_mb']:>8.0f} "
                  f"{r['winning_domain']:>10,} | {tool:>12} {fmt(ref['seconds'], '7.2f'):>7} "
                  f"{fmt(ref['mb'], '7.0f'):>7} {fmt(ref['winning'], ','):>10} {fmt(ratio, '7.2f'):>7}"
                  + (f"  ({ref['note']})" if ref.get("note") else ""), flush=True)
    simulated = [r for r in rows if r["simulation"]]
    if simulated:
        print(f"\nclosed loop, {runs} runs each (seed 0; the guarantee is exact: 0 violations and "
              "0 samples outside their tube boxes expected)")
        print(f"{'problem':>26} {'violations':>10} {'reached':>8} {'outside':>8} {'samples':>10} "
              f"{'box ratio':>9} {'seconds':>8}")
        for r in simulated:
            s = r["simulation"]
            reached = "-" if s["reached"] is None else f"{s['reached']:,}"
            print(f"{Path(r['spec']).stem:>26} {s['violations']:>10,} {reached:>8} {s['soundness_failures']:>8,} "
                  f"{s['samples_checked']:>10,} {s['max_box_ratio']:>9.5f} {s['seconds']:>8.2f}")
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_growth")
    parser.add_argument("--quick", action="store_true", help="the small SCOTS examples only, 100 runs")
    parser.add_argument("--runs", type=int, default=None, help="closed-loop runs per case (0: none; "
                        "default 1000, quick 100)")
    parser.add_argument("--only", nargs="*", help="the cases whose file name contains one of these")
    args = parser.parse_args(argv)
    rows = run(args.quick, args.runs, args.only)
    print(f"wrote {save_results('growth', rows)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
