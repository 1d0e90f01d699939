"""A deliberately naive construction of S*(Sigma): tuples and transitions one by one, as Sec. 5 writes them.

It shares nothing with `abstraction.py` but the plant's `flow` (on every grid point and input at
once, one batch) and the grid's quantizer: every state is a tuple `(x_1, ..., x_N)` built sample
by sample, and every successor follows DESIGN.md Sec. 4 literally: `xi' = [phi(x_N, b)]` when
`N' >= 2`, `xi' = [phi(x_N, u)]` when `N' = 1`.
"""

from __future__ import annotations

import itertools

import numpy as np


def naive_model(problem):
    gx, gu = problem.grid_x, problem.grid_u
    points = [tuple(k) for k in gx.all_k()]
    inputs = [tuple(k) for k in gu.all_k()]
    pairs = list(itertools.product(points, inputs))
    nxt = problem.plant.flow(problem.tau, gx.points(np.array([x for x, _ in pairs])),
                             gu.points(np.array([u for _, u in pairs])))
    k = gx.quantize(nxt)
    table = {pair: tuple(kk) if ok else None for pair, kk, ok in zip(pairs, k.tolist(), gx.contains_k(k))}

    def step(x, u):  # [phi(tau, x, u)]_mu_x, None when outside X
        return table[(x, u)]

    def tube(xi, a, b, n):  # (x_1..x_N) or None if it leaves X
        xs = [xi]
        for i in range(1, n):
            x = step(xs[-1], a if i < n - 1 else b)
            if x is None:
                return None
            xs.append(x)
        return tuple(xs)

    holds = range(problem.n_min, problem.n_max + 1)
    states = {}
    for xi, a, b, n in itertools.product(points, inputs, inputs, holds):
        t = tube(xi, a, b, n)
        if t is not None:
            states[(xi, a, b, n)] = t
    transitions = set()
    for (xi, a, b, n), t in states.items():
        for u, n_next in itertools.product(inputs, holds):
            # b is held N' intervals from x_{N-1} on: for N' = 1, u already drives x_N -> xi'
            xi_next = step(t[-1], b if n_next >= 2 else u)
            if xi_next is not None and (xi_next, b, u, n_next) in states:
                transitions.add(((xi, a, b, n), u, (xi_next, b, u, n_next)))
    return states, transitions


def naive_safety(problem, states, transitions, lo, hi):
    """Winning states of the safety game `safe [lo, hi]`, by the fixed point of Sec. 6 on tuples.

    A state is in the product when every tube point lies in the box; it wins when some input
    has, for every hold count N', a successor that is a winning state.
    """
    gx = problem.grid_x
    lo, hi = np.asarray(lo) - 1e-9, np.asarray(hi) + 1e-9

    def inside(x):
        point = gx.points(np.array([x]))[0]
        return bool(np.all((point >= lo) & (point <= hi)))

    holds = set(range(problem.n_min, problem.n_max + 1))
    succ = {}  # s -> u -> N' -> successor
    for s, u, s_next in transitions:
        succ.setdefault(s, {}).setdefault(u, {})[s_next[3]] = s_next
    win = {s for s, tube in states.items() if all(inside(x) for x in tube)}
    while True:
        keep = {s for s in win
                if any(set(nxt) == holds and all(t in win for t in nxt.values())
                       for nxt in succ.get(s, {}).values())}
        if keep == win:
            return win
        win = keep
