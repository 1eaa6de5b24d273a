"""A user block that kills the process running it, for the sweep's fault tests.

Referenced as ``type: crashing_blocks:Crasher`` with this folder on PYTHONPATH. Its output is
t; at its first output with t >= ``at`` it does what ``mode`` says:

* ``ok`` -- nothing; ``exit`` -- ``os._exit(code)``; ``segv`` -- ``os.kill(getpid, SIGSEGV)``;
* ``deref`` -- reads address 0 through ctypes: a real segmentation fault in C code, as a crashing FMU;
* ``hang`` -- writes its pid into the folder ``pid_dir`` and sleeps (to be killed with the sweep);
* ``interrupt`` -- sends SIGINT to its parent process (the sweep's main process), then sleeps.

With ``only_if_env`` set, it acts only while that environment variable is set (``--resume``
without it then completes the case).
"""
from __future__ import annotations

import ctypes
import os
import signal
import time
from pathlib import Path

from quadform import Block, Param


class Crasher(Block):
    """y = t, and a crash of the given ``mode`` at t >= ``at``."""

    type_name = "crasher"
    summary = "kills its process (tests)"
    params = (
        Param("mode", "str", "ok", "what to do at t >= at", choices=("ok", "exit", "segv", "deref", "hang", "interrupt")),
        Param("code", "int", 3, "exit code of mode exit", unit="1"),
        Param("at", "float", 0.0, "when", unit="s"),
        Param("pid_dir", "str", "", "mode hang: where to write the pid"),
        Param("only_if_env", "str", "", "act only while this environment variable is set"),
    )

    def setup(self, p) -> None:
        self.add_output("y", 0, "s", "the time", depends=())

    def output(self, t, x, u, p):
        if t >= p.at and p.mode != "ok" and (not p.only_if_env or os.environ.get(p.only_if_env)):
            _act(p)
        return (float(t),)


def _act(p) -> None:
    if p.mode == "exit":
        os._exit(p.code)
    if p.mode == "segv":
        os.kill(os.getpid(), signal.SIGSEGV)
    if p.mode == "deref":
        ctypes.string_at(0)
    if p.mode == "hang":
        Path(p.pid_dir, f"{os.getpid()}.pid").write_text(str(os.getpid()))
    if p.mode == "interrupt":
        os.kill(os.getppid(), signal.SIGINT)
    time.sleep(600)
