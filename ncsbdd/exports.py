"""Packages whose public names load their modules on first use (PEP 562).

A package's `__init__` that imports every submodule makes each caller pay for all of them:
`ncsbdd synth` on a growth-bound plant would load the concise model's controllers, the closed
loop and the on-the-fly solver it never runs (benchmarks/bench_startup.py). With these hooks a
name is looked up once, on first use, and then bound on the package like an eager import.
"""

from __future__ import annotations

import importlib
from typing import Callable

__all__ = ["lazy_exports"]


def lazy_exports(package: str, table: dict[str, str], namespace: dict) -> tuple[Callable, Callable]:
    """The `__getattr__` and `__dir__` of a package that exports `table` lazily.

    Parameters
    ----------
    package : str
        The package's `__name__`.
    table : dict
        Public name -> the submodule (relative to `package`, no leading dot) that defines it.
    namespace : dict
        The package's `globals()`: a loaded name is bound there, so the next lookup is a plain
        attribute.

    Returns
    -------
    tuple of callable
        `(__getattr__, __dir__)`, to assign at the package's top level. A name outside `table`
        is a submodule (`package.name` works without importing it first), else an
        `AttributeError`.
    """
    def __getattr__(name: str):
        module = table.get(name)
        if module is None:  # a submodule, e.g. `ncsbdd.problem` after `import ncsbdd`
            try:
                return importlib.import_module(f".{name}", package)
            except ModuleNotFoundError as exc:
                if exc.name != f"{package}.{name}":  # a dependency of the submodule is missing: say so
                    raise
                raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        value = getattr(importlib.import_module(f".{module}", package), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(table)

    return __getattr__, __dir__
