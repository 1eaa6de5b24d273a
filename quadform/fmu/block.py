"""FmuBlock: any FMU (FMI 2 or 3, Model Exchange or Co-Simulation) as a quadform block, via fmpy.

Parameters
----------
``path``        the ``.fmu`` file; a relative path is resolved against ``base_dir`` (which the
                scenario loader sets to the scenario file's folder), else the working directory.
``kind``        ``"me"`` or ``"cs"``; default: Model Exchange if the FMU offers it, else CS.
``port_map``    how block ports map to FMU variables::

                    port_map:
                      inputs:                         # block input port -> FMU input(s)
                        u: F                          #   one name  -> scalar port
                        tau: [tau_1, tau_2, tau_3]    #   a list    -> vector port
                        A: A                          #   an FMI 3 array -> vector/matrix port
                      outputs:                        # block output port -> FMU output(s)
                        p: [x, y, z]                  #   (outputs or locals)

                A section that is left out gives one port per FMU variable of that causality
                (names made identifiers: ``body.r_0[1]`` -> ``body_r_0_1``). A vector port needs all
                its variables in one unit and of one value kind. FMU inputs that no port drives keep
                their start value (which ``parameters`` may set). A *tunable* parameter may be an
                input port too.
``parameters``  ``{FMU variable: value}`` set before initialisation: everything the standard lets a
                host set then -- parameters (FMI 3 structural parameters in configuration mode),
                unmapped inputs, and variables with ``initial`` exact or approx, e.g. a state's
                start value. Not: constants, calculatedParameters, the independent variable,
                variables with initial calculated. Values are checked against the variable's type
                (an Enumeration takes an item name or value among its items; a Boolean true/false)
                and shape (an FMI 3 array takes nested lists of its dimensions, row-major); one
                setter call per FMI type.
``step``        CS only: communication step [s] (default: the engine step).
``debug_logging`` turn on the FMU's own debug logging.

Types (``quadform.fmu.values``): every FMI value type but String (and FMI 3 Binary/Clock) can be
a port, converted at the boundary into the float64 signal buffer; the port's value kind
(``quadform.ports``) says what the numbers mean: Real/Float64/Float32 ``real``, Integer and
Int8...UInt64 ``integer``, Boolean ``boolean`` (0/1), Enumeration ``enumeration`` (the port's
``enum`` is the type's name). The diagram checks kinds when wiring (a ``convert`` block converts
explicitly). Exactness: an integer input must be a whole number within its type's range, and
within +-2^53 for Int64/UInt64 (float64 holds every integer up to 2^53); an Int64/UInt64 output
beyond 2^53 is an error, not a rounded value; float64 -> Float32 rounds to nearest. FMI 3 arrays
are vector (1-D) or matrix (2-D) ports of their ``<Dimension>`` (a start, or a structural
parameter's value). Strings: String parameters are set through ``parameters``; String outputs
are read after initialisation and at the end of the run into the run's metadata:
``result.meta['blocks_info'][block]['fmu_strings'][name] == {'initial': ..., 'final': ...}``.

Event inputs: input ports of discrete inputs (variability discrete) and tunable parameters are
listed in ``event_inputs``. Co-Simulation sets them with the others before each doStep. Model
Exchange sets them in event mode only: they are left out of the continuous sets of ``output``
and ``derivatives`` (Python and compiled path); the engine's event handling calls
``set_event_inputs(u)`` (True if any changed) inside event mode, and ``event_inputs_changed(u)``
tells whether a change is pending.

Units of the ports are the FMU's declared units, converted to quadform's notation
(``m/s2`` -> ``m/s^2``, ``N.m`` -> ``N*m``; no unit -> ``1``). Which inputs an output depends on
directly comes from the FMU's ModelStructure (states never depend on inputs).

Model Exchange: the FMU's continuous states are the block's engine state (initial values read
from the FMU after initialisation) and ``derivatives`` returns the FMU's derivatives, so the
engine's RK4 integrates them with the rest of the diagram; its events (indicators, time and step
events, event mode, discrete inputs) are ``quadform.fmu.me_events``. Co-Simulation
(``FmuCoSimBlock`` in ``quadform.fmu.cosim``, a ``CoSimBlock``): ``do_step`` calls the FMU's
doStep over each communication step with the inputs held. Value references are resolved once; each evaluation makes one set and one get call per
FMI value type of the ports.

Compiled path: a Model Exchange block has a kernel (``quadform.fmu.kernel``) that makes the same
FMI calls from the generated numba loop, by the C functions' addresses (no Python, no fmpy in
the loop); both paths share the buffers of what was last sent (t, x, u), so they skip the same
calls and give the same bits. A Co-Simulation block's kernel calls fmiXDoStep by address at the
block's hits (where the Python path calls ``do_step``) and reads its outputs there.

Co-Simulation and termination: a doStep that asks to end the run -- FMI 2: fmi2Discard with
fmi2GetBooleanStatus(fmi2Terminated) = true, stopped at fmi2GetRealStatus(fmi2LastSuccessfulTime);
FMI 3: terminateSimulation = true, stopped at lastSuccessfulTime (kept within [t, t + h]) --
raises ``quadform.errors.Terminated`` at that time (the run ends cleanly there, outcome
``terminated``; the FMU is not stepped again). The host instantiates FMI 3 FMUs with
earlyReturnAllowed = false and eventModeUsed = false (fmpy's defaults), so an early return
without terminateSimulation breaks that contract and is an error (as in ``fmpy.simulate_fmu``);
fmi2Discard without fmi2Terminated is an error too (the engine does not roll back or repeat
steps). Like ``fmpy.simulate_fmu`` the host then stops at the FMU's last successful time, but
on the engine's grid: the log ends at the last grid point <= that time.

The FMU's log messages go to the ``logging`` logger ``quadform.fmu``. An FMU call that returns
Error/Fatal (or Discard/Pending where that is not allowed) raises ``SimulationError`` naming the
FMU file, the call and the time; unusable input raises a one-line ``QuadformError``.
"""
from __future__ import annotations

