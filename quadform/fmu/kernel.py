"""The compiled-path kernel of a Model Exchange FMU: the FMI C functions called from numba.

``FmuBlock.kernel()`` returns a ``Kernel`` whose functions call the FMU's binary directly
(``quadform.ccall``: a C call by address, no Python in between), so a diagram with FMU plants
runs in the generated RK4 loop like one with native blocks. What one evaluation does is what
the block's Python methods do through fmpy, call for call:

``output``       fmiXSetTime (if t changed), fmiXSetContinuousStates (if x changed), the typed
                 setters of the inputs (if an output depends on them and they changed), the
                 typed getters of the outputs
``derivatives``  the same sets, then fmi2GetDerivatives / fmi3GetContinuousStateDerivatives

Typed values: the engine's signals are float64; each FMI value type of the ports is a *group*
(one setter or getter call per group and evaluation: fmi2SetReal/SetInteger/SetBoolean,
fmi3SetFloat64/SetFloat32/SetInt8/.../SetUInt64/SetBoolean, enumerations with the Integer /
Int64 calls) with a C buffer of its own type. An input is converted into its group's buffer
(float64 -> float32 rounds to nearest; an integer, boolean or enumeration input must be a whole
number within the limits of its type -- [lo, hi] per entry, at most 2^53 in magnitude, booleans
0 or 1 -- or the call is not made and 1 is returned, so that the block's Python method raises
the error); an output is converted back to float64 (exact; Int64/UInt64 values beyond 2^53
return 1 likewise, booleans become 0.0/1.0). fmi2Boolean is a C int, fmi3Boolean one byte; the
FMI 3 calls get ``nValues`` (arrays: the number of scalar values, row-major).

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

from ..kernel import BEFORE_COMPILE, TERMINATE, port_arguments

# The block's state for the kernel lives in two arrays, which the kernel reaches by address
# (quadform.ccall.load_* / store_*: numba counts the references of every array it passes,
# which would cost more than the FMI calls themselves):
#   ints   int64:   handles (addresses, filled at start, 0: not started), then valid[3]
#                   (t, x, u sent and valid), then fail[3] (call, status, group; 0 = no failure),
#                   then one record of G_SIZE per value group: the continuous input groups, then
#                   the output groups (G_* fields below)
#   floats float64: sent = t, x, u as the FMU holds them | the inputs of this evaluation,
#                   packed (ustage) | outputs (ybuf) | derivatives (dxbuf)
H_COMP, H_SET_TIME, H_SET_X, H_GET_DX, H_FMI = range(5)
N_HANDLES = 5
I_VALID, I_FAIL = N_HANDLES, N_HANDLES + 3
I_GROUPS = N_HANDLES + 6
# a group record: the setter/getter's address, the value references (address, count), the number
# of scalar values, the C buffer's address, its type (T_*), the address of the int64 positions of
# its values in the packed float64 inputs/outputs, the address of the float64 limits [lo..., hi...]
G_FN, G_VR, G_NVR, G_NVAL, G_BUF, G_TYPE, G_IDX, G_LIM = range(8)
G_SIZE = 8
# C value types of the groups
T_F64, T_F32, T_I8, T_U8, T_I16, T_U16, T_I32, T_U32, T_I64, T_U64, T_B32, T_B8 = range(12)
#: numpy dtype of each T_*
T_DTYPES = ("f8", "f4", "i1", "u1", "i2", "u2", "i4", "u4", "i8", "u8", "i4", "u1")
EXACT = 2.0 ** 53  # float64 holds every integer of at most this magnitude
# which call failed (index into call_names; C_SET_U / C_GET_Y: the group is in fail[2])
C_NOT_STARTED, C_SET_TIME, C_SET_X, C_SET_U, C_GET_Y, C_GET_DX, C_GET_Z, C_COMPLETED = range(8)
# Events (quadform.fmu.me_events) use a third array, int64 ``evi``: the addresses of
# fmiXGetEventIndicators and fmiXCompletedIntegratorStep, whether the FMU needs the latter, a
# flag "no step completed yet" (the call at t_start is skipped), and the two flags that
# completedIntegratorStep writes (enterEventMode, terminateSimulation; zeroed before the call).
# Event inputs (discrete inputs, tunable parameters: set in event mode only) are watched at every
# grid point: E_NEV of them, at the int64 positions E_EVPOS (an address) of the packed inputs, as
# last set in the float64 array at E_SENTEV (NaN: never set); a change asks for event mode.
E_GET_Z, E_COMPLETED, E_NEEDS, E_FIRST, E_ENTER, E_TERM, E_NEV, E_EVPOS, E_SENTEV = range(9)
N_EVENT_INTS = 9


def n_ints(n_groups: int) -> int:
    """Length of ``ints`` for ``n_groups`` value groups."""
    return I_GROUPS + G_SIZE * n_groups
# Co-Simulation: a third int64 array ``cs`` (float slots read through a float64 view):
#   addresses of fmiXDoStep, fmi2GetBooleanStatus, fmi2GetRealStatus | rec (1: a doStep outcome
#   recorded by the kernel, not yet raised by the block) | status | event, terminate, early (FMI 3
#   out-arguments; FMI 2: terminate = fmi2Terminated) | last successful time (float) | done (1: the
#   FMU asked to terminate: never stepped again)
CS_DO_STEP, CS_GET_BSTATUS, CS_GET_RSTATUS, CS_REC, CS_STATUS, CS_EVENT, CS_TERMINATE, CS_EARLY, CS_LAST, CS_DONE = range(10)
N_CS = 10
FMI2_LAST_SUCCESSFUL_TIME, FMI2_TERMINATED = 2, 3  # fmi2StatusKind


def call_names(fmi: int) -> tuple[str, ...]:
    """Names of the calls of the fail code for FMI version ``fmi`` (C_SET_U / C_GET_Y: generic)."""
    if fmi == 2:
        return ("start", "fmi2SetTime", "fmi2SetContinuousStates", "fmi2SetX", "fmi2GetX", "fmi2GetDerivatives",
                "fmi2GetEventIndicators", "fmi2CompletedIntegratorStep")
    return ("start", "fmi3SetTime", "fmi3SetContinuousStates", "fmi3SetX", "fmi3GetX",
            "fmi3GetContinuousStateDerivatives", "fmi3GetEventIndicators", "fmi3CompletedIntegratorStep")


def float_layout(nx: int, n_in: int, n_out: int) -> tuple[int, int, int, int]:
    """Offsets of ustage, ybuf, dxbuf in ``floats``, and its length."""
    o_u = 1 + nx + n_in
    o_y = o_u + max(1, n_in)
    o_dx = o_y + max(1, n_out)
    return o_u, o_y, o_dx, o_dx + max(1, nx)


class FmuCsParams(NamedTuple):
    """Kernel parameters of a CS FMU block: the addresses of its three arrays (owned by the block)."""

    ints: int  # address of int64[n_ints(groups)] (handles, valid, fail, groups: as for Model Exchange)
    floats: int  # address of float64[float_layout(0, n_in, n_out)[3]]
    cs: int  # address of int64[N_CS]
    nx: int  # 0
    n_in: int
    n_out: int
    out_needs_u: bool
    o_u: int
    o_y: int
    n_gin: int  # input groups (their records first), then output groups (as FmuMeParams)
    n_gout: int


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
    n_gin: int  # continuous input groups (their records first), then output groups
    n_gout: int
    evi: int = 0  # address of int64[N_EVENT_INTS] (events)
    zf: int = 0  # address of float64[nz]: the event indicators as the FMU gave them
    nz: int = 0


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


def _store_value(buf: int, code: int, j: int, v: float) -> None:
    """Entry j of a C buffer of type ``code`` = v (already checked to fit)."""
    if code == T_F64:
        store_f64(buf + 8 * j, v)
    elif code == T_F32:
        store_f32(buf + 4 * j, v)
    elif code == T_I8 or code == T_U8 or code == T_B8:
        store_i8(buf + j, np.int64(v))
    elif code == T_I16 or code == T_U16:
        store_i16(buf + 2 * j, np.int64(v))
    elif code == T_I32 or code == T_U32 or code == T_B32:
        store_i32(buf + 4 * j, np.int64(v))
    else:
        store_i64(buf + 8 * j, np.int64(v))


def _load_value(buf: int, code: int, j: int) -> tuple[int, float]:
    """(0, entry j of a C buffer of type ``code`` as float64), or (1, 0.0) if not exact."""
    if code == T_F64:
        return 0, load_f64(buf + 8 * j)
    if code == T_F32:
        return 0, np.float64(load_f32(buf + 4 * j))
    if code == T_I8:
        return 0, np.float64(load_i8(buf + j))
    if code == T_U8:
        return 0, np.float64(load_u8(buf + j))
    if code == T_B8:
        return 0, 1.0 if load_u8(buf + j) != 0 else 0.0
    if code == T_I16:
        return 0, np.float64(load_i16(buf + 2 * j))
    if code == T_U16:
        return 0, np.float64(load_u16(buf + 2 * j))
    if code == T_I32:
        return 0, np.float64(load_i32(buf + 4 * j))
    if code == T_U32:
        return 0, np.float64(load_u32(buf + 4 * j))
    if code == T_B32:
        return 0, 1.0 if load_i32(buf + 4 * j) != 0 else 0.0
    if code == T_I64:
        iv = load_i64(buf + 8 * j)
        if iv > 9007199254740992 or iv < -9007199254740992:
            return 1, 0.0
        return 0, np.float64(iv)
    uv = load_u64(buf + 8 * j)
    if uv > np.uint64(9007199254740992):
        return 1, 0.0
    return 0, np.float64(uv)


def _call_group(P: Any, g: int) -> int:
    """fmi2Set/GetX(c, vr, nvr, buf) or fmi3Set/GetX(c, vr, nvr, buf, nValues) of group record g."""
    comp = geti(P, H_COMP)
    if geti(P, H_FMI) == 2:
        return ccall(geti(P, g + G_FN), (comp, geti(P, g + G_VR), geti(P, g + G_NVR), geti(P, g + G_BUF)))
    return ccall(geti(P, g + G_FN), (comp, geti(P, g + G_VR), geti(P, g + G_NVR), geti(P, g + G_BUF),
                                     geti(P, g + G_NVAL)))


def _set_inputs(P: Any, o: int) -> int:
    """Every continuous input group from the float64 inputs at floats[o:]: 0, -1 (a value that
    does not fit its type; nothing more is set) or 1 (a failed call, recorded in fail)."""
    for k in range(P.n_gin):
        g = I_GROUPS + G_SIZE * k
        n, code, buf = geti(P, g + G_NVAL), geti(P, g + G_TYPE), geti(P, g + G_BUF)
        idx, lim = geti(P, g + G_IDX), geti(P, g + G_LIM)
        for j in range(n):
            v = getf(P, o + load_i64(idx + 8 * j))
            if code >= T_I8:
                if not (v >= load_f64(lim + 8 * j) and v <= load_f64(lim + 8 * (n + j)) and v == np.floor(v)):
                    return -1
            _store_value(buf, code, j, v)
        st = _call_group(P, g)
        if st > 1:
            seti(P, I_FAIL + 2, k)
            return _fail(P, C_SET_U, st)
    return 0


def _get_outputs(P: Any) -> int:
    """Every output group into ybuf: 0, -1 (a value not exact in float64) or 1 (a failed call)."""
    oy = P.o_y
    for k in range(P.n_gout):
        g = I_GROUPS + G_SIZE * (P.n_gin + k)
        st = _call_group(P, g)
        if st > 1:
            seti(P, I_FAIL + 2, P.n_gin + k)
            return _fail(P, C_GET_Y, st)
        n, code, buf, idx = geti(P, g + G_NVAL), geti(P, g + G_TYPE), geti(P, g + G_BUF), geti(P, g + G_IDX)
        for j in range(n):
            bad, v = _load_value(buf, code, j)
            if bad != 0:
                return -1
            setf(P, oy + load_i64(idx + 8 * j), v)
    return 0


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
            st = _set_inputs(P, o)
            if st != 0:
                return 1
            seti(P, I_VALID + 2, 1)
    return 0


def _get_y(P: Any) -> int:
    """The outputs into ybuf: 0, or 1 (a failed call, recorded in fail, or a value not exact in float64)."""
    if _get_outputs(P) != 0:
        return 1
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


def fmu_me_indicators(t: float, x: Any, P: Any, z: Any) -> int:
    """The event indicators into ``z`` (the inputs already staged): fmiXGetEventIndicators."""
    st = _sync(t, x, P, True)
    if st != 0:
        return st
    nz = P.nz
    if nz > 0:
        s = ccall(load_i64(P.evi + 8 * E_GET_Z), (geti(P, H_COMP), P.zf, np.int64(nz)))
        if s > 1:
            return _fail(P, C_GET_Z, s)
        for i in range(nz):
            z[i] = load_f64(P.zf + 8 * i)
    return 0


def fmu_me_step_completed(t: float, x: Any, P: Any) -> int:
    """At a grid point: -1 (quadform.kernel.EVENT_REQUESTED) if an event input changed; then
    fmiXCompletedIntegratorStep (not at t_start), -1 if the FMU asks for event mode or to
    terminate (the flags stay in ``evi``)."""
    nev = load_i64(P.evi + 8 * E_NEV)
    if nev > 0:
        pos, sent = load_i64(P.evi + 8 * E_EVPOS), load_i64(P.evi + 8 * E_SENTEV)
        for i in range(nev):
            j = load_i64(pos + 8 * i)
            if getf(P, P.o_u + j) != load_f64(sent + 8 * j):
                return -1  # an event input changed: event mode sets it (FmuMeEvents.handle_event)
    if load_i64(P.evi + 8 * E_NEEDS) == 0:
        return 0
    if load_i64(P.evi + 8 * E_FIRST) != 0:
        store_i64(P.evi + 8 * E_FIRST, 0)
        return 0
    st = _sync(t, x, P, True)
    if st != 0:
        return st
    store_i64(P.evi + 8 * E_ENTER, 0)
    store_i64(P.evi + 8 * E_TERM, 0)
    s = ccall(load_i64(P.evi + 8 * E_COMPLETED), (geti(P, H_COMP), np.int32(1), P.evi + 8 * E_ENTER, P.evi + 8 * E_TERM))
    if s > 1:
        return _fail(P, C_COMPLETED, s)
    if load_i64(P.evi + 8 * E_ENTER) != 0 or load_i64(P.evi + 8 * E_TERM) != 0:
        return -1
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


_CORE = (geti, seti, getf, setf, _fail, _store_value, _load_value, _call_group, _set_inputs, _get_outputs, _sync,
         _send_u, _get_y, fmu_me_output, fmu_me_derivatives, fmu_me_indicators, fmu_me_step_completed,
         cs_get, cs_set, _cs_record, fmu_cs_output, fmu_cs_do_step)
_registered = False
_lock = threading.Lock()
_layouts: dict[tuple, tuple[Callable, Callable]] = {}
_unregistered: list[Callable] = []  # layout functions made since the last _register


def _register() -> None:
    """The fixed functions above and every layout's wrappers registered with numba. The compiled
    path calls it just before numba compiles (``quadform.kernel.BEFORE_COMPILE``), so that a warm
    run from a run image (``quadform.runimage``) imports no numba."""
    global _registered
    with _lock:
        if _registered and not _unregistered:
            return
        from numba.extending import register_jitable

        if not _registered:
            from .. import ccall as C

            globals().update({n: getattr(C, n) for n in (
                "ccall", "load_f64", "store_f64", "load_i64", "store_i64", "load_f32", "store_f32", "load_i8",
                "load_u8", "load_i16", "load_u16", "load_i32", "load_u32", "load_u64", "store_i8", "store_i16",
                "store_i32")})
            for fn in _CORE:
                register_jitable(fn)
            _registered = True
        for fn in _unregistered:
            register_jitable(fn)
        _unregistered.clear()


BEFORE_COMPILE.append(_register)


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
    taken = {"t", "x", "h", "P", "dx", "z", *u, *y}
    fo, fd = ("fmu_cs_output", "fmu_cs_do_step") if cs else ("fmu_me_output", "fmu_me_derivatives")
    g = {n: _fresh(n, taken) for n in (fo, fd, "fmu_me_indicators", "fmu_me_step_completed", "getf", "setf", "o", "oy",
                                       "i", "st")}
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
        helpers = {k: g[k] for k in (fo, fd, "getf", "setf")}
    else:
        L += ["    return 0", "", "",
              f"def {name_der}(t, x, {', '.join((*u, 'P', 'dx'))}):",
              *pack(),
              f"    return {g[fd]}(t, x, P, dx)", "", "",
              f"def fmu_me_indicators_{tag}(t, x, {', '.join((*u, 'P', 'z'))}):",
              *pack(),
              f"    return {g['fmu_me_indicators']}(t, x, P, z)", "", "",
              f"def fmu_me_step_completed_{tag}(t, x, {', '.join((*u, 'P'))}):",
              *pack(),
              f"    return {g['fmu_me_step_completed']}(t, x, P)", ""]
        helpers = {k: g[k] for k in (fo, fd, "fmu_me_indicators", "fmu_me_step_completed", "getf", "setf")}
    return "\n".join(L), name_out, name_der, helpers


def layout_kernel(ins: tuple[int, ...], outs: tuple[int, ...], in_names: Sequence[str] = (),
                  out_names: Sequence[str] = (), cs: bool = False) -> tuple[Callable, ...]:
    """The kernel functions for a port layout (generated once per process): (output,
    derivatives, indicators, step_completed) of a Model Exchange FMU; ``cs``: (output, do_step)
    of a Co-Simulation FMU."""
    key = (ins, outs, tuple(in_names), tuple(out_names), cs)
    with _lock:
        fns = _layouts.get(key)
        if fns is not None:
            return fns
        src, name_out, name_der, helpers = _layout(ins, outs, in_names, out_names, cs)
        fns_by_name = {"fmu_me_output": fmu_me_output, "fmu_me_derivatives": fmu_me_derivatives,
                       "fmu_me_indicators": fmu_me_indicators, "fmu_me_step_completed": fmu_me_step_completed,
                       "getf": getf, "setf": setf, "fmu_cs_output": fmu_cs_output, "fmu_cs_do_step": fmu_cs_do_step}
        fns_by_name = {k: v for k, v in fns_by_name.items() if k in helpers}
        ns: dict[str, Any] = {helpers[k]: fn for k, fn in fns_by_name.items()}
        ns["__name__"] = __name__
        exec(compile(src, f"<quadform.fmu.kernel {name_out}>", "exec"), ns)
        tag = name_out.rsplit("_", 1)[1]
        fns = (ns[name_out], ns[name_der]) if cs else (ns[name_out], ns[name_der], ns[f"fmu_me_indicators_{tag}"],
                                                       ns[f"fmu_me_step_completed_{tag}"])
        for fn in fns:
            fn.__quadform_source__ = src  # part of the compiled path's cache key
            fn.__quadform_sources__ = (__file__,)
        _unregistered.extend(fns)  # registered with numba by _register, before numba compiles
        _layouts[key] = fns
        return fns
