"""Cartesian path sampling: straight lines in position and slerp in orientation between waypoints.

A request's waypoints are checked (finite, rigid), near-duplicates are merged, and each segment is
cut into equal steps no longer than ``max_step_translation`` [m] and ``max_step_rotation`` [rad].
Every request waypoint keeps its sample index, so that errors and timings can be reported per
request waypoint. After IK, :func:`midpoint_deviation` is MoveIt's 2024 precision check: the FK of
the joint-space midpoint of a step against the Cartesian midpoint of the same step.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline, make_interp_spline

from hiika import (
    InvalidPose,
    Robot,
    check_poses,
    forward_kinematics,
    pose_errors,
    rotation_exp,
    rotation_log,
)

from .types import FloatArray, InvalidRequest

#: Consecutive waypoints closer than both tolerances are one waypoint (they share a sample).
#: Chosen below the 1e-6 m / 1e-6 rad to which a plan reproduces each waypoint, and well above
#: the spacing (about 1e-9) at which TOPP-RA already pays a 13 % duration penalty.
DEDUPE_TRANSLATION = 1e-7  # m
DEDUPE_ROTATION = 1e-7  # rad

#: Allowed deviation of a waypoint's rotation block from orthonormality, and of its bottom row.
RIGID_TOLERANCE = 1e-6


@dataclass(frozen=True)
class SampledPath:
    """Cartesian samples of a path and where the request's waypoints sit among them.

    Attributes:
        poses: Samples ``T_world_tool``, shape (n, 4, 4) [m]; consecutive samples lie on one
            straight-line/slerp segment between two request waypoints.
        waypoint_samples: Sample index of each request waypoint, shape (m,) (int),
            non-decreasing; merged duplicates share a sample.
        segment: The request segment (from waypoint r to r + 1) each sample lies on, shape
            (n,) (int); a waypoint's own sample belongs to the segment it starts.
        blend: The request waypoint whose blend zone the sample lies in, -1 outside blends,
            shape (n,) (int).
        roll: Rotation about the tool's z axis added to each sample [rad], shape (n,); chosen
            by :mod:`planner.redundancy` where the request leaves it free, else 0.
    """

    poses: FloatArray
    waypoint_samples: NDArray[np.int64]
    segment: NDArray[np.int64] = field(default=None)  # type: ignore[assignment,arg-type]
    blend: NDArray[np.int64] = field(default=None)  # type: ignore[assignment,arg-type]
    roll: FloatArray = field(default=None)  # type: ignore[assignment,arg-type]

    def __post_init__(self) -> None:
        n = self.poses.shape[0]
        if self.segment is None:
            ws = self.waypoint_samples
            seg = np.searchsorted(ws, np.arange(n), side="right") - 1
            object.__setattr__(self, "segment",
                               np.clip(seg, 0, max(ws.shape[0] - 2, 0)).astype(np.int64))
        if self.blend is None:
            object.__setattr__(self, "blend", np.full(n, -1, dtype=np.int64))
        if self.roll is None:
            object.__setattr__(self, "roll", np.zeros(n))

    @property
    def targets(self) -> FloatArray:
        """The poses the IK solves, shape (n, 4, 4): each sample turned by its roll about its
        tool z axis, ``poses[i] @ RotZ(roll[i])``."""
        if not np.any(self.roll):
            return self.poses
        c, s = np.cos(self.roll), np.sin(self.roll)
        rz = np.zeros((len(self), 4, 4))
        rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1] = c, -s, s, c
        rz[:, 2, 2] = rz[:, 3, 3] = 1.0
        return self.poses @ rz

    def with_roll(self, roll: ArrayLike) -> SampledPath:
        """This path with the given roll per sample, shape (n,) [rad]."""
        return replace(self, roll=np.asarray(roll, dtype=np.float64).copy())

    def __len__(self) -> int:
        """Number of samples n."""
        return int(self.poses.shape[0])

    def request_index(self, sample: int) -> int:
        """The request waypoint a sample belongs to (for error messages).

        A sample strictly between two request waypoints belongs to the later one: it is the first
        waypoint that cannot be reached along the path. A sample shared by merged duplicates
        belongs to the first of them.
        """
        r = int(np.searchsorted(self.waypoint_samples, sample, side="left"))
        return min(r, self.waypoint_samples.shape[0] - 1)


def check_waypoints(waypoints: ArrayLike, *, field: str = "waypoints") -> FloatArray:
    """Return the waypoints as float64, shape (m, 4, 4), after checking they are rigid.

    Args:
        waypoints: Tool poses in the world frame, shape (m, 4, 4) [m].
        field: Name of the request field the errors are located in.

    Raises:
        InvalidRequest: wrong shape, non-finite values, or a matrix that is not a rigid transform,
            naming the waypoint (``loc=("waypoints", 3)``, ``index=3``).
    """
    try:
        arr = np.asarray(waypoints, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InvalidRequest((field,), f"{field} must be an array of 4x4 matrices: {err}") from err
    if arr.ndim != 3 or arr.shape[1:] != (4, 4):
        raise InvalidRequest((field,), f"{field} must have shape (m, 4, 4), got {arr.shape}")
    try:
        check_poses(arr, tol=RIGID_TOLERANCE)
    except InvalidPose as err:
        i = int(err.index or 0)
        raise InvalidRequest((field, i), f"waypoint {i}: {err.reason}", index=i) from err
    return arr


def interpolate_poses(T_a: ArrayLike, T_b: ArrayLike, s: ArrayLike) -> FloatArray:
    """Poses along the straight line / slerp from ``T_a`` to ``T_b``.

    Args:
        T_a: Start poses, shape (k, 4, 4) or (4, 4).
        T_b: End poses, same shape.
        s: Fractions in [0, 1], shape (k,) (broadcast against the poses).

    Returns:
        Poses, shape (k, 4, 4): position ``p_a + s (p_b - p_a)``, rotation
        ``R_a exp(s log(R_a^T R_b))`` (the shorter geodesic); ``s = 0`` gives ``T_a`` exactly.
    """
    A = np.asarray(T_a, dtype=np.float64)
    B = np.asarray(T_b, dtype=np.float64)
    s = np.asarray(s, dtype=np.float64)
    k = max(A.reshape(-1, 4, 4).shape[0], B.reshape(-1, 4, 4).shape[0], s.size)
    A = np.broadcast_to(A.reshape(-1, 4, 4), (k, 4, 4))
    B = np.broadcast_to(B.reshape(-1, 4, 4), (k, 4, 4))
    s = np.broadcast_to(s.reshape(-1), (k,))
    rel = rotation_log(np.swapaxes(A[:, :3, :3], 1, 2) @ B[:, :3, :3])
    return _along(A, B, rel, s)


def _along(A: FloatArray, B: FloatArray, rel: FloatArray, s: FloatArray) -> FloatArray:
    """:func:`interpolate_poses` given ``rel = log(R_a^T R_b)``, shape (k, 3)."""
    out = np.zeros((s.shape[0], 4, 4))
    out[:, :3, :3] = A[:, :3, :3] @ rotation_exp(rel * s[:, None])
    # p_a + s (p_b - p_a) rather than (1 - s) p_a + s p_b: exact when the position is constant.
    out[:, :3, 3] = A[:, :3, 3] + s[:, None] * (B[:, :3, 3] - A[:, :3, 3])
    out[:, 3, 3] = 1.0
    at_a = s == 0.0
    out[at_a] = A[at_a]
    return out


def _dedupe(waypoints: FloatArray) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Indices of the kept waypoints, and the kept index each request waypoint maps to."""
    m = waypoints.shape[0]
    dp, dr = pose_errors(waypoints[:-1], waypoints[1:])
    near = np.concatenate([[False], (dp < DEDUPE_TRANSLATION) & (dr < DEDUPE_ROTATION)])
    keep = ~near
    # A run of sub-tolerance steps must not drift away unnoticed: compare each flagged waypoint
    # with the last kept one (a loop over the rare flagged waypoints only).
    last = 0
    for i in np.flatnonzero(near):
        kept_before = np.flatnonzero(keep[:i])
        last = int(kept_before[-1]) if kept_before.size else 0
        ep, er = pose_errors(waypoints[last], waypoints[i])
        if ep >= DEDUPE_TRANSLATION or er >= DEDUPE_ROTATION:
            keep[i] = True
    kept = np.flatnonzero(keep)
    mapping = np.cumsum(keep) - 1
    assert mapping[0] == 0 and kept.shape[0] == mapping[-1] + 1 and m == mapping.shape[0]
    return kept, mapping


