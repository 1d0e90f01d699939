"""The search for a metric ``M`` of ``V = (x - y)^T M (x - y)`` when ``I/2`` does not certify.

``M = L L^T`` (``L`` lower triangular, positive diagonal, ``L_11 = 1``) is searched with
Nelder-Mead over a finite set of Jacobians (sampled points and the vertices of the interval
enclosures of the identity's cover), first maximizing ``lambda`` and then the coefficient
``a = (1 - e^{-lambda tau}) c_lo / g`` of inequality (20) (see `bound`; it minimizes
``eps_min``) among metrics with ``lambda > 0``. Every candidate is confirmed, or rejected, by
the sound branch and bound (`rate`).
"""

from __future__ import annotations

import itertools
import math
from typing import Callable

import numpy as np

from .bound import _gamma_widths, alpha_coefficients
from .interval import Jacobian
from .rate import MAX_VERTEX_ENTRIES, _describe_rate, _fmt_point, _lmax, _Metric, _sample_points


def _from_params(t: np.ndarray, n: int) -> np.ndarray:
    L = np.zeros((n, n))
    L[0, 0] = 1.0
    rows, cols = np.tril_indices(n)
    vals = iter(t)
    for r, c in zip(rows, cols):
        if (r, c) == (0, 0):
            continue
        v = next(vals)
        L[r, c] = math.exp(min(v, 30.0)) if r == c else v
    return L @ L.T


def _to_params(M: np.ndarray) -> np.ndarray:
    L = np.linalg.cholesky(M / M[0, 0])
    rows, cols = np.tril_indices(M.shape[0])
    return np.array([math.log(L[r, c]) if r == c else L[r, c]
                     for r, c in zip(rows, cols) if (r, c) != (0, 0)])


def _rates(M: np.ndarray, Js: np.ndarray) -> np.ndarray:
    """The rate ``-lambda_max(J^T M + M J, M)`` of each Jacobian (-inf if M is not PD)."""
    try:
        met = _Metric(M)
    except np.linalg.LinAlgError:
        return np.full(len(Js), -math.inf)
    return -_lmax(met.sym(Js))


def _rate_on(M: np.ndarray, Js: np.ndarray) -> float:
    return float(np.min(_rates(M, Js)))


def _starts(Js: np.ndarray, n: int) -> list[np.ndarray]:
    from scipy.linalg import solve_continuous_lyapunov  # scipy on use: `import ncsbdd` stays quick

    starts = [np.eye(n)]
    for A in (Js.mean(axis=0), Js[np.argmax(np.abs(Js).sum(axis=(1, 2)))]):
        if np.all(np.linalg.eigvals(A).real < 0):
            try:
                X = solve_continuous_lyapunov(A.T, -np.eye(n))  # A^T X + X A = -I
                X = 0.5 * (X + X.T)
                if np.linalg.eigvalsh(X)[0] > 0:
                    starts.append(X)
            except (np.linalg.LinAlgError, ValueError):
                pass
    return starts


def _fit(objective: Callable, t0: np.ndarray, Js: np.ndarray, n: int) -> tuple[np.ndarray, float]:
    """Minimize ``objective(t, J)`` (which reads ``J`` only through the least rate) by
    Nelder-Mead on an active subset of ``Js``, grown until no Jacobian outside it is worse."""
    from scipy.optimize import minimize

    k = len(t0)
    active = np.argsort(_rates(_from_params(t0, n), Js))[:256]
    for _ in range(8):
        with np.errstate(invalid="ignore"):  # an infeasible simplex vertex scores inf: inf - inf is fine here
            res = minimize(lambda t: objective(t, Js[active]), t0, method="Nelder-Mead",
                           options={"maxiter": 400 * k, "xatol": 1e-8, "fatol": 1e-12})
        t0 = res.x
        r = _rates(_from_params(t0, n), Js)
        floor = r[active].min()
        worse = np.setdiff1d(np.flatnonzero(r < floor - 1e-12 * (1 + abs(floor))), active)
        if worse.size == 0:
            break
        active = np.union1d(active, worse[np.argsort(r[worse])[:256]])
    return t0, float(objective(t0, Js))


