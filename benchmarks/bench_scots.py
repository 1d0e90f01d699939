"""Faster than SCOTS on its own examples (issue 25): SCOTS v0.2's binaries and ncsbdd side by side,
in the same run, alternating.

Per round and case: SCOTS's binary in an empty temporary folder (when `../shared/anchors/scots/`
holds it; it exits 1 when done), its "Elapsed time" lines (abstraction, synthesis), wall and
peak RSS from `/usr/bin/time -v`; then `ncsbdd synth FILE --out DIR` as a whole process (the
same measure); then, in a fresh process (the same bytecode cache), abstraction + synthesis
in-process with the default (linear-time) solver and with the sweeping reference
(`solver="sweep"`, the same controller asserted), and the bare vectorized RK4 pass over the
abstraction's own pairs (the flow floor).
The start-up baselines `python -c pass` and `python -c "import ncsbdd, numpy"` run in the same rounds:
whole-process figures are reported with and net of them. Figures are the median over rounds
(`--rounds`, default 3); every ratio is to a baseline of the same run, and the 1-minute load
average is recorded before and after each round.

The ncsbdd processes keep their modules' bytecode between runs (`_env`: as an installed package
has it, in a temporary `PYTHONPYCACHEPREFIX`, even where `PYTHONDONTWRITEBYTECODE` is set), after
one warm-up run per case; `synth_wall_cold` is the same command under `PYTHONDONTWRITEBYTECODE`
with no cache of ncsbdd's own: its modules compiled from source at each start. Peaks are net
of `python -c "import ncsbdd, numpy"` (`IMPORT`).

Run ``python -m benchmarks.bench_scots [--rounds R] [--no-sense] [--concise]``; it runs without
SCOTS's binaries (their columns are then empty). ``--concise`` adds the concise products'
games by the linear solver against the sweep (CPU seconds in one process, the same
controller asserted). Results: ``benchmarks/results/scots.json``.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .cases import isolated, save_results

ROOT = Path(__file__).resolve().parent.parent
#: SCOTS v0.2's binaries, built from its public sources (see its README)
SCOTS = (ROOT.parent / "shared" / "anchors" / "scots").resolve()
#: (case, problem file, SCOTS binary or None, the issue's bounds)
CASES = [
    ("vehicle", "specs/scots_vehicle.ncs", "vehicle"),
    ("dcdc", "specs/scots_dcdc.ncs", "dcdc"),
    ("sense_ncs", "specs/sense_vehicle_ncs.ncs", None),
]
TIME = "/usr/bin/time"


#: where the ncsbdd processes keep their bytecode (`PYTHONPYCACHEPREFIX`), made on first use
_PYCACHE: list[str] = []


def _env(cached: bool) -> dict:
    """The environment of a Python process of the benchmark: with `cached`, its modules' bytecode
    kept between runs (as an installed package has it: pip compiles on install) in a temporary
    folder, whatever `PYTHONDONTWRITEBYTECODE` says; else none written (a module without a
    `__pycache__`, as ncsbdd's in a working tree under `PYTHONDONTWRITEBYTECODE`, is compiled
    from source at each start)."""
    env = dict(os.environ)
    env.pop("PYTHONPYCACHEPREFIX", None)
    if cached:
        if not _PYCACHE:
            _PYCACHE.append(tempfile.mkdtemp(prefix="ncsbdd-pycache-"))
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = _PYCACHE[0]
    else:  # the installed packages' own __pycache__ still read (numpy's, lark's)
        env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def _timed(cmd: list[str], cwd: str, env: dict | None = None) -> dict:
    """Run `cmd` in `cwd`: wall seconds, peak RSS (MB, from `/usr/bin/time -v` when present, else
    None), exit status and output."""
    verbose = os.path.exists(TIME)
    full = [TIME, "-v", *cmd] if verbose else cmd
    t0 = time.perf_counter()
    proc = subprocess.run(full, cwd=cwd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    peak = None
    if verbose:
        m = re.search(r"Maximum resident set size \(kbytes\): (\d+)", proc.stderr)
        peak = int(m.group(1)) / 1024 if m else None
    return {"wall": wall, "peak_mb": peak, "rc": proc.returncode, "out": proc.stdout, "err": proc.stderr}


def scots_run(binary: str) -> dict | None:
    """SCOTS's example in an empty folder: its own abstraction and synthesis seconds, wall, peak."""
    path = SCOTS / binary
    if not path.is_file() or not os.access(path, os.X_OK):
        return None
    with tempfile.TemporaryDirectory() as tmp:
        r = _timed([str(path)], tmp)
    elapsed = [float(x) for x in re.findall(r"Elapsed time is ([0-9.eE+-]+) seconds", r["out"])]
    transitions = re.search(r"Number of transitions: (\d+)", r["out"])
    if r["rc"] not in (0, 1) or len(elapsed) < 2:
        raise RuntimeError(f"SCOTS {binary} exited {r['rc']}: {r['err'][-500:]}")
    return {"wall": r["wall"], "peak_mb": r["peak_mb"], "abstraction": elapsed[0], "synthesis": elapsed[1],
            "seconds": elapsed[0] + elapsed[1],
            "transitions": int(transitions.group(1)) if transitions else None}


