"""The compiled-path kernel of a Model Exchange FMU: the FMI C functions called from numba.

``FmuBlock.kernel()`` returns a ``Kernel`` whose functions call the FMU's binary directly
(``quadform.ccall``: a C call by address, no Python in between), so a diagram with FMU plants
runs in the generated RK4 loop like one with native blocks. What one evaluation does is what
the block's Python methods do through fmpy, call for call:

``output``       fmiXSetTime (if t changed), fmiXSetContinuousStates (if x changed),
                 fmiXSetReal/SetFloat64 of the inputs (if an output depends on them and they
                 changed), fmiXGetReal/GetFloat64 of the outputs
``derivatives``  the same three sets, then fmi2GetDerivatives / fmi3GetContinuousStateDerivatives

A Co-Simulation FMU (``FmuCoSimBlock``) has a kernel too, with ``output`` and ``do_step``
(``quadform.kernel``: the compiled loop calls ``do_step`` at the block's hits):

``output``       fmiXSetReal/SetFloat64 of the inputs (if an output depends on them and they
                 changed), fmiXGetReal/GetFloat64 of the outputs
``do_step``      the same set (always), then fmi2DoStep(c, t, h, true) -- on fmi2Discard
                 fmi2GetBooleanStatus(fmi2Terminated) and fmi2GetRealStatus(fmi2LastSuccessfulTime)
                 -- or fmi3DoStep(c, t, h, true, &event, &terminate, &early, &lastSuccessfulTime)

A doStep that fails or asks to terminate is *recorded* (status, terminate, early, last time in
the block's third array ``cs``) and the kernel returns 1 or ``quadform.kernel.TERMINATE``; the
block's ``do_step``, which the engine calls next, turns the record into the Python path's
``SimulationError`` / ``Terminated`` without stepping again (``FmuCoSimBlock._step_outcome``).

The values last sent to the FMU (``sent``: t, x, u) and which of them are valid live in two
arrays (layout below) that the block owns and its Python methods use as well; the kernel
reaches them by address, without array objects (numba's reference counting of arrays cost
more than the FMI calls), so both paths skip the same calls and either can
take over from the other (the compiled path replays a failing call's block in Python). A call
that returns Error/Fatal (or Discard) records (call, status) in ``fail`` and returns nonzero;
the block's Python method, called by the engine with the same inputs, then raises the
``SimulationError`` naming the FMU, the call and the time, without calling the FMU again.

The function pointers and the instance pointer are in ``handles``, filled by ``FmuBlock.start``
and cleared by ``stop``: the kernel's parameters stay the same objects from run to run, so the
compiled loop is generated and cached once per diagram structure. Per port layout a small
wrapper (generated source, ``layout_kernel``) packs the input ports into the value buffer and
unpacks the outputs; its arguments are named after the block's ports, as the kernel contract
asks (``quadform.kernel.check_kernel``); the FMI calls are in the fixed functions below.
"""
from __future__ import annotations

import hashlib
import threading
from typing import Any, Callable, NamedTuple, Sequence

import numpy as np

from ..kernel import TERMINATE, port_arguments

# The block's state for the kernel lives in two arrays, which the kernel reaches by address
# (quadform.ccall.load_* / store_*: numba counts the references of every array it passes,
# which would cost more than the FMI calls themselves):
#   ints   int64:   handles (addresses, filled at start, 0: not started), then valid[3]
#                   (t, x, u sent and valid), then fail[2] (call, status; 0 = no failure)
#   floats float64: sent = t, x, u as the FMU holds them | the inputs of this evaluation,
#                   packed (ustage) | outputs (ybuf) | derivatives (dxbuf)
H_COMP, H_SET_TIME, H_SET_X, H_SET_U, H_GET_Y, H_GET_DX, H_VR_IN, H_VR_OUT, H_FMI = range(9)
N_HANDLES = 9
I_VALID, I_FAIL = N_HANDLES, N_HANDLES + 3
N_INTS = N_HANDLES + 5
# which call failed (index into call_names)
C_NOT_STARTED, C_SET_TIME, C_SET_X, C_SET_U, C_GET_Y, C_GET_DX = range(6)
# Co-Simulation: a third int64 array ``cs`` (float slots read through a float64 view):
#   addresses of fmiXDoStep, fmi2GetBooleanStatus, fmi2GetRealStatus | rec (1: a doStep outcome
#   recorded by the kernel, not yet raised by the block) | status | event, terminate, early (FMI 3
#   out-arguments; FMI 2: terminate = fmi2Terminated) | last successful time (float) | done (1: the
#   FMU asked to terminate: never stepped again)
CS_DO_STEP, CS_GET_BSTATUS, CS_GET_RSTATUS, CS_REC, CS_STATUS, CS_EVENT, CS_TERMINATE, CS_EARLY, CS_LAST, CS_DONE = range(10)
N_CS = 10
FMI2_LAST_SUCCESSFUL_TIME, FMI2_TERMINATED = 2, 3  # fmi2StatusKind


