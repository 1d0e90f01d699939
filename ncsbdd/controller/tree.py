"""An exact decision tree over a controller's state coordinates (grid integers).

Axis-aligned splits `x_f <= t` on integer coordinates, grown until every leaf's rows share an
admissible input: the tree answers every row with an input the controller allows there, and
nothing is learnt or approximated (rows outside the table are don't-cares: a split separates
rows only, and a leaf needs an input common to its own rows only). With several admissible
inputs per row (the maximal controller) a node is labelled, for the split search only, by a
greedy cover of its rows by inputs; the greedy split minimizes the weighted entropy of those
labels (ID3/CART) plus the rows each side's best input leaves unserved, so rows that can share
an input are kept together; before that, a split whose two sides are leaves is taken, or one
that splits off a leaf of at least half the rows (`_pure_split`). Each node costs
O(rows x features) through `bincount` over the coordinates' few distinct values, and the
inputs common to a set of rows are an AND of bit masks; no Python loop over rows.

The greedy alone is short-sighted (SCOTS's vehicle: 7,093 nodes). On top of it runs a
lookahead, the pilot method: at each node the greedy's split and the next best few are each
completed into a whole subtree by the greedy, and the split whose subtree has the fewest leaves
is kept, then the same in its children (6,219 nodes). A node's rows are the table's rows in
their bounding box, so the greedy's subtrees are memoized by that box. Grown, the tree is
pruned bottom up: a child that serves all its parent's rows replaces the parent (`_lift`).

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


#: the lookahead (the pilot method): at every node, the greedy's split and the `LOOKAHEAD` next
#: best by its cost are each completed into a subtree by the greedy, and the split whose
#: subtree has the fewest leaves is kept; then the same in its two children, top down. SCOTS's
#: vehicle (48,158 rows): greedy 7,093 nodes; 2 candidates 6,525, 3 6,219, 4 6,115 (with the
#: pruning); 3 cost about 8 times the greedy's work (loop a: 7). 0: the greedy alone.
LOOKAHEAD = 3
#: the lookahead's work at most this many times the greedy's, and at most `LOOKAHEAD_MAX`: it
#: bounds the time on large trees (SENSE's NCS vehicle, 2.4e5 nodes, gets a part of it: 246,083
#: -> 244,177 nodes for 1.26x the greedy's time; the SCOTS vehicle and loop a all of it). The
#: tree is never larger than the greedy's, however little is spent.
LOOKAHEAD_WORK = 10.0
LOOKAHEAD_MAX = 30_000_000
#: a split's work counted as its rows and this many (what a split costs beyond its rows, in
#: numpy calls: about 400 rows' worth)
SPLIT_ROWS = 400


def build_tree(x: np.ndarray, allowed: np.ndarray, names, *, prefer: np.ndarray | None = None,
               keep_options: bool = False, lookahead: int | None = None) -> DecisionTree:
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
    lookahead : int, optional
        Candidate splits completed at each node besides the greedy's (default `LOOKAHEAD`;
        0: the greedy tree).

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
    if not r:
        root = [np.zeros(_words(n_u), dtype=np.uint64)]
    else:
        grower = _Grower(x, allowed, rank_of)
        rows = np.arange(r)
        root = grower.grow(rows)
        k = LOOKAHEAD if lookahead is None else int(lookahead)
        if k > 0:
            grower.budget = grower.work + min(LOOKAHEAD_WORK * grower.work, LOOKAHEAD_MAX)
            root = grower.improve(rows, root, k)
        root = _lift(root, x, grower.masks, rows)
    feature, threshold, right, opts = _flatten(root, order, n_u)
    return DecisionTree(tuple(names), np.array(feature, dtype=np.int64), np.array(threshold, dtype=np.int64),
                        np.array(right, dtype=np.int64), opts if keep_options else None)


# ---- the inputs of a row as bits: a leaf's common inputs are an AND ----------------------------

def _words(n_u: int) -> int:
    return max(1, -(-n_u // 64))


def _pack(allowed: np.ndarray) -> np.ndarray:
    """(R, n_u) booleans as (R, words) uint64, input `u` at bit `u % 64` of word `u // 64`."""
    r, n_u = allowed.shape
    w = _words(n_u)
    bits = np.zeros((r, w * 64), dtype=bool)
    bits[:, :n_u] = allowed
    return np.packbits(bits.reshape(r, w, 64), axis=2, bitorder="little").view("<u8").reshape(r, w)


def _unpack(mask: np.ndarray, n_u: int) -> np.ndarray:
    return np.unpackbits(np.ascontiguousarray(mask, dtype="<u8").view(np.uint8), bitorder="little")[:n_u] > 0


# ---- growing: the greedy, and the lookahead that completes each candidate by it -----------------
#
# A subtree in nested lists: a leaf `[mask]` (the inputs common to its rows, as bits), an inner
# node `[feature, threshold, left, right, leaves, work]` (work: what growing it cost the greedy).

def _leaves(node) -> int:
    return 1 if len(node) == 1 else node[4]


def _work(node) -> int:
    return 0 if len(node) == 1 else node[5]


def _inner(f: int, t: int, a, b, work: int):
    return [f, t, a, b, _leaves(a) + _leaves(b), work + _work(a) + _work(b)]


class _Grower:
    """The greedy split of a node's rows, its completion into a subtree, and the lookahead."""

    def __init__(self, x: np.ndarray, allowed: np.ndarray, rank_of: np.ndarray):
        self.x, self.n_u, self.rank_of = x, allowed.shape[1], rank_of
        self.masks = _pack(allowed)
        c = np.arange(x.shape[0] + 1, dtype=float)
        self.xlogx = c * np.log(np.maximum(c, 1.0))  # c log c of every count a node can have
        self.budget, self.work = 0.0, 0
        self.memo: dict = {}

    def grow(self, rows: np.ndarray, limit: float = np.inf):
        """The greedy subtree of `rows`, or None once it has more than `limit` leaves."""
        common = np.bitwise_and.reduce(self.masks[rows], axis=0)
        if common.any():
            return [common]
        if limit < 2:
            return None
        xr = self.x[rows]
        # the rows of a node are the table's rows in their bounding box: the box names them
        key = (*xr.min(axis=0).tolist(), *xr.max(axis=0).tolist())
        done = self.memo.get(key)
        if done is not None:
            if isinstance(done, int):  # more leaves than `done` (a grow stopped at that limit)
                if limit <= done:
                    return None
            else:
                return done if done[4] <= limit else None
        work = rows.size + SPLIT_ROWS
        self.work += work
        lay = _layout(xr)
        f, t = (_pure_split(xr, self.masks[rows], lay)
                or _best_split(xr, self.masks[rows], self.n_u, self.rank_of, self.xlogx, lay))
        left = xr[:, f] <= t
        a = self.grow(rows[left], limit - 1)
        b = None if a is None else self.grow(rows[~left], limit - _leaves(a))
        if b is None:
            self.memo[key] = int(limit) if not isinstance(done, int) or limit > done else done
            return None
        node = _inner(f, t, a, b, work)
        self.memo[key] = node
        return node

    def improve(self, rows: np.ndarray, node, k: int):
        """`node` (the greedy subtree of `rows`), where a candidate split completed by the greedy
        has fewer leaves, replaced by it; then the same below, top down (never more leaves)."""
        if len(node) == 1 or self.work >= self.budget:
            return node
        xr = self.x[rows]
        # the candidates cost about the greedy's subtree each: tried where the budget has that
        if self.work + k * node[5] <= self.budget:
            self.work += 2 * (rows.size + SPLIT_ROWS)  # their search: a greedy split's twice
            for f, t in _candidates(xr, self.masks[rows], self.n_u, self.rank_of, self.xlogx,
                                    k):
                if (f, t) == (node[0], node[1]):
                    continue
                left = xr[:, f] <= t
                a = self.grow(rows[left], node[4] - 2)
                b = None if a is None else self.grow(rows[~left], node[4] - 1 - _leaves(a))
                if b is not None:
                    node = _inner(f, t, a, b, rows.size + SPLIT_ROWS)
        left = xr[:, node[0]] <= node[1]
        a, b = self.improve(rows[left], node[2], k), self.improve(rows[~left], node[3], k)
        return _inner(node[0], node[1], a, b, rows.size + SPLIT_ROWS)


