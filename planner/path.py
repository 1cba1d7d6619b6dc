"""Cartesian path sampling: straight lines in position and slerp in orientation between waypoints.

A request's waypoints are checked (finite, rigid), near-duplicates are merged, and each segment is
cut into equal steps no longer than ``max_step_translation`` [m] and ``max_step_rotation`` [rad].
A waypoint with a blend radius has its corner replaced by a curve inside that radius
(:mod:`planner.blend`), sampled within the same bounds. Every request waypoint keeps its sample
index, so that errors and timings can be reported per request waypoint. After IK,
:func:`midpoint_deviation` is MoveIt's 2024 precision check: the FK of the joint-space midpoint of
a step against the Cartesian midpoint of the same step (turned by the samples' roll).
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

from . import blend
from .blend import BlendCorner
from .process import BlendReport
from .types import FloatArray, InvalidRequest, check_deadline

#: Consecutive waypoints closer than both tolerances are one waypoint (they share a sample).
#: Chosen below the 1e-6 m / 1e-6 rad to which a plan reproduces each waypoint, and well above
#: the spacing (about 1e-9) at which TOPP-RA already pays a 13 % duration penalty.
DEDUPE_TRANSLATION = 1e-7  # m
DEDUPE_ROTATION = 1e-7  # rad

#: Waypoints of a blended path sampled between two deadline checks.
DEADLINE_EVERY = 256

#: Allowed deviation of a waypoint's rotation block from orthonormality, and of its bottom row.
RIGID_TOLERANCE = 1e-6


@dataclass(frozen=True)
class SampledPath:
    """Cartesian samples of a path and where the request's waypoints sit among them.

    Attributes:
        poses: Samples ``T_world_tool``, shape (n, 4, 4) [m]; consecutive samples lie on one
            straight-line/slerp segment between two request waypoints, or on one blend curve
            (within :data:`planner.blend.BLEND_CHORD_TOLERANCE` of the step between them).
        waypoint_samples: Sample index of each request waypoint, shape (m,) (int),
            non-decreasing; merged duplicates share a sample.
        segment: The request segment (from waypoint r to r + 1) each sample lies on, shape
            (n,) (int); a waypoint's own sample belongs to the segment it starts.
        blend: The request waypoint whose blend zone the sample lies in, -1 outside blends,
            shape (n,) (int).
        roll: Rotation about the tool's z axis added to each sample [rad], shape (n,); chosen
            by :mod:`planner.redundancy` where the request leaves it free, else 0.
        param: Where each sample lies on the path's pieces, shape (n,), increasing: piece p (a
            straight-line/slerp part of a segment, or a blend curve, in path order) spans
            ``[p, p + 1]``; a step lies within one piece. Default: each step its own piece.
        curves: The blend curve of each piece, None for a straight piece; pieces beyond the
            tuple are straight (default: all).
        blend_reports: Each blended waypoint's requested and used radius and deviation.
        blend_warnings: Why some blend radii were reduced or ignored, naming the waypoints.
    """

    poses: FloatArray
    waypoint_samples: NDArray[np.int64]
    segment: NDArray[np.int64] = field(default=None)  # type: ignore[assignment,arg-type]
    blend: NDArray[np.int64] = field(default=None)  # type: ignore[assignment,arg-type]
    roll: FloatArray = field(default=None)  # type: ignore[assignment,arg-type]
    param: FloatArray = field(default=None)  # type: ignore[assignment,arg-type]
    curves: tuple[BlendCorner | None, ...] = ()
    blend_reports: tuple[BlendReport, ...] = ()
    blend_warnings: tuple[str, ...] = ()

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
        if self.param is None:
            object.__setattr__(self, "param", np.arange(n, dtype=np.float64))

    @property
    def targets(self) -> FloatArray:
        """The poses the IK solves, shape (n, 4, 4): each sample turned by its roll about its
        tool z axis, ``poses[i] @ RotZ(roll[i])``."""
        if not np.any(self.roll):
            return self.poses
        return self.poses @ rot_z(self.roll)

    def with_roll(self, roll: ArrayLike) -> SampledPath:
        """This path with the given roll per sample, shape (n,) [rad]."""
        return replace(self, roll=np.asarray(roll, dtype=np.float64).copy())

    def curve_of_step(self, steps: ArrayLike) -> tuple[NDArray[np.int64], FloatArray]:
        """The piece each step lies on and the middle of its parameter range.

        Args:
            steps: Steps, step k joining samples k and k + 1, shape (k,) (int).

        Returns:
            The piece index, shape (k,) (int), and the step's middle parameter, shape (k,).
        """
        k = np.asarray(steps, dtype=np.int64)
        mid = 0.5 * (self.param[k] + self.param[k + 1])
        return np.floor(mid).astype(np.int64), mid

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


def rot_z(angles: ArrayLike) -> FloatArray:
    """Rotations about z by the given angles, as poses, shape (k, 4, 4) (angles (k,) [rad])."""
    a = np.asarray(angles, dtype=np.float64).reshape(-1)
    c, s = np.cos(a), np.sin(a)
    rz = np.zeros((a.shape[0], 4, 4))
    rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1] = c, -s, s, c
    rz[:, 2, 2] = rz[:, 3, 3] = 1.0
    return rz


def _check_radii(blend_radius: ArrayLike | None, m: int) -> FloatArray | None:
    """The blend radii as float64 (m,), or None when there are none > 0.

    Raises:
        InvalidRequest: a wrong shape, or a radius that is negative or not finite, naming the
            waypoint (``loc=("waypoints", i, "blend_radius")``).
    """
    if blend_radius is None:
        return None
    try:
        r = np.asarray(blend_radius, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InvalidRequest(("waypoints",), f"blend_radius must be an array of {m} radii: "
                                             f"{err}") from err  # fmt: skip
    if r.shape != (m,):
        raise InvalidRequest(("waypoints",), f"blend_radius must have shape ({m},), got {r.shape}")
    for i in np.flatnonzero(~np.isfinite(r) | (r < 0.0)):
        raise InvalidRequest(("waypoints", int(i), "blend_radius"),
                             f"waypoint {i}: blend_radius must be a finite number >= 0 [m], "
                             f"got {r[i]:g}", index=int(i))  # fmt: skip
    return r if np.any(r[1:-1] > 0.0) else None


def sample_path(
    waypoints: ArrayLike,
    *,
    max_step_translation: float = 0.005,
    max_step_rotation: float = 0.05,
    densify: bool = True,
    blend_radius: ArrayLike | None = None,
    deadline: float | None = None,
) -> SampledPath:
    """Sample the Cartesian path through the waypoints.

    Args:
        waypoints: Tool poses in the world frame, shape (m, 4, 4) [m], m >= 1.
        max_step_translation: Largest distance between consecutive samples [m], > 0.
        max_step_rotation: Largest rotation between consecutive samples [rad], > 0.
        densify: Cut each segment into equal steps within both bounds; False takes the (merged)
            waypoints as the samples, for a path that is already dense (blend curves are
            sampled within the bounds either way).
        blend_radius: Radius within which the path may leave each waypoint to round its corner,
            shape (m,) [m], >= 0; None or 0: passed exactly (see :mod:`planner.blend`). The
            first and last waypoints are always exact; a radius is reduced to half of each
            neighbouring segment, with a warning (``blend_warnings``). Merged duplicates take
            the radius of the first of them.
        deadline: Absolute ``time.monotonic()``, or None: checked every
            :data:`DEADLINE_EVERY` waypoints of a blended path (stage "sampling"; the
            straight path is sampled in one vectorised pass, bounded by
            :mod:`planner.budget`).

    Returns:
        The samples and the sample index of each request waypoint (for a blended one, the
        middle of its curve, its point nearest the waypoint). Consecutive waypoints within
        :data:`DEDUPE_TRANSLATION` and :data:`DEDUPE_ROTATION` of the last kept one are merged.
        Blend curves are sampled at equal parameter steps within both bounds and within
        :data:`planner.blend.BLEND_CHORD_TOLERANCE` of their chords.

    Raises:
        InvalidRequest: malformed waypoints (see :func:`check_waypoints`), step bounds <= 0,
            or a blend radius that is negative, not finite or of the wrong shape.
        DeadlineExceeded: stage "sampling".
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
    radii = _check_radii(blend_radius, W.shape[0])
    kept, mapping = _dedupe(W) if W.shape[0] > 1 else (np.zeros(1, np.int64), np.zeros(1, np.int64))
    K = W[kept]
    if radii is not None and K.shape[0] > 2:
        used, warnings = _blend_radii(K, kept, mapping, radii)
        if np.any(used > 0.0):
            return _blended(K, kept, mapping, radii, used, warnings, max_step_translation,
                            max_step_rotation, densify, deadline)  # fmt: skip
    else:
        warnings = ()
    if not densify or K.shape[0] == 1:
        return SampledPath(poses=K.copy(), waypoint_samples=mapping.astype(np.int64),
                           blend_warnings=warnings)  # fmt: skip
    dp, dr = pose_errors(K[:-1], K[1:])
    steps = np.maximum(
        1, np.maximum(np.ceil(dp / max_step_translation), np.ceil(dr / max_step_rotation))
    ).astype(np.int64)
    seg = np.repeat(np.arange(steps.shape[0]), steps)
    first = np.concatenate([[0], np.cumsum(steps)])  # sample index of each kept waypoint
    s = (np.arange(seg.shape[0]) - first[seg]) / steps[seg]
    poses = np.concatenate([interpolate_poses(K[seg], K[seg + 1], s), K[-1:]], axis=0)
    poses[first] = K  # the waypoints themselves, bit for bit
    return SampledPath(poses=poses, waypoint_samples=first[mapping].astype(np.int64),
                       blend_warnings=warnings)  # fmt: skip


