"""Benchmark of `ncsbdd.stability` on the paper's loops (mirrors tests/test_stability.py).

Each row times `certify` (the sound branch and bound, and the metric search where it runs)
and reports it as a ratio to the baseline: the sampled-only estimate on the same samples
(`decrease_rate` with a one-box budget). Run ``python -m benchmarks.bench_stability [--quick]``;
the figures are printed as a table and written to ``benchmarks/results/stability.json``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from .cases import best_of, save_results

import ncsbdd as nb
from ncsbdd.stability import certify, decrease_rate

ROOT = Path(__file__).resolve().parent.parent
#: the paper's precisions (Sec. 7): epsilon_a = pi/20, epsilon_b = 0.2
CASES = (("a", "specs/borri2012_loop_a.ncs", math.pi / 20), ("b", "specs/borri2012_loop_b.ncs", 0.2))



def run(quick: bool = False) -> list[dict]:
    """One row per (loop, metric mode): rates, certification, time and ratio to the baseline.

    The loops come from the shipped problem files (``specs/``), as in the tests.
    """
    repeat = 1 if quick else 3
    rows = []
    for name, spec, eps in CASES:
        problem = nb.load(ROOT / spec)
        base_s, _ = best_of(lambda: decrease_rate(problem.plant, max_boxes=1), repeat)
        for mode in ("identity", None):  # tau and mu_x from the problem
            secs, c = best_of(lambda: certify(problem, epsilon=eps, metric=mode), repeat)
            rows.append({"loop": name, "metric": "I/2" if mode else "search",
                         "lambda_sound": c.lambda_sound, "lambda_sampled": c.lambda_sampled,
                         "certified": c.certified, "epsilon_min": c.epsilon_min,
                         "boxes": c.boxes, "seconds": secs, "baseline_seconds": base_s,
                         "ratio": secs / base_s, "baseline": "sampled-only decrease_rate"})
    return rows


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one repetition instead of three")
    args = parser.parse_args(argv)
    rows = run(args.quick)
    print(f"{'loop':4} {'metric':7} {'lambda_sound':>13} {'lambda_sampled':>15} {'cert':>5} "
          f"{'eps_min':>9} {'boxes':>6} {'seconds':>8} {'x sampled':>10}")
    for r in rows:
        eps = "-" if r["epsilon_min"] is None else f"{r['epsilon_min']:.4g}"
        print(f"{r['loop']:4} {r['metric']:7} {r['lambda_sound']:13.6g} {r['lambda_sampled']:15.6g} "
              f"{str(r['certified']):>5} {eps:>9} {r['boxes']:6d} {r['seconds']:8.3f} {r['ratio']:10.1f}")
    print(f"wrote {save_results('stability', rows)}")


if __name__ == "__main__":
    main()
