"""Errors of the MCAP logging (each a QuadformError: the CLI prints ``error: ...``, exit 2)."""
from __future__ import annotations

from ..errors import QuadformError


class McapLogError(QuadformError, ValueError):
    """Bad logging options, an unwritable path, or a file that is not a readable quadform log."""


class TruncatedLogError(McapLogError):
    """The log was not finished (the run was killed); ``load_truncated`` reads what is there."""
