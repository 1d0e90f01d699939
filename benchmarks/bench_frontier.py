"""BDD fixed points by frontier against the full `among`, interleaved in one process (issue 25,
item 2; `fixpoint.touching`, `BddGrowthGame.restrict`).

    python -m benchmarks.bench_frontier growth SPEC [--rounds R] [--spec NAME] [--modes M,...]
    python -m benchmarks.bench_frontier concise SPEC [--mu-x X --mu-u U] [...]

Modes, run in the given order in one process, each on a fresh game:
  full        no `touching`, no restricted image (the baseline)
  care        the growth game's CPre image restricted to `among` (`BddGrowthGame.restrict`)
  front       every loop of `fixpoint.LOOPS` by frontier (`touching`)
  front+care  both
  default     the game as shipped (`frontier = ()`; `restrict` for persistence only)
Prints the seconds of fixed point + strategy of each run and asserts that every run gives the
same winning set, layers and controller (hashed as sorted tuples). The first run of a process
pays for lazily built arrays: give a warm-up mode first. Figures in benchmarks/README.md.
"""

from __future__ import annotations

import argparse
import hashlib
import time

import numpy as np


def _games(which: str, spec: str, name: str | None, mu_x: float | None, mu_u: float | None):
    """`(kind, make, solve)`: a fresh game of the problem, and its fixed point + strategy."""
    import ncsbdd as nb
    from ncsbdd.synthesis import fixpoint

    problem = nb.load(spec)
    if mu_x is not None:
        problem = problem.with_quantization(mu_x=mu_x, mu_u=mu_u)
    model = nb.abstract(problem, backend="bdd")
    auto = problem.specs[name or problem.spec or next(iter(problem.specs))]
    kind = auto.kind
    if which == "growth":
        from ncsbdd.growth.bdd import BddGrowthGame

        def make():
            return BddGrowthGame(model.arrays, problem, auto, problem.theta_s)

        def solve(game):
            win, layers = fixpoint.solve(game, kind)
            return win, layers, game.strategy(fixpoint.rules(layers, kind))
    else:
        from ncsbdd.synthesis.bdd import BddGame

        def make():
            return BddGame.build(model, auto, problem.theta_s)

        def solve(game):
            win, layers = fixpoint.solve(game, kind)
            return win, layers, fixpoint.strategy(game, layers, kind)
    return kind, make, solve


def _digest(game, out) -> str:
    """A hash of the winning set, layers and controller as sorted tuples."""
    mgr, vecs = game.manager, list(game.entry_vectors)
    h = hashlib.sha1()
    for s in [out[0], *out[1]]:
        h.update(np.ascontiguousarray(mgr.to_tuples(s, vecs)).tobytes())
    u = game.u if hasattr(game, "u") else game.model.vars.b_next
    h.update(np.ascontiguousarray(mgr.to_tuples(out[2], vecs + [u])).tobytes())
    return h.hexdigest()[:12]


def _load() -> str:
    with open("/proc/loadavg") as f:
        return f.read().split()[0]


def main(argv=None) -> None:
    from ncsbdd.synthesis import fixpoint

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("which", choices=("growth", "concise"))
    ap.add_argument("spec")
    ap.add_argument("--spec-name")
    ap.add_argument("--mu-x", type=float)
    ap.add_argument("--mu-u", type=float)
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--modes", default="full,front,full,front")
    args = ap.parse_args(argv)
    kind, make, solve = _games(args.which, args.spec, args.spec_name, args.mu_x, args.mu_u)
    print(f"{args.spec}: {kind}, load {_load()}", flush=True)
    ref = None
    for r in range(args.rounds):
        for mode in args.modes.split(","):
            game = make()
            if mode != "default":
                if "front" in mode:
                    game.frontier = fixpoint.LOOPS
                else:
                    game.touching = None
                if hasattr(game, "restrict"):
                    game.restrict = "care" in mode
            t0 = time.perf_counter()
            out = solve(game)
            seconds = time.perf_counter() - t0
            digest = _digest(game, out)
            assert ref is None or digest == ref, f"{mode}: a different controller"
            ref = digest
            print(f"round {r} {mode:10s} {seconds:8.3f} s  layers {len(out[1])}  load {_load()}", flush=True)


if __name__ == "__main__":
    main()
