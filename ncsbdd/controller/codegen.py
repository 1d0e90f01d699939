"""C99 and Python code of an exported controller: a decision tree walked over fixed arrays.

The generated code answers the controller's input at a state given as grid-integer
coordinates (from 0, in the order of `export.Table.names`), with integer arithmetic only and
no allocation. For a networked controller on the concise model it also runs the symbolic
state update between samples (DESIGN.md Sec. 4): from the entry `(n, xi, a, b, p)`, the next
block's first sample, the input played `u` and the hold count `n'` it enters
`(n', xi', b, u, p')`, `p'` the successor path of length `n'` whose entry is winning with the
least attractor rank (ties to the smallest entry), as `ConciseController.next_entry` does;
the winning entries are a sorted key table searched by bisection. On a growth-bound NCS the
next state is the sample with the input played. Both languages hold the same arrays; the C
has a header, the Python module imports nothing.
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from ..errors import NcsbddError
from .tree import DecisionTree

__all__ = ["c_source", "python_source", "compile_c", "object_size", "CFLAGS", "CompiledController"]

#: how the tests and `export` compile the C
CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-O2")

_C_TYPES = ((np.int8, "int8_t"), (np.uint8, "uint8_t"), (np.int16, "int16_t"), (np.uint16, "uint16_t"),
            (np.int32, "int32_t"), (np.uint32, "uint32_t"), (np.int64, "int64_t"), (np.uint64, "uint64_t"))


def _ctype(a: np.ndarray) -> str:
    lo, hi = (int(a.min()), int(a.max())) if a.size else (0, 0)
    for dtype, name in _C_TYPES:
        info = np.iinfo(dtype)
        if info.min <= lo and hi <= info.max:
            return name
    raise NcsbddError("a generated array does not fit 64 bits")


def _c_array(name: str, a: np.ndarray, per_line: int = 24, ctype: str | None = None) -> str:
    a = np.asarray(a, dtype=np.int64).ravel()
    if not a.size:
        a = np.zeros(1, dtype=np.int64)  # C has no empty arrays; never read
    vals = a.tolist()
    ctype = ctype or _ctype(a)
    suffix = "u" if ctype == "uint64_t" else ""
    body = ",\n".join("    " + ", ".join(f"{v}{suffix}" for v in vals[i: i + per_line])
                      for i in range(0, len(vals), per_line))
    return f"static const {ctype} {name}[{a.size}] = {{\n{body}\n}};\n"


def _update_tables(tab) -> dict | None:
    """The arrays of the concise symbolic-state update, or None where there is none."""
    if tab.model != "concise":
        return None
    m = tab.meta
    if np.asarray(m["key"]).dtype == object:
        raise NcsbddError("the controller's entry keys exceed 64 bits: no C/Python update is generated")
    n_max, n_paths = int(m["n_max"]), int(m["n_paths"])
    post, length = np.asarray(m["post"], dtype=np.int64).reshape(-1, 2), np.asarray(m["path_length"])
    # candidates p' of each (p, n'), in the order next_entry considers them (post order)
    slot = post[:, 0] * (n_max + 1) + length[post[:, 1]]
    order = np.argsort(slot, kind="stable")
    cand = post[order, 1]
    ptr = np.searchsorted(slot[order], np.arange(n_paths * (n_max + 1) + 1))
    rank = np.asarray(m["rank"], dtype=np.int64)
    return {"keys": np.asarray(m["key"], dtype=np.int64), "rank": rank, "ranked": bool(np.any(rank != rank[0]))
            if rank.size else False, "cand": cand, "ptr": ptr, "n_max": n_max, "n_paths": n_paths}


def _layout(tab) -> dict:
    """Where each part of the state sits among the coordinates."""
    names = list(tab.names)
    d, m = tab.grid_x.dim, tab.grid_u.dim
    if tab.model == "concise":
        return {"n": 0, "x": 1, "a": 1 + d, "b": 1 + d + m, "p": 1 + d + 2 * m}
    q = 1 if names and names[0] == "q" else 0
    return {"x": q, "b": None if tab.ideal else q + d}


# ---- C ---------------------------------------------------------------------------------------

def c_source(tree: DecisionTree, tab, name: str = "ncs_controller", header_name: str | None = None) -> tuple[str, str]:
    """The C99 source and header of `tree` (and the update of `tab`'s controller).

    Returns
    -------
    (source, header) : tuple of str
    """
    P = name
    F, d, m = len(tab.names), tab.grid_x.dim, tab.grid_u.dim
    gx, gu = tab.grid_x, tab.grid_u
    upd = _update_tables(tab)
    lay = _layout(tab)
    h = [f"/* {P}: a controller exported by ncsbdd (decision tree, {tree.nodes} nodes, depth {tree.depth}). */",
         f"#ifndef {P.upper()}_H", f"#define {P.upper()}_H", "", "#include <stdint.h>", "",
         f"/* a state: {F} grid-integer coordinates from 0: {', '.join(tab.names)} */",
         f"#define {P.upper()}_COORDS {F}", f"#define {P.upper()}_STATE_DIM {d}",
         f"#define {P.upper()}_INPUT_DIM {m}", f"#define {P.upper()}_INPUTS {gu.size}", "",
         "/* the input (flat index over the input grid, last coordinate fastest) at state e */",
         f"int32_t {P}_control(const int32_t *e);",
         "/* control() at rows states of e (rows x COORDS), into out */",
         f"void {P}_control_all(const int32_t *e, int32_t rows, int32_t *out);",
         "/* the input's value in real units (INPUT_DIM numbers) */",
         f"void {P}_input_value(int32_t u, double *value);",
         "/* a sample's grid coordinates from 0 (STATE_DIM numbers): 0, or -1 outside the state grid */",
         f"int {P}_quantize(const double *x, int32_t *k);"]
    if upd is not None or lay.get("b") is not None:
        h += ["/* the next state after playing u at state e, the next block's first sample k (from quantize)",
              "   and the hold count n_next: 0, or -1 when the next state is not winning */",
              f"int {P}_next(const int32_t *e, const int32_t *k, int32_t u, int32_t n_next, int32_t *next);"]
    h += ["", "#endif", ""]
    s = [f"/* {P}: generated by ncsbdd; do not edit. */", f'#include "{header_name or P + ".h"}"', "",
         "/* the tree in preorder: an inner node's left child (e[feat] <= thr) is the next node */",
         _c_array(f"{P}_feat", tree.feature), _c_array(f"{P}_thr", tree.threshold),
         _c_array(f"{P}_right", tree.right),
         _c_array(f"{P}_x_shape", np.array(gx.shape), ctype="int32_t"),
         _c_array(f"{P}_u_shape", np.array(gu.shape), ctype="int32_t"), _c_array(f"{P}_u_lo", gu.k_lo, ctype="int32_t"),
         f"static const double {P}_x_mu[{d}] = {{{', '.join(repr(float(v)) for v in gx.mu)}}};",
         f"static const int64_t {P}_x_lo[{d}] = {{{', '.join(str(int(v)) for v in gx.k_lo)}}};",
         f"static const double {P}_u_mu[{m}] = {{{', '.join(repr(float(v)) for v in gu.mu)}}};", "",
         f"int32_t {P}_control(const int32_t *e)", "{", "    uint32_t i = 0;",
         f"    while ({P}_feat[i] >= 0)",
         f"        i = (e[{P}_feat[i]] <= (int32_t){P}_thr[i]) ? i + 1 : (uint32_t){P}_right[i];",
         f"    return (int32_t){P}_thr[i];", "}", "",
         f"void {P}_control_all(const int32_t *e, int32_t rows, int32_t *out)", "{",
         "    int32_t r;", f"    for (r = 0; r < rows; r++)",
         f"        out[r] = {P}_control(e + (int64_t)r * {F});", "}", "",
         f"void {P}_input_value(int32_t u, double *value)", "{", "    int j;",
         f"    for (j = {m} - 1; j >= 0; j--) {{",
         f"        value[j] = (double)({P}_u_lo[j] + u % {P}_u_shape[j]) * {P}_u_mu[j];",
         f"        u /= {P}_u_shape[j];", "    }", "}", "",
         f"int {P}_quantize(const double *x, int32_t *k)", "{", "    int j;", f"    for (j = 0; j < {d}; j++) {{",
         f"        double t = x[j] / {P}_x_mu[j] + 0.5;", "        int64_t v;",
         "        if (!(t > -1e15 && t < 1e15))  /* nan, inf, far away */", "            return -1;",
         "        v = (int64_t)t;", "        if ((double)v > t)  /* floor */", "            v -= 1;",
         f"        v -= {P}_x_lo[j];", f"        if (v < 0 || v >= {P}_x_shape[j])", "            return -1;",
         "        k[j] = (int32_t)v;", "    }", "    return 0;", "}", ""]
    if upd is not None:
        s += [_c_array(f"{P}_keys", upd["keys"]), _c_array(f"{P}_cand", upd["cand"]),
              _c_array(f"{P}_ptr", upd["ptr"])]
        if upd["ranked"]:
            s.append(_c_array(f"{P}_rank", upd["rank"]))
        W, nx, nu = upd["keys"].size, gx.size, gu.size
        rank_cmp = (f"(best < 0 || {P}_rank[lo] < {P}_rank[best] || ({P}_rank[lo] == {P}_rank[best] && lo < best))"
                    if upd["ranked"] else "(best < 0 || lo < best)")
        s += [f"static int64_t {P}_flat(const int32_t *k, const int32_t *shape, int dim)", "{",
              "    int64_t f = 0;", "    int j;", "    for (j = 0; j < dim; j++)",
              "        f = f * shape[j] + k[j];", "    return f;", "}", "",
              f"int {P}_next(const int32_t *e, const int32_t *k, int32_t u, int32_t n_next, int32_t *next)", "{",
              "    int64_t xi, b, c, key, best = -1, best_p = -1;", "    int32_t shape_x[" + str(d) + "], shape_u[" + str(m) + "];",
              "    int j;", f"    if (n_next < 1 || n_next > {upd['n_max']} || u < 0 || u >= {nu})", "        return -1;",
              f"    for (j = 0; j < {d}; j++) {{", f"        shape_x[j] = (int32_t){P}_x_shape[j];",
              f"        if (k[j] < 0 || k[j] >= shape_x[j])", "            return -1;", "    }",
              f"    for (j = 0; j < {m}; j++)", f"        shape_u[j] = (int32_t){P}_u_shape[j];",
              f"    xi = {P}_flat(k, shape_x, {d});", f"    b = {P}_flat(e + {lay['b']}, shape_u, {m});",
              f"    for (c = {P}_ptr[(int64_t)e[{lay['p']}] * {upd['n_max'] + 1} + n_next]; "
              f"c < {P}_ptr[(int64_t)e[{lay['p']}] * {upd['n_max'] + 1} + n_next + 1]; c++) {{",
              f"        int64_t lo = 0, hi = {W};",
              f"        key = ((((int64_t)n_next * {nx} + xi) * {nu} + b) * {nu} + u) * {upd['n_paths']} + {P}_cand[c];",
              "        while (lo < hi) {  /* the first key >= key */", "            int64_t mid = lo + (hi - lo) / 2;",
              f"            if ((int64_t){P}_keys[mid] < key)", "                lo = mid + 1;", "            else",
              "                hi = mid;", "        }",
              f"        if (lo < {W} && (int64_t){P}_keys[lo] == key && {rank_cmp}) {{",
              f"            best = lo;", f"            best_p = {P}_cand[c];", "        }", "    }",
              "    if (best < 0)", "        return -1;", "    next[0] = n_next;",
              f"    for (j = 0; j < {d}; j++)", "        next[1 + j] = k[j];",
              f"    for (j = 0; j < {m}; j++)", f"        next[{lay['a']} + j] = e[{lay['b']} + j];",
              f"    for (j = {m} - 1; j >= 0; j--) {{", f"        next[{lay['b']} + j] = u % shape_u[j];",
              "        u /= shape_u[j];", "    }", f"    next[{lay['p']}] = (int32_t)best_p;", "    return 0;", "}", ""]
    elif lay.get("b") is not None:  # growth-bound NCS: the state is the sample and the input played
        q = lay["x"]
        s += [f"int {P}_next(const int32_t *e, const int32_t *k, int32_t u, int32_t n_next, int32_t *next)", "{",
              "    int j;", f"    if (n_next < {tab.meta['n_min']} || n_next > {tab.meta['n_max']} || u < 0 || u >= {gu.size})",
              "        return -1;", "    next[0] = e[0];" if q else "    (void)e;  /* the next state is the sample and u */",
              f"    for (j = 0; j < {d}; j++) {{", f"        if (k[j] < 0 || k[j] >= {P}_x_shape[j])",
              "            return -1;", f"        next[{q} + j] = k[j];", "    }",
              f"    for (j = {m} - 1; j >= 0; j--) {{", f"        next[{lay['b']} + j] = u % {P}_u_shape[j];",
              f"        u /= {P}_u_shape[j];", "    }", "    return 0;", "}", ""]
    return "\n".join(s), "\n".join(h)


class CompiledController:
    """The generated C, compiled to a shared library and called through ctypes."""

    def __init__(self, path: Path, prefix: str, coords: int):
        self.lib = ctypes.CDLL(str(path))
        self.prefix, self.coords = prefix, coords
        i32p = ctypes.POINTER(ctypes.c_int32)
        self._control = getattr(self.lib, f"{prefix}_control")
        self._control.argtypes, self._control.restype = [i32p], ctypes.c_int32
        self._all = getattr(self.lib, f"{prefix}_control_all")
        self._all.argtypes, self._all.restype = [i32p, ctypes.c_int32, i32p], None
        self._next = getattr(self.lib, f"{prefix}_next", None)
        if self._next is not None:
            self._next.argtypes = [i32p, i32p, ctypes.c_int32, ctypes.c_int32, i32p]
            self._next.restype = ctypes.c_int
        self._row = (ctypes.c_int32 * coords)()
        self._out = (ctypes.c_int32 * coords)()

    def control(self, e) -> int:
        """The input at one state (a sequence of `coords` integers)."""
        self._row[:] = [int(v) for v in e]
        return int(self._control(self._row))

    def control_all(self, x: np.ndarray) -> np.ndarray:
        """The input at every row of `x` (R, coords), in one call."""
        x = np.ascontiguousarray(x, dtype=np.int32)
        out = np.empty(x.shape[0], dtype=np.int32)
        i32p = ctypes.POINTER(ctypes.c_int32)
        self._all(x.ctypes.data_as(i32p), x.shape[0], out.ctypes.data_as(i32p))
        return out.astype(np.int64)

    def next(self, e, k, u: int, n_next: int):
        """The next state (a list), or None where it is not winning."""
        if self._next is None:
            raise NcsbddError("this generated controller has no state update (an ideal-network controller)")
        self._row[:] = [int(v) for v in e]
        kk = (ctypes.c_int32 * max(len(k), 1))(*[int(v) for v in k])
        rc = self._next(self._row, kk, int(u), int(n_next), self._out)
        return None if rc != 0 else list(self._out)


def _gcc() -> str:
    gcc = shutil.which("gcc") or shutil.which("cc")
    if gcc is None:
        raise NcsbddError("no C compiler (gcc or cc) on PATH to compile the generated controller")
    return gcc


def compile_c(source: Path, library: Path, prefix: str | None = None) -> CompiledController:
    """Compile the generated C with `CFLAGS` to a shared library and load it.

    Raises
    ------
    NcsbddError
        With the compiler's messages, if it does not compile cleanly.
    """
    source = Path(source)
    cmd = [_gcc(), *CFLAGS, "-shared", "-fPIC", str(source), "-o", str(library)]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise NcsbddError(f"the generated C does not compile ({' '.join(cmd)}):\n{done.stderr[-2000:]}")
    text = source.read_text()
    if prefix is None:  # the prefix of the first function defined
        at = text.index("_control(const int32_t *e)\n")
        prefix = text[text.rindex("\n", 0, at) + 1: at].split()[-1]
    coords = int(text.split("_COORDS ")[1].split()[0]) if "_COORDS " in text else None
    if coords is None:
        header = source.with_suffix(".h").read_text()
        coords = int(header.split("_COORDS ")[1].split()[0])
    return CompiledController(Path(library).resolve(), prefix, coords)


def object_size(source: Path) -> int:
    """Bytes of code and data of the compiled object (`size`: text + data + bss), at `-O2`."""
    with tempfile.TemporaryDirectory() as tmp:
        obj = Path(tmp) / "controller.o"
        done = subprocess.run([_gcc(), *CFLAGS, "-c", str(source), "-o", str(obj)], capture_output=True, text=True)
        if done.returncode != 0:
            raise NcsbddError(f"the generated C does not compile:\n{done.stderr[-2000:]}")
        size = shutil.which("size")
        if size:
            out = subprocess.run([size, str(obj)], capture_output=True, text=True).stdout.splitlines()
            if len(out) >= 2:
                text, data, bss = (int(v) for v in out[1].split()[:3])
                return text + data + bss
        return obj.stat().st_size


# ---- Python ----------------------------------------------------------------------------------

def _py_tuple(name: str, a) -> str:
    vals = np.asarray(a, dtype=np.int64).ravel().tolist()
    rows = [", ".join(str(v) for v in vals[i: i + 24]) for i in range(0, len(vals), 24)]
    return f"{name} = (\n    " + ",\n    ".join(rows) + ("," if len(vals) == 1 else "") + "\n)\n"


def python_source(tree: DecisionTree, tab) -> str:
    """A dependency-free Python module of `tree` (and the update of `tab`'s controller)."""
    gx, gu = tab.grid_x, tab.grid_u
    d, m = gx.dim, gu.dim
    upd = _update_tables(tab)
    lay = _layout(tab)
    out = [f'"""A controller exported by ncsbdd: a decision tree of {tree.nodes} nodes (depth {tree.depth}).',
           "", f"A state is {len(tab.names)} grid-integer coordinates from 0: {', '.join(tab.names)}.",
           "`control(e)` is the input (flat index over the input grid, last coordinate fastest),",
           "`input_value(u)` its value, `quantize(x)` a sample's coordinates (None outside)."
           + (" `next_state(e, k, u, n_next)` the next state (None if not winning)." if upd is not None
              or lay.get("b") is not None else ""), '"""', "",
           "from bisect import bisect_left", "",
           _py_tuple("FEAT", tree.feature), _py_tuple("THR", tree.threshold), _py_tuple("RIGHT", tree.right),
           f"X_SHAPE = {tuple(int(v) for v in gx.shape)!r}", f"X_LO = {tuple(int(v) for v in gx.k_lo)!r}",
           f"X_MU = {tuple(float(v) for v in gx.mu)!r}", f"U_SHAPE = {tuple(int(v) for v in gu.shape)!r}",
           f"U_LO = {tuple(int(v) for v in gu.k_lo)!r}", f"U_MU = {tuple(float(v) for v in gu.mu)!r}", "", "",
           "def control(e):", "    i = 0", "    while FEAT[i] >= 0:",
           "        i = i + 1 if e[FEAT[i]] <= THR[i] else RIGHT[i]", "    return THR[i]", "", "",
           "def _unflat(u):", "    k = [0] * len(U_SHAPE)", "    for j in range(len(U_SHAPE) - 1, -1, -1):",
           "        u, k[j] = divmod(u, U_SHAPE[j])", "    return k", "", "",
           "def input_value(u):", "    return [(U_LO[j] + k) * U_MU[j] for j, k in enumerate(_unflat(u))]", "", "",
           "def quantize(x):", "    k = []", "    for j, v in enumerate(x):", "        t = v / X_MU[j] + 0.5",
           "        if not -1e15 < t < 1e15:", "            return None", "        i = int(t)",
           "        if i > t:", "            i -= 1", "        i -= X_LO[j]", "        if not 0 <= i < X_SHAPE[j]:",
           "            return None", "        k.append(i)", "    return k", ""]
    if upd is not None:
        nx, nu = gx.size, gu.size
        out += [_py_tuple("KEYS", upd["keys"]), _py_tuple("CAND", upd["cand"]), _py_tuple("PTR", upd["ptr"]),
                _py_tuple("RANK", upd["rank"]) if upd["ranked"] else "RANK = None\n", "",
                "def _flat(k, shape):", "    f = 0", "    for j, v in enumerate(k):", "        f = f * shape[j] + v",
                "    return f", "", "",
                "def next_state(e, k, u, n_next):",
                f"    if not (1 <= n_next <= {upd['n_max']} and 0 <= u < {nu}) or k is None:", "        return None",
                "    if any(not 0 <= v < X_SHAPE[j] for j, v in enumerate(k)):", "        return None",
                f"    xi, b, p = _flat(k, X_SHAPE), _flat(e[{lay['b']}:{lay['b'] + m}], U_SHAPE), e[{lay['p']}]",
                "    best = best_p = None",
                f"    for c in range(PTR[p * {upd['n_max'] + 1} + n_next], PTR[p * {upd['n_max'] + 1} + n_next + 1]):",
                f"        key = (((n_next * {nx} + xi) * {nu} + b) * {nu} + u) * {upd['n_paths']} + CAND[c]",
                "        i = bisect_left(KEYS, key)",
                "        if i < len(KEYS) and KEYS[i] == key:",
                "            r = (RANK[i] if RANK else 0, i)",
                "            if best is None or r < best:", "                best, best_p = r, CAND[c]",
                "    if best is None:", "        return None",
                f"    return [n_next, *k, *e[{lay['b']}:{lay['b'] + m}], *_unflat(u), best_p]", ""]
    elif lay.get("b") is not None:
        q = lay["x"]
        out += ["def next_state(e, k, u, n_next):",
                f"    if not ({tab.meta['n_min']} <= n_next <= {tab.meta['n_max']} and 0 <= u < {gu.size}) or k is None:",
                "        return None", "    if any(not 0 <= v < X_SHAPE[j] for j, v in enumerate(k)):",
                "        return None", f"    return [{'e[0], ' if q else ''}*k, *_unflat(u)]", ""]
    return "\n".join(out)
