"""Saved files that never lie (`ncsbdd.store`): every failure to read is a `StoreError` naming the
file, and corrupted copies of every saved kind are refused or answer as the original."""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest

import ncsbdd as nb
from ncsbdd import store
from ncsbdd.cli import main
from ncsbdd.errors import StoreError

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # the fuzz machinery is the benchmark's (`python -m benchmarks.bench_store`)
    sys.path.insert(0, str(ROOT))
from benchmarks import bench_store  # noqa: E402


# ---- store.py alone, on a toy artefact ---------------------------------------------------------

def toy(folder: Path) -> Path:
    return store.write(folder, "thing.json", "toy", {"n": 3, "name": "a", "x": [1.5, float("inf")], "t": float("inf")},
                       {"arrays.npz": store.npz_bytes(k=np.arange(3), f=np.array([0.5, 1.0])),
                        "names.json": {"list": ["p", "q"]}})


def read_toy(folder: Path) -> store.Stored:
    stored = store.open_artefact(folder, "thing.json", "toy", "toy")
    spec = {"k": store.ArraySpec("i", (stored.field("n", int),), lo=0, hi=2), "f": store.ArraySpec("f", (2,))}
    stored.arrays("arrays.npz", spec)
    stored.json("names.json")
    return stored


def resign(folder: Path, manifest: str) -> None:
    """Record the files as they are now, sha256 and all: what a forger (or a bug) writing around
    `store.write` does; the documented canonical body is sorted keys without spaces."""
    meta = json.loads((folder / manifest).read_text())
    for name in meta["files"]:
        data = (folder / name).read_bytes()
        meta["files"][name] = {"sha256": hashlib.sha256(data).hexdigest(), "size": len(data)}
    body = {k: v for k, v in meta.items() if k != "manifest_sha256"}
    meta["manifest_sha256"] = hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":"),
                                                        ensure_ascii=True).encode()).hexdigest()
    (folder / manifest).write_text(json.dumps(meta, indent=1))


def test_round_trip_keeps_values_and_records_every_file(tmp_path):
    stored = read_toy(toy(tmp_path / "t"))
    assert stored.meta["n"] == 3 and stored.meta["x"] == [1.5, float("inf")]
    assert set(stored.meta["files"]) == {"arrays.npz", "names.json"}
    for name, rec in stored.meta["files"].items():
        data = (tmp_path / "t" / name).read_bytes()
        assert rec == {"sha256": hashlib.sha256(data).hexdigest(), "size": len(data)}
    got = stored.arrays("arrays.npz", {"k": store.ArraySpec("i", (3,))})
    assert got["k"].tolist() == [0, 1, 2]


def _flip(path: Path, at: int = -30) -> None:
    data = bytearray(path.read_bytes())
    data[at] ^= 0x10
    path.write_bytes(bytes(data))


def _rezip(path: Path, **changes) -> None:
    """Re-save the archive with `changes` (good zip CRCs, the save_id kept)."""
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    np.savez_compressed(path, **{**arrays, **changes})


def _edit_json(path: Path, **changes) -> None:
    path.write_text(json.dumps({**json.loads(path.read_text()), **changes}, indent=1))


def _drop(path: Path, key: str) -> None:
    """Remove `key` from a JSON object file or an archive."""
    if path.suffix == ".json":
        path.write_text(json.dumps({k: v for k, v in json.loads(path.read_text()).items() if k != key}))
        return
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files if k != key}
    np.savez_compressed(path, **arrays)


@pytest.mark.parametrize("damage, file, says", [
    (lambda d: (d / "arrays.npz").unlink(), "arrays.npz", "missing"),
    (lambda d: (d / "thing.json").unlink(), "thing.json", "missing"),
    (lambda d: (d / "arrays.npz").write_bytes(b""), "arrays.npz", "truncated or emptied"),
    (lambda d: (d / "arrays.npz").write_bytes((d / "arrays.npz").read_bytes()[:-7]), "arrays.npz", "truncated"),
    (lambda d: (d / "arrays.npz").write_bytes((d / "arrays.npz").read_bytes() + b"x"), "arrays.npz",
     "larger than the .* bytes it had when saved"),
    (lambda d: _flip(d / "arrays.npz"), "arrays.npz", "sha256 differs"),
    (lambda d: _rezip(d / "arrays.npz", k=np.array([0, 1, 7])), "arrays.npz", "when saved|sha256 differs"),
    (lambda d: _flip(d / "names.json", 5), "names.json", "sha256 differs"),
    (lambda d: _edit_json(d / "thing.json", n=4), "thing.json", "changed since it was saved"),
    (lambda d: (d / "thing.json").write_text("{\"n\": 3,"), "thing.json", "not valid JSON"),
    (lambda d: (d / "thing.json").write_bytes(b"\xff\xfe{}"), "thing.json", "not valid JSON"),
    (lambda d: (d / "thing.json").write_text("[1, 2]"), "thing.json", "not a JSON object"),
    (lambda d: _edit_json(d / "thing.json", format_version=2), "thing.json", "format 2.*re-run"),
    (lambda d: _edit_json(d / "thing.json", format_version=store.FORMAT_VERSION + 1), "thing.json",
     f"format {store.FORMAT_VERSION + 1}"),
    (lambda d: (_edit_json(d / "thing.json", artefact="other"), resign(d, "thing.json")), "thing.json",
     "holds a 'other'"),
])
def test_each_failure_is_a_store_error_naming_the_file(tmp_path, damage, file, says):
    folder = toy(tmp_path / "t")
    damage(folder)
    with pytest.raises(StoreError, match=says) as exc:
        read_toy(folder)
    assert exc.value.path == str(folder / file)


