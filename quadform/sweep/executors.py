"""Where the cases run: local processes or a Dask cluster; both yield ``run_case`` results.

Executors: local processes (``quadform.sweep.pool``: one case per process at a time, default all cores,
``--workers N``) or Dask (``--dask tcp://host:8786``, or ``--dask local`` for a LocalCluster of
``--workers`` (default 2) single-threaded worker processes on 127.0.0.1); the scenario and output
paths must be visible to the workers, which need quadform installed. Every case runs
``run_case`` -- a plain top-level function -- so results are the same whichever runs them.
Both pull the cases lazily. A process that dies fails its own case only: locally at once
(``worker died (signal SIGSEGV)``), on Dask after its retries on other workers (``worker died
(KilledWorker: ...)``; the workers of ``--dask local`` take one case at a time, a remote
cluster's may hold more, which then fail with it).
"""
from __future__ import annotations

import itertools
import os
import re
import time
import warnings
from collections import deque
from collections.abc import Iterable, Iterator
from typing import Any

from .errors import SweepRunError
from .values import _one_line
from .worker import _failure, run_case

Task = tuple  # (scenario, overrides, case, seed, mcap)
#: the Dask resource of the workers of ``--dask local``: one case at a time per worker process
SLOT = "quadform-case"


def local_results(items: Iterable[Task | dict], workers: int | None = None) -> Iterator[dict]:
    """Run tasks in local processes (``quadform.sweep.pool``), yielding results as they finish.

    ``items`` is pulled lazily; an item that is a dict is a result already (a case that could
    not be drawn) and is passed through. A worker process that dies (a crash in an FMU,
    ``os._exit`` in a block) fails only the case it was running, recorded as ``worker died
    (signal SIGSEGV)`` or ``worker died (exit code N)``; a new process runs the rest.
    """
    from .pool import WorkerPool

    done: deque[dict] = deque()
    for task, result, died in WorkerPool(workers or os.cpu_count() or 1, run_case).results(_tasks_only(items, done)):
        yield from _drain(done)
        yield result if died is None else _failure(task, died)
    yield from _drain(done)


def _tasks_only(items: Iterable[Task | dict], done: deque[dict]) -> Iterator[Task]:
    for item in items:
        if isinstance(item, dict):
            done.append(item)
        else:
            yield item


def _drain(done: deque[dict]) -> Iterator[dict]:
    while done:
        yield done.popleft()


def dask_results(items: Iterable[Task | dict], address: str, workers: int | None = None) -> Iterator[dict]:
    """Run tasks on a Dask cluster (``address`` = ``tcp://host:port`` or ``local``).

    Connects (or starts the local cluster) at once -- SweepRunError if that fails -- and
    returns an iterator over the results as they finish; ``items`` is pulled lazily (about two
    tasks per worker thread are queued on the cluster), a dict item is passed through.
    """
    client, cluster = _dask_connect(address, workers)
    return _dask_iter(items, client, cluster)


def _dask_connect(address: str, workers: int | None) -> tuple[Any, Any]:
    try:
        import distributed
    except ImportError:
        raise SweepRunError("--dask needs the 'distributed' package: pip install 'dask[distributed]'") from None
    cluster = None
    try:
        if address == "local":
            with warnings.catch_warnings():  # its HTTP server (/health) moves off a busy 8787 with a warning
                warnings.filterwarnings("ignore", message="Port .* is already in use")
                cluster = distributed.LocalCluster(n_workers=workers or 2, threads_per_worker=1, processes=True,
                                                   dashboard_address=None, host="127.0.0.1",
                                                   resources={SLOT: 1})
            return distributed.Client(cluster), cluster
        return distributed.Client(address, timeout="10s"), None
    except (OSError, TimeoutError, ValueError) as e:
        if cluster is not None:
            cluster.close()
        raise SweepRunError(f"cannot connect to the Dask scheduler {address!r}: {_one_line(e)}") from None


def _dask_iter(items: Iterable[Task | dict], client: Any, cluster: Any) -> Iterator[dict]:
    import distributed

    try:
        token = f"{os.getpid()}-{time.time_ns()}"
        done: deque[dict] = deque()
        tasks = _tasks_only(items, done)
        futures: dict[Any, Task] = {}
        slot = {SLOT: 1} if cluster is not None else None  # our own cluster: one case per worker at a time

        def submit(n: int) -> None:
            for t in itertools.islice(tasks, n):
                f = client.submit(run_case, *t, pure=False, key=f"quadform-case-{t[2]}-{token}", resources=slot)
                futures[f] = t
                queue.add(f)

        queue = distributed.as_completed()
        threads = max(1, sum(client.nthreads().values()))
        submit(threads if slot else 2 * threads)
        yield from _drain(done)
        for f in queue:
            t = futures.pop(f)
            try:
                yield f.result()
            except Exception as e:  # KilledWorker, a lost connection, ...
                yield _failure(t, _dask_error(e))
            f.release()
            submit(1)
            yield from _drain(done)
        yield from _drain(done)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _dask_error(e: Exception) -> str:
    """A task's exception in one line; Dask's KilledWorker as ``worker died (KilledWorker: ...)``."""
    if type(e).__name__ == "KilledWorker":
        m = re.search(r"on (\d+) different workers", str(e))
        return f"worker died (KilledWorker: {m.group(1) + ' Dask workers' if m else 'the Dask workers'} died while running this case)"
    return f"{type(e).__name__}: {_one_line(e)}"
