"""``quadform run SCENARIO``: run a scenario, print a short summary, optionally log and serve it.

Exit 0 also when a block ended the run early and cleanly (outcome ``terminated``, e.g. an FMU
asking to terminate): a line ``terminated at t = ... s by block ...: reason`` is printed (on
stderr with ``--quiet``) and the summary JSON has ``outcome``."""
from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..errors import SimulationError

NAME = "run"
HELP = "run a scenario"
DESCRIPTION = "Run a scenario file and print a short summary."
#: the start-up ends once the scenario is loaded (``quadform.cli.started``)
ENDS_STARTUP = True


def _port(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a TCP port 1..65535") from None
    if not 1 <= n <= 65535:
        raise argparse.ArgumentTypeError(f"{n}: expected a TCP port 1..65535")
    return n


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario YAML file (or an SSP archive, SYSTEM.ssp)")
    p.add_argument("--out", metavar="RUN.mcap", help="write an MCAP log of the run (Foxglove, quadform replay)")
    p.add_argument("--summary", metavar="SUMMARY.json", help="write the summary metrics as JSON")
    p.add_argument("--set", action="append", metavar="K=V", help="override a value, e.g. f1.ctrl.k1_bar=5 or time.stop=5 (repeatable)")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary print")
    p.add_argument("--live", action="store_true", help="serve the run live over the Foxglove WebSocket protocol on 127.0.0.1")
    p.add_argument("--live-port", type=_port, default=8765, metavar="PORT", help="port for --live, 1..65535 (default 8765)")
    p.add_argument("--fast", action="store_true", help="with --live: as fast as possible instead of real time")


def run(args: argparse.Namespace) -> int:
    from ..outputs import WriteError, check_file
    from ..scenario import load_scenario
    from ..scenario import run as run_scenario
    from . import started

    sc = load_scenario(args.scenario, args.set or ())  # a YAML file, a shipped name or an SSP archive
    started()  # what the run makes from here on is the collector's again
    # the outputs are checked once the scenario is known good and before anything runs
    if args.out:
        check_file(args.out, "--out")
    if args.summary:
        check_file(args.summary, "--summary", regular=False)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    sinks: list[Any] = []
    if args.live:
        from ..mcaplog.live import LiveSink

        sinks.append(LiveSink(port=args.live_port, realtime=not args.fast))
    show = not args.quiet and sys.stderr.isatty()
    progress, close = _progress(sc.options.t_stop - sc.options.t_start, show)
    try:
        res = run_scenario(sc, out=args.out, sinks=sinks, progress=progress)
    except SimulationError as e:
        close()
        partial = getattr(e, "result", None)
        if not args.quiet and partial is not None and partial.summary and "summary_error" not in partial.summary:
            print(format_summary(partial.summary, partial.wall_time))
        kept = f"; log kept up to the failure in {args.out}" if args.out else ""
        if args.summary and partial is not None and partial.summary:
            try:
                _write_json(args.summary, {**partial.summary, "error": str(e)})
            except WriteError as w:
                kept += f"; {w}"
        print(f"error: run failed: {e}{kept}", file=sys.stderr)
        return 1
    close()
    if res.summary.get("summary_error"):  # a section's summary that failed on the run's values
        print(f"error: the run completed but its summary failed: {res.summary['summary_error']}"
              + (f"; log kept in {args.out}" if args.out else ""), file=sys.stderr)
        return 1
    summary = dict(res.summary)
    summary["wall_time_s"] = round(res.wall_time, 4)
    # which engine ran (compiled or python) is kept out of the log, whose bytes must not depend on it
    summary["engine"] = res.meta.get("engine")
    if res.meta.get("engine_reason"):
        summary["engine_reason"] = res.meta["engine_reason"]
    if res.meta.get("events"):
        summary["events"] = res.meta["events"]
    summary.setdefault("outcome", res.meta.get("outcome"))
    if not args.quiet:
        py_blocks = res.meta.get("engine_python_blocks") or {}
        print(format_summary(res.summary, res.wall_time) + f"\n  engine: {res.meta.get('engine')}"
              + (f" ({res.meta['engine_reason']})" if res.meta.get("engine_reason") else "")
              + (f" (Python calls: {', '.join(py_blocks)})" if py_blocks else ""))
        if res.meta.get("events"):
            print(f"  {format_events(res.meta['events'])}")
    if res.meta.get("outcome") == "terminated":  # a block ended the run early, cleanly: exit 0
        print(f"terminated at t = {res.meta['t_end']} s by block {res.meta['terminated_by']!r}: "
              f"{res.meta['terminate_reason']}", file=sys.stderr if args.quiet else sys.stdout)
    if not args.quiet:
        if args.out:
            print(f"log: {args.out}")
    if args.summary:  # after the print: a summary that cannot be written is still shown
        _write_json(args.summary, summary)
    return 0


def format_events(counts: dict) -> str:
    """``events: 11 (ball: 11)``, from ``quadform.events.EventEngine.summary``."""
    per = ", ".join(f"{b}: {n}" for b, n in counts.get("per_block", {}).items())
    return f"events: {counts.get('count', 0)}" + (f" ({per})" if per else "")


def format_summary(summary: dict, wall: float | None = None) -> str:
    """A few human lines: the scenario, each section's ``summary_lines``, the active guards."""
    from .. import sections

    t_end = summary.get("t_end")
    shown = f"{t_end:.6g}" if isinstance(t_end, float) else t_end  # as an error's t= (the JSON keeps every digit)
    lines = [f"scenario {summary.get('scenario')}: t_end = {shown} s, {summary.get('samples')} samples"
             + (f", wall {wall:.2f} s" if wall is not None else "")]
    for sec in sections.with_hook("summary_lines"):
        lines += sec.summary_lines(summary)
    guards = {k: v for k, v in (summary.get("guards") or {}).items() if v}
    for path, g in guards.items():
        short = {k: g[k] for k in ("guards", "active", "form") if k in g} or g
        lines.append(f"  guards of {path}: " + ", ".join(f"{k}={v}" for k, v in short.items()))
    return "\n".join(lines)


def _progress(total: float, enabled: bool) -> tuple[Callable[[float], None] | None, Callable[[], None]]:
    if not enabled:
        return None, lambda: None
    from tqdm import tqdm

    bar = tqdm(total=round(total, 6), unit="s sim", bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} s [{elapsed}<{remaining}]", file=sys.stderr)

    def update(t: float) -> None:
        bar.n = min(round(t, 6), bar.total)
        bar.refresh()

    return update, bar.close


def _write_json(path: str, data: dict) -> None:
    from ..outputs import write_text

    write_text(path, json.dumps(data, indent=2, allow_nan=True) + "\n", "the summary")
