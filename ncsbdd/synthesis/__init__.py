"""Synthesis of the maximal robust controller C* (DESIGN.md Sec. 6) on either backend."""

from __future__ import annotations

import time

import numpy as np

from ..controller import Controller
from ..errors import ParameterError, SpecError
from ..model import SymbolicModel
from .bdd import BddGame, solve_bdd
from .explicit import ExplicitGame, enabled_ranked, solve_explicit
from .product import Product, build_product, game_kind

__all__ = ["synthesize", "Product", "build_product", "game_kind", "solve_bdd", "solve_explicit",
           "BddGame", "ExplicitGame"]


def _resolve_spec(model: SymbolicModel, spec):
    problem = model.problem
    if spec is None:
        spec = problem.spec
        if spec is None:
            if len(problem.specs) == 1:
                spec = next(iter(problem.specs))
            else:
                raise SpecError("no specification given, and the problem does not name one "
                                f"(known: {', '.join(problem.specs) or 'none'})")
    if isinstance(spec, str):
        if spec not in problem.specs:
            raise SpecError(f"no specification named {spec!r}; known: {', '.join(problem.specs) or 'none'}")
        spec = problem.specs[spec]
    spec.validate()  # warns, naming them, of unreachable and blocking states
    return spec


def synthesize(model: SymbolicModel, spec=None, spec_precision: float | None = None,
               quiet: bool = True) -> Controller:
    """The maximal controller enforcing `spec` on `model`, whatever the hold counts do.

    Parameters
    ----------
    model : SymbolicModel
        Its backend ("bdd" or "explicit") solves the game.
    spec : Automaton or str, optional
        The automaton, or the name of one of the problem's specs; default the problem's.
    spec_precision : float, optional
        `theta_s`; default the problem's, else `mu_x`.
    quiet : bool
        No progress bars.

    Returns
    -------
    Controller
        With `info` holding `winning`, `initial_winning`, timings and iterations.
    """
    automaton = _resolve_spec(model, spec)
    theta_s = model.problem.theta_s if spec_precision is None else float(spec_precision)
    if not theta_s > 0:
        raise ParameterError("synthesize", "spec_precision", f"must be positive, got {theta_s}")
    kind = game_kind(automaton)
    t0 = time.perf_counter()
    product = build_product(model.problem, model.arrays, automaton, theta_s)
    if model.backend == "bdd":
        key, enabled, rank, iterations, nodes = _solve_with_bdds(model, product, kind, quiet)
    else:
        win, rank_all, game, iterations = solve_explicit(product, kind, quiet)
        enabled = enabled_ranked(game, win, rank_all)[win]
        key, rank, nodes = product.key[win], rank_all[win], None
    seconds = time.perf_counter() - t0
    arr = model.arrays
    xi_next = product.xi_next[product.lookup(key)]
    initial = np.flatnonzero(np.isin(key, product.key[product.initial]))
    paths = product.paths
    ctrl = Controller(model.problem.grid_x, model.problem.grid_u, arr.n_min, arr.n_max, kind,
                      automaton.name, tuple(automaton.states), paths.states, paths.length, paths.post,
                      key, enabled, rank, xi_next, initial, product.a0, theta_s, model.backend, nodes,
                      spec=automaton)
    ctrl.info.update({"synthesis_seconds": seconds, "iterations": iterations,
                      "product_states": int(product.in_range.sum()), "winning": ctrl.winning,
                      "initial_winning": ctrl.initial_winning})
    return ctrl


def _solve_with_bdds(model: SymbolicModel, product: Product, kind: str, quiet: bool):
    win, layers, game, iterations = solve_bdd(model, product, kind, quiet)
    mgr, v = model.manager, model.vars
    gx = model.problem.grid_x
    # rank 0 (all of a safety game): every successor winning; rank k: every successor below k
    controller, below = layers[0] & game.enabled(win), layers[0]
    for layer in layers[1:]:
        controller |= layer & game.enabled(below)
        below |= layer
    entry_vectors = (*v.state, game.p)

    def keys_of(rows: np.ndarray) -> np.ndarray:
        d = gx.dim
        xi = gx.flat(rows[:, :d] + gx.k_lo)
        return product.encode(rows[:, d + 2], xi, rows[:, d], rows[:, d + 1], rows[:, d + 3])

    key = np.unique(keys_of(mgr.to_tuples(win, entry_vectors)))
    rank = np.zeros(key.size, dtype=np.int64)
    for k, layer in enumerate(layers[1:], start=1):  # layer 0 is rank 0 already (all of it for safety)
        rank[np.searchsorted(key, keys_of(mgr.to_tuples(layer, entry_vectors)))] = k
    rows = mgr.to_tuples(controller, (*entry_vectors, v.b_next))
    enabled = np.zeros((key.size, model.arrays.n_u), dtype=bool)
    enabled[np.searchsorted(key, keys_of(rows[:, :-1])), rows[:, -1]] = True
    return key, enabled, rank, iterations, mgr.node_count(controller)
