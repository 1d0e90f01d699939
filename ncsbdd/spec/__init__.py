"""Specifications and problem files: the `.ncs` grammar, its parser, and automata.

`parse_problem` / `load_problem_file` read a problem file (DESIGN.md section 8) into a
`ProblemFile`; `trajectory`, `safe`, `reach` and `Automaton` build specifications in Python;
a label's `to_dict` and `label_from_dict` write and read it as JSON-ready data.
"""

from .automaton import (
    TOLERANCE,
    Automaton,
    BoxLabel,
    Label,
    PointLabel,
    SpecWarning,
    label_from_dict,
    persist,
    reach,
    safe,
    trajectory,
)
from .resolve import resolve_precision, resolve_spec, spec_columns
from .problem_file import NetworkDef, PlantDef, ProblemFile, QuantizeDef, SynthesizeDef

__all__ = [
    "parse_problem",
    "load_problem_file",
    "ProblemFile",
    "PlantDef",
    "NetworkDef",
    "QuantizeDef",
    "SynthesizeDef",
    "Automaton",
    "Label",
    "PointLabel",
    "BoxLabel",
    "label_from_dict",
    "SpecWarning",
    "TOLERANCE",
    "trajectory",
    "safe",
    "reach",
    "persist",
    "resolve_spec",
    "spec_columns",
    "resolve_precision",
]


def __getattr__(name: str):
    # the parser (lark and its grammar) loads on first use, not with `import ncsbdd`
    if name in ("parse_problem", "load_problem_file"):
        from . import parser

        return getattr(parser, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
