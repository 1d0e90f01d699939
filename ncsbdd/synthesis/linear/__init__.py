"""The linear-time explicit solvers: attractors and safety by counters over stored pre-images.

The sweeping fixed points of `fixpoint.py` evaluate CPre at every state near a change, once per
iteration; these touch each transition a constant number of times, whatever the number of
layers (SCOTS's queue solver over pre-indexed pre-images, layer by layer and vectorized):

- every move (a cell and an input) keeps a counter per spec state `q'`: its successors not yet
  in `Y` (attractor), or already out of `Z` (safety); a move whose box pokes out of the grid
  starts past any count it could reach, so it never qualifies;
- when a layer of entries `(q', cell)` joins `Y` (or leaves `Z`), the moves whose box holds one
  of those cells are read from the stored pre-images and their counters stepped
  (`numpy.subtract.at`, each transition once per `q'`);
- only the entries `(q, source)` of a move whose counter just reached 0 (safety: just left 0)
  are evaluated again, with the same formula as `growth.game`: the layer they join (or leave)
  and their enabled inputs come from that one evaluation.

Pre-images are stored per *read* point of the target (`growth.abstraction`: the successor box
of a cell depends on the coordinates the vector field reads; in the free ones it translates),
as offsets to the target, in CSR form built in bulk: on the vehicle 35 read points hold every
pre-image (22 k entries, not 40 M). Where every cell is its own read point (the DC-DC: that
stencil would list all 5 M transitions), `frontier.py` indexes the moves by their box's first
cell instead (one entry per move) and solves safety by a frontier of flags. The ranks and the strategy are those of `fixpoint.strategy` on the sweeping game:
rank `k` enables the inputs that bring every successor below rank `k`, rank 0 of a safety game
those that keep every successor winning. The tests compare both entry by entry.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ...errors import ParameterError
from ...exports import lazy_exports
from .common import _noop

__all__ = ["GrowthIdealSolver", "GrowthNcsSolver", "ConciseSolver", "solve_growth", "solve_concise", "SOLVERS",
           "LINEAR_KINDS", "CONCISE_KINDS"]

# each model's solvers load where they are used: a concise synthesis loads no growth solver
__getattr__, _ = lazy_exports(__name__, {"ConciseSolver": "concise", "GrowthIdealSolver": "growth",
                                         "GrowthNcsSolver": "growth"}, globals())

#: `solver=` of the explicit backends: "linear" (this module) or "sweep" (`fixpoint.py`)
SOLVERS = ("linear", "sweep")
#: the games the linear solvers take (the others are swept)
LINEAR_KINDS = ("safety", "final")
#: the concise games the linear solvers take
CONCISE_KINDS = ("safety", "final", "accept")


def solve_concise(game, kind: str, step: Callable[[], None] = _noop):
    """The concise game `kind` ("safety", "final" or "accept") in linear time.

    Returns
    -------
    rank, bits, iterations
        Each entry's rank (-1: not winning; for "accept" the layers of the last attractor),
        the `(M, n_u)` enabled inputs of `fixpoint.strategy` and its iteration count.
    """
    from .concise import ConciseSolver  # the concise model's: a growth-bound synthesis never loads it
    solver = ConciseSolver(game)
    m = solver.m
    close = np.ones(m, dtype=bool)  # the product holds only entries that satisfy Close
    if kind == "safety":
        return solver.safety(close, step)
    if kind == "final":
        base = game.product.final.copy()
        rank, bits, iterations = solver.attractor(base, close, step)
        zero = np.flatnonzero(rank == 0)
        if zero.size:  # rank 0 keeps every successor winning
            bits[zero] = solver.bits_at(rank >= 0, zero)
        return rank, bits, iterations
    if kind == "accept":  # nu Z. mu Y. CPre(Y; Z), marked moves from the accepting entries
        marks = game.product.marked
        marks = np.zeros(m, dtype=bool) if marks is None else marks
        z, iterations = close, 0
        while True:
            at = np.flatnonzero(marks & z)  # Acc and CPre(Z): the base
            base = np.zeros(m, dtype=bool)
            if at.size:
                base[at[solver.bits_at(z, at).any(axis=1)]] = True
            rank, bits, its = solver.attractor(base, ~marks, step)  # a marked entry joins by its base
            iterations += its
            y = rank >= 0
            if np.array_equal(y, z):
                break
            z = y
        zero = np.flatnonzero(rank == 0)
        if zero.size:  # rank 0: a marked move that stays winning
            bits[zero] = solver.bits_at(z, zero)
        return rank, bits, iterations
    raise ParameterError("synthesize", "solver", f"the linear solvers take safety, reach and Buchi "
                         f"games; {kind!r} needs solver='sweep'")


def solve_growth(game, kind: str, step: Callable[[], None] = _noop):
    """The growth-bound game `kind` ("safety" or "final") in linear time.

    Returns
    -------
    win, rank, words, iterations
        The winning entries (a mask), each entry's rank (-1 outside), the enabled input words
        of the winning entries (`(win.sum(), W)`, in entry order: `fixpoint.strategy`'s) and
        the sweeping fixed point's iteration count.
    """
    from . import frontier
    from .growth import GrowthIdealSolver, GrowthNcsSolver

    if frontier.takes(game):  # every coordinate read: pre-images by first cell (frontier.py)
        solver = frontier.GrowthCellSolver(game)
    else:
        solver = (GrowthIdealSolver if game.arrays.ideal else GrowthNcsSolver)(game)
    size = (game.n_q + 1) * game.n_s
    close = np.ones(size, dtype=bool)  # the growth game's Close is every entry
    if kind == "safety":
        rank, words, iterations = solver.safety(close, step)
    elif kind == "final":
        base = np.zeros(size, dtype=bool)  # final paths end the game inside the CPre (Sec. 4b)
        rank, words, iterations = solver.attractor(base, close, step)
        zero = np.flatnonzero(rank == 0)
        if zero.size:
            words[zero] = solver.enabled(zero, rank)
    else:
        raise ParameterError("synthesize", "solver", f"the linear solver takes safety and reach "
                             f"games; {kind!r} needs solver='sweep'")
    win = rank >= 0
    return win, rank, words[win], iterations
