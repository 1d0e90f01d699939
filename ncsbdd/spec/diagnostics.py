"""Error reporting for problem files: positions, lark's syntax errors, "expected ..." words.

`parser` turns the text into dataclasses; everything here turns a mistake into a
`ProblemFileError` at the line and column of the offending token (the error itself renders
the line with a caret under the column). `Reporter` is the part the parser's compiler
inherits: `fail` at a token, a tree or a (line, column) pair, and `syntax_error` for what
lark raises.
"""

from __future__ import annotations

import re
from typing import Iterable, NoReturn, Optional, Union

from lark import Lark, Token, Tree
from lark.exceptions import UnexpectedCharacters, UnexpectedInput, UnexpectedToken
from lark.lexer import PatternStr

from ..errors import ProblemFileError
from .problem_file import NetworkDef, PlantDef, QuantizeDef, SynthesizeDef

__all__ = ["Reporter", "Where", "TOP_LEVEL", "KEYED_BLOCKS", "utf8_error", "accepts",
           "describe_token", "describe_expected"]

#: the words that start a top-level item (the parser reserves them everywhere)
TOP_LEVEL = frozenset(["param", "plant", "network", "quantize", "trajectory", "automaton",
                       "safe", "reach", "persist", "synthesize"])

#: the blocks with ``key = value`` lines, each with the dataclass whose ``KEYS`` are its keys
KEYED_BLOCKS = {"plant": PlantDef, "network": NetworkDef, "quantize": QuantizeDef,
                "synthesize": SynthesizeDef}

# the plant's lines that are statements, not keys (grammar.lark, `_plant_stmt`)
_PLANT_STATEMENTS = ("state", "input", "der", "param")

#: where a mistake is: a token, a tree (its first token) or a (line, column) pair
Where = Union[Token, Tree, tuple]

_NUMBER = re.compile(r"(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?")

# words for the named terminals in "expected ..." messages
_TERMINAL_WORDS = {
    "NUMBER": "a number", "NAME": "a name", "_NL": "a line break", "$END": "end of file",
}
_EXPRESSION_START = frozenset(["NUMBER", "NAME", "LPAR", "MINUS", "PLUS"])
_OPERATORS = frozenset(["PLUS", "MINUS", "STAR", "SLASH", "CIRCUMFLEX"])


class Reporter:
    """Raises `ProblemFileError` located in one source text.

    Parameters
    ----------
    source : str
        The whole text, for the line shown under the message.
    filename : str
        Named at the start of every message.
    """

    def __init__(self, source: str, filename: str):
        self.source, self.filename = source, filename

    def fail(self, where: Where, message: str) -> NoReturn:
        """Raise `ProblemFileError(message)` at `where` (a token, a tree or (line, column))."""
        if isinstance(where, Token):
            line, column = where.line, where.column
        elif isinstance(where, Tree):
            line, column = where.meta.line, where.meta.column
        else:
            line, column = where
        raise ProblemFileError(message, self.filename, line, column, self.source) from None

    def unknown_key(self, token: Token, block: str, statement: bool = False) -> NoReturn:
        """Refuse `token`, the first word of a line of `block` (a `KEYED_BLOCKS` name), as a key.

        `statement`: the word is not followed by ``=``; in the plant it is then called a
        statement, and the plant's statements are listed with its keys.
        """
        keys = [f"'{key}'" for key in sorted(KEYED_BLOCKS[block].KEYS)]
        if block == "plant" and statement:
            words = ", ".join(f"'{word}'" for word in _PLANT_STATEMENTS)
            self.fail(token, f"unknown plant statement {token.value!r}; expected {words} or a key "
                             f"({', '.join(keys)})")
        listed = keys[0] if len(keys) == 1 else "one of " + ", ".join(keys)
        self.fail(token, f"unknown {block} key {token.value!r}; expected {listed}")

    def end_of_file(self) -> tuple[int, int]:
        """Position just after the last non-blank character (line 1 for an empty file)."""
        lines = self.source.splitlines()
        for number in range(len(lines), 0, -1):
            text = lines[number - 1].rstrip()
            if text:
                return number, len(text) + 1
        return 1, 1

    def syntax_error(self, error: UnexpectedInput, parser: Lark) -> NoReturn:
        """Raise the `ProblemFileError` for what `parser` (the grammar's Lark) raised.

        Parameters
        ----------
        error : lark.exceptions.UnexpectedInput
            An unexpected token or character.
        parser : lark.Lark
            The parser that raised it: its terminals are named in the "expected" part.
        """
        expected = accepts(error)
        block, stack = _open_block(error)
        # at the start of a line of a block with keys, a name stands for one of its keys
        keys = KEYED_BLOCKS[block].KEYS if block and _starts_line(stack) else ()
        if isinstance(error, UnexpectedToken):
            token = error.token
            if token.type == "BAD_NUMBER":
                if not _NUMBER.fullmatch(token.value):
                    self.fail(token, f"malformed number {token.value!r}; expected a number "
                                     f"such as 2, 0.25 or 2e-4")
                token = Token.new_borrow_pos("NUMBER", token.value, token)
            found = describe_token(token)
            hint = ""
            if token.type != "NAME" and token.value in TOP_LEVEL and "RBRACE" in expected:
                hint = " (is a '}' missing before it?)"
            if (keys and token.type != "NAME" and token.value.isidentifier()
                    and token.value not in TOP_LEVEL):  # a reserved word: `state` in network
                self.unknown_key(token, block, statement=True)
            if (block and stack and _is_name(stack[-1]) and _starts_line(stack[:-1])
                    and stack[-1].value not in KEYED_BLOCKS[block].KEYS):  # `jitter 0.1`
                self.unknown_key(stack[-1], block, statement=True)
            message = f"unexpected {found}; expected {describe_expected(expected, parser, keys)}{hint}"
            if token.type == "$END":
                self.fail(self.end_of_file(), message)
            self.fail(token, message)
        if isinstance(error, UnexpectedCharacters):
            char = error.char
            hint = ""
            if char == ".":
                hint = " (attribute access is not part of the format)"
            elif char in "\"'":
                hint = " (strings are not part of the format)"
            self.fail((error.line, error.column), f"unexpected character {char!r}{hint}; "
                                                  f"expected {describe_expected(expected, parser, keys)}")
        self.fail((getattr(error, "line", 1), getattr(error, "column", 1)), str(error))


