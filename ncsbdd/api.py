"""The front door: `abstract`, `synthesize` and `simulate` choose the model kind here, once.

A problem's plant says which model it takes (`Plant.abstraction`): the concise model of
DESIGN.md Sec. 4 (`model.py`, `synthesis/`, `simulate/closed_loop.py`) or the growth-bound model
of Sec. 4b (`growth/`, `synthesis/growth.py`, `simulate/feedback.py`). Below this module the two
are siblings that know nothing of each other; an option one of them cannot honour is refused
here, by name (`ParameterError`), never dropped.
"""

from __future__ import annotations

from .controller.base import Controller
from .errors import ParameterError
from .plant import ABSTRACTIONS, refuse_periodic
from .spec import resolve_precision, resolve_spec
from .symbolic import SymbolicModel

# Each model's machinery is imported where that model is chosen, so a call pays only for its own
# model (`ncsbdd synth` on a growth-bound plant loads no concise model, closed loop or lazy solver).

__all__ = ["abstract", "synthesize", "simulate"]

GROWTH = "growth_bound"


def _refuse(call: str, model: str, **given) -> None:
    """Raise for the first option in `given` that was set (not None) but does not apply to `model`."""
    for name, value in given.items():
        if value is not None:
            raise ParameterError(call, name, f"does not apply to the {model} model")


def _kind(problem, abstraction: str | None) -> str:
    kind = abstraction or problem.plant.abstraction
    if kind not in ABSTRACTIONS:
        raise ParameterError("abstract", "abstraction", f"expected one of {ABSTRACTIONS}, got {kind!r}")
    return kind


def abstract(problem, backend: str | None = None, order: str | None = None,
             reordering: bool | None = None, quiet: bool = True, workers: int | None = None,
             scheduler: str | None = None, dask_local: int | None = None,
             abstraction: str | None = None) -> SymbolicModel:
    """Build the symbolic model of `problem`: the concise model, or the growth-bound one.

    Parameters
    ----------
    problem : Problem
    backend : {"bdd", "explicit"}, optional
        Default "bdd" for the concise model, "explicit" for the growth-bound one (faster there,
        benchmarks/README.md).
    order : {"interleaved", "blocked"}, optional
        Concise model, BDD backend: the variable order (default "interleaved", `ORDERS`).
    reordering : bool, optional
        Concise model, BDD backend: let CUDD reorder dynamically (default off: DESIGN.md Sec. 10).
    quiet : bool
        No progress bars.
    workers, scheduler, dask_local : optional
        Concise model: where the flow pass runs (this many processes, the Dask cluster at this
        scheduler address, or a local Dask cluster of this many workers; at most one; default
        serial). The model is the same whichever.
    abstraction : {"delta_gas", "growth_bound"}, optional
        Default the plant's.

    Returns
    -------
    SymbolicModel
        A `ConciseModel` (`ExplicitModel` or `BddModel`) or a `GrowthModel`.

    Raises
    ------
    ModelTooLargeError
        Before any work, when the model would not fit in memory.
    ParameterError, ExecutorError
        An option the model does not take, impossible executor options, a missing Dask.
    """
    if _kind(problem, abstraction) == GROWTH:  # DESIGN.md Sec. 4b
        # the growth-bound model's BDDs are built by its game, in its own order
        _refuse("abstract", "growth-bound", order=order, reordering=reordering, workers=workers,
                scheduler=scheduler, dask_local=dask_local)
        from .growth.model import abstract_growth
        return abstract_growth(problem, "explicit" if backend is None else backend, quiet)
    refuse_periodic(problem, "abstract")
    from .model import ORDERS, abstract_concise
    return abstract_concise(problem, "bdd" if backend is None else backend, order or ORDERS[0],
                            bool(reordering), quiet, workers, scheduler, dask_local)


