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


def write(path: str | os.PathLike, var_order: Sequence[str], vectors: Sequence[BitVector],
          root_names: Sequence[str], level: np.ndarray, low: np.ndarray, low_neg: np.ndarray,
          high: np.ndarray, high_neg: np.ndarray, root_index: np.ndarray,
          root_neg: np.ndarray) -> None:
    """Save a node table to `path` (exactly there: no ``.npz`` is appended).

    Parameters
    ----------
    path : str or path-like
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


def read(path: str | os.PathLike, owner: str = "Manager.load") -> Saved:
    """Read and check a file written by `write`.

    Raises
    ------
    ParameterError
        (from `owner`, parameter ``path``) If the file cannot be read, is not of format
        `FORMAT_VERSION`, lacks an array, or its vector table is inconsistent.
    """
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise ParameterError(owner, "path", f"cannot read {os.fspath(path)!r}: {exc}") from exc
    version = int(data.get("format_version", -1))
    if version != FORMAT_VERSION:
        raise ParameterError(owner, "path", f"format_version {version}, expected {FORMAT_VERSION}")
    try:
        return _parse(data, owner)
    except KeyError as exc:
        raise ParameterError(owner, "path", f"not a complete dump: no array {exc}") from None


def _parse(data: dict[str, np.ndarray], owner: str) -> Saved:
    order = [str(s) for s in data["var_order"]]
    saved_bits = [str(s) for s in data["vector_bits"]]
    vecs, pos = [], 0
    for name, size in zip((str(s) for s in data["vector_names"]), data["vector_sizes"].tolist()):
        v = BitVector(name, int(size))
        if list(v.bits) != saved_bits[pos:pos + v.width]:
            raise ParameterError(owner, "path", f"corrupt vector table at {name!r}")
        pos += v.width
        vecs.append(v)
    if set(order) != set(saved_bits):
        raise ParameterError(owner, "path", "var_order and the vector table disagree")
    columns = ("node_var", "node_low", "node_low_neg", "node_high", "node_high_neg")
    nodes = list(zip(*(data[c].tolist()[1:] for c in columns)))
    roots = [(str(name), idx, neg) for name, idx, neg in
             zip(data["root_names"].tolist(), data["root_index"].tolist(), data["root_neg"].tolist())]
    return Saved(order, vecs, nodes, roots)
