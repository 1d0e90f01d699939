"""The ``.npz`` layout of saved BDDs: pure numpy.

`write` stores a node table (as `Manager` reads it from the backend) with the variable order
and the vector table; `read` checks a file and gives back a `Saved`, from which `Manager.load`
creates the nodes.  Nothing here knows of ``dd``.

Arrays
------
``format_version``; ``var_order`` (bit names by level); ``vector_names``, ``vector_sizes``,
``vector_bits`` (all bits, vector after vector); the node table ``node_var`` (index into
``var_order``; -1 for the constant true node 0), ``node_low``, ``node_low_neg``,
``node_high``, ``node_high_neg``, with children before parents; and ``root_names``,
``root_index``, ``root_neg``.  The complement flags make a file portable between backends.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from .vector import BitVector

__all__ = ["FORMAT_VERSION", "Saved", "write", "read"]

#: Version of the ``.npz`` layout written by `write`.
FORMAT_VERSION = 1


def write(path, var_order: Sequence[str], vectors: Sequence[BitVector],
          root_names: Sequence[str], level: np.ndarray, low: np.ndarray, low_neg: np.ndarray,
          high: np.ndarray, high_neg: np.ndarray, root_index: np.ndarray,
          root_neg: np.ndarray) -> None:
    """Save a node table to `path` (exactly there: no ``.npz`` is appended).

    Parameters
    ----------
    path : str, path-like or binary file object
    var_order : sequence of str
        All bit names, by level (top first).
    vectors : sequence of BitVector
        The declared vectors, in declaration order.
    root_names : sequence of str
        The names of the saved BDDs, one per entry of `root_index`.
    level, low, low_neg, high, high_neg, root_index, root_neg : numpy.ndarray
        The node table of `Manager._node_table`: per node its level (-1 for the constant true
        node 0) and its child edges as (node index, complemented); per root its node and flag.
    """
    # Renumber so children come before parents (deeper level first; the constant stays 0),
    # letting `read`'s caller build in one forward pass.
    key = np.where(level < 0, np.iinfo(np.int64).max, level)
    perm = np.argsort(-key, kind="stable")
    new = np.empty_like(perm)
    new[perm] = np.arange(perm.size)
    arrays = dict(
        format_version=np.int64(FORMAT_VERSION),
        var_order=np.array(list(var_order), dtype=str),
        vector_names=np.array([v.name for v in vectors], dtype=str),
        vector_sizes=np.array([v.size for v in vectors], dtype=np.int64),
        vector_bits=np.array([b for v in vectors for b in v.bits], dtype=str),
        node_var=level[perm],  # level == index into var_order
        node_low=new[low[perm]],
        node_low_neg=low_neg[perm],
        node_high=new[high[perm]],
        node_high_neg=high_neg[perm],
        root_names=np.array(list(root_names), dtype=str),
        root_index=new[root_index],
        root_neg=root_neg,
    )
    if hasattr(path, "write"):  # a file object (`ncsbdd.store` hashes the bytes before writing them)
        np.savez_compressed(path, **arrays)
        return
    with open(path, "wb") as f:
        np.savez_compressed(f, **arrays)


@dataclass(frozen=True)
class Saved:
    """The content of a dump, checked for consistency.

    Attributes
    ----------
    var_order : list of str
        The bit names by level (top first).
    vectors : list of BitVector
        The saved vectors, in their declaration order.
    nodes : list of (int, int, bool, int, bool)
        ``(var, low, low_neg, high, high_neg)`` of nodes ``1, 2, ...`` (node 0 is the constant
        true), children before parents; ``var`` indexes `var_order`.
    roots : list of (str, int, bool)
        ``(name, node, negated)`` per saved BDD.
    """

    var_order: list[str]
    vectors: list[BitVector]
    nodes: list[tuple[int, int, bool, int, bool]]
    roots: list[tuple[str, int, bool]]


def read(path, owner: str = "Manager.load") -> Saved:
    """Read and check a file written by `write` (a path or a binary file object).

    Every array is checked for its dtype, shape and range, and the node table for the order
    `write` gives it (children before parents, at deeper levels), so a file that is not a dump
    is refused rather than read into wrong functions, and `Manager.load` does one `ite` per
    node on the saved order.

    Raises
    ------
    ParameterError
        (from `owner`, parameter ``path``) If the file cannot be read, is not of format
        `FORMAT_VERSION`, lacks an array, or an array is inconsistent.
    """
    where = repr(os.fspath(path)) if isinstance(path, (str, os.PathLike)) else "the dump"
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except Exception as exc:  # noqa: BLE001  whatever numpy or zipfile says of a file that is no archive
        raise ParameterError(owner, "path", f"cannot read {where}: {type(exc).__name__}: {exc}") from None
    version = data.get("format_version")
    if version is None or version.shape != () or version.dtype.kind not in "iu" or int(version) != FORMAT_VERSION:
        raise ParameterError(owner, "path", f"format_version {version}, expected {FORMAT_VERSION}")
    missing = [k for k in _COLUMNS if k not in data]
    if missing:
        raise ParameterError(owner, "path", f"not a complete dump: no array {missing[0]!r}")
    return _parse(data, owner)


#: each array of a dump: dtype kinds, and the name of its length ("" for any)
_COLUMNS = {"var_order": ("U", "bits"), "vector_names": ("U", "vectors"), "vector_sizes": ("iu", "vectors"),
            "vector_bits": ("U", "bits"), "node_var": ("iu", "nodes"), "node_low": ("iu", "nodes"),
            "node_low_neg": ("b", "nodes"), "node_high": ("iu", "nodes"), "node_high_neg": ("b", "nodes"),
            "root_names": ("U", "roots"), "root_index": ("iu", "roots"), "root_neg": ("b", "roots")}


def _parse(data: dict[str, np.ndarray], owner: str) -> Saved:
    def bad(why: str):
        raise ParameterError(owner, "path", why)

    lengths: dict[str, int] = {}
    for name, (kinds, length) in _COLUMNS.items():
        arr = data[name]
        if arr.ndim != 1 or arr.dtype.kind not in kinds:
            bad(f"array {name!r} is {arr.dtype} of shape {arr.shape}, expected a vector of kind {kinds!r}")
        if lengths.setdefault(length, arr.size) != arr.size:
            bad(f"array {name!r} has {arr.size} entries, its sibling arrays {lengths[length]}")
    order = [str(s) for s in data["var_order"]]
    saved_bits = [str(s) for s in data["vector_bits"]]
    sizes = data["vector_sizes"].astype(np.int64)
    if len(set(order)) != len(order) or set(order) != set(saved_bits):
        bad("var_order and the vector table disagree")
    if sizes.size and (sizes.min() < 1 or sizes.max() >= 1 << 62):
        bad("a vector size is out of range")
    vecs, pos = [], 0
    for name, size in zip((str(s) for s in data["vector_names"]), sizes.tolist()):
        v = BitVector(name, int(size))
        if list(v.bits) != saved_bits[pos:pos + v.width]:
            bad(f"corrupt vector table at {name!r}")
        pos += v.width
        vecs.append(v)
    if pos != len(saved_bits) or len({v.name for v in vecs}) != len(vecs):
        bad("corrupt vector table: bits left over or a vector named twice")
    var = data["node_var"].astype(np.int64)
    low, high = data["node_low"].astype(np.int64), data["node_high"].astype(np.int64)
    m = var.size
    if m < 1 or var[0] != -1:
        bad("the node table does not start with the constant node")
    at = np.arange(1, m)
    if ((var[1:] < 0) | (var[1:] >= len(order))).any():
        bad("a node's variable is out of range")
    if ((low[1:] < 0) | (low[1:] >= at) | (high[1:] < 0) | (high[1:] >= at)).any():
        bad("a node's child is not an earlier node")
    child_var = np.where(var[np.concatenate([low[1:], high[1:]])] < 0, len(order),
                         var[np.concatenate([low[1:], high[1:]])])
    if (child_var <= np.concatenate([var[1:], var[1:]])).any():
        bad("a node's child is not at a deeper level")
    root_index = data["root_index"].astype(np.int64)
    if ((root_index < 0) | (root_index >= m)).any():
        bad("a root is not a node of the table")
    names = [str(s) for s in data["root_names"]]
    if len(set(names)) != len(names):
        bad("a root is named twice")
    columns = (var, low, data["node_low_neg"], high, data["node_high_neg"])
    nodes = list(zip(*(c.tolist()[1:] for c in columns)))
    roots = list(zip(names, root_index.tolist(), data["root_neg"].tolist()))
    return Saved(order, vecs, nodes, roots)
