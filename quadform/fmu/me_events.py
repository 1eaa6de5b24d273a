"""Model Exchange events of an FMU block: FMI's state, time and step events on quadform's events.

``FmuMeEvents`` is mixed into ``FmuBlock`` and maps the FMU onto the event methods of
``quadform.block.Block`` (the engine's algorithm is ``quadform.events``):

``indicators``       fmiXGetEventIndicators after setting t, x, u (the FMU's event indicators
                     are the block's zero-crossing functions; FMI 3 names them by variable)
``next_event_time``  nextEventTime of the last event update (initialisation included), if defined
``step_completed``   fmiXCompletedIntegratorStep(noSetFMUStatePriorToCurrentPoint = true) at the
                     end of every step, if the FMU declares needsCompletedIntegratorStep (not at
                     t_start); its enterEventMode / terminateSimulation ask for event handling
``handle_event``     fmiXEnterEventMode, fmi2NewDiscreteStates / fmi3UpdateDiscreteStates until
                     the FMU needs no more iterations (at most ``MAX_ITERATIONS``),
                     fmiXEnterContinuousTimeMode; the new continuous states are read when the
                     FMU says they changed (valuesOfContinuousStatesChanged); terminateSimulation
                     ends the run (``quadform.errors.Terminated``, outcome ``terminated``)

The compiled path calls the same C functions by address (``quadform.fmu.kernel``:
``fmu_me_indicators``, ``fmu_me_step_completed``); both share the ``evi`` array, so the flags a
compiled completedIntegratorStep wrote are what ``handle_event`` reads. Event mode itself always
runs here, in Python (it is rare; ``quadform.events`` returns to Python for it on both engines).
"""
from __future__ import annotations

import ctypes
from functools import partial
from typing import Any

import numpy as np

from ..errors import SimulationError, Terminated
from . import kernel as K

#: event iterations (newDiscreteStates / updateDiscreteStates) before the host gives up
MAX_ITERATIONS = 1000


