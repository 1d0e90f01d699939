"""One front door for both models (DESIGN.md Sec. 9): the import graph has no cycle, every option
is honoured or refused by name on each model, both models' controllers are `Controller`s and both
closed loops return a `Report` with the same common keys."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import ncsbdd as nb
from ncsbdd.errors import ParameterError
from ncsbdd.simulate import Report
from ncsbdd.simulate.report import ENDS
from conftest import LOOPS
from test_growth_simulate import problem as growth_problem

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "ncsbdd"


def _room(module: str) -> str:
    """A top-level module or first-level package of ncsbdd: `ncsbdd.spec.parser` -> `spec`."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _edges() -> dict[str, set[str]]:
    """room -> rooms it imports, every import statement counted (function bodies too)."""
    edges: dict[str, set[str]] = {}
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(ROOT).with_suffix("").parts
        module = ".".join(rel[:-1] if rel[-1] == "__init__" else rel)
        package = module.split(".") if rel[-1] == "__init__" else module.split(".")[:-1]
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = package[: len(package) - node.level + 1] if node.level else []
                head = ".".join(base + ([node.module] if node.module else []))
                targets = [head] + [f"{head}.{a.name}" for a in node.names]
            else:
                continue
            for target in targets:
                a, b = _room(module), _room(target)
                if target.startswith("ncsbdd") and a and b and a != b and (PACKAGE / b).exists() | (
                        PACKAGE / f"{b}.py").exists():
                    edges.setdefault(a, set()).add(b)
    return edges


def test_the_import_graph_between_rooms_has_no_cycle():
    edges = _edges()
    assert "synthesis" in edges["api"] and "growth" in edges["api"]  # the graph was read
    state: dict[str, int] = {}  # 1 on the stack, 2 done

    def visit(room: str, path: list[str]) -> None:
        state[room] = 1
        for nxt in sorted(edges.get(room, ())):
            assert state.get(nxt) != 1, f"import cycle: {' -> '.join(path + [room, nxt])}"
            if nxt not in state:
                visit(nxt, path + [room])
        state[room] = 2

    for room in sorted(edges):
        if room not in state:
            visit(room, [])
    # the models are siblings: neither imports the front door or the other's callers
    for low in ("growth", "model", "abstraction", "symbolic", "plant", "problem", "spec"):
        assert not edges.get(low, set()) & {"api", "cli", "synthesis", "controller", "simulate"}, low


@pytest.fixture(scope="module")
def growth():
    p = growth_problem(ideal=True)
    model = nb.abstract(p)
    return p, model, nb.synthesize(model, "box")


def test_growth_options_that_do_not_apply_are_refused_by_name(growth):
    p, model, ctrl = growth
    for option, value in (("order", "blocked"), ("reordering", True), ("workers", 2), ("dask_local", 1)):
        with pytest.raises(ParameterError, match=f"{option}: does not apply"):
            nb.abstract(p, **{option: value})
    with pytest.raises(ParameterError, match="lazy"):
        nb.synthesize(p, "box", lazy=True, x0=[0.0, 0.0])
    with pytest.raises(ParameterError, match="x0"):
        nb.synthesize(model, "box", x0=[0.0, 0.0])
    for option, value in (("mode", "requantize"), ("certificate", False), ("workers", 2),
                          ("spec", p.specs["home"])):
        with pytest.raises(ParameterError, match=f"{option}: does not apply"):
            nb.simulate(p, ctrl, runs=2, **{option: value})
    with pytest.raises(ParameterError, match="inputs: n: does not apply"):
        ctrl.inputs([0.0, 0.0], n=2)


@LOOPS
def test_concise_options_that_do_not_apply_are_refused_by_name(coarse_b):
    problem, ctrl = coarse_b
    for option, value in (("order", "factored"), ("time_limit", 1.0), ("x0", [0.5, 0.5])):
        with pytest.raises(ParameterError, match=f"{option}: does not apply"):
            nb.synthesize(problem, **{option: value})  # refused before any model is built
    with pytest.raises(ParameterError, match="u_next: a concise controller's entry"):
        ctrl.inputs([0.5, 0.5], u_prev=[0.0], n=2, spec_path="q0")


@LOOPS
def test_both_models_give_controllers_and_reports_of_one_kind(growth, coarse_b):
    p, model, gctrl = growth
    problem, cctrl = coarse_b
    assert isinstance(model, nb.SymbolicModel) and isinstance(gctrl, nb.Controller)
    assert isinstance(cctrl, nb.Controller) and not isinstance(gctrl, nb.ConciseController)
    for ctrl in (gctrl, cctrl):
        i = ctrl.initial_entry(int(np.ravel_multi_index(tuple(ctrl.initial_points()[0] - ctrl.grid_x.k_lo),
                                                        ctrl.grid_x.shape)))
        assert i >= 0 and ctrl.choose(i) in ctrl.enabled_inputs(i)
        assert ctrl.enabled_table.shape[1] == ctrl.grid_u.size
        assert repr(ctrl).startswith(type(ctrl).__name__) and "\n" not in repr(ctrl)
    g = nb.simulate(p, gctrl, runs=5, seed=1)
    c = nb.simulate(problem, cctrl, runs=5, seed=1, certificate=False)
    assert isinstance(g, Report) and isinstance(c, Report)
    gs, cs = g.summary(), c.summary()
    assert not set(Report.COMMON_KEYS) - set(gs) and not set(Report.COMMON_KEYS) - set(cs)
    assert gs["abstraction"] == "growth_bound" and cs["abstraction"] == "delta_gas"
    assert gs["certified"] is None and gs["theta"] is None and gs["guarantee"] == gctrl.theta_s
    assert cs["certified"] is False and cs["guarantee"] is None  # certificate=False: no guarantee
    assert set(gs["ends"]) | set(cs["ends"]) <= set(ENDS)


