"""The set algebra a game offers `fixpoint.py`, written down (as `dd/_abc.py` writes a BDD's).

Four games implement it: the concise product on arrays (`explicit.ExplicitGame`) and on BDDs
(`bdd.BddGame`), the growth-bound model on arrays (`growth.game.GrowthGame`) and on BDDs
(`growth.bdd.BddGrowthGame`). `fixpoint.py`'s loops (safety, attractor layers, Buchi,
persistence, the strategy) are written once against this protocol; the four differ only in how
they hold a set and how they compute `cpre`. `tests/test_games.py` checks the loops against
hand-solved games through a fifth, literal implementation.
"""

from __future__ import annotations

from typing import Protocol, TypeVar, runtime_checkable

__all__ = ["EntrySet", "PairSet", "Game"]

S = TypeVar("S", bound="EntrySet")


@runtime_checkable
class EntrySet(Protocol):
    """A set of entries of the game (product states). `==` is set equality, a bool."""

    def __and__(self: S, other: S) -> S: ...
    def __or__(self: S, other: S) -> S: ...
    def __invert__(self: S) -> S: ...
    def __eq__(self, other: object) -> bool: ...


@runtime_checkable
class PairSet(Protocol):
    """A set of pairs `(entry, u)`: the strategy's enabled inputs. `|` unions two of them."""

    def __or__(self, other): ...


@runtime_checkable
class Game(Protocol):
    """What a game offers its fixed points.

    Attributes
    ----------
    close : EntrySet
        The entries that are states of the model and satisfy their spec labels.
    final : EntrySet
        The entries whose spec path visits a `final` state (empty for other kinds).
    false : EntrySet
        The empty set.

    Notes
    -----
    The `among` contract: `cpre(Z, among, marked)` and `enabled(Z, among, marked)` answer at
    the entries of `among` only, and are exact there; outside `among` a `cpre` is empty and an
    `enabled` has no pair. The loops pass the entries where the answer can still change (a
    safety iterate's own entries, an attractor's entries not yet in it), so a backend may
    restrict its work to them, and may keep what it computed for `among` to answer the
    `enabled` that asks for the same `Z` and `among` next (the strategy asks layer by layer).
    None stands for every entry.

    `marked` (a set containing `Z`, or None): a *marked* move (its spec path visits an
    accepting state, or stays in the persist states: `Automaton.marked`) may land in `marked`
    instead of `Z`; None: no move is marked.

    Optional, not part of the checked protocol: `touching(S)`, a superset (never a subset) of
    the entries with some move (any input, hold count, spec path) with some successor in `S`,
    and `frontier`, the loops of `fixpoint.LOOPS` that use it (all when absent). With both,
    `fixpoint` asks `cpre` only at the entries touching the newest attractor layer, or the set
    a greatest fixed point lost last round (its docstrings say why that is the same game). Both
    BDD games offer `touching` with an empty `frontier`: on the benchmarks the pre-image costs
    more than the smaller `among` saves (their `frontier` attributes say by how much).
    """

    close: EntrySet
    final: EntrySet
    false: EntrySet

    def cpre(self, z: EntrySet, among: EntrySet | None = None, marked: EntrySet | None = None) -> EntrySet:
        """`exists u: forall N': exists p' in Post(p), |p'| = N'`: the next entry lies in `z` (or
        the move is marked and it lies in `marked`), at the entries of `among`."""
        ...

    def enabled(self, z: EntrySet, among: EntrySet | None = None, marked: EntrySet | None = None) -> PairSet:
        """The pairs `(entry, u)` of `cpre`'s formula before `exists u`, at the entries of `among`."""
        ...
