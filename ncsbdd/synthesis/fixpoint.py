"""The games of DESIGN.md Sec. 6, written once over a set protocol.

A game offers its sets (`close`, `final`, `accept`, `false`) and two operators:

- `cpre(Z, among)`: the robust controllable predecessor
  `exists u: forall N': exists p' in Post(p), |p'| = N': (xi', b, u, N') is a state and Z(...)`,
  at the entries of the set `among` only (all entries when None): the iterates are monotone, so
  each step needs it only where the answer can still change;
- `enabled(Z, among)`: the pairs `(entry, u)` of that formula, before `exists u`, at the
  entries of `among` only (all when None).

Sets support `&`, `|`, `~` and `==` (equality of sets, a bool); a set of entries `&` a set of
pairs `(entry, u)` restricts the pairs to those entries. The explicit backend's sets are masks
over the product entries, the BDD backend's are BDDs: the loops below are the same for both.
The winning set and its iterants come first; the controller is built from them in a separate
step (`strategy`).
"""

from __future__ import annotations

from typing import Callable

__all__ = ["safety", "attractor", "reach", "buchi", "solve", "strategy", "run"]


def _noop() -> None:
    pass


def safety(game, step: Callable[[], None] = _noop):
    """`nu Z. Close and CPre(Z)`: the entries from which the play can stay in `Close` forever.

    Returns
    -------
    win, layers
        The winning set, and `[win]` (every winning entry has rank 0).
    """
    z = game.close
    while True:
        step()
        z_next = game.cpre(z, z)  # = Close and CPre(Z): the iterates shrink, so within Z
        if z_next == z:
            return z, [z]
        z = z_next


def attractor(game, base, step: Callable[[], None] = _noop):
    """`mu Y. Close and (base or CPre(Y))`, with its layers.

    Returns
    -------
    y, layers
        The attractor, and `layers[k]`: the entries that joined at iteration `k` (their rank);
        `layers[0] = Close and base`.
    """
    y = game.close & base
    layers = [y]
    while True:
        step()
        new = game.cpre(y, game.close & ~y)  # the iterates grow: only the entries not yet in Y
        if new == game.false:
            return y, layers
        layers.append(new)
        y = y | new


def reach(game, step: Callable[[], None] = _noop):
    """`mu Y. Close and (Final or CPre(Y))`: reach a final entry while staying in `Close`."""
    return attractor(game, game.final, step)


def buchi(game, step: Callable[[], None] = _noop):
    """`nu Z. mu Y. Close and ((Acc and CPre(Z)) or CPre(Y))`: accepting entries infinitely often.

    Returns
    -------
    win, layers
        The winning set and the layers of its last attractor (rank 0: accepting entries that
        can go on winning).
    """
    z = game.close
    while True:
        y, layers = attractor(game, game.cpre(z, game.accept), step)
        if y == z:
            return z, layers
        z = y


def solve(game, kind: str, step: Callable[[], None] = _noop):
    """`(win, layers)` of the game `kind` in {"safety", "final", "accept"}."""
    return {"safety": safety, "final": reach, "accept": buchi}[kind](game, step)


def strategy(game, layers):
    """The maximal controller from the layers of a solved game: pairs `(entry, u)`.

    At rank 0 (all of a safety game) an input is enabled when it keeps every successor
    winning; at rank `k > 0` when it brings every successor below rank `k`.
    """
    win = layers[0]
    for layer in layers[1:]:
        win = win | layer
    controller, below = game.enabled(win, layers[0]), layers[0]
    for layer in layers[1:]:
        controller = controller | game.enabled(below, layer)
        below = below | layer
    return controller


def run(game, kind: str, desc: str, quiet: bool = True):
    """`solve` then `strategy`, with a progress bar: `(win, layers, enabled, iterations)`."""
    from ..progress import progress

    bar = progress(desc=desc, quiet=quiet, unit="iter")
    count = [0]

    def step() -> None:
        count[0] += 1
        bar.update()

    win, layers = solve(game, kind, step)
    bar.close()
    return win, layers, strategy(game, layers), count[0]
