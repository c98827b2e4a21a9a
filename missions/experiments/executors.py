"""Where an experiment's runs execute: local processes, or a Dask cluster.

Both are a :class:`concurrent.futures.Executor` (Dask's through
``Client.get_executor``), so the runner has one code path: submit a run, collect it
when it finishes. Every worker runs one run at a time on one thread; a run's result
depends only on its resolved config, so the executor never changes the numbers.

Dask is optional (``pip install 'uavsense[dask]'``). A remote scheduler's workers
need this package installed and the experiment folder on a filesystem they share
with the client (a run writes its own folder).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
from collections.abc import Iterator
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Any

from missions.config import MissionError
from missions.signals import StopSignals

__all__ = ["QUIET_WORKERS", "Pool", "open_pool", "worker_stop"]


_worker_stop: StopSignals | None = None


def worker_stop() -> StopSignals | None:
    """The stop request of this local worker (None outside one: a Dask worker's runs
    are cancelled, not signalled)."""
    return _worker_stop


def _worker_init() -> None:
    """A local worker has a stop request of its own, not its parent's: the SIGINT the
    parent sends it (:meth:`Pool.interrupt`) is honoured after the step in progress,
    and the run still writes its summary. A KeyboardInterrupt raised wherever the
    worker happens to be would be lost when it lands in a garbage collector's
    callback (seen: a weak set's, in a worker forked from a process full of Dask's
    objects). Numerical libraries get one thread (one run per core)."""
    global _worker_stop
    _worker_stop = StopSignals()
    _worker_stop.install()
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"


@dataclass
class Pool:
    """An open executor and what the runner needs to know about it.

    Attributes
    ----------
    executor : Executor
    workers : int
        Runs it executes at once (the runner keeps that many in flight).
    kind : str
        ``"local"`` or ``"dask"`` (for messages).
    address : str
        The Dask scheduler's address ("" for local processes).
    """

    executor: Executor
    workers: int
    kind: str
    address: str = ""
    _client: Any = field(default=None, repr=False)

    def interrupt(self) -> None:
        """Stop the runs in flight soon: local workers get SIGINT (their runs still
        write their summaries); Dask's futures are cancelled."""
        if self._client is not None:
            self.executor.shutdown(wait=False)  # Dask's executor: cancels what is left
            return
        for worker in multiprocessing.active_children():
            if worker.pid is not None:
                os.kill(worker.pid, signal.SIGINT)


QUIET_WORKERS: dict[str, Any] = {
    # Dask's nannies set MALLOC_TRIM_THRESHOLD_ in their workers, which freezes glibc's
    # mmap threshold at 128 KiB: every map-sized temporary of numpy is then mapped and
    # unmapped afresh, and a team run takes twice as long. Unset.
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
    # A worker samples its task's stack every 10 ms (its profiler), and it and its
    # nanny poll the process's memory every 100 ms, the system every 500 ms, the event
    # loop every 20 ms: in the worker process, on the task's GIL, and on a machine
    # whose every core runs a task. A run's decision loop took 11-25 % longer than in
    # a local process (table2 --seeds 1 on 2 workers, alternated); with the profiler
    # off and the monitors at 1-5 s, 1-4 % (each half of it alone). Nothing of ours
    # reads them.
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",  # the nanny's too
}
"""The Dask settings of ``--dask local``'s workers (put them in your own workers'
configuration for the same speed)."""


def _dask() -> Any:
    try:
        import distributed
    except ImportError:
        raise MissionError(
            "--dask/--scheduler need Dask: pip install 'uavsense[dask]' "
            "(or run on local processes without them)"
        ) from None
    return distributed


@contextlib.contextmanager
def _dask_pool(workers: int | None, scheduler: str) -> Iterator[Pool]:
    distributed = _dask()
    cluster = None
    if scheduler == "local":
        import dask

        with dask.config.set(QUIET_WORKERS):
            cluster = distributed.LocalCluster(
                n_workers=workers or os.cpu_count() or 1,
                threads_per_worker=1,
                processes=True,
                # Its HTTP server starts anyway: on loopback and a free port, so that a
                # second cluster (or anything on the default 8787) never collides.
                dashboard_address="127.0.0.1:0",
                silence_logs=40,  # logging.ERROR: the CLI's output stays ours
            )
        address = cluster.scheduler_address
    else:
        address = scheduler
    try:
        client = distributed.Client(cluster if cluster is not None else address, timeout=30)
    except OSError as exc:
        if cluster is not None:
            cluster.close()
        raise MissionError(
            f"--scheduler {scheduler}: cannot reach a Dask scheduler there ({exc}); "
            "start one with 'dask scheduler' or use --dask local"
        ) from None
    try:
        threads = sum(client.nthreads().values()) or 1
        executor = client.get_executor(pure=False)
        yield Pool(executor, threads, "dask", address, client)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


@contextlib.contextmanager
def open_pool(workers: int | None = None, scheduler: str | None = None) -> Iterator[Pool]:
    """The executor for an experiment, closed when the block ends.

    Parameters
    ----------
    workers : int, optional
        Local processes (default: one per core), or the workers of ``--dask local``.
    scheduler : str, optional
        ``"local"``: a Dask ``LocalCluster`` of ``workers`` single-threaded processes;
        ``"tcp://HOST:PORT"``: an existing Dask scheduler; None: local processes.
    """
    if workers is not None and workers < 1:
        raise MissionError(f"--workers {workers}: must be at least 1")
    if scheduler is not None:
        with _dask_pool(workers, scheduler) as pool:
            yield pool
        return
    n = workers or os.cpu_count() or 1
    executor = ProcessPoolExecutor(max_workers=n, initializer=_worker_init)
    try:
        yield Pool(executor, n, "local")
    finally:
        executor.shutdown(wait=True, cancel_futures=True)
