"""Integrators (quadform/integrators.py): the RK4 tableau, its one evaluation order for every user,
the enums and the whole-number-of-steps tolerance, the boundary hook, and the engine's layering.

The bit-level tests compare each user of the tableau (the Python stepper's in-place rows, the
sampled blocks' allocating form, the generated source) with RK4 written out by hand the way the
engine wrote it before the tableau existed: ``K1 += K2; K1 *= 2; K0 += K1; K0 += K3;
X += (h/6) K0`` and stage states ``(0.5 h) K_j + X``.
"""
from __future__ import annotations

import ast
import math
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

import quadform
from quadform import Diagram, ParamError, Simulator, SolverOptions
from quadform.compiled import generated_source, why_not
from quadform.integrators import ENGINES, IVP_METHODS, METHODS, RK4, WHOLE_TOL, FixedStep, SolveIvp, Tableau, integrator_for, whole_multiple
from quadform.stdblocks import Constant, StateSpace
from tests.support.paths import ROOT

HOVER = ROOT / "scenarios" / "hover_pd.yaml"

#: Kutta's 3/8 rule: a second fourth-order tableau, to show that the users follow the tableau
RK38 = Tableau(name="rk38", A=((0, 0, 0, 0), ("1/3", 0, 0, 0), ("-1/3", 1, 0, 0), (1, -1, 1, 0)),
               b=("1/8", "3/8", "3/8", "1/8"), c=(0, "1/3", "2/3", 1), combination="(k0 + 3*(k1 + k2)) + k3", order=4)
EULER = Tableau(name="euler", A=((0,),), b=(1,), c=(0,), combination="k0", order=1)
HEUN = Tableau(name="heun", A=((0, 0), (1, 0)), b=("1/2", "1/2"), c=(0, 1), combination="k0 + k1", order=2)


# -- the tableau ------------------------------------------------------------------------------
def test_rk4_is_the_classical_tableau():
    F = Fraction
    assert RK4.A == ((0, 0, 0, 0), (F(1, 2), 0, 0, 0), (0, F(1, 2), 0, 0), (0, 0, 1, 0))
    assert RK4.b == (F(1, 6), F(1, 3), F(1, 3), F(1, 6)) and RK4.c == (0, F(1, 2), F(1, 2), 1)
    assert RK4.denominator == 6 and RK4.stages == 4 and RK4.order == 4


def order_conditions(tab: Tableau) -> dict[str, tuple[Fraction, Fraction]]:
    """(value, required) of the order conditions up to order 4 (the eight of Hairer, Norsett and
    Wanner, *Solving Ordinary Differential Equations I*, ch. II), exactly."""
    A, b, c, s = tab.A, tab.b, tab.c, tab.stages
    Ac = [sum(A[i][j] * c[j] for j in range(s)) for i in range(s)]
    Ac2 = [sum(A[i][j] * c[j] ** 2 for j in range(s)) for i in range(s)]
    AAc = [sum(A[i][j] * Ac[j] for j in range(s)) for i in range(s)]
    dot = lambda u, v: sum(x * y for x, y in zip(u, v))  # noqa: E731
    F = Fraction
    conds = {"b.1": (sum(b), F(1)), "b.c": (dot(b, c), F(1, 2)), "b.c2": (dot(b, [x * x for x in c]), F(1, 3)),
             "b.Ac": (dot(b, Ac), F(1, 6)), "b.c3": (dot(b, [x ** 3 for x in c]), F(1, 4)),
             "b.cAc": (dot(b, [x * y for x, y in zip(c, Ac)]), F(1, 8)), "b.Ac2": (dot(b, Ac2), F(1, 12)),
             "b.AAc": (dot(b, AAc), F(1, 24))}
    order = {"b.1": 1, "b.c": 2, "b.c2": 3, "b.Ac": 3}
    return {k: v for k, v in conds.items() if order.get(k, 4) <= tab.order}


@pytest.mark.parametrize("tab", [RK4, RK38, EULER, HEUN], ids=lambda t: t.name)
def test_tableau_meets_the_order_conditions_of_its_order(tab):
    for name, (got, want) in order_conditions(tab).items():
        assert got == want, (tab.name, name)
    for i in range(tab.stages):  # c_i = sum_j a_ij
        assert tab.c[i] == sum(tab.A[i])


