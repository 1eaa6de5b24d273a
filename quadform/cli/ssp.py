"""``quadform ssp import|export``: SSP 1.0 archives to scenarios and back (``quadform.ssp``)."""
from __future__ import annotations

import argparse
import sys

NAME = "ssp"
HELP = "import an SSP archive as a scenario, export a scenario of FMUs as an SSP"
DESCRIPTION = ("SSP 1.0 (System Structure and Parameterization): 'import' writes a scenario from an .ssp "
               "(its FMUs beside it; 'quadform run SYSTEM.ssp' runs one directly), 'export' writes an .ssp "
               "of a scenario whose blocks are all FMUs (SSD + SSV + the FMUs).")


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="ssp_command", metavar="{import,export,from-scenario}", required=True)
    i = sub.add_parser("import", help="write a scenario from an .ssp archive",
                       description="Write the scenario of SYSTEM.ssp to -o; the archive's FMUs go to the folder "
                                   "<OUT stem>_fmus/ beside it.")
    i.add_argument("ssp", metavar="SYSTEM.ssp")
    i.add_argument("-o", "--out", required=True, metavar="SCENARIO.yaml")
    i.set_defaults(ssp_run=_import)
    e = sub.add_parser("export", help="write an .ssp archive of a scenario of FMUs",
                       description="Write SYSTEM.ssp: SystemStructure.ssd, resources/parameters.ssv and the FMUs. "
                                   "Every block must be an FMU (ssp_linear blocks between FMUs become connection "
                                   "transformations); subsystems are flattened.")
    e.add_argument("scenario", metavar="SCENARIO")
    e.add_argument("-o", "--out", required=True, metavar="SYSTEM.ssp")
    e.add_argument("--set", action="append", metavar="K=V", help="override a value (repeatable)")
    e.set_defaults(ssp_run=_export)
    f = sub.add_parser("from-scenario", help="export every block of a scenario as an FMU, and the scenario of those FMUs",
                       description="Run 'quadform fmu export' on every block of SCENARIO (an FMU block is copied) "
                                   "into DIR and write DIR/<name>_fmus.yaml (--kind cs: <name>_fmus_cs.yaml) wired "
                                   "like SCENARIO: the input of 'quadform ssp export'.")
    f.add_argument("scenario", metavar="SCENARIO")
    f.add_argument("-o", "--out", required=True, metavar="DIR")
    f.add_argument("--kind", choices=("me", "cs"), default="me", help="the interface the scenario's FMU blocks use (default: me)")
    f.add_argument("--set", action="append", metavar="K=V", help="override a value (repeatable)")
    f.set_defaults(ssp_run=_from_scenario)


def run(args: argparse.Namespace) -> int:
    return args.ssp_run(args)


def _import(args: argparse.Namespace) -> int:
    from ..outputs import check_file
    from ..ssp import import_ssp

    check_file(args.out, "-o", regular=False)
    out = import_ssp(args.ssp, args.out)
    print(f"{out}", file=sys.stdout)
    return 0


def _export(args: argparse.Namespace) -> int:
    from ..ssp import export_ssp

    print(export_ssp(args.scenario, args.out, args.set or ()))
    return 0


def _from_scenario(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..outputs import WriteError
    from ..scenario import load_scenario
    from ..ssp.from_scenario import fmu_scenario

    sc = load_scenario(args.scenario, args.set or ())
    try:
        print(fmu_scenario(sc, Path(args.out), args.kind))
    except OSError as e:  # the output folder cannot be made or written
        raise WriteError(f"cannot write {args.out}: {e.strerror or e}") from None
    return 0