# ---- pruning: a subtree that serves its parent's rows replaces the parent ----------------------

#: the largest child tried in place of its parent (the bound keeps the walks short on trees of
#: 10^5 nodes; 0: no pruning)
LIFT_MAX = 63


def _serves(node, x: np.ndarray, masks: np.ndarray, rows: np.ndarray) -> bool:
    """Whether `node`, walked by `rows`, leaves every leaf an input admissible at all the rows
    reaching it (then each leaf keeps those inputs only)."""
    narrowed, stack = [], [(node, rows)]
    while stack:
        nd, rw = stack.pop()
        if len(nd) == 1:
            common = nd[0] & np.bitwise_and.reduce(masks[rw], axis=0)
            if not common.any():
                return False
            narrowed.append((nd, common))
            continue
        left = x[rw, nd[0]] <= nd[1]
        stack += [(nd[2], rw[left]), (nd[3], rw[~left])]
    for nd, common in narrowed:
        nd[0] = common
    return True


def _lift(node, x: np.ndarray, masks: np.ndarray, rows: np.ndarray):
    """Bottom up: an inner node is replaced by its smaller child where that child, as a tree,
    serves all the node's rows (the leaves may narrow their inputs to do so; the tree stays
    exact). The greedy grows splits a child's own splits make needless."""
    if len(node) == 1:
        return node
    left = x[rows, node[0]] <= node[1]
    a, b = _lift(node[2], x, masks, rows[left]), _lift(node[3], x, masks, rows[~left])
    for child in sorted((a, b), key=_leaves):
        if 2 * _leaves(child) - 1 <= LIFT_MAX and _serves(child, x, masks, rows):
            return child
    return _inner(node[0], node[1], a, b, 0)


