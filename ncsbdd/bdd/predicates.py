"""Predicates over declared bit vectors: constants, intervals, boxes, masks, equality.

A mixin of `Manager` (`manager.py`), kept apart because it is plain bit arithmetic on the
manager's variables: it needs no `dd` import of its own (the one stays in `manager.py`), only
the manager's BDD operators and its vector table.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..errors import ParameterError
from .rows import _as_int
from .vector import BitVector

__all__ = ["Predicates"]

BDD = Any


class Predicates:
    """`equal_const`, `range`, `box`, `runs`, `valid`, `equal` for `Manager`."""

    def _bit_vars(self, vec: BitVector) -> list[BDD]:
        return [self._bdd.var(b) for b in vec.bits]

    def equal_const(self, vec: BitVector, value: int) -> BDD:
        """Return the BDD of ``vec == value``.

        Parameters
        ----------
        vec : BitVector
        value : int
            A code in ``0..2**vec.width - 1`` (codes ``>= vec.size`` are allowed: they are the
            invalid codes).

        Raises
        ------
        ParameterError
            If `value` is not an integer or does not fit in `vec`'s bits.
        """
        (vec,) = self._vecs("Manager.equal_const", "vec", vec)
        value = _as_int("Manager.equal_const", "value", value)
        if not 0 <= value < 1 << vec.width:
            raise ParameterError("Manager.equal_const", "value",
                                 f"{value} does not fit in the {vec.width} bits of {vec.name!r}")
        w = vec.width
        return self._bdd.cube({b: bool((value >> (w - 1 - k)) & 1) for k, b in enumerate(vec.bits)})

    def cofactor(self, u: BDD, values) -> BDD:
        """Return `u` with vectors fixed to constants (their bits replaced by the code's).

        Parameters
        ----------
        u : BDD
        values : mapping of BitVector (or name) to int
            Codes as in `equal_const`.  With every vector `u` reads fixed, the result is
            ``true`` or ``false``: a membership test.
        """
        bits = {}
        for vec, value in values.items():
            (vec,) = self._vecs("Manager.cofactor", "values", vec)
            value = _as_int("Manager.cofactor", "values", value)
            w = vec.width
            if not 0 <= value < 1 << w:
                raise ParameterError("Manager.cofactor", "values", f"{value} does not fit in the {w} bits of {vec.name!r}")
            bits.update((b, bool((value >> (w - 1 - k)) & 1)) for k, b in enumerate(vec.bits))
        return self._bdd.let(bits, u) if bits else u

    def _le(self, vec: BitVector, c: int) -> BDD:
        # v <= c, built from the LSB up: one node per bit when the bits are in MSB-first order.
        w = vec.width
        u = self.true
        for k in range(w - 1, -1, -1):
            x = self._bdd.var(vec.bits[k])
            u = (~x | u) if (c >> (w - 1 - k)) & 1 else (~x & u)
        return u

    def _ge(self, vec: BitVector, c: int) -> BDD:
        w = vec.width
        u = self.true
        for k in range(w - 1, -1, -1):
            x = self._bdd.var(vec.bits[k])
            u = (x & u) if (c >> (w - 1 - k)) & 1 else (x | u)
        return u

    def range(self, vec: BitVector, lo: int, hi: int) -> BDD:
        """Return the BDD of ``lo <= vec <= hi`` (inclusive), with O(width) nodes.

        Bounds outside ``0..2**width-1`` are clamped; ``lo > hi`` gives false.
        """
        (vec,) = self._vecs("Manager.range", "vec", vec)
        lo = _as_int("Manager.range", "lo", lo)
        hi = _as_int("Manager.range", "hi", hi)
        top = (1 << vec.width) - 1
        lo, hi = max(lo, 0), min(hi, top)
        if lo > hi:
            return self.false
        u = self.true
        if hi < top:
            u = self._le(vec, hi)
        if lo > 0:
            u = u & self._ge(vec, lo)
        return u

    def box(self, vectors: Sequence[BitVector], lo: Sequence[int], hi: Sequence[int]) -> BDD:
        """Return the BDD of ``lo[j] <= vectors[j] <= hi[j]`` for every `j`: an integer box.

        O(total width) nodes: one `range` per vector, conjoined from the bottom level up.
        """
        vecs = self._vecs("Manager.box", "vectors", vectors)
        lo, hi = list(lo), list(hi)
        if not len(lo) == len(hi) == len(vecs):
            raise ParameterError("Manager.box", "lo", f"needs {len(vecs)} bounds per corner, got {len(lo)} and {len(hi)}")
        parts = sorted(zip(vecs, lo, hi), key=lambda t: -self._bdd.level_of_var(t[0].bits[0]))
        u = self.true
        for vec, a, b in parts:
            u = self.range(vec, a, b) & u
            if u == self.false:
                break
        return u

    def runs(self, vec: BitVector, mask: Any) -> BDD:
        """Return the BDD of ``mask[vec]``, `mask` a 1-D boolean array over ``0..len-1``, as the
        union of one `range` per run of consecutive true entries (codes beyond are false)."""
        (vec,) = self._vecs("Manager.runs", "vec", vec)
        m = np.asarray(mask, dtype=bool).ravel()
        edges = np.diff(np.concatenate([[0], m.view(np.int8), [0]]))
        starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
        u = self.false
        for a, b in zip(starts.tolist(), stops.tolist()):
            u |= self.range(vec, a, b)
        return u

    def valid(self, vec: BitVector) -> BDD:
        """Return the BDD of ``vec <= vec.size - 1``: the codes that are values."""
        (vec,) = self._vecs("Manager.valid", "vec", vec)
        return self.range(vec, 0, vec.size - 1)

    def equal(self, vec_a: BitVector, vec_b: BitVector) -> BDD:
        """Return the BDD of ``vec_a == vec_b`` (bitwise equivalence).

        Raises
        ------
        ParameterError
            If the two vectors have different widths.
        """
        (vec_a,) = self._vecs("Manager.equal", "vec_a", vec_a)
        (vec_b,) = self._vecs("Manager.equal", "vec_b", vec_b)
        if vec_a.width != vec_b.width:
            raise ParameterError("Manager.equal", "vec_b",
                                 f"width {vec_b.width} differs from {vec_a.name!r}'s {vec_a.width}")
        pairs = list(zip(vec_a.bits, vec_b.bits))
        # Conjoin from the bottom level up, so each step only adds nodes above the result.
        pairs.sort(key=lambda p: -max(self._bdd.level_of_var(p[0]), self._bdd.level_of_var(p[1])))
        u = self.true
        for a, b in pairs:
            u = self._bdd.var(a).equiv(self._bdd.var(b)) & u
        return u

