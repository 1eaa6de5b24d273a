"""Bad input through the CLI (issue 13): bounded documents, values cut in messages, user modules
that fail at import, and the located one-line message of each wiring or option mistake.

Every case runs ``quadform`` in a fresh interpreter and asserts exit code 2 and the one
``error:`` line (file:line where the mistake was written); a hang fails through the timeout.
"""
from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from tests.support.cli import one_error_line, quadform

BASE = """\
name: x
time: {stop: 1, step: 0.01}
blocks:
  a: {type: constant, params: {value: 30, unit: N}}
  sat: {type: thrust_saturation}
connections:
  - a.y -> sat.F
"""


def write(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def bad(args: list, tmp_path: Path, **kw) -> str:
    proc = quadform(args, cwd=tmp_path, **kw)
    assert proc.returncode == 2, proc.stderr[-2000:]
    return one_error_line(proc)


def alias_bomb(levels: int = 9) -> str:
    """The 'billion laughs' document: 9 levels of 9 aliases expand to 9**9 (387 million) values."""
    lines = ["  l0: &l0 [1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    lines += [f"  l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * 9)}]" for i in range(1, levels)]
    return "\n".join(lines) + "\n"


# -- bounds ---------------------------------------------------------------------------------
@pytest.mark.parametrize("verb", ["validate", "run"])
def test_alias_bomb_in_a_scenario_is_refused_at_once(tmp_path: Path, verb: str) -> None:
    p = write(tmp_path, BASE + "description: >-\n  x\nx-bomb:\n")
    p.write_text(p.read_text() + alias_bomb())
    assert len(p.read_text()) < 1000
    line = bad([verb, p.name], tmp_path, timeout=60)
    assert "s.yaml:" in line and "aliases are expanded" in line and "100,000" in line


def test_alias_bomb_in_a_sweep_is_refused_at_once(tmp_path: Path) -> None:
    p = write(tmp_path, "scenario: paper_iv_a\nx:\n" + alias_bomb(), "sweep.yaml")
    line = bad(["sweep", p.name, "--out", str(tmp_path / "out")], tmp_path, timeout=60)
    assert "sweep.yaml:" in line and "aliases are expanded" in line
    assert not (tmp_path / "out").exists()


def test_an_oversize_document_is_refused_before_parsing(tmp_path: Path) -> None:
    p = write(tmp_path, BASE)
    p.write_text(p.read_text() + "# " + "x" * 1_100_000 + "\n")
    line = bad(["validate", p.name], tmp_path)
    assert "s.yaml: document too large" in line and "at most 1,000,000" in line


def test_a_huge_value_is_cut_in_the_message(tmp_path: Path) -> None:
    p = write(tmp_path, BASE.replace("value: 30", "value: " + "9" * 500_000 + "x"))
    line = bad(["validate", p.name], tmp_path)
    assert "s.yaml:4:" in line and "parameter 'value'" in line and "..." in line
    assert len(line) < 2500  # MAX_MESSAGE (2000) plus the location; the value alone is 500 kB


def test_a_huge_nested_value_is_cut_in_the_message(tmp_path: Path) -> None:
    rows = "[" + ", ".join(["[" + ", ".join(["1"] * 300) + "]"] * 300) + "]"
    p = write(tmp_path, BASE.replace("{type: thrust_saturation}", "{type: thrust_saturation, params: {F_max: " + rows + "}}"))
    line = bad(["validate", p.name], tmp_path)
    assert "F_max" in line and "..." in line and len(line) < 600


# -- user code --------------------------------------------------------------------------------
USER_MODULES = {
    "qf_user_syntax": ("def broken(:\n    pass\n", "SyntaxError: invalid syntax (qf_user_syntax.py, line 1)"),
    "qf_user_raises": ('raise RuntimeError("no licence server at localhost:27000")\n',
                       "RuntimeError: no licence server at localhost:27000 (qf_user_raises.py, line 1)"),
    "qf_user_exits": ("import sys\n\nsys.exit(3)\n", "SystemExit: 3 (qf_user_exits.py, line 3)"),
    "qf_user_deep": ("def helper():\n    return 1 / 0\n\n\nhelper()\n",
                     "ZeroDivisionError: division by zero (qf_user_deep.py, line 2)"),
}


