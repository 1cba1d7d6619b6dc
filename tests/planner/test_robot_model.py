"""planner.robot_model: a preset as an inline model (the flange's DH row read off its transform)."""

from __future__ import annotations

import numpy as np
import pytest

from hiika import forward_kinematics, load_robot, robot_names
from planner.robot_model import flange_row, preset_model, resolve_robot
from tests.api.test_examples_module import rot_x, rot_z, trans


def test_the_row_of_a_dh_transform_rebuilds_it() -> None:
    rng = np.random.default_rng(7)
    for _ in range(200):
        alpha, theta = rng.uniform(-np.pi, np.pi, 2)
        a, d = rng.uniform(-0.5, 0.5, 2)
        T = rot_x(alpha) @ trans(a, 0, 0) @ rot_z(theta) @ trans(0, 0, d)
        row = flange_row(T)
        assert row is not None
        again = rot_x(row.alpha) @ trans(row.a, 0, 0) @ rot_z(row.theta) @ trans(0, 0, row.d)
        assert np.abs(again - T).max() < 1e-14


def test_a_transform_that_is_no_dh_row_has_none() -> None:
    # A rotation about y, or an offset along y with no twist, is no RotX TransX RotZ TransZ.
    c, s = np.cos(0.3), np.sin(0.3)
    rot_y = np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])
    assert flange_row(rot_y) is None
    assert flange_row(trans(0.0, 0.1, 0.0)) is None


@pytest.mark.parametrize("name", robot_names())
def test_a_preset_as_a_model_is_the_same_arm(name: str) -> None:
    robot = load_robot(name)
    model = preset_model(robot)
    assert model is not None
    again = resolve_robot(model)
    q = np.random.default_rng(3).uniform(robot.q_min, robot.q_max, (500, 6))
    assert np.abs(forward_kinematics(again, q) - forward_kinematics(robot, q)).max() < 1e-14
    for key in ("q_min", "q_max", "v_max", "a_max", "j_max"):
        assert np.array_equal(getattr(again, key), getattr(robot, key)), key
    assert again.joint_names == robot.joint_names
