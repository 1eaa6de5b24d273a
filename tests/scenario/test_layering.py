"""Scenario layering (quadform.layering): extends/use, directives, merge keys, --set as a layer,
and the located errors of bad layering (exit 2, one line naming the layer at fault)."""
from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import quadform
from quadform.errors import ScenarioError
from quadform.layering import format_resolved
from quadform.scenario import load_scenario
from tests.support.paths import ROOT

# A small domain-free diagram: a constant drives an integrator-like state-space block.
BASE = """\
name: base
time: {stop: 0.1, step: 0.01}
blocks:
  src: {type: constant, params: {value: [1.0], unit: "1"}}
  k:   {type: gain, params: {k: 2.0, size: 1, unit_in: "1", unit_out: "1"}}
  k2:  {type: gain, params: {k: 3.0, size: 1, unit_in: "1", unit_out: "1"}}
connections:
  - src.y -> k.u, k2.u
"""


def write(tmp: Path, name: str, text: str) -> Path:
    p = tmp / name
    p.write_text(textwrap.dedent(text))
    return p


def cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "quadform.cli", *args], cwd=cwd, capture_output=True, text=True, timeout=300)


def one_error_line(proc: subprocess.CompletedProcess) -> str:
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert "Traceback" not in proc.stderr
    return lines[0]


@pytest.fixture
def base(tmp_path: Path) -> Path:
    return write(tmp_path, "base.yaml", BASE)


def test_a_layer_deep_merges_onto_its_base_and_keeps_the_rest(tmp_path, base):
    write(tmp_path, "mid.yaml", "extends: base.yaml\nname: mid\nblocks:\n  k: {params: {k: 5.0}}\n")
    top = write(tmp_path, "top.yaml", "extends: mid.yaml\ntime: {stop: 0.2}\n")
    sc = load_scenario(top)
    assert sc.name == "top"  # a name is not inherited: the top file's stem
    assert sc.options.t_stop == 0.2 and sc.options.dt == 0.01  # stop from top, step from base
    assert sc.built.block("k").p.k == 5.0 and sc.built.block("k").p.size == 1  # merged params
    res = quadform.run(sc)
    assert np.allclose(res["k.y"], 5.0) and np.allclose(res["k2.y"], 3.0)


def test_replace_delete_and_append(tmp_path, base):
    top = write(tmp_path, "top.yaml", """\
        extends: base.yaml
        blocks:
          k: {$replace: {type: gain, params: {k: -1.0, size: 1}}}   # unit_in/out back to defaults
          k2: {$delete: true}                                        # takes its wire along
          k3: {type: gain, params: {k: 7.0, size: 1, unit_in: "1", unit_out: "1"}}
        connections:
          $append: [src.y -> k3.u]
        """)
    sc = load_scenario(top)
    paths = [p for p, _ in sc.built.blocks]
    assert "k2" not in paths and "k3" in paths
    assert sc.built.block("k").p.k == -1.0 and sc.built.block("k").p.unit_in == "1"
    res = quadform.run(sc)
    assert np.allclose(res["k3.y"], 7.0) and np.allclose(res["k.y"], -1.0)


def test_a_deleted_block_stays_deleted_with_its_wires_under_another_layer(tmp_path, base):
    """A layer on a layer that deleted a block (hover_lqr.yaml on hover_pd.yaml, then a file on
    hover_lqr.yaml): the block's wires, still in the connections of the lowest file, go with it."""
    write(tmp_path, "mid.yaml", "extends: base.yaml\nblocks:\n  k2: {$delete: true}\n")
    top = write(tmp_path, "top.yaml", "extends: mid.yaml\nblocks:\n  k: {params: {k: 4.0}}\n")
    sc = load_scenario(top)
    assert [p for p, _ in sc.built.blocks] == ["src", "k"] and sc.built.block("k").p.k == 4.0
    again = write(tmp_path, "again.yaml", """\
        extends: mid.yaml
        blocks:
          k2: {type: gain, params: {k: 6.0, size: 1, unit_in: "1", unit_out: "1"}}
        """)
    res = quadform.run(load_scenario(again))  # re-added by a higher layer: its wires in the base are back
    assert np.allclose(res["k2.y"], 6.0)
    assert load_scenario("hover_lqr").name == "hover_lqr"
    lay = write(tmp_path, "on_lqr.yaml", "extends: hover_lqr.yaml\n")
    assert "ref" not in [p for p, _ in load_scenario(lay).built.blocks]


