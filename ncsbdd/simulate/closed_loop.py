"""One loop's closed loop: the controller against a network timeline, the plant in lockstep.

`_Loop` holds what every run of one loop needs (problem, controller, spec, its simulated
`Link`, caches), `_Run` is the controller side of one run, and `_simulate_chunk` runs a chunk
of runs in lockstep over sample times and scores them (one `RunResult` each).

Controller and timing of the symbolic blocks
--------------------------------------------
A block `(xi, a, b, N)` starting at sample `T` has samples `x_1..x_N` at `T..T+N-1`; `a` is
held until `T + N - 2` where `b` takes over; the next block starts at `T + N`. So in the next
block `(xi', b, u, N')` the input `b` is held `N'` intervals in all, and `N'` is the realized
hold count of `b`. The initial block `(x0, a0, a0, 1)` at time 0 means `a0` was applied at
`-tau` (`A_0 = -1`): iteration 0 starts at `-tau`, and the controller knows `x0` (its initial
symbolic state) before the plant starts at time 0. Hence the input chosen at a block is applied
at `A + N'`, never before that block's start, and the closed loop can be simulated in lockstep
over sample times.

- mode `"symbolic"` (DESIGN.md Sec. 6, the guaranteed one): the controller never reads a
  measurement. At each block it plays `Controller.choose` (enabled input nearest the held one);
  after the iteration it learns `N'` (samples are time-stamped) and moves to the successor
  `(xi', b, u, N')` with the spec path `p'` in `Post(p)` of length `N'`, both given by
  `Controller.next_entry`.
- mode `"requantize"` (offered, not guaranteed): the next entry's `xi` is replaced by the
  quantized real sample at the block start. This is an idealized state feedback: when
  `N' = 1` that sample is taken one interval after the iteration computing the block's input
  starts, and is handed to the controller anyway. When `[x(T')]` is outside the grid or the
  entry is not winning the run ends as `"lost"` (counted as "controller lost").

Hold count 1: a realized `N' = 1` after the initial block holds `b` on `[T' - 2, T' - 1]` only
and switches to `u` at `T' - 1`, so the step `x_N -> xi'` runs under `u`. The model's successor
says so (DESIGN.md Sec. 4, corrected): `xi' = [phi(x_N, u)]` for `N' = 1`, `[phi(x_N, b)]` for
`N' >= 2`; `Controller.next_entry` follows it, and nothing here treats that case apart.
`RunResult.n1_blocks` and the report's `runs_with_n1_blocks` and
`max_tube_deviation_without_n1` stay as the evidence that runs with such blocks agree with the
model as well as the others.

Path tracking: the successor's spec path is the `p'` in `Post(p)` (of length `N'`) of least
rank that keeps the pair winning (`Controller.next_entry`), and likewise the initial entry: an
enabled input of a reach game promises only that *some* `p'` is closer to the goal.

Runs end at the spec's horizon (a trajectory: its length plus `3 N_max` samples; any other
spec: `DEFAULT_HORIZON`), or earlier: `"reached"` (a `final` game's path reaches a final state),
`"no_input"` (no enabled input), `"lost"` (no winning successor entry), `"outside_model"` (a
realized hold count outside `[N_min, N_max]`: the controller has no symbolic state for it).
Every sample of every block the controller entered is scored; a run outside the model stops at
its first out-of-range hold count, so its deviations (and violations) are those seen until then.

Plant and scoring
-----------------
The plant runs in continuous time from `x0`: `scipy.integrate.solve_ivp` (DOP853) over each
sampling interval, all runs of a chunk stacked in one system, so every integration interval
ends at a switching time of the held input (they are all on the `tau` grid). Without `x0`, each
run draws a winning initial grid point and a real `x0` uniformly in its quantization cell
(within X).

At every scored sample, with `q_i` the spec state the controller's path assigns to it:
*deviation* = the label's `distance` on the spec coordinates (inf-norm distance to the point of
a point label; to a box label, 0 inside; inside an avoid box, the distance to its boundary);
*tube deviation* = inf-norm distance from the real sample to the symbolic tube point (Thm 5.4
bounds it by `theta`). The report compares them with the guarantee (`ncsbdd.simulate.report`).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..controller import Controller
from ..errors import NcsbddError, ParameterError
from ..spec.resolve import spec_columns
from ..network import Network
from ..problem import Problem
from .lockstep import lockstep
from .network import Bounds, Draws, Link
from .report import RunResult

__all__ = ["DEFAULT_HORIZON"]

#: samples simulated for specs that are not trajectories (safety, reach, Buchi): 10 s at the
#: paper's tau = 0.2 s, several settling times of its loops (their rates are about 1 per second)
DEFAULT_HORIZON = 50


def _is_chain(automaton) -> bool:
    """A `trajectory`: point labels, one initial state, a chain through every state, the last looping."""
    if len(automaton.init) != 1 or not all(label.is_point for label in automaton.labels):
        return False
    q, seen = next(iter(automaton.init)), []
    while q not in seen:
        seen.append(q)
        nxt = automaton.successors(q)
        if len(nxt) != 1:
            return False
        q = nxt[0]
    return len(seen) == len(automaton.states) and q == seen[-1]


def initial_point(problem: Problem, x0, winning: np.ndarray, wins, rng, jitter: bool,
                  what: str) -> tuple[np.ndarray, int]:
    """A real initial state and its grid index, for either closed loop.

    The given `x0` (its grid point must satisfy `wins`; else the nearest of `winning` is named),
    or a grid point drawn from `winning`: the point itself, or with `jitter` a real state drawn
    uniformly in its quantization cell `[k - 1/2, k + 1/2) mu` (within X).
    """
    gx = problem.grid_x
    if x0 is not None:
        x0 = np.asarray(x0, dtype=float).reshape(-1)
        if x0.size != gx.dim:
            raise ParameterError("simulate", "x0", f"expected {gx.dim} values, got {x0.size}")
        idx = int(gx.locate(x0[None, :])[0])
        if idx < 0 or not wins(idx):
            pts = gx.points(gx.unflat(winning))
            near = pts[np.argmin(np.abs(pts - x0).max(axis=1))]
            raise ParameterError("simulate", "x0",
                                 f"{x0.tolist()} (grid point {gx.points(gx.quantize(x0[None, :]))[0].tolist()}) "
                                 f"is not {what} of the controller ({winning.size} are; the nearest is "
                                 f"{near.tolist()})")
        return x0, idx
    idx = int(winning[rng.integers(winning.size)])
    point = gx.points(gx.unflat(np.array([idx])))[0]
    if not jitter:
        return point, idx
    half, box = 0.5 * gx.mu, problem.plant.states
    x = rng.uniform(np.maximum(point - half, box.lo), np.minimum(point + half, box.hi))
    # keep the draw off the cell's upper edge
    return np.where(x >= point + half, np.nextafter(point + half, -np.inf), x), idx


class _Loop:
    """Everything one loop's runs need: problem, controller, spec, link, bounds, caches."""

    def __init__(self, problem: Problem, ctrl: Controller, spec, mode: str, horizon: int | None,
                 network: Network | None, draws: Draws, name: str, trace_points: int,
                 rtol: float, atol: float):
        if mode not in ("symbolic", "requantize"):
            raise ParameterError("simulate", "mode", f"expected 'symbolic' or 'requantize', got {mode!r}")
        self.problem, self.ctrl, self.mode, self.draws, self.name = problem, ctrl, mode, draws, name
        gx, gu = problem.grid_x, problem.grid_u
        for what, mine, theirs in (("state grid", gx, ctrl.grid_x), ("input grid", gu, ctrl.grid_u)):
            if mine.shape != theirs.shape or not np.allclose(mine.mu, theirs.mu) or \
                    not np.array_equal(mine.k_lo, theirs.k_lo):
                raise ParameterError("simulate", "controller",
                                     f"its {what} {theirs!r} is not the problem's {mine!r}: "
                                     "the controller was synthesized for another problem")
        if (ctrl.n_min, ctrl.n_max) != (problem.n_min, problem.n_max):
            raise ParameterError("simulate", "controller",
                                 f"synthesized for N in [{ctrl.n_min}..{ctrl.n_max}], the problem has "
                                 f"[{problem.n_min}..{problem.n_max}]")
        if not ctrl.initial_entries.size:
            raise ParameterError("simulate", "controller", "it has no winning initial state")
        if spec is None:
            spec = ctrl.spec if ctrl.spec is not None else problem.specs.get(ctrl.spec_name)
            if spec is None:
                raise ParameterError("simulate", "spec",
                                     f"the problem has no spec named {ctrl.spec_name!r} (the controller's); "
                                     "pass the automaton as spec=")
        if tuple(spec.states) != tuple(ctrl.spec_states):
            raise ParameterError("simulate", "spec", f"the states of {spec.name!r} are not the controller's")
        self.spec, self.cols = spec, spec_columns(spec, problem.plant.state_names)
        self.chain = _is_chain(spec)
        if horizon is None:
            horizon = len(spec.states) + 3 * ctrl.n_max if self.chain else DEFAULT_HORIZON
        if int(horizon) != horizon or horizon < 1:
            raise ParameterError("simulate", "horizon", f"must be a positive integer, got {horizon}")
        self.horizon = int(horizon)
        self.network = problem.network if network is None else network
        self.network_overridden = network is not None and network != problem.network
        # iterations that surely cover the horizon (each holds at least one sample)
        self.link = Link(self.network, draws, problem.tau, gx.bits, gu.bits,
                         self.horizon + 2 * ctrl.n_max + 2)
        t, model = problem.timing, problem.network
        self.bounds = Bounds(problem.tau, model.wait_max, tuple(model.delay), tuple(model.compute),
                              int(model.dropouts_max), t.delta_min, t.delta_max, t.n_min, t.n_max)
        self.tau = problem.tau
        self.trace_points, self.rtol, self.atol = int(trace_points), float(rtol), float(atol)
        final = np.array([q in spec.final for q in spec.states] + [False])
        accept = np.array([q in spec.accept for q in spec.states] + [False])
        self.path_final = final[ctrl.path_states].any(axis=1)
        self.path_accept = accept[ctrl.path_states].any(axis=1)
        self._choice: dict[int, int] = {}
        self._successor: dict[tuple, int] = {}  # runs from few initial states share their paths
        self._decoded: dict[int, tuple[int, int, int, int, int]] = {}
        self.initial_xi = np.unique(ctrl.decode(ctrl.key[ctrl.initial_entries])[1])

    # ---- controller --------------------------------------------------------------------------

    def decode(self, i: int) -> tuple[int, int, int, int, int]:
        """`(n, xi, a, b, p)` of winning entry `i`, cached."""
        out = self._decoded.get(i)
        if out is None:
            out = tuple(int(v) for v in self.ctrl.decode(self.ctrl.key[i]))
            self._decoded[i] = out
        return out

    def choose(self, i: int) -> int:
        out = self._choice.get(i)
        if out is None:
            out = self._choice[i] = self.ctrl.choose(i)
        return out

    def successor(self, i: int, u: int, n_next: int, xi: int | None = None) -> int:
        """`Controller.next_entry`, with the first sample replaced by `xi` when given."""
        key = (i, u, n_next, xi)
        out = self._successor.get(key)
        if out is None:
            out = self._successor[key] = self.ctrl.next_entry(i, u, n_next, xi)
        return out

    def initial_entry(self, x0_index: int) -> int:
        """`Controller.initial_entry`: a winning initial entry for `x0`, or -1."""
        return self.ctrl.initial_entry(x0_index)

    # ---- initial states ----------------------------------------------------------------------

    def initial_state(self, x0, rng: np.random.Generator | None, jitter: bool) -> tuple[np.ndarray, int]:
        """A real `x0` and its grid index: the given one, or a random winning one."""
        return initial_point(self.problem, x0, self.initial_xi, lambda i: self.initial_entry(i) >= 0,
                             rng, jitter, "a winning initial state")


