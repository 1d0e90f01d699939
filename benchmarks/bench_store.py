"""Saved files that never lie (issue 23): corrupted copies of every saved kind, loaded and queried.

Every kind of artefact is saved once from small problems (the concise model on the explicit and
the BDD backend; the table, BDD and one-choice concise controllers; the growth-bound model and
its controllers, solved on the explicit and the BDD backend, on an ideal network and an NCS).
Then each copy is corrupted one way (`CORRUPTIONS`: bit flips, truncation, a deleted or
emptied file, an edited JSON value, an array changed and re-zipped with good zip CRCs, the
same with the manifest's record of the file updated, an extra junk file, a file or the
manifest swapped in from another artefact), loaded in a worker process with
``nb.Controller.load(dir, problem)`` or ``nb.SymbolicModel.load(dir, problem)`` under a
per-copy timeout and, if it loads, queried (`answer`: the counts, the arrays, the BDDs node for
node, the enabled table, the inputs and the choice at winning entries) against the original. Each copy
ends as one of: refused (an `NcsbddError`), loaded and the same, loaded and different, a raw
exception (anything else), a hang. The exit status is nonzero unless there are no raw
exceptions, hangs or different answers.

Run ``python -m benchmarks.bench_store --copies 10000``; ``tests/test_store.py`` runs the same
machinery on a few hundred copies.
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import multiprocessing as mp
import shutil
import sys
import tempfile
import time
import zipfile
from collections import Counter
from pathlib import Path

import numpy as np

import ncsbdd as nb
from ncsbdd.bdd import dump

ROOT = Path(__file__).resolve().parent.parent

#: the ways a copy is corrupted, drawn uniformly
CORRUPTIONS = ("bit_flip", "truncate", "delete", "empty", "json_edit", "rezip", "rezip_listed", "junk_file",
               "swap_file", "swap_manifest")
OUTCOMES = ("refused", "same", "different", "raw", "hang")
#: winning entries (evenly spaced) asked one at a time (`enabled_inputs`, `choose`) per loaded
#: copy, beside the whole enabled table: a BDD controller answers each in about 1 ms
QUERIED = 32

#: a tiny plant without delta-GAS: the growth-bound model (as tests/test_growth.py's)
GROWTH = """
plant lin {
    state x1 in [-1, 1]
    state x2 in [-1, 1]
    input u in [-1, 1]
    der x1 = x2
    der x2 = -x1 - 0.5*x2 + u
    abstraction = growth_bound
}
NETWORK
quantize {
    QUANTIZE
}
safe box over x1, x2 { [-0.8, 0.8] x [-0.8, 0.8] }
reach home over x1, x2 { target [-0.2, 0.2] x [-0.2, 0.2] }
synthesize { spec = home }
"""
#: (network, quantization) of each growth-bound problem: an NCS with N = 1..2 (at 0.2 and 0.5 no
#: cell of it wins)
NETWORKS = {"ideal": ("network {\n    ideal\n    sampling = 0.3\n}", "state = 0.2\n    input = 0.5"),
            "ncs": ("network {\n    sampling = 0.3; bandwidth = 1e6; compute = [0, 0]\n    delay = [0, 0.25]\n}",
                    "state = 0.1\n    input = 0.25")}


def artefacts(workdir: Path, quick: bool = False) -> list[dict]:
    """Save every kind once under `workdir`: a list of ``{name, path, problem, loader, answer}``.

    `quick` (the test's): each kind once, not on each problem (the concise model on loop a
    only, the growth-bound NCS on the explicit backend only).
    """
    out = []

    def add(name, obj, problem, loader):
        path = obj.save(workdir / name)
        out.append({"name": name, "path": Path(path), "problem": problem, "loader": loader, "answer": answer(obj)})

    model_load, ctrl_load = nb.SymbolicModel.load, nb.Controller.load
    # the concise model: loop b (N = 2..4) and loop a (N = 1..3: the hold-count-1 successors)
    loop_b = nb.load(ROOT / "specs/borri2012_loop_b_coarse.ncs").with_quantization(mu_x=0.25, mu_u=5.0)
    loop_a = nb.load(ROOT / "specs/borri2012_loop_a_coarse.ncs").with_quantization(mu_x=0.2, mu_u=2.0)
    box_b = nb.spec.safe(("z1", "z2"), [-0.5, -0.5], [0.5, 0.5])
    home_a = nb.spec.reach(("x1", "x2"), [-0.3, -0.3], [0.3, 0.3])
    for problem, spec, tag in ((loop_b, box_b, "b"), (loop_a, home_a, "a"))[quick:]:
        for backend in ("explicit", "bdd"):
            model = nb.abstract(problem, backend=backend)
            ctrl = nb.synthesize(model, spec)  # first: the BDD game declares its vectors in the model's manager
            add(f"concise_model_{tag}_{backend}", model, problem, model_load)
            add(f"concise_{'table' if backend == 'explicit' else 'bdd'}_controller_{tag}", ctrl, problem, ctrl_load)
    lazy_b = nb.load(ROOT / "specs/borri2012_loop_b_coarse.ncs")
    add("concise_choice_controller_b", nb.synthesize(lazy_b, lazy=True, x0=[0.5, 0.5]), lazy_b, ctrl_load)
    workdir.mkdir(parents=True, exist_ok=True)
    for net, (network, quantize) in NETWORKS.items():
        path = workdir / f"growth_{net}.ncs"
        path.write_text(GROWTH.replace("NETWORK", network).replace("QUANTIZE", quantize))
        problem = nb.load(path)
        for backend in ("explicit",) if quick and net == "ncs" else ("explicit", "bdd"):
            model = nb.abstract(problem, backend=backend)
            # the growth-bound model's own reader where `SymbolicModel.load` reads the concise one only
            loader = model_load if isinstance(model, nb.SymbolicModel) else type(model).load
            ctrl = nb.synthesize(model)
            add(f"growth_model_{net}_{backend}", model, problem, loader)
            add(f"growth_controller_{net}_{backend}", ctrl, problem, ctrl_load)
    return out


def _bdd_table(mgr, u) -> tuple:
    """The BDD `u` node for node (its dump, read back), with the variable order."""
    buf = io.BytesIO()
    mgr.dump(buf, {"u": u})
    buf.seek(0)
    saved = dump.read(buf)
    return (tuple(saved.var_order), tuple(saved.vectors), np.array(saved.nodes, dtype=np.int64).reshape(-1, 5),
            tuple(saved.roots))


def answer(obj) -> dict:
    """What a model or controller answers: counts, arrays, BDDs node for node, enabled inputs."""
    # not the class: a growth-bound controller solved on BDDs is saved (and read back) as its table
    out: dict = {"representation": getattr(obj, "representation", "model")}
    if hasattr(obj, "arrays"):  # a model
        out["counts"], out["backend"] = obj.counts(), obj.backend
        for name in ("step", "free", "delta", "radius", "lo_off", "hi_off"):
            if hasattr(obj.arrays, name):
                out[f"arrays.{name}"] = np.asarray(getattr(obj.arrays, name))
        if hasattr(obj, "manager"):
            for name in ("valid", "relation", "end", "step"):
                u = getattr(obj, name)
                out[f"bdd.{name}"] = None if u is None else _bdd_table(obj.manager, u)
        return out
    out["counts"] = (obj.winning, obj.initial_winning)
    out["meta"] = (obj.kind, obj.spec_name, obj.theta_s, obj.a0, obj.n_min, obj.n_max, obj.backend)
    out["initial_points"] = np.asarray(obj.initial_points())
    for name in ("key", "rank", "xi_next", "one_row", "one_rows", "initial_entries", "path_states", "path_length",
                 "post", "choice", "one_next", "entries", "words", "path_bits"):
        if hasattr(obj, name):
            out[name] = np.asarray(getattr(obj, name))
    if hasattr(obj, "key"):  # the concise controllers: the enabled table, and the queries one at a time
        table = obj.enabled_table
        out["enabled"] = np.asarray(table() if callable(table) else table)
        at = np.unique(np.linspace(0, obj.key.size - 1, min(obj.key.size, QUERIED)).astype(int)) if obj.key.size else []
        out["inputs"] = [tuple(obj.enabled_inputs(int(i)).tolist()) for i in at]
        out["choose"] = [obj.choose(int(i)) for i in at]
    return out


def same(a, b) -> bool:
    """Equal answers (nan equal to nan: a growth box's centre where the flow is not finite)."""
    if isinstance(a, dict) or isinstance(b, dict):
        return isinstance(a, dict) and isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        return (a.shape == b.shape and a.dtype.kind == b.dtype.kind
                and np.array_equal(a, b, equal_nan=a.dtype.kind == "f"))
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return type(a) is type(b) and a == b


# ---- corruptions ---------------------------------------------------------------------------------

def _files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.is_file())


