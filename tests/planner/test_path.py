"""Cartesian sampling: step bounds, waypoints kept bit for bit, duplicates, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hiika import forward_kinematics, pose_errors
from planner.path import (
    DEDUPE_TRANSLATION,
    check_waypoints,
    deviation_from_path,
    insert_midpoints,
    interpolate_poses,
    midpoint_deviation,
    sample_path,
)
from planner.types import InvalidRequest


def pose(p, rotvec=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    T[:3, 3] = p
    return T


def random_waypoints(rng: np.random.Generator, m: int) -> np.ndarray:
    return np.stack([pose(rng.uniform(-0.3, 0.3, 3), rng.uniform(-1.5, 1.5, 3)) for _ in range(m)])


def test_steps_within_bounds_and_waypoints_exact(rng):
    W = random_waypoints(rng, 7)
    path = sample_path(W, max_step_translation=0.01, max_step_rotation=0.03)
    dp, dr = pose_errors(path.poses[:-1], path.poses[1:])
    assert dp.max() <= 0.01 + 1e-12
    assert dr.max() <= 0.03 + 1e-12
    np.testing.assert_array_equal(path.poses[path.waypoint_samples], W)
    assert path.waypoint_samples[0] == 0 and path.waypoint_samples[-1] == len(path) - 1
    assert np.all(np.diff(path.waypoint_samples) > 0)


def test_samples_lie_on_the_line_and_geodesic(rng):
    A, B = random_waypoints(rng, 2)
    path = sample_path(np.stack([A, B]), max_step_translation=0.02, max_step_rotation=0.02)
    s = np.linspace(0.0, 1.0, len(path))
    line = (1 - s)[:, None] * A[:3, 3] + s[:, None] * B[:3, 3]
    np.testing.assert_allclose(path.poses[:, :3, 3], line, atol=1e-12)
    _, ang_total = pose_errors(A, B)
    _, ang_from_a = pose_errors(np.broadcast_to(A, path.poses.shape), path.poses)
    np.testing.assert_allclose(ang_from_a, s * ang_total, atol=1e-9)


def test_rotation_in_place():
    A = pose([0.3, 0.0, 0.2])
    B = pose([0.3, 0.0, 0.2], [0.0, 0.0, 1.0])
    path = sample_path(np.stack([A, B]), max_step_rotation=0.05)
    assert len(path) == 21
    np.testing.assert_array_equal(path.poses[:, :3, 3], np.broadcast_to(A[:3, 3], (21, 3)))


def test_duplicates_are_merged_and_keep_their_request_index():
    A, B, C = pose([0, 0, 0]), pose([0.1, 0, 0]), pose([0.1, 0.1, 0])
    Bn = B.copy()
    Bn[0, 3] += 0.5 * DEDUPE_TRANSLATION
    path = sample_path(np.stack([A, B, B, Bn, C]), max_step_translation=0.05)
    ws = path.waypoint_samples
    assert ws[1] == ws[2] == ws[3]
    assert len(path) == 5  # 2 steps per 0.1 m segment, plus the end
    assert [path.request_index(int(k)) for k in range(len(path))] == [0, 1, 1, 4, 4]


def test_slow_drift_of_tiny_steps_is_not_dropped():
    steps = np.stack([pose([i * 0.6 * DEDUPE_TRANSLATION, 0, 0]) for i in range(5)])
    path = sample_path(steps, densify=False)
    d = np.abs(path.poses[path.waypoint_samples, 0, 3] - steps[:, 0, 3])
    assert d.max() < DEDUPE_TRANSLATION


def test_densify_false_keeps_the_waypoints(rng):
    W = random_waypoints(rng, 12)
    path = sample_path(W, densify=False)
    np.testing.assert_array_equal(path.poses, W)
    np.testing.assert_array_equal(path.waypoint_samples, np.arange(12))


@pytest.mark.parametrize(
    "spoil, reason",
    [
        (lambda T: T.__setitem__((0, 3), np.nan), "finite"),
        (lambda T: T.__setitem__((0, 0), 1.1), "orthonormal"),
        (lambda T: T.__setitem__((3, 0), 0.5), "bottom row"),
        (lambda T: T.__setitem__((slice(None), 2), -T[:, 2]), "reflection"),
    ],
)
def test_bad_waypoint_is_named(rng, spoil, reason):
    W = random_waypoints(rng, 5)
    spoil(W[3])
    with pytest.raises(InvalidRequest) as err:
        check_waypoints(W)
    assert err.value.field == "waypoints[3]" and err.value.index == 3
    assert reason in str(err.value)


def test_bad_step_bounds():
    W = np.stack([pose([0, 0, 0]), pose([0.1, 0, 0])])
    with pytest.raises(InvalidRequest, match="max_step_translation"):
        sample_path(W, max_step_translation=0.0)


def test_interpolation_endpoints(rng):
    A, B = random_waypoints(rng, 2)
    ends = interpolate_poses(np.stack([A, A]), np.stack([B, B]), np.array([0.0, 1.0]))
    np.testing.assert_array_equal(ends[0], A)
    dp, dr = pose_errors(ends[1], B)
    assert dp < 1e-12 and dr < 1e-12


def test_insert_midpoints_keeps_old_samples(rng):
    W = random_waypoints(rng, 3)
    path = sample_path(W, max_step_translation=0.1, max_step_rotation=0.5)
    new, old_to_new = insert_midpoints(path, [0, 2])
    assert len(new) == len(path) + 2
    np.testing.assert_array_equal(new.poses[old_to_new], path.poses)
    np.testing.assert_array_equal(new.poses[new.waypoint_samples], W)
    mid = interpolate_poses(path.poses[0], path.poses[1], 0.5)[0]
    np.testing.assert_array_equal(new.poses[1], mid)


def test_midpoint_deviation_shrinks_quadratically(robot, rng):
    q0 = np.array([1.0, 2.2, 1.4, 0.4, -1.0, -1.2])
    dq = np.array([0.2, -0.1, 0.15, 0.3, 0.25, -0.2])
    errs = []
    for n in (3, 5, 9):
        qs = q0 + np.linspace(0, 1, n)[:, None] * dq
        dp, _ = midpoint_deviation(robot, qs, forward_kinematics(robot, qs))
        errs.append(dp.max())
    # Halving the step quarters the chord error (to within the curvature's variation).
    assert 3.0 < errs[0] / errs[1] < 5.0 and 3.0 < errs[1] / errs[2] < 5.0


def test_deviation_from_path_is_the_distance_to_the_segment():
    A, B = pose([0, 0, 0]), pose([1, 0, 0], [0, 0, 0.4])
    X = interpolate_poses(A, B, np.array([0.25, 0.5]))
    X[:, 1, 3] += [0.01, 0.02]
    dp, dr = deviation_from_path(np.stack([A, B]), X, np.array([0, 0]))
    np.testing.assert_allclose(dp, [0.01, 0.02], atol=1e-12)
    np.testing.assert_allclose(dr, 0.0, atol=1e-12)


def test_rotation_log_and_exp_agree_with_scipy_at_every_angle():
    from hiika import rotation_exp, rotation_log

    rng = np.random.default_rng(7)
    axes = rng.normal(size=(3000, 3))
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    angles = np.concatenate([10 ** rng.uniform(-16, -1, 1000),
                             np.pi - 10 ** rng.uniform(-6, -1, 1000),
                             rng.uniform(0.0, np.pi, 1000)])  # fmt: skip
    rv = np.concatenate([axes * angles[:, None], np.zeros((1, 3))])
    M = Rotation.from_rotvec(rv).as_matrix()
    assert np.abs(rotation_exp(rv) - M).max() < 1e-14
    assert np.abs(rotation_log(M) - Rotation.from_matrix(M).as_rotvec()).max() < 1e-14
    # At pi both signs are the same rotation: the angle is what must agree.
    half_turns = Rotation.from_rotvec(np.pi * np.eye(3)).as_matrix()
    assert np.allclose(np.linalg.norm(rotation_log(half_turns), axis=1), np.pi, atol=1e-15)


# ------------------------------------------------------------------ quaternions <-> matrices
# The request names quaternion parts (w, x, y, z); scipy's arrays are scalar-last (x, y, z, w).
# hiika.quaternions_to_matrices (arrays; the one implementation, which the request's
# planner.request.pose_matrices uses) turns them into matrices,
# planner.request.matrix_to_quaternion back; each is pinned against scipy and against a
# rotation written out by hand, not only as a round trip.


def _quaternion_cases() -> np.ndarray:
    """Unit quaternions (k, 4) as (w, x, y, z): random, and the edge cases."""
    rng = np.random.default_rng(42)
    q = rng.normal(size=(500, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    s = np.sqrt(0.5)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    edges = np.array([
        [1.0, 0.0, 0.0, 0.0],  # identity
        [-1.0, 0.0, 0.0, 0.0],  # identity, negative w
        [0.0, 1.0, 0.0, 0.0],  # pi about x
        [0.0, 0.0, 1.0, 0.0],  # pi about y
        [0.0, 0.0, 0.0, 1.0],  # pi about z
        [0.0, *axis],  # pi about a random axis
        [0.0, s, -s, 0.0],  # pi about a diagonal
        [s, 0.0, 0.0, s],  # pi / 2 about z
        [-s, 0.0, 0.0, -s],  # the same rotation, negative w
        [-0.3, 0.5, 0.1, np.sqrt(1 - 0.35)],  # negative w, generic
        [np.cos(5e-9), np.sin(5e-9), 0.0, 0.0],  # 1e-8 rad about x
        [np.cos(np.pi / 2 - 1e-7), 0.0, np.sin(np.pi / 2 - 1e-7), 0.0],  # just short of pi
    ])  # fmt: skip
    return np.concatenate([edges, q, -q[:50]])


def _hamilton(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Quaternion product a b, both (w, x, y, z)."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                     w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])  # fmt: skip


def test_quaternions_to_matrices_match_scipy_scalar_last():
    from hiika import quaternions_to_matrices

    Q = _quaternion_cases()
    w, x, y, z = Q.T
    M = quaternions_to_matrices(w, x, y, z)
    ref = Rotation.from_quat(np.stack([x, y, z, w], axis=1)).as_matrix()  # scalar-last
    assert np.abs(M - ref).max() < 2e-15
    np.testing.assert_array_equal(M[0], np.eye(3))
    np.testing.assert_array_equal(M[1], np.eye(3))
    np.testing.assert_allclose(M[4], np.diag([-1.0, -1.0, 1.0]), atol=1e-16)  # pi about z
    np.testing.assert_allclose(M[7], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    np.testing.assert_array_equal(M[7], M[8])  # q and -q: one rotation


def test_quaternion_rotates_vectors_as_the_hamilton_product():
    """R(q) v == q (0, v) q*, written out by hand (no scipy, no planner code)."""
    from hiika import quaternions_to_matrices

    Q = _quaternion_cases()
    M = quaternions_to_matrices(*Q.T)
    v = np.array([0.3, -1.2, 0.7])
    for i in range(0, Q.shape[0], 7):
        conj = Q[i] * [1, -1, -1, -1]
        rotated = _hamilton(_hamilton(Q[i], np.array([0.0, *v])), conj)[1:]
        np.testing.assert_allclose(M[i] @ v, rotated, atol=1e-14)


def test_matrix_to_quaternion_matches_scipy_and_names_the_parts():
    from hiika import quaternions_to_matrices
    from planner.request import matrix_to_quaternion

    Q = _quaternion_cases()
    M = quaternions_to_matrices(*Q.T)
    for i in range(Q.shape[0]):
        d = matrix_to_quaternion(M[i])
        assert set(d) == {"w", "x", "y", "z"} and d["w"] >= 0.0
        got = np.array([d["w"], d["x"], d["y"], d["z"]])
        x, y, z, w = Rotation.from_matrix(M[i]).as_quat()
        want = np.array([w, x, y, z])
        # The same rotation: +-q (at angle pi, w = 0, both signs are canonical).
        assert min(np.abs(got - want).max(), np.abs(got + want).max()) < 1e-15
        assert min(np.abs(got - Q[i]).max(), np.abs(got + Q[i]).max()) < 1e-15
        assert abs(np.linalg.norm(got) - 1.0) < 1e-15
    assert matrix_to_quaternion(np.eye(3)) == {"w": 1.0, "x": 0.0, "y": 0.0, "z": 0.0}
    d = matrix_to_quaternion(np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]))
    np.testing.assert_allclose([d["w"], d["x"], d["y"], d["z"]], [np.sqrt(0.5), 0, 0, np.sqrt(0.5)],
                               atol=1e-16)  # fmt: skip
