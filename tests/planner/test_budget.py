"""The budget of a plan (planner.budget) and the deadline checks inside the long loops.

Refusals are shown to come before the work by where they are raised: the refusal is a
:class:`BudgetExceeded` naming what it bounds, and the allocation it prevents (the jerk
stage's check grid, the path's samples) is replaced by one that fails the test if reached.
Deadlines passing inside a loop are placed there by a clock that advances by one at each
reading (the first check made inside the function called is the one that fires), and the
frame that raised is the loop's function.
"""

from __future__ import annotations

import importlib
import json
import time
from dataclasses import replace
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import pytest

import planner.ik_along_path as ik_along_path
import planner.time_law as time_law
from hiika import DeadlinePassed, forward_kinematics, load_robot, solve_ik
from planner import DeadlineExceeded, InvalidRequest, Limits, PlanOptions, parse_request, plan
from planner.budget import Budget, BudgetExceeded, path_sample_bound
from planner.ik_along_path import PathIK, select_branches
from planner.joint_path import build_path
from planner.path import sample_path
from planner.topp import max_path_speed_squared
from tests.tick_clock import TickClock

ROOT = Path(__file__).resolve().parents[2]
#: The module (``planner.plan`` is the function, re-exported over it).
plan_module = importlib.import_module("planner.plan")


@pytest.fixture(scope="module")
def square10() -> dict[str, Any]:
    """The shipped square's first 10 waypoints, the request of the issue's examples."""
    doc = json.loads((ROOT / "examples" / "square.json").read_text())
    return {"robot": doc["robot"], "waypoints": doc["waypoints"][:10]}


def _plan(doc: dict[str, Any], **limits: Any) -> None:
    a = parse_request(doc)
    lim = a.limits
    if limits:
        r = a.robot
        base = Limits(r.q_min, r.q_max, r.v_max, r.a_max, r.j_max)
        lim = replace(base, **limits)
    plan(a.robot, a.waypoints, options=a.options, limits=lim, start=a.start, process=a.process)


# ------------------------------------------------------------------------------------ schema
@pytest.mark.parametrize(
    ("edit", "loc"),
    [
        ({"limits": {"velocity_scale": 1e-4}}, ("limits", "velocity_scale")),
        ({"limits": {"velocity_scale": 1e-9}}, ("limits", "velocity_scale")),
        ({"interpolation": {"max_step_translation": 1e-12}},
         ("interpolation", "max_step_translation")),
        ({"limits": {"velocity": [1e-20] * 6}}, ("limits", "velocity", 0)),
        ({"limits": {"acceleration": [1e308] * 6}}, ("limits", "acceleration", 0)),
        ({"sample_period": 0.5}, ("sample_period",)),
    ],
)  # fmt: skip
def test_the_issues_values_are_refused_by_the_schema(
    square10: dict[str, Any], edit: dict[str, Any], loc: tuple[Any, ...]
) -> None:
    with pytest.raises(InvalidRequest) as info:
        parse_request({**square10, **edit})
    assert info.value.loc == loc


