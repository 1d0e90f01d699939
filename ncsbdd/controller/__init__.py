"""Controllers: one interface (`base.Controller`) for every model and representation.

`concise`: the concise model's controllers (a table, the BDD the solver computed, one choice per
entry); `growth` and `growth_bdd`: the growth-bound model's (a table, or answered from the BDD
game).
"""

from .base import CONTROLLER_FILE, Controller, Step
from .concise import BddController, ChoiceController, ConciseController, TableController
from .growth import GrowthController
from .growth_bdd import BddGrowthController

__all__ = ["Controller", "Step", "CONTROLLER_FILE", "ConciseController", "TableController", "BddController",
           "ChoiceController", "GrowthController", "BddGrowthController"]
