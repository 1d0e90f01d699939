"""Which specification a call means, and over which plant coordinates it reads.

Every model and the closed loop take a spec as an `Automaton`, a name of the problem's specs, or
nothing (the problem's own); `resolve_spec` turns that into the automaton once, and `spec_columns`
checks that its coordinates are states of the plant.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError, SpecError

__all__ = ["resolve_spec", "spec_columns", "resolve_precision"]


def resolve_spec(problem, spec=None):
    """The automaton meant by `spec` on `problem`.

    Parameters
    ----------
    problem : Problem
    spec : Automaton or str, optional
        The automaton, the name of one of `problem.specs`, or None: the problem's `spec`, else its
        only spec.

    Raises
    ------
    SpecError
        No spec given and none to default to, or an unknown name.
    """
    if spec is None:
        spec = problem.spec
        if spec is None:
            if len(problem.specs) == 1:
                spec = next(iter(problem.specs))
            else:
                raise SpecError("no specification given, and the problem does not name one "
                                f"(known: {', '.join(problem.specs) or 'none'})")
    if isinstance(spec, str):
        if spec not in problem.specs:
            raise SpecError(f"no specification named {spec!r}; known: {', '.join(problem.specs) or 'none'}")
        spec = problem.specs[spec]
    spec.validate()  # warns, naming them, of unreachable and blocking states
    return spec


def spec_columns(automaton, state_names) -> np.ndarray:
    """The plant state columns the automaton's labels read (`automaton.coords`, in order).

    Raises
    ------
    SpecError
        A coordinate that is not a state of the plant.
    """
    names = list(state_names)
    unknown = [c for c in automaton.coords if c not in names]
    if unknown:
        raise SpecError(f"spec {automaton.name!r} is over {', '.join(unknown)}, "
                        f"not a state of the plant ({', '.join(names)})")
    return np.array([names.index(c) for c in automaton.coords], dtype=np.int64)


def resolve_precision(problem, value: float | None) -> float:
    """`theta_s`: `value`, else the problem's (`Problem.theta_s`).

    Raises
    ------
    ParameterError
        Unless it is positive.
    """
    theta_s = problem.theta_s if value is None else float(value)
    if not theta_s > 0:
        raise ParameterError("synthesize", "spec_precision", f"must be positive, got {theta_s}")
    return theta_s
