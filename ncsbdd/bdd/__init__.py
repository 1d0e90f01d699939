"""Bit-vector BDDs over the ``dd`` package.

Everything else in ncsbdd speaks of bit vectors (`BitVector`) and of sets of integer tuples;
this package turns those into BDDs and back, in bulk, with numpy.  Its modules:

- `vector`: `BitVector`, a finite-domain variable and its binary encoding (no BDDs);
- `manager`: `Manager`, the one module of ncsbdd that imports ``dd`` (backend choice, variable
  order, predicates, quantifiers, bulk construction and read-back, save and load);
- `dump`: the ``.npz`` layout of saved BDDs (array layout, version check, vector table, node
  renumbering; pure numpy);
- `rows`: integer tuples as bit strings and bit strings as a reduced node table, and back
  (pure numpy);
- `count`: exact model counting over a node table (pure numpy).
"""

from .dump import FORMAT_VERSION
from .manager import BDD, Manager
from .vector import BitVector

__all__ = ["BDD", "BitVector", "Manager", "FORMAT_VERSION"]
