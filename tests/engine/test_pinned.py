"""Parameters pinned for the trampolines (``quadform.pinned``, issue 14): written from Python in
numba's data model, read back by compiled code. The layout is checked against llvmlite's own
offsets for every parameter type of the shipped scenarios; the values against the Python ones,
read in numba; a type it does not write falls back to the parameters passed by value, with the
same bits as the Python path."""
from __future__ import annotations

from collections import namedtuple
from typing import Any

import numba
import numpy as np
import pytest
from llvmlite import ir
from numba import types
from numba.core.registry import cpu_target

import quadform
from quadform import Block, Diagram, Simulator, SolverOptions, argtypes, pinned
from quadform.compiled import Plan, _freeze, generated_source
from quadform.kernel import Kernel, jitable

SCENARIOS = ["paper_iv_a", "paper_iv_b", "paper_iv_a_rbsmc", "hover_pd", "hover_lqr", "swarm_pd"]


def _structs(llty: Any):
    """``llty`` and every struct or array type inside it."""
    if isinstance(llty, (ir.LiteralStructType, ir.ArrayType)):
        yield llty
        for el in (llty.elements if isinstance(llty, ir.LiteralStructType) else [llty.element]):
            yield from _structs(el)


@pytest.mark.parametrize("name", SCENARIOS)
def test_the_layout_of_every_shipped_parameter_type_is_llvms(name):
    ctx = cpu_target.target_context
    plan = Plan(quadform.load_scenario(name).simulator([]))
    assert plan.pinned, "no block of the scenario has its parameters pinned"
    assert not plan.by_value & set(plan.pinned)  # every shipped kernel is called by address
    for i, pt in plan.pinned.items():
        ty = argtypes.typeof(_freeze(plan.slots[i].kernel.params))
        # what the plan holds (quadform.paramtypes, maybe from its memo) is numba's type and recipe
        assert pt.name == str(ty) and (pt.size, pt.recipe) == pinned.recipe(ty), plan.slots[i].path
        llty = ctx.data_model_manager[ty].get_data_type()
        assert pinned._size_align(llty)[0] == llty.get_abi_size(ctx.target_data), ty
        for st in _structs(llty):
            if isinstance(st, ir.LiteralStructType):
                llvm = [st.get_element_offset(ctx.target_data, i) for i in range(len(st.elements))]
            else:  # an array: its elements' size apart
                llvm = [i * st.element.get_abi_size(ctx.target_data) for i in range(st.count)]
            assert pinned.element_offsets(st) == llvm, st
            assert pinned._size_align(st)[0] == st.get_abi_size(ctx.target_data), st


def test_the_layout_of_other_member_types_is_llvms():
    """Members the shipped blocks do not use: a 0-d array, integer and boolean arrays, small
    integers and float32 between doubles (padding), nested and homogeneous tuples."""
    ctx = cpu_target.target_context
    assert pinned.packable(MIXED_TY)
    llty = ctx.data_model_manager[MIXED_TY].get_data_type()
    assert pinned._size_align(llty)[0] == llty.get_abi_size(ctx.target_data)
    for st in _structs(llty):
        if isinstance(st, ir.LiteralStructType):
            assert pinned.element_offsets(st) == [st.get_element_offset(ctx.target_data, i) for i in range(len(st.elements))]


MIXED = (np.int8(-3), 2.5, np.array(7.25), False, np.arange(4, dtype=np.uint8), np.int32(-70000), (1.0, 2.0, 3.0),
         (True, np.arange(24, dtype=np.int64).reshape(2, 3, 4)), np.float32(0.5), np.int16(-300))
MIXED_TY = types.Tuple((types.int8, types.float64, types.Array(types.float64, 0, "C"), types.boolean,
                        types.Array(types.uint8, 1, "C"), types.int32, types.UniTuple(types.float64, 3),
                        types.Tuple((types.boolean, types.Array(types.int64, 3, "C"))), types.float32, types.int16))


@numba.njit
def _read_mixed(addr):
    P = pinned.params_at(addr, MIXED_TY)
    return (P[0], P[1], P[2][()], P[3], P[4].sum(), P[5], P[6][2], P[7][0], P[7][1][1, 2, 3], P[8], P[9])


def test_other_member_types_read_back_in_numba():
    held = pinned.pack(MIXED, MIXED_TY)
    assert _read_mixed(held.address) == (-3, 2.5, 7.25, False, 6, -70000, 3.0, True, 23, 0.5, -300)


Params = namedtuple("Params", "a flag n M v work")


def _params() -> Params:
    return _freeze(Params(2.5, True, -7, np.arange(6.0).reshape(2, 3), np.array([1.0, -2.0, 0.5]), np.zeros(2)))


PTY = argtypes.typeof(_params())


@numba.njit
def _read_back(addr):
    P = pinned.params_at(addr, PTY)
    P.work[0] = P.a * P.v.sum()  # written through the borrowed array: the caller's memory
    P.work[1] = P.M[1, 2] + P.M.shape[1]
    return P.flag, P.n, P.M.sum(), P.v[1], P.v.size