def _blend_radii(K: FloatArray, kept: NDArray[np.int64], mapping: NDArray[np.int64],
                 radii: FloatArray) -> tuple[FloatArray, tuple[str, ...]]:  # fmt: skip
    """The radius used at each kept waypoint (M,) [m], and the warnings naming request indices.

    A kept waypoint takes the radius of the first request waypoint merged into it, and the
    segment from kept k to k + 1 is the request segment ``(b - 1)-b``, b the first request
    waypoint of kept k + 1.
    """
    M = K.shape[0]
    first_req = np.searchsorted(mapping, np.arange(M), side="left")
    names = [int(i) for i in kept]
    segment_names = [(int(first_req[k + 1]) - 1, int(first_req[k + 1])) for k in range(M - 1)]
    return blend.usable_radii(K, radii[kept], names, segment_names, DEDUPE_TRANSLATION)


def _blended(K: FloatArray, kept: NDArray[np.int64], mapping: NDArray[np.int64],
             requested: FloatArray, used: FloatArray, warnings: tuple[str, ...],
             max_step_translation: float, max_step_rotation: float,
             densify: bool, deadline: float | None = None) -> SampledPath:  # fmt: skip
    """:func:`sample_path` with blended corners: straight pieces and blend curves in turn."""
    M = K.shape[0]
    corners = {k: blend.corner(int(kept[k]), float(used[k]), K[k - 1], K[k], K[k + 1])
               for k in range(1, M - 1) if used[k] > 0.0}  # fmt: skip
    dp, dr = pose_errors(K[:-1], K[1:])
    chunks: list[FloatArray] = []  # the samples of each piece, its end excluded
    params: list[FloatArray] = []
    labels: list[NDArray[np.int64]] = []
    curves: list[BlendCorner | None] = []
    kept_sample = np.zeros(M, dtype=np.int64)
    count = 0

    def add(samples: FloatArray, local: FloatArray, label: int, curve: BlendCorner | None) -> None:
        nonlocal count
        chunks.append(samples)
        params.append(len(curves) + local)
        labels.append(np.full(samples.shape[0], label, dtype=np.int64))
        curves.append(curve)
        count += samples.shape[0]

    for k in range(M - 1):
        if k % DEADLINE_EVERY == DEADLINE_EVERY - 1:
            check_deadline(deadline, "sampling")
        c_a, c_b = corners.get(k), corners.get(k + 1)
        if c_a is None:
            kept_sample[k] = count
        f0 = c_a.fraction_end if c_a is not None else 0.0
        f1 = c_b.fraction_start if c_b is not None else 1.0
        if f1 > f0:  # the straight piece between the zones (none where two zones touch)
            n = 1
            if densify:
                n = int(max(1.0, np.ceil(dp[k] * (f1 - f0) / max_step_translation),
                            np.ceil(dr[k] * (f1 - f0) / max_step_rotation)))  # fmt: skip
            j = np.arange(n) / n
            s = j if (c_a is None and c_b is None) else f0 + (f1 - f0) * j
            piece = interpolate_poses(np.broadcast_to(K[k], (n, 4, 4)),
                                      np.broadcast_to(K[k + 1], (n, 4, 4)), s)  # fmt: skip
            if c_a is None:
                piece[0] = K[k]  # the waypoint itself, bit for bit
            add(piece, j, -1, None)
        if c_b is not None:
            t = blend.sample_parameters(c_b, max_step_translation, max_step_rotation)[:-1]
            half = t.shape[0] // 2
            t[half] = 0.5
            piece = blend.poses(c_b, t)
            # The zone starts on the incoming line: that sample as the line gives it.
            piece[0] = interpolate_poses(K[k], K[k + 1], np.array([c_b.fraction_start]))[0]
            kept_sample[k + 1] = count + half
            add(piece, t, c_b.waypoint, c_b)
    kept_sample[M - 1] = count
    chunks.append(K[-1:])
    params.append(np.array([float(len(curves))]))
    labels.append(np.array([-1], dtype=np.int64))  # the last waypoint ends a straight piece
    poses = np.concatenate(chunks, axis=0)
    param = np.concatenate(params)
    label = np.concatenate(labels)
    # A zone also holds its end sample, where the next piece starts (where two zones touch,
    # that sample belongs to the later one).
    starts = np.cumsum([0] + [ch.shape[0] for ch in chunks])
    for p, curve in enumerate(curves):
        if curve is not None and label[starts[p + 1]] < 0:
            label[starts[p + 1]] = curve.waypoint
    reports = tuple(BlendReport(c.waypoint, float(requested[c.waypoint]), c.radius, c.deviation)
                    for c in corners.values())  # fmt: skip
    return SampledPath(poses=poses, waypoint_samples=kept_sample[mapping].astype(np.int64),
                       blend=label, param=param, curves=tuple(curves), blend_reports=reports,
                       blend_warnings=warnings)  # fmt: skip