def test_deleting_one_wire_of_a_fan_out(tmp_path, base):
    top = write(tmp_path, "top.yaml", """\
        extends: base.yaml
        blocks:
          c2: {type: constant, params: {value: [4.0], unit: "1"}}
        connections:
          $delete: [src.y -> k2.u]
          $append: [c2.y -> k2.u]
        """)
    res = quadform.run(load_scenario(top))
    assert np.allclose(res["k2.y"], 12.0) and np.allclose(res["k.y"], 2.0)


def test_yaml_merge_keys(tmp_path):
    top = write(tmp_path, "m.yaml", BASE.replace(
        "  k2:  {type: gain, params: {k: 3.0, size: 1, unit_in: \"1\", unit_out: \"1\"}}",
        "  k2:  {type: gain, params: {<<: *g, k: 3.0}}").replace(
        "  k:   {type: gain, params: {k: 2.0, size: 1, unit_in: \"1\", unit_out: \"1\"}}",
        "  k:   {type: gain, params: &g {k: 2.0, size: 1, unit_in: \"1\", unit_out: \"1\"}}"))
    sc = load_scenario(top)
    assert sc.built.block("k2").p.k == 3.0 and sc.built.block("k2").p.size == 1


def test_set_is_the_last_layer_and_can_replace_a_block(tmp_path, base):
    sc = load_scenario(base, ["k.k=9", "k2={type: gain, params: {k: 0.5, size: 1}}", "time.stop=0.05"])
    assert sc.built.block("k").p.k == 9 and sc.built.block("k2").p.k == 0.5 and sc.options.t_stop == 0.05


def test_set_replaces_an_inner_block_of_one_subsystem_instance(tmp_path):
    top = write(tmp_path, "sub.yaml", """\
        time: {stop: 0.1, step: 0.01}
        subsystems:
          chain:
            inputs: {u: g.u}
            outputs: {y: g.y}
            blocks: {g: {type: gain, params: {k: 2.0, size: 1, unit_in: "1", unit_out: "1"}}}
        blocks:
          src: {type: constant, params: {value: [1.0], unit: "1"}}
          a: {type: chain}
          b: {type: chain}
        connections: ["src.y -> a.u, b.u"]
        """)
    sc = load_scenario(top, ["a.g={type: gain, params: {k: -3.0, size: 1, unit_in: '1', unit_out: '1'}}"])
    assert sc.built.block("a.g").p.k == -3.0 and sc.built.block("b.g").p.k == 2.0


def test_errors_name_the_layer_that_wrote_the_value(tmp_path, base):
    top = write(tmp_path, "top.yaml", "extends: base.yaml\nblocks:\n  k: {params: {nosuch: 1}}\n")
    with pytest.raises(ScenarioError) as e:
        load_scenario(top)
    assert e.value.file.endswith("top.yaml") and e.value.line == 3 and "nosuch" in str(e.value)
    write(tmp_path, "b2.yaml", BASE.replace("k: 3.0", "k: oops"))
    top2 = write(tmp_path, "t2.yaml", "extends: b2.yaml\nname: t2\n")
    with pytest.raises(ScenarioError) as e:
        load_scenario(top2)
    assert e.value.file.endswith("b2.yaml") and e.value.line == 6


def test_set_errors_name_the_set(base):
    with pytest.raises(ScenarioError) as e:
        load_scenario(base, ["k.nosuch=1"])
    assert str(e.value).startswith("--set k.nosuch=1") and "nosuch" in str(e.value)


