"""The decrease rate of ``V``: sampled (an upper bound) and sound (a lower bound).

Decrease condition (Def. 5.6 (ii))
----------------------------------
For ``e = x - y`` and the same input ``u`` in both copies,
``dV = 2 e^T M (f(x, u) - f(y, u)) = e^T (Jbar^T M + M Jbar) e`` with the mean-value Jacobian
``Jbar = int_0^1 J(y + s e, u) ds``. The box is convex, so ``Jbar`` lies in the closed convex hull
of ``{J(z, u) : z in X}``. The condition ``J^T M + M J <= -lambda M`` (Loewner order) is convex
in ``J``, so it holds for ``Jbar`` as soon as it holds for every ``J(z, u)``, ``z in X``,
``u in U``. Hence the best rate is

    lambda = min_{z in X, u in U} -lambda_max(P J P^-1 + (P J P^-1)^T),   M = P^T P,

the generalized eigenvalue ``-lambda_max(J^T M + M J, M)``. Two numbers are computed:

- ``lambda_sampled``: the minimum over random and grid points of ``X x U`` (Jacobian exact, from
  the plant's expressions, or by central differences for a Python callable). The minimum over
  a finite sample is an *upper* bound on the true ``lambda``.
- ``lambda_sound``: a *lower* bound by branch and bound over sub-boxes of ``X x U``. Interval
  arithmetic over the expression tree (``interval_eval``) encloses each Jacobian entry on each
  sub-box; the largest eigenvalue over the interval matrix is bounded exactly at the vertices
  of the Jacobian's interval box (the condition is convex in ``J``), or, when there are too
  many vertices, by Rohn's vertex formula on the symmetric interval matrix and Weyl's bound
  ``lambda_max(center) + ||radius||_2``. The sub-box with the worst bound is split (along the
  widest coordinate the Jacobian depends on) until the gap between ``lambda_sound`` and
  ``lambda_sampled`` is below ``tol`` (relative) or the box budget is spent.

Soundness is up to floating point: the Jacobian enclosures are rounded outward (`interval`)
and every eigenvalue bound carries a margin
``100 n eps (cond(P)^2 (1 + ||S||_F) + cond(P) ||J||_F)`` for the rounding of ``S`` and of its
eigenvalues. Half-open boxes are treated as their closure. As in the paper, the decrease is
required on ``X`` only: the argument assumes that the flows between samples stay in ``X``.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .interval import Jacobian

__all__ = ["RateBound", "decrease_rate", "fail_fraction"]

#: Jacobian entries that vary over a box are enclosed at their vertices up to this many
MAX_VERTEX_ENTRIES = 6
#: Rohn's vertex formula (2^(n-1) eigenvalue problems) is used up to this state dimension
MAX_ROHN_DIM = 8
_EPS = np.finfo(float).eps


# --------------------------------------------------------------------------------------------
# the metric and eigenvalue bounds
# --------------------------------------------------------------------------------------------

class _Metric:
    """``M = P^T P``; maps a Jacobian to ``S = P J P^-1 + (P J P^-1)^T``."""

    def __init__(self, M: np.ndarray):
        self.M = M
        self.P = np.linalg.cholesky(M).T
        self.Pinv = np.linalg.inv(self.P)
        self.n = M.shape[0]
        self.cond = float(np.linalg.cond(self.P))
        # S_ab = sum_ij C_abij J_ij with C_abij = P_ai Pinv_jb + P_bi Pinv_ja
        c = np.einsum("ai,jb->abij", self.P, self.Pinv)
        self.absC = np.abs(c + c.transpose(1, 0, 2, 3))

    def sym(self, J: np.ndarray) -> np.ndarray:
        Jh = self.P @ J @ self.Pinv
        return Jh + np.swapaxes(Jh, -1, -2)

    def margin(self, S: np.ndarray, J: np.ndarray) -> np.ndarray:
        """Bound on the rounding error of ``lambda_max(sym(J))`` as computed (``S = sym(J)``).

        Forming ``P J P^-1`` errs by about ``n eps cond(P) ||J||``; Cholesky's error in ``P``
        and the eigenvalue solver's add about ``n eps cond(P)^2 ||S||``; a factor 100 on top.
        """
        fro = lambda A: np.sqrt((A * A).sum(axis=(-1, -2)))
        return 100.0 * self.n * _EPS * (self.cond ** 2 * (1.0 + fro(S)) + self.cond * fro(J))

    def radius(self, jr: np.ndarray) -> np.ndarray:
        return np.einsum("abij,kij->kab", self.absC, jr)


def _lmax(S: np.ndarray) -> np.ndarray:
    """Largest eigenvalues of symmetric matrices (..., n, n)."""
    if S.shape[-1] == 1:
        return S[..., 0, 0].copy()
    if S.shape[-1] == 2:
        a, b, c = S[..., 0, 0], S[..., 0, 1], S[..., 1, 1]
        return 0.5 * (a + c) + np.hypot(0.5 * (a - c), b)
    return np.linalg.eigvalsh(S)[..., -1]


def _box_upper(metric: _Metric, jlo: np.ndarray, jhi: np.ndarray, varying: np.ndarray) -> np.ndarray:
    """Upper bounds (K,) of ``lambda_max(S(J))`` over the interval matrices ``[jlo, jhi]``."""
    k, n = jlo.shape[0], metric.n
    out = np.full(k, np.inf)
    finite = np.all(np.isfinite(jlo) & np.isfinite(jhi), axis=(1, 2))
    if not np.any(finite):
        return out
    jlo, jhi = jlo[finite], jhi[finite]
    jc, jr = 0.5 * (jlo + jhi), 0.5 * (jhi - jlo)
    idx = np.argwhere(varying)
    if len(idx) <= MAX_VERTEX_ENTRIES:
        # exact over the interval box of J: the max of a convex function is at a vertex;
        # constant entries carry only rounding width, which enters as a perturbation
        fixed_r = np.where(varying, 0.0, jr)
        extra = np.sqrt((metric.radius(fixed_r) ** 2).sum(axis=(1, 2)))
        best = np.full(len(jc), -np.inf)
        for signs in itertools.product((-1.0, 1.0), repeat=len(idx)):
            J = jc.copy()
            for (i, j), s in zip(idx, signs):
                J[:, i, j] = jlo[:, i, j] if s < 0 else jhi[:, i, j]
            S = metric.sym(J)
            best = np.maximum(best, _lmax(S) + metric.margin(S, J))
        bound = best + extra
    else:
        Sc, Sr = metric.sym(jc), metric.radius(jr)
        bound = _lmax(Sc) + _lmax(Sr)  # Weyl; the radius matrix is nonnegative
        if n <= MAX_ROHN_DIM:
            rohn = np.full(len(jc), -np.inf)
            for tail in itertools.product((-1.0, 1.0), repeat=n - 1):
                z = np.array((1.0,) + tail)
                rohn = np.maximum(rohn, _lmax(Sc + Sr * np.outer(z, z)))
            bound = np.minimum(bound, rohn)
        bound = bound + metric.margin(Sc, jc) + metric.margin(Sr, jr)
    out[finite] = bound
    return out


# --------------------------------------------------------------------------------------------
# sampled and sound decrease rates
# --------------------------------------------------------------------------------------------

@dataclass
class RateBound:
    """Result of `decrease_rate`: bounds on the best ``lambda`` for one metric.

    Attributes
    ----------
    lambda_sound : float or None
        A lower bound on ``lambda`` (None without expressions).
    lambda_sampled : float
        The least rate seen at a sampled point: an upper bound on ``lambda``.
    point : ndarray
        The sampled point of ``X x U`` with the least rate (states, then inputs).
    direction : ndarray
        There, the direction ``e = x - y`` (infinity norm 1) in which ``V`` decreases slowest
        (or grows fastest).
    box : tuple of ndarray or None
        ``(lo, hi)`` of the sub-box holding the worst sound bound.
    boxes : int
        Number of sub-boxes of the final cover.
    converged : bool
        Whether the gap closed within the tolerance (else the box budget was spent).
    """

    lambda_sound: float | None
    lambda_sampled: float
    point: np.ndarray
    direction: np.ndarray
    box: tuple[np.ndarray, np.ndarray] | None
    boxes: int
    converged: bool
    cover: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False)


def _sample_points(jac: Jacobian, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` random points of ``X x U`` and a grid of at most about as many (bounds
    included) over the coordinates the Jacobian reads."""
    d = jac.lo.size
    rand = jac.lo + (jac.hi - jac.lo) * rng.random((count, d))
    spread = jac.relevant & (jac.hi > jac.lo)
    per = int(count ** (1.0 / max(int(spread.sum()), 1)) + 1e-9)
    if per < 2:
        return rand
    axes = [np.linspace(jac.lo[i], jac.hi[i], per) if spread[i] else np.array([0.5 * (jac.lo[i] + jac.hi[i])])
            for i in range(d)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, d)
    return np.concatenate([rand, grid])


