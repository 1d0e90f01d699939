"""Controllers: one interface (`base.Controller`) for every model and representation.

`concise`: the concise model's controllers (a table, the BDD the solver computed, one choice per
entry); `growth` and `growth_bdd`: the growth-bound model's (a table, or answered from the BDD
game). Each name loads its module on first use (`ncsbdd.exports`); `Controller.load` loads the
kind a folder holds.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..exports import lazy_exports

_EXPORTS = {
    **dict.fromkeys(("CONTROLLER_FILE", "Controller", "Step"), "base"),
    **dict.fromkeys(("BddController", "ChoiceController", "ConciseController", "TableController"), "concise"),
    "GrowthController": "growth",
    "BddGrowthController": "growth_bdd",
}

__all__ = list(_EXPORTS)

if TYPE_CHECKING:
    from .base import CONTROLLER_FILE, Controller, Step
    from .concise import BddController, ChoiceController, ConciseController, TableController
    from .growth import GrowthController
    from .growth_bdd import BddGrowthController

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
