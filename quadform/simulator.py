"""Running a built diagram: the engine's buffers and its public stepping API.

One flat signal buffer ``S`` holds every output port; one state vector ``X`` every continuous
state; ``XD`` the discrete states. Each block's inputs are views into ``S`` made once, so the
hot loop (``evaluate`` and ``derivatives``) allocates nothing of its own. Discrete blocks and
co-simulation blocks are evaluated at their sample hits (a multiple of the step) and their
outputs are held in between (zero-order hold). Sinks (the in-memory recorder, MCAP, ...)
receive the buffer at every log time.

Layering: the time loop belongs to an integrator (``quadform.integrators``: ``FixedStep(RK4)``
or ``SolveIvp``, the ``Simulator.integrator`` of a run) or to the compiled driver
(``quadform.compiled``); both step this simulator through the same public API, the
``System`` protocol of ``quadform.integrators``:

``initialize(X)``                 Block.initialize of every block at t_start (X updated in place)
``evaluate(t, x, hit_step=k)``    every output at t from state x (held blocks only at the hits of step k)
``derivatives(t, out)``           dx/dt of that evaluation into ``out``
``advance_held(t, k)``            discrete updates and co-simulation steps at the hits of step k
``check(t, X)``                   SimulationError naming the first non-finite state / output
``record(sinks, t)``              the signal buffer to the sinks
``replay(index, what, t)``        one block's method as the hot loop calls it: its error, or None
``grid_events(k, t, X)``          events at grid point k (``quadform.events``; ``has_events``)
``time``                          the start of the step in progress (reported on SIGINT)
``terminating``                   the earliest termination request of a held block (or None)

A run ends early, cleanly, when a block raises ``quadform.errors.Terminated`` (an FMU asking to
terminate; see ``quadform.integrators`` for where the run then ends): ``run`` returns the Result
with ``meta["outcome"] = "terminated"``, ``meta["terminated_by"]`` (block path),
``meta["t_end"]`` (the last logged time) and ``meta["terminate_reason"]`` / ``["terminate_time"]``;
the sinks are closed normally, the summary (which gets the same keys) computed on the rows
logged. A run that reaches t_stop has ``meta["outcome"] = "completed"``.

The modules import one way only: ``integrators`` <- ``compiled`` <- ``simulator`` (this module
chooses the engine; the compiled driver knows the simulator only through that API).
"""
from __future__ import annotations

import logging
import time as _time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from .block import Block, CoSimBlock
from .compiled import CompiledRun, python_blocks, why_not
from .diagram import BuiltDiagram
from .errors import ParamError, QuadformError, SimulationError, Terminated
from .events import EventEngine
from .integrators import FixedStep, Integrator, Sink, SolverOptions, earliest, integrator_for, whole_multiple
from .kernel import check_kernel
from .ports import Port
from .result import Result, SignalInfo

__all__ = ["Simulator", "SolverOptions", "Sink", "Slot"]
_log = logging.getLogger("quadform")


@dataclass
class Slot:
    """Where one block lives in the engine's buffers (read by the compiled path's planner)."""

    index: int  # position in evaluation order (``Simulator.slots[index]``)
    path: str
    block: Block
    u: tuple  # views into S, one per input
    out: list[slice]
    xs: slice  # slice into X (continuous) or XD (discrete)
    x_view: np.ndarray  # view into the evaluation state buffer
    period: int = 0  # hits every `period` steps (discrete / co-sim); 0 = continuous
    kind: str = "continuous"  # continuous | discrete | cosim