def _search(Js: np.ndarray, n: int, tau: float, widths: np.ndarray, notes: list[str]) -> list[np.ndarray]:
    """Candidate metrics from the Jacobians ``Js``: the rate maximizer, then the bound maximizer."""
    if n == 1:  # every metric is a multiple of 1
        return [np.eye(1)]

    def neg_rate(t, J):
        return -_rate_on(_from_params(t, n), J)

    best_t, best_rate = None, -math.inf
    for M0 in _starts(Js, n):
        t, value = _fit(neg_rate, _to_params(M0), Js, n)
        if -value > best_rate:
            best_t, best_rate = t, -value
    M_rate = _from_params(best_t, n)
    notes.append(f"metric search: Nelder-Mead over the Cholesky factor of M on {len(Js)} "
                 f"Jacobians (samples and interval vertices): best sampled lambda {best_rate:.6g}")
    if best_rate <= 0:
        return [M_rate]

    def neg_coef(t, J):
        M = _from_params(t, n)
        lam = _rate_on(M, J)
        if not lam > 0:
            return math.inf
        c_lo, _ = alpha_coefficients(M)
        return math.expm1(-lam * tau) * c_lo / _gamma_widths(M, widths)  # -(1 - e^-lt) c_lo / g

    t, _ = _fit(neg_coef, best_t, Js, n)
    M_coef = _from_params(t, n)
    notes.append(f"metric search: then maximized (1 - e^(-lambda tau)) alpha_lo / gamma "
                 f"(sampled lambda {_rate_on(M_coef, Js):.6g})")
    return [M_coef, M_rate]


def _vertex_jacobians(jac: Jacobian, lo: np.ndarray, hi: np.ndarray, limit: int,
                      rng: np.random.Generator) -> np.ndarray:
    if len(lo) > limit:
        pick = rng.choice(len(lo), limit, replace=False)
        lo, hi = lo[pick], hi[pick]
    jlo, jhi = jac.enclose(lo, hi)
    ok = np.all(np.isfinite(jlo) & np.isfinite(jhi), axis=(1, 2))
    jlo, jhi = jlo[ok], jhi[ok]
    idx = np.argwhere(jac.varying)[:MAX_VERTEX_ENTRIES]
    out = []
    for signs in itertools.product((0, 1), repeat=len(idx)):
        J = 0.5 * (jlo + jhi)
        for (i, j), s in zip(idx, signs):
            J[:, i, j] = (jlo if s == 0 else jhi)[:, i, j]
        out.append(J)
    return np.concatenate(out) if out else np.empty((0, jac.n, jac.n))


def _metric_search(jac: Jacobian, evaluate: Callable, first: tuple, tau: float,
                   widths: np.ndarray, notes: list[str], seed: int) -> tuple[tuple, str | None]:
    """Search a metric better than ``first = (score, rate, bound, good, M)``; every candidate
    is judged by ``evaluate`` (the sound branch and bound). Returns the best entry and, when
    no quadratic V can work at all, the reason."""
    rng = np.random.default_rng(seed + 1)
    rate = first[1]
    pts = np.concatenate([rate.point[None, :], _sample_points(jac, 2048, rng)])
    Js = jac.exact(pts)
    finite = np.isfinite(Js).all(axis=(1, 2))
    pts, Js = pts[finite], Js[finite]
    # any metric: J^T M + M J <= -lambda M forces Re(eig J) <= -lambda / 2 at every point
    decay = -np.max(np.linalg.eigvals(Js).real, axis=1)
    k = int(np.argmin(decay))
    limit, at = 2.0 * float(decay[k]), _fmt_point(jac.names, pts[k])
    if limit <= 0:
        why = (f"no quadratic V works: at ({at}) the Jacobian has an eigenvalue with real part "
               f"{-decay[k]:.6g} >= 0")
        notes.append(why)
        return first, why
    notes.append(f"no quadratic metric can prove more than lambda = {limit:.6g} (twice the "
                 f"least decay rate -max Re eig J, at {at})")
    if jac.symbolic and rate.cover is not None:
        Js = np.concatenate([Js, _vertex_jacobians(jac, *rate.cover, 1000, rng)])
    best = first
    for _ in range(3):  # rounds: a candidate the sound check rejects teaches the search
        candidates = _search(Js, jac.n, tau, widths, notes)
        if _rate_on(candidates[-1], Js) <= 0:
            notes.append("metric search: no metric found with a positive sampled rate")
            break
        proven_any = False
        for cand in candidates:
            cand = cand * (jac.n / 2) / np.trace(cand)  # scaled like I/2: trace n/2
            entry = evaluate(cand)
            r2, b2, g2 = entry[1], entry[2], entry[3]
            notes.append(_describe_rate(f"candidate M = {np.round(cand, 6).tolist()}", r2))
            if entry[0] > best[0]:
                best = entry
            proven_any = proven_any or b2 is not None
            if g2:
                break
            if b2 is None and r2.cover is not None:  # learn where the sound bound failed
                Js = np.concatenate([Js, _vertex_jacobians(jac, *r2.cover, 500, rng)])
        if proven_any or not jac.symbolic:
            break
    if best is first:
        notes.append("metric search: no metric did better than I/2")
    return best, None
