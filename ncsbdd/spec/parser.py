"""Read problem files (`.ncs`, DESIGN.md section 8) into `ProblemFile` values.

The text is parsed with the LALR grammar `grammar.lark` and then checked item by item.
Every mistake raises `ProblemFileError` at the line and column of the offending token,
saying what was expected. Expressions become `ncsbdd.expr` trees; nothing is `eval`ed.
"""

from __future__ import annotations

import functools
import math
from importlib import resources
from pathlib import Path
from typing import Optional, Union

import numpy as np
from lark import Lark, Token, Tree
from lark.exceptions import UnexpectedInput
from lark.lark import PostLex

from ..expr import CONSTANTS, FUNCTIONS, Binary, Call, Expr, Num, Unary, Var
from ..tolerance import LABEL_TOL
from .automaton import Automaton
from .growth_block import compile_growth
from .periodic import check_periodic_grid, compile_periodic
from .spec_block import SpecBlocks, counted
from .diagnostics import KEYED_BLOCKS, TOP_LEVEL, Reporter, Where, utf8_error
from .problem_file import NetworkDef, PlantDef, ProblemFile, QuantizeDef, SynthesizeDef
from .scope import Scope

__all__ = ["parse_problem", "load_problem_file"]

# a line that ends with one of these continues on the next (the value of a non-NAME token)
_CONTINUATION = frozenset(["{", "(", "[", ",", "=", "->", "+", "-", "*", "/", "^", "x", ">=", "<=",
                           "and", "where", "where_centre", "avoid"])

_BINARY = {"add": "+", "sub": "-", "mul": "*", "div": "/", "pow": "^"}

# words that start a statement are reserved everywhere (elsewhere the lexer is contextual):
# a line continued by mistake into the next statement then fails at its first word
_RESERVED = TOP_LEVEL | {"state", "input", "der", "substeps", "init", "final", "accept", "growth", "let",
                          "periodic"}


class _Layout(PostLex):
    """Line breaks as statement ends: drop those that cannot end a statement.

    A line break is dropped at the start of the text, after another one, and after a
    token that asks for more (`_CONTINUATION`), so that such a line continues on the next.
    A NAME spelled like a `_RESERVED` word becomes that keyword.
    """

    always_accept = ("_NL", "BAD_NUMBER")

    def process(self, stream):
        previous = None
        for token in stream:
            if token.type == "NAME" and token.value in _RESERVED:
                token = Token.new_borrow_pos(token.value.upper(), token.value, token)
            if token.type == "_NL" and (
                    previous is None or previous.type == "_NL"
                    or (previous.type != "NAME" and previous.value in _CONTINUATION)):
                continue
            previous = token
            yield token


@functools.lru_cache(maxsize=None)
def _lark() -> Lark:
    grammar = resources.files(__package__).joinpath("grammar.lark").read_text(encoding="utf-8")
    # cache=True: lark keeps the built LALR tables in the temp folder, keyed by the grammar and the
    # options, and rebuilds them when that file is missing or unreadable (0.43 s -> 0.05 s a process)
    return Lark(grammar, parser="lalr", lexer="contextual", postlex=_Layout(),
                propagate_positions=True, maybe_placeholders=True, cache=True)


@functools.lru_cache(maxsize=32)
def _tree(text: str) -> Tree:
    """The parse tree of `text`, kept for the text's next reading (a file loaded again, by a
    notebook or by each command of a session, is parsed once): the compiler only reads trees."""
    return _lark().parse(text + "\n")


def parse_problem(text: str, filename: str = "<string>") -> ProblemFile:
    """Parse and check the text of a problem file.

    Parameters
    ----------
    text : str
        The whole file (format: DESIGN.md section 8).
    filename : str
        Shown in error messages and kept in the result.

    Returns
    -------
    ProblemFile

    Raises
    ------
    ProblemFileError
        For the first mistake, located at its line and column, with what was expected.

    Warns
    -----
    SpecWarning
        For an `automaton` block whose `Automaton.check` finds something (an unreachable
        or blocking state, an accept state on no cycle).
    """
    compiler = _Compiler(text, filename)
    try:
        tree = _tree(text)
    except UnexpectedInput as error:
        compiler.syntax_error(error, _lark())
    return compiler.problem(tree)


