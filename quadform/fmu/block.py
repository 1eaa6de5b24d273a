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
                      outputs:                        # block output port -> FMU output(s)
                        p: [x, y, z]                  #   (outputs or locals)

                A section that is left out gives one scalar port per FMU variable of that
                causality (names made identifiers: ``body.r_0[1]`` -> ``body_r_0_1``). Ports carry
                Real/Float64 variables; a vector port needs all its variables in one unit. FMU
                inputs that no port drives keep their start value (which ``parameters`` may set).
``parameters``  ``{FMU variable: value}`` set before initialisation (parameters or unmapped inputs).
``step``        CS only: communication step [s] (default: the engine step).
``debug_logging`` turn on the FMU's own debug logging.

Units of the ports are the FMU's declared units, converted to quadform's notation
(``m/s2`` -> ``m/s^2``, ``N.m`` -> ``N*m``; no unit -> ``1``). Which inputs an output depends on
directly comes from the FMU's ModelStructure (states never depend on inputs).

Model Exchange: the FMU's continuous states are the block's engine state (initial values read
from the FMU after initialisation) and ``derivatives`` returns the FMU's derivatives, so the
engine's RK4 integrates them with the rest of the diagram. Co-Simulation (``FmuCoSimBlock``, a
``CoSimBlock``): ``do_step`` calls the FMU's doStep over each communication step with the inputs
held. Value references are resolved once; each evaluation makes one set and one get call.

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
import math
import shutil
import tempfile
import weakref
from dataclasses import dataclass
from functools import partial
from itertools import count
from typing import Any

import numpy as np

from ..block import ALL_INPUTS, Block, CoSimBlock
from ..errors import ParamError, QuadformError, SimulationError, Terminated
from ..kernel import Kernel
from ..params import Param
from . import kernel as K
from .loader import REAL_TYPES, FmuFile, open_fmu, port_name, port_unit, variable_unit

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
    vector: bool
    unit: str
    description: str

    @property
    def size(self) -> int:
        return len(self.variables)


