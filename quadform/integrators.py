"""Integrators: how a run advances in time, behind one interface; the solver enums and tolerance.

One source for what the rest of quadform (simulator, compiled path, scenario loader, sweeps)
checks solver settings against:

* ``METHODS`` -- the solver methods (``solver.method``): ``rk4`` (fixed step) or ``solve_ivp``;
* ``IVP_METHODS`` -- the scipy methods ``solve_ivp`` accepts here (``solver.ivp_method``);
* ``ENGINES`` -- which engine runs a fixed-step run (``solver.engine``): ``auto | compiled | python``;
* ``WHOLE_TOL`` / ``whole_multiple(span, step)`` -- the one "whole number of steps" test (run
  length / step, sample time / step, log interval / step).

Integrators (``Integrator``): ``FixedStep(tableau)`` -- an explicit Runge-Kutta method given as a
Butcher tableau (``Tableau``; ``RK4`` is the classical fourth-order one -- J. C. Butcher,
*Numerical Methods for Ordinary Differential Equations*, 3rd ed., 2016, ch. 3 -- and the only
one shipped) -- and ``SolveIvp`` (scipy's
``solve_ivp``, variable step, cut into segments at the hits of held blocks). Both drive a
``System``: the public stepping API of the engine (``quadform.simulator.Simulator``). The same
``RK4`` tableau drives the Python stepper (``FixedStep``), the sampled blocks
(``quadform.sampled``: ``Tableau.step``) and the code generator of the compiled path
(``quadform.compiled``), so the three cannot drift apart.

Floating point: a tableau fixes not only its coefficients but the order in which they are applied,
so that every user rounds alike (and the trajectories stay what they were when RK4 was written out
by hand). For stage s the stage state is ``(sum_j (a_sj h) K_j) + X``, the products summed in
increasing j and X added last; its time is ``t + c_s h``. The weights b are integers over one
denominator d (RK4: 1, 2, 2, 1 over 6) and ``combination`` is the expression, in the K_j, whose
evaluation order is used: the step is ``X + (h / d) * combination``. For RK4,
``(k0 + 2*(k1 + k2)) + k3``.

Events (``quadform.events``): at every grid point of a fixed-step run whose diagram has event
blocks, ``_grid_point`` calls ``System.grid_events(k, t, X)`` after the evaluation and before the
log row; that is where zero crossings of the step just taken are found and located (by
``FixedStep.substep``: one step of the tableau of any length from any point, without the held
blocks' hits), where time and step events are handled, and where the step is redone in pieces
when an event splits it. ``SolveIvp`` does not locate events (it warns). Every integrator also
calls ``on_boundary(k, t, X)`` (if set) with the state after initialisation and at the end of
every step or segment; a run with a boundary hook runs in Python.

Termination (``quadform.errors.Terminated``): a block may ask the run to end at a time t_T. A
request recorded during step k (``System.terminating``, set when a held block's ``update`` /
``do_step`` raises it) is acted on at the end of step k: if t_T is before the end of the step the
run ends at t_k (the state of t_k is restored), else the run goes on to the last grid point
t_j <= t_T (``grid_index``), evaluates and logs it, and raises the request; the engine
(``Simulator.run``) then ends with outcome ``terminated``. A ``Terminated`` raised from
``output`` / ``derivatives`` or from event handling (``handle_event``: an FMU's
terminateSimulation in event mode) propagates at once. The compiled path follows the same rule
(``quadform.compiled``).
"""
from __future__ import annotations

import ast
import math
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Callable, Protocol, Sequence, Union

import numpy as np

from .errors import ParamError, SimulationError, Terminated

#: solver methods (``solver.method``)
METHODS: tuple[str, ...] = ("rk4", "solve_ivp")
#: ``solve_ivp`` methods (``solver.ivp_method``), as scipy names them
IVP_METHODS: tuple[str, ...] = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")
#: engines of a fixed-step run (``solver.engine``): auto = compiled when every block has a kernel
ENGINES: tuple[str, ...] = ("auto", "compiled", "python")
#: how the compiled loop gets the blocks' kernels (``solver.kernels``): ``by_address`` compiles
#: each kernel once per argument types, caches it on disk apart from any diagram and calls it by
#: address (``quadform.kernelcache``: a new diagram compiles only its loop); ``inline`` compiles
#: them into the loop of each diagram (the design before; same results)
KERNEL_LINKS: tuple[str, ...] = ("by_address", "inline")
#: relative tolerance of ``whole_multiple``: |span / step - k| <= WHOLE_TOL * k
WHOLE_TOL = 1e-9


