"""The flow of a vector field affine in the state: RK4 as one affine map per input."""

from __future__ import annotations

import numpy as np

__all__ = ["affine_flow"]


def affine_flow(plant, tau: float, u_pts: np.ndarray):
    """`(M, c)`, `(n_u, n, n)` and `(n_u, n)`, with `plant.flow(tau, x, u_k) = M[k] x + c[k]`.

    Classical RK4 applied to a field that is affine in the state (every `d f_i / d x_j` free of
    the state, by the expressions' symbolic derivatives) is itself an affine map of the state,
    so the images of the origin and the unit vectors give it for every point: one flow of
    `n + 1` points per input instead of one per grid point (the DC-DC converter's 1.28 M
    pairs: the same cell boxes, offsets equal to the integer). None when the field is not
    affine in the state, is a Python callable, integrates adaptively, or the images are not
    finite.
    """
    if plant.exprs is None or getattr(plant, "integrator", ("rk4",))[0] != "rk4":
        return None
    names = set(plant.state_names)
    if any(e.diff(x).names() & names for e in plant.exprs for x in plant.state_names):
        return None
    n, m = plant.n, u_pts.shape[0]
    basis = np.vstack([np.zeros(n), np.eye(n)])
    img = plant.flow(tau, np.tile(basis, (m, 1)), np.repeat(u_pts, n + 1, axis=0)).reshape(m, n + 1, n)
    if not np.all(np.isfinite(img)):
        return None
    c = img[:, 0]
    return np.transpose(img[:, 1:] - c[:, None], (0, 2, 1)), c
