"""A fresh Python process with its own numba and quadform caches (tests of what a warm run loads)."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from tests.support.paths import ROOT


def run_fresh(code: str, folder: Path) -> str:
    """Run ``code`` in a new interpreter in ``folder`` (importable, with the checkout), numba's cache
    in ``folder/numba`` and quadform's in ``folder/qf``; its stdout (CalledProcessError if it fails)."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(folder / "numba"), "QUADFORM_CACHE": str(folder / "qf"),
           "PYTHONPATH": os.pathsep.join([str(folder), str(ROOT)])}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=folder,
                          env=env).stdout
