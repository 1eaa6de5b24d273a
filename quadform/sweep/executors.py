"""Where the cases run: local processes or a Dask cluster; both yield ``run_case`` results.

Executors: local processes (``concurrent.futures.ProcessPoolExecutor``, default all cores,
``--workers N``) or Dask (``--dask tcp://host:8786``, or ``--dask local`` for a LocalCluster of
``--workers`` (default 2) single-threaded worker processes on 127.0.0.1); the scenario and output
paths must be visible to the workers, which need quadform installed. Every case runs
``run_case`` -- a plain top-level function -- so results are the same whichever runs them.
"""
from __future__ import annotations

import os
import time
import warnings
from collections import deque
from collections.abc import Iterator, Sequence
from typing import Any

from .errors import SweepRunError
from .values import _one_line
from .worker import _failure, run_case

Task = tuple  # (scenario, overrides, case, seed, mcap)


def local_results(tasks: Sequence[Task], workers: int | None = None) -> Iterator[dict]:
    """Run tasks in local processes, yielding results as they finish (at most 2 per worker queued).

    A worker process that dies (e.g. a crash in an FMU) fails the cases it and its siblings were
    running ("--resume" runs them again); the remaining cases go to a fresh pool.
    """
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    n = workers or os.cpu_count() or 1
    pending = deque(tasks)
    while pending:
        pool = ProcessPoolExecutor(max_workers=n)
        inflight: dict[Any, Task] = {}
        broken = False
        try:
            while (pending or inflight) and not broken:
                while pending and len(inflight) < 2 * n:
                    t = pending.popleft()
                    inflight[pool.submit(run_case, *t)] = t
                done, _ = wait(inflight, return_when=FIRST_COMPLETED)
                for f in done:
                    t = inflight.pop(f)
                    try:
                        yield f.result()
                    except BrokenProcessPool:
                        broken = True
                        yield _failure(t, "worker process died while running this or a concurrent case (BrokenProcessPool)")
                    except Exception as e:
                        yield _failure(t, f"{type(e).__name__}: {_one_line(e)}")
            for f, t in inflight.items():  # a broken pool fails what it still held
                yield _failure(t, "worker process died while running this or a concurrent case (BrokenProcessPool)")
        finally:
            pool.shutdown(wait=not broken, cancel_futures=True)


def dask_results(tasks: Sequence[Task], address: str, workers: int | None = None) -> Iterator[dict]:
    """Run tasks on a Dask cluster (``address`` = ``tcp://host:port`` or ``local``).

    Connects (or starts the local cluster) at once -- SweepRunError if that fails -- and
    returns an iterator over the results as they finish.
    """
    client, cluster = _dask_connect(address, workers)
    return _dask_iter(tasks, client, cluster)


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
                                                   dashboard_address=None, host="127.0.0.1")
            return distributed.Client(cluster), cluster
        return distributed.Client(address, timeout="10s"), None
    except (OSError, TimeoutError, ValueError) as e:
        if cluster is not None:
            cluster.close()
        raise SweepRunError(f"cannot connect to the Dask scheduler {address!r}: {_one_line(e)}") from None


def _dask_iter(tasks: Sequence[Task], client: Any, cluster: Any) -> Iterator[dict]:
    import distributed

    try:
        token = f"{os.getpid()}-{time.time_ns()}"
        futures = {client.submit(run_case, *t, pure=False, key=f"quadform-case-{t[2]}-{token}"): t for t in tasks}
        for f in distributed.as_completed(futures):
            t = futures[f]
            try:
                yield f.result()
            except Exception as e:  # KilledWorker, a lost connection, ...
                yield _failure(t, f"{type(e).__name__}: {_one_line(e)}")
            f.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()