class Simulator:
    """Owns the buffers of one run of a built diagram (see the module docstring for its API)."""

    def __init__(self, diagram: BuiltDiagram, options: SolverOptions, sinks: Sequence[Sink] = ()) -> None:
        self.diagram, self.opt, self.sinks = diagram, options, list(sinks)
        options.validate()
        #: what advances the run in Python; before ``run``, set its ``on_boundary`` or replace it
        #: (e.g. ``FixedStep(tableau)``: the compiled path generates that tableau's stages)
        self.integrator: Integrator = integrator_for(options)
        #: the start of the step in progress
        self.time = options.t_start
        #: the earliest termination request of a held block's update / do_step in this run
        self.terminating: Terminated | None = None
        self._layout()
        self._check_kernels()
        #: the run's event handling (``quadform.events``), None if no block has events
        self.events: EventEngine | None = EventEngine(self, options.event_tol) if self.has_events else None

    # -- layout ---------------------------------------------------------------------------
    def _layout(self) -> None:
        signals: list[SignalInfo] = []
        offsets: dict[str, slice] = {}
        n = 0
        for path, b in self.diagram.blocks:
            for q in b.outputs:
                offsets[f"{path}.{q.name}"] = slice(n, n + q.size)
                signals.append(SignalInfo(f"{path}.{q.name}", n, q))
                n += q.size
        self.signals = signals
        self.S = np.zeros(n)
        nx = sum(b.n_states for _, b in self.diagram.blocks if not b.is_discrete)
        nxd = sum(b.n_states for _, b in self.diagram.blocks if b.is_discrete)
        self.X0 = np.zeros(nx)
        self.XD = np.zeros(nxd)
        #: the state at which the current evaluation is made (``evaluate`` copies into it)
        self.Xe = np.zeros(nx)
        self.X_final = self.X0
        self.state_names: list[str] = []
        self.slots: list[Slot] = []
        ix = ixd = 0
        for i, (path, b) in enumerate(self.diagram.blocks):
            u = tuple(_view(self.S, offsets[self.diagram.drivers[f"{path}.{q.name}"]], q) for q in b.inputs)
            outs = [offsets[f"{path}.{q.name}"] for q in b.outputs]
            if isinstance(b, CoSimBlock):
                period = self._period(path, b.sample_time or self.opt.dt)
                slot = Slot(i, path, b, u, outs, slice(0, 0), self.Xe[0:0], period, "cosim")
            elif b.is_discrete:
                xs = slice(ixd, ixd + b.n_states)
                ixd += b.n_states
                self.XD[xs] = b.x0
                slot = Slot(i, path, b, u, outs, xs, self.XD[xs], self._period(path, b.sample_time), "discrete")
            else:
                xs = slice(ix, ix + b.n_states)
                ix += b.n_states
                self.X0[xs] = b.x0
                self.state_names += [f"{path}.{s}" for s in b.state_names]
                slot = Slot(i, path, b, u, outs, xs, self.Xe[xs])
            self.slots.append(slot)
        self.cont = [s for s in self.slots if s.kind == "continuous" and s.block.n_states]
        self.held = [s for s in self.slots if s.kind != "continuous"]
        #: whether any block has events (zero crossings, time or step events)
        self.has_events = any(s.block.has_events for s in self.slots)

    def _period(self, path: str, sample_time: float) -> int:
        k = whole_multiple(sample_time, self.opt.dt)
        if k is None:
            raise ParamError(f"block {path!r}: sample time {sample_time} s is not a whole multiple of the step {self.opt.dt} s")
        return k

    def _check_kernels(self) -> None:
        """The kernel of every block follows its declared ports (``quadform.kernel.check_kernel``).

        Done for every engine: a block's Python methods run the same kernel functions. A block
        whose ``kernel()`` raises is left to the engine choice, which reports why it cannot compile.
        """
        for s in self.slots:
            try:
                k = s.block.kernel()
            except Exception:  # noqa: BLE001 - reported by compiled.why_not
                continue
            if k is not None:
                check_kernel(s.block, k, s.path)

    @property
    def has_held(self) -> bool:
        """Whether any block is evaluated at sample hits only (discrete, sampled, co-simulation)."""
        return bool(self.held)

    # -- the stepping API (hot loop) --------------------------------------------------------
    def evaluate(self, t: float, x: np.ndarray | None = None, hit_step: int | None = None) -> None:
        """Compute every output at time t from state x (None: the state already in ``Xe``).

        Held blocks (discrete, sampled, co-simulation) are evaluated only when ``hit_step`` is
        given and is one of their hits (a multiple of their period); otherwise they hold.
        """
        if x is not None and x is not self.Xe:
            self.Xe[:] = x
        self._outputs(t, hit_step, False)

    def _outputs(self, t: float, hit_step: int | None, init: bool) -> None:
        """With ``init`` (the first evaluation of a run) each block's ``initialize`` sets its
        initial state from its inputs, in evaluation order, just before its first output."""
        S = self.S
        for s in self.slots:
            if s.period and (hit_step is None or hit_step % s.period):
                continue
            try:
                if init and s.block.n_states:
                    s.x_view[:] = s.block.initialize(t, s.x_view.copy(), s.u, s.block.p)
                y = s.block.output(t, s.x_view, s.u, s.block.p)
                for sl, v in zip(s.out, y):
                    S[sl] = v
            except Exception as e:  # a block's own error, a block bug or a numerical failure
                raise _block_failure(s, "output", t, e)

    def initialize(self, X: np.ndarray) -> None:
        """Let blocks set their initial state from their inputs at t_start (see Block.initialize)."""
        self.Xe[:] = X
        self._outputs(self.opt.t_start, 0, True)
        X[:] = self.Xe

    def derivatives(self, t: float, out: np.ndarray) -> None:
        """dx/dt of the last evaluation (the state in ``Xe``) into ``out``."""
        for s in self.cont:
            try:
                out[s.xs] = s.block.derivatives(t, s.x_view, s.u, s.block.p)
            except Exception as e:
                raise _block_failure(s, "derivatives", t, e)

    def advance_held(self, t: float, step: int) -> None:
        """Discrete updates and co-simulation steps at the hits of step ``step`` (time t)."""
        for s in self.held:
            if step % s.period:
                continue
            try:
                if s.kind == "cosim":
                    s.block.do_step(t, s.period * self.opt.dt, s.u)  # type: ignore[attr-defined]
                else:
                    s.x_view[:] = s.block.update(t, s.x_view, s.u, s.block.p)
            except Terminated as e:  # the block did its step and asks the run to end (module docstring)
                self.terminating = earliest(self.terminating, _located_end(e, s.path))
            except Exception as e:
                raise _block_failure(s, "update", t, e)

    def block_failure(self, slot: Slot, what: str, t: float, e: Exception) -> SimulationError | Terminated:
        """The SimulationError of block ``slot`` failing in its method ``what`` at t, with the
        block's full path (the error it raised, or one wrapping another exception)."""
        return _block_failure(slot, what, t, e)

    def grid_events(self, k: int, t: float, X: np.ndarray) -> None:
        """Events at grid point k (``quadform.events.EventEngine.at_grid``); X updated in place."""
        assert self.events is not None
        self.events.at_grid(k, t, X)

    def replay(self, index: int, what: str, t: float) -> SimulationError | Terminated | None:
        """Call ``what`` (output / derivatives / update) of block ``slots[index]`` as the hot loop
        does, on the current buffers; the SimulationError (or Terminated) it raises, or None.

        Used by the compiled path to get a block's own error message for a failed kernel, or its
        termination request (same inputs: the compiled code works in this simulator's buffers).
        A co-simulation block's update is its ``do_step``; its kernel recorded what the FMU
        returned, so the block raises that without stepping again.
        """
        s = self.slots[index]
        try:
            if what == "output":
                s.block.output(t, s.x_view, s.u, s.block.p)
            elif what == "derivatives":
                s.block.derivatives(t, s.x_view, s.u, s.block.p)
            elif what == "indicators":
                s.block.indicators(t, s.x_view, s.u, s.block.p)
            elif what == "step_completed":
                s.block.step_completed(t, s.x_view, s.u, s.block.p)
            elif s.kind == "cosim":
                s.block.do_step(t, s.period * self.opt.dt, s.u)  # type: ignore[attr-defined]
            else:
                s.block.update(t, s.x_view, s.u, s.block.p)
        except Terminated as e:
            return _located_end(e, s.path)
        except Exception as e:
            return _block_failure(s, what, t, e)
        return None

    def record(self, sinks: Sequence[Sink], t: float) -> None:
        """Hand the signal buffer at time t to every sink."""
        for s in sinks:
            s.write(t, self.S)

    def check(self, t: float, X: np.ndarray) -> None:
        """Raise SimulationError naming the first non-finite state, output or discrete state."""
        if np.isfinite(X).all() and np.isfinite(self.S).all() and np.isfinite(self.XD).all():
            return
        bad = np.flatnonzero(~np.isfinite(X))
        if bad.size:
            name = self.state_names[bad[0]]
            raise SimulationError(f"non-finite state {name} ({X[bad[0]]})", t, block=name.rsplit(".", 1)[0])
        bad = np.flatnonzero(~np.isfinite(self.S))
        if bad.size:
            sig = next(s for s in reversed(self.signals) if s.offset <= bad[0])
            raise SimulationError(f"non-finite output {sig.path} ({self.S[bad[0]]})", t, block=sig.block)
        raise SimulationError("non-finite discrete state", t)

    # -- engine choice and run ----------------------------------------------------------------
    def engine(self) -> tuple[str, str | None]:
        """("compiled" | "python", why not compiled) for this run (``SolverOptions.engine``)."""
        if self.opt.engine == "python":
            return "python", "engine: python requested"
        reason = why_not(self)
        if reason is None:
            return "compiled", None
        if self.opt.engine == "compiled":
            raise ParamError(f"solver: engine 'compiled' requested but {reason}")
        return "python", reason

    def run(
        self,
        meta: dict[str, Any] | None = None,
        progress: Callable[[float], None] | None = None,
        summarize: Callable[[Result], dict[str, Any]] | None = None,
    ) -> Result:
        """Run from t_start to t_stop; sinks are closed with ``summarize(result)``.

        On failure (including SIGINT) every sink is still closed properly with what was logged
        up to that moment, and SimulationError is raised with ``.result`` (the partial result).
        """
        from .result import Recorder

        opt = self.opt
        recorder = Recorder()
        sinks = [recorder, *self.sinks]
        meta = dict(meta or {})
        opened: list[Sink] = []
        started: list[Block] = []
        self.time = opt.t_start
        self.terminating = None
        wall0 = _time.perf_counter()
        error: SimulationError | None = None
        if self.events is not None:
            located = isinstance(self.integrator, FixedStep)
            for s in self.events.slots:
                s.block.events_located = located
            if located:
                self.events.start(sinks)
            else:
                _log.warning("events of %s are not located by solver method %r (only by rk4)",
                             ", ".join(repr(s.path) for s in self.events.slots), opt.method)
        ended: Terminated | None = None
        engine, reason = self.engine()
        compiled = None
        if engine == "compiled":
            try:
                compiled = CompiledRun(self)
            except Exception as e:  # a kernel numba cannot compile
                if opt.engine == "compiled":
                    raise ParamError(f"solver: engine 'compiled' requested but compilation failed: {type(e).__name__}: {e}") from e
                engine, reason = "python", f"compilation failed: {type(e).__name__}: {e}"
        self.engine_used = engine
        try:
            for s in sinks:
                s.open(self.signals, meta)
                opened.append(s)
            for s in self.slots:
                s.block.start(opt.t_start)
                started.append(s.block)
            if compiled is not None:
                compiled.run(sinks, progress)
            else:
                self.integrator.run(self, sinks, progress)
        except Terminated as e:  # a clean end requested by a block (module docstring)
            ended = e
        except SimulationError as e:
            error = e
        except KeyboardInterrupt:
            error = SimulationError("interrupted (SIGINT)", self.time)
        except QuadformError as e:  # bad input found only when starting (e.g. an FMU parameter)
            error = e  # type: ignore[assignment]
        except Exception as e:  # a sink that cannot write (disk full, ...): still close the others
            error = SimulationError(f"{type(e).__name__}: {e}", self.time)
        finally:
            for b in started:
                try:
                    b.stop()
                except Exception:  # never mask the run's own outcome
                    pass
        wall = _time.perf_counter() - wall0
        # which engine ran goes into the result's metadata only, not into the sinks': an MCAP
        # log is the same whichever engine ran
        run_meta = {**meta, "engine": engine}
        infos = {s.path: info for s in self.slots if (info := s.block.run_info()) is not None}
        if infos:
            run_meta["blocks_info"] = infos  # e.g. an FMU's String outputs (FmuBlock.run_info)
        if reason is not None:
            run_meta["engine_reason"] = reason
        if compiled is not None:
            run_meta["engine_cache"] = str(compiled.path)
            if any(s.py for s in compiled.plan.slots):  # blocks without kernels, called from the loop
                run_meta["engine_python_blocks"] = python_blocks(self)
        if self.events is not None and isinstance(self.integrator, FixedStep):
            run_meta["events"] = self.events.summary()
        result = recorder.result(self.diagram.aliases, run_meta, wall)
        result.events = list(self.events.events) if self.events is not None else []
        result.error = error
        end = _outcome(error, ended, result)
        result.meta.update(end)
        summary: dict[str, Any] | None = None
        if summarize is not None and result.t.size:
            try:
                summary = summarize(result)
            except Exception as e:  # a summary must never lose the log
                summary = {"summary_error": f"{type(e).__name__}: {e}"}
        if ended is not None:  # the sinks (an MCAP's summary) learn how the run ended
            summary = {**(summary or {}), **end}
        if summary is not None:
            result.summary = summary
        for s in opened[1:]:
            try:
                s.close(summary, None if error is None else str(error))
            except SimulationError as e:  # a sink that could not finish its file (disk full)
                if error is None:
                    error = result.error = e
                    result.meta["outcome"] = "failed"
        if error is not None:
            error.result = result  # type: ignore[attr-defined]
            raise error
        return result


