"""Domain errors become problems by their type (:func:`api.errors.from_domain`); the 504
sentence; the body guard's timeout, size and disconnect; the CORS refusal as a problem."""

from __future__ import annotations

import asyncio
import json
import time

import pytest
from api_helpers import PROBLEM, assert_problem, make_settings
from fastapi.testclient import TestClient
from starlette.types import Receive, Scope, Send

from api import create_app, worker
from api.errors import deadline_problem, from_domain
from api.examples import TWO_POINTS
from api.metrics import Metrics
from api.middleware import RequestGuard
from hiika import InvalidPose
from planner import DEADLINE_STAGES, DeadlineExceeded, IKRefused, NonFiniteOutput, PlanRequest


def test_a_non_finite_output_is_a_bug_not_a_problem_of_the_request() -> None:
    assert from_domain(NonFiniteOutput(("positions",))) is None


def test_an_ik_refusal_is_a_planning_failure_of_the_whole_request() -> None:
    err = IKRefused(InvalidPose(3, "not a rigid transform"))
    p = from_domain(err, poses_field="waypoints")
    assert p is not None and (p.status, p.kind) == (422, "planning-failed")
    assert p.errors == ((("body",), "ik_failed", str(err)),)


def test_a_non_finite_output_answers_500(monkeypatch: pytest.MonkeyPatch) -> None:
    def non_finite(*args: object, **kwargs: object) -> None:
        raise NonFiniteOutput(("positions",))

    monkeypatch.setattr("planner.trajectory_document", non_finite)
    request = PlanRequest.model_validate(TWO_POINTS).model_dump(mode="json")
    res = worker.run_plan(request, 60.0, time.time(), 10**6)
    assert res.problem is not None and (res.problem.status, res.problem.kind) == (500, "internal")
    assert "NonFiniteOutput" in res.log_detail


# --- the 504 sentence --------------------------------------------------------------------------


@pytest.mark.parametrize("stage", ["queue", "worker", "solve", *DEADLINE_STAGES])
def test_a_deadline_problem_is_a_sentence_naming_the_deadline_and_where_it_passed(
    stage: str,
) -> None:
    p = deadline_problem(1e-6, stage)
    assert (p.status, p.kind) == (504, "deadline")
    assert p.detail.startswith("The request's deadline of 1e-06 s passed ")
    assert p.detail.endswith(".") and "  " not in p.detail
    assert p.errors[0][:2] == (("body", "deadline_s"), "deadline_exceeded")
    if stage in DEADLINE_STAGES:  # named as the planner names it (DeadlineExceeded)
        assert f"stage {stage!r}" in p.detail and f"stage {stage!r}" in p.errors[0][2]


def test_a_planning_deadline_names_its_stage_and_the_deadline() -> None:
    err = DeadlineExceeded("jerk")
    p = from_domain(err, poses_field="waypoints", deadline_s=2.5)
    assert p is not None and (p.status, p.kind) == (504, "deadline")
    assert p.errors == ((("body", "deadline_s"), "deadline_exceeded", str(err)),)
    assert p.detail == "The request's deadline of 2.5 s passed during planning, in stage 'jerk'."


def test_an_unknown_deadline_is_left_out_of_the_sentence() -> None:
    assert deadline_problem(None, "worker").detail == (
        "The request's deadline passed before its worker answered."
    )


# --- RequestGuard: body time, size, client gone ------------------------------------------------


def _guard(body_timeout_s: float = 0.05, max_body_bytes: int = 1000) -> tuple[RequestGuard, list]:
    called: list[bytes] = []

    async def app(scope: Scope, receive: Receive, send: Send) -> None:
        message = await receive()
        called.append(message["body"])
        await send({"type": "http.response.start", "status": 200, "headers": []})
        await send({"type": "http.response.body", "body": b"ok"})

    guard = RequestGuard(app, metrics=Metrics(), max_body_bytes=max_body_bytes,
                         json_paths={"/v1/fk"}, body_timeout_s=body_timeout_s)  # fmt: skip
    return guard, called