def _open_block(error: UnexpectedInput) -> tuple[Optional[str], list[Optional[Token]]]:
    """The `KEYED_BLOCKS` block that `error` is inside (None if in none), and the parser's
    value stack there, with None for what is not a token (the statements read so far)."""
    try:
        stack = [value if isinstance(value, Token) else None
                 for value in error.interactive_parser.parser_state.value_stack]
    except AttributeError:
        return None, []
    for token in reversed(stack):  # the innermost block still open: its keyword is not reduced
        if token is not None and token.type != "PARAM" and token.type == token.value.upper() \
                and token.value in TOP_LEVEL:
            return (token.value if token.value in KEYED_BLOCKS else None), stack
    return None, stack


def _starts_line(stack: list[Optional[Token]]) -> bool:
    """Whether the next token starts a line (comes after ``{`` or a line break)."""
    return bool(stack) and stack[-1] is not None and stack[-1].type in ("LBRACE", "_NL")


def _is_name(value: Optional[Token]) -> bool:
    return value is not None and value.type == "NAME"


def utf8_error(data: bytes, error: UnicodeDecodeError, filename: str) -> ProblemFileError:
    """The error for bytes that are not UTF-8, at the line and column of the first bad byte.

    Parameters
    ----------
    data : bytes
        The file's content.
    error : UnicodeDecodeError
        What decoding `data` raised.
    filename : str

    Returns
    -------
    ProblemFileError
        Without a caret (the line cannot be shown as text).
    """
    line = data[:error.start].count(b"\n") + 1
    column = error.start - (data.rfind(b"\n", 0, error.start) + 1) + 1
    return ProblemFileError("not UTF-8 text", filename, line, column)


def accepts(error: UnexpectedInput) -> set[str]:
    """Terminals the parser would have accepted where `error` happened.

    Parameters
    ----------
    error : lark.exceptions.UnexpectedInput

    Returns
    -------
    set of str
        Terminal names (``"NUMBER"``, ``"RBRACE"``, ...).
    """
    try:
        return set(error.interactive_parser.accepts())
    except (AttributeError, TypeError, UnexpectedInput):  # none: the parse table's row
        pass
    try:
        state = error.state
        return {t for t in state.parse_conf.parse_table.states[state.position] if t.isupper()}
    except (AttributeError, KeyError, TypeError):
        return set(getattr(error, "expected", None) or getattr(error, "allowed", None) or ())


def describe_token(token: Token) -> str:
    """What the user wrote, in words: ``end of line``, ``name 'x'``, ``'}'``, ...

    Parameters
    ----------
    token : lark.Token

    Returns
    -------
    str
    """
    if token.type == "$END":
        return "end of file"
    if token.type == "_NL":
        return "';'" if token.value.startswith(";") else "end of line"
    if token.type == "NAME":
        return f"name {token.value!r}"
    if token.type == "NUMBER":
        return f"number {token.value}"
    return f"'{token.value}'"


def describe_expected(names: Iterable[str], parser: Lark, keys: Iterable[str] = ()) -> str:
    """The terminals `names` in words: ``one of an expression, ')', a line break``.

    Parameters
    ----------
    names : iterable of str
        Terminal names, as `accepts` returns them.
    parser : lark.Lark
        Whose terminals spell the literal ones (``RBRACE`` is ``'}'``).
    keys : iterable of str, optional
        The keys a ``NAME`` stands for here (at the start of a line of a block with keys):
        listed instead of ``a name``.

    Returns
    -------
    str
    """
    names = set(names) - {"BAD_NUMBER"}
    key_words = {f"'{key}'" for key in keys}
    if key_words:
        names.discard("NAME")
    words: list[str] = []
    if {"NUMBER", "NAME", "LPAR"} <= names:
        words.append("an expression")
        names -= _EXPRESSION_START
    if _OPERATORS <= names:
        words.append("an operator")
        names -= _OPERATORS
    literals, others = [], []
    for name in names:
        try:
            pattern = parser.get_terminal(name).pattern
        except KeyError:
            pattern = None
        if isinstance(pattern, PatternStr):
            literals.append(f"'{pattern.value}'")
        else:
            others.append(_TERMINAL_WORDS.get(name, name))
    order = {"a number": 0, "a name": 1, "a line break": 3, "end of file": 4}
    words += sorted(set(literals) | key_words, key=lambda w: (not w[1].isalpha(), w))
    words += sorted(others, key=lambda w: order.get(w, 2))
    if not words:
        return "nothing more"
    if len(words) == 1:
        return words[0]
    return "one of " + ", ".join(words)
