"""The one engine every study runs on: a Dask client on an embedded local cluster, or on a real one.

``open_engine()`` starts a :class:`distributed.LocalCluster` of worker processes (one thread each: the
simulation is compiled, single-threaded code), ``open_engine(scheduler="tcp://host:8786")`` joins a cluster
started with ``dask scheduler`` / ``dask worker``. The same code runs on a laptop and on a cluster, and a
task whose worker dies is re-run elsewhere by the scheduler. :meth:`Engine.map` is a drop-in for the
built-in ``map`` (ordered results), which scipy's ``differential_evolution(workers=...)`` and the
sensitivity study of ``sava reproduce`` take.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

from sava_ros.errors import StudyError

T = TypeVar("T")
R = TypeVar("R")

#: Seconds to wait for an external scheduler before giving up with a clear error.
CONNECT_TIMEOUT_S = 10.0
#: Dask settings of the local cluster's workers. The nanny's MALLOC_TRIM_THRESHOLD_=65536 (None unsets it,
#: leaving glibc's adaptive threshold) hands every freed record array back to the kernel and costs ~18 %
#: CPU per point here (the runs allocate and free arrays of 0.5 MB and more); the statistical profiler
#: feeds a dashboard the studies do not open. docs/studies.md gives the same settings for `dask worker`.
LOCAL_WORKER_CONFIG: dict[str, Any] = {
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
    "distributed.worker.profile.enabled": False,
}


def default_workers() -> int:
    """One worker process per core the process may use."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


class Engine:
    """A connected Dask client with the two calls the studies need."""

    def __init__(self, client: Any) -> None:
        self.client = client

    @property
    def n_workers(self) -> int:
        return max(1, len(self.client.scheduler_info().get("workers", {})))

    def map(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[R]:
        """``map(fn, items)`` on the cluster: every task is submitted now, results come in the order of
        ``items`` as each is ready (so a caller's progress bar moves)."""
        futures = self.client.map(fn, list(items), pure=False)
        return self._in_order(futures)

    def _in_order(self, futures: list[Any]) -> Iterator[Any]:
        try:
            for future in futures:
                yield future.result()
        finally:
            self.client.cancel(futures)

    def as_completed(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[R]:
        """``fn(item)`` for every item, yielded as each finishes; pending tasks are cancelled if the caller stops."""
        from distributed import as_completed

        futures = self.client.map(fn, list(items), pure=False)
        try:
            for future in as_completed(futures):
                yield future.result()
        finally:
            self.client.cancel(futures)


@contextmanager
def open_engine(
    *, workers: int | None = None, scheduler: str | None = None, connect_timeout: float = CONNECT_TIMEOUT_S
) -> Iterator[Engine]:
    """An engine on ``scheduler`` (an address) or on a local cluster of ``workers`` processes (default: one
    per core); the local cluster and its processes are gone when the block ends."""
    import dask
    from distributed import Client, LocalCluster

    if workers is not None and scheduler is not None:
        raise StudyError("give either a number of local workers or a scheduler address, not both")
    if workers is not None and workers < 1:
        raise StudyError(f"the number of workers must be >= 1, got {workers}")
    cluster = None
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=connect_timeout)
        except (OSError, TimeoutError, ValueError) as err:
            raise StudyError(
                f"cannot reach the Dask scheduler at {scheduler!r} ({err}); start one with `dask scheduler` "
                "and check the address it prints"
            ) from err
    else:
        with dask.config.set(LOCAL_WORKER_CONFIG):  # read when the nannies start (and reused on restarts)
            cluster = LocalCluster(
                n_workers=workers or default_workers(),
                threads_per_worker=1,
                processes=True,
                dashboard_address=":0",  # a free port: several studies (and users) may share a machine
                # A worker's heartbeat racing the scheduler's shutdown logs a traceback at ERROR level;
                # task errors reach the caller as exceptions, so the workers' logs are not needed.
                silence_logs=logging.CRITICAL,
            )
        client = Client(cluster)
    try:
        yield Engine(client)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
