"""Scenario sections as hooks, with a tiny domain-free section registered in-process.

``probe: {block: integ, scale: 2}`` names a block whose output ``y`` the run summary reports
(its peak |y| times ``scale``); it must be located at file:line when wrong, reach the run's
metadata, the summary, ``quadform run``'s print-out and, through ``table``, a sweep's rows.
"""
from __future__ import annotations

import textwrap
from typing import Any

import numpy as np
import pytest

import quadform
from quadform import plugins
from quadform.cli import main
from quadform.errors import ScenarioError
from quadform.scenario import load_scenario
from quadform.sweep import read_table, run_sweep, sweep_report


class Probe:
    """The peak |y| of one block, times a scale."""

    key = "probe"
    schema = {"type": "object", "additionalProperties": False, "required": ["block"],
              "properties": {"block": {"type": "string"}, "scale": {"type": ["number", "string"]}}}
    column = "signal"
    metric_order = ("peak",)

    def __init__(self) -> None:
        self.loaded_with: list[Any] = []

    def load(self, value: Any, loc: Any, built: Any) -> dict | None:
        self.loaded_with.append(value)
        if value is None:
            return None
        if not isinstance(value, dict):
            raise loc.err("'probe' must be a mapping {block, scale}")
        block = value.get("block")
        if block not in {p for p, _ in built.blocks}:
            raise loc.err(f"probe.block: no block {block!r}", value, "block")
        return {"block": block, "scale": loc.number(value.get("scale", 1.0), value, "scale", "probe.scale", positive=True)}

    def meta(self, loaded: dict | None) -> dict:
        return {"probe": loaded}

    def summarize(self, loaded: dict | None, result: Any, scenario: Any) -> dict:
        if loaded is None:
            return {}
        y = np.asarray(result[f"{loaded['block']}.y"])
        return {"probe": {loaded["block"]: {"peak": float(np.max(np.abs(y))) * loaded["scale"], "label": "not a scalar".split()}}}

    def summary_lines(self, summary: dict) -> list[str]:
        return [f"  probe {name}: peak {m['peak']:.3f}" for name, m in (summary.get("probe") or {}).items()]

    def table(self, loaded: dict | None, summary: dict) -> dict:
        return summary.get("probe") or {}

    def sweep_counts(self, rows: list[dict]) -> list[str]:
        return [f"{sum(1 for r in rows if (r.get('peak') or 0) > 1)} loud"]


SCENARIO = """\
name: ramp
time: {stop: 0.5, step: 0.01}
blocks:
  src: {type: constant, params: {value: [2.0]}}
  integ: {type: state_space, params: {A: [[0]], B: [[1]], C: [[1]]}}
connections: ["src.y -> integ.u"]
"""


@pytest.fixture
def probe():
    section = Probe()
    plugins.register(plugins.SECTIONS, "probe", section)
    yield section
    plugins.unregister(plugins.SECTIONS, "probe")


def write(tmp_path, text: str, name: str = "ramp.yaml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_a_section_absent_from_the_scenario_loads_with_none(probe):
    sc = load_scenario(SCENARIO)
    assert probe.loaded_with == [None] and sc.sections["probe"] is None
    assert "probe" not in quadform.run(sc).summary


def test_load_errors_name_the_file_and_line(probe, tmp_path, capsys):
    bad_block = write(tmp_path, SCENARIO + "probe:\n  scale: 2\n  block: nosuch\n", "bad_block.yaml")
    with pytest.raises(ScenarioError) as e:
        load_scenario(bad_block)
    assert (e.value.file, e.value.line) == (str(bad_block), 9) and "probe.block: no block 'nosuch'" in e.value.reason
    assert main(["validate", str(bad_block)]) == 2
    assert capsys.readouterr().err == f"error: {bad_block}:9: probe.block: no block 'nosuch'\n"
    not_a_mapping = write(tmp_path, SCENARIO + "\nprobe: 3\n", "not_a_mapping.yaml")
    with pytest.raises(ScenarioError) as e:  # no node to point at: the line of the section's key
        load_scenario(not_a_mapping)
    assert e.value.line == 8 and "'probe' must be a mapping" in e.value.reason
    bad_number = write(tmp_path, SCENARIO + "probe: {block: integ,\n        scale: -1}\n", "bad_number.yaml")
    with pytest.raises(ScenarioError) as e:
        load_scenario(bad_number)
    assert e.value.line == 8 and "probe.scale: expected a number > 0, got -1" in e.value.reason


def test_unknown_top_level_keys_list_the_registered_sections(probe):
    with pytest.raises(ScenarioError) as e:
        load_scenario(SCENARIO + "prob: {block: integ}\n")
    assert e.value.line == 7 and e.value.reason.startswith("unknown top-level key 'prob'")
    known = e.value.reason.split("expected one of: ")[1].split(", ")
    assert known[:3] == ["name", "description", "time"] and "probe" in known


def test_meta_summary_and_the_printed_summary(probe, tmp_path, capsys):
    path = write(tmp_path, SCENARIO + "probe: {block: integ, scale: 2}\n")
    sc = load_scenario(path)
    assert sc.sections["probe"] == {"block": "integ", "scale": 2.0}
    res = quadform.run(sc)
    assert res.meta["probe"] == {"block": "integ", "scale": 2.0}
    assert res.summary["probe"]["integ"]["peak"] == pytest.approx(2.0 * 2.0 * 0.5)  # scale * value * t_stop
    assert main(["run", str(path), "--set", "probe.scale=3"]) == 0  # --set reaches a section's keys
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("scenario ramp: t_end = 0.5 s, 51 samples") and out[1] == "  probe integ: peak 3.000"


def test_table_rows_reach_a_sweep(probe, tmp_path):
    write(tmp_path, SCENARIO + "probe: {block: integ}\n")
    sweep = write(tmp_path, "scenario: ramp.yaml\ngrid:\n  src.value: [[0.5], [4.0]]\n", "sweep.yaml")
    res = run_sweep(sweep, tmp_path / "out", workers=1)  # the worker is a fork of this process: same registrations
    assert res.failed == 0
    rows = read_table(tmp_path / "out")
    assert [(r["case"], r["signal"], r["src.value"]) for r in rows] == [(0, "integ", [0.5]), (1, "integ", [4.0])]
    assert [r["peak"] for r in rows] == pytest.approx([0.25, 2.0])
    assert "label" not in rows[0]  # only scalar metrics make table cells
    cols = list(rows[0])
    assert cols.index("src.value") < cols.index("signal") < cols.index("peak") < cols.index("status")
    report = sweep_report(rows)
    assert report.splitlines()[0].startswith("sweep: 2 cases, 2 ok, 0 failed") and report.splitlines()[0].endswith(", 1 loud")
    assert "integ" in report


def test_a_section_may_not_take_an_engine_key_or_lack_load(tmp_path, capsys):
    clash = type("Clash", (), {"key": "time", "load": lambda self, v, loc, built: v})()
    plugins.register(plugins.SECTIONS, "clash", clash)
    try:
        with pytest.raises(plugins.PluginError, match="engine's top-level key 'time'"):
            load_scenario(SCENARIO)
        path = write(tmp_path, SCENARIO)
        assert main(["validate", str(path)]) == 2
        assert capsys.readouterr().err.count("\n") == 1
    finally:
        plugins.unregister(plugins.SECTIONS, "clash")
    plugins.register(plugins.SECTIONS, "nokey", object())
    try:
        with pytest.raises(plugins.PluginError, match="is not a Section"):
            load_scenario(SCENARIO)
    finally:
        plugins.unregister(plugins.SECTIONS, "nokey")
