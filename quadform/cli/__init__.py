"""``quadform <verb>``: the command line, one module per verb in this package.

Every verb -- the engine's (``ENGINE_VERBS``) and those that packages register under the entry
point group ``quadform.verbs`` -- follows one protocol (``quadform.plugins.Verb``): a module with
``NAME``, ``HELP`` (and optionally ``DESCRIPTION``), ``add_arguments(parser)`` and
``run(args) -> int``; optionally ``ENDS_STARTUP = True``, for a verb that calls ``started()``
itself once its inputs are loaded (see there). A registered verb that cannot be loaded stays listed and fails alone.

Exit codes: 0 success; 2 bad input (one line ``error: ...`` on stderr, no traceback);
1 a run that failed while running (the log, if any, is kept up to the failure).
"""
from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from types import SimpleNamespace
from typing import Any, NoReturn

from .. import plugins
from ..errors import QuadformError, SimulationError

#: the engine's verbs, each the module ``quadform.cli.<name>``, in the order of ``--help``
ENGINE_VERBS = ("run", "validate", "graph", "blocks", "schema", "scenarios", "fmu", "replay", "sweep", "linearize", "ssp")
_VERB_ATTRS = ("NAME", "HELP", "add_arguments", "run")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, exit 2
        print(f"error: {self.prog}: {message}", file=sys.stderr)
        raise SystemExit(2)


def verbs(only: str | None = None) -> dict[str, Any]:
    """Every verb by its ``NAME``: the engine's, then the registered ones (sorted by name); with
    ``only`` (an engine verb) of the engine's that one alone."""
    engine = (only,) if only in ENGINE_VERBS else ENGINE_VERBS
    out: dict[str, Any] = {name: importlib.import_module(f"{__name__}.{name}") for name in engine}
    for name in plugins.names(plugins.VERBS):
        try:
            verb = plugins.load(plugins.VERBS, name)
        except plugins.PluginError as e:
            verb = _unavailable(name, str(e))
        missing = [a for a in _VERB_ATTRS if not hasattr(verb, a)]
        if missing:
            verb = _unavailable(name, f"verb {name!r} ({verb!r}) lacks {', '.join(missing)} of the verb protocol")
        if verb.NAME in ENGINE_VERBS:
            print(f"warning: the registered verb {name!r} is ignored: quadform has its own {verb.NAME!r}", file=sys.stderr)
            continue
        out.setdefault(verb.NAME, verb)
    return out


def _unavailable(name: str, why: str) -> Any:
    """A stand-in for a registered verb that cannot be used: listed, and its run says why."""
    def run(_args: argparse.Namespace) -> int:
        raise plugins.PluginError(why)

    return SimpleNamespace(NAME=name, HELP=f"(unavailable: {why})", add_arguments=lambda parser: None, run=run)


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The ``quadform`` parser with a sub-parser per verb; ``args.verb_run(args)`` runs the verb.

    Given the ``argv`` it will parse, and that names an engine verb first, of the engine's verbs
    only that one's module is imported and its sub-parser built (what it parses is the same;
    ``quadform --help`` builds them all): the other verbs' imports are start-up time of every
    ``quadform run``."""
    parser = _Parser(prog="quadform", description="Typed-port block diagrams and FMU co-simulation from scenario files. "
                                                  "'quadform <verb> --help' describes a verb.")
    parser.add_argument("--version", action="version", version=_version())
    sub = parser.add_subparsers(dest="verb", metavar="<verb>", parser_class=_Parser)
    sub.required = True
    first = argv[0] if argv else None
    for verb in verbs(first).values():
        p = sub.add_parser(verb.NAME, help=verb.HELP, description=getattr(verb, "DESCRIPTION", None) or verb.HELP)
        verb.add_arguments(p)
        p.set_defaults(verb_run=verb.run, verb_ends_startup=bool(getattr(verb, "ENDS_STARTUP", False)))
    return parser


def _version() -> str:
    from .. import __version__

    return f"quadform {__version__}"


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``quadform`` with ``argv``, returning the exit code; without ``argv``, the command line:
    the process is set up for it and ends with its exit code (``exit_now``)."""
    if argv is None:  # the command line: this process is ours to set up
        before_start()
    code = _main(argv)
    if argv is None:  # the command line: the process ends now
        exit_now(code)
    return code