@pytest.mark.parametrize("module", sorted(USER_MODULES))
def test_a_user_module_that_fails_at_import_gives_one_located_line(tmp_path: Path, module: str) -> None:
    source, summary = USER_MODULES[module]
    (tmp_path / f"{module}.py").write_text(source)
    p = write(tmp_path, BASE.replace("{type: thrust_saturation}", f'{{type: "{module}:MyBlock"}}'))
    line = bad(["run", p.name], tmp_path, env={"PYTHONPATH": str(tmp_path)})
    assert line == f"error: s.yaml:5: block 'sat': block type '{module}:MyBlock': importing module '{module}' failed: {summary}"


@pytest.mark.parametrize("ref", [":Ref", "mod:", ".relative:Block", "a..b:Block", "pkg:Cls:extra", "dir/mod:Block"])
def test_a_malformed_class_reference_is_named(tmp_path: Path, ref: str) -> None:
    p = write(tmp_path, BASE.replace("{type: thrust_saturation}", f'{{type: "{ref}"}}'))
    line = bad(["run", p.name], tmp_path)
    assert line.startswith(f"error: s.yaml:5: block 'sat': block type '{ref}': ")
    assert "package.module:Class" in line


# -- wrong messages, now right ----------------------------------------------------------------
@pytest.mark.parametrize("value,shown", [("5", "5"), ("[a, b]", "['a', 'b']"), ("null", "None")])
def test_a_type_that_is_not_a_name_says_so(tmp_path: Path, value: str, shown: str) -> None:
    p = write(tmp_path, BASE.replace("{type: thrust_saturation}", f"{{type: {value}}}"))
    line = bad(["validate", p.name], tmp_path)
    assert line.startswith("error: s.yaml:5: block 'sat': 'type' must be a block type name")
    assert line.endswith(f"got {shown}") and "missing" not in line


def test_the_same_connection_written_twice_is_named_as_such(tmp_path: Path) -> None:
    p = write(tmp_path, BASE + "  - a.y -> sat.F\n")
    line = bad(["validate", p.name], tmp_path)
    assert line == "error: s.yaml:8: input sat.F is connected to a.y twice (first at line 7)"


def test_two_drivers_of_one_input_are_both_located(tmp_path: Path) -> None:
    p = write(tmp_path, BASE.replace("  sat:", "  b: {type: constant, params: {value: 40, unit: N}}\n  sat:") + "  - b.y -> sat.F\n")
    line = bad(["validate", p.name], tmp_path)
    assert line == "error: s.yaml:9: input sat.F is driven twice: by a.y (first at line 8) and by b.y"


@pytest.mark.parametrize("override,expected", [
    ("ctrl.nosuch=1", "error: --set ctrl.nosuch=1: no block matches 'ctrl'; blocks are: leader, f1, f2"),
    ("f1.ctrl.nosuch=1", "error: --set f1.ctrl.nosuch=1: block 'f1.ctrl' (proposed): unknown parameter 'nosuch'; "),
    ("ctrl=1", "error: --set ctrl=1: expected block.param (e.g. f1.ctrl.k1_bar=5), section.key"),
])
def test_a_bad_override_names_the_override_not_a_line(tmp_path: Path, override: str, expected: str) -> None:
    line = bad(["validate", "paper_iv_a", "--set", override], tmp_path)
    assert line.startswith(expected)
    assert "<scenario>" not in line and ":0" not in line


@pytest.mark.parametrize("word", ["off", "on", "yes", "no"])
def test_yaml_11_booleans_stay_strings_for_a_choice(tmp_path: Path, word: str) -> None:
    """YAML 1.2 booleans (only true/false): ``guards=off`` is the string 'off', named as such."""
    line = bad(["validate", "paper_iv_a", "--set", f"f1.ctrl.guards={word}"], tmp_path)
    assert line.endswith(f"parameter 'guards' expects one of 'paper_safe', 'none', got '{word}'")
    p = write(tmp_path, "extends: paper_iv_a\nsubsystems:\n  follower:\n    blocks:\n      ctrl:\n"
                        f"        params: {{guards: {word}}}\n")
    assert f"got '{word}'" in bad(["validate", p.name], tmp_path)


