"""Crash safety: SIGKILL leaves readable chunks; SIGINT and failures finish the file properly."""
from __future__ import annotations

import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from quadform.cli import main as cli_main
from quadform.errors import SimulationError
from quadform.mcaplog import McapSink, TruncatedLogError, load_mcap, load_truncated, read_mcap
from tests.support.mcap import ROOT, child, formation, run, wait_for_line

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")


def _reference(t_stop: float):
    built, meta = formation()
    return run(built, meta, [], t_stop=t_stop)


def _assert_prefix_of_fresh_run(res, ref) -> None:
    m = res.t.size
    assert 0 < m <= ref.t.size
    assert res.t.tobytes() == ref.t[:m].tobytes()
    assert res.data.tobytes() == ref.data[:m].tobytes()


def test_sigkill_half_way_leaves_complete_chunks_readable(tmp_path, capsys):
    path = str(tmp_path / "killed.mcap")
    # a long run (1000 s); it stops (sleeping in a sink) at t = 3.5 s and is killed there,
    # in the middle of a chunk
    proc = child(path, 1000.0, chunk_size=64 * 1024, flush_every=1.0, mark=(3.5, 300.0))
    try:
        wait_for_line(proc, "mark")
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL
    with pytest.raises(TruncatedLogError, match="truncated"):
        load_mcap(path)
    log = load_truncated(path)
    res = log.result
    assert log.truncated and "truncated" in log.note and f"{res.t.size} row(s)" in log.note
    assert log.chunks > 0 and sum(t.messages for t in log.topics.values()) > 0
    assert np.all(np.diff(res.t) > 0)  # monotone times
    assert 3.0 - 1e-9 <= res.t[-1] < 3.5  # flushed at t = 1, 2, 3 s of simulation time, and when full
    assert log.outcome is None and log.summary is None  # the writer never got to close
    assert log.meta["formation"][0]["name"] == "R1" and "quadform.versions" in log.metadata
    _assert_prefix_of_fresh_run(res, _reference(3.5))
    # the CLI reads it too, with a warning
    assert cli_main(["replay", path]) == 0
    out, err = capsys.readouterr()
    assert "TRUNCATED" in out and err.startswith("warning:") and "truncated" in err


def test_sigint_finishes_the_file_with_everything_so_far(tmp_path):
    path = str(tmp_path / "interrupted.mcap")
    proc = child(path, 1000.0, mark=(1.5, 300.0))
    try:
        line = wait_for_line(proc, "mark")
        t_mark = float(line.split()[1])
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 3, err  # the run raised SimulationError("interrupted (SIGINT)")
    assert "interrupted" in out
    log = read_mcap(path)  # finished: no truncation allowed here
    res = log.result
    assert not log.truncated
    assert log.outcome["status"] == "interrupted" and "SIGINT" in log.outcome["error"]
    assert res.t[-1] == t_mark and log.outcome["t_last"] == repr(t_mark)  # everything up to that moment
    assert log.summary is not None and log.summary["t_end"] == t_mark
    _assert_prefix_of_fresh_run(res, _reference(2.0))


def test_failure_inside_the_run_finishes_the_file_with_the_error(tmp_path):
    path = str(tmp_path / "failed.mcap")
    built, meta = formation(bomb_at=1.0)
    with pytest.raises(SimulationError, match="bomb") as exc:
        run(built, meta, [McapSink(path)], t_stop=3.0)
    partial = exc.value.result
    log = read_mcap(path)
    res = log.result
    assert not log.truncated
    assert log.outcome["status"] == "error" and "bomb went off" in log.outcome["error"] and "t=1" in log.outcome["error"]
    assert 1.0 - 2e-3 <= res.t[-1] < 1.0  # data up to the failure
    assert res.t.tobytes() == partial.t.tobytes() and res.data.tobytes() == partial.data.tobytes()
    assert log.summary == partial.summary


def test_replay_cli_on_finished_log(tmp_path, capsys):
    path = str(tmp_path / "ok.mcap")
    built, meta = formation()
    res = run(built, meta, [McapSink(path)], t_stop=0.5)
    assert cli_main(["replay", path]) == 0
    out = capsys.readouterr().out
    assert "finished" in out and "outcome: ok" in out and "plant1.p" in out and "/formation/R1" in out
    assert cli_main(["replay", path, "--summary"]) == 0
    import json

    assert json.loads(capsys.readouterr().out) == res.summary
    plots = tmp_path / "plots"
    layout = tmp_path / "layout.json"
    assert cli_main(["replay", path, "--plot", str(plots), "--layout", str(layout)]) == 0
    pngs = sorted(os.listdir(plots))
    assert "trajectories_3d.png" in pngs and "formation_distances.png" in pngs and "signals_plant1.png" in pngs
    assert all(open(plots / p, "rb").read(8) == b"\x89PNG\r\n\x1a\n" for p in pngs)
    lay = json.loads(layout.read_text())
    assert "3D!scene" in lay["configById"]


@pytest.mark.parametrize("argv, msg", [
    (["replay", "/nonexistent/x.mcap"], "cannot open"),
    (["replay", os.path.join(ROOT, "pyproject.toml")], "not an MCAP file"),
])
def test_replay_cli_bad_input_exits_2_with_one_line(argv, msg, capsys):
    assert cli_main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and msg in err and err.count("\n") == 1


def test_replay_cli_help_and_usage_errors():
    r = subprocess.run([sys.executable, "-m", "quadform.cli", "replay", "--help"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0 and "--plot DIR" in r.stdout and "--summary" in r.stdout
    r = subprocess.run([sys.executable, "-m", "quadform.cli", "replay"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2 and r.stderr.startswith("error: ") and r.stderr.count("\n") == 1


def test_replay_summary_missing_is_bad_input(tmp_path, capsys):
    path = str(tmp_path / "nosummary.mcap")
    built, meta = formation()
    from quadform import Simulator, SolverOptions

    Simulator(built, SolverOptions(t_stop=0.1, dt=1e-3), [McapSink(path)]).run(meta=meta)  # no summarize
    assert cli_main(["replay", path, "--summary"]) == 2
    assert "no summary" in capsys.readouterr().err