def call_names(fmi: int) -> tuple[str, ...]:
    """Names of the calls of the fail code for FMI version ``fmi``."""
    if fmi == 2:
        return ("start", "fmi2SetTime", "fmi2SetContinuousStates", "fmi2SetReal", "fmi2GetReal", "fmi2GetDerivatives")
    return ("start", "fmi3SetTime", "fmi3SetContinuousStates", "fmi3SetFloat64", "fmi3GetFloat64",
            "fmi3GetContinuousStateDerivatives")


def float_layout(nx: int, n_in: int, n_out: int) -> tuple[int, int, int, int]:
    """Offsets of ustage, ybuf, dxbuf in ``floats``, and its length."""
    o_u = 1 + nx + n_in
    o_y = o_u + max(1, n_in)
    o_dx = o_y + max(1, n_out)
    return o_u, o_y, o_dx, o_dx + max(1, nx)


class FmuCsParams(NamedTuple):
    """Kernel parameters of a CS FMU block: the addresses of its three arrays (owned by the block)."""

    ints: int  # address of int64[N_INTS] (handles, valid, fail: as for Model Exchange)
    floats: int  # address of float64[float_layout(0, n_in, n_out)[3]]
    cs: int  # address of int64[N_CS]
    nx: int  # 0
    n_in: int
    n_out: int
    out_needs_u: bool
    o_u: int
    o_y: int


class FmuMeParams(NamedTuple):
    """Kernel parameters of an ME FMU block: the addresses of its two arrays (owned by the block)."""

    ints: int  # address of int64[N_INTS]
    floats: int  # address of float64[float_layout(...)[3]]
    nx: int
    n_in: int
    n_out: int
    out_needs_u: bool
    o_u: int  # offsets in floats (float_layout)
    o_y: int
    o_dx: int


def geti(P: Any, k: int) -> int:
    return load_i64(P.ints + 8 * k)


def seti(P: Any, k: int, v: int) -> None:
    store_i64(P.ints + 8 * k, v)


def getf(P: Any, k: int) -> float:
    return load_f64(P.floats + 8 * k)


def setf(P: Any, k: int, v: float) -> None:
    store_f64(P.floats + 8 * k, v)


def _fail(P: Any, call: int, status: int) -> int:
    seti(P, I_FAIL, call)
    seti(P, I_FAIL + 1, status)
    return 1


def _values(P: Any, fn: int, vr: int, n: int, ptr: int) -> int:
    """fmi2SetReal/GetReal(c, vr, n, values) or fmi3SetFloat64/GetFloat64(c, vr, n, values, n)."""
    comp = geti(P, H_COMP)
    if geti(P, H_FMI) == 2:
        return ccall(fn, (comp, vr, np.int64(n), ptr))
    return ccall(fn, (comp, vr, np.int64(n), ptr, np.int64(n)))


