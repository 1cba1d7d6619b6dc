"""Domain errors become problems by their type (:func:`api.errors.from_domain`)."""

from __future__ import annotations

import time

import pytest

from api import worker
from api.errors import from_domain
from api.examples import TWO_POINTS
from hiika import InvalidPose
from planner import IKRefused, NonFiniteOutput, PlanRequest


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
