"""quadform: typed-port block diagrams and FMU co-simulation (first use: quadrotor teams, see quadform_blocks)."""
from __future__ import annotations

__version__ = "0.1.0"

from .block import Block, CoSimBlock
from .diagram import BuiltDiagram, Diagram
from .errors import BuildError, ParamError, PortError, QuadformError, ScenarioError, SimulationError
from .params import Param
from .ports import Port
from .result import Result

__all__ = [
    "Block", "CoSimBlock", "Diagram", "BuiltDiagram", "Param", "Port", "Result", "Simulator",
    "SolverOptions", "QuadformError", "ScenarioError", "BuildError", "ParamError", "PortError",
    "SimulationError", "run", "load_scenario", "linearize", "trim",
]


def __getattr__(name: str):  # lazy: keep `import quadform` light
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
