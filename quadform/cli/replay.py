"""``quadform replay RUN.mcap [--summary] [--plot DIR] [--layout FILE]``: what a logged run holds.

Exit 0, or 2 with one line ``error: ...`` on stderr for bad input (an unreadable log, an output
path that cannot be written: checked before anything is written), 1 if writing fails midway.
"""
from __future__ import annotations

import argparse
import sys

NAME = "replay"
HELP = "show what a logged run (.mcap) holds; its summary, figures or a Foxglove layout from the log alone"
DESCRIPTION = HELP + ". A log cut short (run killed) is read up to its last complete chunk, with a note."


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("log", metavar="RUN.mcap", help="an MCAP file written by quadform (McapSink)")
    p.add_argument("--summary", action="store_true", help="print the stored summary metrics (JSON) and nothing else")
    p.add_argument("--plot", metavar="DIR", help="write PNG figures (3D trajectories, every signal group vs time) into DIR")
    p.add_argument("--layout", metavar="FILE", help="write a Foxglove layout (JSON) made for this log's topics")


def _error(msg: str) -> int:
    print(f"error: {msg}", file=sys.stderr)
    return 2


def run(args: argparse.Namespace) -> int:
    from ..mcaplog.reader import McapLogError, read_mcap
    from ..mcaplog.replay import describe, summary_json
    from ..outputs import WriteError, check_dir, check_file, write_text

    try:
        log = read_mcap(args.log, allow_truncated=True)
    except McapLogError as e:
        return _error(str(e))
    if args.plot:
        check_dir(args.plot, "--plot")
    if args.layout:
        check_file(args.layout, "--layout", regular=False)
    if log.truncated:
        print(f"warning: {log.note}", file=sys.stderr)
    if args.summary:
        text = summary_json(log)
        if text is None:
            why = "the log was cut short: the run was killed or its disk was full" if log.truncated else "the run stored none"
            return _error(f"{args.log}: no summary in the log ({why})")
        print(text)
    else:
        describe(log)
    if args.plot:
        from ..mcaplog.plot import plot_result

        try:
            files = plot_result(log.result, args.plot)
        except OSError as e:
            raise WriteError(f"cannot write the figure {e.filename or args.plot}: {e.strerror or e}") from None
        print(f"wrote {len(files)} figure(s) to {args.plot}", file=sys.stderr if args.summary else sys.stdout)
    if args.layout:
        import warnings

        from ..mcaplog.layout import build_layout, dumps

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            layout = build_layout(log.result.signals, log.meta)
        write_text(args.layout, dumps(layout), "the layout")
        print(f"wrote Foxglove layout {args.layout}", file=sys.stderr if args.summary else sys.stdout)
    return 0
