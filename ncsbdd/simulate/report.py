"""Results of closed-loop simulations: one `RunResult` per run, a report per loop.

`SimulationReport` holds one loop's runs with the guarantee and the modeled timing;
`summary()` gives the JSON-ready figures (the CLI's `--json` keys), `per_run()` one dict per
run; `SharedReport` holds one report per loop of `simulate_shared`. Their `repr` is a short
summary (a notebook shows it); the arrays are in `runs`.

Guarantee and violations
------------------------
The guarantee (Thm 5.4 / 6.5) is `theta + theta_s`, `theta = certify(plant, tau, mu_x).theta`;
a run violates it when a deviation exceeds it by more than `TOLERANCE`. (Box labels enjoy the
tighter `theta`; the single bound `theta + theta_s` is reported.) `tube_violations` counts the
runs whose tube deviation exceeds `theta`. Without a certificate there is no guarantee:
`violations` is None and the report says so and shows the deviations seen.

Timing: a run's realized iterations are checked against the modeled bounds (`Bounds`); the
guarantee relies only on the realized hold counts staying inside `[N_min, N_max]`, and a run
that leaves that range is reported as outside the model (`SimulationWarning`).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field

import numpy as np

from ..network import Network
from ..symbolic import GUARANTEE_KINDS
from ..tolerance import REPORT_TOL
from .network import Bounds

__all__ = ["Report", "RunResult", "SimulationReport", "SharedReport", "SimulationWarning", "TOLERANCE", "ENDS",
           "GUARANTEE_KINDS"]

#: absolute slack of every bound check (`tolerance.REPORT_TOL`)
TOLERANCE = REPORT_TOL
#: how a run can end (`RunResult.end`), in the order the summaries count them
ENDS = ("horizon", "reached", "no_input", "lost", "outside_model")


class SimulationWarning(UserWarning):
    """The simulated network left the timing model (a hold count outside `[N_min, N_max]`)."""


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
        Blocks after the initial one with `N = 1` (see `ncsbdd.simulate.closed_loop`).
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

    def __repr__(self) -> str:
        lo, hi = self.hold_range()
        holds = f"hold counts {lo}..{hi}" if lo is not None else "no hold count"
        return (f"RunResult(run {self.run}: {self.end} after {self.samples} samples, max deviation "
                f"{self.max_deviation:.4g}, max tube deviation {self.max_tube_deviation:.4g}, {holds})")


def _range(values) -> list:
    values = np.asarray(values, dtype=float)
    return [float(values.min()), float(values.max())] if values.size else [None, None]


class Report(abc.ABC):
    """What every closed-loop report offers, whichever model the controller came from.

    `summary()` holds at least `COMMON_KEYS`, with one meaning for both models: `guarantee` is
    the distance within which the real samples must meet the spec labels (`theta + theta_s` on
    the concise model, None where no certificate establishes one; `theta_s` on the growth-bound
    model, exact at the samples: `guarantee_kind` says which), `violations` the runs that broke
    it (None without a guarantee), `ends` how the runs ended (`ENDS`), and the hold-count keys
    what the simulated network realized against the model's `[N_min, N_max]`.
    """

    COMMON_KEYS = ("loop", "abstraction", "mode", "runs", "seed", "horizon", "spec", "game", "guarantee",
                   "guarantee_kind", "theta", "theta_s", "certified", "violations", "n_min", "n_max",
                   "n_realized_min", "n_realized_max", "hold_counts", "runs_outside_hold_range",
                   "model_mismatch", "controller_lost", "ends", "runs_left_x", "network_overridden", "draws",
                   "seconds", "note")

    runs: list

    @property
    @abc.abstractmethod
    def violations(self) -> int | None:
        """Runs that broke the spec within the guarantee (None where there is no guarantee)."""

    @abc.abstractmethod
    def summary(self, per_run: bool = False) -> dict:
        """The JSON-ready figures (`COMMON_KEYS` and the model's own), and every run's with `per_run`."""


@dataclass
class SimulationReport(Report):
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
    bounds : Bounds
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
    bounds: Bounds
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

    def _verdict(self) -> str:
        """Violations against the guarantee, or that there is none, with the largest deviations."""
        dev = max((r.max_deviation for r in self.runs), default=0.0)
        tube = max((r.max_tube_deviation for r in self.runs), default=0.0)
        seen = f"max deviation {dev:.4g}, max tube deviation {tube:.4g}"
        if self.guarantee is None:
            why = self.certificate_note or "not certified"
            why = why if len(why) <= 60 else why[:57] + "..."
            return f"no guarantee ({why}); {seen}"
        return (f"{self.violations} violations of theta + theta_s = {self.theta:.4g} + {self.theta_s:.4g} "
                f"= {self.guarantee:.4g}; {seen}")

    def _timing(self) -> str:
        """Realized hold counts against the model, and how the runs ended."""
        h, b = self.holds, self.bounds
        holds = f"hold counts {int(h.min())}..{int(h.max())}" if h.size else "no hold count"
        ends = ", ".join(f"{e} {n}" for e in ENDS if (n := sum(r.end == e for r in self.runs)))
        outside = "; OUTSIDE THE TIMING MODEL" if self.outside_hold_runs() else ""
        return f"{holds} (model [{b.n_min}, {b.n_max}]){outside}; ends: {ends or 'none'}"

    def __repr__(self) -> str:
        return (f"SimulationReport({self.name!r}: {len(self.runs)} runs, {self.mode} mode, "
                f"spec {self.spec_name!r} ({self.game}), seed {self.seed})\n"
                f"  {self._verdict()}\n  {self._timing()}")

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
            "loop": self.name, "abstraction": "delta_gas", "mode": self.mode, "runs": len(runs),
            "seed": self.seed, "horizon": self.horizon, "spec": self.spec_name, "game": self.game,
            "guarantee": self.guarantee, "guarantee_kind": GUARANTEE_KINDS["delta_gas"],
            "theta": self.theta, "theta_s": self.theta_s,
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

    def __repr__(self) -> str:
        runs = len(next(iter(self.loops.values())).runs) if self.loops else 0
        lines = [f"SharedReport({len(self.loops)} loops on one medium of {self.bandwidth:g} bit/s, "
                 f"{runs} runs)"]
        for name, rep in self.loops.items():
            lines += [f"  {name}: {rep._verdict()}", f"    {rep._timing()}"]
        return "\n".join(lines)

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
