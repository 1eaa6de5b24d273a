"""The command line's start-up without cycle collection (issue 14, fresh-process start;
``quadform.cli.before_start`` / ``started``).

The command line's process turns the cyclic collector off until its start-up is over, then
freezes what it loaded and turns the collector on again: ``quadform run`` loads its scenario with
the collector off and simulates with it on, past everything frozen; another verb runs with it on;
a program calling ``cli.main(argv)`` keeps its own collector as it was. No timing assertions
(``tools/bench_startup.py`` times the start-up)."""
from __future__ import annotations

import gc
import json
import os
import subprocess
import sys
import textwrap

from quadform import cli
from tests.support.paths import ROOT

CHILD = textwrap.dedent("""
    import atexit, gc, json, os, sys
    import quadform.scenario as S
    import quadform.cli.scenarios as V
    rec = {}
    load, run, verb = S.load_scenario, S.run, V.run
    def seen(name):
        rec[name] = {"enabled": gc.isenabled(), "frozen": gc.get_freeze_count()}
    def load_(*a, **k):
        seen("load"); return load(*a, **k)
    def run_(*a, **k):
        seen("run"); return run(*a, **k)
    def verb_(args):
        seen("verb"); return verb(args)
    S.load_scenario, S.run, V.run = load_, run_, verb_
    atexit.register(lambda: os.write(2, ("REC " + json.dumps(rec) + "\\n").encode()))
    sys.argv = ["quadform", *sys.argv[1:]]
    from quadform import cli
    cli.main()
    """)


def _child(*args: str) -> tuple[int, dict, str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", CHILD, *args], capture_output=True, text=True, cwd=ROOT, env=env,
                         timeout=300)
    rec = [ln for ln in out.stderr.splitlines() if ln.startswith("REC ")]
    assert rec, out.stderr[-3000:]
    return out.returncode, json.loads(rec[-1][4:]), out.stdout


def test_run_loads_without_the_collector_and_simulates_with_it_past_the_frozen_start_up():
    code, rec, stdout = _child("run", "paper_iv_a", "--set", "time.stop=0.2")
    assert code == 0, stdout
    assert rec["load"] == {"enabled": False, "frozen": 0}  # the scenario is loaded with the collector off
    assert rec["run"]["enabled"] is True  # and the run made with it on,
    assert rec["run"]["frozen"] > 20_000  # past what start-up made (numpy, quadform, the scenario)
    assert "engine: compiled" in stdout and "R1" in stdout


def test_another_verb_runs_with_the_collector_on():
    code, rec, stdout = _child("scenarios")
    assert code == 0 and "paper_iv_a" in stdout
    assert rec["verb"]["enabled"] is True and rec["verb"]["frozen"] > 0


def test_main_with_argv_leaves_the_programs_collector_alone(capsys):
    frozen, enabled = gc.get_freeze_count(), gc.isenabled()
    assert cli.main(["scenarios"]) == 0
    assert "paper_iv_a" in capsys.readouterr().out
    assert gc.isenabled() == enabled and gc.get_freeze_count() == frozen
