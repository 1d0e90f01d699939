"""The simulated network: random draws, one loop's timelines, and the shared medium.

Plain numpy: nothing here knows the controller or the plant. A *timeline* is one run's
iterations (one per controller input) as a dict of arrays: the realized times and the hold
counts `holds`; `closed_loop` plays the controller against it.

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
   integer, as in `ncsbdd.network.timing`); `N_k = A_{k+1} - A_k` is the realized hold count
   of `u_k`.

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

Shared medium (`shared_timelines`, used by `simulate_shared`): one message on the wire at a
time, FIFO in the order the messages become ready (after their access wait); the wire is busy
only for the send time, the branch delay is propagation. One CPU, FIFO, computes for every
loop. A lost message takes the wire, and is sent again `T_loss` after it started. The realized
wait (access wait plus queueing) and the realized compute time (CPU queueing plus execution)
are compared with `wait_max` and `[ctrl_min, ctrl_max]`; all loops keep sending until each
one's horizon, whether or not its controller is still running.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass
from typing import Callable, Sequence, Union

import numpy as np

from ..errors import ParameterError
from ..network import Network, hold_count

__all__ = ["Draws", "hops", "DISTRIBUTIONS", "Bounds", "Link", "shared_timelines"]

#: named draw distributions; a callable `(rng, lo, hi, size)` is accepted too
DISTRIBUTIONS = ("uniform", "triangular", "extremes", "high", "low")

Distribution = Union[str, Callable]

#: the keys of a timeline (each an array with one entry per iteration)
TIMELINE_KEYS = ("wait_sc", "delay_sc", "compute", "wait_ca", "delay_ca", "losses", "round_trip",
                 "queue_sc", "queue_ca", "queue_cpu", "holds")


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
        `dropouts_max` in a row (reset by each delivered message; see
        `ncsbdd.simulate.network`).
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
# one loop's network
# --------------------------------------------------------------------------------------------

@dataclass
class Bounds:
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


@dataclass(frozen=True)
class Link:
    """One loop's network as simulated: what it draws, what its messages weigh, how long it runs.

    Parameters
    ----------
    network : Network
        The simulated network (the problem's, or another one).
    draws : Draws
    tau : float
        Sampling time [s].
    bits_x, bits_u : int
        Bits of a sample and of an input message.
    iterations : int
        Iterations drawn per run (enough for the horizon).
    """

    network: Network
    draws: Draws
    tau: float
    bits_x: int
    bits_u: int
    iterations: int

    def sends(self, bandwidth: float | None = None) -> tuple[float, float]:
        """`send_sc, send_ca` on a wire of `bandwidth` (default the network's)."""
        bandwidth = self.network.bandwidth if bandwidth is None else bandwidth
        return self.bits_x / bandwidth, self.bits_u / bandwidth

    def t_loss(self, send_sc: float, send_ca: float) -> float:
        """The time after which a message counts as lost (DESIGN.md Sec. 2)."""
        net = self.network
        return send_sc + net.compute[1] + send_ca + 2 * net.wait_max + 2 * net.delay[1]

    def components(self, rng: np.random.Generator) -> dict:
        """Per iteration: access waits, branch delays, compute times and lost messages."""
        net, d, size = self.network, self.draws, self.iterations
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
        send_sc, send_ca = self.sends()
        t_loss = self.t_loss(send_sc, send_ca)
        rtt = (c["wait_sc"] + send_sc + c["delay_sc"] + c["lost_sc"] * t_loss + c["compute"]
               + c["wait_ca"] + send_ca + c["delay_ca"] + c["lost_ca"] * t_loss)
        zero = np.zeros(rtt.size)
        return {"holds": hold_count(rtt, self.tau), "wait_sc": c["wait_sc"], "delay_sc": c["delay_sc"],
                "compute": c["compute"], "wait_ca": c["wait_ca"], "delay_ca": c["delay_ca"],
                "losses": c["lost_sc"] + c["lost_ca"], "round_trip": rtt,
                "queue_sc": zero, "queue_ca": zero.copy(), "queue_cpu": zero.copy()}


# --------------------------------------------------------------------------------------------
# several loops on one medium and one CPU: a discrete-event network
# --------------------------------------------------------------------------------------------

def shared_timelines(links: Sequence[Link], rng: np.random.Generator, bandwidth: float) -> list[dict]:
    """Iterations of every loop on one FIFO medium and one FIFO CPU, until each one's horizon.

    Each loop's random times are drawn up front (`Link.components`), so the event order
    decides only the queueing. Events: `sc`/`ca` (a message ready for the medium), `cpu` (a
    sample at the controller), `zoh` (an input at the actuator).
    """
    L = len(links)
    comps = [link.components(rng) for link in links]
    sends = [link.sends(bandwidth) for link in links]
    t_loss = [link.t_loss(*sends[i]) for i, link in enumerate(links)]
    need = [link.iterations for link in links]
    rec = [{k: np.zeros(need[l], dtype=np.int64 if k in ("holds", "losses") else float) for k in TIMELINE_KEYS}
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
        push(A[l] * links[l].tau + c["wait_sc"][k], l, "sc")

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
            rtt = t - A[l] * links[l].tau
            hold = hold_count(rtt, links[l].tau)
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
