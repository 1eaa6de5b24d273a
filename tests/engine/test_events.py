"""Events of native blocks (quadform.events): zero crossings located inside a step, time events,
step events, on both engines with the same bits.

The bouncing ball is the reference problem: between bounces the motion has constant acceleration,
which one RK4 step integrates exactly (a quadratic in t), so every error left comes from the event
location. With the bracket width tol, the located time is late by at most tol; the velocity after
the bounce is then off by at most g*tol (relative 2e-10 for tol = 1e-10 s), and so are the heights:
tolerances below are 1e-6 relative (the issue's) and they hold with orders of magnitude to spare.
"""
from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from quadform import Block, Diagram, Param, SimulationError, Simulator, SolverOptions
from quadform.events import Cause
from quadform.kernel import Kernel, jitable

G, E, H0 = 9.81, 0.7, 1.0
TINY = sys.float_info.min  # the ball restarts just above the floor (as the Modelica Reference FMU does)


@jitable
def ball_output(t, x, P, h_, v):  # h is a reserved argument name (quadform.kernel): the port h is h_
    h_[0] = x[0]
    v[0] = x[1]
    return 0


@jitable
def ball_derivatives(t, x, P, dx):
    dx[0] = x[1]
    dx[1] = -P[0]
    return 0


@jitable
def ball_indicators(t, x, P, z):
    z[0] = x[0]
    return 0


class Ball(Block):
    """A ball bouncing on a floor at height 0: one indicator (h), v := -e v at the bounce."""

    type_name = "test_ball"
    params = (Param("g", "float", G, ""), Param("e", "float", E, ""), Param("h0", "float", H0, ""))

    def setup(self, p):
        self.add_output("h", (), "m", depends=())
        self.add_output("v", (), "m/s", depends=())
        self.declare_state([p.h0, 0.0], ["h", "v"])
        self.declare_indicators(["h"])

    def output(self, t, x, u, p):
        return (x[0], x[1])

    def derivatives(self, t, x, u, p):
        return np.array([x[1], -p.g])

    def indicators(self, t, x, u, p):
        return np.array([x[0]])

    def handle_event(self, t, x, u, p, cause):
        assert cause.indicators == (0,)
        if x[0] <= 0 and x[1] < 0:
            return np.array([TINY, -p.e * x[1]])
        return None

    def kernel(self):
        return Kernel((self.p.g,), output=ball_output, derivatives=ball_derivatives, indicators=ball_indicators)


def bounce_times(n: int) -> list[float]:
    """t_1 = sqrt(2 h0 / g); t_{k+1} = t_k + 2 e^k v_1 / g."""
    t1 = math.sqrt(2 * H0 / G)
    v1 = G * t1
    out = [t1]
    for k in range(1, n):
        out.append(out[-1] + 2 * E**k * v1 / G)
    return out


def run_ball(engine: str, stop: float = 2.0, dt: float = 1e-3, **kw):
    d = Diagram("bounce")
    d.add(Ball("ball"))
    return Simulator(d.build(), SolverOptions(t_stop=stop, dt=dt, engine=engine, **kw)).run()


