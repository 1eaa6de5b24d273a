"""Running a built diagram: fixed-step RK4 (default) or scipy ``solve_ivp``.

One flat signal buffer ``S`` holds every output port; one state vector ``X`` every continuous
state; ``XD`` the discrete states. Each block's inputs are views into ``S`` made once, so the
hot loop (``_eval`` and ``_derivs``) allocates nothing of its own. Discrete blocks and
co-simulation blocks are evaluated at their sample hits (a multiple of the step) and their
outputs are held in between (zero-order hold). Sinks (the in-memory recorder, MCAP, ...)
receive the buffer at every log time.
"""
from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol, Sequence

import numpy as np

from .block import Block, CoSimBlock
from .diagram import BuiltDiagram
from .errors import ParamError, QuadformError, SimulationError
from .ports import Port
from .result import Result, SignalInfo


class Sink(Protocol):
    """Receives the run: layout once, the signal buffer at every log time, then the end."""

    def open(self, signals: Sequence[SignalInfo], meta: dict[str, Any]) -> None: ...
    def write(self, t: float, values: np.ndarray) -> None: ...
    def close(self, summary: dict[str, Any] | None, error: str | None) -> None: ...


@dataclass
class SolverOptions:
    """How to integrate: ``method`` is ``rk4`` (fixed step ``dt``) or ``solve_ivp``."""

    t_stop: float
    dt: float
    method: str = "rk4"
    t_start: float = 0.0
    log_every: int = 1  # record every n-th step
    ivp_method: str = "RK45"
    rtol: float = 1e-6
    atol: float = 1e-9
    max_step: float = math.inf
    check_finite: bool = True
    #: auto (compiled when every block has a kernel and method is rk4), compiled, python
    engine: str = "auto"

    @property
    def n_steps(self) -> int:
        return int(round((self.t_stop - self.t_start) / self.dt))


@dataclass
class _Slot:
    path: str
    block: Block
    u: tuple  # views into S, one per input
    out: list[slice]
    xs: slice  # slice into X (continuous) or XD (discrete)
    x_view: np.ndarray  # view into the evaluation state buffer
    period: int = 0  # hits every `period` steps (discrete / co-sim); 0 = continuous
    kind: str = "continuous"  # continuous | discrete | cosim


