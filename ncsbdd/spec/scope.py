"""What an expression of a problem file may read, and the words for it in messages.

The parser compiles every expression against a `Scope`: the state and input names stay
variables, params are folded in as numbers, and any other name of the file is refused with
what could stand there (`Scope.expected`).
"""

from __future__ import annotations

from typing import Mapping, Optional

from ..expr import CONSTANTS

__all__ = ["Scope"]


class Scope:
    """The names an expression may read.

    Parameters
    ----------
    params : mapping of str to float
        Folded in as numbers.
    variables : mapping of str to {"state", "input"}, optional
        Stay variables.
    others : mapping of str to str, optional
        Names that exist in the file but may not be read here, with what each is
        (``"a state of the plant"``), for the message.
    """

    def __init__(self, params: Mapping[str, float], variables: Optional[Mapping[str, str]] = None,
                 others: Optional[Mapping[str, str]] = None):
        self.params = dict(params)
        self.variables = dict(variables or {})
        self.others = dict(others or {})

    def expected(self) -> str:
        """What may be read here, in words: ``a state (x1, x2), a param (k) or a constant (pi, e)``."""
        kinds = []
        for kind, article in (("state", "a"), ("input", "an")):
            names = [n for n, k in self.variables.items() if k == kind]
            if names:
                kinds.append(f"{article} {kind} ({', '.join(names)})")
        if self.params:
            kinds.append(f"a param ({', '.join(self.params)})")
        kinds.append(f"a constant ({', '.join(CONSTANTS)})")
        if not self.variables:
            kinds.insert(0, "a number")
        return ", ".join(kinds[:-1]) + " or " + kinds[-1]
