"""The `ncsbdd` command: a thin layer over the library."""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

from .errors import NcsbddError
from .memory import peak_memory_mb

__all__ = ["main"]


def _emit(data: dict, as_json: bool, title: str) -> None:
    if as_json:
        print(json.dumps(data, indent=1, default=_jsonable))
        return
    print(title)
    width = max(map(len, data), default=0)
    for key, value in data.items():
        if isinstance(value, (dict, list)) and len(str(value)) > 100:
            value = json.dumps(value, default=_jsonable)[:100] + " ... (--json for all)"
        elif isinstance(value, float):
            value = f"{value:.6g}"
        elif isinstance(value, int) and not isinstance(value, bool):
            value = f"{value:,}"
        print(f"  {key:<{width}}  {value}")


def _jsonable(value):
    import numpy as np
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"{type(value).__name__} is not JSON serializable")


def _refuse_overwrite(path: Path, force: bool, what: str) -> None:
    if path.exists() and not force:
        raise NcsbddError(f"{path} exists; not overwriting the {what} (pass --force to replace it)")


def _certificate(problem, epsilon: float | None = None, metric: str | None = None):
    """The Thm 5.4 certificate at the problem's own tau and mu_x (metric searched unless given)."""
    from .stability import certify, problem_certificate
    if epsilon is None and metric is None:
        return problem_certificate(problem)  # the one a simulation of this problem reads
    return certify(problem, epsilon=epsilon, metric=metric)


def cmd_check(args) -> int:
    from .problem import load
    problem = load(args.file)
    data = problem.summary()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        acc = problem.plant.flow_accuracy(problem.tau, problem.grid_x.mu)
    data.update({"flow_error": acc.error, "flow_error_ratio": acc.ratio, "substeps": acc.substeps,
                 "specs": list(problem.specs)})
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    if args.certify:
        data.update(_certificate(problem, args.epsilon, args.metric).to_dict())
    _emit(data, args.json, f"{args.file}: OK")
    return 0


def _model(args, problem):
    from .api import abstract
    from .errors import FlowWarning
    from .symbolic import SymbolicModel
    if getattr(args, "model", None):  # a saved model, refused unless it was made for this problem
        return SymbolicModel.load(args.model, problem)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", FlowWarning)
        model = abstract(problem, backend=args.backend, order=args.order, quiet=args.quiet,
                         workers=args.workers, scheduler=args.scheduler, dask_local=args.dask_local)
    for w in caught:  # ours as plain lines; any other warning goes on as it came
        if issubclass(w.category, FlowWarning):
            print(f"warning: {w.message}", file=sys.stderr)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return model


def cmd_abstract(args) -> int:
    from .problem import load
    problem = load(args.file)
    if args.save:
        _refuse_overwrite(Path(args.save), args.force, "saved model")
    model = _model(args, problem)
    data = model.summary()
    data["peak_memory_mb"] = peak_memory_mb()
    if args.save:
        model.save(args.save)
        data["saved"] = str(args.save)
    _emit(data, args.json, f"{args.file}: symbolic model")
    return 0


def cmd_synth(args) -> int:
    from .api import synthesize
    from .problem import load
    from .symbolic import GUARANTEE_KINDS
    problem = load(args.file)
    out = Path(args.out)
    _refuse_overwrite(out / "controller.json", args.force, "controller")
    if args.winning_out:
        _refuse_overwrite(Path(args.winning_out), args.force, "winning set")
    if args.lazy:
        return _synth_lazy(args, problem, out)
    model = _model(args, problem)
    ctrl = synthesize(model, args.spec, spec_precision=args.spec_precision, quiet=args.quiet)
    exact = model.abstraction == "growth_bound"
    if exact:  # an alternating simulation (DESIGN.md Sec. 4b): no certificate, no theta, none claimed
        certified, theta, guarantee = None, None, ctrl.theta_s
    else:
        cert = _certificate(problem)
        certified, theta = cert.certified, cert.theta
        guarantee = None if theta is None else theta + ctrl.theta_s
    ctrl.info.update({"certified": certified, "theta": theta, "guarantee": guarantee})
    ctrl.save(out)
    data = model.summary()
    data.update({"spec": ctrl.spec_name, "game": ctrl.kind, "spec_precision": ctrl.theta_s,
                 "winning": ctrl.winning, "initial_winning": ctrl.initial_winning,
                 "synthesis_seconds": ctrl.info["synthesis_seconds"],
                 "iterations": ctrl.info["iterations"], "controller_bdd_nodes": ctrl.bdd_nodes,
                 "certified": certified, "theta": theta, "guarantee": ctrl.info["guarantee"],
                 "guarantee_kind": GUARANTEE_KINDS[model.abstraction],
                 "controller": str(out), "peak_memory_mb": peak_memory_mb()})
    if args.winning_out:
        data["winning_out"] = str(ctrl.export_winning(args.winning_out))
    _emit(data, args.json, f"{args.file}: controller for {ctrl.spec_name}")
    if certified is False:
        print("note: the plant is not certified delta-GAS (ncsbdd check --certify): the controller is "
              "correct for the symbolic model, but no real-plant guarantee is established", file=sys.stderr)
    return 0


