"""Parameter sweeps and Monte Carlo studies over one scenario (``quadform sweep``).

A sweep file names a base scenario and what varies (``spec``: the format); its cases are the
grid x zip x random draws, each with its own seed (``draws``); every case runs ``run_case``
(``worker``) in local processes or on Dask (``executors``); results go into a journal and a
table (``table``) from which ``report`` aggregates. ``run_sweep`` (``runner``) does it all.
Domain packages add their rows and figures through section hooks (``quadform.plugins.Section``).
"""
from __future__ import annotations

from .draws import Case, case_at, case_seed, draw_case, expand
from .errors import SweepError, SweepRunError
from .executors import dask_results, local_results
from .report import sweep_report, write_sweep_plot
from .runner import SweepOutcome, run_sweep
from .spec import Constraint, Dist, Sweep, load_sweep
from .table import columns, read_journal, read_table, table_rows, write_table
from .values import _strict, format_value  # noqa: F401  (_strict: JSON-able with non-finite as None)
from .worker import run_case

__all__ = [
    "Case", "Constraint", "Dist", "Sweep", "SweepError", "SweepOutcome", "SweepRunError", "case_at", "case_seed",
    "columns", "dask_results", "draw_case", "expand", "format_value", "load_sweep", "local_results", "read_journal",
    "read_table", "run_case", "run_sweep", "sweep_report", "table_rows", "write_sweep_plot", "write_table",
]
