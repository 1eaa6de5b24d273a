"""Value kinds of ports (quadform.ports): wiring checks, the convert block (Python and compiled
paths bit-identical), constants of each kind, matrix ports."""
from __future__ import annotations

import numpy as np
import pytest

from quadform import Block, Diagram, Simulator, SolverOptions
from quadform.errors import BuildError, ParamError, PortError, SimulationError
from quadform.kernel import Kernel, jitable
from quadform.ports import Port, check_compatible
from quadform.stdblocks import Constant, Convert


class Torque(Block):
    """A sink with a real input (a torque) that integrates it: x' = tau."""

    type_name = "torque_sink"

    def setup(self, p) -> None:
        self.add_input("tau", (), "1", "torque (per unit)")
        self.add_output("x", (), "s", depends=())
        self.declare_state([0.0])

    def output(self, t, x, u, p):
        return (x[0],)

    def derivatives(self, t, x, u, p):
        return np.array([float(u[0])])


class Ramp(Block):
    """y = a t + b (real), for the convert block's input."""

    type_name = "ramp"

    def setup(self, p) -> None:
        self.add_output("y", (), "1", depends=())

    def output(self, t, x, u, p):
        return (1.3 * t - 0.7,)

    def kernel(self):
        return Kernel((), output=_ramp)


@jitable
def _ramp(t, x, P, y):
    y[0] = 1.3 * t - 0.7
    return 0


def test_boolean_output_to_real_input_is_one_located_error():
    d = Diagram("d")
    d.add(Constant("flag", value=True, kind="boolean"))
    d.add(Torque("sink"))
    d.connect("flag.y", "sink.tau", where="s.yaml:7")
    with pytest.raises(BuildError) as e:
        d.build()
    msg = str(e.value)
    assert "\n" not in msg
    assert msg.startswith("s.yaml:7: kind mismatch: flag.y is boolean but sink.tau expects real")
    assert "type: convert" in msg and "to: real" in msg


def test_integer_and_enumeration_kinds_must_agree():
    a = Port("y", (), "1", kind="integer")
    with pytest.raises(PortError, match="a.y is integer but b.u expects real"):
        check_compatible(a, "a.y", Port("u", (), "1"), "b.u")
    with pytest.raises(PortError, match="expects enumeration Mode"):
        check_compatible(Port("y", (), "1", kind="enumeration", enum="Gear"), "a.y",
                         Port("u", (), "1", kind="enumeration", enum="Mode"), "b.u")
    check_compatible(a, "a.y", Port("u", (), "1", kind="integer"), "b.u")  # same kind: fine
    assert Port("M", (2, 2), "1").describe() == "matrix[2x2] in 1"
    assert Port("b", (), "1", kind="boolean").describe() == "scalar boolean in 1"


def test_constant_checks_its_kind():
    with pytest.raises(ParamError, match="kind integer needs whole numbers"):
        Constant("c", value=1.5, kind="integer")
    with pytest.raises(ParamError, match="kind boolean needs true/false or 0/1"):
        Constant("c", value=2, kind="boolean")
    assert Constant("c", value=[[1, 2], [3, 4]]).outputs[0].shape == (2, 2)


def _convert_diagram(to: str, rounding: str = "nearest") -> Diagram:
    d = Diagram("d")
    d.add(Ramp("r"))
    d.add(Convert("c", to=to, rounding=rounding))
    d.add(Convert("back", to="real"))
    d.connect("r.y", "c.u")
    d.connect("c.y", "back.u")
    return d


@pytest.mark.parametrize("to,rounding", [("integer", "nearest"), ("integer", "floor"), ("integer", "ceil"),
                                         ("integer", "trunc"), ("boolean", "nearest")])
def test_convert_semantics_and_compiled_path_bit_identical(to, rounding):
    built = _convert_diagram(to, rounding).build()
    assert built.block("c").outputs[0].kind == to
    runs = {}
    for engine in ("python", "compiled"):
        sim = Simulator(built, SolverOptions(t_stop=2.0, dt=0.01, engine=engine))
        runs[engine] = sim.run()
        assert runs[engine].meta["engine"] == engine
    py, co = runs["python"], runs["compiled"]
    assert np.array_equal(py["c.y"], co["c.y"]) and np.array_equal(py["back.y"], co["back.y"])
    u = 1.3 * py.t - 0.7
    want = {"nearest": np.rint(u), "floor": np.floor(u), "ceil": np.ceil(u), "trunc": np.trunc(u)}[rounding] + 0.0
    if to == "boolean":
        want = (u != 0).astype(float)
    assert np.array_equal(py["c.y"], want)


def test_convert_ties_to_even_and_failure():
    c = Convert("c", to="integer")
    assert [float(c.output(0, None, (v,), c.p)[0]) for v in (2.5, 3.5, -2.5, -0.4)] == [2.0, 4.0, -2.0, 0.0]
    with pytest.raises(SimulationError, match=r"block 'c' \(convert\): cannot convert inf to integer"):
        c.output(0.0, None, (np.inf,), c.p)
    with pytest.raises(SimulationError, match="beyond 2\\^53"):
        c.output(0.0, None, (2.0**60,), c.p)


def test_matrix_ports_run_and_result_is_shaped():
    class Trace(Block):
        type_name = "trace"

        def setup(self, p) -> None:
            self.add_input("M", (2, 2), "1")
            self.add_output("tr", (), "1")

        def output(self, t, x, u, p):
            assert u[0].shape == (2, 2)  # Python methods receive a matrix shaped
            return (u[0][0, 0] + u[0][1, 1],)

    d = Diagram("d")
    d.add(Constant("m", value=[[1.0, 2.0], [3.0, 4.0]]))
    d.add(Trace("tr"))
    d.connect("m.y", "tr.M")
    res = Simulator(d.build(), SolverOptions(t_stop=0.01, dt=0.01)).run()
    assert res["m.y"].shape == (2, 2, 2) and res["m.y"][0].tolist() == [[1.0, 2.0], [3.0, 4.0]]
    assert res["tr.tr"][0] == 5.0
