"""Running a sweep: its cases through an executor into the journal, then the table.

``--mcap`` also writes a log per case, ``cases/case_0007.mcap``. An existing ``cases.jsonl`` is
continued only with ``resume`` (cases whose overrides match and whose status is ok are
skipped; failed ones run again).
"""
from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import QuadformError
from .draws import Case, expand
from .errors import SweepRunError
from .executors import dask_results, local_results
from .spec import Sweep, load_sweep
from .table import JOURNAL, MANIFEST, _atomic, read_journal, table_rows, write_table
from .values import _strict


@dataclass
class SweepOutcome:
    out_dir: Path
    n_cases: int
    ran: int
    skipped: int
    failed: int
    wall_s: float
    executor: str
    table: list[dict]
    files: list[Path]


def run_sweep(
    sweep: str | Path | Sweep,
    out_dir: str | Path,
    *,
    workers: int | None = None,
    dask: str | None = None,
    mcap: bool = False,
    resume: bool = False,
    progress: bool = False,
) -> SweepOutcome:
    """Run every case (or, with ``resume``, those not yet ok) and write the table into ``out_dir``."""
    sw = sweep if isinstance(sweep, Sweep) else load_sweep(sweep)
    out = Path(out_dir)
    cases = expand(sw)
    journal = out / JOURNAL
    done = _previous(journal, cases, resume)
    try:
        out.mkdir(parents=True, exist_ok=True)
        if mcap:
            (out / "cases").mkdir(exist_ok=True)
    except OSError as e:
        raise SweepRunError(f"cannot create the output directory {out}: {e}") from None
    width = max(4, len(str(len(cases) - 1)))
    todo = [c for c in cases if c.index not in done]
    tasks = [(sw.scenario, c.overrides, c.index, c.seed, str((out / "cases" / f"case_{c.index:0{width}d}.mcap").resolve()) if mcap else None)
             for c in todo]
    executor = f"dask {dask}" if dask else f"local processes x{workers or os.cpu_count() or 1}"
    results = dask_results(tasks, dask, workers) if dask else local_results(tasks, workers)
    by_case = {c.index: c for c in cases}
    t0 = time.perf_counter()
    ran = failed = 0
    bar = _bar(len(cases), len(cases) - len(todo), progress)
    try:
        with journal.open("a", encoding="utf-8") as jf:
            for r in results:
                c = by_case[r["case"]]
                r.update(overrides=c.overrides, varied=_strict(c.varied))
                jf.write(json.dumps(r, allow_nan=False) + "\n")
                jf.flush()
                os.fsync(jf.fileno())
                ran += 1
                failed += r["status"] != "ok"
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(failed=failed, refresh=False)
    finally:
        if bar is not None:
            bar.close()
        wall = time.perf_counter() - t0
        entries = read_journal(journal)
        rows = [row for c in cases if c.index in entries for row in table_rows(entries[c.index], sw.varied_keys)]
        files = write_table(rows, out)
        _write_manifest(out / MANIFEST, sw, len(cases), ran, len(done), failed, wall, executor)
    return SweepOutcome(out, len(cases), ran, len(done), failed, wall, executor, rows, files)


def _previous(journal: Path, cases: list[Case], resume: bool) -> set[int]:
    """Cases already done (status ok) in an existing journal; checks it is the same sweep."""
    if not journal.exists() or not read_journal(journal):  # nothing finished there yet
        return set()
    if not resume:
        raise QuadformError(f"{journal.parent} already holds a sweep ({JOURNAL}); pass --resume to continue it, or choose another --out")
    _drop_torn_line(journal)
    done = set()
    for k, e in read_journal(journal).items():
        if k >= len(cases) or e.get("overrides") != cases[k].overrides:
            raise QuadformError(f"--resume: {journal} was written by a different sweep (case {k} has other overrides); "
                                "choose another --out")
        if e.get("status") == "ok":
            done.add(k)
    return done


def _drop_torn_line(journal: Path) -> None:
    """Cut a last line without its newline (the sweep was stopped while writing it)."""
    data = journal.read_bytes()
    if data and not data.endswith(b"\n"):
        with journal.open("r+b") as f:
            f.truncate(data.rfind(b"\n") + 1)


def _bar(total: int, initial: int, enabled: bool) -> Any:
    if not enabled:
        return None
    from tqdm import tqdm

    tqdm.monitor_interval = 0  # no monitor thread: the process pool forks after this
    return tqdm(total=total, initial=initial, unit="case", file=sys.stderr, postfix={"failed": 0})


def _write_manifest(path: Path, sw: Sweep, n: int, ran: int, skipped: int, failed: int, wall: float, executor: str) -> None:
    from .. import __version__

    data = {"sweep": str(Path(sw.file).resolve()), "name": sw.name, "scenario": sw.scenario, "seed": sw.seed,
            "n_cases": n, "varied": sw.varied_keys, "group_by": sw.group_keys, "ran": ran, "skipped": skipped,
            "failed": failed, "executor": executor, "wall_s": round(wall, 3),
            "cases_per_s": round(ran / wall, 3) if wall > 0 and ran else None, "quadform_version": __version__}
    _atomic(path, lambda f: f.write(json.dumps(data, indent=2) + "\n"))

