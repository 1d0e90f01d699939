"""delta-GAS checks for quadratic incremental Lyapunov functions, and the Thm 5.4 bound on mu_x.

The Lyapunov function is ``V(x, y) = (x - y)^T M (x - y)`` with a symmetric positive definite
metric ``M`` (default ``I/2``, the paper's ``|x - y|_2^2 / 2``). Distances are measured in the
infinity norm, as everywhere in ncsbdd.

The modules, in the order the work flows (each docstring holds its part of the argument):

- `interval`: interval arithmetic over the expression tree (`interval_eval`) and the plant's
  state Jacobian, exact on points and enclosed on boxes;
- `rate`: the decrease condition (Def. 5.6 (ii)): the sampled and the sound decrease rate
  (`decrease_rate`, branch and bound) and the fraction of random pairs that violate it
  (`fail_fraction`);
- `bound`: the comparison functions alpha and gamma (infinity norm) and the Thm 5.4 bound on
  ``mu_x`` (`DeltaGasBound`, inequality (20));
- `metric`: the search for a metric ``M`` when ``I/2`` does not certify;
- `certificate`: `certify`, which puts them together, and its result `Certificate`.

Each name loads its module on first use (`ncsbdd.exports`): the growth bound reads `interval`
alone.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..exports import lazy_exports

_EXPORTS = {
    **dict.fromkeys(("DeltaGasBound", "alpha_coefficients", "gamma_coefficient"), "bound"),
    **dict.fromkeys(("Certificate", "certify", "problem_certificate"), "certificate"),
    "interval_eval": "interval",
    **dict.fromkeys(("RateBound", "decrease_rate", "fail_fraction"), "rate"),
}

__all__ = list(_EXPORTS)

if TYPE_CHECKING:
    from .bound import DeltaGasBound, alpha_coefficients, gamma_coefficient
    from .certificate import Certificate, certify, problem_certificate
    from .interval import interval_eval
    from .rate import RateBound, decrease_rate, fail_fraction

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
