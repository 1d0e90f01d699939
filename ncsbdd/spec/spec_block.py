"""The spec blocks of a problem file (DESIGN.md section 8): ``trajectory``, ``safe``, ``reach``,
``persist`` and ``automaton``, compiled into `Automaton` values.

`SpecBlocks` is a mixin of the parser's compiler (`parser._Compiler`): it reads labels with the
compiler's numbers and intervals (`numbers`, `interval`) and reports every mistake through its
`fail`, at the line and column of the offending token.
"""

from __future__ import annotations

import warnings

from lark import Token, Tree

from ..errors import SpecError
from ..expr import Binary, Expr
from .automaton import Automaton, BoxLabel, PointLabel, SpecWarning, persist, reach, safe, trajectory
from .problem_file import PlantDef
from .scope import Scope

__all__ = ["SpecBlocks", "counted"]


def counted(n: int, word: str) -> str:
    """``1 coordinate``, ``2 coordinates``."""
    return f"{n} {word}{'' if n == 1 else 's'}"


class SpecBlocks:
    """The spec blocks, for `parser._Compiler` (which gives `fail`, `numbers`, `interval`,
    `state_kinds` and `filename`)."""

    def coords(self, names: Tree, plant: PlantDef) -> tuple[str, ...]:
        result: list[str] = []
        for token in names.children:
            name = str(token)
            if name not in plant.state_names:
                what = "an input" if name in plant.input_names else "not a state"
                self.fail(token, f"label coordinate {name!r} is {what}; expected states of "
                                 f"plant {plant.name} ({', '.join(plant.state_names)})")
            if name in result:
                self.fail(token, f"coordinate {name!r} is named twice")
            result.append(name)
        return tuple(result)

    def point(self, tree: Tree, scope: Scope, coords: tuple[str, ...],
              what: str) -> tuple[float, ...]:
        """A point label over `coords`; `what` names it in messages (``trajectory t: point``)."""
        if tree.data in ("closed_interval", "half_open_interval"):
            self.fail(tree, "expected a point, got an interval")
        point = self.numbers(tree, scope, what)
        if len(point) != len(coords):
            shape = ("a number" if len(coords) == 1
                     else f"a point ({', '.join('abcdefghijklmnopqrstuvwxyz'[:len(coords)])})")
            self.fail(tree, f"point has {counted(len(point), 'coordinate')}; expected {shape} "
                            f"with {counted(len(coords), 'coordinate')} (over {', '.join(coords)})")
        return point

    def box(self, tree: Tree, scope: Scope, coords: tuple[str, ...],
            what: str) -> tuple[tuple, tuple]:
        """A box label over `coords` as (lo, hi); `what` names it in messages (``safe s``)."""
        if len(tree.children) != len(coords):
            self.fail(tree, f"box has {counted(len(tree.children), 'interval')}; expected "
                            f"{len(coords)} (over {', '.join(coords)}), joined by 'x'")
        lo, hi = [], []
        for coord, interval in zip(coords, tree.children):
            a, b, closed = self.interval(interval, scope, f"{what}: box on {coord}")
            if not closed:
                self.fail(interval, "labels are closed sets; expected ']' to end the interval")
            lo.append(a)
            hi.append(b)
        return tuple(lo), tuple(hi)

    def where(self, tree, params: dict[str, float], coords: tuple[str, ...],
              what: str) -> tuple[tuple[Expr, ...], str]:
        """The conditions of a ``where`` (or ``where_centre``) clause, each as `g >= 0`, and how
        a box is tested against them (`WHERE_AT`); ``((), "box")`` when `tree` is None.

        A condition reads the spec's coordinates (and params and constants) only: it is a
        set in the label's space."""
        if tree is None:
            return (), "box"
        others = {n: k for n, k in self.state_kinds.items() if n not in coords}
        scope = Scope(params, {c: "state" for c in coords}, others)
        out = []
        for condition in tree.children:
            left, right = (self.expr(side, scope, f"{what}: where") for side in condition.children)
            g = Binary("-", left, right) if condition.data == "at_least" else Binary("-", right, left)
            if not g.names():
                self.fail(condition, f"{what}: this where condition reads no coordinate of the "
                                     f"spec ({', '.join(coords)}); expected a condition on them")
            out.append(g)
        return tuple(out), "box" if tree.data == "where_box" else "centre"

    def spec(self, item: Tree, params: dict[str, float], plant: PlantDef) -> Automaton:
        name_token, names, *body = item.children
        name = str(name_token)
        coords = self.coords(names, plant)
        scope = Scope(params, others=self.state_kinds)
        try:
            if item.data == "trajectory":
                points = [self.point(p, scope, coords, f"trajectory {name}: point") for p in body]
                return trajectory(coords, points, name=name)
            if item.data == "safe":
                where, at = self.where(body[1], params, coords, f"safe {name}")
                return safe(coords, *self.box(body[0], scope, coords, f"safe {name}"), name=name,
                            where=where, where_at=at)
            if item.data in ("reach", "persist"):
                target, condition, *avoid = body
                if item.data == "persist":
                    where, at = self.where(condition, params, coords, f"persist {name}")
                    return persist(coords, *self.box(target, scope, coords, f"persist {name}"),
                                   avoid=[self.box(box, scope, coords, f"persist {name}: avoid")
                                          for box in avoid], name=name, where=where, where_at=at)
                where, at = self.where(condition, params, coords, f"reach {name}: target")
                return reach(coords, *self.box(target, scope, coords, f"reach {name}: target"),
                             avoid=[self.box(box, scope, coords, f"reach {name}: avoid")
                                    for box in avoid], name=name, where=where, where_at=at)
            return self.automaton(item, name, coords, body, scope, params)
        except SpecError as error:  # the checks above should leave none; keep the location
            self.fail(item, str(error))

    def automaton(self, item: Tree, name: str, coords: tuple[str, ...], body: list[Tree],
                  scope: Scope, params: dict[str, float]) -> Automaton:
        labels: dict[str, object] = {}
        shared_avoid: list[tuple] = []  # the automaton's own `avoid` lines: every box label's
        for statement in body:
            if statement.data == "aut_avoid":
                shared_avoid.extend(self.box(box, scope, coords, f"automaton {name}: avoid")
                                    for box in statement.children)
        tokens: dict[str, Token] = {}
        init: list[str] = []
        final: list[str] = []
        accept: list[str] = []
        persists: list[str] = []  # the persist line's states
        edges: list[tuple[str, str]] = []
        references: list[Token] = []
        for statement in body:
            kind = statement.data
            if kind in ("point_state", "box_state"):
                token, label = statement.children[:2]
                if str(token) in labels:
                    self.fail(token, f"a second state named {str(token)!r} (the first is on "
                                     f"line {tokens[str(token)].line})")
                what = f"automaton {name}: state {token}"
                if kind == "point_state":
                    if shared_avoid:
                        self.fail(token, f"{what} is a point label, and automaton {name} has an "
                                         f"avoid line; a point label has no avoid boxes: give "
                                         f"the state a box ('state {token} in BOX')")
                    labels[str(token)] = PointLabel(self.point(label, scope, coords, what))
                else:
                    box, condition, own_avoid = statement.children[1:]
                    where, at = self.where(condition, params, coords, what)
                    avoid = [self.box(b, scope, coords, f"{what}: avoid")
                             for b in (own_avoid.children if own_avoid is not None else ())]
                    labels[str(token)] = BoxLabel(*self.box(box, scope, coords, what),
                                                  tuple(avoid + shared_avoid), where,
                                                  coords if where else (), at)
                tokens[str(token)] = token
            elif kind == "aut_avoid":
                continue
            elif kind in ("init", "final", "accept", "aut_persist"):
                group = statement.children[0].children
                references.extend(group)
                {"init": init, "final": final, "accept": accept,
                 "aut_persist": persists}[kind].extend(map(str, group))
            else:  # edge
                source, targets = statement.children
                references.append(source)
                references.extend(targets.children)
                edges.extend((str(source), str(t)) for t in targets.children)
        if not labels:
            self.fail(item, f"automaton {name} has no state; expected 'state NAME = POINT' "
                            f"or 'state NAME in BOX'")
        for token in references:
            if str(token) not in labels:
                self.fail(token, f"unknown state {str(token)!r} in automaton {name}; expected "
                                 f"one of {', '.join(labels)}")
        if not init:
            self.fail(item, f"automaton {name} has no init line; expected 'init NAME, ...'")
        kinds = [k for k, given in (("final", final), ("accept", accept), ("aut_persist", persists)) if given]
        if len(kinds) > 1:
            second = max((s for s in body if s.data in kinds), key=lambda s: (s.meta.line, s.meta.column))
            words = " and ".join(k.replace("aut_", "") for k in kinds)
            self.fail(second, f"automaton {name} has {words} states; expected one kind: final "
                              f"(reach), accept (visit infinitely often) or persist (end in them)")
        automaton = Automaton(name, coords, tuple(labels), tuple(labels.values()),
                              frozenset(init), tuple(edges), frozenset(final), frozenset(accept),
                              frozenset(persists))
        for message in automaton.check():
            warnings.warn(f"{self.filename}:{item.meta.line}:{item.meta.column}: {message}",
                          SpecWarning, stacklevel=5)
        return automaton

