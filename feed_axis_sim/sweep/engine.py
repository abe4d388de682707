"""The engine: Dask distributed, an embedded local cluster by default or an existing one.

* ``Engine(None, workers)``: a ``LocalCluster`` on 127.0.0.1 with ``workers`` processes of one
  thread each (default: one per core this process may run on); the plants' stepping holds the
  GIL, so processes, not threads, scale. Its scheduler hands a worker its next task as the
  last one ends (Dask's queuing: two tasks per one-thread worker, the one running and the
  next, the rest on the scheduler), so the plan's shrinking chunks balance the workers; its
  workers run no statistical profiler (Dask's, sampling every task's stack every 10 ms). Every server of it (scheduler, workers, nannies and
  their HTTP endpoints) listens on 127.0.0.1 only, on ports of the system's choosing. Its
  workers ignore SIGINT (a terminal's Ctrl-C reaches them too): the command's process stops
  the sweep and closes the cluster. Closed with the engine.
* ``Engine("tcp://HOST:PORT")``: a client of a running scheduler (``dask scheduler`` and
  ``dask worker`` processes started with this package installed); the engine waits up to
  ``connect_timeout`` for a first worker.

Tasks are submitted in order (each a higher priority than the next) with their rows returned
as each finishes (``as_completed``). A task
whose worker dies is rescheduled by the scheduler on another worker (up to its
``distributed.scheduler.allowed-failures``, 3 by default; then the task is reported lost,
``on_lost``); a task that raised is retried once. Ctrl-C cancels what is left and re-raises.
"""
from __future__ import annotations

import logging
import os
import uuid
from dataclasses import dataclass
from typing import Any, Callable, Sequence, TypeVar

from feed_axis_sim.params import ParameterError

__all__ = ["Engine", "EngineInfo", "default_workers"]

J = TypeVar("J")    # a task's input (a job)
R = TypeVar("R")    # what the task returns for it

#: a worker preload (Python source): a terminal's Ctrl-C reaches the whole process group; the
#: command's process handles it (keeps the rows, closes the cluster), the local workers ignore it
_IGNORE_SIGINT = "import signal\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\n"


def default_workers() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:           # not on Linux
        return os.cpu_count() or 1


@dataclass(frozen=True)
class EngineInfo:
    """Where a sweep ran.

    Attributes
    ----------
    scheduler : str
        The scheduler's address.
    local : bool
        True: the embedded ``LocalCluster``.
    workers, threads : int
        Workers and their threads in total when the sweep started.
    """

    scheduler: str
    local: bool
    workers: int
    threads: int


class Engine:
    """A Dask client (and its local cluster), as a context manager."""

    def __init__(self, scheduler: str | None = None, workers: int | None = None,
                 connect_timeout: float = 60.0) -> None:
        if workers is not None and workers < 1:
            raise ParameterError("--workers", f"must be >= 1, got {workers}")
        if scheduler is not None and "://" not in scheduler:
            raise ParameterError("--scheduler", f"expected an address such as tcp://HOST:PORT, got '{scheduler}'")
        if scheduler is not None and workers is not None:
            raise ParameterError("--workers", "sizes the local cluster; an existing cluster (--scheduler) has its own")
        self.scheduler, self.n_workers, self.connect_timeout = scheduler, workers, connect_timeout
        self.client: Any = None
        self.cluster: Any = None

    def __enter__(self) -> "Engine":
        from distributed import Client, LocalCluster
        for name in ("distributed", "distributed.nanny", "distributed.worker", "distributed.scheduler"):
            logging.getLogger(name).setLevel(logging.ERROR)
        if self.scheduler is None:
            import dask
            # the scheduler keeps its queue (worker-saturation 1.1: two tasks per one-thread
            # worker): placed all at once, the tasks would be split by count, not by size (every
            # task of a sweep has one duration estimate to Dask, so none is stolen), and one worker
            # idles at the end. The workers (which take the config from their nanny) sample no
            # profile of their tasks, and keep glibc's own threshold for returning freed memory
            # (Dask's nanny lowers it to 64 kB: a chunk's arrays, freed and mapped again per chunk,
            # then cost its tasks 2-4 %: bench/sweep_throughput.py's serial loop in a process with it)
            environ = dict(dask.config.get("distributed.nanny.pre-spawn-environ"))
            environ.pop("MALLOC_TRIM_THRESHOLD_", None)
            with dask.config.set({"distributed.scheduler.worker-saturation": 1.1,
                                  "distributed.worker.profile.enabled": False,
                                  "distributed.nanny.pre-spawn-environ": environ}):
                # distributed's constructors and as_completed carry no annotations (the package is py.typed)
                self.cluster = LocalCluster(  # type: ignore[no-untyped-call]
                    n_workers=self.n_workers or default_workers(), threads_per_worker=1, processes=True,
                    host="127.0.0.1", scheduler_port=0, dashboard_address="127.0.0.1:0",
                    worker_dashboard_address=None, silence_logs=logging.ERROR, preload=[_IGNORE_SIGINT])
            self.client = Client(self.cluster)  # type: ignore[no-untyped-call]
        else:
            try:
                self.client = Client(self.scheduler, timeout=f"{self.connect_timeout}s")  # type: ignore[no-untyped-call]
                self.client.wait_for_workers(1, timeout=self.connect_timeout)
            except (OSError, TimeoutError) as err:
                self.close()
                raise ParameterError("--scheduler", f"no scheduler with a worker at {self.scheduler}: {err}") from None
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def close(self) -> None:
        """Close the client and the local cluster (idempotent)."""
        for obj in (self.client, self.cluster):
            if obj is not None:
                try:
                    obj.close()
                except Exception:  # noqa: BLE001 - closing after a fault must not hide it
                    pass
        self.client = self.cluster = None

    def info(self) -> EngineInfo:
        """The scheduler and its workers now."""
        w = self.client.scheduler_info(n_workers=-1)["workers"] if self.client else {}
        return EngineInfo(self.client.scheduler.address if self.client else "", self.scheduler is None,
                          len(w), sum(int(x.get("nthreads", 1)) for x in w.values()))

    def map(self, fn: Callable[[J], R], jobs: Sequence[J], on_result: Callable[[J, R], None],
            on_lost: Callable[[J, BaseException], None]) -> None:
        """Run ``fn(job)`` for every job on the cluster; ``on_result(job, result)`` as each
        finishes, ``on_lost(job, error)`` for a task that failed for good."""
        from distributed import as_completed
        token = uuid.uuid4().hex[:12]
        futures = {}
        for j, job in enumerate(jobs):
            # in the order given (a plan's chunks shrink to the end): Dask runs the higher priority first
            f = self.client.submit(fn, job, key=f"feed-axis-sim-sweep-{token}-{j}", retries=1, pure=False,
                                   priority=len(jobs) - j)
            futures[f.key] = (f, job)
        try:
            # each result fetched by the client's event loop as its task ends, not by a blocking
            # call per future from this thread (2.6 ms per empty task through the engine, from 3.5)
            done = as_completed([f for f, _ in futures.values()], with_results=True,  # type: ignore[no-untyped-call]
                                raise_errors=False)
            for f, result in done:
                job = futures[f.key][1]
                if f.status == "error":          # a lost task is reported, the rest go on
                    on_lost(job, result[1])      # (type, exception, traceback)
                elif f.status == "finished":
                    on_result(job, result)
                else:
                    f.result()                   # cancelled: raises
                futures.pop(f.key)
                f.release()
        except BaseException:
            self.client.cancel([f for f, _ in futures.values()], force=True)
            raise
