"""The verb protocol of ``quadform <verb>``: the engine's verbs, verbs registered in-process or by
an entry point, broken registrations, exit codes and ``--help`` on every verb."""
from __future__ import annotations

import re
import subprocess
import sys
import types

import pytest

from quadform import plugins
from quadform.cli import ENGINE_VERBS, build_parser, main
from quadform.errors import QuadformError, SimulationError
from tests.support.paths import ROOT


def make_verb(name: str = "hello", outcome: str = "ok") -> types.ModuleType:
    """A verb module: ``hello [--times N] WHO`` prints a greeting, or fails as ``outcome`` says."""
    mod = types.ModuleType(f"verb_{name}")
    mod.NAME, mod.HELP, mod.DESCRIPTION = name, "greet someone", "Greet WHO, N times."

    def add_arguments(p):
        p.add_argument("who")
        p.add_argument("--times", type=int, default=1)

    def run(args):
        if outcome == "bad input":
            raise QuadformError(f"hello: nobody called\n{args.who}")
        if outcome == "run failed":
            raise SimulationError("the greeting diverged", t=0.5)
        print(" ".join([f"hello {args.who}"] * args.times))
        return 0

    mod.add_arguments, mod.run = add_arguments, run
    return mod


@pytest.fixture
def registered():
    names: list[str] = []

    def reg(name: str, obj) -> None:
        plugins.register(plugins.VERBS, name, obj)
        names.append(name)

    yield reg
    for name in names:
        plugins.unregister(plugins.VERBS, name)


def test_a_verb_registered_in_process_is_listed_and_runs(registered, capsys):
    registered("hello", make_verb())
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0
    listing = capsys.readouterr().out
    assert "hello" in listing and "greet someone" in listing
    with pytest.raises(SystemExit) as e:
        main(["hello", "--help"])
    assert e.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith("usage: quadform hello") and "Greet WHO, N times." in text and "--times" in text
    assert main(["hello", "world", "--times", "2"]) == 0
    assert capsys.readouterr().out == "hello world hello world\n"


@pytest.mark.parametrize("outcome, code, fragment", [
    ("bad input", 2, "error: hello: nobody called ada"),   # a QuadformError: one line, its exit code
    ("run failed", 1, "error: run failed: t=0.5 s: the greeting diverged"),
])
def test_a_verb_that_raises_gives_one_line_and_the_exit_code(registered, capsys, outcome, code, fragment):
    registered("hello", make_verb(outcome=outcome))
    assert main(["hello", "ada"]) == code
    err = capsys.readouterr().err
    assert err == fragment + "\n"


def test_usage_errors_are_one_line_and_exit_2(registered, capsys):
    registered("hello", make_verb())
    for argv in (["hello"], ["hello", "x", "--times", "many"], ["no-such-verb"], []):
        with pytest.raises(SystemExit) as e:
            main(argv)
        assert e.value.code == 2, argv
        err = capsys.readouterr().err
        assert err.startswith("error: quadform") and err.count("\n") == 1, (argv, err)


def test_a_verb_from_an_entry_point(tmp_path, monkeypatch, capsys):
    """A package installed with ``[project.entry-points."quadform.verbs"]`` (here a dist-info on sys.path)."""
    (tmp_path / "shout_verb.py").write_text(
        'NAME = "shout"\nHELP = "say it loud"\n'
        "def add_arguments(p):\n    p.add_argument('word')\n"
        "def run(args):\n    print(args.word.upper())\n    return 0\n")
    dist = tmp_path / "shout_pkg-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: shout-pkg\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[quadform.verbs]\nshout = shout_verb\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert "shout" in plugins.names(plugins.VERBS)
    try:
        assert main(["shout", "quiet"]) == 0
        assert capsys.readouterr().out == "QUIET\n"
        with pytest.raises(SystemExit) as e:
            main(["shout", "--help"])
        assert e.value.code == 0 and "say it loud" in capsys.readouterr().out
    finally:
        plugins.unregister(plugins.VERBS, "shout")  # forget the loaded module


def test_a_broken_registration_is_listed_and_fails_alone(registered, capsys):
    registered("ghost", "no_such_module_anywhere:verb")
    registered("half", types.SimpleNamespace(NAME="half", HELP="no run"))
    parser = build_parser()
    assert "unavailable" in parser.format_help()
    assert main(["ghost"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "no_such_module_anywhere" in err and err.count("\n") == 1
    assert main(["half"]) == 2
    assert "lacks add_arguments, run" in capsys.readouterr().err
    assert main(["validate", str(ROOT / "scenarios" / "hover_pd.yaml")]) == 0  # the others still work


def test_a_registered_verb_cannot_replace_an_engine_verb(registered, capsys):
    registered("my_run", make_verb(name="run"))
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    out = capsys.readouterr()
    assert "Run a scenario file" in out.out and "is ignored" in out.err


@pytest.mark.parametrize("verb", [*ENGINE_VERBS, "report"])
def test_every_verb_has_help(verb, capsys):
    with pytest.raises(SystemExit) as e:
        main([verb, "--help"])
    assert e.value.code == 0
    assert capsys.readouterr().out.startswith(f"usage: quadform {verb}")


def test_the_report_verb_comes_from_the_paper_package():
    assert plugins.names(plugins.VERBS)["report"].target == "quadform_blocks.cli_report"


def test_engine_verbs_are_modules_of_the_cli_package():
    for name in ENGINE_VERBS:
        assert (ROOT / "quadform" / "cli" / f"{name}.py").is_file(), name


def test_only_the_cli_package_imports_argparse():
    allowed: set[str] = set()
    offenders = [str(p.relative_to(ROOT)) for p in sorted((ROOT / "quadform").rglob("*.py"))
                 if "cli" not in p.relative_to(ROOT / "quadform").parts
                 and re.search(r"^\s*(import argparse|from argparse import)", p.read_text(), re.M)]
    assert [p for p in offenders if p not in allowed] == []


def test_python_dash_m_runs_the_cli():
    proc = subprocess.run([sys.executable, "-m", "quadform.cli", "--version"], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0 and proc.stdout.startswith("quadform ")