def test_a_growth_controller_reloads_as_a_controller(growth, tmp_path):
    p, _, ctrl = growth
    back = nb.Controller.load(ctrl.save(tmp_path / "c"), p)
    assert type(back) is type(ctrl)
    np.testing.assert_array_equal(back.enabled_table, ctrl.enabled_table)


def test_the_four_games_offer_the_written_protocol(growth, tiny_b):
    from ncsbdd.growth.bdd import BddGrowthGame
    from ncsbdd.growth.game import GrowthGame
    from ncsbdd.synthesis import BddGame, ExplicitGame, build_product
    from ncsbdd.synthesis.protocol import EntrySet, Game

    p, model, _ = growth
    spec = p.specs["box"]
    games = [GrowthGame(model.arrays, p, spec, 0.1), BddGrowthGame(model.arrays, p, spec, 0.1)]
    auto = nb.safe(tiny_b.plant.state_names, [-0.8, -0.8], [0.8, 0.8])
    games.append(ExplicitGame.build(build_product(tiny_b, nb.abstract(tiny_b, backend="explicit").arrays, auto, 0.25)))
    games.append(BddGame.build(nb.abstract(tiny_b, backend="bdd"), auto, 0.25))
    for game in games:
        assert isinstance(game, Game) and isinstance(game.close, EntrySet), type(game).__name__
        z = game.cpre(game.close, game.close)  # a safety step, restricted to `among`
        assert (z & ~game.close) == game.false  # nothing outside `among`


def test_every_public_name_resolves_and_import_ncsbdd_loads_nothing_heavy():
    import subprocess
    import sys

    assert all(getattr(nb, name) is not None for name in nb.__all__)
    assert callable(nb.simulate)  # the function, though a subpackage has its name
    code = ("import sys, ncsbdd; heavy = ('numpy', 'scipy', 'lark', 'dd', 'matplotlib', 'tqdm', 'networkx'); "
            "print(','.join(m for m in heavy if m in sys.modules))")
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert loaded == ""  # each name loads its module on first use (benchmarks/bench_startup.py)


def test_errors_cross_a_process_boundary_intact():
    import pickle

    from ncsbdd.errors import ProblemFileError, StoreError

    for err in (ParameterError("simulate", "runs", "must be positive"), StoreError("m/model.json", "edited"),
                ProblemFileError("expected '='", "f.ncs", 2, 5, "plant p {\n    state x in [0, 1\n}")):
        back = pickle.loads(pickle.dumps(err))  # as a worker process sends it back
        assert type(back) is type(err) and str(back) == str(err)


def test_synthesis_on_a_growth_plant_loads_none_of_the_concise_models_machinery(tmp_path):
    """`ncsbdd synth` on a growth-bound plant (explicit backend) imports only its own model: the
    concise model, its controllers, the closed loop, the on-the-fly solver and the BDD package
    stay unloaded (each package exports lazily, `ncsbdd.exports`)."""
    import subprocess
    import sys
    from test_growth_simulate import problem_text
    out, file = tmp_path / "ctrl", tmp_path / "lin.ncs"
    file.write_text(problem_text(ideal=True))
    code = ("import sys; from ncsbdd.cli import main; "
            f"rc = main(['synth', {str(file)!r}, '--out', {str(out)!r}, "
            "'--quiet']); "
            "concise = ('ncsbdd.model', 'ncsbdd.abstraction', 'ncsbdd.controller.concise', 'ncsbdd.simulate.closed_loop', "
            "'ncsbdd.simulate.driver', 'ncsbdd.synthesis.lazy', 'ncsbdd.synthesis.bdd', 'ncsbdd.synthesis.explicit', "
            "'ncsbdd.bdd', 'ncsbdd.stability.certificate', 'ncsbdd.simulate', 'ncsbdd.synthesis.linear.concise', "
            "'ncsbdd.synthesis.product', 'dd', 'scipy'); "
            "print(rc, ','.join(m for m in concise if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                          cwd=Path(__file__).resolve().parents[1])
    rc, _, loaded = done.stdout.strip().splitlines()[-1].partition(" ")
    assert rc == "0" and loaded == "", done.stdout + done.stderr
    assert nb.Controller.load(out).abstraction == "growth_bound"  # and the kind loads back on its own