def whole_multiple(span: float, step: float, tol: float = WHOLE_TOL) -> int | None:
    """k >= 1 if ``span`` is k whole steps of ``step`` (to ``tol`` relative to k), else None.

    The one test of "a whole number of steps": the run length, a block's sample time and the log
    interval against the step. k is ``round(span / step)``, as ``SolverOptions.n_steps``.
    """
    if not (step > 0 and math.isfinite(step) and math.isfinite(span)):
        return None
    ratio = span / step
    k = round(ratio)
    if k < 1 or abs(ratio - k) > tol * k:
        return None
    return int(k)


def grid_index(t: float, t_start: float, step: float) -> int:
    """The last grid index j >= 0 with t_start + j step <= t (to ``WHOLE_TOL`` relative to j)."""
    r = (t - t_start) / step
    return max(0, math.floor(r + WHOLE_TOL * max(1.0, abs(r))))


def earliest(a: Terminated | None, b: Terminated | None) -> Terminated | None:
    """The earlier of two termination requests (the first one on a tie); None if neither."""
    if a is None or (b is not None and b.t < a.t):
        return b
    return a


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
    #: width of the bracket a zero crossing is located to [s] (``quadform.events``)
    event_tol: float = 1e-10
    #: auto (compiled when every block has a kernel and method is rk4), compiled, python
    engine: str = "auto"
    #: by_address or inline (``KERNEL_LINKS``)
    kernels: str = "by_address"

    @property
    def n_steps(self) -> int:
        return int(round((self.t_stop - self.t_start) / self.dt))

    def validate(self) -> None:
        """Raise ParamError for settings no run can use (against the enums of this module)."""
        if not (self.dt > 0 and self.t_stop > self.t_start):
            raise ParamError(f"time: need step > 0 and stop > start, got step={self.dt}, stop={self.t_stop}")
        if whole_multiple(self.t_stop - self.t_start, self.dt) is None:
            raise ParamError(f"time: stop - start = {self.t_stop - self.t_start} is not a whole number of steps of {self.dt}")
        if self.method not in METHODS:
            raise ParamError(f"solver: method must be one of {', '.join(METHODS)}, got {self.method!r}")
        if self.method == "solve_ivp" and self.ivp_method not in IVP_METHODS:
            raise ParamError(f"solver: ivp_method must be one of {', '.join(IVP_METHODS)}, got {self.ivp_method!r}")
        if self.engine not in ENGINES:
            raise ParamError(f"solver: engine must be one of {', '.join(ENGINES)}, got {self.engine!r}")
        if self.kernels not in KERNEL_LINKS:
            raise ParamError(f"solver: kernels must be one of {', '.join(KERNEL_LINKS)}, got {self.kernels!r}")
        if isinstance(self.log_every, bool) or not (isinstance(self.log_every, (int, np.integer)) and self.log_every >= 1):
            raise ParamError(f"log: every must be a whole number >= 1 of steps, got {self.log_every!r}")


# -- Butcher tableaus --------------------------------------------------------------------------
#: a weight expression: a stage index (leaf), ("+", left, right) or ("*", integer, operand)
Tree = Union[int, tuple]


def _parse_combination(expr: str, stages: int) -> Tree:
    """``"(k0 + 2*(k1 + k2)) + k3"`` -> ("+", ("+", 0, ("*", 2, ("+", 1, 2))), 3)."""
    def walk(node: ast.AST) -> Tree:
        if isinstance(node, ast.Name) and node.id.startswith("k") and node.id[1:].isdigit():
            j = int(node.id[1:])
            if j < stages:
                return j
        elif isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add):
            return ("+", walk(node.left), walk(node.right))
        elif isinstance(node, ast.BinOp) and isinstance(node.op, ast.Mult):
            if isinstance(node.left, ast.Constant) and type(node.left.value) is int and node.left.value > 1:
                return ("*", node.left.value, walk(node.right))
        raise ValueError(f"combination {expr!r}: expected sums of k0..k{stages - 1} and products "
                         f"'n*(...)' with an integer n > 1, got {ast.unparse(node)!r}")

    return walk(ast.parse(expr, mode="eval").body)