class FmuMeEvents:
    """The event methods of a Model Exchange FMU block (see the module docstring)."""

    def _setup_events(self) -> None:
        md = self.fmu_file.md  # type: ignore[attr-defined]
        nz = int(md.numberOfEventIndicators or 0)
        names = []
        for i in range(nz):
            ev = md.eventIndicators[i] if i < len(getattr(md, "eventIndicators", []) or []) else None
            names.append(ev.variable.name if ev is not None and getattr(ev, "variable", None) is not None else f"z[{i}]")
        self.declare_indicators(names)  # type: ignore[attr-defined]
        self._fmu_needs_completed = bool(getattr(md.modelExchange, "needsCompletedIntegratorStep", False))
        gev = getattr(self, "_gev", ())
        self._ev_pos = np.array(sorted(int(i) for g in gev for i in g.idx), dtype=np.int64)
        # called at every grid point: for completedIntegratorStep, and to watch the event inputs
        self.needs_step_completed = self._fmu_needs_completed or bool(self._ev_pos.size)
        self.has_time_events = True
        self._nz = nz
        self._zbuf = np.zeros(max(nz, 1))
        self._evi = np.zeros(K.N_EVENT_INTS, dtype=np.int64)
        self._next_te: float | None = None
        self._terminate_asked = False

    def _event_params(self) -> dict[str, int]:
        """The kernel parameters of the event arrays (``FmuMeParams.evi, zf, nz``)."""
        return {"evi": int(self._evi.ctypes.data), "zf": int(self._zbuf.ctypes.data), "nz": self._nz}

    def _bind_events(self, fmu: Any) -> None:
        dll, c, v = fmu.dll, fmu.component, self.fmu_file.fmi  # type: ignore[attr-defined]
        zptr = self._zbuf.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        get_z = getattr(dll, f"fmi{v}GetEventIndicators")
        self._c_get_z = partial(get_z, c, zptr, self._nz)
        e = self._evi
        e[K.E_GET_Z] = ctypes.cast(get_z, ctypes.c_void_p).value or 0
        e[K.E_NEEDS] = int(self._fmu_needs_completed)
        e[K.E_FIRST] = 1
        e[K.E_ENTER] = e[K.E_TERM] = 0
        e[K.E_NEV] = self._ev_pos.size
        e[K.E_EVPOS] = self._ev_pos.ctypes.data
        e[K.E_SENTEV] = self._sent_ev.ctypes.data if self._ev_pos.size else 0
        if self._fmu_needs_completed:
            done = getattr(dll, f"fmi{v}CompletedIntegratorStep")
            flag = ctypes.c_int if v == 2 else ctypes.c_bool
            base = e.ctypes.data
            self._c_completed = partial(done, c, 1 if v == 2 else True,
                                        ctypes.cast(base + 8 * K.E_ENTER, ctypes.POINTER(flag)),
                                        ctypes.cast(base + 8 * K.E_TERM, ctypes.POINTER(flag)))
            e[K.E_COMPLETED] = ctypes.cast(done, ctypes.c_void_p).value or 0

    # -- the event methods of quadform.block.Block ----------------------------------------------
    def indicators(self, t: float, x: np.ndarray, u: tuple, p: Any) -> np.ndarray:
        self._sync(t, x, u)  # type: ignore[attr-defined]
        if self._nz:
            status = self._c_get_z()
            if status > 1:
                raise self._failure(f"fmi{self.fmu_file.fmi}GetEventIndicators", status, t)  # type: ignore[attr-defined]
        return self._zbuf[:self._nz].copy()

    def next_event_time(self) -> float | None:
        return self._next_te

    def step_completed(self, t: float, x: np.ndarray, u: tuple, p: Any) -> bool:
        e = self._evi
        if self._ev_pos.size:  # an event input changed: event mode sets it (as fmu_me_step_completed)
            for view, val in zip(self._u_views, u):  # type: ignore[attr-defined]
                view[...] = val
            staged = self._ustage  # type: ignore[attr-defined]
            if (staged[self._ev_pos] != self._sent_ev[self._ev_pos]).any():  # type: ignore[attr-defined]
                return True
        if not e[K.E_NEEDS]:
            return False
        if e[K.E_FIRST]:
            e[K.E_FIRST] = 0
            return False
        self._sync(t, x, u)  # type: ignore[attr-defined]
        e[K.E_ENTER] = e[K.E_TERM] = 0
        status = self._c_completed()
        if status > 1:
            raise self._failure(f"fmi{self.fmu_file.fmi}CompletedIntegratorStep", status, t)  # type: ignore[attr-defined]
        return bool(e[K.E_ENTER] or e[K.E_TERM])

    def handle_event(self, t: float, x: np.ndarray, u: tuple, p: Any, cause: Any) -> np.ndarray | None:
        """Event mode at t: the discrete-state iteration; the new states if the FMU changed them."""
        from fmpy.fmi1 import FMICallException

        self._check_started(t)  # type: ignore[attr-defined]
        if self._evi[K.E_TERM]:
            self._evi[K.E_TERM] = 0
            raise Terminated(f"FMU {self._where}: fmi{self.fmu_file.fmi}CompletedIntegratorStep asked to terminate "  # type: ignore[attr-defined]
                             "the simulation", t, block=None)
        self._sync(t, x, u)  # type: ignore[attr-defined]
        fmu = self._fmu  # type: ignore[attr-defined]
        try:
            fmu.enterEventMode()
            self._set_event_inputs(u, t)
            changed = self._event_iteration(fmu, t)
            fmu.enterContinuousTimeMode()
        except FMICallException as err:
            raise self._failure(err.function, err.status, t) from None  # type: ignore[attr-defined]
        self._valid[:] = 0  # type: ignore[attr-defined]  # the FMU's view of t, x, u: send again
        if changed and self._nx:  # type: ignore[attr-defined]
            return self._read_states(fmu, t)  # type: ignore[attr-defined]
        return None

    def _set_event_inputs(self, u: tuple, t: float) -> None:
        """Inputs that may only be set in event mode (discrete inputs, tunable parameters)."""
        if self._ev_pos.size:
            self.set_event_inputs(u, t)  # type: ignore[attr-defined]

    def _event_iteration(self, fmu: Any, t: float) -> bool:
        """newDiscreteStates / updateDiscreteStates to convergence; whether the states changed.

        Records nextEventTime (read at every iteration: the last one counts); terminateSimulation
        raises ``Terminated``.
        """
        v = self.fmu_file.fmi  # type: ignore[attr-defined]
        call = "fmi2NewDiscreteStates" if v == 2 else "fmi3UpdateDiscreteStates"
        changed = False
        for _ in range(MAX_ITERATIONS):
            info = fmu.newDiscreteStates() if v == 2 else fmu.updateDiscreteStates()
            needed, terminate, _, values_changed, te_defined, te = info
            changed = changed or bool(values_changed)
            self._next_te = float(te) if te_defined else None
            if terminate:
                raise Terminated(f"FMU {self._where}: {call} asked to terminate the simulation", t)  # type: ignore[attr-defined]
            if not needed:
                return changed
        raise SimulationError(f"FMU {self._where}: {call} did not converge in {MAX_ITERATIONS} iterations", t)  # type: ignore[attr-defined]