def test_resolved_prints_every_value_with_its_origin(tmp_path, base):
    top = write(tmp_path, "top.yaml", "extends: base.yaml\nblocks:\n  k: {params: {k: 5.0}}\n")
    text = format_resolved(load_scenario(top).doc)
    line_k = next(ln for ln in text.splitlines() if ln.strip().startswith("k: 5.0"))
    assert line_k.endswith("# top.yaml:3")
    line_step = next(ln for ln in text.splitlines() if ln.strip().startswith("step:"))
    assert line_step.endswith("# base.yaml:2")


# -- bad layering: exit 2 and one located line --------------------------------------------------
@pytest.mark.parametrize("case", ["cycle", "missing_base", "remove_unknown", "type_conflict", "merge_non_mapping",
                                  "unknown_directive", "delete_unknown_wire"])
def test_bad_layering_is_one_located_line(tmp_path, base, case):
    if case == "cycle":
        write(tmp_path, "a.yaml", "extends: b.yaml\n")
        write(tmp_path, "b.yaml", "extends: a.yaml\n")
        top, expect = "a.yaml", "layering cycle: a.yaml -> b.yaml -> a.yaml"
    elif case == "missing_base":
        write(tmp_path, "top.yaml", "name: x\nextends: nothere.yaml\n")
        top, expect = "top.yaml", "top.yaml:2: extends: no such file 'nothere.yaml'"
    elif case == "remove_unknown":
        write(tmp_path, "top.yaml", "extends: base.yaml\nblocks:\n  k9: {$delete: true}\n")
        top, expect = "top.yaml", "top.yaml:3: cannot delete 'blocks.k9'"
    elif case == "type_conflict":
        write(tmp_path, "top.yaml", "extends: base.yaml\nblocks:\n  k: [1, 2]\n")
        top, expect = "top.yaml", "top.yaml:3: type conflict at 'blocks.k'"
    elif case == "merge_non_mapping":
        write(tmp_path, "top.yaml", "extends: base.yaml\nblocks:\n  k: {<<: 5}\n")
        top, expect = "top.yaml", "top.yaml:3: invalid YAML: expected a mapping or list of mappings for merging"
    elif case == "unknown_directive":
        write(tmp_path, "top.yaml", "extends: base.yaml\nblocks:\n  k: {$remove: true}\n")
        top, expect = "top.yaml", "top.yaml:3: blocks.k: unknown directive '$remove'"
    else:
        write(tmp_path, "top.yaml", "extends: base.yaml\nconnections:\n  $delete: [src.y -> k9.u]\n")
        top, expect = "top.yaml", "top.yaml:3: connections: cannot delete 'src.y -> k9.u'"
    line = one_error_line(cli("validate", top, cwd=tmp_path))
    assert expect in line, line


# -- the shipped variants are short layers, bit-identical to the copy-paste files they replace ----
@pytest.mark.parametrize("name", ["paper_iv_a_fmu", "paper_iv_a_rbsmc", "paper_iv_b"])
def test_shipped_variants_are_short_layers(name):
    text = (ROOT / "scenarios" / f"{name}.yaml").read_text()
    body = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    assert body[0].startswith("extends: paper_iv_a.yaml")
    # IV-B adds two followers (2 blocks, their 6 leader wires, 2 formation links); the FMU layer
    # carries the FMU's port map and parameters
    limit = {"paper_iv_b": 20, "paper_iv_a_fmu": 17}.get(name, 15)
    assert len(body) <= limit, f"{name}: {len(body)} lines beyond comments"


def test_layered_files_are_reloaded_when_any_of_them_changes(tmp_path, base):
    """The per-process cache of merged layers (``load_layers_cached``) serves a sweep's repeated
    loads; an edit to any file of the chain -- even one of the same size, at once -- is seen, and
    what one load's overrides and pruning do never leaks into the next."""
    mid = write(tmp_path, "mid.yaml", "extends: base.yaml\nblocks:\n  k: {params: {k: 5.0}}\n")
    top = write(tmp_path, "top.yaml", "extends: mid.yaml\nblocks:\n  k2: {$delete: true}\n")
    a = load_scenario(top, ["k.k=7.0"])
    b = load_scenario(top)
    assert a.built.block("k").p.k == 7.0 and b.built.block("k").p.k == 5.0  # the override did not stick
    assert [p for p, _ in b.built.blocks] == ["src", "k"] and a.text == b.text
    mid.write_text(mid.read_text().replace("5.0", "6.0"))  # same size, same instant
    assert load_scenario(top).built.block("k").p.k == 6.0
    (tmp_path / "base.yaml").write_text(BASE.replace("k: 3.0", "k: 4.0"))
    assert load_scenario(tmp_path / "base.yaml").built.block("k2").p.k == 4.0


