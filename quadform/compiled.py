"""The compiled fast path: the whole fixed-step loop of a diagram generated as one numba function.

When a block of a diagram provides a ``Kernel`` (``Block.kernel()``, see ``quadform.kernel``)
and the solver is ``rk4``, ``Simulator.run`` hands the run to this module (``solver: {engine:
auto}``, the default; ``engine: python`` forces the interpreted path, ``engine: compiled`` makes
a diagram that cannot compile an error). Blocks without a (complete) kernel -- a user's own
Python block -- are called from the generated loop (``PyCalls``: a C callback into their Python
methods, on the same buffers, as the Python path calls them), the rest runs compiled; the run's
``meta["engine_python_blocks"]`` names them. What happens:

1. **Plan.** Every block gets fixed slices of the engine's buffers: its inputs are views of the
   signal buffer ``S`` (a float for a scalar port), its outputs views of ``S``, its state a view
   of ``Xe`` (continuous) or ``XD`` (discrete / sampled), its derivative a view of ``D``. Slot
   kinds: ``continuous``, ``discrete``, ``sampled`` and ``cosim`` (a ``CoSimBlock`` with a kernel:
   ``output`` at its hits, ``do_step(t, period * h, u...)`` at its hits right after the stage-0
   derivatives, in evaluation order among the discrete updates -- as
   ``Simulator.advance_held``).
2. **Generate.** Python source for one function ``chunk(k0, k1, ...)`` that runs steps k0..k1-1
   exactly as the Python integrator ``quadform.integrators.FixedStep`` does -- the stages of the
   run's Butcher tableau (``Tableau``: RK4), emitted from its coefficients and its combination
   in the same evaluation order, held (discrete / sampled) blocks at their hits and their updates
   (a sampled block's update: one step of the same tableau), the non-finite check, logging into a
   preallocated array -- calling the blocks' kernels with those slices (a source -- no inputs, no
   state -- is not called in a stage that has the time of the stage before it, RK4's third).
   Fused kernels (``Kernel.fused``: outputs and
   dx/dt in one call, e.g. the proposed controller) are called once per stage. How a kernel is
   called (``solver.kernels``): ``by_address`` (the default) through its trampoline, compiled and
   cached once per (kernel, argument layout) apart from any diagram (``quadform.kernelcache``),
   at an address the loop receives with a table of its array arguments (``quadform.kcall``); the
   loop's own compile then includes no kernel. ``inline``: the kernels compiled into the loop.
   Either way the function has one ``return`` (``_single_exit``: numba releases every live
   array at each return, which made most of the loop's LLVM IR). Consecutive calls by address
   are rows of a schedule (``quadform.schedule``: which trampoline, which table entries -- views
   and scalar inputs alike -- and which pinned parameters), one ``kcall`` for all of them: the
   source depends on the tableau and the kinds of calls (held blocks, events, Python blocks,
   kernels compiled into the loop), not on which blocks there are, how many, their order or
   slices (Sections IV-A and IV-B, a third follower: one source), and never on parameter
   values, which are passed in (pinned, or as a tuple): a sweep reuses one compiled function.
3. **Cache.** The source is written to ``$QUADFORM_CACHE`` (default ``~/.cache/quadform``) as
   ``qf_<hash>.py``, the hash covering the source, the source files of every module with kernels,
   and the numba / numpy / Python versions; numba keeps its machine code next to it
   (``__pycache__``, the index stamped with that hash: ``kernelcache.cache_for``), so a second
   process loads it instead of compiling, and a wheel may ship it (``quadform.precompile``). A
   cold run compiles the loop and the trampolines it misses side by side with a helper process
   where that is worth it (``quadform.compilejobs``). A run that had numba also writes a *run
   image* of the loop's and the trampolines' machine code, which the next process loads with
   llvmlite alone, without importing numba (``quadform.runimage``; the plan's parameter types
   then come from ``quadform.paramtypes``' memo).
4. **Run in chunks** of ``CHUNK_SECONDS`` of simulation time: between chunks the logged rows go
   to the sinks (the in-memory recorder, MCAP...), the progress callback moves and a SIGINT
   (which numba code does not see) stops the run; a SIGKILL leaves what the sinks had flushed.
5. **Errors.** A kernel that cannot produce a value returns a nonzero status; the chunk stops
   at once and the engine calls that block's Python method with the very inputs the kernel saw
   (the buffers are shared; ``Simulator.replay``), which raises the block's own ``SimulationError`` -- the same message,
   time and partial result as the Python path. A non-finite value is found at the next step start
   (as in Python); the engine then replays the previous step in Python from a backup, so that a
   block that *raises* in Python (``math domain error``, division by zero) where numba only gives
   inf/NaN produces the Python path's error; otherwise the non-finite check names the state.
6. **Termination.** An ``update`` / ``do_step`` kernel returning ``quadform.kernel.TERMINATE``
   (the block recorded a request to end the run) lets the loop finish that step and return;
   the engine calls the block's Python method, which raises the recorded
   ``quadform.errors.Terminated`` without stepping again, and then ends the run where the
   Python path does (``quadform.integrators``: at t_k, or after running on to the last grid
   point <= the requested time).

Arithmetic: kernels are the functions the blocks' Python methods call, compiled without
``fastmath`` (no FMA contraction, IEEE semantics), and the loop reproduces the Python engine's
expressions operation by operation, so both paths normally give the same bits.

Buffers: the chunk's arrays are *borrowed* (``quadform.borrow``: no reference counting, which
otherwise costs about a third of the run). Model Exchange FMUs compile too: their kernel calls
the FMU's C functions by address (``quadform.fmu.kernel``, ``quadform.ccall``).

The driver knows the simulator only through its public stepping API (``initialize``,
``evaluate``, ``check``, ``replay``, ``time``; the ``System`` protocol of
``quadform.integrators``) and its buffer layout (``Target`` below); this module does not import
``quadform.simulator``.

Known limits: a diagram without any kernel, ``solve_ivp`` and runs with a boundary hook
(``Integrator.on_boundary``) run in Python (``meta["engine"] = "python"``, ``meta["engine_reason"]``);
a Python call from the loop costs about 3 us on top of the block's own method (tools/bench_mixed.py). If Python
raises in stage 0 of a step without any non-finite value reaching the state or a signal, the
compiled path can log that step's row where Python does not. With co-simulation blocks the
previous step is not replayed after a non-finite value (their doStep cannot be repeated): the
non-finite check names the value even where a native block would have raised in Python.
"""
from __future__ import annotations

import hashlib
import importlib.util
import inspect
import os
import re
import sys
import threading
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Protocol, Sequence

import numpy as np

from . import argtypes, kernelcache, lazyenv, paramtypes, runimage, typingmemo, versions
from .block import Block, CoSimBlock
from .compilejobs import compile_all
from .diagram import BuiltDiagram
from .errors import SimulationError, Terminated
from .handover import Handover, deliver
from .integrators import FixedStep, Integrator, Sink, System, Tableau, earliest, grid_index
from .kernel import BEFORE_COMPILE, EVENT_REQUESTED, JITABLE, TERMINATE, Kernel, check_kernel
from .kernelcache import cache_for, can_call_by_address, load_cached, type_tag, write_source
from .result import SignalInfo
from .sampled import SampledBlock
from .schedule import Call, Schedule

#: simulation time run per call of the compiled function (sinks get rows between calls). The
#: results and the log's bytes do not depend on it; 2 s (Section IV-A: ~16 ms of computing, 200
#: logged rows) leaves the delivery thread a chunk long enough to hide a chunk's rows behind,
#: and 10 hand-overs a run instead of 40 (each costs the driver a GIL hand-back).
CHUNK_SECONDS = 2.0
#: with a delivery thread and a sink whose rows cost (``Sink.taper``: the MCAP log), the chunks
#: taper towards the end of the run: a chunk is at most a third of what is left (never under
#: CHUNK_SECONDS / TAPER_FLOOR). The last chunk's rows are delivered after the loop, on the
#: run's critical path, so that last chunk is kept short; each chunk's rows still hide behind
#: the next chunk, two thirds as long. Section IV-A logged: the waits for the delivery thread
#: went from ~12 ms to ~4 ms a run, for 8 more hand-overs (~0.5 ms: not worth it for the
#: in-memory recorder alone).
TAPER_FLOOR = 32
#: hand a chunk's logged rows to the sinks in a thread while the next chunk runs (quadform.handover)
OVERLAP_SINKS = True


def _nothing() -> None:
    pass