def before_start() -> None:
    """Set up the process of the command line before numpy (and its OpenBLAS) is loaded.

    OpenBLAS starts its worker threads when it is loaded, and a worker that has nothing to do
    spins for 2^28 cycles (``OPENBLAS_THREAD_TIMEOUT``, default 28) before it sleeps: numpy's
    OpenBLAS and then scipy's (numba's BLAS) burn ~0.13 s of CPU time that way in a
    ``quadform run`` of 0.6 s, on the other core. With a timeout of 2^4 cycles a worker sleeps at
    once and is woken when there is work: the same threads and the same results, only idle
    workers that do not spin. A value already in the environment is kept.

    And the cyclic garbage collector is off until the start-up is over (``started``).
    """
    import gc
    import os

    os.environ.setdefault("OPENBLAS_THREAD_TIMEOUT", "4")
    # no cycle collection while the process starts (started() below)
    gc.disable()
    _startup[0] = True


#: True from before_start() until started(): the command line's start-up, the collector off
_startup = [False]


def started() -> None:
    """The command line's start-up is over: what it loaded stays, and the collector looks past it.

    Start-up (importing numpy, numba and quadform, loading a scenario) makes a few hundred
    thousand objects that live as long as the process. Python's cyclic collector would traverse
    them again and again while they are made (in a ``quadform run paper_iv_a`` of ~0.5 s: ~120
    young, ~11 middle and one full collection, 45-75 ms), yet they hold a few hundred unreachable
    objects at most. So ``before_start`` turns the collector off, and here everything made so far
    is moved out of its reach (``gc.freeze``, Python's advice for a process that keeps what it
    loaded) and the collector is turned on again: from then on it sees only what the verb makes
    (IV-A: ~15 ms of collections left). ``_main`` calls this before a verb runs, or the verb once
    its inputs are loaded (``ENDS_STARTUP = True``: ``run``, after its scenario); a no-op outside
    the command line's process (``main(argv)`` in a program or a test) and after the first call."""
    import gc

    if _startup[0]:
        _startup[0] = False
        gc.freeze()
        gc.enable()


def exit_now(code: int) -> NoReturn:
    """End the command line's process with ``code``, without the interpreter's teardown.

    The teardown clears every module and frees their objects one by one: with numpy, numba and
    llvmlite loaded, some 40-60 ms of a ``quadform run`` that takes 0.4 s in all (issue 14). What
    of it matters is done first, as the teardown would: the threads that are not daemons are
    joined, the ``atexit`` handlers run (``weakref.finalize`` callbacks among them: an FMU's
    unpacked folder is removed), Python's standard streams and C's stdio buffers (an FMU's
    ``printf``) are flushed. Left out: the ``__del__`` of the objects still alive -- the verbs
    close their files, logs and FMUs before they return.
    """
    import atexit
    import os
    import threading

    for t in threading.enumerate():
        if t is not threading.main_thread() and not t.daemon:
            t.join()
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (``| head``) or stream: what it held is lost, as at shutdown
            pass
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass
    os._exit(code)


def _main(argv: Sequence[str] | None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser(argv).parse_args(argv)
    if not args.verb_ends_startup:
        started()
    try:
        return int(args.verb_run(args) or 0)
    except SimulationError as e:
        print(f"error: run failed: {e}", file=sys.stderr)
        return 1
    except QuadformError as e:
        print(f"error: {' '.join(str(e).split())}", file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 1
    except BrokenPipeError:
        return 0
