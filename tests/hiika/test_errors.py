"""Bad input raises the documented errors, naming what and where."""

from __future__ import annotations

import numpy as np
import pytest

import hiika
from hiika import InvalidJoints, InvalidPose


def good_pose(robot):
    return hiika.forward_kinematics(robot, np.array([0.5, 2.0, 1.0, 0.5, -1.0, -1.0]))


def test_non_finite_pose(robot):
    T = np.stack([good_pose(robot)] * 3)
    T[2, 0, 3] = np.nan
    with pytest.raises(InvalidPose, match="pose 2 .*finite"):
        hiika.solve_ik(robot, T)


def test_non_rigid_pose(robot):
    T = np.stack([good_pose(robot)] * 2)
    T[1, :3, :3] *= 1.01
    with pytest.raises(InvalidPose, match="pose 1 .*orthonormal") as info:
        hiika.solve_ik(robot, T)
    assert info.value.index == 1


def test_reflection_and_bad_bottom_row(robot):
    T = good_pose(robot)
    R = T.copy()
    R[:3, 0] *= -1
    with pytest.raises(InvalidPose, match="reflection"):
        hiika.solve_ik(robot, R)
    B = T.copy()
    B[3, 0] = 0.5
    with pytest.raises(InvalidPose, match="bottom row"):
        hiika.solve_ik(robot, B)


@pytest.mark.parametrize("shape", [(4,), (3, 4), (2, 3, 3), (2, 2, 4, 4)])
def test_wrong_pose_shape(robot, shape):
    with pytest.raises(InvalidPose, match="shape"):
        hiika.solve_ik(robot, np.zeros(shape))


def test_bad_joints_and_seed(robot):
    with pytest.raises(InvalidJoints, match="shape"):
        hiika.forward_kinematics(robot, np.zeros(5))
    with pytest.raises(InvalidJoints, match="joint vector 1 .*finite"):
        hiika.forward_kinematics(robot, np.array([[0.0] * 6, [np.inf] + [0.0] * 5]))
    with pytest.raises(InvalidJoints, match="rows"):
        hiika.solve_ik(robot, np.stack([good_pose(robot)] * 3), seed=np.zeros((2, 6)))


def test_unknown_method(robot):
    with pytest.raises(ValueError, match="unknown IK method"):
        hiika.solve_ik(robot, good_pose(robot), method="newton")