def _ncsbdd() -> list[str]:
    """The `ncsbdd` command of this interpreter's environment."""
    script = Path(sys.executable).with_name("ncsbdd")
    return [str(script)] if script.exists() else [sys.executable, "-c", "from ncsbdd.cli import main; main()"]


def synth_run(spec: str, cached: bool = True) -> dict:
    """`ncsbdd synth FILE --out DIR --quiet` as a whole process (`_env`: bytecode cached or not)."""
    with tempfile.TemporaryDirectory() as tmp:
        r = _timed([*_ncsbdd(), "synth", str(ROOT / spec), "--out", f"{tmp}/ctrl", "--quiet"], tmp, _env(cached))
    if r["rc"] != 0:
        raise RuntimeError(f"ncsbdd synth {spec} exited {r['rc']}: {r['err'][-800:]}")
    return {"wall": r["wall"], "peak_mb": r["peak_mb"]}


def inprocess_run(spec: str) -> dict:
    """`inprocess_case` in a fresh process with the bytecode cache of the `synth` runs (`_env`):
    its clock then holds no compilation of ncsbdd's modules from source, which an installed
    package never pays (SCOTS's "Elapsed time" lines hold no loading of its binary either)."""
    saved = dict(os.environ)
    os.environ.clear()
    os.environ.update(_env(True))
    try:
        return isolated(inprocess_case, spec)
    finally:
        os.environ.clear()
        os.environ.update(saved)


def startup_run(code: str, cached: bool = True) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        return _timed([sys.executable, "-c", code], tmp, _env(cached))


#: the import baseline of the peak bounds: what a process that loads ncsbdd and numpy peaks at
IMPORT = "import ncsbdd, numpy"


def inprocess_case(spec: str) -> dict:
    """In a fresh process: load, abstraction and synthesis (default solver), then the sweeping
    reference on the same model (the same controller), and the bare RK4 pass over the
    abstraction's pairs; peak RSS net of the import."""
    import numpy as np

    import ncsbdd as nb
    from ncsbdd.growth.abstraction import _read_grid, free_coordinates
    from ncsbdd.synthesis.growth import synthesize_growth

    t_import = time.perf_counter()
    load, abstract, synthesize = nb.load, nb.abstract, nb.synthesize  # `import ncsbdd` defers these
    t_import = time.perf_counter() - t_import
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    t0 = time.perf_counter()
    problem = load(ROOT / spec)
    t1 = time.perf_counter()
    model = abstract(problem, backend="explicit")
    t2 = time.perf_counter()
    ctrl = synthesize(model)
    t3 = time.perf_counter()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024 - base
    automaton = problem.specs[ctrl.spec_name]
    t4 = time.perf_counter()
    sweep = synthesize_growth(model, automaton, ctrl.theta_s, solver="sweep")
    t5 = time.perf_counter()
    same = all(np.array_equal(getattr(ctrl, k), getattr(sweep, k)) for k in ("entries", "rank", "words", "path_bits"))
    if not same:
        raise AssertionError(f"{spec}: the linear and the sweeping solvers disagree")
    # the flow floor: plant.flow over every (read point, input) pair, once per step of the tube
    plant, gu = problem.plant, problem.grid_u
    points = _read_grid(problem, free_coordinates(plant))
    x = np.repeat(points, gu.size, axis=0)
    u = np.tile(gu.points(gu.all_k()), (points.shape[0], 1))
    t6 = time.perf_counter()
    for _ in range(model.arrays.steps):
        x = plant.flow(problem.tau, x, u)
    t7 = time.perf_counter()
    a = model.arrays
    return {"deferred_import": t_import, "load": t1 - t0, "abstraction": t2 - t1, "synthesis": t3 - t2, "seconds": t3 - t1,
            "sweep_synthesis": t5 - t4, "bare_flow": t7 - t6, "peak_mb_net": peak,
            "winning_domain": ctrl.initial_winning, "winning_entries": ctrl.winning,
            "iterations": ctrl.info["iterations"], "cells": a.n_x, "inputs": a.n_u,
            "transitions": model.transitions if hasattr(model, "transitions") else None}


