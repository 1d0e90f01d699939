"""Specification automata (DESIGN.md section 5): finite automata whose states carry labels
(`labels.py`).

The builders `trajectory`, `safe`, `reach` and `persist` make the automata of the problem
file's patterns; `Automaton` takes any other.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Iterable, Sequence, Union

import numpy as np

from ..errors import SpecError
from ..expr import Expr
from .labels import TOLERANCE, WHERE_AT, BoxLabel, Label, PointLabel, SpecWarning, _floats, label_from_dict

if TYPE_CHECKING:
    import networkx as nx

__all__ = [
    "TOLERANCE", "Label", "PointLabel", "BoxLabel", "label_from_dict", "Automaton", "SpecWarning",
    "trajectory", "safe", "reach", "persist", "WHERE_AT",
]


def _coords(coords: Union[str, Sequence[str]]) -> tuple[str, ...]:
    result = (coords,) if isinstance(coords, str) else tuple(coords)
    if not result or not all(isinstance(c, str) and c for c in result):
        raise SpecError(f"coords must be a name or a non-empty sequence of names, got {coords!r}")
    if len(set(result)) != len(result):
        raise SpecError(f"coords name a coordinate twice: {result}")
    return result


@dataclass(frozen=True)
class Automaton:
    """A specification automaton Q = (Xq, Xq0, ->q) with labels on `coords`.

    Parameters
    ----------
    name : str
        The spec's name (as in the problem file).
    coords : tuple of str
        The plant states the labels constrain (a str is one coordinate).
    states : tuple of str
        State names, in order; `index` gives the position.
    labels : tuple of Label
        One label per state, aligned with `states`, each of dimension ``len(coords)``.
    init : frozenset of str
        Initial states.
    edges : tuple of (str, str)
        Transitions ``q -> q'`` (duplicates dropped, order kept).
    final : frozenset of str
        States that end a finite-horizon run (reachability; DESIGN.md section 6).
    accept : frozenset of str
        States to visit infinitely often (Buchi).
    persist : frozenset of str
        States to end in: from some block on, every state of the run is one of them
        (persistence, FG; co-Buchi). One kind of `final`, `accept`, `persist` per automaton.

    Raises
    ------
    SpecError
        Unknown or duplicated state names, misaligned or mis-dimensioned labels.
    """

    name: str
    coords: tuple[str, ...]
    states: tuple[str, ...]
    labels: tuple[Label, ...]
    init: frozenset[str]
    edges: tuple[tuple[str, str], ...]
    final: frozenset[str] = frozenset()
    accept: frozenset[str] = frozenset()
    persist: frozenset[str] = frozenset()

    def __post_init__(self):
        owner = f"Automaton {self.name!r}"
        coords = _coords(self.coords)
        states = tuple(self.states)
        if not states:
            raise SpecError(f"{owner}: no states")
        if len(set(states)) != len(states):
            twice = sorted({q for q in states if states.count(q) > 1})
            raise SpecError(f"{owner}: duplicated states: {', '.join(twice)}")
        labels = tuple(self.labels)
        if len(labels) != len(states):
            raise SpecError(f"{owner}: {len(labels)} labels for {len(states)} states")
        for q, label in zip(states, labels):
            if not isinstance(label, (PointLabel, BoxLabel)):
                raise SpecError(f"{owner}: state {q}: label must be a PointLabel or BoxLabel")
            if label.dim != len(coords):
                raise SpecError(f"{owner}: state {q}: label has dimension {label.dim}, "
                                f"expected {len(coords)} (over {', '.join(coords)})")
        known = set(states)

        def names(group, what):
            group = frozenset([group] if isinstance(group, str) else group)
            unknown = sorted(group - known)
            if unknown:
                raise SpecError(f"{owner}: {what} names unknown states: {', '.join(unknown)}")
            return group

        init, final, accept = names(self.init, "init"), names(self.final, "final"), names(self.accept, "accept")
        persist = names(self.persist, "persist")
        if sum(map(bool, (final, accept, persist))) > 1:
            raise SpecError(f"{owner}: give one kind of final, accept or persist states, not several")
        if not init:
            raise SpecError(f"{owner}: no initial state")
        edges = []
        for edge in self.edges:
            try:
                source, target = edge
            except (TypeError, ValueError):
                raise SpecError(f"{owner}: an edge must be a pair (source, target), got {edge!r}") from None
            names((source, target), f"edge {source} -> {target}")
            if (source, target) not in edges:
                edges.append((source, target))
        succ = {q: [] for q in states}
        for source, target in edges:
            succ[source].append(target)
        for attribute, value in (("coords", coords), ("states", states), ("labels", labels),
                                 ("init", init), ("edges", tuple(edges)), ("final", final),
                                 ("accept", accept), ("persist", persist),
                                 ("_succ", {q: tuple(t) for q, t in succ.items()}),
                                 ("_index", {q: i for i, q in enumerate(states)})):
            object.__setattr__(self, attribute, value)

    @property
    def dim(self) -> int:
        """Number of coordinates the labels constrain."""
        return len(self.coords)

    @property
    def kind(self) -> str:
        """The game this automaton poses: `"final"` (reach), `"accept"` (Buchi), `"persist"`
        (co-Buchi) or `"safety"`."""
        return "final" if self.final else "accept" if self.accept else "persist" if self.persist else "safety"

    def marked(self, paths: np.ndarray) -> np.ndarray:
        """Which blocks the acceptance marks, given as rows of state indices (padded with -1):
        for `accept`, those that visit an accepting state (a Buchi run has infinitely many);
        for `persist`, those whose every state persists (a co-Buchi run has, from some block
        on, only these); for the other kinds none.

        Parameters
        ----------
        paths : ndarray (P, L) int

        Returns
        -------
        ndarray (P,) bool
        """
        paths = np.asarray(paths, dtype=np.int64).reshape(len(paths), -1)
        which = self.accept or self.persist
        flags = np.array([q in which for q in self.states] + [False])
        if self.persist:
            return np.where(paths >= 0, flags[paths], True).all(axis=1)
        return flags[paths].any(axis=1) if self.accept else np.zeros(len(paths), dtype=bool)

    def index(self, state: str) -> int:
        """Position of `state` in `states` (and of its label in `labels`).

        Raises
        ------
        SpecError
            `state` is not a state of the automaton.
        """
        try:
            return self._index[state]
        except KeyError:
            raise SpecError(f"Automaton {self.name!r}: no state {state!r}") from None

    def successors(self, state: str) -> tuple[str, ...]:
        """States ``q'`` with ``state -> q'``, in edge order."""
        return self._succ[self.states[self.index(state)]]

    def label(self, state: str) -> Label:
        """The label of `state`."""
        return self.labels[self.index(state)]

    def graph(self) -> nx.DiGraph:
        """The transition graph, one node per state."""
        import networkx as nx  # on use: a fifth of `import ncsbdd`

        graph = nx.DiGraph()
        graph.add_nodes_from(self.states)
        graph.add_edges_from(self.edges)
        return graph

    def check(self) -> list[str]:
        """Warnings about a well-formed automaton that is probably not what was meant.

        Returns
        -------
        list of str
            One message per finding, naming the states: states unreachable from `init`;
            blocking states (no successor; a `final` state may end a run and is not
            reported); `accept` states on no cycle (they cannot be visited infinitely often);
            `persist` states from which no run stays among them forever.
        """
        # a spec's graph is a handful of states: a search each, not networkx (0.3 s to import)
        succ = {q: [t for s, t in self.edges if s == q] for q in self.states}

        def after(starts) -> set:
            """The states reached from `starts` by one edge or more."""
            seen, todo = set(), [t for q in starts for t in succ[q]]
            while todo:
                q = todo.pop()
                if q not in seen:
                    seen.add(q)
                    todo.extend(succ[q])
            return seen

        owner = f"automaton {self.name!r}"
        messages = []
        reachable = set(self.init) | after(self.init)
        unreachable = [q for q in self.states if q not in reachable]
        if unreachable:
            messages.append(f"{owner}: states unreachable from init: {', '.join(unreachable)}")
        blocking = [q for q in self.states if not succ[q] and q not in self.final]
        if blocking:
            messages.append(f"{owner}: blocking states (no successor, not final): {', '.join(blocking)}")
        if self.accept:
            acyclic = [q for q in self.states if q in self.accept and q not in after([q])]
            if acyclic:
                messages.append(f"{owner}: accept states on no cycle (cannot be visited "
                                f"infinitely often): {', '.join(acyclic)}")
        if self.persist:  # the greatest set of persist states each with a successor in it
            stay = set(self.persist)
            while True:
                keep = {q for q in stay if any(t in stay for t in succ[q])}
                if keep == stay:
                    break
                stay = keep
            stuck = [q for q in self.states if q in self.persist and q not in stay]
            if stuck:
                messages.append(f"{owner}: persist states from which no run stays among the "
                                f"persist states forever: {', '.join(stuck)}")
        return messages

    def validate(self) -> list[str]:
        """`check`, with each message also issued as a `SpecWarning`.

        Returns
        -------
        list of str
            The messages of `check`.
        """
        messages = self.check()
        for message in messages:
            warnings.warn(message, SpecWarning, stacklevel=2)
        return messages


def trajectory(coords: Union[str, Sequence[str]], points: Iterable, *,
               name: str = "trajectory") -> Automaton:
    """The chain automaton ``q0 -> q1 -> ... -> q_{k-1}``, the last state looping on itself.

    Parameters
    ----------
    coords : str or sequence of str
        The plant states the points are on.
    points : iterable
        The k points: numbers when there is one coordinate, else sequences of
        ``len(coords)`` numbers. State ``q_i`` carries ``PointLabel(points[i])``.
    name : str
        The automaton's name.

    Returns
    -------
    Automaton
        States ``q0 .. q{k-1}``, init ``{q0}``.
    """
    coords = _coords(coords)
    labels = []
    for i, point in enumerate(points):
        label = PointLabel(_floats(point, f"trajectory {name!r}: point {i}"))
        if label.dim != len(coords):
            raise SpecError(f"trajectory {name!r}: point {i} has {label.dim} coordinates, "
                            f"expected {len(coords)} (over {', '.join(coords)})")
        labels.append(label)
    if not labels:
        raise SpecError(f"trajectory {name!r}: no points")
    states = tuple(f"q{i}" for i in range(len(labels)))
    edges = tuple(zip(states, states[1:])) + ((states[-1], states[-1]),)
    return Automaton(name, coords, states, tuple(labels), frozenset([states[0]]), edges)


def safe(coords: Union[str, Sequence[str]], lo, hi, *, name: str = "safe", where: Sequence[Expr] = (),
         where_at: str = "box") -> Automaton:
    """The safety pattern: one state ``safe`` labelled ``[lo, hi]``, initial, looping on itself.

    Parameters
    ----------
    coords : str or sequence of str
        The plant states the box is on.
    lo, hi : float or sequence of float
        Corners of the box to stay in.
    name : str
        The automaton's name.
    where, where_at
        Conditions `g >= 0` over `coords` that the label adds to the box (`BoxLabel`).

    Returns
    -------
    Automaton
    """
    coords = _coords(coords)
    label = BoxLabel(lo, hi, (), tuple(where), coords if where else (), where_at)
    return Automaton(name, coords, ("safe",), (label,), frozenset(["safe"]),
                     (("safe", "safe"),))


def reach(coords: Union[str, Sequence[str]], target_lo, target_hi,
          avoid: Iterable = (), *, name: str = "reach", where: Sequence[Expr] = (),
          where_at: str = "box") -> Automaton:
    """The reach-avoid pattern: reach ``[target_lo, target_hi]`` and never enter an avoid box.

    Parameters
    ----------
    coords : str or sequence of str
        The plant states the boxes are on.
    target_lo, target_hi : float or sequence of float
        Corners of the target box.
    avoid : iterable of (lo, hi)
        Boxes to keep out of, before and in the target.
    name : str
        The automaton's name.
    where, where_at
        Conditions `g >= 0` over `coords` that the target adds to its box (`BoxLabel`).

    Returns
    -------
    Automaton
        States ``go`` (everywhere but the avoid boxes) and ``target``, edges
        ``go -> go``, ``go -> target``, ``target -> target``, init ``{go, target}``,
        final ``{target}``.
    """
    coords = _coords(coords)
    avoid = tuple(avoid)
    n = len(coords)
    everywhere = BoxLabel((-math.inf,) * n, (math.inf,) * n, avoid)
    target = BoxLabel(target_lo, target_hi, avoid, tuple(where), coords if where else (), where_at)
    return Automaton(name, coords, ("go", "target"), (everywhere, target),
                     frozenset(["go", "target"]),
                     (("go", "go"), ("go", "target"), ("target", "target")),
                     final=frozenset(["target"]))


def persist(coords: Union[str, Sequence[str]], lo, hi, avoid: Iterable = (), *,
            name: str = "persist", where: Sequence[Expr] = (), where_at: str = "box") -> Automaton:
    """The persistence pattern (reach and stay, FG S): from some time on, stay in ``[lo, hi]``
    (and never enter an avoid box, before or after).

    Parameters
    ----------
    coords : str or sequence of str
        The plant states the boxes are on.
    lo, hi : float or sequence of float
        Corners of the box `S` to end in.
    avoid : iterable of (lo, hi)
        Boxes to keep out of, always.
    name : str
        The automaton's name.
    where, where_at
        Conditions `g >= 0` over `coords` that `S` adds to its box (`BoxLabel`).

    Returns
    -------
    Automaton
        States ``go`` (everywhere but the avoid boxes) and ``stay`` (`S`), every edge between
        them, init both, persist ``{stay}``: a run persists when it ends in ``stay``. The edge
        ``stay -> go`` matters: the controller may name ``stay`` at a block it is not yet sure
        to keep in `S` and go back when the plant leaves (Sec. 4b: the path is chosen before the
        successor is known).
    """
    coords = _coords(coords)
    avoid = tuple(avoid)
    n = len(coords)
    everywhere = BoxLabel((-math.inf,) * n, (math.inf,) * n, avoid)
    inside = BoxLabel(lo, hi, avoid, tuple(where), coords if where else (), where_at)
    return Automaton(name, coords, ("go", "stay"), (everywhere, inside), frozenset(["go", "stay"]),
                     (("go", "go"), ("go", "stay"), ("stay", "stay"), ("stay", "go")),
                     persist=frozenset(["stay"]))
