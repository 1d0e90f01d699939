"""Growth bounds (DESIGN.md Sec. 4b): `L(u)`, `beta(r, u)`, and the flow's own error (an estimate).

A growth bound is `beta(r, u)` with `|phi(x, u) - phi(y, u)| <= beta(|x - y|, u)` componentwise
for `x, y` in X: the solution at `tau` of `r' = L(u) r`, `L(u)` a Metzler matrix bounding the
state Jacobian over X (`L_ii >= sup df_i/dx_i`, `L_ij >= sup |df_i/dx_j|`). `L(u)` comes from

- the plant's `growth` matrix of expressions over the inputs and params (a problem file's
  `growth { ... }` block),
- a Python callable `growth(u) -> (M, n, n)` on input points `u` of shape (M, m), or
- the interval Jacobian of the plant's expressions over X (`ncsbdd.stability.interval`).

`radii` integrates `r' = L(u) r + w` (`w` the plant's disturbance bound, DESIGN.md Sec. 4c)
with RK4 and the plant's substeps (SCOTS does the same), and `flow_error` estimates the error
of the plant's flow by step doubling (or takes the plant's given bound); the abstraction adds
it to every radius. The estimate is not a derived bound: it is sampled, and scaled by
`FLOW_ERROR_SAFETY`; `tests/test_flow_error.py` checks it against RK4's measured error.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..stability.interval import Jacobian

__all__ = ["growth_matrix", "radii", "flow_error", "FLOW_ERROR_SAFETY"]

#: the step-doubling difference `|phi_K - phi_2K|` is about 15/16 of RK4's own error at K steps
#: (a 4th-order method), which it estimates from below; 4 covers that, the sample's gaps and
#: the stiffer corners of X: measured against a DOP853 reference at points off the sample, the
#: true error is at most 0.27 of the estimate on SCOTS's vehicle and DC-DC (1.07 at a factor 1)
FLOW_ERROR_SAFETY = 4.0


def growth_matrix(plant, u: np.ndarray) -> np.ndarray:
    """`L(u)` at input points `u` (M, m), as (M, n, n): the plant's growth bound over X.

    Raises
    ------
    ParameterError
        When the plant has no growth bound and no expressions to enclose its Jacobian, or
        the bound is not finite or not Metzler.
    """
    u = np.atleast_2d(np.asarray(u, dtype=float))
    n, k = plant.n, u.shape[0]
    growth = getattr(plant, "growth", None)
    if callable(growth):
        out = np.broadcast_to(np.asarray(growth(u), dtype=float), (k, n, n)).copy()
    elif growth is not None:
        env = dict(plant.params)
        env.update({name: u[:, j] for j, name in enumerate(plant.input_names)})
        out = np.empty((k, n, n))
        with np.errstate(all="ignore"):
            for i, row in enumerate(growth):
                for j, e in enumerate(row):
                    out[:, i, j] = np.broadcast_to(e.evaluate(env), (k,))
    else:
        out = _interval_growth(plant, u)
    if not np.all(np.isfinite(out)):
        raise ParameterError("Plant", "growth", "L(u) is not finite at some input: give a growth "
                             "block, or shrink X so that the Jacobian is bounded")
    off = out - np.einsum("kii->ki", out)[:, :, None] * np.eye(n)[None]
    if np.any(off < 0):
        raise ParameterError("Plant", "growth", "L(u) must be Metzler: its off-diagonal entries bound "
                             "|df_i/dx_j| and cannot be negative")
    return out


def _interval_growth(plant, u: np.ndarray) -> np.ndarray:
    """`L(u)` from the interval Jacobian of the plant's expressions over X x {u}."""

    jac = Jacobian(plant)
    if not jac.symbolic:
        raise ParameterError("Plant", "growth", f"no growth bound given and none can be computed "
                             f"({jac.why_not}): give growth=L(u)")
    k = u.shape[0]
    lo = np.concatenate([np.broadcast_to(plant.states.lo, (k, plant.n)), u], axis=1)
    hi = np.concatenate([np.broadcast_to(plant.states.hi, (k, plant.n)), u], axis=1)
    jlo, jhi = jac.enclose(lo, hi)
    out = np.maximum(np.abs(jlo), np.abs(jhi))
    diag = np.arange(plant.n)
    out[:, diag, diag] = jhi[:, diag, diag]
    return out


def radii(L: np.ndarray, r0: np.ndarray, tau: float, substeps: int,
          w: np.ndarray | None = None) -> np.ndarray:
    """`r(tau)` of `r' = L r + w`, `r(0) = r0`, by RK4 with `substeps` steps, per input.

    Parameters
    ----------
    L : ndarray (M, n, n)
    r0 : ndarray (M, n) or (n,)
    w : ndarray (n,), optional
        The disturbance bound (DESIGN.md Sec. 4c; SCOTS's `radius_post` adds it so); default 0.

    Returns
    -------
    ndarray (M, n)
    """
    r = np.broadcast_to(np.asarray(r0, dtype=float), L.shape[:2]).copy()
    h = tau / substeps
    w = np.zeros(L.shape[1]) if w is None else np.asarray(w, dtype=float)
    step = lambda v: np.einsum("kij,kj->ki", L, v) + w
    for _ in range(substeps):
        k1 = step(r)
        k2 = step(r + 0.5 * h * k1)
        k3 = step(r + 0.5 * h * k2)
        k4 = step(r + h * k3)
        r = r + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    return r


def flow_error(plant, tau: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Per-component estimate of the RK4 flow's error at points `x` (M, n) under inputs `u` (M, m).

    Step doubling: `FLOW_ERROR_SAFETY * |phi_K - phi_2K|` (K the plant's substeps; for the
    adaptive integrator, tolerances 32 times tighter); a flow that is not finite gives 0 here
    (such pairs leave X and are dropped anyway). A plant with a given `flow_error` bound
    (`Plant.flow_error`; zeros: SCOTS's semantics) gets that bound, nothing is integrated.
    """
    if getattr(plant, "flow_error", None) is not None:
        return np.broadcast_to(plant.flow_error, np.shape(x)).copy()
    coarse = plant.flow(tau, x, u)
    fine = plant.flow(tau, x, u, substeps=2 * plant.substeps)
    err = FLOW_ERROR_SAFETY * np.abs(coarse - fine)
    return np.where(np.isfinite(err), err, 0.0)
