"""Closed loop of a growth-bound controller (DESIGN.md Sec. 4b): a state feedback on each sample.

The loop of paper Sec. 3, anchored where the growth-bound model is: iteration `k` starts at
sample `A_k` when the ZoH applies `u_k`; the sensor's sample `x(A_k tau)` is quantized to its
cell `xi`, and the controller chooses `u_{k+1}` from the entry `(q, (xi, u_k))` (ideal network:
`(q, xi)`), `q` the spec state the last block ended in. The network then realizes the hold
count `N_k` of `u_k` (the draws and timelines of `network.py`, as in the delta-GAS
simulation), and `u_{k+1}` takes over at `A_{k+1} = A_k + N_k`. With the ideal network
`N_k = 1` and the input chosen at a sample acts from that sample on. At `A_{k+1}` the
controller learns `N_k` and advances `q` along a path of `Paths_N(q)` that the block's tube
matched (`GrowthController.advance`): a final one ends the run won.

The plant runs in continuous time (`scipy.integrate.solve_ivp`, as `closed_loop.py`), the runs
of a chunk stacked in one system; a run that has ended leaves the system.

Scoring (the guarantee is exact: no `theta`)
--------------------------------------------
- *Soundness*: the real sample `x((A_k + i) tau)`, `i = 1..N_k`, must lie in the tube box
  `B_{i+1}` of the block (the step of the cell of `xi` under the held input, radius `beta` plus
  the flow's error bound, as the model computed it), within `BOX_TOL`. A sample outside is a
  *soundness failure*: the model did not over-approximate the plant.
- *Spec*: each sample of a block must satisfy the label of its state on the matched path
  (reach-avoid: outside every avoid box, and in the target once the path is there; safety:
  inside the safe box); a `final` game must reach a final state within the horizon. A run
  that breaks either, or whose controller finds no input or no winning successor, is a
  *violation*. The guarantee holds at the samples, as SCOTS's does; between samples nothing is
  claimed.

Periodic coordinates (DESIGN.md Sec. 4c, `growth/periodic.py`): `x` and `x + k P` are one
physical state. At each iteration start the plant's state is moved to the representative whose
cell lies in the successor cells the model claimed for the block (the folded or wrapped
intervals), and the controller reads that cell; the block's samples are scored in the frame
it started in, and the labels see the representative. A sample none of whose representatives
lies in the claimed cells counts as outside its box (a soundness failure).

Runs end `"reached"` (final game), `"horizon"` (the first iteration start at or after the
horizon), `"no_input"`, `"lost"` (no winning successor entry: only after a soundness
failure) or `"outside_model"` (a realized hold count outside `[N_min, N_max]`). The default
horizon of a final game is the largest attractor rank of the initial entries times `N_max`
samples, which the controller guarantees to be enough.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError
from ..growth.abstraction import box_table, growth_parameters
from ..growth.periodic import axes as periodic_axes, fold_axis
from ..network import Network
from ..problem import Problem
from ..tolerance import BOX_RTOL, LABEL_TOL
from ..progress import progress
from .closed_loop import DEFAULT_HORIZON, initial_point
from .lockstep import lockstep
from .network import Draws, Link
from .report import ENDS, GUARANTEE_KINDS, Report

__all__ = ["simulate_feedback", "FeedbackReport", "FeedbackRun", "BOX_TOL"]

#: a sample is inside its box within `BOX_TOL * (1 + |centre|)` (`tolerance.BOX_RTOL`)
BOX_TOL = BOX_RTOL
#: runs stacked in one `solve_ivp` system: DOP853's per-step Python overhead is spread over a
#: thousand runs, and the system (1000 x n states) stays small beside the runs' records
CHUNK_RUNS = 1000


@dataclass
class FeedbackRun:
    """One closed-loop run of a growth-bound controller.

    Attributes
    ----------
    run : int
        Its index (its generator is child `run` of `SeedSequence(seed)`).
    x0 : ndarray (n,)
        The real initial state.
    end : str
        One of `report.ENDS`.
    x : ndarray (S, n)
        Real samples at `0, tau, ..., (S - 1) tau`.
    box_c, box_r : ndarray (S, n)
        Centre and radius of each sample's tube box (sample 0: its cell).
    in_box : ndarray (S,) bool
        Whether each sample lies in its box (within `BOX_TOL`).
    box_ratio : ndarray (S,)
        `max_i |x_i - c_i| / r_i`: at most 1 inside.
    spec_state : ndarray (S,)
        The spec state the matched path assigns to each sample (-1: none, e.g. the last).
    label_ok : ndarray (S,) bool
        Whether each sample satisfies that state's label (True where there is none).
    block_start, block_n : ndarray (B,)
        Each iteration's first sample and realized hold count.
    holds : ndarray (K,)
        Every realized hold count drawn (the last may be outside the range).
    switch_at : ndarray, inputs : ndarray (., m)
        Samples at which the ZoH switched and the inputs it applied (real units).
    reached_at : int or None
        First sample in a final state (final games).
    trace_t, trace_x : ndarray
        The continuous trajectory (samples and `trace_points` per interval).
    """

    run: int
    x0: np.ndarray
    end: str
    x: np.ndarray
    box_c: np.ndarray
    box_r: np.ndarray
    in_box: np.ndarray
    box_ratio: np.ndarray
    spec_state: np.ndarray
    label_ok: np.ndarray
    block_start: np.ndarray
    block_n: np.ndarray
    holds: np.ndarray
    switch_at: np.ndarray
    inputs: np.ndarray
    reached_at: int | None
    trace_t: np.ndarray
    trace_x: np.ndarray

    @property
    def samples(self) -> int:
        return int(self.x.shape[0])

    @property
    def soundness_failures(self) -> int:
        return int(np.sum(~self.in_box))

    def __repr__(self) -> str:
        return (f"FeedbackRun(run {self.run}: {self.end} after {self.samples} samples, "
                f"{self.soundness_failures} samples outside their boxes, labels "
                f"{'kept' if self.label_ok.all() else 'BROKEN'})")


@dataclass
class FeedbackReport(Report):
    """Monte Carlo runs of a growth-bound controller; `summary()` gives the JSON-ready figures."""

    name: str
    seed: int
    horizon: int
    spec_name: str
    spec_coords: tuple
    game: str
    ideal: bool
    n_min: int
    n_max: int
    runs: list
    theta_s: float
    tau: float
    mu_x: np.ndarray
    state_names: tuple
    input_names: tuple
    spec_states: tuple
    spec_labels: tuple
    spec_final: tuple
    state_box: tuple
    draws: dict | None
    network_overridden: bool
    seconds: float = 0.0
    extra: dict = field(default_factory=dict)

    # an alternating simulation (DESIGN.md Sec. 4b): the labels hold at the samples, exactly up to
    # the point labels' theta_s; no theta, no certificate
    theta = None
    certified = None
    mode = "feedback"

    def violated(self, run: FeedbackRun) -> bool:
        """Whether a run broke the spec: a label, the target not reached, or no input / successor."""
        if run.end == "outside_model":
            return False  # outside the timing model: not covered, reported apart
        return bool(not run.label_ok.all() or run.end in ("no_input", "lost") or
                    (self.game == "final" and run.end != "reached"))

    @property
    def violations(self) -> int:
        return int(sum(self.violated(r) for r in self.runs))

    @property
    def soundness_failures(self) -> int:
        """Real samples outside their tube boxes, over all runs."""
        return int(sum(r.soundness_failures for r in self.runs))

    @property
    def holds(self) -> np.ndarray:
        return np.concatenate([r.block_n for r in self.runs]) if self.runs else np.zeros(0, np.int64)

    def outside_hold_runs(self) -> list[int]:
        return [r.run for r in self.runs if r.holds.size and
                (r.holds.min() < self.n_min or r.holds.max() > self.n_max)]

    def per_run(self) -> list[dict]:
        return [{"run": r.run, "x0": r.x0.tolist(), "end": r.end, "samples": r.samples,
                 "violated": self.violated(r), "soundness_failures": r.soundness_failures,
                 "max_box_ratio": float(np.nanmax(r.box_ratio)) if r.samples else 0.0,
                 "labels_kept": bool(r.label_ok.all()), "reached_at": r.reached_at,
                 "holds": r.holds.tolist()} for r in self.runs]

    def summary(self, per_run: bool = False) -> dict:
        runs = self.runs
        holds = self.holds
        ends = {e: sum(r.end == e for r in runs) for e in ENDS}
        ratio = np.concatenate([r.box_ratio[1:] for r in runs]) if runs else np.zeros(0)
        reach = np.array([r.reached_at for r in runs if r.reached_at is not None], dtype=float) * self.tau
        final = self.game == "final"
        data = {
            "loop": self.name, "mode": self.mode, "abstraction": "growth_bound", "ideal_network": self.ideal,
            "runs": len(runs), "seed": self.seed, "horizon": self.horizon, "spec": self.spec_name,
            "game": self.game, "guarantee": self.theta_s, "guarantee_kind": GUARANTEE_KINDS["growth_bound"],
            "theta": self.theta, "theta_s": self.theta_s, "certified": self.certified,
            "violations": self.violations,
            "label_violations": int(sum(not r.label_ok.all() for r in runs)),
            "not_reached": int(sum(r.end != "reached" for r in runs)) if final else None,
            "reached": ends["reached"] if final else None,
            "reach_seconds": ({"min": float(reach.min()), "mean": float(reach.mean()), "max": float(reach.max())}
                              if reach.size else None),
            "soundness_failures": self.soundness_failures,
            "runs_with_soundness_failures": int(sum(r.soundness_failures > 0 for r in runs)),
            "samples_checked": int(ratio.size),
            "max_box_ratio": float(ratio.max()) if ratio.size else None,
            "controller_lost": ends["lost"], "no_input": ends["no_input"],
            "ends": {k: v for k, v in ends.items() if v},
            "n_min": self.n_min, "n_max": self.n_max,
            "n_realized_min": int(holds.min()) if holds.size else None,
            "n_realized_max": int(holds.max()) if holds.size else None,
            "hold_counts": {int(k): int(v) for k, v in zip(*np.unique(holds, return_counts=True))},
            "runs_outside_hold_range": len(self.outside_hold_runs()),
            "model_mismatch": bool(self.outside_hold_runs()),
            "runs_left_x": int(sum(not _in_box(r.x, self.state_box).all() for r in runs)),
            "draws": self.draws, "network_overridden": self.network_overridden,
            "seconds": self.seconds,
        }
        data.update(self.extra)
        data["note"] = self.note()
        if per_run:
            data["per_run"] = self.per_run()
        return data

    def note(self) -> str:
        parts = [f"{self.violations} of {len(self.runs)} runs violated the spec (the growth-bound "
                 f"guarantee is exact at the samples: no theta); {self.soundness_failures} real samples "
                 "lay outside their tube boxes"]
        outside = self.outside_hold_runs()
        if outside:
            parts.append(f"OUTSIDE THE MODEL: {len(outside)} runs realized hold counts outside "
                         f"[{self.n_min}, {self.n_max}]; the guarantee does not cover them")
        return "; ".join(parts)

    def __repr__(self) -> str:
        s = self.summary()
        net = "ideal network" if self.ideal else f"N = {self.n_min}..{self.n_max}"
        reached = f", reached {s['reached']}" if s["reached"] is not None else ""
        ends = ", ".join(f"{k} {v}" for k, v in s["ends"].items())
        ratio = "-" if s["max_box_ratio"] is None else f"{s['max_box_ratio']:.3g}"
        return (f"FeedbackReport({self.name!r}: {s['runs']} runs, {net}, spec {self.spec_name!r} "
                f"({self.game}), seed {self.seed})\n"
                f"  {s['violations']} violations (exact guarantee){reached}; {s['soundness_failures']} "
                f"soundness failures in {s['samples_checked']:,} samples (max box ratio {ratio})\n"
                f"  hold counts {s['hold_counts']}; ends: {ends or 'none'}")


def _in_box(x: np.ndarray, box: tuple) -> np.ndarray:
    lo, hi = box
    return np.all((x >= np.asarray(lo) - LABEL_TOL) & (x <= np.asarray(hi) + LABEL_TOL), axis=1)


# --------------------------------------------------------------------------------------------
# setup
# --------------------------------------------------------------------------------------------

class _Setup:
    """What every run needs: problem, controller, spec labels, growth bound, network link."""

    def __init__(self, problem: Problem, ctrl, horizon, network, draws, trace_points, rtol, atol):
        self.problem, self.ctrl = problem, ctrl
        gx, gu = problem.grid_x, problem.grid_u
        for what, mine, theirs in (("state grid", gx, ctrl.grid_x), ("input grid", gu, ctrl.grid_u)):
            if mine.shape != theirs.shape or not np.allclose(mine.mu, theirs.mu) or \
                    not np.array_equal(mine.k_lo, theirs.k_lo):
                raise ParameterError("simulate", "controller", f"its {what} {theirs!r} is not the problem's "
                                     f"{mine!r}: the controller was synthesized for another problem")
        self.ideal = bool(problem.network.ideal)
        if self.ideal != bool(ctrl.ideal) or (ctrl.n_min, ctrl.n_max) != (
                (1, 1) if self.ideal else (problem.n_min, problem.n_max)):
            raise ParameterError("simulate", "controller", f"synthesized for N in [{ctrl.n_min}..{ctrl.n_max}]"
                                 f"{' (ideal network)' if ctrl.ideal else ''}, not for this problem's network")
        if ctrl.initial_winning == 0:
            raise ParameterError("simulate", "controller", "it has no winning initial state")
        self.n_min, self.n_max = ctrl.n_min, ctrl.n_max
        spec = ctrl.spec
        names = problem.plant.state_names
        self.spec, self.cols = spec, np.array([names.index(c) for c in spec.coords])
        self.initial_cells = np.sort(problem.grid_x.flat(ctrl.initial_points()))
        if horizon is None:
            if ctrl.kind == "final":
                q, s = np.divmod(ctrl.entries, ctrl.n_s)
                init = q == ctrl.q_init
                if not ctrl.ideal:
                    init &= s % gu.size == ctrl.a0
                horizon = int(ctrl.rank[init].max()) * self.n_max
            else:
                horizon = DEFAULT_HORIZON
        if int(horizon) != horizon or horizon < 1:
            raise ParameterError("simulate", "horizon", f"must be a positive integer, got {horizon}")
        self.horizon = int(horizon)
        self.network = problem.network if network is None else network
        self.network_overridden = network is not None and network != problem.network
        if bool(self.network.ideal) != self.ideal:
            raise ParameterError("simulate", "network", "an ideal network cannot stand in for a real one, "
                                 "nor the reverse: the controller's model differs")
        self.draws = draws
        self.link = None if self.ideal else Link(self.network, draws, problem.tau, gx.bits, gu.bits,
                                                 self.horizon // max(self.n_min, 1) + 2)
        self.L, self.error = growth_parameters(problem)
        self.u_pts = gu.points(gu.all_k())
        self.tau = problem.tau
        self.trace_points, self.rtol, self.atol = int(trace_points), float(rtol), float(atol)
        self._choice: dict = {}
        self.periodic = periodic_axes(problem)

    def represent(self, states: list, due: list, j: int, x: np.ndarray) -> None:
        """Move the periodic coordinates of the runs `due` (at an iteration start `j`, after a
        block) to the representative `x + m P` whose cell is among the block's claimed successor
        cells, in place; record the shift, or the sample as unrepresented when none is."""
        due = [r for r in due if states[r].blocks]
        if not due or not self.periodic:
            return
        gx = self.problem.grid_x
        xi = np.array([states[r].blocks[-1][2] for r in due])
        v = np.array([states[r].blocks[-1][3] for r in due])
        n = np.array([states[r].blocks[-1][1] for r in due])
        points = gx.points(gx.unflat(xi))
        delta, radius = box_table(self.problem, points, v, int(n.max()), self.L, self.error)
        rows = np.arange(len(due))
        z = self.problem.plant.measurement_error
        found = np.ones(len(due), dtype=bool)
        shift = np.zeros((len(due), gx.dim))
        for ax in self.periodic:
            d, mu, k_lo = ax.d, float(gx.mu[ax.d]), int(gx.k_lo[ax.d])
            k = gx.unflat(xi)[:, d] - k_lo
            lo, hi, lo2, hi2, ok = fold_axis(ax, k, k_lo, mu, delta[rows, n - 1, d], radius[rows, n, d] + z[d])
            best = np.full(len(due), np.nan)
            for m in (0, -1, 1, -2, 2):  # the nearest representative first
                cell = np.floor((x[due, d] + m * ax.period) / mu + 0.5) - k_lo
                hit = ok & np.isnan(best) & (((cell >= lo) & (cell <= hi)) | ((cell >= lo2) & (cell <= hi2)))
                best[hit] = m * ax.period
            found &= ~np.isnan(best)
            shift[:, d] = np.nan_to_num(best)
        for i, r in enumerate(due):
            x[r] += shift[i]
            if np.any(shift[i]):
                states[r].shifts.append((j, shift[i].copy()))
            if not found[i]:
                states[r].unrepresented.append(j)

    def choose(self, entry: int, held: int) -> int:
        key = (entry, held)
        out = self._choice.get(key)
        if out is None:
            out = self._choice[key] = self.ctrl.choose(entry, held)
        return out

    def initial_state(self, x0, rng, jitter: bool) -> np.ndarray:
        """A real `x0`: the given one (checked), or one drawn in a random winning cell."""
        return initial_point(self.problem, x0, self.initial_cells, lambda i: self.ctrl.initial_entry(i) >= 0,
                             rng, jitter, "in a winning initial cell")[0]


# --------------------------------------------------------------------------------------------
# a chunk of runs in lockstep over sample times
# --------------------------------------------------------------------------------------------

class _State:
    """The controller side of one run."""

    __slots__ = ("entry", "held", "pending", "played", "n", "k", "next_event", "end", "last", "blocks",
                 "holds", "switch_at", "switch_u", "reached_at", "shifts", "unrepresented")

    def __init__(self, a0: int):
        self.entry, self.held, self.pending, self.played, self.n, self.k = -1, a0, -1, -1, 0, 0
        self.next_event, self.end, self.last, self.reached_at = 0, None, -1, None
        self.blocks: list = []  # [start, n, xi, box input, path]
        self.holds: list = []
        self.switch_at, self.switch_u = [], []
        self.shifts: list = []  # (sample, shift) of the periodic representative
        self.unrepresented: list = []  # samples with no representative in the claimed cells


def _event(sim: _Setup, st: _State, j: int, xi: int, holds: np.ndarray) -> None:
    """Iteration start at sample `j`, whose cell is `xi`: close the last block, open the next."""
    ctrl = sim.ctrl
    if st.pending >= 0:  # the ZoH applies u_k now
        st.held, st.pending = st.pending, -1
        st.switch_at.append(j)
        st.switch_u.append(st.held)
    if st.k > 0:
        entry, path, reached = ctrl.advance(st.entry, st.played, st.n, xi)
        st.blocks[-1][4] = path
        if reached:
            return _finish(st, "reached", j)
        if entry < 0:
            return _finish(st, "lost", j)
        st.entry = entry
    else:
        st.entry = ctrl.initial_entry(xi)
        if st.entry < 0:
            return _finish(st, "lost", j)
    if j >= sim.horizon:
        return _finish(st, "horizon", j)
    u = sim.choose(st.entry, st.held)
    if u < 0:
        return _finish(st, "no_input", j)
    if sim.ideal:  # the input acts from this sample on, for one interval
        n, v = 1, u
        st.held = u
        st.switch_at.append(j)
        st.switch_u.append(u)
    else:  # u_{k+1} takes over when the network delivers it, after the hold count of u_k
        n, v = int(holds[st.k]), st.held
        st.holds.append(n)
        if not sim.n_min <= n <= sim.n_max:
            return _finish(st, "outside_model", j)
        st.pending = u
    if sim.ideal:
        st.holds.append(1)
    st.blocks.append([j, n, xi, v, -1])
    st.played, st.n, st.k = u, n, st.k + 1
    st.next_event = j + n


def _finish(st: _State, why: str, j: int) -> None:
    st.end, st.last, st.next_event = why, j, -1


class _Side:
    """The state feedback of a chunk of runs, for `lockstep`: at each iteration start a run's
    controller reads the sample's cell; a run's plant stops when its run ends."""

    def __init__(self, sim: _Setup, states: list[_State], holds: list):
        self.sim, self.states, self.holds = sim, states, holds

    def act(self, j: int, x: np.ndarray) -> None:
        due = [r for r, st in enumerate(self.states) if st.next_event == j]
        if due:
            self.sim.represent(self.states, due, j, x)  # periodic coordinates: the claimed representative
            for r, xi in zip(due, self.sim.problem.grid_x.locate(x[due])):
                _event(self.sim, self.states[r], j, int(xi), self.holds[r])

    def moving(self, j: int) -> np.ndarray:
        return np.array([st.end is None for st in self.states])

    def finished(self, j: int) -> bool:
        return not self.moving(j).any()

    def inputs(self, j: int, moving: np.ndarray) -> np.ndarray:
        return self.sim.u_pts[[self.states[r].held for r in np.flatnonzero(moving)]]


def _simulate_chunk(sim: _Setup, run_ids, x0s: np.ndarray, holds: list) -> list[FeedbackRun]:
    problem, ctrl = sim.problem, sim.ctrl
    plant, gx, tau = problem.plant, problem.grid_x, sim.tau
    R, n_dim = len(run_ids), plant.n
    states = [_State(ctrl.a0) for _ in range(R)]
    if not sim.ideal:
        for st in states:  # a0 is applied at time 0
            st.switch_at.append(0)
            st.switch_u.append(ctrl.a0)
    plant_run = lockstep(plant, tau, x0s, _Side(sim, states, holds), sim.horizon + 2 * sim.n_max + 2,
                         sim.trace_points, sim.rtol, sim.atol)
    samples = plant_run.samples  # (R, J, n)

    # every block's tube boxes, in one batch (as the model computes them)
    blocks = [b for st in states for b in st.blocks]
    start, nb, xi_b, v_b, path_b = (np.array([b[i] for b in blocks], dtype=np.int64).reshape(-1)
                                    for i in range(5))
    steps = 1 if sim.ideal else sim.n_max
    points = gx.points(gx.unflat(xi_b))
    delta, radius = box_table(problem, points, v_b, steps, sim.L, sim.error) if blocks else \
        (np.zeros((0, steps, n_dim)), np.zeros((0, steps + 1, n_dim)))
    labels = sim.spec.labels
    results, offset = [], 0
    for r, st in enumerate(states):
        blk = slice(offset, offset + len(st.blocks))
        offset = blk.stop
        S = st.last + 1
        xs = samples[r, :S]
        c = np.full((S, n_dim), np.nan)
        rad = np.full((S, n_dim), np.nan)
        c[0], rad[0] = gx.points(gx.quantize(xs[:1]))[0], 0.5 * gx.mu
        qs = np.full(S, -1, dtype=np.int64)
        reached_at = None
        for b in range(blk.start, blk.stop):
            t0, n = int(start[b]), int(nb[b])
            c[t0 + 1: t0 + n + 1] = points[b] + delta[b, :n]
            rad[t0 + 1: t0 + n + 1] = radius[b, 1:n + 1]
            if path_b[b] >= 0:
                info = ctrl.paths[n]
                qs[t0: t0 + n] = info["states"][path_b[b]]
                if st.end == "reached" and b == blk.stop - 1:
                    final = np.array([ctrl.spec.states[q] in ctrl.spec.final for q in qs[t0: t0 + n]])
                    reached_at = t0 + int(np.argmax(final))
        with np.errstate(invalid="ignore", divide="ignore"):
            excess = np.abs(xs - c) - rad
            ratio = np.nanmax(np.where(rad > 0, np.abs(xs - c) / rad, np.where(excess > 0, np.inf, 0.0)), axis=1)
        in_box = np.all(excess <= BOX_TOL * (1 + np.abs(c)), axis=1)
        in_box[[j for j in st.unrepresented if j < S]] = False
        seen = xs.copy()  # the labels see the periodic representative
        for j, moved in st.shifts:
            if j < S:
                seen[j] += moved
        ok = np.ones(S, dtype=bool)
        for q in np.unique(qs[qs >= 0]):
            sel = qs == q
            ok[sel] = labels[q].contains(seen[sel][:, sim.cols], sim.ctrl.theta_s)
        t_trace, x_trace = plant_run.trace(r, S)
        results.append(FeedbackRun(
            run=int(run_ids[r]), x0=np.asarray(x0s[r], float), end=st.end, x=xs, box_c=c, box_r=rad,
            in_box=in_box, box_ratio=ratio, spec_state=qs, label_ok=ok, block_start=start[blk],
            block_n=nb[blk], holds=np.array(st.holds, dtype=np.int64),
            switch_at=np.array(st.switch_at, dtype=np.int64), inputs=sim.u_pts[np.array(st.switch_u, dtype=np.int64)],
            reached_at=reached_at, trace_t=t_trace, trace_x=x_trace))
    return results


# --------------------------------------------------------------------------------------------
# the entry point
# --------------------------------------------------------------------------------------------

def simulate_feedback(problem: Problem, ctrl, runs: int = 100, seed: int = 0, x0=None, quiet: bool = True, *,
                      horizon: int | None = None, network: Network | None = None, draws: Draws | None = None,
                      jitter: bool = True, trace_points: int = 4, rtol: float = 1e-9,
                      atol: float = 1e-12) -> FeedbackReport:
    """Monte Carlo closed-loop runs of a `GrowthController` (see the module for the semantics).

    Parameters
    ----------
    problem : Problem
        The problem the controller was synthesized for.
    ctrl : GrowthController
    runs : int
        Run `r` draws its `x0` and its network from child `r` of `SeedSequence(seed)`.
    seed : int
    x0 : sequence of float, optional
        Real initial state of every run; default a random winning cell per run, with a real
        `x0` drawn in it (`jitter`; within X).
    quiet : bool
        No progress bar.
    horizon : int, optional
        Samples per run: a final game's default is enough to reach (rank times `N_max`),
        any other spec's `DEFAULT_HORIZON`.
    network : Network, optional
        The network to simulate (default the problem's).
    draws : Draws, optional
        Distributions of the network's random times (default uniform).
    jitter, trace_points, rtol, atol
        As in `ncsbdd.simulate.simulate`.

    Returns
    -------
    FeedbackReport
    """
    t0 = time.perf_counter()
    if int(runs) != runs or runs < 1:
        raise ParameterError("simulate", "runs", f"must be a positive integer, got {runs}")
    runs = int(runs)
    draws = draws or Draws()
    sim = _Setup(problem, ctrl, horizon, network, draws, trace_points, rtol, atol)
    if x0 is not None:
        sim.initial_state(x0, None, jitter)  # validate before any work
    results = []
    bar = progress(total=runs, desc="simulate", quiet=quiet, unit="run")
    for lo in range(0, runs, CHUNK_RUNS):
        ids = list(range(lo, min(lo + CHUNK_RUNS, runs)))
        x0s, holds = [], []
        for r in ids:  # child r of SeedSequence(seed), whatever the chunking
            rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(r,)))
            x0s.append(sim.initial_state(x0, rng, jitter))
            holds.append(np.ones(sim.horizon + 2, np.int64) if sim.ideal else sim.link.timeline(rng)["holds"])
        results.extend(_simulate_chunk(sim, ids, np.array(x0s), holds))
        bar.update(len(ids))
    bar.close()
    spec, plant = ctrl.spec, problem.plant
    return FeedbackReport(
        name=problem.name, seed=seed, horizon=sim.horizon, spec_name=spec.name, spec_coords=tuple(spec.coords),
        game=ctrl.kind, ideal=sim.ideal, n_min=sim.n_min, n_max=sim.n_max, runs=results,
        theta_s=float(ctrl.theta_s), tau=sim.tau, mu_x=problem.grid_x.mu, state_names=tuple(plant.state_names),
        input_names=tuple(plant.input_names), spec_states=tuple(spec.states), spec_labels=tuple(spec.labels),
        spec_final=tuple(q in spec.final for q in spec.states),
        state_box=(plant.states.lo.tolist(), plant.states.hi.tolist()),
        draws=None if sim.ideal else draws.describe(), network_overridden=sim.network_overridden,
        seconds=time.perf_counter() - t0)
