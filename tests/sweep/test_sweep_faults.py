"""``quadform sweep`` under faults: absurd sizes, workers that die, a main process that is killed,
and cases streamed to the workers (issue 13). Every test runs the command line in a subprocess.

The faults come from ``tests/data/sweep_faults/``: ``crashing_blocks:Crasher`` (on PYTHONPATH)
kills its process in the way its ``mode`` parameter says (``os._exit``, SIGSEGV, a read of
address 0 in C code, a hang, a SIGINT to the sweep's main process).
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from quadform.errors import QuadformError
from quadform.sweep import case_at, load_sweep, local_results, read_table
from quadform.sweep.spec import MAX_CASES
from tests.support.paths import DATA, ROOT

FAULTS = DATA / "sweep_faults"
CRASH = FAULTS / "crash.yaml"
DISABLE_PDEATHSIG = ("import sys, quadform.lifeline as p; p._PR_SET_PDEATHSIG = 0  # the watchdog thread alone\n"
                     "from quadform.cli import main; sys.exit(main(sys.argv[1:]))")


def env(**extra: str) -> dict[str, str]:
    paths = [str(FAULTS), str(ROOT), os.environ.get("PYTHONPATH", "")]
    return {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in paths if p), **extra}


def sweep(*args: str, timeout: float = 300, **extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "quadform.cli", "sweep", *args], capture_output=True, text=True,
                          env=env(**extra), timeout=timeout, cwd=ROOT)


def errors(out: Path) -> dict[int, str]:
    """Case -> error ('' when ok) of a results table; one row per case here."""
    rows = read_table(out)
    assert len({r["case"] for r in rows}) == len(rows)
    return {r["case"]: r["error"] for r in rows}


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


# -- absurd sizes: refused at once, naming the key and the limit ------------------------
SIZES = {
    "float_notation": ("random:\n  n: 1e12\n  c.at: {uniform: [0, 1]}\n", 3, "random.n: 1000000000000 cases, more than the limit"),
    "integer": ("random:\n  n: 1000000000000\n  c.at: {uniform: [0, 1]}\n", 3, "random.n: 1000000000000 cases, more than the limit"),
    "grid_times_random": ("grid:\n  c.code: [1, 2, 3]\nrandom:\n  n: 40000\n  c.at: {uniform: [0, 1]}\n", 5,
                          "random.n: grid 3 x random.n 40000 = 120000 cases, more than the limit"),
    "grid": ("grid:\n" + "".join(f"  c.{k}: [{', '.join(str(i) for i in range(50))}]\n" for k in ("code", "at")) +
             "zip:\n  c.mode: [ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok, ok]\n",
             2, "grid: grid 2500 x zip 51 = 127500 cases, more than the limit"),
}


@pytest.mark.parametrize("name", SIZES)
def test_an_absurd_number_of_cases_is_one_error_line_before_anything_runs(name, tmp_path):
    body, line, fragment = SIZES[name]
    path = write(tmp_path / "big.yaml", f"scenario: {CRASH}\n{body}")
    proc = sweep(str(path), "--out", str(tmp_path / "out"), timeout=120)  # expanding 1e12 cases would never end
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(f"error: {path}:{line}: {fragment} of {MAX_CASES} cases per sweep"), lines[0]
    assert "split the study" in lines[0]
    assert not (tmp_path / "out").exists()


# -- a worker that dies fails only its own case ---------------------------------------------
DEATHS = {2: "worker died (exit code 3)", 4: "worker died (signal SIGSEGV)", 5: "worker died (signal SIGSEGV)"}


@pytest.mark.parametrize("workers", ["1", "2"])
def test_a_dying_worker_fails_only_its_case_and_resume_retries_only_that(tmp_path, workers):
    out = tmp_path / "out"
    proc = sweep(str(FAULTS / "deaths.yaml"), "--out", str(out), "--workers", workers)
    assert proc.returncode == 0, proc.stderr
    assert "7 cases: ran 7 (4 ok, 3 failed)" in proc.stdout
    assert errors(out) == {k: DEATHS.get(k, "") for k in range(7)}
    rows = {r["case"]: r for r in read_table(out)}
    for k in (0, 1, 3, 6):  # the others complete: the whole run, 0.05 s in steps of 0.01 s
        assert (rows[k]["status"], rows[k]["t_end"], rows[k]["samples"]) == ("ok", 0.05, 6)
    for k in DEATHS:
        assert rows[k]["status"] == "failed" and rows[k]["t_end"] is None
    journal = out / "cases.jsonl"
    before = len(journal.read_text().splitlines())
    again = sweep(str(FAULTS / "deaths.yaml"), "--out", str(out), "--workers", workers, "--resume")
    assert again.returncode == 0, again.stderr
    assert "7 cases: ran 3 (0 ok, 3 failed), skipped 4 already done" in again.stdout
    retried = [json.loads(line)["case"] for line in journal.read_text().splitlines()[before:]]
    assert sorted(retried) == sorted(DEATHS)
    assert errors(out) == {k: DEATHS.get(k, "") for k in range(7)}


def test_resume_gets_past_a_case_that_killed_its_worker(tmp_path):
    path = write(tmp_path / "once.yaml", f"scenario: {CRASH}\nset: {{c.only_if_env: QF_TEST_CRASH}}\n"
                                        "grid:\n  c.mode: [ok, exit, ok, ok]\n")
    out = tmp_path / "out"
    first = sweep(str(path), "--out", str(out), "--workers", "1", QF_TEST_CRASH="1")
    assert first.returncode == 0, first.stderr
    assert errors(out) == {0: "", 1: "worker died (exit code 3)", 2: "", 3: ""}
    second = sweep(str(path), "--out", str(out), "--workers", "1", "--resume")  # the crash is gone
    assert second.returncode == 0, second.stderr
    assert "4 cases: ran 1 (1 ok, 0 failed), skipped 3 already done" in second.stdout
    assert errors(out) == {0: "", 1: "", 2: "", 3: ""}


def test_dask_local_fails_only_the_dying_workers_case(tmp_path):
    pytest.importorskip("distributed")
    path = write(tmp_path / "segv.yaml", f"scenario: {CRASH}\ngrid:\n  c.mode: [ok, segv, ok]\n")
    out = tmp_path / "out"
    # one worker: one case in flight (Dask retries a case on other workers; with several, a case
    # that shares a worker with a crashing one can be counted as suspicious too)
    proc = sweep(str(path), "--out", str(out), "--dask", "local", "--workers", "1")
    assert proc.returncode == 0, proc.stderr
    assert "3 cases: ran 3 (2 ok, 1 failed)" in proc.stdout
    got = errors(out)
    assert (got[0], got[2]) == ("", "")
    assert got[1].startswith("worker died (KilledWorker: ") and got[1].endswith(" died while running this case)"), got[1]


# -- a case that cannot be drawn ----------------------------------------------------------
def test_a_later_case_that_cannot_be_drawn_is_a_failed_case(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(FAULTS))  # to draw the cases here too
    path = write(tmp_path / "draws.yaml", f"scenario: {CRASH}\nseed: 0\nrandom:\n  n: 12\n  max_tries: 1\n"
                                         "  c.at: {uniform: [0, 1]}\nconstraints:\n  - value: {of: c.at, min: 0.5}\n")
    sw = load_sweep(path)
    undrawable = set()
    for k in range(sw.n_cases):
        try:
            case_at(sw, k)
        except QuadformError as e:
            assert "no draw in 1 tries satisfied the constraint value" in str(e)
            undrawable.add(k)
    assert 0 not in undrawable and 0 < len(undrawable) < sw.n_cases  # case 0 is drawn before anything runs
    out = tmp_path / "out"
    proc = sweep(str(path), "--out", str(out), "--workers", "2")
    assert proc.returncode == 0, proc.stderr
    assert f"ran 12 ({12 - len(undrawable)} ok, {len(undrawable)} failed)" in proc.stdout
    constraint = 'value {"of": "c.at", "min": 0.5}'
    assert errors(out) == {k: f"SweepError: case {k}: no draw in 1 tries satisfied the constraint {constraint}" if k in undrawable else ""
                           for k in range(12)}


# -- no worker outlives the sweep --------------------------------------------------------
def _gone(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] in ("Z", "X")  # a zombie is dead
    except FileNotFoundError:
        return True


def _wait_for(predicate, what: str, limit: float = 120.0) -> None:
    """Poll until ``predicate()`` (a hang guard, not a timing check)."""
    end = time.monotonic() + limit
    while not predicate():
        assert time.monotonic() < end, f"gave up waiting for {what}"
        time.sleep(0.05)


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc to watch the worker processes")
@pytest.mark.parametrize("how", ["SIGKILL", "SIGKILL-watchdog", "SIGTERM", "SIGINT"])
def test_no_worker_outlives_the_sweep(tmp_path, how):
    pids = tmp_path / "pids"
    pids.mkdir()
    path = write(tmp_path / "hang.yaml", f"scenario: {CRASH}\nset: {{c.pid_dir: '{pids}'}}\ngrid:\n  c.mode: [hang, hang, ok]\n")
    head = [sys.executable, "-c", DISABLE_PDEATHSIG] if how.endswith("watchdog") else [sys.executable, "-m", "quadform.cli"]
    main = subprocess.Popen([*head, "sweep", str(path), "--out", str(tmp_path / "out"), "--workers", "2"], env=env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        _wait_for(lambda: len(list(pids.glob("*.pid"))) == 2 or main.poll() is not None, "two hanging workers")
        workers = [int(p.stem) for p in pids.glob("*.pid")]
        assert len(workers) == 2, main.communicate()
        assert all(not _gone(w) for w in workers)
        main.send_signal(getattr(signal, how.split("-")[0]))
        _, err = main.communicate(timeout=120)
        _wait_for(lambda: all(_gone(w) for w in workers), "the workers to end after their sweep")
    finally:
        if main.poll() is None:
            main.kill()
            main.wait()
        for p in pids.glob("*.pid"):
            if not _gone(int(p.stem)):
                os.kill(int(p.stem), signal.SIGKILL)
    if how == "SIGINT":  # Ctrl-C: one line, exit 1, the (empty) table written
        assert main.returncode == 1 and err.strip().splitlines() == ["error: interrupted"], err
        assert read_table(tmp_path / "out") == []
    else:
        assert main.returncode == -getattr(signal, how.split("-")[0])


# -- cases stream to the workers ---------------------------------------------------------
def test_the_first_case_runs_before_the_later_ones_are_drawn(tmp_path):
    """100000 constrained cases (a scenario load per draw: half an hour to draw them all up front),
    each of which interrupts the sweep: it ends as soon as the first case runs, with the progress bar
    shown from the start (stderr on a terminal)."""
    import fcntl
    import struct
    import termios

    master, slave = os.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "quadform.cli", "sweep", str(FAULTS / "stream.yaml"), "--out", str(out),
                             "--workers", "2"], stderr=slave, stdout=subprocess.PIPE, env=env(), cwd=ROOT)
    os.close(slave)
    seen = b""
    try:
        while True:
            try:
                chunk = os.read(master, 4096)
            except OSError:  # the terminal's other side closed
                break
            if not chunk:
                break
            seen += chunk
        proc.wait(timeout=300)
    finally:
        os.close(master)
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    text = seen.decode(errors="replace")
    assert proc.returncode == 1, text
    assert "0/100000" in text  # the bar, before any case finished
    assert text.strip().splitlines()[-1].split("\r")[-1] == "error: interrupted", text
    assert len(read_table(out)) <= 2  # at most the cases the two workers held


def test_the_local_executor_pulls_its_tasks_lazily(monkeypatch):
    monkeypatch.syspath_prepend(str(FAULTS))  # the workers (forked) import crashing_blocks
    pulled = []

    def tasks():
        k = 0
        while True:  # an unbounded stream
            pulled.append(k)
            yield (str(CRASH), ["time.stop=0.01"], k, k, None)
            k += 1

    results = local_results(tasks(), workers=2)
    got = [next(results)["status"] for _ in range(3)]
    results.close()
    assert got == ["ok"] * 3
    assert len(pulled) <= 3 + 2 + 2  # those done, those running, one generated ahead per worker
