"""The Block: declared ports, parameters and state, computed by pure functions.

A block is written like python-control's ``nlsys``: its behaviour is ``output(t, x, u, p)``
and, if it has continuous state, ``derivatives(t, x, u, p)``; a discrete block has
``update(t, x, u, p)`` called at its sample hits (outputs are held in between). ``u`` is a
tuple of the input values in declaration order (a float-like 0-d array for a scalar port, a 1-d
array for a vector port), ``p`` the namedtuple of resolved parameters. Blocks know nothing of
YAML, logging or FMI; ports and state are declared once, in ``setup``, as in Drake.

Events (``quadform.events``): a block may declare zero-crossing functions
(``declare_indicators``) computed by ``indicators(t, x, u, p)``; the engine locates the time at
which one changes sign inside a step and calls ``handle_event`` there, which may reset the
block's continuous state (a bounce) or end the run (``quadform.errors.Terminated``). A block can
also announce time events (``next_event_time``) and ask for event handling at the end of a step
(``step_completed``; FMI's step events). Like Drake's witness functions: declared once,
evaluated by the engine, acted on by the block.
"""
from __future__ import annotations

from typing import Any, ClassVar, Iterable, Sequence

import numpy as np

from .errors import ParamError, PortError
from .kernel import Kernel
from .params import Param, params_type, resolve_params
from .ports import Port

ALL_INPUTS = None  # marker: output depends directly on every input (the safe default)