def sample_path(
    waypoints: ArrayLike,
    *,
    max_step_translation: float = 0.005,
    max_step_rotation: float = 0.05,
    densify: bool = True,
) -> SampledPath:
    """Sample the Cartesian path through the waypoints.

    Args:
        waypoints: Tool poses in the world frame, shape (m, 4, 4) [m], m >= 1.
        max_step_translation: Largest distance between consecutive samples [m], > 0.
        max_step_rotation: Largest rotation between consecutive samples [rad], > 0.
        densify: Cut each segment into equal steps within both bounds; False takes the (merged)
            waypoints as the samples, for a path that is already dense.

    Returns:
        The samples and the sample index of each request waypoint. Consecutive waypoints within
        :data:`DEDUPE_TRANSLATION` and :data:`DEDUPE_ROTATION` of the last kept one are merged.

    Raises:
        InvalidRequest: malformed waypoints (see :func:`check_waypoints`) or step bounds <= 0.
    """
    W = check_waypoints(waypoints)
    if W.shape[0] == 0:
        raise InvalidRequest(("waypoints",), "at least one waypoint is needed")
    for name, value in (
        ("max_step_translation", max_step_translation),
        ("max_step_rotation", max_step_rotation),
    ):
        if not (np.isfinite(value) and value > 0.0):
            raise InvalidRequest(("interpolation", name), f"{name} must be > 0, got {value}")
    kept, mapping = _dedupe(W) if W.shape[0] > 1 else (np.zeros(1, np.int64), np.zeros(1, np.int64))
    K = W[kept]
    if not densify or K.shape[0] == 1:
        return SampledPath(poses=K.copy(), waypoint_samples=mapping.astype(np.int64))
    dp, dr = pose_errors(K[:-1], K[1:])
    steps = np.maximum(
        1, np.maximum(np.ceil(dp / max_step_translation), np.ceil(dr / max_step_rotation))
    ).astype(np.int64)
    seg = np.repeat(np.arange(steps.shape[0]), steps)
    first = np.concatenate([[0], np.cumsum(steps)])  # sample index of each kept waypoint
    s = (np.arange(seg.shape[0]) - first[seg]) / steps[seg]
    poses = np.concatenate([interpolate_poses(K[seg], K[seg + 1], s), K[-1:]], axis=0)
    poses[first] = K  # the waypoints themselves, bit for bit
    return SampledPath(poses=poses, waypoint_samples=first[mapping].astype(np.int64))