#: status of the chunk (info[0]): an event at grid point info[1] (``quadform.events``)
EVENT = -3
#: status of a Python call from the loop (``PyCalls``) whose method raised (kept in ``PyCalls.error``)
PY_FAILED = 1
#: what a Python call from the loop does (its argument ``what``; info[5] of a failure)
PY_WHAT = ("output", "derivatives", "update", "", "indicators", "step_completed")
#: bump when the generated code changes meaning (part of the cache key)
GENERATOR_VERSION = 12

_lock = threading.Lock()
_registered: set[int] = set()
_loaded: dict[str, Callable] = {}


def cache_dir() -> Path:
    """Where generated sources and numba's machine code live: ``$QUADFORM_CACHE`` or ``~/.cache/quadform``."""
    env = os.environ.get("QUADFORM_CACHE")
    if env:
        return Path(env).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "quadform"


def numba_available() -> str | None:
    """None if numba is installed, else the reason. Not imported here: a warm run may need none
    (``quadform.runimage``); a numba that fails to import fails ``CompiledRun``, which the
    engine choice reports (``Simulator.run``: "compilation failed: ImportError ...")."""
    if "numba" in sys.modules:
        return None
    for name in ("numba", "llvmlite"):
        try:
            if importlib.util.find_spec(name) is None:
                return f"{name} is not installed"
        except (ImportError, ValueError) as e:  # pragma: no cover - numba is a dependency
            return f"{name} is not importable ({type(e).__name__}: {e})"
    return None


# -- planning -------------------------------------------------------------------------------
class SlotLike(Protocol):
    """A block's place in the engine's buffers (``quadform.simulator.Slot``)."""

    index: int
    path: str
    block: Block
    out: list[slice]
    xs: slice
    period: int


class Target(System, Protocol):
    """What the compiled driver needs of the engine: the stepping API and the buffer layout.

    ``quadform.simulator.Simulator`` is one: blocks in evaluation order (``slots``), the signal
    layout (``signals``), the buffers (``S``, ``XD``; ``X0``, ``Xe`` of ``System``), the
    Python-path integrator of the run and ``replay`` (a block's own error for a failed kernel).
    """

    diagram: BuiltDiagram
    slots: Sequence[SlotLike]
    signals: Sequence[SignalInfo]
    S: np.ndarray
    XD: np.ndarray
    integrator: Integrator
    events: Any  # quadform.events.EventEngine | None

    def replay(self, index: int, what: str, t: float) -> SimulationError | None: ...


@dataclass
class _Slot:
    index: int
    path: str
    block: Block
    kernel: Kernel
    kind: str  # continuous | discrete | sampled | cosim
    ins: list[str] = field(default_factory=list)  # argument expressions
    in_kinds: str = ""  # per input: f (a scalar port: a float) or a (a vector port: a view)
    outs: list[str] = field(default_factory=list)  # names of output views
    x: str = ""  # name of the state view
    d: str = ""  # name of the derivative view (continuous with states)
    period: int = 0
    fused_in_eval: bool = True  # a fused kernel's dx taken from its eval call
    n_states: int = 0
    sample_time: float = 0.0
    py: str = ""  # why the block runs as Python calls from the loop ("": it has a kernel)


def kernel_of(block: Block, path: str | None = None) -> tuple[Kernel | None, str, str | None]:
    """(kernel, kind, reason it cannot compile); BuildError if the kernel breaks its contract.

    A sampled block's kernel is its inner block's (``SampledBlock.kernel``); the loop generates
    its update.
    """
    try:
        k = block.kernel()
    except Exception as e:
        return None, "", f"kernel() failed: {type(e).__name__}: {e}"
    if k is None:
        return None, "", "is a co-simulation block without a kernel" if isinstance(block, CoSimBlock) else "has no kernel"
    check_kernel(block, k, path)
    if isinstance(block, CoSimBlock):
        if k.output is None or k.do_step is None:
            return None, "", "has an incomplete kernel (co-simulation block without output or do_step)"
        return k, "cosim", None
    if isinstance(block, SampledBlock):
        if k.output is None or (block.n_states and k.derivatives is None and not k.fused):
            return None, "", "has an incomplete kernel (sampled block without derivatives)"
        return k, "sampled", None
    if k.output is None:
        return None, "", "has an incomplete kernel (no output function)"
    if block.n_indicators and k.indicators is None:
        return None, "", "has zero-crossing functions but its kernel has no indicators function"
    if block.needs_step_completed and k.step_completed is None:
        return None, "", "needs step_completed but its kernel has no step_completed function"
    if block.is_discrete:
        if block.n_states and k.update is None:
            return None, "", "has an incomplete kernel (discrete block without update)"
        return k, "discrete", None
    if block.n_states and k.derivatives is None and not k.fused:
        return None, "", "has an incomplete kernel (no derivatives)"
    return k, "continuous", None


def why_not(sim: Target) -> str | None:
    """The reason this run cannot use the compiled path, or None if it can."""
    integ = sim.integrator
    if integ.tableau is None:
        return f"solver method {sim.opt.method!r} runs in Python (the compiled path is fixed-step, rk4, only)"
    if integ.on_boundary is not None:
        return "a boundary hook (Integrator.on_boundary) runs in Python"
    if all(kernel_of(b, path)[2] is not None for path, b in sim.diagram.blocks):
        return "no block has a kernel (nothing to compile)"
    return numba_available()


def python_blocks(sim: Target) -> dict[str, str]:
    """The blocks of a compiled run that run as Python calls from the loop: path -> why."""
    out = {}
    for path, b in sim.diagram.blocks:
        _, _, reason = kernel_of(b, path)
        if reason is not None:
            out[path] = f"{type(b).__name__} {reason}"
    return out


