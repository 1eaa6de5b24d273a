"""The compiled-path kernel of a Model Exchange FMU: the FMI C functions called from numba.

``FmuBlock.kernel()`` returns a ``Kernel`` whose functions call the FMU's binary directly
(``quadform.ccall``: a C call by address, no Python in between), so a diagram with FMU plants
runs in the generated RK4 loop like one with native blocks. What one evaluation does is what
the block's Python methods do through fmpy, call for call:

``output``       fmiXSetTime (if t changed), fmiXSetContinuousStates (if x changed),
                 fmiXSetReal/SetFloat64 of the inputs (if an output depends on them and they
                 changed), fmiXGetReal/GetFloat64 of the outputs
``derivatives``  the same three sets, then fmi2GetDerivatives / fmi3GetContinuousStateDerivatives

The values last sent to the FMU (``sent``: t, x, u) and which of them are valid live in arrays
that the block's Python methods use as well, so both paths skip the same calls and either can
take over from the other (the compiled path replays a failing call's block in Python). A call
that returns Error/Fatal (or Discard) records (call, status) in ``fail`` and returns nonzero;
the block's Python method, called by the engine with the same inputs, then raises the
``SimulationError`` naming the FMU, the call and the time, without calling the FMU again.

The function pointers and the instance pointer are in ``handles``, filled by ``FmuBlock.start``
and cleared by ``stop``: the kernel's parameters stay the same objects from run to run, so the
compiled loop is generated and cached once per diagram structure. Per port layout a small
wrapper (generated source, ``layout_kernel``) packs the input ports into the value buffer and
unpacks the outputs; the FMI calls are in the fixed functions below.
"""
from __future__ import annotations

import hashlib
import threading
from typing import Any, Callable, NamedTuple

import numpy as np

# handles[...]: addresses, filled at start (0: not started)
H_COMP, H_SET_TIME, H_SET_X, H_SET_U, H_GET_Y, H_GET_DX, H_VR_IN, H_VR_OUT, H_FMI = range(9)
N_HANDLES = 9
# fail[0]: which call failed (index into CALLS), fail[1]: its FMI status (0 = no failure)
C_NOT_STARTED, C_SET_TIME, C_SET_X, C_SET_U, C_GET_Y, C_GET_DX = range(6)


def call_names(fmi: int) -> tuple[str, ...]:
    """Names of the calls of ``fail[0]`` for FMI version ``fmi``."""
    if fmi == 2:
        return ("start", "fmi2SetTime", "fmi2SetContinuousStates", "fmi2SetReal", "fmi2GetReal", "fmi2GetDerivatives")
    return ("start", "fmi3SetTime", "fmi3SetContinuousStates", "fmi3SetFloat64", "fmi3GetFloat64",
            "fmi3GetContinuousStateDerivatives")


class FmuMeParams(NamedTuple):
    """Kernel parameters of an ME FMU block (arrays shared with the block's Python methods)."""

    handles: np.ndarray  # int64[N_HANDLES]
    sent: np.ndarray  # float64[1 + nx + n_in]: t, x, u as the FMU holds them
    valid: np.ndarray  # int64[3]: sent t, x, u valid
    ustage: np.ndarray  # float64[max(1, n_in)]: the inputs of this evaluation, packed
    ybuf: np.ndarray  # float64[max(1, n_out)]
    dxbuf: np.ndarray  # float64[max(1, nx)]
    fail: np.ndarray  # int64[2]
    nx: int
    n_in: int
    n_out: int
    out_needs_u: bool


def _fail(P: Any, call: int, status: int) -> int:
    P.fail[0] = call
    P.fail[1] = status if status != 0 else 5
    return 1


def _sync(t: float, x: Any, P: Any, with_u: bool) -> int:
    """Send t, x (and the staged inputs) where they differ from what the FMU holds."""
    h, sent, valid = P.handles, P.sent, P.valid
    comp = h[H_COMP]
    if comp == 0:
        return _fail(P, C_NOT_STARTED, 5)
    if valid[0] == 0 or sent[0] != t:
        st = ccall(h[H_SET_TIME], (comp, t))
        if st > 1:
            valid[0] = 0
            return _fail(P, C_SET_TIME, st)
        sent[0] = t
        valid[0] = 1
    nx = P.nx
    if nx > 0:
        same = valid[1] != 0
        for i in range(nx):
            if sent[1 + i] != x[i]:
                same = False
        if not same:
            valid[1] = 0
            for i in range(nx):
                sent[1 + i] = x[i]
            st = ccall(h[H_SET_X], (comp, np.int64(sent.ctypes.data) + 8, np.int64(nx)))
            if st > 1:
                return _fail(P, C_SET_X, st)
            valid[1] = 1
    if with_u and P.n_in > 0:
        n_in, o = P.n_in, 1 + nx
        us = P.ustage
        same = valid[2] != 0
        for i in range(n_in):
            if sent[o + i] != us[i]:
                same = False
        if not same:
            valid[2] = 0
            for i in range(n_in):
                sent[o + i] = us[i]
            ptr = np.int64(sent.ctypes.data) + 8 * o
            if h[H_FMI] == 2:
                st = ccall(h[H_SET_U], (comp, h[H_VR_IN], np.int64(n_in), ptr))
            else:
                st = ccall(h[H_SET_U], (comp, h[H_VR_IN], np.int64(n_in), ptr, np.int64(n_in)))
            if st > 1:
                return _fail(P, C_SET_U, st)
            valid[2] = 1
    return 0