def _flatten(node, order: np.ndarray, n_u: int):
    """Nested lists to preorder arrays; a leaf answers its most preferred input."""
    feature, threshold, right, options = [], [], [], []
    stack = [(node, -1)]
    while stack:
        nd, parent = stack.pop()
        i = len(feature)
        if parent >= 0:
            right[parent] = i
        if len(nd) == 1:
            opts = _unpack(nd[0], n_u)
            feature.append(LEAF); threshold.append(int(order[np.argmax(opts[order])]) if opts.any() else 0)
            right.append(0); options.append(opts)
            continue
        feature.append(nd[0]); threshold.append(nd[1]); right.append(0); options.append(np.zeros(n_u, bool))
        stack += [(nd[3], i), (nd[2], -1)]
    return feature, threshold, right, np.array(options, dtype=bool).reshape(-1, n_u)


# ---- the split -------------------------------------------------------------------------------

#: a node of this many rows or more counts its rows per distinct input set (`_patterns`)
PATTERN_ROWS = 2048


def _unpack_rows(masks: np.ndarray, n_u: int) -> np.ndarray:
    """(R, words) uint64 back to (R, n_u) booleans."""
    bits = np.unpackbits(np.ascontiguousarray(masks, dtype="<u8").view(np.uint8), axis=1, bitorder="little")
    return bits[:, :n_u] > 0


def _patterns(masks: np.ndarray, n_u: int):
    """The distinct input sets of a node's rows: `(bits (P, n_u) bool, inverse (R,))`."""
    if masks.shape[1] == 1:
        pats, inverse = np.unique(masks[:, 0], return_inverse=True)
        pats = pats[:, None]
    else:
        pats, inverse = np.unique(masks, axis=0, return_inverse=True)
    return _unpack_rows(pats, n_u), inverse.ravel()


