"""`certify`: the delta-GAS check (H1)-(H2) of Thm 5.4 and inequality (20), as a `Certificate`."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from ..errors import ParameterError
from ..problem import Problem
from .bound import DeltaGasBound, _check_positive, alpha_coefficients, gamma_coefficient
from .interval import Jacobian
from .metric import _metric_search
from .rate import RateBound, _describe_rate, _fmt_point, decrease_rate, fail_fraction

__all__ = ["Certificate", "certify", "problem_certificate"]


@dataclass
class Certificate:
    """Outcome of `certify`: the delta-GAS check and the Thm 5.4 bound (``check --certify``).

    Attributes
    ----------
    lambda_sound : float or None
        Proven lower bound on the decrease rate (None without expressions).
    lambda_sampled : float
        Least rate at sampled points: an upper bound on the true rate.
    metric : list of list of float
        ``M`` of ``V = (x - y)^T M (x - y)``.
    metric_searched : bool
        Whether ``M`` came from the metric search.
    gamma, alpha_lo, alpha_hi : float
        Coefficients: ``gamma(r) = gamma r``, ``alpha_lo(r) = alpha_lo r^2``, ...
    epsilon : float or None
        The precision asked for.
    mu_x, tau : float
    mu_x_bound : float or None
        Right-hand side of (20) for ``epsilon`` (None without ``epsilon`` or a proven rate).
    mu_x_ok : bool or None
        ``mu_x <= mu_x_bound`` (None when not evaluated).
    epsilon_min : float or None
        Smallest precision (20) admits for ``mu_x`` (None without a proven rate or when no
        precision is admissible).
    theta : float or None
        ``epsilon_min`` when certified (Thm 6.5: the closed loop gets ``theta + theta_s``).
    certified : bool
        ``lambda_sound > 0`` and (``mu_x_ok`` or no ``epsilon`` given).
    failure : str or None
        Which condition fails, and where.
    fail_fraction : float
        Fraction of random pairs ``(x, y)`` with ``dV > -fail_lambda V`` for ``metric``.
    fail_lambda : float
        The rate ``fail_fraction`` was measured at (0, or the ``lambda_claim`` given).
    where : dict or None
        When the decrease fails: the worst sub-box, sampled point and direction, by name.
    boxes : int
        Sub-boxes of the final branch-and-bound cover.
    mu_hat : float
        ``mu_hat_X``, the least width of X: the third term of (20).
    notes : list of str
        What was tried.
    """

    lambda_sound: float | None
    lambda_sampled: float
    metric: list
    metric_searched: bool
    gamma: float
    alpha_lo: float
    alpha_hi: float
    epsilon: float | None
    mu_x: float
    tau: float
    mu_x_bound: float | None
    mu_x_ok: bool | None
    epsilon_min: float | None
    theta: float | None
    certified: bool
    failure: str | None
    fail_fraction: float
    fail_lambda: float = 0.0
    where: dict | None = None
    boxes: int = 0
    notes: list = field(default_factory=list)

    mu_hat: float = math.inf

    @property
    def bound(self) -> DeltaGasBound | None:
        """The proven ingredients of (20), or None without a positive sound rate."""
        if self.lambda_sound is None or not self.lambda_sound > 0:
            return None
        return DeltaGasBound(self.lambda_sound, self.alpha_lo, self.alpha_hi, self.gamma,
                             self.mu_hat)

    def to_dict(self) -> dict:
        """JSON-ready dict (non-finite numbers become None)."""
        def clean(v):
            if isinstance(v, float) and not math.isfinite(v):
                return None
            if isinstance(v, dict):
                return {k: clean(x) for k, x in v.items()}
            if isinstance(v, (list, tuple)):
                return [clean(x) for x in v]
            if isinstance(v, np.generic):
                return clean(v.item())
            if isinstance(v, np.ndarray):
                return clean(v.tolist())
            return v
        return clean(asdict(self))

def _where(jac: Jacobian, rate: RateBound) -> dict:
    n = jac.n
    out = {"point": {name: float(v) for name, v in zip(jac.names, rate.point)},
           "direction": {name: float(v) for name, v in zip(jac.names[:n], rate.direction)}}
    if rate.box is not None:
        out["box"] = {name: [float(a), float(b)] for name, a, b in zip(jac.names, *rate.box)}
    return out


def _describe(jac: Jacobian, rate: RateBound, frac: float, fail_lam: float) -> str:
    n = jac.n
    x = _fmt_point(jac.names[:n], rate.point[:n])
    u = _fmt_point(jac.names[n:], rate.point[n:])
    e = _fmt_point(jac.names[:n], rate.direction)
    text = []
    if rate.lambda_sampled <= 0:
        text.append(f"the decrease condition dV <= -lambda V fails for every lambda > 0: at "
                    f"x = ({x}), u = ({u}) the rate is {rate.lambda_sampled:.6g} "
                    f"(V grows along e = ({e}))")
    else:
        text.append(f"the decrease is not proven: samples suggest lambda = "
                    f"{rate.lambda_sampled:.6g} (least at x = ({x}), u = ({u}))")
    if rate.lambda_sound is not None and rate.box is not None:
        box = " x ".join(f"{name} in [{a:.6g}, {b:.6g}]" for name, a, b in zip(jac.names, *rate.box))
        text.append(f"sound bound {rate.lambda_sound:.6g} on the sub-box {box}")
        if not rate.converged and rate.lambda_sampled > 0:
            text.append(f"the box budget ran out at {rate.boxes} sub-boxes (raise max_boxes)")
    elif rate.lambda_sound is None:
        text.append(f"no sound bound: {jac.why_not}")
    rhs = f"-{fail_lam:g} V" if fail_lam > 0 else "0"
    text.append(f"{100 * frac:.3g}% of random pairs (x, y) have dV > {rhs}")
    return "; ".join(text)


def _check_metric(metric, n: int) -> np.ndarray:
    try:
        M = np.array(metric, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError("certify", "metric", f"expected None, 'identity' or an {n}x{n} "
                             f"array, got {metric!r}") from None
    if M.shape != (n, n):
        raise ParameterError("certify", "metric", f"expected shape ({n}, {n}), got {M.shape}")
    if not np.all(np.isfinite(M)):
        raise ParameterError("certify", "metric", "entries must be finite")
    if np.max(np.abs(M - M.T)) > 1e-12 * max(1.0, float(np.max(np.abs(M)))):
        raise ParameterError("certify", "metric", f"must be symmetric, got {M.tolist()}")
    M = 0.5 * (M + M.T)
    eig = np.linalg.eigvalsh(M)
    if eig[0] <= 1e-12 * max(abs(eig[-1]), 1e-300):
        raise ParameterError("certify", "metric",
                             f"must be positive definite (eigenvalues {eig.tolist()})")
    return M


def problem_certificate(problem: Problem) -> Certificate:
    """`certify(problem)`, computed once per problem and kept on it: the certificate at its own
    sampling time and state quantization that simulations and the CLI's reports read."""
    cert = problem.__dict__.get("_certificate")
    if cert is None:
        cert = certify(problem)
        object.__setattr__(problem, "_certificate", cert)  # a cache, like functools.cached_property's
    return cert


