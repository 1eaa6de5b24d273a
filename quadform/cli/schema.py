"""``quadform schema``: print the JSON Schema of scenario files."""
from __future__ import annotations

import argparse

NAME = "schema"
HELP = "print the scenario JSON Schema"
DESCRIPTION = "Print the JSON Schema of (resolved) scenario files, generated from quadform.formats and the registered sections (for editors)."


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--sweep", action="store_true", help="the schema of sweep files instead")


def run(args: argparse.Namespace) -> int:
    import json

    if args.sweep:
        from ..sweep.schema import sweep_schema

        print(json.dumps(sweep_schema(), indent=2))
        return 0
    from ..formats import scenario_schema

    print(json.dumps(scenario_schema(), indent=2))
    return 0
