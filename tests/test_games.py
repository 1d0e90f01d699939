"""The games of `synthesis/fixpoint.py` on literal tiny games solved by hand, and every spec kind
on the growth-bound model: Buchi and persistence, BDD against explicit, and against a
brute-force turn-based game built from the cells."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import ncsbdd as nb
from ncsbdd.api import simulate
from ncsbdd.growth.abstraction import compute_growth_arrays
from ncsbdd.growth.bdd import BddGrowthGame
from ncsbdd.growth.game import GrowthGame
from ncsbdd.spec import Automaton, BoxLabel, persist
from ncsbdd.synthesis import fixpoint
from test_growth import tiny

INF = math.inf
ROOT = Path(__file__).resolve().parent.parent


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


class FrontierGame(HandGame):
    """`HandGame` with `touching`: the nodes with a move (any input, branch, option) with a
    successor in `s`, so `fixpoint` goes by frontier."""

    def touching(self, s):
        return self.set(e for e, by_u in self.moves.items()
                        if any(succ & s.items for branches in by_u.values() for branch in branches
                               for _, succ in branch))


def _solved_both(moves, final, kind):
    out = []
    for cls in (HandGame, FrontierGame):
        game = cls(moves, final)
        win, layers = fixpoint.solve(game, kind)
        out.append((win.items, [layer.items for layer in layers],
                    fixpoint.strategy(game, layers, kind).items, game.asked))
    return out


@pytest.mark.parametrize("kind", fixpoint.KINDS)
def test_frontier_gives_the_hand_solved_games(kind):
    (win, layers, ctrl, asked), (win_f, layers_f, ctrl_f, asked_f) = _solved_both(MOVES, {"d"}, kind)
    assert (win, layers, ctrl) == (win_f, layers_f, ctrl_f)
    assert sum(map(len, asked_f)) <= sum(map(len, asked))


def test_frontier_asks_only_next_to_the_newest_layer():
    """A chain n-1 -> ... -> 0 reaching 0: each step asks one node, not all that are left."""
    chain = {i: {0: [[(U, {max(i - 1, 0)})]]} for i in range(8)}
    (win, layers, _, asked), (win_f, layers_f, _, asked_f) = _solved_both(chain, {0}, "final")
    assert win == win_f == set(range(8)) and layers == layers_f
    assert [len(a) for a in asked] == [7, 6, 5, 4, 3, 2, 1]
    assert [len(a) for a in asked_f] == [7, 1, 1, 1, 1, 1, 1]  # then none touches node 7


@st.composite
def random_moves(draw):
    """A random game: up to 7 nodes, each with up to 2 inputs of 1-2 branches (hold counts) of
    1-2 options (spec paths), marked or not, each with 1-3 successors; some final nodes."""
    n = draw(st.integers(1, 7))
    nodes = st.sampled_from(range(n))
    option = st.tuples(st.booleans(), st.frozensets(nodes, min_size=1, max_size=3))
    branch = st.lists(option, min_size=1, max_size=2)
    moves = {i: dict(enumerate(draw(st.lists(st.lists(branch, min_size=1, max_size=2), max_size=2))))
             for i in range(n)}
    return moves, draw(st.frozensets(nodes, max_size=2))


@settings(max_examples=12, deadline=None)
@given(game=random_moves(), kind=st.sampled_from(fixpoint.KINDS))
def test_frontier_is_the_full_game_on_random_games(game, kind):
    """Frontier (attractors, safety, persistence's inner loop) against the full `among`: the
    same winning sets, layers and controllers."""
    moves, final = game
    (win, layers, ctrl, _), (win_f, layers_f, ctrl_f, _) = _solved_both(moves, final, kind)
    assert (win, layers, ctrl) == (win_f, layers_f, ctrl_f)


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


# ---- the growth-bound model: every spec kind, both backends, and a brute-force game -------------

NCS = "network {\n    sampling = 0.3; bandwidth = 1e6; compute = [0, 0]\n    delay = [0.2, 0.4]\n}"
EVERYWHERE = BoxLabel((-INF, -INF), (INF, INF))


def visit(lo):
    """Buchi: x1 >= lo infinitely often."""
    return Automaton("visit", ("x1", "x2"), ("m", "a"), (EVERYWHERE, BoxLabel((lo, -1), (1, 1))),
                     frozenset(["m"]), (("m", "m"), ("m", "a"), ("a", "a"), ("a", "m")),
                     accept=frozenset(["a"]))


def recurrence():
    """Buchi, SCOTS's recurrence: the left half and the right half both infinitely often."""
    left, right = BoxLabel((-1, -1), (0.2, 1)), BoxLabel((-0.2, -1), (1, 1))
    return Automaton("rec", ("x1", "x2"), ("wl", "l", "wr", "r"), (EVERYWHERE, left, EVERYWHERE, right),
                     frozenset(["wl", "l"]), (("wl", "wl"), ("wl", "l"), ("l", "wr"), ("l", "r"),
                                              ("wr", "wr"), ("wr", "r"), ("r", "wl"), ("r", "l")),
                     accept=frozenset(["r"]))


#: (plant damping, network, spec): each wins somewhere, with several layers; `DEFAULT` the ones
#: the default suite runs (a second each), the others `heavy`
GROWTH_CASES = [
    (0.0, None, visit(-0.2)),
    (0.0, None, recurrence()),
    (-1.5, None, persist(("x1", "x2"), (-0.6, -0.6), (0.6, 0.6))),
    (-1.5, None, persist(("x1",), (-0.2,), (0.8,))),
    (-1.5, NCS, persist(("x1", "x2"), (-0.8, -0.8), (0.8, 0.8))),
    (-0.5, NCS, visit(-0.8)),
]


def cases(default, ideal_only=False):
    """`GROWTH_CASES` as parameters, the ones not at positions `default` marked heavy."""
    return [pytest.param(*c, marks=() if i in default else pytest.mark.heavy, id=f"{c[2].name}{i}")
            for i, c in enumerate(GROWTH_CASES) if not ideal_only or c[1] is None]


def _pairs_of(game, pairs, size, words):
    """The explicit game's `(M, W)` input words of a BDD set of pairs."""
    out = np.zeros((size, words), dtype=np.uint64)
    for v in range(game.arrays.n_u):
        out[game.entries_of_input(pairs, v), v // 64] |= np.uint64(1) << np.uint64(v % 64)
    return out


@pytest.mark.parametrize("a, network, spec", cases({1, 4}))
def test_growth_buchi_and_persist_bdd_equals_explicit(a, network, spec):
    """Layer by layer the same sets, and the same controller, on both backends."""
    p = tiny(a, network)
    arrays = compute_growth_arrays(p)
    kind = spec.kind
    explicit = GrowthGame(arrays, p, spec, p.theta_s)
    bdd = BddGrowthGame(arrays, p, spec, p.theta_s, "interleaved")
    win_e, layers_e = fixpoint.solve(explicit, kind)
    win_b, layers_b = fixpoint.solve(bdd, kind)
    assert np.array_equal(np.flatnonzero(win_e.bits), bdd.dense(win_b))
    assert len(layers_e) == len(layers_b) >= 2
    for le, lb in zip(layers_e, layers_b):
        assert np.array_equal(np.flatnonzero(le.bits), bdd.dense(lb))
    words = fixpoint.strategy(explicit, layers_e, kind).words
    assert np.array_equal(words, _pairs_of(bdd, bdd.strategy(fixpoint.rules(layers_b, kind)),
                                           explicit.size, explicit.words))
    won = np.flatnonzero(win_e.bits)
    assert (words[won] != 0).any(axis=1).all()  # every winning entry has an input
    assert not words[~win_e.bits].any()


def _arena(p, spec):
    """The ideal network's growth-bound game as a turn-based game, node by node: a controller
    node `(q, xi)` picks an input and a spec state `q'` whose label holds the cell (from `q`'s
    edges, `init` from `q_init`), an environment node `(q, xi, u, q')` picks a cell the
    successor box meets, or `LOSE` where the box leaves the grid's cells."""
    arrays = compute_growth_arrays(p)
    gx, gu = p.grid_x, p.grid_u
    n_q = len(spec.states)
    cols = [p.plant.state_names.index(c) for c in spec.coords]
    centre = gx.points(gx.all_k())[:, cols]
    half = (gx.mu / 2)[cols]
    holds = [[bool(np.all((centre[xi] - half >= np.asarray(lab.lo) - 1e-9)
                          & (centre[xi] + half <= np.asarray(lab.hi) + 1e-9))) for lab in spec.labels]
             for xi in range(gx.size)]
    succ_q = {q: [spec.index(t) for s, t in spec.edges if spec.index(s) == q] for q in range(n_q)}
    succ_q[n_q] = [spec.index(t) for t in spec.init]
    marks = spec.accept or spec.persist
    succ, marked = {"LOSE": ["LOSE"]}, set()
    for q, xi in itertools.product(range(n_q + 1), range(gx.size)):
        succ[q, xi] = []
        for u, t in itertools.product(range(gu.size), succ_q[q]):
            if not holds[xi][t]:
                continue
            node = (q, xi, u, t)
            succ[q, xi].append(node)
            if spec.states[t] in marks:
                marked.add(node)
            lo, hi, inside = arrays.box(1, xi, u)
            cells = itertools.product(*(range(a, b + 1) for a, b in zip(lo, hi)))
            succ[node] = [(t, int(gx.flat(np.array(k) + gx.k_lo)[0])) for k in cells] if inside else ["LOSE"]
        succ[q, xi] = succ[q, xi] or ["LOSE"]
    return succ, marked


def _attractor(succ, ours, target, within):
    """The nodes of `within` from which the owner of `ours` forces a visit to `target`."""
    out = set(target) & within
    while True:
        new = {v for v in within - out
               if (any if ours(v) else all)(w in out for w in succ[v] if w in within)}
        if not new:
            return out
        out |= new


def _buchi(succ, ours, target):
    """McNaughton's algorithm: where the owner of `ours` visits `target` infinitely often."""
    w = set(succ)
    while True:
        trap = w - _attractor(succ, ours, target, w)
        if not trap:
            return w
        w -= _attractor(succ, lambda v: not ours(v), trap, w)


@pytest.mark.parametrize("a,network,spec", cases(default=()))
def test_growth_buchi_and_persist_by_frontier_are_the_full_games(a, network, spec):
    """Buchi's attractors and persistence's inner loop by frontier, against the full `among`."""
    from test_growth_bdd import frontier_and_full
    assert frontier_and_full(tiny(a, network), spec) > 0


@pytest.mark.parametrize("a, network, spec", cases({2}, ideal_only=True))
def test_growth_buchi_and_persist_match_a_brute_force_game(a, network, spec):
    """The winning entries of the growth game = the controller's region of the turn-based game
    (Buchi: McNaughton's algorithm on the marked moves; persistence: the complement of the
    environment's Buchi region on the unmarked ones), a different algorithm on a graph built
    cell by cell."""
    p = tiny(a, network)
    succ, marked = _arena(p, spec)
    ctrl = lambda v: v != "LOSE" and len(v) == 2
    if spec.accept:
        region = _buchi(succ, ctrl, marked)
    else:
        unmarked = {v for v in succ if not ctrl(v)} - marked
        region = set(succ) - _buchi(succ, lambda v: not ctrl(v), unmarked)
    game = GrowthGame(compute_growth_arrays(p), p, spec, p.theta_s)
    win, _ = fixpoint.solve(game, spec.kind)
    expected = sorted(q * game.n_s + xi for q, xi in (v for v in region if ctrl(v)))
    assert np.array_equal(np.flatnonzero(win.bits), expected) and expected


@pytest.mark.parametrize("case", [1, 2])
def test_growth_buchi_and_persist_controllers_in_closed_loop(case):
    """The controllers keep their promise on the plant: no sample outside its spec state's label,
    and the spec run the controller names visits the accepting state again and again (Buchi)
    or ends in `stay` (persistence): `advance` must pick a marked path where the strategy
    promised one, not merely the least rank."""
    a, network, spec = GROWTH_CASES[case]
    p = tiny(a, network)
    ctrl = nb.synthesize(nb.abstract(p, backend="explicit"), spec)
    report = simulate(p, ctrl, runs=4, seed=0, horizon=48)
    assert report.summary()["violations"] == 0 and len(report.runs) == 4
    marks = np.flatnonzero([q in (spec.accept or spec.persist) for q in spec.states])
    for run in report.runs:
        states = np.asarray(run.spec_state)
        states = states[states >= 0]
        assert states.size == 48
        if spec.accept:  # an accepting visit in each half of the run
            assert all(np.isin(part, marks).any() for part in np.array_split(states, 2))
        else:  # from some sample on, only staying states
            assert np.isin(states[-16:], marks).all()


@pytest.mark.heavy
@pytest.mark.parametrize("name", ["scots_dcdc_bdd.ncs", "scots_dcdc_bdd_recurrence.ncs"])
def test_scots_dcdc_persist_and_recurrence_give_scots_domains(name):
    """SCOTS's BDD DC-DC at its 201 x 201 grid: reach and stay in [1.1, 1.6] x [5.4, 5.9]
    (persist) and its two targets infinitely often (Buchi), each 37,816 cells as SCOTS
    reports; the same controller on both backends; 0 violations in closed loop."""
    p = nb.load(ROOT / "specs" / name)
    ctrl = {b: nb.synthesize(nb.abstract(p, backend=b)) for b in ("explicit", "bdd")}
    e, d = ctrl["explicit"], ctrl["bdd"]
    assert e.kind == ("persist" if "recurrence" not in name else "accept")
    assert e.info["initial_winning"] == d.info["initial_winning"] == 37_816
    assert np.array_equal(e.entries, d.entries) and np.array_equal(e.rank, d.rank)
    assert np.array_equal(e.words, d.words)
    report = simulate(p, e, runs=200, seed=0)
    assert report.summary()["violations"] == 0 and report.summary()["soundness_failures"] == 0


@pytest.mark.parametrize("backend", ["explicit", "bdd"])
def test_concise_persist_on_the_line_model(backend):
    """The concise product (DESIGN.md Sec. 6) on test_synthesis's line `F(x, u) = x + u`: the
    plant only moves right, so staying at 3 from some block on and visiting 3 infinitely often
    are one condition: the persist and the Buchi games win the same states, x_N + b <= 3 (what
    is held moves the next block), and the persist controller holds u = 0 once at 3."""
    from test_synthesis import entries, line_model, tube_end, visit_three_forever

    model = line_model(lambda x, u: x + u, backend)
    stay = persist("x", [2.9], [3.1], name="stay")
    won = {e[:4] for e in entries(nb.synthesize(model, stay))}
    assert won == {e[:4] for e in entries(nb.synthesize(model, visit_three_forever()))}
    assert won and all(tube_end(xi, b, n) + b <= 3 for xi, a, b, n in won)
    ctrl = nb.synthesize(model, stay)
    at_three = ctrl.decode(ctrl.key)[1] == 3
    assert at_three.any() and not ctrl.enabled_table[at_three][:, 1].any()  # u = 1 leaves 3
    assert ctrl.enabled_table[at_three][:, 0].all()


@pytest.mark.heavy
def test_recurrence_on_the_scots_vehicle_in_closed_loop():
    """SCOTS's recurrence targets T1 = [9, 9.5] x [0, 0.5] and T2 = [0, 0.5] x [0, 0.5] on
    specs/scots_vehicle.ncs's plant, without the obstacles (among them nothing wins without a
    periodic heading: specs/scots_vehicle_recurrence.ncs): the controller drives between the
    corners again and again, no sample outside its label, no real sample outside its box."""
    p = nb.load(ROOT / "specs" / "scots_vehicle.ncs")
    anywhere = BoxLabel((-INF, -INF), (INF, INF))
    t1, t2 = BoxLabel((9, 0), (9.5, 0.5)), BoxLabel((0, 0), (0.5, 0.5))
    spec = Automaton("patrol", ("x", "y"), ("to1", "at1", "to2", "at2"), (anywhere, t1, anywhere, t2),
                     frozenset(["to1", "at1"]), (("to1", "to1"), ("to1", "at1"), ("at1", "to2"), ("at1", "at2"),
                                                 ("to2", "to2"), ("to2", "at2"), ("at2", "to1"), ("at2", "at1")),
                     accept=frozenset(["at2"]))
    ctrl = nb.synthesize(nb.abstract(p, backend="explicit"), spec)
    assert ctrl.info["initial_winning"] > 80_000  # 89,233 of the 91,035 cells
    report = simulate(p, ctrl, runs=50, seed=0, horizon=400)
    summary = report.summary()
    assert summary["violations"] == 0 and summary["soundness_failures"] == 0
    for run in report.runs:  # each corner three times at least in 400 samples (120 s)
        states = np.asarray(run.spec_state)
        assert (states == spec.index("at1")).sum() >= 3 and (states == spec.index("at2")).sum() >= 3


def test_on_the_fly_synthesis_refuses_persistence():
    """`synthesis.lazy` decides safety and reach games only: a persist spec is refused by name
    (it would otherwise be searched as a reach game with no final state)."""
    problem = nb.load(ROOT / "specs" / "borri2012_loop_b_coarse.ncs")
    with pytest.raises(nb.SpecError, match="persist states .a co-Buchi game."):
        nb.synthesize(problem, persist(("z1", "z2"), (-0.2, -0.2), (0.2, 0.2)), lazy=True, x0=[0.5, 0.5])


def test_persist_states_a_run_cannot_stay_in_are_named():
    """`Automaton.check`: a persist state with no way to stay among the persist states forever
    (b -> a only, a not persisting) is named; one that leads into a persisting cycle is not."""
    box = BoxLabel((0.0,), (1.0,))
    spec = Automaton("p", ("x",), ("a", "b", "c", "d"), (box,) * 4, frozenset(["a"]),
                     (("a", "b"), ("b", "a"), ("a", "c"), ("c", "d"), ("d", "d")),
                     persist=frozenset(["b", "c", "d"]))
    messages = spec.check()
    assert any("persist states from which no run stays" in m and m.endswith(": b") for m in messages)
    assert not persist("x", [0], [1]).check()
