"""The service's one settings object, read from ``HIIKA_*`` environment variables."""

from __future__ import annotations

import os
from functools import lru_cache

from pydantic import Field, SecretStr
from pydantic_settings import BaseSettings, SettingsConfigDict


def _cpu_count() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


class Settings(BaseSettings):
    """Service configuration; every field is read from ``HIIKA_<FIELD>`` (case-insensitive).

    Attributes:
        host: Address ``python -m api`` binds to.
        port: Port ``python -m api`` binds to.
        workers: Planning processes in the pool (default: the CPUs this process may use).
        queue_limit: Planning and IK jobs allowed to wait beyond the ones running; past it the
            service answers 503 with Retry-After at once.
        retry_after_s: The Retry-After value of a 503 [s].
        max_body_bytes: Largest request body accepted [bytes]; larger bodies get 413.
        max_waypoints: Most waypoints in one plan request.
        max_poses: Most poses in one IK request.
        max_joint_vectors: Most joint vectors in one FK request.
        max_samples: Most trajectory samples in one plan response.
        default_deadline_s: Deadline of a plan without ``deadline_s`` [s].
        max_deadline_s: Cap applied to a request's ``deadline_s`` [s].
        header_timeout_s: Time a connection may take to send a complete request head (request
            line and headers), from its opening or from the end of the previous response on it
            [s]; past it the server answers 408 and closes (a connection that has sent nothing
            is closed without an answer).
        body_timeout_s: Time a request may take to send its complete body, from the end of its
            head [s]; past it the service answers 408 and closes the connection.
        deadline_grace_s: How long past its deadline a job may keep its worker before the
            worker is terminated and replaced (the job's own checks normally stop it at the
            deadline; this is the last resort for work that does not) [s].
        worker_memory_mb: Address-space limit of each worker process (``RLIMIT_AS``) [MiB]; a
            job that needs more is answered 422. Measured (2 workers, one BLAS thread each):
            a warm worker maps 533 MiB (``VmSize``: numba's LLVM, numpy, scipy, toppra) and
            566 MiB after a plan of the square, with 260 MiB resident (``VmHWM``, 116 MiB of
            it shared libraries); the server holds 200 MiB. The default leaves each job about
            200 MiB beyond a warm worker, so that two workers at their limit, the server and
            the shared libraries stay within the compose file's 1 GiB per replica
            (200 + 2 x (260 + 200) - 116 = 1004 MiB).
    """

    model_config = SettingsConfigDict(env_prefix="HIIKA_", extra="forbid", frozen=True)

    host: str = "127.0.0.1"
    port: int = Field(default=8000, ge=0, le=65535)
    workers: int = Field(default_factory=_cpu_count, ge=1, le=256)
    queue_limit: int = Field(default=16, ge=0)
    retry_after_s: int = Field(default=1, ge=1)
    max_body_bytes: int = Field(default=2_000_000, ge=1024)
    max_waypoints: int = Field(default=2_000, ge=1)
    max_poses: int = Field(default=1_000, ge=1)
    max_joint_vectors: int = Field(default=10_000, ge=1)
    max_samples: int = Field(default=100_000, ge=2)
    default_deadline_s: float = Field(default=10.0, gt=0)
    max_deadline_s: float = Field(default=30.0, gt=0)
    header_timeout_s: float = Field(default=10.0, gt=0, le=3600)
    body_timeout_s: float = Field(default=30.0, gt=0, le=3600)
    deadline_grace_s: float = Field(default=1.0, gt=0, le=60)
    worker_memory_mb: int = Field(default=768, ge=256)
    auth_token: SecretStr | None = None
    cors_origins: list[str] = Field(default_factory=list)
    log_level: str = "info"
    log_json: bool = True


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    """The settings read once from the environment (tests pass their own to ``create_app``)."""
    return Settings()
