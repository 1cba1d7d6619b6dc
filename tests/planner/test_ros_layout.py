"""The "ros" layout is a ROS 2 trajectory_msgs/msg/JointTrajectory: it goes through rosbags' CDR
serializer (the message definitions of a real ROS 2 distribution) and comes back as the plan.

Also for every layout: no ``-0.0`` anywhere, and the summary before the samples.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

from planner import LAYOUTS, Trajectory, parse_request, plan, trajectory_to_dict
from planner.document import sample_nanoseconds

SQUARE = Path(__file__).resolve().parents[2] / "examples" / "square.json"
MSG = "trajectory_msgs/msg/JointTrajectory"
#: rosbags' Nodetype values (rosbags.typesys.base.Nodetype): a base type, a message, a sequence.
BASE, NAME, SEQUENCE = 1, 2, 4


@pytest.fixture(scope="module")
def traj(robot) -> Trajectory:
    """The first side of the example square, planned."""
    return plan(robot, parse_request(json.loads(SQUARE.read_text())).waypoints[:6].copy())


@pytest.fixture(scope="module", params=[Stores.ROS2_HUMBLE, Stores.ROS2_JAZZY])
def store(request) -> Typestore:
    return get_typestore(request.param)


def _build(store: Typestore, typename: str, value: Any) -> Any:
    """A rosbags message object from rosbridge JSON, walking the distribution's definition:
    a key missing or extra at any level is an error (the JSON is exactly the message)."""
    fields = store.fielddefs[typename][1]
    assert set(value) == {name for name, _ in fields}, (typename, sorted(value))
    cls = store.types[typename]
    return cls(**{name: _field(store, desc, value[name]) for name, desc in fields})


def _field(store: Typestore, desc: tuple, value: Any) -> Any:
    kind, sub = desc
    if kind == NAME:
        return _build(store, sub, value)
    if kind == BASE:
        assert sub[0] in ("string", "int32", "uint32"), sub
        assert isinstance(value, str if sub[0] == "string" else int), (sub, value)
        return value
    assert kind == SEQUENCE, desc
    (item_kind, item), _ = sub
    if item_kind == BASE and item[0] == "float64":
        assert all(isinstance(x, float) for x in value)
        return np.array(value, dtype=np.float64)
    return [_field(store, (item_kind, item), x) for x in value]


def test_the_ros_document_round_trips_through_ros2_cdr(traj: Trajectory, store: Typestore):
    doc = json.loads(json.dumps(trajectory_to_dict(traj, "ros"), allow_nan=False))
    raw = store.serialize_cdr(_build(store, MSG, doc["trajectory"]), MSG)
    msg = store.deserialize_cdr(raw, MSG)

    assert msg.header.stamp.sec == 0 and msg.header.stamp.nanosec == 0
    assert msg.header.frame_id == ""
    assert list(msg.joint_names) == list(traj.joint_names) == doc["joint_names"]
    assert len(msg.points) == traj.times.size
    for i, p in enumerate(msg.points):
        np.testing.assert_array_equal(p.positions, traj.positions[i])
        np.testing.assert_array_equal(p.velocities, traj.velocities[i])
        np.testing.assert_array_equal(p.accelerations, traj.accelerations[i])
        assert p.effort.size == 0
        assert 0 <= p.time_from_start.nanosec < 1_000_000_000
        ns = p.time_from_start.sec * 1_000_000_000 + p.time_from_start.nanosec
        assert ns == round(float(traj.times[i]) * 1e9), i


def test_sample_times_are_whole_nanoseconds_in_every_layout(traj: Trajectory):
    ns = np.array([round(float(t) * 1e9) for t in traj.times])
    assert np.all(np.diff(ns) > 0)
    cols = json.loads(json.dumps(trajectory_to_dict(traj, "columns")))
    pts = json.loads(json.dumps(trajectory_to_dict(traj, "points")))
    for times in (cols["time_from_start"], [p["time_from_start"] for p in pts["points"]]):
        # the float nearest to k ns prints with at most 9 decimals: no 0.036000000000000004
        assert [round(t * 1e9) for t in times] == ns.tolist()
        assert all(len(repr(t).split(".")[1]) <= 9 for t in times if "e" not in repr(t))


def test_a_last_step_under_a_nanosecond_stays_after_the_one_before():
    ns = sample_nanoseconds([0.0, 0.004, 0.008, 0.008 + 2e-10])
    assert ns.tolist() == [0, 4_000_000, 8_000_000, 8_000_001]
    np.testing.assert_array_equal(sample_nanoseconds([0.0, 0.001, 0.0025]),
                                  [0, 1_000_000, 2_500_000])  # fmt: skip


def _numbers(x: Any) -> list[float]:
    if isinstance(x, float):
        return [x]
    if isinstance(x, dict):
        return [y for v in x.values() for y in _numbers(v)]
    if isinstance(x, list):
        return [y for v in x for y in _numbers(v)]
    return []


@pytest.mark.parametrize("layout", LAYOUTS)
def test_no_negative_zero_in_any_layout(traj: Trajectory, layout: str):
    # The plan starts and ends at rest: its velocities hold zeros, some of them signed.
    v = np.asarray(traj.velocities)
    assert np.any(v == 0.0)
    text = json.dumps(trajectory_to_dict(traj, layout), allow_nan=False)
    assert "-0.0," not in text and "-0.0]" not in text and "-0.0}" not in text
    assert not any(math.copysign(1.0, x) < 0 and x == 0.0 for x in _numbers(json.loads(text)))


def test_negative_zeros_of_the_plan_are_written_as_zeros(traj: Trajectory):
    """A trajectory whose velocities are all -0.0: the document has 0.0 (the sign dropped)."""
    import dataclasses

    signed = dataclasses.replace(traj, velocities=np.full_like(traj.velocities, -0.0),
                                 accelerations=-np.abs(traj.accelerations) * 0.0)  # fmt: skip
    assert np.signbit(signed.velocities).all()
    for layout in LAYOUTS:
        assert not any(np.signbit(x) and x == 0.0
                       for x in _numbers(trajectory_to_dict(signed, layout)))  # fmt: skip


SAMPLES = {"columns": {"time_from_start", "positions", "velocities", "accelerations",
                       "tool_speed"},
           "points": {"points", "tool_speed"}, "ros": {"trajectory", "tool_speed"}}  # fmt: skip


@pytest.mark.parametrize("layout", LAYOUTS)
def test_the_summary_comes_before_the_samples(traj: Trajectory, layout: str):
    keys = list(trajectory_to_dict(traj, layout))
    first_sample = min(keys.index(k) for k in SAMPLES[layout])
    assert set(keys[first_sample:]) == SAMPLES[layout], keys
    assert keys.index("diagnostics") < first_sample
    for small in ("joint_names", "waypoint_times", "branches", "start"):
        assert keys.index(small) < first_sample, small
