"""Network timing (paper Sec. 3, eqs. (1)-(4)): send times, Delta_min/max, N_min/max. No BDDs."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ParameterError, require_finite

from .tolerance import RATIO_TOL

__all__ = ["HoldRange", "HeldCounts", "Network", "Timing", "timing", "hold_count"]



@dataclass(frozen=True)
class Network:
    """The network and computation of one loop.

    Parameters
    ----------
    sampling : float
        Sampling time `tau` [s].
    bandwidth : float
        `B_max` [bit/s].
    compute : (float, float)
        Controller computation time `[ctrl_min, ctrl_max]` [s].
    delay : (float, float)
        Network delay per branch `[delay_min, delay_max]` [s].
    wait_max : float
        Largest waiting time for network access [s].
    dropouts_max : int
        Most consecutive dropouts.
    ideal : bool
        The ideal network (DESIGN.md Sec. 4b): no delay, the input applied at the sample, one
        sample per iteration (`N_min = N_max = 1`); only `sampling` matters.
    """

    sampling: float
    bandwidth: float = math.inf
    compute: tuple[float, float] = (0.0, 0.0)
    delay: tuple[float, float] = (0.0, 0.0)
    wait_max: float = 0.0
    dropouts_max: int = 0
    ideal: bool = False

    def __post_init__(self):
        def need(ok: bool, name: str, why: str):
            if not ok:
                raise ParameterError("Network", name, why)

        if self.ideal:
            require_finite("Network", "sampling", self.sampling)
            need(self.sampling > 0, "sampling", f"the sampling time tau must be positive, got {self.sampling}")
            return
        for name in ("sampling", "bandwidth", "wait_max", "dropouts_max"):
            require_finite("Network", name, getattr(self, name))
        need(self.sampling > 0, "sampling", f"the sampling time tau must be positive, got {self.sampling}")
        need(self.bandwidth > 0, "bandwidth", f"B_max must be positive, got {self.bandwidth}")
        for name in ("compute", "delay"):
            lo, hi = getattr(self, name)
            require_finite("Network", f"{name} (lower bound)", lo)
            require_finite("Network", f"{name} (upper bound)", hi)
            need(0 <= lo <= hi, name, f"expected an interval 0 <= lo <= hi, got [{lo}, {hi}]")
        need(self.wait_max >= 0, "wait_max", f"must be >= 0, got {self.wait_max}")
        need(float(self.dropouts_max).is_integer() and self.dropouts_max >= 0, "dropouts_max",
             f"must be a non-negative integer, got {self.dropouts_max}")


@dataclass(frozen=True)
class HoldRange:
    """The hold counts `N_min..N_max` of a model, both ends included (DESIGN.md Sec. 2).

    Iterates over the counts in increasing order; `n in holds` tests one count and
    `holds.contains(n)` an array of them elementwise; `len(holds)` is `N_max - N_min + 1` and
    `holds.offset(n)` is `n - N_min`, the column of `n` in a table with one column per count.

    Parameters
    ----------
    lo, hi : int
        `N_min` and `N_max`, `1 <= lo <= hi`.

    Raises
    ------
    ParameterError
        For bounds that are not integers with `1 <= lo <= hi`.
    """

    lo: int
    hi: int

    def __post_init__(self):
        for name in ("lo", "hi"):
            value = getattr(self, name)
            if isinstance(value, bool) or not float(value).is_integer():
                raise ParameterError("HoldRange", name, f"expected an integer hold count, got {value!r}")
            object.__setattr__(self, name, int(value))
        if not 1 <= self.lo <= self.hi:
            raise ParameterError("HoldRange", "lo", f"expected 1 <= lo <= hi, got [{self.lo}, {self.hi}]")

    @classmethod
    def from_timing(cls, t: "Timing") -> "HoldRange":
        """The range `[t.n_min..t.n_max]` of a loop's timing."""
        return cls(t.n_min, t.n_max)

    def __iter__(self):
        return iter(range(self.lo, self.hi + 1))

    def __len__(self) -> int:
        return self.hi - self.lo + 1

    def __contains__(self, n) -> bool:
        return bool(self.lo <= n <= self.hi)

    def contains(self, n) -> np.ndarray:
        """Elementwise `N_min <= n <= N_max` on an array of hold counts."""
        n = np.asarray(n)
        return (n >= self.lo) & (n <= self.hi)

    def offset(self, n):
        """`n - N_min`: the index of hold count `n` among `self` (ints or arrays)."""
        return n - self.lo

    def __str__(self) -> str:
        return f"{self.lo}..{self.hi}"


class HeldCounts:
    """`n_min` and `n_max`, read from the `holds` (a `HoldRange`) of the class that mixes it in."""

    @property
    def n_min(self) -> int:
        return self.holds.lo

    @property
    def n_max(self) -> int:
        return self.holds.hi


@dataclass(frozen=True)
class Timing:
    """Every quantity of DESIGN.md Sec. 2 for one loop (seconds and sample counts)."""

    send_sc: float
    send_ca: float
    delta_min: float
    delta_max: float
    t_loss: float
    delay_max_equivalent: float
    n_min: int
    n_max: int

    @property
    def holds(self) -> HoldRange:
        """`[N_min..N_max]` as one value."""
        return HoldRange.from_timing(self)


def hold_count(delta, tau: float):
    """`ceil(delta / tau)`, a quotient within `RATIO_TOL` of an integer counting as that integer.

    Parameters
    ----------
    delta : float or ndarray
        Durations [s].
    tau : float
        Sampling time [s].

    Returns
    -------
    int or ndarray of int64
    """
    q = np.asarray(delta, dtype=float) / tau
    nearest = np.round(q)
    out = np.where(np.abs(q - nearest) <= RATIO_TOL * np.maximum(1.0, np.abs(q)), nearest, np.ceil(q))
    return int(out) if out.ndim == 0 else out.astype(np.int64)


def timing(network: Network, bits_x: int, bits_u: int) -> Timing:
    """Hold-count range of a loop whose messages carry `bits_x` and `bits_u` bits.

    Parameters
    ----------
    network : Network
    bits_x, bits_u : int
        `ceil(log2 |[X]_mu_x|)` and `ceil(log2 |[U]_mu_u|)`.

    Returns
    -------
    Timing

    Raises
    ------
    ParameterError
        When `N_min = 0` (the loop would act within no sample).
    """
    if network.ideal:  # no delay: every iteration is one sample
        return Timing(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1, 1)
    send_sc, send_ca = bits_x / network.bandwidth, bits_u / network.bandwidth
    (c_lo, c_hi), (d_lo, d_hi), w = network.compute, network.delay, network.wait_max
    delta_min = send_sc + c_lo + send_ca + 2 * d_lo
    t_loss = send_sc + c_hi + send_ca + 2 * w + 2 * d_hi
    d_equiv = d_hi + network.dropouts_max * t_loss / 2  # dropouts as an equivalent delay (A.5)
    delta_max = send_sc + c_hi + send_ca + 2 * w + 2 * d_equiv
    n_min, n_max = hold_count(delta_min, network.sampling), hold_count(delta_max, network.sampling)
    if n_min < 1:
        raise ParameterError("Network", "N_min",
                             f"Delta_min = {delta_min:g} s gives N_min = 0 at tau = {network.sampling:g} s: "
                             "the loop must take at least one sample; a positive delay, compute time or "
                             "bandwidth limit is needed")
    return Timing(send_sc, send_ca, delta_min, delta_max, t_loss, d_equiv, n_min, n_max)
