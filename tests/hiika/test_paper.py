"""The paper's Table 5 joint vectors, mapped by FK: HIIKA recovers them, Algorithm 1 accepts."""

from __future__ import annotations

import numpy as np
import pytest

import hiika

from .conftest import wrapped

# Table 5 (4 decimals), HIIKA and NIKA rows for pose-1 and pose-2 [rad].
TABLE5 = [
    [1.0466, 1.5448, 1.6129, 1.0472, -1.0909, -1.5502],
    [1.0466, 1.5448, 4.7545, -1.0472, 2.0507, -1.5502],
    [1.0466, 1.5968, 1.5286, 1.0472, -1.0037, -1.5909],
    [1.0466, 1.5968, 4.6702, -1.0472, 2.1379, -1.5909],
    [0.7672, 1.0835, 2.6021, 1.0472, -2.0404, -1.0704],
    [0.7672, 1.0835, 5.7436, -1.0472, 1.1012, -1.0704],
    [0.7750, 1.0877, 2.5854, 1.0472, -2.0268, -1.0768],
    [0.7750, 1.0877, 5.7270, -1.0472, 1.1148, -1.0768],
    [1.0460, 1.5324, 1.6331, 1.0472, -1.1119, -1.5402],
    [1.0460, 1.5324, 4.7747, -1.0472, 2.0297, -1.5402],
    [1.0637, 1.9380, -3.0814, 0.5236, -0.9810, 0.0830],
    [1.0637, 1.9380, 0.0602, -0.5236, 2.1606, 0.0830],
    [0.7674, 2.1250, -1.9823, 0.5236, -2.2164, 0.3749],
    [0.7674, 2.1250, 1.1593, -0.5236, 0.9251, 0.3749],
    [1.0810, 1.9374, -3.1324, 0.5236, -0.9236, 0.0711],
    [1.0810, 1.9374, 0.0092, -0.5236, 2.2180, 0.0711],
]


@pytest.mark.parametrize("q", TABLE5)
def test_hiika_recovers_each_reported_vector_exactly(robot, q):
    q = np.array(q)
    res = hiika.solve_ik(robot, hiika.forward_kinematics(robot, q))
    assert res.n_solutions == 8
    d = np.max(np.abs(wrapped(res.q - q)), axis=1)
    assert np.nanmin(d) < 1e-9
    assert np.nanmax(res.position_error) <= 1e-10


@pytest.mark.parametrize("q", TABLE5[::4])
def test_papers_algorithm_accepts_within_epsilon_and_gamma(robot, q):
    T = hiika.forward_kinematics(robot, np.array(q))
    res = hiika.solve_ik(robot, T, method="paper")
    assert res.n_solutions >= 1
    # Its acceptance test: frame-6 position within epsilon = 1e-5 m, orientation within 1 deg.
    Tq = hiika.forward_kinematics(robot, res.solutions())
    T6 = np.linalg.inv(robot.T_6_tool)
    dp, dr = hiika.pose_errors(Tq @ T6, (T @ T6)[None])
    assert np.all(dp <= 1e-5) and np.all(dr <= np.deg2rad(1.0))
    np.testing.assert_allclose(res.orientation_error[res.exists], dr)
    # It is approximate (what the exact method is for): not all within 1e-9 rad.
    assert np.max(dr) > 1e-9


# ---- the reference data of the paper (the paper arm's reference file, copied here) ----
# Table 5 as the reference file gives it: HIIKA's and NIKA's solutions of pose-1 and pose-2
# (4 decimals). The paper's pose-2 HIIKA rows 1-2 repeat pose-1 solutions (a slip of the
# table: they map to pose-1, 4 mm apart), so pose-2 is its NIKA rows and HIIKA rows 3-4.
POSE1 = TABLE5[0:8]
POSE2 = TABLE5[10:16]


@pytest.mark.parametrize(("rows", "position", "angle_deg"), [
    # Pose-1's NIKA rows agree within 0.40 mm and 0.19 deg; all eight (each accepted at
    # gamma = 1 deg, so 2 deg apart at most) within 3.9 mm and 1.62 deg; pose-2's six within
    # 0.76 mm and 0.51 deg.
    (POSE1[4:], 1e-3, 0.3), (POSE1, 5e-3, 2.0), (POSE2, 1e-3, 0.6),
])
def test_fk_maps_the_papers_solutions_of_one_pose_to_one_pose(robot, rows, position, angle_deg):
    # What our FK says of the paper's own solutions: all of a pose's vectors, four branches,
    # give one pose (to the 4 decimals and the paper's acceptance). A sign slip in d3 or d5
    # (Appendix A prints 2T3 and 4T5 with the opposite sign of d) spreads pose-1's NIKA rows
    # 4 mm and pose-2's 17 cm.
    T = hiika.forward_kinematics(robot, np.array(rows))
    dp, dr = hiika.pose_errors(T[:, None], T[None, :])
    assert dp.max() <= position
    assert np.rad2deg(dr.max()) <= angle_deg


def test_the_papers_solution_pairs_are_elbow_axis_flips(robot):
    # Rows 2k and 2k+1 of Table 5 differ by the elbow-axis flip (q3 + pi, -q4, q5 + pi), the
    # bit f of our slots, to the 4 decimals (pi itself rounded: up to 9.3e-5 rad).
    from .oracles import elbow_axis_flip

    Q = np.array(TABLE5)
    d = np.abs(wrapped(elbow_axis_flip(robot, Q[0::2]) - Q[1::2]))
    assert d.max() <= 1e-4
    # and our IK puts each pair in slots s and s ^ 1
    for k in range(0, 16, 2):
        res = hiika.solve_ik(robot, hiika.forward_kinematics(robot, Q[k]))
        a = np.argmin(np.max(np.abs(wrapped(res.q - Q[k])), axis=1))
        b = np.argmin(np.max(np.abs(wrapped(res.q - Q[k + 1])), axis=1))
        assert b == a ^ 1, (k, a, b)
