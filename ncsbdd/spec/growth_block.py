"""The plant's ``growth { ... }`` block (DESIGN.md Sec. 4b): `L(u)` as a matrix of expressions.

One row ``[L_i1, ..., L_in]`` per state, in state order; entries read the inputs, params and
``let NAME = EXPR`` helpers defined above them (substituted), never the states: `L(u)` bounds
the Jacobian over all of X.
"""

from __future__ import annotations

from lark import Tree

from ..expr import Expr, substitute
from .scope import Scope

__all__ = ["compile_growth"]


def compile_growth(compiler, block: Tree, params: dict[str, float], state_names: list[str],
                   input_names: list[str], declared: dict[str, str], owner: str):
    """The rows of `L(u)` of a ``growth`` block, lets substituted; errors via `compiler.fail`."""
    lets: dict[str, Expr] = {}
    rows: list[tuple[Expr, ...]] = []
    others = {n: f"a state of {owner} (L(u) bounds the Jacobian over all of X)"
              for n in state_names}
    for statement in block.children:
        variables = {**{n: "input" for n in input_names}, **{n: "input" for n in lets}}
        scope = Scope(params, variables, others)
        if statement.data == "let":
            token, body = statement.children
            name = str(token)
            compiler.check_new_name(token, "let")
            if name in lets or name in declared or name in params:
                what = "a let" if name in lets else declared.get(name, "a param")
                compiler.fail(token, f"{name!r} is already {what}; a let needs a new name")
            lets[name] = substitute(compiler.expr(body, scope, f"growth: let {name}"), lets)
        else:
            rows.append(tuple(substitute(compiler.expr(e, scope, f"growth: row {len(rows) + 1}"), lets)
                              for e in statement.children))
            if len(rows[-1]) != len(state_names):
                compiler.fail(statement, f"growth: row {len(rows)} has {len(rows[-1])} entries; "
                                         f"expected {len(state_names)} (one per state: "
                                     f"{', '.join(state_names)})")
    if len(rows) != len(state_names):
        compiler.fail(block, f"growth has {len(rows)} rows; expected {len(state_names)}, one per "
                         f"state ({', '.join(state_names)}), each '[L_i1, ..., L_in]'")
    return tuple(rows)