class Simulator:
    """Owns the buffers of one run of a built diagram."""

    def __init__(self, diagram: BuiltDiagram, options: SolverOptions, sinks: Sequence[Sink] = ()) -> None:
        self.diagram, self.opt, self.sinks = diagram, options, list(sinks)
        if not (options.dt > 0 and options.t_stop > options.t_start):
            raise ParamError(f"time: need step > 0 and stop > start, got step={options.dt}, stop={options.t_stop}")
        if abs(options.n_steps * options.dt - (options.t_stop - options.t_start)) > 1e-9 * max(1.0, options.t_stop):
            raise ParamError(f"time: stop - start = {options.t_stop - options.t_start} is not a whole number of steps of {options.dt}")
        if options.method not in ("rk4", "solve_ivp"):
            raise ParamError(f"solver: method must be 'rk4' or 'solve_ivp', got {options.method!r}")
        if options.engine not in ("auto", "compiled", "python"):
            raise ParamError(f"solver: engine must be 'auto', 'compiled' or 'python', got {options.engine!r}")
        self._layout()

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
        self.Xe = np.zeros(nx)  # state at which the current stage is evaluated
        self.K = np.zeros((4, nx))
        self.state_names: list[str] = []
        self.slots: list[_Slot] = []
        ix = ixd = 0
        for path, b in self.diagram.blocks:
            u = tuple(_view(self.S, offsets[self.diagram.drivers[f"{path}.{q.name}"]], q) for q in b.inputs)
            outs = [offsets[f"{path}.{q.name}"] for q in b.outputs]
            if isinstance(b, CoSimBlock):
                period = self._period(path, b.sample_time or self.opt.dt)
                slot = _Slot(path, b, u, outs, slice(0, 0), self.Xe[0:0], period, "cosim")
            elif b.is_discrete:
                xs = slice(ixd, ixd + b.n_states)
                ixd += b.n_states
                self.XD[xs] = b.x0
                slot = _Slot(path, b, u, outs, xs, self.XD[xs], self._period(path, b.sample_time), "discrete")
            else:
                xs = slice(ix, ix + b.n_states)
                ix += b.n_states
                self.X0[xs] = b.x0
                self.state_names += [f"{path}.{s}" for s in b.state_names]
                slot = _Slot(path, b, u, outs, xs, self.Xe[xs])
            self.slots.append(slot)
        self.cont = [s for s in self.slots if s.kind == "continuous" and s.block.n_states]
        self.held = [s for s in self.slots if s.kind != "continuous"]

    def _period(self, path: str, sample_time: float) -> int:
        k = int(round(sample_time / self.opt.dt))
        if k < 1 or abs(k * self.opt.dt - sample_time) > 1e-9 * sample_time:
            raise ParamError(f"block {path!r}: sample time {sample_time} s is not a whole multiple of the step {self.opt.dt} s")
        return k

    # -- hot loop -------------------------------------------------------------------------
    def _eval(self, t: float, hit: bool, step: int, init: bool = False) -> None:
        """Compute every output at time t from Xe (held blocks only at their hits).

        With ``init`` (the first evaluation of a run) each block's ``initialize`` sets its
        initial state from its inputs, in evaluation order, just before its first output.
        """
        S = self.S
        for s in self.slots:
            if s.period and not (hit and step % s.period == 0):
                continue
            try:
                if init and s.block.n_states:
                    s.x_view[:] = s.block.initialize(t, s.x_view.copy(), s.u, s.block.p)
                y = s.block.output(t, s.x_view, s.u, s.block.p)
                for sl, v in zip(s.out, y):
                    S[sl] = v
            except Exception as e:  # a block's own error, a block bug or a numerical failure
                raise _block_failure(s, "output", t, e)

    def _initialize(self, X: np.ndarray) -> None:
        """Let blocks set their initial state from their inputs at t_start (see Block.initialize)."""
        self.Xe[:] = X
        self._eval(self.opt.t_start, True, 0, init=True)
        X[:] = self.Xe

    def _derivs(self, t: float, k: np.ndarray) -> None:
        for s in self.cont:
            try:
                k[s.xs] = s.block.derivatives(t, s.x_view, s.u, s.block.p)
            except Exception as e:
                raise _block_failure(s, "derivatives", t, e)

    def _advance_held(self, t: float, step: int) -> None:
        """Discrete updates and co-simulation steps at the hits of step ``step`` (time t)."""
        for s in self.held:
            if step % s.period:
                continue
            try:
                if s.kind == "cosim":
                    s.block.do_step(t, s.period * self.opt.dt, s.u)  # type: ignore[attr-defined]
                else:
                    s.x_view[:] = s.block.update(t, s.x_view, s.u, s.block.p)
            except Exception as e:
                raise _block_failure(s, "update", t, e)

    def _replay(self, s: _Slot, what: str, t: float) -> SimulationError | None:
        """Call one method of one block as the hot loop does; the error it raises, or None.

        Used by the compiled path to get a block's own error message for a failed kernel
        (same inputs: the compiled code works in this simulator's buffers).
        """
        try:
            if what == "output":
                s.block.output(t, s.x_view, s.u, s.block.p)
            elif what == "derivatives":
                s.block.derivatives(t, s.x_view, s.u, s.block.p)
            else:
                s.block.update(t, s.x_view, s.u, s.block.p)
        except Exception as e:
            return _block_failure(s, what, t, e)
        return None

    def engine(self) -> tuple[str, str | None]:
        """("compiled" | "python", why not compiled) for this run (``SolverOptions.engine``)."""
        if self.opt.engine == "python":
            return "python", "engine: python requested"
        from .compiled import why_not

        reason = why_not(self)
        if reason is None:
            return "compiled", None
        if self.opt.engine == "compiled":
            raise ParamError(f"solver: engine 'compiled' requested but {reason}")
        return "python", reason

    # -- run ------------------------------------------------------------------------------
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
        t = opt.t_start
        wall0 = _time.perf_counter()
        error: SimulationError | None = None
        engine, reason = self.engine()
        compiled = None
        if engine == "compiled":
            from .compiled import CompiledRun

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
            elif opt.method == "rk4":
                self._run_rk4(sinks, progress)
            else:
                self._run_ivp(sinks, progress)
        except SimulationError as e:
            error = e
        except KeyboardInterrupt:
            error = SimulationError("interrupted (SIGINT)", self._t)
        except QuadformError as e:  # bad input found only when starting (e.g. an FMU parameter)
            error = e  # type: ignore[assignment]
        except Exception as e:  # a sink that cannot write (disk full, ...): still close the others
            error = SimulationError(f"{type(e).__name__}: {e}", self._t)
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
        if reason is not None:
            run_meta["engine_reason"] = reason
        if compiled is not None:
            run_meta["engine_cache"] = str(compiled.path)
        result = recorder.result(self.diagram.aliases, run_meta, wall)
        result.error = error
        summary: dict[str, Any] | None = None
        if summarize is not None and result.t.size:
            try:
                summary = summarize(result)
            except Exception as e:  # a summary must never lose the log
                summary = {"summary_error": f"{type(e).__name__}: {e}"}
            result.summary = summary
        for s in opened[1:]:
            s.close(summary, None if error is None else str(error))
        if error is not None:
            error.result = result  # type: ignore[attr-defined]
            raise error
        return result

    _t = 0.0

    def _record(self, sinks: Sequence[Sink], t: float) -> None:
        for s in sinks:
            s.write(t, self.S)

    def _check(self, t: float, X: np.ndarray) -> None:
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

    def _run_rk4(self, sinks: Sequence[Sink], progress: Callable[[float], None] | None) -> None:
        opt, Xe = self.opt, self.Xe
        h = opt.dt
        X = self.X0.copy()
        n = opt.n_steps
        tick = max(1, n // 200)
        self._initialize(X)
        for k in range(n):
            self._rk4_step(k, X, sinks)
            if progress is not None and k % tick == 0:
                progress(self._t)
        t = opt.t_start + n * h
        self._t = t
        Xe[:] = X
        self._eval(t, True, n)
        if opt.check_finite:
            self._check(t, X)
        if n % opt.log_every == 0:
            self._record(sinks, t)
        self.X_final = X
        if progress is not None:
            progress(t)

    def _rk4_step(self, k: int, X: np.ndarray, sinks: Sequence[Sink]) -> None:
        """Step k of the RK4 loop: X (the state at its start) becomes the state at its end."""
        opt, Xe, K = self.opt, self.Xe, self.K
        h = opt.dt
        t = opt.t_start + k * h
        self._t = t
        Xe[:] = X
        self._eval(t, True, k)
        if opt.check_finite:
            self._check(t, X)
        if k % opt.log_every == 0:
            self._record(sinks, t)
        self._derivs(t, K[0])
        self._advance_held(t, k)
        np.multiply(K[0], 0.5 * h, out=Xe); Xe += X
        self._eval(t + 0.5 * h, False, k)
        self._derivs(t + 0.5 * h, K[1])
        np.multiply(K[1], 0.5 * h, out=Xe); Xe += X
        self._eval(t + 0.5 * h, False, k)
        self._derivs(t + 0.5 * h, K[2])
        np.multiply(K[2], h, out=Xe); Xe += X
        self._eval(t + h, False, k)
        self._derivs(t + h, K[3])
        K[1] += K[2]
        K[1] *= 2.0
        K[0] += K[1]
        K[0] += K[3]
        X += (h / 6.0) * K[0]

    def _run_ivp(self, sinks: Sequence[Sink], progress: Callable[[float], None] | None) -> None:
        from scipy.integrate import solve_ivp

        opt, Xe = self.opt, self.Xe
        h = opt.dt
        n = opt.n_steps
        X = self.X0.copy()
        kbuf = np.zeros_like(X)
        self._initialize(X)
        # With held blocks the run is cut into segments of one step (their hits lie on the
        # grid); otherwise one segment covers the whole run and the solver picks its steps.
        seg = 1 if self.held else n

        def f(t: float, x: np.ndarray) -> np.ndarray:
            Xe[:] = x
            self._eval(t, False, -1)
            self._derivs(t, kbuf)
            return kbuf.copy()

        k = 0
        while k < n:
            k1 = min(n, k + seg)
            t0, t1 = opt.t_start + k * h, opt.t_start + k1 * h
            self._t = t0
            Xe[:] = X
            self._eval(t0, True, k)
            if opt.check_finite:
                self._check(t0, X)
            self._advance_held(t0, k)
            log_steps = [j for j in range(k, k1) if j % opt.log_every == 0]
            if X.size:
                sol = solve_ivp(f, (t0, t1), X, method=opt.ivp_method, rtol=opt.rtol, atol=opt.atol,
                                max_step=opt.max_step, t_eval=[opt.t_start + j * h for j in log_steps] + [t1],
                                dense_output=False)
                if sol.status < 0:
                    raise SimulationError(f"solve_ivp failed: {sol.message}", t0)
                Ys = sol.y
            else:
                Ys = np.zeros((0, len(log_steps) + 1))
            for i, j in enumerate(log_steps):
                tj = opt.t_start + j * h
                Xe[:] = Ys[:, i]
                self._eval(tj, False, j)  # held outputs keep the values of their hit above
                self._record(sinks, tj)
            X = Ys[:, -1].copy()
            if opt.check_finite and not np.isfinite(X).all():
                self._check(t1, X)
            if progress is not None:
                progress(t1)
            k = k1
        t = opt.t_start + n * h
        Xe[:] = X
        self._eval(t, True, n)
        if n % opt.log_every == 0:
            self._record(sinks, t)
        self.X_final = X


def _block_failure(s: _Slot, what: str, t: float, e: Exception) -> SimulationError:
    """The SimulationError for block ``s`` failing in ``what`` (output/derivatives/update)."""
    if isinstance(e, SimulationError):
        return _located(e, s.path, t)
    how = f"{type(s.block).__name__}.{what}" if what != "update" else type(s.block).__name__
    tail = " at its sample hit" if what == "update" else ""
    out = SimulationError(f"block {s.path!r} ({how}) failed{tail}: {type(e).__name__}: {e}", t)
    out.__cause__ = e
    return out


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
    return v.reshape(()) if q.shape == () else v
