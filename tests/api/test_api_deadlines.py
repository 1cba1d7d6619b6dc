"""Deadlines that expire inside each planning stage: DeadlineExceeded naming it, and a 504.

The deadline of every test here passes while the plan runs, never before it starts: each
stage's own check is what stops it. Where the deadline lands is found by searching the deadline
(:func:`api_helpers.land_in_stage`), not by assuming how fast the machine is; the one test that
needs a stage hit exactly, every stage in turn, runs on a clock that ticks once per reading.
"""

from __future__ import annotations

import dataclasses
import re
import time
from typing import Any

import httpx
import pytest
from api_helpers import assert_problem, land_in_stage, make_settings, shipped_example
from fastapi.testclient import TestClient

from api import create_app
from api.errors import from_domain
from planner import (
    DEADLINE_STAGES,
    DeadlineExceeded,
    PlanArguments,
    TimingError,
    parse_request,
    plan,
)
from tests.tick_clock import TickClock

#: Path step of the heavy request [m]: the shipped circle sampled this finely has a few thousand
#: samples, so that every stage takes long enough to be hit by a deadline.
HEAVY_STEP = 0.00025


@pytest.fixture(scope="module")
def shipped() -> dict[str, dict[str, Any]]:
    """The shipped circle and square requests, as sent (from an app without its lifespan)."""
    client = TestClient(create_app(make_settings()))
    return {name: shipped_example(client, name) for name in ("circle", "square")}


@pytest.fixture(scope="module")
def circle(shipped: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The shipped circle request."""
    return shipped["circle"]


@pytest.fixture(scope="module")
def heavy(circle: dict[str, Any]) -> dict[str, Any]:
    """The circle sampled every :data:`HEAVY_STEP` (a few thousand IK solves and DP rungs)."""
    return {**circle, "interpolation": {"densify": True, "max_step_translation": HEAVY_STEP,
                                        "max_step_rotation": 0.01}}  # fmt: skip


def _plan_in_process(doc: dict[str, Any], deadline: float | None) -> str | None:
    """Plan ``doc``; the stage a DeadlineExceeded names, or None when the plan finished."""
    args: PlanArguments = parse_request(doc)
    options = dataclasses.replace(args.options, deadline=deadline)
    try:
        plan(args.robot, args.waypoints, start=args.start, options=options, limits=args.limits,
             process=args.process)
    except DeadlineExceeded as err:
        return err.stage
    return None


#: The deadline checks of a plan, in order: one after each stage's work; the precision check's
#: rounds (bisection: IK of the inserted samples, selection again) check after each part; the
#: jerk stage after each pass of its time warp and at its end (TOPP-RA and the jerk stage run
#: twice when the first timed path strays beyond the precision).
CHECKS = re.compile(r"sampling ik selection (precision ik selection )*precision "
                    r"(toppra jerk( jerk)* )+output")  # fmt: skip


@pytest.mark.parametrize("name", ["circle", "square"])  # the square needs a bisection round
def test_every_stage_checks_the_deadline_in_pipeline_order(
    name: str, shipped: dict[str, dict[str, Any]], monkeypatch: pytest.MonkeyPatch
) -> None:
    """With a deadline of n ticks the plan stops at its (n + 1)-th deadline check: n = 0, 1, ...
    walks through every check the plan makes, in order, until the plan finishes."""
    clock = TickClock()
    monkeypatch.setattr(time, "monotonic", clock)
    named: list[str] = []
    for n in range(200):
        clock.now = 0.0
        stage = _plan_in_process(shipped[name], deadline=n + 0.5)
        if stage is None:
            break
        named.append(stage)
    else:
        raise AssertionError(f"the plan made more than 200 deadline checks: {named}")
    assert CHECKS.fullmatch(" ".join(named)), named
    if name == "square":
        assert named.count("precision") > 1, f"no bisection round was checked: {named}"


@pytest.fixture(scope="module")
def heavy_in_process_time(heavy: dict[str, Any]) -> float:
    """How long the heavy plan takes here [s] (the end of the deadline search, no assertion)."""
    _plan_in_process(heavy, None)  # caches warm
    t0 = time.perf_counter()
    _plan_in_process(heavy, None)
    return time.perf_counter() - t0


@pytest.mark.parametrize("stage", DEADLINE_STAGES)
def test_a_deadline_expiring_inside_a_stage_names_that_stage(
    stage: str, heavy: dict[str, Any], heavy_in_process_time: float
) -> None:
    def outcome(d: float) -> str | None:
        return _plan_in_process(heavy, deadline=time.monotonic() + d)

    d, probes = land_in_stage(stage, outcome, 3.0 * heavy_in_process_time)
    assert d is not None, f"no deadline expired in stage {stage!r}; probes (d, stage): {probes}"
    assert d > 0.0


def _stage_of(resp: httpx.Response) -> str | None:
    """The stage a 504 names ("before": the worker's check before planning); None for a 200."""
    if resp.status_code == 200:
        return None
    body = assert_problem(resp, 504, ["body", "deadline_s"], "deadline_exceeded")
    named = re.search(r"stage '(\w+)'", body["detail"])
    return "before" if named is None else named.group(1)


@pytest.fixture(scope="module")
def heavy_http_time(client: TestClient, heavy: dict[str, Any]) -> float:
    """How long the heavy plan takes through the service [s] (no assertion)."""
    assert client.post("/v1/plan", json=heavy).status_code == 200
    t0 = time.perf_counter()
    assert client.post("/v1/plan", json=heavy).status_code == 200
    return time.perf_counter() - t0


@pytest.mark.parametrize("stage", DEADLINE_STAGES)
def test_a_deadline_expiring_inside_a_stage_is_a_504_naming_it(
    stage: str, client: TestClient, heavy: dict[str, Any], heavy_http_time: float
) -> None:
    """Through the real pool: 504 (not 422 "planning failed"), ``loc`` the deadline field."""
    answers: dict[float, httpx.Response] = {}

    def outcome(d: float) -> str | None:
        answers[d] = client.post("/v1/plan", json={**heavy, "deadline_s": d})
        return _stage_of(answers[d])

    d, probes = land_in_stage(stage, outcome, 3.0 * heavy_http_time)
    assert d is not None, f"no deadline expired in stage {stage!r}; probes (d, stage): {probes}"
    assert f"stage {stage!r}" in answers[d].json()["errors"][0]["msg"]


@pytest.mark.parametrize("stage", DEADLINE_STAGES)
def test_the_deadline_error_is_a_504_by_its_type(stage: str) -> None:
    """The mapping is by type: any stage is a 504, and a timing failure stays a 422."""
    p = from_domain(DeadlineExceeded(stage))
    assert p is not None and p.status == 504
    msg = str(DeadlineExceeded(stage))
    assert p.errors == ((("body", "deadline_s"), "deadline_exceeded", msg),)
    failed = from_domain(TimingError("toppra", "no feasible speed"))
    assert failed is not None and failed.status == 422
