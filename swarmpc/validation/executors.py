"""Executors for the validation tasks: in-process, a local process pool, or a Dask cluster.

Every validation task (one recorded instance re-solved by every solver, one closed-loop run of
one solver and seed) is a pure function of its arguments, so the results are identical
whatever executes them: serial, parallel or distributed. :func:`make_executor` picks the
executor from the ``--workers`` / ``--scheduler`` options:

``workers`` None or 1, no scheduler
    :class:`SerialExecutor`: every task runs in this process, in submission order.
``workers`` N > 1, no scheduler
    :class:`concurrent.futures.ProcessPoolExecutor` with N processes. On platforms with
    ``fork`` the workers are forked: they inherit the numba kernels and CasADi solvers the
    parent has already compiled (about 20 s per process saved; the kernels are generated
    at run time and not cached on disk, so ``spawn`` / ``forkserver`` workers compile them
    again). The parent runs no threads of its own when the pool starts (the pool forks at its
    first submission, after the recording run), which is what makes ``fork`` safe here.
    Elsewhere ``spawn`` is used.
``scheduler="local"``
    An in-process Dask ``LocalCluster``. One worker (the default) is a single thread of this
    process (it shares the compiled kernels, and no two solves run concurrently); N > 1 workers
    are N single-threaded worker processes (numba and CasADi do not release the GIL for long
    enough to make threads worth it, and the cached solvers are not meant to be shared).
``scheduler`` any other string
    The address of a running Dask scheduler (``tcp://host:8786``), used with
    ``Client(address)``; its workers need swarmpc installed.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
from collections.abc import Callable, Iterator
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from typing import Any

from swarmpc.framework.core.errors import ConfigurationError, MissingDependencyError
from swarmpc.framework.core.schema import check_integer

#: install hint of the optional Dask dependency
DASK_HINT = 'pip install "swarmpc[dask]"  (or: pip install "dask[distributed]")'
#: seconds to wait for a remote scheduler
CONNECT_TIMEOUT_S = 10.0


class SerialExecutor(Executor):
    """An executor that runs every task immediately in the calling thread.

    ``submit`` returns an already completed future (the task's exception is stored in it), so
    ``map`` and ``as_completed`` behave as with any other executor.
    """

    def __init__(self) -> None:
        self._shutdown = False

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future:
        if self._shutdown:
            raise RuntimeError("cannot schedule new futures after shutdown")
        future: Future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except Exception as exc:  # stored like a pool does (KeyboardInterrupt propagates)
            future.set_exception(exc)
        return future

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._shutdown = True


class ForkedProcessPool(ProcessPoolExecutor):
    """A process pool whose workers are forked from this process at its first submission
    (they inherit the kernels compiled before it)."""


def inherits_parent_state(executor: Executor) -> bool:
    """Whether work done in this process before the first submission to ``executor`` (such
    as compiling the solvers' kernels) is shared by its workers."""
    return isinstance(executor, (SerialExecutor, ForkedProcessPool))


def check_workers(workers: Any) -> int | None:
    """``workers`` checked as the ``--workers`` option (None or an integer >= 1)."""
    if workers is None:
        return None
    return check_integer(workers, "--workers", 1)


def pool_context() -> multiprocessing.context.BaseContext:
    """The multiprocessing context of the process pool (``fork`` where available, see the
    module docstring; ``spawn`` elsewhere)."""
    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    return multiprocessing.get_context(method)


def _dask() -> Any:
    try:
        import distributed  # deferred: distributed (heavy, optional extra)
    except ImportError as exc:
        raise MissingDependencyError(
            f"--scheduler needs the optional dependency Dask (distributed): {DASK_HINT}"
        ) from exc
    return distributed


@contextlib.contextmanager
def _quiet_dask_logs() -> Iterator[None]:
    """Dask's INFO lines (cluster start and stop) only when the root logger shows INFO."""
    logger = logging.getLogger("distributed")
    old = logger.level
    if logging.getLogger().getEffectiveLevel() > logging.INFO:
        logger.setLevel(logging.WARNING)
    try:
        yield
    finally:
        logger.setLevel(old)


@contextlib.contextmanager
def _dask_executor(scheduler: str, workers: int | None) -> Iterator[Executor]:
    distributed = _dask()
    with _quiet_dask_logs(), _dask_client(distributed, scheduler, workers) as client:
        # pure=False: every task runs, even two with equal arguments (no key deduplication)
        yield client.get_executor(pure=False)


@contextlib.contextmanager
def _dask_client(distributed: Any, scheduler: str, workers: int | None) -> Iterator[Any]:
    if scheduler == "local":
        n = workers or 1
        cluster = distributed.LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=n > 1,
            dashboard_address=None,
        )
        client = distributed.Client(cluster)
    else:
        if workers is not None:
            raise ConfigurationError(
                "applies to local runs only; a remote Dask cluster has its own workers",
                "--workers",
            )
        cluster = None
        try:
            client = distributed.Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ConfigurationError(
                f"cannot connect to the Dask scheduler {scheduler!r}: {exc}", "--scheduler"
            ) from None
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


@contextlib.contextmanager
def make_executor(workers: int | None = None, scheduler: str | None = None) -> Iterator[Executor]:
    """The executor of the validation tasks, as a context manager (shut down on exit).

    Parameters
    ----------
    workers
        Number of local worker processes (>= 1); None or 1 runs in this process. With
        ``scheduler="local"``: the number of Dask workers.
    scheduler
        None (no Dask), ``"local"`` (a Dask cluster on this machine, see the module
        docstring) or the address of a running Dask scheduler.

    Yields
    ------
    concurrent.futures.Executor

    Raises
    ------
    ConfigurationError
        ``workers`` < 1 (names ``--workers``), ``workers`` with a remote scheduler, an
        unreachable scheduler (names ``--scheduler``).
    MissingDependencyError
        ``scheduler`` given and Dask is not installed.
    """
    n = check_workers(workers)
    if scheduler is not None:
        if not isinstance(scheduler, str) or not scheduler.strip():
            raise ConfigurationError(
                f"must be 'local' or a Dask scheduler address, got {scheduler!r}", "--scheduler"
            )
        with _dask_executor(scheduler.strip(), n) as ex:
            yield ex
        return
    if n is None or n == 1:
        ex: Executor = SerialExecutor()
    else:
        ctx = pool_context()
        pool = ForkedProcessPool if ctx.get_start_method() == "fork" else ProcessPoolExecutor
        ex = pool(max_workers=n, mp_context=ctx)
    with ex:
        yield ex


def describe(workers: int | None, scheduler: str | None) -> str:
    """A short human description of the executor chosen by :func:`make_executor`."""
    if scheduler == "local":
        if (workers or 1) == 1:
            return "in-process Dask cluster (1 worker thread)"
        return f"local Dask cluster ({workers} worker processes)"
    if scheduler:
        return f"Dask scheduler {scheduler}"
    if workers and workers > 1:
        return f"{workers} worker processes ({pool_context().get_start_method()})"
    return "in this process"
