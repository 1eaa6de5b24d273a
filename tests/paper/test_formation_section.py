"""The paper's scenario sections (quadform_blocks.section): ``formation:`` and ``summary:``
through the engine's hooks -- metadata, summary, the not-safe-when-its-own-block-failed rule,
the ``quadform run`` table and the schema fragments."""
from __future__ import annotations

import jsonschema
import numpy as np
import pytest
import yaml

import quadform
from quadform import plugins
from quadform.errors import ScenarioError, SimulationError
from quadform.scenario import load_scenario
from quadform_blocks.metrics import formation_summary
from quadform_blocks.section import FORMATION, SUMMARY, formation_of, t_ss_of
from tests.support.paths import DATA, SCENARIOS

TINY = DATA / "sweep" / "tiny_formation.yaml"


def test_the_sections_are_registered_by_entry_points():
    refs = plugins.names(plugins.SECTIONS)
    assert refs["formation"].target == "quadform_blocks.section:FORMATION"
    assert refs["summary"].target == "quadform_blocks.section:SUMMARY"
    assert isinstance(FORMATION, plugins.Section) and isinstance(SUMMARY, plugins.Section)


def test_loaded_values_fill_the_limits_from_the_sensor_and_reach_the_metadata():
    sc = load_scenario(TINY)
    links = formation_of(sc)
    assert [f["name"] for f in links] == ["R1", "R2"]
    assert (links[0]["r_a"], links[0]["r_c"]) == (2.0, 15.0)  # not in the file: the sensor's parameters
    assert t_ss_of(sc) == 0.5
    assert sc.meta["formation"] == links  # what the MCAP formation topics and the Foxglove scene read
    hover = load_scenario(SCENARIOS / "hover_pd.yaml")
    assert formation_of(hover) == [] and t_ss_of(hover) == 8.0


def test_summary_t_ss_is_a_located_number_and_can_be_set():
    assert t_ss_of(load_scenario(TINY, ["summary.t_ss=0.25"])) == 0.25
    with pytest.raises(ScenarioError) as e:
        load_scenario(TINY, ["summary.t_ss=soon"])
    assert "summary.t_ss: expected a number" in e.value.reason
    text = TINY.read_text()
    line = text.splitlines().index("summary: {t_ss: 0.5}") + 1
    with pytest.raises(ScenarioError) as e:
        load_scenario(text.replace("summary: {t_ss: 0.5}", "summary: {t_ss: 0.5, t_end: 1}"))
    assert "summary: unknown key 't_end'" in e.value.reason and e.value.line == line


def test_a_follower_stopped_by_its_own_block_is_not_safe():
    """f1's reference leads it out of its sensor's range: the sensor stops the run. Its logged
    samples all lie inside (r_a, r_c); the summary still marks R1 unsafe, and only R1."""
    with pytest.raises(SimulationError) as e:
        quadform.run(TINY, ["f1.ref.value=[40, 3, 5]", "time.stop=4"])
    assert e.value.block.startswith("f1.")
    partial = e.value.result
    followers = partial.summary["followers"]
    assert followers["R1"]["safe"] is False and followers["R1"]["failed"] == str(e.value)
    assert "failed" not in followers["R2"]
    sc = load_scenario(TINY)
    from_samples = formation_summary(partial, formation_of(sc), t_ss=0.5)["followers"]
    l = partial[f"{formation_of(sc)[0]['sensor']}.l"]
    assert ((l > 2.0) & (l < 15.0)).all()  # the logged samples alone would call R1 safe, but
    assert from_samples["R1"]["t_violation"] == e.value.t  # the crossing located between them does not
    assert from_samples["R1"]["safe"] is False and from_samples["R2"]["t_violation"] is None
    assert {k: v for k, v in followers["R1"].items() if k not in ("safe", "failed")} == \
        {k: v for k, v in from_samples["R1"].items() if k != "safe"}


def test_run_prints_one_row_per_follower(capsys):
    from quadform.cli import main

    assert main(["run", str(TINY), "--set", "time.stop=0.6"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("scenario tiny_formation: t_end = 0.6 s")
    assert lines[1].split()[:3] == ["follower", "rms_e1_ss", "rms_e1"]
    assert [line.split()[0] for line in lines[2:4]] == ["R1", "R2"]


def test_schema_fragments_accept_the_shipped_scenarios_and_reject_bad_entries():
    from quadform.layering import format_resolved, load_layers
    from quadform.scenario import load_scenario
    from quadform.shipped import find_scenario

    for path in sorted(SCENARIOS.glob("*.yaml")):
        merged = load_layers(path, find_scenario)
        if "scenario" in merged or "blocks" not in merged:
            continue  # a sweep, or the followers library
        doc = yaml.safe_load(format_resolved(load_scenario(path).doc, with_origins=False))  # layers merged
        for section in (FORMATION, SUMMARY):
            if section.key in doc:
                jsonschema.validate(doc[section.key], section.schema)
    jsonschema.Draft202012Validator.check_schema(FORMATION.schema)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate([{"name": "R1", "leader": "leader"}], FORMATION.schema)  # no plant
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({"t_s": 3}, SUMMARY.schema)


def test_the_summaries_median_is_numpys_to_the_bit_without_np_median(monkeypatch):
    """``metrics.median`` (the log step of the thrust-saturated time) gives np.median's bits:
    odd and even sizes, several scales, a NaN, an empty array; and the summary computes without
    calling np.median (whose first call imports numpy.ma, ~9 ms of a fresh process)."""
    from quadform_blocks.metrics import median

    rng = np.random.default_rng(7)
    for n in (1, 2, 3, 4, 5, 10, 11, 2000, 2001):
        for scale in (1e-9, 1.0, 1e7):
            x = rng.normal(size=n) * scale
            assert median(x).hex() == float(np.median(x)).hex(), (n, scale)
    t = np.round(np.arange(0.0, 20.0, 0.01), 10)
    assert median(np.diff(t)).hex() == float(np.median(np.diff(t))).hex()
    assert np.isnan(median(np.array([1.0, np.nan, 2.0]))) and np.isnan(median(np.array([])))

    result = quadform.run(TINY, ["time.stop=0.6"])
    links = formation_of(load_scenario(TINY))
    assert all("saturation" in f for f in links)  # the branch that reads the log step

    def refused(*a, **k):
        raise AssertionError("np.median called")
    monkeypatch.setattr(np, "median", refused)
    followers = formation_summary(result, links, t_ss=0.5)["followers"]
    assert set(followers) == {"R1", "R2"} and all("thrust_saturated_s" in m for m in followers.values())
