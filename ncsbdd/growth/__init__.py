"""Plants without delta-GAS: the growth-bound model of DESIGN.md Sec. 4b, and the ideal network.

The modules, in the order the work flows: `bound` (L(u), beta, the flow's error bound),
`abstraction` (tube boxes and successor cell boxes as factored arrays), `model` (`GrowthModel`),
`sets` and `game` (the set algebra and CPre for `synthesis/fixpoint.py`), `bdd` (the same
game on BDDs). Its synthesis is `ncsbdd.synthesis.growth`, its controllers
`ncsbdd.controller.growth` and `growth_bdd`, its closed loop `ncsbdd.simulate.feedback`; the
front door (`ncsbdd.api`) chooses this model for a plant with `abstraction = growth_bound`.
"""

from .abstraction import GrowthArrays, compute_growth_arrays, free_coordinates
from .bound import growth_matrix, radii
from .game import GrowthGame
from .model import GrowthModel, abstract_growth, growth_fingerprint

__all__ = ["GrowthArrays", "compute_growth_arrays", "free_coordinates", "growth_matrix", "radii",
           "GrowthGame", "GrowthModel", "abstract_growth", "growth_fingerprint"]
