"""Rows of integer tuples as bit strings, and bit strings as a reduced node table: pure numpy.

A row of values of some bit vectors becomes a bit string in level order (the ``r``-th bit by
level is bit ``63 - r % 64`` of word ``r // 64``, so sorting the uint64 words lexicographically
sorts the rows in level order).  `_reduce` turns sorted unique bit strings into the node table
of their BDD, bottom level first; `_expand` walks a node table back into bit strings, and
`_decode` turns those into rows of values.  The `Manager` creates and reads the nodes in the
backend; nothing here knows of ``dd``.
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..errors import NcsbddError, ParameterError
from .vector import BitVector

_MASK32 = np.uint64(0xFFFFFFFF)
#: levels of at most this many nodes are deduplicated by one sort, the larger by dense tables
SMALL_LEVEL = 512
#: rows x bits up to this are reduced by a walk over their trie (`_reduce_few`): each numpy level
#: of `_reduce` costs tens of microseconds, whatever its size; the walk recurses once per bit, so
#: rows of more than `WALK_BITS` bits go level by level
FEW_BITS = 1024
WALK_BITS = 256


def _clz64(x: np.ndarray) -> np.ndarray:
    """Leading zeros of nonzero uint64 values, exact: the float64 exponent is the bit length, or
    one more where rounding reached the next power of two (then corrected)."""
    x = np.asarray(x, dtype=np.uint64)
    length = np.minimum(np.frexp(x.astype(np.float64))[1], 64).astype(np.uint64)
    length -= (x >> (length - np.uint64(1))) == 0
    return 64 - length.astype(np.int64)



def _as_int(owner: str, param: str, x: Any) -> int:
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)):
        raise ParameterError(owner, param, f"must be an integer, got {x!r}")
    return int(x)


def _int_matrix(owner: str, param: str, values: Any, k: int) -> np.ndarray:
    a = np.asarray(values)
    if a.ndim == 1 and k == 1:
        a = a.reshape(-1, 1)
    if a.ndim == 2 and a.shape[0] == 0 and a.shape[1] in (0, k):
        return np.zeros((0, k), dtype=np.int64)
    if a.size == 0 and a.ndim == 1:
        return np.zeros((0, k), dtype=np.int64)
    if a.ndim != 2 or a.shape[1] != k:
        raise ParameterError(owner, param, f"must have shape (M, {k}), got {a.shape}")
    if a.dtype == bool or not np.issubdtype(a.dtype, np.integer):
        raise ParameterError(owner, param, f"must hold integers, got dtype {a.dtype}")
    if a.dtype == np.uint64 and a.size and a.max() > np.iinfo(np.int64).max:
        raise ParameterError(owner, param, "holds values beyond int64")
    return a.astype(np.int64, copy=False)



def _runs(vecs: Sequence[BitVector], layout, offsets: Sequence[int]):
    """The layout's bits grouped in runs `(vector, word, shift, mask, target shift)`: consecutive
    level positions in one word that are consecutive bits of one vector, moved with one shift;
    the run lands at `target shift` of a packed key whose vector `j` starts at bit `offsets[j]`
    (offsets 0: of the vector's value)."""
    runs = []
    for r, (j, b, _) in enumerate(layout):
        target = offsets[j] + vecs[j].width - 1 - b  # the bit's place in the packed key
        src = 63 - r % 64
        last = runs[-1] if runs else None
        if last and last[0] == r // 64 and last[4] == j and last[1] == src + 1 and last[3] == target + 1:
            runs[-1] = (last[0], src, last[2] + 1, target, j)
        else:
            runs.append((r // 64, src, 1, target, j))
    return [(j, w, np.uint64(src), np.uint64((1 << size) - 1), np.uint64(target)) for w, src, size, target, j in runs]


def _encode(vals: np.ndarray, vecs: Sequence[BitVector], layout, n: int) -> np.ndarray:
    """Rows of values (M, len(vecs)) as bit strings in level order, packed in uint64 words.

    ``layout`` lists the bits by level as ``(vector column, bit index, bit name)``.
    """
    # Column r of the bit string (r-th bit by level) goes to word r // 64, bit 63 - r % 64,
    # so sorting the words lexicographically sorts the rows in level order.
    nwords = (n + 63) // 64
    words = np.zeros((vals.shape[0], nwords), dtype=np.uint64)
    cols = [vals[:, j].astype(np.uint64) for j in range(len(vecs))]
    for j, w, src, mask, target in _runs(vecs, layout, [0] * len(vecs)):
        words[:, w] |= ((cols[j] >> target) & mask) << src
    return words


def _unique_rows(words: np.ndarray) -> np.ndarray:
    """Sort rows of uint64 words lexicographically and drop duplicates."""
    if words.shape[1] == 1:  # sort + neighbour test: faster than np.unique's hashing here
        s = np.sort(words[:, 0])
        keep = np.ones(s.size, dtype=bool)
        keep[1:] = s[1:] != s[:-1]
        return s[keep][:, None]
    s = words[np.lexsort(words.T[::-1])]
    keep = np.ones(s.shape[0], dtype=bool)
    keep[1:] = np.any(s[1:] != s[:-1], axis=1)
    return s[keep]


def _dedup(lo, hi, node, ids, next_id: int, i: int, levels, lows, highs) -> int:
    """Create the distinct nodes `(lo, hi)` among `node` at level `i` (one numpy.unique), set
    their groups' ids; returns the next free id."""
    if not node.any():
        return next_id
    key = (lo[node].astype(np.uint64) << np.uint64(32)) | hi[node].astype(np.uint64)
    uk, inv = np.unique(key, return_inverse=True)
    ids[node] = next_id + inv.reshape(-1)
    levels.append(np.full(uk.size, i, dtype=np.int64))
    lows.append((uk >> np.uint64(32)).astype(np.int64))
    highs.append((uk & _MASK32).astype(np.int64))
    return next_id + uk.size


def walks(m: int, n: int) -> bool:
    """Whether `m` rows of `n` bits are reduced by the trie walk (`_reduce_few`)."""
    return m * n <= FEW_BITS and n <= WALK_BITS


def _reduce(words: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Reduce sorted unique bit strings to a BDD node table, children before parents.

    Returns ``(level, low, high, root)``: per new node its bit position and child ids, in
    creation order; ids 0 and 1 are false and true, node ``i`` of the table has id ``i + 2``.
    Up to `FEW_BITS` rows x bits (of `WALK_BITS` at most) by `_reduce_few`, more level by level
    from the bottom.
    """
    m = words.shape[0]
    if walks(m, n):
        return _reduce_few(words, n)
    # fd[r]: the first bit where row r differs from row r - 1 (-1 for row 0).  Rows sharing a
    # prefix of length i are consecutive, and a new prefix group of length i starts at r iff
    # fd[r] < i, so fd alone gives the trie level by level.
    fd = np.full(m, -1, dtype=np.int64)
    if m > 1:
        x = words[1:] ^ words[:-1]
        wi = np.argmax(x != 0, axis=1)
        xv = x[np.arange(m - 1), wi]
        fd[1:] = wi * 64 + _clz64(xv)
    start = np.arange(m)          # first row of each prefix group (length i + 1)
    ids = np.ones(m, dtype=np.int64)  # the group's subfunction: all full rows are "true"
    levels, lows, highs = [], [], []
    next_id = 2
    one = np.uint64(1)
    cols = [np.ascontiguousarray(words[:, w]) for w in range(words.shape[1])]
    for i in range(n - 1, -1, -1):
        # the groups of prefix length i, by their first child group; a second child follows
        # it, with bit i set (the rows are sorted)
        first = np.flatnonzero(fd[start] < i)
        bit = ((cols[i // 64][start[first]] >> np.uint64(63 - i % 64)) & one).astype(bool)
        pair = np.empty(first.size, dtype=bool)
        pair[:-1] = first[1:] - first[:-1] == 2
        pair[-1] = start.size - first[-1] == 2
        head = ids[first]
        lo = np.where(bit, 0, head)
        hi = np.where(bit, head, 0)
        hi[pair] = ids[first[pair] + 1]
        start = start[first]
        ids = lo.copy()  # where lo == hi the node is its child (a don't-care bit)
        if first.size <= SMALL_LEVEL:  # few nodes: one numpy.unique costs less than the tables
            next_id = _dedup(lo, hi, lo != hi, ids, next_id, i, levels, lows, highs)
        else:
            # Nodes with one false child are the bulk on sparse sets; they are deduplicated by
            # their child id in a dense table (no sort).  The rest go through numpy.unique.
            for side, child, other in ((0, lo, hi), (1, hi, lo)):
                one_sided = other == 0
                if not one_sided.any():
                    continue
                c = child[one_sided]
                present = np.zeros(next_id, dtype=bool)
                present[c] = True
                uc = np.flatnonzero(present)
                local = np.empty(next_id, dtype=np.int64)
                local[uc] = np.arange(uc.size)
                ids[one_sided] = next_id + local[c]
                levels.append(np.full(uc.size, i, dtype=np.int64))
                zero = np.zeros(uc.size, dtype=np.int64)
                lows.append(zero if side else uc)
                highs.append(uc if side else zero)
                next_id += uc.size
            next_id = _dedup(lo, hi, (lo != hi) & (lo != 0) & (hi != 0), ids, next_id, i, levels, lows, highs)
        if next_id >= 1 << 32:
            raise NcsbddError("from_tuples: more than 2**32 nodes")
    cat = (lambda xs: np.concatenate(xs) if xs else np.zeros(0, dtype=np.int64))
    return cat(levels), cat(lows), cat(highs), int(ids[0])


def _reduce_few(words: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """`_reduce` for a few rows: the trie of the rows (as Python ints, the top level the most
    significant bit) walked depth first, a node made once per `(level, low, high)`."""
    shift = 64 * words.shape[1] - n
    rows = [sum(w << (64 * k) for k, w in enumerate(reversed(r))) >> shift for r in words.tolist()]
    unique: dict[tuple[int, int, int], int] = {}  # (level, low, high) -> id, in creation order

    def node(lo: int, hi: int, i: int) -> int:
        """The id of the subfunction below bit `i` of `rows[lo:hi]` (they share bits `< i`)."""
        if i == n:
            return 1
        bit = 1 << (n - 1 - i)
        split = bisect.bisect_left(rows, (rows[lo] >> (n - i) << (n - i)) | bit, lo, hi)  # first with bit i
        low = node(lo, split, i + 1) if split > lo else 0
        high = node(split, hi, i + 1) if split < hi else 0
        if low == high:  # a don't-care bit
            return low
        return unique.setdefault((i, low, high), len(unique) + 2)

    root = node(0, len(rows), 0)
    table = np.array(list(unique), dtype=np.int64).reshape(-1, 3)
    return table[:, 0].copy(), table[:, 1].copy(), table[:, 2].copy(), root


def _expand(rank: np.ndarray, lo_i: np.ndarray, lo_n: np.ndarray, hi_i: np.ndarray,
            hi_n: np.ndarray, root_idx: np.ndarray, root_neg: np.ndarray, n: int) -> np.ndarray:
    """The satisfying bit strings of a node table's root, packed in uint64 words as `_encode`.

    ``rank`` is each node's bit position (``n`` for the constant true node 0); edges are
    (node index, complemented).  The paths are expanded level by level, top down: a path at a
    node of this level splits into its low and high children, a path that skips the level is
    doubled.
    """
    nwords = max(1, (n + 63) // 64)
    node = root_idx.copy()
    pol = root_neg.copy()  # True: the path's function is the node's negation
    words = np.zeros((1, nwords), dtype=np.uint64)
    one = np.uint64(1)
    for p in range(n):
        at = rank[node] == p
        skip = ~at
        na, pa, wa = node[at], pol[at], words[at]
        l_node, l_pol = lo_i[na], pa ^ lo_n[na]
        h_node, h_pol = hi_i[na], pa ^ hi_n[na]
        keep_l = ~((l_node == 0) & l_pol)  # drop edges to false
        keep_h = ~((h_node == 0) & h_pol)
        ns, ps, ws = node[skip], pol[skip], words[skip]
        w1 = np.concatenate([ws, wa[keep_h]])
        w1[:, p // 64] |= one << np.uint64(63 - p % 64)
        node = np.concatenate([ns, l_node[keep_l], ns, h_node[keep_h]])
        pol = np.concatenate([ps, l_pol[keep_l], ps, h_pol[keep_h]])
        words = np.concatenate([ws, wa[keep_l], w1])
    if node.size and (np.any(node != 0) or np.any(pol)):
        raise NcsbddError("to_tuples: inconsistent node table")  # cannot happen
    return words


def _value(words: np.ndarray, runs, j: int) -> np.ndarray:
    """The values (uint64) of vector `j`, from `_runs` with offsets 0."""
    col = np.zeros(words.shape[0], dtype=np.uint64)
    for jj, w, src, mask, target in runs:
        if jj == j:
            col |= ((words[:, w] >> src) & mask) << target
    return col


def _decode(words: np.ndarray, vecs: Sequence[BitVector], layout) -> np.ndarray:
    """Bit strings in level order back to rows of values, sorted lexicographically."""
    k = len(vecs)
    widths = [v.width for v in vecs]
    if sum(widths) <= 63:  # one packed key per row: its order is the rows' lexicographic order
        offsets = np.cumsum([0, *widths[::-1]])[:-1][::-1]  # the first vector most significant
        key = np.zeros(words.shape[0], dtype=np.uint64)
        for _, w, src, mask, target in _runs(vecs, layout, offsets):
            key |= ((words[:, w] >> src) & mask) << target
        key.sort()
        out = np.empty((words.shape[0], k), dtype=np.int64)
        for j in range(k):
            out[:, j] = (key >> np.uint64(offsets[j])) & np.uint64((1 << widths[j]) - 1)
        return out
    runs = _runs(vecs, layout, [0] * k)
    out = np.stack([_value(words, runs, j) for j in range(k)], axis=1).astype(np.int64)
    return out[np.lexsort(out.T[::-1])]


#: paths advanced together by `_expand_flat`: its memory beside the output is a few arrays of
#: this many entries per level still to walk
FLAT_CHUNK = 1 << 19
#: `_expand_flat` enumerates the subfunctions below its cut level once if their assignments
#: number at most this many
SUFFIX_LIMIT = 1 << 20


def _walk(lo_e, hi_e, rank, weights, p: int, stop: int, edge, val, origin):
    """Paths `(edge, partial index, origin)` from level `p` down to level `stop`, in pieces of
    at most `2 * FLAT_CHUNK`, depth first: yields the pieces at `stop` (their edges at nodes of
    rank `>= stop`)."""
    false = 1  # the constant true node (index 0), complemented
    stack = [(p, edge, val, origin)]
    while stack:
        p, edge, val, origin = stack.pop()
        while p < stop:
            if edge.size > FLAT_CHUNK:  # the rest waits on the stack, walked after this piece
                stack.append((p, edge[FLAT_CHUNK:], val[FLAT_CHUNK:], origin[FLAT_CHUNK:]))
                edge, val, origin = edge[:FLAT_CHUNK], val[:FLAT_CHUNK], origin[:FLAT_CHUNK]
            node, pol = edge >> 1, edge & 1
            w = weights[p]
            at = rank[node] == p
            if at.all():  # every path branches here
                le, he = lo_e[node] ^ pol, hi_e[node] ^ pol
                kl, kh = le != false, he != false
                edge = np.concatenate([le[kl], he[kh]])
                val = np.concatenate([val[kl], val[kh] + w])
                origin = np.concatenate([origin[kl], origin[kh]])
            else:  # the paths below this level take both values of its bit
                na, pa, va, oa = node[at], pol[at], val[at], origin[at]
                le, he = lo_e[na] ^ pa, hi_e[na] ^ pa
                kl, kh = le != false, he != false
                skip = ~at
                es, vs, os_ = edge[skip], val[skip], origin[skip]
                edge = np.concatenate([es, le[kl], es, he[kh]])
                val = np.concatenate([vs, va[kl], vs + w, va[kh] + w])
                origin = np.concatenate([os_, oa[kl], os_, oa[kh]])
            p += 1
        yield edge, val, origin


def _cut(rank, lo_e, hi_e, root_e, n: int):
    """The highest level `c` whose subfunctions (the edges that paths cross it at) have at most
    `SUFFIX_LIMIT` assignments over the bits `c..n-1` in all, and those edges (level `n`: the
    true edge alone). Counts in float64: an estimate is all the choice needs."""
    m = rank.size
    er = rank[np.arange(2 * m) >> 1].astype(np.int64)  # each edge's rank
    cnt = np.zeros(2 * m)  # assignments of each edge's function over the bits from its rank
    cnt[0] = 1.0
    order = np.argsort(rank, kind="stable")
    bounds = np.searchsorted(rank[order], np.arange(n + 1))
    pow2 = np.exp2(np.arange(n + 1, dtype=np.float64))
    for r in range(n - 1, -1, -1):
        nodes = order[bounds[r]:bounds[r + 1]]
        lo, hi = lo_e[nodes], hi_e[nodes]
        v = cnt[lo] * pow2[er[lo] - r - 1] + cnt[hi] * pow2[er[hi] - r - 1]
        cnt[2 * nodes], cnt[2 * nodes + 1] = v, pow2[n - r] - v
    # an edge is crossed at the levels between its highest reachable parent and its node
    top = np.full(2 * m, n + 1, dtype=np.int64)
    top[root_e] = -1
    for r in range(n):
        nodes = order[bounds[r]:bounds[r + 1]]
        for pol in (0, 1):
            reached = nodes[top[2 * nodes + pol] <= n]
            for child in (lo_e[reached] ^ pol, hi_e[reached] ^ pol):
                child = child[top[child] > n]
                top[child] = r
    top[1] = n + 1  # paths to false are dropped
    best = n
    for c in range(n - 1, -1, -1):
        sel = (top < c) & (er >= c)
        if float(np.sum(cnt[sel] * pow2[er[sel] - c])) > SUFFIX_LIMIT:
            break
        best = c
    return best, np.flatnonzero((top < best) & (er >= best))


def _expand_flat(rank: np.ndarray, lo_i: np.ndarray, lo_n: np.ndarray, hi_i: np.ndarray,
                 hi_n: np.ndarray, root_idx: np.ndarray, root_neg: np.ndarray,
                 weights: np.ndarray, total: int) -> np.ndarray:
    """The satisfying assignments of a node table's root (as `_expand`) as flat indices, sorted:
    the index of a path is the sum of ``weights[r]`` over its bits ``r`` (by level) that are set.

    A path is a node edge (``2 * node + complemented``) and its partial index. The subfunctions
    below a cut level (`_cut`) are enumerated once, each to its own list of partial indices; the
    paths above it are walked level by level in pieces (`_walk`), and each piece that reaches the
    cut is joined to its edge's list (a ragged gather) straight into one array of `total`
    entries (the count of the assignments), sorted in place: no bit strings, no per-level copy
    of every path.
    """
    n = len(weights)
    out = np.empty(total, dtype=np.int64)
    if not total:
        return out
    edge_dtype = np.int32 if 2 * rank.size + 2 < 2 ** 31 else np.int64
    lo_e = ((lo_i.astype(np.int64) << 1) | lo_n).astype(edge_dtype)
    hi_e = ((hi_i.astype(np.int64) << 1) | hi_n).astype(edge_dtype)
    rank = rank.astype(np.int32)
    root_e = ((root_idx.astype(np.int64) << 1) | root_neg).astype(edge_dtype)
    cut, cand = _cut(rank, lo_e, hi_e, root_e, n)
    pieces = list(_walk(lo_e, hi_e, rank, weights, cut, n, cand.astype(edge_dtype),
                        np.zeros(cand.size, np.int64), np.arange(cand.size)))
    if any(np.any(e != 0) for e, _, _ in pieces):
        raise NcsbddError("to_indices: inconsistent node table")  # cannot happen
    origin = np.concatenate([o for _, _, o in pieces])
    suffix = np.concatenate([v for _, v, _ in pieces])[np.argsort(origin, kind="stable")]
    size = np.bincount(origin, minlength=cand.size)
    start = np.cumsum(size) - size
    lookup = np.full(2 * rank.size, -1, dtype=np.int64)
    lookup[cand] = np.arange(cand.size)
    del pieces, origin
    filled = 0
    for edge, val, _ in _walk(lo_e, hi_e, rank, weights, 0, cut, root_e, np.zeros(root_e.size, np.int64),
                              np.zeros(root_e.size, np.int64)):
        o = lookup[edge]
        if np.any(o < 0):
            raise NcsbddError("to_indices: inconsistent node table")  # cannot happen
        c = size[o]
        ends = np.cumsum(c)
        cuts = [0, *np.searchsorted(ends, np.arange(FLAT_CHUNK * 8, int(ends[-1]) if ends.size else 0,
                                                    FLAT_CHUNK * 8), side="right").tolist(), o.size]
        for a, b in zip(cuts, cuts[1:]):  # the gathers in parts of about 8 pieces' size
            if a == b:
                continue
            cc = c[a:b]
            m = int(cc.sum())
            if filled + m > total:
                raise NcsbddError("to_indices: more assignments than counted")  # cannot happen
            part = out[filled:filled + m]
            offs = np.cumsum(cc) - cc
            np.add(np.repeat(start[o[a:b]] - offs, cc), np.arange(m), out=part)
            np.take(suffix, part, out=part)
            part += np.repeat(val[a:b], cc)
            filled += m
    if filled != total:
        raise NcsbddError("to_indices: fewer assignments than counted")  # cannot happen
    out.sort()
    return out


def flat_weights(vecs: Sequence[BitVector], layout) -> np.ndarray:
    """What each bit of `layout` (by level) adds to the mixed-radix index of the values of
    `vecs` (the first vector most significant, radices the vectors' sizes)."""
    radix = np.ones(len(vecs), dtype=object)
    for j in range(len(vecs) - 2, -1, -1):
        radix[j] = radix[j + 1] * vecs[j + 1].size
    weights = [radix[j] << (vecs[j].width - 1 - b) for j, b, _ in layout]
    if sum(weights) > 2 ** 63 - 1:  # every code of every vector, valid or not
        raise ParameterError("Manager.to_indices", "vectors", "their flat indices exceed int64")
    return np.array(weights, dtype=np.int64)