def fmu_me_output(t: float, x: Any, P: Any) -> int:
    """Outputs into ``P.ybuf`` (inputs already staged in ``P.ustage``)."""
    st = _sync(t, x, P, P.out_needs_u)
    if st != 0:
        return st
    n = P.n_out
    if n > 0:
        h = P.handles
        ptr = np.int64(P.ybuf.ctypes.data)
        if h[H_FMI] == 2:
            s = ccall(h[H_GET_Y], (h[H_COMP], h[H_VR_OUT], np.int64(n), ptr))
        else:
            s = ccall(h[H_GET_Y], (h[H_COMP], h[H_VR_OUT], np.int64(n), ptr, np.int64(n)))
        if s > 1:
            return _fail(P, C_GET_Y, s)
    return 0


def fmu_me_derivatives(t: float, x: Any, P: Any, dx: Any) -> int:
    """dx/dt into ``dx`` (inputs already staged in ``P.ustage``)."""
    st = _sync(t, x, P, True)
    if st != 0:
        return st
    nx = P.nx
    if nx > 0:
        h = P.handles
        s = ccall(h[H_GET_DX], (h[H_COMP], np.int64(P.dxbuf.ctypes.data), np.int64(nx)))
        if s > 1:
            return _fail(P, C_GET_DX, s)
        dxb = P.dxbuf
        for i in range(nx):
            dx[i] = dxb[i]
    return 0


_CORE = (_fail, _sync, fmu_me_output, fmu_me_derivatives)
_registered = False
_lock = threading.Lock()
_layouts: dict[tuple, tuple[Callable, Callable]] = {}


def _register() -> None:
    global _registered
    if not _registered:
        from numba.extending import register_jitable

        from ..ccall import ccall

        globals()["ccall"] = ccall
        for fn in _CORE:
            register_jitable(fn)
        _registered = True


def _pack_lines(ins: tuple[int, ...]) -> list[str]:
    out, o = [], 0
    for j, n in enumerate(ins):
        if n == 0:  # a scalar port arrives as a float
            out.append(f"    us[{o}] = u{j}")
            o += 1
        else:
            out += [f"    for i in range({n}):", f"        us[{o} + i] = u{j}[i]"]
            o += n
    return out


def layout_source(ins: tuple[int, ...], outs: tuple[int, ...]) -> tuple[str, str, str]:
    """(source, output name, derivatives name) of the wrappers for a port layout.

    ``ins`` / ``outs``: the size of each input / output port, 0 for a scalar port.
    """
    tag = hashlib.sha1(repr((ins, outs)).encode()).hexdigest()[:12]
    name_out, name_der = f"fmu_me_output_{tag}", f"fmu_me_derivatives_{tag}"
    u = "".join(f", u{j}" for j in range(len(ins)))
    y = "".join(f", y{j}" for j in range(len(outs)))
    L = [f"def {name_out}(t, x{u}, P{y}):",
         f"    # FMU kernel, inputs {ins}, outputs {outs} (0: scalar port), generated by quadform.fmu.kernel",
         "    us = P.ustage", *_pack_lines(ins),
         "    st = fmu_me_output(t, x, P)",
         "    if st != 0:",
         "        return st",
         "    yb = P.ybuf"]
    o = 0
    for j, n in enumerate(outs):
        m = max(n, 1)
        L += [f"    for i in range({m}):", f"        y{j}[i] = yb[{o} + i]"]
        o += m
    L += ["    return 0", "", "",
          f"def {name_der}(t, x{u}, P, dx):",
          "    us = P.ustage", *_pack_lines(ins),
          "    return fmu_me_derivatives(t, x, P, dx)", ""]
    return "\n".join(L), name_out, name_der


def layout_kernel(ins: tuple[int, ...], outs: tuple[int, ...]) -> tuple[Callable, Callable]:
    """The (output, derivatives) kernel functions for a port layout (generated once per process)."""
    key = (ins, outs)
    with _lock:
        fns = _layouts.get(key)
        if fns is not None:
            return fns
        _register()
        from numba.extending import register_jitable

        src, name_out, name_der = layout_source(ins, outs)
        ns: dict[str, Any] = {"fmu_me_output": fmu_me_output, "fmu_me_derivatives": fmu_me_derivatives,
                              "__name__": __name__}
        exec(compile(src, f"<quadform.fmu.kernel {name_out}>", "exec"), ns)
        fns = (ns[name_out], ns[name_der])
        for fn in fns:
            fn.__quadform_source__ = src  # part of the compiled path's cache key
            fn.__quadform_sources__ = (__file__,)
            register_jitable(fn)
        _layouts[key] = fns
        return fns
