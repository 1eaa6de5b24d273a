"""quadform: typed-port block diagrams and FMU co-simulation (first use: quadrotor teams, see quadform_blocks)."""
from __future__ import annotations

__version__ = "0.1.0"

from typing import TYPE_CHECKING

from .errors import BuildError, ParamError, PortError, QuadformError, ScenarioError, SimulationError

if TYPE_CHECKING:
    from .block import Block, CoSimBlock
    from .diagram import BuiltDiagram, Diagram
    from .params import Param
    from .ports import Port
    from .result import Result

__all__ = [
    "Block", "CoSimBlock", "Diagram", "BuiltDiagram", "Param", "Port", "Result", "Simulator",
    "SolverOptions", "QuadformError", "ScenarioError", "BuildError", "ParamError", "PortError",
    "SimulationError", "run", "load_scenario", "linearize", "trim",
]


#: the names of the package imported on first use: ``import quadform`` (and so ``quadform.cli``,
#: ``quadform.plugins``) does not import numpy -- the command line sets the process up first
_LAZY = {"Block": "block", "CoSimBlock": "block", "Diagram": "diagram", "BuiltDiagram": "diagram",
         "Param": "params", "Port": "ports", "Result": "result"}


def __getattr__(name: str):  # lazy: keep `import quadform` light
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    if name in ("run", "load_scenario"):
        from . import scenario

        return getattr(scenario, name)
    if name in ("Simulator", "SolverOptions"):  # the engine (compiled path, events, integrators)
        from . import simulator

        return getattr(simulator, name)
    if name in ("linearize", "trim"):  # quadform.analysis: linearization and trim (python-control, scipy)
        from . import analysis

        return getattr(analysis, name)
    raise AttributeError(name)
