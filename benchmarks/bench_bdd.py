"""Where BDDs win (issue 13): growth-bound games on both backends.

Each case runs in a fresh process (its peak memory is its own, reported net of the import
baseline, `ncsbdd` imported and nothing built); wall and CPU seconds. SCOTS's vehicle: the
baseline is SCOTS's own BDD engine on this machine, 52.9 s abstraction + 56.1 s synthesis,
88 MB; the BDD backend in the factored variable order (``--orders``: all four, minutes more).
`specs/double_integrator_1m.ncs` (1,002,001 cells): a box safety and a reach-avoid spec,
each solved (game, fixed point and strategy), synthesized end to end (`nb.synthesize`; on
BDDs the controller answers from the BDDs) and exported (its table saved), on both backends.
Run ``python -m benchmarks.bench_bdd`` (``--vehicle`` or ``--grid`` for one part); the
figures go to ``benchmarks/results/bdd.json``. Mirrors ``tests/test_growth_bdd.py``.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

from .cases import RESULTS, rss_mib, isolated, save_results

ROOT = Path(__file__).resolve().parent.parent
SCOTS_BDD = {"abstraction_s": 52.9, "synthesis_s": 56.1, "mb": 88}
ORDERS = ("factored", "interleaved", "inputs_first", "blocked")  # growth/bdd.py's


def vehicle_case(backend: str, order: str = "interleaved") -> dict:
    """Abstraction (the growth arrays) and the game of `specs/scots_vehicle.ncs` on `backend`."""
    import ncsbdd as nb
    from ncsbdd.growth.abstraction import compute_growth_arrays
    from ncsbdd.growth.bdd import BddGrowthGame
    from ncsbdd.growth.game import GrowthGame
    from ncsbdd.synthesis import fixpoint

    base = rss_mib()
    problem = nb.load(ROOT / "specs/scots_vehicle.ncs")
    spec = problem.specs["park"]
    t0, c0 = time.perf_counter(), time.process_time()
    arrays = compute_growth_arrays(problem)
    t1 = time.perf_counter()
    game = (BddGrowthGame(arrays, problem, spec, problem.theta_s, order) if backend == "bdd"
            else GrowthGame(arrays, problem, spec, problem.theta_s))
    t2 = time.perf_counter()
    kind = spec.kind
    win, layers = fixpoint.solve(game, kind)
    t3 = time.perf_counter()
    if backend == "bdd":
        game.strategy(fixpoint.rules(layers, kind))
    else:
        fixpoint.strategy(game, layers, kind).words
    t4, c4 = time.perf_counter(), time.process_time()
    size = game.dense(win).size if backend == "bdd" else int(win.bits.sum())
    return {"backend": backend, "order": order, "arrays_s": t1 - t0, "relations_s": t2 - t1,
            "fixed_point_s": t3 - t2, "strategy_s": t4 - t3, "total_s": t4 - t0, "cpu_s": c4 - c0,
            "winning_entries": size,
            "iterations": len(layers), "net_peak_mb": rss_mib() - base, "import_peak_mb": base}


GRID = "specs/double_integrator_1m.ncs"


def grid_case(spec: str, backend: str, stage: str) -> dict:
    """`specs/double_integrator_1m.ncs`, spec `spec` on `backend`: `stage` "solve" (the model's
    arrays, the game, its fixed point and strategy), "synthesize" (`nb.synthesize`: on BDDs
    a controller answered from the BDDs, no table) or "export" (that, then `save`: the table)."""
    import ncsbdd as nb
    from ncsbdd.growth.bdd import BddGrowthGame
    from ncsbdd.growth.game import GrowthGame
    from ncsbdd.synthesis import fixpoint

    base = rss_mib()
    problem = nb.load(ROOT / GRID)
    t0, c0 = time.perf_counter(), time.process_time()
    model = nb.abstract(problem, backend=backend)
    t1 = time.perf_counter()
    if stage in ("synthesize", "export"):
        ctrl = nb.synthesize(model, spec)
        winning, iterations = ctrl.winning, ctrl.info["iterations"]
        if stage == "export":  # the controller's table, saved
            with tempfile.TemporaryDirectory() as tmp:
                ctrl.save(tmp)
    else:
        automaton = problem.specs[spec]
        game = (BddGrowthGame if backend == "bdd" else GrowthGame)(model.arrays, problem, automaton, problem.theta_s)
        kind = automaton.kind
        win, layers = fixpoint.solve(game, kind)
        if backend == "bdd":
            game.strategy(fixpoint.rules(layers, kind))
        else:
            fixpoint.strategy(game, layers, kind).words
        winning, iterations = None, len(layers)
    t2, c2 = time.perf_counter(), time.process_time()
    return {"spec": spec, "backend": backend, "stage": stage, "cells": problem.grid_x.size,
            "inputs": problem.grid_u.size, "arrays_s": t1 - t0, "seconds": t2 - t1, "total_s": t2 - t0,
            "cpu_s": c2 - c0,
            "winning": winning, "iterations": iterations, "net_peak_mb": rss_mib() - base,
            "import_peak_mb": base}



def vehicle(orders: bool = False) -> list:
    """The explicit backend and the BDD one in the factored order (`orders`: all four)."""
    rows = [isolated(vehicle_case, "explicit")] + [isolated(vehicle_case, "bdd", o) for o in
                                                   (ORDERS if orders else ("factored",))]
    assert len({r["winning_entries"] for r in rows}) == 1
    print("SCOTS vehicle, growth-bound game (baseline: SCOTS's BDD engine, 52.9 s + 56.1 s, 88 MB)")
    print(f"{'backend':>10} {'order':>13} {'arrays s':>9} {'build s':>8} {'fixpt s':>8} {'strat s':>8} "
          f"{'total s':>8} {'CPU s':>6} {'net MB':>7} {'SCOTS/this':>10}")
    for r in rows:
        print(f"{r['backend']:>10} {r['order'] if r['backend'] == 'bdd' else '-':>13} {r['arrays_s']:>9.2f} "
              f"{r['relations_s']:>8.2f} {r['fixed_point_s']:>8.2f} {r['strategy_s']:>8.2f} {r['total_s']:>8.2f} "
              f"{r['cpu_s']:>6.2f} {r['net_peak_mb']:>7.0f} {(SCOTS_BDD['abstraction_s'] + SCOTS_BDD['synthesis_s']) / r['total_s']:>10.1f}")
    return rows


def grid() -> list:
    rows = [isolated(grid_case, spec, backend, stage) for spec in ("stay", "park")
            for stage in ("solve", "synthesize", "export") for backend in ("explicit", "bdd")]
    print(f"{GRID}: 1,002,001 cells, 5 inputs, ideal network (memory net of the import baseline)")
    print(f"{'spec':>5} {'stage':>10} {'backend':>9} {'arrays s':>9} {'solve s':>8} {'net MB':>7} "
          f"{'CPU s':>6} {'bdd/explicit MB':>15} {'winning':>9}")
    for r in rows:
        other = next(o for o in rows if o["spec"] == r["spec"] and o["stage"] == r["stage"] and o["backend"] == "explicit")
        print(f"{r['spec']:>5} {r['stage']:>10} {r['backend']:>9} {r['arrays_s']:>9.2f} {r['seconds']:>8.2f} "
              f"{r['net_peak_mb']:>7.0f} {r['cpu_s']:>6.2f} {r['net_peak_mb'] / other['net_peak_mb']:>15.2f} "
              f"{r['winning'] if r['winning'] is not None else '-':>9}")
    return rows


def main(argv=None) -> dict:
    argv = sys.argv[1:] if argv is None else argv
    parts = {"vehicle": lambda: vehicle("--orders" in argv), "grid": grid}
    chosen = [p for p in parts if f"--{p}" in argv] or list(parts)
    path = RESULTS / "bdd.json"
    results = json.loads(path.read_text()) if path.exists() else {}
    results["baseline"] = SCOTS_BDD
    for p in chosen:
        results[p] = parts[p]()
    save_results("bdd", results)
    return results


if __name__ == "__main__":
    main()