def _synth_lazy(args, problem, out: Path) -> int:
    """`synth --lazy`: the game decided on the fly from x0 (`--x0`, else the file's `x0`)."""
    from .api import synthesize
    ctrl = synthesize(problem, args.spec, spec_precision=args.spec_precision, quiet=args.quiet, lazy=True,
                      x0=args.x0, time_limit=args.time_limit)
    cert = _certificate(problem)
    theta = cert.theta
    ctrl.info.update({"certified": cert.certified, "theta": theta,
                      "guarantee": None if theta is None else theta + ctrl.theta_s})
    ctrl.save(out)
    info = ctrl.info
    data = {"verdict": info["verdict"], "explored_states": info["explored_states"], "depth": info["depth"],
            "seconds": info["seconds"], "peak_memory_mb": info["peak_memory_mb"], "flows": info["flows"],
            "spec": ctrl.spec_name, "game": ctrl.kind, "spec_precision": ctrl.theta_s,
            "x0": info["winning_x0"] if info["verdict"] == "winning" else None,
            "winning": ctrl.winning, "initial_winning": ctrl.initial_winning, "n_min": ctrl.n_min,
            "n_max": ctrl.n_max, "certified": cert.certified, "theta": theta, "guarantee": info["guarantee"],
            "controller": str(out)}
    if args.winning_out:
        data["winning_out"] = str(ctrl.export_winning(args.winning_out))
    _emit(data, args.json, f"{args.file}: on-the-fly synthesis of {ctrl.spec_name}")
    return 0


def cmd_simulate(args) -> int:
    from .api import simulate
    from .controller import Controller
    from .problem import load
    problem = load(args.file)
    ctrl = Controller.load(args.controller, problem)  # refused unless made for this problem
    if args.plot:
        _refuse_overwrite(Path(args.plot), args.force, "plot")
    report = simulate(problem, ctrl, runs=args.runs, seed=args.seed, x0=args.x0,
                      mode=args.mode, quiet=args.quiet)
    return _show_report(report, args, f"{args.file}: {args.runs} closed-loop runs")


def _show_report(report, args, title: str) -> int:
    data = report.summary(per_run=args.per_run)
    if args.plot:
        from .plot import plot_report
        plot_report(report, args.plot)
        data["plot"] = str(args.plot)
    _emit(data, args.json, title)
    return 0


def cmd_simulate_shared(args) -> int:
    from .controller import Controller
    from .problem import load
    from .simulate import simulate_shared
    if len(args.files) != len(args.controllers):
        raise NcsbddError(f"{len(args.files)} problem files but {len(args.controllers)} controllers: "
                          "give one controller folder per file, in the same order")
    problems = [load(f) for f in args.files]
    loops = [(p, Controller.load(c, p)) for p, c in zip(problems, args.controllers)]
    if args.plot:
        _refuse_overwrite(Path(args.plot), args.force, "plot")
    report = simulate_shared(loops, runs=args.runs, seed=args.seed, quiet=args.quiet,
                             bandwidth=args.bandwidth)
    return _show_report(report, args, f"{len(loops)} loops on one medium: {args.runs} runs")


