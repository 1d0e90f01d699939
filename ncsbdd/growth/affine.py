"""The flow of a vector field affine in the state: RK4 as one affine map per input."""

from __future__ import annotations

import numpy as np

__all__ = ["affine_flow", "affine_deltas", "read_axes", "read_points"]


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


def read_axes(grid_x, free: np.ndarray) -> tuple[list, tuple]:
    """The points of `abstraction._read_grid` without the `(K, n)` array: per coordinate, its
    values as an array broadcast over the read grid's shape (0.0 on a free coordinate, as
    there), and that shape. The same floats: `(k + k_lo) * mu` of the same integers."""
    read = ~np.asarray(free, dtype=bool)
    shape = tuple(int(s) for s in np.asarray(grid_x.shape)[read]) or (1,)
    axes, at = [], 0
    for d in range(grid_x.dim):
        if not read[d]:
            axes.append(np.float64(0.0))
            continue
        view = [1] * len(shape)
        view[at] = shape[at]
        axes.append(((np.arange(shape[at], dtype=np.int64) + grid_x.k_lo[d]) * grid_x.mu[d]).reshape(view))
        at += 1
    return axes, shape


def affine_deltas(M: np.ndarray, c: np.ndarray, axes: list, shape: tuple, steps: int,
                  out: np.ndarray | None = None) -> np.ndarray:
    """`delta` of `abstraction.GrowthArrays`, `(K, n_u, steps, n)`, for a field affine in the
    state (`affine_flow`'s `(M, c)`) from the read grid's axes (`read_axes`): the centre of
    `B_{j+2}` minus the point, with the products summed in the order of `box_table`'s einsum
    (the same floats), on grid-shaped broadcasts (the first step touches no `(K, n)` array);
    written into `out` when given."""
    n_u, n = c.shape
    K = int(np.prod(shape))
    out = np.empty((K, n_u, steps, n)) if out is None else out
    for u in range(n_u):
        x = axes
        for j in range(steps):
            new = []
            for i in range(n):
                acc = M[u, i, 0] * x[0]
                for jj in range(1, n):
                    acc = acc + M[u, i, jj] * x[jj]
                new.append(acc + c[u, i])
            for i in range(n):
                out[:, u, j, i] = np.broadcast_to(new[i] - axes[i], shape).reshape(-1)
            x = new
    return out


def read_points(grid_x, free: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Rows `idx` of `abstraction._read_grid`'s points, `(len(idx), n)`: the same floats."""
    read = ~np.asarray(free, dtype=bool)
    shape = tuple(int(s) for s in np.asarray(grid_x.shape)[read]) or (1,)
    points = np.zeros((idx.size, grid_x.dim))
    if read.any():
        k = np.stack(np.unravel_index(idx, shape), axis=-1)
        points[:, read] = (k + grid_x.k_lo[read]) * grid_x.mu[read]
    return points
