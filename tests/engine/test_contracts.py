"""Contracts every registered block type keeps (``quadform.blocktypes.known()``), checked per type.

1. **Kernel arguments follow the ports.** A kernel function's parameter names are, in order,
   ``t, x``, the input ports (``add_input`` order), ``P``, the output ports (``add_output``
   order), then ``dx`` (fused output / derivatives) or ``x_next`` (update) -- with the spelling
   rule of ``quadform.kernel.port_arguments`` for a port named like a reserved argument or a
   keyword (``x`` -> ``x_``). ``check_kernel`` enforces it when the engine lays out a diagram.
2. **Output sizes agree.** At one valid point (zeros, or the point in ``VALID_INPUTS``) the
   kernel writes every entry of every declared output (and of dx), nothing beyond (numpy raises),
   and returns status 0; the block's Python ``output`` returns one value per output port with the
   port's shape. (An FMU kernel calls C by address and runs only compiled: there the Python
   methods are checked, on a started instance.)
3. **Parameters are documented.** Every ``Param`` has a non-empty ``doc``. The unit rule: a
   numeric parameter (kind float, int, vector, matrix) has a non-empty ``unit``, which is one of
   * an SI unit expression of known symbols (``m``, ``rad/s``, ``kg*m^2``, ``N*m*s``, ...);
   * ``"1"`` for a dimensionless number: ratios, gains between like quantities, counts, seeds;
   * ``"{name}"`` (possibly inside an expression) for a unit chosen by the str parameter ``name``
     of the same block (e.g. a disturbance amplitude in ``{unit}``, N or N*m);
   * ``"mixed"`` for an array whose entries carry different units (its doc says which).
   Non-numeric parameters (str, bool, any: choices, flags, paths, expressions) need no unit; if
   they give one, it follows the same rule.

And: swapping two ``add_input`` calls of a two-input kernel block (y = a - b), which without the
contract silently flips the sign of y, is caught with an error naming the block, the kernel
function, the expected and the actual argument lists.
"""
from __future__ import annotations

import inspect
import math
import re

import numpy as np
import pytest

from quadform import Block, BuildError, Diagram, Simulator, SolverOptions
from quadform.blocktypes import known
from quadform.blocktypes import resolve as resolve_type
from quadform.compiled import kernel_of
from quadform.kernel import Kernel, check_kernel, jitable, kernel_arguments, port_arguments, py_inputs, py_output
from quadform.stdblocks import Constant

#: parameters a type needs to be built at all (FMU paths come from the fixture)
REQUIRED = {"constant": {"value": [1.0, 2.0]}, "convert": {"to": "integer", "size": 2}}
#: a valid operating point (inputs not listed are zero): inside the controllers' domain
VALID_INPUTS = {
    "formation_sensor": {"p_leader": [6.0, 0.0, 0.0]},
    "proposed": {"l": 6.0, "alpha": math.pi / 3, "beta": math.pi / 3},
}
#: the registered types without a kernel (they run in Python); a new kernel must update this
NO_KERNEL = {"gain", "sum", "state_space", "leader_expr"}
SENTINEL = 1.2345e300  # never a plausible output value
UNIT_SYMBOLS = {"m", "s", "kg", "N", "rad", "deg", "Hz", "A", "V", "K", "W", "J", "Pa", "g"}


@pytest.fixture(scope="module")
def fmu_path():
    from quadform.fmu.build import build_fmu

    return build_fmu("quadrotor", 2)


REGISTRY = known()


def case_ids() -> list[str]:
    return [t for t in REGISTRY if t != "fmu"] + ["fmu/me", "fmu/cs"]


def make(case: str, request) -> Block:
    """An instance of a registered type with default (or minimal required) parameters."""
    if case.startswith("fmu/"):
        cls = resolve_type("fmu")
        return cls(case.replace("/", "_"), path=str(request.getfixturevalue("fmu_path")), kind=case[4:])
    return resolve_type(case)(case, **REQUIRED.get(case, {}))


def inputs(block: Block, case: str) -> tuple:
    """The inputs as the engine passes them: a 0-d array for a scalar port, a 1-d array otherwise."""
    valid = VALID_INPUTS.get(case, {})
    return tuple(np.array(valid.get(q.name, np.zeros(q.shape)), dtype=float).reshape(q.shape) for q in block.inputs)