def _expand(tree: Tree, scale: int = 1, out: dict[int, int] | None = None) -> dict[int, int]:
    """The integer weight of every stage in ``tree``; ValueError if a stage appears twice."""
    out = {} if out is None else out
    if isinstance(tree, int):
        if tree in out:
            raise ValueError(f"combination uses k{tree} twice")
        out[tree] = scale
    elif tree[0] == "+":
        _expand(tree[1], scale, out)
        _expand(tree[2], scale, out)
    else:
        _expand(tree[2], scale * tree[1], out)
    return out


def _fraction(v: Any) -> Fraction:
    return v if isinstance(v, Fraction) else Fraction(v)


@dataclass(frozen=True)
class Tableau:
    """An explicit Runge-Kutta method: Butcher tableau A, b, c and the evaluation order of b.

    ``A`` (strictly lower triangular), ``b`` and ``c`` are exact fractions (given as numbers or
    strings such as ``"1/2"``); ``combination`` writes sum_j b_j K_j as an expression in k0, k1,
    ... with the integer weights ``b * denominator`` (see the module docstring). ``order`` is the
    order the method has (checked by tests against the order conditions).
    """

    name: str
    A: tuple[tuple[Fraction, ...], ...]
    b: tuple[Fraction, ...]
    c: tuple[Fraction, ...]
    combination: str
    order: int
    denominator: int = field(init=False)
    tree: Tree = field(init=False, repr=False)

    def __post_init__(self) -> None:
        A = tuple(tuple(_fraction(a) for a in row) for row in self.A)
        b = tuple(_fraction(v) for v in self.b)
        c = tuple(_fraction(v) for v in self.c)
        s = len(c)
        if len(A) != s or any(len(row) != s for row in A) or len(b) != s or s < 1:
            raise ValueError(f"tableau {self.name}: A must be {s} x {s} and b, c of length {s}")
        if any(A[i][j] != 0 for i in range(s) for j in range(i, s)):
            raise ValueError(f"tableau {self.name}: A must be strictly lower triangular (explicit method)")
        den = math.lcm(*(v.denominator for v in b))
        tree = _parse_combination(self.combination, s)
        weights = _expand(tree)
        want = {j: int(v * den) for j, v in enumerate(b) if v != 0}
        if weights != want:
            raise ValueError(f"tableau {self.name}: combination {self.combination!r} has weights {weights}, "
                             f"b * {den} gives {want}")
        for name, value in (("A", A), ("b", b), ("c", c), ("denominator", den), ("tree", tree)):
            object.__setattr__(self, name, value)

    @property
    def stages(self) -> int:
        return len(self.c)

    def terms(self, s: int) -> tuple[tuple[int, float], ...]:
        """(j, a_sj) of the nonzero entries of row s of A, in increasing j."""
        return tuple((j, float(a)) for j, a in enumerate(self.A[s]) if a != 0)

    def stage_time(self, t: float, h: float, s: int) -> float:
        """t + c_s h (t itself for c_s = 0)."""
        c = self.c[s]
        return t if c == 0 else t + float(c) * h

    # -- evaluation in numpy (the Python stepper, the sampled blocks) -------------------------
    def stage_state_into(self, K: np.ndarray, X: np.ndarray, h: float, s: int, out: np.ndarray) -> None:
        """out = (sum_j (a_sj h) K[j]) + X, in that order, without allocating for one term."""
        terms = self.terms(s)
        if not terms:
            out[:] = X
            return
        j, a = terms[0]
        np.multiply(K[j], a * h, out=out)
        for j, a in terms[1:]:
            out += (a * h) * K[j]
        out += X

    def stage_state(self, ks: Sequence[np.ndarray], x: np.ndarray, h: float, s: int) -> np.ndarray:
        """``stage_state_into`` on a list of stage derivatives, returning a new array."""
        terms = self.terms(s)
        if not terms:
            return x
        acc = (terms[0][1] * h) * ks[terms[0][0]]
        for j, a in terms[1:]:
            acc = acc + (a * h) * ks[j]
        return acc + x

    def combine_rows(self, K: np.ndarray) -> int:
        """Evaluate ``combination`` in place in the rows of K; the row holding the result.

        The rows are used as scratch (RK4: K1 += K2; K1 *= 2; K0 += K1; K0 += K3 -> row 0).
        """
        def ev(node: Tree) -> int:
            if isinstance(node, int):
                return node
            if node[0] == "+":
                left, right = ev(node[1]), ev(node[2])
                K[left] += K[right]
                return left
            row = ev(node[2])
            K[row] *= float(node[1])
            return row

        return ev(self.tree)

    def combine(self, ks: Sequence[np.ndarray]) -> np.ndarray:
        """``combination`` of a list of stage derivatives (new arrays; same order as ``combine_rows``)."""
        def ev(node: Tree) -> np.ndarray:
            if isinstance(node, int):
                return ks[node]
            if node[0] == "+":
                return ev(node[1]) + ev(node[2])
            return float(node[1]) * ev(node[2])

        return ev(self.tree)

    def combination_source(self, leaf: Callable[[int], str]) -> str:
        """``combination`` as source code, ``leaf(j)`` standing for K_j (for the code generator)."""
        def ev(node: Tree) -> str:
            if isinstance(node, int):
                return leaf(node)
            if node[0] == "+":
                return f"({ev(node[1])} + {ev(node[2])})"
            return f"{float(node[1])!r} * {ev(node[2])}"

        return ev(self.tree)

    def step(self, f: Callable[[float, np.ndarray], np.ndarray], t: float, x: np.ndarray, h: float) -> np.ndarray:
        """One step of x' = f(t, x) from (t, x) over h (new arrays; used by the sampled blocks)."""
        ks: list[np.ndarray] = []
        for s in range(self.stages):
            ks.append(f(self.stage_time(t, h, s), self.stage_state(ks, x, h, s)))
        return x + (h / self.denominator) * self.combine(ks)


