"""The errors of sweeps: a malformed sweep file (exit 2) or a sweep that cannot run (exit 1)."""
from __future__ import annotations

from ..errors import QuadformError, ScenarioError


class SweepError(ScenarioError):
    """A sweep file is malformed (exit 2); the message names the file and line."""


class SweepRunError(QuadformError):
    """The sweep itself could not run (executor unavailable, output not writable): exit 1."""

    exit_code = 1