import ctypes
import logging
import shutil
import tempfile
import weakref
from dataclasses import dataclass
from functools import partial
from itertools import count
from typing import Any

import numpy as np

from ..block import ALL_INPUTS, Block
from ..errors import ParamError, QuadformError, SimulationError, show
from ..kernel import Kernel
from ..params import Param
from . import kernel as K
from . import values as V
from .loader import FmuFile, open_fmu, port_name, port_unit, variable_unit
from .me_events import FmuMeEvents

log = logging.getLogger("quadform.fmu")
_STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
_LEVEL = (logging.INFO, logging.WARNING, logging.WARNING, logging.ERROR, logging.CRITICAL, logging.INFO)
_KIND_NAMES = {"me": "Model Exchange", "cs": "Co-Simulation"}


# -- logging from FMUs -----------------------------------------------------------------------
_sinks: weakref.WeakValueDictionary[int, FmuBlock] = weakref.WeakValueDictionary()
_keys = count(1)
_fmi2_proxied: Any = None  # callbacks struct whose logger is fmpy's native vararg proxy


def _fmi2_log(env: int | None, instance: bytes | None, status: int, category: bytes | None, message: bytes | None) -> None:
    """FMI 2 logger (called through fmpy's native proxy, which formats the printf arguments)."""
    try:
        block = _sinks.get(env or 0)
        text = (message or b"").decode("utf-8", "replace")
        cat = (category or b"").decode("utf-8", "replace")
        if block is not None:
            block._on_log(status, cat, text)
        else:
            log.log(_LEVEL[status] if 0 <= status < 6 else logging.ERROR, "%s: %s",
                    (instance or b"?").decode("utf-8", "replace"), text)
    except Exception:  # never let an exception cross the C boundary
        pass


def _fmi2_callbacks(key: int) -> Any:
    """A per-block fmi2CallbackFunctions whose componentEnvironment identifies the block."""
    global _fmi2_proxied
    from fmpy import fmi2

    if _fmi2_proxied is None:
        from fmpy.logging import addLoggerProxy

        proto = fmi2.fmi2CallbackFunctions()
        proto.logger = fmi2.fmi2CallbackLoggerTYPE(_fmi2_log)
        keep = proto.logger
        addLoggerProxy(ctypes.byref(proto))  # fmpy's proxy keeps ONE Python logger: ours demultiplexes
        _fmi2_proxied = (proto, keep)
    cb = fmi2.fmi2CallbackFunctions.from_buffer_copy(_fmi2_proxied[0])
    cb.allocateMemory = fmi2.defaultCallbacks.allocateMemory
    cb.freeMemory = fmi2.defaultCallbacks.freeMemory
    cb.componentEnvironment = key
    return cb


@dataclass
class _PortSpec:
    name: str
    variables: list[Any]
    shape: tuple[int, ...]  # () scalar, (n,) vector, (r, c) matrix (an FMI 3 array, row-major)
    unit: str
    description: str
    kind: str = "real"  # value kind (quadform.ports)
    enum: str = ""
    event: bool = False  # a tunable parameter or discrete input: Model Exchange sets it in event mode only

    @property
    def size(self) -> int:
        return V.size(self.shape)

    @property
    def vector(self) -> bool:
        return self.shape != ()


@dataclass
class _Group:
    """One FMI value type of a set of ports: one setter/getter call per evaluation."""

    name: str  # the FMI function, e.g. fmi3SetInt32
    code: int  # C value type (quadform.fmu.kernel.T_*)
    vrs: Any  # ctypes c_uint array
    nvr: int
    idx: np.ndarray  # int64: positions of the values in the packed float64 inputs/outputs
    lim: np.ndarray  # float64 [lo..., hi...] (inputs)
    buf: np.ndarray  # the C buffer
    labels: list[str]  # per value: "port[i] (FMU variable)", for messages

    @property
    def nval(self) -> int:
        return int(self.idx.size)


