"""A whole control problem: plant, network, quantization, specifications, synthesis settings."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Mapping, Sequence

import numpy as np

from .errors import ParameterError, require_finite
from .grid import Box, Grid
from .network import HeldCounts, HoldRange, Network, Timing, timing
from .plant import Plant

__all__ = ["Problem", "load", "from_problem_file"]


@dataclass(frozen=True)
class Problem(HeldCounts):
    """One networked control loop and what to synthesize for it.

    Immutable: the grids and the timing are computed once from the fields, so a field may
    not change after them; `dataclasses.replace(problem, mu_x=...)` (or `with_quantization`)
    gives a changed copy with its own grids.

    Parameters
    ----------
    plant : Plant
    network : Network
    mu_x, mu_u : float or sequence of float
        State and input quantization (one number, or one per dimension).
    specs : mapping of name to Automaton, optional
        Specifications available by name (a problem file's blocks).
    spec : str, optional
        The specification to synthesize by default.
    spec_precision : float, optional
        `theta_s`; default `mu_x` (the largest if per dimension).
    initial_input : sequence of float, optional
        `a0`, the input held at start; default the input grid point nearest 0.
    initial_states : Box, optional
        `X0`; default the whole state space.
    x0 : sequence of float, optional
        The initial state on-the-fly synthesis starts from (`synthesize(..., lazy=True)`).
    name : str
        For messages and reports.

    Raises
    ------
    ParameterError
        For a `mu_x`, `mu_u`, `spec_precision` or `initial_input` that is not finite, a plant
        whose derivative is not finite somewhere in X x U, an impossible grid or timing, a
        `spec_precision` not positive, an `initial_input` outside U, and an unknown `spec`.
    """

    plant: Plant
    network: Network
    mu_x: float | Sequence[float]
    mu_u: float | Sequence[float]
    specs: Mapping[str, object] = field(default_factory=dict)
    spec: str | None = None
    spec_precision: float | None = None
    initial_input: Sequence[float] | None = None
    initial_states: Box | None = None
    name: str = "problem"
    x0: Sequence[float] | None = None

    def __post_init__(self):
        for name in ("mu_x", "mu_u", "spec_precision", "initial_input", "x0"):
            for value in np.ravel(getattr(self, name) if getattr(self, name) is not None else []):
                require_finite("Problem", name, value)  # before any grid: a clear message
        self.plant.check_field()  # a derivative that is nan or inf somewhere is refused now
        self.grid_x  # validates mu_x and the domain now, not deep inside a computation
        self.grid_u
        self.timing
        self.a0
        if self.spec_precision is not None and not self.spec_precision > 0:
            raise ParameterError("Problem", "spec_precision", f"must be positive, got {self.spec_precision}")
        if self.spec is not None and self.spec not in self.specs:
            raise ParameterError("Problem", "spec", f"no specification named {self.spec!r}; "
                                 f"known: {', '.join(self.specs) or 'none'}")

    @cached_property
    def grid_x(self) -> Grid:
        return Grid(self.plant.states, self.mu_x)

    @cached_property
    def grid_u(self) -> Grid:
        return Grid(self.plant.inputs, self.mu_u)

    @cached_property
    def timing(self) -> Timing:
        return timing(self.network, self.grid_x.bits, self.grid_u.bits)

    @property
    def tau(self) -> float:
        return self.network.sampling

    @property
    def holds(self) -> HoldRange:
        """The hold counts `[N_min..N_max]` of the network."""
        return self.timing.holds

    @property
    def concise_states(self) -> int:
        """`|[X]| * |[U]|^2 * (N_max - N_min + 1)`, the concise states before validity."""
        return self.grid_x.size * self.grid_u.size ** 2 * len(self.holds)

    @property
    def theta_s(self) -> float:
        """The spec precision in force: `spec_precision`, else `mu_x`."""
        return float(self.spec_precision) if self.spec_precision is not None else float(np.max(self.grid_x.mu))

    @cached_property
    def a0(self) -> int:
        """Flat index of the initial input `a0` in `[U]_mu_u`."""
        grid = self.grid_u
        if self.initial_input is None:
            k = np.clip(np.zeros(grid.dim, dtype=np.int64), grid.k_lo, grid.k_hi)
            return int(grid.flat(k[None, :])[0])
        u0 = np.asarray(self.initial_input, dtype=float).reshape(1, -1)
        if u0.shape[1] != grid.dim:
            raise ParameterError("Problem", "initial_input", f"expected {grid.dim} values, got {u0.shape[1]}")
        idx = int(grid.locate(u0)[0])
        if idx < 0:
            raise ParameterError("Problem", "initial_input", f"{u0[0].tolist()} quantizes outside U")
        return idx

    def initial_mask(self) -> np.ndarray:
        """Which state grid points lie in `X0` (flat order)."""
        if self.initial_states is None:
            return np.ones(self.grid_x.size, dtype=bool)
        return self.initial_states.contains(self.grid_x.points(self.grid_x.all_k()))

    def with_quantization(self, mu_x=None, mu_u=None) -> "Problem":
        """The same problem at other grids (benchmarks, tests)."""
        return replace(self, mu_x=self.mu_x if mu_x is None else mu_x,
                       mu_u=self.mu_u if mu_u is None else mu_u)

    def summary(self) -> dict:
        """What `ncsbdd check` prints: grids, bits, timing, concise size."""
        t = self.timing
        return {
            "states_grid": self.grid_x.size, "inputs_grid": self.grid_u.size,
            "states_grid_shape": list(self.grid_x.shape), "inputs_grid_shape": list(self.grid_u.shape),
            "bits_x": self.grid_x.bits, "bits_u": self.grid_u.bits,
            "send_sc": t.send_sc, "send_ca": t.send_ca, "delta_min": t.delta_min,
            "delta_max": t.delta_max, "t_loss": t.t_loss, "n_min": t.n_min, "n_max": t.n_max,
            "concise_states": self.concise_states,
            "abstraction": self.plant.abstraction, "ideal_network": bool(self.network.ideal),
        }


def from_problem_file(pf) -> Problem:
    """The `Problem` of a parsed problem file (`ncsbdd.spec.ProblemFile`)."""
    pd, nd, qd, sd = pf.plant, pf.network, pf.quantize, pf.synthesize
    states = Box(pd.state_lo, pd.state_hi, pd.state_closed)
    inputs = Box(pd.input_lo, pd.input_hi, pd.input_closed)
    plant = Plant.from_exprs(pd.ders, states, inputs, pd.state_names, pd.input_names,
                             substeps=pd.substeps or 10, params=pd.params,
                             growth=getattr(pd, "growth", None),
                             abstraction=getattr(pd, "abstraction", None) or "delta_gas",
                             disturbance=pd.disturbance, measurement_error=pd.measurement_error,
                             integrator=pd.integrator or ("rk4",), flow_error=pd.flow_error,
                             periodic={n: (p, f) for n, p, f in (getattr(pd, "periodic", None) or ())})
    network = Network(sampling=nd.sampling, bandwidth=nd.bandwidth, compute=tuple(nd.compute),
                      delay=tuple(nd.delay), wait_max=nd.wait_max, dropouts_max=nd.dropouts_max,
                      ideal=bool(getattr(nd, "ideal", False)))
    mu_x = qd.state[0] if len(qd.state) == 1 else qd.state
    mu_u = qd.input[0] if len(qd.input) == 1 else qd.input
    return Problem(plant, network, mu_x, mu_u, specs=dict(pf.specs), spec=sd.spec,
                   spec_precision=sd.spec_precision, initial_input=sd.initial_input, x0=sd.x0,
                   name=str(pf.filename))


def load(path) -> Problem:
    """Read a `.ncs` problem file into a `Problem`.

    Parameters
    ----------
    path : str or Path
        The problem file (DESIGN.md Sec. 8).

    Returns
    -------
    Problem

    Raises
    ------
    ProblemFileError
        With file, line, column and a caret, on a malformed file.
    ParameterError
        On an impossible parameter (prefixed by the file name).
    """
    from .spec.parser import load_problem_file

    pf = load_problem_file(path)
    try:
        return from_problem_file(pf)
    except ParameterError as exc:
        raise ParameterError(f"{path}: {exc.owner}", exc.parameter, exc.why) from None