class Plan:
    """The slices and the generated source of one diagram (see the module docstring)."""

    def __init__(self, sim: Target) -> None:
        self.sim = sim
        tableau = sim.integrator.tableau
        assert tableau is not None, "the compiled path needs a fixed-step integrator"
        self.tableau: Tableau = tableau
        offsets = {s.path: s.slice for s in sim.signals}
        views: dict[tuple[str, int, int], str] = {}
        self.view_lines: list[str] = []
        self.view_of: dict[str, tuple[str, int, int]] = {}  # view name -> (buffer, start, stop)
        #: a scalar input's expression -> its index in S (a call by address reads it through the table)
        self.scalar_of: dict[str, int] = {}

        def view(buf: str, sl: slice) -> str:
            key = (buf, sl.start, sl.stop)
            if key not in views:
                name = f"{buf.lower()}_{sl.start}_{sl.stop}"
                views[key] = name
                self.view_of[name] = key
                self.view_lines.append(f"    {name} = {buf}[{sl.start}:{sl.stop}]")
            return views[key]

        self.slots: list[_Slot] = []
        order = {path: i for i, (path, _) in enumerate(sim.diagram.blocks)}
        for i, s in enumerate(sim.slots):
            k, kind, reason = kernel_of(s.block, s.path)
            if k is None or reason is not None:  # a Python call from the loop (PyCalls)
                k = Kernel(params=())
                kind = "sampled" if isinstance(s.block, SampledBlock) else s.kind
            slot = _Slot(i, s.path, s.block, k, kind, period=s.period, n_states=s.block.n_states, py=reason or "")
            for q in s.block.inputs:
                src = sim.diagram.drivers[f"{s.path}.{q.name}"]
                sl = offsets[src]
                if q.shape == ():
                    slot.ins.append(f"S[{sl.start}]")
                    self.scalar_of[slot.ins[-1]] = sl.start
                else:
                    slot.ins.append(view("S", sl))
                slot.in_kinds += "f" if q.shape == () else "a"
                if k.fused and order[src.rsplit(".", 1)[0]] >= i:
                    slot.fused_in_eval = False  # an input changes after this block's call
            slot.outs = [view("S", sl) for sl in s.out]
            if kind in ("continuous", "cosim"):  # cosim: no state (an empty view)
                slot.x = view("Xe", s.xs)
                if kind == "continuous" and s.block.n_states:
                    slot.d = view("D", s.xs)
            else:
                slot.x = view("XD", s.xs)
                if kind == "sampled":
                    slot.sample_time = float(s.block.sample_time)
            self.slots.append(slot)
        self.source = self._generate()

    # -- code generation ------------------------------------------------------------------
    def _generate(self) -> str:
        L: list[str] = []
        kern_names: dict[tuple[int, str], str] = {}
        for s in self.slots:
            for what in ("output", "derivatives", "update", "do_step", "indicators", "step_completed"):
                if getattr(s.kernel, what) is not None:
                    kern_names[(s.index, what)] = f"K{s.index}_{what[:3]}"
        # solver.kernels = by_address: kernels with a source file are called by address (compiled
        # and cached on their own: quadform.kernelcache, quadform.kcall); the others -- all of them
        # with solver.kernels = inline -- are compiled into the loop
        linked = self.sim.opt.kernels == "by_address"

        def by_address(fn: Callable) -> bool:
            return linked and can_call_by_address(fn)

        self.linked = linked
        #: the trampolines the loop calls by address: (kernel, layout, the trampoline's argument
        #: types by name, the parameters' type if pinned -- quadform.pinned -- else None; types
        #: as quadform.paramtypes.ParamType, numba's own from numba_calls), and the slot of each
        self.addr_calls: list[tuple[Callable, str, tuple, Any]] = []
        self.addr_slots: list[int] = []
        addr_index: dict[tuple[Callable, str, tuple, Any], int] = {}
        #: the slots whose parameters the loop passes by value (in P: an inlined kernel, or a type
        #: quadform.pinned does not write) / pinned, by their type (their address in PA)
        self.by_value: set[int] = set()
        self.pinned: dict[int, paramtypes.ParamType] = {}
        #: the views the trampolines read, two int64 each in the run's table: (buffer, start, length)
        self.table: list[tuple[str, int, int]] = []
        self.kernel_globals = {name: getattr(self.slots[i].kernel, what) for (i, what), name in kern_names.items()
                               if not by_address(getattr(self.slots[i].kernel, what))}
        P = lambda s: f"P{s.index}"  # noqa: E731
        ptypes: dict[int, Any] = {}

        def resolve(s: _Slot, what: str, args: Sequence[str], kinds: str) -> tuple:
            """Kernel ``what`` of ``s`` called by address: its trampoline registered, its views put
            in the table; (index in A, type tag, floats, first table entry, last argument, code)."""
            fn = getattr(s.kernel, what)
            if s.index not in ptypes:  # numba's type of them, from quadform.paramtypes' memo if it has it
                ptypes[s.index] = paramtypes.of(_freeze(s.kernel.params))
            ptype = ptypes[s.index] if ptypes[s.index].packable else None
            # the trampoline (quadform.kernelcache.trampoline) takes the floats, the address of this
            # call's entries in the table (each array argument: a view of a buffer) and P
            layout, floats, first = "", [], len(self.table)
            for a, c in zip(args, kinds):
                if c == "f" and a in self.scalar_of:  # a scalar input, read through the table (s)
                    layout += "s"
                    self.table.append(("S", self.scalar_of[a], 1))
                elif c == "f":  # the time (or a step's length)
                    layout += "f"
                    floats.append(a)
                elif c == "P":
                    layout += "P"
                else:
                    buf, start, stop = self.view_of[a]  # every array is a view (scratch ones of W)
                    layout += "v"
                    self.table.append((buf, start, stop - start))
            # the trampoline's argument types by name (numba's str of them: what type_tag hashes;
            # numba_calls gives the types themselves)
            if ptype is None:  # P[index] passed by value
                self.by_value.add(s.index)
                tys = (*["float64"] * len(floats), "int64", ptypes[s.index])
                last, code = str(s.index), "ip"
            else:  # the address of the pinned parameters
                self.pinned[s.index] = ptype
                tys = (*["float64"] * len(floats), "int64", "int64")
                last, code = f"PA[{s.index}]", "ii"
            key = (fn, layout, tys, ptype)
            if key not in addr_index:
                addr_index[key] = len(self.addr_calls)
                self.addr_calls.append(key)
                self.addr_slots.append(s.index)
            return addr_index[key], type_tag(tys), floats, first, last, code

        def kcall_source(r: tuple) -> str:
            ai, tag, floats, first, last, code = r
            return (f"kcall(A[{ai}], {tag!r}, {'f' * len(floats) + code!r}, P, "
                    f"{''.join(f + ', ' for f in floats)}Ta + {16 * first}, {last})")

        def invoke(s: _Slot, what: str, args: Sequence[str], kinds: str) -> str:
            """The call of kernel ``what`` of ``s``; ``kinds``: per argument, f (a float), a (an array), P."""
            if not by_address(getattr(s.kernel, what)):
                self.by_value.add(s.index)
                return f"{kern_names[(s.index, what)]}({', '.join(args)})"
            return kcall_source(resolve(s, what, args, kinds))

        def call(s: _Slot, what: str, x: str, outs: Sequence[str], tvar: str = "ts") -> str:
            if s.py:  # the block's Python method, called back (PyCalls)
                return f"ccall(pycb, ({s.index}, {PY_WHAT.index(what)}, {tvar}))  # Python"
            args = [tvar, x, *s.ins, P(s), *outs]
            kinds = "fa" + s.in_kinds + "P" + "a" * len(outs)
            return invoke(s, what, args, kinds)

        def fail(ind: str, s: _Slot, what: int) -> list[str]:
            return [f"{ind}if st_ != 0:",
                    f"{ind}    fidx_ = {s.index}; fwhat_ = {what}  # info written at the end (_single_exit)",
                    f"{ind}    return"]

        #: the calls by address of runs of consecutive blocks, as rows of SC (quadform.schedule)
        schedule = self.schedule = Schedule()
        repeat = [st for st in range(1, self.tableau.stages) if self.tableau.c[st] == self.tableau.c[st - 1]]

        def phase(items: Sequence[tuple], ind: str, fwhat: int) -> list[str]:
            """The calls ``items`` -- (slot, kernel name, state view, output views, condition,
            note, skip) -- in order: each run of calls by address of the schedule's form (the
            time, the table, pinned parameters) one loop over a run of the schedule, the others
            a line each (under ``condition``; ``skip``: the schedule's form of it, a source's)."""
            out: list[str] = []
            run: list[Call] = []

            def flush() -> None:
                if run:
                    out.extend(schedule.source(run, ind, fwhat, repeat))
                    run.clear()

            for s, what, x, outs, cond, note, skip in items:
                if not s.py and by_address(getattr(s.kernel, what)) and (not cond or skip):
                    r = resolve(s, what, ["ts", x, *s.ins, P(s), *outs], "fa" + s.in_kinds + "P" + "a" * len(outs))
                    ai, tag, floats, first, _, code = r
                    if code == "ii" and floats == ["ts"]:  # (scalar inputs go through the table)
                        run.append(Call(addr=ai, tag=tag, table=16 * first, params=s.index, slot=s.index, path=s.path,
                                        skip=skip))
                        continue
                    text = kcall_source(r)
                else:
                    text = call(s, what, x, outs)
                flush()
                tail = f"  # {note}" if note else ""
                if cond:
                    out += [f"{ind}{cond}{tail}", f"{ind}    st_ = {text}"] + fail(ind + "    ", s, fwhat)
                else:
                    out += [f"{ind}st_ = {text}{tail}"] + fail(ind, s, fwhat)
            flush()
            return out

        bufs = "X, Xe, XD, S, K, D, Xb, XDb, Sb, LOG, LOGT, info, Z, Zp, ev, P, A, PA, W, SC, SR"
        # P is borrowed where the loop takes its parameters out (inlined kernels); the trampolines
        # get P itself (quadform.kcall: a plain argument, nothing counted) or, where the block's
        # parameters are pinned, their address PA[index] (quadform.pinned; P holds () for them)
        bufs_b = bufs if not linked else bufs.replace(" P,", "")
        head = ["import math", "import numpy as np", "import numba", "from quadform.borrow import borrowed",
                "from quadform.ccall import ccall", "from quadform.kcall import kcall", "",
                "", "@numba.njit(error_model='numpy', nogil=True)  # cached by quadform.compiled.load",
                f"def chunk(k0, k1, n, t0, h, log_every, check, {bufs}, pycb, Ta):",
                "    # pycb: the address of the Python calls of the blocks without kernels (quadform.compiled.PyCalls)",
                "    # A: the addresses of the kernels called by address (quadform.kernelcache), Ta: the address of",
                "    # the table of their array arguments, W: scratch arrays they write, SC / SR: the rows and runs of",
                "    # the schedule of those calls (quadform.schedule)",
                f"    # generated by quadform.compiled: one {self.tableau.name} run of a fixed diagram (do not edit)",
                f"    {bufs_b} = borrowed(({bufs_b}))  # no reference counting (quadform.borrow)"]
        L += head
        for s in self.slots:
            L.append(f"    P{s.index} = P[{s.index}]  # {s.path} ({type(s.block).__name__})")
        L += self.view_lines
        scratch: list[str] = []
        self.scratch_size = 0

        def array(name: str, n: int) -> str:
            """A scratch array: a view of W when kernels are called by address (their table
            points into it), else allocated once per call of the function."""
            if not self.linked:
                return f"    {name} = np.empty({n})"
            self.view_of[name] = ("W", self.scratch_size, self.scratch_size + n)
            self.scratch_size += n
            return f"    {name} = W[{self.scratch_size - n}:{self.scratch_size}]"

        for s in self.slots:
            if s.py:
                continue
            if s.kernel.fused:
                if s.kind == "continuous" and s.n_states and s.fused_in_eval:
                    pass
                else:  # dx of a fused kernel not wanted (held) or wanted in the derivatives pass
                    scratch.append(array(f"dxs{s.index}", max(s.n_states, 0)))
                if not s.fused_in_eval or s.kind == "sampled":
                    scratch += [array(f"ys{s.index}_{j}", s.block.outputs[j].size) for j in range(len(s.outs))]
            if s.kind in ("discrete", "sampled") and s.n_states:
                scratch.append(array(f"xn{s.index}", s.n_states))
            if s.kind == "sampled" and s.n_states:
                scratch += [array(f"q{s.index}_{j}", s.n_states) for j in range(self.tableau.stages)]
                scratch.append(array(f"xt{s.index}", s.n_states))
        L += scratch
        tab = self.tableau
        L += ["    nx = X.shape[0]", "    nxd = XD.shape[0]", "    ns = S.shape[0]", "    nz = Z.shape[0]"]
        L += [f"    {name} = {a!r} * h" for name, a in self._coefficients()]
        L += [f"    hw = h / {float(tab.denominator)!r}",
              "    nrow = 0",
              "    stop_ = False  # the chunk ends early (info[0] says why)",
              "    fidx_ = -1  # a block's kernel returned status st_ (its index; fwhat_: in what call)",
              "    fwhat_ = 0",
              "    k = k0",
              "    st = 0", "    st_ = 0", "    term_ = -1  # the first block whose update / do_step asked to end the run",
              "    for k in range(k0, k1):",
              "        t = t0 + k * h",
              f"        for st in range({tab.stages}):  # the stages of tableau {tab.name} (quadform.integrators)"]
        L += self._stage_lines()
        L += [
              "            # -- outputs, in evaluation order (held blocks at their hits only)"]
        I = " " * 12
        items = []
        for s in self.slots:
            if s.kind == "continuous":
                outs = list(s.outs)
                if s.kernel.fused:
                    outs.append(s.d if (s.n_states and s.fused_in_eval) else f"dxs{s.index}")
                source = not s.block.inputs and not s.n_states and not s.kernel.fused and repeat and not s.py
                # a pure function of t (a source): a stage at the time of the stage before it
                # (RK4's third) finds its values already there (nothing else writes them)
                cond = f"if {' and '.join(f'st != {st}' for st in repeat)}:" if source else ""
                items.append((s, "output", s.x, outs, cond, s.path, bool(source)))
            else:
                outs = list(s.outs)
                if s.kernel.fused:
                    outs.append(f"dxs{s.index}")
                items.append((s, "output", s.x, outs, f"if st == 0 and k % {s.period} == 0:", s.path, False))
        L += phase(items, I, 0)
        held_out = [sl for s in self.slots if s.kind != "continuous" for sl in self.sim.slots[s.index].out]
        L += [f"{I}if st == 0:",
              f"{I}    if check:  # 0 * x is NaN exactly when x is inf or NaN",
              f"{I}        acc = 0.0",
              f"{I}        for i in range(nx):",
              f"{I}            acc += 0.0 * X[i]",
              f"{I}        for i in range(ns):",
              f"{I}            acc += 0.0 * S[i]",
              f"{I}        for i in range(nxd):",
              f"{I}            acc += 0.0 * XD[i]",
              f"{I}        if acc != acc:",
              f"{I}            info[0] = -1; info[1] = k; info[2] = 0; info[3] = -1; info[4] = nrow; info[5] = 3",
              f"{I}            return",
              *self._event_lines(I + "    ", call, fail, phase),
              f"{I}    for i in range(nx):  # backup of the step's start, for the replay of a failure",
              f"{I}        Xb[i] = X[i]",
              f"{I}    for i in range(nxd):",
              f"{I}        XDb[i] = XD[i]"]
        for sl in held_out:  # held outputs (the others are recomputed by a replay)
            L += [f"{I}    for i in range({sl.start}, {sl.stop}):", f"{I}        Sb[i] = S[i]"]
        L += [
              f"{I}    if k % log_every == 0:",
              f"{I}        LOGT[nrow] = t",
              f"{I}        for i in range(ns):",
              f"{I}            LOG[nrow, i] = S[i]",
              f"{I}        nrow += 1",
              f"{I}    if k == n:",
              f"{I}        info[0] = 0; info[1] = k + 1; info[4] = nrow",
              f"{I}        return",
              f"{I}# -- derivatives"]
        items = []
        for s in self.slots:
            if s.kind != "continuous" or not s.n_states:
                continue
            if s.kernel.fused:  # (never a Python block's)
                if s.fused_in_eval:
                    continue
                outs = [f"ys{s.index}_{j}" for j in range(len(s.outs))] + [s.d]
                items.append((s, "output", s.x, outs, "", f"{s.path} (fused, inputs change after its output)", False))
            else:
                items.append((s, "derivatives", s.x, [s.d], "", s.path, False))
        L += phase(items, I, 1)
        L += [f"{I}for i in range(nx):", f"{I}    K[st, i] = D[i]"]
        held = [s for s in self.slots if (s.kind in ("discrete", "sampled") and s.n_states) or s.kind == "cosim"
                or (s.py and s.kind != "continuous")]  # a Python block's update is called as in Python
        if held:
            L.append(f"{I}if st == 0:  # -- discrete updates and co-simulation steps at the hits")
            for s in held:
                J = I + "        "
                L.append(f"{I}    if k % {s.period} == 0:  # {s.path}")
                if s.py:  # update / do_step in Python; TERMINATE: the block asks to end the run
                    L += [f"{J}st_ = {call(s, 'update', s.x, [])}",
                          f"{J}if st_ == {TERMINATE}:",
                          f"{J}    if term_ < 0:",
                          f"{J}        term_ = {s.index}"]
                    L += [f"{J}elif st_ != 0:",
                          f"{J}    fidx_ = {s.index}; fwhat_ = 2",
                          f"{J}    return"]
                    continue
                if s.kind == "cosim":
                    args = ["ts", f"{s.period} * h", *s.ins, P(s)]
                    kinds = "ff" + s.in_kinds + "P"
                    L += [f"{J}st_ = {invoke(s, 'do_step', args, kinds)}",
                          f"{J}if st_ == {TERMINATE}:  # asks to end the run: finish the step, then return",
                          f"{J}    if term_ < 0:",
                          f"{J}        term_ = {s.index}",
                          f"{J}elif st_ != 0:",
                          f"{J}    fidx_ = {s.index}; fwhat_ = 2",
                          f"{J}    return"]
                    continue
                if s.kind == "discrete":  # TERMINATE: the state stays (as when update raises in Python)
                    L += [f"{J}st_ = {call(s, 'update', s.x, [f'xn{s.index}'])}",
                          f"{J}if st_ == {TERMINATE}:",
                          f"{J}    if term_ < 0:",
                          f"{J}        term_ = {s.index}",
                          f"{J}else:"]
                    L += fail(J + "    ", s, 2)
                    L += [f"{J}    for i in range({s.n_states}):", f"{J}        {s.x}[i] = xn{s.index}[i]"]
                    continue
                L += self._sampled_update(s, J, call, fail)
                L += [f"{J}for i in range({s.n_states}):", f"{J}    {s.x}[i] = xn{s.index}[i]"]
        L += ["        if stop_:  # a return from the stage loop (_single_exit)",
              "            break",
              "        for i in range(nx):",
              f"            X[i] += hw * {tab.combination_source(lambda j: f'K[{j}, i]')}",
              "        if term_ >= 0:",
              f"            info[0] = {TERMINATE}; info[1] = k; info[3] = term_; info[4] = nrow",
              "            return",
              "    if not stop_:",
              "        info[0] = 0; info[1] = k1; info[4] = nrow",
              "    elif fidx_ >= 0:  # one place writes a failure's info (each failure site: two numbers)",
              "        info[0] = st_; info[1] = k; info[2] = st; info[3] = fidx_; info[4] = nrow; info[5] = fwhat_",
              ""]
        return "\n".join(_single_exit(_unused_removed(L, {*self.view_of, *(f"P{s.index}" for s in self.slots)}))) + "\n"

    def _event_lines(self, I: str, call: Callable, fail: Callable, phase: Callable) -> list[str]:
        """Grid point k (stage 0, after the non-finite check): the event checks of quadform.events.

        Indicators into Z; a domain change against Zp (grid point k-1) or the grid point of the
        next time event (``ev[0]``) returns to Python (info[0] = EVENT, info[6] = 1); then each
        step_completed kernel, in order; one asking for an event returns (info[6] = 2, info[7]:
        its position). ``ev[1]``: the checks at k0 were made by Python (skip them).
        """
        ind = [s for s in self.slots if (s.py or s.kernel.indicators is not None) and s.block.n_indicators]
        stp = [s for s in self.slots if (s.py or s.kernel.step_completed is not None) and s.block.needs_step_completed]
        if not ind and not stp and not any(s.block.has_events for s in self.slots):
            return []
        events = self.sim.events
        assert events is not None
        L = [f"{I}if not (k == k0 and ev[1] != 0):  # -- events (quadform.events)"]
        J = I + "    "
        items = []
        for s in ind:
            sl = events.z_slices[s.index]
            z = f"z_{sl.start}_{sl.stop}"
            self.view_of[z] = ("Z", sl.start, sl.stop)
            L.append(f"{J}{z} = Z[{sl.start}:{sl.stop}]")  # (removed where only the table has it)
            items.append((s, "indicators", s.x, [z], "", s.path, False))
        L += phase(items, J, 4)
        if events.start_slots:  # indicators already <= 0 at t_start are events (Block.events_at_start)
            L += [f"{J}if k == 0:",
                  f"{J}    info[0] = {EVENT}; info[1] = k; info[4] = nrow; info[6] = 1",
                  f"{J}    return"]
        L += [f"{J}if k > 0:",
              f"{J}    cross = k == ev[0]",
              f"{J}    for i in range(nz):",
              f"{J}        if (Z[i] > 0.0) != (Zp[i] > 0.0):",
              f"{J}            cross = True",
              f"{J}    if cross:",
              f"{J}        info[0] = {EVENT}; info[1] = k; info[4] = nrow; info[6] = 1",
              f"{J}        return"]
        for pos, s in enumerate(stp):
            L.append(f"{J}st_ = {call(s, 'step_completed', s.x, [])}  # {s.path}")
            L += [f"{J}if st_ == -1:",
                  f"{J}    info[0] = {EVENT}; info[1] = k; info[4] = nrow; info[6] = 2; info[7] = {events.step_slots.index(events.sim.slots[s.index])}",
                  f"{J}    return"]
            L += fail(J, s, 5)
        L += [f"{J}for i in range(nz):", f"{J}    Zp[i] = Z[i]"]
        return L

    def _coefficients(self) -> list[tuple[str, float]]:
        """(variable name, a_sj) of every nonzero entry of A: the variable holds a_sj h."""
        return [(f"a{st}_{j}", a) for st in range(self.tableau.stages) for j, a in self.tableau.terms(st)]

    @staticmethod
    def _time(c: Any, t: str, h: str) -> str:
        """Source of t + c h (``quadform.integrators.Tableau.stage_time``)."""
        return t if c == 0 else (f"{t} + {h}" if c == 1 else f"{t} + {float(c)!r} * {h}")

    def _stage_lines(self) -> list[str]:
        """Stage st of the loop: its time ts and its state Xe = (sum_j (a_sj h) K_j) + X."""
        tab, L = self.tableau, []
        for st in range(tab.stages):
            head = "if st == 0:" if st == 0 else ("else:" if st == tab.stages - 1 else f"elif st == {st}:")
            terms = "".join(f"K[{j}, i] * a{st}_{j} + " for j, _ in tab.terms(st))
            L += [f"            {head}",
                  f"                ts = {self._time(tab.c[st], 't', 'h')}",
                  "                for i in range(nx):",
                  f"                    Xe[i] = {terms}X[i]"]
        return L

    def _sampled_update(self, s: _Slot, J: str, call: Callable, fail: Callable) -> list[str]:
        """SampledBlock.update: one step of the tableau over the sample time, inputs held."""
        tab, n, i = self.tableau, s.n_states, s.index
        fused = s.kernel.fused

        def der(x: str, q: str, tv: str) -> str:
            if fused:
                return call(s, "output", x, [f"ys{i}_{j}" for j in range(len(s.outs))] + [q], tv)
            return call(s, "derivatives", x, [q], tv)

        out = [f"{J}T = {s.sample_time!r}"]
        for st in range(tab.stages):
            x = s.x
            if tab.terms(st):
                terms = "".join(f"q{i}_{j}[ii] * ({a!r} * T) + " for j, a in tab.terms(st))
                out += [f"{J}for ii in range({n}):", f"{J}    xt{i}[ii] = {terms}{s.x}[ii]"]
                x = f"xt{i}"
            out.append(f"{J}st_ = {der(x, f'q{i}_{st}', self._time(tab.c[st], 'ts', 'T'))}")
            out += fail(J, s, 2)
        comb = tab.combination_source(lambda j: f"q{i}_{j}[ii]")
        out += [f"{J}for ii in range({n}):",
                f"{J}    xn{i}[ii] = {s.x}[ii] + T / {float(tab.denominator)!r} * {comb}"]
        return out

    # -- parameters -----------------------------------------------------------------------
    def params(self) -> tuple[tuple, np.ndarray, list[Any]]:
        """What the loop gets of the blocks' parameters, each block's frozen once: ``P`` (the
        parameters where the loop passes them by value, ``()`` elsewhere), ``PA`` (the address of
        each block's pinned parameters, 0 where not pinned) and the pinned buffers
        (``quadform.pinned.Pinned``), which the run keeps while it calls the loop."""
        frozen = [_freeze(s.kernel.params) for s in self.slots]
        # () when no block's are passed by value: the loop's argument types then do not depend on
        # the number of blocks (quadform.schedule: one compiled loop for diagrams of any size)
        P = tuple(frozen[s.index] if s.index in self.by_value else () for s in self.slots) if self.by_value else ()
        PA = np.zeros(max(1, len(self.slots)), dtype=np.int64)
        held = []
        for i, ty in sorted(self.pinned.items()):
            held.append(paramtypes.pack(frozen[i], ty))
            PA[i] = held[-1].address
        return P, PA, held

    def numba_calls(self) -> list[tuple[Callable, str, tuple, Any]]:
        """``addr_calls`` with numba's types (what the trampolines are compiled and cached for)."""
        from numba import float64, types

        named = {"float64": float64, "int64": types.int64}
        out = []
        for (fn, layout, tys, ptype), i in zip(self.addr_calls, self.addr_slots):
            ty = argtypes.typeof(_freeze(self.slots[i].kernel.params))
            if str(ty) != (ptype or tys[-1]).name:
                raise AssertionError(f"block {self.slots[i].path!r}: its parameters are of type {ty}, "
                                     f"quadform.paramtypes said {(ptype or tys[-1]).name}")
            out.append((fn, layout, tuple(named[t] if isinstance(t, str) else ty for t in tys),
                        None if ptype is None else ty))
        return out


