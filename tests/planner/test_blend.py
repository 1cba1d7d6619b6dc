"""Blended corners: inside the radius, G2 in position, C2 in orientation, exact elsewhere.

References are independent of the blend code's own numbers: distances to the waypoint and to
the original straight segments, finite differences along the sampled or densely evaluated
curve, scipy's rotations for the roll, and a minimiser for the deviation.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize_scalar
from scipy.spatial.transform import Rotation

from hiika import forward_kinematics, pose_errors
from planner import blend
from planner.blend import BLEND_CHORD_TOLERANCE
from planner.path import (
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


def zigzag(rng: np.random.Generator, m: int = 6) -> np.ndarray:
    """Waypoints 5-15 cm apart turning by random angles, with random orientations."""
    p = np.zeros(3)
    out = [pose(p, rng.uniform(-1.0, 1.0, 3))]
    for _ in range(m - 1):
        d = rng.normal(size=3)
        p = p + rng.uniform(0.05, 0.15) * d / np.linalg.norm(d)
        out.append(pose(p, rng.uniform(-1.0, 1.0, 3)))
    return np.stack(out)


def distance_to_segment(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of points x (k, 3) from the segment a-b."""
    d = b - a
    u = np.clip((x - a) @ d / (d @ d), 0.0, 1.0)
    return np.linalg.norm(x - (a + u[:, None] * d), axis=1)


def corner_of(path, waypoint: int):
    """The blend curve of a waypoint."""
    return next(c for c in path.curves if c is not None and c.waypoint == waypoint)


def test_zero_radii_are_todays_samples(rng):
    W = zigzag(rng)
    for densify in (True, False):
        today = sample_path(W, max_step_translation=0.01, densify=densify)
        for radii in (np.zeros(6), [0.05, 0, 0, 0, 0, 0.05]):  # first/last never blend
            p = sample_path(W, max_step_translation=0.01, densify=densify, blend_radius=radii)
            np.testing.assert_array_equal(p.poses, today.poses)
            np.testing.assert_array_equal(p.waypoint_samples, today.waypoint_samples)
            np.testing.assert_array_equal(p.segment, today.segment)
            np.testing.assert_array_equal(p.blend, np.full(len(p), -1))
            assert p.blend_reports == () and p.blend_warnings == ()


def test_curve_stays_inside_the_radius_and_the_rest_on_the_segments(rng):
    W = zigzag(rng)
    radii = np.array([0.0, 0.01, 0.02, 0.005, 0.015, 0.0])
    path = sample_path(W, blend_radius=radii)
    assert {r.waypoint for r in path.blend_reports} == {1, 2, 3, 4}
    x = path.poses[:, :3, 3]
    for i in (1, 2, 3, 4):
        zone = path.blend == i
        d = np.linalg.norm(x[zone] - W[i, :3, 3], axis=1)
        assert zone.sum() > 10 and d.max() <= radii[i] * (1 + 1e-12)
        # Dense evaluation of the whole curve, not only its samples.
        dense = blend.positions(corner_of(path, i), np.linspace(0.0, 1.0, 20001))
        assert np.linalg.norm(dense - W[i, :3, 3], axis=1).max() <= radii[i] * (1 + 1e-12)
    # Outside the zones every sample lies on its original segment, in position and rotation.
    for k in np.flatnonzero(path.blend < 0):
        s = int(path.segment[k])
        assert distance_to_segment(x[k : k + 1], W[s, :3, 3], W[s + 1, :3, 3])[0] < 1e-12
        a, b = W[s, :3, 3], W[s + 1, :3, 3]
        frac = np.linalg.norm(x[k] - a) / np.linalg.norm(b - a)
        ref = interpolate_poses(W[s], W[s + 1], np.array([frac]))[0]
        assert pose_errors(ref, path.poses[k])[1] < 1e-9


def test_steps_keep_the_bounds_and_the_chord_error(rng):
    W = zigzag(rng)
    path = sample_path(W, max_step_translation=0.004, max_step_rotation=0.03,
                       blend_radius=np.full(6, 0.02))  # fmt: skip
    dp, dr = pose_errors(path.poses[:-1], path.poses[1:])
    assert dp.max() <= 0.004 * (1 + 1e-12) and dr.max() <= 0.03 * (1 + 1e-12)
    assert dp.min() > 1e-6
    # The chords between samples stay within the tolerance of the curve (dense evaluation).
    for rep in path.blend_reports:
        c = corner_of(path, rep.waypoint)
        x = path.poses[path.blend == rep.waypoint, :3, 3]
        dense = blend.positions(c, np.linspace(0.0, 1.0, 40001))
        near = np.min([distance_to_segment(dense, x[k], x[k + 1]) for k in range(len(x) - 1)],
                      axis=0)  # fmt: skip
        assert near.max() <= BLEND_CHORD_TOLERANCE <= 1e-6  # far below 1e-4 m


