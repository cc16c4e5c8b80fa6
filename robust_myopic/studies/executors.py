"""Where campaign runs execute: serially, in a local process pool, or on Dask.

Any :class:`concurrent.futures.Executor` works; :func:`make_executor` builds the
three the CLI offers. Process-pool workers end when the campaign process dies
and leave Ctrl-C to it, so an interrupted campaign leaves no orphan computing.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Iterator
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from contextlib import contextmanager
from typing import Any

from ..errors import InvalidParameterError

__all__ = ["BLAS_THREAD_VARIABLES", "PARENT_CHECK_INTERVAL", "SerialExecutor", "make_executor",
           "thread_share", "worker_threads"]

#: Environment variables that set the BLAS / OpenMP thread pools of a worker process.
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


class SerialExecutor(Executor):
    """An executor that runs each task at submission (for debugging and small campaigns)."""

    def submit(self, fn: Any, /, *args: Any, **kwargs: Any) -> Future[Any]:
        future: Future[Any] = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # delivered through the future, as other executors do
            future.set_exception(exc)
        return future


#: How often (s) a process-pool worker checks that the campaign that started it is alive.
PARENT_CHECK_INTERVAL = 0.5


def _watch_parent(parent_pid: int, interval: float) -> None:
    """End this worker as soon as its parent is gone (it is then re-parented)."""
    while True:
        if os.getppid() != parent_pid:
            os._exit(1)
        time.sleep(interval)


def _worker_init(parent_pid: int, interval: float) -> None:
    """Process-pool worker start-up: Ctrl-C is the parent's, and the worker dies with it.

    A worker ignores SIGINT (the campaign process handles Ctrl-C and ends the
    pool itself) and runs a daemon thread that exits the worker when its parent
    process has died, e.g. after ``kill -9``: no orphan keeps computing runs
    that nobody will write.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_watch_parent, args=(parent_pid, interval), daemon=True,
                     name="robust-myopic-parent-watch").start()


def _end_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel queued runs and end the running workers now (runs already written are kept)."""
    pool.shutdown(wait=False, cancel_futures=True)
    terminate = getattr(pool, "terminate_workers", None)  # Python >= 3.14
    if terminate is not None:
        terminate()
        return
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join(timeout=5)
        if process.is_alive():  # pragma: no cover - SIGTERM ignored
            process.kill()


def thread_share(workers: int) -> int:
    """BLAS threads per worker when ``workers`` processes share the machine's cores."""
    return max(1, (os.cpu_count() or 1) // max(1, int(workers)))


@contextmanager
def worker_threads(workers: int) -> Iterator[int]:
    """Give each of ``workers`` worker processes its share of the cores for BLAS threads.

    A decision's matrices are small (tens of rows): BLAS threads cannot speed them up, and
    ``workers`` processes each running ``cpu_count`` threads oversubscribe the machine (on 2
    busy cores a 6 × 6 ``expm`` took 8.7 ms with OpenBLAS's default threads, 0.19 ms with
    one). The variables are set for the processes started inside the block (a worker reads
    them when it imports numpy) and restored after it; one the user set is kept. Yields the
    threads per worker.
    """
    share = thread_share(workers)
    saved = {k: os.environ.get(k) for k in BLAS_THREAD_VARIABLES}
    for key, value in saved.items():
        if value is None:
            os.environ[key] = str(share)
    try:
        yield share
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)


@contextmanager
def make_executor(kind: str, workers: int | None = None,
                  scheduler: str | None = None) -> Iterator[Executor]:
    """``serial``, ``process`` (a local process pool) or ``dask`` (``Client.get_executor()``).

    ``scheduler`` is a Dask scheduler address; without it a ``LocalCluster`` of
    ``workers`` single-threaded worker processes is started and stopped.

    Process-pool workers end when the campaign process dies (checked every
    :data:`PARENT_CHECK_INTERVAL` seconds) and ignore Ctrl-C; if the body raises
    (``KeyboardInterrupt`` included), queued runs are cancelled and running
    workers terminated at once instead of being waited for.
    """
    n = workers or os.cpu_count() or 1
    if kind == "serial":
        yield SerialExecutor()
    elif kind == "process":
        import multiprocessing

        with worker_threads(n):
            yield from _process_pool(n, multiprocessing.get_context("spawn"))
    elif kind == "dask":
        with worker_threads(n):
            yield from _dask(n, scheduler)
    else:
        raise InvalidParameterError(
            f"unknown executor {kind!r}; valid executors are ['dask', 'process', 'serial']"
        )


def _started() -> int:
    """A worker's first task: it has started (its pid)."""
    return os.getpid()


def _process_pool(n: int, context: Any) -> Iterator[Executor]:
    """A spawn-context process pool of ``n`` workers (ended at once if the body raises).

    The workers (and multiprocessing's resource tracker) are started while this process
    ignores SIGINT, so each starts with it ignored: a Ctrl-C that reaches the process group
    while a worker is still importing (before :func:`_worker_init` runs) cannot print a
    ``KeyboardInterrupt`` traceback from it. A Ctrl-C in that second is ignored; the campaign
    takes the next one.
    """
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        pool = ProcessPoolExecutor(max_workers=n,
                                   mp_context=context, initializer=_worker_init,
                                   initargs=(os.getpid(), PARENT_CHECK_INTERVAL))
        try:
            for started in [pool.submit(_started) for _ in range(n)]:  # n workers spawned now
                started.result()
        except BaseException:
            _end_pool(pool)
            raise
    finally:
        if main:
            signal.signal(signal.SIGINT, signal.SIG_DFL if previous is None else previous)
    try:
        yield pool
    except BaseException:
        _end_pool(pool)
        raise
    pool.shutdown(wait=True)


def _dask(n: int, scheduler: str | None) -> Iterator[Executor]:
    """A Dask executor: on ``scheduler``, or on a local cluster of ``n`` workers."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError as exc:
        raise InvalidParameterError(
            "executor 'dask' needs the optional extra: pip install -e '.[dask]'"
        ) from exc
    if scheduler:
        try:
            client = Client(scheduler, timeout=5)
        except (OSError, TimeoutError) as exc:
            raise InvalidParameterError(
                f"cannot reach the Dask scheduler {scheduler!r} ({exc}); check the address "
                "or drop --scheduler to start a LocalCluster"
            ) from exc
        cluster = None
    else:
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    try:
        yield client.get_executor()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