class FmuBlock(FmuMeEvents, Block):
    """An FMU as a block (see the module docstring). ``kind: cs`` gives an ``FmuCoSimBlock``."""

    type_name = "fmu"
    summary = "hosts an FMU (FMI 2/3, Model Exchange or Co-Simulation) through fmpy"
    params = (
        Param("path", "str", None, "the .fmu file (relative: to the scenario file's folder)", required=True),
        Param("kind", "str", None, "'me' (engine integrates the FMU's states) or 'cs' (FMU steps itself); default: me if offered",
              choices=("me", "cs")),
        Param("port_map", "any", None, "{inputs: {port: var | [vars]}, outputs: {port: var | [vars]}}; default: one port per variable"),
        Param("parameters", "any", None, "{FMU variable: start value} set before initialisation"),
        Param("step", "float", None, "Co-Simulation communication step (default: the engine step)", unit="s", positive=True),
        Param("base_dir", "str", None, "folder that a relative path is resolved against (set by the scenario loader)"),
        Param("debug_logging", "bool", False, "turn on the FMU's debug logging (messages go to logger quadform.fmu)"),
    )

    kind = "me"

    def __new__(cls, name: str, **params: Any) -> FmuBlock:
        if cls is FmuBlock:
            kind = params.get("kind")
            if kind is None and isinstance(params.get("path"), str):
                try:
                    f = open_fmu(params["path"], params.get("base_dir") if isinstance(params.get("base_dir"), str) else None)
                    kind = "me" if "me" in f.kinds else "cs"
                except QuadformError:
                    pass  # setup reports it
            if kind == "cs":
                cls = FmuCoSimBlock
        return super().__new__(cls)

    # -- setup --------------------------------------------------------------------------------
    def setup(self, p: Any) -> None:
        self._fmu: Any = None
        self._key = next(_keys)
        _sinks[self._key] = self
        self._last_error: str | None = None
        f = open_fmu(p.path, p.base_dir)
        self.fmu_file: FmuFile = f
        kind = p.kind or (self.kind if type(self) is not FmuBlock else "me" if "me" in f.kinds else "cs")
        if kind not in f.kinds:
            raise QuadformError(f"{f.path}: block {self.name!r}: the FMU does not offer {_KIND_NAMES[kind]} (kind {kind!r}); "
                                f"it offers: {', '.join(f.kinds)}")
        if kind != self.kind:  # e.g. FmuCoSimBlock(kind='me')
            raise QuadformError(f"block {self.name!r}: kind {kind!r} needs class {'FmuCoSimBlock' if kind == 'cs' else 'FmuBlock'}")
        if kind == "me" and p.step is not None:
            raise ParamError(f"block {self.name!r} (fmu): parameter 'step' applies to kind 'cs' only")
        f.check_binary(kind)
        self._where = f"{f.path.name} (block {self.name!r})"
        self._in_specs, self._out_specs = self._port_specs(p.port_map)
        self._param_values = self._parameter_values(p.parameters)
        state_vars = {d.variable.derivative.name for d in f.md.derivatives if d.variable.derivative is not None}
        out_deps = {u.variable.name: u.dependencies for u in f.md.outputs}
        for s in self._in_specs:
            self.add_input(s.name, s.shape, s.unit, s.description, kind=s.kind, enum=s.enum)
        for s in self._out_specs:
            self.add_output(s.name, s.shape, s.unit, s.description, depends=self._depends(s, state_vars, out_deps),
                            kind=s.kind, enum=s.enum)
        #: input ports that Model Exchange may set in event mode only (tunable parameters, discrete
        #: inputs): ``set_event_inputs`` sets them; Co-Simulation sets them before each doStep
        self.event_inputs: tuple[str, ...] = tuple(s.name for s in self._in_specs if s.event)
        self._out_needs_u = any(self.feedthrough[s.name] is ALL_INPUTS or self.feedthrough[s.name] for s in self._out_specs)
        self._unzipdir = tempfile.mkdtemp(prefix="quadform-fmu-")
        #: the block's fmpy object whose library stays loaded between instances (``_loaded``)
        self._kept: list[Any] = []
        weakref.finalize(self, _release, self._kept, self._unzipdir)
        import fmpy

        fmpy.extract(str(f.path), self._unzipdir)
        self._buffers()
        self._setup_kind(p)

    def _shape(self, v: Any, where: str) -> tuple[int, ...]:
        """The array shape of variable ``v`` (structural parameters as ``parameters`` sets them)."""
        f = self.fmu_file
        raw = self.p.parameters if isinstance(self.p.parameters, dict) else {}
        try:
            return V.shape_of(v, {str(k): val for k, val in raw.items()}, {w.valueReference: w for w in f.md.modelVariables})
        except (ValueError, TypeError) as e:
            raise QuadformError(f"{where}: {f.name}: {e}") from None

    def _port_specs(self, port_map: Any) -> tuple[list[_PortSpec], list[_PortSpec]]:
        f, where = self.fmu_file, f"block {self.name!r} (fmu): port_map"
        if port_map is None:
            port_map = {}
        if not isinstance(port_map, dict) or set(port_map) - {"inputs", "outputs"}:
            raise ParamError(f"{where} must be a mapping with keys 'inputs' and/or 'outputs', got {show(port_map)}")
        specs: dict[str, list[_PortSpec]] = {}
        for section, causalities in (("inputs", ("input",)), ("outputs", ("output", "local"))):
            entries = port_map.get(section)
            if entries is None:
                taken: set[str] = set()
                entries = {port_name(v.name, taken): v.name for v in f.md.modelVariables
                           if v.causality == causalities[0] and V.port_kind(v) is not None}
            if not isinstance(entries, dict):
                raise ParamError(f"{where}.{section} must map port names to a variable name or a list of names, got {show(entries)}")
            out: list[_PortSpec] = []
            for port, names in entries.items():
                at = f"{where}.{section}.{port}"
                vector = isinstance(names, (list, tuple))
                if not (isinstance(names, str) or (vector and names and all(isinstance(n, str) for n in names))):
                    raise ParamError(f"{at}: expected a variable name or a non-empty list of names, got {show(names)}")
                vs, shapes = [], []
                for n in (names if vector else [names]):
                    v = f.variable(n, at, causalities)
                    tunable = section == "inputs" and v.causality == "parameter" and v.variability == "tunable"
                    if v.causality not in causalities and not tunable:
                        extra = ("; only inputs and tunable parameters can be input ports: set it under 'parameters'"
                                 if v.causality in ("parameter", "structuralParameter") and section == "inputs" else
                                 "; set it under 'parameters'" if v.causality in ("parameter", "input") else "")
                        raise QuadformError(f"{at}: {f.name} variable {n!r} has causality {v.causality!r}"
                                            f"{f' ({v.variability})' if v.causality == 'parameter' else ''}, "
                                            f"not {' or '.join(causalities)}{extra}")
                    if V.port_kind(v) is None:
                        hint = (" (set a String parameter under 'parameters'; String outputs are read into the run's "
                                "metadata, result.meta['blocks_info'][block]['fmu_strings'])" if v.type == "String" else "")
                        raise QuadformError(f"{at}: {f.name} variable {n!r} is a {v.type}, which cannot be a port; ports carry "
                                            f"Real/Float, Integer/Int/UInt, Boolean and Enumeration values{hint}")
                    shape = self._shape(v, at)
                    if len(shape) > 2:
                        raise QuadformError(f"{at}: {f.name} variable {n!r} is an array of shape {list(shape)}; ports are "
                                            f"scalars, vectors or matrices (at most 2 dimensions)")
                    if shape and vector:
                        raise QuadformError(f"{at}: {f.name} variable {n!r} is an array of shape {list(shape)}; map it "
                                            f"alone ({port}: {n}), not in a list")
                    vs.append(v)
                    shapes.append(shape)
                units = {port_unit(variable_unit(v)) for v in vs}
                if len(units) > 1:
                    listing = ", ".join(f"{v.name} [{variable_unit(v) or '1'}]" for v in vs)
                    raise QuadformError(f"{at}: vector port mixes units in {f.name}: {listing}")
                kinds = {(V.port_kind(v), V.enum_name(v)) for v in vs}
                if len(kinds) > 1:
                    listing = ", ".join(f"{v.name} ({v.type})" for v in vs)
                    raise QuadformError(f"{at}: vector port mixes value kinds in {f.name}: {listing}; a port carries one kind")
                events = {self._is_event(v) for v in vs}
                if len(events) > 1:
                    listing = ", ".join(f"{v.name} ({v.causality}, {v.variability})" for v in vs)
                    raise QuadformError(f"{at}: vector port mixes continuous inputs with discrete inputs/tunable parameters "
                                        f"(set in event mode only) in {f.name}: {listing}")
                desc = vs[0].description or "" if len(vs) == 1 else "; ".join(v.name for v in vs)
                kind, enum = kinds.pop()
                shape = shapes[0] if not vector else (len(vs),)
                out.append(_PortSpec(str(port), vs, shape, units.pop(), desc, kind, enum, section == "inputs" and events.pop()))
            specs[section] = out
        used: dict[str, str] = {}
        for s in specs["inputs"]:
            for v in s.variables:
                if v.name in used:
                    raise QuadformError(f"{where}.inputs: {f.name} variable {v.name!r} is driven by ports {used[v.name]!r} and {s.name!r}")
                used[v.name] = s.name
        return specs["inputs"], specs["outputs"]

    @staticmethod
    def _is_event(v: Any) -> bool:
        """A tunable parameter or a discrete input: in Model Exchange settable in event mode only."""
        return v.causality == "parameter" or v.variability == "discrete"

    def _parameter_values(self, parameters: Any) -> list[tuple[Any, list[Any]]]:
        f, where = self.fmu_file, f"block {self.name!r} (fmu): parameters"
        if parameters is None:
            return []
        if not isinstance(parameters, dict):
            raise ParamError(f"{where} must map FMU variable names to values, got {show(parameters)}")
        driven = {v.name: s.name for s in self._in_specs for v in s.variables}
        out = []
        for name, value in parameters.items():
            v = f.variable(str(name), where)
            why = V.settable_reason(v)
            if why is not None:
                raise QuadformError(f"{where}.{name}: {f.name} variable {name!r} ({v.causality}, {v.variability}) cannot be "
                                    f"set before initialisation: {why}")
            if v.name in driven:
                raise QuadformError(f"{where}.{name}: {f.name} input {name!r} is driven by port {driven[v.name]!r}")
            if v.type not in V.SETTERS[f.fmi]:
                raise QuadformError(f"{where}.{name}: {f.name} variable {name!r} is a {v.type}, which quadform cannot set")
            out.append((v, _coerce(v, value, self._shape(v, f"{where}.{name}"), f"{where}.{name}")))
        return out

    def _depends(self, s: _PortSpec, state_vars: set[str], out_deps: dict[str, Any]) -> tuple[str, ...] | None:
        """Inputs that port ``s`` reads directly, from the FMU's ModelStructure."""
        direct: set[str] = set()
        for v in s.variables:
            if v.name in state_vars:
                continue  # a state: set by the engine (ME) or held from the last step (CS)
            deps = out_deps.get(v.name)
            if deps is None:
                return ALL_INPUTS
            direct |= {d.name for d in deps if d.causality == "input"}
        return tuple(q.name for q in self._in_specs if any(v.name in direct for v in q.variables))

    def _buffers(self) -> None:
        """Value groups, value buffers and the kernel's arrays, resolved once.

        ``_sent`` holds t, x, u as the FMU has them (``_valid``: which of them are valid); the
        compiled kernel (``quadform.fmu.kernel``) works in the same arrays. Each FMI value type of
        the ports is a ``_Group`` (one set/get call per group): ``_gin`` the inputs set with the
        continuous inputs (Model Exchange: not the event inputs, which are in ``_gev``; CS: all),
        ``_gout`` the outputs.
        """
        fmi = self.fmu_file.fmi

        def groups(specs: list[_PortSpec], op: str, select: Any) -> list[_Group]:
            rows: dict[str, list[tuple[Any, int, float, float, str]]] = {}  # function -> values
            codes: dict[str, int] = {}
            pos = 0
            for s in specs:
                base = pos
                for v in s.variables:
                    n = s.size if len(s.variables) == 1 else 1  # an array variable: all its values
                    if select(s):
                        gname, code = V.group_of(fmi, v)
                        lo, hi = V.limits(fmi, v)
                        fn = f"fmi{fmi}{op}{gname}"
                        codes[fn] = code
                        for j in range(n):
                            label = s.name if s.shape == () else f"{s.name}[{pos - base + j}]"
                            rows.setdefault(fn, []).append((v, pos + j, lo, hi, f"{label} ({v.name})"))
                    pos += n
            out = []
            for fn, rs in rows.items():
                seen: list[Any] = []  # one value reference per variable (an array's values follow it)
                for v, *_ in rs:
                    if not seen or seen[-1] is not v:
                        seen.append(v)
                vrs = [v.valueReference for v in seen]
                out.append(_Group(fn, codes[fn], (ctypes.c_uint * len(vrs))(*vrs), len(vrs),
                                  np.array([r[1] for r in rs], dtype=np.int64),
                                  np.array([r[2] for r in rs] + [r[3] for r in rs], dtype=np.float64),
                                  np.zeros(len(rs), dtype=K.T_DTYPES[codes[fn]]), [r[4] for r in rs]))
            return out

        me = self.kind == "me"
        self._n_in = sum(s.size for s in self._in_specs)
        self._n_out = sum(s.size for s in self._out_specs)
        self._gin = groups(self._in_specs, "Set", lambda s: not (me and s.event))
        self._gev = groups(self._in_specs, "Set", lambda s: me and s.event)
        self._gout = groups(self._out_specs, "Get", lambda s: True)
        self._sent_ev = np.full(self._n_in, np.nan)  # the event inputs as last set (ME)
        self._valid_ev = False
        nx = self._nx = sum(V.size(self._shape(d.variable, self._where)) for d in self.fmu_file.md.derivatives) if me else 0
        kgroups = self._gin + self._gout  # the kernel's group records (ME)
        self._ints = np.zeros(K.n_ints(len(kgroups)), dtype=np.int64)  # the kernel's two arrays (quadform.fmu.kernel)
        self._handles = self._ints[:K.N_HANDLES]
        self._valid, self._fail = self._ints[K.I_VALID:K.I_VALID + 3], self._ints[K.I_FAIL:K.I_FAIL + 3]
        for k, g in enumerate(kgroups):
            r = K.I_GROUPS + K.G_SIZE * k
            self._ints[r + K.G_VR] = ctypes.addressof(g.vrs)
            self._ints[r + K.G_NVR] = g.nvr
            self._ints[r + K.G_NVAL] = g.nval
            self._ints[r + K.G_BUF] = g.buf.ctypes.data
            self._ints[r + K.G_TYPE] = g.code
            self._ints[r + K.G_IDX] = g.idx.ctypes.data
            self._ints[r + K.G_LIM] = g.lim.ctypes.data
        self._float_offsets = o_u, o_y, o_dx, n = K.float_layout(nx, self._n_in, self._n_out)
        self._floats = np.zeros(n)
        self._sent, self._ustage, self._ybuf, self._dxbuf = (self._floats[:o_u], self._floats[o_u:o_y],
                                                             self._floats[o_y:o_dx], self._floats[o_dx:])
        self._sent_x, self._sent_u = self._sent[1:1 + nx], self._sent[1 + nx:]
        self._xptr = ctypes.cast(self._sent.ctypes.data + 8, ctypes.POINTER(ctypes.c_double))
        self._dxptr = ctypes.cast(self._dxbuf.ctypes.data, ctypes.POINTER(ctypes.c_double))
        # views into the buffers, one per port (0-d for a scalar port): filled / returned in place
        self._u_views = _views(self._ustage, self._in_specs)
        self._y_views = tuple(v.reshape(-1) if v.ndim == 2 else v for v in _views(self._ybuf, self._out_specs))
        self._strings = [v for v in self.fmu_file.md.modelVariables if v.type == "String" and v.causality == "output"]
        self.fmu_strings: dict[str, dict[str, str]] = {}

    def _setup_kind(self, p: Any) -> None:
        """ME: the FMU's continuous states become the block's state, initial values from the FMU."""
        md = self.fmu_file.md
        names = [d.variable.derivative.name if d.variable.derivative is not None else d.variable.name for d in md.derivatives]
        sizes = [V.size(self._shape(d.variable, self._where)) for d in md.derivatives]  # an FMI 3 array state: n states
        self._state_names = [n if k == 1 and not d.variable.dimensions else f"{n}[{i}]"
                             for n, k, d in zip(names, sizes, md.derivatives) for i in range(k)]
        self._setup_events()
        fmu = self._instantiate(0.0)
        try:
            x0 = self._read_states(fmu, 0.0)
        finally:
            self._free(fmu)
        self.declare_state(x0, self._state_names)

    # -- FMU lifecycle -------------------------------------------------------------------------
    def _instantiate(self, t0: float) -> Any:
        """A fresh, initialised instance (ME: in continuous-time mode; CS: in step mode)."""
        from fmpy.fmi1 import FMICallException
        from fmpy.fmi2 import FMU2Model, FMU2Slave
        from fmpy.fmi3 import FMU3Model, FMU3Slave

        f, kind = self.fmu_file, self.kind
        cls = {(2, "me"): FMU2Model, (2, "cs"): FMU2Slave, (3, "me"): FMU3Model, (3, "cs"): FMU3Slave}[(f.fmi, kind)]
        fmu = self._loaded(cls)
        debug = bool(self.p.debug_logging)
        call = "instantiate"
        try:
            if f.fmi == 2:
                self._callbacks = _fmi2_callbacks(self._key)
                fmu.instantiate(callbacks=self._callbacks, loggingOn=debug)
                call = "fmi2SetupExperiment"
                fmu.setupExperiment(startTime=t0)
            else:
                fmu.instantiate(loggingOn=debug, logMessage=self._fmi3_log)
            self._apply_parameters(fmu)
            call = f"fmi{f.fmi}EnterInitializationMode"
            fmu.enterInitializationMode() if f.fmi == 2 else fmu.enterInitializationMode(startTime=t0)
            call = f"fmi{f.fmi}ExitInitializationMode"
            fmu.exitInitializationMode()
            if kind == "me":  # the event iteration at the initial time (records nextEventTime)
                call = "fmi2NewDiscreteStates" if f.fmi == 2 else "fmi3UpdateDiscreteStates"
                self._event_iteration(fmu, t0)
                call = f"fmi{f.fmi}EnterContinuousTimeMode"
                fmu.enterContinuousTimeMode()
        except FMICallException as e:
            self._free(fmu)
            raise self._failure(e.function, e.status, t0) from None
        except SimulationError:
            self._free(fmu)
            raise
        except Exception as e:  # fmpy raises plain Exception when instantiate returns NULL
            self._free(fmu, instantiated=getattr(fmu, "component", None) is not None)
            msg = f": {self._last_error}" if self._last_error else ""
            raise SimulationError(f"FMU {self._where}: {call} failed ({' '.join(str(e).split())}){msg}", t0) from None
        return fmu

    def _loaded(self, cls: Any) -> Any:
        """An fmpy object of ``cls`` with no instance: the block's kept one, its library loaded at
        the block's first instance and unloaded when the block is collected (issue 14: setup,
        then every run -- a sweep's cases -- instantiate again without loading the library and
        its functions again, ~4 ms a time); a new one while the kept one holds an instance."""
        kept = self._kept[0] if self._kept else None
        if kept is not None and kept.component is None:
            return kept
        f = self.fmu_file
        try:
            fmu = cls(guid=f.md.guid, unzipDirectory=self._unzipdir, modelIdentifier=f.interface(self.kind).modelIdentifier,
                      instanceName=self.name)
        except Exception as e:
            raise QuadformError(f"{f.path}: cannot load the FMU's binary: {' '.join(str(e).split())}") from None
        if kept is None:
            self._kept.append(fmu)
        return fmu

    def _free(self, fmu: Any, instantiated: bool = True) -> None:
        """Terminate and free ``fmu``'s instance; its library stays loaded if it is the kept object."""
        if self._kept and fmu is self._kept[0]:
            _free_instance(fmu, instantiated)
        else:
            _free(fmu, instantiated)

    def _apply_parameters(self, fmu: Any) -> None:
        """The ``parameters`` values, one setter call per FMI type (FMI 3 structural parameters
        first, in configuration mode)."""
        fmi = self.fmu_file.fmi
        structural = [(v, vals) for v, vals in self._param_values if v.causality == "structuralParameter"]
        rest = [(v, vals) for v, vals in self._param_values if v.causality != "structuralParameter"]
        if fmi == 3 and structural:
            fmu.enterConfigurationMode()
            self._set_grouped(fmu, structural)
            fmu.exitConfigurationMode()
        else:
            rest = structural + rest
        self._set_grouped(fmu, rest)

    def _set_grouped(self, fmu: Any, items: list[tuple[Any, list[Any]]]) -> None:
        by: dict[str, tuple[list[int], list[Any]]] = {}
        for v, vals in items:
            vrs, values = by.setdefault(V.SETTERS[self.fmu_file.fmi][v.type], ([], []))
            vrs.append(v.valueReference)
            values.extend(vals)
        for setter, (vrs, values) in by.items():
            getattr(fmu, setter)(vrs, values)

    def _read_strings(self, fmu: Any, when: str) -> None:
        """The FMU's String outputs into ``fmu_strings[name][when]`` (``run_info``)."""
        for v in self._strings:
            try:
                value = fmu.getString([v.valueReference])[0]
                value = value.decode("utf-8", "replace") if isinstance(value, bytes) else str(value)
            except Exception as e:
                value = f"<not readable: {' '.join(str(e).split())}>"
            self.fmu_strings.setdefault(v.name, {})[when] = value

    def run_info(self) -> dict[str, Any] | None:
        """What the run's metadata keeps of this block: its String outputs after initialisation
        and at the end (``result.meta['blocks_info'][path]['fmu_strings']``)."""
        return {"fmu_strings": self.fmu_strings} if self.fmu_strings else None

    def _read_states(self, fmu: Any, t0: float) -> np.ndarray:
        if not self._nx:
            return np.zeros(0)
        x = np.zeros(self._nx)
        fn = "fmi2GetContinuousStates" if self.fmu_file.fmi == 2 else "fmi3GetContinuousStates"
        status = getattr(fmu.dll, fn)(fmu.component, x.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), self._nx)
        if status > 1:
            raise self._failure(fn, status, t0)
        return x

    def start(self, t0: float) -> None:
        """Instantiate and initialise the FMU at ``t0``; bind the hot-path calls."""
        self._last_error = None
        self._valid[:] = 0
        self._fail[:] = 0
        self._sent_ev[:] = np.nan  # a fresh instance: the event inputs are set again at t0
        self._valid_ev = False
        fmu = self._instantiate(t0)
        self._fmu = fmu
        self._bind(fmu)
        self.fmu_strings = {}
        self._read_strings(fmu, "initial")
        if self.kind == "me":
            self._x_start = self._read_states(fmu, t0)

    def initialize(self, t0: float, x0: np.ndarray, u: tuple, p: Any) -> np.ndarray:
        """The FMU's own initial states at ``t0`` (read in ``start``; ``x0`` was read at setup, t=0)."""
        return self._x_start.copy() if self._fmu is not None else x0

    def _bind(self, fmu: Any) -> None:
        """Calls with every argument but the changing ones bound: one C call per set/get."""
        dll, c, v = fmu.dll, fmu.component, self.fmu_file.fmi

        def call(g: _Group) -> Any:
            fn = getattr(dll, g.name)
            ptr = g.buf.ctypes.data_as(fn.argtypes[3])
            return partial(fn, c, g.vrs, g.nvr, ptr) if v == 2 else partial(fn, c, g.vrs, g.nvr, ptr, g.nval)

        self._c_gin = tuple(call(g) for g in self._gin)
        self._c_gev = tuple(call(g) for g in self._gev)
        self._c_gout = tuple(call(g) for g in self._gout)
        if self.kind == "me":
            self._c_set_t = partial(getattr(dll, f"fmi{v}SetTime"), c)
            self._c_set_x = partial(getattr(dll, f"fmi{v}SetContinuousStates"), c, self._xptr, self._nx)
            der = "fmi2GetDerivatives" if v == 2 else "fmi3GetContinuousStateDerivatives"
            self._c_get_dx = partial(getattr(dll, der), c, self._dxptr, self._nx)
            self._name_dx = der
            # the same calls for the compiled kernel: addresses (quadform.fmu.kernel.H_*)
            def addr(fn: Any) -> int:
                return ctypes.cast(fn, ctypes.c_void_p).value or 0

            h = self._handles
            h[K.H_SET_TIME] = addr(getattr(dll, f"fmi{v}SetTime"))
            h[K.H_SET_X] = addr(getattr(dll, f"fmi{v}SetContinuousStates"))
            h[K.H_GET_DX] = addr(getattr(dll, der))
            for k, g in enumerate(self._gin + self._gout):
                self._ints[K.I_GROUPS + K.G_SIZE * k + K.G_FN] = addr(getattr(dll, g.name))
            h[K.H_FMI] = v
            self._bind_events(fmu)
            h[K.H_COMP] = c or 0  # last: nonzero marks the handles as ready

    def stop(self) -> None:
        """Terminate and free the instance (also after a failure)."""
        fmu, self._fmu = self._fmu, None
        self._handles[:] = 0  # before freeing: the compiled kernel can no longer reach the instance
        self._valid[:] = 0
        if fmu is not None:
            self._read_strings(fmu, "final")
            self._free(fmu)
        self._c_gin = self._c_gev = self._c_gout = ()

    # -- logging and failures ------------------------------------------------------------------
    def _fmi3_log(self, env: Any, status: int, category: bytes | None, message: bytes | None) -> None:
        try:
            self._on_log(status, (category or b"").decode("utf-8", "replace"), (message or b"").decode("utf-8", "replace"))
        except Exception:
            pass

    def _on_log(self, status: int, category: str, message: str) -> None:
        if status >= 3:
            self._last_error = message
        level = _LEVEL[status] if 0 <= status < len(_LEVEL) else logging.ERROR
        log.log(level, "%s: [%s] %s", self._where, category or _STATUS[min(status, 5)].lower(), message)

    def _failure(self, call: str, status: int, t: float) -> SimulationError:
        label = f"fmi{self.fmu_file.fmi}{_STATUS[status]}" if 0 <= status < len(_STATUS) else f"status {status}"
        msg = f": {self._last_error}" if self._last_error else ""
        self._last_error = None
        return SimulationError(f"FMU {self._where}: {call} returned {label}{msg}", t)

    # -- evaluation (Model Exchange); the compiled kernel does the same in quadform.fmu.kernel --
    def _check_started(self, t: float) -> None:
        """Raise the failure the compiled kernel recorded, if any; or if not started."""
        if self._fail[1]:
            call, status, group = int(self._fail[0]), int(self._fail[1]), int(self._fail[2])
            self._fail[:] = 0
            if call in (K.C_SET_U, K.C_GET_Y):
                raise self._failure((self._gin + self._gout)[group].name, status, t)
            if call != K.C_NOT_STARTED:
                raise self._failure(K.call_names(self.fmu_file.fmi)[call], status, t)
        if self._fmu is None:
            raise SimulationError(f"FMU {self._where}: evaluated before start()", t)

    def _send_inputs(self, u: tuple, t: float) -> None:
        """The inputs (ME: except the event inputs), one typed set per group, where they changed."""
        if not self._n_in:
            return
        for view, val in zip(self._u_views, u):
            view[...] = val
        staged = self._ustage[:self._n_in]
        if not (self._valid[2] and np.array_equal(staged, self._sent_u)):
            self._valid[2] = 0
            self._sent_u[:] = staged
            self._set_groups(self._gin, self._c_gin, self._sent_u, t)
            self._valid[2] = 1

    def _set_groups(self, groups: list[_Group], calls: tuple, values: np.ndarray, t: float) -> None:
        for g, c_set in zip(groups, calls):
            conv, bad = V.to_c(g.code, values[g.idx], g.lim[:g.nval], g.lim[g.nval:])
            if conv is None:
                lo, hi = g.lim[bad], g.lim[g.nval + bad]
                what = "0 or 1" if g.code in (K.T_B32, K.T_B8) else f"a whole number in [{lo:.17g}, {hi:.17g}]"
                raise SimulationError(f"FMU {self._where}: input {g.labels[bad]} is {float(values[g.idx[bad]])!r}; "
                                      f"{g.name} needs {what} (use a convert block)", t)
            g.buf[:] = conv
            status = c_set()
            if status > 1:
                raise self._failure(g.name, status, t)

    def event_inputs_changed(self, u: tuple) -> bool:
        """Whether ``set_event_inputs(u)`` would set anything (an input event for the engine)."""
        if not self._gev:
            return False
        for view, val in zip(self._u_views, u):
            view[...] = val
        staged = self._ustage[:self._n_in]
        return not (self._valid_ev and all(np.array_equal(staged[g.idx], self._sent_ev[g.idx]) for g in self._gev))

    def set_event_inputs(self, u: tuple, t: float | None = None) -> bool:
        """Model Exchange, in event mode (or before the first continuous step): set the event
        inputs (``event_inputs``: tunable parameters, discrete inputs) where they changed; True if
        any did. ``u``: all the block's inputs, as for ``output``."""
        if not self.event_inputs_changed(u):
            return False
        staged = self._ustage[:self._n_in]
        t = float(self._sent[0]) if t is None else t
        self._check_started(t)
        self._valid_ev = False
        for g in self._gev:
            self._sent_ev[g.idx] = staged[g.idx]
        self._set_groups(self._gev, self._c_gev, self._sent_ev, t)
        self._valid_ev = True
        return True

    def _sync(self, t: float, x: np.ndarray, u: tuple | None) -> None:
        self._check_started(t)
        sent, valid = self._sent, self._valid
        if not (valid[0] and sent[0] == t):
            valid[0] = 0
            status = self._c_set_t(t)
            if status > 1:
                raise self._failure(f"fmi{self.fmu_file.fmi}SetTime", status, t)
            sent[0] = t
            valid[0] = 1
        if self._nx and not (valid[1] and np.array_equal(x, self._sent_x)):
            valid[1] = 0
            self._sent_x[:] = x
            status = self._c_set_x()
            if status > 1:
                raise self._failure(f"fmi{self.fmu_file.fmi}SetContinuousStates", status, t)
            valid[1] = 1
        if u is not None:
            self._send_inputs(u, t)

    def _outputs(self, t: float) -> tuple:
        """The outputs, one typed get per group, converted into the float64 value buffer."""
        for g, c_get in zip(self._gout, self._c_gout):
            status = c_get()
            if status > 1:
                raise self._failure(g.name, status, t)
            conv, bad = V.from_c(g.code, g.buf)
            if conv is None:
                raise SimulationError(f"FMU {self._where}: output {g.labels[bad]} is {int(g.buf[bad])}, beyond 2^53: "
                                      f"not exact as a float64 signal", t)
            self._ybuf[g.idx] = conv
        return self._y_views  # views of the value buffer: the engine copies them at once

    def output(self, t: float, x: np.ndarray, u: tuple, p: Any) -> tuple:
        self._sync(t, x, u if self._out_needs_u else None)
        return self._outputs(t)

    def derivatives(self, t: float, x: np.ndarray, u: tuple, p: Any) -> np.ndarray:
        self._sync(t, x, u)
        status = self._c_get_dx()
        if status > 1:
            raise self._failure(self._name_dx, status, t)
        return self._dxbuf[:self._nx]

    def jacobian(self, t: float, x: np.ndarray, u: tuple, p: Any) -> tuple[np.ndarray, ...] | None:
        """The FMU's own directional derivatives as (A, B, C, D), if it provides them
        (``quadform.fmu.jacobian``); None otherwise."""
        from .jacobian import directional_jacobian

        return directional_jacobian(self, t, x, u)

    def kernel(self) -> Kernel | None:
        """The compiled-path kernel: the same FMI calls from numba (``quadform.fmu.kernel``)."""
        ins = tuple(s.size if s.vector else 0 for s in self._in_specs)
        outs = tuple(s.size if s.vector else 0 for s in self._out_specs)
        out_fn, der_fn, ind_fn, stc_fn = K.layout_kernel(ins, outs, [q.name for q in self.inputs],
                                                         [q.name for q in self.outputs])
        o_u, o_y, o_dx, _ = self._float_offsets
        # addresses: the block keeps the arrays for as long as it lives (the kernel runs inside its run)
        P = K.FmuMeParams(int(self._ints.ctypes.data), int(self._floats.ctypes.data), self._nx, self._n_in, self._n_out,
                          bool(self._out_needs_u), o_u, o_y, o_dx, len(self._gin), len(self._gout),
                          **self._event_params())
        return Kernel(P, output=out_fn, derivatives=der_fn, indicators=ind_fn if self.n_indicators else None,
                      step_completed=stc_fn if self.needs_step_completed else None)


