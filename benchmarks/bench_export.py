"""Benchmark of the exports (issue 26): how small a controller gets, checked on every entry.

For each case (SCOTS's vehicle, the coarse loops a and b, SENSE's NCS vehicle) the controller
is synthesized (explicit backend), then measured in one process: the maximal controller as a
packed table (the baseline every size is a ratio to) and as a BDD over the same coordinates
(sifted), the BDD of the determinized controller (`most-shared`, sifted), the exact decision
tree (nodes, bytes of its arrays, seconds; beside it the greedy tree without the lookahead,
`lookahead=0`) and the compiled C object (`size`: text + data + bss; on the
concise model it includes the winning-key table of the state update). Every representation is
written by `export` and read back by it (the BDD loaded, the tree parsed, the C compiled with
`-Werror` and called through ctypes on every row, the Python module imported and called on
every row, the `.scs` parsed): `mismatches` counts the winning entries where it answers
otherwise than the library.

The vehicle also reads SCOTS's own `vehicle.scs` (anchors): its cells against our winning
domain less the target, its input at each cell against our maximal controller; and runs it in
the closed loop (1000 runs). With `--dtcontrol PYTHON` (a Python with dtControl 2.1.15) it runs
dtControl's `cart` on SCOTS's file and on ours. The coarse loop a runs its generated C in the
closed loop (1000 runs) and times a query of the C beside the table's and the BDD
controller's.

Run ``python -m benchmarks.bench_export [--quick] [--dtcontrol PYTHON]`` (quick: the vehicle
and loop a, 100 runs); the figures go to ``benchmarks/results/export.json``. Mirrors
``tests/test_export.py``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from .cases import save_results

ROOT = Path(__file__).resolve().parent.parent
SCOTS_FILE = Path("/work/shared/anchors/scots/vehicle.scs")
CASES = ["specs/scots_vehicle.ncs", "specs/borri2012_loop_a_coarse.ncs", "specs/borri2012_loop_b_coarse.ncs",
         "specs/sense_vehicle_ncs.ncs"]
#: dtControl 2.1.15 on SCOTS's vehicle.scs, `cart` and `minnorm` presets (issue 26, this machine)
DTCONTROL_SCOTS_NODES = 13_235

_DTC_SHIM = """import sys, pkg_resources
# dtControl 2.1.15 asks pkg_resources for its own version, which fails on this machine's
# setuptools; the shim answers it (the tool itself runs unchanged)
pkg_resources.require = lambda *a, **k: [type("V", (), {"version": "2.1.15"})()]
from dtcontrol.cli import main
sys.argv = ["dtcontrol"] + sys.argv[1:]
main()
"""


def _timed(fn):
    t = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t


def export_case(spec: str, out: Path, runs: int, dtcontrol: str | None) -> dict:
    import ncsbdd as nb
    from ncsbdd.controller.export import choose, export, maximal_bdd, table
    from ncsbdd.controller.tree import build_tree

    problem = nb.load(ROOT / spec)
    ctrl, t_synth = _timed(lambda: nb.synthesize(nb.abstract(problem, backend="explicit")))
    tab = table(ctrl)
    name = Path(spec).stem
    row = {"spec": spec, "synthesis_seconds": t_synth, "entries": tab.entries, "rows": tab.rows,
           "coords": list(tab.names), "inputs": tab.grid_u.size,
           "enabled_per_row": float(tab.enabled.sum(axis=1).mean()), "table_bytes": tab.nbytes}
    row["maximal_bdd_nodes"], row["maximal_bdd_seconds"] = _timed(lambda: maximal_bdd(tab))
    r = export(ctrl, "bdd", out / f"{name}.bdd.npz", rule="most-shared", force=True)
    row.update(det_bdd_nodes=r.nodes, det_bdd_bytes=r.bytes, det_bdd_mismatches=r.mismatches,
               det_bdd_seconds=r.info["seconds"])
    tree, row["tree_seconds"] = _timed(lambda: build_tree(tab.x, tab.enabled, tab.names))
    # the greedy alone (no lookahead), for comparison
    greedy, row["tree_greedy_seconds"] = _timed(lambda: build_tree(tab.x, tab.enabled, tab.names, lookahead=0))
    row["tree_greedy_nodes"] = greedy.nodes
    for fmt, suffix in (("tree", ".tree.json"), ("c", ".c"), ("python", ".py")):
        r = export(ctrl, fmt, out / f"{name}{suffix}", force=True, tree=tree)
        row[f"{fmt}_mismatches"] = r.mismatches
        row[f"{fmt}_bytes"] = r.bytes
        if fmt == "c":
            row["c_object_bytes"] = r.info["object_bytes"]
    row.update(tree_nodes=tree.nodes, tree_inner=tree.inner, tree_depth=tree.depth, tree_array_bytes=tree.nbytes)
    # the same tree on determinized labels, for comparison
    pick = choose(tab, "most-shared")
    one = np.zeros_like(tab.enabled)
    one[np.arange(tab.rows), pick] = True
    row["tree_most_shared_nodes"] = build_tree(tab.x, one, tab.names).nodes
    for key in ("maximal_bdd_nodes", "det_bdd_nodes", "tree_nodes"):
        row[f"{key}_over_rows"] = row[key] / tab.rows
    for key in ("det_bdd_bytes", "tree_array_bytes", "c_object_bytes"):
        row[f"{key}_over_table"] = row[key] / tab.nbytes

    if name == "scots_vehicle":
        r = export(ctrl, "scs", out / f"{name}.scs", force=True)
        row.update(scs_bytes=r.bytes, scs_mismatches=r.mismatches)
        row.update(_scots_reading(problem, ctrl, tab, runs))
        row["dtcontrol_scots_nodes_issue"] = DTCONTROL_SCOTS_NODES
        row["tree_over_dtcontrol"] = tree.nodes / DTCONTROL_SCOTS_NODES
        row["tree_at_most_half_dtcontrol"] = tree.nodes <= DTCONTROL_SCOTS_NODES // 2
        if dtcontrol:
            # on SCOTS's file (one input a cell) and on ours (every enabled input: its
            # MaxFreq determinizer applies)
            row["dtcontrol"] = {"scots_file": _dtcontrol(dtcontrol, SCOTS_FILE),
                                "ours": _dtcontrol(dtcontrol, out / f"{name}.scs", ("cart", "maxfreq"))}
    if name == "borri2012_loop_a_coarse":
        row.update(_loop_a_in_the_loop(problem, ctrl, tab, out, runs))
    return row


def _scots_reading(problem, ctrl, tab, runs: int) -> dict:
    """SCOTS's own vehicle.scs against our controller, and in the closed loop."""
    from ncsbdd.api import simulate
    from ncsbdd.controller import scots
    from ncsbdd.controller.export import in_the_loop

    if not SCOTS_FILE.exists():
        return {"scots_file": "absent"}
    sc = scots.read_scs(SCOTS_FILE)
    ours = tab.grid_x.flat(tab.x + tab.grid_x.k_lo)
    # the cells inside the target [9, 9.5] x [0, 0.5] (as tests/test_growth.py counts them)
    pts = tab.grid_x.points(tab.x + tab.grid_x.k_lo)[:, :2]
    in_target = np.all((pts - 0.1 >= [9 - 1e-9, -1e-9]) & (pts + 0.1 <= [9.5 + 1e-9, 0.5 + 1e-9]), axis=1)
    cells_match = bool(np.array_equal(np.sort(ours[~in_target]), sc.cells))
    order = np.argsort(ours)
    at = np.searchsorted(ours[order], sc.cells)
    rows = order[np.minimum(at, ours.size - 1)]
    enabled = tab.enabled[rows] & (ours[rows] == sc.cells)[:, None]
    scots_in_ours = int(np.sum((sc.inputs & enabled).any(axis=1)))
    out = {"scots_cells": int(sc.cells.size), "our_cells": int(ours.size), "target_cells": int(in_target.sum()),
           "scots_cells_are_ours_less_target": cells_match, "scots_input_enabled_by_ours": scots_in_ours,
           "scots_inputs_per_cell": float(sc.inputs.sum(axis=1).mean())}
    looped = in_the_loop(ctrl, sc, tab)
    report, secs = _timed(lambda: simulate(problem, looped, runs=runs, seed=0))
    s = report.summary()
    # the cells where the library answered (SCOTS has no input there): all in the target?
    fallback = np.array(sorted(looped.__dict__.get("_fallback_cells", ())), dtype=np.int64)
    out.update(scots_closed_loop_runs=s["runs"], scots_closed_loop_violations=s["violations"],
               scots_closed_loop_reached=s.get("reached"), scots_closed_loop_seconds=secs,
               scots_fallback_cells=int(fallback.size),
               scots_fallback_cells_in_target=bool(np.isin(fallback, ours[in_target]).all()))
    return out


