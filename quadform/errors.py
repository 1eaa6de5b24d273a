"""Error types. Each maps to a CLI exit code: bad input -> 2, failure while running -> 1."""
from __future__ import annotations

import reprlib

#: the longest message an error prints, and the longest shown value inside one (characters)
MAX_MESSAGE = 2000
MAX_VALUE = 120

_repr = reprlib.Repr()
_repr.maxstring, _repr.maxother, _repr.maxlist, _repr.maxdict, _repr.maxlevel = MAX_VALUE, MAX_VALUE, 8, 8, 3
# the loader's located mappings and sequences (quadform.yamlio) are shown as the dict and list they are
_repr.repr_LDict, _repr.repr_LList = _repr.repr_dict, _repr.repr_list  # type: ignore[attr-defined]


def show(value: object) -> str:
    """``repr(value)`` for a message, cut to about ``MAX_VALUE`` characters (``...`` marks a cut)."""
    text = _repr.repr(value)
    return text if len(text) <= MAX_VALUE else text[: MAX_VALUE - 3] + "..."


def shorten(text: str, limit: int = MAX_MESSAGE) -> str:
    """``text`` cut in the middle to at most ``limit`` characters, saying how much was left out."""
    if len(text) <= limit:
        return text
    keep = (limit - 40) // 2
    return f"{text[:keep]} ...[{len(text) - 2 * keep:,} characters left out]... {text[-keep:]}"


class QuadformError(Exception):
    """Base of every error quadform raises on purpose. Its text is cut to ``MAX_MESSAGE``."""

    exit_code = 2

    def __str__(self) -> str:
        return shorten(super().__str__())


class ParamError(QuadformError):
    """A block parameter has the wrong type, shape or value."""


class PortError(QuadformError):
    """A port is unknown, or two connected ports disagree in shape or unit."""


class BuildError(QuadformError):
    """A diagram cannot be built: unconnected input, algebraic loop, duplicate name, ..."""


class ScenarioError(QuadformError):
    """A scenario file is malformed. The message names the file and, where known, the line."""

    def __init__(self, message: str, file: str | None = None, line: int | None = None):
        message = message.replace("\r", "\\r").replace("\n", "\\n")  # one line, whatever a key or value holds
        self.file, self.line, self.reason = file, line, message
        where = file or "<scenario>"
        if line is not None:
            where += f":{line}"
        super().__init__(f"{where}: {message}")


class SimulationError(QuadformError):
    """A run failed while running (non-finite state, FMU error, leader lost, ...)."""

    exit_code = 1

    def __init__(self, message: str, t: float | None = None, block: str | None = None):
        self.t, self.reason, self.block = t, message, block
        super().__init__(message if t is None else f"t={t:.6g} s: {message}")


class Terminated(QuadformError):
    """A block asks the run to end at time ``t`` (not a failure: the run's outcome is ``terminated``).

    Raised by a block's Python method (an FMU asking to terminate, a native block's stop
    condition) or recorded by a kernel (``quadform.kernel.TERMINATE``). From ``update`` /
    ``do_step`` the block has done its part of the step: the engine finishes the step and ends
    the run at the last grid point t_j <= ``t``, logged. From ``output`` / ``derivatives`` the
    values of the step are missing: the run ends at the last grid point already logged. The
    result's meta has ``outcome: terminated``, ``terminated_by`` (block path), ``t_end``; the
    CLI exits 0.
    """

    exit_code = 0

    def __init__(self, reason: str, t: float, block: str | None = None):
        self.t, self.reason, self.block = float(t), reason, block
        super().__init__(f"t={self.t:.6g} s: {reason}")