def insert_midpoints(path: SampledPath, steps: ArrayLike) -> tuple[SampledPath, NDArray[np.int64]]:
    """Insert the Cartesian midpoint of some steps.

    Args:
        path: The samples.
        steps: Steps to bisect, step k joining samples k and k + 1, shape (k,) (int, unique).

    Returns:
        The new path, and the new sample index of every old sample, shape (n,) (int); the
        inserted samples are the indices missing from it.
    """
    steps = np.unique(np.asarray(steps, dtype=np.int64))
    n = len(path)
    bump = np.zeros(n, dtype=np.int64)
    bump[steps + 1] = 1
    old_to_new = np.arange(n) + np.cumsum(bump)
    mids = interpolate_poses(path.poses[steps], path.poses[steps + 1], np.full(steps.shape, 0.5))
    poses = np.empty((n + steps.shape[0], 4, 4))
    poses[old_to_new] = path.poses
    poses[old_to_new[steps] + 1] = mids
    return SampledPath(poses, old_to_new[path.waypoint_samples]), old_to_new


def joint_spline_midpoints(qs: ArrayLike) -> FloatArray:
    """Midpoints of each step on the interpolating joint path the timing stage builds.

    :mod:`planner.timing` passes a quintic spline (a cubic one below 6 points) through the joint
    samples, parameterised by cumulative joint-space chord length; near a corner of the
    Cartesian path it swings wide of the straight joint steps.

    Args:
        qs: Joint path, shape (n, 6) [rad], n >= 2, no consecutive duplicates.

    Returns:
        The spline at the middle of each step's chord, shape (n - 1, 6) [rad].
    """
    q = np.asarray(qs, dtype=np.float64)
    chord = np.linalg.norm(np.diff(q, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(chord)])
    if np.any(chord <= 0.0):
        return 0.5 * (q[:-1] + q[1:])
    spline = make_interp_spline(s, q, k=5) if q.shape[0] >= 6 else CubicSpline(s, q)
    return spline(0.5 * (s[:-1] + s[1:]))


