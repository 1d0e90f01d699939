"""ncsbdd: symbolic controllers for nonlinear networked control systems, held in BDDs.

Borri, Pola, Di Benedetto (HSCC 2012), with the semantics of DESIGN.md. The modules, in the
order the work flows: grid, network, plant, problem (and spec for files and automata),
abstraction and model (S*(Sigma) on the BDD or explicit backend), synthesis and controller
(C*), stability (the Thm 5.4 certificate), simulate and plot (the closed loop).
"""

from .errors import ModelTooLargeError, NcsbddError, ParameterError, ProblemFileError, SpecError
from .grid import Box, Grid
from .network import HoldRange, Network, Timing, timing
from .plant import FlowAccuracy, Plant
from .problem import Problem, load
from .spec import Automaton, BoxLabel, PointLabel, SpecWarning, reach, safe, trajectory
from .abstraction import ConciseArrays, FlowWarning, compute_arrays
from .executor import Executor, ExecutorError
from .symbolic import SymbolicModel
from .model import BddModel, ConciseModel, ExplicitModel
from .growth import GrowthModel
from .controller import (BddController, BddGrowthController, ChoiceController, ConciseController, Controller,
                         GrowthController, Step, TableController)
from .api import abstract, simulate, synthesize
from .stability import Certificate, certify
from .simulate import (Draws, FeedbackReport, Report, SharedReport, SimulationReport, SimulationWarning, hops,
                       simulate_shared)
from .plot import plot_report

__version__ = "0.1.0"

__all__ = [
    "NcsbddError", "ParameterError", "ProblemFileError", "SpecError", "ModelTooLargeError",
    "Box", "Grid", "HoldRange", "Network", "Timing", "timing", "Plant", "FlowAccuracy", "Problem", "load",
    "Automaton", "BoxLabel", "PointLabel", "trajectory", "safe", "reach",
    "ConciseArrays", "compute_arrays", "SymbolicModel", "ConciseModel", "ExplicitModel", "BddModel",
    "GrowthModel", "abstract", "Controller", "ConciseController", "TableController", "BddController",
    "ChoiceController", "GrowthController", "BddGrowthController", "Step", "synthesize",
    "Certificate", "certify", "Draws", "simulate", "simulate_shared", "SimulationReport", "SharedReport",
    "hops", "plot_report", "SimulationWarning", "SpecWarning", "FlowWarning", "Executor", "ExecutorError",
    "FeedbackReport", "Report",
]