def test_an_extra_file_is_ignored_and_a_missing_folder_refused(tmp_path):
    folder = toy(tmp_path / "t")
    (folder / "notes.txt").write_text("mine")
    assert read_toy(folder).meta["name"] == "a"
    with pytest.raises(StoreError, match="not a folder"):
        read_toy(tmp_path / "nowhere")


@pytest.mark.parametrize("forge, file, says", [
    (lambda d: _rezip(d / "arrays.npz", k=np.array([0.0, 1.0, 2.0])), "arrays.npz", "dtype float64"),
    (lambda d: _rezip(d / "arrays.npz", k=np.arange(4)), "arrays.npz", r"shape \(4,\)"),
    (lambda d: _rezip(d / "arrays.npz", k=np.array([0, 1, 5])), "arrays.npz", "outside"),
    (lambda d: _rezip(d / "arrays.npz", f=np.array([0.5, np.nan])), "arrays.npz", "not finite"),
    (lambda d: _rezip(d / "arrays.npz", save_id=np.array("0" * 32)), "arrays.npz", "another saved artefact"),
    (lambda d: (d / "arrays.npz").write_bytes(b"PK\x03\x04 not a zip"), "arrays.npz", "not a readable .npz"),
    (lambda d: (d / "names.json").write_text('{"list": 1, "list": 2}'), "names.json", "appears twice"),
    (lambda d: _drop(d / "thing.json", "n"), "thing.json", "no 'n'"),
    (lambda d: _drop(d / "arrays.npz", "f"), "arrays.npz", "no array 'f'"),
    (lambda d: _edit_json(d / "thing.json", n=True), "thing.json", "expected int"),
    (lambda d: _edit_json(d / "thing.json", n=float("nan")), "thing.json", "expected int"),
])
def test_files_forged_with_good_checksums_are_checked_for_type_shape_and_range(tmp_path, forge, file, says):
    folder = toy(tmp_path / "t")
    forge(folder)
    resign(folder, "thing.json")
    with pytest.raises(StoreError, match=says) as exc:
        read_toy(folder)
    assert exc.value.path == str(folder / file)


def test_a_non_finite_number_is_refused_where_a_finite_one_must_be(tmp_path):
    folder = toy(tmp_path / "t")
    stored = store.open_artefact(folder, "thing.json", "toy", "toy")
    assert stored.field("x", list) == [1.5, float("inf")]  # a label's unbounded side, kept
    with pytest.raises(StoreError, match="'t' is inf, not a finite number"):
        stored.field("t", float)


# ---- every saved kind, forged past its checksums -----------------------------------------------

@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """The benchmark's artefacts (every kind, `quick`), by name."""
    return {it["name"]: it for it in bench_store.artefacts(tmp_path_factory.mktemp("saved"), quick=True)}


def _copy(item, tmp_path) -> Path:
    folder = tmp_path / item["name"]
    for f in item["path"].iterdir():
        (folder / f.name).parent.mkdir(parents=True, exist_ok=True)
        (folder / f.name).write_bytes(f.read_bytes())
    return folder