def certify(plant, tau: float | None = None, mu_x=None, epsilon: float | None = None, metric=None,
            tol: float = 1e-3, seed: int = 0, *, max_boxes: int = 20000,
            lambda_claim: float | None = None) -> Certificate:
    """Check (H1)-(H2) of Thm 5.4 for a quadratic ``V`` and evaluate inequality (20).

    Parameters
    ----------
    plant : Plant or Problem
        With expressions (`Plant.exprs`) for a sound bound; a Python callable is sampled only.
        A `Problem` stands for its plant, and supplies ``tau`` (``problem.tau``) and ``mu_x``
        (``problem.grid_x.mu``) where those are not given: ``certify(problem)``.
    tau : float, optional
        Sampling time; required with a `Plant`.
    mu_x : float or sequence of float, optional
        State quantization (per dimension: its largest value is used); required with a `Plant`.
    epsilon : float, optional
        Desired precision; when given, (20) is checked for it.
    metric : None, "identity" or array (n, n)
        ``M`` of ``V = (x - y)^T M (x - y)``. ``None``: ``I/2`` first, then a metric search
        when it fails and the plant has expressions (a callable proves no metric);
        ``"identity"``: ``I/2`` only; an array: that ``M`` only.
    tol : float
        Relative gap between the sound and the sampled rate for the branch and bound.
    seed : int
        Seed of the random samples.
    max_boxes : int
        Branch-and-bound budget per metric.
    lambda_claim : float, optional
        A claimed rate (e.g. the paper's) to check; ``fail_fraction`` is then measured at it.

    Returns
    -------
    Certificate

    Raises
    ------
    ParameterError
        For ``tau``, ``mu_x``, ``epsilon``, ``tol`` not positive (or ``tau``, ``mu_x`` missing
        with a `Plant`), or ``metric`` not a symmetric positive definite (n, n) array.
    """
    if isinstance(plant, Problem):
        tau = plant.tau if tau is None else tau
        mu_x = plant.grid_x.mu if mu_x is None else mu_x
        plant = plant.plant
    for name, value in (("tau", tau), ("mu_x", mu_x)):
        if value is None:
            raise ParameterError("certify", name, "required when the first argument is a Plant "
                                 "(a Problem supplies it)")
    tau = _check_positive("certify", "tau", tau)
    mu_arr = np.atleast_1d(np.asarray(mu_x, dtype=float)) if np.ndim(mu_x) else None
    if mu_arr is not None:
        if mu_arr.size not in (1, plant.n):
            raise ParameterError("certify", "mu_x", f"expected 1 or {plant.n} values, got {mu_arr.size}")
        for v in mu_arr:
            _check_positive("certify", "mu_x", v)
        mu = float(np.max(mu_arr))
    else:
        mu = _check_positive("certify", "mu_x", mu_x)
    if epsilon is not None:
        epsilon = _check_positive("certify", "epsilon", epsilon)
    tol = _check_positive("certify", "tol", tol)
    if lambda_claim is not None:
        lambda_claim = float(lambda_claim)
    if isinstance(metric, str):
        if metric != "identity":
            raise ParameterError("certify", "metric",
                                 f"expected None, 'identity' or an array, got {metric!r}")
        fixed, search = np.eye(plant.n) / 2, False
    elif metric is None:
        fixed, search = np.eye(plant.n) / 2, True
    else:
        fixed, search = _check_metric(metric, plant.n), False

    jac = Jacobian(plant)
    notes: list[str] = []
    if not jac.symbolic:
        notes.append(f"sampled only (finite differences): {jac.why_not}")
    widths = plant.states.hi - plant.states.lo
    mu_hat = float(np.min(widths))

    def evaluate(M: np.ndarray) -> tuple:
        """(score, rate, proven bound or None, certified, M); a larger score is a better M."""
        rate = decrease_rate(plant, M, tol=tol, max_boxes=max_boxes, seed=seed)
        c_lo, c_hi = alpha_coefficients(M)
        g = gamma_coefficient(M, plant.states)
        proven = rate.lambda_sound is not None and rate.lambda_sound > 0
        lam = rate.lambda_sound if proven else rate.lambda_sampled
        bnd = DeltaGasBound(lam, c_lo, c_hi, g, mu_hat) if lam > 0 else None
        good = proven and (epsilon is None or mu <= bnd.mu_x_bound(epsilon, tau))
        score = (good, proven, lam > 0, -bnd.epsilon_min(mu, tau) if bnd else lam)
        return score, rate, (bnd if proven else None), good, M

    M = fixed
    score, rate, bnd, good, _ = evaluate(M)
    label = "metric I/2" if search or isinstance(metric, str) else "given metric"
    notes.append(_describe_rate(label, rate))
    searched, no_metric = False, None
    if search and not good:
        if jac.symbolic:
            (_, rate, bnd, good, M), no_metric = _metric_search(
                jac, evaluate, (score, rate, bnd, good, M), tau, widths, notes, seed)
            searched = M is not fixed
        else:  # the search looks for a metric a sound bound proves: none can be, sampled only
            notes.append("metric search skipped: a sampled-only plant proves no metric")

    c_lo, c_hi = alpha_coefficients(M)
    g = gamma_coefficient(M, plant.states)
    fail_lam = max(lambda_claim, 0.0) if lambda_claim is not None else 0.0
    frac = fail_fraction(plant, M, lam=fail_lam, seed=seed)
    if lambda_claim is not None:
        if rate.lambda_sound is not None and rate.lambda_sound >= lambda_claim:
            verdict = "proven"
        elif rate.lambda_sampled < lambda_claim:
            verdict = (f"refuted at x, u = ({_fmt_point(jac.names, rate.point)}), where the rate "
                       f"is {rate.lambda_sampled:.6g}")
        else:
            verdict = "not decided"
        notes.append(f"claim lambda = {lambda_claim:g} for this metric: {verdict}")

    failure, where = None, None
    mu_bound = mu_ok = eps_min = None
    if bnd is None:
        failure = _describe(jac, rate, frac, fail_lam)
        if no_metric:
            failure += "; " + no_metric
        where = _where(jac, rate)
    else:
        eps_min = bnd.epsilon_min(mu, tau)
        if epsilon is not None:
            mu_bound = bnd.mu_x_bound(epsilon, tau)
            mu_ok = bool(mu <= mu_bound)
            if not mu_ok:
                need = "no epsilon works (mu_x > mu_hat_X)" if not math.isfinite(eps_min) else \
                    f"the least admissible epsilon is {eps_min:.6g}"
                failure = (f"inequality (20) fails: mu_x = {mu:.6g} > {mu_bound:.6g} for epsilon = "
                           f"{epsilon:.6g} (binding term {bnd.binding(epsilon, tau)}); {need}")
        if not math.isfinite(eps_min):
            eps_min = None
    certified = bnd is not None and (epsilon is None or bool(mu_ok))
    return Certificate(
        lambda_sound=rate.lambda_sound, lambda_sampled=rate.lambda_sampled,
        metric=np.asarray(M).tolist(), metric_searched=searched, gamma=g, alpha_lo=c_lo,
        alpha_hi=c_hi, epsilon=epsilon, mu_x=mu, tau=tau, mu_x_bound=mu_bound, mu_x_ok=mu_ok,
        epsilon_min=eps_min, theta=eps_min if certified else None, certified=certified,
        failure=failure, fail_fraction=frac, fail_lambda=fail_lam, where=where, boxes=rate.boxes,
        notes=notes, mu_hat=mu_hat)
