"""``quadform sweep``: sweep files, cases and seeds, executors, the table, resume, report.

The sweeps run the small scenarios of tests/data/sweep/ (a hovering leader with two PD-driven
followers, runs of 0.1-0.4 s) so that the whole file takes seconds.
"""
from __future__ import annotations

import csv
import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest

import quadform
from quadform.cli import main
from quadform.scenario import load_scenario
from quadform.sweep import (
    SweepError,
    _strict,
    case_at,
    case_seed,
    draw_case,
    expand,
    format_value,
    load_sweep,
    read_table,
    run_case,
    run_sweep,
    sweep_report,
)
from tests.support.paths import DATA as DATA_DIR
from tests.support.paths import ROOT

DATA = DATA_DIR / "sweep"

BAD = sorted((DATA / "bad").glob("*.yaml"))


def without_wall(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


@pytest.fixture(scope="module")
def dask_cluster():
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None, host="127.0.0.1")
    yield cluster
    cluster.close()


# -- a grid sweep is the same as running its cases one by one ---------------------------
def test_grid_sweep_equals_the_cases_run_separately(tmp_path):
    sw = load_sweep(DATA / "grid.yaml")
    res = run_sweep(sw, tmp_path / "out", workers=2)
    assert (res.n_cases, res.ran, res.failed, res.skipped) == (4, 4, 0, 0)
    rows = read_table(tmp_path / "out")
    assert [r["case"] for r in rows] == [0, 0, 1, 1, 2, 2, 3, 3]
    for case in expand(sw):
        summary = quadform.run(sw.scenario, case.overrides).summary
        mine = [r for r in rows if r["case"] == case.index]
        assert [r["follower"] for r in mine] == list(summary["followers"])
        for r in mine:
            assert r["status"] == "ok" and r["error"] == ""
            assert r["overrides"] == case.overrides and r["seed"] == case.seed
            for key, value in case.varied.items():
                assert r[key] == value
            for metric, value in _strict(summary["followers"][r["follower"]]).items():
                assert r[metric] == value, (case.index, r["follower"], metric)
            assert (r["r_a"], r["r_c"]) == (2.0, 15.0)
    # grid crossed with zip: every (kp, f1 reference) pair once
    pairs = {(r["f*.ctrl.kp"], tuple(r["f1.ref.value"])) for r in rows}
    assert pairs == {(kp, ref) for kp in (1.5, 3.0) for ref in ((4, 3, 5), (4, 2, 5))}
    # the varied gains reached the runs
    r1 = {r["case"]: r["rms_tau"] for r in rows if r["follower"] == "R1"}
    assert r1[0] != r1[2]


def test_csv_table_has_the_documented_columns_and_the_same_numbers(tmp_path):
    run_sweep(DATA / "grid.yaml", tmp_path, workers=1)
    with (tmp_path / "results.csv").open() as f:
        reader = csv.DictReader(f)
        header = reader.fieldnames
        csv_rows = list(reader)
    assert header[:6] == ["case", "seed", "f*.ctrl.kp", "f1.ref.value", "f2.ref.value", "follower"]
    assert header[-4:] == ["status", "error", "wall_s", "overrides"]
    for metric in ("rms_e1_ss", "rms_e1", "l_min", "l_max", "safe", "rms_tau", "max_tilt_deg", "thrust_saturated_s"):
        assert metric in header
    jsonl = read_table(tmp_path)
    assert len(csv_rows) == len(jsonl) == 8
    for c, j in zip(csv_rows, jsonl):
        assert int(c["case"]) == j["case"] and float(c["rms_e1_ss"]) == j["rms_e1_ss"] and float(c["l_min"]) == j["l_min"]
        assert json.loads(c["overrides"]) == j["overrides"]


# -- executors ---------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["random.yaml", "failing.yaml"])
def test_local_processes_and_dask_give_identical_tables(tmp_path, dask_cluster, name):
    local = run_sweep(DATA / name, tmp_path / "local", workers=2)
    dask = run_sweep(DATA / name, tmp_path / "dask", dask=dask_cluster.scheduler_address)
    assert dask.executor.startswith("dask")
    a, b = read_table(tmp_path / "local"), read_table(tmp_path / "dask")
    assert len(a) >= 3
    assert without_wall(a) == without_wall(b)
    assert without_wall(local.table) == without_wall(dask.table)


def test_dask_local_cluster_from_the_command_line(tmp_path, capsys):
    pytest.importorskip("distributed")
    run_sweep(DATA / "grid.yaml", tmp_path / "ref", workers=2)
    code = main(["sweep", str(DATA / "grid.yaml"), "--dask", "local", "--workers", "2", "--out", str(tmp_path / "d")])
    assert code == 0, capsys.readouterr().err
    assert "on dask local" in capsys.readouterr().out
    assert without_wall(read_table(tmp_path / "d")) == without_wall(read_table(tmp_path / "ref"))


