"""The initial held input: the samples it forces, and the input that fits them best."""

from __future__ import annotations

import numpy as np

from ...errors import ParameterError
from .flows import Flows

__all__ = ["forced_samples", "best_initial_input"]


def forced_samples(problem, x0, inputs=None) -> np.ndarray:
    """The samples `x_1 .. x_{N_max - 1}` of the first block, which `a0` alone decides.

    The loop starts at `(x0, a0, a0, 1)` (DESIGN.md Sec. 4). Its successor for `N' >= 2` has the
    tube `x_1 = F(x0, a0)`, `x_{i+1} = F(x_i, a0)` up to `x_{N'-1}`; only `x_{N'}` feels the
    first chosen input. Whatever the controller does, these samples are fixed by `a0`.

    Parameters
    ----------
    problem : Problem
    x0 : array_like (n,)
    inputs : array_like of int, optional
        Flat indices of the candidate inputs held (default: every input grid point).

    Returns
    -------
    ndarray (K, N_max - 1) of int
        Flat grid indices of the samples per candidate input, -1 once outside X.
    """
    flows = Flows(problem)
    us = np.arange(flows.gu.size) if inputs is None else np.asarray(inputs, np.int64)
    x = np.full(us.size, flows.gx.locate(np.atleast_2d(np.asarray(x0, float)))[0], dtype=np.int64)
    if x[0] < 0:
        raise ParameterError("synthesize", "x0", f"{list(x0)} quantizes outside X")
    out = np.full((us.size, max(problem.n_max - 1, 0)), -1, dtype=np.int64)
    for i in range(out.shape[1]):
        x = out[:, i] = flows.pairs(x, us)
    return out


def best_initial_input(problem, automaton, x0) -> tuple[np.ndarray, float]:
    """The held input `a0` that starts a spec best from `x0`, and its margin.

    Every input of the grid is held from `x0` (`forced_samples`); sample `x_k` must satisfy the
    label of a spec state `k` edges after an initial state. The input whose
    largest distance (on the spec's coordinates) from those labels is least wins: any
    `theta_s` below that distance loses at the first block whatever the controller does.

    Returns
    -------
    (ndarray (m,), float)
        The input point, and that least largest distance (a lower bound for `theta_s`).
    """
    gx, gu = problem.grid_x, problem.grid_u
    cols = [problem.plant.state_names.index(c) for c in automaton.coords]
    labels = automaton.labels
    now = {automaton.index(s) for s in automaton.init}
    samples = forced_samples(problem, x0)
    worst = np.zeros(gu.size)
    for k in range(samples.shape[1]):
        now = {automaton.index(t) for q in now for t in automaton.successors(automaton.states[q])}
        d = np.full(gu.size, np.inf)
        ok = samples[:, k] >= 0
        if ok.any() and now:
            pts = gx.points(gx.unflat(samples[ok, k]))[:, cols]
            d[ok] = np.min([labels[q].distance(pts) for q in sorted(now)], axis=0)
        worst = np.maximum(worst, d)
    best = int(np.argmin(worst))
    return gu.points(gu.unflat(np.array([best])))[0], float(worst[best])
