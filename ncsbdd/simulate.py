"""Closed-loop NCS simulation with random network realizations (the paper's OMNeT++ check).

`simulate` runs one loop of paper Sec. 3 many times, `simulate_shared` runs several loops on
one medium and one controller CPU (Sec. 7). Each run draws its network from its own
`numpy.random.Generator` (children of `SeedSequence(seed)`), so run `r` sees the same network
whatever the number of runs, the chunking or the number of processes.

Network (event-driven, one iteration per controller input)
------------------------------------------------------------
Iteration `k` starts when the ZoH applies `u_k` at `A_k tau` (`A_k` an integer):

1. the sensor waits `w_sc` in `[0, wait_max]` for the network, then sends the latest sample
   (`send_sc = bits_x / B_max` on the wire) and the sc branch adds a delay `d_sc` in
   `[delay_min, delay_max]`;
2. the controller computes for `c` in `[ctrl_min, ctrl_max]`;
3. it waits `w_ca`, sends `u_{k+1}` (`send_ca`), the ca branch adds `d_ca`;
4. the ZoH applies `u_{k+1}` at the next multiple of `tau` at or after the arrival,
   `A_{k+1} = ceil(A_k + Delta_k / tau)` (a quotient within 1e-9 of an integer counts as that
   integer, as in `network.timing`); `N_k = A_{k+1} - A_k` is the realized hold count of `u_k`.

Dropouts: each message is lost with probability `Draws.loss_probability`; a lost message adds
`T_loss` (DESIGN.md Sec. 2) to its branch and is sent again. With the default
`dropout_rule="per_iteration"` at most `dropouts_max` messages are lost per iteration (sc and
ca together): that is the reading under which DESIGN.md's equivalent delay
`delay_max' = delay_max + d T_loss / 2` per branch bounds the round trip. The literal reading
`"consecutive"` (at most `d` losses in a row, the count reset by every delivered message)
allows `d` losses on *each* branch, `2 d T_loss` per round trip, which the modeled `Delta_max`
does not cover; it is offered to show that.

Draw distributions (`Draws`): `"uniform"` (default), `"triangular"` (mode at the middle),
`"extremes"` (each draw at one end, even odds), `"high"`, `"low"`, or a callable
`(rng, lo, hi, size) -> array`; `hops(...)` builds the OMNeT++ one of Sec. 7 (a random number
of hops, each with a random delay).

Shared medium (`simulate_shared`): one message on the wire at a time, FIFO in the order the
messages become ready (after their access wait); the wire is busy only for the send time, the
branch delay is propagation. One CPU, FIFO, computes for every loop. A lost message takes the
wire, and is sent again `T_loss` after it started. The realized wait (access wait plus
queueing) and the realized compute time (CPU queueing plus execution) are compared with
`wait_max` and `[ctrl_min, ctrl_max]`; all loops keep sending until each one's horizon, whether
or not its controller is still running.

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
  after the iteration it learns `N'` (samples are time-stamped) and moves to
  `(G(s), b, u, N')` with the spec path `p'` in `Post(p)` of length `N'` chosen by
  `Controller.next_entry`.
- mode `"requantize"` (offered, not guaranteed): the next entry's `xi` is replaced by the
  quantized real sample at the block start. This is an idealized state feedback: when
  `N' = 1` that sample is taken one interval after the iteration computing the block's input
  starts, and is handed to the controller anyway. When `[x(T')]` is outside the grid or the
  entry is not winning the run ends as `"lost"` (counted as "controller lost").

Caveat, reported as `n1_blocks`: a realized hold count `N' = 1` after the initial block switches
to `u` at `T' - 1`, while the concise model's successor `xi' = [phi(x_N, b)]` (DESIGN.md
Sec. 4) assumes `b` is still held on `[T' - 1, T']`. Loops with `N_min = 1` (the paper's loop a)
therefore see the symbolic tube and the plant disagree at those blocks' first samples;
`max_tube_deviation_without_n1` shows the tube deviation of the runs without such blocks.

Path tracking: the successor's spec path is the `p'` in `Post(p)` (of length `N'`) of least
rank that keeps the pair winning (`Controller.next_entry`), and likewise the initial entry: an
enabled input of a reach game promises only that *some* `p'` is closer to the goal.

Runs end at the spec's horizon (a trajectory: its length plus `3 N_max` samples; any other
spec: `DEFAULT_HORIZON`), or earlier: `"reached"` (a `final` game's path reaches a final state),
`"no_input"` (no enabled input), `"lost"` (no winning successor entry), `"outside_model"` (a
realized hold count outside `[N_min, N_max]`: the controller has no symbolic state for it).
Every sample of every block the controller entered is scored; a run outside the model stops at
its first out-of-range hold count, so its deviations (and violations) are those seen until then.

Monte Carlo: runs are simulated in chunks (up to 250 runs stacked in one `solve_ivp` system);
`workers > 1` spreads the chunks over a `fork` process pool (`PARALLEL_MIN_RUNS` says why one
process is the default).

Plant and scoring
-----------------
The plant runs in continuous time from `x0`: `scipy.integrate.solve_ivp` (DOP853) over each
sampling interval, all runs of a chunk stacked in one system, so every integration interval
ends at a switching time of the held input (they are all on the `tau` grid). Without `x0`, each
run draws a winning initial grid point and a real `x0` uniformly in its quantization cell
(within X).

At every scored sample, with `q_i` the spec state the controller's path assigns to it:
*deviation* = inf-norm distance to the point (point label) or outside the box (box label, 0
inside; inside an avoid box, the distance to its boundary) on the spec coordinates; *tube
deviation* = inf-norm distance from the real sample to the symbolic tube point (Thm 5.4 bounds
it by `theta`: `tube_violations` counts the runs beyond). The guarantee
(Thm 5.4 / 6.5) is `theta + theta_s`, `theta = certify(plant, tau, mu_x).theta`; a run violates
it when a deviation exceeds it (+1e-9). (Box labels enjoy the tighter `theta`; the single bound
`theta + theta_s` is reported.) Without a certificate there is no guarantee: `violations` is
None and the report says so and shows the deviations seen.
"""

from __future__ import annotations

import heapq
import math
import multiprocessing
import os
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Callable, Sequence, Union

import numpy as np
from scipy.integrate import solve_ivp

from .controller import Controller
from .errors import NcsbddError, ParameterError
from .network import Network, hold_count
from .problem import Problem
from .progress import progress

__all__ = [
    "Draws", "hops", "simulate", "simulate_shared", "SimulationReport", "SharedReport",
    "RunResult", "SimulationWarning", "DISTRIBUTIONS", "DEFAULT_HORIZON", "TOLERANCE",
]

