"""ncsbdd: symbolic controllers for nonlinear networked control systems, held in BDDs.

Borri, Pola, Di Benedetto (HSCC 2012), with the semantics of DESIGN.md.
"""

from .errors import ModelTooLargeError, NcsbddError, ParameterError, ProblemFileError, SpecError
from .grid import Box, Grid
from .network import Network, Timing, timing
from .plant import FlowAccuracy, Plant
from .problem import Problem, load
from .abstraction import ConciseArrays, compute_arrays
from .model import SymbolicModel, abstract
from .controller import Controller
from .synthesis import synthesize

__version__ = "0.1.0"

__all__ = [
    "NcsbddError", "ParameterError", "ProblemFileError", "SpecError", "ModelTooLargeError",
    "Box", "Grid", "Network", "Timing", "timing", "Plant", "FlowAccuracy", "Problem", "load",
    "ConciseArrays", "compute_arrays", "SymbolicModel", "abstract", "Controller", "synthesize",
]
