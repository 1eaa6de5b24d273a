"""Linearization of a built diagram at an operating point, as a python-control ``StateSpace``.

A ``Cut`` makes chosen input ports external: their drivers are disconnected and the ports read
an input vector u instead; chosen output ports (or subsystem outputs) form y. The cut diagram is
evaluated through the engine's public API (``Simulator.evaluate`` / ``derivatives``) as pure
functions dx = f(t, x, u), y = g(t, x, u), and A, B, C, D are their Jacobians by central finite
differences at the operating point (``OperatingPoint``: t, x and u).

Step: h_j = (eps)^(1/3) max(1, |z_j|) ~ 6.1e-6 max(1, |z_j|). A central difference errs by
h^2 |f'''| / 6 (truncation) plus about eps |f| / h (rounding); this h balances the two, so an
entry of order 1-10 is exact to a few 1e-10. (Complex steps would be exact to eps but blocks use
``math`` functions and FMUs real-valued C code, so they cannot be used through the engine.)

Names: states ``f"{block}.{state}"`` (``plant.vx``), inputs and outputs the port paths
(``plant.u``), vector ports element by element (``plant.tau[0]``); python-control's parser
refuses dots in names, so they are set in the system's index maps directly (``state_labels``,
``input_labels``, ``output_labels``, ``find_input`` work). Only continuous diagrams are
linearized: a discrete, sampled or co-simulation block is refused, by name.
"""
from __future__ import annotations

import warnings
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence

import numpy as np

from ..block import Block, CoSimBlock
from ..diagram import BuiltDiagram
from ..errors import ParamError, SimulationError
from ..integrators import SolverOptions, whole_multiple
from ..ports import Port
from .differences import STEP, Kink, central_jacobian

_EXT = "__linearize_inputs"
#: how the Jacobians are taken (``Cut.jacobians``)
METHODS = ("auto", "differences", "blockwise")



@dataclass
class OperatingPoint:
    """Where to linearize: time, the cut's states x and inputs u (named as in ``Cut``)."""

    t: float
    x: np.ndarray
    u: np.ndarray
    state_names: list[str]
    input_names: list[str]

    def value(self, name: str) -> float:
        """The value of one state or input element by name (``plant.vz``, ``plant.tau[2]``)."""
        if name in self.state_names:
            return float(self.x[self.state_names.index(name)])
        if name in self.input_names:
            return float(self.u[self.input_names.index(name)])
        raise ParamError(f"operating point: no state or input {name!r}")

    def as_dict(self) -> dict[str, Any]:
        return {"t": self.t, "x": dict(zip(self.state_names, map(float, self.x))),
                "u": dict(zip(self.input_names, map(float, self.u)))}


class _External(Block):
    """The source of the cut inputs: one output per cut port, set from u before each evaluation."""

    type_name = "external_input"

    def __init__(self, ports: Sequence[Port]) -> None:
        self._ports = list(ports)
        super().__init__(_EXT)

    def setup(self, p: Any) -> None:
        for i, q in enumerate(self._ports):
            self.add_output(f"u{i}", q.shape, q.unit, depends=())
        self.values = [np.zeros(q.size) for q in self._ports]

    def output(self, t: float, x: np.ndarray, u: tuple, p: Any) -> tuple:
        return tuple(self.values)


def element_names(path: str, port: Port) -> list[str]:
    """``path`` for a scalar port, ``path[i]`` for each element of a vector or matrix port."""
    return [path] if port.shape == () else [f"{path}[{i}]" for i in range(port.size)]


def refuse_held(built: BuiltDiagram) -> None:
    """ParamError naming the first discrete, sampled or co-simulation block (continuous only)."""
    for path, b in built.blocks:
        if isinstance(b, CoSimBlock) or b.is_discrete:
            what = "co-simulation" if isinstance(b, CoSimBlock) else f"discrete (sample time {b.sample_time} s)"
            raise ParamError(f"block {path!r} is {what}: only continuous-time diagrams can be linearized "
                             "(use a Model Exchange FMU or remove the block's sample_time)")