class Block:
    """Base class of every leaf block (see module docstring)."""

    #: short name under which the block library registers the class (e.g. ``"quadrotor"``)
    type_name: ClassVar[str] = ""
    #: parameter declarations, in the order of the ``p`` namedtuple
    params: ClassVar[tuple[Param, ...]] = ()
    #: one-line description shown by ``quadform blocks`` and in diagrams
    summary: ClassVar[str] = ""
    _ptype_cache: ClassVar[dict[type, type]] = {}

    def __init__(self, name: str, **params: Any) -> None:
        ptype = Block._ptype_cache.get(type(self))
        if ptype is None:  # (a setdefault would build the namedtuple class on every call)
            ptype = Block._ptype_cache[type(self)] = params_type(self._kind_name(), self.params)
        self._declare(name, resolve_params(self.params, params, f"block {name!r} ({self._kind_name()})", ptype))

    @classmethod
    def with_changed_params(cls, like: Block, name: str, changed: dict[str, Any]) -> Block:
        """What ``cls(name, **kwargs)`` builds where ``like`` was built by ``cls(name, **old)`` and
        ``kwargs`` is ``old`` with the ``changed`` entries: ``like``'s resolved parameters with only
        the changed ones coerced (each checked as ``resolve_params`` checks it), then ``setup``.
        For a class that keeps ``Block.__init__`` and whose ``setup`` declares from ``p`` without
        replacing ``self.p`` (every block of the library; else the caller builds the block from its
        keyword arguments; see ``sweep/patch.py``)."""
        assert cls.__init__ is Block.__init__ and type(like) is cls, cls
        specs = {s.name: s for s in cls.params}
        where = f"block {name!r} ({cls._kind_name()})"
        block = cls.__new__(cls)
        block._declare(name, like.p._replace(**{k: specs[k].coerce(v, where) for k, v in changed.items()}))
        return block

    def _declare(self, name: str, p: Any) -> None:
        """The instance's declarations from its resolved parameters ``p`` (``setup``)."""
        self.name = name
        self.inputs: list[Port] = []
        self.outputs: list[Port] = []
        self.feedthrough: dict[str, tuple[str, ...]] = {}
        self.x0 = np.zeros(0)
        self.state_names: list[str] = []
        #: None for continuous time; a period in s for a discrete block
        self.sample_time: float | None = None
        #: names of the zero-crossing functions (``declare_indicators``)
        self.indicator_names: list[str] = []
        self.p = p
        self.setup(p)

    # -- declaration (called from setup) -------------------------------------------------
    def setup(self, p: Any) -> None:
        """Declare ports and state from the resolved parameters. Override."""

    def add_input(self, name: str, shape: Sequence[int] | int, unit: str, description: str = "",
                  kind: str = "real", enum: str = "") -> Port:
        """Declare an input; ``kind``/``enum``: what its float64 values mean (``quadform.ports``)."""
        port = _port(name, _shape(shape), unit, description, kind, enum)
        if any(q.name == name for q in self.inputs):
            raise PortError(f"block {self.name!r}: duplicate input port {name!r}")
        self.inputs.append(port)
        return port

    def add_output(
        self,
        name: str,
        shape: Sequence[int] | int,
        unit: str,
        description: str = "",
        depends: Iterable[str] | None = ALL_INPUTS,
        kind: str = "real",
        enum: str = "",
    ) -> Port:
        """Declare an output; ``depends`` lists the inputs it reads directly (feedthrough)."""
        port = _port(name, _shape(shape), unit, description, kind, enum)
        if any(q.name == name for q in self.outputs):
            raise PortError(f"block {self.name!r}: duplicate output port {name!r}")
        self.outputs.append(port)
        self.feedthrough[name] = tuple(depends) if depends is not None else ALL_INPUTS  # type: ignore[assignment]
        return port

    def declare_state(self, x0: Any, names: Sequence[str] | None = None, sample_time: float | None = None) -> None:
        """Declare the state vector and its initial value; ``sample_time`` makes it discrete."""
        x0 = np.array(x0, dtype=float).reshape(-1)
        self.x0 = x0
        self.state_names = list(names) if names is not None else [f"x{i}" for i in range(x0.size)]
        if len(self.state_names) != x0.size:
            raise ParamError(f"block {self.name!r}: {len(self.state_names)} state names for {x0.size} states")
        if sample_time is not None and not sample_time > 0:
            raise ParamError(f"block {self.name!r}: sample_time must be > 0, got {sample_time}")
        self.sample_time = sample_time

    def declare_indicators(self, names: Sequence[str]) -> None:
        """Declare zero-crossing functions (``indicators`` computes them; see ``quadform.events``).

        An event fires where one changes domain between ``z > 0`` and ``z <= 0`` (as in FMI).
        """
        self.indicator_names = [str(n) for n in names]

    # -- behaviour (pure) ----------------------------------------------------------------
    def output(self, t: float, x: np.ndarray, u: tuple, p: Any) -> tuple:
        """Values of all outputs, in declaration order."""
        raise NotImplementedError(f"{type(self).__name__}.output")

    def derivatives(self, t: float, x: np.ndarray, u: tuple, p: Any) -> np.ndarray:
        """dx/dt of the continuous state."""
        raise NotImplementedError(f"{type(self).__name__}.derivatives")

    def update(self, t: float, x: np.ndarray, u: tuple, p: Any) -> np.ndarray:
        """Next discrete state at a sample hit ``t``."""
        raise NotImplementedError(f"{type(self).__name__}.update")

    def initialize(self, t0: float, x0: np.ndarray, u: tuple, p: Any) -> np.ndarray:
        """Initial state given the inputs at t0 (default: the declared ``x0``).

        Called once, just before the block's first output, when its direct-feedthrough inputs
        are known (e.g. to start a command filter at the virtual control it filters).
        """
        return x0

    # -- events (quadform.events); the defaults: a block without events ---------------------
    #: whether ``step_completed`` must be called at the end of every step (FMI step events)
    needs_step_completed: bool = False
    #: whether the block may announce time events (``next_event_time``)
    has_time_events: bool = False
    #: whether an indicator already in its domain z <= 0 at t_start is an event there (e.g. a
    #: safety bound violated from the start); otherwise only changes of domain are events
    events_at_start: bool = False
    #: set by the engine before a run: whether its events are located (fixed-step runs) -- a
    #: block may fall back on a check of its own where they are not (e.g. under solve_ivp)
    events_located: bool = False

    def indicators(self, t: float, x: np.ndarray, u: tuple, p: Any) -> np.ndarray:
        """The values of the declared zero-crossing functions at (t, x, u)."""
        raise NotImplementedError(f"{type(self).__name__}.indicators")

    def handle_event(self, t: float, x: np.ndarray, u: tuple, p: Any, cause: Any) -> np.ndarray | None:
        """Act on an event at t (``cause``: a ``quadform.events.Cause``); the new continuous
        state, or None if it is unchanged. Raise ``quadform.errors.Terminated`` to end the run."""
        return None

    def next_event_time(self) -> float | None:
        """The time of the next time event this block announces (None: none)."""
        return None

    def step_completed(self, t: float, x: np.ndarray, u: tuple, p: Any) -> bool:
        """Called at the end of every step (``needs_step_completed``); True asks for event handling now."""
        return False

    @property
    def n_indicators(self) -> int:
        return len(self.indicator_names)

    @property
    def has_events(self) -> bool:
        return bool(self.indicator_names) or self.has_time_events or self.needs_step_completed

    def kernel(self) -> "Kernel | None":
        """The compilable form of this block (``quadform.kernel.Kernel``), or None.

        A block returning a Kernel can run inside the compiled fast path
        (``quadform.compiled``); a diagram with any block returning None runs in Python.
        The kernel's functions must compute exactly what ``output``/``derivatives``/``update``
        compute (ideally these methods call the same functions).
        """
        return None

    def jacobian(self, t: float, x: np.ndarray, u: tuple, p: Any) -> tuple[np.ndarray, ...] | None:
        """Exact local Jacobians (A, B, C, D) of (derivatives, outputs) with respect to (x, the
        inputs flattened in declaration order) at (t, x, u), or None (the default): then
        ``quadform.analysis.linearize`` takes central differences. A Model Exchange FMU that
        provides directional derivatives gives them here (``quadform.fmu.jacobian``)."""
        return None

    # -- lifecycle (for blocks wrapping external resources, e.g. FMUs) ---------------------
    def start(self, t0: float) -> None:
        """Called once before the run (allocate, instantiate)."""

    def stop(self) -> None:
        """Called once after the run, also when it failed."""

    def run_info(self) -> dict[str, Any] | None:
        """What the run's metadata keeps of this block after the run
        (``result.meta['blocks_info'][path]``), or None."""
        return None

    # -- introspection -------------------------------------------------------------------
    @property
    def n_states(self) -> int:
        return self.x0.size

    @property
    def is_discrete(self) -> bool:
        return self.sample_time is not None

    def input(self, name: str) -> Port:
        for q in self.inputs:
            if q.name == name:
                return q
        raise PortError(_unknown("input", self.name, name, [q.name for q in self.inputs]))

    def output_port(self, name: str) -> Port:
        for q in self.outputs:
            if q.name == name:
                return q
        raise PortError(_unknown("output", self.name, name, [q.name for q in self.outputs]))

    def depends_on(self, output: str) -> tuple[str, ...]:
        dep = self.feedthrough[output]
        return tuple(q.name for q in self.inputs) if dep is ALL_INPUTS else dep

    @classmethod
    def _kind_name(cls) -> str:
        return cls.type_name or cls.__name__

    def __repr__(self) -> str:
        return f"<{self._kind_name()} {self.name!r}>"


