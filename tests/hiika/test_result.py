"""The IK result's shapes: one pose without the leading n, a batch with it, the reason too."""

from __future__ import annotations

import numpy as np
import pytest

import hiika


@pytest.mark.parametrize("method", ["hiika", "analytic", "paper"])
def test_a_batch_result_has_a_leading_n_on_every_field_and_indexes_to_the_single_result(
    robot: hiika.Robot, method: str
) -> None:
    rng = np.random.default_rng(12)
    T = hiika.forward_kinematics(robot, rng.uniform(robot.q_min, robot.q_max, (3, 6)))
    far = np.eye(4)
    far[:3, 3] = [0.0, -0.6794, 0.0]  # out of reach (the README's example)
    T = np.concatenate([T, far[None]])
    batch = hiika.solve_ik(robot, T, method=method)
    assert batch.q.shape == (4, 8, 6) and batch.exists.shape == (4, 8)
    assert batch.reason.shape == (4,)
    assert batch.reason[0] == "" and "too far" in batch.reason[3]
    for i in range(4):
        one = hiika.solve_ik(robot, T[i], method=method)
        assert one.q.shape == (8, 6) and isinstance(one.reason, str)
        assert batch[i].reason == one.reason == batch.reason[i]
        np.testing.assert_array_equal(batch[i].q, one.q)