def test_worker_function_is_plain_and_returns_json(tmp_path):
    scenario = str(DATA / "tiny_formation.yaml")
    ok = run_case(scenario, ["time.stop=0.1"], 3, 42, None)
    assert ok["case"] == 3 and ok["seed"] == 42 and ok["status"] == "ok"
    assert set(ok["tables"]["follower"]) == {"R1", "R2"}
    json.dumps(ok, allow_nan=False)  # strict JSON: a non-finite metric is null
    assert ok["tables"]["follower"]["R1"]["rms_e1_ss"] is None  # 0.1 s < t_ss: no steady state
    bad = run_case(scenario, ["f1.plant.m=-1"], 4, 1, None)
    assert bad["status"] == "failed" and "ScenarioError" in bad["error"] and "'m'" in bad["error"]


# -- failures ----------------------------------------------------------------------------
def test_failing_cases_are_recorded_and_the_sweep_completes(tmp_path, capsys):
    code = main(["sweep", str(DATA / "failing.yaml"), "--out", str(tmp_path), "--workers", "2", "--report"])
    assert code == 0
    out = capsys.readouterr().out
    assert "1 ok, 2 failed" in out
    rows = read_table(tmp_path)
    status = {r["case"]: r["status"] for r in rows}
    assert status == {0: "ok", 1: "failed", 2: "failed"}
    at_start = [r for r in rows if r["case"] == 1]
    assert len(at_start) == 1 and at_start[0]["follower"] == ""
    assert at_start[0]["error"].startswith("SimulationError: t=0 s:") and "sensor" in at_start[0]["error"]
    during = {r["follower"]: r for r in rows if r["case"] == 2}
    t_fail = float(re.match(r"SimulationError: t=([0-9.e+-]+) s", during["R1"]["error"]).group(1))
    assert 0.5 < t_fail < 4.0
    assert during["R1"]["l_max"] > 12.0  # partial metrics up to the failure: R1 was leaving the range
    assert "failed case 1: SimulationError" in out


# -- resume ------------------------------------------------------------------------------
def test_resume_skips_the_cases_already_done(tmp_path):
    first = run_sweep(DATA / "grid.yaml", tmp_path, workers=2)
    journal = tmp_path / "cases.jsonl"
    lines = journal.read_text().splitlines()
    kept = [line for line in lines if json.loads(line)["case"] in (0, 1)]
    journal.write_text("\n".join(kept) + "\n" + '{"case": 2, "status": "o')  # interrupted mid-line
    second = run_sweep(DATA / "grid.yaml", tmp_path, workers=2, resume=True)
    assert (second.skipped, second.ran) == (2, 2)
    appended = [json.loads(line) for line in journal.read_text().splitlines()[len(kept):]]
    assert sorted(e["case"] for e in appended) == [2, 3]
    assert without_wall(read_table(tmp_path)) == without_wall(first.table)


def test_resume_reruns_failed_cases_and_refuses_other_sweeps(tmp_path):
    run_sweep(DATA / "failing.yaml", tmp_path, workers=2)
    again = run_sweep(DATA / "failing.yaml", tmp_path, workers=2, resume=True)
    assert (again.skipped, again.ran, again.failed) == (1, 2, 2)
    with pytest.raises(quadform.QuadformError, match="already holds a sweep"):
        run_sweep(DATA / "failing.yaml", tmp_path)
    with pytest.raises(quadform.QuadformError, match="different sweep"):
        run_sweep(DATA / "grid.yaml", tmp_path, resume=True)


# -- random draws ------------------------------------------------------------------------
def test_random_cases_are_reproducible_one_by_one():
    sw = load_sweep(DATA / "random.yaml")
    cases = expand(sw)
    assert len(cases) == 12 and len({c.seed for c in cases}) == 12
    for k in (0, 5, 11):
        alone = case_at(sw, k)
        assert alone == cases[k]
        assert alone.seed == case_seed(7, k)
        drawn = draw_case(sw, k, alone.seed)
        assert drawn == {key: alone.varied[key] for key in drawn}
    assert cases[0].varied["f1.plant.p0"] != cases[1].varied["f1.plant.p0"]
    other = dataclasses.replace(sw, seed=8)
    assert case_at(other, 0).varied["f1.plant.p0"] != cases[0].varied["f1.plant.p0"]


