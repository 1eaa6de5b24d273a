"""``quadform graph SCENARIO -o FILE``: draw a scenario's block diagram."""
from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import QuadformError

NAME = "graph"
HELP = "draw the block diagram"
DESCRIPTION = "Draw a scenario's block diagram as SVG, PNG or PDF."


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario")
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="output file (.svg, .png or .pdf)")
    p.add_argument("--set", action="append", metavar="K=V", help="override a value (repeatable)")


def run(args: argparse.Namespace) -> int:
    from ..graph import draw
    from ..outputs import WriteError, check_file
    from ..scenario import load_scenario

    sc = load_scenario(args.scenario, args.set or ())
    out = Path(args.output)
    if out.suffix.lower() not in (".svg", ".png", ".pdf"):
        raise QuadformError(f"graph: output {args.output!r} must end in .svg, .png or .pdf")
    check_file(out, "-o")
    try:
        draw(sc, out)
    except OSError as e:  # the disk filled up while writing (exit 1)
        raise WriteError(f"cannot write {args.output}: {e.strerror or e}") from None
    print(f"wrote {out}")
    return 0