def _unused_removed(lines: list[str], names: set[str]) -> list[str]:
    """``lines`` without the assignments ``name = ...`` of those ``names`` used nowhere else
    (views and parameters that every call takes in the call itself, ``quadform.kcall``)."""
    used: dict[str, int] = {}
    for ln in lines:
        for w in re.findall(r"[A-Za-z_][A-Za-z_0-9]*", ln.split("#", 1)[0]):
            if w in names:
                used[w] = used.get(w, 0) + 1
    return [ln for ln in lines if not ((m := re.match(r"\s*([A-Za-z_][A-Za-z_0-9]*) = ", ln))
                                       and m.group(1) in names and used.get(m.group(1), 0) == 1)]


def _single_exit(lines: list[str]) -> list[str]:
    """The generated function with one ``return`` (its end): every other ``return`` becomes
    ``stop_ = True; break`` out of the stage or step loop, the loops break on ``stop_``.

    numba releases every live array variable at each ``return``: with a few dozen early
    returns and ~150 buffer views that was ~6000 release calls, most of the function's LLVM IR,
    and LLVM's SROA pass spent most of a cold compile on them.
    """
    out: list[str] = []
    loops: list[int] = []  # indents of the enclosing for statements
    for ln in lines:
        body = ln.lstrip()
        ind = len(ln) - len(body)
        if body and not body.startswith("#"):
            while loops and ind <= loops[-1]:
                loops.pop()
        if body == "return" and loops:
            assert ln.startswith(" " * 8) and loops[-1] in (4, 8), f"a return inside an inner loop: {ln!r}"
            out += [" " * ind + "stop_ = True", " " * ind + "break"]
            continue
        if body.startswith("for ") or body.startswith("while "):
            loops.append(ind)
        out.append(ln)
    return out


