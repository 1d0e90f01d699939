"""SCOTS v0.2's `StaticController` text files (`.scs`), read and written.

The layout SCOTS's `write_to_file(StaticController)` produces: a version line, the state and
the input `UNIFORMGRID` (dimension, `ETA`, `LOWER_LEFT`, `UPPER_RIGHT`, one number a line at
17 significant digits), then the `WINNINGDOMAIN` matrix: `#BEGIN:N M` and one line
`i j_0 j_1 ... ` per winning cell with its valid inputs (M = the number of inputs), or
`#BEGIN:N 1` and `i j` where each cell has one input (SCOTS's sparse reach solver).

SCOTS numbers a grid point with the first coordinate varying fastest
(`id = sum_k i_k NN_k`, `NN_0 = 1`); ncsbdd's flat indices run the other way (the first
slowest), so both directions convert here. SCOTS's grids are anchored at the origin as ours are
(its first point is a multiple of eta), so the grid points are the same.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import NcsbddError, ProblemFileError
from ..grid import Box, Grid

__all__ = ["ScotsController", "read_scs", "write_scs", "scots_index", "ncsbdd_index"]

_HEADER_TEXT = "i (state) j_0 ... j_n (valid inputs)"


@dataclass(frozen=True, repr=False)
class ScotsController:
    """A static controller read from a `.scs` file.

    Attributes
    ----------
    grid_x, grid_u : Grid
        The state and input grids (ncsbdd's, with the same points).
    cells : ndarray of int64 (K,)
        ncsbdd flat indices of the winning cells, ascending.
    inputs : ndarray of bool (K, n_u)
        The valid inputs (ncsbdd flat indices) at each cell.
    """

    grid_x: Grid
    grid_u: Grid
    cells: np.ndarray
    inputs: np.ndarray

    def __repr__(self) -> str:
        return (f"ScotsController(grid_x={self.grid_x.shape}, inputs={self.grid_u.size}, cells={self.cells.size:,}, "
                f"inputs per cell={self.inputs.sum(axis=1).mean() if self.cells.size else 0:.2f})")

    def inputs_at(self, cell: int) -> np.ndarray:
        """Valid inputs (flat) at a cell (flat), empty outside the winning domain."""
        i = int(np.searchsorted(self.cells, cell))
        if i < self.cells.size and self.cells[i] == cell:
            return np.flatnonzero(self.inputs[i])
        return np.zeros(0, dtype=np.int64)


def scots_index(grid: Grid, flat: np.ndarray) -> np.ndarray:
    """SCOTS's id (first coordinate fastest) of ncsbdd flat indices."""
    k = grid.unflat(np.asarray(flat, dtype=np.int64)) - grid.k_lo
    return np.ravel_multi_index(tuple(k.T), grid.shape, order="F").astype(np.int64)


def ncsbdd_index(grid: Grid, ids: np.ndarray) -> np.ndarray:
    """ncsbdd flat indices of SCOTS ids."""
    k = np.stack(np.unravel_index(np.asarray(ids, dtype=np.int64), grid.shape, order="F"), axis=-1)
    return grid.flat(k + grid.k_lo)


def _g17(v: float) -> str:
    return format(float(v), ".17g")


def _grid_lines(grid: Grid) -> list[str]:
    out = ["#TYPE:UNIFORMGRID", "#MEMBER:DIM", str(grid.dim)]
    for name, values in (("ETA", grid.mu), ("LOWER_LEFT", grid.k_lo * grid.mu), ("UPPER_RIGHT", grid.k_hi * grid.mu)):
        out += [f"#VECTOR:{name}", f"#BEGIN:{grid.dim}", *(_g17(v) for v in values), "#END"]
    return out


def write_scs(path: str | Path, tab, choice: np.ndarray | None = None) -> Path:
    """Write a state feedback as SCOTS v0.2 writes a `StaticController`.

    Parameters
    ----------
    path : path
    tab : export.Table
        Rows of grid coordinates `x0..` (an ideal-network growth-bound controller).
    choice : ndarray (R,), optional
        One input per row: written as SCOTS's one-input form (`#BEGIN:N 1`); default every
        enabled input (`#BEGIN:N M`).
    """
    gx, gu = tab.grid_x, tab.grid_u
    ids = scots_index(gx, gx.flat(tab.x + gx.k_lo))
    order = np.argsort(ids)
    lines = ["#SCOTS:v0.2", "#TYPE:STATICCONTROLLER", "#SCOTS:STATE_SPACE", *_grid_lines(gx),
             "#SCOTS:INPUT_SPACE", *_grid_lines(gu), "#TYPE:WINNINGDOMAIN", f"#SCOTS:{_HEADER_TEXT}",
             "#MATRIX:DATA"]
    u_ids = scots_index(gu, np.arange(gu.size))  # SCOTS's id of each of our inputs
    if choice is not None:
        lines.append(f"#BEGIN:{gx.size} 1")
        body = [f"{i} {j}" for i, j in zip(ids[order].tolist(), u_ids[np.asarray(choice)[order]].tolist())]
    else:
        lines.append(f"#BEGIN:{gx.size} {gu.size}")
        # SCOTS lists the inputs by its own id, ascending, each followed by a space
        by_scots = tab.enabled[:, np.argsort(u_ids)]
        body = []
        for i, row in zip(ids[order].tolist(), by_scots[order]):
            body.append(f"{i} " + "".join(f"{j} " for j in np.flatnonzero(row).tolist()))
    text = "\n".join(lines + body + ["#END"]) + "\n"
    path = Path(path)
    path.write_text(text)
    return path


def _vector(lines: list[str], start: int, name: str, path: str) -> tuple[np.ndarray, int]:
    """The values of `#VECTOR:name` at or after line `start`, and the line after its `#END`."""
    tag = f"#VECTOR:{name}"
    for i in range(start, len(lines)):
        if lines[i].strip() == tag:
            head = lines[i + 1].strip() if i + 1 < len(lines) else ""
            if not head.startswith("#BEGIN:"):
                raise ProblemFileError(f"expected '#BEGIN:<size>' after {tag}", path, i + 2, 1)
            size = int(head.split(":")[1])
            try:
                vals = np.array([float(v) for v in lines[i + 2: i + 2 + size]])
            except ValueError:
                raise ProblemFileError(f"expected {size} numbers after {tag}", path, i + 3, 1) from None
            return vals, i + 2 + size
    raise ProblemFileError(f"no {tag} in the file", path, start + 1, 1)


def _grid(lines: list[str], section: str, path: str) -> Grid:
    try:
        at = next(i for i, line in enumerate(lines) if line.strip() == f"#SCOTS:{section}")
    except StopIteration:
        raise ProblemFileError(f"no #SCOTS:{section}: not a SCOTS StaticController file", path, 1, 1) from None
    eta, nxt = _vector(lines, at, "ETA", path)
    lo, nxt = _vector(lines, nxt, "LOWER_LEFT", path)
    hi, _ = _vector(lines, nxt, "UPPER_RIGHT", path)
    if not (eta.size == lo.size == hi.size) or np.any(eta <= 0) or np.any(lo > hi):
        raise ProblemFileError(f"the {section} grid's ETA, LOWER_LEFT, UPPER_RIGHT do not make a grid", path, at + 1, 1)
    # SCOTS widens the bounds by eta/4 before rounding; the points are the multiples of eta inside
    return Grid(Box(lo - eta / 4, hi + eta / 4), eta)


def read_scs(path: str | Path) -> ScotsController:
    """Read a SCOTS v0.2 `StaticController` file (either winning-domain form).

    Parameters
    ----------
    path : str or Path
        A `.scs` file as SCOTS's `write_to_file` (or `write_scs`) writes it.

    Returns
    -------
    ScotsController
        Its grids, winning cells and the inputs of each.

    Raises
    ------
    ProblemFileError
        On a file that is not one, naming the line.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise NcsbddError(f"{path}: cannot read ({exc})") from None
    lines = text.splitlines()
    where = str(path)
    if not lines or not lines[0].startswith("#SCOTS:"):
        raise ProblemFileError("expected '#SCOTS:v0.2' on the first line", where, 1, 1, text)
    gx, gu = _grid(lines, "STATE_SPACE", where), _grid(lines, "INPUT_SPACE", where)
    try:
        at = next(i for i, line in enumerate(lines) if line.strip() == "#MATRIX:DATA")
    except StopIteration:
        raise ProblemFileError("no #MATRIX:DATA (the winning domain)", where, len(lines), 1) from None
    head = lines[at + 1].strip() if at + 1 < len(lines) else ""
    try:
        rows, cols = (int(v) for v in head.split(":")[1].split())
        end = lines.index("#END", at + 2)
    except (IndexError, ValueError):
        raise ProblemFileError("expected '#BEGIN:<states> <inputs>' and a closing '#END'", where, at + 2, 1) from None
    if rows != gx.size:
        raise ProblemFileError(f"the winning domain has {rows} states, the state grid {gx.size}", where, at + 2, 1)
    body = lines[at + 2: end]
    # every line as integers, the lines apart by a -1 marker (no loop over cells)
    try:
        tokens = np.array(" -1 ".join(body).split(), dtype=np.int64)
    except ValueError:
        raise ProblemFileError("a winning-domain line holds something other than integers", where, at + 3, 1) from None
    marker = tokens == -1
    line_of = np.cumsum(marker)
    first = np.concatenate([[True], marker[:-1]]) & ~marker
    ids = tokens[first]
    rest = ~first & ~marker
    inputs = np.zeros((ids.size, gu.size), dtype=bool)
    j = tokens[rest]
    if j.size and (j.min() < 0 or j.max() >= gu.size) or ids.size and (ids.min() < 0 or ids.max() >= gx.size):
        raise ProblemFileError("a state or input id outside its grid", where, at + 3, 1)
    if ids.size != len(body):
        raise ProblemFileError("an empty winning-domain line", where, at + 3, 1)
    u_flat = ncsbdd_index(gu, np.arange(gu.size))
    inputs[line_of[rest], u_flat[j]] = True
    cells = ncsbdd_index(gx, ids)
    order = np.argsort(cells)
    return ScotsController(gx, gu, cells[order], inputs[order])