def test_random_draws_respect_the_constraints_and_the_distributions():
    sw = load_sweep(DATA / "random.yaml")
    unconstrained = dataclasses.replace(sw, constraints=[])
    violations = 0
    for k in range(sw.n_cases):
        case = case_at(sw, k)
        res = quadform.run(sw.scenario, [*case.overrides, "time.stop=0.002"])  # t = 0 from the engine itself
        leader = res["leader.p"][0]
        for f in ("f1", "f2"):
            p0 = res[f"{f}.plant.p"][0]
            assert 2.0 < np.linalg.norm(p0 - leader) < 15.0 and p0[2] >= 3.0
        assert 0.9 * 4.34 <= case.varied["f*.plant.m"] <= 1.1 * 4.34
        assert case.varied["f2.ctrl.kp"] in (1.5, 2.0, 3.0)
        assert len(case.varied["f1.d.amplitude"]) == 3 and all(0.5 <= a <= 1.5 for a in case.varied["f1.d.amplitude"])
        free = case_at(unconstrained, k).varied
        violations += any(p[2] < 3.0 or np.linalg.norm(np.array(p) - leader) <= 2.0 for p in (free["f1.plant.p0"], free["f2.plant.p0"]))
    assert violations > 0  # the constraints did reject draws


def test_drawn_values_reach_the_scenario_exactly():
    sw = load_sweep(DATA / "random.yaml")
    case = case_at(sw, 3)
    sc = load_scenario(sw.scenario, case.overrides)
    assert list(sc.built.block("f1.plant").p.p0) == case.varied["f1.plant.p0"]
    assert sc.built.block("f2.plant").p.m == case.varied["f*.plant.m"]
    for v in (1e-05, 1e20, -2.5e-300, 0.1 + 0.2, [1e-7, 3], "pi/3", "a, b", "", True, None):
        assert quadform.scenario.parse_override(f"k.x={format_value(v)}")[1] == v


# -- sweep file errors -------------------------------------------------------------------
def expectation(path: Path) -> tuple[int, str]:
    m = re.fullmatch(r"# expect: (\d+): (.*)", path.read_text().splitlines()[0])
    assert m, f"{path.name}: first line must be '# expect: LINE: fragment'"
    return int(m.group(1)), m.group(2)


def test_there_are_malformed_sweep_files():
    assert len(BAD) >= 15