def _freeze(p: Any) -> Any:
    """Kernel parameters as numba wants them: contiguous float arrays, plain scalars."""
    if isinstance(p, tuple):
        vals = [_freeze(v) for v in p]
        return type(p)(*vals) if hasattr(p, "_fields") else tuple(vals)
    if isinstance(p, np.ndarray):
        return np.ascontiguousarray(p, dtype=np.float64 if p.dtype.kind == "f" else p.dtype)
    if isinstance(p, (bool, np.bool_)):
        return bool(p)
    if isinstance(p, (int, np.integer)):
        return int(p)
    if isinstance(p, (float, np.floating)):
        return float(p)
    return p


# -- compilation and caching ----------------------------------------------------------------
def _prepare_compile() -> None:
    """What numba needs before it compiles a kernel: the kernels' helpers registered, the typing
    memo, the environments a cache load deferred completed (``quadform.lazyenv``)."""
    with _lock:
        lazyenv.complete()
        _register_jitables()
        typingmemo.install()


def _register_jitables() -> None:
    from numba.extending import register_jitable

    for fn in JITABLE:
        if id(fn) not in _registered:
            register_jitable(fn)
            _registered.add(id(fn))
    for hook in BEFORE_COMPILE:  # e.g. quadform.fmu.kernel's helpers and layouts
        hook()


