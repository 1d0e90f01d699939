"""The error hierarchy: every error ncsbdd raises on purpose derives from `NcsbddError`; and
`FlowWarning`, the one warning a command reports as its own line."""

from __future__ import annotations

import math

__all__ = ["NcsbddError", "ParameterError", "ProblemFileError", "ModelTooLargeError", "SpecError",
           "StoreError", "FlowWarning", "require_finite"]


class NcsbddError(Exception):
    """Root of the errors ncsbdd raises for bad input or impossible requests."""


class ParameterError(NcsbddError, ValueError):
    """An impossible parameter: says which parameter and why."""

    def __init__(self, owner: str, parameter: str, why: str):
        self.owner, self.parameter, self.why = owner, parameter, why
        super().__init__(f"{owner}: {parameter}: {why}")

    def __reduce__(self):  # rebuilt from its three parts when it crosses a process boundary
        return type(self), (self.owner, self.parameter, self.why)


class ProblemFileError(NcsbddError):
    """A malformed problem file, located at a line and column.

    The message names the file, line and column, shows the line with a caret
    under the column, and says what was expected.
    """

    def __init__(self, message: str, filename: str = "<string>", line: int = 0,
                 column: int = 0, source: str | None = None):
        self.message, self.filename, self.line, self.column = message, filename, line, column
        self.source = source
        text = f"{filename}:{line}:{column}: {message}"
        if source is not None and line >= 1:
            lines = source.splitlines()
            if line <= len(lines):
                shown = lines[line - 1].expandtabs(1)
                text += f"\n    {shown}\n    {' ' * max(column - 1, 0)}^"
        super().__init__(text)

    def __reduce__(self):
        return type(self), (self.message, self.filename, self.line, self.column, self.source)


class SpecError(NcsbddError, ValueError):
    """An inconsistent specification (unknown state, wrong dimension, ...)."""


class ModelTooLargeError(NcsbddError, MemoryError):
    """The model would not fit in memory; raised before the work starts.

    The message gives the estimate and which knob (`mu_x`, `mu_u`, the domain) to turn.
    """


class StoreError(NcsbddError):
    """A saved model or controller that cannot be read as it was written.

    The message names the file and what is wrong with it (missing, changed since it was
    saved, of another format version, malformed).
    """

    def __init__(self, path, why: str):
        self.path, self.why = str(path), why
        super().__init__(f"{self.path}: {why}")

    def __reduce__(self):
        return type(self), (self.path, self.why)


def require_finite(owner: str, parameter: str, value) -> None:
    """Raise `ParameterError` unless `value` is a real number, neither infinite nor nan.

    Parameters
    ----------
    owner, parameter : str
        Named in the message (``Network: sampling: must be a finite number, got inf``).
    value : object
        Anything `math.isfinite` takes (Python and numpy numbers); text and None are refused.
    """
    try:
        ok = math.isfinite(value)
    except TypeError:  # None, text, a sequence
        ok = False
    if not ok:
        raise ParameterError(owner, parameter, f"must be a finite number, got {value}")


class FlowWarning(UserWarning):
    """The flow is not finite from some grid point x input pairs (the vector field left its domain).

    Such a pair leaves X: its input is not admissible there. One warning per flow table.

    Attributes
    ----------
    pairs, total : int
        Pairs whose flow is not finite, and all grid point x input pairs.
    x, u : ndarray
        The first such pair in flat order (grid point and input).
    """

    def __init__(self, message: str, pairs: int = 0, total: int = 0, x=None, u=None):
        super().__init__(message)
        self.pairs, self.total, self.x, self.u = pairs, total, x, u
