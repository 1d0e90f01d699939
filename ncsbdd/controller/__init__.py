"""Controllers: one interface for every model and representation."""

from .concise import BddController, ChoiceController, Controller, TableController

__all__ = ["Controller", "TableController", "BddController", "ChoiceController"]