def _module_sources(plan: Plan) -> list[str]:
    """Source files whose change must invalidate the cache: every module with kernels or helpers."""
    here = Path(__file__).parent  # (not imported for their names: they import numba)
    files: set[str] = {str(here / "borrow.py"), str(here / "ccall.py"), str(here / "kcall.py")}
    for fn in [*JITABLE, *[v for v in plan.kernel_globals.values() if callable(v)]]:
        files.update(getattr(fn, "__quadform_sources__", ()))  # generated kernels name their generator
        try:
            files.add(inspect.getsourcefile(fn) or "")
        except TypeError:
            pass
    return sorted(f for f in files if f)


def cache_key(plan: Plan) -> str:
    h = hashlib.sha256()
    h.update(plan.source.encode())
    h.update(f"{GENERATOR_VERSION}|{versions.numba()}|{np.__version__}|{sys.version}".encode())
    for name, fn in sorted(plan.kernel_globals.items()):
        if callable(fn):
            h.update(f"{name}={fn.__module__}.{fn.__qualname__}".encode())
            h.update(getattr(fn, "__quadform_source__", "").encode())
    # the files' contents in an order of their own, not their paths': a checkout, a wheel's
    # install (blocks/ is quadform_blocks/ there) and a moved venv give one key
    digests = []
    for f in _module_sources(plan):
        try:
            digests.append(hashlib.sha256(Path(f).read_bytes()).digest())
        except OSError:
            digests.append(f.encode())
    for d in sorted(digests):
        h.update(d)
    return h.hexdigest()[:24]


def load(plan: Plan) -> tuple[Callable, Path, str]:
    """The compiled ``chunk`` function of a plan (generated file in the cache dir)."""
    key = cache_key(plan)
    with _lock:
        fn = _loaded.get(key)
        if fn is not None:
            return fn, cache_dir() / f"qf_{key}.py", key
        path = write_source(cache_dir() / f"qf_{key}.py", plan.source)
        name = f"quadform_generated_{key}"
        spec = importlib.util.spec_from_file_location(name, path)
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        module.__dict__.update({k: v for k, v in plan.kernel_globals.items() if callable(v)})
        sys.modules[name] = module
        spec.loader.exec_module(module)
        fn = module.chunk
        # numba's cache, stamped with the key (the source's and its modules' contents), found
        # in a shipped cache too (quadform.kernelcache.cache_for)
        fn._cache = cache_for(fn.py_func, "__pycache__", key)
        _loaded[key] = fn
        return fn, path, key


def fast_load(fn: Any, args: tuple) -> bool:
    """Load the machine code numba cached for ``fn(*args)`` without numba's full initialisation
    (``quadform.kernelcache.load_cached``). True if ``fn`` now has the overload; False on a
    cache miss or if numba's internals differ from those known there -- the ordinary call then
    compiles or loads as usual."""
    try:
        sig = tuple(argtypes.typeof(a) for a in args)  # the key a call's compile caches under
    except Exception:  # noqa: BLE001 - an optimisation only
        return False
    return load_cached(fn, sig, _preload_blas) is not None


def entry_point(fn: Any, args: tuple) -> Callable:
    """What calling ``fn(*args)`` runs: the machine code of its overload for these argument types,
    called without the dispatcher typing every argument again (``quadform.argtypes``); ``fn``
    itself where it has none (yet) or the types are not known."""
    try:
        return fn.overloads[tuple(argtypes.typeof(a) for a in args)].entry_point
    except Exception:  # noqa: BLE001 - the dispatcher then types the arguments itself
        return fn


def _preload_blas() -> None:
    """Import ``scipy.linalg.cython_blas`` without ``scipy.linalg`` (unless that is imported).

    numba's ``np.dot`` looks BLAS up in that extension module on its first call, and importing
    it the usual way runs ``scipy/linalg/__init__.py`` first: all of scipy.linalg, about 0.2 s,
    of which the module itself needs nothing. Imported here under a bare stand-in for its
    package, which is then removed (a later ``import scipy.linalg`` imports the real package;
    the extension module stays in ``sys.modules``, where numba and ``from scipy.linalg import
    cython_blas`` find it). Any failure leaves the usual import to numba.
    """
    name = "scipy.linalg"
    if name in sys.modules or f"{name}.cython_blas" in sys.modules:
        return
    try:
        import types

        spec = importlib.util.find_spec(name)
        if spec is None or not spec.submodule_search_locations:
            return
        stub = types.ModuleType(name)
        stub.__path__ = list(spec.submodule_search_locations)
        sys.modules[name] = stub
        try:
            importlib.import_module(f"{name}.cython_blas")
        finally:
            if sys.modules.get(name) is stub:
                del sys.modules[name]
    except Exception:  # noqa: BLE001 - an optimisation only
        pass


