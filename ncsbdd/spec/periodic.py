"""The plant's ``periodic`` lines (DESIGN.md Sec. 4c): read, and checked against the state grid.

``periodic theta = 2*pi`` makes a state coordinate periodic with the given period: the grid's
cells must tile exactly one period (`cells x mu = P`), and indices, boxes and successors wrap
modulo `P`. ``periodic theta = 2*pi fold [-pi, pi]`` is SCOTS's rule instead (its
vehicle_recurrence and khepera examples): the grid may reach past the period, a successor box
that fits in the grid's cells is kept, one that pokes past its edge is folded into the interval.
"""

from __future__ import annotations

from typing import Optional

from lark import Tree

from ..errors import ParameterError
from ..grid import Box, Grid
from ..plant import periodic_axes
from .scope import Scope

__all__ = ["compile_periodic", "check_periodic_grid"]


def compile_periodic(compiler, statements: list[Tree], params: dict, state_names: list[str],
                     declared: dict[str, str], owner: str) -> Optional[tuple]:
    """``periodic NAME = P [fold [a, b]]`` lines as `((name, P, (a, b) or None), ...)` (None
    when there is none), each checked: a state, once, `P > 0`, a closed fold `b - a = P`."""
    if not statements:
        return None
    out, seen = [], {}
    for statement in statements:
        token, period_tree, fold_tree = statement.children
        name = str(token)
        if name not in state_names:
            what = f"{declared[name].split(' (')[0]}" if name in declared else "not declared"
            compiler.fail(token, f"{owner}: periodic {name}: {name!r} is {what}; expected one of the states "
                                 f"{', '.join(state_names)}")
        if name in seen:
            compiler.fail(token, f"{owner}: periodic {name} is already given on line {seen[name]}")
        seen[name] = token.line
        period = compiler.number(period_tree, Scope(params), f"periodic {name}")
        if not period > 0:
            compiler.fail(period_tree, f"periodic {name}: the period must be positive, got {period:g}")
        fold = None
        if fold_tree is not None:
            interval = fold_tree.children[0]
            lo, hi, closed = compiler.interval(interval, Scope(params), f"periodic {name}: fold")
            if not closed:
                compiler.fail(interval, f"periodic {name}: fold expects a closed interval [a, a + {period:g}]")
            if abs((hi - lo) - period) > 1e-9 * period:
                compiler.fail(interval, f"periodic {name}: the fold interval [{lo:g}, {hi:g}] is {hi - lo:g} "
                                        f"long; expected one period ({period:g})")
            fold = (lo, hi)
        out.append((name, period, fold, statement))
    return tuple(out)


def check_periodic_grid(compiler, plant, statements: tuple, mu_x: tuple) -> None:
    """The grid checks of `plant.periodic_axes` at the caret of the line they refuse: the
    cells of a wrapping coordinate tile one period; a fold interval lies in the grid's cells."""
    box = Box(plant.state_lo, plant.state_hi, plant.state_closed)
    try:
        grid = Grid(box, mu_x[0] if len(mu_x) == 1 else mu_x)
    except ParameterError:
        return  # the grid's own error is raised where the problem is built
    for name, period, fold, statement in statements:
        try:
            periodic_axes({name: (period, fold)}, plant.state_names, grid)
        except ParameterError as exc:
            where = statement.children[2].children[0] if fold is not None else statement.children[1]
            compiler.fail(where, f"periodic {name}: {exc.why}")