@pytest.mark.parametrize("tab", [RK4, RK38, HEUN], ids=lambda t: t.name)
def test_tableau_step_converges_at_its_order(tab):
    """x' = -x^2 + cos t, x(0) = 1 on [0, 1]: halving h divides the error by ~2^order."""
    f = lambda t, x: -x * x + np.cos(t)  # noqa: E731

    def solve(n):
        x, h = np.array([1.0]), 1.0 / n
        for k in range(n):
            x = tab.step(f, k * h, x, h)
        return x[0]

    ref = solve(4096)
    e1, e2 = abs(solve(32) - ref), abs(solve(64) - ref)
    assert 2 ** tab.order * 0.8 < e1 / e2 < 2 ** tab.order * 1.25, (e1, e2)


def test_the_combination_fixes_the_order_of_the_sum():
    """The same weights in another order are another tableau (rounding differs), not an error."""
    args = dict(name="rk4_left", A=RK4.A, b=RK4.b, c=RK4.c, order=4)
    left = Tableau(combination="k0 + 2*k1 + 2*k2 + k3", **args)
    assert left.combination_source(lambda j: f"k{j}") == "(((k0 + 2.0 * k1) + 2.0 * k2) + k3)"
    assert RK4.combination_source(lambda j: f"k{j}") == "((k0 + 2.0 * (k1 + k2)) + k3)"


@pytest.mark.parametrize("kw, what", [
    (dict(combination="k0 + k1 + k2 + k3"), "weights"),
    (dict(combination="(k0 + 2*(k1 + k1)) + k3"), "twice"),
    (dict(combination="(k0 + 2*(k1 - k2)) + k3"), "expected sums"),
    (dict(combination="(k0 + 2*(k1 + k2)) + k4"), "expected sums"),
    (dict(combination="(k0 + 2.0*(k1 + k2)) + k3"), "expected sums"),
    (dict(A=((0, 0, 0, 0), ("1/2", "1/2", 0, 0), (0, "1/2", 0, 0), (0, 0, 1, 0))), "strictly lower"),
    (dict(b=("1/6", "1/3", "1/3")), "length"),
])
def test_bad_tableau_is_refused(kw, what):
    args = dict(name="bad", A=RK4.A, b=RK4.b, c=RK4.c, combination=RK4.combination, order=4)
    args.update(kw)
    with pytest.raises(ValueError, match=what):
        Tableau(**args)


# -- one evaluation order for every user ----------------------------------------------------------
def hand_written_rk4_step(f, t, x, h, K):
    """RK4 as the engine wrote it before the tableau (Simulator._rk4_step, in place)."""
    X = x.copy()
    Xe = np.empty_like(X)
    K[0] = f(t, X)
    np.multiply(K[0], 0.5 * h, out=Xe); Xe += X  # noqa: E702
    K[1] = f(t + 0.5 * h, Xe)
    np.multiply(K[1], 0.5 * h, out=Xe); Xe += X  # noqa: E702
    K[2] = f(t + 0.5 * h, Xe)
    np.multiply(K[2], h, out=Xe); Xe += X  # noqa: E702
    K[3] = f(t + h, Xe)
    K[1] += K[2]
    K[1] *= 2.0
    K[0] += K[1]
    K[0] += K[3]
    X += (h / 6.0) * K[0]
    return X


def test_tableau_users_round_like_the_hand_written_rk4():
    """Over 200 random points of a 40-state system (another summation order of the same weights,
    ``k0 + 2*k1 + 2*k2 + k3``, differs from the hand-written step at about one point in five)."""
    rng = np.random.default_rng(1)
    n = 40
    M = rng.normal(size=(n, n))
    f = lambda t, x: np.sin(M @ x) * (1.0 + t) - x ** 3 / 7.0  # noqa: E731
    h = 0.0123
    left = Tableau(name="rk4_left", A=RK4.A, b=RK4.b, c=RK4.c, combination="k0 + 2*k1 + 2*k2 + k3", order=4)
    left_differs = 0
    for trial in range(200):
        x, t = rng.normal(size=n) * 3.0, float(rng.uniform(0, 10))
        want = hand_written_rk4_step(f, t, x, h, np.zeros((4, n)))
        left_differs += not np.array_equal(left.step(f, t, x, h), want)
        # the sampled blocks' form (new arrays)
        assert np.array_equal(RK4.step(f, t, x, h), want)
        # the generated source's combination, evaluated elementwise as the generated loop does
        ks = [f(t, x)]
        for s in range(1, 4):
            ks.append(f(RK4.stage_time(t, h, s), RK4.stage_state(ks, x, h, s)))
        src = RK4.combination_source(lambda j: f"K[{j}][i]")
        hw = h / float(RK4.denominator)
        gen = np.array([x[i] + hw * eval(src, {"K": ks, "i": i}) for i in range(n)])
        assert np.array_equal(gen, want), trial
    assert left_differs > 10  # the comparison sees rounding