# --------------------------------------------------------------------------------------------
# one run's controller, advanced at block starts
# --------------------------------------------------------------------------------------------

class _Run:
    """The controller side of one run: its entries, the inputs it sends, when it needs a sample."""

    def __init__(self, loop: _Loop, x0_index: int, holds: np.ndarray):
        self.loop, self.holds = loop, holds
        self.entry = loop.initial_entry(x0_index)
        self.T, self.N, self.A, self.k = 0, 1, -1, 0
        self.switch_at, self.switch_u = [-1], [loop.ctrl.a0]
        self.blocks: list[tuple[int, int]] = []  # (entry, start sample)
        self.pending: tuple[int, int] | None = None  # (input, its block's hold count) to enter
        self.next_event, self.end, self.last_sample = 0, None, -1
        self.noncausal = 0
        self._ptr = 0

    def input_at(self, j: int) -> int:
        """The input the ZoH holds on `[j, j + 1]` (a switch exactly at `j` counts)."""
        at = self.switch_at
        while self._ptr + 1 < len(at) and at[self._ptr + 1] <= j:
            self._ptr += 1
        return self.switch_u[self._ptr]

    def event(self, x_now: np.ndarray) -> None:
        """At the start `T` of the next block: enter it, then choose its input."""
        loop = self.loop
        if self.pending is not None:  # enter the block (xi', b, u, N') starting now
            u, hold = self.pending
            xi = None
            if loop.mode == "requantize":
                xi = int(loop.problem.grid_x.locate(x_now[None, :])[0])
                self.noncausal += hold == 1
            nxt = loop.successor(self.entry, u, hold, xi)
            if nxt < 0:
                self._finish("lost", self.T - 1)
                return
            self.entry = nxt
        self.blocks.append((self.entry, self.T))
        n, _, _, _, p = loop.decode(self.entry)
        last = self.T + n - 1
        if loop.ctrl.kind == "final" and loop.path_final[p]:
            self._finish("reached", last)
            return
        if self.T + n >= loop.horizon:
            self._finish("horizon", last)
            return
        u = loop.choose(self.entry)
        if u < 0:
            self._finish("no_input", last)
            return
        hold = int(self.holds[self.k])  # realized hold count of the input held now (b)
        self.k += 1
        self.A += hold
        self.switch_at.append(self.A)
        self.switch_u.append(u)
        if not loop.bounds.n_min <= hold <= loop.bounds.n_max:
            self._finish("outside_model", last)
            return
        self.pending = (u, hold)
        self.T += n
        self.N = hold
        self.next_event = self.T

    def _finish(self, why: str, last: int) -> None:
        self.end, self.last_sample, self.next_event = why, last, -1


