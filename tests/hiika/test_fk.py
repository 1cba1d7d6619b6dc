"""Forward kinematics against the paper's Appendix A and an independent chain product."""

from __future__ import annotations

import numpy as np
from numpy import cos, sin

import hiika
from tests.arms import ALL_ARMS, arm

from . import oracles


def appendix_a(q: np.ndarray, d3: float, d5: float) -> np.ndarray:
    """The n, o, a, p expressions of Appendix A (frame 6 in frame 0), shape (n, 4, 4)."""
    c1, c2, c3, c4, c5, c6 = (cos(q[:, i]) for i in range(6))
    s1, s2, s3, s4, s5, s6 = (sin(q[:, i]) for i in range(6))
    u = s1 * s3 - c1 * c2 * c3
    v = c1 * s3 + s1 * c2 * c3
    nx = -c6 * (c5 * (c4 * u - c1 * s2 * s4) + s5 * (c3 * s1 + c1 * c2 * s3)) + s6 * (
        s4 * u + c1 * c4 * s2)
    ny = c6 * (c5 * (c4 * v + s1 * s2 * s4) + s5 * (c3 * c1 - s1 * c2 * s3)) - s6 * (
        s4 * v - s1 * c4 * s2)
    nz = -c6 * (c5 * (c2 * s4 - c3 * c4 * s2) + s2 * s3 * s5) - s6 * (c2 * c4 + c3 * s2 * s4)
    ox = s6 * (c5 * (c4 * u - c1 * s2 * s4) + s5 * (c3 * s1 + c1 * c2 * s3)) + c6 * (
        s4 * u + c1 * c4 * s2)
    oy = -s6 * (c5 * (c4 * v + s1 * s2 * s4) + s5 * (c3 * c1 - s1 * c2 * s3)) - c6 * (
        s4 * v - s1 * c4 * s2)
    oz = s6 * (c5 * (c2 * s4 - c3 * c4 * s2) + s2 * s3 * s5) - c6 * (c2 * c4 + c3 * s2 * s4)
    ax = s5 * (c4 * u - c1 * s2 * s4) - c5 * (c3 * s1 + c1 * c2 * s3)
    ay = -s5 * (c4 * v + s1 * s2 * s4) + c5 * (c3 * c1 - s1 * c2 * s3)
    az = s5 * (c2 * s4 - c3 * c4 * s2) - s2 * s3 * c5
    px = d5 * (s4 * u + c1 * c4 * s2) + d3 * c1 * s2
    py = -d5 * (s4 * v - s1 * c4 * s2) + d3 * s1 * s2
    pz = -d5 * (c2 * c4 + c3 * s4 * s2) - d3 * c2
    T = np.zeros((q.shape[0], 4, 4))
    T[:, :3, 0] = np.stack([nx, ny, nz], 1)
    T[:, :3, 1] = np.stack([ox, oy, oz], 1)
    T[:, :3, 2] = np.stack([ax, ay, az], 1)
    T[:, :3, 3] = np.stack([px, py, pz], 1)
    T[:, 3, 3] = 1
    return T


def chain(q: np.ndarray, robot: hiika.Robot) -> np.ndarray:
    """Eq. (1) link by link in plain Python, then Appendix A's 6T7: one pose (4, 4)."""
    T = np.eye(4)
    for i in range(6):
        a, al, d, th = robot.dh_a[i], robot.dh_alpha[i], robot.dh_d[i], q[i]
        ca, sa, ct, st = cos(al), sin(al), cos(th), sin(th)
        T = T @ np.array([[ct, -st, 0, a], [st * ca, ct * ca, -sa, -d * sa],
                          [st * sa, ct * sa, ca, d * ca], [0, 0, 0, 1]])
    T67 = np.array([[-1, 0, 0, 0.1415], [0, 0, -1, 0], [0, -1, 0, 0], [0, 0, 0, 1.0]])
    return T @ T67


def test_fk_matches_appendix_a(robot, random_q):
    """Appendix A's n, o, a, p against our frame 6.

    Appendix A's printed link matrices 2T3 and 4T5 carry -d3 and +d5 where eq. (1) with Table 1
    gives +d3 and -d5, and its p follows those printed matrices. We follow eq. (1) and Table 1
    (the reference data's FK of the initial configuration, p = (0, -0.6794, 0), confirms it), so
    the rotation must match Appendix A as printed and the position must match it with d3 and d5
    negated, i.e. exactly opposite to the printed p.
    """
    T = hiika.forward_kinematics(robot, random_q)
    T06 = T @ np.linalg.inv(robot.T_6_tool)
    printed = appendix_a(random_q, 0.2551, 0.2828)
    np.testing.assert_allclose(T06[:, :3, :3], printed[:, :3, :3], atol=1e-14)
    np.testing.assert_allclose(T06[:, :3, 3], -printed[:, :3, 3], atol=1e-14)
    np.testing.assert_allclose(T06, appendix_a(random_q, -0.2551, -0.2828), atol=1e-14)


def test_fk_matches_a_plain_chain_product(robot, random_q):
    for q in random_q[:200]:
        np.testing.assert_allclose(hiika.forward_kinematics(robot, q), chain(q, robot),
                                   atol=1e-14)


def test_initial_configuration_is_the_papers_figure_7(robot):
    # In the DH base frame the initial tool position is (0, -0.6794, 0) (d3 + d5 + a6 along -y).
    T = hiika.forward_kinematics(robot, np.deg2rad([90, 90, 90, 0, -90, -90]))
    np.testing.assert_allclose(T[:3, 3], [0, -(0.2551 + 0.2828 + 0.1415), 0], atol=1e-12)


def test_single_and_batch_shapes_agree(robot, random_q):
    Tb = hiika.forward_kinematics(robot, random_q[:5])
    assert Tb.shape == (5, 4, 4)
    for i in range(5):
        T1 = hiika.forward_kinematics(robot, random_q[i])
        assert T1.shape == (4, 4)
        np.testing.assert_array_equal(T1, Tb[i])


def test_fk_of_every_test_arm_chains_base_links_and_tool(random_q):
    # T_world_tool = T_world_base @ T_base_6(q) @ T_6_flange @ T_flange_tool, the links by
    # eq. (1) with theta = q + offset (tests/hiika/oracles.py, plain numpy): base and tool
    # transforms, theta offsets and link lengths as each test arm has them.
    for name in ALL_ARMS:
        r = arm(name)
        q = r.q_min + (r.q_max - r.q_min) * (random_q[:300] - random_q.min(0)) / np.ptp(
            random_q, axis=0)
        np.testing.assert_allclose(hiika.forward_kinematics(r, q), oracles.fk(r, q),
                                   atol=1e-14)
