"""Where BDDs win (issue 13): the growth-bound game of SCOTS's vehicle on both backends.

Each case runs in a fresh process (its peak memory is its own, reported net of the import
baseline, `ncsbdd` imported and nothing built). The baseline: SCOTS's own BDD engine on this
machine, 52.9 s abstraction + 56.1 s synthesis, 88 MB. Run ``python -m benchmarks.bench_bdd``;
the figures go to ``benchmarks/results/bdd.json``. Mirrors ``tests/test_growth_bdd.py``.
"""

from __future__ import annotations

import json
import resource
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCOTS_BDD = {"abstraction_s": 52.9, "synthesis_s": 56.1, "mb": 88}


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def vehicle_case(backend: str, order: str = "interleaved") -> dict:
    """Abstraction (the growth arrays) and the game of `specs/scots_vehicle.ncs` on `backend`."""
    import ncsbdd as nb
    from ncsbdd.growth.abstraction import compute_growth_arrays
    from ncsbdd.growth.bdd import BddGrowthGame
    from ncsbdd.growth.game import GrowthGame
    from ncsbdd.synthesis import fixpoint
    from ncsbdd.synthesis.product import game_kind

    base = _peak_mb()
    problem = nb.load(ROOT / "specs/scots_vehicle.ncs")
    spec = problem.specs["park"]
    t0 = time.perf_counter()
    arrays = compute_growth_arrays(problem)
    t1 = time.perf_counter()
    game = (BddGrowthGame(arrays, problem, spec, problem.theta_s, order) if backend == "bdd"
            else GrowthGame(arrays, problem, spec, problem.theta_s))
    t2 = time.perf_counter()
    win, _ = fixpoint.solve(game, game_kind(spec))
    t3 = time.perf_counter()
    size = game.dense(win).size if backend == "bdd" else int(win.bits.sum())
    return {"backend": backend, "order": order, "arrays_s": t1 - t0, "relations_s": t2 - t1,
            "fixed_point_s": t3 - t2, "total_s": t3 - t0, "winning_entries": size,
            "net_peak_mb": _peak_mb() - base, "import_peak_mb": base}


def isolated(fn, *args) -> dict:
    with ProcessPoolExecutor(max_workers=1, mp_context=get_context("spawn")) as pool:
        return pool.submit(fn, *args).result()


def main(argv=None) -> list:
    rows = [isolated(vehicle_case, "explicit")] + [isolated(vehicle_case, "bdd", o)
                                                   for o in ("interleaved", "inputs_first", "blocked")]
    assert len({r["winning_entries"] for r in rows}) == 1
    print("SCOTS vehicle, growth-bound game (baseline: SCOTS's BDD engine, 52.9 s + 56.1 s, 88 MB)")
    print(f"{'backend':>10} {'order':>13} {'arrays s':>9} {'build s':>8} {'fixpt s':>8} {'total s':>8} "
          f"{'net MB':>7} {'SCOTS/this':>10}")
    for r in rows:
        print(f"{r['backend']:>10} {r['order'] if r['backend'] == 'bdd' else '-':>13} {r['arrays_s']:>9.2f} "
              f"{r['relations_s']:>8.2f} {r['fixed_point_s']:>8.2f} {r['total_s']:>8.2f} {r['net_peak_mb']:>7.0f} "
              f"{(SCOTS_BDD['abstraction_s'] + SCOTS_BDD['synthesis_s']) / r['total_s']:>10.1f}")
    out = ROOT / "benchmarks" / "results"
    out.mkdir(exist_ok=True)
    (out / "bdd.json").write_text(json.dumps({"baseline": SCOTS_BDD, "vehicle": rows}, indent=1))
    return rows


if __name__ == "__main__":
    main()
