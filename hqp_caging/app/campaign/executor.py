"""Where runs execute: a local process pool or a Dask cluster, behind one interface.

An :class:`Executor` maps a picklable function over items and yields the
results as they complete. The function (here
:func:`~hqp_caging.app.campaign.runner.execute_run`) never raises for a failing
run; the executor only has to deal with workers that die. It then yields
``crash(item, reason)`` for the item that was running, and carries on.

* :class:`LocalPoolExecutor`: a process pool on this machine, one worker per
  core by default. When a worker dies, the pool is rebuilt and the runs that
  were in flight are retried one at a time, so only the run that kills its
  worker again is recorded as crashed.
* :class:`DaskExecutor`: a Dask ``distributed`` cluster, given by its
  scheduler address (``tcp://host:8786``) or a ``Client``. Dask reschedules the
  tasks of a lost worker; a task that has killed ``allowed-failures`` workers
  raises ``KilledWorker`` and is recorded as crashed. Submission is windowed
  (a few tasks per worker thread in flight), so a campaign of tens of
  thousands of runs does not flood the scheduler.

:func:`make_executor` picks one from the command line's ``--scheduler``.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import threading
import time
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from types import TracebackType
from typing import Any, Self, TypeVar

from hqp_caging.errors import ConfigError

__all__ = ["DaskExecutor", "Executor", "LocalPoolExecutor", "make_executor"]

T = TypeVar("T")
R = TypeVar("R")

log = logging.getLogger(__name__)

#: Modules the local pool's fork server imports once, so workers start warm.
_PRELOAD = ["hqp_caging.app.campaign.runner"]


class Executor(ABC):
    """Maps a function over items on some workers; results in completion order."""

    #: Short name for messages (``"local"``, ``"dask"``).
    name: str = "executor"

    @property
    @abstractmethod
    def slots(self) -> int:
        """Number of runs that execute at the same time."""

    @abstractmethod
    def map_unordered(
        self,
        fn: Callable[[T], R],
        items: Sequence[T],
        crash: Callable[[T, str], R],
    ) -> Iterator[R]:
        """Yield ``fn(item)`` for every item, as they complete.

        Args:
            fn: picklable function; should not raise.
            items: the work.
            crash: builds the result of an item whose worker died (or whose
                call raised anyway), from the item and a one-line reason.
        """

    def close(self) -> None:  # noqa: B027  (optional hook: nothing to release by default)
        """Release the workers."""

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def _alive(pid: int) -> bool:
    """True while process ``pid`` runs (a zombie counts as gone)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return True


def _watch_parent(pid: int, period_s: float = 1.0) -> None:
    while _alive(pid):
        time.sleep(period_s)
    os._exit(0)  # the campaign process is gone (killed): do not linger


def _init_worker(parent_pid: int) -> None:
    # The table records every fallback and failure; keep the terminal quiet.
    logging.getLogger("hqp_caging").setLevel(logging.CRITICAL)
    # A pool worker whose campaign process was killed would otherwise block
    # forever on its task queue (it holds that pipe's write end itself), and
    # keep the fork server alive with it.
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()


def _mp_context() -> multiprocessing.context.BaseContext:
    methods = multiprocessing.get_all_start_methods()
    if "forkserver" in methods:  # clean, thread-safe, and warm with the preload
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(_PRELOAD)
        return ctx
    return multiprocessing.get_context("spawn")


