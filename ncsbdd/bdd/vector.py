"""`BitVector`: a finite-domain variable encoded in binary (no BDDs here).

Encoding
--------
A `BitVector` named ``x`` with ``size`` values encodes ``0..size-1`` in
``width = max(1, ceil(log2(size)))`` bits named ``x_0, x_1, ...``; ``x_0`` is the MOST
significant bit.  Codes ``size..2**width-1`` exist in the BDD but are not valid values; the
caller intersects with `Manager.valid` where it matters.  Primed copies are just other vectors
(``"xi0'"`` has bits ``"xi0'_0", ...``); ``dd`` takes such names as they are because this package
never parses expressions.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError

__all__ = ["BitVector"]


@dataclass(frozen=True)
class BitVector:
    """A finite-domain variable encoded in binary.

    Parameters
    ----------
    name : str
        The vector's name; bit ``k`` is named ``f"{name}_{k}"``.
    size : int
        The number of values; the values are ``0..size-1``.
    bits : tuple of str, optional
        The bit names, most significant first.  Derived from `name` and `size` when omitted;
        when given it must equal the derived tuple.
    """

    name: str
    size: int
    bits: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ParameterError("BitVector", "name", f"must be a non-empty string, got {self.name!r}")
        if isinstance(self.size, bool) or not isinstance(self.size, (int, np.integer)) or self.size < 1:
            raise ParameterError("BitVector", "size", f"must be an integer >= 1, got {self.size!r}")
        object.__setattr__(self, "size", int(self.size))
        expected = tuple(f"{self.name}_{k}" for k in range(_width(self.size)))
        if not self.bits:
            object.__setattr__(self, "bits", expected)
        elif tuple(self.bits) != expected:
            raise ParameterError("BitVector", "bits", f"must be {expected}, got {tuple(self.bits)}")

    @property
    def width(self) -> int:
        """Number of bits, ``max(1, ceil(log2(size)))``."""
        return len(self.bits)


def _width(size: int) -> int:
    # (size - 1).bit_length() == ceil(log2(size)) exactly, without floating point.
    return max(1, (size - 1).bit_length())
