"""Run ``quadform`` as a user does: a fresh interpreter, its exit code and its output."""
from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

from .paths import ROOT


def quadform(args: Sequence[str], cwd: str | Path | None = None, env: Mapping[str, str] | None = None,
             timeout: float = 120) -> subprocess.CompletedProcess:
    """``python -m quadform.cli ARGS`` in a subprocess (``timeout`` turns a hang into a failure)."""
    full_env = {**os.environ, **(env or {})}
    return subprocess.run([sys.executable, "-m", "quadform.cli", *map(str, args)], cwd=cwd or ROOT, env=full_env,
                          capture_output=True, text=True, timeout=timeout)


def one_error_line(proc: subprocess.CompletedProcess) -> str:
    """The single ``error: ...`` line a failed verb prints on stderr (asserts there is exactly one)."""
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr[-3000:]
    assert "Traceback" not in proc.stderr
    return lines[0]
