"""ncsbdd: symbolic controllers for nonlinear networked control systems, held in BDDs.

Borri, Pola, Di Benedetto (HSCC 2012), with the semantics of DESIGN.md. The modules, in the
order the work flows: grid, network, plant, problem (and spec for files and automata), the
symbolic models (`model` for the concise one, `growth` for the growth-bound one, both
`SymbolicModel`s), synthesis and controller (C*), stability (the Thm 5.4 certificate), simulate
and plot (the closed loop); `api` is the front door that chooses the model.

Every name below is importable from here; each loads its module on first use, so that
`import ncsbdd` and `ncsbdd --help` start in a blink (benchmarks/bench_startup.py).
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import TYPE_CHECKING

from .exports import lazy_exports

__version__ = "0.1.0"

#: public name -> the module that defines it
_EXPORTS = {
    **dict.fromkeys(("NcsbddError", "ParameterError", "ProblemFileError", "SpecError", "ModelTooLargeError",
                     "StoreError"), "errors"),
    **dict.fromkeys(("Box", "Grid"), "grid"),
    **dict.fromkeys(("HoldRange", "Network", "Timing", "timing"), "network"),
    **dict.fromkeys(("FlowAccuracy", "Plant"), "plant"),
    **dict.fromkeys(("Problem", "load"), "problem"),
    **dict.fromkeys(("Automaton", "BoxLabel", "PointLabel", "SpecWarning", "reach", "safe", "trajectory"), "spec"),
    **dict.fromkeys(("ConciseArrays", "FlowWarning", "compute_arrays"), "abstraction"),
    **dict.fromkeys(("Executor", "ExecutorError"), "executor"),
    "FingerprintError": "fingerprint",
    "SymbolicModel": "symbolic",  # its `load` imports the kind a folder holds
    **dict.fromkeys(("BddModel", "ConciseModel", "ExplicitModel"), "model"),
    "GrowthModel": "growth",
    **dict.fromkeys(("BddController", "BddGrowthController", "ChoiceController", "ConciseController", "Controller",
                     "GrowthController", "Step", "TableController"), "controller"),
    **dict.fromkeys(("abstract", "simulate", "synthesize"), "api"),
    **dict.fromkeys(("Certificate", "certify"), "stability"),
    **dict.fromkeys(("Draws", "FeedbackReport", "Report", "SharedReport", "SimulationReport", "SimulationWarning",
                     "hops", "simulate_shared"), "simulate"),
    **dict.fromkeys(("export", "ExportResult", "in_the_loop"), "controller.export"),
    **dict.fromkeys(("DecisionTree", "build_tree"), "controller.tree"),
    **dict.fromkeys(("ScotsController", "read_scs", "write_scs"), "controller.scots"),
    "determinize": "controller.determinize",
    **dict.fromkeys(("plot_report", "plot_inputs"), "plot"),
}

__all__ = list(_EXPORTS)

if TYPE_CHECKING:  # what a type checker and an editor see; at run time `__getattr__` loads them
    from .abstraction import ConciseArrays, FlowWarning, compute_arrays
    from .api import abstract, simulate, synthesize
    from .controller import (BddController, BddGrowthController, ChoiceController, ConciseController, Controller,
                             GrowthController, Step, TableController)
    from .errors import ModelTooLargeError, NcsbddError, ParameterError, ProblemFileError, SpecError, StoreError
    from .executor import Executor, ExecutorError
    from .fingerprint import FingerprintError
    from .grid import Box, Grid
    from .growth import GrowthModel
    from .model import BddModel, ConciseModel, ExplicitModel
    from .network import HoldRange, Network, Timing, timing
    from .plant import FlowAccuracy, Plant
    from .controller.determinize import determinize
    from .controller.export import ExportResult, export, in_the_loop
    from .controller.scots import ScotsController, read_scs, write_scs
    from .controller.tree import DecisionTree, build_tree
    from .plot import plot_inputs, plot_report
    from .problem import Problem, load
    from .simulate import (Draws, FeedbackReport, Report, SharedReport, SimulationReport, SimulationWarning, hops,
                           simulate_shared)
    from .spec import Automaton, BoxLabel, PointLabel, SpecWarning, reach, safe, trajectory
    from .stability import Certificate, certify
    from .symbolic import SymbolicModel


__getattr__, _ = lazy_exports(__name__, _EXPORTS, globals())


def __dir__() -> list[str]:
    return sorted([*__all__, "__version__"])


class _Package(types.ModuleType):
    """`ncsbdd` itself: `ncsbdd.simulate` is the function, though a subpackage has that name too.

    Loading a subpackage binds it on its parent (`ncsbdd.simulate = <module>`), which would
    shadow the function whenever the closed loop loads after the first `nb.simulate`; this
    property keeps the name for the function (`from ncsbdd.simulate import ...` reads
    `sys.modules` and is not affected).
    """

    @property
    def simulate(self):
        return importlib.import_module(".api", __name__).simulate

    @simulate.setter
    def simulate(self, value) -> None:
        pass  # the import system binding the subpackage: the function keeps the name


sys.modules[__name__].__class__ = _Package
