"""``quadform schema``: print the JSON Schema of scenario files."""
from __future__ import annotations

import argparse

NAME = "schema"
HELP = "print the scenario JSON Schema"
DESCRIPTION = "Print the JSON Schema of scenario files (for editors)."


def add_arguments(p: argparse.ArgumentParser) -> None:
    pass


def run(args: argparse.Namespace) -> int:
    from ..schema import schema_path

    print(schema_path().read_text(), end="")
    return 0
