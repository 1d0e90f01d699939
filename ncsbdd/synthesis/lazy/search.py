"""The explored part of the product game: states, their expansion (valid inputs best first,
pruned one block ahead) and the hold-forever orbits that settle a self-looping spec state."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...spec.paths import path_table
from ...spec.resolve import spec_columns
from .flows import Flows

__all__ = ["Search", "Hold", "OPEN", "LOST", "WON"]

#: inputs up to which a state's candidates are checked against the states already explored
REUSE_LOOKUPS = 64
OPEN, LOST, WON = 0, 1, 2
#: steps of the hold-forever orbits that rank the inputs of a self-looping spec state
STEADY_STEPS = 12
#: samples after a successor's tube scored against the spec states after its path (the first
#: N_max - 1 are forced under the input chosen; the rest predict holding it). Measured on the
#: paper's loop a at theta_s = 0.2 (bench_lazy): 2 samples 71 s, 3: 44 s, 4: 43 s, 5: 14 s,
#: 6: undecided at 100 s (a prediction that far ahead misranks the inputs)
LOOKAHEAD = 5
#: about this many inputs in each tier of a state's inputs, coarsest first (the last tier: all)
TIER_SIZES = (128, 2048)
#: labels x grid points up to which every label's distances are tabulated once: about 50 bytes
#: each with the lookahead's stacked tables, so at most about 100 MB
DENSE_LABELS = 1 << 21


@dataclass
class Hold:
    """Expansion data of one state for one hold count `N'`, restricted to its valid inputs."""

    n: int
    paths: np.ndarray  # (K,) candidate p' of length N' in Post(p)
    first: np.ndarray  # (V,) successor first sample per valid input
    last: np.ndarray  # (V,) successor tube end per valid input
    good: np.ndarray  # (V, K) p' matched by the successor tube
    score: np.ndarray  # (V, K) best first: lower is better
    order: np.ndarray | None = None  # (V, K) per input the p' by score (stable), once ranked


def input_levels(gu) -> list[np.ndarray]:
    """Masks of the input grid thinned to about `TIER_SIZES` inputs (coarsest first), the last the
    whole grid: the tiers in which a state's inputs are tried."""
    k = gu.unflat(np.arange(gu.size)) - gu.k_lo
    levels = []
    for size in TIER_SIZES:
        stride = [max(1, int(round(n / size ** (1 / gu.dim)))) for n in gu.shape]
        mask = np.all(k % np.array(stride) == 0, axis=1)
        if not levels or mask.sum() > levels[-1].sum():
            levels.append(mask)
    if not levels[-1].all():
        levels.append(np.ones(gu.size, dtype=bool))
    return levels