def _dtcontrol(python: str, scs: Path, presets=("cart",)) -> dict:
    """dtControl's presets on a `.scs` (in a scratch folder): node counts and seconds of each."""
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        shutil.copy(scs, tmp / "controller.scs")
        (tmp / "run_dtc.py").write_text(_DTC_SHIM)
        t = time.perf_counter()
        done = subprocess.run([python, "run_dtc.py", "--input", "controller.scs", "--use-preset", *presets],
                              cwd=tmp, capture_output=True, text=True, timeout=3600)
        secs = time.perf_counter() - t
        try:
            found = json.loads((tmp / "benchmark.json").read_text())["controller"]["classifiers"]
        except (OSError, KeyError, ValueError):
            return {"error": done.stderr[-500:], "seconds": secs}
        return {name: {"nodes": c["stats"]["nodes"], "inner": c["stats"]["inner nodes"], "time": c["time"]}
                for name, c in found.items()}


def _loop_a_in_the_loop(problem, ctrl, tab, out: Path, runs: int) -> dict:
    """The generated C in the closed loop, and the time of one query beside the library's."""
    import ncsbdd as nb
    from ncsbdd.api import simulate
    from ncsbdd.controller import codegen
    from ncsbdd.controller.export import in_the_loop

    lib = codegen.compile_c(out / "borri2012_loop_a_coarse.c", out / ".borri2012_loop_a_coarse.so")
    report, secs = _timed(lambda: simulate(problem, in_the_loop(ctrl, lib, tab), runs=runs, seed=0))
    s = report.summary()
    res = {"c_closed_loop_runs": s["runs"], "c_closed_loop_violations": s["violations"],
           "c_closed_loop_seconds": secs}
    base = simulate(problem, ctrl, runs=runs, seed=0).summary()
    res["library_closed_loop_violations"] = base["violations"]
    rng = np.random.default_rng(0)
    idx = rng.choice(tab.rows, 2000, replace=False)
    # per query: the C through ctypes (one call each), the C over a batch (one call), the
    # table controller's choose, the BDD controller's choose (one cofactor walk)
    rows = [tab.x[i] for i in idx]
    _, t_c = _timed(lambda: [lib.control(r) for r in rows])
    x_all = np.ascontiguousarray(tab.x, dtype=np.int32)
    _, t_batch = _timed(lambda: lib.control_all(x_all))
    _, t_table = _timed(lambda: [ctrl.choose(int(i)) for i in idx])
    bdd = nb.synthesize(nb.abstract(problem, backend="bdd"))
    assert np.array_equal(bdd.key, ctrl.key)
    few = idx[:200]
    _, t_bdd = _timed(lambda: [bdd.choose(int(i)) for i in few])
    res.update(c_ctypes_us=1e6 * t_c / idx.size, c_batch_us=1e6 * t_batch / tab.rows,
               table_choose_us=1e6 * t_table / idx.size, bdd_choose_us=1e6 * t_bdd / few.size,
               bdd_controller_nodes=bdd.bdd_nodes)
    return res


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_export")
    parser.add_argument("--quick", action="store_true", help="the vehicle and loop a, 100 runs")
    parser.add_argument("--runs", type=int, default=None)
    parser.add_argument("--dtcontrol", default=None, metavar="PYTHON",
                        help="a Python interpreter with dtControl 2.1.15 installed")
    parser.add_argument("--out", default=None, help="folder for the exported files (default: a scratch folder)")
    args = parser.parse_args(argv)
    runs = args.runs or (100 if args.quick else 1000)
    cases = CASES[:2] if args.quick else CASES
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.out or tmp)
        out.mkdir(parents=True, exist_ok=True)
        rows = []
        for spec in cases:
            row = export_case(spec, out, runs, args.dtcontrol)
            rows.append(row)
            print(json.dumps(row, default=float))
    save_results("export", rows)
    head = ("case", "entries", "rows", "table B", "max BDD", "det BDD", "tree", "tree s", "greedy tree", "tree B",
            "C obj B", "mismatches")
    print(" | ".join(head))
    for r in rows:
        mism = sum(r[k] for k in r if k.endswith("_mismatches"))
        print(" | ".join(str(v) for v in (Path(r["spec"]).stem, r["entries"], r["rows"], r["table_bytes"],
                                          r["maximal_bdd_nodes"], r["det_bdd_nodes"], r["tree_nodes"],
                                          f"{r['tree_seconds']:.1f}", r["tree_greedy_nodes"],
                                          r["tree_array_bytes"], r["c_object_bytes"], mism)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
