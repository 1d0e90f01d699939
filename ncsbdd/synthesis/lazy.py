"""On-the-fly synthesis: the game of DESIGN.md Sec. 6 decided from given initial states only.

Nothing is abstracted up front. A product state `v = ((xi, a, b, N), p)` is generated when a
strategy first needs it; expanding it integrates the flows its successors need, for all inputs
at once (the rows `F(x, .)` are cached), and lists the inputs `u` for which every hold count
`N'` has a spec path `p'` in `Post(p)` whose successor tube lies in X and in the labels,
best first (by the distance of the successor tube's last sample, and of the sample after it,
to their labels). The quantifiers are those of CPre: `exists u. forall N'. exists p'`.

- Safety and tracking (greatest fixed point), in the manner of the local algorithms for
  games (Liu and Smolka 1998; OTFUR, Cassez et al. 2005): a new state is assumed winning, so a
  state revisited on the current path counts as safe; a state whose inputs are all refuted
  loses, and that loss propagates back to the states whose current choice used it, which move
  on to their next candidate (`p'`, then `u`). Choices only move forward, so each state is
  expanded once and each input tried once. When nothing is left to expand, the states still
  winning are closed under their choices: a winning strategy.
- `final` (least fixed point): a state wins when its path visits a final state, or when some
  input has, for every `N'`, a winning successor; a state on the current path is not yet
  won. States are explored best first with every candidate successor, wins propagate back by
  counting, and the search stops once an initial state wins. When the search is exhausted,
  the initial states that have not won lose: the verdict is complete on the finite game.

Buchi games are refused. The result is a `ChoiceController` on the explored winning states.
"""

from __future__ import annotations

import time
from collections import OrderedDict, deque
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError, SpecError
from ..fingerprint import fingerprint
from ..memory import peak_memory_mb
from ..progress import progress
from ..spec.paths import path_table

__all__ = ["LazyResult", "solve_lazy"]

#: bytes of cached flow rows `F(x, .)`
ROW_CACHE_BYTES = 256 << 20
#: batches of at most this many pairs are looked up in (and added to) the single-step cache
SMALL = 8
#: inputs up to which a state's candidates are checked against the states already explored
REUSE_LOOKUPS = 64
#: states whose hold-forever orbits are integrated together
SETTLE_BATCH = 256
OPEN, LOST, WON = 0, 1, 2


