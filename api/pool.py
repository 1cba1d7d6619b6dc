"""The planning process pool with bounded admission.

Planning is CPU-bound: it runs in worker processes (spawn start method: forked children kept the
listening socket and ignored SIGTERM, see the service notes), so the event loop stays free for
health checks. At most ``workers + queue_limit`` jobs are admitted; the next one is refused at
once with 503 and Retry-After rather than queued without bound.

A worker that dies (killed by the kernel's OOM killer, by a container runtime or by hand) breaks
the whole ``ProcessPoolExecutor``: every job running or queued in it fails with
``BrokenProcessPool`` and every later submit raises it at once. The pool answers those jobs with a
503 problem (:data:`api.errors.WORKER_DIED`) and replaces the executor, once per breakage, with a
fresh one that is warmed again (``/readyz`` says ``starting`` until it is).
"""

from __future__ import annotations

import asyncio
import dataclasses
import logging
import multiprocessing
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from .errors import WORKER_DIED, ProblemError, problem
from .metrics import Metrics

log = logging.getLogger(__name__)


class WorkerPool:
    """A spawn-context process pool plus an admission counter.

    Args:
        workers: Number of worker processes.
        queue_limit: Jobs admitted beyond ``workers`` (waiting for a free process).
        retry_after_s: Retry-After of the 503 answered when full [s].
        metrics: Where the in-flight gauge and rejections go.
    """

    def __init__(self, workers: int, queue_limit: int, retry_after_s: int, metrics: Metrics):
        """Set the pool up; :meth:`start` creates the processes."""
        self.workers, self.capacity = workers, workers + queue_limit
        self.retry_after_s, self.metrics = retry_after_s, metrics
        self.in_flight = 0
        self.warm_pids: set[int] = set()
        self.draining = False
        #: Executors replaced after a worker died (since start).
        self.restarts = 0
        self._executor: ProcessPoolExecutor | None = None
        self._warmup: asyncio.Task[None] | None = None
        self._warm: Callable[[], int] | None = None

    @property
    def ready(self) -> bool:
        """Every worker has imported the planner and the service is not draining."""
        return (
            self._executor is not None and not self.draining and len(self.warm_pids) >= self.workers
        )

    def check(self) -> None:
        """Replace the executor now if a worker died while it was idle (for ``/readyz``).

        The executor's manager thread notices a dead worker at once and marks the executor
        broken (``_broken``, CPython's concurrent/futures/process.py has no public accessor);
        without this check only the next submit would find out.
        """
        executor = self._executor
        if executor is not None and getattr(executor, "_broken", False):
            self._replace_broken(executor)

    def _new_executor(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(
            max_workers=self.workers, mp_context=multiprocessing.get_context("spawn")
        )

    async def start(self, warm: Callable[[], int]) -> None:
        """Create the processes and warm each one in the background.

        Args:
            warm: A picklable function that imports the heavy modules and returns its pid.
        """
        self._warm = warm
        self._executor = self._new_executor()
        self._start_warmup(self._executor)

    def _start_warmup(self, executor: ProcessPoolExecutor) -> None:
        warm = self._warm
        if warm is None:
            return
        loop = asyncio.get_running_loop()

        async def warm_all() -> None:
            # Each warm-up sleeps briefly so that every process gets one (the pool spawns
            # processes on demand while none is idle). A process busy with a real job (after a
            # replacement, say) may leave its warm-up to a sibling: ask again for the missing
            # ones until every process has answered.
            while executor is self._executor and len(self.warm_pids) < self.workers:
                missing = self.workers - len(self.warm_pids)
                futs = [loop.run_in_executor(executor, warm) for _ in range(missing)]
                for fut in asyncio.as_completed(futs):
                    try:
                        pid = await fut
                    except Exception:
                        # A broken pool is replaced by the next job or /readyz, which warms
                        # the new one.
                        log.exception("worker warm-up failed")
                        return
                    if executor is self._executor:
                        self.warm_pids.add(pid)

        if self._warmup is not None:
            self._warmup.cancel()
        self._warmup = asyncio.create_task(warm_all())

    def _replace_broken(self, broken: ProcessPoolExecutor | None) -> None:
        """Replace ``broken`` with a fresh, warming executor, unless that was done already.

        Every job of a broken executor fails at once, so several requests report the same
        breakage; only the first replaces it (they all run on the event loop, one at a time).
        """
        if broken is None or broken is not self._executor or self.draining:
            return
        self.restarts += 1
        log.error(
            "a worker process died; replacing the process pool",
            extra={"restarts": self.restarts, "old_pids": sorted(self.warm_pids)},
        )
        self.warm_pids = set()
        self._executor = self._new_executor()
        # The broken executor's manager thread has already terminated its other processes.
        broken.shutdown(wait=False, cancel_futures=True)
        self._start_warmup(self._executor)

    def _worker_died(self, broken: ProcessPoolExecutor | None) -> ProblemError:
        self._replace_broken(broken)
        return ProblemError(
            dataclasses.replace(WORKER_DIED, headers=(("Retry-After", str(self.retry_after_s)),))
        )

    async def run(self, fn: Callable[..., Any], *args: Any, timeout: float) -> Any:
        """Run ``fn(*args)`` in a worker and return its result.

        Args:
            fn: A picklable module-level function.
            args: Its picklable arguments.
            timeout: How long to wait for it [s]; the work enforces its own deadline too, so
                this only guards against a worker that never answers.

        Raises:
            ProblemError: 503 when full or draining or when the worker died, 504 when
                ``timeout`` passes.
        """
        if self._executor is None or self.draining:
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
        executor = self._executor
        try:
            fut: Future[Any] = executor.submit(fn, *args)
        except BrokenProcessPool:
            # A worker died while this pool was idle: nothing of this job ran, so it is sent
            # once to the replacement pool.
            self._replace_broken(executor)
            executor = self._executor
            if executor is None:
                raise self._worker_died(None) from None
            try:
                fut = executor.submit(fn, *args)
            except BrokenProcessPool:
                raise self._worker_died(executor) from None
        # The slot is released when the work ends, not when the client gives up: an abandoned
        # job still occupies a process until its deadline stops it.
        self.in_flight += 1
        self.metrics.in_flight.inc()
        loop = asyncio.get_running_loop()

        def release(_: Future[Any]) -> None:
            try:
                loop.call_soon_threadsafe(self._release)
            except RuntimeError:  # the loop closed first (shutdown)
                pass

        fut.add_done_callback(release)
        try:
            return await asyncio.wait_for(asyncio.wrap_future(fut), timeout)
        except TimeoutError:
            raise problem(
                504, "deadline", f"The request did not finish within {timeout:.3g} s.",
                [(("body", "deadline_s"), "deadline_exceeded", "the deadline passed")],
            ) from None  # fmt: skip
        except BrokenProcessPool:
            raise self._worker_died(executor) from None

    def _release(self) -> None:
        self.in_flight -= 1
        self.metrics.in_flight.dec()

    async def stop(self) -> None:
        """Stop admitting, cancel queued work and shut the processes down."""
        self.draining = True
        if self._warmup is not None:
            self._warmup.cancel()
        if self._executor is not None:
            executor, self._executor = self._executor, None
            await asyncio.to_thread(executor.shutdown, wait=True, cancel_futures=True)
