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
"""

from .bound import DeltaGasBound, alpha_coefficients, gamma_coefficient
from .certificate import Certificate, certify, problem_certificate
from .interval import interval_eval
from .rate import RateBound, decrease_rate, fail_fraction

__all__ = [
    "Certificate", "DeltaGasBound", "RateBound", "certify", "problem_certificate", "decrease_rate", "fail_fraction",
    "interval_eval", "alpha_coefficients", "gamma_coefficient",
]
