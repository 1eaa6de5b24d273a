"""Exact local Jacobians of a Model Exchange FMU block, from the FMU's own directional
derivatives (``fmi2GetDirectionalDerivative`` / ``fmi3GetDirectionalDerivative``).

Used by ``quadform.analysis.linearize`` through ``Block.jacobian``: column j of
[A B; C D] is the directional derivative of (the state derivatives, the outputs) along the j-th
known (a continuous state, then each input value in port order) with a unit seed -- the same
calls an FMI importer makes to build a Jacobian. Only scalar Real/Float64 ports and states are
differentiated this way; an FMU with Integer/Boolean/array ports, event inputs, or without
``providesDirectionalDerivative(s)`` returns None, and the linearizer takes central differences.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import SimulationError
from .loader import REAL_TYPES


def _scalar_real(v: Any) -> bool:
    return v is not None and v.type in REAL_TYPES and not getattr(v, "dimensions", None)


def directional_jacobian(block: Any, t: float, x: np.ndarray, u: tuple) -> tuple[np.ndarray, ...] | None:
    """(A, B, C, D) of an ``FmuBlock`` at (t, x, u) from its directional derivatives, or None."""
    f = block.fmu_file
    if block.kind != "me" or not f.provides_directional("me"):
        return None
    states = [d.variable.derivative for d in f.md.derivatives]
    ders = [d.variable for d in f.md.derivatives]
    ins = [(s, v) for s in block._in_specs for v in s.variables]
    outs = [v for s in block._out_specs for v in s.variables]
    if not all(map(_scalar_real, states + ders + outs)) or not all(_scalar_real(v) and not s.event for s, v in ins):
        return None
    knowns = [v.valueReference for v in states] + [v.valueReference for _, v in ins]
    unknowns = [v.valueReference for v in ders] + [v.valueReference for v in outs]
    block._sync(t, np.asarray(x, dtype=float), u)
    J = np.empty((len(unknowns), len(knowns)))
    for j, vr in enumerate(knowns):
        try:
            J[:, j] = block._fmu.getDirectionalDerivative(unknowns, [vr], [1.0])
        except Exception as e:  # fmpy's FMICallException: the FMU's own message went to its log
            raise SimulationError(f"FMU {block._where}: fmi{f.fmi}GetDirectionalDerivative failed "
                                  f"({type(e).__name__}: {e})", t) from None
    nx = len(states)
    return J[:nx, :nx], J[:nx, nx:], J[nx:, :nx], J[nx:, nx:]
