"""The planning process pool with bounded admission.

Planning is CPU-bound: it runs in worker processes (spawn start method: forked children kept the
listening socket and ignored SIGTERM, see the service notes), so the event loop stays free for
health checks. At most ``workers + queue_limit`` requests hold a slot (:meth:`WorkerPool.slot`);
the next one is refused at once with 503 and Retry-After rather than queued without bound. A
route takes its slot before it reads or parses the body.

The processes are a ``pebble.ProcessPool`` (PyPI ``pebble``), chosen over ``loky`` because it
does the two things this service needs per task rather than per pool:

- a task that outlives its timeout (its deadline plus a grace period) is stopped by
  terminating the one worker that runs it, and pebble starts a replacement; the job's own
  deadline checks normally end it first, this is the last resort for work that does not check;
- a worker that dies (SIGKILL, the OOM killer) fails only the future of the task it was
  running, with ``pebble.ProcessExpired`` (answered 503 :data:`api.errors.WORKER_DIED`), and
  pebble replaces it; concurrent and queued tasks go on. ``loky``'s executor, like
  ``ProcessPoolExecutor``, breaks as a whole when one worker dies and has no per-task timeout.

One pebble behaviour is handled here: a worker that dies while *no* task is running is taken
for a broken initializer ("All workers expired"), and pebble marks the whole pool broken. A
watchdog (every 0.2 s) then replaces it with a fresh one (nothing was running, so no request
is lost), which warms up again; a job whose submit finds the pool broken first is sent once
to the replacement.

Each new worker runs the pool's initializer before its first task: it restores the default
SIGTERM action (pebble's own handler runs only between Python bytecodes, so a worker inside a
long compiled loop would sit out pebble's 3 s grace before its SIGKILL), reports its pid,
runs the ``warm`` function (imports, compiled kernels, the memory limit) and reports the pid
again, warm. ``/readyz`` counts the reported pids that are still live children.
"""

from __future__ import annotations

import asyncio
import dataclasses
import logging
import multiprocessing
import os
import signal
import sys
import threading
from collections.abc import AsyncIterator, Callable
from concurrent.futures.process import BrokenProcessPool
from contextlib import asynccontextmanager
from multiprocessing.connection import Connection
from typing import Any

from pebble import ProcessExpired, ProcessPool

from .errors import WORKER_DIED, ProblemError, problem
from .metrics import Metrics

log = logging.getLogger(__name__)

#: The name pebble gives its worker processes (``multiprocessing.Process.name``).
_PEBBLE_WORKER = "pebble_pool_worker"

#: Native thread pools the workers must not start: each worker runs one job at a time and the
#: pool is the parallelism, and every BLAS thread reserves address space (its stack, a malloc
#: arena) that counts against the worker's ``RLIMIT_AS``, by the host's CPU count, not the
#: container's. Spawned children read these when they import numpy.
_ONE_THREAD = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


#: The command that fills numba's cache of the IK kernels before the workers start (a short-lived
#: process whose compiler memory goes with it): see :meth:`WorkerPool.start`.
PRIME_KERNELS = (sys.executable, "-c", "import hiika; hiika.warm_up()")

#: How often the pool looks for a broken pebble pool to replace [s].
_WATCH_PERIOD_S = 0.2

#: How much lower the workers' CPU priority is than the server's (``nice``).
_WORKER_NICENESS = 10


def _initialize(warm: Callable[[int], object], memory_mb: int, reports: Connection) -> None:
    """The initializer of every worker process (runs in the worker, before its first task).

    Args:
        warm: Sets the process up: imports, compiled kernels, then the memory limit [MiB].
        memory_mb: Address-space limit passed to ``warm`` [MiB] (0: none).
        reports: Write end of the pool's report pipe: ``("started" | "warm", pid)``. The
            messages are a few bytes, written in one ``write`` each (atomic on a pipe below
            PIPE_BUF), so several workers share the pipe with no lock a killed one could hold.
    """
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    # Below the server's priority: when the CPUs are busy with jobs, the event loop (health
    # checks, admission, 503s) is scheduled first.
    os.nice(_WORKER_NICENESS)
    pid = os.getpid()
    reports.send(("started", pid))
    warm(memory_mb)
    reports.send(("warm", pid))


def _live_workers() -> set[int]:
    """PIDs of this process's live pebble workers (``active_children`` also reaps the dead)."""
    return {p.pid for p in multiprocessing.active_children()
            if p.name == _PEBBLE_WORKER and p.pid is not None}  # fmt: skip