#: the classical fourth-order Runge-Kutta method
RK4 = Tableau(
    name="rk4",
    A=((0, 0, 0, 0), ("1/2", 0, 0, 0), (0, "1/2", 0, 0), (0, 0, 1, 0)),
    b=("1/6", "1/3", "1/3", "1/6"),
    c=(0, "1/2", "1/2", 1),
    combination="(k0 + 2*(k1 + k2)) + k3",
    order=4,
)


# -- what an integrator drives ---------------------------------------------------------------
class Sink(Protocol):
    """Receives the run: layout once, the signal buffer at every log time, then the end.

    A sink whose class sets ``background = True`` may get its rows from a delivery thread while
    the compiled loop runs on (``quadform.handover``: one row at a time, in order, never two
    threads at once); a run overlaps only when every one of its sinks allows it. A sink that
    blocks (paces to the wall clock, waits for a peer) leaves it unset: a SIGINT then
    interrupts it on the main thread. A background sink whose rows cost enough to matter (the
    MCAP log) also sets ``taper = True``: the compiled loop's last chunks then shrink, so that
    few rows are left to deliver after the loop (``quadform.compiled.TAPER_FLOOR``).
    """

    def open(self, signals: Sequence[Any], meta: dict[str, Any]) -> None: ...
    def write(self, t: float, values: np.ndarray) -> None: ...
    def close(self, summary: dict[str, Any] | None, error: str | None) -> None: ...


class System(Protocol):
    """The engine's public stepping API (implemented by ``quadform.simulator.Simulator``).

    ``evaluate`` computes every output at time t from a state (held blocks only at their hits),
    ``derivatives`` writes dx/dt of that evaluation, ``advance_held`` runs the discrete updates
    and co-simulation steps of a hit, ``check`` raises ``SimulationError`` naming the first
    non-finite value, ``record`` hands the signal buffer to the sinks. ``time`` is the start of
    the step in progress (reported if the run is interrupted).
    """

    opt: SolverOptions
    X0: np.ndarray
    Xe: np.ndarray
    X_final: np.ndarray
    time: float
    #: the earliest termination request of a held block's update / do_step (module docstring)
    terminating: Terminated | None

    @property
    def has_held(self) -> bool: ...
    def initialize(self, X: np.ndarray) -> None: ...
    def evaluate(self, t: float, x: np.ndarray | None = None, hit_step: int | None = None) -> None: ...
    def derivatives(self, t: float, out: np.ndarray) -> None: ...
    def advance_held(self, t: float, step: int) -> None: ...
    def check(self, t: float, X: np.ndarray) -> None: ...
    def record(self, sinks: Sequence[Sink], t: float) -> None: ...

    #: whether any block has events (zero crossings, time or step events)
    has_events: bool

    def grid_events(self, k: int, t: float, X: np.ndarray) -> None: ...


Progress = Callable[[float], None]
#: ``on_boundary(k, t, X)``: the state X at t = t_start + k h, at a step / segment boundary
BoundaryHook = Callable[[int, float, np.ndarray], None]