def test_pinned_parameters_read_back_in_numba_are_the_values_written():
    p = _params()
    held = pinned.pack(p, PTY)
    flag, n, msum, v1, size = _read_back(held.address)
    assert (flag, n, msum, v1, size) == (True, -7, 15.0, -2.0, 3)
    assert p.work.tolist() == [2.5 * -0.5, 5.0 + 3]  # the kernel wrote into the frozen array the run holds


def test_types_it_does_not_write_are_not_packable():
    assert pinned.packable(PTY)
    assert not pinned.packable(types.Tuple((types.float64, types.complex128)))
    assert not pinned.packable(types.Tuple((types.unicode_type,)))
    with pytest.raises(pinned.NotPackable, match="complex128"):
        pinned.pack((1.0, 1j), types.Tuple((types.float64, types.complex128)))


# -- a block whose parameters hold a complex number: passed by value, the same bits -----------
@jitable
def spin_output(t, x, P, y):
    y[0] = x[0] * P[0].real + P[1]
    return 0


@jitable
def spin_derivatives(t, x, P, dx):
    dx[0] = -P[0].imag * x[0]
    return 0


class Spin(Block):
    """x' = -Im(c) x, y = Re(c) x + b: a parameter type ``quadform.pinned`` does not write."""

    type_name = "test_spin"

    def setup(self, p: Any) -> None:
        self.add_output("y", (), "1", depends=())
        self.declare_state([1.0], ["x"])

    def output(self, t: float, x: np.ndarray, u: tuple, p: Any) -> tuple:
        y = np.empty(1)
        spin_output(t, x, (0.5 + 2.0j, 0.25), y)
        return (y[0],)

    def derivatives(self, t: float, x: np.ndarray, u: tuple, p: Any) -> np.ndarray:
        dx = np.empty(1)
        spin_derivatives(t, x, (0.5 + 2.0j, 0.25), dx)
        return dx

    def kernel(self) -> Kernel:
        return Kernel((0.5 + 2.0j, 0.25), output=spin_output, derivatives=spin_derivatives)


def test_parameters_it_does_not_write_are_passed_by_value_with_the_same_bits():
    d = Diagram("spin")
    d.add(Spin("s"))
    built = d.build()
    compiled = Simulator(built, SolverOptions(t_stop=0.5, dt=1e-3, engine="compiled")).run()
    python = Simulator(d.build(), SolverOptions(t_stop=0.5, dt=1e-3, engine="python")).run()
    assert compiled.meta["engine"] == "compiled"
    assert np.array_equal(compiled.data, python.data)
    x_end = compiled.data[-1, 0]
    assert x_end == pytest.approx(0.5 * np.exp(-2.0 * 0.5) + 0.25, rel=1e-12)  # RK4 at 1 ms: ~1e-14
    sim = Simulator(built, SolverOptions(t_stop=0.5, dt=1e-3, engine="compiled"))
    plan = Plan(sim)
    assert plan.by_value == {0} and not plan.pinned
    assert "kcall(A[0]" in generated_source(sim) and "PA[" not in generated_source(sim)


def test_the_memo_of_parameter_types_gives_numbas_types_in_a_new_process(tmp_path, monkeypatch):
    """``quadform.paramtypes`` saved and read back (as a new process reads it): the same names,
    sizes and recipes as numba's, and ``pack`` from them writes the same bytes."""
    from quadform import paramtypes

    monkeypatch.setenv("QUADFORM_CACHE", str(tmp_path))
    monkeypatch.setattr(paramtypes, "_memo", {})
    monkeypatch.setattr(paramtypes, "_state", {"read": True, "dirty": False})
    values = [_params(), _freeze(MIXED), _freeze(quadform.load_scenario("paper_iv_a").simulator([]).slots[0].block.kernel().params)]
    first = [paramtypes.of(v) for v in values]
    assert all(pt.numba_type is not None for pt in first)  # typed by numba: the memo was empty
    paramtypes.save()
    assert list(tmp_path.glob("paramtypes_*.pkl"))
    monkeypatch.setattr(paramtypes, "_memo", {})
    monkeypatch.setattr(paramtypes, "_state", {"read": False, "dirty": False})
    again = [paramtypes.of(v) for v in values]
    assert all(pt.numba_type is None for pt in again)  # from the memo
    for v, a, b in zip(values, first, again):
        assert (a.name, a.size, a.recipe) == (b.name, b.size, b.recipe) == (str(argtypes.typeof(v)), *pinned.recipe(argtypes.typeof(v)))
        if b.packable:
            assert bytes(paramtypes.pack(v, b).buffer) == bytes(pinned.pack(v, argtypes.typeof(v)).buffer)
    assert not paramtypes.known(MIXED)  # numpy scalars: a structure the memo does not key, numba types it
