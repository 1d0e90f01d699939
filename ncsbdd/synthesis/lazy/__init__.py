"""On-the-fly synthesis: the game of DESIGN.md Sec. 6 decided from given initial states only.

Nothing is abstracted up front. A product state `v = ((xi, a, b, N), p)` is generated when a
strategy first needs it; expanding it integrates the flows its successors need, for a tier of
inputs at once (about 128 spread over U, then 2048, then the rest, each tier only once those
before have failed: a state loses only when every input has), and lists the inputs `u` for
which every hold count `N'` has a spec path `p'` in `Post(p)` whose successor tube lies in X
and in the labels, best first (by the distance of the successor tube's last sample, and of
the `LOOKAHEAD` samples after it under `u`, to their labels). The quantifiers are those of
CPre: `exists u. forall N'. exists p'`. A state on a self-looping spec path (the end of a
trajectory, a safe box) first tries to hold its `b` forever: the orbit of `F(., b)` closes in
a cycle, and when it keeps the label every state it passes through is won at once.

- Safety and tracking (greatest fixed point), in the manner of the local algorithms for
  games (Liu and Smolka 1998; OTFUR, Cassez et al. 2005): a new state is assumed winning, so a
  state revisited on the current path counts as safe; a state whose inputs are all refuted
  loses, and that loss propagates back to the states whose current choice used it, which move
  on to their next candidate (`p'`, then `u`). Choices only move forward, so each state is
  expanded once and each input tried once. When nothing is left to expand, the states still
  winning are closed under their choices: a winning strategy.
- `final` (least fixed point): a state wins when its path visits a final state, or when some
  input has, for every `N'`, a winning successor; a state on the current path is not yet
  won. States are explored best first with every candidate successor, wins propagate back by
  counting, and the search stops once an initial state wins. When the search is exhausted,
  the initial states that have not won lose: the verdict is complete on the finite game.

Buchi games are refused. The result is a `ChoiceController` on the explored winning states.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ...controller.concise import ChoiceController
from ...entries import encode_entry
from ...errors import ParameterError, SpecError
from ...fingerprint import fingerprint
from ...memory import peak_memory_mb
from ...progress import progress
from .games import reach, safety
from .search import OPEN, WON, Search

__all__ = ["LazyResult", "solve_lazy"]


@dataclass
class LazyResult:
    """What `solve_lazy` found: the verdict, the explored states and the winning strategy."""

    verdict: str
    explored_states: int
    max_depth: int
    seconds: float
    peak_memory_mb: float
    flows: int
    controller: object

    def summary(self) -> dict:
        return {"verdict": self.verdict, "explored_states": self.explored_states, "depth": self.max_depth,
                "seconds": self.seconds, "peak_memory_mb": self.peak_memory_mb, "flows": self.flows}


def solve_lazy(problem, automaton, theta_s: float, x0=None, kind: str | None = None,
               quiet: bool = True, time_limit: float | None = None) -> LazyResult:
    """Decide the game of DESIGN.md Sec. 6 from the initial states `x0` only, on the fly.

    Parameters
    ----------
    problem : Problem
    automaton : Automaton
    theta_s : float
        The spec precision.
    x0 : array_like (n,) or (K, n), optional
        Initial states (quantized to the grid); default the problem's `x0`.
    kind : {"safety", "final"}, optional
        Default from the automaton; Buchi games are refused.
    quiet : bool
        No progress line.
    time_limit : float, optional
        Give up (verdict "unknown") after this many seconds.

    Returns
    -------
    LazyResult
        `verdict` is "winning" when every given initial state has a winning initial entry,
        else "losing" (complete: no controller exists from the losing ones).
    """

    kind = automaton.kind if kind is None else kind
    if kind in ("accept", "persist"):
        what = "accept states (a Buchi game)" if kind == "accept" else "persist states (a co-Buchi game)"
        raise SpecError(f"spec {automaton.name!r} has {what}: on-the-fly synthesis "
                        "decides safety, tracking and final games; synthesize it without --lazy")
    if x0 is None:
        x0 = getattr(problem, "x0", None)
    if x0 is None:
        raise ParameterError("synthesize", "x0", "on-the-fly synthesis needs initial states: give x0 "
                             "(--x0 or an `x0 = (...)` key in the synthesize block)")
    gx = problem.grid_x
    x0 = np.atleast_2d(np.asarray(x0, dtype=float))
    if x0.shape[1] != gx.dim or not np.isfinite(x0).all():
        raise ParameterError("synthesize", "x0", f"expected finite points of {gx.dim} values, got {x0.tolist()}")
    x0_index = gx.locate(x0)
    if (x0_index < 0).any():
        raise ParameterError("synthesize", "x0", f"{x0[x0_index < 0][0].tolist()} quantizes outside X")
    t0 = time.perf_counter()
    search = Search(problem, automaton, theta_s, kind)
    a0 = problem.a0
    starts = {}
    for x in np.unique(x0_index):
        starts[int(x)] = []
        for p in search.paths.initial:
            q0 = int(search.paths.states[p, 0])
            if search._fits(q0, np.array([x]))[0]:
                v = search.node((1, int(x), a0, a0, int(p)), int(x), 0)
                search.initial.append(v)
                starts[int(x)].append(v)
    bar_ = progress(desc=f"on the fly ({kind})", quiet=quiet, unit="state")
    deepest = [0]

    def bar(v: int) -> None:
        deepest[0] = max(deepest[0], search.depth[v])
        bar_.update()
        if bar_.n % 64 == 0:
            bar_.set_postfix(explored=len(search.key), depth=deepest[0], refresh=False)

    stop = (lambda: False) if time_limit is None else (lambda: time.perf_counter() - t0 > time_limit)
    if search.initial:
        (safety if kind == "safety" else reach)(search, bar, stop)
    bar_.close()
    timed_out = stop()
    if kind == "safety":
        win = np.array([s == OPEN and d is not None for s, d in zip(search.status, search.data)], dtype=bool)
    else:
        win = np.array(search.status) == WON
    won_x0 = [x for x, vs in starts.items() if any(win[v] for v in vs)]
    verdict = "unknown" if timed_out else ("winning" if len(won_x0) == len(starts) else "losing")
    ctrl = _controller(search, win, theta_s, kind, ChoiceController)
    ctrl.info.update({"lazy": True, "verdict": verdict, "explored_states": len(search.key),
                      "winning_x0": [gx.points(gx.unflat(np.array([x])))[0].tolist() for x in won_x0]})
    return LazyResult(verdict, len(search.key), deepest[0], time.perf_counter() - t0, peak_memory_mb(),
                      search.flows.count, ctrl)


def _controller(search: Search, win: np.ndarray, theta_s: float, kind: str, cls):
    """The winning explored states with their inputs, as a `ChoiceController`."""

    problem, paths = search.problem, search.paths
    gx, gu = problem.grid_x, problem.grid_u
    ids = np.flatnonzero(win)
    keys = np.array([search.key[v] for v in ids], dtype=np.int64).reshape(-1, 5)
    n, xi, a, b, p = keys.T
    key = encode_entry(n, xi, a, b, p, gx.size, gu.size, paths.size)
    order = np.argsort(key, kind="stable")
    ids, key = ids[order], key[order]
    choice = np.full(ids.size, -1, dtype=np.int64)
    one_next = np.full(ids.size, -1, dtype=np.int64)
    xi_next = np.array([search.data[v][0] if search.data[v] is not None else -1 for v in ids], dtype=np.int64)
    for i, v in enumerate(ids):
        if search.data[v] is None:  # a final state: the run ends there
            continue
        _, inputs, holds, _ = search.data[v]
        if not holds:  # settled: holds b forever, and the successor with N' = 1 starts at G too
            choice[i], one_next[i] = inputs[0], xi_next[i]
            continue
        if kind == "safety":
            j = search.ptr[v]
            choice[i] = inputs[j]
        else:
            choice[i] = search.choice[v]
            j = int(np.flatnonzero(inputs == choice[i])[0])
        if holds and holds[0].n == 1:
            one_next[i] = holds[0].first[j]
    rank = np.array([max(search.rank[v], 0) for v in ids], dtype=np.int64)
    initial = np.flatnonzero(np.isin(ids, search.initial))
    return cls(grid_x=gx, grid_u=gu, n_min=problem.n_min, n_max=problem.n_max, kind=kind,
               spec_name=search.automaton.name, spec_states=tuple(search.automaton.states),
               path_states=paths.states, path_length=paths.length, post=paths.post, key=key, rank=rank,
               xi_next=xi_next, one_row=np.zeros(0, np.int64), one_rows=np.zeros((0, gu.size), np.int32),
               initial_entries=initial, a0=problem.a0, theta_s=theta_s, backend="lazy",
               fingerprint=fingerprint(problem), spec=search.automaton, choice=choice, one_next=one_next)
