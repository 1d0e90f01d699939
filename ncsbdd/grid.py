"""Boxes and uniform grids anchored at the origin; the quantizer. Plain numpy, no BDDs."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .errors import ParameterError
from .tolerance import GRID_RTOL

__all__ = ["Box", "Grid"]

#: the largest integer coordinate a grid may have; a point quantized beyond it is outside: 2^62
#: leaves int64 room for the difference of two coordinates (`k - k_lo`) without overflow
K_MAX = 2 ** 62
#: the integer coordinate `Grid.quantize` gives a point that is not finite or beyond `K_MAX`:
#: no grid contains it, so `Grid.flat` and `Grid.locate` say -1 (outside) there
OUTSIDE = np.iinfo(np.int64).min


def _vector(value, dim: int | None, owner: str, name: str) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.ndim != 1:
        raise ParameterError(owner, name, f"expected a number or a 1-D sequence, got shape {arr.shape}")
    if dim is not None and arr.size == 1 and dim > 1:
        arr = np.repeat(arr, dim)
    if dim is not None and arr.size != dim:
        raise ParameterError(owner, name, f"expected {dim} values (one per dimension), got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(owner, name, f"values must be finite, got {arr.tolist()}")
    return arr


class Box:
    """A box `[lo_i, hi_i]` (closed) or `[lo_i, hi_i)` (half-open) per dimension.

    Parameters
    ----------
    lo, hi : sequence of float
        Lower and upper bounds, one per dimension.
    closed : bool or sequence of bool
        Whether each upper bound belongs to the box. Lower bounds always do.
    """

    def __init__(self, lo: Sequence[float], hi: Sequence[float], closed: bool | Sequence[bool] = True):
        self.lo = _vector(lo, None, "Box", "lo")
        self.hi = _vector(hi, self.lo.size, "Box", "hi")
        self.closed = np.broadcast_to(np.asarray(closed, dtype=bool), self.lo.shape).copy()
        bad = np.flatnonzero(self.lo > self.hi)
        if bad.size:
            i = int(bad[0])
            raise ParameterError("Box", f"dimension {i}", f"lo = {self.lo[i]} > hi = {self.hi[i]}")
        for i in range(self.dim):
            if not self.closed[i] and self.lo[i] == self.hi[i]:
                raise ParameterError("Box", f"dimension {i}", f"[{self.lo[i]}, {self.hi[i]}) is empty")

    @property
    def dim(self) -> int:
        return int(self.lo.size)

    def contains(self, x: np.ndarray) -> np.ndarray:
        """Membership of points `x` of shape (M, dim)."""
        x = np.atleast_2d(x)
        upper = np.where(self.closed, x <= self.hi, x < self.hi)
        return np.all((x >= self.lo) & upper, axis=1)

    def __repr__(self) -> str:
        parts = [f"[{l:g}, {h:g}{']' if c else ')'}" for l, h, c in zip(self.lo, self.hi, self.closed)]
        return "Box(" + " x ".join(parts) + ")"


class Grid:
    """The grid `[A]_mu = mu Z^n ∩ A`, points stored as integer vectors `k` (point = `k*mu`).

    Flat indices run row-major over the integer box (the first dimension varies slowest).

    Parameters
    ----------
    box : Box
        The set A.
    mu : float or sequence of float
        Grid spacing, one number or one per dimension.
    """

    def __init__(self, box: Box, mu: float | Sequence[float]):
        self.box = box
        self.mu = _vector(mu, box.dim, "Grid", "mu")
        if np.any(self.mu <= 0):
            raise ParameterError("Grid", "mu", f"must be positive, got {self.mu.tolist()}")
        with np.errstate(over="ignore"):  # a tiny mu: box / mu is inf, refused just below
            lo_q, hi_q = box.lo / self.mu, box.hi / self.mu
        if not np.all((np.abs(lo_q) < K_MAX) & (np.abs(hi_q) < K_MAX)):
            raise ParameterError("Grid", "mu", f"{self.mu.tolist()} is too fine for {box!r}: integer "
                                 f"coordinates beyond 2^62 do not fit 64 bits")
        tol_lo = GRID_RTOL * np.maximum(1.0, np.abs(lo_q))
        tol_hi = GRID_RTOL * np.maximum(1.0, np.abs(hi_q))
        self.k_lo = np.ceil(lo_q - tol_lo).astype(np.int64)
        self.k_hi = np.where(box.closed, np.floor(hi_q + tol_hi), np.ceil(hi_q - tol_hi) - 1).astype(np.int64)
        self.shape = tuple(int(s) for s in self.k_hi - self.k_lo + 1)
        empty = [i for i, s in enumerate(self.shape) if s <= 0]
        if empty:
            i = empty[0]
            raise ParameterError("Grid", f"dimension {i}",
                                 f"no multiple of mu = {self.mu[i]:g} lies in {box!r}: the grid is empty")

    @property
    def dim(self) -> int:
        return len(self.shape)

    @property
    def size(self) -> int:
        """Number of grid points, an exact Python integer."""
        return math.prod(self.shape)

    @property
    def bits(self) -> int:
        """Bits to send one grid point: `ceil(log2 |grid|)`."""
        return max(0, (self.size - 1).bit_length())

    @property
    def bits_per_dim(self) -> tuple[int, ...]:
        return tuple(max(1, (s - 1).bit_length()) for s in self.shape)

    def points(self, k: np.ndarray) -> np.ndarray:
        """Points `k*mu` of integer vectors `k` of shape (M, dim)."""
        return np.asarray(k, dtype=float) * self.mu

    def quantize(self, x: np.ndarray) -> np.ndarray:
        """Integer vectors of `[x]_mu = mu floor(x/mu + 1/2)` (not checked against the box).

        Parameters
        ----------
        x : ndarray (M, dim)
            Points; they may be nan or infinite (a flow that left its domain).

        Returns
        -------
        ndarray of int64 (M, dim)
            `floor(x/mu + 1/2)`; `OUTSIDE` in every coordinate that is not finite or lies
            beyond `K_MAX`, silently, so that `flat` maps its point to -1.
        """
        with np.errstate(invalid="ignore", over="ignore"):
            q = np.floor(np.asarray(x, dtype=float) / self.mu + 0.5)
            representable = np.abs(q) <= K_MAX  # False for nan and inf
        return np.where(representable, q, OUTSIDE).astype(np.int64)

    def contains_k(self, k: np.ndarray) -> np.ndarray:
        k = np.atleast_2d(k)
        return np.all((k >= self.k_lo) & (k <= self.k_hi), axis=1)

    def flat(self, k: np.ndarray) -> np.ndarray:
        """Flat index of integer vectors (M, dim); -1 where `k` is outside the grid."""
        k = np.atleast_2d(np.asarray(k, dtype=np.int64))
        inside = self.contains_k(k)
        k = np.where(inside[:, None], k, self.k_lo)  # no integer overflow on far-away k
        idx = np.zeros(k.shape[0], dtype=np.int64)
        for d in range(self.dim):  # loop over dimensions, not points
            idx = idx * self.shape[d] + (k[:, d] - self.k_lo[d])
        return np.where(inside, idx, -1)

    def unflat(self, idx: np.ndarray) -> np.ndarray:
        """Integer vectors (M, dim) of flat indices."""
        idx = np.asarray(idx, dtype=np.int64)
        return np.stack(np.unravel_index(idx, self.shape), axis=-1) + self.k_lo

    def locate(self, x: np.ndarray) -> np.ndarray:
        """Flat index of `[x]_mu`, or -1 where the quantized point is outside the grid.

        Parameters
        ----------
        x : ndarray (M, dim) or (dim,)
            Points; a point with a nan or infinite coordinate is outside (-1), silently.

        Returns
        -------
        ndarray of int64 (M,)
        """
        return self.flat(self.quantize(np.atleast_2d(x)))

    def all_k(self) -> np.ndarray:
        """Every integer vector of the grid, in flat order, shape (size, dim)."""
        return self.unflat(np.arange(self.size))

    def __repr__(self) -> str:
        return f"Grid(shape={self.shape}, mu={self.mu.tolist()})"
