"""``OutFile``: the file object the Rust MCAP writer writes through, keeping its first OS error.

Given a path, foxglove-sdk's writer logs a failed write (``error logging message: ... No space
left on device``) once per message and carries on, and panics at exit on some devices. Given
this object instead, every write is a ``pwrite`` at a position tracked here; the first
``OSError`` is kept in ``error`` and from then on writes are dropped (reported as done), so the
writer never sees a failure: it finishes its bookkeeping quietly while the file keeps what
reached the disk -- its complete chunks, which ``load_truncated`` reads. The sink checks
``error`` after each batch and stops the run (``McapSink``).
"""
from __future__ import annotations

import os


class OutFile:
    """A regular file opened for writing (created or truncated); ``write``/``seek``/``flush``."""

    def __init__(self, path: str) -> None:
        self.path = path
        self._fd: int | None = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | getattr(os, "O_CLOEXEC", 0), 0o666)
        self._pos = 0
        self._end = 0
        #: the first failed write (None while every byte reached the file)
        self.error: OSError | None = None

    def write(self, data: bytes) -> int:
        n = len(data)
        if self.error is None and self._fd is not None:
            view, done = memoryview(data), 0
            try:
                while done < n:
                    done += _pwrite(self._fd, view[done:], self._pos + done)
            except OSError as e:
                self.error = e
        self._pos += n
        self._end = max(self._end, self._pos)
        return n

    def seek(self, offset: int, whence: int = 0) -> int:
        base = (0, self._pos, self._end)[whence]
        self._pos = base + offset
        return self._pos

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        """Nothing to do: every write is a system call (what a SIGKILL keeps is on disk)."""

    def close(self) -> None:
        if self._fd is not None:
            fd, self._fd = self._fd, None
            try:
                os.close(fd)
            except OSError as e:
                if self.error is None:
                    self.error = e


def _lseek_write(fd: int, data: memoryview, pos: int) -> int:
    os.lseek(fd, pos, os.SEEK_SET)
    return os.write(fd, data)


_pwrite = getattr(os, "pwrite", _lseek_write)  # no pwrite on Windows
