"""The fast paths of HIIKA's search return exactly what the vectorised path returns."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

import hiika

from .conftest import near_singular

search = importlib.import_module("hiika.search")


def _poses(robot: hiika.Robot) -> np.ndarray:
    rng = np.random.default_rng(31)
    groups = [rng.uniform(robot.q_min, robot.q_max, size=(40, 6))]
    groups += list(near_singular(robot, 12, 31).values())
    return hiika.forward_kinematics(robot, np.concatenate(groups))


@pytest.mark.parametrize("n", [1, 3])
def test_float_polish_of_few_brackets_is_bit_identical_to_the_vector_polish(
    robot: hiika.Robot, monkeypatch: pytest.MonkeyPatch, n: int
) -> None:
    T = _poses(robot)
    for i in range(0, T.shape[0] - n + 1, n):
        fast = hiika.solve_ik(robot, T[i : i + n])
        with monkeypatch.context() as m:
            m.setattr(search, "SCALAR_MAX", 0)
            vector = hiika.solve_ik(robot, T[i : i + n])
        np.testing.assert_array_equal(fast.q, vector.q)
        np.testing.assert_array_equal(fast.singular, vector.singular)
        np.testing.assert_array_equal(fast.position_error, vector.position_error)


def test_float_reaching_of_few_poses_is_bit_identical_to_the_vector_reaching(
    robot: hiika.Robot, monkeypatch: pytest.MonkeyPatch
) -> None:
    fabrik = importlib.import_module("hiika.fabrik")
    from hiika.core import targets

    T = _poses(robot)
    for n in (1, 4):
        for i in range(0, T.shape[0] - n + 1, n):
            tg = targets(robot, T[i : i + n])
            fast = fabrik.estimate_q1(robot, tg, delta=1e-7, tau=5)
            with monkeypatch.context() as m:
                m.setattr(fabrik, "_SCALAR_POSES", 0)
                vector = fabrik.estimate_q1(robot, tg, delta=1e-7, tau=5)
            np.testing.assert_array_equal(fast, vector)
