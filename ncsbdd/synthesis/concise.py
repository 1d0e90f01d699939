"""Synthesis on the concise model (DESIGN.md Sec. 6), either backend, and on the fly (`lazy/`):
the controllers of `ncsbdd.synthesize` for a concise plant."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np

from ..controller.concise import BddController, ChoiceController, ConciseController, TableController
from ..entries import decode_entry
from ..errors import ParameterError
from ..fingerprint import fingerprint
from ..progress import progress
from . import fixpoint
from .linear import CONCISE_KINDS, SOLVERS, solve_concise

if TYPE_CHECKING:
    from .bdd import BddGame

__all__ = ["synthesize_concise", "synthesize_lazy"]


def synthesize_concise(model, automaton, theta_s: float, quiet: bool = True,
                       solver: str = "sweep") -> ConciseController:
    """The maximal controller enforcing `automaton` on a concise model (DESIGN.md Sec. 6);
    `ncsbdd.synthesize` documents the parameters and what `info` holds.

    `solver` (explicit backend): "sweep" (`fixpoint.py` on bit sets of inputs, the default:
    on the shipped problems a few iterations of 64 inputs to a word beat counting per input,
    `benchmarks/README.md`) or "linear" (`linear.ConciseSolver`, each pair and input touched
    once; safety, reach and Buchi games)."""
    if solver not in SOLVERS:
        raise ParameterError("synthesize", "solver", f"expected one of {', '.join(SOLVERS)}, got {solver!r}")
    kind = automaton.kind
    t0 = time.perf_counter()
    # each backend's game loads where it is chosen: one synthesis loads the other's machinery not
    if model.backend == "bdd":  # the product as BDDs, never enumerated
        from .bdd import BddGame

        game = BddGame.build(model, automaton, theta_s)
        product = game.product
    else:
        from .explicit import ExplicitGame
        from .product import build_product

        product = build_product(model.problem, model.arrays, automaton, theta_s)
        game = ExplicitGame.build(product)
    if model.backend == "explicit" and solver == "linear" and kind in CONCISE_KINDS:
        bar = progress(desc=f"fixed point ({kind}, explicit, linear)", quiet=quiet, unit="iter")
        rank_all, bits, iterations = solve_concise(game, kind, bar.update)
        bar.close()
    else:
        win, layers, enabled, iterations = fixpoint.run(game, kind, f"fixed point ({kind}, {model.backend})", quiet)
    if model.backend == "bdd":
        key, rank, representation = _bdd_entries(game, layers, enabled)
        xi_next, tube_end, initial_entries = _per_entry(product, key)
        product_states = game.product_states()
    else:
        if solver == "linear" and kind in CONCISE_KINDS:
            win_bits = rank_all >= 0
        else:
            win_bits = win.bits
            rank_all = np.full(product.size, -1, dtype=np.int64)
            for k, layer in enumerate(layers):
                rank_all[layer.bits] = k
            bits = enabled.bits
        key, rank = product.key[win_bits], rank_all[win_bits].astype(INDEX)
        representation = {"table": bits[win_bits]}
        idx = product.lookup(key)
        xi_next, tube_end = product.xi_next[idx].astype(INDEX), product.tube_end[idx].astype(INDEX)
        initial_entries = np.flatnonzero(np.isin(key, product.key[product.initial]))
        product_states = int(product.in_range.sum())
    seconds = time.perf_counter() - t0
    one_row, one_rows = np.zeros(0, INDEX), np.zeros((0, product.arrays.n_u), np.int32)
    if 1 in model.holds:  # the successor with N' = 1 starts at F(x_N, u): keep the rows F(x_N, .)
        ends, one_row = _unique_inverse(tube_end, product.arrays.n_x)
        one_rows = product.arrays.step[ends]
    paths = product.paths
    fields = dict(grid_x=model.problem.grid_x, grid_u=model.problem.grid_u, n_min=model.n_min,
                  n_max=model.n_max, kind=kind, spec_name=automaton.name, spec_states=tuple(automaton.states),
                  path_states=paths.states, path_length=paths.length, post=paths.post, key=key, rank=rank,
                  xi_next=xi_next, one_row=one_row, one_rows=one_rows, initial_entries=initial_entries,
                  a0=product.a0, theta_s=theta_s, backend=model.backend,
                  fingerprint=fingerprint(model.problem), spec=automaton, **representation)
    ctrl = (BddController if model.backend == "bdd" else TableController)(**fields)
    ctrl.info.update({"synthesis_seconds": seconds, "iterations": iterations,
                      "product_states": product_states, "winning": ctrl.winning,
                      "initial_winning": ctrl.initial_winning})
    return ctrl


def synthesize_lazy(problem, automaton, theta_s: float, quiet: bool = True, x0=None,
                    time_limit: float | None = None) -> ChoiceController:
    """On-the-fly synthesis of the concise game from `x0` only (`synthesis.lazy`)."""
    from .lazy import solve_lazy

    result = solve_lazy(problem, automaton, theta_s, x0=x0, quiet=quiet, time_limit=time_limit)
    ctrl = result.controller
    ctrl.info.update(result.summary())
    ctrl.info.update({"synthesis_seconds": result.seconds, "winning": ctrl.winning,
                      "initial_winning": ctrl.initial_winning})
    return ctrl


#: winning entries decoded at a time for their per-entry data (`_per_entry`)
ENTRY_CHUNK = 1 << 21
#: the controller's per-entry indices (ranks, next grid points, rows of the N' = 1 table): every
#: one is below 2**31, and 31.7 M entries (loop b at mu_u 0.05) hold 0.5 GB less than as int64
INDEX = np.int32


def _bdd_entries(game: BddGame, layers, enabled):
    """Winning keys (sorted) and ranks from the BDD layers; the enabled inputs stay a BDD.

    A key is the mixed-radix index of `(N, x, a, b, p)` (`encode_entry`: the radices are the
    vectors' sizes), so each layer is read back as keys (`Manager.to_indices`), never as rows.
    """
    model, product = game.model, game.product
    mgr, v = model.manager, model.vars
    entry_vectors = game.entry_vectors
    *x, a, b, n, p = entry_vectors
    assert tuple(vec.size for vec in (*x, a, b, p)) == (*model.problem.grid_x.shape, product.arrays.n_u,
                                                        product.arrays.n_u, max(product.paths.size, 1))
    per_layer = [mgr.to_indices(layer, (n, *x, a, b, p)) for layer in layers]
    sizes = [k.size for k in per_layer]
    if len(per_layer) == 1:  # one layer (a safety game): already sorted
        key = per_layer[0]
    else:
        key = np.concatenate(per_layer) if per_layer else np.zeros(0, np.int64)
    del per_layer
    rank = np.repeat(np.arange(len(sizes), dtype=INDEX), sizes)
    if len(sizes) > 1:  # layers are disjoint, each sorted: a stable sort merges the runs
        order = np.argsort(key, kind="stable")
        key, rank = key[order], rank[order]
        del order
    return key, rank, {"manager": mgr, "enabled_bdd": enabled, "entry_vectors": entry_vectors,
                       "input_vector": v.b_next, "bdd_nodes": mgr.node_count(enabled)}


def _per_entry(product, key: np.ndarray):
    """`(xi_next, tube_end, initial_entries)` of the winning entries `key`, decoded
    `ENTRY_CHUNK` at a time (a few columns of that size in memory, not five of the whole)."""
    arr = product.arrays
    xi_next, tube_end = np.empty(key.size, INDEX), np.empty(key.size, INDEX)
    initial = []
    for lo in range(0, key.size, ENTRY_CHUNK):
        hi = min(lo + ENTRY_CHUNK, key.size)
        xi_next[lo:hi], tube_end[lo:hi], init = product.per_entry(
            *decode_entry(key[lo:hi], arr.n_x, arr.n_u, product.paths.size))
        initial.append(lo + np.flatnonzero(init))
    return xi_next, tube_end, np.concatenate(initial) if initial else np.zeros(0, np.int64)


def _unique_inverse(values: np.ndarray, bound: int):
    """`numpy.unique(values, return_inverse=True)` of values in `[0, bound)` by a table of
    `bound` entries (no sort); other values by `numpy.unique`."""
    if not values.size or values.min() < 0 or values.max() >= bound:
        uniq, inverse = np.unique(values, return_inverse=True)
        return uniq, inverse.astype(INDEX)
    present = np.zeros(bound, dtype=bool)
    present[values] = True
    uniq = np.flatnonzero(present)
    local = np.zeros(bound, dtype=INDEX)
    local[uniq] = np.arange(uniq.size)
    return uniq, local[values]