def _worst_direction(metric: _Metric, S: np.ndarray) -> np.ndarray:
    _, vecs = np.linalg.eigh(S)
    e = metric.Pinv @ vecs[:, -1]
    return e / np.max(np.abs(e))


def decrease_rate(plant, metric: np.ndarray | None = None, tol: float = 1e-3,
                  max_boxes: int = 20000, samples: int = 4096, seed: int = 0) -> RateBound:
    """Sampled and sound bounds on the best ``lambda`` with ``dV <= -lambda V`` on the box.

    Parameters
    ----------
    plant : Plant
    metric : ndarray (n, n), optional
        ``M`` of ``V = (x - y)^T M (x - y)``; default ``I/2``. Not validated here (see
        `certify`).
    tol : float
        Relative gap between the sound and the sampled rate at which splitting stops.
    max_boxes : int
        Budget of sub-boxes for the branch and bound.
    samples : int
        Random points of ``X x U`` (a grid of about as many is added).
    seed : int

    Returns
    -------
    RateBound
    """
    jac = Jacobian(plant)
    M = np.eye(plant.n) / 2 if metric is None else np.asarray(metric, dtype=float)
    met = _Metric(M)
    rng = np.random.default_rng(seed)
    pts = _sample_points(jac, samples, rng)
    S = met.sym(jac.exact(pts))
    rates = np.where(np.isfinite(S).all(axis=(1, 2)), -_lmax(np.nan_to_num(S)), -np.inf)
    best = int(np.argmin(rates))
    point, u_samp, s_best = pts[best], float(rates[best]), S[best]
    scale = float(np.max(np.abs(rates[np.isfinite(rates)]), initial=1.0))
    if not jac.symbolic:
        return RateBound(None, u_samp, point, _worst_direction(met, np.nan_to_num(s_best)),
                         None, 0, False)

    def bounds(lo, hi):
        jlo, jhi = jac.enclose(lo, hi)
        sound = -_box_upper(met, jlo, jhi, jac.varying)
        mid = 0.5 * (lo + hi)
        Sm = met.sym(jac.exact(mid))
        ok = np.isfinite(Sm).all(axis=(1, 2))
        sampled = np.where(ok, -_lmax(np.nan_to_num(Sm)), -np.inf)
        return sound, sampled, mid, Sm

    lo, hi = jac.lo[None, :].copy(), jac.hi[None, :].copy()
    sound, sampled, mid, Sm = bounds(lo, hi)
    converged = False
    relevant = np.flatnonzero(jac.relevant)
    span = np.where(jac.hi > jac.lo, jac.hi - jac.lo, 1.0)
    while True:
        k_mid = int(np.argmin(sampled))
        if sampled[k_mid] < u_samp:
            u_samp, point, s_best = float(sampled[k_mid]), mid[k_mid], Sm[k_mid]
        if not np.isfinite(u_samp):  # a sampled Jacobian is undefined or infinite
            break
        atol = tol * max(abs(u_samp), 1e-3 * scale)
        if u_samp - sound.min() <= atol:
            converged = True
            break
        blocking = np.flatnonzero(sound < u_samp - atol)
        if len(lo) >= max_boxes or relevant.size == 0 or blocking.size == 0:
            break
        take = min(blocking.size, max_boxes - len(lo), 2048)  # a split adds one box
        chosen = blocking[np.argsort(sound[blocking])[:take]]
        widths = (hi[chosen][:, relevant] - lo[chosen][:, relevant]) / span[relevant]
        dims = relevant[np.argmax(widths, axis=1)]
        rows = np.arange(chosen.size)
        cut = 0.5 * (lo[chosen, dims] + hi[chosen, dims])
        left_hi, right_lo = hi[chosen].copy(), lo[chosen].copy()
        left_hi[rows, dims], right_lo[rows, dims] = cut, cut
        new_lo = np.concatenate([lo[chosen], right_lo])
        new_hi = np.concatenate([left_hi, hi[chosen]])
        ns, nsm, nmid, nSm = bounds(new_lo, new_hi)
        keep = np.ones(len(lo), dtype=bool)
        keep[chosen] = False
        lo, hi = np.concatenate([lo[keep], new_lo]), np.concatenate([hi[keep], new_hi])
        sound = np.concatenate([sound[keep], ns])
        sampled = np.concatenate([sampled[keep], nsm])
        mid = np.concatenate([mid[keep], nmid])
        Sm = np.concatenate([Sm[keep], nSm])
    worst = int(np.argmin(sound))
    l_sound = float(sound[worst])
    if not np.isfinite(l_sound):
        l_sound = -math.inf
    return RateBound(l_sound, u_samp, point, _worst_direction(met, np.nan_to_num(s_best)),
                     (lo[worst].copy(), hi[worst].copy()), len(lo), converged, (lo, hi))