def cmd_export(args) -> int:
    """`ncsbdd export DIR`: the controller saved in DIR as C, Python, .scs, a tree or a BDD,
    checked on every winning entry by the export itself."""
    from .controller import Controller
    from .controller.export import export
    suffix = {"c": ".c", "python": ".py", "scs": ".scs", "tree": ".tree.json", "bdd": ".bdd.npz"}[args.format]
    out = Path(args.out) if args.out else Path(args.dir) / f"export{suffix}"
    result = export(Controller.load(args.dir), args.format, out, rule=args.determinize, force=args.force)
    _emit(result.summary(), args.json, f"{args.dir}: exported as {args.format}")
    return 0 if result.mismatches == 0 else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ncsbdd", description="Symbolic controllers for networked control systems.")
    sub = parser.add_subparsers(dest="command", required=True)

    check = sub.add_parser("check", help="parse a problem file and print its sizes and timing")
    check.add_argument("file")
    check.add_argument("--json", action="store_true")
    check.add_argument("--certify", action="store_true", help="check delta-GAS and the Thm 5.4 bound")
    check.add_argument("--epsilon", type=float, default=None)
    check.add_argument("--metric", choices=["identity"], default=None,
                       help="check V = |x - y|^2/2 only (default: search a metric)")
    check.set_defaults(run=cmd_check)

    def model_options(p):
        p.add_argument("file")
        p.add_argument("--backend", choices=["bdd", "explicit"], default=None,
                       help="default: bdd, or explicit for a growth-bound plant (faster there; "
                            "bdd takes less memory)")
        p.add_argument("--order", choices=["interleaved", "blocked"], default=None,
                       help="concise model on BDDs: the variable order (default interleaved)")
        p.add_argument("--json", action="store_true")
        p.add_argument("--quiet", action="store_true", help="no progress bars")
        p.add_argument("--force", action="store_true", help="overwrite existing outputs")
        where = p.add_mutually_exclusive_group()  # where the flow pass runs (default: serially here)
        where.add_argument("--workers", type=int, default=None, metavar="K",
                           help="integrate the flows on K processes of this machine")
        where.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                           help="integrate on the Dask cluster of this scheduler (pip install 'ncsbdd[dask]')")
        where.add_argument("--dask-local", type=int, default=None, metavar="K",
                           help="integrate on a local Dask cluster of K worker processes")

    abstract = sub.add_parser("abstract", help="build the symbolic model")
    model_options(abstract)
    abstract.add_argument("--save", default=None, help="folder to save the model to")
    abstract.set_defaults(run=cmd_abstract)

    synth = sub.add_parser("synth", help="synthesize the maximal robust controller")
    model_options(synth)
    synth.add_argument("--spec", default=None)
    synth.add_argument("--spec-precision", type=float, default=None)
    synth.add_argument("--out", default="controller")
    synth.add_argument("--winning-out", default=None)
    synth.add_argument("--model", default=None, help="a model saved by `abstract --save` (instead of abstracting)")
    synth.add_argument("--lazy", action="store_true",
                       help="decide the game on the fly from x0 only (no model is built)")
    synth.add_argument("--x0", type=float, nargs="+", default=None,
                       help="with --lazy: the initial state (default: the file's x0)")
    synth.add_argument("--time-limit", type=float, default=None, metavar="S",
                       help="with --lazy: give up after S seconds (verdict 'unknown')")
    synth.set_defaults(run=cmd_synth)

    def simulation_options(p):
        p.add_argument("--runs", type=int, default=100)
        p.add_argument("--seed", type=int, default=0)
        p.add_argument("--plot", default=None)
        p.add_argument("--json", action="store_true")
        p.add_argument("--quiet", action="store_true")
        p.add_argument("--force", action="store_true")
        p.add_argument("--per-run", action="store_true", help="also list every run")

    sim = sub.add_parser("simulate", help="closed-loop simulation over a random network")
    sim.add_argument("file")
    sim.add_argument("--controller", required=True)
    sim.add_argument("--x0", type=float, nargs="+", default=None)
    sim.add_argument("--mode", choices=["symbolic", "requantize"], default=None,
                     help="concise controllers: track the symbolic state (default) or re-quantize each "
                          "block's first sample; a growth-bound controller always reads the plant")
    simulation_options(sim)
    sim.set_defaults(run=cmd_simulate)

    shared = sub.add_parser("simulate-shared", help="several loops on one medium and one CPU (paper Sec. 7)")
    shared.add_argument("files", nargs="+")
    shared.add_argument("--controllers", nargs="+", required=True, help="one folder per file, same order")
    shared.add_argument("--bandwidth", type=float, default=None, help="the medium's B_max (default: the files')")
    simulation_options(shared)
    shared.set_defaults(run=cmd_simulate_shared)

    exp = sub.add_parser("export", help="write a saved controller as C, Python, SCOTS .scs, a decision tree or a BDD")
    exp.add_argument("dir", help="a controller folder (ncsbdd synth --out)")
    exp.add_argument("--format", choices=["c", "python", "scs", "tree", "bdd"], required=True)
    exp.add_argument("--determinize", default=None,
                     choices=["first", "nearest-held", "min-norm", "most-shared", "none"],
                     help="one input per state by this rule (default: none, every enabled input, the tree "
                          "picks one per leaf; bdd: most-shared)")
    exp.add_argument("--out", default=None, help="the file to write (default DIR/export.<format>)")
    exp.add_argument("--json", action="store_true")
    exp.add_argument("--force", action="store_true", help="overwrite existing outputs")
    exp.set_defaults(run=cmd_export)
    return parser


def main(argv=None) -> int:
    """Entry point of the `ncsbdd` console script."""
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except NcsbddError as exc:
        print(f"ncsbdd {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a missing or unreadable file the user named
        print(f"ncsbdd {args.command}: error: {exc.filename or ''}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
