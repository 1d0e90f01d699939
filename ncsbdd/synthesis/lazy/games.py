"""The two on-the-fly loops over a `Search`: safety (greatest fixed point, losses propagated
back) and `final` (least fixed point, wins counted back)."""

from __future__ import annotations

from collections import deque

import numpy as np

from .search import LOST, OPEN, WON, Search

__all__ = ["safety", "reach"]

#: states whose hold-forever orbits are integrated together
SETTLE_BATCH = 256


def safety(search: Search, bar, stop) -> None:
    """Greatest fixed point: optimistic states, losses propagated back to their choosers."""
    stack, losses = list(reversed(search.initial)), deque()

    def release(v: int) -> None:
        for w in search.choice[v] or ():
            search.choosers[w] -= 1
        search.choice[v] = None

    def lose(v: int) -> None:
        search.status[v] = LOST
        release(v)
        losses.append(v)

    def live_successors(v: int, j: int, holds) -> list[int] | None:
        """Per hold count, the first candidate successor of `v` under its `j`-th input that is not
        lost (generated in that order, no further), or None when some hold count has none."""
        picks = []
        for h in holds:
            nodes = (search.node(key, end, search.depth[v] + 1) for key, end in search.candidates(v, j, h))
            pick = next((w for w in nodes if search.status[w] != LOST), None)
            if pick is None:
                return None
            picks.append(pick)
        return picks

    def choose(v: int) -> bool:
        """Pick the first input (from the current one on) with a live successor per hold count;
        when a tier of inputs is used up, expand the next."""
        while True:
            _, order, holds, partial = search.data[v]
            while search.ptr[v] < order.size:
                picks = live_successors(v, search.ptr[v], holds)
                if picks is not None:
                    search.choice[v] = picks
                    for w in picks:
                        search.deps[w].append(v)
                        search.choosers[w] += 1
                        if search.data[w] is None:
                            stack.append(w)
                    return True
                search.ptr[v] += 1
            if not partial:
                return False
            search.expand(v)
            search.ptr[v] = 0

    settling, tried = [], set()

    def settle_all() -> None:
        batch = [v for v in settling if search.status[v] == OPEN and search.data[v] is None]
        settling.clear()
        for v, done in zip(batch, search.settle(batch)):
            if not done:
                tried.add(v)
                stack.append(v)

    while stack or losses or settling:
        if not stack and not losses:
            settle_all()
            continue
        while losses:
            w = losses.popleft()
            for v in search.deps[w]:
                if search.status[v] == OPEN and search.choice[v] is not None and w in search.choice[v]:
                    release(v)
                    if not choose(v):
                        lose(v)
        if all(search.status[v] == LOST for v in search.initial) or stop():
            return
        if stack:
            v = stack.pop()
            if search.status[v] != OPEN or search.data[v] is not None:
                continue
            if search.choosers[v] == 0 and v not in search.initial:
                continue  # nobody needs it now; pushed again when chosen
            if search.can_settle(v) and v not in tried:
                settling.append(v)  # orbits are integrated in batches
                if len(settling) >= SETTLE_BATCH:
                    settle_all()
                continue
            bar(v)
            search.expand(v)
            if not choose(v):
                lose(v)


def reach(search: Search, bar, stop) -> None:
    """Least fixed point: wins counted back from final states; the search stops at a won initial state."""
    import heapq

    wins, heap, tick = deque(), [], 0
    preds: list[list] = []
    count: list = []
    met: list = []
    order_won = [1]

    def grow():
        while len(preds) < len(search.key):
            preds.append([])
            count.append(None)
            met.append(None)

    def push(w: int, priority: float) -> None:
        nonlocal tick
        tick += 1
        heapq.heappush(heap, (priority, -search.depth[w], tick, w))

    def won(v: int, j: int) -> None:
        search.status[v] = WON
        search.rank[v] = order_won[0]
        order_won[0] += 1
        search.choice[v] = int(search.data[v][1][j])
        wins.append(v)

    for v in search.initial:
        grow()
        if search.status[v] == WON:
            wins.append(v)
        push(v, 0.0)
    def credit(v: int, j: int, k: int) -> None:
        """Successor `k` of input `j` of `v` has won."""
        if search.status[v] == OPEN and not met[v][j, k]:
            met[v][j, k] = True
            count[v][j] += 1
            if count[v][j] == len(search.holds):
                won(v, j)

    while heap or wins:
        while wins:
            w = wins.popleft()
            for v, j, k in preds[w]:
                credit(v, j, k)
        if any(search.status[v] == WON for v in search.initial) or stop():
            return
        if not heap:
            break
        _, _, _, v = heapq.heappop(heap)
        if search.status[v] != OPEN or search.data[v] is not None:
            continue
        search.expand(v, everything=True)
        bar(v)
        _, order, holds, _ = search.data[v]
        grow()
        count[v] = np.zeros(order.size, dtype=np.int64)
        met[v] = np.zeros((order.size, len(holds)), dtype=bool)
        for j in range(order.size):
            for k, h in enumerate(holds):
                for key, end in search.candidates(v, j, h):
                    w = search.node(key, end, search.depth[v] + 1)
                    grow()
                    preds[w].append((v, j, k))
                    if search.status[w] == WON:
                        credit(v, j, k)
                    elif search.data[w] is None:
                        push(w, float(h.score[j].min()) + j)
