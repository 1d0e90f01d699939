"""On-the-fly synthesis: the coarse loops against the full fixed point (same run), the
paper's Sec. 7 at its own grids with their verdicts, and the shipped full-precision files at
their spec precision and at half of it (the winners validated on 1000 simulated network
realizations), beside the paper's 2,039 s.

`python -m benchmarks.bench_lazy [--quick]`; also part of `python -m benchmarks`.
Mirrors `tests/test_lazy.py`. Each case runs in a fresh process (its own peak memory).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

from .cases import isolated, save_results

#: the paper's own figure for its loops (Matlab, integrated model construction and synthesis)
PAPER_SECONDS = 2039.0


def coarse_case(path: str, x0: list[float]) -> dict:
    """Full synthesis (the baseline) and on-the-fly synthesis from one x0 on a coarse file."""
    import ncsbdd as nb
    from ncsbdd.memory import peak_memory_mb

    problem = nb.load(path)
    t0 = time.perf_counter()
    full = nb.synthesize(nb.abstract(problem, backend="explicit"))
    full_s = time.perf_counter() - t0
    lazy = nb.synthesize(problem, lazy=True, x0=x0)
    return {"file": path, "x0": x0, "full_seconds": full_s, "lazy_seconds": lazy.info["seconds"],
            "lazy_over_full": lazy.info["seconds"] / full_s, "verdict": lazy.info["verdict"],
            "explored_states": lazy.info["explored_states"], "full_product_states": full.info["product_states"],
            "peak_mib": peak_memory_mb()}


def paper_case(path: str, x0: list[float], theta_s: float, a0, limit: float) -> dict:
    """The paper's grids, from x0, at one spec precision, with a time limit."""
    import ncsbdd as nb

    problem = nb.load(path)
    if a0 is not None:
        problem = dataclasses.replace(problem, initial_input=a0)
    ctrl = nb.synthesize(problem, lazy=True, x0=x0, spec_precision=theta_s, time_limit=limit)
    i = ctrl.info
    return {"file": path, "x0": x0, "a0": a0, "theta_s": theta_s, "verdict": i["verdict"],
            "explored_states": i["explored_states"], "depth": i["depth"], "seconds": i["seconds"],
            "peak_mib": i["peak_memory_mb"], "flows": i["flows"], "time_limit": limit,
            "over_paper": i["seconds"] / PAPER_SECONDS}


def full_case(path: str, half: bool, runs: int) -> dict:
    """A shipped full-precision file on the fly (its x0, a0 and theta_s), or at theta_s / 2; the
    winning controller validated on `runs` simulated network realizations."""
    import ncsbdd as nb

    problem = nb.load(path)
    theta = problem.spec_precision / (2 if half else 1)
    ctrl = nb.synthesize(dataclasses.replace(problem, spec_precision=theta), lazy=True)
    i = ctrl.info
    row = {"file": path, "x0": list(problem.x0), "a0": list(problem.initial_input), "theta_s": theta,
           "verdict": i["verdict"], "explored_states": i["explored_states"], "depth": i["depth"],
           "seconds": i["seconds"], "peak_mib": i["peak_memory_mb"], "flows": i["flows"], "time_limit": None,
           "over_paper": i["seconds"] / PAPER_SECONDS}
    if i["verdict"] == "winning" and runs:
        t0 = time.perf_counter()
        report = nb.simulate(problem, ctrl, runs=runs, seed=0).summary()
        row["simulated"] = {k: report[k] for k in ("runs", "violations", "max_deviation", "guarantee",
                                                   "max_tube_deviation", "runs_with_n1_blocks")}
        row["simulated"]["seconds"] = time.perf_counter() - t0
    return row



def run(quick: bool = False) -> dict:
    coarse = [isolated(coarse_case, "specs/borri2012_loop_a_coarse.ncs", [0.5, 0.0]),
              isolated(coarse_case, "specs/borri2012_loop_b_coarse.ncs", [0.5, 0.5])]
    limit = 20.0 if quick else 60.0
    loop_a, loop_b = "specs/borri2012_loop_a.ncs", "specs/borri2012_loop_b.ncs"
    paper = [isolated(paper_case, loop_a, [0.5, -0.4726], th, None, limit) for th in (2e-4, 0.04, 0.08, 0.16)]
    paper += [isolated(paper_case, loop_b, [0.5, 0.5], th, [0.8724], limit) for th in (0.1, 0.2)]
    runs = 100 if quick else 1000
    full = [isolated(full_case, f"specs/borri2012_loop_{x}_full.ncs", half, runs)
            for x in ("a", "b") for half in (False, True)]
    return {"coarse": coarse, "paper": paper, "full": full}


def table(result: dict) -> None:
    print("on-the-fly synthesis, coarse loops (baseline: the full explicit synthesis, same run)")
    print(f"{'file':>36} {'full s':>7} {'lazy s':>7} {'lazy/full':>9} {'explored':>9} {'product':>9} {'verdict':>8}")
    for r in result["coarse"]:
        print(f"{r['file']:>36} {r['full_seconds']:>7.2f} {r['lazy_seconds']:>7.2f} {r['lazy_over_full']:>9.2f} "
              f"{r['explored_states']:>9,} {r['full_product_states']:>9,} {r['verdict']:>8}")
    print(f"\nthe paper's Sec. 7 at its own grids, on the fly (the paper: {PAPER_SECONDS:,.0f} s)")
    print(f"{'file':>28} {'theta_s':>8} {'verdict':>8} {'explored':>9} {'depth':>6} {'s':>7} {'MiB':>6} {'s/paper':>8}")
    for r in result["paper"]:
        print(f"{r['file']:>28} {r['theta_s']:>8g} {r['verdict']:>8} {r['explored_states']:>9,} {r['depth']:>6} "
              f"{r['seconds']:>7.1f} {r['peak_mib']:>6.0f} {r['over_paper']:>8.4f}")
    print("\nthe shipped full-precision files (their x0, a0, theta_s; and theta_s / 2), winners simulated")
    print(f"{'file':>33} {'theta_s':>8} {'verdict':>8} {'explored':>9} {'depth':>6} {'s':>7} {'MiB':>6} "
          f"{'s/paper':>8} {'runs':>5} {'viol.':>5}")
    for r in result.get("full", []):
        sim = r.get("simulated", {})
        print(f"{r['file']:>33} {r['theta_s']:>8g} {r['verdict']:>8} {r['explored_states']:>9,} {r['depth']:>6} "
              f"{r['seconds']:>7.1f} {r['peak_mib']:>6.0f} {r['over_paper']:>8.4f} {sim.get('runs', ''):>5} "
              f"{sim.get('violations', ''):>5}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_lazy")
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    result = run(args.quick)
    table(result)
    save_results("lazy", result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