class WorkerPool:
    """A spawn-context pebble process pool plus an admission counter.

    Args:
        workers: Number of worker processes.
        queue_limit: Requests admitted beyond ``workers`` (waiting for a free process).
        retry_after_s: Retry-After of the 503 answered when full [s].
        metrics: Where the in-flight gauge and rejections go.
        memory_mb: Address-space limit of each worker [MiB]; None: the settings' value.
    """

    def __init__(
        self,
        workers: int,
        queue_limit: int,
        retry_after_s: int,
        metrics: Metrics,
        *,
        memory_mb: int | None = None,
    ) -> None:
        """Set the pool up; :meth:`start` creates the processes."""
        if memory_mb is None:
            from .settings import get_settings

            memory_mb = get_settings().worker_memory_mb
        self.workers, self.capacity = workers, workers + queue_limit
        self.retry_after_s, self.metrics = retry_after_s, metrics
        self.memory_mb = memory_mb
        self.in_flight = 0
        self.draining = False
        #: Pools replaced after pebble marked one broken (since start).
        self.restarts = 0
        #: Workers that died under a task, or were terminated past a task's deadline.
        self.replaced = 0
        self._pool: ProcessPool | None = None
        self._reports: Connection | None = None
        self._reporter: Connection | None = None
        self._started: set[int] = set()
        self._warm_pids: set[int] = set()
        self._warm: Callable[[int], object] | None = None
        self._watchdog: asyncio.Task[None] | None = None

    # ---------------------------------------------------------------------------- the processes
    def _new_pool(self) -> None:
        warm = self._warm
        assert warm is not None, "start() first"
        ctx = multiprocessing.get_context("spawn")
        self._reports, self._reporter = ctx.Pipe(duplex=False)
        self._started, self._warm_pids = set(), set()
        self._pool = ProcessPool(
            max_workers=self.workers,
            initializer=_initialize,
            initargs=(warm, self.memory_mb, self._reporter),
            context=ctx,
        )
        _ = self._pool.active  # pebble starts its processes on first use: start them now

    async def start(self, warm: Callable[[int], object],
                    prime: tuple[str, ...] = ()) -> None:  # fmt: skip
        """Create the processes; each warms itself up before it takes a job.

        Args:
            warm: A picklable function run once in each new worker with the memory limit
                [MiB]: imports the heavy modules, loads the compiled kernels, sets the limit.
            prime: A command run to its end before the workers start (in the background:
                the service answers 503 "starting" meanwhile): :data:`PRIME_KERNELS` fills
                numba's cache, so that every worker loads the kernels from it, and none
                compiles them. A worker that compiled keeps some 230 MiB more address space
                (LLVM's), most of its limit, for good.
        """
        for name in _ONE_THREAD:
            os.environ.setdefault(name, "1")
        self._warm = warm
        if not prime:
            self._new_pool()
        self._watchdog = asyncio.create_task(self._watch(prime))

    async def _prime(self, command: tuple[str, ...]) -> None:
        proc = await asyncio.create_subprocess_exec(*command)
        try:
            code = await proc.wait()
        except asyncio.CancelledError:
            proc.kill()
            await proc.wait()
            raise
        if code:
            log.error("priming the kernel cache failed; the workers compile the kernels "
                      "themselves", extra={"exitcode": code})  # fmt: skip

    async def _watch(self, prime: tuple[str, ...]) -> None:
        if prime:
            await self._prime(prime)
            if self.draining:
                return
            self._new_pool()
        # A pool pebble marked broken keeps its surviving processes until it is replaced:
        # replace it now rather than at the next request or readiness probe.
        while not self.draining:
            self.check()
            await asyncio.sleep(_WATCH_PERIOD_S)

    def _read_reports(self) -> None:
        reports = self._reports
        while reports is not None and reports.poll():
            kind, pid = reports.recv()
            (self._warm_pids if kind == "warm" else self._started).add(pid)

    @property
    def warm_pids(self) -> set[int]:
        """Live workers of the current pool that have finished warming up."""
        self._read_reports()
        return self._warm_pids & _live_workers()

    @property
    def alive_pids(self) -> set[int]:
        """Live workers of the current pool (warm or still warming up)."""
        self._read_reports()
        return (self._started | self._warm_pids) & _live_workers()

    @property
    def ready(self) -> bool:
        """Every worker has warmed up and the service is not draining."""
        return self._pool is not None and not self.draining and len(self.warm_pids) >= self.workers

    def check(self) -> None:
        """Replace the pool now if pebble marked it broken while idle (for ``/readyz``)."""
        pool = self._pool
        if pool is not None and not self.draining and not pool.active:
            self._replace_broken(pool)

    def _replace_broken(self, broken: ProcessPool | None) -> None:
        """Replace ``broken`` with a fresh, warming pool, unless that was done already."""
        if broken is None or broken is not self._pool or self.draining:
            return
        self.restarts += 1
        log.error(
            "a worker process died while no job was running; replacing the process pool",
            extra={"restarts": self.restarts, "old_pids": sorted(self._started)},
        )  # fmt: skip
        self._new_pool()
        broken.stop()
        # join() stops the surviving processes (SIGTERM, then SIGKILL after pebble's grace):
        # off the event loop.
        threading.Thread(target=broken.join, name="pool-reaper", daemon=True).start()

    # ------------------------------------------------------------------------------- admission
    @asynccontextmanager
    async def slot(self) -> AsyncIterator[None]:
        """Hold one of the ``capacity`` admission slots for the block.

        Taken before the request body is read or parsed: a full service answers at once.

        Raises:
            ProblemError: 503 with Retry-After when starting, draining or full.
        """
        if self._pool is None or self.draining:
            raise problem(503, "unavailable", "The service is starting or shutting down.",
                          [(("server",), "unavailable", "not ready")],
                          {"Retry-After": str(self.retry_after_s)})  # fmt: skip
        if self.in_flight >= self.capacity:
            self.metrics.rejected.inc()
            raise problem(
                503, "saturated",
                f"All {self.capacity} planning slots are taken; retry shortly.",
                [(("server",), "saturated", f"{self.in_flight} jobs in flight")],
                {"Retry-After": str(self.retry_after_s)},
            )  # fmt: skip
        self.in_flight += 1
        self.metrics.in_flight.inc()
        try:
            yield
        finally:
            self.in_flight -= 1
            self.metrics.in_flight.dec()

    def _worker_died(self) -> ProblemError:
        return ProblemError(
            dataclasses.replace(WORKER_DIED, headers=(("Retry-After", str(self.retry_after_s)),))
        )

    def _submit(self, fn: Callable[..., Any], args: tuple[Any, ...], timeout: float) -> Any:
        pool = self._pool
        if pool is None or self.draining:
            raise problem(503, "unavailable", "The service is shutting down.",
                          [(("server",), "unavailable", "draining")],
                          {"Retry-After": str(self.retry_after_s)})  # fmt: skip
        try:
            return pool.schedule(fn, args=args, timeout=timeout)
        except RuntimeError:
            # pebble marked the pool broken (a worker died while none ran a job): nothing of
            # this job ran, so it is sent once to the replacement pool.
            self._replace_broken(pool)
            if self._pool is None:
                raise self._worker_died() from None
            try:
                return self._pool.schedule(fn, args=args, timeout=timeout)
            except RuntimeError:
                raise self._worker_died() from None

    async def run(self, fn: Callable[..., Any], *args: Any, timeout: float) -> Any:
        """Run ``fn(*args)`` in a worker and return its result (call inside :meth:`slot`).

        Args:
            fn: A picklable module-level function.
            args: Its picklable arguments.
            timeout: How long the job may take, counted from now [s]: the request's remaining
                deadline plus the grace period. Past it the answer is 504 at once and, if the
                job is running, its worker is terminated and replaced (pebble); a job still
                queued is left to expire by itself when a worker takes it (its own deadline
                check returns at once), which costs no process.

        Raises:
            ProblemError: 503 when draining or when the worker died, 504 when ``timeout``
                passes.
        """
        fut = self._submit(fn, args, timeout)
        try:
            return await asyncio.wait_for(asyncio.shield(asyncio.wrap_future(fut)), timeout)
        except TimeoutError:  # ours, or pebble's (which has terminated the worker already)
            self._abandon(fut, "deadline")
            raise problem(
                504, "deadline", f"The request did not finish within {timeout:.3g} s.",
                [(("body", "deadline_s"), "deadline_exceeded", "the deadline passed")],
            ) from None  # fmt: skip
        except asyncio.CancelledError:  # the request's task was cancelled (shutdown)
            self._abandon(fut, "cancelled")
            raise
        except ProcessExpired as err:
            self.replaced += 1
            log.error("a worker process died under a job; pebble replaces it",
                      extra={"pid": err.pid, "exitcode": err.exitcode})  # fmt: skip
            raise self._worker_died() from None
        except BrokenProcessPool:
            self._replace_broken(self._pool)
            raise self._worker_died() from None

    def _abandon(self, fut: Any, why: str) -> None:
        """Stop a job nobody waits for: a running one by terminating its worker."""
        if fut.running() and fut.cancel():
            self.replaced += 1
            log.warning("terminating a worker whose job outlived its deadline",
                        extra={"reason": why})  # fmt: skip

    async def stop(self) -> None:
        """Stop admitting and shut the processes down (queued work is dropped)."""
        self.draining = True
        if self._watchdog is not None:
            self._watchdog.cancel()
        pool, self._pool = self._pool, None
        if pool is not None:
            pool.stop()
            await asyncio.to_thread(pool.join)
