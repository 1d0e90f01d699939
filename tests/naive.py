"""A deliberately naive construction of S*(Sigma): tuples and transitions one by one, as Sec. 5 writes them.

It shares nothing with `abstraction.py` but the plant's `flow` on single points and the grid's
quantizer: every state is a tuple `(x_1, ..., x_N)` built sample by sample.
"""

from __future__ import annotations

import itertools

import numpy as np


def naive_model(problem):
    gx, gu = problem.grid_x, problem.grid_u
    points = [tuple(k) for k in gx.all_k()]
    inputs = [tuple(k) for k in gu.all_k()]
    cache = {}

    def step(x, u):  # [phi(tau, x, u)]_mu_x, None when outside X
        if (x, u) not in cache:
            nxt = problem.plant.flow(problem.tau, gx.points(np.array([x])), gu.points(np.array([u])))
            k = gx.quantize(nxt)
            cache[(x, u)] = tuple(k[0]) if gx.contains_k(k)[0] else None
        return cache[(x, u)]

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
        xi_next = step(t[-1], b)
        if xi_next is None:
            continue
        for u, n_next in itertools.product(inputs, holds):
            if (xi_next, b, u, n_next) in states:
                transitions.add(((xi, a, b, n), u, (xi_next, b, u, n_next)))
    return states, transitions
