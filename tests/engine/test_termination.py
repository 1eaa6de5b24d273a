"""A block asks the run to end (``quadform.errors.Terminated``): the generic mechanism, with
native blocks, on both engines (FMUs: tests/fmu/test_fmu_cosim.py).

A ramp x' = 1 (x(t) = t: RK4 is exact for it up to rounding) drives a discrete block that asks
to end the run ``ahead`` seconds after the first hit where its input reaches ``level``.
"""
from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from quadform import Block, Diagram, Param, Simulator, SolverOptions
from quadform.errors import Terminated
from quadform.kernel import TERMINATE, Kernel, jitable

DT = 1e-3


@jitable
def ramp_output(t, x, P, y):
    y[0] = x[0]
    return 0


@jitable
def ramp_derivatives(t, x, P, dx):
    dx[0] = 1.0
    return 0


class Ramp(Block):
    type_name = "test_ramp"

    def setup(self, p: Any) -> None:
        self.add_output("y", (), "1")
        self.declare_state([0.0], ["x"])

    def output(self, t: float, x: np.ndarray, u: tuple, p: Any) -> tuple:
        y = np.empty(1)
        ramp_output(t, x, (), y)
        return (y[0],)

    def derivatives(self, t: float, x: np.ndarray, u: tuple, p: Any) -> np.ndarray:
        dx = np.empty(1)
        ramp_derivatives(t, x, (), dx)
        return dx

    def kernel(self) -> Kernel:
        return Kernel((), output=ramp_output, derivatives=ramp_derivatives)


@jitable
def stop_output(t, x, u, P, hits):
    hits[0] = x[0]
    return 0


@jitable
def stop_update(t, x, u, P, x_next):
    rec = P[1]
    if u >= P[0]:  # record the request (the contract: the Python update raises it, not stepping again)
        rec[0] = 1.0
        rec[1] = t
        return TERMINATE
    x_next[0] = x[0] + 1.0
    return 0


class StopAt(Block):
    """Counts its hits; asks to end the run ``ahead`` s after the hit where u >= level."""

    type_name = "test_stop_at"
    params = (Param("level", "float", 0.3, "input level"), Param("ahead", "float", 0.0, "delay of the stop", unit="s"))

    def setup(self, p: Any) -> None:
        self.add_input("u", (), "1")
        self.add_output("hits", (), "1", depends=())
        self.declare_state([0.0], ["hits"], sample_time=DT)
        self._rec = np.zeros(2)  # (1: a request recorded, its time): written by the kernel

    def output(self, t: float, x: np.ndarray, u: tuple, p: Any) -> tuple:
        return (float(x[0]),)

    def update(self, t: float, x: np.ndarray, u: tuple, p: Any) -> np.ndarray:
        xn = np.empty(1)
        if not self._rec[0]:  # the compiled loop has not stepped this hit already
            stop_update(t, x, float(u[0]), (p.level, self._rec), xn)
        if self._rec[0]:
            self._rec[0] = 0.0
            raise Terminated(f"input reached {p.level}", self._rec[1] + p.ahead)
        return xn

    def kernel(self) -> Kernel:
        return Kernel((self.p.level, self._rec), output=stop_output, update=stop_update)


class StopInOutput(Block):
    """Asks to end the run from ``output`` (no kernel: the Python path only)."""

    type_name = "test_stop_in_output"

    def setup(self, p: Any) -> None:
        self.add_input("u", (), "1")
        self.add_output("y", (), "1")

    def output(self, t: float, x: np.ndarray, u: tuple, p: Any) -> tuple:
        if float(u[0]) >= 0.3:
            raise Terminated("input reached 0.3", t)
        return (float(u[0]),)


def diagram(stop: Block) -> Diagram:
    d = Diagram("term")
    d.add(Ramp("ramp"))
    d.add(stop)
    d.connect("ramp.y", f"{stop.name}.u")
    return d


def run(d: Diagram, engine: str = "auto", method: str = "rk4"):
    return Simulator(d.build(), SolverOptions(t_stop=1.0, dt=DT, engine=engine, method=method)).run()


@pytest.mark.parametrize("ahead_steps", [0, 2.5])
def test_a_native_block_ends_the_run_at_the_last_grid_point_before_its_request(ahead_steps):
    runs = {e: run(diagram(StopAt("stop", ahead=ahead_steps * DT)), e) for e in ("python", "compiled")}
    c, p = runs["compiled"], runs["python"]
    assert c.meta["engine"] == "compiled" and p.meta["engine"] == "python"
    assert np.array_equal(c.t, p.t) and all(np.array_equal(c[q], p[q]) for q in p.paths())
    y = p["ramp.y"]
    k = int(np.argmax(y >= 0.3))  # the hit that asks (x(t) = t, so k is 300 give or take rounding)
    assert 299 <= k <= 301
    for r in runs.values():
        m = r.meta
        assert m["outcome"] == "terminated" and m["terminated_by"] == "stop" and m["terminate_reason"] == "input reached 0.3"
        # the request is at t_k + ahead: the run ends at the last grid point at or before it, logged
        assert r.t.size == k + 1 + int(ahead_steps) and m["t_end"] == r.t[-1]
        assert m["terminate_time"] == pytest.approx(r.t[k] + ahead_steps * DT, abs=1e-15)
        assert r["stop.hits"][-1] == k  # no update at or after the hit that asked


def test_solve_ivp_ends_where_the_fixed_step_run_does():
    r = run(diagram(StopAt("stop", ahead=2.5 * DT)), method="solve_ivp")
    f = run(diagram(StopAt("stop", ahead=2.5 * DT)), engine="python")
    assert r.meta["outcome"] == "terminated" and np.array_equal(r.t, f.t)


@pytest.mark.parametrize("engine", ["auto", "python"])  # auto: StopInOutput (no kernel) called from the compiled loop
def test_a_request_from_output_ends_the_run_at_the_last_logged_row(engine):
    r = run(diagram(StopInOutput("stop")), engine=engine)
    assert r.meta["engine"] == ("compiled" if engine == "auto" else "python") and r.meta["outcome"] == "terminated"
    assert r["ramp.y"][-1] < 0.3 and r.t[-1] + DT >= 0.3 - 1e-12  # the row that asked is not logged
    assert r.meta["t_end"] == r.t[-1] and r.meta["terminate_time"] == pytest.approx(r.t[-1] + DT, abs=1e-15)


def test_a_completed_run_says_so():
    r = run(diagram(StopAt("stop", level=10.0)))
    assert r.meta["outcome"] == "completed" and r.meta["t_end"] == 1.0 and "terminated_by" not in r.meta