def _arrays(path: Path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


@pytest.mark.parametrize("name, file, change, says", [
    ("concise_table_controller_a", "controller.npz", lambda a: {"key": a["key"][::-1]}, "not strictly increasing"),
    ("concise_table_controller_a", "controller.npz", lambda a: {"key": a["key"].astype(float)}, "dtype float64"),
    ("concise_table_controller_a", "controller.npz", lambda a: {"rank": a["rank"][:-1]}, "'rank' has"),
    ("concise_table_controller_a", "controller.npz", lambda a: {"xi_next": a["xi_next"] + 10 ** 6}, "outside"),
    ("concise_table_controller_a", "controller.npz", lambda a: {"one_row": a["one_row"] + 10 ** 6},
     "'one_row' names a row"),
    ("concise_table_controller_a", "enabled.npz", lambda a: {"bits": a["bits"][:, :0]}, "shape"),
    ("concise_choice_controller_b", "choice.npz", lambda a: {"choice": a["choice"] + 100}, "outside"),
    ("concise_model_a_explicit", "arrays.npz", lambda a: {"step": a["step"][:, :1]}, "shape"),
    ("concise_model_a_bdd", "bdds.npz", lambda a: {"node_low": a["node_low"] + 10 ** 6}, "BDD dump is malformed"),
    ("concise_bdd_controller_a", "enabled_bdd.npz", lambda a: {"node_var": a["node_var"] * 0 - 1},
     "BDD dump is malformed"),
    ("growth_model_ncs_explicit", "arrays.npz", lambda a: {"radius": -a["radius"] - 1}, "outside"),
    ("growth_model_ideal_bdd", "arrays.npz", lambda a: {"delta": a["delta"] + np.inf}, "not finite"),
    ("growth_controller_ncs_explicit", "controller.npz", lambda a: {"words": a["words"].astype(np.int64)},
     "dtype int64"),
    ("growth_controller_ideal_bdd", "controller.npz", lambda a: {"winning": a["winning"][:-1]}, "shape"),
    ("growth_controller_ideal_explicit", "controller.npz", lambda a: {"rank": a["rank"][:-1]}, "'rank' has"),
    ("growth_controller_ncs_explicit", "controller.npz", lambda a: {"path_bits": a["path_bits"].astype(np.uint16)},
     "expected uint8"),
])
def test_each_kind_refuses_forged_arrays(saved, tmp_path, name, file, change, says):
    item = saved[name]
    folder = _copy(item, tmp_path)
    arrays = _arrays(folder / file)
    np.savez_compressed(folder / file, **{**arrays, **change(arrays)})
    manifest = "model.json" if (folder / "model.json").exists() else "controller.json"
    resign(folder, manifest)
    with pytest.raises(StoreError, match=says) as exc:
        item["loader"](folder, item["problem"])
    assert exc.value.path == str(folder / file)


@pytest.mark.parametrize("name, edit, says", [
    ("concise_table_controller_a", {"theta_s": float("nan")}, "not a finite number"),
    ("concise_table_controller_a", {"kind": "bogus"}, "expected one of"),
    ("concise_table_controller_a", {"n_min": True}, "expected int"),
    ("concise_bdd_controller_a", {"a0": 10 ** 6}, "outside"),
    ("concise_model_a_bdd", {"order": "sideways"}, "expected one of"),
    ("growth_model_ideal_explicit", {"n_max": 3}, "not this problem's"),
    ("growth_controller_ideal_bdd", {"spec": {"name": "x"}}, "spec is malformed"),
])
def test_each_kind_refuses_forged_manifest_values(saved, tmp_path, name, edit, says):
    item = saved[name]
    folder = _copy(item, tmp_path)
    manifest = "model.json" if (folder / "model.json").exists() else "controller.json"
    _edit_json(folder / manifest, **edit)
    resign(folder, manifest)
    with pytest.raises(StoreError, match=says) as exc:
        item["loader"](folder, item["problem"])
    assert exc.value.path == str(folder / manifest)


def test_a_file_swapped_in_from_another_save_is_refused_even_when_recorded(saved, tmp_path):
    # the explicit and the BDD growth-bound model of one problem have the same arrays: only the
    # save_id each file carries tells them apart
    mine, theirs = saved["growth_model_ideal_bdd"], saved["growth_model_ideal_explicit"]
    folder = _copy(mine, tmp_path)
    (folder / "arrays.npz").write_bytes((theirs["path"] / "arrays.npz").read_bytes())
    resign(folder, "model.json")
    with pytest.raises(StoreError, match="another saved artefact"):
        mine["loader"](folder, mine["problem"])


@pytest.mark.parametrize("name", ["growth_controller_ideal_explicit", "growth_controller_ncs_explicit"])
def test_growth_controller_table_is_packed_and_read_back_whole(saved, tmp_path, name):
    """Format 4: a bit per entry, narrow rows, read back in the narrow types `synthesize` makes;
    a bit set past the last entry (forged, re-signed) is refused."""
    item = saved[name]
    back = item["loader"](item["path"], item["problem"])
    arrays = _arrays(item["path"] / "controller.npz")
    assert arrays["winning"].dtype == np.uint8 and arrays["words"].dtype == np.uint8
    assert int(np.unpackbits(arrays["winning"]).sum()) == back.entries.size
    assert back.entries.dtype == np.int32 and back.rank.dtype.kind == "i"  # narrow, as synthesized
    assert back.words.dtype == (np.uint8 if back.grid_u.size <= 8 else np.uint64) and back.path_bits.dtype.kind == "u"
    size = (back.n_q + 1) * back.n_s
    if size % 8:
        folder = _copy(item, tmp_path)
        mask = arrays["winning"].copy()
        mask[-1] |= np.uint8(0x80)
        np.savez_compressed(folder / "controller.npz", **{**arrays, "winning": mask})
        resign(folder, "controller.json")
        with pytest.raises(StoreError, match="past the last entry"):
            item["loader"](folder, item["problem"])


def test_growth_model_round_trip_and_refused_for_another_problem(saved, tmp_path):
    item = saved["growth_model_ideal_explicit"]
    back = item["loader"](item["path"], item["problem"])
    assert bench_store.same(bench_store.answer(back), item["answer"])
    other_text = bench_store.GROWTH.replace("NETWORK", bench_store.NETWORKS["ideal"][0]).replace(
        "QUANTIZE", bench_store.NETWORKS["ideal"][1]).replace("0.5*x2", "0.7*x2")
    (tmp_path / "other.ncs").write_text(other_text)
    with pytest.raises(nb.NcsbddError, match="saved for another problem: flow_at_probes"):
        item["loader"](item["path"], nb.load(tmp_path / "other.ncs"))


def test_cli_saves_a_growth_bound_model_and_synthesizes_from_it(saved, tmp_path, capsys):
    item = saved["growth_model_ncs_explicit"]
    spec = item["path"].parent / "growth_ncs.ncs"
    assert main(["abstract", str(spec), "--save", str(tmp_path / "m"), "--quiet", "--json"]) == 0
    made = json.loads(capsys.readouterr().out)
    assert (made["abstraction"], made["states"]) == ("growth_bound", item["answer"]["counts"][0])
    assert main(["synth", str(spec), "--model", str(tmp_path / "m"), "--out", str(tmp_path / "c"), "--quiet",
                 "--json"]) == 0
    again = json.loads(capsys.readouterr().out)
    ctrl = saved["growth_controller_ncs_explicit"]["answer"]
    assert (again["winning"], again["initial_winning"]) == ctrl["counts"]
    (tmp_path / "m" / "arrays.npz").write_bytes(b"")
    assert main(["synth", str(spec), "--model", str(tmp_path / "m"), "--out", str(tmp_path / "d"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "arrays.npz" in err and "truncated or emptied" in err and "Traceback" not in err


# ---- the fuzz measurement, small -----------------------------------------------------------------

def test_corrupted_copies_of_every_kind_never_lie(saved):
    """150 copies (`python -m benchmarks.bench_store --copies 10000` runs the same on 10,000)."""
    r = bench_store.fuzz(150, seed=1, items=list(saved.values()))
    assert r["totals"].get("raw", 0) == 0, r["examples"]
    assert r["totals"].get("hang", 0) == 0, r["examples"]
    assert r["totals"].get("different", 0) == 0, r["examples"]
    # the corruptions took effect: most copies are refused, and a junk file beside the files is not
    assert r["totals"]["refused"] > 100 and r["by_kind"]["junk_file"].get("same", 0) > 0
    assert r["by_kind"]["junk_file"].get("refused", 0) == 0


def test_keys_past_int64_round_trip_as_decimal_text(saved, tmp_path):
    # what `save` writes for a controller on the paper's grids (object keys): here the same
    # keys as text, read back as Python ints
    item = saved["concise_choice_controller_b"]
    folder = _copy(item, tmp_path)
    arrays = _arrays(folder / "controller.npz")
    np.savez_compressed(folder / "controller.npz", **{**arrays, "key": arrays["key"].astype(str)})
    resign(folder, "controller.json")
    back = item["loader"](folder, item["problem"])
    assert back.key.dtype == object and back.key.tolist() == item["answer"]["key"].tolist()
    np.savez_compressed(folder / "controller.npz", **{**arrays, "key": np.array(["12", "x3"])})
    resign(folder, "controller.json")
    with pytest.raises(StoreError, match="'key' is not decimal text"):
        item["loader"](folder, item["problem"])


def test_a_bdd_controller_refuses_a_forged_vector_table_naming_its_file(saved, tmp_path):
    item = saved["concise_bdd_controller_a"]
    folder = _copy(item, tmp_path)
    _edit_json(folder / "enabled_bdd.json", entry_vectors=7)
    resign(folder, "controller.json")
    with pytest.raises(StoreError, match="'entry_vectors' is 7, expected list") as exc:
        item["loader"](folder, item["problem"])
    assert exc.value.path == str(folder / "enabled_bdd.json")
