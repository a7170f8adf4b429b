"""The Dask cluster a sweep runs on: a ``LocalCluster`` by default, or any by address.

The local cluster has ``workers`` processes of one thread each, started by a nanny (which
restarts a worker that dies) with the compiled engine and BLAS held to one thread
(``NUMBA_NUM_THREADS``, ``OMP_NUM_THREADS`` … = 1). Workers of an existing cluster should be
started the same way (``dask worker ADDRESS --nthreads 1``); :func:`~swarmfield.sweep.task.
run_one` sets numba's threads to one in any case.

A task whose worker dies is run again elsewhere; one that has been on
``distributed.scheduler.allowed-failures`` + 1 dying workers is given up
(:class:`distributed.KilledWorker`) and becomes an ``error`` row. The local scheduler hands a
worker one task per thread at a time (``worker-saturation`` = 1), so a dying worker counts
against its own run only; give an existing scheduler the same setting
(``DASK_DISTRIBUTED__SCHEDULER__WORKER_SATURATION=1.0 dask scheduler``).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from swarmfield.scenario.load import ScenarioError

#: The environment of local workers: one thread for every numeric library.
SINGLE_THREAD_ENV = {
    "NUMBA_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}


def default_workers() -> int:
    """One worker per CPU this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


@contextmanager
def connect(
    scheduler: str | None = None,
    workers: int | None = None,
    *,
    dashboard: bool = True,
    allowed_failures: int | None = None,
    timeout_s: float = 30.0,
) -> Iterator[Any]:
    """A :class:`distributed.Client`: to the scheduler at ``scheduler`` (an address such as
    ``tcp://10.0.0.5:8786``, or a scheduler file ``*.json``), or to a new ``LocalCluster`` of
    ``workers`` single-threaded processes (default: one per CPU).

    ``allowed_failures`` (local cluster only) sets how many dying workers a task survives.
    Raises :class:`ScenarioError` for an address that cannot be reached.
    """
    import dask
    from distributed import Client, LocalCluster

    if scheduler is not None:
        if workers is not None:
            raise ScenarioError("--workers: starts a local cluster; not with --scheduler")
        if allowed_failures is not None:
            raise ScenarioError("allowed_failures: set it on the scheduler of an existing cluster")
        kwargs: dict[str, Any] = {"timeout": f"{timeout_s}s"}
        if scheduler.endswith(".json"):
            kwargs["scheduler_file"] = scheduler
        else:
            kwargs["address"] = scheduler
        try:
            client = Client(**kwargs)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ScenarioError(
                f"--scheduler {scheduler}: cannot connect ({' '.join(str(exc).split())})"
            ) from None
        try:
            yield client
        finally:
            client.close()
        return
    n = default_workers() if workers is None else workers
    if n < 1:
        raise ScenarioError(f"--workers {n}: must be >= 1")
    # One task per worker thread at a time: a worker that dies takes only its own run with it
    # (tasks queued on it would count a death too, and could end as KilledWorker themselves).
    config: dict[str, Any] = {"distributed.scheduler.worker-saturation": 1.0}
    if allowed_failures is not None:
        config["distributed.scheduler.allowed-failures"] = int(allowed_failures)
    with dask.config.set(config):
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":8787" if dashboard else None,
            silence_logs=logging.ERROR,
            env=dict(SINGLE_THREAD_ENV),
        )
    try:
        with Client(cluster) as client:
            yield client
    finally:
        cluster.close()


def dashboard_link(client: Any) -> str | None:
    """The address of the cluster's dashboard (None when it has none)."""
    try:
        link = client.dashboard_link
    except Exception:  # no dashboard service (bokeh missing, or disabled)
        return None
    return str(link) if link else None


def thread_count(client: Any) -> int:
    """Worker threads of the cluster now (at least 1)."""
    try:
        return max(1, sum(client.nthreads().values()))
    except Exception:
        return 1