# -- running --------------------------------------------------------------------------------
class PyCalls:
    """The blocks without kernels, called from the compiled loop: one C callback into Python.

    The loop calls ``ccall(pycb, (index, what, t))`` (``quadform.ccall``; ``pycb`` is the address
    of a ctypes callback) where it would call a kernel; ``what`` indexes ``PY_WHAT``. The
    callback runs the block's Python method exactly as the Python path does
    (``Simulator._outputs`` / ``derivatives`` / ``advance_held``, ``EventEngine``) on the same
    buffers (the loop works in the simulator's ``S``, ``Xe``, ``XD`` and the run's ``D``, ``Z``), and
    returns 0, ``TERMINATE`` (the block's update / do_step raised ``Terminated``, kept in
    ``terminated``), ``EVENT_REQUESTED`` (step_completed), or ``PY_FAILED`` with the exception in
    ``error`` (raised by the driver as the Python path would raise it, KeyboardInterrupt
    included) -- an exception never crosses the C boundary.
    """

    def __init__(self, run: CompiledRun) -> None:
        import ctypes

        sim = run.sim
        self.error: tuple[int, int, float, BaseException] | None = None
        self.terminated: dict[int, Terminated] = {}
        self.calls: dict[int, Callable[[float], int]] = {}
        for s in run.plan.slots:
            if s.py:
                self._bind(sim, sim.slots[s.index], s.kind, run)
        proto = ctypes.CFUNCTYPE(ctypes.c_int32, ctypes.c_int64, ctypes.c_int64, ctypes.c_double)
        self._callback = proto(self._call)  # kept alive as long as the run
        self.address = ctypes.cast(self._callback, ctypes.c_void_p).value or 0

    def _call(self, index: int, what: int, t: float) -> int:
        try:
            return self.calls[index * 8 + what](t)
        except BaseException as e:  # noqa: BLE001 - handed to the driver, never to C
            self.error = (index, what, t, e)
            return PY_FAILED

    def _bind(self, sim: Any, slot: Any, kind: str, run: CompiledRun) -> None:
        b, xv, u, outs, i = slot.block, slot.x_view, slot.u, slot.out, slot.index
        S, D, xs = sim.S, run.D, slot.xs

        def output(t: float) -> int:
            y = b.output(t, xv, u, b.p)
            for sl, v in zip(outs, y):
                S[sl] = v
            return 0

        def derivatives(t: float) -> int:
            D[xs] = b.derivatives(t, xv, u, b.p)
            return 0

        def update(t: float) -> int:
            try:
                if kind == "cosim":
                    b.do_step(t, slot.period * sim.opt.dt, u)
                else:
                    xv[:] = b.update(t, xv, u, b.p)
            except Terminated as e:
                self.terminated[i] = e
                return TERMINATE
            return 0

        def step_completed(t: float) -> int:
            return EVENT_REQUESTED if b.step_completed(t, xv, u, b.p) else 0

        calls: dict[str, Callable[[float], int]] = {"output": output, "derivatives": derivatives, "update": update,
                                                    "step_completed": step_completed}
        if run.events is not None and i in run.events.z_slices:
            Z, zs = run.events.Z, run.events.z_slices[i]

            def indicators(t: float) -> int:
                Z[zs] = b.indicators(t, xv, u, b.p)
                return 0

            calls["indicators"] = indicators
        for name, fn in calls.items():
            self.calls[i * 8 + PY_WHAT.index(name)] = fn

    def failure(self, sim: Any) -> SimulationError | Terminated | BaseException:
        """The error of the failed Python call, as the Python path raises it."""
        assert self.error is not None
        index, what, t, e = self.error
        self.error = None
        if not isinstance(e, Exception):  # KeyboardInterrupt, SystemExit
            return e
        if isinstance(e, Terminated) and PY_WHAT[what] == "step_completed":
            return e  # as quadform.events passes it on
        return sim.block_failure(sim.slots[index], PY_WHAT[what], t, e)

    def termination(self, sim: Any, t: float) -> Terminated | None:
        """The earliest termination request of the Python blocks' updates in the step just done."""
        req = None
        for index, e in sorted(self.terminated.items()):
            req = earliest(req, sim.block_failure(sim.slots[index], "update", t, e))
        self.terminated.clear()
        return req


