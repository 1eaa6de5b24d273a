"""Malformed scenarios: each gives exit code 2 and one located line ``error: FILE:LINE: ...``.

Every file in tests/data/bad starts with ``# expect: [LINE: ]FRAGMENT``. A property-based test
feeds the loader random and mutated documents: only clean errors, never another exception.
"""
from __future__ import annotations

import copy
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quadform.cli import main
from quadform.errors import QuadformError
from quadform.scenario import load_scenario
from tests.support.paths import DATA as DATA_DIR
from tests.support.paths import SCENARIOS as SCENARIOS_DIR

BAD = sorted((DATA_DIR / "bad").glob("*.yaml"))
GOOD = SCENARIOS_DIR / "hover_pd.yaml"


def expectation(path: Path) -> tuple[int | None, str]:
    first = path.read_text().splitlines()[0]
    m = re.fullmatch(r"# expect: (?:(\d+): )?(.*)", first)
    assert m, f"{path.name}: first line must be '# expect: [LINE: ]fragment'"
    return (int(m.group(1)) if m.group(1) else None), m.group(2)


def test_there_are_at_least_twenty_malformed_scenarios():
    assert len(BAD) >= 20


@pytest.mark.parametrize("path", BAD, ids=lambda p: p.stem)
def test_malformed_scenario_gives_one_located_line_and_exit_2(path, capsys):
    line, fragment = expectation(path)
    code = main(["validate", str(path)])
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"error: {path}"), lines[0]
    if line is not None:
        assert lines[0].startswith(f"error: {path}:{line}: "), lines[0]
    assert fragment in lines[0], lines[0]
    assert "Traceback" not in err


def test_cli_subprocess_reports_without_traceback():
    path = BAD[0]
    proc = subprocess.run([sys.executable, "-m", "quadform.cli", "run", str(path)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.startswith("error: ") and proc.stderr.count("\n") == 1
    assert "Traceback" not in proc.stderr


def test_set_override_errors_are_clean(capsys):
    assert main(["validate", str(GOOD), "--set", "nosuch.k=1"]) == 2
    assert "no block matches 'nosuch'" in capsys.readouterr().err
    assert main(["validate", str(GOOD), "--set", "justakey"]) == 2
    assert "expected KEY=VALUE" in capsys.readouterr().err
    assert main(["validate", str(GOOD), "--set", "plant.m=-3"]) == 2
    assert "parameter 'm' expects a number > 0, got -3" in capsys.readouterr().err


def test_set_override_changes_the_run():
    sc = load_scenario(GOOD, ["plant.m=5.0", "time.stop=2", "ctrl.kp=[1, 1, 1]"])
    assert sc.built.block("plant").p.m == 5.0
    assert sc.options.t_stop == 2.0
    assert list(sc.built.block("ctrl").p.kp) == [1.0, 1.0, 1.0]


def test_missing_file_and_directory(tmp_path, capsys):
    assert main(["validate", str(tmp_path / "none.yaml")]) == 2
    assert "no such scenario file" in capsys.readouterr().err
    assert main(["validate", str(tmp_path)]) == 2
    assert "not a file" in capsys.readouterr().err


# -- property-based: random and mutated documents -------------------------------------------
scalars = st.one_of(st.none(), st.booleans(), st.integers(-10, 10), st.floats(allow_nan=True, allow_infinity=True),
                    st.text(max_size=12), st.sampled_from(["pi/3", "1e400", "a.b", "x -> y", "quadrotor", "rk4", "*"]))
values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                        st.dictionaries(st.text(max_size=8), inner, max_size=4)), max_leaves=12)
BASE = yaml.safe_load(GOOD.read_text())


def _paths(doc, prefix=()):
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _paths(v, prefix + (i,))


ALL_PATHS = [p for p in _paths(BASE) if p]


def _clean(doc) -> None:
    try:
        load_scenario(doc)
    except QuadformError as e:
        assert str(e) and "\n" not in str(e).strip()


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(st.sampled_from(["name", "time", "blocks", "connections", "solver", "log", "subsystems", "formation", "x"]), values, max_size=6))
def test_random_documents_give_only_clean_errors(doc):
    _clean(doc)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(ALL_PATHS), st.one_of(values, st.just("__delete__"))), min_size=1, max_size=3))
def test_mutated_scenarios_give_only_clean_errors(mutations):
    doc = copy.deepcopy(BASE)
    for path, value in mutations:
        node = doc
        try:
            for key in path[:-1]:
                node = node[key]
            if value == "__delete__":
                del node[path[-1]]
            else:
                node[path[-1]] = value
        except (KeyError, IndexError, TypeError):
            continue
    _clean(doc)


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=200))
def test_random_text_gives_only_clean_errors(text):
    try:
        load_scenario(text + "\n")
    except QuadformError:
        pass


def test_a_key_with_a_newline_still_gives_a_one_line_error():
    """Found by the random documents above: a key holding a newline went into the message as is."""
    with pytest.raises(QuadformError) as e:
        load_scenario({"name": {"\n": {"$": None}}})
    assert "\n" not in str(e.value) and "unknown directive '$'" in str(e.value) and "name.\\n" in str(e.value)