def test_unchanged_layers_are_known_by_their_stat_unless_changed_just_before_the_read(tmp_path, base, monkeypatch):
    """A file changed more than ``RACY_NS`` before it was read is known unchanged by its stat
    signature, without reading it again; one changed just before (as every file here, written by
    the test) is compared by its bytes, since an edit within the same tick of the file system's
    clock keeps the signature (the test above: same size, same instant)."""
    from quadform import layering

    top = write(tmp_path, "top.yaml", "extends: base.yaml\nblocks:\n  k: {params: {k: 5.0}}\n")
    hashed = []
    real = layering._digest
    monkeypatch.setattr(layering, "_digest", lambda data: hashed.append(len(data)) or real(data))
    load_scenario(top)
    hashed.clear()
    assert load_scenario(top).built.block("k").p.k == 5.0
    assert len(hashed) == 2  # just written: both files of the chain compared by their bytes
    monkeypatch.setattr(layering, "RACY_NS", -10**19)  # as if both had been written long before
    monkeypatch.setattr(layering, "_CACHE", {})  # read afresh
    load_scenario(top, ["k.k=1.0"])
    hashed.clear()
    assert load_scenario(top).built.block("k").p.k == 5.0
    assert hashed == []  # known unchanged by their stat
    top.write_text(top.read_text().replace("5.0", "6.25"))  # another size: another signature at once
    assert load_scenario(top).built.block("k").p.k == 6.25


@pytest.mark.parametrize("value", [
    None, True, False, 0, -3, 10**20, 1.0, 0.5, 1e-05, 1e20, -2.5e-300, 0.1 + 0.2, float("inf"), float("nan"),
    "a", "type", "k_1", "_x", "yes", "No", "null", "on", "OFF", "Null", "y", "e1", "0x1", "a.b", "ñ", "",
    [1, 2.0, "a"], [None, True], ["yes", "no"], [], [[1]], {"a": 1},
    "sensor.l_d", "pi/2", "N*m", "plant.p -> sensor.p, ctrl.p", "a, b", "a  b", "a #b", "a: b", "a:b", "-x", "x-",
    "x ", " x", "*x", "x*", "&x", "a >b", ">a", "a,", "Yes please", "on off", "e1.5", "nan", "inf", "x" * 300,
    ["sensor.l_d", "ctrl.l_d"], [0, 0, "pi/2"], ["a, b"], ["x -> y"], ["a b"], ["-pi/3"],
])
def test_the_resolved_texts_fast_scalars_are_what_yaml_writes(value):
    """``layering._flow`` writes common scalars without the YAML emitter: byte for byte what
    ``yaml.safe_dump`` gives (the quoted YAML 1.1 words included), or it defers to it."""
    from quadform import layering

    fast = layering._flow_fast(value)
    assert fast is None or fast == layering._flow_yaml(value)
    if value in ("a", "k_1", 1e-05, 10**20, "sensor.l_d", "pi/2", "N*m", "plant.p -> sensor.p, ctrl.p",
                 ["sensor.l_d", "ctrl.l_d"], [0, 0, "pi/2"]) or value is None:
        assert fast is not None  # the shortcut does apply to these


def test_the_resolved_text_of_every_shipped_scenario_is_unchanged_by_the_shortcut(monkeypatch):
    from quadform import layering
    from quadform.shipped import find_scenario

    for path in sorted((ROOT / "scenarios").glob("*.yaml")):
        doc = layering.load_layers(path, find_scenario)
        fast = format_resolved(doc, with_origins=False)
        with monkeypatch.context() as m:
            m.setattr(layering, "_flow_fast", lambda v: None)
            assert format_resolved(doc, with_origins=False) == fast, path.name