class _Flows:
    """`F(x, u) = [phi(tau, x, u)]` on flat grid indices: whole rows over the inputs, cached."""

    def __init__(self, problem):
        self.problem, self.gx, self.gu = problem, problem.grid_x, problem.grid_u
        self.inputs = self.gu.points(self.gu.all_k())
        self.rows: OrderedDict[int, np.ndarray] = OrderedDict()
        self.max_rows = max(256, ROW_CACHE_BYTES // (8 * self.gu.size))
        self.single: dict[tuple[int, int], int] = {}  # single steps (orbits under a held input)
        self.count = 0  # flows integrated

    def point(self, x) -> np.ndarray:
        return self.gx.points(self.gx.unflat(np.atleast_1d(np.asarray(x, np.int64))))

    def pairs(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """`F(x_k, u_k)` for index arrays (x = -1 gives -1); a few pairs go through a cache."""
        x, u = np.asarray(x, np.int64), np.asarray(u, np.int64)
        if x.size <= SMALL:
            return self._few(x, u)
        return self._integrate(x, u)

    def _few(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        out = np.full(x.shape, -1, dtype=np.int64)
        todo = []
        for k, (xk, uk) in enumerate(zip(x.tolist(), u.tolist())):
            if xk < 0:
                continue
            row = self.rows.get(xk)
            hit = int(row[uk]) if row is not None else self.single.get((xk, uk))
            if hit is None:
                todo.append(k)
            else:
                out[k] = hit
        if todo:
            todo = np.array(todo)
            out[todo] = self._integrate(x[todo], u[todo])
            self.single.update(zip(zip(x[todo].tolist(), u[todo].tolist()), out[todo].tolist()))
            if len(self.single) > 1 << 22:
                self.single.clear()
        return out

    def _integrate(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        out = np.full(x.shape, -1, dtype=np.int64)
        ok = x >= 0
        if ok.any():
            nxt = self.problem.plant.flow(self.problem.tau, self.point(x[ok]), self.inputs[u[ok]])
            out[ok] = self.gx.locate(nxt)
            self.count += int(ok.sum())
        return out

    def row(self, x: int) -> np.ndarray:
        """`F(x, u)` for every input `u` (all -1 when `x = -1`)."""
        return self.fetch([x])[0]

    def fetch(self, xs) -> list[np.ndarray]:
        """The rows of several grid points, the missing ones integrated in one call."""
        n_u = self.gu.size
        missing = sorted({int(x) for x in xs if x >= 0 and int(x) not in self.rows})
        if missing:
            flat = self._integrate(np.repeat(missing, n_u), np.tile(np.arange(n_u), len(missing)))
            for k, x in enumerate(missing):
                self.rows[x] = flat[k * n_u:(k + 1) * n_u]
        out = []
        for x in xs:
            if x < 0:
                out.append(np.full(n_u, -1, dtype=np.int64))
            else:
                self.rows.move_to_end(int(x))
                out.append(self.rows[int(x)])
        while len(self.rows) > self.max_rows:
            self.rows.popitem(last=False)
        return out

    def step(self, x: int, u: int) -> int:
        return int(self._few(np.array([x]), np.array([u]))[0])


@dataclass
class _Hold:
    """Expansion data of one state for one hold count `N'`, restricted to its valid inputs."""

    n: int
    paths: np.ndarray  # (K,) candidate p' of length N' in Post(p)
    first: np.ndarray  # (V,) successor first sample per valid input
    last: np.ndarray  # (V,) successor tube end per valid input
    good: np.ndarray  # (V, K) p' matched by the successor tube
    score: np.ndarray  # (V, K) best first: lower is better


@dataclass
class LazyResult:
    """What `solve_lazy` found: the verdict, the explored states and the winning strategy."""

    verdict: str
    explored_states: int
    max_depth: int
    seconds: float
    peak_memory_mb: float
    flows: int
    controller: object

    def summary(self) -> dict:
        return {"verdict": self.verdict, "explored_states": self.explored_states, "depth": self.max_depth,
                "seconds": self.seconds, "peak_memory_mb": self.peak_memory_mb, "flows": self.flows}


class _Search:
    """The explored part of the product game and the strategy on it."""

    def __init__(self, problem, automaton, theta_s: float, kind: str):
        self.problem, self.automaton, self.theta_s, self.kind = problem, automaton, theta_s, kind
        self.flows = _Flows(problem)
        self.n_min, self.n_max = problem.n_min, problem.n_max
        self.holds = list(range(self.n_min, self.n_max + 1))
        self.paths = path_table(automaton, self.n_min, self.n_max)
        names = problem.plant.state_names
        unknown = [c for c in automaton.coords if c not in names]
        if unknown:
            raise SpecError(f"spec {automaton.name!r} is over {', '.join(unknown)}, "
                            f"not a state of the plant ({', '.join(names)})")
        self.cols = [names.index(c) for c in automaton.coords]
        post = self.paths.post
        self.post = {}  # (p, N') -> candidate p'
        for p, q in post:
            self.post.setdefault((int(p), int(self.paths.length[q])), []).append(int(q))
        self.post = {k: np.array(v) for k, v in self.post.items()}
        self.final_path = self.paths.contains_state(automaton.final)
        self.next_states = [np.array([automaton.index(t) for t in automaton.successors(s)])
                            for s in automaton.states]
        # paths that stay in one spec state with a self-loop (the end of a trajectory, a safe box)
        loops = np.array([q in self.next_states[q] for q in range(len(automaton.states))] + [False])
        st = self.paths.states
        self.staying = loops[st[:, 0]] & np.all((st == st[:, :1]) | (st < 0), axis=1)
        # nodes
        self.ids: dict[tuple, int] = {}
        self.key: list[tuple] = []
        self.end: list[int] = []
        self.status: list[int] = []
        self.depth: list[int] = []
        self.data: list = []  # per node: None (not expanded) or (G, order, [ _Hold ])
        self.ptr: list[int] = []
        self.choice: list = []  # current successor per hold count (safety), or the winning input
        self.deps: list[list[int]] = []
        self.choosers: list[int] = []
        self.rank: list[int] = []
        self.initial: list[int] = []

    # ---- labels ----------------------------------------------------------------------------

    def _coords(self, x: np.ndarray) -> np.ndarray:
        return self.flows.point(x)[:, self.cols]

    def _fits(self, q: int, x: np.ndarray) -> np.ndarray:
        """Grid points `x` (flat, -1 outside) that lie in X and satisfy the label of `q`."""
        out = x >= 0
        if out.any():
            out[out] = self.automaton.labels[q].contains(self._coords(x[out]), self.theta_s)
        return out

    def _distance(self, q_set: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Least distance of grid points `x` to the labels of the states `q_set` (inf outside X)."""
        out = np.full(x.shape, np.inf)
        ok = x >= 0
        if ok.any() and q_set.size:
            pts = self._coords(x[ok])
            out[ok] = np.min([self.automaton.labels[q].distance(pts) for q in q_set], axis=0)
        return out

    # ---- nodes ---------------------------------------------------------------------------------

    def node(self, key: tuple, end: int, depth: int) -> int:
        v = self.ids.get(key)
        if v is not None:
            return v
        v = len(self.key)
        self.ids[key] = v
        self.key.append(key)
        self.end.append(end)
        won = self.kind == "final" and self.final_path[key[4]]
        self.status.append(WON if won else OPEN)
        self.rank.append(0 if won else -1)
        self.depth.append(depth)
        self.data.append(None)
        self.ptr.append(0)
        self.choice.append(None)
        self.deps.append([])
        self.choosers.append(0)
        return v

    def expand(self, v: int, hold_first: bool = False) -> None:
        """Integrate what the successors of `v` need and list its valid inputs, best first.

        With `hold_first`, only the input held now is tried (a few cached single steps: under a
        held input the states follow one orbit); the others are expanded if it fails.
        """
        n, xi, a, b, p = self.key[v]
        x_end, flows = self.end[v], self.flows
        tried = None
        if self.data[v] is not None:  # the held input failed: expand the others
            tried = self.data[v][1]
        us = np.array([b]) if hold_first else None
        if us is None and 1 in self.holds:
            flows.fetch([x_end])
        g = flows.step(x_end, b)  # G(s): first sample of the successors with N' >= 2
        # per hold count: the samples before the input takes over (none for N' = 1)
        plans = []
        for n_next in self.holds:
            cand = self.post.get((p, n_next))
            if cand is None:
                self.data[v] = (g, np.zeros(0, np.int64), [], False)
                return
            if n_next == 1:
                plans.append((n_next, cand, x_end, np.ones(cand.size, dtype=bool)))
                continue
            ys = [g]  # y_1 = G, y_{i+1} = F(y_i, b) up to y_{N'-1}
            for _ in range(n_next - 2):
                ys.append(flows.step(ys[-1], b) if ys[-1] >= 0 else -1)
            states = self.paths.states[cand]
            prefix_ok = np.array([self._fits_all(states[k, : n_next - 1], np.array(ys)) for k in range(cand.size)])
            if not prefix_ok.any():
                self.data[v] = (g, np.zeros(0, np.int64), [], False)
                return
            plans.append((n_next, cand, ys[-1], prefix_ok))
        n_u = flows.gu.size
        if us is None:
            rows = flows.fetch([plan[2] for plan in plans])
        else:  # one input: rows of -1 but at the input tried
            rows = []
            for plan in plans:
                row = np.full(n_u, -1, dtype=np.int64)
                row[us] = flows.pairs(np.full(us.size, plan[2]), us)
                rows.append(row)
        holds, valid = [], np.zeros(n_u, dtype=bool)
        valid[np.arange(n_u) if us is None else us] = True
        if tried is not None:
            valid[tried] = False
        for (n_next, cand, _, prefix_ok), last in zip(plans, rows):
            good = np.zeros((n_u, cand.size), dtype=bool)
            for k in np.flatnonzero(prefix_ok):
                good[:, k] = self._fits(int(self.paths.states[cand[k], n_next - 1]), last)
            valid &= good.any(axis=1)
            first = last if n_next == 1 else np.full(last.size, g)
            holds.append((n_next, cand, first, last, good))
        order = np.flatnonzero(valid)
        if not order.size:
            self.data[v] = (g, order, [], hold_first)
            return
        # one step further, still without choosing: a successor (first, b, u, N') continues with
        # G' = F(last, u), then F(G', u), ... under u until its own next input takes over, so
        # for every N'' >= 2 those samples must fit some p'' in Post(p') (else it is dead)
        after = flows.pairs(np.concatenate([h[3][order] for h in holds]), np.tile(order, len(holds)))
        afters = [after[i * order.size:(i + 1) * order.size] for i in range(len(holds))]
        longest = max((m for m in self.holds if m >= 2), default=1) - 1
        for i, (n_next, cand, first, last, good) in enumerate(holds):
            chain = [afters[i]]
            while len(chain) < longest:
                chain.append(flows.pairs(chain[-1], order))
            for k in np.flatnonzero(good[order].any(axis=0)):
                if self.kind == "final" and self.final_path[cand[k]]:
                    continue  # the play may end won there: its future does not matter
                alive = good[order, k]
                for m in self.holds:
                    if m < 2:
                        continue
                    nxt = self.post.get((int(cand[k]), m))
                    fits = np.zeros(order.size, dtype=bool)
                    for q2 in (() if nxt is None else nxt):
                        qs = self.paths.states[q2]
                        ok = np.ones(order.size, dtype=bool)
                        for j in range(m - 1):
                            ok &= self._fits(int(qs[j]), chain[j])
                        fits |= ok
                    alive &= fits
                good[order, k] = alive
        keep = np.zeros(flows.gu.size, dtype=bool)
        keep[order] = np.all([h[4][order].any(axis=1) for h in holds], axis=0)
        sel = keep[order]
        order, afters = order[sel], [a[sel] for a in afters]
        if not order.size:
            self.data[v] = (g, order, [], hold_first)
            return
        # best first: the successor tube's end and the sample after it near their labels (in
        # steps of theta_s / 2), the nearest input to the held one, successors already explored;
        # on a path that stays in one self-looping spec state, the held input first if it is
        # valid (the states then repeat, and the cycle closes)
        worst = np.zeros(order.size)
        reuse = np.zeros(order.size)
        kept = []
        for i, (n_next, cand, first, last, good) in enumerate(holds):
            lst, aft = last[order], afters[i]
            score = np.full((order.size, cand.size), np.inf)
            for k in range(cand.size):
                q_end = int(self.paths.states[cand[k], n_next - 1])
                d = np.maximum(self._distance(np.array([q_end]), lst),
                               self._distance(self.next_states[q_end], aft))
                score[:, k] = np.where(good[order, k], d, np.inf)
            worst = np.maximum(worst, score.min(axis=1))
            if order.size <= REUSE_LOOKUPS:  # a dict lookup per input: only where inputs are few
                reuse += [any((n_next, int(first[u]), b, int(u), int(q)) in self.ids for q in cand) for u in order]
            kept.append(_Hold(n_next, cand, first[order], lst, good[order], score))
        gu = flows.gu
        near = np.abs(gu.unflat(order) - gu.unflat(np.array([b]))).max(axis=1)
        bucket = np.floor(worst / (0.5 * self.theta_s))
        if self.staying[p]:
            bucket[near == 0] = -1
        rank = np.lexsort((order, worst, -reuse, near, bucket))
        for h in kept:
            h.first, h.last, h.good, h.score = h.first[rank], h.last[rank], h.good[rank], h.score[rank]
        self.data[v] = (g, order[rank], kept, hold_first)

    def can_settle(self, v: int) -> bool:
        """`v` stays in a self-looping spec state with `a = b`: holding `b` may win forever."""
        _, _, a, b, p = self.key[v]
        return a == b and bool(self.staying[p])

    def settle(self, vs: list[int], limit: int = 4000) -> list[bool]:
        """Hold forever, where that wins, for the states `vs` (all `can_settle`).

        Every later block runs under `b`, whatever the hold counts: its samples are the orbit
        `o_0 = x_N, o_1 = F(x_N, b), ...`, which ends in a cycle. When the whole orbit
        satisfies the label of the spec state `q`, holding `b` wins, and every state the play
        can reach, `(o_k, b, b, N', (q..q))`, is added as won with that input (no expansion).
        The orbits of all `vs` are integrated together, one step for all at a time.
        """
        k_all = len(vs)
        b = np.array([self.key[v][3] for v in vs], dtype=np.int64)
        q = np.array([self.paths.states[self.key[v][4], 0] for v in vs], dtype=np.int64)
        orbits = [[self.end[v]] for v in vs]
        seen = [{self.end[v]: 0} for v in vs]
        result = [None] * k_all
        cur = np.array([self.end[v] for v in vs], dtype=np.int64)
        active = np.arange(k_all)
        for _ in range(limit):
            if not active.size:
                break
            nxt = self.flows.pairs(cur[active], b[active])
            ok = np.zeros(active.size, dtype=bool)
            for qq in np.unique(q[active]):
                sel = q[active] == qq
                ok[sel] = self._fits(int(qq), nxt[sel])
            still = []
            for i, k in enumerate(active.tolist()):
                x = int(nxt[i])
                if not ok[i]:
                    result[k] = False
                elif x in seen[k]:
                    result[k] = seen[k][x]  # where the cycle starts
                else:
                    seen[k][x] = len(orbits[k])
                    orbits[k].append(x)
                    still.append(k)
            active = np.array(still, dtype=np.int64)
            cur[active] = [orbits[k][-1] for k in still]
        out = []
        for k, v in enumerate(vs):
            if result[k] is None or result[k] is False:
                out.append(False)
                continue
            self._hold_forever(v, orbits[k], int(result[k]), int(q[k]))
            out.append(True)
        return out

    def _hold_forever(self, v: int, orbit: list[int], cycle_start: int, q: int) -> None:
        b, period = self.key[v][3], len(orbit) - cycle_start

        def at(k: int) -> int:  # o_k, continuing around the cycle
            return orbit[k] if k < len(orbit) else orbit[cycle_start + (k - cycle_start) % period]

        stay = {m: int(np.flatnonzero((self.paths.length == m) & self.staying
                                      & (self.paths.states[:, 0] == q))[0]) for m in self.holds}
        self.data[v] = (at(1), np.array([b]), [], False)
        for k in range(1, len(orbit) + max(self.holds)):
            for m in self.holds:
                w = self.node((m, at(k), b, b, stay[m]), at(k + m - 1), self.depth[v] + 1)
                if self.data[w] is None and self.status[w] == OPEN:
                    self.data[w] = (at(k + m), np.array([b]), [], False)

    def _fits_all(self, qs: np.ndarray, ys: np.ndarray) -> bool:
        return bool(all(self._fits(int(q), np.array([y]))[0] for q, y in zip(qs, ys)))

    def candidates(self, v: int, j: int, h: _Hold):
        """Successor `(key, tube end)` of `v` under its `j`-th input for hold count `h.n`, best first."""
        _, _, _, b, _ = self.key[v]
        u = int(self.data[v][1][j])
        for k in np.argsort(h.score[j], kind="stable"):
            if h.good[j, k]:
                yield (h.n, int(h.first[j]), b, u, int(h.paths[k])), int(h.last[j])


def _safety(search: _Search, bar, stop) -> None:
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

    def choose(v: int) -> bool:
        """Pick the first input (from the current one on) with a live successor per hold count."""
        _, order, holds, partial = search.data[v]
        if search.ptr[v] >= order.size and partial:  # the held input failed: the others now
            search.expand(v)
            _, order, holds, _ = search.data[v]
            search.ptr[v] = 0
        while search.ptr[v] < order.size:
            j, picks = search.ptr[v], []
            for h in holds:
                pick = None
                for key, end in search.candidates(v, j, h):
                    w = search.node(key, end, search.depth[v] + 1)
                    if search.status[w] != LOST:
                        pick = w
                        break
                if pick is None:
                    break
                picks.append(pick)
            else:
                search.choice[v] = picks
                for w in picks:
                    search.deps[w].append(v)
                    search.choosers[w] += 1
                    if search.data[w] is None:
                        stack.append(w)
                return True
            search.ptr[v] += 1
        return False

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
            search.expand(v, hold_first=bool(search.staying[search.key[v][4]]))
            if not choose(v):
                lose(v)


def _reach(search: _Search, bar, stop) -> None:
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
        search.expand(v)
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


def solve_lazy(problem, automaton, theta_s: float, x0=None, kind: str | None = None,
               quiet: bool = True, time_limit: float | None = None) -> LazyResult:
    """Decide the game of DESIGN.md Sec. 6 from the initial states `x0` only, on the fly.

    Parameters
    ----------
    problem : Problem
    automaton : Automaton
    theta_s : float
        The spec precision.
    x0 : array_like (n,) or (K, n), optional
        Initial states (quantized to the grid); default the problem's `x0`.
    kind : {"safety", "final"}, optional
        Default from the automaton; Buchi games are refused.
    quiet : bool
        No progress line.
    time_limit : float, optional
        Give up (verdict "unknown") after this many seconds.

    Returns
    -------
    LazyResult
        `verdict` is "winning" when every given initial state has a winning initial entry,
        else "losing" (complete: no controller exists from the losing ones).
    """
    from ..controller import ChoiceController
    from .product import game_kind

    kind = game_kind(automaton) if kind is None else kind
    if kind == "accept":
        raise SpecError(f"spec {automaton.name!r} has accept states (a Buchi game): on-the-fly synthesis "
                        "decides safety, tracking and final games; synthesize it without --lazy")
    if x0 is None:
        x0 = getattr(problem, "x0", None)
    if x0 is None:
        raise ParameterError("synthesize", "x0", "on-the-fly synthesis needs initial states: give x0 "
                             "(--x0 or an `x0 = (...)` key in the synthesize block)")
    gx = problem.grid_x
    x0 = np.atleast_2d(np.asarray(x0, dtype=float))
    if x0.shape[1] != gx.dim or not np.isfinite(x0).all():
        raise ParameterError("synthesize", "x0", f"expected finite points of {gx.dim} values, got {x0.tolist()}")
    x0_index = gx.locate(x0)
    if (x0_index < 0).any():
        raise ParameterError("synthesize", "x0", f"{x0[x0_index < 0][0].tolist()} quantizes outside X")
    t0 = time.perf_counter()
    search = _Search(problem, automaton, theta_s, kind)
    a0 = problem.a0
    starts = {}
    for x in np.unique(x0_index):
        starts[int(x)] = []
        for p in search.paths.initial:
            q0 = int(search.paths.states[p, 0])
            if search._fits(q0, np.array([x]))[0]:
                v = search.node((1, int(x), a0, a0, int(p)), int(x), 0)
                search.initial.append(v)
                starts[int(x)].append(v)
    bar_ = progress(desc=f"on the fly ({kind})", quiet=quiet, unit="state")
    deepest = [0]

    def bar(v: int) -> None:
        deepest[0] = max(deepest[0], search.depth[v])
        bar_.update()
        if bar_.n % 64 == 0:
            bar_.set_postfix(explored=len(search.key), depth=deepest[0], refresh=False)

    stop = (lambda: False) if time_limit is None else (lambda: time.perf_counter() - t0 > time_limit)
    if search.initial:
        (_safety if kind == "safety" else _reach)(search, bar, stop)
    bar_.close()
    timed_out = stop()
    if kind == "safety":
        win = np.array([s == OPEN and d is not None for s, d in zip(search.status, search.data)], dtype=bool)
    else:
        win = np.array(search.status) == WON
    won_x0 = [x for x, vs in starts.items() if any(win[v] for v in vs)]
    verdict = "unknown" if timed_out else ("winning" if len(won_x0) == len(starts) else "losing")
    ctrl = _controller(search, win, theta_s, kind, ChoiceController)
    ctrl.info.update({"lazy": True, "verdict": verdict, "explored_states": len(search.key),
                      "winning_x0": [gx.points(gx.unflat(np.array([x])))[0].tolist() for x in won_x0]})
    return LazyResult(verdict, len(search.key), deepest[0], time.perf_counter() - t0, peak_memory_mb(),
                      search.flows.count, ctrl)


def _controller(search: _Search, win: np.ndarray, theta_s: float, kind: str, cls):
    """The winning explored states with their inputs, as a `ChoiceController`."""
    from ..entries import encode_entry

    problem, paths = search.problem, search.paths
    gx, gu = problem.grid_x, problem.grid_u
    ids = np.flatnonzero(win)
    keys = np.array([search.key[v] for v in ids], dtype=np.int64).reshape(-1, 5)
    n, xi, a, b, p = keys.T
    key = encode_entry(n, xi, a, b, p, gx.size, gu.size, paths.size)
    order = np.argsort(key, kind="stable")
    ids, key = ids[order], key[order]
    choice = np.full(ids.size, -1, dtype=np.int64)
    one_next = np.full(ids.size, -1, dtype=np.int64)
    xi_next = np.array([search.data[v][0] if search.data[v] is not None else -1 for v in ids], dtype=np.int64)
    for i, v in enumerate(ids):
        if search.data[v] is None:  # a final state: the run ends there
            continue
        _, inputs, holds, _ = search.data[v]
        if not holds:  # settled: holds b forever, and the successor with N' = 1 starts at G too
            choice[i], one_next[i] = inputs[0], xi_next[i]
            continue
        if kind == "safety":
            j = search.ptr[v]
            choice[i] = inputs[j]
        else:
            choice[i] = search.choice[v]
            j = int(np.flatnonzero(inputs == choice[i])[0])
        if holds and holds[0].n == 1:
            one_next[i] = holds[0].first[j]
    rank = np.array([max(search.rank[v], 0) for v in ids], dtype=np.int64)
    initial = np.flatnonzero(np.isin(ids, search.initial))
    return cls(grid_x=gx, grid_u=gu, n_min=problem.n_min, n_max=problem.n_max, kind=kind,
               spec_name=search.automaton.name, spec_states=tuple(search.automaton.states),
               path_states=paths.states, path_length=paths.length, post=paths.post, key=key, rank=rank,
               xi_next=xi_next, one_row=np.zeros(0, np.int64), one_rows=np.zeros((0, gu.size), np.int32),
               initial_entries=initial, a0=problem.a0, theta_s=theta_s, backend="lazy",
               fingerprint=fingerprint(problem), spec=search.automaton, choice=choice, one_next=one_next)
