"""Prometheus metrics: HTTP requests, planning stage times and outcomes (one registry per app)."""

from __future__ import annotations

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram

_LATENCY_BUCKETS = (0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30)


class Metrics:
    """The service's metrics, registered in their own registry so that apps do not clash.

    Attributes:
        registry: What ``GET /metrics`` exposes.
        requests: Requests by method, route template and status.
        latency: Request duration by method and route template [s].
        in_flight: Planning and IK jobs admitted and not finished.
        rejected: Jobs refused with 503 because the queue was full.
        stage_seconds: Planning stage wall time by stage [s]: the keys of the plan's
            ``diagnostics.stage_times`` ("sampling", "ik", "selection", "precision",
            "toppra", "jerk", "approach", "output"), the properties of
            :class:`api.schemas.StageTimes`.
        plan_outcomes: Plans by outcome (``ok`` or the failure's reason code).
    """

    def __init__(self) -> None:
        """Create and register every metric."""
        self.registry = CollectorRegistry(auto_describe=True)
        r = self.registry
        self.requests = Counter(
            "hiika_http_requests", "HTTP requests.", ["method", "route", "status"], registry=r
        )
        self.latency = Histogram(
            "hiika_http_request_duration_seconds", "HTTP request duration.", ["method", "route"],
            buckets=_LATENCY_BUCKETS, registry=r,
        )  # fmt: skip
        self.in_flight = Gauge("hiika_jobs_in_flight", "Jobs admitted, not finished.", registry=r)
        self.rejected = Counter("hiika_jobs_rejected", "Jobs refused (queue full).", registry=r)
        self.stage_seconds = Histogram(
            "hiika_plan_stage_seconds", "Planning stage wall time.", ["stage"],
            buckets=_LATENCY_BUCKETS, registry=r,
        )  # fmt: skip
        self.plan_outcomes = Counter(
            "hiika_plan_outcomes", "Plans by outcome.", ["outcome"], registry=r
        )
