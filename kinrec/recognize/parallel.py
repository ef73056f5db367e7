"""Where training's per-view and evaluation's per-scene work runs: this process, a local process pool
(``--jobs N``), or a Dask cluster (``--scheduler tcp://HOST:8786``, dask.distributed, the optional
extra ``dask``).

Every option is a ``concurrent.futures.Executor`` running the same picklable functions, so the code
that describes views or recognises scenes does not know where it runs; results come back to this
process in submission order, and the database is written here (the cluster's results are merged by
the client, as one append). Nothing of Dask is imported unless a scheduler is given. The workers
of a cluster need kinrec installed and the dataset's files at the same paths (a shared filesystem).
"""

from __future__ import annotations

import contextlib
import multiprocessing
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Executor, ProcessPoolExecutor
from typing import Any, TypeVar

from kinrec.errors import InputError

T = TypeVar("T")


class InProcess(Executor):
    """``n_jobs=1``: tasks run here, lazily and in order, as their results are consumed."""

    def map(self, fn: Callable[..., T], *iterables: Iterable[Any], timeout: float | None = None,
            chunksize: int = 1) -> Iterator[T]:
        return map(fn, *iterables)


def _worker_plugin(initializer: Callable[..., None], initargs: tuple) -> Any:
    from distributed.diagnostics.plugin import WorkerPlugin

    class _Initialise(WorkerPlugin):
        """Runs ``initializer(*initargs)`` on every worker, as a process pool's initializer does
        (workers that join later get it too)."""

        def __init__(self) -> None:
            self.initializer, self.initargs = initializer, initargs

        def setup(self, worker: Any) -> None:
            self.initializer(*self.initargs)

    return _Initialise()


@contextlib.contextmanager
def open_executor(n_jobs: int = 1, scheduler: str | None = None, *,
                  initializer: Callable[..., None] | None = None, initargs: tuple = (),
                  fork: bool = False) -> Iterator[tuple[Executor, bool]]:
    """(executor, in_process) for ``n_jobs`` local processes or the Dask cluster at ``scheduler``.

    n_jobs <= 1 without a scheduler: ``InProcess`` (and ``initializer`` is not called: the caller
    has its state here). ``fork``: start local workers by fork, so they inherit what this process has
    loaded (Linux). ``initializer(*initargs)`` runs once in every worker process.

    Raises:
        InputError: dask.distributed is not installed, or the scheduler cannot be reached.
    """
    if scheduler:
        with _dask_executor(scheduler, initializer, initargs) as executor:
            yield executor, False
        return
    if n_jobs <= 1:
        yield InProcess(), True
        return
    ctx = multiprocessing.get_context("fork") if fork and "fork" in multiprocessing.get_all_start_methods() else None
    with ProcessPoolExecutor(max_workers=n_jobs, mp_context=ctx, initializer=initializer,
                             initargs=initargs) as pool:
        yield pool, False


@contextlib.contextmanager
def _dask_executor(scheduler: str, initializer: Callable[..., None] | None, initargs: tuple
                   ) -> Iterator[Executor]:
    try:
        from distributed import Client
    except ImportError:
        raise InputError("--scheduler needs dask.distributed: pip install 'kinrec[dask]'") from None
    try:
        client = Client(scheduler, timeout=30, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise InputError(f"cannot reach the Dask scheduler {scheduler}: {exc}") from None
    try:
        if initializer is not None:
            client.register_plugin(_worker_plugin(initializer, initargs), name="kinrec-initialise")
        with client.get_executor(pure=False) as executor:
            yield executor
    finally:
        client.close()


def n_workers(executor: Executor, n_jobs: int) -> int:
    """How many tasks run at once on ``executor`` (to size batches of work)."""
    client = getattr(executor, "_client", None)
    if client is not None:  # a Dask cluster: its worker threads
        return max(1, sum(w.get("nthreads", 1) for w in client.scheduler_info()["workers"].values()))
    return max(1, n_jobs)