class CompiledRun:
    """One run of a simulator (a ``Target``) through the compiled function."""

    def __init__(self, sim: Target) -> None:
        self.sim = sim
        self.plan = Plan(sim)
        t0 = _time.perf_counter()
        self.key = cache_key(self.plan)
        self.path = cache_dir() / f"qf_{self.key}.py"
        self.P, self.PA, self._pinned = self.plan.params()
        opt = sim.opt
        nx, ns, nxd = sim.X0.size, sim.S.size, sim.XD.size
        self.X = sim.X0.copy()
        self.K = np.zeros((self.plan.tableau.stages, nx))
        self.D = np.zeros(nx)
        self.Xb, self.XDb, self.Sb = np.zeros(nx), np.zeros(nxd), np.zeros(ns)
        self.steps = max(1, int(round(CHUNK_SECONDS / opt.dt)))
        self.LOG = np.zeros((self.steps // opt.log_every + 2, ns))
        self.LOGT = np.zeros(self.LOG.shape[0])
        self.info = np.zeros(8, dtype=np.int64)
        self.events = sim.events
        if self.events is not None:  # the backups are the event engine's (a step redone from them)
            self.Xb, self.Sb = self.events.Xb, self.events.Sb
            self.Z, self.Zp = self.events.Z, self.events.Zp
        else:
            self.Z, self.Zp = np.zeros(0), np.zeros(0)
        self.ev = np.array([-1, 0], dtype=np.int64)
        calls = self.plan.addr_calls
        self.A = np.zeros(len(calls) or 1, dtype=np.int64)  # the trampolines' addresses, below
        self.W = np.zeros(self.plan.scratch_size)
        self.SC, self.SR = self.plan.schedule.arrays()  # the calls of the loop's runs (quadform.schedule)
        self.T = np.zeros(2 * len(self.plan.table) or 1, dtype=np.int64)
        self._fill_table()
        self.py = PyCalls(self)
        # the machine code of an earlier run of this diagram, loaded without numba (quadform.runimage),
        # unless numba has loaded it in this process already
        image_key = runimage.key(self.key, self._args(0, 0), calls) if runimage.enabled() else None
        image = runimage.load(image_key) if image_key is not None and self.key not in _loaded else None
        self.image = image is not None
        if image is not None:
            self.fn: Any = None
            write_source(self.path, self.plan.source)  # what the run's meta names (engine_cache)
            _preload_blas()  # as fast_load does: np.dot's BLAS, without all of scipy.linalg
            self.fast_load = True
            self.call = image.loop
            self.A[: len(calls)] = image.addresses
            kernelcache.stats["loaded"] += len(calls)
        else:
            self.fn = load(self.plan)[0]
            self.fast_load = fast_load(self.fn, self._args(0, 0))
            # a cold run compiles the loop and the trampolines its cache misses, with a helper
            # process where that is worth it (quadform.compilejobs); the loop's compile needs no address
            numba_calls = self.plan.numba_calls()
            self.A[: len(calls)] = compile_all(numba_calls, None if self.fast_load else self._compile,
                                               len(self.plan.source), _prepare_compile)
            if self.fast_load:
                self._compile()
            if image_key is not None:
                self._save_image(image_key, numba_calls)
        paramtypes.save()
        self.load_time = _time.perf_counter() - t0

    def _save_image(self, image_key: str, numba_calls: Sequence[tuple[Callable, str, tuple, Any]]) -> None:
        """The run image of this loop and its trampolines, for the next process (quadform.runimage)."""
        try:
            loop = self.fn.overloads.get(tuple(argtypes.typeof(a) for a in self._args(0, 0)))
            tramps = [kernelcache.compile_result(kernelcache.trampoline(fn, layout, ptype), tys)
                      for fn, layout, tys, ptype in numba_calls]
        except Exception as e:  # noqa: BLE001 - an optimisation only
            runimage.stats["refused"].append(f"not written: {type(e).__name__}: {e}")
            return
        if loop is None or any(c is None for c in tramps):
            runimage.stats["refused"].append("not written: a compile result is not in this process")
            return
        runimage.save(image_key, loop, tramps, kernelcache.nrt_object[0] if kernelcache.nrt_object else None)

    def _compile(self) -> None:
        """The loop compiled (or loaded from numba's cache) and its entry point found."""
        if not self.fast_load:
            _prepare_compile()  # what numba needs to compile the kernels' helpers
            # compiled by the helper process: loaded as fast_load does (its object code kept, for
            # the run image), else compiled by the call below
            fast_load(self.fn, self._args(0, 0))
        # the overload fast_load found (every call's argument types are these), else the dispatcher
        self.call = entry_point(self.fn, self._args(0, 0))
        self._call(0, 0)  # an empty range: compiles now (or loads numba's cache), runs nothing
        if self.call is self.fn:
            self.call = entry_point(self.fn, self._args(0, 0))

    def _args(self, k0: int, k1: int, n: int | None = None) -> tuple:
        sim, opt = self.sim, self.sim.opt
        return (k0, k1, opt.n_steps if n is None else n, opt.t_start, opt.dt, opt.log_every, opt.check_finite, self.X,
                sim.Xe, sim.XD, sim.S, self.K, self.D, self.Xb, self.XDb, self.Sb, self.LOG, self.LOGT, self.info,
                self.Z, self.Zp, self.ev, self.P, self.A, self.PA, self.W, self.SC, self.SR, self.py.address,
                self.T.ctypes.data)

    def _fill_table(self) -> None:
        """The trampolines' table: the address and length of each view they read (Plan.table)."""
        sim = self.sim
        bufs = {"S": sim.S, "Xe": sim.Xe, "XD": sim.XD, "D": self.D, "Z": self.Z, "W": self.W}
        base = {}
        for name, a in bufs.items():
            assert a.dtype == np.float64 and a.ndim == 1 and a.flags.c_contiguous, name
            base[name] = (a.__array_interface__["data"][0], a.size)
        for i, (buf, start, n) in enumerate(self.plan.table):
            addr, size = base[buf]
            assert 0 <= start and start + n <= size, (buf, start, n)
            self.T[2 * i] = addr + 8 * start
            self.T[2 * i + 1] = n

    def _call(self, k0: int, k1: int, n: int | None = None) -> None:
        self.call(*self._args(k0, k1, n))

    def run(self, sinks: Sequence[Sink], progress: Callable[[float], None] | None) -> None:
        # a chunk's rows go to the sinks in a thread while the next chunk runs (quadform.handover),
        # when every sink allows it (Sink.background) and no Python block's calls from the loop
        # would contend with that thread for the GIL
        background = bool(sinks) and all(getattr(s, "background", False) for s in sinks)
        hand = Handover(sinks) if OVERLAP_SINKS and background and not self.py.calls else None
        try:
            self._run(sinks, progress, hand)
        finally:
            if hand is not None:
                hand.close()

    def _run(self, sinks: Sequence[Sink], progress: Callable[[float], None] | None, hand: Handover | None) -> None:
        sim, opt = self.sim, self.sim.opt
        h, n = opt.dt, opt.n_steps
        X, LOG, LOGT, info = self.X, self.LOG, self.LOGT, self.info
        X[:] = sim.X0
        self._fill_table()  # the buffers' addresses (the same arrays as at construction, normally)
        sim.initialize(X)  # Block.initialize in Python (once), exactly as the Python path
        k, n_end = 0, n  # n_end: the last grid point (lowered by a termination request)
        events, ev = self.events, self.ev
        drain = hand.drain if hand is not None else _nothing
        taper = hand is not None and any(getattr(s, "taper", False) for s in sinks)
        while k <= n_end:
            k1 = min(n_end + 1, k + (self._tapered(n_end + 1 - k) if taper else self.steps))
            info[:] = 0
            if events is not None:
                ev[0] = _event_step(events.next_time(), opt.t_start, h)
            try:
                self._call(k, k1, n_end)
                if self.py.error is not None and not isinstance(self.py.error[3], Exception):
                    raise self.py.failure(sim)  # a KeyboardInterrupt during a Python call
            except KeyboardInterrupt:
                drain()
                deliver(sinks, LOG, LOGT, int(info[4]))
                sim.time = opt.t_start + k * h
                raise
            ev[1] = 0
            nrow = int(info[4])
            if info[0] != 0:  # not a plain end of the chunk: the sinks are up to date first
                drain()
            if info[0] == EVENT and events is not None:  # an event at grid point info[1]: quadform.events
                deliver(sinks, LOG, LOGT, nrow)
                k = int(info[1])
                sim.time = t = opt.t_start + k * h
                events.at_grid(k, t, X, resume=None if info[6] == 1 else int(info[7]))
                ev[1] = 1  # the checks of grid point k are done
                continue
            if info[0] == TERMINATE:  # step info[1] is done; a block asked to end the run
                deliver(sinks, LOG, LOGT, nrow)
                k, n_end = self._terminated(int(info[1]), int(info[3]), n_end)
                continue
            if info[0] != 0:
                err, drop = self._failure(info, X, LOGT, nrow)
                deliver(sinks, LOG, LOGT, nrow - drop)
                raise err
            if hand is not None:
                hand.submit(LOG, LOGT, nrow)
            else:
                deliver(sinks, LOG, LOGT, nrow)
            k = k1
            t_done = opt.t_start + min(k1 - 1, n_end) * h  # the step that started at t_done is done (as in Python)
            sim.time = t_done
            if progress is not None:
                progress(t_done)
        drain()
        sim.X_final = X
        if sim.terminating is not None:
            raise sim.terminating

    def _tapered(self, left: int) -> int:
        """Steps of the next chunk with ``left`` steps to go, when a thread delivers the rows
        (``TAPER_FLOOR``): the full chunk while more than three chunks are left, then a third of what
        is left."""
        return min(self.steps, max(self.steps // TAPER_FLOOR, 1, -(-left // 3)))

    def _terminated(self, k: int, index: int, n_end: int) -> tuple[int, int]:
        """Block ``index`` asked to end the run in step k (done): the next step and the last grid
        point, or raise the request if the run ends at t_k (``quadform.integrators``)."""
        sim, opt = self.sim, self.sim.opt
        t = opt.t_start + k * opt.dt
        sim.time = t
        py = self.py.termination(sim, t)
        req = py if self.plan.slots[index].py else sim.replay(index, "update", t)  # the block raises what its kernel recorded
        req = earliest(req, py) if isinstance(req, Terminated) else req
        if not isinstance(req, Terminated):
            slot = sim.slots[index]
            raise req or SimulationError(f"block {slot.path!r} ({type(slot.block).__name__}): its compiled kernel asked to "
                                         "end the run, but its Python method does not", t, block=slot.path)
        sim.terminating = earliest(sim.terminating, req)
        j = grid_index(sim.terminating.t, opt.t_start, opt.dt)  # type: ignore[union-attr]
        if j <= k:  # before the end of step k: the run ends at t_k (logged)
            self.X[:] = self.Xb  # the state at the start of step k
            sim.X_final = self.X
            raise sim.terminating  # type: ignore[misc]
        return k + 1, min(n_end, j)

    def _failure(self, info: np.ndarray, X: np.ndarray, LOGT: np.ndarray, nrow: int) -> tuple[SimulationError, int]:
        """The SimulationError of a failed chunk and how many logged rows to drop (see module docstring)."""
        sim, opt = self.sim, self.sim.opt
        h = opt.dt
        status, k, st, index, what = (int(v) for v in (info[0], info[1], info[2], info[3], info[5]))
        t = opt.t_start + k * h
        sim.time = t
        if status != -1 and self.plan.slots[index].py and self.py.error is not None:  # a Python call raised
            return self.py.failure(sim), 0  # type: ignore[return-value]
        if status != -1:  # a kernel's status (-1: a non-finite value)
            ts = self.plan.tableau.stage_time(t, h, st)
            slot = sim.slots[index]
            err = sim.replay(index, ("output", "derivatives", "update", "", "indicators", "step_completed")[what], ts)
            if err is None:
                err = SimulationError(f"block {slot.path!r} ({type(slot.block).__name__}): its compiled kernel "
                                      f"returned status {status}, but its Python method gives a value", ts, block=slot.path)
            return err, 0
        # non-finite value at the start of step k: did Python raise during step k - 1?
        Xk, Sk, XDk = X.copy(), sim.S.copy(), sim.XD.copy()
        drop = 0
        if k > 0 and not any(s.kind == "cosim" for s in self.plan.slots):  # an FMU cannot redo a doStep
            for s in self.plan.slots:  # held outputs as at the start of step k - 1
                if s.kind != "continuous":
                    for sl in sim.slots[s.index].out:
                        sim.S[sl] = self.Sb[sl]
            sim.XD[:] = self.XDb
            Xr = self.Xb.copy()
            tp = opt.t_start + (k - 1) * h
            try:
                sim.evaluate(tp, Xr, hit_step=k - 1)
            except SimulationError as e:
                if nrow and LOGT[nrow - 1] == tp:
                    drop = 1
                return e, drop
            integ = sim.integrator
            assert isinstance(integ, FixedStep)  # why_not: the compiled path runs fixed-step integrators only
            has_events, sim.has_events = sim.has_events, False  # a replay for the message: no event handling
            try:
                integ.step(sim, k - 1, Xr, ())
            except SimulationError as e:
                return e, 0
            finally:
                sim.has_events = has_events
            sim.S[:] = Sk
            sim.XD[:] = XDk
        sim.time = t
        try:  # does Python raise in stage 0 of step k (before its non-finite check)?
            sim.evaluate(t, Xk, hit_step=k)
        except SimulationError as e:
            return e, 0
        sim.S[:] = Sk
        sim.XD[:] = XDk
        try:
            sim.check(t, Xk)
        except SimulationError as e:
            return e, 0
        return SimulationError("non-finite value", t), 0  # pragma: no cover - check always names one


def _event_step(te: float | None, t0: float, h: float) -> int:
    """The first grid point at or after the time event ``te`` (-1: none), as ``EventEngine.at_grid``
    sees it: a time event within 1e-9 steps of a grid point belongs to that grid point."""
    if te is None:
        return -1
    return max(0, int(np.ceil((te - t0) / h - 1e-9)))


def generated_source(sim: Target) -> str:
    """The source the compiled path generates for a simulator's diagram (for inspection)."""
    return Plan(sim).source
