"""``quadform sweep SWEEP.yaml``: run a parameter sweep or Monte Carlo study (``quadform.sweep``)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .args import positive_int as _positive_int

NAME = "sweep"
HELP = "run a parameter sweep or Monte Carlo study"
DESCRIPTION = ("Run every case of a sweep file (grid / zip / random draws over a base scenario) and write a table of "
               "summary metrics per case (and per entity that the scenario's sections report). Exit 0 when the sweep "
               "ran (failed cases are in the table), 2 on bad input, 1 if the sweep could not run.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("sweep", metavar="SWEEP.yaml", help="sweep file (quadform schema --sweep prints its JSON Schema); or a shipped sweep's name")
    p.add_argument("--workers", type=_positive_int, metavar="N", help="worker processes (default: all cores; with --dask local: 2)")
    p.add_argument("--dask", metavar="ADDRESS|local", help="run on a Dask scheduler (tcp://host:8786) or a local Dask cluster on 127.0.0.1")
    p.add_argument("--out", metavar="DIR", help="output directory (default: sweeps/<sweep name>)")
    p.add_argument("--mcap", action="store_true", help="also write an MCAP log per case: DIR/cases/case_0007.mcap")
    p.add_argument("--report", action="store_true", help="print aggregated figures and write a plot into DIR")
    p.add_argument("--resume", action="store_true", help="continue the sweep in DIR: skip cases already done (status ok)")


def run(args: argparse.Namespace) -> int:
    from ..outputs import WriteError, check_dir
    from ..sweep import load_sweep, run_sweep, sweep_report, write_sweep_plot

    sw = load_sweep(args.sweep)
    out = Path(args.out) if args.out else Path("sweeps") / sw.name
    check_dir(out, "--out")  # before any case runs
    if args.mcap:
        check_dir(out / "cases", "--out")
    try:
        res = run_sweep(sw, out, workers=args.workers, dask=args.dask, mcap=args.mcap, resume=args.resume,
                        progress=sys.stderr.isatty())
    except OSError as e:  # the table, a case's log: the disk filled up while writing (exit 1)
        if e.filename is None:
            raise
        raise WriteError(f"cannot write {e.filename}: {e.strerror or e}") from None
    rate = f", {res.ran / res.wall_s:.3g} cases/s" if res.ran and res.wall_s > 0 else ""
    print(f"sweep {sw.name}: {res.n_cases} cases: ran {res.ran} ({res.ran - res.failed} ok, {res.failed} failed), "
          f"skipped {res.skipped} already done; {res.wall_s:.2f} s{rate} on {res.executor}")
    print("table: " + ", ".join(str(f) for f in res.files))
    if args.report:
        print(sweep_report(res.table, sw.group_keys))
        plot = write_sweep_plot(res.table, out, sw.group_keys)
        if plot is not None:
            print(f"plot: {plot}")
    return 0
