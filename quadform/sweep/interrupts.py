"""Ctrl-C held back over the few lines of a sweep that must not be cut in two.

Python raises ``KeyboardInterrupt`` in the main thread at whatever line it has reached, even when
the main thread blocks SIGINT: the kernel then hands the signal to another thread (numpy's BLAS
threads), whose C handler only marks it, and the main thread raises it at its next bytecode. A
worker process started but not yet recorded, or a stop of the workers cut short by a second
Ctrl-C, would outlive the sweep -- and Python's exit, which joins every child process, would wait
for it. ``held_interrupts`` swaps the SIGINT handler for one that only notes the signal; at the
end of the block the previous handler is back and gets the signal once (unless an exception is
already on its way out). Outside the main thread Python never raises it, and nothing is held.
"""
from __future__ import annotations

import signal
import threading
from types import FrameType, TracebackType


class held_interrupts:  # noqa: N801 - used as a context manager, like contextlib's
    """``with held_interrupts(): ...`` -- SIGINT during the block is delivered when it ends."""

    def __init__(self) -> None:
        self.previous: object = None
        self.got = False

    def _note(self, signum: int, frame: FrameType | None) -> None:
        self.got = True

    def __enter__(self) -> held_interrupts:
        if threading.current_thread() is threading.main_thread():
            previous = signal.getsignal(signal.SIGINT)
            if previous is not None:  # None: a handler set outside Python, which could not be put back
                self.previous = signal.signal(signal.SIGINT, self._note)
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> bool:
        if self.previous is None:
            return False
        previous, self.previous = self.previous, None
        signal.signal(signal.SIGINT, previous)
        if self.got and exc_type is None:
            if callable(previous):  # Python's default raises KeyboardInterrupt here; an outer hold notes it
                previous(signal.SIGINT, None)
            elif previous == signal.SIG_DFL:
                signal.raise_signal(signal.SIGINT)
        return False
