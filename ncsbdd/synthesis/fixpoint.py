"""The games of DESIGN.md Sec. 6, written once over a set protocol.

A game offers its sets (`close`, `final`, `false`) and two operators:

- `cpre(Z, among, marked)`: the robust controllable predecessor
  `exists u: forall N': exists p' in Post(p), |p'| = N': the next entry lies in Z`,
  at the entries of the set `among` only (all entries when None): the iterates are monotone, so
  each step needs it only where the answer can still change. With `marked` (a set that
  contains `Z`), a *marked* move may instead land in `marked`:
  `... : the next entry lies in Z, or the move is marked and it lies in marked`;
- `enabled(Z, among, marked)`: the pairs `(entry, u)` of that formula, before `exists u`, at
  the entries of `among` only (all when None);
- optionally `touching(S)`: a superset of the entries with some move (any input, hold count,
  spec path) with some successor in `S`, an existential pre-image (one relational product,
  cheaper than a CPre's universal one). A game that offers it gets the loops its attribute
  `frontier` names (default: all of `LOOPS`: `attractor`, `safety`, persistence's inner loop)
  by frontier, the CPre asked at the entries that can still change only; one that does not
  (the explicit games: their CPre is a sweep either way) gets the full `among`. Both give the
  same sets and layers.

A move is a block played with its spec path (DESIGN.md Sec. 4b, 6); the spec says which blocks
are *marked*: for `accept` (Buchi) those whose path visits an accepting state, for `persist`
(co-Buchi) those whose path stays in persist states (`Automaton.marked`). The concise product's
entries carry their block's path, so there a move is marked when the entry it leaves is
(`EntryMarks`); the growth-bound game's entries carry the last spec state only, so the mark is
the matched path's, decided inside its CPre.

Sets support `&`, `|`, `~` and `==` (equality of sets, a bool); a set of entries `&` a set of
pairs `(entry, u)` restricts the pairs to those entries. The explicit backend's sets are masks
over the product entries, the BDD backend's are BDDs: the loops below are the same for both.
The winning set and its layers come first; the controller is built from them in a separate
step (`strategy`, a fold over the layers with the targets `rules` gives each).
"""

from __future__ import annotations

from typing import Callable

from ..progress import progress

__all__ = ["LOOPS", "safety", "attractor", "reach", "buchi", "persist", "solve", "rules", "strategy", "run",
           "KINDS", "EntryMarks"]

#: the game of each spec kind (`Automaton.kind`)
KINDS = ("safety", "final", "accept", "persist")


def _noop() -> None:
    pass


#: the loops that may go by frontier (a game's `frontier` names those it wants)
LOOPS = ("attractor", "safety", "persist")


def _touching(game, loop: str):
    """The game's optional `touching`, where its `frontier` (default: every loop of `LOOPS`)
    names `loop`; None otherwise."""
    touching = getattr(game, "touching", None)
    return touching if loop in getattr(game, "frontier", LOOPS) else None


def safety(game, step: Callable[[], None] = _noop):
    """`nu Z. Close and CPre(Z)`: the entries from which the play can stay in `Close` forever.

    With `game.touching`, from the second iteration on only the entries with a successor in
    the set lost last round can leave: a witness of `Z_k in CPre(Z_{k-1})` whose successors
    miss `Z_{k-1} - Z_k` keeps them in `Z_k`, so
    `Z_{k+1} = (Z_k - touching(lost)) | CPre(Z_k) at Z_k & touching(lost)`.

    Returns
    -------
    win, layers
        The winning set, and `[win]` (every winning entry has rank 0).
    """
    touching = _touching(game, "safety")
    z, lost = game.close, None
    while True:
        step()
        if lost is None or touching is None:
            z_next = game.cpre(z, z)  # = Close and CPre(Z): the iterates shrink, so within Z
        else:
            near = z & touching(lost)  # only these can leave
            z_next = z if near == game.false else (z & ~near) | game.cpre(z, near)
        if z_next == z:
            return z, [z]
        lost, z = z & ~z_next, z_next


