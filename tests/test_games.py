"""The games of `synthesis/fixpoint.py` on literal tiny games solved by hand."""

from __future__ import annotations

from ncsbdd.synthesis import fixpoint


# ---- a set algebra over a hand-written graph ------------------------------------------------

class Set:
    """A set of nodes (or of pairs) of a `HandGame`, with the protocol's `&`, `|`, `~`, `==`."""

    def __init__(self, items, universe):
        self.items, self.universe = frozenset(items), universe

    def __and__(self, other):
        return Set(self.items & other.items, self.universe)

    def __or__(self, other):
        return Set(self.items | other.items, self.universe)

    def __invert__(self):
        return Set(self.universe - self.items, self.universe)

    def __eq__(self, other):
        return isinstance(other, Set) and self.items == other.items

    __hash__ = None


class HandGame:
    """`moves[node][u]`: the environment's branches (a hold count each), each a list of the
    controller's options `(marked, successors)` (a spec path each), the environment picking
    the successor. CPre exactly as `fixpoint`'s docstring states it, one node at a time."""

    def __init__(self, moves, final=()):
        self.moves = moves
        self.universe = frozenset(moves)
        self.close, self.false = self.set(self.universe), self.set(())
        self.final = self.set(final)
        self.asked = []  # the `among` of every cpre, to check the loops ask only where needed

    def set(self, items):
        return Set(items, self.universe)

    def _ok(self, node, u, z, marked):
        return all(any(succ <= z.items or (m and marked is not None and succ <= (z | marked).items)
                       for m, succ in branch) for branch in self.moves[node][u])

    def cpre(self, z, among=None, marked=None):
        among = self.close if among is None else among
        self.asked.append(among.items)
        return self.set(e for e in among.items if any(self._ok(e, u, z, marked) for u in self.moves[e]))

    def enabled(self, z, among=None, marked=None):
        among = self.close if among is None else among
        return self.set((e, u) for e in among.items for u in self.moves[e] if self._ok(e, u, z, marked))


M, U = True, False  # a marked (accepting, staying) move, an unmarked one

#: solved by hand below, node by node
MOVES = {
    "a": {0: [[(M, {"b"})]], 1: [[(U, {"a"})]]},
    "b": {0: [[(U, {"a", "c"})]]},
    "c": {0: [[(U, {"c"})]]},
    "d": {0: [[(M, {"d"})]]},
    "e": {0: [[(U, {"d", "e"})]]},
    "f": {0: [[(M, {"f"}), (U, {"g"})]], 1: [[(U, {"f"})]]},
    "g": {0: [[(U, {"d"})]]},
    "h": {},
    "i": {0: [[(U, {"h", "i"})]]},
    "j": {0: [[(M, {"d"})], [(U, {"c"})]]},
    "r": {0: [[(M, {"s"})]]},
    "s": {0: [[(U, {"r"})]]},
    "t": {0: [[(M, {"t", "g"})]]},
}


def solved(kind):
    game = HandGame(MOVES, final={"d"})
    win, layers = fixpoint.solve(game, kind)
    return game, win.items, [layer.items for layer in layers], fixpoint.strategy(game, layers, kind).items


def test_safety_hand_solved():
    """h has no input; i's environment may move to h; every other node keeps some input in."""
    game, win, layers, ctrl = solved("safety")
    assert win == set(MOVES) - {"h", "i"}
    assert layers == [win]
    assert ctrl == {(e, u) for e in win for u in MOVES[e]}  # every input of a winner stays in
    assert all(asked <= game.asked[0] for asked in game.asked)  # the iterates shrink

def test_reach_hand_solved():
    """Reach d: g moves there (rank 1), f by its option to g (rank 2); t's environment may stay
    at t, e's at e, j's go to c. A mark means nothing here."""
    game, win, layers, ctrl = solved("final")
    assert win == {"d", "g", "f"}
    assert layers == [{"d"}, {"g"}, {"f"}]
    assert ctrl == {("d", 0), ("g", 0), ("f", 0)}


def test_buchi_hand_solved():
    """Marked moves infinitely often. d, f (by its input 0), r (to s) and t mark at once; g and s
    then move to them. a marks once to b, whose environment goes to c, that never marks; j's
    environment may go to c; e's may stay at e, unmarked, forever."""
    game, win, layers, ctrl = solved("accept")
    assert win == {"d", "f", "g", "r", "s", "t"}
    assert layers == [{"d", "f", "r", "t"}, {"g", "s"}]
    # f's input 1 keeps f winning but never marks: rank 0 enables only the marked move
    assert ctrl == {("d", 0), ("f", 0), ("r", 0), ("t", 0), ("g", 0), ("s", 0)}