class _Side:
    """The concise controllers of a chunk of runs, for `lockstep`: each acts at its block starts;
    every run's plant moves until the last run's last scored sample."""

    def __init__(self, runs: list[_Run], inputs_all: np.ndarray):
        self.runs, self.inputs_all = runs, inputs_all

    def act(self, j: int, x: np.ndarray) -> None:
        for r, run in enumerate(self.runs):
            if run.next_event == j:
                run.event(x[r])

    def finished(self, j: int) -> bool:
        return all(run.end is not None for run in self.runs) and j >= max(run.last_sample for run in self.runs)

    def moving(self, j: int) -> np.ndarray:
        return np.ones(len(self.runs), dtype=bool)

    def inputs(self, j: int, moving: np.ndarray) -> np.ndarray:
        return self.inputs_all[[run.input_at(j) for run in self.runs]]


# --------------------------------------------------------------------------------------------
# the closed loop of a chunk of runs: lockstep over sample times
# --------------------------------------------------------------------------------------------

def _tubes(problem: Problem, n: np.ndarray, xi: np.ndarray, a: np.ndarray, b: np.ndarray, n_max: int) -> np.ndarray:
    """Symbolic tube points (B, n_max, dim) of blocks `(xi, a, b, n)` (NaN beyond `n`)."""
    gx, gu = problem.grid_x, problem.grid_u
    out = np.full((n.size, max(n_max, 1), gx.dim), np.nan)
    if not n.size:
        return out
    out[:, 0] = gx.points(gx.unflat(xi))
    for j in range(2, n_max + 1):
        sel = n >= j
        if not sel.any():
            break
        u = np.where(n[sel] == j, b[sel], a[sel])
        nxt = problem.plant.flow(problem.tau, out[sel, j - 2], gu.points(gu.unflat(u)))
        out[sel, j - 1] = gx.points(gx.quantize(nxt))
    return out