def _sync(t: float, x: Any, P: Any, with_u: bool) -> int:
    """Send t, x (and the staged inputs) where they differ from what the FMU holds."""
    comp = geti(P, H_COMP)
    if comp == 0:
        return _fail(P, C_NOT_STARTED, 5)
    if geti(P, I_VALID) == 0 or getf(P, 0) != t:
        st = ccall(geti(P, H_SET_TIME), (comp, t))
        if st > 1:
            seti(P, I_VALID, 0)
            return _fail(P, C_SET_TIME, st)
        setf(P, 0, t)
        seti(P, I_VALID, 1)
    nx = P.nx
    if nx > 0:
        same = geti(P, I_VALID + 1) != 0
        for i in range(nx):
            if getf(P, 1 + i) != x[i]:
                same = False
        if not same:
            seti(P, I_VALID + 1, 0)
            for i in range(nx):
                setf(P, 1 + i, x[i])
            st = ccall(geti(P, H_SET_X), (comp, P.floats + 8, np.int64(nx)))
            if st > 1:
                return _fail(P, C_SET_X, st)
            seti(P, I_VALID + 1, 1)
    if with_u:
        return _send_u(P)
    return 0


def _send_u(P: Any) -> int:
    """Send the staged inputs where they differ from what the FMU holds."""
    n_in = P.n_in
    if n_in > 0:
        o, ou = 1 + P.nx, P.o_u
        same = geti(P, I_VALID + 2) != 0
        for i in range(n_in):
            if getf(P, o + i) != getf(P, ou + i):
                same = False
        if not same:
            seti(P, I_VALID + 2, 0)
            for i in range(n_in):
                setf(P, o + i, getf(P, ou + i))
            st = _values(P, geti(P, H_SET_U), geti(P, H_VR_IN), n_in, P.floats + 8 * o)
            if st > 1:
                return _fail(P, C_SET_U, st)
            seti(P, I_VALID + 2, 1)
    return 0


def _get_y(P: Any) -> int:
    """The outputs into ybuf."""
    n = P.n_out
    if n > 0:
        s = _values(P, geti(P, H_GET_Y), geti(P, H_VR_OUT), n, P.floats + 8 * P.o_y)
        if s > 1:
            return _fail(P, C_GET_Y, s)
    return 0


def fmu_me_output(t: float, x: Any, P: Any) -> int:
    """Outputs into ybuf (the inputs already staged)."""
    st = _sync(t, x, P, P.out_needs_u)
    if st != 0:
        return st
    return _get_y(P)


def fmu_me_derivatives(t: float, x: Any, P: Any, dx: Any) -> int:
    """dx/dt into ``dx`` (the inputs already staged)."""
    st = _sync(t, x, P, True)
    if st != 0:
        return st
    nx = P.nx
    if nx > 0:
        o = P.o_dx
        s = ccall(geti(P, H_GET_DX), (geti(P, H_COMP), P.floats + 8 * o, np.int64(nx)))
        if s > 1:
            return _fail(P, C_GET_DX, s)
        for i in range(nx):
            dx[i] = getf(P, o + i)
    return 0


def cs_get(P: Any, k: int) -> int:
    return load_i64(P.cs + 8 * k)


def cs_set(P: Any, k: int, v: int) -> None:
    store_i64(P.cs + 8 * k, v)


def _cs_record(P: Any, status: int, result: int) -> int:
    """Record a doStep outcome for the block's ``do_step`` (module docstring); returns ``result``."""
    cs_set(P, CS_STATUS, status)
    cs_set(P, CS_REC, 1)
    return result


def fmu_cs_output(t: float, P: Any) -> int:
    """Outputs of a CS FMU into ybuf (the inputs already staged)."""
    if geti(P, H_COMP) == 0:
        return _fail(P, C_NOT_STARTED, 5)
    if P.out_needs_u:
        st = _send_u(P)
        if st != 0:
            return st
    return _get_y(P)


