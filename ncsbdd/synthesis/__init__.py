"""Synthesis of the maximal robust controller C* (DESIGN.md Sec. 6): on the concise model (either
backend, `concise.py`), on the fly (`lazy/`), and on the growth-bound model (`growth.py`).
`ncsbdd.synthesize` (`api.py`) chooses among them. Each name loads its module on first use
(`ncsbdd.exports`), so the growth-bound model's synthesis loads none of the concise one's."""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..exports import lazy_exports

_EXPORTS = {
    **dict.fromkeys(("synthesize_concise", "synthesize_lazy"), "concise"),
    "synthesize_growth": "growth",
    **dict.fromkeys(("Product", "build_product"), "product"),
    "BddGame": "bdd",
    "ExplicitGame": "explicit",
}

__all__ = [*_EXPORTS, "fixpoint"]

if TYPE_CHECKING:
    from . import fixpoint
    from .bdd import BddGame
    from .concise import synthesize_concise, synthesize_lazy
    from .explicit import ExplicitGame
    from .growth import synthesize_growth
    from .product import Product, build_product

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
