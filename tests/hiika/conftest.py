"""Fixtures of the kinematics tests: the paper arm, seeded random configurations, EAIK."""

from __future__ import annotations

import numpy as np
import pytest

import hiika
from hiika.kinematics import link_frames

N_RANDOM = 2000


@pytest.fixture(scope="session")
def robot() -> hiika.Robot:
    """The paper's arm."""
    return hiika.load_robot("paper-arm")


@pytest.fixture(scope="session")
def random_q(robot: hiika.Robot) -> np.ndarray:
    """2,000 seeded joint vectors inside the limits, (2000, 6) [rad]."""
    rng = np.random.default_rng(20261212)
    return rng.uniform(robot.q_min, robot.q_max, size=(N_RANDOM, 6))


@pytest.fixture(scope="session")
def eaik_robot(robot: hiika.Robot):
    """EAIK's analytical solver for the same arm (the independent oracle)."""
    from eaik.IK_Homogeneous import HomogeneousRobot

    F = link_frames(robot, np.zeros((1, 6)))[0]
    frames = np.concatenate([F, (F[5] @ robot.T_6_tool)[None]])
    bot = HomogeneousRobot(frames)
    assert bot.hasKnownDecomposition()
    return bot


def near_singular(robot: hiika.Robot, n: int, seed: int) -> dict[str, np.ndarray]:
    """Joint vectors drawn close to each singular set, (n, 6) per set [rad]."""
    rng = np.random.default_rng(seed)
    out = {}
    sets = {
        "q4=0": ((3, 0.0),),
        "q2=pi": ((1, np.pi),),
        "q5=-pi/2": ((4, -np.pi / 2),),
        # Two singular sets at once: the hardest poses for any 1-D search.
        "q4=0,q5=-pi/2": ((3, 0.0), (4, -np.pi / 2)),
        "q2=pi,q5=-pi/2": ((1, np.pi), (4, -np.pi / 2)),
        "q2=pi,q4=0": ((1, np.pi), (3, 0.0)),
    }
    for name, pins in sets.items():
        q = rng.uniform(robot.q_min, robot.q_max, size=(n, 6))
        for joint, value in pins:
            offsets = 10.0 ** rng.uniform(-8, -1, size=n) * rng.choice([-1, 1], size=n)
            q[:, joint] = np.clip(value + offsets, robot.q_min[joint], robot.q_max[joint])
        out[name] = q
    return out


def wrapped(d: np.ndarray) -> np.ndarray:
    """Angle differences wrapped to [-pi, pi)."""
    return (d + np.pi) % (2 * np.pi) - np.pi


def recovery_tol(q: np.ndarray) -> np.ndarray:
    """How far (rad) a correct solution may sit from the configuration that made the pose.

    Both are exact to ~1e-12 m, but joint angles are only determined up to the conditioning of
    the Jacobian, det J = -d3^2 d5 sin q2 sin^2 q4 cos q5 (ik-notes): near a singular set, exact
    solutions spread as 1 / |det J|.
    """
    cond = np.abs(np.sin(q[:, 1]) * np.sin(q[:, 3]) ** 2 * np.cos(q[:, 4]))
    return 1e-9 + 1e-12 / np.maximum(cond, 1e-300)
