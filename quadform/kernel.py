"""Kernels: the compilable form of a block's behaviour (used by ``quadform.compiled``).

A block opts in to the compiled fast path by returning a ``Kernel`` from ``Block.kernel()``.
Kernels are plain Python functions of floats and 1-d float arrays, written so that
``numba.njit`` compiles them unchanged; the block's own Python methods call the *same*
functions, so the Python path and the compiled path run the same arithmetic.

Calling convention (u_i are the block's inputs in declaration order, y_j its outputs)::

    output(t, x, u_1, ..., u_n, P, y_1, ..., y_m) -> int
    output(t, x, u_1, ..., u_n, P, y_1, ..., y_m, dx) -> int      # fused=True: also dx/dt
    derivatives(t, x, u_1, ..., u_n, P, dx) -> int
    update(t, x, u_1, ..., u_n, P, x_next) -> int

* a scalar input port arrives as a float, a vector port as a 1-d array (a view: read only);
* every output port is a 1-d array to fill in place (length 1 for a scalar port); ``dx`` and
  ``x_next`` likewise;
* ``P`` is the kernel's ``params``: a tuple (or namedtuple) of floats, ints, bools and float
  arrays (string choices converted to ints by the block);
* the return value is 0, or a nonzero status when the block cannot produce a value (a sensor
  out of range, a controller outside its domain). The engine then calls the block's Python
  method with the same inputs to raise the block's own ``SimulationError``.

Helper functions a kernel calls must be marked ``@jitable`` (a no-op in Python: the function
is returned unchanged; the compiled path registers them with ``numba.extending.register_jitable``
when it first compiles). Kernel entry points are marked the same way.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

#: every function marked @jitable, in import order (registered with numba lazily)
JITABLE: list[Callable] = []


def jitable(fn: Callable) -> Callable:
    """Mark ``fn`` as compilable by numba when called from a kernel; returns ``fn`` unchanged."""
    JITABLE.append(fn)
    fn.__quadform_jitable__ = True  # type: ignore[attr-defined]
    return fn


@dataclass(frozen=True)
class Kernel:
    """The compiled behaviour of one block (see the module docstring for the signatures)."""

    params: tuple
    output: Callable | None = None
    derivatives: Callable | None = None
    update: Callable | None = None
    #: ``output`` also writes dx/dt (computed once per stage, e.g. the proposed controller)
    fused: bool = False


# -- running a kernel from the block's Python methods ----------------------------------------
def py_inputs(block: Any, u: tuple) -> list:
    """The inputs as a kernel receives them: floats for scalar ports, 1-d arrays otherwise."""
    return [float(v) if q.shape == () else np.asarray(v, dtype=float) for q, v in zip(block.inputs, u)]


def py_output(block: Any, k: Kernel, t: float, x: np.ndarray, u: tuple) -> tuple[int, tuple]:
    """(status, outputs) of ``k.output`` run in Python; scalar outputs as floats."""
    ys = [np.empty(q.size) for q in block.outputs]
    extra = [np.empty(x.shape[0])] if k.fused else []
    status = k.output(t, x, *py_inputs(block, u), k.params, *ys, *extra)
    return status, tuple(y[0] if q.shape == () else y for q, y in zip(block.outputs, ys))


def py_derivatives(block: Any, k: Kernel, t: float, x: np.ndarray, u: tuple) -> tuple[int, np.ndarray]:
    """(status, dx) of ``k.derivatives`` run in Python."""
    dx = np.empty(x.shape[0])
    status = k.derivatives(t, x, *py_inputs(block, u), k.params, dx)
    return status, dx
