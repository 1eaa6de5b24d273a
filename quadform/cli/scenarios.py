"""``quadform scenarios``: list the scenarios installed packages ship, or copy one out for editing."""
from __future__ import annotations

import argparse
from pathlib import Path

NAME = "scenarios"
HELP = "list the shipped scenarios, or copy one out"
DESCRIPTION = ("List the scenario (and sweep) files that installed packages ship; a shipped scenario runs "
               "by name (quadform run paper_iv_a). --copy NAME [DEST] copies one for editing.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--copy", metavar="NAME", help="copy this shipped scenario out (its extends:/use: still find the shipped bases)")
    p.add_argument("dest", nargs="?", default=".", help="with --copy: a folder or a file name (default: the current folder)")
    p.add_argument("--path", action="store_true", help="print each file's path")


def run(args: argparse.Namespace) -> int:
    from ..shipped import copy_scenario, list_scenarios

    if args.copy:
        from ..outputs import check_dir, check_file

        dest = Path(args.dest)  # a folder, or the copy's file name (as copy_scenario takes it)
        if dest.is_dir():
            check_dir(dest, "DEST")
        elif not dest.exists():
            check_file(dest, "DEST")
        target = copy_scenario(args.copy, dest)
        print(f"wrote {target}")
        return 0
    items = list_scenarios()
    width = max((len(s.name) for s in items), default=0)
    for s in items:
        tail = f"  {s.path}" if args.path else ""
        print(f"{s.name:<{width}}  {s.description}{tail}")
    if not items:
        print("(no shipped scenarios: no installed package registers quadform.scenarios)")
    return 0