def _simulate_chunk(loop: _Loop, run_ids: Sequence[int], x0s: np.ndarray, x0_index: Sequence[int],
                    timelines: Sequence[dict]) -> list[RunResult]:
    """Runs `run_ids` of one loop in lockstep: controller events at block starts, plant between."""
    problem, ctrl = loop.problem, loop.ctrl
    plant, tau, gu = problem.plant, loop.tau, problem.grid_u
    inputs_all = gu.points(gu.all_k())
    runs = [_Run(loop, idx, tl["holds"]) for idx, tl in zip(x0_index, timelines)]
    R = len(runs)
    plant_run = lockstep(plant, tau, x0s, _Side(runs, inputs_all), loop.horizon + 2 * ctrl.n_max + 2,
                         loop.trace_points, loop.rtol, loop.atol)
    samples = plant_run.samples  # (R, J, n)

    # symbolic tubes of every block of every run, in one batch
    entries = np.array([e for run in runs for e, _ in run.blocks], dtype=np.int64)
    n_b, xi_b, a_b, b_b, p_b = (np.asarray(v, np.int64) for v in ctrl.decode(ctrl.key[entries])) \
        if entries.size else (np.zeros(0, np.int64),) * 5
    tubes = _tubes(problem, n_b, xi_b, a_b, b_b, ctrl.n_max)
    box = plant.states
    results, offset = [], 0
    for r, run in enumerate(runs):
        blk = slice(offset, offset + len(run.blocks))
        offset = blk.stop
        starts = np.array([t for _, t in run.blocks], dtype=np.int64)
        nb = n_b[blk]
        S = run.last_sample + 1
        xs = samples[r, :S]
        tube = np.full((S, plant.n), np.nan)
        qs = np.full(S, -1, dtype=np.int64)
        for t0, nk, pts, p in zip(starts, nb, tubes[blk], p_b[blk]):
            tube[t0: t0 + nk] = pts[:nk]
            qs[t0: t0 + nk] = ctrl.path_states[p, :nk]
        dev = np.zeros(S)
        for q in np.unique(qs):
            sel = qs == q
            dev[sel] = loop.spec.labels[q].distance(xs[sel][:, loop.cols])
        K = run.k
        t_trace, x_trace = plant_run.trace(r, S)
        results.append(RunResult(
            run=int(run_ids[r]), x0=np.asarray(x0s[r], float), x0_index=int(x0_index[r]), end=run.end,
            x=xs, tube=tube, spec_state=qs, deviation=dev, tube_deviation=np.abs(xs - tube).max(axis=1),
            block_start=starts, block_n=nb, block_entry=entries[blk],
            holds=np.asarray(run.holds[:K], dtype=np.int64), switch_at=np.array(run.switch_at, dtype=np.int64),
            inputs=inputs_all[np.array(run.switch_u, dtype=np.int64)],
            iterations={key: np.asarray(val[:K]) for key, val in timelines[r].items() if key != "holds"},
            trace_t=t_trace, trace_x=x_trace, left_x=bool(not box.contains(xs).all()),
            n1_blocks=int(np.sum(nb[1:] == 1)), noncausal=run.noncausal))
    return results
