"""Shared assertions of the API tests."""

from __future__ import annotations

from typing import Any

import httpx

PROBLEM = "application/problem+json"


def assert_problem(
    resp: httpx.Response, status: int, loc: list[Any] | None = None, type_: str | None = None
) -> dict[str, Any]:
    """Check an RFC 9457 problem: status, media type, members, and one error at ``loc``."""
    assert resp.status_code == status, resp.text
    assert resp.headers["content-type"].startswith(PROBLEM)
    body = resp.json()
    assert body["status"] == status
    assert {"type", "title", "status", "detail", "errors"} <= set(body)
    assert body["errors"], "a problem lists what went wrong"
    for item in body["errors"]:
        assert set(item) == {"loc", "type", "msg"}
    if loc is not None:
        locs = [e["loc"] for e in body["errors"]]
        assert loc in locs, f"{loc} not among {locs}"
    if type_ is not None:
        assert type_ in [e["type"] for e in body["errors"]]
    return body