class FmuBlock(Block):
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
            self.add_input(s.name, s.size if s.vector else (), s.unit, s.description)
        for s in self._out_specs:
            self.add_output(s.name, s.size if s.vector else (), s.unit, s.description,
                            depends=self._depends(s, state_vars, out_deps))
        self._out_needs_u = any(self.feedthrough[s.name] is ALL_INPUTS or self.feedthrough[s.name] for s in self._out_specs)
        self._unzipdir = tempfile.mkdtemp(prefix="quadform-fmu-")
        weakref.finalize(self, shutil.rmtree, self._unzipdir, True)
        import fmpy

        fmpy.extract(str(f.path), self._unzipdir)
        self._buffers()
        self._warn_unsupported()
        self._setup_kind(p)

    def _port_specs(self, port_map: Any) -> tuple[list[_PortSpec], list[_PortSpec]]:
        f, where = self.fmu_file, f"block {self.name!r} (fmu): port_map"
        if port_map is None:
            port_map = {}
        if not isinstance(port_map, dict) or set(port_map) - {"inputs", "outputs"}:
            raise ParamError(f"{where} must be a mapping with keys 'inputs' and/or 'outputs', got {port_map!r}")
        specs: dict[str, list[_PortSpec]] = {}
        for section, causalities in (("inputs", ("input",)), ("outputs", ("output", "local"))):
            entries = port_map.get(section)
            if entries is None:
                taken: set[str] = set()
                entries = {port_name(v.name, taken): v.name for v in f.md.modelVariables
                           if v.causality == causalities[0] and v.type in REAL_TYPES and not v.dimensions}
            if not isinstance(entries, dict):
                raise ParamError(f"{where}.{section} must map port names to a variable name or a list of names, got {entries!r}")
            out: list[_PortSpec] = []
            for port, names in entries.items():
                vector = isinstance(names, (list, tuple))
                if not (isinstance(names, str) or (vector and names and all(isinstance(n, str) for n in names))):
                    raise ParamError(f"{where}.{section}.{port}: expected a variable name or a non-empty list of names, got {names!r}")
                vs = []
                for n in (names if vector else [names]):
                    v = f.variable(n, f"{where}.{section}.{port}", causalities)
                    if v.causality not in causalities:
                        extra = "; set it under 'parameters'" if v.causality in ("parameter", "input") else ""
                        raise QuadformError(f"{where}.{section}.{port}: {f.name} variable {n!r} has causality {v.causality!r}, "
                                            f"not {' or '.join(causalities)}{extra}")
                    if v.type not in REAL_TYPES or v.dimensions:
                        raise QuadformError(f"{where}.{section}.{port}: {f.name} variable {n!r} is {v.type}"
                                            f"{' (array)' if v.dimensions else ''}; ports carry scalar Real/Float64 variables")
                    vs.append(v)
                units = {port_unit(variable_unit(v)) for v in vs}
                if len(units) > 1:
                    listing = ", ".join(f"{v.name} [{variable_unit(v) or '1'}]" for v in vs)
                    raise QuadformError(f"{where}.{section}.{port}: vector port mixes units in {f.name}: {listing}")
                desc = vs[0].description or "" if len(vs) == 1 else "; ".join(v.name for v in vs)
                out.append(_PortSpec(str(port), vs, vector, units.pop(), desc))
            specs[section] = out
        used: dict[str, str] = {}
        for s in specs["inputs"]:
            for v in s.variables:
                if v.name in used:
                    raise QuadformError(f"{where}.inputs: {f.name} variable {v.name!r} is driven by ports {used[v.name]!r} and {s.name!r}")
                used[v.name] = s.name
        return specs["inputs"], specs["outputs"]

    def _parameter_values(self, parameters: Any) -> list[tuple[Any, Any]]:
        f, where = self.fmu_file, f"block {self.name!r} (fmu): parameters"
        if parameters is None:
            return []
        if not isinstance(parameters, dict):
            raise ParamError(f"{where} must map FMU variable names to values, got {parameters!r}")
        driven = {v.name: s.name for s in self._in_specs for v in s.variables}
        out = []
        for name, value in parameters.items():
            v = f.variable(str(name), where, ("parameter", "input", "structuralParameter"))
            if v.causality not in ("parameter", "input", "structuralParameter") or v.variability == "constant":
                raise QuadformError(f"{where}: {f.name} variable {name!r} ({v.causality}, {v.variability}) cannot be set")
            if v.name in driven:
                raise QuadformError(f"{where}: {f.name} input {name!r} is driven by port {driven[v.name]!r}")
            out.append((v, _coerce(v, value, f"{where}.{name}")))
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
        """Value-reference arrays and value buffers, resolved once.

        ``_sent`` holds t, x, u as the FMU has them (``_valid``: which of them are valid);
        the compiled kernel (``quadform.fmu.kernel``) works in the same arrays.
        """
        def vr_array(specs: list[_PortSpec]) -> Any:
            vrs = [v.valueReference for s in specs for v in s.variables]
            return (ctypes.c_uint * max(1, len(vrs)))(*vrs), len(vrs)

        def ptr(a: np.ndarray, offset: int = 0) -> Any:
            return ctypes.cast(a.ctypes.data + 8 * offset, ctypes.POINTER(ctypes.c_double))

        self._in_vr, self._n_in = vr_array(self._in_specs)
        self._out_vr, self._n_out = vr_array(self._out_specs)
        nx = self._nx = len(self.fmu_file.md.derivatives) if self.kind == "me" else 0
        self._ints = np.zeros(K.N_INTS, dtype=np.int64)  # the kernel's two arrays (quadform.fmu.kernel)
        self._handles = self._ints[:K.N_HANDLES]
        self._valid, self._fail = self._ints[K.I_VALID:K.I_VALID + 3], self._ints[K.I_FAIL:K.I_FAIL + 2]
        self._float_offsets = o_u, o_y, o_dx, n = K.float_layout(nx, self._n_in, self._n_out)
        self._floats = np.zeros(n)
        self._sent, self._ustage, self._ybuf, self._dxbuf = (self._floats[:o_u], self._floats[o_u:o_y],
                                                             self._floats[o_y:o_dx], self._floats[o_dx:])
        self._sent_x, self._sent_u = self._sent[1:1 + nx], self._sent[1 + nx:]
        self._uptr, self._xptr = ptr(self._sent, 1 + nx), ptr(self._sent, 1)
        self._yptr, self._dxptr = ptr(self._ybuf), ptr(self._dxbuf)
        # views into the buffers, one per port (0-d for a scalar port): filled / returned in place
        self._u_views = _views(self._ustage, self._in_specs)
        self._y_views = tuple(_views(self._ybuf, self._out_specs))

    def _warn_unsupported(self) -> None:
        md = self.fmu_file.md
        if self.kind == "me":
            me = md.modelExchange
            if md.numberOfEventIndicators:
                log.warning("%s: %d event indicators: state events are not located by the fixed-step engine",
                            self._where, md.numberOfEventIndicators)
            if getattr(me, "needsCompletedIntegratorStep", False):
                log.warning("%s: the FMU wants completedIntegratorStep after each step; the engine does not report "
                            "steps to blocks, so it is not called", self._where)

    def _setup_kind(self, p: Any) -> None:
        """ME: the FMU's continuous states become the block's state, initial values from the FMU."""
        md = self.fmu_file.md
        self._state_names = [d.variable.derivative.name if d.variable.derivative is not None else d.variable.name
                             for d in md.derivatives]
        fmu = self._instantiate(0.0)
        try:
            x0 = self._read_states(fmu, 0.0)
        finally:
            _free(fmu)
        self.declare_state(x0, self._state_names)

    # -- FMU lifecycle -------------------------------------------------------------------------
    def _instantiate(self, t0: float) -> Any:
        """A fresh, initialised instance (ME: in continuous-time mode; CS: in step mode)."""
        from fmpy.fmi1 import FMICallException
        from fmpy.fmi2 import FMU2Model, FMU2Slave
        from fmpy.fmi3 import FMU3Model, FMU3Slave

        f, kind = self.fmu_file, self.kind
        cls = {(2, "me"): FMU2Model, (2, "cs"): FMU2Slave, (3, "me"): FMU3Model, (3, "cs"): FMU3Slave}[(f.fmi, kind)]
        try:
            fmu = cls(guid=f.md.guid, unzipDirectory=self._unzipdir, modelIdentifier=f.interface(kind).modelIdentifier,
                      instanceName=self.name)
        except Exception as e:
            raise QuadformError(f"{f.path}: cannot load the FMU's binary: {' '.join(str(e).split())}") from None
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
            if kind == "me":
                for _ in range(100):  # event iteration at the initial time
                    call = "fmi2NewDiscreteStates" if f.fmi == 2 else "fmi3UpdateDiscreteStates"
                    info = fmu.newDiscreteStates() if f.fmi == 2 else fmu.updateDiscreteStates()
                    if info[1]:
                        raise SimulationError(f"FMU {self._where}: {call} asked to terminate the simulation", t0)
                    if not info[0]:
                        break
                    if info[4]:
                        log.warning("%s: the FMU has time events; the engine does not handle them", self._where)
                call = f"fmi{f.fmi}EnterContinuousTimeMode"
                fmu.enterContinuousTimeMode()
        except FMICallException as e:
            _free(fmu)
            raise self._failure(e.function, e.status, t0) from None
        except SimulationError:
            _free(fmu)
            raise
        except Exception as e:  # fmpy raises plain Exception when instantiate returns NULL
            _free(fmu, instantiated=getattr(fmu, "component", None) is not None)
            msg = f": {self._last_error}" if self._last_error else ""
            raise SimulationError(f"FMU {self._where}: {call} failed ({' '.join(str(e).split())}){msg}", t0) from None
        return fmu

    def _apply_parameters(self, fmu: Any) -> None:
        for v, value in self._param_values:
            setter = _SETTERS[self.fmu_file.fmi].get(v.type)
            if setter is None:
                raise QuadformError(f"{self._where}: cannot set variable {v.name!r} of type {v.type}")
            getattr(fmu, setter)([v.valueReference], [value])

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
        fmu = self._instantiate(t0)
        self._fmu = fmu
        self._bind(fmu)
        if self.kind == "me":
            self._x_start = self._read_states(fmu, t0)

    def initialize(self, t0: float, x0: np.ndarray, u: tuple, p: Any) -> np.ndarray:
        """The FMU's own initial states at ``t0`` (read in ``start``; ``x0`` was read at setup, t=0)."""
        return self._x_start.copy() if self._fmu is not None else x0

    def _bind(self, fmu: Any) -> None:
        """Calls with every argument but the changing ones bound: one C call per set/get."""
        dll, c, v = fmu.dll, fmu.component, self.fmu_file.fmi
        if v == 2:
            self._c_set_u = partial(dll.fmi2SetReal, c, self._in_vr, self._n_in, self._uptr)
            self._c_get_y = partial(dll.fmi2GetReal, c, self._out_vr, self._n_out, self._yptr)
        else:
            self._c_set_u = partial(dll.fmi3SetFloat64, c, self._in_vr, self._n_in, self._uptr, self._n_in)
            self._c_get_y = partial(dll.fmi3GetFloat64, c, self._out_vr, self._n_out, self._yptr, self._n_out)
        self._name_set = "fmi2SetReal" if v == 2 else "fmi3SetFloat64"
        self._name_get = "fmi2GetReal" if v == 2 else "fmi3GetFloat64"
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
            h[K.H_SET_U] = addr(getattr(dll, self._name_set))
            h[K.H_GET_Y] = addr(getattr(dll, self._name_get))
            h[K.H_GET_DX] = addr(getattr(dll, der))
            h[K.H_VR_IN] = ctypes.addressof(self._in_vr)
            h[K.H_VR_OUT] = ctypes.addressof(self._out_vr)
            h[K.H_FMI] = v
            h[K.H_COMP] = c or 0  # last: nonzero marks the handles as ready

    def stop(self) -> None:
        """Terminate and free the instance (also after a failure)."""
        fmu, self._fmu = self._fmu, None
        self._handles[:] = 0  # before freeing: the compiled kernel can no longer reach the instance
        self._valid[:] = 0
        if fmu is not None:
            _free(fmu)
        self._c_set_u = self._c_get_y = None  # type: ignore[assignment]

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
            call, status = int(self._fail[0]), int(self._fail[1])
            self._fail[:] = 0
            if call != K.C_NOT_STARTED:
                raise self._failure(K.call_names(self.fmu_file.fmi)[call], status, t)
        if self._fmu is None:
            raise SimulationError(f"FMU {self._where}: evaluated before start()", t)

    def _send_inputs(self, u: tuple, t: float) -> None:
        if not self._n_in:
            return
        for view, val in zip(self._u_views, u):
            view[...] = val
        staged = self._ustage[:self._n_in]
        if not (self._valid[2] and np.array_equal(staged, self._sent_u)):
            self._valid[2] = 0
            self._sent_u[:] = staged
            status = self._c_set_u()
            if status > 1:
                raise self._failure(self._name_set, status, t)
            self._valid[2] = 1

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
        if self._n_out:
            status = self._c_get_y()
            if status > 1:
                raise self._failure(self._name_get, status, t)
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

    def kernel(self) -> Kernel | None:
        """The compiled-path kernel: the same FMI calls from numba (``quadform.fmu.kernel``)."""
        ins = tuple(s.size if s.vector else 0 for s in self._in_specs)
        outs = tuple(s.size if s.vector else 0 for s in self._out_specs)
        out_fn, der_fn = K.layout_kernel(ins, outs, [q.name for q in self.inputs], [q.name for q in self.outputs])
        o_u, o_y, o_dx, _ = self._float_offsets
        # addresses: the block keeps the arrays for as long as it lives (the kernel runs inside its run)
        P = K.FmuMeParams(int(self._ints.ctypes.data), int(self._floats.ctypes.data), self._nx, self._n_in, self._n_out,
                        bool(self._out_needs_u), o_u, o_y, o_dx)
        return Kernel(P, output=out_fn, derivatives=der_fn)


