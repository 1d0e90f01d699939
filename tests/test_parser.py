"""The problem-file parser (`ncsbdd.spec.parser`) and the spec automata (`ncsbdd.spec.automaton`)."""

from __future__ import annotations

import math
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from ncsbdd.errors import ProblemFileError, SpecError
from ncsbdd.expr import FUNCTIONS, Binary, Call, Expr, Num, Unary, Var
from ncsbdd.spec import (
    Automaton, BoxLabel, NetworkDef, PlantDef, PointLabel, QuantizeDef, SpecWarning, SynthesizeDef,
    load_problem_file, parse_problem, reach, safe, trajectory,
)

ROOT = Path(__file__).resolve().parent.parent
SPECS = sorted((ROOT / "specs").glob("*.ncs"))
# Each malformed file starts with two comment lines: `# expect: LINE:COL`, where the error
# must be reported (the offending token), and `# says: TEXT`, a part of its message.
MALFORMED = sorted((Path(__file__).parent / "data" / "malformed").glob("*.ncs"))

# the smallest complete file; `{der}` is the right-hand side of `der x1`
TEMPLATE = """\
plant p {{
    state x1 in [-1, 1)
    state x2 in [-2, 2]
    input u in [-5, 5]
    der x1 = {der}
    der x2 = u
}}
network {{
    sampling = 0.2
    bandwidth = 1000
    compute = [0.001, 0.01]
    delay = [0.05, 0.12]
}}
quantize {{
    state = 0.1
    input = 1
}}
{extra}
"""


def problem(der: str = "x2", extra: str = "", prefix: str = ""):
    return parse_problem(prefix + TEMPLATE.format(der=der, extra=extra), "test.ncs")


def der_value(der: str, prefix: str = "", **env: float) -> float:
    point = {"x1": 0.3, "x2": -0.7, "u": 2.0, **env}
    return float(problem(der, prefix=prefix).plant.ders[0].evaluate(point))


# ------------------------------------------------------------------ shipped files
def test_specs_folder_is_not_empty():
    names = {path.name for path in SPECS}
    assert {"borri2012_loop_a.ncs", "borri2012_loop_b.ncs", "pendulum_safe.ncs",
            "pendulum_reach.ncs"} <= names


