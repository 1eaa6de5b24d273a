"""Running a sweep: its cases through an executor into the journal, then the table.

Cases are drawn one by one as the executor takes them (``case_at``; the draw of a constrained
case loads the scenario, ~17 ms), so the first case starts at once whatever the sweep's size.
Case 0 is drawn before anything runs: a sweep file whose draws cannot satisfy its constraints is
bad input (exit 2). A later case that cannot be drawn (no draw in ``max_tries`` satisfies the
constraints, a grid point that violates one) is recorded as a failed case with that
``SweepError`` message, and the sweep goes on.

``--mcap`` also writes a log per case, ``cases/case_0007.mcap``. An existing ``cases.jsonl`` is
continued only with ``resume``: cases whose status is ok are skipped, failed and missing ones
run (again). The journal must be this sweep's: every entry's seed and set/grid/zip overrides,
and the drawn overrides of the first and the last case done, are checked before anything runs.
However the sweep ends (Ctrl-C included, twice), the workers are stopped and the table written.
"""
from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import QuadformError
from .draws import Case, _deterministic, case_at, seed_of
from .errors import SweepError, SweepRunError
from .executors import dask_results, local_results
from .interrupts import held_interrupts
from .spec import Sweep, load_sweep
from .table import JOURNAL, MANIFEST, _atomic, read_journal, table_rows, write_table
from .values import _one_line, _strict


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
    n = sw.n_cases
    first = case_at(sw, 0)  # eagerly: a draw the sweep file makes impossible is bad input, before anything runs
    journal = out / JOURNAL
    done = _previous(journal, sw, first, resume)
    try:
        out.mkdir(parents=True, exist_ok=True)
        if mcap:
            (out / "cases").mkdir(exist_ok=True)
    except OSError as e:
        raise SweepRunError(f"cannot create the output directory {out}: {e}") from None
    width = max(4, len(str(n - 1)))
    running: dict[int, Case] = {}  # cases handed to the executor, until their result is in the journal

    def items() -> Iterator[tuple | dict]:
        for k in range(n):
            if k in done:
                continue
            try:
                c = first if k == 0 else case_at(sw, k)
            except QuadformError as e:  # e.g. no draw in max_tries satisfies the constraints: this case fails
                yield _undrawn(sw, k, e)
                continue
            running[k] = c
            yield (sw.scenario, c.overrides, k, c.seed, str((out / "cases" / f"case_{k:0{width}d}.mcap").resolve()) if mcap else None,
                   sw.solo)

    executor = f"dask {dask}" if dask else f"local processes x{workers or os.cpu_count() or 1}"
    results = dask_results(items(), dask, workers) if dask else local_results(items(), workers)
    t0 = time.perf_counter()
    ran = failed = 0
    bar = _bar(n, len(done), progress)
    try:
        with journal.open("a", encoding="utf-8") as jf:
            for r in results:
                c = running.pop(r["case"], None)
                if c is not None:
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
        with held_interrupts():  # a second Ctrl-C (or a case's own) waits for the table
            results.close()  # stops the workers, whatever stopped the loop
            if bar is not None:
                bar.close()
            wall = time.perf_counter() - t0
            entries = read_journal(journal)
            rows = [row for k in sorted(entries) if k < n for row in table_rows(entries[k], sw.varied_keys)]
            files = write_table(rows, out)
            _write_manifest(out / MANIFEST, sw, n, ran, len(done), failed, wall, executor)
    return SweepOutcome(out, n, ran, len(done), failed, wall, executor, rows, files)


def _undrawn(sw: Sweep, k: int, e: QuadformError) -> dict:
    """The journal entry of a case that could not be drawn: failed, with its set/grid/zip overrides."""
    seed = seed_of(sw, k)
    varied, det = _deterministic(sw, k, seed)
    reason = e.reason if isinstance(e, SweepError) else _one_line(e)
    return {"case": k, "seed": seed, "status": "failed", "error": f"{type(e).__name__}: {reason}", "tables": {}, "metrics": {},
            "mcap": None, "wall_s": None, "overrides": det, "varied": _strict(varied)}


def _previous(journal: Path, sw: Sweep, first: Case, resume: bool) -> set[int]:
    """Cases already done (status ok) in an existing journal; checks it is the same sweep.

    Without drawing every case: each entry's seed and set/grid/zip overrides must be this
    sweep's, and the full overrides (with the draws) of the first and the last entry done.
    """
    if not journal.exists() or not read_journal(journal):  # nothing finished there yet
        return set()
    if not resume:
        raise QuadformError(f"{journal.parent} already holds a sweep ({JOURNAL}); pass --resume to continue it, or choose another --out")
    _drop_torn_line(journal)
    entries = read_journal(journal)

    def differs(k: int) -> QuadformError:
        return QuadformError(f"--resume: {journal} was written by a different sweep (case {k} has other overrides); choose another --out")

    for k, e in entries.items():
        if not 0 <= k < sw.n_cases or e.get("seed") != seed_of(sw, k):
            raise differs(k)
        det = _deterministic(sw, k, e["seed"])[1]
        if e.get("overrides", [])[:len(det)] != det:
            raise differs(k)
    done = sorted(k for k, e in entries.items() if e.get("status") == "ok")
    for k in {*done[:1], *done[-1:]}:
        if entries[k].get("overrides") != (first if k == 0 else case_at(sw, k)).overrides:
            raise differs(k)
    return set(done)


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