class Search:
    """The explored part of the product game and the strategy on it."""

    def __init__(self, problem, automaton, theta_s: float, kind: str):
        self.problem, self.automaton, self.theta_s, self.kind = problem, automaton, theta_s, kind
        self.flows = Flows(problem)
        self.n_min, self.n_max = problem.n_min, problem.n_max
        self.holds = list(problem.holds)
        self.paths = path_table(automaton, self.n_min, self.n_max)
        self.cols = list(spec_columns(automaton, problem.plant.state_names))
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
        self.data: list = []  # per node: None (not expanded) or (G, order, [ Hold ])
        self.ptr: list[int] = []
        self.tier: list[int] = []  # the next tier of inputs to expand
        self.choice: list = []  # current successor per hold count (safety), or the winning input
        self.deps: list[list[int]] = []
        self.choosers: list[int] = []
        self.rank: list[int] = []
        self.initial: list[int] = []
        self.levels = input_levels(self.flows.gu)
        self._aheads: dict[tuple[int, int], np.ndarray] = {}
        gx = problem.grid_x
        # small grids: a label's distances and memberships at every grid point, computed once
        # (the search asks for the same points again and again, a few at a time)
        self._dense = len(automaton.states) * gx.size <= DENSE_LABELS
        self._tables: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._set_tables: dict[tuple, np.ndarray] = {}
        self._ahead_tables: dict[tuple[int, int], np.ndarray] = {}

    # ---- labels ----------------------------------------------------------------------------

    def _coords(self, x: np.ndarray) -> np.ndarray:
        return self.flows.point(x)[:, self.cols]

    def _table(self, q: int) -> tuple[np.ndarray, np.ndarray]:
        """`(distance, contains)` of the label of `q` at every grid point (small grids), one more
        entry at the end for index -1 (outside X: inf, False)."""
        t = self._tables.get(q)
        if t is None:
            pts = self._coords(np.arange(self.flows.gx.size))
            label = self.automaton.labels[q]
            t = self._tables[q] = (np.append(label.distance(pts), np.inf),
                                   np.append(label.contains(pts, self.theta_s), False))
        return t

    def _set_table(self, q_set: np.ndarray) -> np.ndarray:
        """Least distance to the labels of `q_set` at every grid point (and inf at index -1;
        inf everywhere for no state)."""
        key = tuple(int(q) for q in q_set)
        t = self._set_tables.get(key)
        if t is None:
            tables = [self._table(q)[0] for q in key]
            t = self._set_tables[key] = np.min(tables, axis=0) if tables else np.full(self.flows.gx.size + 1, np.inf)
        return t

    def _fits(self, q: int, x: np.ndarray) -> np.ndarray:
        """Grid points `x` (flat, -1 outside) that lie in X and satisfy the label of `q`."""
        if self._dense:
            return self._table(q)[1][x]
        out = x >= 0
        if out.any():
            out[out] = self.automaton.labels[q].contains(self._coords(x[out]), self.theta_s)
        return out

    def _distance(self, q_set: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Least distance of grid points `x` to the labels of the states `q_set` (inf outside X)."""
        if self._dense:
            return self._set_table(q_set)[x]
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
        self.tier.append(0)
        self.choice.append(None)
        self.deps.append([])
        self.choosers.append(0)
        return v

    def _tier(self, v: int) -> np.ndarray:
        """The inputs of `v`'s next tier (and advance it): the input grid thinned to about
        `TIER_SIZES` inputs, coarsest first (the first with the held input), each tier without
        the inputs tried before; the last tier is the rest."""
        t, b = self.tier[v], self.key[v][3]
        self.tier[v] += 1
        if t >= len(self.levels):
            return np.zeros(0, np.int64)
        mask = self.levels[t].copy()
        if t:
            mask &= ~self.levels[t - 1]
        mask[b] = t == 0
        return np.flatnonzero(mask)

    def more_tiers(self, v: int) -> bool:
        return self.tier[v] < len(self.levels)

    def expand(self, v: int, everything: bool = False) -> None:
        """Integrate what the successors of `v` need and list its valid inputs, best first.

        Inputs come in tiers (`_tier`): the next tier is expanded when every input of the ones
        before has failed (`more_tiers`), so a state loses only once all inputs have been tried.
        With `everything`, all inputs at once.
        """
        n, xi, a, b, p = self.key[v]
        x_end, flows = self.end[v], self.flows
        n_u = flows.gu.size
        if everything:
            self.tier[v] = len(self.levels) + 1
            us = np.arange(n_u)
        else:
            us = self._tier(v)
        whole = us.size == n_u or (not self.more_tiers(v) and us.size > n_u // 2)
        partial = self.more_tiers(v)
        if whole and 1 in self.holds:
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
        if whole:
            rows = flows.fetch([plan[2] for plan in plans])
        else:  # a tier: rows of -1 but at its inputs (or the cached rows), in one integration
            rows = [flows.rows.get(plan[2]) if plan[2] >= 0 else None for plan in plans]
            todo = [i for i, row in enumerate(rows) if row is None]
            if todo:
                starts = np.repeat([plans[i][2] for i in todo], us.size)
                flat = flows.pairs(starts, np.tile(us, len(todo)))
                for k, i in enumerate(todo):
                    rows[i] = np.full(n_u, -1, dtype=np.int64)
                    rows[i][us] = flat[k * us.size:(k + 1) * us.size]
        holds, valid = [], np.zeros(n_u, dtype=bool)
        valid[us] = True
        for (n_next, cand, _, prefix_ok), last in zip(plans, rows):
            good = np.zeros((n_u, cand.size), dtype=bool)
            fit: dict[int, np.ndarray] = {}  # per spec state: the paths ending there share it
            for k in np.flatnonzero(prefix_ok):
                q = int(self.paths.states[cand[k], n_next - 1])
                if q not in fit:
                    fit[q] = self._fits(q, last)
                good[:, k] = fit[q]
            valid &= good.any(axis=1)
            first = last if n_next == 1 else np.full(last.size, g)
            holds.append((n_next, cand, first, last, good))
        order = np.flatnonzero(valid)
        if not order.size:
            self.data[v] = (g, order, [], partial)
            return
        # one step further, still without choosing: a successor (first, b, u, N') continues with
        # G' = F(last, u), then F(G', u), ... under u until its own next input takes over, so
        # for every N'' >= 2 those samples must fit some p'' in Post(p') (else it is dead)
        tiled = np.tile(order, len(holds))
        steps = [flows.pairs(np.concatenate([h[3][order] for h in holds]), tiled)]
        longest = max((m for m in self.holds if m >= 2), default=1) - 1
        while len(steps) < longest:  # all hold counts in one integration per step
            steps.append(flows.pairs(steps[-1], tiled))
        n_order = order.size
        for i, (n_next, cand, first, last, good) in enumerate(holds):
            chain = [c[i * order.size:(i + 1) * order.size] for c in steps]
            fit_at: dict[tuple[int, int], np.ndarray] = {}  # (spec state, step j): shared by the paths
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
                            key = (int(qs[j]), j)
                            if key not in fit_at:
                                fit_at[key] = self._fits(key[0], chain[j])
                            ok &= fit_at[key]
                        fits |= ok
                    alive &= fits
                good[order, k] = alive
        keep = np.zeros(flows.gu.size, dtype=bool)
        keep[order] = np.all([h[4][order].any(axis=1) for h in holds], axis=0)
        sel = keep[order]
        order = order[sel]
        if not order.size:
            self.data[v] = (g, order, [], partial)
            return
        # per hold count, the samples after the successor tube under u, for the inputs kept:
        # the forced ones above, then open loop (still holding u) up to LOOKAHEAD
        aheads = [[c[i * n_order:(i + 1) * n_order][sel] for c in steps[:LOOKAHEAD]] for i in range(len(holds))]
        tiled = np.tile(order, len(holds))
        while len(aheads[0]) < LOOKAHEAD:
            nxt = flows.pairs(np.concatenate([a[-1] for a in aheads]), tiled)
            for i, a in enumerate(aheads):
                a.append(nxt[i * order.size:(i + 1) * order.size])
        # best first: the successor tube's end and the LOOKAHEAD samples after it near their
        # labels (in steps of theta_s / 2), the nearest input to the held one, successors already
        # explored; on a path that stays in one self-looping spec state, the inputs whose
        # hold-forever orbits keep the label first, the held one before all (the cycle closes)
        worst = np.zeros(order.size)
        reuse = np.zeros(order.size)
        kept = []
        for i, (n_next, cand, first, last, good) in enumerate(holds):
            lst = last[order]
            samples = np.stack([lst, *aheads[i]])  # the tube's end, then the LOOKAHEAD after it
            score = np.full((order.size, cand.size), np.inf)
            by_end: dict[int, np.ndarray] = {}  # candidate paths that end in the same spec state
            for k in range(cand.size):
                q_end = int(self.paths.states[cand[k], n_next - 1])
                d = by_end.get(q_end)
                if d is None:
                    d = by_end[q_end] = self._path_distance(q_end, samples)
                score[:, k] = np.where(good[order, k], d, np.inf)
            worst = np.maximum(worst, score.min(axis=1))
            if order.size <= REUSE_LOOKUPS:  # a dict lookup per input: only where inputs are few
                reuse += [any((n_next, int(first[u]), b, int(u), int(q)) in self.ids for q in cand) for u in order]
            kept.append(Hold(n_next, cand, first[order], lst, good[order], score))
        gu = flows.gu
        near = np.abs(gu.unflat(order) - gu.unflat(np.array([b]))).max(axis=1)
        bucket = np.floor(worst / (0.5 * self.theta_s))
        if self.kind != "final" and self.staying[p] and order.size > 1:
            # held forever from here on, which inputs keep the label, and by how much (not in a
            # reach game: there a state that stays in its spec state reaches nothing by holding)
            steady, final = self._steady(int(self.paths.states[p, 0]), order, [a[0] for a in aheads])
            bucket = np.where(steady <= self.theta_s, 0, 1) + np.floor(worst / (0.5 * self.theta_s))
            bucket[(near == 0) & (steady <= self.theta_s)] = -1
            worst = final
        rank = np.lexsort((order, worst, -reuse, near, bucket))
        for h in kept:
            h.first, h.last, h.good, h.score = h.first[rank], h.last[rank], h.good[rank], h.score[rank]
            h.order = np.argsort(h.score, axis=1, kind="stable")  # one sort, not one per query
        self.data[v] = (g, order[rank], kept, partial)

    def _steady(self, q: int, order: np.ndarray, afters: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Per input of `order`: the largest distance to the label of `q` of the orbits that holding
        it forever gives after each hold count's successor (`inf` once one leaves the label), and
        the largest at their last step (where the orbits settle: a held input whose equilibrium is
        near the label's centre keeps it with the most margin).

        Integrated for `STEADY_STEPS` steps, all inputs and hold counts together; inputs drop out
        as soon as they leave. Only a ranking: `settle` decides.
        """
        worst = np.zeros(order.size)
        alive = np.arange(order.size)  # the inputs whose orbits all keep the label so far
        cur = np.concatenate(afters)  # hold count major: (H * |alive|,)
        q_set, h = np.array([q]), len(afters)
        for step in range(STEADY_STEPS + 1):
            d = self._distance(q_set, cur).reshape(h, alive.size).max(axis=0)
            worst[alive] = np.maximum(worst[alive], d)
            keep = worst[alive] <= self.theta_s
            if step == STEADY_STEPS or not keep.any():
                final = np.full(order.size, np.inf)
                final[alive[keep]] = d[keep]
                break
            alive, cur = alive[keep], cur.reshape(h, -1)[:, keep].ravel()
            cur = self.flows.pairs(cur, np.tile(order[alive], h))
        return worst, final

    def can_settle(self, v: int) -> bool:
        """`v` stays in a self-looping spec state: holding `b` may win forever."""
        return bool(self.staying[self.key[v][4]])

    def settle(self, vs: list[int]) -> list[bool]:
        """Hold forever, where that wins, for the states `vs` (all `can_settle`).

        Every later block runs under `b`, whatever the hold counts (with `N' = 1` the chosen
        input, `b` again, drives the step after `x_N`): its samples are the orbit
        `o_0 = x_N, o_1 = F(x_N, b), ...`, which ends in a cycle. When the whole orbit
        satisfies the label of the spec state `q`, holding `b` wins, and every state the play
        can reach, `(o_k, b, b, N', (q..q))`, is added as won with that input (no expansion).
        """
        b = [self.key[v][3] for v in vs]
        q = [int(self.paths.states[self.key[v][4], 0]) for v in vs]
        out = []
        for v, qv, found in zip(vs, q, self.orbits([self.end[v] for v in vs], b, q)):
            if found is not None:
                self._hold_forever(v, found[0], found[1], qv)
            out.append(found is not None)
        return out

    def orbits(self, xs, us, qs, limit: int = 4000) -> list:
        """Per start `x`, input `u` and spec state `q`: the orbit `x, F(x, u), ...` up to where it
        closes, as `(orbit, cycle start)`, or None where a point leaves the label of `q` (or it
        does not close within `limit` steps). All orbits step together, through the cache."""
        u, q = np.asarray(us, np.int64), np.asarray(qs, np.int64)
        orbits = [[int(x)] for x in xs]
        seen = [{int(x): 0} for x in xs]
        result = [None] * len(orbits)
        cur = np.array(xs, dtype=np.int64)
        active = np.arange(len(orbits))
        for _ in range(limit):
            if not active.size:
                break
            nxt = self.flows.pairs(cur[active], u[active])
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
                    result[k] = (orbits[k], seen[k][x])
                else:
                    seen[k][x] = len(orbits[k])
                    orbits[k].append(x)
                    still.append(k)
            active = np.array(still, dtype=np.int64)
            cur[active] = [orbits[k][-1] for k in still]
        return [r if r else None for r in result]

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

    def _path_distance(self, q: int, samples: np.ndarray) -> np.ndarray:
        """The largest over `j` of the distance of `samples[j]` to the spec states `j` edges
        after `q` (`j = 0`: `q` itself)."""
        if self._dense:  # one gather from the stacked tables of the sets `_ahead(q, j)`
            key = (q, len(samples))
            table = self._ahead_tables.get(key)
            if table is None:
                sets = [np.array([q])] + [self._ahead(q, j) for j in range(1, len(samples))]
                table = self._ahead_tables[key] = np.stack([self._set_table(qs) for qs in sets])
            return table[np.arange(len(samples))[:, None], samples].max(axis=0)
        d = self._distance(np.array([q]), samples[0])
        for j in range(1, len(samples)):
            d = np.maximum(d, self._distance(self._ahead(q, j), samples[j]))
        return d

    def _ahead(self, q: int, j: int) -> np.ndarray:
        """The spec states `j` edges after `q`."""
        key = (q, j)
        if key not in self._aheads:
            now = {q}
            for _ in range(j):
                now = {int(t) for r in now for t in self.next_states[r]}
            self._aheads[key] = np.array(sorted(now), dtype=np.int64)
        return self._aheads[key]

    def _fits_all(self, qs: np.ndarray, ys: np.ndarray) -> bool:
        if self._dense:  # scalar lookups in the tables (index -1: outside X, False)
            return bool(all(self._table(q)[1][y] for q, y in zip(qs.tolist(), ys.tolist())))
        return bool(all(self._fits(int(q), np.array([y]))[0] for q, y in zip(qs, ys)))

    def candidates(self, v: int, j: int, h: Hold):
        """Successor `(key, tube end)` of `v` under its `j`-th input for hold count `h.n`, best first."""
        _, _, _, b, _ = self.key[v]
        u, first, last, good = int(self.data[v][1][j]), int(h.first[j]), int(h.last[j]), h.good[j]
        for k in h.order[j].tolist():
            if good[k]:
                yield (h.n, first, b, u, int(h.paths[k])), last