class Integrator:
    """Advances a ``System`` from t_start to t_stop (see the module docstring)."""

    #: the ``METHODS`` name this integrator implements
    method: str = ""
    #: the tableau of a fixed-step method (what the compiled path generates), else None
    tableau: Tableau | None = None

    def __init__(self) -> None:
        #: called at every step / segment boundary (event location goes there; next issue)
        self.on_boundary: BoundaryHook | None = None

    def run(self, system: System, sinks: Sequence[Sink], progress: Progress | None = None) -> None:
        """The whole run: initialise, step, evaluate and log the end; sets ``system.X_final``."""
        raise NotImplementedError

    def _boundary(self, k: int, t: float, X: np.ndarray) -> None:
        if self.on_boundary is not None:
            self.on_boundary(k, t, X)


class FixedStep(Integrator):
    """An explicit Runge-Kutta method with the fixed step ``opt.dt`` (``rk4``: ``FixedStep(RK4)``).

    Step k: every output at t_k (held blocks at their hits), the non-finite check, the log row,
    the derivatives of stage 0, the discrete updates / co-simulation steps of the hits, then the
    other stages (held outputs hold), then X += (h / d) * combination.
    """

    method = "rk4"

    def __init__(self, tableau: Tableau = RK4) -> None:
        super().__init__()
        self.tableau = tableau
        self._K = np.zeros((tableau.stages, 0))
        self._X_request: np.ndarray | None = None

    def _stages(self, nx: int) -> np.ndarray:
        if self._K.shape[1] != nx:
            self._K = np.zeros((self.tableau.stages, nx))
        return self._K

    def run(self, system: System, sinks: Sequence[Sink], progress: Progress | None = None) -> None:
        opt = system.opt
        h, n = opt.dt, opt.n_steps
        X = system.X0.copy()
        tick = max(1, n // 200)
        system.initialize(X)
        self._boundary(0, opt.t_start, X)
        hook = self.on_boundary
        k, n_end = 0, n
        while k < n_end:
            seen = system.terminating
            self.step(system, k, X, sinks)
            if hook is not None:
                try:
                    hook(k + 1, opt.t_start + (k + 1) * h, X)
                except Terminated as e:
                    system.terminating = earliest(system.terminating, e)
            if system.terminating is not seen:  # a termination request during step k
                j = grid_index(system.terminating.t, opt.t_start, h)  # type: ignore[union-attr]
                if j <= k:  # before the end of this step: the run ends at t_k, logged
                    if self._X_request is not None:
                        X[:] = self._X_request
                    system.X_final = X
                    raise system.terminating  # type: ignore[misc]
                n_end = min(n_end, j)
            if progress is not None and k % tick == 0:
                progress(system.time)
            k += 1
        t = opt.t_start + n_end * h
        _grid_point(system, n_end, t, X, sinks)
        system.X_final = X
        if progress is not None:
            progress(t)
        if system.terminating is not None:
            raise system.terminating

    def step(self, system: System, k: int, X: np.ndarray, sinks: Sequence[Sink]) -> None:
        """Step k: X (the state at its start) becomes the state at its end."""
        opt, tab, Xe = system.opt, self.tableau, system.Xe
        assert tab is not None
        K = self._stages(X.shape[0])
        h = opt.dt
        t = opt.t_start + k * h
        _grid_point(system, k, t, X, sinks)
        system.derivatives(t, K[0])
        seen = system.terminating
        system.advance_held(t, k)
        self._X_request = X.copy() if system.terminating is not seen else None  # X of t_k, if the run ends there
        for s in range(1, tab.stages):
            ts = tab.stage_time(t, h, s)
            tab.stage_state_into(K, X, h, s, out=Xe)
            system.evaluate(ts)
            system.derivatives(ts, K[s])
        X += (h / tab.denominator) * K[tab.combine_rows(K)]

    def substep(self, system: System, t: float, X: np.ndarray, h: float) -> np.ndarray:
        """One step of the tableau from (t, X) over any h, held blocks holding (no hits, no log).

        The arithmetic of ``step`` (for t = t_k, h = dt the same bits, held outputs aside): what
        event location integrates with (``quadform.events``). Returns a new array.
        """
        tab, Xe = self.tableau, system.Xe
        assert tab is not None
        K = self._stages(X.shape[0])
        system.evaluate(t, X)
        system.derivatives(t, K[0])
        for s in range(1, tab.stages):
            ts = tab.stage_time(t, h, s)
            tab.stage_state_into(K, X, h, s, out=Xe)
            system.evaluate(ts)
            system.derivatives(ts, K[s])
        return X + (h / tab.denominator) * K[tab.combine_rows(K)]


class SolveIvp(Integrator):
    """scipy's ``solve_ivp`` (``method`` one of ``IVP_METHODS``), logging on the step grid.

    With held blocks the run is cut into segments of one step (their hits lie on the grid; they
    are evaluated and updated at each segment start); otherwise one segment covers the run and
    the solver picks its steps.
    """

    method = "solve_ivp"

    def __init__(self, ivp_method: str = SolverOptions.ivp_method, rtol: float = SolverOptions.rtol,
                 atol: float = SolverOptions.atol, max_step: float = SolverOptions.max_step) -> None:
        super().__init__()
        self.ivp_method, self.rtol, self.atol, self.max_step = ivp_method, rtol, atol, max_step

    def run(self, system: System, sinks: Sequence[Sink], progress: Progress | None = None) -> None:
        from scipy.integrate import solve_ivp

        opt = system.opt
        h, n = opt.dt, opt.n_steps
        X = system.X0.copy()
        kbuf = np.zeros_like(X)
        system.initialize(X)
        self._boundary(0, opt.t_start, X)
        seg = 1 if system.has_held else n

        def f(t: float, x: np.ndarray) -> np.ndarray:
            system.evaluate(t, x)
            system.derivatives(t, kbuf)
            return kbuf.copy()

        k, n_end = 0, n
        while k < n_end:
            k1 = min(n_end, k + seg)
            t0, t1 = opt.t_start + k * h, opt.t_start + k1 * h
            system.time = t0
            system.evaluate(t0, X, hit_step=k)
            if opt.check_finite:
                system.check(t0, X)
            seen = system.terminating
            system.advance_held(t0, k)
            if system.terminating is not seen:  # see the module docstring (held blocks: segments of one step)
                j = grid_index(system.terminating.t, opt.t_start, h)  # type: ignore[union-attr]
                if j <= k:
                    if k % opt.log_every == 0:
                        system.record(sinks, t0)
                    system.X_final = X
                    raise system.terminating  # type: ignore[misc]
                n_end = min(n_end, j)
            log_steps = [j for j in range(k, k1) if j % opt.log_every == 0]
            if X.size:
                sol = solve_ivp(f, (t0, t1), X, method=self.ivp_method, rtol=self.rtol, atol=self.atol,
                                max_step=self.max_step, t_eval=[opt.t_start + j * h for j in log_steps] + [t1],
                                dense_output=False)
                if sol.status < 0:
                    raise SimulationError(f"solve_ivp failed: {sol.message}", t0)
                Ys = sol.y
            else:
                Ys = np.zeros((0, len(log_steps) + 1))
            for i, j in enumerate(log_steps):
                tj = opt.t_start + j * h
                system.evaluate(tj, Ys[:, i])  # held outputs keep the values of their hit above
                system.record(sinks, tj)
            X = Ys[:, -1].copy()
            if opt.check_finite and not np.isfinite(X).all():
                system.check(t1, X)
            self._boundary(k1, t1, X)
            if progress is not None:
                progress(t1)
            k = k1
        t = opt.t_start + n_end * h
        system.evaluate(t, X, hit_step=n_end)
        if n_end % opt.log_every == 0:
            system.record(sinks, t)
        system.X_final = X
        if system.terminating is not None:
            raise system.terminating


def _grid_point(system: System, k: int, t: float, X: np.ndarray, sinks: Sequence[Sink]) -> None:
    """At grid point k (time t, state X): every output (held blocks at their hits), the finite
    check and, at a log time, the sinks."""
    system.time = t
    system.evaluate(t, X, hit_step=k)
    if system.opt.check_finite:
        system.check(t, X)
    if system.has_events:
        system.grid_events(k, t, X)
    if k % system.opt.log_every == 0:
        system.record(sinks, t)


def integrator_for(opt: SolverOptions) -> Integrator:
    """The integrator of ``opt.method`` (``rk4``: ``FixedStep(RK4)``; ``solve_ivp``: ``SolveIvp``)."""
    if opt.method == "rk4":
        return FixedStep(RK4)
    if opt.method == "solve_ivp":
        return SolveIvp(opt.ivp_method, opt.rtol, opt.atol, opt.max_step)
    raise ParamError(f"solver: method must be one of {', '.join(METHODS)}, got {opt.method!r}")