def midpoint_deviation(
    robot: Robot, qs: ArrayLike, poses: ArrayLike, *, spline: bool = True
) -> tuple[FloatArray, FloatArray]:
    """How far the joint-space midpoint of each step strays from the Cartesian path.

    Args:
        robot: The arm.
        qs: Joint path, shape (n, 6) [rad], the IK solution of each sample.
        poses: The Cartesian samples, shape (n, 4, 4) [m].
        spline: Also check the midpoint on the timing stage's joint spline (see
            :func:`joint_spline_midpoints`) and report the worse of the two.

    Returns:
        Position [m] and orientation [rad] distance between FK of ``(q_k + q_{k+1}) / 2``
        (MoveIt's check) and the Cartesian midpoint of samples k and k + 1, each shape (n - 1,).
    """
    q = np.asarray(qs, dtype=np.float64)
    T = np.asarray(poses, dtype=np.float64)
    if q.shape[0] < 2:
        return np.zeros(0), np.zeros(0)
    mid = interpolate_poses(T[:-1], T[1:], np.full(q.shape[0] - 1, 0.5))
    dp, dr = pose_errors(forward_kinematics(robot, 0.5 * (q[:-1] + q[1:])), mid)
    if spline:
        sp, sr = pose_errors(forward_kinematics(robot, joint_spline_midpoints(q)), mid)
        dp, dr = np.maximum(dp, sp), np.maximum(dr, sr)
    return dp, dr


def deviation_from_path(
    poses: ArrayLike, T_out: ArrayLike, segment: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Distance of poses from given segments of the sampled path.

    Args:
        poses: The Cartesian samples, shape (n, 4, 4) [m].
        T_out: Poses to measure (FK of output samples), shape (k, 4, 4) [m].
        segment: For each pose, the step j (joining samples j and j + 1) it belongs to, shape (k,).

    Returns:
        Position distance to the straight segment [m] and orientation distance to the slerp at
        the same fraction [rad], each shape (k,). The fraction is the projection of the position
        on the segment, or of the rotation when the segment does not translate.
    """
    P = np.asarray(poses, dtype=np.float64)
    X = np.asarray(T_out, dtype=np.float64)
    j = np.clip(np.asarray(segment, dtype=np.int64), 0, max(P.shape[0] - 2, 0))
    if P.shape[0] == 1:
        return pose_errors(np.broadcast_to(P[0], X.shape), X)
    # Per path step (many output poses share one): its translation and log(R_a^T R_b).
    steps = np.unique(j)
    rel_steps = np.zeros((P.shape[0] - 1, 3))
    rel_steps[steps] = rotation_log(
        np.swapaxes(P[steps, :3, :3], 1, 2) @ P[steps + 1, :3, :3]
    )
    A, B = P[j], P[j + 1]
    rel_ab = rel_steps[j]
    d = B[:, :3, 3] - A[:, :3, 3]
    dd = np.einsum("ij,ij->i", d, d)
    rel_ax = rotation_log(np.swapaxes(A[:, :3, :3], 1, 2) @ X[:, :3, :3])
    rr = np.einsum("ij,ij->i", rel_ab, rel_ab)
    with np.errstate(invalid="ignore", divide="ignore"):
        u_pos = np.einsum("ij,ij->i", X[:, :3, 3] - A[:, :3, 3], d) / dd
        u_rot = np.einsum("ij,ij->i", rel_ax, rel_ab) / rr
    u = np.where(dd > 1e-18, u_pos, np.where(rr > 1e-18, u_rot, 0.0))
    u = np.clip(np.nan_to_num(u), 0.0, 1.0)
    ref = _along(A, B, rel_ab, u)
    return pose_errors(ref, X)