def synthesize(model, spec=None, spec_precision: float | None = None, quiet: bool = True, *,
               lazy: bool = False, x0=None, time_limit: float | None = None,
               order: str | None = None) -> Controller:
    """The maximal controller enforcing `spec` on `model`, whatever the hold counts do.

    Parameters
    ----------
    model : SymbolicModel, or Problem with `lazy=True`
        Its backend ("bdd" or "explicit") solves the game.
    spec : Automaton or str, optional
        The automaton, or the name of one of the problem's specs; default the problem's.
    spec_precision : float, optional
        `theta_s`; default the problem's, else `mu_x`.
    quiet : bool
        No progress bars.
    lazy : bool
        Concise model: decide the game on the fly from `x0` only (`synthesis.lazy`): no model is
        built; the controller holds one winning input per explored winning state.
    x0 : array_like, optional
        With `lazy`: the initial states (default the problem's `x0`).
    time_limit : float, optional
        With `lazy`: give up after this many seconds (verdict "unknown").
    order : str, optional
        Growth-bound model on BDDs: the game's variable order (`ncsbdd.growth.bdd.ORDERS`).

    Returns
    -------
    Controller
        With `info` holding `winning`, `initial_winning`, timings and iterations (with `lazy`:
        `verdict`, `explored_states`, `seconds`, `peak_memory_mb`).

    Raises
    ------
    ParameterError
        An option the model does not take (`lazy` on a growth-bound plant: its on-the-fly
        game is not built; `x0` or `time_limit` without `lazy`), a non-positive precision.
    SpecError
        An unknown spec, or one over coordinates that are not the plant's.
    """
    problem = getattr(model, "problem", model)
    automaton = resolve_spec(problem, spec)
    theta_s = resolve_precision(problem, spec_precision)
    growth = problem.plant.abstraction == GROWTH
    if lazy:
        if growth:
            raise ParameterError("synthesize", "lazy", "the growth-bound model is not decided on the fly; "
                                 "build it (ncsbdd.abstract) and synthesize on it")
        _refuse("synthesize", "on-the-fly", order=order)
        refuse_periodic(problem, "synthesize")
        from .synthesis import synthesize_lazy
        return synthesize_lazy(problem, automaton, theta_s, quiet, x0, time_limit)
    _refuse("synthesize", "whole", x0=x0, time_limit=time_limit)  # both say where to start a search
    if not growth:
        _refuse("synthesize", "concise", order=order)  # its BDD order is the model's (abstract)
    if not isinstance(model, SymbolicModel):
        raise ParameterError("synthesize", "model", "expected a SymbolicModel (ncsbdd.abstract), or a "
                             f"Problem with lazy=True; got {type(model).__name__}")
    if model.abstraction == GROWTH:
        from .synthesis.growth import synthesize_growth
        return synthesize_growth(model, automaton, theta_s, quiet, order)
    from .synthesis import synthesize_concise
    return synthesize_concise(model, automaton, theta_s, quiet)


def simulate(problem, ctrl: Controller, runs: int = 100, seed: int = 0, x0=None,
             mode: str | None = None, quiet: bool = True, *, spec=None, horizon: int | None = None,
             network=None, draws=None, certificate=None, workers: int | None = None, jitter: bool = True,
             trace_points: int = 4, rtol: float = 1e-9, atol: float = 1e-12):
    """Monte Carlo closed-loop runs of one loop over random network realizations.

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
        real `x0` drawn in its cell (`jitter`).
    mode : {"symbolic", "requantize"}, optional
        Concise controllers: track the controller's own symbolic state (default), or re-quantize
        each block's first sample. A growth-bound controller always reads the plant.
    quiet : bool
        No progress bar.
    spec : Automaton, optional
        Concise controllers: the spec to check, default the controller's.
    horizon : int, optional
        Samples per run.
    network : Network, optional
        The network to simulate, default the problem's.
    draws : Draws, optional
        Distributions of the random times (default uniform).
    certificate : Certificate or False, optional
        Concise controllers: the delta-GAS certificate giving `theta` (default computed once
        per problem); False skips it. A growth-bound controller's guarantee needs none.
    workers : int, optional
        Concise controllers: processes (default by the number of runs).
    jitter : bool
        Draw the real `x0` inside the grid cell (else the grid point itself).
    trace_points : int
        Points of the continuous trajectory kept per interval (for plots).
    rtol, atol : float
        `solve_ivp` tolerances.

    Returns
    -------
    SimulationReport or FeedbackReport

    Raises
    ------
    ParameterError
        A controller for another problem, an `x0` that is not winning, an option that does not
        apply to the controller's model.
    """
    if not isinstance(ctrl, Controller):
        raise ParameterError("simulate", "ctrl", f"expected a Controller, got {type(ctrl).__name__}")
    if ctrl.abstraction == GROWTH:  # DESIGN.md Sec. 4b: a state feedback on each sample
        _refuse("simulate", "growth-bound", mode=mode, spec=spec, certificate=certificate, workers=workers)
        from .simulate.feedback import simulate_feedback
        return simulate_feedback(problem, ctrl, runs, seed, x0, quiet, horizon=horizon, network=network,
                                 draws=draws, jitter=jitter, trace_points=trace_points, rtol=rtol, atol=atol)
    from .simulate.driver import simulate_concise
    return simulate_concise(problem, ctrl, runs, seed, x0, mode or "symbolic", quiet, spec=spec, horizon=horizon,
                            network=network, draws=draws, certificate=certificate, workers=workers,
                            jitter=jitter, trace_points=trace_points, rtol=rtol, atol=atol)
