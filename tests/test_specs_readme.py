"""Every example of specs/README.md, the user's description of the `.ncs` format, is checked.

- a ```ncs block is a complete file: `ncsbdd.load` reads it and `ncsbdd check` exits 0,
  with no warning;
- a ```ncs-fragment block holds blocks of the page's first ```ncs file: its `plant`,
  `network`, `quantize` or `synthesize` block replaces that file's own, anything else is
  added; the result is checked as above;
- a ```ncs-error block is a complete file whose first line is `# error: TEXT`: `ncsbdd.load`
  raises an `NcsbddError` containing TEXT, and `ncsbdd check` exits 2 and prints it.
"""

from __future__ import annotations

import json
import re
import warnings
from pathlib import Path

import pytest

import ncsbdd as nb
from ncsbdd.cli import main
from ncsbdd.errors import NcsbddError

README = Path(__file__).resolve().parent.parent / "specs" / "README.md"

_FENCE = re.compile(r"^```(ncs(?:-fragment|-error)?)[ \t]*\n(.*?)^```[ \t]*$", re.M | re.S)
_TOP_LEVEL = re.compile(r"^(param|plant|network|quantize|trajectory|automaton|safe|reach|synthesize)\b")
_REPLACED = ("plant", "network", "quantize", "synthesize")


def _blocks(kind: str) -> list[tuple[int, str]]:
    """(line number in the README, text) of every ```KIND block, in order."""
    text = README.read_text(encoding="utf-8")
    return [(text[:m.start()].count("\n") + 1, m[2]) for m in _FENCE.finditer(text) if m[1] == kind]


def _items(text: str) -> list[tuple[str | None, str]]:
    """The top-level items of a file written as on the README (each starts at column 0)."""
    items: list[tuple[str | None, str]] = [(None, "")]
    for line in text.splitlines(keepends=True):
        start = _TOP_LEVEL.match(line)
        if start:
            items.append((start[1], line))
        else:
            kind, body = items[-1]
            items[-1] = (kind, body + line)
    return items


def _with_fragment(base: str, fragment: str) -> str:
    """`base` with the blocks of `fragment`: the kinds in `_REPLACED` replace the base's."""
    replaced = {kind for kind, _ in _items(fragment) if kind in _REPLACED}
    kept = [body for kind, body in _items(base) if kind not in replaced]
    return "".join(kept) + "\n" + fragment


def _ids(blocks):
    return [f"line{line}" for line, _ in blocks]


FILES = _blocks("ncs")
FRAGMENTS = _blocks("ncs-fragment")
ERRORS = _blocks("ncs-error")


def test_the_page_has_examples_of_each_kind():
    assert FILES and len(FRAGMENTS) >= 5 and len(ERRORS) >= 2
    # every spec kind and every block of the format appears in some example
    text = "".join(block for _, block in FILES + FRAGMENTS)
    for word in ("param", "plant", "network", "quantize", "trajectory", "automaton", "safe",
                 "reach", "synthesize", "state", "input", "der", "substeps", "init", "accept"):
        assert re.search(rf"^\s*{word}\b", text, re.M), word


def _accepted(capsys, tmp_path: Path, text: str) -> None:
    path = tmp_path / "example.ncs"
    path.write_text(text, encoding="utf-8")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a SpecWarning, or any other, fails the example
        problem = nb.load(path)
        code = main(["check", str(path)])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert out.startswith(f"{path}: OK") and "warning" not in err, err
    for name in problem.specs:
        assert f"'{name}'" in out  # the check lists the specs it read


@pytest.mark.parametrize("block", FILES, ids=_ids(FILES))
def test_complete_files_are_accepted(capsys, tmp_path, block):
    _accepted(capsys, tmp_path, block[1])


def test_the_numbers_quoted_for_the_first_file_are_what_check_prints(capsys, tmp_path):
    """The page quotes `KEY VALUE` pairs of `ncsbdd check` right after its first file."""
    text = README.read_text(encoding="utf-8")
    after = text[text.index(FILES[0][1]) + len(FILES[0][1]):].split("\n\n")[1]
    quoted = dict(re.findall(r"`(\w+) ([\d,]+)`", after))
    assert {"states_grid", "n_min", "n_max", "concise_states"} <= set(quoted), after
    path = tmp_path / "example.ncs"
    path.write_text(FILES[0][1], encoding="utf-8")
    assert main(["check", str(path), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert {key: data[key] for key in quoted} == {k: int(v.replace(",", "")) for k, v in quoted.items()}


@pytest.mark.parametrize("block", FRAGMENTS, ids=_ids(FRAGMENTS))
def test_fragments_are_accepted_in_the_first_file(capsys, tmp_path, block):
    _accepted(capsys, tmp_path, _with_fragment(FILES[0][1], block[1]))


def test_a_fragment_replaces_the_blocks_it_has():
    base = "param a = 1\nplant p {\n    der x = 1\n}\nnetwork { sampling = 1 }\nsafe s over x { [0, 1] }\n"
    combined = _with_fragment(base, "network { sampling = 2 }\nsafe t over x { [0, 2] }\n")
    assert "sampling = 1" not in combined and combined.count("network") == 1
    assert "param a = 1" in combined and "der x = 1" in combined
    assert "safe s" in combined and "safe t" in combined


@pytest.mark.parametrize("block", ERRORS, ids=_ids(ERRORS))
def test_error_examples_are_refused_with_their_message(capsys, tmp_path, block):
    text = block[1]
    first = text.splitlines()[0]
    assert first.startswith("# error: "), "an ncs-error block starts with '# error: TEXT'"
    message = first[len("# error: "):].strip()
    path = tmp_path / "wrong.ncs"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(NcsbddError, match=re.escape(message)):
        nb.load(path)
    code = main(["check", str(path)])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert message in err and "Traceback" not in err
