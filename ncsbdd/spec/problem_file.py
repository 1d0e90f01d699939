"""What a problem file (`.ncs`, DESIGN.md section 8) says, as plain frozen dataclasses.

`parser.parse_problem` fills them in, with every value checked (every number is finite) and
constant-folded; the library builds its `Plant`, `Network` and grids from them.

Each block's ``KEYS`` lists the keys of its ``key = value`` lines: the parser refuses any
other key, naming these.  A new key is an entry there, its field, and its check in `parser`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar, Optional

from ..expr import Expr
from .automaton import Automaton

__all__ = ["PlantDef", "NetworkDef", "QuantizeDef", "SynthesizeDef", "ProblemFile"]


@dataclass(frozen=True)
class PlantDef:
    """The `plant NAME { ... }` block.

    Attributes
    ----------
    name : str
        The plant's name.
    state_names, input_names : tuple of str
        In declaration order.
    state_lo, state_hi, input_lo, input_hi : tuple of float
        Bounds of X and U per dimension.
    state_closed, input_closed : tuple of bool
        True where the upper bound is closed (``]``), False where half-open (``)``).
    ders : tuple of Expr
        The right-hand side of ``der NAME = ...``, in state order. They read only the
        state and input names: params and constants are folded in as numbers.
    substeps : int or None
        RK4 steps per sampling period, None when not given (the library's default applies).
    params : dict of str to float
        Every param the plant sees (the file's and its own), folded to numbers.
    abstraction : str or None
        ``abstraction = growth_bound`` (DESIGN.md Sec. 4b) or ``delta_gas``; None: not given.
    growth : tuple of tuple of Expr, or None
        The ``growth { ... }`` block: `L(u)`, one row per state, over the inputs (params and
        `let` names substituted).
    disturbance : tuple of float or None
        ``disturbance = (w_1, ..., w_n)``: the growth bound solves `r' = L(u) r + w`
        (DESIGN.md Sec. 4c); one number is broadcast; every entry >= 0.
    measurement_error : tuple of float or None
        ``measurement_error = (z_1, ..., z_n)``: the sensed state is within `z` of the true
        one (a cell's box is widened by `z`); one number is broadcast; every entry >= 0.
    integrator : tuple or None
        ``integrator = rk4`` -> ``("rk4",)``, ``integrator = dopri5(rtol, atol)`` ->
        ``("dopri5", rtol, atol)``; None: not given (RK4).
    flow_error : tuple of float or None
        ``flow_error = (e_1, ..., e_n)`` (or one number): the bound on the flow's own error
        added to every radius, instead of the step-doubling estimate; ``flow_error = 0`` is
        SCOTS's semantics (the integrator trusted). None: estimated.
    periodic : tuple or None
        The ``periodic NAME = P [fold [a, b]]`` lines as ``(name, P, (a, b) or None)``
        (DESIGN.md Sec. 4c); None: none.
    """

    name: str
    state_names: tuple[str, ...]
    state_lo: tuple[float, ...]
    state_hi: tuple[float, ...]
    state_closed: tuple[bool, ...]
    input_names: tuple[str, ...]
    input_lo: tuple[float, ...]
    input_hi: tuple[float, ...]
    input_closed: tuple[bool, ...]
    ders: tuple[Expr, ...]
    substeps: Optional[int] = None
    params: dict[str, float] = field(default_factory=dict)
    abstraction: Optional[str] = None
    growth: Optional[tuple[tuple[Expr, ...], ...]] = None
    disturbance: Optional[tuple[float, ...]] = None
    measurement_error: Optional[tuple[float, ...]] = None
    integrator: Optional[tuple] = None
    flow_error: Optional[tuple[float, ...]] = None
    periodic: Optional[tuple] = None

    #: the keys of the plant's ``key = value`` lines (its other lines are statements)
    KEYS: ClassVar[tuple[str, ...]] = ("substeps", "abstraction", "disturbance", "measurement_error",
                                       "integrator", "flow_error")


@dataclass(frozen=True)
class NetworkDef:
    """The `network { ... }` block (DESIGN.md section 2); times in seconds.

    Attributes
    ----------
    sampling : float
        tau.
    bandwidth : float
        B_max in bit/s.
    compute : (float, float)
        Controller computation time [ctrl_min, ctrl_max].
    delay : (float, float)
        Network delay per branch [delay_min, delay_max].
    wait_max : float
        Longest waiting time (default 0).
    dropouts_max : int
        Most consecutive dropouts d (default 0).
    ideal : bool
        ``network { ideal ... }``: no delays, the input applied at the sample (DESIGN.md
        Sec. 4b); only `sampling` is given then.
    """

    sampling: float
    bandwidth: float = math.inf
    compute: tuple[float, float] = (0.0, 0.0)
    delay: tuple[float, float] = (0.0, 0.0)
    wait_max: float = 0.0
    dropouts_max: int = 0
    ideal: bool = False

    KEYS: ClassVar[tuple[str, ...]] = ("sampling", "bandwidth", "compute", "delay", "wait_max", "dropouts_max")


@dataclass(frozen=True)
class QuantizeDef:
    """The `quantize { ... }` block: mu_x and mu_u.

    Attributes
    ----------
    state, input : tuple of float
        One number (a 1-tuple, to be broadcast) or one per state / input; all positive.
    """

    state: tuple[float, ...]
    input: tuple[float, ...]

    KEYS: ClassVar[tuple[str, ...]] = ("state", "input")


@dataclass(frozen=True)
class SynthesizeDef:
    """The `synthesize { ... }` block; every entry is optional.

    Attributes
    ----------
    spec : str or None
        Name of the spec to enforce, one of `ProblemFile.specs`.
    spec_precision : float or None
        theta_s (None: the library's default, mu_x).
    initial_input : tuple of float or None
        a0, one number (broadcast) or one per input (None: the input grid point nearest 0).
    x0 : tuple of float or None
        The initial state on-the-fly synthesis starts from (`synth --lazy` without `--x0`).
    """

    spec: Optional[str] = None
    spec_precision: Optional[float] = None
    initial_input: Optional[tuple[float, ...]] = None
    x0: Optional[tuple[float, ...]] = None

    KEYS: ClassVar[tuple[str, ...]] = ("spec", "spec_precision", "initial_input", "x0")


@dataclass(frozen=True)
class ProblemFile:
    """A whole problem file.

    Attributes
    ----------
    filename : str
        Where the text came from (as given to the parser).
    source : str
        The text itself.
    plant : PlantDef
    network : NetworkDef
    quantize : QuantizeDef
    specs : dict of str to Automaton
        Every `trajectory`, `automaton`, `safe` and `reach` block, in file order.
    synthesize : SynthesizeDef
        Empty when the file has no `synthesize` block.
    """

    filename: str
    source: str
    plant: PlantDef
    network: NetworkDef
    quantize: QuantizeDef
    specs: dict[str, Automaton]
    synthesize: SynthesizeDef = field(default_factory=SynthesizeDef)
