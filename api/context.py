"""The request id of the request being served, for log lines and problem documents."""

from __future__ import annotations

from contextvars import ContextVar

#: Empty outside a request.
request_id_var: ContextVar[str] = ContextVar("request_id", default="")