@pytest.mark.parametrize("path", SPECS, ids=lambda p: p.name)
def test_every_shipped_file_parses_without_warnings(path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pf = load_problem_file(path)
    assert pf.filename == str(path)
    assert pf.source == path.read_text()
    assert len(pf.plant.ders) == len(pf.plant.state_names)
    for der in pf.plant.ders:  # params and constants are folded in
        assert der.names() <= set(pf.plant.state_names) | set(pf.plant.input_names)
    if pf.synthesize.spec is not None:
        assert pf.synthesize.spec in pf.specs
    for automaton in pf.specs.values():
        assert set(automaton.coords) <= set(pf.plant.state_names)


def test_loop_a_content():
    pf = load_problem_file(ROOT / "specs" / "borri2012_loop_a.ncs")
    plant = pf.plant
    assert plant.name == "pendulum"
    assert plant.state_names == ("x1", "x2") and plant.input_names == ("u",)
    assert plant.state_lo == (-math.pi / 3, -1.0) and plant.state_hi == (math.pi / 3, 1.0)
    assert plant.state_closed == (False, False) and plant.input_closed == (True,)
    assert plant.input_lo == (-5.0,) and plant.input_hi == (5.0,)
    assert plant.substeps is None
    x = {"x1": np.array([0.3, -0.5]), "x2": np.array([0.2, 0.1]), "u": np.array([1.0, -2.0])}
    np.testing.assert_allclose(plant.ders[0].evaluate(x), x["x2"], rtol=0, atol=0)
    np.testing.assert_allclose(plant.ders[1].evaluate(x),
                               -5 * np.sin(x["x1"]) - 4 * x["x2"] + x["u"], rtol=1e-15)
    net = pf.network
    assert (net.sampling, net.bandwidth, net.compute, net.delay, net.wait_max, net.dropouts_max) \
        == (0.2, 1000.0, (0.001, 0.01), (0.05, 0.12), 0.1, 0)
    assert pf.quantize.state == (2e-4,) and pf.quantize.input == (0.0024,)
    assert list(pf.specs) == ["track_a"]
    spec = pf.specs["track_a"]
    assert spec.coords == ("x1",) and len(spec.states) == 15
    assert [label.point for label in spec.labels] == [
        (v,) for v in (0.5, 0.4, 0.3, 0.2, 0.1, 0, -0.2, -0.35, -0.5, -0.6, -0.7, -0.8, -0.8,
                       -0.75, -0.7)]
    assert pf.synthesize.spec == "track_a"
    assert pf.synthesize.spec_precision == 2e-4 and pf.synthesize.initial_input == (0.0,)


def test_loop_b_content():
    pf = load_problem_file(ROOT / "specs" / "borri2012_loop_b.ncs")
    plant = pf.plant
    assert plant.name == "g"
    assert plant.state_names == ("z1", "z2") and plant.input_names == ("v",)
    assert plant.state_lo == (-1.0, -1.0) and plant.state_hi == (1.0, 1.0)
    assert plant.state_closed == (False, False) and plant.input_closed == (True,)
    assert (plant.input_lo, plant.input_hi) == ((-5.0,), (5.0,))
    z = {"z1": 0.3, "z2": -0.4, "v": 1.5}
    assert plant.ders[0].evaluate(z) == pytest.approx(-2.5 * 0.3 + 0.4 ** 2, rel=1e-15)
    assert plant.ders[1].evaluate(z) == pytest.approx(2 * 0.3 - 6 * math.exp(-0.4) + 1.5 + 6, rel=1e-15)
    assert pf.network.delay == (0.1, 0.24)
    assert (pf.network.sampling, pf.network.compute, pf.network.wait_max) == (0.2, (0.001, 0.01), 0.1)
    assert pf.quantize.state == (2e-4,) and pf.quantize.input == (2e-4,)
    spec = pf.specs["track_b"]
    assert spec.coords == ("z1", "z2") and len(spec.states) == 15
    assert spec.labels[0].point == (0.5, 0.5) and spec.labels[1].point == (0.4, 0.3)
    assert spec.labels[-1].point == (0.2, -0.05)
    assert pf.synthesize.spec == "track_b"


def test_pattern_files_compile_to_automata():
    stay = load_problem_file(ROOT / "specs" / "pendulum_safe.ncs").specs["stay"]
    assert stay.states == ("safe",) and stay.edges == (("safe", "safe"),)
    assert stay.labels[0] == BoxLabel((-0.8, -0.6), (0.8, 0.6))
    pf = load_problem_file(ROOT / "specs" / "pendulum_reach.ncs")
    park = pf.specs["park"]
    assert park.final == {"target"} and park.init == {"go", "target"}
    assert park.labels[1].avoid == (((0.3, -0.2), (0.5, 0.2)),)
    assert pf.plant.substeps == 10 and pf.plant.params == {"half_width": 0.1}
    swing = pf.specs["swing"]
    assert swing.accept == {"right"} and swing.successors("right") == ("right", "seek_left")


# -------------------------------------------------------------- expressions
@pytest.mark.parametrize("text, value", [
    ("-x1^2", -0.09),                 # ^ binds tighter than unary minus
    ("-2^2", -4.0),
    ("2^3^2", 512.0),                 # right-associative
    ("2^-1", 0.5),
    ("(-2)^2", 4.0),
    ("10 - 3 - 2", 5.0),              # left-associative
    ("8 / 4 / 2", 1.0),
    ("1 + 2 * 3", 7.0),
    ("(1 + 2) * 3", 9.0),
    ("-x2 * -2", -1.4),
    ("2e-4 * 1e4", 2.0),
    (".5 + 1.", 1.5),
    ("pi", math.pi),
    ("e", math.e),
    ("log(e)", 1.0),
    ("sin(pi/2) + cos(0) + tan(0)", 2.0),
    ("exp(0) + sqrt(4) + abs(-3) + tanh(0) + atan(0)", 6.0),
    ("atan2(1, 1)", math.pi / 4),
    ("min(x1, x2) + max(x1, u)", -0.7 + 2.0),
    ("-5*sin(x1) - 4*x2 + u", -5 * math.sin(0.3) + 2.8 + 2.0),
    ("x1 *\n        2", 0.6),        # a line ending in an operator continues
])
def test_expression_values(text, value):
    assert der_value(text) == pytest.approx(value, rel=1e-14, abs=1e-15)


def test_params_are_folded():
    pf = problem("k * x1 + c", prefix="param k = 2 * pi\nparam c = k / 2  # uses k\n")
    assert pf.plant.params == {"k": 2 * math.pi, "c": math.pi}
    assert pf.plant.ders[0] == Binary("+", Binary("*", Num(2 * math.pi), Var("x1")), Num(math.pi))


def test_plant_params_and_constant_subexpressions_fold():
    text = TEMPLATE.format(der="gain * x1 - 3 * 2", extra="").replace(
        "    der x2 = u", "    der x2 = u\n    param gain = -(1 + 1)\n    substeps = 2*2")
    plant = parse_problem(text).plant
    assert plant.params == {"gain": -2.0} and plant.substeps == 4
    assert plant.ders[0] == Binary("-", Binary("*", Num(-2.0), Var("x1")), Num(6.0))


def test_semicolons_comments_and_line_endings():
    text = ("plant p { state x1 in [-1,1); input u in [0,1]; der x1 = u }   # one line\r\n"
            "network { sampling = 0.2; bandwidth = 1e3; compute = [0,0]; delay = [0,0] }\r\n"
            "\r\n# comment only\r\n"
            "quantize { state = 0.1; input = (0.5) } # no final newline")
    pf = parse_problem(text)
    assert pf.plant.ders == (Var("u"),)
    assert pf.network.compute == (0.0, 0.0) and pf.network.wait_max == 0.0
    assert pf.quantize.input == (0.5,)
    assert pf.specs == {} and pf.synthesize.spec is None


def test_per_dimension_quantization_and_initial_input():
    pf = problem(extra="synthesize {\n  initial_input = (1)\n  spec_precision = 0.01\n}").synthesize
    assert pf.initial_input == (1.0,) and pf.spec_precision == 0.01
    q = parse_problem(TEMPLATE.format(der="x2", extra="").replace("state = 0.1", "state = (0.1, 0.2)"))
    assert q.quantize.state == (0.1, 0.2)


def test_keywords_are_contextual_where_not_reserved():
    extra = "automaton target over x2, x1 {\n  state x in [0, 1] x [0, 1]\n  init x\n  x -> x\n}"
    spec = problem(extra=extra).specs["target"]
    assert spec.coords == ("x2", "x1") and spec.states == ("x",)


def test_multiline_lists():
    extra = ("trajectory t over x1, x2 {\n  (0.1, 0.2),\n  (0.3,\n   0.4)\n  (0.5, 0.6)\n}\n"
             "reach r over x1 {\n  target [0, 0.1]\n  avoid [0.2, 0.3],\n        [0.4, 0.5]\n}")
    specs = problem(extra=extra).specs
    assert [label.point for label in specs["t"].labels] == [(0.1, 0.2), (0.3, 0.4), (0.5, 0.6)]
    assert len(specs["r"].labels[0].avoid) == 2


def test_parsed_automaton_warns_with_location():
    extra = ("automaton a over x1 {\n  state s = 0\n  state t in [0, 1]\n  state lost = 1\n"
             "  init s\n  s -> t\n  accept s\n}")
    with pytest.warns(SpecWarning) as record:
        problem(extra=extra)
    messages = [str(w.message) for w in record]
    assert all(m.startswith("test.ncs:18:1: ") for m in messages)
    assert any("unreachable" in m and "lost" in m for m in messages)


# A random expression printed with the fewest parentheses the documented precedence allows
# (+ - < * / < unary minus < ^ < atoms; ^ right-associative with a unary right operand)
# must parse back to the same function.
ATOM, POWER, UNARY, PRODUCT, SUM = 5, 4, 3, 2, 1


def _print(node: Expr) -> tuple[str, int]:
    if isinstance(node, Num):
        return repr(node.value), ATOM
    if isinstance(node, Var):
        return node.name, ATOM
    if isinstance(node, Call):
        return f"{node.fn}({', '.join(_print(a)[0] for a in node.args)})", ATOM
    if isinstance(node, Unary):
        return "-" + _wrap(node.arg, UNARY), UNARY
    level, left_needs, right_needs = {
        "+": (SUM, SUM, PRODUCT), "-": (SUM, SUM, PRODUCT),
        "*": (PRODUCT, PRODUCT, UNARY), "/": (PRODUCT, PRODUCT, UNARY),
        "^": (POWER, ATOM, UNARY)}[node.op]
    return f"{_wrap(node.left, left_needs)} {node.op} {_wrap(node.right, right_needs)}", level


def _wrap(node: Expr, needs: int) -> str:
    text, level = _print(node)
    return text if level >= needs else f"({text})"


_leaves = st.one_of(st.sampled_from([Var("x1"), Var("x2"), Var("u")]),
                    st.floats(0, 4, allow_nan=False).map(Num))
_trees = st.recursive(_leaves, lambda sub: st.one_of(
    st.builds(Unary, st.just("-"), sub),
    st.builds(Binary, st.sampled_from("+-*/^"), sub, sub),
    st.builds(lambda a: Call("sin", (a,)), sub),
    st.builds(lambda a, b: Call("max", (a, b)), sub, sub),
), max_leaves=8)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(_trees)
def test_precedence_round_trip(tree):
    text, _ = _print(tree)
    env = {"x1": 0.3, "x2": -0.7, "u": 1.9}
    with np.errstate(all="ignore"):
        try:
            expected = float(tree.evaluate(env))
        except ZeroDivisionError:
            expected = math.nan
    assume(math.isfinite(expected))
    try:
        parsed = problem(text).plant.ders[0]
    except ProblemFileError as error:  # a constant part with no finite value
        assume("no finite value" not in error.message)
        raise
    with np.errstate(all="ignore"):
        assert float(parsed.evaluate(env)) == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_functions_are_the_documented_ones():
    assert set(FUNCTIONS) == {"sin", "cos", "tan", "exp", "log", "sqrt", "abs", "tanh", "atan",
                              "atan2", "min", "max"}


# ------------------------------------------------------------- malformed files
def test_enough_distinct_malformed_files():
    assert len(MALFORMED) >= 18
    assert len({path.read_text() for path in MALFORMED}) == len(MALFORMED)


@pytest.mark.parametrize("path", MALFORMED, ids=lambda p: p.name)
def test_malformed_file_is_reported_where_expected(path):
    text = path.read_text()
    expect = re.match(r"# expect: (\d+):(\d+)\n# says: (.*)\n", text)
    assert expect, f"{path.name}: the first lines must be '# expect: LINE:COL' and '# says: ...'"
    line, column, says = int(expect[1]), int(expect[2]), expect[3]
    with pytest.raises(ProblemFileError) as caught:
        load_problem_file(path)
    error = caught.value
    assert (error.line, error.column) == (line, column), str(error)
    assert says in error.message
    rendered = str(error).splitlines()
    assert rendered[0].startswith(f"{path}:{line}:{column}: ")
    assert rendered[1] == "    " + text.splitlines()[line - 1].expandtabs(1)
    assert rendered[2] == "    " + " " * (column - 1) + "^"


@pytest.mark.parametrize("value, says", [
    ("1e309", "1e309 is not finite"),                 # beyond the largest double
    ("-1e309", "1e309 is not finite"),
    ("1e309 - 1e309", "1e309 is not finite"),         # the literal, before any nan
    ("0 * 1e309", "1e309 is not finite"),
    ("0/0", "(0.0 / 0.0) has no finite value"),
    ("exp(710)", "exp(710.0) has no finite value"),   # e^710 > 1.8e308
    ("inf", "unknown name 'inf'"),                    # the format has no inf or nan names
    ("nan", "unknown name 'nan'"),
])
def test_non_finite_values_are_refused_naming_the_key(value, says):
    text = TEMPLATE.format(der="x2", extra="").replace("sampling = 0.2", f"sampling = {value}")
    with pytest.raises(ProblemFileError) as caught:
        parse_problem(text, "test.ncs")
    assert says in caught.value.message
    # a value the file computes is refused under its key; a name the format lacks, where it stands
    assert caught.value.message.startswith("network: sampling: ") is ("unknown name" not in says)
    assert caught.value.line == 9


def test_large_finite_values_are_accepted():
    text = TEMPLATE.format(der="x2 * 1e308", extra="").replace("sampling = 0.2", "sampling = 1.7e308")
    pf = parse_problem(text)
    assert pf.network.sampling == 1.7e308 and pf.plant.ders[0] == Binary("*", Var("x2"), Num(1e308))
    assert problem(extra="synthesize {\n  spec_precision = exp(709)\n}").synthesize.spec_precision \
        == pytest.approx(math.exp(709))


def test_error_renders_for_a_string_source():
    with pytest.raises(ProblemFileError) as caught:
        parse_problem("plant p {\n  state x1 in [0, 1)\n  bogus\n}", filename="mine.ncs")
    assert str(caught.value).startswith("mine.ncs:3:3: unknown plant statement 'bogus'")


# where a line of each block with keys goes in TEMPLATE (before that line), and its indent
_KEY_LINE = {"plant": "    der x2 = u\n", "network": "    sampling = 0.2\n", "quantize": "    input = 1\n",
             "synthesize": None}
_DEFS = {"plant": PlantDef, "network": NetworkDef, "quantize": QuantizeDef, "synthesize": SynthesizeDef}


def _with_line(block: str, line: str) -> tuple[str, int]:
    """TEMPLATE with `line` in `block`, and the line number it is on."""
    text = TEMPLATE.format(der="x2", extra="")
    if _KEY_LINE[block] is None:
        text += f"synthesize {{\n    {line}\n}}\n"
    else:
        text = text.replace(_KEY_LINE[block], f"    {line}\n" + _KEY_LINE[block], 1)
    return text, text.splitlines().index(f"    {line}") + 1


@pytest.mark.parametrize("block, key", [(block, key) for block, cls in _DEFS.items() for key in cls.KEYS])
def test_unknown_key_is_refused_at_the_key_with_the_block_keys(block, key):
    # a known key with more letters (`inputs`) is one word, not `input` and `s`; the message
    # lists the block's KEYS, the one list of its keys
    listed = [f"'{k}'" for k in sorted(_DEFS[block].KEYS)]
    expected = listed[0] if len(listed) == 1 else "one of " + ", ".join(listed)
    for word in (key + "s", key + "_2", "zzz"):
        text, line = _with_line(block, f"{word} = 1")
        with pytest.raises(ProblemFileError) as caught:
            parse_problem(text, "test.ncs")
        assert caught.value.message == f"unknown {block} key {word!r}; expected {expected}"
        assert (caught.value.line, caught.value.column) == (line, 5)


def test_unknown_word_without_equals_is_refused_at_the_word():
    for block, what in (("network", "network key"), ("quantize", "quantize key"),
                        ("synthesize", "synthesize key"), ("plant", "plant statement")):
        text, line = _with_line(block, "zzz 1")
        with pytest.raises(ProblemFileError) as caught:
            parse_problem(text, "test.ncs")
        assert caught.value.message.startswith(f"unknown {what} 'zzz'; expected ")
        assert (caught.value.line, caught.value.column) == (line, 5)
    text, line = _with_line("network", "1 = 2")  # not a word: the keys are what was expected
    with pytest.raises(ProblemFileError) as caught:
        parse_problem(text, "test.ncs")
    assert caught.value.message.startswith("unexpected number 1; expected one of 'bandwidth', 'compute'")


def test_empty_file_reports_missing_plant_on_line_1():
    with pytest.raises(ProblemFileError) as caught:
        parse_problem("")
    assert (caught.value.line, caught.value.column) == (1, 1)
    assert "no plant block" in caught.value.message


# ------------------------------------------------------------------- automata
def test_box_label_tolerance_and_avoid():
    label = BoxLabel((-0.8,), (0.8,))
    points = np.array([[8 * 0.1], [-8 * 0.1], [0.8 + 1e-6], [0.8 + 5e-10], [0.0]])
    assert label.contains(points, 0.0).tolist() == [True, True, False, True, True]
    assert 3 * 0.1 > 0.3  # a grid point just outside its bound: the case the tolerance is for
    assert BoxLabel((-0.3,), (0.3,)).contains(np.array([[3 * 0.1], [-3 * 0.1]])).all()
    holed = BoxLabel((-1, -1), (1, 1), avoid=[((0, 0), (0.5, 0.5))])
    pts = np.array([[0.25, 0.25], [0.5 + 5e-10, 0.25], [0.5 + 1e-6, 0.25], [-0.5, -0.5], [2, 0]])
    assert holed.contains(pts).tolist() == [False, False, True, True, False]
    everywhere = BoxLabel((-math.inf,), (math.inf,))
    assert everywhere.contains(np.array([[1e300], [-1e300]])).all()


def test_point_label_precision():
    label = PointLabel((0.5, -0.25))
    pts = np.array([[0.5, -0.25], [0.6, -0.25], [0.6 + 1e-6, -0.25], [0.5, -0.35 - 5e-10]])
    assert label.contains(pts, 0.1).tolist() == [True, True, False, True]
    assert label.contains(pts, 0.0).tolist() == [True, False, False, False]
    with pytest.raises(SpecError):
        label.contains(np.zeros((2, 3)), 0.1)
    with pytest.raises(SpecError):
        label.contains(pts, -1.0)


def test_builders():
    chain = trajectory("x1", [0.5, 0.4, 0.3], name="t")
    assert chain.states == ("q0", "q1", "q2") and chain.init == {"q0"}
    assert chain.edges == (("q0", "q1"), ("q1", "q2"), ("q2", "q2"))
    assert chain.successors("q2") == ("q2",) and chain.index("q1") == 1 and chain.check() == []
    two = trajectory(["x1", "x2"], [(0.5, 0.5), (0.4, 0.3)])
    assert two.coords == ("x1", "x2") and two.labels[1] == PointLabel((0.4, 0.3))
    with pytest.raises(SpecError, match="point 1 has 1 coordinates"):
        trajectory(("x1", "x2"), [(0.5, 0.5), 0.4])
    box = safe(("x1", "x2"), [-0.8, -0.6], [0.8, 0.6])
    assert box.states == ("safe",) and box.init == {"safe"} and box.edges == (("safe", "safe"),)
    r = reach("x", 0.9, 1.0, avoid=[(0.2, 0.3)])
    assert r.states == ("go", "target") and r.init == {"go", "target"} and r.final == {"target"}
    assert set(r.edges) == {("go", "go"), ("go", "target"), ("target", "target")}
    assert r.labels[0].contains(np.array([[0.25], [5.0]])).tolist() == [False, True]
    assert r.check() == []


def _box(q: str) -> BoxLabel:
    return BoxLabel((0.0,), (1.0,))


def test_check_names_unreachable_blocking_and_acyclic_accept_states():
    states = ("a", "b", "c", "dead_end", "island", "loop")
    automaton = Automaton(
        "hand", ("x1",), states, tuple(_box(q) for q in states), frozenset({"a"}),
        (("a", "b"), ("b", "a"), ("a", "c"), ("c", "dead_end"), ("c", "loop"), ("loop", "loop"),
         ("island", "island")),
        accept=frozenset({"b", "c", "loop"}))
    messages = automaton.check()
    assert len(messages) == 3
    unreachable, blocking, acyclic = messages
    assert "unreachable" in unreachable and unreachable.endswith(": island")
    assert "blocking" in blocking and blocking.endswith(": dead_end")
    assert "no cycle" in acyclic and acyclic.endswith(": c")
    with pytest.warns(SpecWarning) as record:
        assert automaton.validate() == messages
    assert [str(w.message) for w in record] == messages


def test_final_states_may_block():
    automaton = Automaton("f", "x1", ("go", "end"), (_box("go"), _box("end")), {"go"},
                          (("go", "end"),), final={"end"})
    assert automaton.check() == []


def test_automaton_rejects_inconsistent_input():
    label = _box("a")
    with pytest.raises(SpecError, match="unknown states: z"):
        Automaton("bad", "x1", ("a",), (label,), {"a"}, (("a", "z"),))
    with pytest.raises(SpecError, match="init names unknown states"):
        Automaton("bad", "x1", ("a",), (label,), {"b"}, ())
    with pytest.raises(SpecError, match="dimension"):
        Automaton("bad", ("x1", "x2"), ("a",), (label,), {"a"}, ())
    with pytest.raises(SpecError, match="duplicated"):
        Automaton("bad", "x1", ("a", "a"), (label, label), {"a"}, ())
    with pytest.raises(SpecError):
        BoxLabel((1.0,), (0.0,))