class LocalPoolExecutor(Executor):
    """A process pool on this machine.

    Args:
        workers: number of processes (default: every core).

    Raises:
        ConfigError: if ``workers`` < 1.
    """

    name = "local"

    def __init__(self, workers: int | None = None) -> None:
        n = workers if workers is not None else (os.cpu_count() or 1)
        if not (isinstance(n, int) and n >= 1):
            raise ConfigError("--workers", workers, "must be an integer >= 1")
        self.workers = n
        self._pool: ProcessPoolExecutor | None = None

    @property
    def slots(self) -> int:
        """The number of worker processes."""
        return self.workers

    def _get_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                max_workers=self.workers,
                mp_context=_mp_context(),
                initializer=_init_worker,
                initargs=(os.getpid(),),
            )
        return self._pool

    def _reset_pool(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def map_unordered(
        self,
        fn: Callable[[T], R],
        items: Sequence[T],
        crash: Callable[[T, str], R],
    ) -> Iterator[R]:
        """Yield ``fn(item)`` per item as they complete (see :meth:`Executor.map_unordered`)."""
        todo: deque[T] = deque(items)
        suspects: deque[T] = deque()  # in flight when a worker died: retried alone
        inflight: dict[Future[R], tuple[T, bool]] = {}
        window = 2 * self.workers
        broken = False
        while todo or suspects or inflight:
            if broken and not inflight:
                self._reset_pool()
                broken = False
            if not broken:
                pool = self._get_pool()
                if suspects:
                    if not inflight:
                        item = suspects.popleft()
                        inflight[pool.submit(fn, item)] = (item, True)
                else:
                    while todo and len(inflight) < window:
                        item = todo.popleft()
                        inflight[pool.submit(fn, item)] = (item, False)
            done, _ = wait(list(inflight), return_when=FIRST_COMPLETED)
            for fut in done:
                item, alone = inflight.pop(fut)
                try:
                    yield fut.result()
                except BrokenProcessPool:
                    broken = True
                    if alone:
                        yield crash(item, "worker process died (crashed alone on retry)")
                    else:
                        suspects.append(item)
                except Exception as exc:  # e.g. an unpicklable result
                    yield crash(item, f"{type(exc).__name__}: {exc}")

    def close(self) -> None:
        """Shut the pool down."""
        self._reset_pool()


class DaskExecutor(Executor):
    """A Dask distributed cluster.

    Args:
        address: scheduler address (``tcp://host:port``), or None with ``client``.
        client: an existing ``distributed.Client`` (not closed by :meth:`close`).
        timeout_s: time to wait for the scheduler to answer [s].

    Raises:
        ConfigError: ``dask[distributed]`` is not installed, the address is not
            a URL, or the scheduler cannot be reached.
    """

    name = "dask"

    def __init__(
        self, address: str | None = None, client: Any = None, timeout_s: float = 10.0
    ) -> None:
        if client is not None:
            self.client = client
            self._own = False
            return
        if not address or "://" not in address:
            raise ConfigError("--scheduler", address, "expected an address like tcp://host:8786")
        try:
            import distributed
        except ImportError:
            raise ConfigError(
                "--scheduler",
                address,
                "needs dask[distributed]: pip install 'hqp-caging[campaign]'",
            ) from None
        try:
            client_cls: Any = distributed.Client  # untyped library
            self.client = client_cls(address, timeout=f"{timeout_s}s", set_as_default=False)
        except (OSError, TimeoutError) as exc:
            reason = " ".join(str(exc).split())[:160] or type(exc).__name__
            raise ConfigError(
                "--scheduler", address, f"cannot reach the scheduler: {reason}"
            ) from None
        self._own = True

    @property
    def slots(self) -> int:
        """Worker threads of the cluster, summed."""
        threads = self.client.nthreads()
        return max(1, int(sum(threads.values())))

    def map_unordered(
        self,
        fn: Callable[[T], R],
        items: Sequence[T],
        crash: Callable[[T, str], R],
    ) -> Iterator[R]:
        """Yield ``fn(item)`` per item as they complete (see :meth:`Executor.map_unordered`)."""
        import distributed

        todo: deque[T] = deque(items)
        window = 4 * self.slots
        checked = time.monotonic()
        owner: dict[str, T] = {}
        as_completed: Any = distributed.as_completed  # untyped library
        pending = as_completed(loop=self.client.loop, with_results=False)

        def submit() -> None:
            item = todo.popleft()
            fut = self.client.submit(fn, item, pure=False)
            owner[fut.key] = item
            pending.add(fut)

        while todo and len(owner) < window:
            submit()
        for fut in pending:
            item = owner.pop(fut.key)
            try:
                yield fut.result()
            except Exception as exc:  # KilledWorker, or a call that raised anyway
                yield crash(item, f"dask: {type(exc).__name__}: {exc}")
            finally:
                fut.release()
            if time.monotonic() - checked > 5.0:  # workers may join or leave
                window, checked = 4 * self.slots, time.monotonic()
            while todo and len(owner) < window:
                submit()

    def close(self) -> None:
        """Close the client if this executor opened it."""
        if self._own:
            self.client.close()


def make_executor(
    scheduler: str | None = None, workers: int | None = None, timeout_s: float = 10.0
) -> Executor:
    """A :class:`DaskExecutor` if ``scheduler`` is given, else a :class:`LocalPoolExecutor`."""
    if scheduler:
        return DaskExecutor(scheduler, timeout_s=timeout_s)
    return LocalPoolExecutor(workers)