def _block_failure(s: Slot, what: str, t: float, e: Exception) -> SimulationError | Terminated:
    """The SimulationError for block ``s`` failing in ``what`` (output/derivatives/update); a
    termination request (``Terminated``) is passed on, naming the block."""
    if isinstance(e, Terminated):
        return _located_end(e, s.path)
    if isinstance(e, SimulationError):
        return _located(e, s.path, t)
    how = f"{type(s.block).__name__}.{what}" if what != "update" else type(s.block).__name__
    tail = " at its sample hit" if what == "update" else ""
    out = SimulationError(f"block {s.path!r} ({how}) failed{tail}: {type(e).__name__}: {e}", t)
    out.__cause__ = e
    return out


def _outcome(error: QuadformError | None, ended: Terminated | None, result: Result) -> dict[str, Any]:
    """The ``outcome`` keys of a run's meta (module docstring)."""
    t_end = float(result.t[-1]) if result.t.size else None
    if ended is not None:
        return {"outcome": "terminated", "terminated_by": ended.block, "t_end": t_end,
                "terminate_time": ended.t, "terminate_reason": ended.reason}
    return {"outcome": "completed" if error is None else "failed", "t_end": t_end}


def _located_end(e: Terminated, path: str) -> Terminated:
    """A block's termination request, naming the block by its full path."""
    if e.block is not None:
        return e
    return Terminated(e.reason, e.t, block=path)


def _located(e: SimulationError, path: str, t: float) -> SimulationError:
    """The error a block raised, with the block's full path (``f2.sensor``) and the time."""
    if e.block is not None:
        return e
    short = path.rsplit(".", 1)[-1]
    if f"block {path!r}" in e.reason:
        reason = e.reason
    elif e.reason.startswith(f"block {short!r}"):  # the block named itself by its local name
        reason = f"block {path!r}" + e.reason[len(f"block {short!r}"):]
    else:
        reason = f"block {path!r}: {e.reason}"
    out = SimulationError(reason, e.t if e.t is not None else t, block=path)
    out.__cause__ = e.__cause__
    return out


def _view(S: np.ndarray, sl: slice, q: Port) -> np.ndarray:
    v = S[sl]
    return v.reshape(q.shape) if len(q.shape) != 1 else v  # a scalar 0-d, a matrix (r, c)