# ------------------------------------------------------------------------------------ budget
@pytest.fixture
def no_check_grid(monkeypatch: pytest.MonkeyPatch) -> None:
    """The jerk stage's check grid (the allocation the budget prevents) fails if built."""

    def refuse(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("the check grid was allocated")

    monkeypatch.setattr(time_law._CheckGrid, "build", refuse)


@pytest.mark.usefixtures("no_check_grid")
@pytest.mark.parametrize(
    ("edit", "limits", "loc"),
    [
        # Within the schema: 0.1 % of the speed makes the 0.6 s path last 195 s.
        ({"limits": {"velocity_scale": 1e-3}}, {}, ("limits", "velocity_scale")),
        ({"limits": {"velocity_scale": 1e-3, "acceleration_scale": 1e-3}}, {},
         ("limits", "velocity_scale")),
        # planner.plan's own callers pass limits the schema never saw.
        ({}, {"v_max": np.full(6, 1e-20)}, ("limits", "velocity")),
        ({}, {"a_max": np.full(6, 1e308)}, ("limits", "acceleration")),
        ({}, {"j_max": np.full(6, 1e-6)}, ("limits", "jerk")),
    ],
)  # fmt: skip
def test_a_long_motion_is_refused_before_the_check_grid(
    square10: dict[str, Any], edit: dict[str, Any], limits: dict[str, Any],
    loc: tuple[Any, ...],
) -> None:  # fmt: skip
    with pytest.raises(BudgetExceeded) as info:
        _plan({**square10, **edit}, **limits)
    err = info.value
    assert err.loc == loc
    assert err.quantity in ("check_points", "output_samples")
    assert err.needed > err.allowed


def test_a_fine_step_on_a_long_path_is_refused_before_sampling(
    square10: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Back and forth along the square's side, 1 m and more, at the 10 um floor."""

    def refuse(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("the path was sampled")

    monkeypatch.setattr(plan_module, "sample_path", refuse)
    wps = square10["waypoints"]
    doc = {**square10, "waypoints": [wps[0], wps[5]] * 60,
           "interpolation": {"max_step_translation": 1e-5}}  # fmt: skip
    with pytest.raises(BudgetExceeded) as info:
        _plan(doc)
    err = info.value
    assert err.loc == ("interpolation", "max_step_translation")
    assert err.quantity == "path_samples" and err.needed > err.allowed
    # What it says would fit, fits.
    fits = float(str(err).split(">= ")[1].split(" ")[0])
    a = parse_request({**doc, "interpolation": {"max_step_translation": fits * 1.01}})
    bound, _, _ = path_sample_bound(a.waypoints, a.options)
    assert bound <= err.allowed


@pytest.mark.parametrize("seed", range(6))
def test_the_path_sample_bound_holds_for_blended_paths(seed: int) -> None:
    """The bound from the request alone is at least what sampling makes (blends included)."""
    robot = load_robot("paper-arm")
    rng = np.random.default_rng(seed)
    q = rng.uniform(robot.q_min, robot.q_max, size=(8, 6))
    W = forward_kinematics(robot, q)
    radius = rng.uniform(0.0, 0.1, size=8)
    o = PlanOptions(max_step_translation=float(rng.uniform(1e-3, 2e-2)),
                    max_step_rotation=float(rng.uniform(5e-3, 0.1)))  # fmt: skip
    for r in (None, radius):
        path = sample_path(W, max_step_translation=o.max_step_translation,
                           max_step_rotation=o.max_step_rotation, blend_radius=r)  # fmt: skip
        bound, _, _ = path_sample_bound(W, o, r)
        assert len(path) <= bound


def test_of_memory_gives_each_quantity_the_whole_allowance() -> None:
    b = Budget.of_memory(100 * 2**20, 1234)
    assert b.max_output_samples == 1234
    assert 0 < b.max_check_points < b.max_path_samples


# --------------------------------------------------------------------------------- deadlines
@pytest.fixture
def ticks(monkeypatch: pytest.MonkeyPatch) -> TickClock:
    clock = TickClock()
    monkeypatch.setattr(time, "monotonic", clock)
    return clock


def _raised_in(tb: TracebackType | None) -> list[str]:
    names = []
    while tb is not None:
        names.append(tb.tb_frame.f_code.co_name)
        tb = tb.tb_next
    return names


def _line_path(n: int) -> tuple[np.ndarray, Any]:
    """A smooth joint path through n samples inside the paper arm's limits."""
    robot = load_robot("paper-arm")
    mid = 0.5 * (robot.q_min + robot.q_max)
    s = np.linspace(0.0, 1.0, n)[:, None]
    qs = mid + 0.3 * np.sin(2 * np.pi * s) * np.ones(6)
    lim = Limits(robot.q_min, robot.q_max, robot.v_max, robot.a_max, robot.j_max)
    return qs, lim


def test_a_deadline_inside_toppras_passes_names_toppra(ticks: TickClock) -> None:
    qs, lim = _line_path(50)
    path = build_path(qs, lim, lambda k: k)
    grid = np.linspace(0.0, path.s[-1], 3001)
    with pytest.raises(DeadlineExceeded) as info:
        max_path_speed_squared(grid, path, lim.v_max, lim.a_max, deadline=0.5)
    assert info.value.stage == "toppra"
    assert "_time_optimal_speed" in _raised_in(info.tb)


def test_a_deadline_between_ik_batches_names_ik(
    ticks: TickClock, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(ik_along_path, "IK_CHUNK", 4)
    robot = load_robot("paper-arm")
    qs, _ = _line_path(10)
    poses = forward_kinematics(robot, qs)
    with pytest.raises(DeadlineExceeded) as info:
        PathIK.solve(robot, poses, "hiika", deadline=0.5)
    assert info.value.stage == "ik"
    assert _raised_in(info.tb)[-2:] == ["solve", "check_deadline"]


def test_a_deadline_inside_the_paper_scan_stops_it(ticks: TickClock) -> None:
    robot = load_robot("paper-arm")
    qs, _ = _line_path(3)
    with pytest.raises(DeadlinePassed):
        try:
            solve_ik(robot, forward_kinematics(robot, qs), method="paper", deadline=0.5)
        except DeadlinePassed as err:
            assert "solve_paper" in _raised_in(err.__traceback__)
            raise


def test_a_deadline_between_the_dps_chunks_names_selection(ticks: TickClock) -> None:
    robot = load_robot("paper-arm")
    qs, lim = _line_path(2500)  # more rungs than one chunk of the DP
    poses = forward_kinematics(robot, qs)
    ticks.now = -1e9  # the IK itself runs without a deadline
    ik = PathIK.solve(robot, poses, "hiika")
    path = sample_path(poses, densify=False)
    with pytest.raises(DeadlineExceeded) as info:
        select_branches(ik, lim, None, PlanOptions(deadline=0.5 + ticks.now), path)
    assert info.value.stage == "selection"
    assert "select_dp" in _raised_in(info.tb)


def test_a_deadline_while_sampling_a_long_blended_path_names_sampling(
    ticks: TickClock,
) -> None:
    robot = load_robot("paper-arm")
    qs, _ = _line_path(600)
    W = forward_kinematics(robot, qs[::2] + np.tile([[0.0], [0.05]], (150, 6)))
    with pytest.raises(DeadlineExceeded) as info:
        sample_path(W, blend_radius=np.full(W.shape[0], 1e-3), deadline=0.5)
    assert info.value.stage == "sampling"
    assert "_blended" in _raised_in(info.tb)
