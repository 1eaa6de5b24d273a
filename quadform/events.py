"""Events: zero crossings located inside a step, time events and step events -- one algorithm
for both engines.

The blocks concerned are those with ``Block.has_events``: declared zero-crossing functions
(``Block.declare_indicators`` / ``indicators``), announced time events (``next_event_time``) or
step events (``needs_step_completed`` / ``step_completed``) -- the three kinds of event of FMI's
Model Exchange, which ``quadform.fmu`` maps onto these methods. A diagram without such blocks
never enters this module.

At every grid point t_k of a fixed-step run (``System.grid_events``, called after the evaluation
of grid point k with the hits of its held blocks, before the log row), ``EventEngine.at_grid``:

1. evaluates the indicators into Z and compares them with those of grid point k-1: one that
   changed domain (``z > 0`` against ``z <= 0``, as in FMI) means a state event in
   (t_{k-1}, t_k]; so does a time event announced strictly inside that interval. The step is
   then redone from the backups of grid point k-1 (``_redo``, below). At t_start (k = 0), an
   indicator of a block with ``events_at_start`` that is already <= 0 is an event there;
2. handles the time events due at t_k;
3. calls ``step_completed`` of the blocks that need it (also at t_start), and handles the events
   they ask for;
4. if anything happened, evaluates grid point k again; keeps Z and the backups (state, held
   outputs) for the next step.

Redoing a step (``_redo``): the held blocks (discrete, sampled, co-simulation) hold -- their hits
at t_{k-1} are not repeated and their next hit stays at t_k ("an event splits a step; sampled
blocks keep their hits"). The step is cut at the time events inside it and each piece is one
substep of the run's tableau (``FixedStep.substep``) from the piece's start. If an indicator
crossed over a piece, the crossing is located by bisection in time -- every trial point one
substep from the piece's start -- until the bracket [a, b] is at most ``event_tol`` wide
(``solver.event_tol``, default ``EVENT_TOL`` = 1e-10 s); the event time is b, the side where the
indicator has crossed. ``handle_event`` of every block with a crossed indicator (and of those
with a time event due then) runs there; the piece then continues from the event. Each event is
recorded (time, block, kind, indicators) in ``EventEngine.events`` and given to the sinks that
take events (``Sink.event``). More than ``MAX_EVENTS_PER_STEP`` events in one step end the run
with a clear error (chattering, Zeno behaviour).

Both engines give the same bits: the Python path calls ``at_grid`` at every grid point; the
compiled loop (``quadform.compiled``) evaluates the indicator kernels and the step_completed
kernels at its grid points and returns to this code at a grid point where 1, 2 or 3 applies.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from .errors import ParamError, SimulationError, Terminated
from .integrators import SolverOptions

#: default width of the bracket a zero crossing is located to [s]
EVENT_TOL = SolverOptions.event_tol
#: more events than this within one step end the run (chattering)
MAX_EVENTS_PER_STEP = 1000


@dataclass(frozen=True)
class Cause:
    """Why ``handle_event`` is called: crossed indicators (indices), a time event, a step event."""

    indicators: tuple[int, ...] = ()
    time: bool = False
    step: bool = False

    def merged(self, other: Cause) -> Cause:
        return Cause(tuple(sorted(set(self.indicators) | set(other.indicators))), self.time or other.time,
                     self.step or other.step)

    @property
    def kinds(self) -> tuple[str, ...]:
        return tuple(k for k, on in (("state", bool(self.indicators)), ("time", self.time), ("step", self.step)) if on)


@dataclass(frozen=True)
class Event:
    """One handled event: when, which block, which kinds, which indicators crossed."""

    t: float
    block: str
    kinds: tuple[str, ...]
    indicators: tuple[str, ...] = field(default=())

    def as_dict(self) -> dict[str, Any]:
        return {"t": self.t, "block": self.block, "kind": "+".join(self.kinds), "indicators": list(self.indicators)}


def _domain(z: np.ndarray) -> np.ndarray:
    return z > 0.0


class EventEngine:
    """The event handling of one run of a simulator (see the module docstring)."""

    def __init__(self, sim: Any, event_tol: float = EVENT_TOL) -> None:
        if not (event_tol > 0 and np.isfinite(event_tol)):
            raise ParamError(f"solver: event_tol must be a positive number of seconds, got {event_tol!r}")
        self.sim, self.tol = sim, float(event_tol)
        self.slots = [s for s in sim.slots if s.block.has_events]
        for s in self.slots:
            if s.kind != "continuous":
                raise ParamError(f"block {s.path!r}: events are supported for continuous-time blocks only "
                                 f"(it is {s.kind})")
        self.z_slices: dict[int, slice] = {}
        n = 0
        for s in self.slots:
            if s.block.n_indicators:
                self.z_slices[s.index] = slice(n, n + s.block.n_indicators)
                n += s.block.n_indicators
        self.nz = n
        self.Z = np.zeros(max(n, 1))[:n]
        self.Zp = np.zeros(max(n, 1))[:n]
        #: the state and the held outputs at the last grid point (the start of the step in progress)
        self.Xb = np.zeros(sim.X0.size)
        self.Sb = np.zeros(sim.S.size)
        self.held_out = [sl for s in sim.slots if s.kind != "continuous" for sl in s.out]
        self.step_slots = [s for s in self.slots if s.block.needs_step_completed]
        self.start_slots = [s for s in self.slots if s.block.events_at_start and s.index in self.z_slices]
        self.time_slots = [s for s in self.slots if s.block.has_time_events]
        self.events: list[Event] = []
        self.sinks: Sequence[Any] = ()
        self.all_sinks: Sequence[Any] = ()

    # -- evaluation helpers ---------------------------------------------------------------
    def indicators(self, t: float, out: np.ndarray) -> np.ndarray:
        """Every indicator at t from the last evaluation (``System.evaluate``) into ``out``."""
        for s in self.slots:
            sl = self.z_slices.get(s.index)
            if sl is None:
                continue
            try:
                out[sl] = s.block.indicators(t, s.x_view, s.u, s.block.p)
            except Exception as e:
                raise self.sim.block_failure(s, "indicators", t, e) from None
        return out

    def next_time(self) -> float | None:
        """The earliest time event announced by any block."""
        times = [te for s in self.time_slots if (te := s.block.next_event_time()) is not None]
        return min(times) if times else None

    def _restore_held(self) -> None:
        S = self.sim.S
        for sl in self.held_out:
            S[sl] = self.Sb[sl]

    def backup(self, X: np.ndarray) -> None:
        """Keep the state and the held outputs of this grid point (the start of the next step)."""
        self.Xb[:] = X
        S = self.sim.S
        for sl in self.held_out:
            self.Sb[sl] = S[sl]

    def start(self, sinks: Sequence[Any]) -> None:
        self.events = []
        self.all_sinks = list(sinks)
        self.sinks = [s for s in sinks if hasattr(s, "event")]

    # -- the grid point -------------------------------------------------------------------
    def at_grid(self, k: int, t: float, X: np.ndarray, resume: int | None = None) -> None:
        """Events at grid point k (module docstring: 1-4); X is updated in place.

        ``resume``: the compiled loop found no crossing and no due time event at k and has called
        ``step_completed`` of ``step_slots[:resume + 1]``, the last of which asked for an event.
        """
        sim, opt = self.sim, self.sim.opt
        eps = 1e-9 * opt.dt
        happened = False
        z_now = False  # whether Z holds the indicators of this grid point's evaluation
        causes: dict[int, Cause] = {}
        if resume is None:
            if k > 0:
                crossed = False
                if self.nz:
                    self.indicators(t, self.Z)
                    z_now = True
                    crossed = bool((_domain(self.Z) != _domain(self.Zp)).any())
                te = self.next_time()
                if crossed or (te is not None and te < t - eps):
                    X[:] = self._redo(k)
                    happened = True
            elif self.start_slots:  # k == 0: indicators that start in z <= 0 (Block.events_at_start)
                self.indicators(t, self.Z)
                z_now = True
                for s in self.start_slots:
                    low = np.flatnonzero(self.Z[self.z_slices[s.index]] <= 0.0)
                    if low.size:
                        causes[s.index] = Cause(indicators=tuple(int(i) for i in low))
            te = self.next_time()
            if te is not None and te <= t + eps:
                for s in self.time_slots:
                    ts = s.block.next_event_time()
                    if ts is not None and ts <= t + eps:
                        causes[s.index] = causes.get(s.index, Cause()).merged(Cause(time=True))
            first = 0
        else:
            causes[self.step_slots[resume].index] = Cause(step=True)
            first = resume + 1
        for s in self.step_slots[first:]:
            if self._step_completed(s, t):
                causes[s.index] = causes.get(s.index, Cause()).merged(Cause(step=True))
        if causes:
            try:
                X[:] = self._handle(t, X, causes)
            except Terminated:
                # a block ends the run at this grid point (FMI: terminateSimulation in event mode):
                # its row, as evaluated before the event, is the last of the log
                if k % opt.log_every == 0:
                    sim.record(self.all_sinks, t)
                raise
            happened = True
        if happened:
            sim.evaluate(t, X, hit_step=k)
            if opt.check_finite:
                sim.check(t, X)
        if self.nz:
            if z_now and not happened:
                self.Zp[:] = self.Z  # the same evaluation: no second call
            else:
                self.indicators(t, self.Zp)
        self.backup(X)

    def _step_completed(self, s: Any, t: float) -> bool:
        try:
            return bool(s.block.step_completed(t, s.x_view, s.u, s.block.p))
        except Terminated:
            raise
        except Exception as e:
            raise self.sim.block_failure(s, "step_completed", t, e) from None

    # -- redoing a step ---------------------------------------------------------------------
    def _redo(self, k: int) -> np.ndarray:
        """The state at grid point k, the step from grid point k-1 redone with its events."""
        sim, opt = self.sim, self.sim.opt
        integ = sim.integrator
        h = opt.dt
        tb = opt.t_start + k * h
        eps = 1e-9 * h
        ta, Xa = opt.t_start + (k - 1) * h, self.Xb.copy()
        self._restore_held()
        Za = self.Zp.copy()
        Ztmp = np.zeros_like(self.Z)
        count = 0
        while True:
            te = self.next_time()
            inside = te is not None and ta < te < tb - eps
            end = te if inside else tb
            assert end is not None
            Xend = integ.substep(sim, ta, Xa, end - ta)
            Zend = self._z_at(end, Xend, k if end == tb else None)
            crossed = _domain(Za) != _domain(Zend)
            if crossed.any():
                a, b, Xb = ta, end, Xend
                while b - a > self.tol:
                    m = a + 0.5 * (b - a)
                    if not a < m < b:
                        break
                    Xm = integ.substep(sim, ta, Xa, m - ta)
                    self._z_at(m, Xm, None, Ztmp)
                    if (_domain(Za) != _domain(Ztmp)).any():
                        b, Xb, Zend = m, Xm, Ztmp.copy()
                    else:
                        a = m
                crossed = _domain(Za) != _domain(Zend)
                causes: dict[int, Cause] = {}
                for s in self.slots:
                    sl = self.z_slices.get(s.index)
                    if sl is not None and crossed[sl].any():
                        causes[s.index] = Cause(indicators=tuple(int(i) for i in np.flatnonzero(crossed[sl])))
                for s in self.time_slots:
                    ts = s.block.next_event_time()
                    if ts is not None and ts <= b + eps:
                        causes[s.index] = causes.get(s.index, Cause()).merged(Cause(time=True))
                ta, Xa = b, self._handle(b, Xb, causes)
            elif inside:
                causes = {s.index: Cause(time=True) for s in self.time_slots
                          if (ts := s.block.next_event_time()) is not None and ts <= end + eps}
                ta, Xa = end, self._handle(end, Xend, causes)
            else:
                return Xend
            count += 1
            if count > MAX_EVENTS_PER_STEP:
                raise SimulationError(f"more than {MAX_EVENTS_PER_STEP} events in the step from "
                                      f"t={opt.t_start + (k - 1) * h:.9g} s (chattering or Zeno behaviour?)", ta)
            if ta >= tb:
                return Xa
            Za = self._z_at(ta, Xa, None).copy()

    def _z_at(self, t: float, X: np.ndarray, hit_step: int | None, out: np.ndarray | None = None) -> np.ndarray:
        """Indicators at (t, X); at the grid point (``hit_step``) with the hits, held outputs then restored."""
        out = self.Z if out is None else out
        self.sim.evaluate(t, X, hit_step=hit_step)
        self.indicators(t, out)
        if hit_step is not None:
            self._restore_held()
        return out

    # -- handling ---------------------------------------------------------------------------
    def _handle(self, t: float, X: np.ndarray, causes: dict[int, Cause]) -> np.ndarray:
        """``handle_event`` of every block in ``causes`` (evaluation order) at (t, X): the new state."""
        sim = self.sim
        X = X.copy()
        sim.evaluate(t, X)
        for s in self.slots:
            cause = causes.get(s.index)
            if cause is None:
                continue
            sim.time = t
            names = tuple(s.block.indicator_names[i] for i in cause.indicators)
            ev = Event(t, s.path, cause.kinds, names)
            self.events.append(ev)  # before the block acts: an event that ends the run is kept too
            for sink in self.sinks:
                sink.event(ev)
            try:
                x_new = s.block.handle_event(t, s.x_view.copy(), s.u, s.block.p, cause)
            except Terminated as e:
                if e.block is None:
                    e.block = s.path
                raise
            except Exception as e:
                raise self.sim.block_failure(s, "handle_event", t, e) from None
            if x_new is not None:
                x_new = np.asarray(x_new, dtype=float).reshape(-1)
                if x_new.shape != (s.block.n_states,):
                    raise SimulationError(f"block {s.path!r}: handle_event returned {x_new.size} states, "
                                          f"the block has {s.block.n_states}", t, block=s.path)
                X[s.xs] = x_new
                sim.evaluate(t, X)
        return X

    def summary(self) -> dict[str, Any]:
        """Counts of the events handled: total, per block and per kind."""
        per_block: dict[str, int] = {}
        per_kind: dict[str, int] = {}
        for e in self.events:
            per_block[e.block] = per_block.get(e.block, 0) + 1
            for kd in e.kinds:
                per_kind[kd] = per_kind.get(kd, 0) + 1
        return {"count": len(self.events), "per_block": per_block, "per_kind": per_kind}