def _cover_labels(bits: np.ndarray, per: np.ndarray, rank_of: np.ndarray) -> np.ndarray:
    """Each input set's label (`bits` (P, n_u), `per` rows of each): a greedy cover of the
    node's rows by inputs (the input admissible at the most rows not yet labelled, ties by
    preference, then the next), so rows that can share an input get the same label."""
    label = np.empty(bits.shape[0], dtype=np.int64)
    todo = np.arange(bits.shape[0])
    while todo.size:
        u = int(np.argmax((per[todo] @ bits[todo]) * (rank_of.size + 1) - rank_of))
        took = bits[todo, u]
        label[todo[took]] = u
        todo = todo[~took]
    return label


#: a side that is a leaf (its rows share an input) is split off when it holds this share of the rows
PEEL = 0.5
_ALL = np.uint64(0xFFFF_FFFF_FFFF_FFFF)


def _layout(x: np.ndarray):
    """A node's coordinates laid out for all coordinates at once: `lo` (F,), the widest range
    `wmax`, and each row's key `f * wmax + x_f - lo_f` (R, F)."""
    lo = x.min(axis=0)
    wmax = int((x.max(axis=0) - lo).max()) + 1
    return lo, wmax, (x - lo) + np.arange(x.shape[1]) * wmax


def _pure_split(x: np.ndarray, masks: np.ndarray, lay=None) -> tuple[int, int] | None:
    """A split whose two sides are leaves, else one whose leaf side holds at least `PEEL` of
    the rows (the largest such), else None: per coordinate, the inputs common to all rows up to
    each value and from it on (AND over the rows grouped by value, all coordinates at once)."""
    n, nf = x.shape
    lo, wmax, key = lay or _layout(x)
    if wmax < 2:
        return None
    k = key.ravel()
    common = np.full((nf * wmax, masks.shape[1]), _ALL, dtype=np.uint64)  # per (coordinate, value)
    np.bitwise_and.at(common, k, np.repeat(masks, nf, axis=0))
    common = common.reshape(nf, wmax, -1)
    count = np.bincount(k, minlength=nf * wmax).reshape(nf, wmax)
    n_left = np.cumsum(count, axis=1)[:, :-1]  # rows with x_f <= lo_f + j
    valid = (count[:, :-1] > 0) & (n_left < n)  # a threshold at a value some row has, both sides non-empty
    left = valid & (np.bitwise_and.accumulate(common, axis=1)[:, :-1] != 0).any(axis=2)
    right = valid & (np.bitwise_and.accumulate(common[:, ::-1], axis=1)[:, ::-1][:, 1:] != 0).any(axis=2)
    both = left & right
    if both.any():  # the first coordinate that has such splits, the middle one
        f = int(np.argmax(both.any(axis=1)))
        j = np.flatnonzero(both[f])
        return f, int(lo[f] + j[j.size // 2])
    # the largest leaf side: per coordinate the last left split that is a leaf, the first right one
    size = np.stack([np.where(left, n_left, 0).max(axis=1), np.where(right, n - n_left, 0).max(axis=1)], axis=1)
    best = int(np.argmax(size))  # ties to the first coordinate, the left side first
    f, side = divmod(best, 2)
    if not size[f, side] or size[f, side] < PEEL * n:
        return None
    j = np.flatnonzero(right[f])[0] if side else np.flatnonzero(left[f])[-1]
    return f, int(lo[f] + j)


def _split_costs(x: np.ndarray, masks: np.ndarray, n_u: int, rank_of: np.ndarray, xlogx: np.ndarray, lay=None):
    """`(cost, lo)`: the cost (F, wmax - 1) of each split `x_f <= lo_f + j` (inf where a side
    is empty or no row has that value), all coordinates at once.

    The cost is the weighted entropy of the cover labels (`_cover_labels`) plus, per side,
    the rows that its single best input does not serve (in bits): the entropy keeps label
    regions together, the second term rewards a side that is nearly a leaf. Measured on SCOTS's
    vehicle: 7,371 nodes, against 7,821 (entropy alone) and 7,955 (MaxFreq labels); 7,269
    with `_pure_split` first. `xlogx[c]` is c log c.
    """
    n, nf = x.shape
    lo, wmax, key = lay or _layout(x)
    if n < PATTERN_ROWS:  # per row
        sub = _unpack_rows(masks, n_u)
        labels, label = np.unique(_cover_labels(sub, np.ones(n, dtype=np.int64), rank_of), return_inverse=True)
        n_l = labels.size
        # per (coordinate, value): rows of each label, rows admitting each input
        counts = np.bincount((key * n_l + label[:, None]).ravel(), minlength=nf * wmax * n_l).reshape(nf, wmax, n_l)
        rows, inputs = np.nonzero(sub)
        admit = np.bincount((key[rows] * n_u + inputs[:, None]).ravel(),
                            minlength=nf * wmax * n_u).reshape(nf, wmax, n_u)
    else:  # per distinct input set: the same counts, from far fewer items
        bits, inverse = _patterns(masks, n_u)
        n_p = bits.shape[0]
        per_value = np.bincount((key * n_p + inverse[:, None]).ravel(), minlength=nf * wmax * n_p)
        per_value = per_value.reshape(nf * wmax, n_p).astype(float)  # counts: exact in floats (BLAS)
        labels, label = np.unique(_cover_labels(bits, np.bincount(inverse, minlength=n_p), rank_of),
                                  return_inverse=True)
        n_l = labels.size
        onehot = np.zeros((n_p, n_l))
        onehot[np.arange(n_p), label] = 1.0
        counts = np.rint(per_value @ onehot).astype(np.int64).reshape(nf, wmax, n_l)
        admit = np.rint(per_value @ bits.astype(float)).astype(np.int64).reshape(nf, wmax, n_u)
    left = np.cumsum(counts, axis=1)[:, :-1]  # the side x_f <= lo_f + j
    right = counts.sum(axis=1, keepdims=True) - left
    a_left = np.cumsum(admit, axis=1)[:, :-1]
    a_right = admit.sum(axis=1, keepdims=True) - a_left
    n_left = left.sum(axis=2)
    n_right = n - n_left
    entropy = xlogx[n_left] - xlogx[left].sum(axis=2) + xlogx[n_right] - xlogx[right].sum(axis=2)
    unserved = (n_left - a_left.max(axis=2)) + (n_right - a_right.max(axis=2))
    valid = (counts[:, :-1].sum(axis=2) > 0) & (n_right > 0)
    return np.where(valid, entropy + np.log(2) * unserved, np.inf), lo


def _best_split(x: np.ndarray, masks: np.ndarray, n_u: int, rank_of: np.ndarray, xlogx: np.ndarray, lay=None):
    """The split `(feature, threshold)` of least `_split_costs` cost (ties to the first
    coordinate, then the smallest threshold)."""
    cost, lo = _split_costs(x, masks, n_u, rank_of, xlogx, lay)
    best = (np.inf, -1, -1)
    for f in range(cost.shape[0]):
        j = int(np.argmin(cost[f])) if cost.shape[1] else 0
        if cost.shape[1] and cost[f, j] < best[0] - 1e-9:
            best = (float(cost[f, j]), f, int(lo[f] + j))
    if best[1] < 0:  # distinct rows always differ somewhere; equal rows with no common input do not
        raise ParameterError("build_tree", "x", "two rows with the same coordinates allow no common input")
    return best[1], best[2]


def _candidates(x: np.ndarray, masks: np.ndarray, n_u: int, rank_of: np.ndarray, xlogx: np.ndarray,
                k: int) -> list:
    """The splits the lookahead completes: `_pure_split`'s, and the `k` of least cost."""
    lay = _layout(x)
    pure = _pure_split(x, masks, lay)
    cost, lo = _split_costs(x, masks, n_u, rank_of, xlogx, lay)
    flat = cost.ravel()
    best = np.argsort(flat, kind="stable")[:k]
    f, j = np.divmod(best[np.isfinite(flat[best])], max(cost.shape[1], 1))
    out = [(int(a), int(lo[a] + b)) for a, b in zip(f, j)]
    return ([pure] if pure and pure not in out else []) + out
