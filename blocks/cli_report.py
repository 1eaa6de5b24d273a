"""The ``quadform report`` verb (entry point ``quadform.verbs``): Section IV of the paper
reproduced -- Figs. 3-7, Tables 1-2 and report.md -- by ``quadform_blocks.report.make_report``."""
from __future__ import annotations

import argparse
from pathlib import Path

NAME = "report"
HELP = "reproduce Section IV (figures, Tables 1-2)"
DESCRIPTION = "Run Section IV-A/B, write Figs. 3-7 (PNG), Tables 1-2 (Markdown, CSV) and report.md."


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default="out/report", help="output folder (default out/report)")
    p.add_argument("--quick", action="store_true", help="6 s runs (t_ss = 4 s) for a fast check, not the paper's horizon")
    p.add_argument("--no-match", action="store_true", help="skip the same-errors tuning of the RB-SMC gain")
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def run(args: argparse.Namespace) -> int:
    from quadform.outputs import WriteError, check_dir

    from .report import make_report

    check_dir(args.out, "--out")  # before the runs: a folder that cannot be written is exit 2
    try:
        make_report(Path(args.out), quick=args.quick, match=not args.no_match, progress=None if args.quiet else print)
    except OSError as e:  # the disk filled up while writing (exit 1)
        raise WriteError(f"cannot write {e.filename or args.out}: {e.strerror or e}") from None
    return 0
