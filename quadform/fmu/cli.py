"""The ``quadform fmu`` verb: ``build`` the FMUs of ``fmus/`` and ``inspect`` an FMU file.

``register(subparsers)`` adds the verb to quadform's argument parser; every sub-verb sets
``func`` on the namespace, a function ``(args) -> exit code`` (0 ok, 2 bad input with one line
``error: ...`` on stderr). ``main(argv)`` runs the verb on its own (for tests and ``python -m``).
"""
from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ..errors import QuadformError


def _guard(fn: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
    def run(args: argparse.Namespace) -> int:
        try:
            return fn(args)
        except QuadformError as e:
            print(f"error: {' '.join(str(e).split())}", file=sys.stderr)
            return e.exit_code
    run.__doc__ = fn.__doc__
    return run


@_guard
def _cmd_build(args: argparse.Namespace) -> int:
    from .build import build_fmus, default_out

    paths = build_fmus(args.fmi, args.out)
    for p in paths:
        print(p)
    if not args.quiet:
        print(f"{len(paths)} FMU(s) in {args.out or default_out()}", file=sys.stderr)
    return 0


@_guard
def _cmd_inspect(args: argparse.Namespace) -> int:
    from .inspect import inspect_text

    sys.stdout.write(inspect_text(args.file))
    return 0


def _no_sub(parser: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    def run(args: argparse.Namespace) -> int:
        parser.print_help(sys.stderr)
        print("error: choose a sub-command: build or inspect", file=sys.stderr)
        return 2
    return run


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``fmu`` with sub-verbs ``build`` and ``inspect`` to an argparse sub-parser set."""
    p = subparsers.add_parser(
        "fmu", help="build the quadrotor FMUs, inspect an FMU",
        description="Build the C FMUs of fmus/ (the quadrotor (1)-(3) and the test models) or describe an FMU file.")
    p.set_defaults(func=_no_sub(p))
    sub = p.add_subparsers(dest="fmu_command", metavar="{build,inspect}")
    b = sub.add_parser(
        "build", help="compile the FMUs of fmus/ into .fmu files",
        description="Compile every model of fmus/ with the system C compiler into FMI 2 and/or FMI 3 FMUs "
                    "(Model Exchange and Co-Simulation in one file). Unchanged sources are not rebuilt.")
    b.add_argument("--fmi", default="all", metavar="{2,3,all}", help="FMI version(s) to build (default: all)")
    b.add_argument("--out", type=Path, default=None, metavar="DIR", help="output folder (default: <repo>/build/fmus)")
    b.add_argument("-q", "--quiet", action="store_true", help="print only the FMU paths")
    b.set_defaults(func=_cmd_build)
    i = sub.add_parser(
        "inspect", help="describe an FMU and suggest a port map",
        description="Print an FMU's FMI version, interfaces, variables (causality, variability, unit, start) "
                    "and a suggested fmu block with a port map in YAML.")
    i.add_argument("file", metavar="FILE.fmu", help="the FMU file")
    i.set_defaults(func=_cmd_inspect)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``fmu ...`` as its own program: ``python -m quadform.fmu.cli build``."""
    parser = argparse.ArgumentParser(prog="quadform")
    subs = parser.add_subparsers(dest="command", metavar="{fmu}")
    register(subs)
    args = parser.parse_args(["fmu", *(argv if argv is not None else sys.argv[1:])])
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