class Cut:
    """A built diagram with ``inputs`` cut open (external u) and ``outputs`` read as y.

    ``block=PATH`` linearizes that block alone: all its inputs cut, all its outputs read.
    """

    def __init__(self, built: BuiltDiagram, inputs: Iterable[str] = (), outputs: Iterable[str] = (), block: str | None = None) -> None:
        from ..simulator import Simulator

        self.built = built
        blocks = dict(built.blocks)
        if block is not None:
            if block not in blocks:
                raise ParamError(f"--block: no block {block!r} in the diagram; blocks are: {_listing(blocks)}")
            b = blocks[block]
            inputs = [f"{block}.{q.name}" for q in b.inputs] if not list(inputs) else list(inputs)
            outputs = [f"{block}.{q.name}" for q in b.outputs] if not list(outputs) else list(outputs)
            kept = [(block, b)]
        else:
            kept = list(built.blocks)
        refuse_held(BuiltDiagram(built.name, kept, {}))
        self.inputs = [_input(blocks, ref) for ref in inputs]
        if len(set(self.inputs)) != len(self.inputs):
            raise ParamError(f"inputs: a port is named twice in {', '.join(inputs)}")
        kept_paths = {p for p, _ in kept}
        for ref in self.inputs:
            if ref.rsplit(".", 1)[0] not in kept_paths:
                raise ParamError(f"input {ref!r} is not an input of block {block!r}")
        ports = [blocks[r.rsplit(".", 1)[0]].input(r.rsplit(".", 1)[1]) for r in self.inputs]
        self.ext = _External(ports)
        drivers = {k: v for k, v in built.drivers.items() if k.rsplit(".", 1)[0] in kept_paths}
        for i, ref in enumerate(self.inputs):
            drivers[ref] = f"{_EXT}.u{i}"
        missing = [f"{p}.{q.name}" for p, b in kept for q in b.inputs if f"{p}.{q.name}" not in drivers]
        if missing:
            raise ParamError(f"block {block!r}: inputs {', '.join(missing)} must be cut too (they are driven from outside it)")
        self.diagram = BuiltDiagram(built.name, [(_EXT, self.ext), *kept], drivers, dict(built.aliases))
        self.sim = Simulator(self.diagram, SolverOptions(t_stop=1.0, dt=1.0, engine="python"))
        offsets = {s.path: (slice(s.offset, s.offset + s.port.size), s.port) for s in self.sim.signals}
        self.outputs = [_output(built, offsets, kept_paths, ref) for ref in outputs]
        self.out_slices = [offsets[built.aliases.get(r, r)][0] for r in self.outputs]
        self.state_names = list(self.sim.state_names)
        self.input_names = [n for ref, q in zip(self.inputs, ports) for n in element_names(ref, q)]
        self.output_names = [n for ref in self.outputs for n in element_names(ref, offsets[built.aliases.get(ref, ref)][1])]
        self.u_sizes = [q.size for q in ports]
        self.kinks: list[str] = []
        #: after ``jacobians``: the method used, and per block where its Jacobian came from
        self.method = ""
        self.sources: dict[str, str] = {}

    @property
    def nx(self) -> int:
        return len(self.state_names)

    @property
    def nu(self) -> int:
        return len(self.input_names)

    @contextmanager
    def started(self) -> Iterator["Cut"]:
        """The blocks started (an FMU instantiated) for evaluations, stopped after."""
        started: list[Block] = []
        try:
            for _, b in self.diagram.blocks:
                b.start(0.0)
                started.append(b)
            yield self
        finally:
            for b in started:
                b.stop()

    def evaluate(self, t: float, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(dx/dt, y) at (t, x, u); call inside ``started()``."""
        k = 0
        for v, n in zip(self.ext.values, self.u_sizes):
            v[:] = u[k:k + n]
            k += n
        self.sim.evaluate(t, np.asarray(x, dtype=float))
        dx = np.empty(self.nx)
        self.sim.derivatives(t, dx)
        y = np.concatenate([self.sim.S[sl] for sl in self.out_slices]) if self.out_slices else np.zeros(0)
        return dx, y.copy()

    def jacobians(self, op: OperatingPoint, step: float = STEP, method: str = "auto") -> tuple[np.ndarray, ...]:
        """A, B, C, D at ``op``: ``differences`` of the whole cut diagram (module docstring), or
        ``blockwise`` (``quadform.analysis.blockwise``: each block's exact Jacobian where it gives
        one, e.g. an FMU's directional derivatives, else its own central differences, composed
        through the wiring). ``auto``: blockwise if some block can give an exact Jacobian."""
        if method not in METHODS:
            raise ParamError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
        if method == "auto":
            method = "blockwise" if any(type(b).jacobian is not Block.jacobian for _, b in self.diagram.blocks) else "differences"
        self.method = method
        if method == "blockwise":
            from .blockwise import blockwise_jacobians

            with self.started():
                A, B, C, D, self.sources, kinks = blockwise_jacobians(self, op, step)
            self.kinks = kinks
            return A, B, C, D
        self.sources = {p: "central differences" for p, _ in self.diagram.blocks if p != _EXT}
        nx, nu = self.nx, self.nu
        z0 = np.concatenate([op.x, op.u]).astype(float)

        def F(z: np.ndarray) -> np.ndarray:
            dx, y = self.evaluate(op.t, z[:nx], z[nx:])
            return np.concatenate([dx, y])

        kinks: list[Kink] = []
        with self.started():
            Jac = central_jacobian(F, z0, step, kinks)
        rows, cols = self.state_names + self.output_names, self.state_names + self.input_names
        #: where the diagram is not differentiable at ``op`` (``central_jacobian``), as messages
        self.kinks = [f"{cols[k.col]}: not differentiable here (one-sided slopes of "
                      f"{'d/dt ' if k.row < nx else ''}{rows[k.row]}: {k.forward:.6g} and {k.backward:.6g}); "
                      "the central difference is their mean" for k in kinks]
        ny = Jac.shape[0] - nx
        A, B = Jac[:nx, :nx], Jac[:nx, nx:]
        C, D = Jac[nx:, :nx].reshape(ny, nx), Jac[nx:, nx:].reshape(ny, nu)
        return A, B, C, D

    def state_space(self, op: OperatingPoint, step: float = STEP, method: str = "auto") -> Any:
        """The python-control ``StateSpace`` at ``op``, named after the diagram's paths."""
        import control

        A, B, C, D = self.jacobians(op, step, method)
        for k in self.kinks:
            warnings.warn(k, stacklevel=2)
        if self.nx == 0:
            raise ParamError("nothing to linearize: the diagram has no continuous states")
        if B.shape[1] == 0:  # python-control reads a (1, 0) matrix as (0, 0): build with one zero input, then drop it
            sys = control.ss(A, np.zeros((self.nx, 1)), C, np.zeros((C.shape[0], 1)), name=self.built.name or "linearized")
            sys.B, sys.D, sys.ninputs = B, D, 0
        else:
            sys = control.ss(A, B, C, D, name=self.built.name or "linearized")
        # python-control refuses '.' in names it parses (its interconnect syntax 'sys.signal');
        # the index maps are what its own constructors fill, so the diagram's paths go in there
        sys.state_index = {n: i for i, n in enumerate(self.state_names)}
        sys.input_index = {n: i for i, n in enumerate(self.input_names)}
        sys.output_index = {n: i for i, n in enumerate(self.output_names)}
        return sys


def load(target: Any, overrides: Iterable[str] = ()) -> tuple[BuiltDiagram, SolverOptions | None]:
    """(built diagram, solver options) of a scenario file/name/text/dict, a Scenario or a BuiltDiagram."""
    from ..scenario import Scenario, load_scenario

    if isinstance(target, BuiltDiagram):
        return target, None
    sc = target if isinstance(target, Scenario) else load_scenario(target if not isinstance(target, Path) else str(target), list(overrides))
    return sc.built, sc.options


def operating_point(cut: Cut, options: SolverOptions | None, at: float | None = None) -> OperatingPoint:
    """The state of the whole diagram at time ``at`` (initialised at t_start, or run to ``at``),
    restricted to the cut's states, and the values the cut inputs' drivers give there."""
    from ..simulator import Simulator

    built = cut.built
    refuse_held(built)
    t0 = options.t_start if options is not None else 0.0
    t = t0 if at is None else float(at)
    if t < t0:
        raise ParamError(f"--at {t}: before the scenario's start time {t0} s")
    if t == t0:
        sim = Simulator(built, SolverOptions(t_stop=t0 + 1.0, dt=1.0, t_start=t0, engine="python"))
        X = sim.X0.copy()
        with _started(sim, t0):
            sim.initialize(X)
            sim.evaluate(t0, X)
            S = sim.S.copy()
    else:
        if options is None:
            raise ParamError(f"--at {t}: a diagram without solver options can only be linearized at its start, t = {t0}")
        if whole_multiple(t - t0, options.dt) is None:
            raise ParamError(f"--at {t}: not a whole number of steps of {options.dt} s from the start {t0} s")
        opt = replace(options, t_stop=t)
        opt.log_every = max(1, opt.n_steps)
        sim = Simulator(built, opt)
        res = sim.run()
        if res.meta.get("outcome") == "terminated":
            raise SimulationError(f"--at {t}: block {res.meta.get('terminated_by')!r} ended the run at t = "
                                  f"{res.meta.get('terminate_time'):.6g} s ({res.meta.get('terminate_reason')}), before the operating point")
        X = np.array(sim.X_final, dtype=float)
        with _started(sim, t):
            sim.evaluate(t, X)
            S = sim.S.copy()
    offsets = {s.path: slice(s.offset, s.offset + s.port.size) for s in sim.signals}
    index = {n: i for i, n in enumerate(sim.state_names)}
    x = np.array([X[index[n]] for n in cut.state_names])
    u = np.concatenate([S[offsets[built.drivers[ref]]] for ref in cut.inputs]) if cut.inputs else np.zeros(0)
    return OperatingPoint(t, x, u, list(cut.state_names), list(cut.input_names))


@contextmanager
def _started(sim: Any, t0: float) -> Iterator[None]:
    started: list[Block] = []
    try:
        for s in sim.slots:
            s.block.start(t0)
            started.append(s.block)
        yield
    finally:
        for b in started:
            b.stop()


def linearize(target: Any, at: float | None = None, *, inputs: Iterable[str] = (), outputs: Iterable[str] = (),
              block: str | None = None, op: OperatingPoint | None = None, overrides: Iterable[str] = (),
              step: float = STEP, method: str = "auto") -> Any:
    """Linearize a scenario (file, shipped name, YAML text, dict, Scenario) or a BuiltDiagram.

    ``inputs``: input ports cut open as u (``"plant.u"``); ``outputs``: output ports read as y;
    ``block``: one block alone (all its inputs and outputs). The operating point is the state at
    time ``at`` (default: the start, after initialisation) with the cut inputs at their drivers'
    values there, or ``op`` (e.g. ``trim(...).op``). ``method``: ``Cut.jacobians``. Returns
    ``control.StateSpace``.
    """
    built, options = load(target, overrides)
    cut = Cut(built, inputs, outputs, block)
    if op is None:
        op = operating_point(cut, options, at)
    elif op.state_names != cut.state_names or op.input_names != cut.input_names:
        raise ParamError("op: its states and inputs are not those of this cut (inputs/outputs/block differ)")
    return cut.state_space(op, step, method)


def _listing(names: Iterable[str], n: int = 12) -> str:
    names = list(names)
    return ", ".join(names[:n]) + (f", ... ({len(names)} in all)" if len(names) > n else "")


def _input(blocks: dict[str, Block], ref: str) -> str:
    ref = str(ref).strip()
    path, _, port = ref.rpartition(".")
    inner = [p for p in blocks if path and p.startswith(path + ".")]
    if inner:
        leaf = [f"{p}.{q.name}" for p in inner for q in blocks[p].inputs if q.name == port]
        raise ParamError(f"input {ref!r}: {path!r} is a subsystem; name the input of one of its blocks"
                         + (f": {', '.join(leaf)}" if leaf else f" ({_listing(inner)})"))
    if not path or path not in blocks:
        raise ParamError(f"input {ref!r}: no block {path or ref!r} in the diagram (expected BLOCK.PORT); blocks are: {_listing(blocks)}")
    b = blocks[path]
    if port not in [q.name for q in b.inputs]:
        raise ParamError(f"input {ref!r}: block {path!r} has no input port {port!r}; its inputs are: "
                         f"{', '.join(q.name for q in b.inputs) or '(none)'}")
    return ref


def _output(built: BuiltDiagram, offsets: dict[str, Any], kept: set[str], ref: str) -> str:
    ref = str(ref).strip()
    leaf = built.aliases.get(ref, ref)
    path, _, port = leaf.rpartition(".")
    blocks = dict(built.blocks)
    if not path or path not in blocks:
        raise ParamError(f"output {ref!r}: no block {path or ref!r} in the diagram (expected BLOCK.PORT); blocks are: {_listing(blocks)}")
    if path not in kept:
        raise ParamError(f"output {ref!r} is not an output of the linearized block")
    if leaf not in offsets:
        raise ParamError(f"output {ref!r}: block {path!r} has no output port {port!r}; its outputs are: "
                         f"{', '.join(q.name for q in blocks[path].outputs) or '(none)'}")
    return ref
