"""Plants without delta-GAS: the growth-bound model of DESIGN.md Sec. 4b, and the ideal network.

The modules, in the order the work flows: `bound` (L(u), beta, the flow's error bound),
`abstraction` (tube boxes and successor cell boxes as factored arrays), `model` (`GrowthModel`),
`sets` and `game` (the set algebra and CPre for `synthesis/fixpoint.py`), `bdd` (the same
game on BDDs), `synthesis`, `controller` (the state feedback, a table saved with a
fingerprint) and `bdd_controller` (the same answered from the BDD game); its closed loop is
`ncsbdd.simulate.feedback`. `ncsbdd.abstract` and `ncsbdd.synthesize` dispatch
here for a plant with `abstraction = growth_bound`.
"""

from .abstraction import GrowthArrays, compute_growth_arrays, free_coordinates
from .bound import growth_matrix, radii
from .bdd_controller import BddGrowthController
from .controller import GrowthController
from .game import GrowthGame
from .model import GrowthModel, abstract_growth
from .synthesis import synthesize_growth

__all__ = ["GrowthArrays", "compute_growth_arrays", "free_coordinates", "growth_matrix", "radii",
           "BddGrowthController", "GrowthController", "GrowthGame", "GrowthModel", "abstract_growth", "synthesize_growth"]
