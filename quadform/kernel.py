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
    indicators(t, x, u_1, ..., u_n, P, z) -> int                   # zero-crossing functions into z
    step_completed(t, x, u_1, ..., u_n, P) -> int                   # 0, or EVENT_REQUESTED
    do_step(t, h, u_1, ..., u_n, P) -> int                        # co-simulation blocks

A co-simulation block (``quadform.block.CoSimBlock``: no state in the engine's vectors) gives
``output`` (``x`` is an empty array) and ``do_step``, its ``CoSimBlock.do_step``: advance itself
from t to t + h with the inputs held; the compiled path calls it at the block's hits where the
Python path calls ``do_step`` (after the stage-0 derivatives, in evaluation order).

The parameter names are part of the contract: u_i and y_j are spelled as the ports are named
(``add_input`` / ``add_output``), in declaration order, so that a kernel cannot silently take
its inputs in another order than the block declares them (``check_kernel``, run by the engine
when it lays out a diagram and by the compiled path when it obtains a kernel). A port whose name
is a reserved argument (``t``, ``x``, ``h``, ``P``, ``dx``, ``x_next``), a Python keyword or the name of an
earlier argument is spelled with a trailing ``_`` (``x`` -> ``x_``): see ``kernel_arguments``.

* a scalar input port arrives as a float, a vector port as a 1-d array (a view: read only);
* every output port is a 1-d array to fill in place (length 1 for a scalar port); ``dx`` and
  ``x_next`` likewise;
* ``P`` is the kernel's ``params``: a tuple (or namedtuple) of floats, ints, bools and float
  arrays (string choices converted to ints by the block);
* the return value is 0, or a nonzero status when the block cannot produce a value (a sensor
  out of range, a controller outside its domain). The engine then calls the block's Python
  method with the same inputs to raise the block's own ``SimulationError``;
* ``update`` / ``do_step`` may return ``TERMINATE``: the block did its step and asks the run to
  end (``quadform.errors.Terminated``). It must have recorded the request so that its Python
  method (``update`` / ``do_step``), called by the engine afterwards, raises that ``Terminated``
  without stepping again; the loop finishes the step (as the Python path does).

Helper functions a kernel calls must be marked ``@jitable`` (a no-op in Python: the function
is returned unchanged; the compiled path registers them with ``numba.extending.register_jitable``
when it first compiles). Kernel entry points are marked the same way.
"""
from __future__ import annotations

import inspect
import keyword
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from .errors import BuildError

#: every function marked @jitable, in import order (registered with numba lazily)
JITABLE: list[Callable] = []
#: callables the compiled path runs before numba compiles anything (after registering JITABLE):
#: a module that registers helpers of its own with numba does it there, so that a run which
#: compiles nothing (a run image, ``quadform.runimage``) does not import numba
BEFORE_COMPILE: list[Callable[[], None]] = []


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
    #: the block's zero-crossing functions (``Block.indicators``) -- see ``quadform.events``
    indicators: Callable | None = None
    #: FMI step events (``Block.step_completed``): returns 0 or ``EVENT_REQUESTED``
    step_completed: Callable | None = None
    #: a co-simulation block's step (see the module docstring)
    do_step: Callable | None = None


#: what ``Kernel.step_completed`` returns when the block wants event handling now
EVENT_REQUESTED = -1
#: status of an ``update`` / ``do_step`` kernel: the block asks the run to end (module docstring)
TERMINATE = -2


# -- the contract: argument names -----------------------------------------------------------
#: argument names of the calling convention that ports cannot take unchanged
RESERVED = ("t", "x", "h", "P", "dx", "x_next", "z")
_KINDS = ("output", "derivatives", "update", "do_step", "indicators", "step_completed")


def port_arguments(inputs: Iterable[str], outputs: Iterable[str]) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The kernel argument names of input and output ports (module docstring: ``x`` -> ``x_``)."""
    taken = set(RESERVED)

    def spell(name: str) -> str:
        while name in taken or keyword.iskeyword(name):
            name += "_"
        taken.add(name)
        return name

    ins = tuple(spell(n) for n in inputs)
    return ins, tuple(spell(n) for n in outputs)


def kernel_arguments(inputs: Sequence[str], outputs: Sequence[str], what: str, fused: bool = False) -> tuple[str, ...]:
    """The parameter list a kernel function ``what`` (output / derivatives / update / do_step) must have."""
    ins, outs = port_arguments(inputs, outputs)
    if what == "output":
        return ("t", "x", *ins, "P", *outs, *(("dx",) if fused else ()))
    if what == "derivatives":
        return ("t", "x", *ins, "P", "dx")
    if what == "update":
        return ("t", "x", *ins, "P", "x_next")
    if what == "do_step":
        return ("t", "h", *ins, "P")
    if what == "indicators":
        return ("t", "x", *ins, "P", "z")
    if what == "step_completed":
        return ("t", "x", *ins, "P")
    raise ValueError(f"kernel function kind must be one of {', '.join(_KINDS)}, got {what!r}")


def _parameters(fn: Callable) -> tuple[str, ...] | str:
    """The parameter names of ``fn``, or why it has no fixed list."""
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError) as e:
        return f"no inspectable signature ({e})"
    names = []
    for p in sig.parameters.values():
        if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD, p.KEYWORD_ONLY):
            return f"a parameter {p.name!r} that is not positional"
        names.append(p.name)
    return tuple(names)


_verified: set[tuple[Callable, tuple[str, ...]]] = set()


def check_kernel(block: Any, k: Kernel, path: str | None = None) -> None:
    """Raise BuildError if a function of ``k`` does not take the arguments ``block``'s ports give.

    Compares the parameter names of ``k.output`` / ``k.derivatives`` / ``k.update`` / ``k.do_step`` /
    ``k.indicators`` / ``k.step_completed`` (by
    ``inspect.signature``) with ``kernel_arguments`` of the block's ports; ``path`` names the block
    in the message (default: its name). Verified (function, arguments) pairs are remembered.
    """
    inputs = [q.name for q in block.inputs]
    outputs = [q.name for q in block.outputs]
    for what in _KINDS:
        fn = getattr(k, what)
        if fn is None:
            continue
        want = kernel_arguments(inputs, outputs, what, k.fused)
        try:
            if (fn, want) in _verified:
                continue
        except TypeError:  # an unhashable callable: check every time
            pass
        got = _parameters(fn)
        if got == want:
            try:
                _verified.add((fn, want))
            except TypeError:
                pass
            continue
        name = f"{getattr(fn, '__module__', '?')}.{getattr(fn, '__qualname__', repr(fn))}"
        kind = getattr(block, "type_name", "") or type(block).__name__
        where = f"block {path or block.name!r} ({kind})"
        expected = f"({', '.join(want)})"
        if isinstance(got, str):
            raise BuildError(f"{where}: kernel function {name} ({what}) has {got}; expected the arguments {expected}")
        first = next((i for i, (a, b) in enumerate(zip(got, want)) if a != b), min(len(got), len(want)))
        hint = (f"argument {first + 1} is {got[first]!r} where {want[first]!r} is expected" if first < min(len(got), len(want))
                else f"it takes {len(got)} arguments, the ports give {len(want)}")
        raise BuildError(f"{where}: kernel function {name} ({what}) takes ({', '.join(got)}), but the block's ports "
                         f"(inputs in add_input order, then outputs) give {expected}: {hint}")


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
