"""Output paths of the CLI: checked before a run starts, written with one clear error.

``check_file(path, option)`` / ``check_dir(path, option)`` test that the target can be created
-- the missing folders are made and a probe file created, then all removed again, so a check
leaves nothing behind whether it passes or not (the writers make their folders) -- and raise
``OutputError``
(exit 2, one line naming the option, the path and the OS error) for: a folder given as a file,
a file used as a folder in the path, a read-only filesystem, a filesystem without free space,
a device where a regular file is needed. ``write_text`` writes a small output (JSON, layout)
and raises ``WriteError`` (exit 1) naming the file and the OS error, removing a partial file.
"""
from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

from .errors import QuadformError

__all__ = ["OutputError", "WriteError", "check_dir", "check_file", "write_text"]


class OutputError(QuadformError):
    """An output path that cannot be written, found before the run (exit 2)."""


class WriteError(QuadformError):
    """An output that failed while being written (disk full, I/O error): exit 1."""

    exit_code = 1


def _why(e: OSError) -> str:
    return e.strerror or str(e)


def _parents(p: Path, option: str, shown: str) -> list[Path]:
    """Make the missing folders above ``p`` (returned, outermost first); a file standing where a
    folder is needed is named."""
    for up in reversed(p.parents):
        if up.exists() and not up.is_dir():
            raise OutputError(f"{option} {shown}: {up} is a file, not a folder")
    made = [up for up in reversed(p.parents) if not up.exists()]
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        _remove(made)
        raise OutputError(f"{option} {shown}: cannot create the folder {p.parent}: {_why(e)}") from None
    return made


def _remove(made: list[Path]) -> None:
    for d in reversed(made):
        try:
            d.rmdir()
        except OSError:
            pass


def _space(folder: Path, option: str, shown: str) -> None:
    try:
        st = os.statvfs(folder)
    except (OSError, AttributeError):  # no statvfs (Windows): the write will tell
        return
    free = (st.f_bfree if hasattr(os, "geteuid") and os.geteuid() == 0 else st.f_bavail) * st.f_frsize
    if free == 0:
        raise OutputError(f"{option} {shown}: {os.strerror(errno.ENOSPC)} (0 bytes free on the filesystem of {folder})")


def check_file(path: str | os.PathLike[str], option: str, *, regular: bool = True) -> Path:
    """Check that the file ``path`` (given as ``option``, e.g. ``--out``) can be written.

    ``regular``: the target must be a regular file (an MCAP log seeks); else a device such as
    ``/dev/stdout`` is accepted as it is. Returns the path; raises ``OutputError``.
    """
    p, shown = Path(path), os.fspath(path)
    if p.is_dir():
        raise OutputError(f"{option} {shown}: is a folder, expected a file name")
    if p.exists() and not p.is_file():
        if regular:
            raise OutputError(f"{option} {shown}: not a regular file ({_kind(p)}); give a file name")
        return p
    made = _parents(p, option, shown)
    try:
        if p.exists():  # opened for writing without truncating it: the run will replace it
            os.close(os.open(p, os.O_WRONLY))
        else:
            os.close(os.open(p, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
            os.unlink(p)
        if not p.exists() or p.stat().st_size == 0:  # replacing a file frees its space
            _space(p.parent, option, shown)
    except OSError as e:
        raise OutputError(f"{option} {shown}: cannot write: {_why(e)}") from None
    finally:
        _remove(made)
    return p


def check_dir(path: str | os.PathLike[str], option: str) -> Path:
    """Check that files can be written into the folder ``path`` (which may not exist yet)."""
    p, shown = Path(path), os.fspath(path)
    if p.exists() and not p.is_dir():
        raise OutputError(f"{option} {shown}: is a file, expected a folder")
    made = _parents(p, option, shown)
    try:
        if not p.exists():
            try:
                p.mkdir()
            except OSError as e:
                raise OutputError(f"{option} {shown}: cannot create the folder: {_why(e)}") from None
            made.append(p)
        probe = p / f".quadform-probe-{os.getpid()}"
        try:
            os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
            os.unlink(probe)
        except OSError as e:
            raise OutputError(f"{option} {shown}: cannot write into the folder: {_why(e)}") from None
        _space(p, option, shown)
    finally:
        _remove(made)
    return p


def write_text(path: str | os.PathLike[str], text: str, what: str) -> None:
    """Write ``text`` to ``path`` (its folders made); on failure remove what was written and raise
    ``WriteError``."""
    p = Path(path)
    regular = not p.exists() or p.is_file()
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        with open(p, "w") as f:
            f.write(text)
    except OSError as e:
        if regular:
            try:
                p.unlink()
            except OSError:
                pass
        raise WriteError(f"cannot write {what} {os.fspath(path)}: {_why(e)}") from None


def _kind(p: Path) -> str:
    mode = p.stat().st_mode
    for test, name in ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISFIFO, "a named pipe"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a file"
