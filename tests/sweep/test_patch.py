"""A sweep's case patched from the worker's base load (quadform/sweep/patch.py): the same run
and the same log as the whole load, and a whole load wherever that is not shown."""
from __future__ import annotations

import pytest

from quadform.errors import ScenarioError
from quadform.scenario import load_scenario, run
from quadform.sweep import case_at, load_sweep
from quadform.sweep import patch as P
from quadform.sweep.worker import run_case
from tests.support.paths import ROOT

SCEN = ROOT / "scenarios"
SHORT = "time.stop=0.4"  # a section's key: the same in every case, so cases stay patches


@pytest.fixture
def fresh_bases():
    P._bases.__dict__.clear()
    yield
    P._bases.__dict__.clear()


def _spy(monkeypatch) -> list[bool]:
    """Whether each ``patched`` call gave a scenario (True) or sent the case to a whole load."""
    seen: list[bool] = []
    real = P.patched

    def spy(base, items):
        sc = real(base, items)
        seen.append(sc is not None)
        return sc
    monkeypatch.setattr(P, "patched", spy)
    return seen


@pytest.mark.parametrize("name", ["montecarlo_safety.yaml", "montecarlo_safety_literal.yaml", "montecarlo_safety_rbsmc.yaml",
                                  "montecarlo_fair.yaml", "montecarlo_fmu.yaml"])
def test_patched_cases_log_the_bytes_of_whole_loads(name, tmp_path, monkeypatch, fresh_bases):
    """Cases 0-3 of a shipped Monte Carlo file (short runs; montecarlo_fair is solo: three loads
    per case) through run_case: case 0 is loaded whole, the others are patches of it, and each
    writes the same MCAP bytes and the same result as when every load is whole."""
    sw = load_sweep(SCEN / name)
    cases = [case_at(sw, k) for k in range(4)]
    seen = _spy(monkeypatch)
    patched = [run_case(sw.scenario, [*c.overrides, SHORT], c.index, c.seed, str(tmp_path / f"p{c.index}.mcap"), sw.solo)
               for c in cases]
    assert seen and all(seen), seen  # every case after the first was a patch
    monkeypatch.setattr(P, "load_case", load_scenario)  # every load whole
    whole = [run_case(sw.scenario, [*c.overrides, SHORT], c.index, c.seed, str(tmp_path / f"w{c.index}.mcap"), sw.solo)
             for c in cases]
    files = sorted(p.name for p in tmp_path.glob("p*.mcap"))
    assert len(files) == (8 if sw.solo else 4)  # solo: one log per follower
    for f in files:
        assert (tmp_path / f).read_bytes() == (tmp_path / ("w" + f[1:])).read_bytes(), f
    strip = lambda r: {k: v for k, v in r.items() if k not in ("wall_s", "mcap")}  # noqa: E731
    assert [strip(r) for r in patched] == [strip(r) for r in whole]
    assert len({str(r["tables"]) for r in whole}) == 4  # the cases differ (the patch does not just repeat the base)


def _write(tmp_path, value="1.0") -> str:
    f = tmp_path / "s.yaml"
    f.write_text(f"""name: s
time: {{stop: 0.01, step: 0.001}}
blocks:
  c: {{type: constant, params: {{value: {value}}}}}
  g: {{type: gain, params: {{k: 2.0}}}}
  gh: {{type: gain, params: {{k: 3.0}}}}
connections:
  - c.y -> g.u
  - g.y -> gh.u
""")
    return str(f)


def _y(sc) -> float:
    return float(run(sc)["gh.y"][-1])


def test_a_patch_is_taken_only_for_parameter_values(tmp_path, monkeypatch, fresh_bases):
    src = _write(tmp_path)
    seen = _spy(monkeypatch)
    assert _y(P.load_case(src, ["c.value=1.0", "g.k=2.0"])) == 6.0  # the base
    assert _y(P.load_case(src, ["c.value=1.5", "g.k=4.0"])) == 18.0 and seen == [True]
    # another port shape: the whole load, and its error (gh.u is a scalar input)
    with pytest.raises(ScenarioError, match="shape"):
        P.load_case(src, ["c.value=[1.0, 2.0]", "g.k=2.0"])
    assert seen == [True, False]
    # a block replaced, by another value: whole
    P.load_case(src, ["c={type: constant, params: {value: 1.0}}", "g.k=2.0"])
    sc = P.load_case(src, ["c={type: constant, params: {value: 5.0}}", "g.k=2.0"])
    assert _y(sc) == 30.0 and seen == [True, False, False]
    # other keys: another base, no patch attempted
    assert _y(P.load_case(src, ["g.k=1.0"])) == 3.0 and len(seen) == 3


