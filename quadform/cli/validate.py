"""``quadform validate SCENARIO``: load and build a scenario without running it."""
from __future__ import annotations

import argparse

NAME = "validate"
HELP = "check a scenario without running it"
DESCRIPTION = ("Load and build a scenario (with its layers and --set); report the first error. "
               "--resolved prints the merged scenario, each value with the file:line of the layer that wrote it.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario")
    p.add_argument("--set", action="append", metavar="K=V", help="override a value (repeatable)")
    p.add_argument("--resolved", action="store_true", help="print the merged scenario with each value's origin (file:line)")


def run(args: argparse.Namespace) -> int:
    from ..scenario import load_scenario

    sc = load_scenario(args.scenario, args.set or ())  # a YAML file, a shipped name or an SSP archive
    if args.resolved:
        from ..layering import format_resolved

        print(format_resolved(sc.doc), end="")
        return 0
    n_states = sum(b.n_states for _, b in sc.built.blocks)
    print(f"{args.scenario}: ok ({len(sc.built.blocks)} blocks, {len(sc.built.drivers)} connections, "
          f"{n_states} states, {sc.options.n_steps} steps of {sc.options.dt} s)")
    return 0
