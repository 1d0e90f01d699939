"""Labels of specification states (DESIGN.md section 5): closed sets of points in state space.

A state of a specification carries a *label*, a closed set of points on the automaton's
coordinates (a subset of the plant's states, named in `coords`):

- `PointLabel`: the points within `spec_precision` (infinity norm) of one point;
- `BoxLabel`: the points of a box, minus some *avoid* boxes, and, when given, where
  conditions `g(x) >= 0` hold (a *predicate set*, DESIGN.md Sec. 4c; the games decide a
  box against them soundly, `ncsbdd.growth.labels`).

Both answer alike: `contains(points, spec_precision)`, `distance(points)` (how far points are
from the label, the closed-loop simulation's *deviation*), `is_point`, and `to_dict()`, whose
inverse is `label_from_dict` (the format controllers are saved with).

Labels are tested with an absolute tolerance of `TOLERANCE` (1e-9), so that a grid point
computed as `8*0.1 = 0.8000000000000002` lies in `[-0.8, 0.8]`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Union

import numpy as np

from ..errors import SpecError
from ..expr import Binary, Call, Expr, Num, Unary, Var
from ..tolerance import LABEL_TOL

__all__ = ["TOLERANCE", "Label", "PointLabel", "BoxLabel", "label_from_dict", "SpecWarning", "WHERE_AT"]

#: how a box is tested against a label's where conditions: "box" (soundly, over the whole
#: box: interval arithmetic) or "centre" (at the box's centre only: SCOTS's way, whose
#: conditions carry their own margins)
WHERE_AT = ("box", "centre")

#: absolute tolerance of every label test (`tolerance.LABEL_TOL`)
TOLERANCE = LABEL_TOL


class SpecWarning(UserWarning):
    """A specification that is well formed but probably not what was meant."""


def _floats(values, what: str) -> tuple[float, ...]:
    """`values` (a number or a sequence of numbers) as a non-empty tuple of floats."""
    try:
        array = np.atleast_1d(np.asarray(values, dtype=float))
    except (TypeError, ValueError):
        raise SpecError(f"{what}: expected numbers, got {values!r}") from None
    if array.ndim != 1 or array.size == 0:
        raise SpecError(f"{what}: expected a number or a flat sequence of numbers, got {values!r}")
    if np.isnan(array).any():
        raise SpecError(f"{what}: NaN in {values!r}")
    return tuple(float(v) for v in array)


def _as_points(points, dim: int, owner: str) -> np.ndarray:
    """`points` as an array of shape (M, dim); a flat array is read as M points of `dim`."""
    array = np.asarray(points, dtype=float)
    if array.ndim == 1:
        if array.size % dim:
            raise SpecError(f"{owner}: {array.size} numbers do not make points of dimension {dim}")
        array = array.reshape(-1, dim)
    if array.ndim != 2 or array.shape[1] != dim:
        raise SpecError(f"{owner}: points must have shape (M, {dim}), got {array.shape}")
    return array


@dataclass(frozen=True)
class PointLabel:
    """The points within `spec_precision` of `point` in the infinity norm.

    Parameters
    ----------
    point : tuple of float
        The point, one coordinate per coordinate of the automaton.
    """

    point: tuple[float, ...]

    def __post_init__(self):
        point = _floats(self.point, "PointLabel: point")
        if not all(math.isfinite(v) for v in point):
            raise SpecError(f"PointLabel: point must be finite, got {point}")
        object.__setattr__(self, "point", point)

    @property
    def dim(self) -> int:
        """Number of coordinates."""
        return len(self.point)

    def contains(self, points, spec_precision: float = 0.0) -> np.ndarray:
        """Which of `points` satisfy the label.

        Parameters
        ----------
        points : array_like, shape (M, dim)
            Points on the automaton's coordinates.
        spec_precision : float
            The radius theta_s (DESIGN.md section 5), at least 0.

        Returns
        -------
        numpy.ndarray of bool, shape (M,)
            ``max_i |x_i - q_i| <= spec_precision + 1e-9``.
        """
        if not spec_precision >= 0.0:
            raise SpecError(f"PointLabel: spec_precision must be >= 0, got {spec_precision}")
        return self.distance(points) <= spec_precision + TOLERANCE

    @property
    def is_point(self) -> bool:
        """True: a point label (satisfied within `spec_precision` of `point`)."""
        return True

    def distance(self, points) -> np.ndarray:
        """Infinity-norm distance of each of `points` to `point`.

        Parameters
        ----------
        points : array_like, shape (M, dim)
            Points on the automaton's coordinates.

        Returns
        -------
        numpy.ndarray of float, shape (M,)
            ``max_i |x_i - q_i|``; the label holds where it is at most `spec_precision`.
        """
        array = _as_points(points, self.dim, "PointLabel")
        return np.max(np.abs(array - np.asarray(self.point)), axis=1)

    def to_dict(self) -> dict:
        """``{"point": [...]}``, JSON-ready; `label_from_dict` reads it back."""
        return {"point": list(self.point)}


@dataclass(frozen=True)
class BoxLabel:
    """The closed box ``[lo, hi]`` minus the closed boxes of `avoid`.

    Parameters
    ----------
    lo, hi : tuple of float
        Corners of the box; entries may be infinite.
    avoid : tuple of (lo, hi) pairs
        Boxes removed from the label (each closed, tested with the same tolerance, so a
        point within 1e-9 of an avoid box is excluded).
    where : tuple of Expr
        Conditions `g >= 0` over the coordinates named `names` (a predicate set: the label is
        the box minus the avoid boxes where every condition holds).
    names : tuple of str
        The coordinates' names, in order, as `where` reads them (needed with `where`).
    where_at : {"box", "centre"}
        How a box (a cell) is tested against `where` (`WHERE_AT`): inside when every
        condition holds on the whole box, by interval arithmetic ("box"), or at its centre
        ("centre", SCOTS's convention).
    """

    lo: tuple[float, ...]
    hi: tuple[float, ...]
    avoid: tuple[tuple[tuple[float, ...], tuple[float, ...]], ...] = ()
    where: tuple[Expr, ...] = ()
    names: tuple[str, ...] = ()
    where_at: str = "box"

    def __post_init__(self):
        lo, hi = _floats(self.lo, "BoxLabel: lo"), _floats(self.hi, "BoxLabel: hi")
        where = tuple(self.where)
        if where:
            names = tuple(self.names)
            if len(names) != len(lo):
                raise SpecError(f"BoxLabel: where conditions need one name per coordinate "
                                f"({len(lo)}), got {names!r}")
            for g in where:
                if not isinstance(g, Expr):
                    raise SpecError(f"BoxLabel: a where condition must be an Expr (g >= 0), got {g!r}")
                unknown = sorted(g.names() - set(names))
                if unknown:
                    raise SpecError(f"BoxLabel: a where condition reads {', '.join(unknown)}; "
                                    f"expected the label's coordinates ({', '.join(names)})")
            if self.where_at not in WHERE_AT:
                raise SpecError(f"BoxLabel: where_at must be one of {WHERE_AT}, got {self.where_at!r}")
            object.__setattr__(self, "names", names)
        object.__setattr__(self, "where", where)
        _check_box(lo, hi, "BoxLabel")
        avoid = []
        for i, pair in enumerate(self.avoid):
            try:
                a_lo, a_hi = pair
            except (TypeError, ValueError):
                raise SpecError(f"BoxLabel: avoid[{i}] must be a pair (lo, hi), got {pair!r}") from None
            a_lo, a_hi = _floats(a_lo, f"BoxLabel: avoid[{i}] lo"), _floats(a_hi, f"BoxLabel: avoid[{i}] hi")
            if len(a_lo) != len(lo):
                raise SpecError(f"BoxLabel: avoid[{i}] has dimension {len(a_lo)}, expected {len(lo)}")
            _check_box(a_lo, a_hi, f"BoxLabel: avoid[{i}]")
            avoid.append((a_lo, a_hi))
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)
        object.__setattr__(self, "avoid", tuple(avoid))

    @property
    def dim(self) -> int:
        """Number of coordinates."""
        return len(self.lo)

    def contains(self, points, spec_precision: float = 0.0) -> np.ndarray:
        """Which of `points` lie in the box and in none of the avoid boxes.

        Parameters
        ----------
        points : array_like, shape (M, dim)
            Points on the automaton's coordinates.
        spec_precision : float
            Ignored: a box is its own precision (DESIGN.md section 5). Accepted so that all
            labels are called alike.

        Returns
        -------
        numpy.ndarray of bool, shape (M,)
            ``lo - 1e-9 <= x <= hi + 1e-9`` and, for every avoid box,
            not ``a_lo - 1e-9 <= x <= a_hi + 1e-9``, and every where condition
            ``g(x) >= -1e-9`` at the point itself (a point is its own centre: a
            ``where_at = "centre"`` condition written for cells, with margins of its own, may
            fail at a true state of a cell that satisfies it at its centre).
        """
        array = _as_points(points, self.dim, "BoxLabel")
        inside = _in_box(array, self.lo, self.hi)
        for a_lo, a_hi in self.avoid:
            inside &= ~_in_box(array, a_lo, a_hi)
        if self.where:
            inside &= self.conditions_hold(array)
        return inside

    def conditions_hold(self, points: np.ndarray) -> np.ndarray:
        """Where every `where` condition holds at `points` (M, dim), within the tolerance."""
        env = {name: points[:, i] for i, name in enumerate(self.names)}
        ok = np.ones(points.shape[0], dtype=bool)
        with np.errstate(all="ignore"):
            for g in self.where:
                ok &= np.broadcast_to(g.evaluate(env), ok.shape) >= -TOLERANCE
        return ok

    @property
    def is_point(self) -> bool:
        """False: a box label (its own precision)."""
        return False

    def distance(self, points) -> np.ndarray:
        """Infinity-norm distance of each of `points` to the label.

        Parameters
        ----------
        points : array_like, shape (M, dim)
            Points on the automaton's coordinates.

        Returns
        -------
        numpy.ndarray of float, shape (M,)
            0 inside the label; outside the box, the distance to it
            (``max_i max(lo_i - x_i, x_i - hi_i, 0)``); inside an avoid box (with the
            tolerance of `contains`), the larger of that and the distance to the avoid box's
            boundary (``min_i min(x_i - a_lo_i, a_hi_i - x_i)``, 0 on the boundary).
        """
        array = _as_points(points, self.dim, "BoxLabel")
        lo, hi = np.asarray(self.lo), np.asarray(self.hi)
        out = np.maximum(np.maximum(lo - array, array - hi), 0.0).max(axis=1)
        for a_lo, a_hi in self.avoid:
            a_lo, a_hi = np.asarray(a_lo), np.asarray(a_hi)
            depth = np.minimum(array - a_lo, a_hi - array).min(axis=1)
            out = np.where(_in_box(array, a_lo, a_hi), np.maximum(out, np.maximum(depth, 0.0)), out)
        return out

    def to_dict(self) -> dict:
        """``{"lo": [...], "hi": [...], "avoid": [[lo, hi], ...]}``, JSON-ready (infinite
        corners stay floats); `label_from_dict` reads it back."""
        out = {"lo": list(self.lo), "hi": list(self.hi),
               "avoid": [[list(a_lo), list(a_hi)] for a_lo, a_hi in self.avoid]}
        if self.where:
            out.update(where=[_expr_data(g) for g in self.where], names=list(self.names),
                       where_at=self.where_at)
        return out


def _expr_data(e: Expr) -> list:
    """An expression as nested JSON lists (`_expr_from_data` reads it back)."""
    if isinstance(e, Num):
        return ["num", e.value]
    if isinstance(e, Var):
        return ["var", e.name]
    if isinstance(e, Unary):
        return ["neg", _expr_data(e.arg)]
    if isinstance(e, Binary):
        return [e.op, _expr_data(e.left), _expr_data(e.right)]
    return ["call", e.fn, *(_expr_data(a) for a in e.args)]


def _expr_from_data(data) -> Expr:
    try:
        kind = data[0]
        if kind == "num":
            return Num(float(data[1]))
        if kind == "var":
            return Var(str(data[1]))
        if kind == "neg":
            return Unary("-", _expr_from_data(data[1]))
        if kind == "call":
            return Call(str(data[1]), tuple(_expr_from_data(a) for a in data[2:]))
        if kind in ("+", "-", "*", "/", "^"):
            return Binary(kind, _expr_from_data(data[1]), _expr_from_data(data[2]))
    except (TypeError, ValueError, IndexError):
        pass
    raise SpecError(f"label_from_dict: not an expression: {data!r}")


Label = Union[PointLabel, BoxLabel]


def label_from_dict(data: dict) -> Label:
    """The label that `to_dict` wrote: ``{"point": [...]}`` or ``{"lo", "hi", "avoid"}``.

    Parameters
    ----------
    data : dict
        ``{"point": [...]}`` for a `PointLabel`; ``{"lo": [...], "hi": [...], "avoid":
        [[lo, hi], ...]}`` for a `BoxLabel` (``avoid`` may be left out).

    Returns
    -------
    PointLabel or BoxLabel

    Raises
    ------
    SpecError
        Neither form, or values the label refuses.
    """
    if not isinstance(data, dict):
        raise SpecError(f"label_from_dict: expected a dict, got {type(data).__name__}")
    if "point" in data:
        return PointLabel(tuple(data["point"]))
    if "lo" in data and "hi" in data:
        avoid = tuple((tuple(lo), tuple(hi)) for lo, hi in data.get("avoid", ()))
        where = tuple(_expr_from_data(g) for g in data.get("where", ()))
        return BoxLabel(tuple(data["lo"]), tuple(data["hi"]), avoid, where,
                        tuple(data.get("names", ())), data.get("where_at", "box"))
    raise SpecError("label_from_dict: expected {'point': [...]} or {'lo': [...], 'hi': [...], "
                    f"'avoid': [...]}}, got the keys {sorted(data)}")


def _check_box(lo: tuple[float, ...], hi: tuple[float, ...], owner: str) -> None:
    if len(lo) != len(hi):
        raise SpecError(f"{owner}: lo has {len(lo)} coordinates, hi has {len(hi)}")
    for i, (a, b) in enumerate(zip(lo, hi)):
        if a > b:
            raise SpecError(f"{owner}: coordinate {i}: lo = {a} exceeds hi = {b}")


def _in_box(points: np.ndarray, lo, hi) -> np.ndarray:
    lo, hi = np.asarray(lo) - TOLERANCE, np.asarray(hi) + TOLERANCE
    return np.all((points >= lo) & (points <= hi), axis=1)