# -- helpers -----------------------------------------------------------------------------------
def _coerce(v: Any, value: Any, shape: tuple[int, ...], where: str) -> list[Any]:
    """A ``parameters`` value as the flat list of values the FMU's setter takes (``values.coerce``)."""
    try:
        return V.coerce(v, value, shape, where)
    except ValueError as e:
        raise ParamError(str(e)) from None


def _addr(fn: Any) -> int:
    """The address of a ctypes function (for ``quadform.ccall``)."""
    return ctypes.cast(fn, ctypes.c_void_p).value or 0


def _views(buf: np.ndarray, specs: list[_PortSpec]) -> list[np.ndarray]:
    """One view of ``buf`` per port, in order, of the port's shape (() for a scalar)."""
    out, n = [], 0
    for s in specs:
        v = buf[n:n + s.size]
        out.append(v if len(s.shape) == 1 else v.reshape(s.shape))
        n += s.size
    return out


def _free(fmu: Any, instantiated: bool = True) -> None:
    """Terminate (ignoring errors) and free an fmpy FMU object, unloading its library."""
    _free_instance(fmu, instantiated)
    try:
        fmu.freeLibrary()
    except Exception:
        pass


def _free_instance(fmu: Any, instantiated: bool = True) -> None:
    """Terminate (ignoring errors) and free the instance of an fmpy FMU object; its library stays loaded."""
    c = getattr(fmu, "component", None)
    if instantiated and c is not None:
        try:
            fmu.terminate()
        except Exception:
            pass
        try:
            getattr(fmu, "fmi2FreeInstance" if hasattr(fmu, "fmi2FreeInstance") else "fmi3FreeInstance")(c)
        except Exception:
            pass
    fmu.component = None
    # the callbacks fmpy keeps for the instance: an FMI 3 log callback is a method of the block,
    # which the kept object (an argument of the block's finalizer) must not keep alive
    for name in _INSTANCE_CALLBACKS:
        if getattr(fmu, name, None) is not None:
            setattr(fmu, name, None)


#: the attributes where fmpy's instantiate keeps the instance's callbacks (fmi2.py, fmi3.py)
_INSTANCE_CALLBACKS = ("callbacks", "logMessage", "intermediateUpdate", "clockUpdate", "lockPreemption",
                       "unlockPreemption")


def _release(kept: list[Any], unzipdir: str) -> None:
    """A collected block's kept fmpy object: its instance (if any) freed, its library unloaded;
    then its extracted files removed."""
    for fmu in kept:
        _free(fmu)
    kept.clear()
    shutil.rmtree(unzipdir, True)


from .cosim import FmuCoSimBlock  # noqa: E402  (it subclasses FmuBlock; importable from here as before)
