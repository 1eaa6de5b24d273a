"""``quadform.cli.exit_now``: the command line's process ends without the interpreter's teardown,
but with everything of it that a user could see: threads finished, ``atexit`` handlers and
``weakref.finalize`` callbacks run, Python's and C's buffered output written, the exit code."""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap

from tests.support.paths import ROOT

SCRIPT = textwrap.dedent("""
    import atexit, ctypes, sys, threading, time, weakref
    from pathlib import Path
    from quadform.cli import exit_now

    out = Path(sys.argv[1])
    def late():
        time.sleep(0.3)
        (out / "thread").write_text("done")
    threading.Thread(target=late).start()  # not a daemon: waited for
    atexit.register(lambda: (out / "atexit").write_text("ran"))
    class Held: pass
    held = Held()
    weakref.finalize(held, lambda: (out / "finalize").write_text("ran"))
    sys.stdout.write("python, no newline")  # buffered: stdout is a pipe
    libc = ctypes.CDLL(None)
    libc.printf(b" | C stdio, no newline")  # in C's buffer, which os._exit alone would drop
    exit_now(3)
    raise SystemExit("not reached")
""")


def test_exit_now_keeps_what_the_teardown_would_have_done(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}  # buffered, as a user's shell has it
    proc = subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path)], capture_output=True, cwd=ROOT, timeout=60, env=env)
    assert proc.returncode == 3, proc.stderr
    assert (tmp_path / "thread").read_text() == "done"
    assert (tmp_path / "atexit").read_text() == "ran"
    assert (tmp_path / "finalize").read_text() == "ran"
    assert b"python, no newline" in proc.stdout and b"C stdio, no newline" in proc.stdout, proc.stdout


def test_the_command_line_exits_with_its_code_and_its_output(tmp_path):
    ok = subprocess.run([sys.executable, "-m", "quadform.cli", "blocks"], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert ok.returncode == 0 and "quadrotor" in ok.stdout and ok.stderr == ""
    bad = subprocess.run([sys.executable, "-m", "quadform.cli", "run", str(tmp_path / "none.yaml")], capture_output=True,
                         text=True, cwd=ROOT, timeout=120)
    assert bad.returncode == 2 and bad.stderr.strip().startswith("error:") and len(bad.stderr.strip().splitlines()) == 1
