"""The scenario YAML reader: libyaml's parser gives what the Python parser gives."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from quadform import yamlio
from quadform.errors import ScenarioError

ROOT = Path(__file__).resolve().parents[2]
FILES = sorted([*ROOT.glob("scenarios/*.yaml"), *ROOT.glob("tests/data/**/*.yaml")])


def _shape(x: Any) -> Any:
    """Values with their types and the line origins the loader records (for error messages)."""
    if isinstance(x, dict):
        return ("map", getattr(x, "line", None), dict(getattr(x, "key_lines", {})),
                [(k, _shape(v)) for k, v in x.items()])
    if isinstance(x, list):
        return ("seq", getattr(x, "line", None), list(getattr(x, "item_lines", [])), [_shape(v) for v in x])
    return (type(x).__name__, x)


def _read(loader: type, path: Path) -> Any:
    try:
        return _shape(yamlio._parse(loader, path.read_text(), str(path)))
    except Exception:  # noqa: BLE001 - a rejected document: both parsers must reject it
        return ("rejected",)


@pytest.mark.skipif(yamlio._CLoader is None, reason="PyYAML without libyaml")
def test_libyaml_and_the_python_parser_agree_on_every_shipped_and_test_file():
    assert len(FILES) > 50
    for path in FILES:
        assert _read(yamlio._CLoader, path) == _read(yamlio._Loader, path), path


def test_a_syntax_error_names_the_file_and_line_whichever_parser_reads_first(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("blocks:\n  a: {type: x\n  b: 1\n")
    with pytest.raises(ScenarioError) as e:
        yamlio.load_yaml(bad.read_text(), str(bad))
    assert "bad.yaml" in str(e.value) and "invalid YAML" in str(e.value)
    assert e.value.line is not None


@pytest.mark.parametrize("text", ["0.5", "-1e-3", "1_000", "[1.0, 2.5e3, -0]", "flag", "on", "off", "yes", "True",
                                  "false", "null", "~", "{a: 1, b: [x, y]}", "'quoted: 1'", "0x1f", "0o17", ".inf",
                                  "-.nan", "2001-12-14", "a: b", "[1, [2, 3]]", "", "é"])
def test_a_command_line_value_reads_the_same_with_libyaml(text):
    import math

    import yaml

    ref = yaml.load(text, Loader=yamlio._ScalarLoader)  # noqa: S506 - a SafeLoader subclass
    got = yamlio.parse_value(text)
    assert type(got) is type(ref)
    assert got == ref or (isinstance(ref, float) and math.isnan(ref) and math.isnan(got))


def test_floats_as_repr_writes_them_read_the_same_without_the_parser():
    """parse_value's shortcut for a sweep's draws (a float or a flow list of floats, as repr and
    sweep.values.format_value write them) gives exactly what PyYAML gives; near misses (no dot,
    an unsigned exponent, other separators) still go through the parser."""
    import numpy as np
    import yaml

    from quadform.sweep.values import format_value

    rng = np.random.default_rng(7)
    xs = [*rng.normal(0, 1, 200), *rng.normal(0, 1e-8, 100), *rng.normal(0, 1e12, 100), 0.0, -0.0, 1e-300, 5e-324, 1e300]
    texts = [format_value(float(x)) for x in xs] + [format_value([float(x) for x in xs[i:i + 3]]) for i in range(0, 60, 3)]
    texts += ["1.0e5", "1.5e+10", "[0.1,0.2]", "[0.1, 2]", "01.5", "1.", "[1.0e5, 2.0]", "-0.0", "[ 0.5, 1.5 ]"]
    hits = 0
    for text in texts:
        ref = yaml.load(text, Loader=yamlio._ScalarLoader)  # noqa: S506 - a SafeLoader subclass
        got = yamlio.parse_value(text)
        assert type(got) is type(ref) and repr(got) == repr(ref), text
        hits += yamlio._REPR_FLOATS.fullmatch(text) is not None
    assert hits >= 420  # the shortcut is taken for what format_value writes
    assert yamlio._REPR_FLOATS.fullmatch("1.0e5") is None  # PyYAML: a string (YAML 1.1 wants e+5)
    assert yamlio.parse_value("1.0e5") == "1.0e5"


@pytest.mark.parametrize("text", ["[1, 2", "{a: 1", "a: b: c", "'open"])
def test_a_malformed_command_line_value_raises_the_python_parsers_error(text):
    import yaml

    with pytest.raises(yaml.YAMLError) as e:
        yamlio.parse_value(text)
    with pytest.raises(yaml.YAMLError) as ref:
        yaml.load(text, Loader=yamlio._ScalarLoader)  # noqa: S506 - a SafeLoader subclass
    assert str(e.value) == str(ref.value)
