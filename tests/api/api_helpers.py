"""Shared settings and assertions of the API tests."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import httpx
from fastapi.testclient import TestClient

from api import Settings
from planner import DEADLINE_STAGES

PROBLEM = "application/problem+json"

#: Small limits so that the tests can cross each of them cheaply.
LIMITS = {
    "workers": 2,
    "queue_limit": 2,
    "max_body_bytes": 200_000,
    "max_waypoints": 120,
    "max_poses": 50,
    "max_joint_vectors": 100,
    "max_samples": 20_000,
    "default_deadline_s": 20.0,
    "max_deadline_s": 30.0,
}


def make_settings(**overrides: object) -> Settings:
    """Test settings: the small limits, no token, no CORS, whatever the environment says."""
    values = {**LIMITS, "auth_token": None, "cors_origins": [], **overrides}
    return Settings(**values)  # type: ignore[arg-type]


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


def shipped_example(client: TestClient, name: str) -> dict[str, Any]:
    """A request the package ships (``GET /v1/examples/{name}``); fails when it is missing.

    A missing example is a broken package, not a reason to test something smaller instead.
    """
    resp = client.get(f"/v1/examples/{name}")
    assert resp.status_code == 200, f"the package does not ship the {name!r} example: {resp.text}"
    doc: dict[str, Any] = resp.json()
    return doc


#: What a probe of :func:`land_in_stage` can report, in the order a plan reaches them: the
#: worker's own check before planning starts, the planner's stages, then "finished".
PROBE_ORDER: tuple[str | None, ...] = ("before", *DEADLINE_STAGES, None)


def land_in_stage(
    stage: str, outcome: Callable[[float], str | None], longest: float, *, probes: int = 60
) -> tuple[float | None, list[tuple[float, str | None]]]:
    """Search a relative deadline that expires inside ``stage``: bisection on the stage reached.

    No wall-clock threshold: the search only compares the stage each probe reports with the
    target (earlier: a later deadline, later or finished: an earlier one), so it adapts to the
    machine's speed. When another process takes the CPU between probes the order can mislead
    the bisection; once the bracket has shrunk to nothing it opens again around the last probe.

    Args:
        stage: The target, one of ``DEADLINE_STAGES``.
        outcome: Runs the work with a deadline ``d`` seconds ahead; returns the stage the
            deadline error names (``"before"`` for one that passed before planning started),
            or None when the work finished in time.
        longest: Upper end of the search [s]: a deadline at which the work usually finishes.
        probes: Most probes.

    Returns:
        The deadline that landed in ``stage`` (None if none did) and every probe (d, outcome).
    """
    rank = {s: i for i, s in enumerate(PROBE_ORDER)}
    target = rank[stage]
    lo, hi = 0.0, longest
    seen: list[tuple[float, str | None]] = []
    for _ in range(probes):
        d = 0.5 * (lo + hi)
        got = outcome(d)
        seen.append((d, got))
        if got == stage:
            return d, seen
        if rank[got] < target:
            lo = d
        else:
            hi = d
        if hi - lo < 1e-3 * longest:
            lo, hi = max(0.0, d - 0.05 * longest), d + 0.05 * longest
    return None, seen
