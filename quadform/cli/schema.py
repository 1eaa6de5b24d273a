"""``quadform schema``: print the JSON Schema of scenario files."""
from __future__ import annotations

import argparse

NAME = "schema"
HELP = "print the scenario JSON Schema"
DESCRIPTION = "Print the JSON Schema of (resolved) scenario files, generated from quadform.formats and the registered sections (for editors)."


def add_arguments(p: argparse.ArgumentParser) -> None:
    pass


def run(args: argparse.Namespace) -> int:
    import json

    from ..formats import scenario_schema

    print(json.dumps(scenario_schema(), indent=2))
    return 0