class FmuCoSimBlock(FmuBlock, CoSimBlock):
    """An FMU for Co-Simulation: ``do_step`` advances it over each communication step (inputs
    held, i.e. zero-order hold); ``output`` reads its outputs at the communication points."""

    kind = "cs"

    def _setup_kind(self, p: Any) -> None:
        self.sample_time = p.step  # None: the engine step
        self._cs = np.zeros(K.N_CS, dtype=np.int64)  # the kernel's third array (quadform.fmu.kernel)
        self._cs_f = self._cs.view(np.float64)
        self._ended: Terminated | None = None

    def start(self, t0: float) -> None:
        self._cs[:] = 0
        self._ended = None
        super().start(t0)
        fmu = self._fmu
        dll, c, v = fmu.dll, fmu.component, self.fmu_file.fmi
        if v == 2:
            self._c_step = partial(dll.fmi2DoStep, c)
            self._c_bstatus = partial(dll.fmi2GetBooleanStatus, c)
            self._c_rstatus = partial(dll.fmi2GetRealStatus, c)
            self._cs[K.CS_GET_BSTATUS] = _addr(dll.fmi2GetBooleanStatus)
            self._cs[K.CS_GET_RSTATUS] = _addr(dll.fmi2GetRealStatus)
        else:
            self._event, self._terminate, self._early = ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool()
            self._last_time = ctypes.c_double()
            self._c_step3 = partial(dll.fmi3DoStep, c)
            self._refs = [ctypes.byref(self._event), ctypes.byref(self._terminate), ctypes.byref(self._early),
                          ctypes.byref(self._last_time)]
        self._cs[K.CS_DO_STEP] = _addr(getattr(dll, f"fmi{v}DoStep"))
        # the compiled kernel's handles (quadform.fmu.kernel: H_*); _bind fills them for ME only
        h = self._handles
        h[K.H_SET_U] = _addr(getattr(dll, self._name_set))
        h[K.H_GET_Y] = _addr(getattr(dll, self._name_get))
        h[K.H_VR_IN] = ctypes.addressof(self._in_vr)
        h[K.H_VR_OUT] = ctypes.addressof(self._out_vr)
        h[K.H_FMI] = v
        h[K.H_COMP] = c or 0  # last: nonzero marks the handles as ready

    def stop(self) -> None:
        super().stop()
        self._cs[:] = 0

    def kernel(self) -> Kernel | None:
        """The compiled-path kernel: output and doStep by address (``quadform.fmu.kernel``)."""
        ins = tuple(s.size if s.vector else 0 for s in self._in_specs)
        outs = tuple(s.size if s.vector else 0 for s in self._out_specs)
        out_fn, step_fn = K.layout_kernel(ins, outs, [q.name for q in self.inputs], [q.name for q in self.outputs], cs=True)
        o_u, o_y, _, _ = self._float_offsets
        P = K.FmuCsParams(int(self._ints.ctypes.data), int(self._floats.ctypes.data), int(self._cs.ctypes.data), 0,
                          self._n_in, self._n_out, bool(self._out_needs_u), o_u, o_y)
        return Kernel(P, output=out_fn, do_step=step_fn)

    def output(self, t: float, x: np.ndarray, u: tuple, p: Any) -> tuple:
        self._check_started(t)
        if self._out_needs_u:
            self._send_inputs(u, t)
        return self._outputs(t)

    def do_step(self, t: float, h: float, u: tuple) -> None:
        """doStep from t to t + h with the inputs u held over the step (module docstring: termination)."""
        cs = self._cs
        if cs[K.CS_REC]:  # the compiled kernel made this doStep: what it returned
            cs[K.CS_REC] = 0
            self._step_outcome(t, h, int(cs[K.CS_STATUS]), bool(cs[K.CS_TERMINATE]), bool(cs[K.CS_EARLY]),
                               float(self._cs_f[K.CS_LAST]))
            return
        if self._fmu is None:
            raise SimulationError(f"FMU {self._where}: stepped before start()", t)
        self._check_started(t)  # a failure the compiled kernel recorded (setting the inputs)
        if self._ended is not None:
            raise self._ended
        self._send_inputs(u, t)
        if self.fmu_file.fmi == 2:
            status = self._c_step(t, h, 1)
            terminate, last = False, t
            if status == 2:  # fmi2Discard: does the FMU ask to terminate, and where did it stop?
                flag, at = ctypes.c_int(0), ctypes.c_double(t)
                if self._c_bstatus(K.FMI2_TERMINATED, ctypes.byref(flag)) <= 1 and flag.value:
                    terminate = True
                    if self._c_rstatus(K.FMI2_LAST_SUCCESSFUL_TIME, ctypes.byref(at)) <= 1:
                        last = at.value
            self._step_outcome(t, h, status, terminate, False, last)
        else:
            status = self._c_step3(t, h, True, *self._refs)
            self._step_outcome(t, h, status, self._terminate.value, self._early.value, self._last_time.value)

    def _step_outcome(self, t: float, h: float, status: int, terminate: bool, early: bool, last: float) -> None:
        """Raise what a doStep from t over h returned, if it was not a plain success (both paths)."""
        v = self.fmu_file.fmi
        if v == 2:
            if status in (0, 1):
                return
            if status == 2 and terminate:
                self._end(f"fmi2DoStep asked to terminate the simulation (fmi2Discard, fmi2Terminated; "
                          f"last successful time {last!r} s)", last)
            raise self._failure("fmi2DoStep", status, t)
        if status > 1:
            raise self._failure("fmi3DoStep", status, t)
        if terminate:  # stopped at lastSuccessfulTime (kept within the step)
            at = min(max(last, t), t + h) if math.isfinite(last) else t + h
            self._end(f"fmi3DoStep asked to terminate the simulation (terminateSimulation{', earlyReturn' if early else ''}; "
                      f"last successful time {at!r} s)", at)
        if early:
            raise SimulationError(f"FMU {self._where}: fmi3DoStep returned early at t={last!r} s without asking to terminate "
                                  "(the host instantiates with earlyReturnAllowed = false and does not repeat steps)", t)

    def _end(self, why: str, t_end: float) -> None:
        """The FMU asks to terminate at ``t_end``: never step it again; raise ``Terminated``."""
        self._ended = Terminated(f"FMU {self._where}: {why}", t_end)
        self._cs[K.CS_DONE] = 1
        raise self._ended

    def derivatives(self, t: float, x: np.ndarray, u: tuple, p: Any) -> np.ndarray:
        raise NotImplementedError("a Co-Simulation FMU has no engine state")