def test_a_later_override_of_the_same_parameter_sends_the_case_to_a_whole_load(tmp_path, monkeypatch, fresh_bases):
    src = _write(tmp_path)
    seen = _spy(monkeypatch)
    P.load_case(src, ["g.k=2.0", "g*.k=5.0"])
    sc = P.load_case(src, ["g.k=7.0", "g*.k=5.0"])  # 'g*.k' (later) still sets g.k: 1 * 5 * 5
    assert seen == [False] and _y(sc) == 25.0
    P.load_case(src, ["g*.k=5.0", "g.k=2.0"])
    sc = P.load_case(src, ["g*.k=5.0", "g.k=7.0"])  # g.k last: a patch
    assert seen == [False, True] and _y(sc) == 35.0


def test_an_edited_scenario_file_is_loaded_again(tmp_path, monkeypatch, fresh_bases):
    src = _write(tmp_path)
    seen = _spy(monkeypatch)
    P.load_case(src, ["g.k=2.0"])
    _write(tmp_path, value="10.0")
    sc = P.load_case(src, ["g.k=4.0"])
    assert seen == [False] and _y(sc) == 120.0


def test_an_fmu_block_the_case_leaves_is_the_base_block_its_library_loaded_once(monkeypatch, fresh_bases):
    """A case of an FMU diagram that changes a controller gain is a patch: the FMU plants are the
    base's own blocks, whose library is not loaded again (no new fmpy object) -- and the run is
    the whole load's, value for value."""
    from fmpy.fmi2 import FMU2Model

    seen = _spy(monkeypatch)
    short = "time.stop=0.05"
    a = P.load_case("paper_iv_a_fmu", ["f1.ctrl.k2=3.0", short])
    ra = run(a)
    made: list[str] = []
    real_init = FMU2Model.__init__

    def counting_init(self, **kw):
        made.append(kw.get("instanceName"))
        real_init(self, **kw)
    monkeypatch.setattr(FMU2Model, "__init__", counting_init)
    b = P.load_case("paper_iv_a_fmu", ["f1.ctrl.k2=4.0", short])
    rb = run(b)
    assert seen == [True]
    assert b.built.block("f1.plant") is a.built.block("f1.plant") and b.built.block("f1.ctrl") is not a.built.block("f1.ctrl")
    assert a.built.block("f1.ctrl").p.k2 == 3.0 and b.built.block("f1.ctrl").p.k2 == 4.0
    assert made == []  # both plants instantiated again on their loaded libraries
    monkeypatch.setattr(FMU2Model, "__init__", real_init)
    whole = run(load_scenario("paper_iv_a_fmu", ["f1.ctrl.k2=4.0", short]))
    for port in ("f1.plant.p", "f1.plant.q", "f2.plant.p", "f1.ctrl.F", "f1.ctrl.tau"):
        assert (rb[port] == whole[port]).all(), port
    assert not (ra["f1.ctrl.F"] == rb["f1.ctrl.F"]).all()  # the gain did change the run


def _same_block(a, b) -> None:
    import numpy as np

    assert type(a) is type(b) and a.name == b.name
    assert a.p._fields == b.p._fields
    for k in a.p._fields:
        x, y = getattr(a.p, k), getattr(b.p, k)
        assert type(x) is type(y), k
        assert (np.array_equal(x, y) and x.dtype == y.dtype and x.flags.writeable == y.flags.writeable) if isinstance(x, np.ndarray) else x == y, k
    assert P._shape(a) == P._shape(b) and np.array_equal(a.x0, b.x0)


@pytest.mark.parametrize("name", ["paper_iv_a.yaml", "paper_iv_b.yaml", "paper_iv_a_rbsmc.yaml"])
def test_a_rebuilt_block_is_the_block_its_keyword_arguments_build(name):
    """``Block.with_changed_params`` (the base block's resolved parameters, the changed ones
    coerced) against ``cls(name, **kwargs)``, for every numeric parameter of every leaf block of
    the scenario scaled by 1.25: the same parameters (values, types, read-only arrays), ports,
    state, events -- or, where the value is refused, the same error."""
    from quadform.errors import ParamError

    sc = load_scenario(SCEN / name)
    tried = refused = 0
    for path, r in sc.build.recipes.items():
        like = sc.built.block(path)
        if r.sample_time is not None:
            continue
        for spec in r.cls.params:
            v = getattr(like.p, spec.name)
            if spec.kind not in ("float", "vector", "matrix") or v is None:
                continue
            scaled = (v * 1.25).tolist() if hasattr(v, "tolist") else v * 1.25
            wrong = [*scaled, 1.0] if isinstance(scaled, list) else float("nan")  # one entry too many, a NaN
            for new in ({spec.name: scaled}, {spec.name: wrong}):
                leaf = path.rpartition(".")[2]
                try:
                    want = r.cls(leaf, **{**r.kwargs, **new})
                except ParamError as e:
                    with pytest.raises(ParamError) as got:
                        P._built_block(path, r, new, like)
                    assert str(got.value) == str(e)
                    refused += 1
                    continue
                _same_block(P._built_block(path, r, new, like)[0], want)
                tried += 1
    assert tried > 50 and refused > 50
