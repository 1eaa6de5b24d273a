"""``quadform blocks [TYPE]``: the registered block types, or one type's parameters."""
from __future__ import annotations

import argparse

from ..errors import QuadformError

NAME = "blocks"
HELP = "list block types"
DESCRIPTION = "List the registered block types, or one type's parameters."


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("type", nargs="?", help="show this type's parameters")


def run(args: argparse.Namespace) -> int:
    from ..blocktypes import known, resolve

    registry = known()
    for name in registry:
        if args.type and name != args.type:
            continue
        try:
            cls = resolve(name)
        except LookupError as e:
            print(f"{name:<18} (unavailable: {e})")
            continue
        print(f"{name:<18} {cls.summary or (cls.__doc__ or '').strip().splitlines()[0]}")
        if args.type:
            for prm in cls.params:
                unit = f" [{prm.unit}]" if prm.unit else ""
                print(f"    {prm.name:<14} {prm.kind:<7} default {prm.default!r}{unit}  {prm.doc}")
    if args.type and args.type not in registry:
        raise QuadformError(f"blocks: unknown block type {args.type!r}")
    return 0