def load_problem_file(path: Union[str, Path]) -> ProblemFile:
    """Read and parse the problem file at `path`.

    Parameters
    ----------
    path : str or pathlib.Path
        A UTF-8 text file.

    Returns
    -------
    ProblemFile
        With ``filename`` set to ``str(path)``.

    Raises
    ------
    ProblemFileError
        The file is not UTF-8 text or not a valid problem file.
    OSError
        The file cannot be read.
    """
    data = Path(path).read_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise utf8_error(data, error, str(path)) from None
    return parse_problem(text, filename=str(path))


class _Compiler(SpecBlocks, Reporter):
    """Turns the parse tree into a `ProblemFile`, checking as it goes (errors: `Reporter`; the
    spec blocks: `SpecBlocks`)."""

    # ------------------------------------------------------- expressions
    def expr(self, tree: Tree, scope: Scope, what: str) -> Expr:
        """The expression tree of `tree`, with constant subexpressions folded.

        `what` names the key or line being read (``network: sampling``, ``der x2``), for
        the messages: a literal or a constant part that is not finite (``1e309``,
        ``0/0``) is refused here, so every number of a `ProblemFile` is finite.
        """
        kind = tree.data
        if kind == "number":
            token = tree.children[0]
            value = float(token)
            if not math.isfinite(value):
                self.fail(token, f"{what}: {token} is not finite (the largest number is about "
                                 f"1.8e308); expected a finite number")
            return Num(value)
        if kind == "name":
            return self.name(tree.children[0], scope)
        if kind == "call":
            function, *args = tree.children
            args = [arg for arg in args if arg is not None]
            name = str(function)
            if name not in FUNCTIONS:
                what = "not a function" if (name in scope.variables or name in scope.params
                                            or name in CONSTANTS) else "an unknown function"
                self.fail(function, f"{name!r} is {what}; expected one of {', '.join(FUNCTIONS)}")
            if len(args) != FUNCTIONS[name]:
                self.fail(function, f"{name} takes {counted(FUNCTIONS[name], 'argument')}, "
                                    f"got {len(args)}")
            node = Call(name, tuple(self.expr(arg, scope, what) for arg in args))
            return self.fold(node, tree, what) if all(isinstance(a, Num) for a in node.args) else node
        if kind == "neg":
            arg = self.expr(tree.children[0], scope, what)
            return Num(-arg.value) if isinstance(arg, Num) else Unary("-", arg)
        if kind == "pos":
            return self.expr(tree.children[0], scope, what)
        if kind in _BINARY:
            left, right = (self.expr(child, scope, what) for child in tree.children)
            node = Binary(_BINARY[kind], left, right)
            return self.fold(node, tree, what) if isinstance(left, Num) and isinstance(right, Num) else node
        if kind == "tuple":
            self.fail(tree, "expected one number here, got a tuple")
        if kind in ("closed_interval", "half_open_interval"):
            self.fail(tree, "expected one number here, got an interval")
        raise AssertionError(f"unknown expression node {kind}")  # the grammar has no other

    def name(self, token: Token, scope: Scope) -> Expr:
        name = str(token)
        if name in scope.variables:
            return Var(name)
        if name in scope.params:
            return Num(scope.params[name])
        if name in CONSTANTS:
            return Num(CONSTANTS[name])
        if name in FUNCTIONS:
            self.fail(token, f"{name!r} is a function; call it as {name}(...)")
        if name in scope.others:
            self.fail(token, f"{name!r} is {scope.others[name]} and cannot be used here; "
                             f"expected {scope.expected()}")
        self.fail(token, f"unknown name {name!r}; expected {scope.expected()}")

    def fold(self, node: Expr, where: Where, what: str) -> Num:
        """`node`, whose arguments are numbers, as one number; refused unless finite."""
        with np.errstate(all="ignore"):
            try:
                value = float(node.evaluate({}))
            except (ZeroDivisionError, OverflowError, ValueError):
                value = math.nan
        if not math.isfinite(value):
            self.fail(where, f"{what}: {node} has no finite value; expected a finite number")
        return Num(value)

    def number(self, tree: Tree, scope: Scope, what: str) -> float:
        """A constant: `tree` folded to one finite float."""
        if tree.data in ("tuple", "closed_interval", "half_open_interval"):
            shape = "a tuple" if tree.data == "tuple" else "an interval"
            self.fail(tree, f"{what} expects one number, got {shape}")
        value = self.expr(tree, scope, what)
        if not isinstance(value, Num):  # `scope` has variables: a constant is needed here
            self.fail(tree, f"{what} must be a constant; expected {Scope(scope.params).expected()}")
        return value.value

    def numbers(self, tree: Tree, scope: Scope, what: str) -> tuple[float, ...]:
        """A number or a tuple ``(a, b, ...)`` of numbers."""
        if tree.data == "tuple":
            return tuple(self.number(child, scope, what) for child in tree.children)
        return (self.number(tree, scope, what),)

    def interval(self, tree: Tree, scope: Scope, what: str) -> tuple[float, float, bool]:
        """``[lo, hi]`` or ``[lo, hi)`` as (lo, hi, closed), checked lo <= hi (< if half-open)."""
        if tree.data not in ("closed_interval", "half_open_interval"):
            self.fail(tree, f"{what} expects an interval [lo, hi]")
        lo, hi = (self.number(child, scope, what) for child in tree.children)
        closed = tree.data == "closed_interval"
        if lo > hi or (lo == hi and not closed):
            why = (f"lower bound {lo:g} exceeds upper bound {hi:g}" if lo > hi
                   else f"[{lo:g}, {hi:g}) is empty")
            self.fail(tree, f"{what}: {why}; expected {'lo <= hi' if closed else 'lo < hi'}")
        return lo, hi, closed

    def positive(self, value: float, where: Where, what: str, strict: bool = True) -> float:
        """`value`, checked > 0 (`strict`) or >= 0."""
        bad = value <= 0 if strict else value < 0
        if bad:
            self.fail(where, f"{what} must be {'positive' if strict else 'at least 0'}, got {value:g}")
        return value

    # -------------------------------------------------------- the file
    def problem(self, tree: Tree) -> ProblemFile:
        blocks: dict[str, list[Tree]] = {}
        params: dict[str, float] = {}
        self.param_tokens: dict[str, Token] = {}
        for item in tree.children:
            if item.data == "param":
                self.param(item, params, Scope(params))
            else:
                blocks.setdefault(item.data, []).append(item)
        for kind in ("plant", "network", "quantize", "synthesize"):
            if len(blocks.get(kind, [])) > 1:
                first, second = blocks[kind][:2]
                self.fail(second, f"a second {kind} block (the first is on line {first.meta.line}); "
                                  f"a problem file has one")
        for kind in ("plant", "network", "quantize"):
            if kind not in blocks:
                shape = "plant NAME { ... }" if kind == "plant" else f"{kind} {{ ... }}"
                self.fail(self.end_of_file(), f"no {kind} block; expected '{shape}'")
        plant = self.plant(blocks["plant"][0], params)
        self.state_kinds = {**{n: "a state of the plant" for n in plant.state_names},
                            **{n: "an input of the plant" for n in plant.input_names}}
        network = self.network(blocks["network"][0], params)
        quantize = self.quantize(blocks["quantize"][0], params, plant)
        if self.periodic_lines:
            check_periodic_grid(self, plant, self.periodic_lines, quantize.state)
        specs: dict[str, Automaton] = {}
        spec_items = [item for item in tree.children
                      if item.data in ("trajectory", "automaton", "safe", "reach", "persist")]
        spec_tokens: dict[str, Token] = {}
        for item in spec_items:
            name = item.children[0]
            if str(name) in spec_tokens:
                self.fail(name, f"a second spec named {str(name)!r} (the first is on line "
                                f"{spec_tokens[str(name)].line})")
            spec_tokens[str(name)] = name
            specs[str(name)] = self.spec(item, params, plant)
        synthesize = (self.synthesize(blocks["synthesize"][0], params, plant, specs)
                      if "synthesize" in blocks else SynthesizeDef())
        return ProblemFile(self.filename, self.source, plant, network, quantize, specs, synthesize)

    def param(self, item: Tree, params: dict[str, float], scope: Scope,
              taken: Optional[dict[str, str]] = None) -> None:
        """``param NAME = EXPR``: fold and add to `params` (checked against `taken` names)."""
        name_token, value = item.children
        name = str(name_token)
        self.check_new_name(name_token, "param")
        if name in params:
            first = self.param_tokens[name]
            self.fail(name_token, f"param {name!r} is already defined on line {first.line}")
        if taken and name in taken:
            self.fail(name_token, f"{name!r} is already {taken[name]}; a param needs a new name")
        params[name] = self.number(value, scope, f"param {name}")
        self.param_tokens[name] = name_token

    def check_new_name(self, token: Token, what: str) -> None:
        name = str(token)
        if name in CONSTANTS:
            self.fail(token, f"{name!r} is a constant and cannot name a {what}")
        if name in FUNCTIONS:
            self.fail(token, f"{name!r} is a function and cannot name a {what}")

    # ------------------------------------------------------------ plant
    def plant(self, block: Tree, file_params: dict[str, float]) -> PlantDef:
        name_token, *statements = block.children
        plant_name = str(name_token)
        owner = f"plant {plant_name}"
        params = dict(file_params)
        declared: dict[str, str] = {}  # name -> "a state (line 3)", "an input (line 5)"
        first_line: dict[str, int] = {}
        states: list[tuple[Token, tuple[float, float, bool]]] = []
        inputs: list[tuple[Token, tuple[float, float, bool]]] = []
        ders: list[Tree] = []
        substeps: Optional[int] = None
        abstraction: Optional[str] = None
        growth_blocks: list[Tree] = []
        periodic_lines: list[Tree] = []
        settings: dict[str, tuple[Token, Tree]] = {}
        integrator: Optional[tuple] = None
        vectors: dict[str, tuple[Tree, tuple[float, ...]]] = {}
        for statement in statements:
            kind = statement.data
            if kind in ("state_decl", "input_decl"):
                token, interval = statement.children
                name = str(token)
                what = "state" if kind == "state_decl" else "input"
                self.check_new_name(token, what)
                if name in declared:
                    self.fail(token, f"{name!r} is already {declared[name]}; "
                                     f"expected a new {what} name")
                if name in params:
                    self.fail(token, f"{name!r} is already a param (line "
                                     f"{self.param_tokens[name].line}); expected a new {what} name")
                bounds = self.interval(interval, Scope(params, others=declared),
                                       f"{owner}: {what} {name}")
                declared[name] = f"{'a state' if what == 'state' else 'an input'} (line {token.line})"
                (states if what == "state" else inputs).append((token, bounds))
            elif kind == "param":
                self.param(statement, params, Scope(params, others=declared), taken=declared)
            elif kind == "der":
                ders.append(statement)
            elif kind == "plant_setting":  # read in place: a param below is not seen yet
                key, value = self.setting(statement, settings, "plant")
                if key == "substeps":
                    number = self.number(value, Scope(params), "substeps")
                    if number != int(number) or number < 1:
                        self.fail(value, f"substeps must be a whole number >= 1, got {number:g}")
                    substeps = int(number)
                elif key == "abstraction":
                    abstraction = self.abstraction(value)
                elif key == "integrator":
                    integrator = self.integrator(value, Scope(params))
                else:  # per-state vectors: checked against the states below
                    vectors[key] = (value, self.numbers(value, Scope(params), f"{owner}: {key}"))
            elif kind == "growth":
                if growth_blocks:
                    self.fail(statement, f"a second growth block in {owner} (the first is on line "
                                         f"{growth_blocks[0].meta.line})")
                growth_blocks.append(statement)
            elif kind == "periodic":
                periodic_lines.append(statement)
        if not states:
            self.fail(block, f"{owner} has no state; expected 'state NAME in [lo, hi)'")
        if not inputs:
            self.fail(block, f"{owner} has no input; expected 'input NAME in [lo, hi]'")
        state_names = [str(token) for token, _ in states]
        input_names = [str(token) for token, _ in inputs]
        variables = {**{n: "state" for n in state_names}, **{n: "input" for n in input_names}}
        scope = Scope(params, variables)
        compiled: dict[str, Expr] = {}
        for der in ders:
            token, body = der.children
            name = str(token)
            if name in compiled:
                self.fail(token, f"a second der for {name!r} (the first is on line {first_line[name]})")
            if name not in state_names:
                what = ("an input" if name in input_names else "a param" if name in params
                        else "not a state")
                self.fail(token, f"der {name}: {name!r} is {what}; expected one of the "
                                 f"states {', '.join(state_names)}")
            compiled[name] = self.expr(body, scope, f"der {name}")
            first_line[name] = token.line
        for token, _ in states:
            if str(token) not in compiled:
                self.fail(token, f"state {str(token)!r} has no der line; expected "
                                 f"'der {token} = ...' in {owner}")
        checked = {key: self.state_vector(value, numbers, key, state_names, owner)
                   for key, (value, numbers) in vectors.items()}
        # kept with their lines: the grid they are checked on is the quantize block's
        self.periodic_lines = compile_periodic(self, periodic_lines, params, state_names, declared, owner)
        return PlantDef(
            name=plant_name,
            state_names=tuple(state_names),
            state_lo=tuple(b[0] for _, b in states),
            state_hi=tuple(b[1] for _, b in states),
            state_closed=tuple(b[2] for _, b in states),
            input_names=tuple(input_names),
            input_lo=tuple(b[0] for _, b in inputs),
            input_hi=tuple(b[1] for _, b in inputs),
            input_closed=tuple(b[2] for _, b in inputs),
            ders=tuple(compiled[n] for n in state_names),
            substeps=substeps,
            params=params,
            abstraction=abstraction,
            growth=compile_growth(self, growth_blocks[0], params, state_names, input_names, declared,
                                  owner) if growth_blocks else None,
            disturbance=checked.get("disturbance"),
            measurement_error=checked.get("measurement_error"),
            integrator=integrator,
            flow_error=checked.get("flow_error"),
            periodic=tuple(p[:3] for p in self.periodic_lines) if self.periodic_lines else None,
        )

    def state_vector(self, value: Tree, numbers: tuple[float, ...], key: str,
                     state_names: list[str], owner: str) -> tuple[float, ...]:
        """``disturbance``, ``measurement_error``, ``flow_error``: one number >= 0 (broadcast) or
        one per state, as a tuple with one entry per state."""
        if len(numbers) not in (1, len(state_names)):
            self.fail(value, f"{owner}: {key} has {len(numbers)} values; expected one, or one per "
                             f"state ({', '.join(state_names)})")
        for v in numbers:
            if v < 0:
                self.fail(value, f"{owner}: {key} is a bound and cannot be negative, got {v:g}; "
                                 f"expected numbers >= 0")
        return tuple(numbers) * len(state_names) if len(numbers) == 1 else tuple(numbers)

    def integrator(self, value: Tree, scope: Scope) -> tuple:
        """``integrator = rk4`` or ``integrator = dopri5(rtol, atol)`` (DESIGN.md Sec. 4c)."""
        expected = "expected 'rk4' or 'dopri5(rtol, atol)' (adaptive Dormand-Prince)"
        if value.data == "name" and str(value.children[0]) == "rk4":
            return ("rk4",)
        if value.data == "call" and str(value.children[0]) == "dopri5":
            args = [arg for arg in value.children[1:] if arg is not None]
            if len(args) != 2:
                self.fail(value, f"dopri5 takes two tolerances (rtol, atol), got {len(args)}; {expected}")
            rtol, atol = (self.number(arg, scope, "integrator: dopri5") for arg in args)
            for what, tol, arg in (("rtol", rtol, args[0]), ("atol", atol, args[1])):
                if not tol > 0:
                    self.fail(arg, f"integrator: dopri5's {what} must be positive, got {tol:g}")
            return ("dopri5", rtol, atol)
        self.fail(value, f"integrator: {expected}")

    def abstraction(self, value: Tree) -> str:
        """``abstraction = growth_bound`` or ``delta_gas``."""
        choices = ("growth_bound", "delta_gas")
        if value.data != "name" or str(value.children[0]) not in choices:
            self.fail(value, f"abstraction expects one of {', '.join(choices)}")
        return str(value.children[0])

    # ------------------------------------------------ key = value blocks
    def settings(self, block: Tree) -> dict[str, tuple[Token, Tree]]:
        """The ``key = value`` lines of a network, quantize or synthesize block, by key."""
        found: dict[str, tuple[Token, Tree]] = {}
        for setting in block.children:
            self.setting(setting, found, block.data)
        return found

    def setting(self, setting: Tree, found: dict[str, tuple[Token, Tree]],
                block: str) -> tuple[str, Tree]:
        """One ``key = value`` line of `block`: a key of the block, not in `found` yet."""
        key_tree, value = setting.children
        key = key_tree.children[0]
        if str(key) not in KEYED_BLOCKS[block].KEYS:
            self.unknown_key(key, block)
        if str(key) in found:
            self.fail(key, f"{key} is already set on line {found[str(key)][0].line}")
        found[str(key)] = (key, value)
        return str(key), value

    def network(self, block: Tree, params: dict[str, float]) -> NetworkDef:
        ideal = [item for item in block.children if item.data == "ideal"]
        block = Tree(block.data, [item for item in block.children if item.data != "ideal"], block.meta)
        settings = self.settings(block)
        scope = Scope(params, others=self.state_kinds)
        if ideal:
            extra = [token for key, (token, _) in settings.items() if key != "sampling"]
            if extra:
                self.fail(extra[0], f"an ideal network has no {extra[0]}: it delays nothing; "
                                    "expected only 'sampling = ...' beside 'ideal'")
            if "sampling" not in settings:
                self.fail(ideal[0], "an ideal network still samples; expected 'sampling = ...' in it")
            _, value = settings["sampling"]
            return NetworkDef(sampling=self.positive(self.number(value, scope, "network: sampling"),
                                                     value, "network: sampling"), ideal=True)
        missing = [k for k in ("sampling", "bandwidth", "compute", "delay") if k not in settings]
        if missing:
            self.fail(block, f"network block lacks {', '.join(missing)}; expected "
                             f"'{missing[0]} = ...' in it")
        values: dict[str, object] = {}
        for key, (token, value) in settings.items():
            what = f"network: {key}"
            if key in ("compute", "delay"):
                lo, hi, closed = self.interval(value, scope, what)
                if not closed:
                    self.fail(value, f"{what} is a closed interval; expected [lo, hi]")
                self.positive(lo, value, f"{what}: the lower bound", strict=False)
                values[key] = (lo, hi)
            else:
                number = self.number(value, scope, what)
                if key == "dropouts_max":
                    if number != int(number) or number < 0:
                        self.fail(value, f"{what} must be a whole number >= 0, got {number:g}")
                    number = int(number)
                else:
                    self.positive(number, value, what, strict=key != "wait_max")
                values[key] = number
        return NetworkDef(**values)

    def quantize(self, block: Tree, params: dict[str, float], plant: PlantDef) -> QuantizeDef:
        settings = self.settings(block)
        missing = [k for k in ("state", "input") if k not in settings]
        if missing:
            self.fail(block, f"quantize block lacks {' and '.join(missing)}; expected "
                             f"'{missing[0]} = ...' in it")
        scope = Scope(params, others=self.state_kinds)
        values = {}
        for key, names in (("state", plant.state_names), ("input", plant.input_names)):
            token, value = settings[key]
            mu = self.numbers(value, scope, f"quantize: {key}")
            if len(mu) not in (1, len(names)):
                self.fail(value, f"quantize: {key} has {len(mu)} values; expected one, or one "
                                 f"per {key} ({', '.join(names)})")
            for v in mu:
                self.positive(v, value, f"quantize: {key}")
            values[key] = mu
        return QuantizeDef(**values)

    def synthesize(self, block: Tree, params: dict[str, float], plant: PlantDef,
                   specs: dict[str, Automaton]) -> SynthesizeDef:
        settings = self.settings(block)
        scope = Scope(params, others=self.state_kinds)
        values = {}
        if "spec" in settings:
            _, value = settings["spec"]
            if value.data != "name":
                self.fail(value, "synthesize: spec expects the name of a spec")
            name = str(value.children[0])
            if name not in specs:
                known = f"the file defines {', '.join(specs)}" if specs else "the file defines no spec"
                self.fail(value, f"unknown spec {name!r}; {known}")
            values["spec"] = name
        if "spec_precision" in settings:
            _, value = settings["spec_precision"]
            values["spec_precision"] = self.positive(  # theta_s: the radius of a point label
                self.number(value, scope, "synthesize: spec_precision"), value,
                "synthesize: spec_precision")
        if "initial_input" in settings:
            _, value = settings["initial_input"]
            a0 = self.numbers(value, scope, "synthesize: initial_input")
            n = len(plant.input_names)
            if len(a0) not in (1, n):
                self.fail(value, f"synthesize: initial_input has {len(a0)} values; expected "
                                 f"one, or one per input ({', '.join(plant.input_names)})")
            for i in range(n):
                v, lo, hi = a0[min(i, len(a0) - 1)], plant.input_lo[i], plant.input_hi[i]
                if not lo - LABEL_TOL <= v <= hi + LABEL_TOL:
                    self.fail(value, f"synthesize: initial_input {v:g} lies outside the input "
                                     f"{plant.input_names[i]} in [{lo:g}, {hi:g}]")
            values["initial_input"] = a0
        if "x0" in settings:
            _, value = settings["x0"]
            x0 = self.numbers(value, scope, "synthesize: x0")
            if len(x0) != len(plant.state_names):
                self.fail(value, f"synthesize: x0 has {len(x0)} values; expected one per state "
                                 f"({', '.join(plant.state_names)})")
            for i, v in enumerate(x0):
                lo, hi = plant.state_lo[i], plant.state_hi[i]
                if not lo - LABEL_TOL <= v <= hi + LABEL_TOL:
                    self.fail(value, f"synthesize: x0 {v:g} lies outside the state "
                                     f"{plant.state_names[i]} in [{lo:g}, {hi:g}]")
            values["x0"] = x0
        return SynthesizeDef(**values)