def test_fixed_step_python_stepper_equals_the_hand_written_rk4():
    """FixedStep(RK4) on a 12-state linear system reproduces the hand-written loop bit for bit
    (where another summation order of RK4's weights changes about half of the logged values)."""
    rng = np.random.default_rng(3)
    n = 12
    A, B, x0 = rng.normal(size=(n, n)) - 3.0 * np.eye(n), rng.normal(size=(n, 1)), rng.normal(size=n)

    def run(tableau):
        d = Diagram("lti")
        d.add(StateSpace("sys", A=A.tolist(), B=B.tolist(), C=np.eye(n).tolist(), x0=x0.tolist()))
        d.add(Constant("u", value=[0.7]))
        d.connect("u.y", "sys.u")
        sim = Simulator(d.build(), SolverOptions(t_stop=1.0, dt=0.01))
        sim.integrator = FixedStep(tableau)
        return sim.run()["sys.y"]

    y = run(RK4)
    f = lambda t, x: A @ x + B[:, 0] * 0.7  # noqa: E731  (StateSpace: A x + B u, the same products)
    x, K = x0.copy(), np.zeros((4, n))
    for k in range(100):
        assert np.array_equal(y[k], x), k
        x = hand_written_rk4_step(f, k * 0.01, x, 0.01, K)
    assert np.array_equal(y[100], x)
    left = Tableau(name="rk4_left", A=RK4.A, b=RK4.b, c=RK4.c, combination="k0 + 2*k1 + 2*k2 + k3", order=4)
    assert (run(left) != y).sum() > y.size // 10


def test_generated_loop_emits_the_stages_of_the_runs_tableau():
    """Another tableau in the compiled path: the generated stages follow it, and the compiled
    run equals the Python stepper with the same tableau bit for bit (and differs from RK4)."""
    sc = quadform.load_scenario(HOVER, ["time.stop=0.5"])
    runs = {}
    for engine in ("compiled", "python"):
        sim = quadform.load_scenario(HOVER, ["time.stop=0.5", f"solver.engine={engine}"]).simulator()
        sim.integrator = FixedStep(RK38)
        if engine == "compiled":
            src = generated_source(sim)
            assert "for st in range(4):  # the stages of tableau rk38" in src
            assert "a2_0 = -0.3333333333333333 * h" in src and "Xe[i] = K[0, i] * a2_0 + K[1, i] * a2_1 + X[i]" in src
            assert "X[i] += hw * ((K[0, i] + 3.0 * (K[1, i] + K[2, i])) + K[3, i])" in src
            assert "if st != 2:" not in src  # no two stages at one time: sources are called in every stage
        runs[engine] = sim.run(sc.meta)
        assert runs[engine].meta["engine"] == engine
    assert np.array_equal(runs["compiled"].data, runs["python"].data)
    rk4 = quadform.run(HOVER, ["time.stop=0.5"])
    assert not np.array_equal(rk4.data, runs["python"].data)
    np.testing.assert_allclose(rk4.data, runs["python"].data, atol=1e-6)  # both fourth order


# -- enums and tolerance --------------------------------------------------------------------------
def test_enums_are_the_documented_ones():
    assert METHODS == ("rk4", "solve_ivp")
    assert ENGINES == ("auto", "compiled", "python")
    assert IVP_METHODS == ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")
    assert isinstance(integrator_for(SolverOptions(1.0, 0.1)), FixedStep)
    ivp = integrator_for(SolverOptions(1.0, 0.1, method="solve_ivp", ivp_method="DOP853", rtol=1e-8))
    assert isinstance(ivp, SolveIvp) and ivp.ivp_method == "DOP853" and ivp.rtol == 1e-8 and ivp.tableau is None