def attractor(game, base, step: Callable[[], None] = _noop, marked=None):
    """`mu Y. Close and (base or CPre(Y))` (with `marked`: `CPre(Y; marked)`, the marked moves
    may land in `marked`), with its layers.

    With `game.touching`, from the second iteration on only the entries touching the newest
    layer can join: one that joins at `k + 1` has a move all of whose successors lie in `Y_k`
    (or, marked, in `marked`, which holds `Y_k`: such a move joins at the first iteration), and
    not all in `Y_{k-1}`, else it would have joined at `k`; so one lies in the layer `k`.

    Returns
    -------
    y, layers
        The attractor, and `layers[k]`: the entries that joined at iteration `k` (their rank);
        `layers[0] = Close and base`.
    """
    touching = _touching(game, "attractor")
    y = game.close & base
    layers = [y]
    while True:
        step()
        among = game.close & ~y  # the iterates grow: only the entries not yet in Y
        if touching is not None and len(layers) > 1:
            among = among & touching(layers[-1])
        new = game.false if among == game.false else game.cpre(y, among, marked)
        if new == game.false:
            return y, layers
        layers.append(new)
        y = y | new


def reach(game, step: Callable[[], None] = _noop):
    """`mu Y. Close and (Final or CPre(Y))`: reach a final entry while staying in `Close`."""
    return attractor(game, game.final, step)


def buchi(game, step: Callable[[], None] = _noop):
    """`nu Z. mu Y. Close and CPre(Y; Z)`: marked (accepting) moves infinitely often.

    `CPre(Y; Z)`: a move into `Y`, or a marked move into `Z`. Where the marks lie on the
    entries (the concise product) this is Sec. 6's `nu Z. mu Y. Close and ((Acc and CPre(Z))
    or CPre(Y))`; on the growth-bound model the matched path of the move is accepting (Sec. 4b).

    Returns
    -------
    win, layers
        The winning set and the layers of its last attractor (rank 0: the entries with a
        marked move that stays winning; rank `k`: a move below `k` or a marked one).
    """
    z = game.close
    while True:
        base = game.cpre(game.false, game.close, z)  # a marked move into Z: Acc and CPre(Z)
        y, layers = attractor(game, base, step, marked=z)
        assert (y & ~z) == game.false, "the attractor of a Buchi iterate stays inside it"
        if y == z:
            return z, layers
        z = y


def persist(game, step: Callable[[], None] = _noop):
    """`mu X. nu Y. Close and CPre(X; Y)`: from some move on, every move is marked (FG S).

    `CPre(X; Y)`: a move into `X`, or a marked (staying) move into `Y`. Where the marks lie on
    the entries (`S`, the concise product) this is Sec. 6's
    `mu X. nu Y. (S and CPre(Y)) or CPre(X)`. The inner greatest fixed point keeps the
    entries that can stay marked until they move into `X`; the outer one grows `X` by them.
    With `game.touching` the inner one restricts to what is still alive as `safety` does (the
    moves into `X` do not change within it).

    Returns
    -------
    win, layers
        The winning set and the layers of the outer fixed point: `layers[k]` the entries added
        at its iteration `k` (`layers[0]`: those that can stay marked forever); `[false]` when
        none wins. At layer `k` a move goes below `k`, or is marked and stays within layer `k`.
    """
    touching = _touching(game, "persist")
    x, layers = game.false, []
    while True:
        y, lost = game.close, None
        while True:  # nu Y: only the entries of Y outside X can still leave it
            step()
            among = y & ~x
            if lost is None or touching is None:
                y_next = x | game.cpre(x, among, y)
            else:  # as in `safety`: only those with a successor lost last round
                near = among & touching(lost)
                y_next = y if near == game.false else (y & ~near) | game.cpre(x, near, y)
            if y_next == y:
                break
            lost, y = y & ~y_next, y_next
        new = y & ~x
        if new == game.false:
            assert all((a & b) == game.false for i, a in enumerate(layers) for b in layers[i + 1:]), \
                "the layers of the outer fixed point are disjoint"
            return x, layers or [game.false]
        layers.append(new)
        x = y


def solve(game, kind: str, step: Callable[[], None] = _noop):
    """`(win, layers)` of the game `kind` in `KINDS`."""
    return {"safety": safety, "final": reach, "accept": buchi, "persist": persist}[kind](game, step)


