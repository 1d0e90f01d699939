"""Run the benchmarks, print a table, write `benchmarks/results/*.json`.

Each case runs in a fresh process so that its peak memory (`ru_maxrss`, CUDD's included) is its own.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile

from . import bench_growth, bench_lazy, bench_parallel, bench_scots, bench_startup
from .cases import RESULTS, abstraction_case, controller_build, controller_use, isolated, save_results, synthesis_case




#: the tables, in the order they run (`--only` picks some)
SECTIONS = ("abstraction", "synthesis", "controllers", "parallel", "growth", "lazy", "bdd", "scots", "startup")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks")
    parser.add_argument("--quick", action="store_true", help="smaller grids (about a minute)")
    parser.add_argument("--only", nargs="+", choices=SECTIONS, metavar="SECTION",
                        help=f"run these tables only ({', '.join(SECTIONS)}; default all)")
    parser.add_argument("--rounds", type=int, default=3,
                        help="rounds of the synthesis table, explicit and BDD alternating (default 3)")
    args = parser.parse_args(argv)
    wanted = set(args.only or SECTIONS)
    if args.rounds < 1:
        parser.error(f"--rounds must be at least 1, got {args.rounds}")
    loop_a, loop_b = "specs/borri2012_loop_a_coarse.ncs", "specs/borri2012_loop_b_coarse.ncs"
    grids = [(0.05, 1.0), (0.025, 0.5), (0.01, 0.5)] if not args.quick else [(0.1, 1.0), (0.05, 1.0), (0.025, 1.0)]

    if "abstraction" in wanted:
        print("abstraction of the coarse loop a (baseline: the bare vectorized flow pass over the same points)")
        print(f"{'grid':>12} {'inputs':>6} {'flow s':>8} {'arrays/flow':>11} {'bdd/flow':>9} "
              f"{'nodes intl':>11} {'nodes blkd':>11} {'peak MiB':>9}")
        abstraction = []
        for mu_x, mu_u in grids:
            r = isolated(abstraction_case, loop_a, mu_x, mu_u)
            abstraction.append(r)
            print(f"{'x'.join(map(str, r['grid'])):>12} {r['inputs']:>6} {r['flow_seconds']:>8.3f} "
                  f"{r['arrays_over_flow']:>11.2f} {r['bdd_build_over_flow']:>9.2f} {r['bdd_interleaved_nodes']:>11,} "
                  f"{r['bdd_blocked_nodes']:>11,} {r['peak_mib']:>9.0f}")
        save_results("abstraction", abstraction)

    if "synthesis" in wanted:
        print("\nsynthesis, BDD against explicit (baseline: the explicit backend, same run)")
        print(f"rounds: {args.rounds}, each backend in a fresh process; seconds the least of the rounds, "
              "bdd/expl the median of the per-round ratios, then their range")
        print(f"{'spec':>8} {'grid':>10} {'inputs':>6} {'explicit s':>10} {'bdd s':>8} {'bdd/expl':>8} {'rounds':>11} "
              f"{'expl MiB':>8} {'bdd MiB':>8} {'winning':>9}")
        sgrids = {loop_a: [(0.1, 1.0), (0.05, 1.0), (0.04, 1.0)], loop_b: [(0.1, 0.5), (0.05, 0.5), (0.04, 0.5)]}
        if args.quick:
            sgrids = {loop_a: [(0.1, 1.0), (0.05, 1.0)], loop_b: [(0.1, 0.5), (0.05, 0.5)]}
        # a Buchi game on a branching automaton: many spec paths per state (specs/pendulum_reach.ncs)
        games = [(spec, None, mu_x, mu_u) for spec, cases in sgrids.items() for mu_x, mu_u in cases]
        games.append(("specs/pendulum_reach.ncs", "swing", 0.1 if args.quick else 0.05, 1.0))
        synthesis = []
        for spec, name, mu_x, mu_u in games:
            # the backends alternate, round by round: this machine's speed drifts by up to 2x within
            # minutes, so a ratio is taken within a round, and the row gives the median of those
            runs = []
            for _ in range(args.rounds):
                e = isolated(synthesis_case, spec, mu_x, mu_u, "explicit", name)
                b = isolated(synthesis_case, spec, mu_x, mu_u, "bdd", name)
                assert (e["winning"], e["initial_winning"]) == (b["winning"], b["initial_winning"])
                runs.append((e, b))
            ratios = [b["synthesis_seconds"] / e["synthesis_seconds"] for e, b in runs]  # in round order
            ratio = statistics.median(ratios)
            e, b = (min((run[k] for run in runs), key=lambda r: r["synthesis_seconds"]) for k in (0, 1))
            synthesis.append({"explicit": e, "bdd": b, "bdd_over_explicit": ratio, "round_ratios": ratios,
                              "best_over_best": b["synthesis_seconds"] / e["synthesis_seconds"]})
            label = {loop_a: "a", loop_b: "b"}.get(spec, name)
            print(f"{label:>8} {'x'.join(map(str, e['grid'])):>10} {e['inputs']:>6} "
                  f"{e['synthesis_seconds']:>10.2f} {b['synthesis_seconds']:>8.2f} {ratio:>8.2f} "
                  f"{min(ratios):>5.2f}-{max(ratios):<5.2f} {e['peak_mib']:>8.0f} {b['peak_mib']:>8.0f} "
                  f"{e['winning']:>9,}")
        save_results("synthesis", synthesis)

    if "controllers" in wanted:
        print("\ncontrollers of the coarse loop b, saved and loaded in a fresh process: the BDD one answering")
        print("from its BDD against the explicit backend's table (baseline); peak net of loading the problem")
        print(f"{'inputs':>6} {'entries':>8} {'table MiB':>9} {'bdd MiB':>8} {'bdd/table':>9} {'nodes':>8} "
              f"{'table us/q':>10} {'bdd us/q':>9} {'export MiB':>10}")
        controllers = []
        with tempfile.TemporaryDirectory() as tmp:
            for mu_u in ((0.5, 0.25) if not args.quick else (0.5,)):
                use = {}
                for backend in ("explicit", "bdd"):
                    where = isolated(controller_build, loop_b, 0.05, mu_u, backend, f"{tmp}/{backend}{mu_u}")
                    use[backend] = isolated(controller_use, loop_b, 0.05, mu_u, where)
                t, b = use["explicit"], use["bdd"]
                assert t["answers"] == b["answers"]  # the same inputs at the same entries
                ratio = b["peak_mib"] / max(t["peak_mib"], 1e-9)
                controllers.append({"table": t, "bdd": b, "bdd_over_table": ratio})
                print(f"{t['inputs']:>6} {t['entries']:>8,} {t['peak_mib']:>9.1f} {b['peak_mib']:>8.1f} {ratio:>9.2f} "
                      f"{b['bdd_nodes'] or 0:>8,} {t['seconds_per_query'] * 1e6:>10.0f} "
                      f"{b['seconds_per_query'] * 1e6:>9.0f} {b['peak_after_export_mib']:>10.1f}")
        save_results("controllers", controllers)

    if "parallel" in wanted:
        print()  # the flow pass on a process pool and on Dask (baseline: serial, same run)
        parallel = isolated(bench_parallel.run, args.quick)
        bench_parallel.table(parallel)
        save_results("parallel", parallel)

    if "growth" in wanted:
        print()  # SCOTS's and SENSE's examples on the growth-bound model (baseline: the tool's figures)
        growth = bench_growth.run(args.quick)
        save_results("growth", growth)
    if "lazy" in wanted:
        print()  # on-the-fly synthesis: coarse loops (baseline: full synthesis), the paper's grids
        lazy = bench_lazy.run(args.quick)
        bench_lazy.table(lazy)
        save_results("lazy", lazy)
    if "bdd" in wanted:
        print()  # the growth-bound game of SCOTS's vehicle on BDDs (baseline: SCOTS's BDD engine)
        __import__("benchmarks.bench_bdd").bench_bdd.main()  # writes results/bdd.json
    if "scots" in wanted:
        print()  # faster than SCOTS: its binaries beside ncsbdd, alternating (baseline: SCOTS, same run)
        bench_scots.main(["--rounds", "1" if args.quick else "3"])  # writes results/scots.json
    if "startup" in wanted:
        print()  # start-up (baseline: python -c pass, same run)
        bench_startup.main(["--repeat", "5" if args.quick else "15"])  # writes results/startup.json
    print(f"\nwritten: {RESULTS}/, a .json per table run ({', '.join(s for s in SECTIONS if s in wanted)})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