#: samples simulated for specs that are not trajectories (safety, reach, Buchi)
DEFAULT_HORIZON = 50
#: absolute slack of every bound check (deviation vs guarantee, timing vs modeled bounds)
TOLERANCE = 1e-9
#: named draw distributions; a callable `(rng, lo, hi, size)` is accepted too
DISTRIBUTIONS = ("uniform", "triangular", "extremes", "high", "low")
ENDS = ("horizon", "reached", "no_input", "lost", "outside_model")

Distribution = Union[str, Callable]


class SimulationWarning(UserWarning):
    """The simulated network left the timing model (a hold count outside `[N_min, N_max]`)."""


# --------------------------------------------------------------------------------------------
# random draws
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Draws:
    """How the simulated network draws its times.

    Parameters
    ----------
    wait, delay, compute : str or callable
        Distribution of the access waits (on `[0, wait_max]`), the branch delays (on
        `[delay_min, delay_max]`) and the computation times (on `[ctrl_min, ctrl_max]`): one of
        `DISTRIBUTIONS`, or a callable `(rng, lo, hi, size) -> ndarray`.
    loss_probability : float
        Probability that a message is lost (only while the dropout budget allows).
    dropout_rule : {"per_iteration", "consecutive"}
        At most `dropouts_max` losses per iteration (sc and ca together), or at most
        `dropouts_max` in a row (reset by each delivered message; see the module docstring).
    """

    wait: Distribution = "uniform"
    delay: Distribution = "uniform"
    compute: Distribution = "uniform"
    loss_probability: float = 0.1
    dropout_rule: str = "per_iteration"

    def __post_init__(self):
        for name in ("wait", "delay", "compute"):
            dist = getattr(self, name)
            if not callable(dist) and dist not in DISTRIBUTIONS:
                raise ParameterError("Draws", name, f"expected one of {', '.join(DISTRIBUTIONS)} "
                                     f"or a callable (rng, lo, hi, size), got {dist!r}")
        if not 0.0 <= self.loss_probability < 1.0:
            raise ParameterError("Draws", "loss_probability",
                                 f"must be in [0, 1), got {self.loss_probability}")
        if self.dropout_rule not in ("per_iteration", "consecutive"):
            raise ParameterError("Draws", "dropout_rule",
                                 f"expected 'per_iteration' or 'consecutive', got {self.dropout_rule!r}")

    def describe(self) -> dict:
        name = lambda d: getattr(d, "__name__", repr(d)) if callable(d) else d
        return {"wait": name(self.wait), "delay": name(self.delay), "compute": name(self.compute),
                "loss_probability": self.loss_probability, "dropout_rule": self.dropout_rule}


def _draw(dist: Distribution, rng: np.random.Generator, lo: float, hi: float, size: int) -> np.ndarray:
    if callable(dist):
        return np.broadcast_to(np.asarray(dist(rng, lo, hi, size), dtype=float), (size,)).copy()
    if dist == "uniform":
        return rng.uniform(lo, hi, size)
    if dist == "triangular":
        return rng.triangular(lo, 0.5 * (lo + hi), hi, size) if hi > lo else np.full(size, float(lo))
    if dist == "extremes":
        return np.where(rng.random(size) < 0.5, float(lo), float(hi))
    return np.full(size, float(hi if dist == "high" else lo))


def hops(hops: tuple[int, int] = (4, 6), per_hop: tuple[float, float] = (0.0125, 0.02)) -> Callable:
    """The OMNeT++ delay of the paper's Sec. 7: a random number of hops, each a random delay.

    Parameters
    ----------
    hops : (int, int)
        Least and most hops (uniform integer); the paper: 4..6 for loop a, 8..12 for loop b.
    per_hop : (float, float)
        Delay of one hop (uniform) [s]; the paper: 0.0125..0.02.

    Returns
    -------
    callable
        `(rng, lo, hi, size) -> ndarray` for `Draws(delay=...)`; it ignores `lo, hi` (its range
        is `[hops[0] per_hop[0], hops[1] per_hop[1]]`).
    """
    k_lo, k_hi = int(hops[0]), int(hops[1])
    h_lo, h_hi = float(per_hop[0]), float(per_hop[1])
    if not 0 <= k_lo <= k_hi or not 0 <= h_lo <= h_hi:
        raise ParameterError("hops", "hops/per_hop", f"expected 0 <= lo <= hi, got {hops}, {per_hop}")

    def draw(rng, lo, hi, size):
        count = rng.integers(k_lo, k_hi + 1, size)
        each = rng.uniform(h_lo, h_hi, (size, k_hi))
        return np.where(np.arange(k_hi)[None, :] < count[:, None], each, 0.0).sum(axis=1)

    draw.__name__ = f"hops({k_lo}..{k_hi} x [{h_lo:g}, {h_hi:g}])"
    return draw


def _t_loss(network: Network, send_sc: float, send_ca: float) -> float:
    return send_sc + network.compute[1] + send_ca + 2 * network.wait_max + 2 * network.delay[1]