def rules(layers, kind: str) -> list:
    """The strategy of a solved game as `(target, layer, marked)` triples: at the entries of
    `layer` an input is enabled when it keeps every successor in `target` (or, by a marked
    move, in `marked`; None: no marked move counts).

    - `safety`, `final`: rank 0 keeps the play winning; rank `k > 0` moves below `k`;
    - `accept`: rank `k` moves below `k` or by a marked move stays winning (at rank 0 only the
      marked move: a play that stays at rank 0 moves marked infinitely often);
    - `persist`: layer `k` moves below `k` or by a marked move stays within layers `0..k` (a
      play that stays at layer `k` moves marked from then on).

    `kind` is required: the reach rule on a Buchi game's layers would enable, at rank 0, inputs
    that stay winning without ever marking.
    """
    win = layers[0]
    for layer in layers[1:]:
        win = win | layer
    out, below = [], None
    for k, layer in enumerate(layers):
        if kind == "accept":
            out.append((below if k else win & ~win, layer, win))  # win & ~win: the empty set
        elif kind == "persist":
            upto = layer if below is None else below | layer
            out.append((below if k else layer & ~layer, layer, upto))
        else:
            out.append((win if k == 0 else below, layer, None))
        below = layer if below is None else below | layer
    return out


def strategy(game, layers, kind: str):
    """The maximal controller from the layers of a solved game: pairs `(entry, u)`, the union of
    `enabled(target, layer, marked)` over `rules(layers, kind)`."""
    controller = None
    for target, layer, marked in rules(layers, kind):
        pairs = game.enabled(target, layer, marked)
        controller = pairs if controller is None else controller | pairs
    return controller


def run(game, kind: str, desc: str, quiet: bool = True):
    """`solve` then `strategy`, with a progress bar: `(win, layers, enabled, iterations)`."""
    bar = progress(desc=desc, quiet=quiet, unit="iter")
    count = [0]

    def step() -> None:
        count[0] += 1
        bar.update()

    win, layers = solve(game, kind, step)
    bar.close()
    return win, layers, strategy(game, layers, kind), count[0]


class EntryMarks:
    """The marked `cpre` and `enabled` of a game whose marks lie on its entries (the concise
    product, where an entry is a block with its path): a move is marked when the entry it
    leaves is, so

        cpre(Z, among, marked) = cpre(Z | marked, among & marks) | cpre(Z, among & ~marks)

    and likewise `enabled`. Each part is kept with its target: the loops ask again at the same
    target for fewer entries (an attractor's step, an inner greatest fixed point), which is the
    kept answer restricted (a CPre is decided entry by entry).

    Parameters
    ----------
    cpre, enabled : callable
        The game's unmarked `cpre(Z, among)` and `enabled(Z, among)`.
    marks : set
        The marked entries (a set of the game's algebra).
    close, false : set
        The game's `close` and `false`.
    """

    def __init__(self, cpre, enabled, marks, close, false):
        self._cpre, self._enabled, self.marks, self.close, self.false = cpre, enabled, marks, close, false
        self._kept: list = []  # (target, among, cpre(target, among)), the last two asked

    def _part(self, target, among):
        for t, at, out in self._kept:
            if t == target and (among & ~at) == self.false:
                return out & among
        out = self._cpre(target, among)
        self._kept = [k for k in self._kept if not k[0] == target][-1:] + [(target, among, out)]
        return out

    def cpre(self, z, among, marked):
        among = self.close if among is None else among
        on, off = among & self.marks, among & ~self.marks
        out = self.false
        if on != self.false:
            out = out | self._part(z | marked, on)
        if off != self.false and z != self.false:  # CPre of the empty set is empty here
            out = out | self._part(z, off)
        return out

    def enabled(self, z, among, marked):
        among = self.close if among is None else among
        on, off = among & self.marks, among & ~self.marks
        parts = []
        if on != self.false:
            parts.append(self._enabled(z | marked, on))
        if off != self.false:
            parts.append(self._enabled(z, off))
        if not parts:
            return self._enabled(z, among)  # no entry to evaluate: the empty set of pairs
        out = parts[0]
        for p in parts[1:]:
            out = out | p
        return out