def fmu_cs_do_step(t: float, h: float, P: Any) -> int:
    """doStep from t over h (the inputs already staged): 0, 1 (failure) or TERMINATE, recorded."""
    comp = geti(P, H_COMP)
    if comp == 0:
        return _fail(P, C_NOT_STARTED, 5)
    if cs_get(P, CS_DONE) != 0:  # the FMU asked to terminate: the block raises that again
        return TERMINATE
    st = _send_u(P)
    if st != 0:
        return st
    for k in range(CS_EVENT, CS_LAST + 1):
        cs_set(P, k, 0)
    if geti(P, H_FMI) == 2:
        st = ccall(cs_get(P, CS_DO_STEP), (comp, t, h, np.int32(1)))
        if st == 0 or st == 1:
            return 0
        if st == 2:  # fmi2Discard: does the FMU ask to terminate, and where did it stop?
            b = ccall(cs_get(P, CS_GET_BSTATUS), (comp, np.int32(FMI2_TERMINATED), P.cs + 8 * CS_TERMINATE))
            if b <= 1 and cs_get(P, CS_TERMINATE) & 0xFFFFFFFF != 0:
                cs_set(P, CS_TERMINATE, 1)
                r = ccall(cs_get(P, CS_GET_RSTATUS), (comp, np.int32(FMI2_LAST_SUCCESSFUL_TIME), P.cs + 8 * CS_LAST))
                if r > 1:  # unknown: the step's start (as FmuCoSimBlock.do_step)
                    store_f64(P.cs + 8 * CS_LAST, t)
                cs_set(P, CS_DONE, 1)
                return _cs_record(P, st, TERMINATE)
            cs_set(P, CS_TERMINATE, 0)
        return _cs_record(P, st, 1)
    st = ccall(cs_get(P, CS_DO_STEP), (comp, t, h, np.int32(1), P.cs + 8 * CS_EVENT, P.cs + 8 * CS_TERMINATE,
                                      P.cs + 8 * CS_EARLY, P.cs + 8 * CS_LAST))
    if st > 1:
        return _cs_record(P, st, 1)
    if cs_get(P, CS_TERMINATE) & 0xFF != 0:
        cs_set(P, CS_DONE, 1)
        return _cs_record(P, st, TERMINATE)
    if cs_get(P, CS_EARLY) & 0xFF != 0:
        return _cs_record(P, st, 1)
    return 0


_CORE = (geti, seti, getf, setf, _fail, _values, _sync, _send_u, _get_y, fmu_me_output, fmu_me_derivatives,
         cs_get, cs_set, _cs_record, fmu_cs_output, fmu_cs_do_step)
_registered = False
_lock = threading.Lock()
_layouts: dict[tuple, tuple[Callable, Callable]] = {}


def _register() -> None:
    global _registered
    if not _registered:
        from numba.extending import register_jitable

        from .. import ccall as C

        globals().update(ccall=C.ccall, load_f64=C.load_f64, store_f64=C.store_f64, load_i64=C.load_i64,
                         store_i64=C.store_i64)
        for fn in _CORE:
            register_jitable(fn)
        _registered = True


def _fresh(name: str, taken: set[str]) -> str:
    """``name``, or ``name_``, ``name__``, ... : the first not in ``taken`` (then taken)."""
    while name in taken:
        name += "_"
    taken.add(name)
    return name


def layout_source(ins: tuple[int, ...], outs: tuple[int, ...], in_names: Sequence[str] = (),
                  out_names: Sequence[str] = (), cs: bool = False) -> tuple[str, str, str]:
    """(source, output name, derivatives name) of the wrappers for a port layout.

    ``ins`` / ``outs``: the size of each input / output port, 0 for a scalar port;
    ``in_names`` / ``out_names``: the port names (default ``u0, u1, ...`` / ``y0, y1, ...``). The
    wrappers take the arguments the kernel contract asks for (``quadform.kernel.kernel_arguments``:
    the port names, ``x`` -> ``x_``); their helpers and locals get names no argument takes.
    ``cs``: the wrappers of a Co-Simulation FMU, (output, do_step) in place of (output, derivatives).
    """
    return _layout(ins, outs, in_names, out_names, cs)[:3]


