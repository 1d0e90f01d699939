"""The comparison functions of ``V`` and the Thm 5.4 bound on ``mu_x``.

Comparison functions (infinity norm)
------------------------------------
- ``alpha_lo(r) = c_lo r^2`` with ``c_lo = 1 / max_i (M^-1)_ii``: if ``|e|_inf = r`` some
  ``|e_i| = r``, and the least ``e^T M e`` with ``e_i = r`` (others free) is
  ``r^2 / (M^-1)_ii`` (Schur complement). ``c_lo >= lambda_min(M)``.
- ``alpha_hi(r) = c_hi r^2`` with ``c_hi = max_{z in {-1, 1}^n} z^T M z`` (a convex function
  is largest at a vertex of the cube ``|e|_inf <= r``). ``c_hi <= n lambda_max(M)``, with
  equality for multiples of the identity. For ``I/2`` in 2-D: ``0.5 r^2`` and ``r^2``.
- ``gamma(r) = g r`` (the footnote of Thm 5.4): ``V(x, y') - V(x, y'') <= sup ||dV/dy||_1
  ||y' - y''||_inf``, the 1-norm being the dual of the infinity norm, and
  ``dV/dy = -2 M (x - y)`` with ``x - y`` anywhere in ``[-w, w]``, ``w`` the box widths:
  ``g = 2 max_{z in {-1, 1}^n} ||M diag(w) z||_1``. For ``I/2`` this is ``sum_i w_i``
  (4.09 for loop a, 4 for loop b; the paper's 2.09 and 2 are ``max_i w_i``, the sup of the
  infinity norm, which is not the dual pairing).

The Thm 5.4 bound (inequality (20))
-----------------------------------
``mu_x <= min{gamma^-1((1 - e^{-lambda tau}) alpha_lo(eps)), alpha_hi^-1(alpha_lo(eps)),
mu_hat_X} = min{a eps^2, b eps, mu_hat_X}`` with ``a = (1 - e^{-lambda tau}) c_lo / g``,
``b = sqrt(c_lo / c_hi)`` and ``mu_hat_X`` the least width of ``X`` (Sec. 2). The smallest
precision for a given ``mu_x`` is therefore ``eps_min = max{sqrt(mu_x / a), mu_x / b}``
(infinite when ``mu_x > mu_hat_X``). Thm 6.5 asks the same inequality of ``theta``, so the
closed loop's precision is ``theta + theta_s`` with ``theta = eps_min``. A per-dimension
``mu_x`` enters as its largest value (the infinity-norm quantization error).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError

__all__ = ["DeltaGasBound", "alpha_coefficients", "gamma_coefficient"]


def _cube_vertices(n: int) -> np.ndarray:
    """The vertices of ``[-1, 1]^n`` with first coordinate 1 (the others are their negatives)."""
    tails = np.array(list(itertools.product((-1.0, 1.0), repeat=n - 1)), dtype=float)
    return np.hstack([np.ones((tails.shape[0], 1)), tails.reshape(tails.shape[0], n - 1)])


def alpha_coefficients(metric: np.ndarray) -> tuple[float, float]:
    """Coefficients of ``alpha_lo(r) = c_lo r^2`` and ``alpha_hi(r) = c_hi r^2`` (infinity norm).

    Parameters
    ----------
    metric : ndarray (n, n)
        Symmetric positive definite ``M``.

    Returns
    -------
    c_lo, c_hi : float
        ``c_lo |e|_inf^2 <= e^T M e <= c_hi |e|_inf^2`` with ``c_lo = 1 / max_i (M^-1)_ii``
        and ``c_hi = max_{z in {-1, 1}^n} z^T M z`` (see the module docstring; beyond 20
        dimensions ``c_hi = n lambda_max(M)``). ``c_hi`` is attained, and so is ``c_lo``
        when the minimizer of its face lies in the cube.
    """
    M = np.asarray(metric, dtype=float)
    n = M.shape[0]
    c_lo = 1.0 / float(np.max(np.diag(np.linalg.inv(M))))
    if n <= 20:
        z = _cube_vertices(n)
        c_hi = float(np.max(np.einsum("ki,ij,kj->k", z, M, z)))
    else:
        c_hi = n * float(np.linalg.eigvalsh(M)[-1])
    return c_lo, c_hi


def gamma_coefficient(metric: np.ndarray, states) -> float:
    """Coefficient of ``gamma(r) = g r`` (Thm 5.4, footnote), for the infinity norm.

    Parameters
    ----------
    metric : ndarray (n, n)
        Symmetric positive definite ``M``.
    states : Box
        The state space X.

    Returns
    -------
    float
        ``g = sup_{x, y in X} ||dV/dy||_1 = 2 max_{z in {-1, 1}^n} ||M diag(w) z||_1``, ``w``
        the widths of X, so that ``V(x, y') - V(x, y'') <= g |y' - y''|_inf`` (beyond 20
        dimensions the larger ``2 sum_ab |M_ab| w_b``).
    """
    w = np.asarray(states.hi, dtype=float) - np.asarray(states.lo, dtype=float)
    return _gamma_widths(np.asarray(metric, dtype=float), w)


def _gamma_widths(M: np.ndarray, w: np.ndarray) -> float:
    n = M.shape[0]
    if n <= 20:
        z = _cube_vertices(n) * w
        return 2.0 * float(np.max(np.abs(z @ M.T).sum(axis=1)))
    return 2.0 * float(np.sum(np.abs(M) * w[None, :]))


@dataclass(frozen=True)
class DeltaGasBound:
    """The ingredients of inequality (20): ``lambda``, ``alpha_lo``, ``alpha_hi``, ``gamma``.

    ``alpha_lo(r) = alpha_lo_coef r^2``, ``alpha_hi(r) = alpha_hi_coef r^2``,
    ``gamma(r) = gamma_coef r``, and ``mu_hat`` the least width of X (Sec. 2).
    """

    lam: float
    alpha_lo_coef: float
    alpha_hi_coef: float
    gamma_coef: float
    mu_hat: float

    def alpha_lo(self, r: float) -> float:
        """``alpha_lo(r) <= V(x, y)`` whenever ``|x - y|_inf = r``."""
        return self.alpha_lo_coef * r * r

    def alpha_hi(self, r: float) -> float:
        """``V(x, y) <= alpha_hi(r)`` whenever ``|x - y|_inf = r``."""
        return self.alpha_hi_coef * r * r

    def gamma(self, r: float) -> float:
        """``V(x, y') - V(x, y'') <= gamma(r)`` whenever ``|y' - y''|_inf = r`` (in X)."""
        return self.gamma_coef * r

    def _coefs(self, tau: float) -> tuple[float, float]:
        contraction = -math.expm1(-self.lam * tau)  # 1 - e^{-lambda tau}
        a = math.inf if self.gamma_coef == 0 else contraction * self.alpha_lo_coef / self.gamma_coef
        return a, math.sqrt(self.alpha_lo_coef / self.alpha_hi_coef)

    def mu_x_bound(self, epsilon: float, tau: float) -> float:
        """The right-hand side of (20): the largest admissible ``mu_x`` for ``epsilon``.

        ``min{gamma^-1((1 - e^{-lambda tau}) alpha_lo(eps)), alpha_hi^-1(alpha_lo(eps)),
        mu_hat_X}``.
        """
        _check_positive("DeltaGasBound.mu_x_bound", "epsilon", epsilon)
        _check_positive("DeltaGasBound.mu_x_bound", "tau", tau)
        a, b = self._coefs(tau)
        return min(a * epsilon * epsilon, b * epsilon, self.mu_hat)

    def epsilon_min(self, mu_x: float, tau: float) -> float:
        """The smallest ``epsilon`` for which (20) admits ``mu_x`` (inf if none does).

        ``max{sqrt(mu_x / a), mu_x / b}`` with ``a = (1 - e^{-lambda tau}) c_lo / g`` and
        ``b = sqrt(c_lo / c_hi)``; the theta of Thm 6.5.
        """
        _check_positive("DeltaGasBound.epsilon_min", "mu_x", mu_x)
        _check_positive("DeltaGasBound.epsilon_min", "tau", tau)
        if mu_x > self.mu_hat:
            return math.inf
        a, b = self._coefs(tau)
        return max(math.sqrt(mu_x / a), mu_x / b)

    def binding(self, epsilon: float, tau: float) -> str:
        """Which term of (20) is the least at ``epsilon``."""
        a, b = self._coefs(tau)
        terms = {"gamma^-1((1 - e^(-lambda tau)) alpha_lo(eps))": a * epsilon ** 2,
                 "alpha_hi^-1(alpha_lo(eps))": b * epsilon, "mu_hat_X": self.mu_hat}
        return min(terms, key=terms.get)


def _check_positive(owner: str, name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(owner, name, f"expected a positive number, got {value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise ParameterError(owner, name, f"must be a positive finite number, got {value!r}")
    return v