@pytest.mark.parametrize("path", BAD, ids=lambda p: p.stem)
def test_malformed_sweep_file_gives_one_located_line_and_exit_2(path, tmp_path, capsys):
    line, fragment = expectation(path)
    code = main(["sweep", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"error: {path}:{line}: "), lines[0]
    assert fragment in lines[0], lines[0]
    assert not (tmp_path / "out" / "cases.jsonl").exists()


def test_load_sweep_raises_a_located_sweep_error():
    with pytest.raises(SweepError) as e:
        load_sweep(DATA / "bad" / "02_unknown_distribution.yaml")
    assert e.value.line == 6 and e.value.file.endswith("02_unknown_distribution.yaml")


def test_sweep_command_line_options(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main(["sweep", "--help"])
    assert e.value.code == 0
    help_text = capsys.readouterr().out
    for option in ("--workers", "--dask", "--out", "--mcap", "--report", "--resume"):
        assert option in help_text
    with pytest.raises(SystemExit) as e:  # argparse errors: one line, exit 2
        main(["sweep", str(DATA / "grid.yaml"), "--workers", "0"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and "--workers" in err


# -- report, plot, MCAP ------------------------------------------------------------------
def test_report_plot_and_mcap_logs(tmp_path, capsys):
    code = main(["sweep", str(DATA / "grid.yaml"), "--out", str(tmp_path), "--workers", "2", "--mcap", "--report"])
    assert code == 0
    out = capsys.readouterr().out
    assert "rms_e1_ss mean" in out and "min l-r_a" in out and "4 cases, 4 ok, 0 failed, 0 unsafe" in out
    png = tmp_path / "sweep_rms_e1_ss.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for k in range(4):
        assert (tmp_path / "cases" / f"case_{k:04d}.mcap").read_bytes()[:5] == b"\x89MCAP"
    assert {r["case"] for r in read_table(tmp_path)} == {0, 1, 2, 3}


def test_sweep_report_aggregates_per_parameter_value():
    base = {"status": "ok", "error": "", "r_a": 2.0, "r_c": 15.0, "safe": True}
    table = [
        {**base, "case": 0, "k.gain": 3, "follower": "R1", "rms_e1_ss": 0.04, "l_min": 3.0, "l_max": 10.0},
        {**base, "case": 1, "k.gain": 3, "follower": "R1", "rms_e1_ss": 0.02, "l_min": 2.5, "l_max": 14.0, "safe": False},
        {**base, "case": 2, "k.gain": 5, "follower": "R1", "rms_e1_ss": 0.01, "l_min": 4.0, "l_max": 9.0},
        {**base, "case": 3, "k.gain": 5, "follower": "", "status": "failed", "error": "SimulationError: boom"},
    ]
    text = sweep_report(table)
    lines = text.splitlines()
    assert lines[0].startswith("sweep: 4 cases, 3 ok, 1 failed, 1 unsafe")
    row3 = next(line for line in lines if "k.gain=3" in line)
    assert row3.split()[1:] == ["R1", "2", "0.03", "0.04", "0.5", "1", "1", "0"]
    row5 = next(line for line in lines if "k.gain=5" in line and "R1" in line)
    assert row5.split()[1:] == ["R1", "1", "0.01", "0.01", "2", "6", "0", "0"]
    assert "smallest safety margin: 0.5 m (case 1, follower R1)" in text
    assert "failed case 3: SimulationError: boom" in text


def test_sweep_over_a_scenario_without_formation(tmp_path):
    res = run_sweep(DATA / "hover.yaml", tmp_path, workers=2)
    rows = read_table(tmp_path)
    assert [(r["case"], r["follower"], r["ctrl.kp"], r["t_end"], r["samples"]) for r in rows] == [(0, "", 1.0, 0.2, 21), (1, "", 2.0, 0.2, 21)]
    assert res.failed == 0
    assert sweep_report(rows).startswith("sweep: 2 cases, 2 ok, 0 failed, 0 unsafe")


# -- the scenario files ------------------------------------------------------------------
def test_table1_sweep_zips_the_three_gain_sets():
    sw = load_sweep(ROOT / "scenarios" / "table1.yaml")
    assert [c.overrides for c in expand(sw)] == [
        [f"f*.ctrl.k1_bar={a}", f"f*.ctrl.k2={b}", f"f*.ctrl.k3={c}"] for a, b, c in ((3, 3, 2), (5, 5, 5), (7, 7, 7))]
    sc = load_scenario(sw.scenario, expand(sw)[2].overrides)
    assert [sc.built.block(f"{f}.ctrl").p.k3 for f in ("f1", "f2")] == [7.0, 7.0]


def test_montecarlo_cases_satisfy_assumption_2():
    sw = load_sweep(ROOT / "scenarios" / "montecarlo_safety.yaml")
    assert sw.n_cases == 1000
    leader0 = np.array([20.0, 0.0, 9.0])  # Section IV-A: p_0(0)
    for k in (0, 1, 999):
        v = case_at(sw, k).varied
        for f in ("f1", "f2"):
            p0 = np.array(v[f"{f}.plant.p0"])
            assert 2.0 < np.linalg.norm(p0 - leader0) < 15.0 and p0[2] >= 0.0
            roll, pitch, yaw = v[f"{f}.plant.q0"]
            assert abs(roll) <= 0.1 and abs(pitch) <= 0.1 and yaw == 0.0
            assert 0.9 * 4.34 <= v[f"{f}.plant.m"] <= 1.1 * 4.34
            assert all(0.9 * j <= x <= 1.1 * j for x, j in zip(v[f"{f}.plant.J"], (0.082, 0.0845, 0.1377)))


def test_sweep_files_match_the_json_schema():
    jsonschema = pytest.importorskip("jsonschema")
    import yaml

    from quadform.sweep.schema import sweep_schema
    from quadform.sweep.spec import CONSTRAINTS, DISTRIBUTIONS, RANDOM_KEYS, TOP_KEYS

    schema = sweep_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    assert set(schema["properties"]) == {*TOP_KEYS, "extends"}  # the parser's keys, and the layering
    assert tuple(schema["properties"]["random"]["properties"]) == RANDOM_KEYS
    assert {next(iter(a["required"])) for a in schema["$defs"]["distribution"]["oneOf"]} == set(DISTRIBUTIONS)
    assert set(schema["$defs"]["constraint"]["properties"]) == set(CONSTRAINTS)
    validator = jsonschema.Draft202012Validator(schema)
    for path in [ROOT / "scenarios" / "table1.yaml", ROOT / "scenarios" / "montecarlo_safety.yaml", *DATA.glob("*.yaml")]:
        doc = yaml.safe_load(path.read_text())
        if "blocks" in doc:  # a scenario, not a sweep
            continue
        errors = [e.message for e in validator.iter_errors(doc)]
        assert not errors, (path.name, errors)
    assert list(validator.iter_errors(yaml.safe_load((DATA / "bad" / "01_unknown_top_key.yaml").read_text())))


def test_a_grid_case_that_violates_a_constraint_is_a_located_error(tmp_path):
    path = tmp_path / "grid_constraint.yaml"
    path.write_text(f"scenario: {DATA / 'tiny_formation.yaml'}\n"
                    "grid:\n  f1.plant.p0: [[4, 3, 2], [1, 0, 5.5]]\n"
                    "constraints:\n  - distance: {between: [leader.p, f1.p], within: [2, 15]}\n")
    sw = load_sweep(path)
    assert case_at(sw, 0).varied["f1.plant.p0"] == [4, 3, 2]
    with pytest.raises(SweepError, match="case 1 violates the constraint distance") as e:
        expand(sw)
    assert e.value.line == 5