def _layout(ins: tuple[int, ...], outs: tuple[int, ...], in_names: Sequence[str],
            out_names: Sequence[str], cs: bool = False) -> tuple[str, str, str, dict[str, str]]:
    """``layout_source`` and the names it gave the helpers it calls (their globals)."""
    in_names = tuple(in_names) or tuple(f"u{j}" for j in range(len(ins)))
    out_names = tuple(out_names) or tuple(f"y{j}" for j in range(len(outs)))
    if len(in_names) != len(ins) or len(out_names) != len(outs):
        raise ValueError(f"layout_source: {len(in_names)} input names for {len(ins)} inputs, "
                         f"{len(out_names)} output names for {len(outs)} outputs")
    u, y = port_arguments(in_names, out_names)
    taken = {"t", "x", "h", "P", "dx", *u, *y}
    fo, fd = ("fmu_cs_output", "fmu_cs_do_step") if cs else ("fmu_me_output", "fmu_me_derivatives")
    g = {n: _fresh(n, taken) for n in (fo, fd, "getf", "setf", "o", "oy", "i", "st")}
    tag = hashlib.sha1(repr((ins, outs, u, y, cs)).encode()).hexdigest()[:12]
    name_out, name_der = f"{fo}_{tag}", f"{fd}_{tag}"
    o_, i_, setf_ = g["o"], g["i"], g["setf"]

    def pack() -> list[str]:
        out, o = [f"    {o_} = P.o_u"], 0
        for name, n in zip(u, ins):
            if n == 0:  # a scalar port arrives as a float
                out.append(f"    {setf_}(P, {o_} + {o}, {name})")
                o += 1
            else:
                out += [f"    for {i_} in range({n}):", f"        {setf_}(P, {o_} + {o} + {i_}, {name}[{i_}])"]
                o += n
        return out

    L = [f"def {name_out}(t, x, {', '.join((*u, 'P', *y))}):",
         f"    # FMU kernel, inputs {ins}, outputs {outs} (0: scalar port), generated by quadform.fmu.kernel",
         *pack(),
         f"    {g['st']} = {g[fo]}(t, P)" if cs else f"    {g['st']} = {g[fo]}(t, x, P)",
         f"    if {g['st']} != 0:",
         f"        return {g['st']}",
         f"    {g['oy']} = P.o_y"]
    o = 0
    for name, n in zip(y, outs):
        m = max(n, 1)
        L += [f"    for {i_} in range({m}):", f"        {name}[{i_}] = {g['getf']}(P, {g['oy']} + {o} + {i_})"]
        o += m
    if cs:
        L += ["    return 0", "", "",
              f"def {name_der}(t, h, {', '.join((*u, 'P'))}):",
              *pack(),
              f"    return {g[fd]}(t, h, P)", ""]
    else:
        L += ["    return 0", "", "",
              f"def {name_der}(t, x, {', '.join((*u, 'P', 'dx'))}):",
              *pack(),
              f"    return {g[fd]}(t, x, P, dx)", ""]
    helpers = {k: g[k] for k in (fo, fd, "getf", "setf")}
    return "\n".join(L), name_out, name_der, helpers


def layout_kernel(ins: tuple[int, ...], outs: tuple[int, ...], in_names: Sequence[str] = (),
                  out_names: Sequence[str] = (), cs: bool = False) -> tuple[Callable, Callable]:
    """The (output, derivatives) kernel functions for a port layout (generated once per process);
    ``cs``: (output, do_step) of a Co-Simulation FMU."""
    key = (ins, outs, tuple(in_names), tuple(out_names), cs)
    with _lock:
        fns = _layouts.get(key)
        if fns is not None:
            return fns
        _register()
        from numba.extending import register_jitable

        src, name_out, name_der, helpers = _layout(ins, outs, in_names, out_names, cs)
        fns_by_name = {"fmu_me_output": fmu_me_output, "fmu_me_derivatives": fmu_me_derivatives, "getf": getf, "setf": setf,
                       "fmu_cs_output": fmu_cs_output, "fmu_cs_do_step": fmu_cs_do_step}
        fns_by_name = {k: v for k, v in fns_by_name.items() if k in helpers}
        ns: dict[str, Any] = {helpers[k]: fn for k, fn in fns_by_name.items()}
        ns["__name__"] = __name__
        exec(compile(src, f"<quadform.fmu.kernel {name_out}>", "exec"), ns)
        fns = (ns[name_out], ns[name_der])
        for fn in fns:
            fn.__quadform_source__ = src  # part of the compiled path's cache key
            fn.__quadform_sources__ = (__file__,)
            register_jitable(fn)
        _layouts[key] = fns
        return fns
