"""The ``quadform falsify`` verb (entry point ``quadform.verbs``): the worst case of a sweep's
random space for the formation's safety margin (``quadform.analysis.falsify``,
``quadform_blocks.margins.safety_margins``)."""
from __future__ import annotations

import argparse
from pathlib import Path

from quadform.cli.args import positive_int as _positive_int

NAME = "falsify"
HELP = "search a sweep's random space for the smallest safety margin"
DESCRIPTION = ("Search the box of a sweep file's uniform/factor random: draws with differential evolution for the "
               "smallest safety margin min over t of (l - r_a, r_c - l) over the followers; write DIR/worst.yaml "
               "(a scenario layer), DIR/worst.mcap (its run) and DIR/falsify.json.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("sweep", metavar="SWEEP.yaml", help="sweep file (its random: draws are the search space)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--maxiter", type=_positive_int, default=10, metavar="N", help="generations (default 10)")
    p.add_argument("--popsize", type=_positive_int, default=5, metavar="N", help="population per searched value (default 5)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="optimiser seed (default 0)")
    p.add_argument("--sensitivity", type=_positive_int, metavar="N", help="also the Sobol' indices of the margin "
                   "from N x (d + 2) runs (N a power of 2): DIR/sensitivity.json")
    p.add_argument("--workers", type=_positive_int, default=1, metavar="N", help="processes (default 1; same result)")


def run(args: argparse.Namespace) -> int:
    import json

    from quadform.analysis.falsify import falsify, sensitivity, write_worst
    from quadform.errors import QuadformError
    from quadform.outputs import check_dir, write_text

    from .margins import safety_margins

    n = args.sensitivity
    if n is not None and (n < 2 or n & (n - 1)):
        raise QuadformError(f"--sensitivity {n}: expected a power of 2 >= 2 (Sobol' indices), e.g. 16 or 64")
    out = check_dir(args.out, "--out")
    res = falsify(args.sweep, margin=safety_margins, maxiter=args.maxiter, popsize=args.popsize, seed=args.seed,
                  workers=args.workers)
    write_worst(res, Path(out), safety_margins)
    per = ", ".join(f"{k} {v:.6g}" for k, v in res.margins.items())
    print(f"falsify {Path(args.sweep).name}: worst margin {res.margin:.6g} m ({per}) after {res.nfev} runs, {res.wall_s:.1f} s"
          + (f"; the run failed: {res.failed}" if res.failed else ""))
    print("worst case: " + " ".join(o for o in res.overrides))
    print(f"wrote {out / 'worst.yaml'}, {out / 'worst.mcap'} (replayed margin {res.replay['margin']:.6g} m), "
          f"{out / 'falsify.json'}")
    if args.sensitivity:
        sens = sensitivity(args.sweep, margin=safety_margins, n=args.sensitivity, seed=args.seed)
        write_text(out / "sensitivity.json", json.dumps(sens, indent=2) + "\n", "the sensitivity")
        print(f"sensitivity of the margin ({sens['runs']} runs, {sens['wall_s']:.1f} s; Sobol' indices, sampled):")
        for name, ix in sens["indices"].items():
            print(f"  {name}: first order {ix['first_order']:.3g}, total {ix['total']:.3g}")
    return 0