def test_true_and_false_are_still_booleans(tmp_path: Path) -> None:
    line = bad(["validate", "paper_iv_a", "--set", "f1.ctrl.guards=false"], tmp_path)
    assert line.endswith("got False")


# -- FILE:LINE for build errors ---------------------------------------------------------------
def test_an_unconnected_input_is_located_at_its_block(tmp_path: Path) -> None:
    p = write(tmp_path, BASE.replace("  - a.y -> sat.F\n", "  []\n").replace("connections:\n  []", "connections: []"))
    assert bad(["validate", p.name], tmp_path) == "error: s.yaml:5: unconnected input: sat.F"


def test_an_algebraic_loop_is_located_at_a_connection_of_the_loop(tmp_path: Path) -> None:
    p = write(tmp_path, """\
        name: loop
        time: {stop: 1, step: 0.01}
        blocks:
          c: {type: constant, params: {value: 1}}
          s: {type: sum}
          g: {type: gain, params: {k: 0.5}}
        connections:
          - c.y -> s.u1
          - s.y -> g.u
          - g.y -> s.u2
        """)
    line = bad(["validate", p.name], tmp_path)
    assert line.startswith("error: s.yaml:") and "algebraic loop: s.y -> g.u, g.y -> s.u2" in line
    assert int(line.split(":")[2]) in (9, 10)


def test_a_sample_time_off_the_step_grid_is_located(tmp_path: Path) -> None:
    p = write(tmp_path, BASE.replace("{type: thrust_saturation}", "{type: thrust_saturation,\n        sample_time: 0.015}"))
    line = bad(["validate", p.name], tmp_path)
    assert line == "error: s.yaml:6: block 'sat': sample time 0.015 s is not a whole multiple of the step 0.01 s"


def test_validate_rejects_a_log_pattern_that_matches_nothing(tmp_path: Path) -> None:
    p = write(tmp_path, BASE + "log:\n  ports:\n    - a.*\n    - plant*.p\n")
    line = bad(["validate", p.name], tmp_path)
    assert line.startswith("error: s.yaml:11: log.ports: pattern 'plant*.p' matches no output port; ports are: a.y, sat.u")
    proc = quadform(["run", p.name, "--out", "x.mcap"], cwd=tmp_path)
    assert proc.returncode == 2 and not (tmp_path / "x.mcap").exists()


# -- sizes that would exhaust the machine -------------------------------------------------------
def test_a_mistyped_swarm_size_is_refused_before_allocating(tmp_path: Path) -> None:
    line = bad(["validate", "swarm_pd", "--set", "swarm.n=1000000000"], tmp_path, timeout=60)
    assert "parameter 'n' expects an integer >= 1 <= 100000, got 1000000000" in line


def test_a_run_whose_record_cannot_fit_in_memory_is_refused_before_it_starts(tmp_path: Path) -> None:
    """2.4 million outputs logged at every one of 10,001 steps: ~358 GiB, on any machine here."""
    line = bad(["run", "swarm_pd", "--set", "swarm.n=100000", "--set", "log.every=0.001", "--quiet"], tmp_path, timeout=120)
    assert "swarm_pd.yaml: the run would record 357.7 GiB in memory (2,400,012 output values x 10,001 logged steps)" in line
    assert "log less often" in line


@pytest.mark.parametrize("form", ["mapping", "list"])
def test_a_bad_fixed_override_of_a_sweep_is_located_at_its_own_line(tmp_path: Path, form: str) -> None:
    fixed = "set:\n  time.stop: 0.1\n  ctrl.nosuch: 1\n" if form == "mapping" else "set:\n  - time.stop=0.1\n  - ctrl.nosuch=1\n"
    p = write(tmp_path, "scenario: paper_iv_a\n" + fixed + "grid:\n  f1.ctrl.k2: [1, 2]\n", "sweep.yaml")
    line = bad(["sweep", p.name, "--out", "out"], tmp_path)
    assert line == "error: sweep.yaml:4: set: ctrl.nosuch=1: no block matches 'ctrl'; blocks are: leader, f1, f2"