def _manifest(folder: Path) -> Path:
    return folder / ("model.json" if (folder / "model.json").exists() else "controller.json")


def _edit_leaf(value, rng):
    """`value` with one leaf changed (a number moved, a flag flipped, a name extended)."""
    if isinstance(value, dict) and value:
        k = list(value)[rng.integers(len(value))]
        return {**value, k: _edit_leaf(value[k], rng)}
    if isinstance(value, list) and value:
        i = int(rng.integers(len(value)))
        return value[:i] + [_edit_leaf(value[i], rng)] + value[i + 1:]
    if isinstance(value, bool):
        return not value
    if isinstance(value, int):
        return value + int(rng.choice([-1, 1, 2]))
    if isinstance(value, float):  # a move without a fixed point (x * 1.5 + 0.25 keeps -0.5)
        return value + 0.5 if np.isfinite(value) else 0.0
    if isinstance(value, str):
        return value + "x" if not value or rng.random() < 0.5 else value[:-1]
    return 1 if value is None else None


def corrupt(folder: Path, how: str, others: list[Path], rng) -> None:
    """Corrupt the copy `folder` one way (`CORRUPTIONS`); `others`: folders of other artefacts."""
    files = _files(folder)
    target = files[int(rng.integers(len(files)))]
    if how == "bit_flip":
        data = bytearray(target.read_bytes())
        for _ in range(int(rng.integers(1, 4))):
            if data:
                i = int(rng.integers(len(data)))
                data[i] ^= 1 << int(rng.integers(8))
        target.write_bytes(bytes(data))
    elif how == "truncate":
        data = target.read_bytes()
        target.write_bytes(data[: int(rng.integers(len(data)))] if data else b"")
    elif how == "delete":
        target.unlink()
    elif how == "empty":
        target.write_bytes(b"")
    elif how == "json_edit":
        target = [f for f in files if f.suffix == ".json"]
        target = target[int(rng.integers(len(target)))]
        target.write_text(json.dumps(_edit_leaf(json.loads(target.read_text()), rng), indent=1))
    elif how in ("rezip", "rezip_listed"):
        npz = [f for f in files if f.suffix == ".npz"]
        target = npz[int(rng.integers(len(npz)))]
        with np.load(target, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        names = [k for k, v in arrays.items() if v.size and v.dtype.kind in "iubfU"]
        assert names, (target, {k: (v.dtype, v.shape) for k, v in arrays.items()})
        k = names[int(rng.integers(len(names)))]
        flat = arrays[k].reshape(-1).copy()
        i = int(rng.integers(flat.size))
        kind = flat.dtype.kind
        flat[i] = (not flat[i]) if kind == "b" else (flat[i] + "x") if kind == "U" else flat[i] + 1
        arrays[k] = flat.reshape(arrays[k].shape)
        np.savez_compressed(target, **arrays)  # good zip CRCs: only the sha256 can tell
        with zipfile.ZipFile(target) as zf:
            assert zf.testzip() is None
        if how == "rezip_listed":  # the file's record updated as well; the manifest's own sha256 not
            man = _manifest(folder)
            meta = json.loads(man.read_text())
            if isinstance(meta.get("files"), dict) and target.name in meta["files"]:
                data = target.read_bytes()
                meta["files"][target.name] = {"sha256": hashlib.sha256(data).hexdigest(), "size": len(data)}
                man.write_text(json.dumps(meta, indent=1))
    elif how == "junk_file":
        (folder / f"junk{int(rng.integers(1000))}.npz").write_bytes(rng.bytes(int(rng.integers(1, 4096))))
    elif how in ("swap_file", "swap_manifest"):
        other = others[int(rng.integers(len(others)))]
        if how == "swap_manifest":
            shutil.copyfile(_manifest(other), _manifest(folder))
        else:
            theirs = _files(other)
            same_name = [f for f in theirs if (folder / f.name).exists()]
            src = (same_name or theirs)[int(rng.integers(len(same_name or theirs)))]
            shutil.copyfile(src, folder / src.name if same_name else target)
    else:
        raise ValueError(how)


# ---- loading, in a worker that can be killed ------------------------------------------------------

def _outcome(item: dict, folder: str) -> tuple[str, str]:
    try:
        loaded = item["loader"](folder, item["problem"])
        got = answer(loaded)
    except nb.NcsbddError as exc:
        return "refused", type(exc).__name__
    except Exception as exc:  # noqa: BLE001  what the measurement counts
        return "raw", f"{type(exc).__name__}: {str(exc)[:120]}"
    return ("same", "") if same(got, item["answer"]) else ("different", "")


def _worker(conn, items) -> None:
    while True:
        job = conn.recv()
        if job is None:
            return
        index, folder = job
        conn.send(_outcome(items[index], folder))


class Loader:
    """A worker process that loads copies; killed and restarted when one takes past `timeout`."""

    def __init__(self, items: list[dict], timeout: float):
        self.items, self.timeout = items, timeout
        self.ctx = mp.get_context("fork")  # the worker inherits the problems and the answers
        self._start()

    def _start(self):
        self.conn, child = self.ctx.Pipe()
        self.proc = self.ctx.Process(target=_worker, args=(child, self.items), daemon=True)
        self.proc.start()

    def load(self, index: int, folder: Path) -> tuple[str, str]:
        self.conn.send((index, str(folder)))
        if self.conn.poll(self.timeout):
            try:
                return self.conn.recv()
            except EOFError:  # the worker died (a crash in C): counted as raw
                self.proc.join()
                self._start()
                return "raw", f"worker died (exit {self.proc.exitcode})"
        self.proc.kill()
        self.proc.join()
        self._start()
        return "hang", f"no answer in {self.timeout} s"

    def close(self):
        self.conn.send(None)
        self.proc.join(5)


def fuzz(copies: int, seed: int = 0, timeout: float = 20.0, workdir: Path | None = None,
         items: list[dict] | None = None) -> dict:
    """Save every kind (unless `items` are given), corrupt `copies` copies, load and query each.

    Returns
    -------
    dict
        ``totals`` (outcome -> copies), ``by_kind`` (corruption -> outcome -> copies), ``raw``
        (exception -> copies), ``refused_as`` (error class -> copies), ``examples`` (a few copies
        per bad outcome), ``artefacts``, ``seconds``.
    """
    rng = np.random.default_rng(seed)
    with tempfile.TemporaryDirectory(prefix="bench_store_") as tmp:
        tmp = Path(tmp)
        items = items or artefacts(workdir or tmp / "saved")
        loader = Loader(items, timeout)
        try:
            for i, item in enumerate(items):  # the clean copy loads and answers the same
                got = loader.load(i, item["path"])
                if got[0] != "same":
                    raise RuntimeError(f"{item['name']}: a clean copy gives {got}")
            totals, by_kind, raw, refused_as, examples = (Counter(), {k: Counter() for k in CORRUPTIONS}, Counter(),
                                                          Counter(), [])
            t0 = time.perf_counter()
            for c in range(copies):
                i = int(rng.integers(len(items)))
                how = CORRUPTIONS[int(rng.integers(len(CORRUPTIONS)))]
                folder = tmp / f"copy{c}"
                shutil.copytree(items[i]["path"], folder)
                corrupt(folder, how, [it["path"] for j, it in enumerate(items) if j != i], rng)
                result, detail = loader.load(i, folder)
                totals[result] += 1
                by_kind[how][result] += 1
                if result == "raw":
                    raw[detail.split(":")[0]] += 1
                if result == "refused":
                    refused_as[detail] += 1
                if result in ("raw", "hang", "different") and len(examples) < 20:
                    examples.append({"copy": c, "artefact": items[i]["name"], "corruption": how, "outcome": result,
                                     "detail": detail})
                shutil.rmtree(folder)
            seconds = time.perf_counter() - t0
        finally:
            loader.close()
    return {"totals": dict(totals), "by_kind": {k: dict(v) for k, v in by_kind.items()}, "raw": dict(raw),
            "refused_as": dict(refused_as),
            "examples": examples, "artefacts": [it["name"] for it in items], "seconds": seconds}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_store")
    parser.add_argument("--copies", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timeout", type=float, default=20.0, help="seconds a load may take before it is a hang")
    args = parser.parse_args(argv)
    r = fuzz(args.copies, args.seed, args.timeout)
    print(f"{len(r['artefacts'])} artefacts: {', '.join(r['artefacts'])}")
    print(f"{args.copies:,} corrupted copies in {r['seconds']:.1f} s (seed {args.seed}, timeout {args.timeout} s)\n")
    print(f"{'corruption':>14} " + " ".join(f"{o:>9}" for o in OUTCOMES))
    for how in CORRUPTIONS:
        print(f"{how:>14} " + " ".join(f"{r['by_kind'][how].get(o, 0):>9,}" for o in OUTCOMES))
    print(f"{'total':>14} " + " ".join(f"{r['totals'].get(o, 0):>9,}" for o in OUTCOMES))
    print(f"\nrefused as: {', '.join(f'{k} {v:,}' for k, v in sorted(r['refused_as'].items()))}")
    print(f"raw exceptions: {sum(r['raw'].values())} {r['raw'] or ''}; hangs: {r['totals'].get('hang', 0)}; "
          f"loads that answer differently: {r['totals'].get('different', 0)}")
    for e in r["examples"]:
        print("  ", e)
    bad = sum(r["totals"].get(o, 0) for o in ("raw", "hang", "different"))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