# -- 1. arguments ----------------------------------------------------------------------------------
@pytest.mark.parametrize("case", case_ids())
def test_kernel_arguments_are_the_declared_ports(case, request):
    b = make(case, request)
    k = b.kernel()
    if case in NO_KERNEL:
        assert k is None
        return
    assert isinstance(k, Kernel) and k.output is not None
    ins, outs = [q.name for q in b.inputs], [q.name for q in b.outputs]
    u, y = port_arguments(ins, outs)
    for what in ("output", "derivatives", "update"):
        fn = getattr(k, what)
        if fn is None:
            continue
        got = tuple(inspect.signature(fn).parameters)
        tail = {"output": ("dx",) if k.fused else (), "derivatives": ("dx",), "update": ("x_next",)}[what]
        want = ("t", "x", *u, "P", *(y if what == "output" else ()), *tail)
        assert got == want, f"{case} {what}: {got}"
        assert got == kernel_arguments(ins, outs, what, k.fused)
    if k.do_step is not None:  # a co-simulation block's step: (t, h, inputs, P)
        got = tuple(inspect.signature(k.do_step).parameters)
        assert got == ("t", "h", *u, "P") == kernel_arguments(ins, outs, "do_step"), f"{case} do_step: {got}"
    check_kernel(b, k, case)  # the engine's own check agrees
    assert kernel_of(b)[2] is None  # and the block compiles


def test_port_names_become_the_argument_names_except_reserved_ones():
    assert port_arguments(["p", "v"], ["F", "tau"]) == (("p", "v"), ("F", "tau"))
    # the FMU's default ports include an output "x"; a keyword and a clash get a trailing "_"
    assert port_arguments(["x", "t", "lambda"], ["x", "y", "P", "dx"]) == (("x_", "t_", "lambda_"), ("x__", "y", "P_", "dx_"))
    assert port_arguments(["a"], ["a"]) == (("a",), ("a_",))
    assert kernel_arguments(["a", "b"], ["y"], "update") == ("t", "x", "a", "b", "P", "x_next")


# -- 2. sizes --------------------------------------------------------------------------------------
@pytest.mark.parametrize("case", case_ids())
def test_outputs_have_the_declared_sizes(case, request):
    b = make(case, request)
    u = inputs(b, case)
    x = b.x0.copy()
    k = b.kernel()
    if k is not None and not case.startswith("fmu/"):  # the kernel itself, in Python
        ys = [np.full(q.size, SENTINEL) for q in b.outputs]
        dx = np.full(b.n_states, SENTINEL)
        status = k.output(0.0, x, *py_inputs(b, u), k.params, *ys, *([dx] if k.fused else []))
        assert status == 0, f"{case}: not a valid point (status {status})"
        for q, y in zip(b.outputs, ys):
            assert not np.any(y == SENTINEL), f"{case}: output {q.name} not written in full ({q.size} entries)"
        if k.derivatives is not None:
            dx = np.full(b.n_states, SENTINEL)
            assert k.derivatives(0.0, x, *py_inputs(b, u), k.params, dx) == 0
        if k.fused or k.derivatives is not None:
            assert not np.any(dx == SENTINEL), f"{case}: dx not written in full ({b.n_states} entries)"
    started = case.startswith("fmu/")
    if started:
        b.start(0.0)
        if b.n_states:
            x = b.initialize(0.0, x, u, b.p)
    try:
        vals = b.output(0.0, x, u, b.p)
        assert len(vals) == len(b.outputs), case
        for q, v in zip(b.outputs, vals):
            assert np.shape(v) == q.shape, f"{case}: output {q.name} has shape {np.shape(v)}, declared {q.shape}"
            assert np.all(np.isfinite(v)), f"{case}: output {q.name} = {v}"
        if b.n_states and not b.is_discrete:
            assert np.shape(b.derivatives(0.0, x, u, b.p)) == (b.n_states,)
    finally:
        if started:
            b.stop()


# -- 3. parameters ---------------------------------------------------------------------------------
def unit_problem(unit: str, params: dict) -> str | None:
    if unit in ("1", "mixed"):
        return None
    for ref in re.findall(r"\{(\w+)\}", unit):
        if ref not in params or params[ref].kind != "str":
            return f"unit {unit!r} refers to {ref!r}, which is not a str parameter of the block"
    expr = re.sub(r"\{\w+\}", "1", unit)
    if not re.fullmatch(r"[A-Za-z0-9*/^() .-]+", expr):
        return f"unit {unit!r} is not a unit expression"
    unknown = set(re.findall(r"[A-Za-z]+", expr)) - UNIT_SYMBOLS
    return f"unit {unit!r} uses unknown symbols {sorted(unknown)}" if unknown else None