def insert_midpoints(path: SampledPath, steps: ArrayLike) -> tuple[SampledPath, NDArray[np.int64]]:
    """Insert the midpoint of some steps on the path.

    On a straight piece the midpoint is the Cartesian midpoint of the step's two samples; on a
    blend curve it is the curve's point at the middle of the step's parameter range. The
    inserted sample's roll is the mean of the two samples' rolls, its segment the step's.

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
    piece, mid_param = path.curve_of_step(steps)
    mid_blend = np.full(steps.shape, -1, dtype=np.int64)
    for p in np.unique(piece):
        curve = path.curves[p] if 0 <= p < len(path.curves) else None
        if curve is not None:
            on = piece == p
            mids[on] = blend.poses(curve, mid_param[on] - p)
            mid_blend[on] = curve.waypoint
    N = n + steps.shape[0]
    new = old_to_new[steps] + 1

    def spread(old: NDArray, mid: NDArray) -> NDArray:
        out = np.empty((N, *old.shape[1:]), dtype=old.dtype)
        out[old_to_new], out[new] = old, mid
        return out

    roll = path.roll
    return SampledPath(
        spread(path.poses, mids),
        old_to_new[path.waypoint_samples],
        segment=spread(path.segment, path.segment[steps]),
        blend=spread(path.blend, mid_blend),
        roll=spread(roll, 0.5 * (roll[steps] + roll[steps + 1])),
        param=spread(path.param, mid_param),
        curves=path.curves,
        blend_reports=path.blend_reports,
        blend_warnings=path.blend_warnings,
    ), old_to_new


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
    robot: Robot,
    qs: ArrayLike,
    poses: ArrayLike,
    *,
    spline: bool = True,
    roll: ArrayLike | None = None,
) -> tuple[FloatArray, FloatArray]:
    """How far the joint-space midpoint of each step strays from the Cartesian path.

    Args:
        robot: The arm.
        qs: Joint path, shape (n, 6) [rad], the IK solution of each sample.
        poses: The Cartesian samples, shape (n, 4, 4) [m] (``SampledPath.poses``).
        spline: Also check the midpoint on the timing stage's joint spline (see
            :func:`joint_spline_midpoints`) and report the worse of the two.
        roll: Rotation about the tool's z axis of each sample, shape (n,) [rad]
            (``SampledPath.roll``); None: 0. The path's target at the middle of step k is
            ``interpolate(poses[k], poses[k + 1], 1/2) @ RotZ((roll[k] + roll[k + 1]) / 2)``.

    Returns:
        Position [m] and orientation [rad] distance between FK of ``(q_k + q_{k+1}) / 2``
        (MoveIt's check) and the Cartesian midpoint of samples k and k + 1, each shape (n - 1,).
    """
    q = np.asarray(qs, dtype=np.float64)
    T = np.asarray(poses, dtype=np.float64)
    if q.shape[0] < 2:
        return np.zeros(0), np.zeros(0)
    mid = interpolate_poses(T[:-1], T[1:], np.full(q.shape[0] - 1, 0.5))
    if roll is not None and np.any(roll):
        rho = np.asarray(roll, dtype=np.float64)
        mid = mid @ rot_z(0.5 * (rho[:-1] + rho[1:]))
    dp, dr = pose_errors(forward_kinematics(robot, 0.5 * (q[:-1] + q[1:])), mid)
    if spline:
        sp, sr = pose_errors(forward_kinematics(robot, joint_spline_midpoints(q)), mid)
        dp, dr = np.maximum(dp, sp), np.maximum(dr, sr)
    return dp, dr


def deviation_from_path(
    poses: ArrayLike,
    T_out: ArrayLike,
    segment: ArrayLike,
    *,
    roll: ArrayLike | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Distance of poses from given segments of the sampled path.

    Args:
        poses: The Cartesian samples, shape (n, 4, 4) [m] (``SampledPath.poses``).
        T_out: Poses to measure (FK of output samples), shape (k, 4, 4) [m].
        segment: For each pose, the step j (joining samples j and j + 1) it belongs to, shape (k,).
        roll: Rotation about the tool's z axis of each sample, shape (n,) [rad]
            (``SampledPath.roll``); None: 0. The path at fraction u of step j is
            ``interpolate(poses[j], poses[j + 1], u) @ RotZ(roll[j] + u (roll[j + 1] - roll[j]))``.

    Returns:
        Position distance to the straight segment [m] and orientation distance to the path's
        orientation at the same fraction [rad], each shape (k,). The fraction is the
        projection of the position on the segment, or of the rotation when the segment does not
        translate.
    """
    P = np.asarray(poses, dtype=np.float64)
    X = np.asarray(T_out, dtype=np.float64)
    j = np.clip(np.asarray(segment, dtype=np.int64), 0, max(P.shape[0] - 2, 0))
    rho = None if roll is None or not np.any(roll) else np.asarray(roll, dtype=np.float64)
    if P.shape[0] == 1:
        ref0 = P if rho is None else P @ rot_z(rho)
        return pose_errors(np.broadcast_to(ref0[0], X.shape), X)
    # The rotation fraction is projected on the targets' rotation (with the roll), the
    # position fraction on the segment (the roll does not move the tool point).
    Q = P if rho is None else P @ rot_z(rho)
    # Per path step (many output poses share one): its translation and log(R_a^T R_b).
    steps = np.unique(j)
    rel_steps = np.zeros((P.shape[0] - 1, 3))
    rel_steps[steps] = rotation_log(
        np.swapaxes(Q[steps, :3, :3], 1, 2) @ Q[steps + 1, :3, :3]
    )
    A, B = Q[j], Q[j + 1]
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
    if rho is None:
        ref = _along(A, B, rel_ab, u)
    else:
        Pa, Pb = P[j], P[j + 1]
        rel_p = rotation_log(np.swapaxes(Pa[:, :3, :3], 1, 2) @ Pb[:, :3, :3])
        ref = _along(Pa, Pb, rel_p, u) @ rot_z(rho[j] + u * (rho[j + 1] - rho[j]))
    return pose_errors(ref, X)