class CoSimBlock(Block):
    """A block that advances itself over a communication step (e.g. an FMU for Co-Simulation).

    The engine calls ``do_step(t, h, u)`` at every communication point with the inputs held
    over ``[t, t+h)``; ``output`` then reads the block's own internal state. Such a block has no
    state in the engine's vectors and, being impure, is the one documented exception to purity.
    """

    def do_step(self, t: float, h: float, u: tuple) -> None:
        raise NotImplementedError(f"{type(self).__name__}.do_step")


def _port(name: str, shape: tuple[int, ...], unit: str, description: str, kind: str, enum: str) -> Port:
    """``Port(...)``, one instance per distinct declaration (ports are frozen: every block of a type
    declares the same ones, and a sweep builds blocks by the thousand)."""
    key = (name, shape, unit, description, kind, enum)
    try:
        return _PORTS[key]
    except KeyError:
        port = _PORTS[key] = Port(*key)
        if len(_PORTS) > _PORTS_MAX:
            _PORTS.pop(next(iter(_PORTS)))
        return port
    except TypeError:  # an unhashable argument: Port says what is wrong with it
        return Port(*key)


_PORTS: dict[tuple, Port] = {}
_PORTS_MAX = 4096


def _shape(shape: Sequence[int] | int) -> tuple[int, ...]:
    if isinstance(shape, int):
        return () if shape == 0 else (shape,)
    return tuple(int(s) for s in shape)


def _unknown(kind: str, block: str, name: str, known: list[str]) -> str:
    return f"block {block!r} has no {kind} port {name!r}; its {kind}s are: {', '.join(known) or '(none)'}"