def test_persist_hand_solved():
    """From some move on, every move marked. d and f can mark forever (layer 0); g moves to d,
    and t marks forever or its environment moves it to g (layer 1, although t can never force
    its way to layer 0: the layers of mu X. nu Y, not an attractor of layer 0). r and s alternate
    marked and unmarked moves: Buchi wins there, persistence does not."""
    game, win, layers, ctrl = solved("persist")
    assert win == {"d", "f", "g", "t"}
    assert layers == [{"d", "f"}, {"g", "t"}]
    assert ctrl == {("d", 0), ("f", 0), ("g", 0), ("t", 0)}
    # an attractor of layer 0 (reach the set that can stay marked, then stay) would miss t
    attr, _ = fixpoint.attractor(game, game.set(layers[0]))
    assert "t" not in attr.items


def test_no_winner_gives_one_empty_layer():
    game = HandGame({"x": {0: [[(U, {"x"})]]}})
    for kind in ("accept", "persist"):
        win, layers = fixpoint.solve(game, kind)
        assert win.items == frozenset() and [layer.items for layer in layers] == [frozenset()]
        assert fixpoint.strategy(game, layers, kind).items == frozenset()


def test_rules_name_the_target_of_each_layer():
    s = lambda *x: Set(x, frozenset("abc"))
    l0, l1, l2 = s("a"), s("b"), s("c")
    win = s("a", "b", "c")
    got = lambda kind: [(t.items, lay.items, None if m is None else m.items)
                        for t, lay, m in fixpoint.rules([l0, l1, l2], kind)]
    assert got("final") == [(win.items, l0.items, None), ({"a"}, l1.items, None), ({"a", "b"}, l2.items, None)]
    assert got("accept") == [(set(), l0.items, win.items), ({"a"}, l1.items, win.items),
                             ({"a", "b"}, l2.items, win.items)]
    assert got("persist") == [(set(), l0.items, {"a"}), ({"a"}, l1.items, {"a", "b"}),
                              ({"a", "b"}, l2.items, win.items)]


def test_entry_marks_give_the_sec6_formulas():
    """Marks on entries (the concise product): `EntryMarks` turns the marked CPre into Sec. 6's
    `(Acc and CPre(Z)) or CPre(Y)`. x (accepting) moves to y; y's environment goes to x or w; w
    loops; v (accepting) loops, and y's input 1 moves there."""
    plain = HandGame({"x": {0: [[(U, {"y"})]]}, "y": {0: [[(U, {"x", "w"})]], 1: [[(U, {"v"})]]},
                      "w": {0: [[(U, {"w"})]]}, "v": {0: [[(U, {"v"})]]}})
    marks = plain.set({"x", "v"})
    em = fixpoint.EntryMarks(plain.cpre, plain.enabled, marks, plain.close, plain.false)

    class Game:
        close, false, final = plain.close, plain.false, plain.false
        cpre = staticmethod(lambda z, among=None, marked=None:
                            plain.cpre(z, among) if marked is None else em.cpre(z, among, marked))
        enabled = staticmethod(lambda z, among=None, marked=None:
                               plain.enabled(z, among) if marked is None else em.enabled(z, among, marked))

    win, layers = fixpoint.buchi(Game)
    # v loops accepting; y reaches v by input 1; x moves to y: x is accepting and stays winning
    assert win.items == {"v", "x", "y"}
    assert [layer.items for layer in layers] == [{"v", "x"}, {"y"}]
    assert fixpoint.strategy(Game, layers, "accept").items == {("v", 0), ("x", 0), ("y", 1)}
    win, layers = fixpoint.persist(Game)
    # only v stays accepting forever; x (accepting) moves to y, and y to v: both end there
    assert win.items == {"v", "x", "y"}
    assert [layer.items for layer in layers] == [{"v"}, {"x", "y"}]
    assert fixpoint.strategy(Game, layers, "persist").items == {("v", 0), ("x", 0), ("y", 1)}
    plain.moves["y"].pop(1)  # without its way to v, y's environment may cycle x, y, x, ...
    em = fixpoint.EntryMarks(plain.cpre, plain.enabled, marks, plain.close, plain.false)  # another game
    win, layers = fixpoint.persist(Game)
    assert win.items == {"v"} and [layer.items for layer in layers] == [{"v"}]

