"""``quadform fmu build|inspect|export``: build the FMUs of ``fmus/``, describe an FMU file, export a block."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

NAME = "fmu"
HELP = "build the quadrotor FMUs, inspect an FMU, export a block as an FMU"
DESCRIPTION = ("Build the C FMUs of fmus/ (the quadrotor (1)-(3) and the test models), describe an FMU file, or export "
               "a compiled block of a scenario as a native FMU.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="fmu_command", metavar="{build,inspect,export}", required=True)
    b = sub.add_parser(
        "build", help="compile the FMUs of fmus/ into .fmu files",
        description="Compile every model of fmus/ with the system C compiler into FMI 2 and/or FMI 3 FMUs "
                    "(Model Exchange and Co-Simulation in one file). Unchanged sources are not rebuilt.")
    b.add_argument("--fmi", default="all", metavar="{2,3,all}", help="FMI version(s) to build (default: all)")
    b.add_argument("--out", type=Path, default=None, metavar="DIR", help="output folder (default: $QUADFORM_FMU_DIR, build/fmus in a source checkout, else the user cache)")
    b.add_argument("-q", "--quiet", action="store_true", help="print only the FMU paths")
    b.set_defaults(fmu_run=_build)
    i = sub.add_parser(
        "inspect", help="describe an FMU and suggest a port map",
        description="Print an FMU's FMI version, interfaces, variables (type, causality, variability, initial, unit, "
                    "dimensions, start, flags) and a suggested fmu block with a port map in YAML, with constant "
                    "sources for its inputs, that paste into a scenario.")
    i.add_argument("file", metavar="FILE.fmu", help="the FMU file (or @<model>_fmi<2|3>.fmu)")
    i.add_argument("--scenario", action="store_true",
                   help="print only a complete scenario that runs the FMU (its inputs at their start values)")
    i.set_defaults(fmu_run=_inspect)
    e = sub.add_parser(
        "export", help="export a compiled block, subsystem or scenario as a native FMU",
        description="Compile one block's kernel (numba, llvmlite) and link it with the C FMI wrappers of fmus/ into an "
                    "FMU that needs no Python: ports -> inputs/outputs (vector ports as u[0], u[1], ... in FMI 2, arrays in FMI 3), the kernel's "
                    "float parameters -> parameters, states -> continuous states (initial values: the scenario's at t0, "
                    "as parameters x0.<state>). Co-Simulation integrates with RK4 inside doStep (steps <= cs_step).")
    e.add_argument("scenario", metavar="SCENARIO", help="scenario file (or a shipped scenario's name)")
    e.add_argument("--block", required=True, metavar="PATH",
                   help="the block to export, e.g. f1.ctrl; a subsystem instance (f1: its declared inputs and outputs, "
                        "the inner kernels in evaluation order) or '.' (the whole scenario: no inputs, every block "
                        "output an FMU output)")
    e.add_argument("-o", "--out", required=True, type=Path, metavar="FILE.fmu", help="the FMU to write")
    e.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version (default: 2)")
    e.add_argument("--kind", choices=("me", "cs", "both"), default="both",
                   help="interfaces the FMU declares: Model Exchange, Co-Simulation or both (default)")
    e.add_argument("--cs-step", type=float, default=None, metavar="S",
                   help="Co-Simulation: largest internal RK4 step (default: the scenario's time.step)")
    e.add_argument("--set", action="append", metavar="K=V", help="override a scenario value before exporting (repeatable)")
    e.set_defaults(fmu_run=_export)


def run(args: argparse.Namespace) -> int:
    return args.fmu_run(args)


def _build(args: argparse.Namespace) -> int:
    from ..fmu.build import build_fmus, default_out
    from ..outputs import WriteError, check_dir

    if args.out is not None:
        check_dir(args.out, "--out")
    try:
        paths = build_fmus(args.fmi, args.out)
    except OSError as e:  # a folder that cannot be written, or the disk filled up while writing
        raise WriteError(f"cannot write {e.filename or args.out or default_out()}: {e.strerror or e}") from None
    for p in paths:
        print(p)
    if not args.quiet:
        print(f"{len(paths)} FMU(s) in {args.out or default_out()}", file=sys.stderr)
    return 0


def _inspect(args: argparse.Namespace) -> int:
    from ..fmu.inspect import inspect_text, scenario_yaml

    sys.stdout.write(scenario_yaml(args.file) if args.scenario else inspect_text(args.file))
    return 0


def _export(args: argparse.Namespace) -> int:
    from ..errors import QuadformError
    from ..fmu.export import export_block
    from ..outputs import check_file
    from ..scenario import load_scenario

    check_file(args.out, "-o")
    if args.out.suffix != ".fmu":
        raise QuadformError(f"-o {args.out}: expected a file name ending in .fmu")
    if args.cs_step is not None and not args.cs_step > 0:
        raise QuadformError(f"--cs-step {args.cs_step}: expected a step > 0 s")
    sc = load_scenario(args.scenario, args.set or ())
    path = export_block(sc, args.block, args.out, args.fmi, args.cs_step, args.kind)
    print(path)
    return 0
