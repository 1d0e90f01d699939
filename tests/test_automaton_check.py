"""`Automaton.check` (unreachable, blocking and acyclic accepting states) against networkx's
graph algorithms on random small automata."""

from __future__ import annotations

import networkx as nx
from hypothesis import given, settings, strategies as st

from ncsbdd.spec.automaton import Automaton, BoxLabel


def _reference(states, edges, init, final, accept) -> list[str]:
    graph = nx.DiGraph()
    graph.add_nodes_from(states)
    graph.add_edges_from(edges)
    reachable = set(init).union(*(nx.descendants(graph, q) for q in init))
    on_cycle = {q for q, _ in nx.selfloop_edges(graph)}
    for component in nx.strongly_connected_components(graph):
        if len(component) > 1:
            on_cycle |= component
    return ([q for q in states if q not in reachable],
            [q for q in states if graph.out_degree(q) == 0 and q not in final],
            [q for q in states if q in accept and q not in on_cycle])


@settings(max_examples=40, deadline=None)
@given(data=st.data(), n=st.integers(1, 6), kind=st.sampled_from(["final", "accept"]))
def test_check_finds_what_networkx_finds(data, n, kind):
    states = tuple(f"q{i}" for i in range(n))
    edges = tuple(dict.fromkeys(data.draw(st.lists(st.tuples(st.sampled_from(states), st.sampled_from(states)),
                                                   max_size=10))))
    init = frozenset(data.draw(st.lists(st.sampled_from(states), min_size=1, max_size=2)))
    marked = frozenset(data.draw(st.lists(st.sampled_from(states), max_size=3)))
    final, accept = (marked, frozenset()) if kind == "final" else (frozenset(), marked)
    label = BoxLabel((0.0,), (1.0,))
    aut = Automaton("a", ("x",), states, (label,) * n, init, edges, final=final, accept=accept)
    unreachable, blocking, acyclic = _reference(states, edges, init, final, accept)
    messages = aut.check()
    assert any("unreachable" in m for m in messages) == bool(unreachable)
    assert any("blocking" in m for m in messages) == bool(blocking)
    assert any("no cycle" in m for m in messages) == bool(acyclic)
    for found, what in ((unreachable, "unreachable"), (blocking, "blocking"), (acyclic, "no cycle")):
        if found:
            message = next(m for m in messages if what in m)
            assert message.rsplit(": ", 1)[1] == ", ".join(found)
