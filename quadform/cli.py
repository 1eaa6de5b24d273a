"""``quadform <verb>``: run, validate, graph, blocks, schema (+ fmu, replay, report, sweep).

Exit codes: 0 success; 2 bad input (one line ``error: ...`` on stderr, no traceback);
1 a run that failed while running (the log, if any, is kept up to the failure).
"""
from __future__ import annotations

import argparse
import importlib
import json
import sys
from pathlib import Path
from typing import Any, Callable, Sequence

from .errors import QuadformError, SimulationError

# verbs that live in their own modules: module path -> ``register(subparsers)``
_PLUGIN_VERBS = ("quadform.fmu.cli", "quadform.mcaplog.cli", "quadform.report", "quadform.sweep")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2
        print(f"error: {self.prog}: {message}", file=sys.stderr)
        raise SystemExit(2)


def _progress(total: float, enabled: bool) -> tuple[Callable[[float], None] | None, Callable[[], None]]:
    if not enabled:
        return None, lambda: None
    from tqdm import tqdm

    bar = tqdm(total=round(total, 6), unit="s sim", bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} s [{elapsed}<{remaining}]", file=sys.stderr)

    def update(t: float) -> None:
        bar.n = min(round(t, 6), bar.total)
        bar.refresh()

    return update, bar.close


def format_summary(summary: dict, wall: float | None = None) -> str:
    """A few human lines: the scenario, and one row per follower."""
    lines = [f"scenario {summary.get('scenario')}: t_end = {summary.get('t_end')} s, {summary.get('samples')} samples"
             + (f", wall {wall:.2f} s" if wall is not None else "")]
    followers = summary.get("followers") or {}
    if followers:
        lines.append(f"  {'follower':<10} {'rms_e1_ss':>10} {'rms_e1':>8} {'l_min':>7} {'l_max':>7} {'safe':>5} {'rms_tau':>8} {'tilt°':>6} {'sat s':>6}")
        for name, m in followers.items():
            lines.append(f"  {name:<10} {m.get('rms_e1_ss', float('nan')):>10.4f} {m.get('rms_e1', float('nan')):>8.4f} "
                         f"{m.get('l_min', float('nan')):>7.3f} {m.get('l_max', float('nan')):>7.3f} {str(m.get('safe')):>5} "
                         f"{m.get('rms_tau', float('nan')):>8.4f} {m.get('max_tilt_deg', float('nan')):>6.1f} {m.get('thrust_saturated_s', float('nan')):>6.3f}")
    guards = {k: v for k, v in (summary.get("guards") or {}).items() if v}
    for path, g in guards.items():
        short = {k: g[k] for k in ("guards", "active", "form") if k in g} or g
        lines.append(f"  guards of {path}: " + ", ".join(f"{k}={v}" for k, v in short.items()))
    return "\n".join(lines)


def _cmd_run(args: argparse.Namespace) -> int:
    from .scenario import load_scenario, run

    sc = load_scenario(args.scenario, args.set or ())
    sinks: list[Any] = []
    if args.live:
        from .mcaplog.live import LiveSink

        sinks.append(LiveSink(port=args.live_port, realtime=not args.fast))
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    show = not args.quiet and sys.stderr.isatty()
    progress, close = _progress(sc.options.t_stop - sc.options.t_start, show)
    try:
        res = run(sc, out=args.out, sinks=sinks, progress=progress)
    except SimulationError as e:
        close()
        partial = getattr(e, "result", None)
        if args.summary and partial is not None and partial.summary:
            _write_json(args.summary, {**partial.summary, "error": str(e)})
        kept = f"; log kept up to the failure in {args.out}" if args.out else ""
        print(f"error: run failed: {e}{kept}", file=sys.stderr)
        return 1
    close()
    summary = dict(res.summary)
    summary["wall_time_s"] = round(res.wall_time, 4)
    # which engine ran (compiled or python) is kept out of the log, whose bytes must not depend on it
    summary["engine"] = res.meta.get("engine")
    if res.meta.get("engine_reason"):
        summary["engine_reason"] = res.meta["engine_reason"]
    if args.summary:
        _write_json(args.summary, summary)
    if not args.quiet:
        print(format_summary(res.summary, res.wall_time) + f"\n  engine: {res.meta.get('engine')}"
              + (f" ({res.meta['engine_reason']})" if res.meta.get("engine_reason") else ""))
        if args.out:
            print(f"log: {args.out}")
    return 0


