"""An exact decision tree over a controller's state coordinates (grid integers).

Axis-aligned splits `x_f <= t` on integer coordinates, grown until every leaf's rows share an
admissible input: the tree answers every row with an input the controller allows there, and
nothing is learnt or approximated (rows outside the table are don't-cares). With several
admissible inputs per row (the maximal controller) a node is labelled, for the split search
only, by a greedy cover of its rows by inputs; the split minimizes the weighted entropy of
those labels (ID3/CART) plus the rows each side's best input leaves unserved, so rows that
can share an input are kept together; before that, a split whose two sides are leaves is
taken, or one that splits off a leaf of at least half the rows (`_pure_split`). Each node costs
O(rows x features) through `bincount` over the coordinates' few distinct values; no Python
loop over rows. Grown, the tree is pruned bottom up: a child that serves all its parent's rows
replaces the parent (`_lift`).

The nodes are laid out in preorder: an inner node's left child (`x_f <= t`) is the next node,
its right child is `right[i]`; the generated C and Python walk the same arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError

__all__ = ["DecisionTree", "build_tree"]

#: `feature` of a leaf
LEAF = -1


@dataclass(frozen=True, repr=False)
class DecisionTree:
    """A decision tree in preorder.

    Attributes
    ----------
    names : tuple of str
        The coordinates, in column order.
    feature : ndarray (K,)
        Split coordinate of each node, `LEAF` (-1) at a leaf.
    threshold : ndarray (K,)
        Inner node: go left when `x[feature] <= threshold`. Leaf: its input (flat index).
    right : ndarray (K,)
        Inner node: index of its right child (the left child is the next node); 0 at a leaf.
    options : ndarray of bool (K, n_u) or None
        At a leaf, every input admissible at all its rows (with `keep_options`).
    """

    names: tuple
    feature: np.ndarray
    threshold: np.ndarray
    right: np.ndarray
    options: np.ndarray | None = None

    def __repr__(self) -> str:
        return f"DecisionTree(nodes={self.nodes:,}, leaves={self.leaves:,}, depth={self.depth})"

    @property
    def nodes(self) -> int:
        """Inner nodes and leaves."""
        return int(self.feature.size)

    @property
    def leaves(self) -> int:
        return int(np.sum(self.feature == LEAF))

    @property
    def inner(self) -> int:
        return self.nodes - self.leaves

    @property
    def depth(self) -> int:
        """Edges on the longest root-to-leaf path."""
        depth = np.zeros(self.nodes, dtype=np.int64)
        for i in np.flatnonzero(self.feature != LEAF):  # preorder: parents before children
            depth[i + 1] = depth[self.right[i]] = depth[i] + 1
        return int(depth.max()) if self.nodes else 0

    @property
    def nbytes(self) -> int:
        """Bytes of the three arrays at the narrowest integer types (what the C code holds)."""
        return sum(self.nodes * _width(a) for a in (self.feature, self.threshold, self.right))

    def predict(self, x: np.ndarray) -> np.ndarray:
        """The leaf input at each row of `x` (M, features), walked for all rows at once."""
        x = np.asarray(x, dtype=np.int64)
        node = np.zeros(x.shape[0], dtype=np.int64)
        live = np.arange(x.shape[0])
        while live.size:
            f = self.feature[node[live]]
            inner = f != LEAF
            live = live[inner]
            i, f = node[live], f[inner]
            left = x[live, f] <= self.threshold[i]
            node[live] = np.where(left, i + 1, self.right[i])
        return self.threshold[node]

    def to_dict(self) -> dict:
        """The tree as JSON-ready lists."""
        out = {"names": list(self.names), "feature": self.feature.tolist(), "threshold": self.threshold.tolist(),
               "right": self.right.tolist(), "nodes": self.nodes, "leaves": self.leaves, "depth": self.depth}
        if self.options is not None:
            out["options"] = [np.flatnonzero(o).tolist() if f == LEAF else []
                              for f, o in zip(self.feature.tolist(), self.options)]
        return out

    @classmethod
    def from_dict(cls, d: dict, n_u: int | None = None) -> "DecisionTree":
        options = None
        if "options" in d and n_u is not None:
            options = np.zeros((len(d["feature"]), n_u), dtype=bool)
            for i, opts in enumerate(d["options"]):
                options[i, opts] = True
        return cls(tuple(d["names"]), np.array(d["feature"], dtype=np.int64),
                   np.array(d["threshold"], dtype=np.int64), np.array(d["right"], dtype=np.int64), options)


def _width(a: np.ndarray) -> int:
    """Bytes per element of the narrowest C integer type holding `a`."""
    lo, hi = (int(a.min()), int(a.max())) if a.size else (0, 0)
    for nbytes in (1, 2, 4):
        if -(1 << (8 * nbytes - 1)) <= lo and hi < (1 << (8 * nbytes - 1)):
            return nbytes
    return 8


def _xlogx(c: np.ndarray) -> np.ndarray:
    c = c.astype(float)
    return np.where(c > 0, c * np.log(np.where(c > 0, c, 1.0)), 0.0)


def build_tree(x: np.ndarray, allowed: np.ndarray, names, *, prefer: np.ndarray | None = None,
               keep_options: bool = False) -> DecisionTree:
    """Grow the exact tree of `allowed` over the coordinates `x`.

    Parameters
    ----------
    x : ndarray of int (R, F)
        Each row's coordinates, integers from 0 (distinct rows: the table's states).
    allowed : ndarray of bool (R, n_u)
        The admissible inputs at each row (one per row for a determinized controller).
    names : sequence of str
        The F coordinates' names.
    prefer : ndarray (n_u,), optional
        Where a leaf has several inputs in common, it answers the one of least `prefer`
        (ties to the smallest index); default: the input admissible at the most rows.
    keep_options : bool
        Keep every common input of each leaf (`DecisionTree.options`).

    Returns
    -------
    DecisionTree
        Exact: at every row, its leaf's input is admissible.
    """
    x = np.asarray(x, dtype=np.int64)
    allowed = np.asarray(allowed, dtype=bool)
    r, n_u = allowed.shape
    if x.shape[0] != r or x.ndim != 2:
        raise ParameterError("build_tree", "x", f"expected ({r}, F) coordinates, got {x.shape}")
    if r and not allowed.any(axis=1).all():
        raise ParameterError("build_tree", "allowed", "a row allows no input")
    if r and x.min() < 0:
        raise ParameterError("build_tree", "x", "coordinates must be integers from 0")
    if prefer is None:
        prefer = -allowed.sum(axis=0)
    order = np.lexsort((np.arange(n_u), np.asarray(prefer, dtype=float)))  # preference order of inputs
    rank_of = np.empty(n_u, dtype=np.int64)
    rank_of[order] = np.arange(n_u)
    feature, threshold, right, options = [], [], [], []
    stack = [(np.arange(r), -1)]  # (rows, parent whose right child this is, or -1)
    while stack:
        rows, parent = stack.pop()
        node = len(feature)
        if parent >= 0:
            right[parent] = node
        if not rows.size:  # only an empty table reaches here
            feature.append(LEAF); threshold.append(0); right.append(0); options.append(np.zeros(n_u, bool))
            continue
        sub = allowed[rows]
        common = sub.all(axis=0)
        if common.any():
            feature.append(LEAF)
            threshold.append(int(order[np.argmax(common[order])]))
            right.append(0)
            options.append(common)
            continue
        f, t = _pure_split(x[rows], sub) or _best_split(x[rows], sub, rank_of)
        feature.append(f); threshold.append(t); right.append(0); options.append(None)
        left = x[rows, f] <= t
        # pushed right first: the left child is popped next, so it is the next node (preorder)
        stack.append((rows[~left], node))
        stack.append((rows[left], -1))
    opts = np.zeros((len(feature), n_u), dtype=bool)
    for i, o in enumerate(options):
        if o is not None:
            opts[i] = o
    nested = _lift(_nest(feature, threshold, right, opts), x, allowed, np.arange(r)) if r else None
    if nested is not None:
        feature, threshold, right, opts = _flatten(nested, order, n_u)
    return DecisionTree(tuple(names), np.array(feature, dtype=np.int64), np.array(threshold, dtype=np.int64),
                        np.array(right, dtype=np.int64), opts if keep_options else None)


# ---- pruning: a subtree that serves its parent's rows replaces the parent ----------------------

#: the largest child tried in place of its parent (the vehicle's lifts are 49 nodes at most; the
#: bound keeps the walks short on trees of 10^5 nodes)
LIFT_MAX = 63


def _nest(feature, threshold, right, options):
    """The preorder arrays as nested lists: `[f, t, left, right]`, a leaf `[options]`."""
    def node(i):
        if feature[i] == LEAF:
            return [options[i].copy()]
        return [int(feature[i]), int(threshold[i]), node(i + 1), node(int(right[i]))]
    return node(0)


def _size(node) -> int:
    return 1 if len(node) == 1 else 1 + _size(node[2]) + _size(node[3])


def _serves(node, x: np.ndarray, allowed: np.ndarray, rows: np.ndarray) -> bool:
    """Whether `node`, walked by `rows`, leaves every leaf an input admissible at all the rows
    reaching it (then each leaf keeps those inputs only)."""
    narrowed, stack = [], [(node, rows)]
    while stack:
        nd, rw = stack.pop()
        if len(nd) == 1:
            common = nd[0] & allowed[rw].all(axis=0)
            if not common.any():
                return False
            narrowed.append((nd, common))
            continue
        left = x[rw, nd[0]] <= nd[1]
        stack += [(nd[2], rw[left]), (nd[3], rw[~left])]
    for nd, common in narrowed:
        nd[0] = common
    return True


def _lift(node, x: np.ndarray, allowed: np.ndarray, rows: np.ndarray):
    """Bottom up: an inner node is replaced by its smaller child where that child, as a tree,
    serves all the node's rows (the leaves may narrow their inputs to do so; the tree stays
    exact). The greedy grows splits a child's own splits make needless; SCOTS's vehicle:
    7,269 -> 7,093 nodes."""
    if len(node) == 1:
        return node
    left = x[rows, node[0]] <= node[1]
    node = [node[0], node[1], _lift(node[2], x, allowed, rows[left]), _lift(node[3], x, allowed, rows[~left])]
    for child in sorted(node[2:], key=_size):
        if _size(child) <= LIFT_MAX and _serves(child, x, allowed, rows):
            return child
    return node


def _flatten(node, order: np.ndarray, n_u: int):
    """Nested lists back to preorder arrays; a leaf answers its most preferred input."""
    feature, threshold, right, options = [], [], [], []
    stack = [(node, -1)]
    while stack:
        nd, parent = stack.pop()
        i = len(feature)
        if parent >= 0:
            right[parent] = i
        if len(nd) == 1:
            feature.append(LEAF); threshold.append(int(order[np.argmax(nd[0][order])])); right.append(0)
            options.append(nd[0])
            continue
        feature.append(nd[0]); threshold.append(nd[1]); right.append(0); options.append(np.zeros(n_u, bool))
        stack += [(nd[3], i), (nd[2], -1)]
    return feature, threshold, right, np.array(options, dtype=bool).reshape(-1, n_u)


def _cover_labels(sub: np.ndarray, rank_of: np.ndarray) -> np.ndarray:
    """Each row's label: a greedy cover of the node's rows by inputs (the input admissible at
    the most rows not yet labelled, ties by preference, then the next), so rows that can share
    an input get the same label."""
    label = np.empty(sub.shape[0], dtype=np.int64)
    todo = np.arange(sub.shape[0])
    while todo.size:
        u = int(np.argmax(sub[todo].sum(axis=0) * (rank_of.size + 1) - rank_of))
        took = sub[todo, u]
        label[todo[took]] = u
        todo = todo[~took]
    return label


#: a side that is a leaf (its rows share an input) is split off when it holds this share of the rows
PEEL = 0.5


def _pure_split(x: np.ndarray, sub: np.ndarray) -> tuple[int, int] | None:
    """A split whose two sides are leaves, else one whose leaf side holds at least `PEEL` of
    the rows (the largest such), else None: per coordinate, the inputs common to all rows up to
    each value and from it on (AND over the sorted rows, grouped by value)."""
    n, peel = x.shape[0], None
    for f in range(x.shape[1]):
        v = x[:, f]
        order = np.argsort(v, kind="stable")
        vs = v[order]
        starts = np.flatnonzero(np.r_[True, vs[1:] != vs[:-1]])
        if starts.size < 2:
            continue
        common = np.logical_and.reduceat(sub[order], starts, axis=0)  # per distinct value
        left = np.logical_and.accumulate(common, axis=0)[:-1].any(axis=1)  # x <= that value
        right = np.logical_and.accumulate(common[::-1], axis=0)[::-1][1:].any(axis=1)
        thr, n_left = vs[starts[1:] - 1], starts[1:]
        both = np.flatnonzero(left & right)
        if both.size:
            return f, int(thr[both[both.size // 2]])
        for side, j in ((left, -1), (right, 0)):
            if side.any():
                k = np.flatnonzero(side)[j]
                size = n_left[k] if j else n - n_left[k]
                if size >= PEEL * n and (peel is None or size > peel[0]):
                    peel = (int(size), f, int(thr[k]))
    return None if peel is None else (peel[1], peel[2])


def _best_split(x: np.ndarray, sub: np.ndarray, rank_of: np.ndarray) -> tuple[int, int]:
    """The split `(feature, threshold)` of least cost with both sides non-empty.

    The cost is the weighted entropy of the cover labels (`_cover_labels`) plus, per side,
    the rows that its single best input does not serve (in bits): the entropy keeps label
    regions together, the second term rewards a side that is nearly a leaf. Measured on SCOTS's
    vehicle: 7,371 nodes, against 7,821 (entropy alone) and 7,955 (MaxFreq labels); 7,269
    with `_pure_split` first.
    """
    n_u = sub.shape[1]
    rows, inputs = np.nonzero(sub)
    labels, label = np.unique(_cover_labels(sub, rank_of), return_inverse=True)
    n_l = labels.size
    best = (np.inf, -1, -1)
    for f in range(x.shape[1]):
        v = x[:, f]
        lo, hi = int(v.min()), int(v.max())
        if lo == hi:
            continue
        width = hi - lo + 1
        # per value of the coordinate: rows of each label, rows admitting each input
        counts = np.bincount((v - lo) * n_l + label, minlength=width * n_l).reshape(width, n_l)
        admit = np.bincount((v[rows] - lo) * n_u + inputs, minlength=width * n_u).reshape(width, n_u)
        left = np.cumsum(counts, axis=0)[:-1]  # the side x <= lo + j
        right = left[-1] + counts[-1] - left
        a_left = np.cumsum(admit, axis=0)[:-1]
        a_right = a_left[-1] + admit[-1] - a_left
        n_left, n_right = left.sum(axis=1), right.sum(axis=1)
        entropy = (_xlogx(n_left) - _xlogx(left).sum(axis=1)) + (_xlogx(n_right) - _xlogx(right).sum(axis=1))
        unserved = (n_left - a_left.max(axis=1)) + (n_right - a_right.max(axis=1))
        cost = np.where((n_left > 0) & (n_right > 0), entropy + np.log(2) * unserved, np.inf)
        j = int(np.argmin(cost))
        if cost[j] < best[0] - 1e-9:
            best = (float(cost[j]), f, lo + j)
    if best[1] < 0:  # distinct rows always differ somewhere; equal rows with no common input do not
        raise ParameterError("build_tree", "x", "two rows with the same coordinates allow no common input")
    return best[1], best[2]