# -- helpers -----------------------------------------------------------------------------------
def _addr(fn: Any) -> int:
    """The address of a ctypes function (for ``quadform.ccall``)."""
    return ctypes.cast(fn, ctypes.c_void_p).value or 0


_SETTERS = {
    2: {"Real": "setReal", "Integer": "setInteger", "Enumeration": "setInteger", "Boolean": "setBoolean", "String": "setString"},
    3: {"Float64": "setFloat64", "Float32": "setFloat32", "Int8": "setInt8", "UInt8": "setUInt8", "Int16": "setInt16",
        "UInt16": "setUInt16", "Int32": "setInt32", "UInt32": "setUInt32", "Int64": "setInt64", "UInt64": "setUInt64",
        "Enumeration": "setInt64", "Boolean": "setBoolean", "String": "setString"},
}


def _coerce(v: Any, value: Any, where: str) -> Any:
    t = v.type
    ok_num = isinstance(value, (int, float, np.number)) and not isinstance(value, bool)
    if t in ("Real", "Float64", "Float32") and ok_num:
        return float(value)
    if t in ("Integer", "Enumeration") or t.startswith(("Int", "UInt")):
        if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
            return int(value)
    elif t == "Boolean" and isinstance(value, bool):
        return value
    elif t == "String" and isinstance(value, str):
        return value
    raise ParamError(f"{where}: expects a value of type {t}, got {value!r}")


def _views(buf: np.ndarray, specs: list[_PortSpec]) -> list[np.ndarray]:
    """One view of ``buf`` per port, in order: shape (n,) for a vector port, () for a scalar."""
    out, n = [], 0
    for s in specs:
        v = buf[n:n + s.size]
        out.append(v if s.vector else v.reshape(()))
        n += s.size
    return out


def _free(fmu: Any, instantiated: bool = True) -> None:
    """Terminate (ignoring errors) and free an fmpy FMU object, unloading its library."""
    try:
        if instantiated and getattr(fmu, "component", None) is not None:
            try:
                fmu.terminate()
            except Exception:
                pass
            fmu.freeInstance()  # also unloads the library
        else:
            fmu.freeLibrary()
    except Exception:
        pass