def _normal_distance(x: np.ndarray, a: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Distance of points x (k, 3) from the line through a along unit u."""
    v = x - a
    return np.linalg.norm(v - (v @ u)[:, None] * u, axis=1)


@pytest.mark.parametrize("angle", [0.3, np.pi / 2, 2.6])
def test_position_is_tangent_and_curvature_continuous_at_both_ends(angle):
    r = 0.01
    W = np.stack([pose([-0.1, 0, 0]), pose([0, 0, 0], [0, 0, 0.4]),
                  pose([0.1 * np.cos(angle), 0.1 * np.sin(angle), 0], [0.3, 0, 0])])  # fmt: skip
    c = corner_of(sample_path(W, blend_radius=[0, r, 0]), 1)
    u_in, u_out = np.array([1.0, 0, 0]), np.array([np.cos(angle), np.sin(angle), 0])
    P1, P2 = -r * u_in, r * u_out
    h = np.array([1e-2, 5e-3, 2.5e-3, 1.25e-3])
    # Leaving the line with zero curvature: the distance from the line falls as the cube of the
    # distance along it (a tangent-only join, such as a circular arc, falls as the square).
    for t, a, u in ((h, P1, u_in), (1.0 - h, P2, u_out)):
        x = blend.positions(c, t)
        off = _normal_distance(x, a, u)
        assert np.all(off[:-1] / off[1:] > 7.0)
        # Tangent: the chord from the end point turns toward the line's direction.
        chord = (x - a) / np.linalg.norm(x - a, axis=1)[:, None]
        err = np.linalg.norm(chord - np.sign((x - a) @ u)[:, None] * u, axis=1)
        assert np.all(np.diff(err) < 0) and err[-1] < 1e-5
    # The discrete curvature of the sampled path (three consecutive samples, Menger) is 0 on
    # the line and tends to 0 at the zone's ends from inside.
    path = sample_path(W, blend_radius=[0, r, 0])
    x = path.poses[:, :3, 3]
    a, b = x[1:-1] - x[:-2], x[2:] - x[1:-1]
    la, lb = np.linalg.norm(a, axis=1), np.linalg.norm(b, axis=1)
    kappa = 2 * np.linalg.norm(np.cross(a, b), axis=1) / (la * lb * np.linalg.norm(a + b, axis=1))
    zone = np.flatnonzero(path.blend == 1)
    inner = kappa[zone[0] : zone[-1] - 1]  # centred on zone[0] + 1 ... zone[-1] - 1
    assert kappa[: zone[0] - 1].max() < 1e-6  # on the incoming line
    assert inner[0] < 0.1 * inner.max() and inner[-1] < 0.1 * inner.max()
    assert inner[0] < inner[1] < inner[2] and inner[-1] < inner[-2] < inner[-3]


def _rot_angle(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    return pose_errors(A, B)[1]


@pytest.mark.parametrize("angle", [0.7, np.pi / 2])
def test_orientation_is_continuous_and_smooth_across_the_zone(angle):
    r = 0.02
    end = [0.1 * np.cos(angle), 0.1 * np.sin(angle), 0.02]
    W = np.stack([pose([-0.1, 0, 0], [0.2, -0.1, 0]), pose([0, 0, 0], [0, 0.5, 0.4]),
                  pose(end, [0.5, 0.3, -0.2])])  # fmt: skip
    c = corner_of(sample_path(W, blend_radius=[0, r, 0]), 1)
    h = np.array([2e-2, 1e-2, 5e-3, 2.5e-3])
    # Against each line's slerp at the same distance along that line, the zone's orientation
    # differs by the cube of that distance: value, rate and acceleration agree at the join.
    for t, k in ((h, 0), (1.0 - h, 1)):
        T = blend.poses(c, t)
        A, B = W[k], W[k + 1]
        L = np.linalg.norm(B[:3, 3] - A[:3, 3])
        frac = (T[:, :3, 3] - A[:3, 3]) @ (B[:3, 3] - A[:3, 3]) / L**2
        ref = interpolate_poses(np.broadcast_to(A, T.shape), np.broadcast_to(B, T.shape), frac)
        err = _rot_angle(ref, T)
        assert np.all(err[:-1] / err[1:] > 7.0), err
    # Smooth within the zone: the angular rate per unit of curve parameter (finite
    # differences on a dense grid) has no jumps; it changes by O(step) between steps.
    t = np.linspace(0.0, 1.0, 4001)
    T = blend.poses(c, t)
    rel = Rotation.from_matrix(np.swapaxes(T[:-1, :3, :3], 1, 2) @ T[1:, :3, :3]).as_rotvec()
    w = rel / np.diff(t)[:, None]
    jump = np.linalg.norm(np.diff(w, axis=0), axis=1)
    assert jump.max() < 50 * np.median(jump) + 1e-9
    # The sampled path: no orientation jump at the zone's ends (steps there like their
    # neighbours').
    path = sample_path(W, blend_radius=[0, r, 0])
    zone = np.flatnonzero(path.blend == 1)
    _, dr = pose_errors(path.poses[:-1], path.poses[1:])
    for k in (zone[0], zone[-1]):
        ds = np.linalg.norm(np.diff(path.poses[k - 2 : k + 3, :3, 3], axis=0), axis=1)
        rate = dr[k - 2 : k + 2] / ds
        assert np.ptp(rate) < 0.05 * rate.max() + 1e-9


def test_radius_reduction_names_the_waypoint_and_segment():
    W = np.stack([pose([0, 0, 0]), pose([0.1, 0, 0]), pose([0.1, 0.03, 0]), pose([0.2, 0.03, 0])])
    path = sample_path(W, blend_radius=[0.0, 0.02, 0.02, 0.0])
    assert path.blend_warnings == (
        "waypoint 1: blend radius reduced from 0.02 m to 0.015 m (half of segment 1-2)",
        "waypoint 2: blend radius reduced from 0.02 m to 0.015 m (half of segment 1-2)",
    )
    reports = {r.waypoint: r for r in path.blend_reports}
    for i in (1, 2):
        assert reports[i].requested == 0.02 and reports[i].radius == pytest.approx(0.015, abs=1e-15)
        d = np.linalg.norm(path.poses[path.blend == i, :3, 3] - W[i, :3, 3], axis=1)
        assert d.max() <= 0.015 * (1 + 1e-12)
    # The two zones touch in the middle of segment 1-2: one sample there, no duplicate.
    dp, dr = pose_errors(path.poses[:-1], path.poses[1:])
    assert dp.min() > 1e-6
    mid = np.array([0.1, 0.015, 0.0])
    assert np.sum(np.linalg.norm(path.poses[:, :3, 3] - mid, axis=1) < 1e-12) == 1


def test_first_and_last_exact_and_unblended_waypoints_bit_for_bit(rng):
    W = zigzag(rng)
    path = sample_path(W, blend_radius=[0.03, 0.01, 0.0, 0.01, 0.0, 0.03])
    np.testing.assert_array_equal(path.poses[0], W[0])
    np.testing.assert_array_equal(path.poses[-1], W[-1])
    for i in (0, 2, 4, 5):
        np.testing.assert_array_equal(path.poses[path.waypoint_samples[i]], W[i])
    assert {r.waypoint for r in path.blend_reports} == {1, 3}


def test_blended_waypoint_sample_is_the_curve_point_nearest_the_corner(rng):
    W = zigzag(rng)
    path = sample_path(W, blend_radius=np.full(6, 0.01))
    for rep in path.blend_reports:
        i = rep.waypoint
        c = corner_of(path, i)
        res = minimize_scalar(lambda t, c=c, i=i: np.linalg.norm(
            blend.positions(c, np.array([t]))[0] - W[i, :3, 3]), bounds=(0.0, 1.0),
            method="bounded", options={"xatol": 1e-12})  # fmt: skip
        assert rep.deviation == pytest.approx(res.fun, abs=1e-9)
        assert 0.0 < rep.deviation < rep.radius
        k = path.waypoint_samples[i]
        zone = np.flatnonzero(path.blend == i)
        d = np.linalg.norm(path.poses[zone, :3, 3] - W[i, :3, 3], axis=1)
        assert zone[np.argmin(d)] == k
        assert np.linalg.norm(path.poses[k, :3, 3] - W[i, :3, 3]) == pytest.approx(res.fun,
                                                                                   abs=1e-9)
        # Samples before the middle belong to the incoming segment, the rest to the outgoing.
        assert np.all(path.segment[zone[zone < k]] == i - 1)
        assert np.all(path.segment[zone[zone >= k]] == i)


def test_midpoints_on_the_curve_lie_on_it(rng):
    W = zigzag(rng)
    path = sample_path(W, blend_radius=np.full(6, 0.02))
    path = path.with_roll(np.linspace(0.0, 0.3, len(path)))
    zone = np.flatnonzero(path.blend == 2)
    steps = np.array([zone[0], zone[3], zone[len(zone) // 2], zone[-2], zone[0] - 1])
    new, old_to_new = insert_midpoints(path, steps)
    inserted = np.setdiff1d(np.arange(len(new)), old_to_new)
    np.testing.assert_array_equal(new.poses[old_to_new], path.poses)
    c = corner_of(path, 2)
    t = np.linspace(0.0, 1.0, 200001)
    dense = blend.poses(c, t)
    for k, j in zip(np.sort(steps), inserted, strict=True):
        x = new.poses[j, :3, 3]
        if path.blend[k] == 2 and path.blend[k + 1] == 2:
            near = np.argmin(np.linalg.norm(dense[:, :3, 3] - x, axis=1))
            lo, hi = max(near - 1, 0), min(near + 1, len(t) - 1)
            d_line = min(distance_to_segment(x[None], dense[lo, :3, 3], dense[near, :3, 3])[0],
                         distance_to_segment(x[None], dense[near, :3, 3], dense[hi, :3, 3])[0])
            assert d_line < 1e-9
            assert _rot_angle(dense[near], new.poses[j]) < 2e-4  # within one dense step
            # Not the chord's midpoint: that is off the curve.
            chord = 0.5 * (path.poses[k, :3, 3] + path.poses[k + 1, :3, 3])
            assert np.linalg.norm(chord - x) > 1e-9
            assert new.blend[j] == 2
        else:  # a straight step: the Cartesian midpoint, outside the zone
            want = interpolate_poses(path.poses[k], path.poses[k + 1], 0.5)[0]
            np.testing.assert_array_equal(new.poses[j], want)
            assert new.blend[j] == -1
        assert new.roll[j] == pytest.approx(0.5 * (path.roll[k] + path.roll[k + 1]), abs=1e-15)
        assert new.segment[j] == path.segment[k]
        assert path.param[k] < new.param[j] < path.param[k + 1]
    # Bisecting again on the new path keeps the points on the curve.
    zone2 = np.flatnonzero(new.blend == 2)
    again, _ = insert_midpoints(new, zone2[:-1])
    x = again.poses[again.blend == 2, :3, 3]
    near = np.array([np.min(np.linalg.norm(dense[:, :3, 3] - p, axis=1)) for p in x])
    assert near.max() < 1e-6  # within the dense grid's spacing of the curve


def test_roll_interpolates_in_deviation_from_path():
    A, B = pose([0, 0, 0], [0.1, 0, 0]), pose([0.2, 0, 0], [0.1, 0.3, 0])
    roll = np.array([0.1, 0.5])
    u = np.array([0.0, 0.25, 0.5, 1.0])
    on = interpolate_poses(A, B, u)
    for i, ui in enumerate(u):
        on[i, :3, :3] = on[i, :3, :3] @ Rotation.from_euler("z", 0.1 + 0.4 * ui).as_matrix()
    dp, dr = deviation_from_path(np.stack([A, B]), on, np.zeros(4, dtype=np.int64), roll=roll)
    np.testing.assert_allclose(dp, 0.0, atol=1e-12)
    np.testing.assert_allclose(dr, 0.0, atol=1e-12)
    # Without the roll the same poses are off by the roll itself (a turn about the tool z).
    _, dr0 = deviation_from_path(np.stack([A, B]), on, np.zeros(4, dtype=np.int64))
    np.testing.assert_allclose(dr0, 0.1 + 0.4 * u, atol=1e-12)
    # Zero roll is today's measurement, bit for bit.
    X = on.copy()
    X[:, 1, 3] += 0.003
    a = deviation_from_path(np.stack([A, B]), X, np.zeros(4, dtype=np.int64))
    b = deviation_from_path(np.stack([A, B]), X, np.zeros(4, dtype=np.int64), roll=np.zeros(2))
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_roll_interpolates_in_midpoint_deviation(robot):
    q0 = np.array([1.0, 2.2, 1.4, 0.4, -1.0, -1.2])
    qs = q0 + np.linspace(0, 1, 4)[:, None] * np.array([0.05, -0.02, 0.03, 0.04, 0.05, -0.04])
    roll = np.array([0.0, 0.2, 0.3, -0.1])
    # Path poses whose targets (turned by the roll) are the FK of the joint path.
    T = forward_kinematics(robot, qs)
    P = T.copy()
    for i in range(4):
        P[i, :3, :3] = T[i, :3, :3] @ Rotation.from_euler("z", -roll[i]).as_matrix()
    dp, dr = midpoint_deviation(robot, qs, P, spline=False, roll=roll)
    mid = interpolate_poses(P[:-1], P[1:], np.full(3, 0.5))
    for k in range(3):
        mid[k, :3, :3] = mid[k, :3, :3] @ Rotation.from_euler(
            "z", 0.5 * (roll[k] + roll[k + 1])).as_matrix()
    want_p, want_r = pose_errors(forward_kinematics(robot, 0.5 * (qs[:-1] + qs[1:])), mid)
    np.testing.assert_allclose(dp, want_p, atol=1e-15)
    np.testing.assert_allclose(dr, want_r, atol=1e-12)
    # The turn is measured: the rolled targets are near the joint midpoints, the unturned
    # path poses are a roll away.
    assert dr.max() < 0.01
    _, dr0 = midpoint_deviation(robot, qs, P, spline=False)
    assert dr0.min() > 0.05
    # Zero roll: today's numbers, bit for bit.
    a = midpoint_deviation(robot, qs, T)
    b = midpoint_deviation(robot, qs, T, roll=np.zeros(4))
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_no_corner_no_blend_and_reversal_is_not_blended():
    straight = np.stack([pose([0, 0, 0]), pose([0.1, 0, 0]), pose([0.2, 0, 0])])
    p = sample_path(straight, blend_radius=[0, 0.02, 0])
    assert p.blend_reports == () and p.blend_warnings == ()
    np.testing.assert_array_equal(p.poses, sample_path(straight).poses)
    back = np.stack([pose([0, 0, 0]), pose([0.1, 0, 0]), pose([0.05, 0, 0])])
    p = sample_path(back, blend_radius=[0, 0.02, 0])
    assert p.blend_reports == ()
    assert p.blend_warnings == ("waypoint 1: not blended: the path reverses there",)
    np.testing.assert_array_equal(p.poses[p.waypoint_samples[1]], back[1])


def test_orientation_kink_on_a_straight_line_is_blended():
    W = np.stack([pose([0, 0, 0]), pose([0.1, 0, 0], [0, 0, 0.5]), pose([0.2, 0, 0])])
    p = sample_path(W, blend_radius=[0, 0.02, 0])
    (rep,) = p.blend_reports
    assert rep.deviation == pytest.approx(0.0, abs=1e-15)
    x = p.poses[:, :3, 3]
    np.testing.assert_allclose(x[:, 1:], 0.0, atol=1e-15)
    assert np.all(np.diff(x[:, 0]) > 0)


def test_merged_duplicates_take_the_first_radius_and_share_the_sample():
    W = np.stack([pose([0, 0, 0]), pose([0.1, 0, 0]), pose([0.1, 0, 0]), pose([0.1, 0.1, 0])])
    p = sample_path(W, blend_radius=[0, 0.01, 0.0, 0])
    (rep,) = p.blend_reports
    assert rep.waypoint == 1 and rep.radius == 0.01
    assert p.waypoint_samples[1] == p.waypoint_samples[2]


@pytest.mark.parametrize("bad, where", [([0, -0.01, 0], 1), ([0, np.nan, 0], 1),
                                        ([0, 0, np.inf], 2)])  # fmt: skip
def test_bad_radius_is_named(bad, where):
    W = np.stack([pose([0, 0, 0]), pose([0.1, 0, 0]), pose([0.1, 0.1, 0])])
    with pytest.raises(InvalidRequest) as err:
        sample_path(W, blend_radius=bad)
    assert err.value.loc == ("waypoints", where, "blend_radius") and err.value.index == where


def test_radius_of_the_wrong_shape():
    W = np.stack([pose([0, 0, 0]), pose([0.1, 0, 0]), pose([0.1, 0.1, 0])])
    with pytest.raises(InvalidRequest, match="blend_radius"):
        sample_path(W, blend_radius=[0.0, 0.01])


def test_blends_on_a_path_that_is_not_densified():
    W = np.stack([pose([0, 0, 0]), pose([0.1, 0, 0]), pose([0.1, 0.1, 0]), pose([0.2, 0.1, 0])])
    p = sample_path(W, densify=False, max_step_translation=0.002, blend_radius=[0, 0.01, 0, 0])
    dp, _ = pose_errors(p.poses[:-1], p.poses[1:])
    zone = p.blend == 1
    # The straight parts are single steps; the curve is sampled within the bounds.
    assert np.sum(p.blend < 0) == 3  # waypoints 0, 2, 3 (the zone ends where 1-2 goes straight)
    assert dp[np.flatnonzero(zone)[:-1]].max() <= 0.002
    np.testing.assert_array_equal(p.poses[p.waypoint_samples[[0, 2, 3]]], W[[0, 2, 3]])