def _losses(rng: np.random.Generator, draws: Draws, budget: int, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Lost messages per iteration on the sc and ca branches."""
    if budget == 0 or draws.loss_probability == 0.0:
        zero = np.zeros(size, dtype=np.int64)
        return zero, zero.copy()
    p = draws.loss_probability
    fails_sc = rng.geometric(1.0 - p, size) - 1  # failures before the first success
    fails_ca = rng.geometric(1.0 - p, size) - 1
    sc = np.minimum(fails_sc, budget)
    ca = np.minimum(fails_ca, budget if draws.dropout_rule == "consecutive" else budget - sc)
    return sc, ca


# --------------------------------------------------------------------------------------------
# per-loop context
# --------------------------------------------------------------------------------------------

@dataclass
class _Bounds:
    """The modeled bounds a realized iteration is checked against (the problem's network)."""

    tau: float
    wait_max: float
    delay: tuple[float, float]
    compute: tuple[float, float]
    dropouts_max: int
    delta_min: float
    delta_max: float
    n_min: int
    n_max: int


def _is_chain(automaton) -> bool:
    """A `trajectory`: point labels, one initial state, a chain through every state, the last looping."""
    if len(automaton.init) != 1 or not all(hasattr(label, "point") for label in automaton.labels):
        return False
    q, seen = next(iter(automaton.init)), []
    while q not in seen:
        seen.append(q)
        nxt = automaton.successors(q)
        if len(nxt) != 1:
            return False
        q = nxt[0]
    return len(seen) == len(automaton.states) and q == seen[-1]


class _Loop:
    """Everything one loop's runs need: problem, controller, spec, bounds, caches."""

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
        names = problem.plant.state_names
        unknown = [c for c in spec.coords if c not in names]
        if unknown:
            raise ParameterError("simulate", "spec", f"coordinates {unknown} are not states of the plant")
        self.spec, self.cols = spec, np.array([names.index(c) for c in spec.coords])
        self.chain = _is_chain(spec)
        if horizon is None:
            horizon = len(spec.states) + 3 * ctrl.n_max if self.chain else DEFAULT_HORIZON
        if int(horizon) != horizon or horizon < 1:
            raise ParameterError("simulate", "horizon", f"must be a positive integer, got {horizon}")
        self.horizon = int(horizon)
        self.network = problem.network if network is None else network
        self.network_overridden = network is not None and network != problem.network
        t = problem.timing
        self.bits_x, self.bits_u = gx.bits, gu.bits
        self.send_sc, self.send_ca = gx.bits / self.network.bandwidth, gu.bits / self.network.bandwidth
        self.t_loss = _t_loss(self.network, self.send_sc, self.send_ca)
        model = problem.network
        self.bounds = _Bounds(problem.tau, model.wait_max, tuple(model.delay), tuple(model.compute),
                              int(model.dropouts_max), t.delta_min, t.delta_max, t.n_min, t.n_max)
        self.tau = problem.tau
        self.trace_points, self.rtol, self.atol = int(trace_points), float(rtol), float(atol)
        final = np.array([q in spec.final for q in spec.states] + [False])
        accept = np.array([q in spec.accept for q in spec.states] + [False])
        self.path_final = final[ctrl.path_states].any(axis=1)
        self.path_accept = accept[ctrl.path_states].any(axis=1)
        self._choice: dict[int, int] = {}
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
        return self.ctrl.next_entry(i, u, n_next, xi)

    def initial_entry(self, x0_index: int) -> int:
        """`Controller.initial_entry`: a winning initial entry for `x0`, or -1."""
        return self.ctrl.initial_entry(x0_index)

    # ---- initial states ----------------------------------------------------------------------

    def initial_state(self, x0, rng: np.random.Generator | None, jitter: bool) -> tuple[np.ndarray, int]:
        """A real `x0` and its grid index: the given one, or a random winning one."""
        gx = self.problem.grid_x
        if x0 is not None:
            x0 = np.asarray(x0, dtype=float).reshape(-1)
            if x0.size != gx.dim:
                raise ParameterError("simulate", "x0", f"expected {gx.dim} values, got {x0.size}")
            idx = int(gx.locate(x0[None, :])[0])
            if idx < 0 or self.initial_entry(idx) < 0:
                pts = gx.points(self.ctrl.initial_points())
                near = pts[np.argmin(np.abs(pts - x0).max(axis=1))]
                raise ParameterError("simulate", "x0",
                                     f"{x0.tolist()} (grid point {gx.points(gx.quantize(x0[None, :]))[0].tolist()}) "
                                     f"is not a winning initial state of the controller "
                                     f"({self.initial_xi.size} are; the nearest is {near.tolist()})")
            return x0, idx
        idx = int(self.initial_xi[rng.integers(self.initial_xi.size)])
        point = gx.points(gx.unflat(np.array([idx])))[0]
        if not jitter:
            return point, idx
        half = 0.5 * gx.mu
        box = self.problem.plant.states
        lo, hi = np.maximum(point - half, box.lo), np.minimum(point + half, box.hi)
        x = rng.uniform(lo, hi)
        # the cell is [k - 1/2, k + 1/2) mu: keep the draw off its upper edge
        x = np.where(x >= point + half, np.nextafter(point + half, -np.inf), x)
        return x, idx

    # ---- network, one loop alone ---------------------------------------------------------------

    @property
    def iterations_needed(self) -> int:
        """Iterations that surely cover the horizon (each holds at least one sample)."""
        return self.horizon + 2 * self.ctrl.n_max + 2

    def components(self, rng: np.random.Generator) -> dict:
        """Per iteration: access waits, branch delays, compute times and lost messages."""
        net, d, size = self.network, self.draws, self.iterations_needed
        out = {"wait_sc": _draw(d.wait, rng, 0.0, net.wait_max, size),
               "delay_sc": _draw(d.delay, rng, *net.delay, size),
               "compute": _draw(d.compute, rng, *net.compute, size),
               "wait_ca": _draw(d.wait, rng, 0.0, net.wait_max, size),
               "delay_ca": _draw(d.delay, rng, *net.delay, size)}
        out["lost_sc"], out["lost_ca"] = _losses(rng, d, int(net.dropouts_max), size)
        return out

    def timeline(self, rng: np.random.Generator) -> dict:
        """Iterations of this loop's network alone (no contention), enough for the horizon."""
        c = self.components(rng)
        rtt = (c["wait_sc"] + self.send_sc + c["delay_sc"] + c["lost_sc"] * self.t_loss + c["compute"]
               + c["wait_ca"] + self.send_ca + c["delay_ca"] + c["lost_ca"] * self.t_loss)
        zero = np.zeros(rtt.size)
        return {"holds": hold_count(rtt, self.tau), "wait_sc": c["wait_sc"], "delay_sc": c["delay_sc"],
                "compute": c["compute"], "wait_ca": c["wait_ca"], "delay_ca": c["delay_ca"],
                "losses": c["lost_sc"] + c["lost_ca"], "round_trip": rtt,
                "queue_sc": zero, "queue_ca": zero.copy(), "queue_cpu": zero.copy()}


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


# --------------------------------------------------------------------------------------------
# results
# --------------------------------------------------------------------------------------------

@dataclass
class RunResult:
    """One closed-loop run.

    Attributes
    ----------
    run : int
        Index of the run (its seed is child `run` of `SeedSequence(seed)`).
    x0 : ndarray (n,)
        The real initial state; `x0_index` its grid point (flat index).
    end : str
        `"horizon"`, `"reached"`, `"no_input"`, `"lost"` or `"outside_model"`.
    x : ndarray (S, n)
        Real samples at times `0, tau, ..., (S-1) tau` (the scored ones).
    tube : ndarray (S, n)
        The controller's symbolic tube point of each sample.
    spec_state : ndarray (S,)
        Index of the spec state its path assigns to each sample.
    deviation, tube_deviation : ndarray (S,)
        Distance to the spec label on the spec coordinates, and to the tube point.
    block_start, block_n, block_entry : ndarray (B,)
        Each block's first sample, hold count `N` and controller entry (index into `ctrl.key`).
    holds : ndarray (K,)
        Realized hold counts of the iterations used (the last may be outside the range).
    switch_at : ndarray (K + 1,)
        Sample index at which each input was applied (`-1` for `a0`).
    inputs : ndarray (K + 1, m)
        The inputs applied, in real units.
    iterations : dict of ndarray (K,)
        Realized network times per iteration: `wait_sc`, `delay_sc`, `compute`, `wait_ca`,
        `delay_ca`, `losses`, `round_trip`, `queue_sc`, `queue_ca`, `queue_cpu`.
    trace_t, trace_x : ndarray
        The continuous trajectory at `trace_points` points per interval (for plots).
    left_x : bool
        Whether a sample left the state space X.
    n1_blocks : int
        Blocks after the initial one with `N = 1` (module docstring, caveat).
    noncausal : int
        Requantize mode: block starts whose sample was handed over early (`N' = 1`).
    """

    run: int
    x0: np.ndarray
    x0_index: int
    end: str
    x: np.ndarray
    tube: np.ndarray
    spec_state: np.ndarray
    deviation: np.ndarray
    tube_deviation: np.ndarray
    block_start: np.ndarray
    block_n: np.ndarray
    block_entry: np.ndarray
    holds: np.ndarray
    switch_at: np.ndarray
    inputs: np.ndarray
    iterations: dict
    trace_t: np.ndarray
    trace_x: np.ndarray
    left_x: bool
    n1_blocks: int
    noncausal: int = 0

    @property
    def max_deviation(self) -> float:
        return float(self.deviation.max()) if self.deviation.size else 0.0

    @property
    def max_tube_deviation(self) -> float:
        return float(self.tube_deviation.max()) if self.tube_deviation.size else 0.0

    @property
    def samples(self) -> int:
        return int(self.x.shape[0])

    def hold_range(self) -> tuple[int, int] | tuple[None, None]:
        return (int(self.holds.min()), int(self.holds.max())) if self.holds.size else (None, None)


def _range(values) -> list:
    values = np.asarray(values, dtype=float)
    return [float(values.min()), float(values.max())] if values.size else [None, None]


@dataclass
class SimulationReport:
    """Monte Carlo runs of one loop, against the guarantee and the timing model.

    Attributes
    ----------
    name : str
        The loop (problem) name.
    mode : str
        `"symbolic"` or `"requantize"`.
    runs : list of RunResult
    theta, theta_s, guarantee : float or None
        `guarantee = theta + theta_s`; None without a certificate.
    certified : bool
    certificate_note : str or None
        Why there is no guarantee, when there is none.
    bounds : _Bounds
        The modeled timing (the problem's network).
    """

    name: str
    mode: str
    seed: int
    horizon: int
    spec_name: str
    spec_coords: tuple
    game: str
    chain: bool
    runs: list
    theta: float | None
    theta_s: float
    certified: bool
    certificate_note: str | None
    bounds: _Bounds
    network: Network
    network_overridden: bool
    draws: dict
    state_names: tuple
    input_names: tuple
    spec_labels: tuple
    seconds: float = 0.0
    workers: int = 1
    extra: dict = field(default_factory=dict)

    @property
    def guarantee(self) -> float | None:
        return None if self.theta is None else self.theta + self.theta_s

    def violated(self, run: RunResult) -> bool | None:
        g = self.guarantee
        return None if g is None else bool(run.max_deviation > g + TOLERANCE)

    @property
    def violations(self) -> int | None:
        """Runs whose deviation exceeded the guarantee (None without a guarantee)."""
        if self.guarantee is None:
            return None
        return int(sum(self.violated(r) for r in self.runs))

    @property
    def holds(self) -> np.ndarray:
        return np.concatenate([r.holds for r in self.runs]) if self.runs else np.zeros(0, np.int64)

    def outside_hold_runs(self) -> list[int]:
        b = self.bounds
        return [r.run for r in self.runs if r.holds.size and
                (r.holds.min() < b.n_min or r.holds.max() > b.n_max)]

    def timing_checks(self, run: RunResult) -> dict:
        """Which modeled bounds a run's realized iterations broke (name -> count)."""
        b, it, tol = self.bounds, run.iterations, TOLERANCE
        wait = np.concatenate([it["wait_sc"] + it["queue_sc"], it["wait_ca"] + it["queue_ca"]])
        delay = np.concatenate([it["delay_sc"], it["delay_ca"]])
        comp = it["compute"] + it["queue_cpu"]
        return {
            "wait": int(np.sum(wait > b.wait_max + tol)),
            "delay": int(np.sum((delay < b.delay[0] - tol) | (delay > b.delay[1] + tol))),
            "compute": int(np.sum((comp < b.compute[0] - tol) | (comp > b.compute[1] + tol))),
            "losses": int(np.sum(it["losses"] > b.dropouts_max)),
            "round_trip": int(np.sum((it["round_trip"] < b.delta_min - tol) |
                                     (it["round_trip"] > b.delta_max + tol))),
        }

    def realized_delays(self) -> dict:
        """Realized ranges of every network time over all runs, with the modeled bounds."""
        b = self.bounds
        cat = lambda key: np.concatenate([r.iterations[key] for r in self.runs]) if self.runs else np.zeros(0)
        wait = np.concatenate([cat("wait_sc") + cat("queue_sc"), cat("wait_ca") + cat("queue_ca")])
        out = {
            "wait": {"realized": _range(wait), "modeled": [0.0, b.wait_max]},
            "delay": {"realized": _range(np.concatenate([cat("delay_sc"), cat("delay_ca")])),
                      "modeled": list(b.delay)},
            "compute": {"realized": _range(cat("compute") + cat("queue_cpu")), "modeled": list(b.compute)},
            "losses_per_iteration": {"realized": _range(cat("losses")), "modeled": [0, b.dropouts_max]},
            "round_trip": {"realized": _range(cat("round_trip")), "modeled": [b.delta_min, b.delta_max]},
            "hold_count": {"realized": [int(v) for v in _range(self.holds)] if self.holds.size else [None, None],
                           "modeled": [b.n_min, b.n_max]},
        }
        for key in ("queue_sc", "queue_ca", "queue_cpu"):
            q = cat(key)
            if q.size and q.max() > 0:
                out[key] = {"max": float(q.max()), "mean": float(q.mean())}
        for value in out.values():
            if "modeled" in value and value["realized"][0] is not None:
                lo, hi = value["realized"]
                value["inside"] = bool(lo >= value["modeled"][0] - TOLERANCE and hi <= value["modeled"][1] + TOLERANCE)
        return out

    def per_run(self) -> list[dict]:
        """One JSON-ready dict per run."""
        out = []
        for r in self.runs:
            lo, hi = r.hold_range()
            out.append({"run": r.run, "x0": r.x0.tolist(), "end": r.end, "samples": r.samples,
                        "max_deviation": r.max_deviation, "max_tube_deviation": r.max_tube_deviation,
                        "violated": self.violated(r), "n_realized_min": lo, "n_realized_max": hi,
                        "n1_blocks": r.n1_blocks, "left_x": r.left_x,
                        "timing_outside": {k: v for k, v in self.timing_checks(r).items() if v}})
        return out

    def summary(self, per_run: bool = False) -> dict:
        """Aggregate figures (the `--json` keys), plus every run's when `per_run`."""
        b, runs = self.bounds, self.runs
        holds = self.holds
        dev = np.array([r.max_deviation for r in runs])
        tube = np.array([r.max_tube_deviation for r in runs])
        n1 = np.array([r.n1_blocks > 0 for r in runs], dtype=bool)
        outside = self.outside_hold_runs()
        timing_bad = [r.run for r in runs if any(self.timing_checks(r).values())]
        ends = {e: sum(r.end == e for r in runs) for e in ENDS}
        q = lambda arr, p: float(np.percentile(arr, p)) if arr.size else None
        worst = sorted(runs, key=lambda r: -r.max_deviation)[:5]
        data = {
            "loop": self.name, "mode": self.mode, "runs": len(runs), "seed": self.seed,
            "horizon": self.horizon, "spec": self.spec_name, "game": self.game,
            "guarantee": self.guarantee, "theta": self.theta, "theta_s": self.theta_s,
            "certified": self.certified,
            "violations": self.violations,
            "max_deviation": float(dev.max()) if dev.size else None,
            "deviation_p50": q(dev, 50), "deviation_p95": q(dev, 95),
            "max_tube_deviation": float(tube.max()) if tube.size else None,
            "tube_violations": None if self.theta is None else int(np.sum(tube > self.theta + TOLERANCE)),
            "max_tube_deviation_without_n1": float(tube[~n1].max()) if (~n1).any() else None,
            "runs_with_n1_blocks": int(n1.sum()),
            "n_min": b.n_min, "n_max": b.n_max,
            "n_realized_min": int(holds.min()) if holds.size else None,
            "n_realized_max": int(holds.max()) if holds.size else None,
            "hold_counts": {int(k): int(v) for k, v in zip(*np.unique(holds, return_counts=True))},
            "runs_outside_hold_range": len(outside),
            "model_mismatch": bool(outside),
            "runs_timing_outside_model": len(timing_bad),
            "network_inside_model": not outside and not timing_bad,
            "hold_counts_inside": not outside,
            "controller_lost": ends["lost"],
            "ends": {k: v for k, v in ends.items() if v},
            "runs_left_x": int(sum(r.left_x for r in runs)),
            "delays": self.realized_delays(),
            "network_overridden": self.network_overridden,
            "draws": self.draws,
            "worst_runs": [{"run": r.run, "x0": r.x0.tolist(), "max_deviation": r.max_deviation,
                            "end": r.end, "holds": r.holds.tolist()} for r in worst],
            "seconds": self.seconds, "workers": self.workers,
        }
        if self.network_overridden:
            n = self.network
            data["simulated_network"] = {"sampling": n.sampling, "bandwidth": n.bandwidth,
                                         "compute": list(n.compute), "delay": list(n.delay),
                                         "wait_max": n.wait_max, "dropouts_max": n.dropouts_max}
        if self.mode == "requantize":
            data["noncausal_samples"] = int(sum(r.noncausal for r in runs))
        data.update(self.extra)
        data["note"] = self.note()
        if per_run:
            data["per_run"] = self.per_run()
        return data

    def outside_message(self) -> str | None:
        """Which runs left `[N_min, N_max]`, in words; None when none did."""
        outside = self.outside_hold_runs()
        if not outside:
            return None
        h = self.holds
        return (f"{len(outside)} of {len(self.runs)} runs realized hold counts {int(h.min())}..{int(h.max())} "
                f"outside [N_min, N_max] = [{self.bounds.n_min}, {self.bounds.n_max}]: the simulated network "
                "and the timing model disagree")

    def note(self) -> str:
        """What the figures mean, in a sentence or three."""
        parts = []
        outside = self.outside_message()
        if outside:
            parts.append(f"OUTSIDE THE MODEL: {outside}; the guarantee does not apply to those runs")
        else:
            bad = [r for r in self.runs if any(self.timing_checks(r).values())]
            if bad:
                broken = sorted({k for r in bad for k, v in self.timing_checks(r).items() if v})
                parts.append(f"{len(bad)} runs broke a modeled bound ({', '.join(broken)}), yet every "
                             "realized hold count stayed inside [N_min, N_max], which is all the "
                             "symbolic model relies on")
        if self.guarantee is None:
            dev = max((r.max_deviation for r in self.runs), default=0.0)
            why = f" ({self.certificate_note})" if self.certificate_note else ""
            parts.append(f"no guarantee is established: the plant is not certified delta-GAS{why}; "
                         f"deviations seen from the spec labels: up to {dev:.4g}")
        else:
            v = self.violations
            parts.append(f"{v} of {len(self.runs)} runs exceeded the guarantee theta + theta_s = "
                         f"{self.guarantee:.4g}")
        if self.mode == "requantize":
            parts.append("requantize mode is state feedback offered without a guarantee")
        return "; ".join(parts)


@dataclass
class SharedReport:
    """Several loops on one medium and one CPU (`simulate_shared`).

    Attributes
    ----------
    loops : dict of str to SimulationReport
    bandwidth : float
        The medium's `B_max`.
    """

    loops: dict
    bandwidth: float
    seconds: float = 0.0

    def summary(self, per_run: bool = False) -> dict:
        loops = {name: rep.summary(per_run) for name, rep in self.loops.items()}
        return {
            "runs": next(iter(loops.values()))["runs"] if loops else 0,
            "bandwidth": self.bandwidth,
            "delays_inside_model": {name: s["network_inside_model"] for name, s in loops.items()},
            "hold_counts_inside": {name: s["hold_counts_inside"] for name, s in loops.items()},
            "model_mismatch": any(s["model_mismatch"] for s in loops.values()),
            "violations": {name: s["violations"] for name, s in loops.items()},
            "max_deviation": {name: s["max_deviation"] for name, s in loops.items()},
            "guarantee": {name: s["guarantee"] for name, s in loops.items()},
            "n_realized_min": {name: s["n_realized_min"] for name, s in loops.items()},
            "n_realized_max": {name: s["n_realized_max"] for name, s in loops.items()},
            "seconds": self.seconds,
            "loops": loops,
        }


# --------------------------------------------------------------------------------------------
# the closed loop of a chunk of runs: lockstep over sample times
# --------------------------------------------------------------------------------------------

def _integrate(plant, x: np.ndarray, u: np.ndarray, t0: float, t1: float, points: int,
               rtol: float, atol: float) -> tuple[np.ndarray, np.ndarray]:
    """All runs over one interval of constant (per run) input: end states and interior points."""
    shape = x.shape

    def rhs(t, y):
        return plant.f(y.reshape(shape), u).ravel()

    t_eval = np.linspace(t0, t1, points + 2)[1:] if points else np.array([t1])
    sol = solve_ivp(rhs, (t0, t1), x.ravel(), method="DOP853", t_eval=t_eval, rtol=rtol, atol=atol)
    if not sol.success:
        raise NcsbddError(f"solve_ivp failed on [{t0:g}, {t1:g}] s: {sol.message}")
    ys = sol.y.T.reshape(len(t_eval), *shape)  # (points + 1, R, n)
    return ys[-1], ys[:-1]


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


def _label_deviation(label, points: np.ndarray) -> np.ndarray:
    """Inf-norm distance of points (M, d) to a label (0 inside a box label)."""
    if hasattr(label, "point"):
        return np.abs(points - np.asarray(label.point)).max(axis=1)
    lo, hi = np.asarray(label.lo), np.asarray(label.hi)
    dev = np.maximum(np.maximum(lo - points, points - hi), 0.0).max(axis=1)
    for a_lo, a_hi in label.avoid:
        a_lo, a_hi = np.asarray(a_lo), np.asarray(a_hi)
        inside = np.all((points >= a_lo - TOLERANCE) & (points <= a_hi + TOLERANCE), axis=1)
        depth = np.minimum(points - a_lo, a_hi - points).min(axis=1)
        dev = np.where(inside, np.maximum(dev, np.maximum(depth, 0.0)), dev)
    return dev


def _simulate_chunk(loop: _Loop, run_ids: Sequence[int], x0s: np.ndarray, x0_index: Sequence[int],
                    timelines: Sequence[dict]) -> list[RunResult]:
    """Runs `run_ids` of one loop in lockstep: controller events at block starts, plant between."""
    problem, ctrl = loop.problem, loop.ctrl
    plant, tau, gu = problem.plant, loop.tau, problem.grid_u
    inputs_all = gu.points(gu.all_k())
    runs = [_Run(loop, idx, tl["holds"]) for idx, tl in zip(x0_index, timelines)]
    R = len(runs)
    x = np.array(x0s, dtype=float).reshape(R, plant.n)
    samples, fine_t, fine_x = [x.copy()], [], []
    j = 0
    limit = loop.horizon + 2 * ctrl.n_max + 2
    while True:
        for r, run in enumerate(runs):
            if run.next_event == j:
                run.event(x[r])
        if all(run.end is not None for run in runs) and j >= max(run.last_sample for run in runs):
            break
        if j > limit:
            raise RuntimeError("simulation ran past its horizon (internal error)")
        u = inputs_all[[run.input_at(j) for run in runs]]
        x, inner = _integrate(plant, x, u, j * tau, (j + 1) * tau, loop.trace_points, loop.rtol, loop.atol)
        fine_t.append(j * tau + tau * np.arange(1, loop.trace_points + 1) / (loop.trace_points + 1))
        fine_x.append(inner)
        samples.append(x.copy())
        j += 1
    samples = np.stack(samples, axis=1)  # (R, J, n)
    fine_x = np.concatenate(fine_x, axis=0) if fine_x else np.zeros((0, R, plant.n))
    fine_t = np.concatenate(fine_t) if fine_t else np.zeros(0)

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
            dev[sel] = _label_deviation(loop.spec.labels[q], xs[sel][:, loop.cols])
        K = run.k
        keep = fine_t < (S - 1) * tau + 1e-12  # the continuous trace up to the last scored sample
        t_trace = np.concatenate([np.arange(S) * tau, fine_t[keep]])
        x_trace = np.concatenate([xs, fine_x[keep, r]])
        order = np.argsort(t_trace, kind="stable")
        results.append(RunResult(
            run=int(run_ids[r]), x0=np.asarray(x0s[r], float), x0_index=int(x0_index[r]), end=run.end,
            x=xs, tube=tube, spec_state=qs, deviation=dev, tube_deviation=np.abs(xs - tube).max(axis=1),
            block_start=starts, block_n=nb, block_entry=entries[blk],
            holds=np.asarray(run.holds[:K], dtype=np.int64), switch_at=np.array(run.switch_at, dtype=np.int64),
            inputs=inputs_all[np.array(run.switch_u, dtype=np.int64)],
            iterations={key: np.asarray(val[:K]) for key, val in timelines[r].items() if key != "holds"},
            trace_t=t_trace[order], trace_x=x_trace[order], left_x=bool(not box.contains(xs).all()),
            n1_blocks=int(np.sum(nb[1:] == 1)), noncausal=run.noncausal))
    return results


# --------------------------------------------------------------------------------------------
# several loops on one medium and one CPU: a discrete-event network
# --------------------------------------------------------------------------------------------

def _shared_timelines(loops: Sequence[_Loop], rng: np.random.Generator, bandwidth: float) -> list[dict]:
    """Iterations of every loop on one FIFO medium and one FIFO CPU, until each one's horizon.

    Each loop's random times are drawn up front (`_Loop.components`), so the event order
    decides only the queueing. Events: `sc`/`ca` (a message ready for the medium), `cpu` (a
    sample at the controller), `zoh` (an input at the actuator).
    """
    L = len(loops)
    comps = [lp.components(rng) for lp in loops]
    sends = [(lp.bits_x / bandwidth, lp.bits_u / bandwidth) for lp in loops]
    t_loss = [_t_loss(lp.network, *sends[i]) for i, lp in enumerate(loops)]
    need = [lp.iterations_needed for lp in loops]
    keys = ("wait_sc", "delay_sc", "compute", "wait_ca", "delay_ca", "losses", "round_trip",
            "queue_sc", "queue_ca", "queue_cpu", "holds")
    rec = [{k: np.zeros(need[l], dtype=np.int64 if k in ("holds", "losses") else float) for k in keys}
           for l in range(L)]
    k_it = [0] * L  # iteration in flight per loop
    A = [-1] * L  # its start, in samples
    lost_left = [[0, 0] for _ in range(L)]  # lost attempts still to come on sc, ca
    heap: list = []
    seq = 0
    medium_free = cpu_free = -math.inf

    def push(t: float, l: int, kind: str) -> None:
        nonlocal seq
        heapq.heappush(heap, (t, seq, l, kind))
        seq += 1

    def start(l: int) -> None:
        k, c = k_it[l], comps[l]
        lost_left[l] = [int(c["lost_sc"][k]), int(c["lost_ca"][k])]
        rec[l]["queue_sc"][k] = rec[l]["queue_ca"][k] = -1.0  # not yet on the wire
        push(A[l] * loops[l].tau + c["wait_sc"][k], l, "sc")

    for l in range(L):
        start(l)
    while heap:
        t, _, l, kind = heapq.heappop(heap)
        k, c, r = k_it[l], comps[l], rec[l]
        if kind in ("sc", "ca"):
            begin = max(t, medium_free)
            if r[f"queue_{kind}"][k] < 0:  # the first attempt's queueing; resends add T_loss
                r[f"queue_{kind}"][k] = begin - t
            send = sends[l][0 if kind == "sc" else 1]
            medium_free = begin + send
            branch = 0 if kind == "sc" else 1
            if lost_left[l][branch] > 0:
                lost_left[l][branch] -= 1
                push(begin + t_loss[l], l, kind)  # timed out: sent again
                continue
            push(begin + send + c[f"delay_{kind}"][k], l, "cpu" if kind == "sc" else "zoh")
        elif kind == "cpu":
            begin = max(t, cpu_free)
            cpu_free = begin + c["compute"][k]
            r["queue_cpu"][k] = begin - t
            push(cpu_free + c["wait_ca"][k], l, "ca")
        else:  # zoh
            rtt = t - A[l] * loops[l].tau
            hold = hold_count(rtt, loops[l].tau)
            r["round_trip"][k], r["holds"][k] = rtt, hold
            A[l] += max(hold, 1)  # a zero count is recorded (outside the model), time moves on
            k_it[l] += 1
            if k_it[l] < need[l]:
                start(l)
    for l in range(L):
        c, r = comps[l], rec[l]
        for key in ("wait_sc", "delay_sc", "compute", "wait_ca", "delay_ca"):
            r[key] = c[key]
        r["losses"] = c["lost_sc"] + c["lost_ca"]
    return rec


# --------------------------------------------------------------------------------------------
# drivers
# --------------------------------------------------------------------------------------------

_CONTEXT: dict = {}


def _prepare(loops: Sequence[_Loop], run_ids: Sequence[int], seed: int, x0s, jitter: bool,
             bandwidth: float | None):
    """Per run: initial states and network timelines of every loop, from the run's generator."""
    per_loop = [([], [], []) for _ in loops]  # x0, index, timeline
    for r in run_ids:
        # child r of SeedSequence(seed), whatever the chunking
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(r,)))
        starts = [lp.initial_state(x0s[i], rng, jitter) for i, lp in enumerate(loops)]
        if bandwidth is None:
            tls = [lp.timeline(rng) for lp in loops]
        else:
            tls = _shared_timelines(loops, rng, bandwidth)
        for i in range(len(loops)):
            per_loop[i][0].append(starts[i][0])
            per_loop[i][1].append(starts[i][1])
            per_loop[i][2].append(tls[i])
    return per_loop