@pytest.mark.parametrize("engine", ["python", "compiled"])
def test_bounce_times_and_heights_match_the_closed_form(engine):
    res = run_ball(engine)
    assert res.meta["engine"] == engine
    times = [e.t for e in res.events]
    want = [t for t in bounce_times(20) if t < 2.0]
    assert len(times) == len(want) == 4
    assert all(e.block == "ball" and e.kinds == ("state",) and e.indicators == ("h",) for e in res.events)
    # located to the bracket width (1e-10 s), plus the lateness carried over from earlier bounces
    np.testing.assert_allclose(times, want, rtol=0, atol=1e-9)
    # the apex after bounce n, from any logged point between bounces n and n+1 (energy: h + v^2/2g),
    # against e^(2n) h0
    h, v, t = res["ball.h"], res["ball.v"], res.t
    for n in range(1, len(want)):
        i = np.flatnonzero((t > want[n - 1]) & (t < want[n]))[len(np.flatnonzero((t > want[n - 1]) & (t < want[n]))) // 2]
        apex = h[i] + v[i] ** 2 / (2 * G)
        assert apex == pytest.approx(E ** (2 * n) * H0, rel=1e-6)
    assert h.min() >= 0.0  # never below the floor at a logged point
    assert res.meta["events"]["count"] == 4


def test_zeno_behaviour_ends_the_run_with_a_clear_error():
    """Without a resting rule the bounces accumulate at t = t1 + (2 v1 / g) e / (1 - e) = 2.558 s."""
    t1 = bounce_times(1)[0]
    zeno = t1 + 2 * G * t1 / G * E / (1 - E)
    with pytest.raises(SimulationError, match="more than 1000 events in the step") as info:
        run_ball("python", stop=3.0)
    assert info.value.t == pytest.approx(zeno, abs=2e-3)


def test_both_engines_give_the_same_bits():
    a, b = run_ball("python"), run_ball("compiled")
    assert b.meta["engine"] == "compiled"
    np.testing.assert_array_equal(a.data, b.data)
    assert [e.t for e in a.events] == [e.t for e in b.events]


def test_the_event_tolerance_is_the_bracket_width():
    coarse = run_ball("python", stop=0.5, event_tol=1e-4)
    fine = run_ball("python", stop=0.5, event_tol=1e-12)
    t1 = bounce_times(1)[0]
    assert 0 <= coarse.events[0].t - t1 <= 1e-4
    assert 0 <= fine.events[0].t - t1 <= 1e-11


def test_without_events_the_ball_falls_through_the_floor():
    """The indicator is what stops it: the same block without indicators falls below 0."""

    class Falling(Ball):
        def setup(self, p):
            super().setup(p)
            self.indicator_names = []

    d = Diagram("fall")
    d.add(Falling("ball"))
    res = Simulator(d.build(), SolverOptions(t_stop=1.0, dt=1e-3)).run()
    assert res["ball.h"].min() < -3.0
    assert res.events == []
    assert "events" not in res.meta


class Clock(Block):
    """Time events at t = 0.25, 0.5, ...: a counter output (a discrete state kept in the block)."""

    type_name = "test_clock"
    has_time_events = True
    params = (Param("period", "float", 0.25, ""),)

    def setup(self, p):
        self.add_output("count", (), "1", depends=())
        self.next_t = p.period
        self.count = 0

    def start(self, t0):
        self.next_t, self.count = t0 + self.p.period, 0

    def output(self, t, x, u, p):
        return (float(self.count),)

    def next_event_time(self):
        return self.next_t

    def handle_event(self, t, x, u, p, cause):
        assert cause.time
        self.count += 1
        self.next_t = t + p.period
        return None


@pytest.mark.parametrize("dt", [0.05, 0.03])
def test_time_events_end_a_step_exactly_at_their_time(dt):
    """With dt = 0.03 the events fall inside steps (0.25 = 8.33 steps): the step is split there."""
    d = Diagram("clock")
    d.add(Clock("clk"))
    res = Simulator(d.build(), SolverOptions(t_stop=1.2, dt=dt)).run()
    times = [e.t for e in res.events]
    assert times == pytest.approx([0.25, 0.5, 0.75, 1.0], abs=1e-12)
    assert all(e.kinds == ("time",) for e in res.events)
    # the counter steps at the event: logged values are 0 before 0.25 and 1 from the first grid point after
    c, t = res["clk.count"], res.t
    assert (c[t < 0.25 - 1e-12] == 0).all() and (c[(t > 0.25 + 1e-12) & (t < 0.5 - 1e-12)] == 1).all()


def test_a_time_event_inside_a_step_splits_the_integration_of_the_rest():
    """A ball dropped beside a clock whose events fall inside steps: the split substeps integrate
    the quadratic exactly, so the bounce time is unchanged."""
    d = Diagram("both")
    d.add(Ball("ball"))
    d.add(Clock("clk", period=0.1003))
    res = Simulator(d.build(), SolverOptions(t_stop=1.0, dt=1e-3)).run()
    bounces = [e.t for e in res.events if e.block == "ball"]
    assert bounces == pytest.approx([bounce_times(1)[0]], abs=1e-9)
    ticks = [e.t for e in res.events if e.block == "clk"]
    assert ticks == pytest.approx([0.1003 * i for i in range(1, 10)], abs=1e-12)


class Stepper(Block):
    """Asks for an event at the end of every 10th step (FMI's step events)."""

    type_name = "test_stepper"
    needs_step_completed = True

    def setup(self, p):
        self.add_output("events", (), "1", depends=())

    def start(self, t0):
        self.calls = self.handled = 0

    def output(self, t, x, u, p):
        return (float(self.handled),)

    def step_completed(self, t, x, u, p):
        self.calls += 1
        return self.calls % 10 == 0

    def handle_event(self, t, x, u, p, cause):
        assert cause.step
        self.handled += 1


def test_step_events_are_asked_for_at_the_end_of_a_step():
    d = Diagram("steps")
    s = d.add(Stepper("st"))
    res = Simulator(d.build(), SolverOptions(t_stop=1.0, dt=0.01)).run()
    assert s.calls == 101  # every grid point, t_start included
    assert s.handled == 10 and len(res.events) == 10
    assert res.events[0].t == pytest.approx(0.09)


class Chatter(Block):
    """x' = -1 while the mode is up, +1 while down; the mode flips where x crosses 0: a sliding
    mode, with events closer and closer together (no step past t = 0.5 can be finished)."""

    type_name = "test_chatter"

    def setup(self, p):
        self.add_output("y", (), "1", depends=())
        self.declare_state([0.5], ["x"])
        self.declare_indicators(["x"])

    def start(self, t0):
        self.up = True

    def output(self, t, x, u, p):
        return (x[0],)

    def derivatives(self, t, x, u, p):
        return np.array([-1.0 if self.up else 1.0])

    def indicators(self, t, x, u, p):
        return np.array([x[0]])

    def handle_event(self, t, x, u, p, cause):
        self.up = not self.up


def test_chattering_ends_the_run_with_a_clear_error():
    d = Diagram("chat")
    d.add(Chatter("c"))
    with pytest.raises(SimulationError, match="more than 1000 events in the step"):
        Simulator(d.build(), SolverOptions(t_stop=1.0, dt=0.01)).run()


def test_solve_ivp_does_not_locate_events_and_says_so(caplog):
    d = Diagram("ivp")
    d.add(Ball("ball"))
    with caplog.at_level("WARNING", logger="quadform"):
        res = Simulator(d.build(), SolverOptions(t_stop=1.0, dt=1e-2, method="solve_ivp")).run()
    assert "events of 'ball' are not located by solver method 'solve_ivp'" in caplog.text
    assert res.events == [] and res["ball.h"].min() < -0.5


def test_cause_merges_and_names_its_kinds():
    c = Cause(indicators=(1,)).merged(Cause(time=True))
    assert c.kinds == ("state", "time") and c.indicators == (1,)
