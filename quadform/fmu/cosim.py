"""``FmuCoSimBlock``: an FMU for Co-Simulation as a block (``quadform.fmu.block`` has the rest).

``do_step`` calls the FMU's doStep over each communication step with the inputs held; in the
compiled path its kernel makes the same call by address (``quadform.fmu.kernel``:
``fmu_cs_output``, ``fmu_cs_do_step``) and records the outcome, which ``do_step`` then raises
without stepping again. A terminate request (FMI 2 ``fmi2Discard`` + ``fmi2Terminated``, FMI 3
``terminateSimulation``) ends the run cleanly (``quadform.errors.Terminated``).
"""
from __future__ import annotations

import ctypes
import math
from functools import partial
from typing import Any

import numpy as np

from ..block import CoSimBlock
from ..errors import SimulationError, Terminated
from ..kernel import Kernel
from . import kernel as K
from .block import FmuBlock, _addr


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
        # the compiled kernel's handles (quadform.fmu.kernel: H_*, the group records' functions);
        # _bind fills them for ME only
        h = self._handles
        for k, g in enumerate(self._gin + self._gout):
            self._ints[K.I_GROUPS + K.G_SIZE * k + K.G_FN] = _addr(getattr(dll, g.name))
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
                          self._n_in, self._n_out, bool(self._out_needs_u), o_u, o_y, len(self._gin), len(self._gout))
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
