"""Analysis of built diagrams: linearization at an operating point and trim (issue 16).

``linearize(scenario, at=T, inputs=[...], outputs=[...])`` returns a python-control
``StateSpace`` named after the diagram's paths; ``trim(...)`` finds an operating point whose
state derivatives take given values (hover, steady climb) with scipy's ``least_squares``.
"""
from __future__ import annotations

from .linearize import Cut, OperatingPoint, linearize, operating_point
from .trim import TrimResult, trim

__all__ = ["Cut", "OperatingPoint", "linearize", "operating_point", "trim", "TrimResult"]