def _work(run_ids: Sequence[int]) -> list[list[RunResult]]:
    ctx = _CONTEXT
    loops = ctx["loops"]
    per_loop = _prepare(loops, run_ids, ctx["seed"], ctx["x0"], ctx["jitter"], ctx["bandwidth"])
    return [_simulate_chunk(lp, run_ids, np.array(x0), idx, tl)
            for lp, (x0, idx, tl) in zip(loops, per_loop)]


def _auto_workers(runs: int) -> int:
    """One process unless the runs are many (see `PARALLEL_MIN_RUNS`) and cores are free."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    if runs < PARALLEL_MIN_RUNS or cores < 2 or "fork" not in multiprocessing.get_all_start_methods():
        return 1
    return min(cores, 8)


#: `workers=None` uses a process pool from this many runs on. Measured on the 2-core machine
#: (specs/borri2012_loop_*_coarse.ncs, 1000 runs): loop a 0.6 s in one process, 1.0 s with a
#: pool of 2; loops a and b on one medium 1.6 s against 2.2 s (3000 runs: 1.4 s against 2.3 s).
#: The runs are batched (one `solve_ivp` per interval for a whole chunk), so a pool does not
#: pay at these sizes; it may for expensive plants or very many runs.
PARALLEL_MIN_RUNS = 20000


def _run_all(loops: Sequence[_Loop], runs: int, seed: int, x0s, jitter: bool, bandwidth,
             workers: int | None, quiet: bool) -> tuple[list[list[RunResult]], int]:
    if int(runs) != runs or runs < 1:
        raise ParameterError("simulate", "runs", f"must be a positive integer, got {runs}")
    runs = int(runs)
    workers = _auto_workers(runs) if workers is None else int(workers)
    if workers < 1:
        raise ParameterError("simulate", "workers", f"must be >= 1, got {workers}")
    if workers > 1 and "fork" not in multiprocessing.get_all_start_methods():
        workers = 1
    chunk = max(16, min(250, math.ceil(runs / (4 * workers))))
    chunks = [list(range(s, min(s + chunk, runs))) for s in range(0, runs, chunk)]
    _CONTEXT.clear()
    _CONTEXT.update(loops=loops, seed=seed, x0=x0s, jitter=jitter, bandwidth=bandwidth)
    results: list[list[RunResult]] = [[] for _ in loops]
    bar = progress(total=runs, desc="simulate", quiet=quiet, unit="run")
    try:
        if workers == 1:
            parts = map(_work, chunks)
            for ids, part in zip(chunks, parts):
                for i, res in enumerate(part):
                    results[i].extend(res)
                bar.update(len(ids))
        else:
            with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork")) as pool:
                for ids, part in zip(chunks, pool.map(_work, chunks)):
                    for i, res in enumerate(part):
                        results[i].extend(res)
                    bar.update(len(ids))
    finally:
        bar.close()
        _CONTEXT.clear()
    return results, workers


def _guarantee(problem: Problem, certificate) -> tuple[float | None, bool, str | None]:
    if certificate is False:
        return None, False, "certification skipped (certificate=False)"
    if certificate is None:
        from .stability import certify
        certificate = certify(problem.plant, problem.tau, float(np.max(problem.grid_x.mu)))
    theta = getattr(certificate, "theta", None)
    certified = bool(getattr(certificate, "certified", False)) and theta is not None
    note = None if certified else (getattr(certificate, "failure", None) or "no theta")
    return (float(theta) if certified else None), certified, note


def _report(loop: _Loop, results: list[RunResult], theta, certified, note, seed, seconds, workers,
            extra=None) -> SimulationReport:
    report = SimulationReport(
        name=loop.name, mode=loop.mode, seed=seed, horizon=loop.horizon, spec_name=loop.spec.name,
        spec_coords=tuple(loop.spec.coords), game=loop.ctrl.kind, chain=loop.chain,
        runs=sorted(results, key=lambda r: r.run), theta=theta, theta_s=float(loop.ctrl.theta_s),
        certified=certified, certificate_note=note, bounds=loop.bounds, network=loop.network,
        network_overridden=loop.network_overridden, draws=loop.draws.describe(),
        state_names=tuple(loop.problem.plant.state_names), input_names=tuple(loop.problem.plant.input_names),
        spec_labels=tuple(loop.spec.labels), seconds=seconds, workers=workers, extra=dict(extra or {}))
    outside = report.outside_message()
    if outside:
        warnings.warn(f"{loop.name}: {outside}", SimulationWarning, stacklevel=3)
    return report


def simulate(problem: Problem, ctrl: Controller, runs: int = 100, seed: int = 0, x0=None,
             mode: str = "symbolic", quiet: bool = True, *, spec=None, horizon: int | None = None,
             network: Network | None = None, draws: Draws | None = None, certificate=None,
             workers: int | None = None, jitter: bool = True, trace_points: int = 4,
             rtol: float = 1e-9, atol: float = 1e-12) -> SimulationReport:
    """Monte Carlo closed-loop runs of one NCS loop over random network realizations.

    Parameters
    ----------
    problem : Problem
        The loop the controller was synthesized for (its network is the timing model).
    ctrl : Controller
    runs : int
        Number of runs; run `r` draws from child `r` of `numpy.random.SeedSequence(seed)`.
    seed : int
    x0 : sequence of float, optional
        Real initial state of every run; default a random winning grid point per run, with a
        real `x0` drawn in its quantization cell (`jitter`).
    mode : {"symbolic", "requantize"}
        The controller tracks its own symbolic state, or re-quantizes each block's first sample.
    quiet : bool
        No progress bar.
    spec : Automaton, optional
        The controller's spec; default `problem.specs[ctrl.spec_name]`.
    horizon : int, optional
        Samples per run; default a trajectory's length plus `3 N_max`, else `DEFAULT_HORIZON`.
    network : Network, optional
        The network to simulate, default the problem's; another one (e.g. longer delays) checks
        what happens outside the timing model.
    draws : Draws, optional
        Distributions of the random times (default uniform).
    certificate : Certificate, False or None
        The delta-GAS certificate giving `theta`; None computes `stability.certify(plant, tau,
        mu_x)`; False skips it (no guarantee).
    workers : int, optional
        Processes (a `fork` pool); default one below `PARALLEL_MIN_RUNS` runs, else one per
        core. Results do not depend on it beyond the integration tolerance.
    jitter : bool
        Draw the real `x0` inside the grid cell (else the grid point itself).
    trace_points : int
        Points of the continuous trajectory kept per interval (for plots).
    rtol, atol : float
        `solve_ivp` tolerances.

    Returns
    -------
    SimulationReport
        Per run and in aggregate; `summary()` gives the JSON-ready figures.

    Raises
    ------
    ParameterError
        A controller for another problem, an `x0` that is not winning, a bad option.
    """
    t0 = time.perf_counter()
    loop = _Loop(problem, ctrl, spec, mode, horizon, network, draws or Draws(), problem.name,
                 trace_points, rtol, atol)
    if x0 is not None:
        loop.initial_state(x0, None, jitter)  # validate before any work
    theta, certified, note = _guarantee(problem, certificate)
    results, used = _run_all([loop], runs, seed, [x0], jitter, None, workers, quiet)
    return _report(loop, results[0], theta, certified, note, seed, time.perf_counter() - t0, used)


def simulate_shared(loops: Sequence[tuple[Problem, Controller]], runs: int = 100, seed: int = 0,
                    x0: Sequence | None = None, mode: str = "symbolic", quiet: bool = True, *,
                    names: Sequence[str] | None = None, bandwidth: float | None = None,
                    specs: Sequence | None = None, horizon: int | None = None,
                    draws: Draws | Sequence[Draws] | None = None, certificates: Sequence | None = None,
                    workers: int | None = None, jitter: bool = True, trace_points: int = 4,
                    rtol: float = 1e-9, atol: float = 1e-12) -> SharedReport:
    """Several loops whose messages share one medium and whose controllers share one CPU.

    Parameters
    ----------
    loops : sequence of (Problem, Controller)
        The paper's Sec. 7 has two: loops a and b.
    runs, seed, mode, quiet, horizon, workers, jitter, trace_points, rtol, atol
        As in `simulate` (one generator per run drives every loop).
    x0 : sequence, optional
        One initial state (or None) per loop.
    names : sequence of str, optional
        Loop names; default the problems' names (made unique).
    bandwidth : float, optional
        The medium's `B_max`; default the loops' common bandwidth.
    specs, certificates : sequence, optional
        Per loop, as `spec` and `certificate` of `simulate`.
    draws : Draws or sequence of Draws, optional

    Returns
    -------
    SharedReport
        One `SimulationReport` per loop (its `delays` say whether the realized waits, compute
        times, round trips and hold counts stayed inside the loop's modeled bounds).
    """
    t0 = time.perf_counter()
    L = len(loops)
    if L < 1:
        raise ParameterError("simulate_shared", "loops", "give at least one (problem, controller) pair")
    problems = [p for p, _ in loops]
    if bandwidth is None:
        bws = {p.network.bandwidth for p in problems}
        if len(bws) != 1:
            raise ParameterError("simulate_shared", "bandwidth",
                                 f"the loops' bandwidths differ ({sorted(bws)}): pass the medium's")
        bandwidth = bws.pop()
    if not bandwidth > 0:
        raise ParameterError("simulate_shared", "bandwidth", f"must be positive, got {bandwidth}")
    names = list(names) if names is not None else [p.name for p in problems]
    if len(set(names)) != L:
        names = [f"{n} #{i + 1}" for i, n in enumerate(names)]
    x0 = list(x0) if x0 is not None else [None] * L
    specs = list(specs) if specs is not None else [None] * L
    certificates = list(certificates) if certificates is not None else [None] * L
    draws = list(draws) if isinstance(draws, (list, tuple)) else [draws or Draws()] * L
    for what, seq in (("x0", x0), ("specs", specs), ("certificates", certificates), ("draws", draws)):
        if len(seq) != L:
            raise ParameterError("simulate_shared", what, f"expected {L} entries, got {len(seq)}")
    built = []
    for i, (p, c) in enumerate(loops):
        lp = _Loop(p, c, specs[i], mode, horizon, None, draws[i], names[i], trace_points, rtol, atol)
        lp.send_sc, lp.send_ca = lp.bits_x / bandwidth, lp.bits_u / bandwidth
        if x0[i] is not None:
            lp.initial_state(x0[i], None, jitter)
        built.append(lp)
    guarantees = [_guarantee(p, certificates[i]) for i, p in enumerate(problems)]
    results, used = _run_all(built, runs, seed, x0, jitter, float(bandwidth), workers, quiet)
    seconds = time.perf_counter() - t0
    reports = {}
    for lp, res, (theta, cert, note) in zip(built, results, guarantees):
        reports[lp.name] = _report(lp, res, theta, cert, note, seed, seconds, used,
                                   extra={"shared_medium": True, "medium_bandwidth": float(bandwidth)})
    return SharedReport(reports, float(bandwidth), seconds)
