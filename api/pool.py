"""The planning process pool with bounded admission.

Planning is CPU-bound: it runs in worker processes (spawn start method: forked children kept the
listening socket and ignored SIGTERM, see the service notes), so the event loop stays free for
health checks. At most ``workers + queue_limit`` jobs are admitted; the next one is refused at
once with 503 and Retry-After rather than queued without bound.
"""

from __future__ import annotations

import asyncio
import logging
import multiprocessing
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from .errors import problem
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
        self._executor: ProcessPoolExecutor | None = None
        self._warmup: asyncio.Task[None] | None = None

    @property
    def ready(self) -> bool:
        """Every worker has imported the planner and the service is not draining."""
        return (
            self._executor is not None and not self.draining and len(self.warm_pids) >= self.workers
        )

    def _new_executor(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(
            max_workers=self.workers, mp_context=multiprocessing.get_context("spawn")
        )

    async def start(self, warm: Callable[[], int]) -> None:
        """Create the processes and warm each one in the background.

        Args:
            warm: A picklable function that imports the heavy modules and returns its pid.
        """
        self._executor = self._new_executor()
        loop = asyncio.get_running_loop()
        executor = self._executor

        async def warm_all() -> None:
            # Each warm-up sleeps briefly so that every process gets one (the pool spawns
            # processes on demand while none is idle).
            futs = [loop.run_in_executor(executor, warm) for _ in range(self.workers)]
            for fut in asyncio.as_completed(futs):
                try:
                    self.warm_pids.add(await fut)
                except Exception:
                    log.exception("worker warm-up failed")

        self._warmup = asyncio.create_task(warm_all())

    async def run(self, fn: Callable[..., Any], *args: Any, timeout: float) -> Any:
        """Run ``fn(*args)`` in a worker and return its result.

        Args:
            fn: A picklable module-level function.
            args: Its picklable arguments.
            timeout: How long to wait for it [s]; the work enforces its own deadline too, so
                this only guards against a worker that never answers.

        Raises:
            ProblemError: 503 when full or draining, 504 when ``timeout`` passes.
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
        try:
            fut: Future[Any] = self._executor.submit(fn, *args)
        except BrokenProcessPool:
            log.error("process pool broken; recreating it")
            self._executor = self._new_executor()
            raise problem(503, "unavailable", "A worker process died; retry shortly.",
                          [(("server",), "unavailable", "worker restarted")],
                          {"Retry-After": str(self.retry_after_s)}) from None  # fmt: skip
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
            log.error("process pool broken; recreating it")
            self._executor = self._new_executor()
            raise problem(503, "unavailable", "A worker process died; retry shortly.",
                          [(("server",), "unavailable", "worker restarted")],
                          {"Retry-After": str(self.retry_after_s)}) from None  # fmt: skip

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