@pytest.mark.parametrize("span, step, k", [
    (1.0, 1e-3, 1000), (0.3, 0.1, 3), (20.0, 1e-3, 20000), (0.01, 1e-3, 10), (1.0 + 1e-12, 1e-3, 1000),
    (1.0005, 1e-3, None), (1.0 + 1e-6, 1e-3, None), (0.0, 0.1, None), (0.04, 0.1, None), (1.0, 0.0, None),
    (1.0, -0.1, None), (math.nan, 0.1, None), (1.0, math.inf, None),
])
def test_whole_multiple(span, step, k):
    assert whole_multiple(span, step) == k


def test_whole_multiple_tolerance_is_relative_to_the_number_of_steps():
    k = 10 ** 6
    assert whole_multiple(k * (1 + 0.5 * WHOLE_TOL) * 1e-3, 1e-3) == k
    assert whole_multiple(k * (1 + 2.0 * WHOLE_TOL) * 1e-3, 1e-3) is None


@pytest.mark.parametrize("kw, msg", [
    (dict(method="euler"), "method must be one of rk4, solve_ivp"),
    (dict(engine="fast"), "engine must be one of auto, compiled, python"),
    (dict(method="solve_ivp", ivp_method="RK4"), "ivp_method must be one of RK45"),
    (dict(t_stop=1.0005), "not a whole number of steps"),
    (dict(log_every=0), "log: every"),
])
def test_solver_options_are_checked_against_the_enums(kw, msg):
    opt = SolverOptions(**{"t_stop": 1.0, "dt": 1e-3, **kw})
    with pytest.raises(ParamError, match=msg):
        opt.validate()


# -- boundary hook (room for events) ---------------------------------------------------------------
def lti() -> Diagram:
    d = Diagram("lti")
    d.add(StateSpace("sys", A=[[-1.0]], B=[[0.0]], C=[[1.0]], x0=[1.0]))
    d.add(Constant("u", value=[0.0]))
    d.connect("u.y", "sys.u")
    return d


@pytest.mark.parametrize("method", METHODS)
def test_boundary_hook_sees_every_step_or_segment_boundary(method):
    sim = Simulator(lti().build(), SolverOptions(t_stop=0.05, dt=0.01, method=method))
    seen = []
    sim.integrator.on_boundary = lambda k, t, X: seen.append((k, t, X.copy()))
    res = sim.run()
    if method == "rk4":
        assert [k for k, _, _ in seen] == list(range(6))
        np.testing.assert_allclose([t for _, t, _ in seen], np.arange(6) * 0.01, rtol=0, atol=1e-15)
        assert np.array_equal([X[0] for _, _, X in seen], res["sys.y"][:, 0])  # the state at each boundary
    else:  # no held blocks: one segment over the whole run
        assert [k for k, _, _ in seen] == [0, 5] and seen[-1][1] == pytest.approx(0.05)
        assert seen[-1][2][0] == pytest.approx(math.exp(-0.05), rel=1e-5)


def test_a_boundary_hook_keeps_the_run_in_python():
    sim = quadform.load_scenario(HOVER, ["time.stop=0.01"]).simulator()
    assert why_not(sim) is None  # would compile
    sim.integrator.on_boundary = lambda k, t, X: None
    assert "boundary hook" in why_not(sim)
    assert sim.run().meta["engine"] == "python"


# -- layering: one-way imports, no private attributes across modules ------------------------------
def imports_of(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level:
            out.add((node.module or "").split(".")[0])
            out.update(a.name for a in node.names if not node.module)
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("quadform."):
            out.add(node.module.split(".")[1])
        elif isinstance(node, ast.Import):
            out.update(a.name.split(".")[1] for a in node.names if a.name.startswith("quadform."))
    return out


def test_engine_modules_import_one_way():
    """integrators <- compiled <- simulator: no cycle, not even a lazy import or a TYPE_CHECKING one."""
    q = ROOT / "quadform"
    assert {"simulator", "compiled"}.isdisjoint(imports_of(q / "integrators.py"))
    assert "simulator" not in imports_of(q / "compiled.py")
    assert {"simulator", "compiled"}.isdisjoint(imports_of(q / "sampled.py") | imports_of(q / "kernel.py"))
    assert {"compiled", "integrators"} <= imports_of(q / "simulator.py")


def test_compiled_path_uses_no_private_attribute_of_the_simulator():
    tree = ast.parse((ROOT / "quadform" / "compiled.py").read_text())
    private = sorted({n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name)
                      and n.value.id in ("sim", "integ", "system") and n.attr.startswith("_")})
    assert private == []