#: the concise problems of the linear-against-sweep table (file, spec)
CONCISE = [("borri2012_loop_a_coarse", "track_a"), ("borri2012_loop_b_coarse", "track_b"),
           ("pendulum_safe", "stay"), ("pendulum_reach", "park"), ("pendulum_reach", "swing")]


def concise_case(name: str, spec: str) -> dict:
    """In a fresh process: the concise product's game by the sweep (the default, the baseline)
    and by the linear solver on one model, CPU seconds, the same controller asserted."""
    import numpy as np

    import ncsbdd as nb
    from ncsbdd.synthesis import synthesize_concise

    problem = nb.load(ROOT / "specs" / f"{name}.ncs")
    model = nb.abstract(problem, backend="explicit")
    out = {}
    for solver in ("sweep", "linear"):
        t = time.process_time()
        out[solver] = synthesize_concise(model, problem.specs[spec], problem.theta_s, solver=solver)
        out[f"{solver}_cpu"] = time.process_time() - t
    a, b = out["linear"], out["sweep"]
    if not (np.array_equal(a.key, b.key) and np.array_equal(a.rank, b.rank) and np.array_equal(a.table, b.table)):
        raise AssertionError(f"{name} {spec}: the linear and the sweeping solvers disagree")
    return {"problem": name, "spec": spec, "game": a.kind, "iterations": a.info["iterations"],
            "winning": a.winning, "sweep_cpu": out["sweep_cpu"], "linear_cpu": out["linear_cpu"],
            "linear_over_sweep": out["linear_cpu"] / out["sweep_cpu"]}


def _median(rows: list[dict], key: str):
    vals = [r[key] for r in rows if r is not None and r.get(key) is not None]
    return statistics.median(vals) if vals else None


def run(rounds: int = 3, sense: bool = True) -> dict:
    cases = [c for c in CASES if sense or c[2] is not None]
    data = {name: {"scots": [], "synth": [], "synth_cold": [], "inprocess": []} for name, _, _ in cases}
    startup = {"pass": [], "import": []}
    for _, spec, _ in cases:  # the bytecode cache and the parser's tables, once before the rounds
        synth_run(spec)
    loads = [os.getloadavg()]
    for _ in range(rounds):  # alternate the tools inside each round
        startup["pass"].append(startup_run("pass"))
        startup["import"].append(startup_run(IMPORT))
        for name, spec, binary in cases:
            if binary:
                data[name]["scots"].append(scots_run(binary))
            data[name]["synth"].append(synth_run(spec))
            data[name]["synth_cold"].append(synth_run(spec, cached=False))
            data[name]["inprocess"].append(inprocess_run(spec))
        loads.append(os.getloadavg())
    out = {"rounds": rounds, "scots_present": (SCOTS / "vehicle").is_file(),
           "load_average": [round(x[0], 2) for x in loads],  # 1-minute, before and after each round
           "python_pass_wall": _median(startup["pass"], "wall"),
           "import": IMPORT, "import_wall": _median(startup["import"], "wall"),
           "import_peak_mb": _median(startup["import"], "peak_mb"), "cases": {}}
    for name, spec, binary in cases:
        d = data[name]
        row = {"spec": spec, "rounds": {k: [{kk: vv for kk, vv in r.items() if kk not in ("out", "err")}
                                            if r else None for r in v] for k, v in d.items()}}
        ip = d["inprocess"]
        for key in ("deferred_import", "load", "abstraction", "synthesis", "seconds", "sweep_synthesis", "bare_flow",
                    "peak_mb_net"):
            row[key] = _median(ip, key)
        for key in ("winning_domain", "winning_entries", "iterations", "cells", "inputs", "transitions"):
            row[key] = ip[-1][key]
        row["synth_wall"] = _median(d["synth"], "wall")
        row["synth_wall_cold"] = _median(d["synth_cold"], "wall")
        row["synth_peak_mb"] = _median(d["synth"], "peak_mb")
        if out["import_peak_mb"] is not None and row["synth_peak_mb"] is not None:
            row["synth_peak_mb_net"] = row["synth_peak_mb"] - out["import_peak_mb"]
        row["abstraction_over_flow"] = row["abstraction"] / row["bare_flow"]
        row["linear_over_sweep"] = row["synthesis"] / row["sweep_synthesis"]
        if d["scots"] and d["scots"][0] is not None:
            for key in ("wall", "peak_mb", "abstraction", "synthesis", "seconds", "transitions"):
                row[f"scots_{key}"] = _median(d["scots"], key)
            row["wall_over_scots"] = row["synth_wall"] / row["scots_wall"]
            row["wall_cold_over_scots"] = row["synth_wall_cold"] / row["scots_wall"]
            if row.get("synth_peak_mb_net") is not None and row["scots_peak_mb"]:
                row["peak_net_over_scots"] = row["synth_peak_mb_net"] / row["scots_peak_mb"]
            row["inprocess_over_scots"] = row["seconds"] / row["scots_seconds"]
            row["abstraction_over_scots"] = row["abstraction"] / row["scots_abstraction"]
        out["cases"][name] = row
    return out