@pytest.mark.parametrize("type_name", sorted(REGISTRY))
def test_every_param_has_a_description_and_a_unit_where_physical(type_name):
    cls = resolve_type(type_name)
    params = {p.name: p for p in cls.params}
    problems = []
    for p in cls.params:
        if not p.doc.strip():
            problems.append(f"{p.name}: no doc")
        if p.kind in ("float", "int", "vector", "matrix") and not p.unit:
            problems.append(f"{p.name}: numeric parameter without a unit")
        elif p.unit and (why := unit_problem(p.unit, params)):
            problems.append(f"{p.name}: {why}")
    assert not problems, f"{type_name}: {problems}"


def test_the_unit_rule_rejects_what_it_should():
    params = {"unit": type("P", (), {"kind": "str"})(), "k": type("P", (), {"kind": "float"})()}
    assert unit_problem("kg*m^2", params) is None and unit_problem("1/s^2", params) is None
    assert unit_problem("{unit}", params) is None and unit_problem("{unit}/s", params) is None
    assert "not a str parameter" in unit_problem("{k}", params)
    assert "unknown symbols" in unit_problem("furlong/s", params)
    assert "not a unit expression" in unit_problem("m; s", params)


# -- the swapped add_input --------------------------------------------------------------------------
@jitable
def difference_output(t, x, a, b, P, y):
    """Kernel: y = a - b."""
    y[0] = a - b
    return 0


class Difference(Block):
    """y = a - b, a kernel block with two scalar inputs."""

    type_name = "test_difference"

    def setup(self, p):
        self.add_input("a", (), "m")
        self.add_input("b", (), "m")
        self.add_output("y", (), "m", "a - b")

    def output(self, t, x, u, p):
        return py_output(self, self.kernel(), t, x, u)[1]

    def kernel(self):
        return Kernel((), output=difference_output)


class SwappedDifference(Difference):
    """The same block with its two add_input calls swapped: its inputs arrive as (b, a)."""

    def setup(self, p):
        self.add_input("b", (), "m")
        self.add_input("a", (), "m")
        self.add_output("y", (), "m", "a - b")


def difference_diagram(cls: type) -> Diagram:
    d = Diagram("diff")
    d.add(Constant("a", value=5.0, unit="m"))
    d.add(Constant("b", value=3.0, unit="m"))
    d.add(cls("diff"))
    d.connect("a.y", "diff.a")
    d.connect("b.y", "diff.b")
    return d


@pytest.mark.parametrize("engine", ["python", "compiled"])
def test_kernel_block_computes_a_minus_b(engine):
    res = Simulator(difference_diagram(Difference).build(), SolverOptions(t_stop=0.01, dt=1e-3, engine=engine)).run()
    assert res.meta["engine"] == engine
    assert np.all(res["diff.y"] == 2.0)


def test_swapped_inputs_would_flip_the_sign_silently():
    """Why the contract exists: the block's own Python method runs the kernel in port order."""
    b = SwappedDifference("diff")
    a_val, b_val = np.array(5.0), np.array(3.0)
    assert py_output(b, b.kernel(), 0.0, b.x0, (b_val, a_val))[1][0] == -2.0  # (b, a) into (a, b): b - a


@pytest.mark.parametrize("engine", ["python", "compiled", "auto"])
def test_swapped_add_input_is_caught_with_a_clear_error(engine):
    built = difference_diagram(SwappedDifference).build()
    with pytest.raises(BuildError) as info:
        Simulator(built, SolverOptions(t_stop=0.01, dt=1e-3, engine=engine))
    msg = str(info.value)
    assert msg.startswith("block 'diff' (test_difference): kernel function ")
    assert f"{__name__}.difference_output (output)" in msg
    assert "takes (t, x, a, b, P, y)" in msg and "give (t, x, b, a, P, y)" in msg
    assert "argument 3 is 'a' where 'b' is expected" in msg


def test_the_check_also_guards_the_compiled_planner():
    b = SwappedDifference("diff")
    with pytest.raises(BuildError, match="kernel function .*difference_output"):
        kernel_of(b, "f1.diff")
    with pytest.raises(BuildError, match="block 'f1.diff'"):
        check_kernel(b, b.kernel(), "f1.diff")


def test_a_kernel_without_a_fixed_argument_list_is_refused():
    def anything(*args):
        return 0

    b = Difference("d")
    with pytest.raises(BuildError, match=r"has a parameter 'args' that is not positional; expected the arguments \(t, x, a, b, P, y\)"):
        check_kernel(b, Kernel((), output=anything))
    with pytest.raises(BuildError, match="it takes 5 arguments, the ports give 6"):
        check_kernel(b, Kernel((), output=lambda t, x, a, b, P: 0))