def _write_json(path: str, data: dict) -> None:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(data, indent=2, allow_nan=True) + "\n")


def _cmd_validate(args: argparse.Namespace) -> int:
    from .scenario import load_scenario

    sc = load_scenario(args.scenario, args.set or ())
    n_states = sum(b.n_states for _, b in sc.built.blocks)
    print(f"{args.scenario}: ok ({len(sc.built.blocks)} blocks, {len(sc.built.drivers)} connections, "
          f"{n_states} states, {sc.options.n_steps} steps of {sc.options.dt} s)")
    return 0


def _cmd_graph(args: argparse.Namespace) -> int:
    from .graph import draw
    from .scenario import load_scenario

    sc = load_scenario(args.scenario, args.set or ())
    out = Path(args.output)
    if out.suffix.lower() not in (".svg", ".png", ".pdf"):
        raise QuadformError(f"graph: output {args.output!r} must end in .svg, .png or .pdf")
    draw(sc, out)
    print(f"wrote {out}")
    return 0


def _cmd_blocks(args: argparse.Namespace) -> int:
    from .blocktypes import known, resolve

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


def _cmd_schema(args: argparse.Namespace) -> int:
    from .formats import scenario_schema

    print(json.dumps(scenario_schema(), indent=2))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="quadform", description=__doc__.split("\n\n")[0])
    parser.add_argument("--version", action="version", version=_version())
    sub = parser.add_subparsers(dest="verb", metavar="<verb>", parser_class=_Parser)
    sub.required = True

    p = sub.add_parser("run", help="run a scenario", description="Run a scenario file and print a short summary.")
    p.add_argument("scenario", help="scenario YAML file")
    p.add_argument("--out", metavar="RUN.mcap", help="write an MCAP log of the run (Foxglove, quadform replay)")
    p.add_argument("--summary", metavar="SUMMARY.json", help="write the summary metrics as JSON")
    p.add_argument("--set", action="append", metavar="K=V", help="override a value, e.g. f1.ctrl.k1_bar=5 or time.stop=5 (repeatable)")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary print")
    p.add_argument("--live", action="store_true", help="serve the run live over the Foxglove WebSocket protocol on 127.0.0.1")
    p.add_argument("--live-port", type=int, default=8765, help="port for --live (default 8765)")
    p.add_argument("--fast", action="store_true", help="with --live: as fast as possible instead of real time")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("validate", help="check a scenario without running it", description="Load and build a scenario; report the first error.")
    p.add_argument("scenario")
    p.add_argument("--set", action="append", metavar="K=V", help="override a value (repeatable)")
    p.set_defaults(func=_cmd_validate)

    p = sub.add_parser("graph", help="draw the block diagram", description="Draw a scenario's block diagram as SVG, PNG or PDF.")
    p.add_argument("scenario")
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="output file (.svg, .png or .pdf)")
    p.add_argument("--set", action="append", metavar="K=V", help="override a value (repeatable)")
    p.set_defaults(func=_cmd_graph)

    p = sub.add_parser("blocks", help="list block types", description="List the registered block types, or one type's parameters.")
    p.add_argument("type", nargs="?", help="show this type's parameters")
    p.set_defaults(func=_cmd_blocks)

    p = sub.add_parser("schema", help="print the scenario JSON Schema", description="Print the JSON Schema of scenario files (for editors).")
    p.set_defaults(func=_cmd_schema)

    for module in _PLUGIN_VERBS:
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as e:  # an optional verb that is not there; a broken one raises
            if e.name != module:
                raise
            continue
        mod.register(sub)
    return parser


def _version() -> str:
    from . import __version__

    return f"quadform {__version__}"


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except SimulationError as e:
        print(f"error: run failed: {e}", file=sys.stderr)
        return 1
    except QuadformError as e:
        print(f"error: {' '.join(str(e).split())}", file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 1
    except BrokenPipeError:
        return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