def table(out: dict) -> None:
    print(f"start-up: python -c pass {out['python_pass_wall']:.2f} s, {out['import']} {out['import_wall']:.2f} s "
          f"wall, {out['import_peak_mb'] or 0:.0f} MB (median of {out['rounds']} rounds); load average "
          f"{' '.join(str(x) for x in out['load_average'])}")
    print(f"{'case':>10} {'abstr s':>8} {'synth s':>8} {'sweep s':>8} {'lin/swp':>7} {'abs/flow':>8} "
          f"{'wall s':>7} {'cold s':>7} {'MB net':>7} {'SCOTS abs+syn':>14} {'SCOTS wall':>10} {'SCOTS MB':>8} "
          f"{'inproc/S':>8} {'wall/S':>7} {'cold/S':>7} {'MB/S':>5} {'winning':>9}")
    for name, r in out["cases"].items():
        s = (f"{r['scots_abstraction']:.2f}+{r['scots_synthesis']:.3f}" if "scots_seconds" in r else "-")
        print(f"{name:>10} {r['abstraction']:>8.3f} {r['synthesis']:>8.3f} {r['sweep_synthesis']:>8.3f} "
              f"{r['linear_over_sweep']:>7.2f} {r['abstraction_over_flow']:>8.2f} {r['synth_wall']:>7.2f} "
              f"{r['synth_wall_cold']:>7.2f} {r.get('synth_peak_mb_net') or 0:>7.0f} {s:>14} "
              f"{r.get('scots_wall') or 0:>10.2f} {r.get('scots_peak_mb') or 0:>8.0f} "
              f"{r.get('inprocess_over_scots') or 0:>8.2f} {r.get('wall_over_scots') or 0:>7.2f} "
              f"{r.get('wall_cold_over_scots') or 0:>7.2f} {r.get('peak_net_over_scots') or 0:>5.2f} "
              f"{r['winning_domain']:>9,}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_scots")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--no-sense", action="store_true", help="only SCOTS's two examples")
    parser.add_argument("--concise", action="store_true", help="also the concise products: linear against sweep")
    args = parser.parse_args(argv)
    if not shutil.which(TIME) and not os.path.exists(TIME):
        print("(no /usr/bin/time: whole-process peaks are not measured)")
    out = run(args.rounds, not args.no_sense)
    table(out)
    if args.concise:
        print(f"\n{'concise problem':>24} {'spec':>8} {'game':>7} {'iter':>5} {'winning':>10} {'sweep s':>8} "
              f"{'linear s':>8} {'lin/swp':>7}   (CPU seconds, one process)")
        out["concise"] = [isolated(concise_case, name, spec) for name, spec in CONCISE]
        for r in out["concise"]:
            print(f"{r['problem']:>24} {r['spec']:>8} {r['game']:>7} {r['iterations']:>5} {r['winning']:>10,} "
                  f"{r['sweep_cpu']:>8.2f} {r['linear_cpu']:>8.2f} {r['linear_over_sweep']:>7.2f}")
    print(f"results: {save_results('scots', out)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