def _scope(method: str, headers: dict[str, str]) -> Scope:
    return {"type": "http", "method": method, "path": "/v1/fk", "headers":
            [(k.encode(), v.encode()) for k, v in headers.items()]}  # fmt: skip


def _serve(guard: RequestGuard, scope: Scope, messages: list[dict]) -> list[dict]:
    """Run one request; ``messages`` are what the client sends, then it goes silent."""
    sent: list[dict] = []

    async def receive() -> dict:
        if messages:
            return messages.pop(0)
        await asyncio.Event().wait()  # a client that never sends the rest
        raise AssertionError("unreachable")

    async def send(message: dict) -> None:
        sent.append(message)

    asyncio.run(guard(scope, receive, send))  # type: ignore[arg-type]
    return sent


def _problem_of(sent: list[dict]) -> tuple[int, dict[bytes, bytes], dict]:
    start, body = sent[0], sent[1]
    headers = dict(start["headers"])
    assert headers[b"content-type"].startswith(PROBLEM.encode())
    return start["status"], headers, json.loads(body["body"])


JSON_CHUNKED = {"content-type": "application/json", "transfer-encoding": "chunked"}


def test_a_body_that_stops_arriving_gets_408_and_closes_without_reaching_the_app() -> None:
    guard, called = _guard()
    part = {"type": "http.request", "body": b'{"positions": [', "more_body": True}
    status, headers, doc = _problem_of(_serve(guard, _scope("POST", JSON_CHUNKED), [part]))
    assert status == 408 and headers[b"connection"] == b"close"
    assert doc["errors"][0]["loc"] == ["body"] and doc["errors"][0]["type"] == "body_timeout"
    assert called == []


def test_a_body_that_passes_the_limit_while_streaming_gets_413_at_once() -> None:
    guard, called = _guard(body_timeout_s=3600.0)
    parts = [{"type": "http.request", "body": b"x" * 600, "more_body": True}] * 2
    status, headers, doc = _problem_of(_serve(guard, _scope("POST", JSON_CHUNKED), parts))
    assert status == 413 and headers[b"connection"] == b"close"
    assert called == []


def test_a_get_with_a_chunked_body_is_bounded_too() -> None:
    guard, called = _guard(body_timeout_s=3600.0)
    parts = [{"type": "http.request", "body": b"x" * 600, "more_body": True}] * 2
    scope = _scope("GET", {"transfer-encoding": "chunked"})
    status, _, _ = _problem_of(_serve(guard, scope, parts))
    assert status == 413 and called == []


def test_a_body_read_in_time_reaches_the_app_whole() -> None:
    guard, called = _guard(body_timeout_s=3600.0)
    parts = [{"type": "http.request", "body": b"[1,", "more_body": True},
             {"type": "http.request", "body": b"2]", "more_body": False}]  # fmt: skip
    sent = _serve(guard, _scope("POST", JSON_CHUNKED), parts)
    assert sent[0]["status"] == 200 and called == [b"[1,2]"]


def test_a_client_that_disconnects_mid_body_gets_nothing_and_the_app_is_not_called() -> None:
    guard, called = _guard(body_timeout_s=3600.0)
    parts = [{"type": "http.request", "body": b"[1,", "more_body": True},
             {"type": "http.disconnect"}]  # fmt: skip
    assert _serve(guard, _scope("POST", JSON_CHUNKED), parts) == [] and called == []


# --- CORS refusal ------------------------------------------------------------------------------


def test_a_refused_preflight_is_a_problem_naming_each_refused_header() -> None:
    c = TestClient(create_app(make_settings(cors_origins=["http://cell.local"])))
    resp = c.options("/v1/fk", headers={"origin": "http://evil.example",
                                        "access-control-request-method": "DELETE"})  # fmt: skip
    body = assert_problem(resp, 400, ["header", "origin"], "cors_refused")
    assert ["header", "access-control-request-method"] in [e["loc"] for e in body["errors"]]
    assert "http://evil.example" in body["detail"] and "DELETE" in body["detail"]
    assert "origin" in resp.headers["vary"].lower()  # Starlette's CORS headers are kept
