"""Synthesis on the growth-bound model: the game of `game.py` (explicit) or `bdd.py` (BDDs)
through `synthesis/fixpoint.py`: a `GrowthController` (a table) or a `BddGrowthController`
(answered from the BDDs; its table, built on demand, is the explicit one's)."""

from __future__ import annotations

import time

import numpy as np

from ..errors import ParameterError
from ..memory import guard
from ..controller.growth import GrowthController, narrow_entries, narrow_rank, narrow_words, path_dtype
from ..growth.game import GrowthGame
from ..growth.model import growth_fingerprint
from ..progress import progress
from . import fixpoint
from .linear import LINEAR_KINDS, SOLVERS, frontier, solve_growth

__all__ = ["synthesize_growth"]


def synthesize_growth(model, automaton, theta_s: float, quiet: bool = True,
                      order: str | None = None, solver: str = "linear") -> GrowthController:
    """The maximal controller enforcing `spec` on a `GrowthModel` (DESIGN.md Sec. 4b).

    Parameters
    ----------
    model : GrowthModel
        Its `backend` ("explicit" or "bdd") solves the game.
    automaton : Automaton
    theta_s : float
        The precision of point labels.
    quiet : bool
        No progress bar.
    order : str, optional
        BDD backend: the variable order (`ncsbdd.growth.bdd.ORDERS`; default "factored").
    solver : str
        Explicit backend: "linear" (`synthesis.linear`, time linear in the transitions; safety
        and reach games) or "sweep" (`fixpoint.py`'s sweeping iterations, the reference).

    Returns
    -------
    GrowthController or BddGrowthController
        `info` holds `winning`, `initial_winning` (the winning domain), `synthesis_seconds`,
        `iterations`, `backend` (and for BDDs `bdd_nodes`: the controller's BDD before export).
    """
    problem, arrays = model.problem, model.arrays
    kind = automaton.kind
    entries = (len(automaton.states) + 1) * arrays.n_states
    backend = getattr(model, "backend", "explicit")
    t0 = time.perf_counter()
    meta = dict(grid_x=problem.grid_x, grid_u=problem.grid_u, ideal=arrays.ideal, n_min=arrays.n_min,
                n_max=arrays.n_max, kind=kind, spec=automaton, theta_s=theta_s, a0=problem.a0,
                fingerprint=growth_fingerprint(problem))
    if backend == "bdd":  # the sets stay BDDs: no array per entry until the table is asked for
        from ..controller.growth_bdd import BddGrowthController  # the BDD machinery only when asked for
        game, win, layers, pairs, iterations = _solve_bdd(model, automaton, theta_s, kind, quiet, order or "factored")
        ctrl = BddGrowthController(game, win, layers, pairs, **meta)
        nodes = game.mgr.node_count(pairs)
    else:
        guard(entries * 48 + arrays.n_states * 8 * (arrays.n_max + 1) * 2, "the growth-bound game of "
              f"{problem.name} ({entries:,} entries)", "coarsen mu_x or mu_u, or shrink X")
        idx, rank, words, path_bits, iterations = _solve_explicit(model, automaton, theta_s, kind, quiet, solver)
        ctrl = GrowthController(**meta, entries=idx, rank=rank, words=words, path_bits=path_bits)
        nodes = None
    seconds = time.perf_counter() - t0
    ctrl.info.update({"synthesis_seconds": seconds, "iterations": iterations,
                      "product_states": int(entries), "winning": ctrl.winning,
                      "initial_winning": ctrl.initial_winning, "abstraction": "growth_bound",
                      "backend": backend})
    if nodes is not None:
        ctrl.info["bdd_nodes"] = nodes
    return ctrl


def _solve_explicit(model, automaton, theta_s: float, kind: str, quiet: bool, solver: str = "linear"):
    """`(entries, rank, words, path_bits, iterations)` on the explicit game: by the linear-time
    solvers (`linear/`; safety and reach) or by sweeping `fixpoint.py` (`solver="sweep"`, the
    reference, and the games the linear solvers do not take yet)."""
    if solver not in SOLVERS:
        raise ParameterError("synthesize", "solver", f"expected one of {', '.join(SOLVERS)}, got {solver!r}")
    arrays = model.arrays
    game = GrowthGame(arrays, model.problem, automaton, theta_s)
    if solver == "linear" and kind in LINEAR_KINDS and frontier.takes(game):
        _drop_cell_index(arrays)  # the matched paths are made; the first-cell solver reads neither
    if solver == "linear" and kind in LINEAR_KINDS:
        bar = progress(desc=f"fixed point ({kind}, growth bound, linear)", quiet=quiet, unit="iter")
        win, rank, words, iterations = solve_growth(game, kind, bar.update)
        bar.close()
        idx = narrow_entries(np.flatnonzero(win), game.size)
        del win
        rank = rank[idx]
    else:
        win, layers, enabled, iterations = fixpoint.run(game, kind, f"fixed point ({kind}, growth bound)", quiet)
        rank = np.full(game.size, -1, dtype=np.int64)
        for k, layer in enumerate(layers):
            rank[layer.bits & (rank < 0)] = k
        idx = narrow_entries(np.flatnonzero(win.bits), game.size)
        rank, words = rank[idx], enabled.words[idx]
    rank = narrow_rank(rank)
    bounds = np.searchsorted(idx, np.arange(game.n_q + 2) * game.n_s)  # idx is sorted: a run per q
    most = max(len(st) for n in arrays.n_range for st in game.paths[n]["starts"])
    path_bits = np.zeros((idx.size, arrays.n_max - arrays.n_min + 1), dtype=path_dtype(most))
    for qq in range(game.n_q + 1):  # one spec state's run at a time: no (entries,) temporaries
        run = slice(bounds[qq], bounds[qq + 1])
        s = idx[run] - qq * game.n_s
        for n in arrays.n_range:
            info, matched, col = game.paths[n], game.matched[n], n - arrays.n_min
            for j, p in enumerate(info["starts"][qq]):
                bit = matched[p][s].astype(path_bits.dtype)
                bit <<= path_bits.dtype.type(j)
                path_bits[run, col] |= bit
    return idx, rank, narrow_words(words, arrays.n_u), path_bits, iterations


def _drop_cell_index(arrays) -> None:
    """Forget `GrowthArrays`' cached per-cell index arrays (`k_cells`, `r_index`: 8 bytes and
    more per cell), remade on first use, when the rest of the synthesis reads neither."""
    for name in ("_k_cells", "_r_index"):
        arrays.__dict__.pop(name, None)


def _solve_bdd(model, automaton, theta_s: float, kind: str, quiet: bool, order: str):
    """`(game, win, layers, pairs, iterations)` on BDDs (`bdd.BddGrowthGame`): the winning
    set, its layers and the controller's pairs `(q, x, b, u)`."""
    from ..growth.bdd import BddGrowthGame
    game = BddGrowthGame(model.arrays, model.problem, automaton, theta_s, order)
    bar = progress(desc=f"fixed point ({kind}, growth bound, bdd)", quiet=quiet, unit="iter")
    count = [0]

    def step() -> None:
        count[0] += 1
        bar.update()

    win, layers = fixpoint.solve(game, kind, step)
    bar.close()
    return game, win, layers, game.strategy(fixpoint.rules(layers, kind)), count[0]
