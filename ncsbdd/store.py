"""Saved artefacts (models, controllers): a JSON manifest and its files, each checked on load.

A saved artefact is a folder: a manifest (``model.json``, ``controller.json``) and data files
(``.npz`` arrays, BDD dumps, small JSON). `write` records every data file's size and sha256 in
the manifest and a sha256 of the manifest's own canonical body beside them; `open_artefact`
refuses a folder unless the manifest and every file it lists are exactly what was written, so a
flipped bit, a truncated or emptied file, an edited JSON value or an array re-zipped with good
zip CRCs is refused before anything is parsed. What was written is then parsed under checks of every
type, dtype, shape and range (`Stored.field`, `Stored.arrays`, `Stored.require`), which refuse
files that were forged with matching checksums. Every refusal is a `StoreError` naming the file
and what is wrong; reading is bounded by the sizes the manifest records.

Manifest keys kept by this module: ``format_version`` (`FORMAT_VERSION`), ``artefact`` (what
the folder holds), ``save_id``, ``files`` (``{name: {"sha256": hex, "size": bytes}}``) and
``manifest_sha256``; the caller's own keys sit beside them. Every data file carries the
``save_id`` too (a ``save_id`` array in an archive, a key in a JSON file): two artefacts whose
data files would be byte for byte the same (a growth-bound model saved for either backend) then
differ, so a manifest or a file swapped in from another artefact is refused, not read as that one.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import zipfile
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import StoreError

__all__ = ["FORMAT_VERSION", "ArraySpec", "Stored", "write", "open_artefact", "peek", "npz_bytes", "npz_fast"]

#: 4: a growth-bound controller's table packed (a bit per entry, narrow rows; `controller.growth`);
#: 3: every file's sha256 and size and the manifest's own sha256 (2: a problem fingerprint; 1: none)
FORMAT_VERSION = 4
#: a manifest holds grids, the spec and the fingerprint (a growth bound's `L(u)`: n^2 floats per
#: input, a few MB at 10^4-10^5 inputs); a file past this is not one, and is not read whole
MANIFEST_LIMIT = 16 << 20
_RESERVED = ("format_version", "artefact", "save_id", "files", "manifest_sha256")
#: the member of each archive (and the key of each JSON file) that holds its manifest's save_id
SAVE_ID = "save_id"


def _canonical(body: Mapping) -> bytes:
    """The bytes the manifest's sha256 is taken of: sorted keys, no spaces."""
    return json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=True).encode()


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def npz_bytes(**arrays: np.ndarray) -> bytes:
    """A compressed ``.npz`` archive of `arrays`, as bytes (nothing object-typed)."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


def npz_fast(**arrays: np.ndarray) -> bytes:
    """`npz_bytes` at deflate level 1: several times faster to write than `savez_compressed`'s
    default level (what `np.load` reads is the same), for tables of millions of entries."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
        for name, arr in arrays.items():
            with zf.open(name + ".npy", "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(arr), allow_pickle=False)
    return buf.getvalue()


def _plain(value):
    """numpy scalars and arrays as the Python values JSON writes."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not a JSON value")


def _json_bytes(value) -> bytes:
    """`value` as indented JSON (infinities as Python writes them: a label's unbounded side)."""
    return json.dumps(value, indent=1, default=_plain).encode()


def write(directory: str | os.PathLike, manifest: str, artefact: str, meta: Mapping,
          files: Mapping[str, bytes | dict]) -> Path:
    """Write `files` and the manifest `manifest` (with `meta`) into `directory`.

    Parameters
    ----------
    directory : str or path-like
        Created if missing; files of the same names are replaced.
    manifest : str
        The manifest's file name (``model.json``, ``controller.json``).
    artefact : str
        What the folder holds (``concise_model``, ``growth_controller``, ...), checked by `open_artefact`.
    meta : mapping
        The caller's manifest keys (JSON values, numpy scalars and arrays).
    files : mapping of str to bytes or dict
        The data files by name: ``.npz`` archives as bytes (`npz_bytes`), JSON files as the
        dict to write. Written first, each with the save's id; the manifest is written last,
        so a folder whose save was interrupted is refused (a file it lists is missing or differs).

    Returns
    -------
    Path
        `directory`.
    """
    directory = Path(directory)
    clash = [k for k in _RESERVED if k in meta]
    if clash:
        raise ValueError(f"store.write: meta may not set {clash}")
    directory.mkdir(parents=True, exist_ok=True)
    # through JSON once, so the hashes are of what a load will read back (tuples as lists, ...)
    body = json.loads(json.dumps({**meta, "format_version": FORMAT_VERSION, "artefact": artefact},
                                 default=_plain))
    body["save_id"] = save_id = _sha256(_canonical(body))[:32]
    listed = {}
    for name, content in files.items():
        _check_name(directory / manifest, name)
        if name == manifest or name == manifest + ".tmp":
            raise ValueError(f"store.write: a data file may not be named {name!r}")
        data = _json_bytes({**content, SAVE_ID: save_id}) if isinstance(content, dict) else _with_id(content, save_id)
        (directory / name).write_bytes(data)
        listed[name] = {"sha256": _sha256(data), "size": len(data)}
    body["files"] = listed
    body["manifest_sha256"] = _sha256(_canonical(body))
    tmp = directory / (manifest + ".tmp")
    tmp.write_bytes(_json_bytes(body))
    os.replace(tmp, directory / manifest)
    return directory


def _with_id(archive: bytes, save_id: str) -> bytes:
    """`archive` (an ``.npz``) with the member `SAVE_ID` appended (the others are not rewritten)."""
    buf = io.BytesIO(archive)
    member = io.BytesIO()
    np.lib.format.write_array(member, np.array(save_id), allow_pickle=False)
    with zipfile.ZipFile(buf, "a", compression=zipfile.ZIP_DEFLATED) as zf:
        if SAVE_ID + ".npy" in zf.namelist():
            raise ValueError(f"store.write: an archive may not hold an array named {SAVE_ID!r}")
        zf.writestr(SAVE_ID + ".npy", member.getvalue())
    return buf.getvalue()


def _check_name(where, name) -> None:
    if not isinstance(name, str) or not name or name in (".", "..") or "/" in name or "\\" in name:
        raise StoreError(where, f"file name {name!r} is not a plain file name")


def _unique_keys(pairs):
    out = {}
    for k, v in pairs:
        if k in out:
            raise ValueError(f"key {k!r} appears twice")
        out[k] = v
    return out


def _parse_json(path: Path, data: bytes):
    """JSON strictly: UTF-8, no repeated key (a `StoreError` otherwise); `Stored.field` refuses
    the infinities and nan where a finite number must be."""
    try:
        return json.loads(data.decode("utf-8"), object_pairs_hook=_unique_keys)
    except (ValueError, RecursionError) as exc:  # UnicodeDecodeError is a ValueError
        raise StoreError(path, f"not valid JSON ({exc})") from None


def _read_bounded(path: Path, limit: int, saved: bool = False) -> bytes:
    try:
        with open(path, "rb") as f:
            data = f.read(limit + 1)
    except FileNotFoundError:
        raise StoreError(path, "missing") from None
    except OSError as exc:
        raise StoreError(path, f"cannot be read ({exc.strerror or exc})") from None
    if len(data) > limit:
        raise StoreError(path, f"larger than the {limit:,} bytes it had when saved" if saved else
                         f"larger than {limit:,} bytes: not a file this ncsbdd wrote")
    return data


def peek(directory: str | os.PathLike, manifest: str) -> dict:
    """The folder's manifest, read as a JSON object without the checks of `open_artefact`: to
    choose the reader to hand the folder to (which then checks everything).

    Raises
    ------
    StoreError
        When the folder or the manifest is missing, or the manifest is not a JSON object.
    """
    path = Path(directory) / manifest
    if not Path(directory).is_dir():
        raise StoreError(directory, "not a folder holding a saved artefact")
    meta = _parse_json(path, _read_bounded(path, MANIFEST_LIMIT))
    if not isinstance(meta, dict):
        raise StoreError(path, "not a JSON object")
    return meta


@dataclass(frozen=True)
class ArraySpec:
    """What an array of a saved file must be.

    Attributes
    ----------
    kinds : str
        Allowed numpy dtype kinds (``"i"``, ``"u"``, ``"b"``, ``"f"``, ``"U"``).
    shape : tuple of (int or None)
        The shape; None where any length goes (the length is then checked by the caller).
    lo, hi : int or float, optional
        Every element in ``[lo, hi]`` (numbers only).
    allow_nan : bool
        Floats are always finite, but nan is allowed here (a growth box's centre where the flow
        is not finite).
    """

    kinds: str
    shape: tuple
    lo: float | None = None
    hi: float | None = None
    allow_nan: bool = False


class Stored:
    """A saved artefact whose manifest and files were checked against their sha256.

    Made by `open_artefact`. `meta` is the manifest; `field`, `arrays`, `bytes` and `json` read
    from it and its files, every failure a `StoreError` naming the file.
    """

    def __init__(self, directory: Path, manifest: str, meta: dict, contents: dict[str, bytes]):
        self.directory, self.manifest, self.meta = directory, manifest, meta
        self._contents = contents

    @property
    def manifest_path(self) -> Path:
        return self.directory / self.manifest

    def fail(self, why: str, file: str | None = None):
        """Raise the `StoreError` of `file` (default the manifest)."""
        raise StoreError(self.directory / (file or self.manifest), why)

    def require(self, ok, why: str, file: str | None = None) -> None:
        """Refuse the artefact unless `ok` (`why` says what is wrong with `file`)."""
        if not ok:
            self.fail(why, file)

    def check_id(self, file: str) -> None:
        """Refuse `file` unless it carries the manifest's save_id (it was saved with it)."""
        want = self.meta.get("save_id")
        if file.endswith(".json"):
            data = self.json(file)
            got = data.get(SAVE_ID) if isinstance(data, dict) else None
        elif file.endswith(".npz"):
            got = self.arrays(file, {SAVE_ID: ArraySpec("U", ())})[SAVE_ID].item()
        else:
            self.fail(f"lists {file!r}, which is neither an archive nor JSON")
        self.require(isinstance(want, str) and got == want,
                     "belongs to another saved artefact (its save_id is not the manifest's)", file)

    def bytes(self, file: str) -> bytes:
        """The checked content of `file`."""
        if file not in self._contents:
            self.fail(f"lists no file {file!r}")
        return self._contents[file]

    def json(self, file: str):
        """The checked content of `file`, parsed as JSON."""
        return _parse_json(self.directory / file, self.bytes(file))

    def field(self, key: str, kinds: type | tuple, *, lo=None, hi=None, choices: Iterable | None = None,
              within: Mapping | None = None, file: str | None = None):
        """`within[key]` (default the manifest), refused unless of a type in `kinds` (bool is
        not an int, int is a float), in ``[lo, hi]`` and among `choices`; `within` is read from
        `file` (named in the refusal; default the manifest)."""
        src = self.meta if within is None else within
        if not isinstance(src, Mapping) or key not in src:
            self.fail(f"no {key!r}", file)
        value = src[key]
        kinds = kinds if isinstance(kinds, tuple) else (kinds,)
        ok = any(_is(value, k) for k in kinds)
        if not ok:
            self.fail(f"{key!r} is {_short(value)}, expected {' or '.join(k.__name__ for k in kinds)}", file)
        if isinstance(value, float) and not math.isfinite(value):
            self.fail(f"{key!r} is {_short(value)}, not a finite number", file)
        if lo is not None and _is_number(value) and value < lo or hi is not None and _is_number(value) and value > hi:
            self.fail(f"{key!r} is {_short(value)}, outside [{lo}, {hi}]", file)
        if choices is not None and value not in tuple(choices):
            self.fail(f"{key!r} is {_short(value)}, expected one of {tuple(choices)}", file)
        return value

    def arrays(self, file: str, specs: Mapping[str, ArraySpec]) -> dict:
        """The arrays of the ``.npz`` `file` named in `specs`, each checked against its spec.

        Returns
        -------
        dict of str to numpy.ndarray
            The arrays of `specs`, by name.
        """
        path = self.directory / file
        try:
            with np.load(io.BytesIO(self.bytes(file)), allow_pickle=False) as z:
                names = set(z.files)
                missing = [k for k in specs if k not in names]
                if missing:
                    self.fail(f"no array {missing[0]!r}", file)
                data = {k: z[k] for k in specs}
        except StoreError:
            raise
        except Exception as exc:  # noqa: BLE001  whatever numpy or zipfile says of a bad archive
            raise StoreError(path, f"not a readable .npz archive ({type(exc).__name__}: {exc})") from None
        for name, arr in data.items():
            self._check_array(file, name, arr, specs[name])
        return data

    def _check_array(self, file: str, name: str, arr: np.ndarray, spec: ArraySpec) -> None:
        if arr.dtype.kind not in spec.kinds:
            self.fail(f"array {name!r} has dtype {arr.dtype}, expected kind {spec.kinds!r}", file)
        if arr.ndim != len(spec.shape) or any(w is not None and w != s for w, s in zip(spec.shape, arr.shape)):
            want = tuple("*" if w is None else w for w in spec.shape)
            self.fail(f"array {name!r} has shape {arr.shape}, expected {want}", file)
        if arr.dtype.kind == "f":
            bad = np.isinf(arr) if spec.allow_nan else ~np.isfinite(arr)
            if bad.any():
                self.fail(f"array {name!r} holds a value that is not finite", file)
        if arr.size and arr.dtype.kind in "iuf" and (spec.lo is not None or spec.hi is not None):
            vals = arr[~np.isnan(arr)] if arr.dtype.kind == "f" else arr
            low = spec.lo is not None and vals.size and vals.min() < spec.lo
            if low or spec.hi is not None and vals.size and vals.max() > spec.hi:
                self.fail(f"array {name!r} holds values in [{vals.min()}, {vals.max()}], outside "
                          f"[{spec.lo}, {spec.hi}]", file)

    def sorted_unique(self, file: str, name: str, arr: np.ndarray) -> None:
        """Refuse `arr` unless strictly increasing (the sorted keys a search relies on)."""
        self.require(arr.size < 2 or bool(np.all(arr[1:] > arr[:-1])),
                     f"array {name!r} is not strictly increasing", file)

    def parse(self, what: str, build: Callable, *args, file: str | None = None):
        """`build(*args)`, any error it raises on malformed saved values becoming the
        `StoreError` of `file` (default the manifest) about `what`."""
        try:
            return build(*args)
        except StoreError:
            raise
        except Exception as exc:  # noqa: BLE001  a constructor's own check of a forged value
            self.fail(f"{what} is malformed ({type(exc).__name__}: {exc})", file)


def _short(value) -> str:
    """`repr(value)`, cut to a line (a refused value may be a whole table)."""
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _is(value, kind: type) -> bool:
    if kind is bool:
        return isinstance(value, bool)
    if kind is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if kind is float:
        return _is_number(value)
    if kind is type(None):
        return value is None
    return isinstance(value, kind)


def open_artefact(directory: str | os.PathLike, manifest: str, artefacts: str | tuple[str, ...],
                  what: str) -> Stored:
    """Read and check a folder written by `write`.

    Parameters
    ----------
    directory : str or path-like
    manifest : str
        The manifest's file name.
    artefacts : str or tuple of str
        The artefacts the caller reads (the manifest's ``artefact`` must be one).
    what : str
        Named in the messages (``"model"``, ``"controller"``).

    Raises
    ------
    StoreError
        When the folder or the manifest is missing, the manifest is not valid JSON, is of
        another format version or another artefact, or was changed since it was written, or a
        file it lists is missing or differs from what was written (size or sha256).
    """
    directory = Path(directory)
    path = directory / manifest
    if not directory.is_dir():
        raise StoreError(directory, f"not a folder holding a saved {what}")
    meta = _parse_json(path, _read_bounded(path, MANIFEST_LIMIT))
    if not isinstance(meta, dict):
        raise StoreError(path, "not a JSON object")
    version = meta.get("format_version")
    if version != FORMAT_VERSION or isinstance(version, bool):
        raise StoreError(path, f"a saved {what} of format {version!r}; this ncsbdd reads format "
                               f"{FORMAT_VERSION} only: re-run to make it again")
    body = {k: v for k, v in meta.items() if k != "manifest_sha256"}
    if meta.get("manifest_sha256") != _sha256(_canonical(body)):
        raise StoreError(path, "changed since it was saved (its sha256 differs from the one it records)")
    allowed = (artefacts,) if isinstance(artefacts, str) else tuple(artefacts)
    if meta.get("artefact") not in allowed:
        raise StoreError(path, f"holds a {meta.get('artefact')!r}, not a {what} ({' or '.join(allowed)})")
    listed = meta.get("files")
    if not isinstance(listed, dict):
        raise StoreError(path, "'files' is not a table of files")
    contents = {}
    for name, rec in listed.items():
        _check_name(path, name)
        if (not isinstance(rec, dict) or not _is(rec.get("size"), int) or rec["size"] < 0
                or not isinstance(rec.get("sha256"), str)):
            raise StoreError(path, f"the record of {name!r} is not a size and a sha256")
        file = directory / name
        data = _read_bounded(file, rec["size"], saved=True)
        if len(data) != rec["size"]:
            raise StoreError(file, f"{len(data):,} bytes, {rec['size']:,} when saved (truncated or emptied)")
        if _sha256(data) != rec["sha256"]:
            raise StoreError(file, "changed since it was saved (its sha256 differs from the manifest's)")
        contents[name] = data
    stored = Stored(directory, manifest, meta, contents)
    for name in contents:
        stored.check_id(name)
    return stored
