"""What a saved model or controller must agree on with the problem it is loaded for.

A fingerprint holds the grids (bounds, closedness, `mu`), `tau`, the hold-count range, the RK4
substeps, the semantics version and the flow at fixed probe points; a saved file whose
fingerprint differs from the problem's in any field is refused, naming the field.
"""

from __future__ import annotations

import numpy as np

from .tolerance import RECORD_ATOL, RECORD_RTOL
from .errors import NcsbddError

__all__ = ["SEMANTICS_VERSION", "FingerprintError", "fingerprint", "check_fingerprint"]

#: 2: DESIGN.md Sec. 4's successor for a hold count of 1 is `[phi(x_N, u)]` (was `[phi(x_N, b)]`)
SEMANTICS_VERSION = 2
#: fractions of each box side where the flow is probed (fixed, so every save probes the same)
PROBES = (0.137, 0.5, 0.861)


class FingerprintError(NcsbddError):
    """A saved model or controller does not belong to the problem at hand."""


def _grid(grid) -> dict:
    box = grid.box
    return {"lo": box.lo.tolist(), "hi": box.hi.tolist(), "closed": box.closed.tolist(),
            "mu": grid.mu.tolist()}


def fingerprint(problem) -> dict:
    """The fields of `problem` a saved model or controller depends on (JSON-ready)."""
    plant, gx, gu = problem.plant, problem.grid_x, problem.grid_u
    frac = np.array(PROBES)

    def probe(box) -> np.ndarray:  # probe points inside the box, one per fraction
        lo, hi = box.lo, box.hi
        return lo[None, :] + frac[:, None] * (hi - lo)[None, :]

    with np.errstate(all="ignore"):
        flow = plant.flow(problem.tau, probe(plant.states), probe(plant.inputs))
    out = {"semantics": SEMANTICS_VERSION, "grid_x": _grid(gx), "grid_u": _grid(gu),
           "tau": float(problem.tau), "n_min": int(problem.n_min), "n_max": int(problem.n_max),
           "substeps": int(plant.substeps), "flow_at_probes": [[None if not np.isfinite(v) else float(v) for v in row] for row in flow]}
    # the growth-bound model's uncertainty (DESIGN.md Sec. 4c), recorded only where it is not the
    # default, so that the records of plants without it stay as they were
    for key in ("disturbance", "measurement_error"):
        value = getattr(plant, key, None)
        if value is not None and np.any(value):
            out[key] = [float(v) for v in value]
    if getattr(plant, "flow_error", None) is not None:
        out["flow_error"] = [float(v) for v in plant.flow_error]
    if getattr(plant, "periodic", None):  # the wrap or SCOTS's fold of each periodic coordinate
        out["periodic"] = {n: [float(p), None if f is None else [float(v) for v in f]]
                           for n, (p, f) in plant.periodic.items()}
    if tuple(getattr(plant, "integrator", ("rk4",))) != ("rk4",):
        out["integrator"] = [plant.integrator[0], *(float(t) for t in plant.integrator[1:])]
    return out


def _differs(saved, current) -> bool:
    if isinstance(saved, dict) or isinstance(current, dict):
        return not (isinstance(saved, dict) and isinstance(current, dict) and saved.keys() == current.keys()
                    and not any(_differs(saved[k], current[k]) for k in saved))
    if isinstance(saved, (list, tuple)) or isinstance(current, (list, tuple)):
        return not (isinstance(saved, (list, tuple)) and isinstance(current, (list, tuple))
                    and len(saved) == len(current) and not any(map(_differs, saved, current)))
    if isinstance(saved, float) or isinstance(current, float):
        if not (_number(saved) and _number(current)):  # None (a flow that is not finite), text, ...
            return saved is not current
        return not np.isclose(saved, current, rtol=RECORD_RTOL, atol=RECORD_ATOL)
    return type(saved) is not type(current) or saved != current


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _leaves(d: dict, prefix: str = ""):
    for key, value in d.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            yield from _leaves(value, name + ".")
        else:
            yield name, value


def check_fingerprint(saved: dict | None, problem, what: str, path) -> None:
    """Refuse a saved file whose fingerprint is missing or differs from `problem`'s.

    Raises
    ------
    FingerprintError
        Naming the first field that differs, with its saved and its current value.
    """
    if not saved or not isinstance(saved, dict):
        raise FingerprintError(f"{path}: this {what} was saved by an older ncsbdd without a record of its "
                               f"problem; re-run to make it again")
    current = dict(_leaves(fingerprint(problem)))
    old = dict(_leaves(saved))
    if old.get("semantics") != current["semantics"]:
        raise FingerprintError(f"{path}: this {what} follows semantics version {old.get('semantics')}, this "
                               f"ncsbdd version {current['semantics']} (DESIGN.md Sec. 4); re-run to make it again")
    for name in list(current) + [n for n in old if n not in current]:  # a field only one side records
        if name not in old or name not in current or _differs(old[name], current[name]):
            raise FingerprintError(f"{path}: this {what} was saved for another problem: {name} is "
                                   f"{old.get(name)!r} there and {current.get(name)!r} here")
