"""Closed-loop NCS simulation with random network realizations (the paper's OMNeT++ check).

`simulate_concise` runs one loop of paper Sec. 3 many times over random networks (`ncsbdd.simulate`
chooses it or `simulate_feedback` by the controller's model), `simulate_shared`
several loops on one medium and one controller CPU (Sec. 7); both return reports whose
`summary()` is JSON-ready. The parts, each with its semantics in its docstring:

- `network`: the simulated network, plain numpy (draws `Draws`, `hops`, dropouts, one loop's
  timelines, the shared medium's discrete-event timelines);
- `closed_loop`: the controller against a timeline and the plant in lockstep; block timing,
  the two controller modes, how a run ends, what is scored;
- `report`: `RunResult`, `SimulationReport`, `SharedReport`; the guarantee and violations;
- `driver`: `simulate_concise`, `simulate_shared`, seeds, chunks and the process pool;
- `feedback`: the closed loop of a growth-bound controller (DESIGN.md Sec. 4b), a state
  feedback on each iteration's sample; `FeedbackReport`.

Each name loads its module on first use (`ncsbdd.exports`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..exports import lazy_exports

_EXPORTS = {
    "DEFAULT_HORIZON": "closed_loop",
    **dict.fromkeys(("PARALLEL_MIN_RUNS", "simulate_concise", "simulate_shared"), "driver"),
    **dict.fromkeys(("FeedbackReport", "FeedbackRun", "simulate_feedback"), "feedback"),
    **dict.fromkeys(("DISTRIBUTIONS", "Draws", "hops"), "network"),
    **dict.fromkeys(("ENDS", "TOLERANCE", "Report", "RunResult", "SharedReport", "SimulationReport",
                     "SimulationWarning"), "report"),
}

__all__ = list(_EXPORTS)

if TYPE_CHECKING:
    from .closed_loop import DEFAULT_HORIZON
    from .driver import PARALLEL_MIN_RUNS, simulate_concise, simulate_shared
    from .feedback import FeedbackReport, FeedbackRun, simulate_feedback
    from .network import DISTRIBUTIONS, Draws, hops
    from .report import ENDS, TOLERANCE, Report, RunResult, SharedReport, SimulationReport, SimulationWarning

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