def fail_fraction(plant, metric: np.ndarray | None = None, lam: float = 0.0, pairs: int = 20000,
                  seed: int = 0) -> float:
    """Fraction of random pairs ``(x, y)`` of X (one random ``u`` each) with ``dV > -lam V``.

    ``dV = 2 (x - y)^T M (f(x, u) - f(y, u))`` is computed from the plant's vector field
    directly. With ``lam = 0`` it counts the pairs whose distance ``V`` does not decrease.

    Parameters
    ----------
    plant : Plant
    metric : ndarray (n, n), optional
        ``M``; default ``I/2``.
    lam : float
        The rate to test (e.g. a claimed one).
    pairs : int
        Number of random pairs.
    seed : int

    Returns
    -------
    float
        In ``[0, 1]``.
    """
    rng = np.random.default_rng(seed)
    M = np.eye(plant.n) / 2 if metric is None else np.asarray(metric, dtype=float)
    xs = plant.states.lo + (plant.states.hi - plant.states.lo) * rng.random((2, pairs, plant.n))
    u = plant.inputs.lo + (plant.inputs.hi - plant.inputs.lo) * rng.random((pairs, plant.m))
    e = xs[0] - xs[1]
    df = np.asarray(plant.f(xs[0], u), dtype=float) - np.asarray(plant.f(xs[1], u), dtype=float)
    Me = e @ M
    dV, V = 2.0 * np.sum(Me * df, axis=1), np.sum(Me * e, axis=1)
    return float(np.mean(dV > -lam * V))


# --------------------------------------------------------------------------------------------
# messages
# --------------------------------------------------------------------------------------------

def _fmt_point(names: Sequence[str], values: np.ndarray) -> str:
    return ", ".join(f"{name} = {v:.6g}" for name, v in zip(names, values))


def _describe_rate(label: str, rate: RateBound) -> str:
    sound = "none" if rate.lambda_sound is None else f"{rate.lambda_sound:.6g}"
    spent = "" if rate.converged or rate.lambda_sound is None else ", budget spent"
    return (f"{label}: lambda_sound = {sound}, lambda_sampled = {rate.lambda_sampled:.6g} "
            f"({rate.boxes} sub-boxes{spent})")

