"""An independent checker of process-path plans: blends, tool speeds, a free roll, a moving start.

Evidence comes from forward kinematics of the trajectory's positions (``traj.evaluate``, used for
POSITIONS only, on a 1 kHz grid) and from the request, never from the planner's own numbers:

* tool speed and acceleration: central differences of the FK tool point (and of the tool's
  rotation) against the segment's limit and the tool limits, times 1 + 1e-3 (the issue's bound);
* the tool point within ``precision`` of the waypoint polyline outside the blend zones, and
  within the requested radius (plus the precision) of a blended waypoint inside them;
* the tool z axis within ``precision_rotation`` of the path's z axis (slerp between the
  waypoints' orientations) outside the blend zones, and the rotation about it within the
  waypoint tolerance (the smaller of the segment's two ends) plus ``precision_rotation``;
* unblended waypoints: tool point to 1e-10 m, tool z axis to 1e-9 rad, roll within the
  tolerance, and the reported ``waypoint_rolls`` equal to the measured roll;
* a moving start: the first state equals the start state;
* joint limits, sample consistency and derivatives by :func:`check_trajectory` (the
  ``samples``, ``limits`` and ``derivatives`` promises), whose path promises this replaces.

The promised values are literals here, from the issue text.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

import hiika
from tests.trajectory_checks import (
    PRECISION,
    PRECISION_ROTATION,
    WAYPOINT_POSITION_TOL,
    WAYPOINT_ROTATION_TOL,
    ArmLimits,
    check_trajectory,
)

#: The issue: "tool speed by finite differences <= the limit (1 + 1e-3)".
TOOL_LIMIT_FACTOR = 1.0 + 1e-3
START_TOL = 1e-12  # the first sample equals the start state (read in floating point)
GRID_STEP = 1e-3  # s: the 1 kHz check grid
SPEED_STEP = 1e-4  # s: half-width of the central differences of the tool point
ACCEL_STEP = 1e-3  # s: half-width of the second differences (a weighted mean: never above the peak)
FRACTIONS = 201  # fractions per segment tried for the nearest orientation on the path


@dataclass
class ProcessFindings:
    """What the checker measured, and the failed promises (one line each)."""

    failures: list[str] = field(default_factory=list)
    max_speed_ratio: float = 0.0  # tool speed / its limit, largest
    max_off_path: float = 0.0  # m, outside blend zones
    max_axis_error: float = 0.0  # rad, tool z axis outside blend zones
    max_roll_excess: float = 0.0  # rad, roll beyond its tolerance
    speeds: np.ndarray = field(default_factory=lambda: np.zeros(0))  # m/s on the grid
    times: np.ndarray = field(default_factory=lambda: np.zeros(0))  # s, the grid
    rolls: np.ndarray = field(default_factory=lambda: np.zeros(0))  # rad, measured per waypoint
    blend_distance: np.ndarray = field(default_factory=lambda: np.zeros(0))  # m per waypoint

    def expect(self, ok: Any, message: str) -> None:
        if not ok:
            self.failures.append(message)

    def raise_failures(self) -> None:
        if self.failures:
            raise AssertionError("process plan breaks promises:\n  " + "\n  ".join(self.failures))


def _rotz_angle(R_nominal: np.ndarray, R_actual: np.ndarray) -> np.ndarray:
    """The rotation about the tool z axis from nominal to actual, (k,) [rad] in (-pi, pi]."""
    rel = np.einsum("kji,kjl->kil", R_nominal, R_actual)
    return np.arctan2(rel[:, 1, 0] - rel[:, 0, 1], rel[:, 0, 0] + rel[:, 1, 1])


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angles between unit vectors a, b (k, 3), accurate near 0."""
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("ij,ij->i", a, b))


class _Polyline:
    """The request's path as the checker sees it: lines in position, slerp in orientation."""

    def __init__(self, W: np.ndarray) -> None:
        self.W = W
        self.p = W[:, :3, 3]
        self.R = W[:, :3, :3]
        rel = np.swapaxes(self.R[:-1], 1, 2) @ self.R[1:]
        self.w = Rotation.from_matrix(rel).as_rotvec()

    def nearest(self, seg: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per point x (k, 3) on segment seg (k,): distance to the segment, its fraction."""
        pa, pb = self.p[seg], self.p[seg + 1]
        d = pb - pa
        dd = np.einsum("ij,ij->i", d, d)
        u = np.where(dd > 0, np.einsum("ij,ij->i", x - pa, d) / np.where(dd > 0, dd, 1), 0.0)
        u = np.clip(u, 0.0, 1.0)
        return np.linalg.norm(x - (pa + u[:, None] * d), axis=1), u

    def rotation(self, seg: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The slerp rotation at fraction u of segment seg, (k, 3, 3)."""
        return self.R[seg] @ Rotation.from_rotvec(self.w[seg] * u[:, None]).as_matrix()

    def best_axis(self, seg: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per actual tool z axis (k, 3): the smallest angle to the path's z axis along the
        segment and the fraction where it is (a grid of :data:`FRACTIONS`)."""
        best = np.full(seg.size, np.inf)
        best_u = np.zeros(seg.size)
        for u in np.linspace(0.0, 1.0, FRACTIONS):
            uu = np.full(seg.size, u)
            zn = self.rotation(seg, uu)[:, :, 2]
            a = _angle(zn, z)
            better = a < best
            best[better], best_u[better] = a[better], u
        return best, best_u


class _MovingBefore:
    """A trajectory from a moving start, seen as the robot moves: before t = 0 it follows the
    start state (q0, v0, a0) of the request at zero jerk, q0 + v0 t + a0 t^2 / 2; from t = 0
    on, the trajectory's own evaluator.

    Where the trajectory's state at 0 is the start state (checked separately to 1e-12), the
    positions are twice continuously differentiable across 0 and their third derivative is 0
    before it and the trajectory's jerk after it, so every difference stencil that crosses 0
    is still a weighted mean of derivatives within the limits: the bounds of the general
    checker hold unchanged. A state at 0 that is not the start state shows as a kink there.
    (The extension is judged too, up to 3 ms before 0: a start at its velocity limit whose
    acceleration points inwards would be flagged there; the starts of the tests keep clear.)
    """

    def __init__(self, traj: Any, start: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
        self._traj = traj
        self._q0, self._v0, self._a0 = (np.asarray(x, dtype=np.float64) for x in start)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._traj, name)

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        t = np.asarray(t, dtype=np.float64)
        q, qd, qdd, qddd = (np.array(x, dtype=np.float64) for x in self._traj.evaluate(t))
        before = t < 0.0
        if before.any():
            tb = t[before][:, None]
            q[before] = self._q0 + self._v0 * tb + self._a0 * tb**2 / 2
            qd[before] = self._v0 + self._a0 * tb
            qdd[before] = self._a0
            qddd[before] = 0.0
        return q, qd, qdd, qddd


def check_process_plan(
    robot: hiika.Robot,
    W: np.ndarray,
    traj: Any,
    limits: ArmLimits,
    *,
    sample_period: float,
    blend_radius: np.ndarray | None = None,
    speed: np.ndarray | None = None,
    roll_tolerance: np.ndarray | None = None,
    tool_limits: dict[str, float | None] | None = None,
    start: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    precision: float = PRECISION,
    precision_rotation: float = PRECISION_ROTATION,
) -> ProcessFindings:
    """Every promise of a process plan (in-process ``planner.Trajectory``); see the module.

    Args:
        robot: The arm.
        W: The request's waypoints, (m, 4, 4) [m].
        traj: The plan.
        limits: The joint limits it must hold.
        sample_period: The request's sample period [s].
        blend_radius, speed, roll_tolerance: Per waypoint, as requested (m,) (None: 0, none,
            0); ``speed[i]`` limits the segment from waypoint i.
        tool_limits: ``{"linear_speed", "angular_speed", "linear_acceleration",
            "angular_acceleration"}`` (missing or None: no limit).
        start: (positions, velocities, accelerations), each (6,), or None.
    """
    W = np.asarray(W, dtype=np.float64)
    m = W.shape[0]
    radius = np.zeros(m) if blend_radius is None else np.asarray(blend_radius, float)
    spd = np.full(m, np.inf) if speed is None else np.asarray(speed, float)
    tol = np.zeros(m) if roll_tolerance is None else np.asarray(roll_tolerance, float)
    tl = {k: v for k, v in (tool_limits or {}).items() if v is not None}
    blended = np.zeros(m, dtype=bool)
    blended[1:-1] = radius[1:-1] > 0
    P = ProcessFindings()

    # Joint-space promises of the general checker; its path and waypoint promises assume an
    # exact, fixed-orientation path and are replaced below.
    q_start = None if start is None else np.asarray(start[0], float)
    moving = start is not None and (np.any(start[1]) or np.any(start[2]))
    # The general checker differences positions on a grid padded before t = 0, where the
    # evaluator holds the robot at rest; from a moving start the robot was moving, so it sees
    # the start state's motion there instead (see _MovingBefore).
    judged = _MovingBefore(traj, start) if moving and start is not None else traj
    F = check_trajectory(robot, W, judged, limits,
                         sample_period=sample_period, start=q_start, precision=precision,
                         precision_rotation=precision_rotation)  # fmt: skip
    kept = ("samples", "limits", "derivatives") + (() if moving else ("rest",))
    P.failures.extend(F.broken(*kept))

    # A moving start: the first state is the start state.
    if start is not None:
        q0, v0, a0 = (np.asarray(x, float) for x in traj.evaluate(np.zeros(1))[:3])
        for name, got, want in (("positions", q0[0], start[0]), ("velocities", v0[0], start[1]),
                                ("accelerations", a0[0], start[2])):  # fmt: skip
            err = float(np.max(np.abs(got - np.asarray(want, float))))
            P.expect(err <= START_TOL, f"first state's {name} differ from the start by {err:.3g}")
        for name, arr, want in (("positions", traj.positions, start[0]),
                                ("velocities", traj.velocities, start[1]),
                                ("accelerations", traj.accelerations, start[2])):  # fmt: skip
            err = float(np.max(np.abs(np.asarray(arr)[0] - np.asarray(want, float))))
            P.expect(err <= START_TOL, f"first sample's {name} differ from the start by {err:.3g}")
    # At rest at the end, from positions: |q(T - t) - q(T)| <= j t^3 / 6.
    duration = float(np.asarray(traj.times)[-1])
    small = np.array([1e-4, 3e-4])
    small = small[small < 0.5 * duration]
    if small.size:
        qe = np.asarray(traj.evaluate(np.array([duration]))[0])
        dq = np.abs(np.asarray(traj.evaluate(duration - small)[0]) - qe)
        bound = limits.j_max * (1 + 1e-6) * small[:, None] ** 3 / 6 + 1e-13
        P.expect(bool(np.all(dq <= bound)), f"not at rest at the end: moves {dq.max():.3g} rad")

    wt = np.asarray(traj.waypoint_times, dtype=np.float64)
    if m < 2 or wt.shape != (m,):
        P.expect(wt.shape == (m,), f"waypoint_times has shape {wt.shape}, expected ({m},)")
        return P
    line = _Polyline(W)

    # The 1 kHz grid on the path (after any approach move).
    t = np.append(np.arange(wt[0], duration, GRID_STEP), duration)
    P.times = t
    seg = np.clip(np.searchsorted(wt, t, side="right") - 1, 0, m - 2)

    def fk(tt: np.ndarray) -> np.ndarray:
        return hiika.forward_kinematics(robot, np.asarray(traj.evaluate(tt)[0]))

    T = fk(t)
    x, R = T[:, :3, 3], T[:, :3, :3]

    # Tool speed and acceleration.
    h = SPEED_STEP
    Tm, Tp = fk(t - h), fk(t + h)
    v = np.linalg.norm(Tp[:, :3, 3] - Tm[:, :3, 3], axis=1) / (2 * h)
    P.speeds = v
    step_rotation = np.swapaxes(Tm[:, :3, :3], 1, 2) @ Tp[:, :3, :3]
    w = np.linalg.norm(Rotation.from_matrix(step_rotation).as_rotvec(), axis=1) / (2 * h)
    v_lim = np.minimum(spd[seg], tl.get("linear_speed", np.inf))
    ratio = v / v_lim
    P.max_speed_ratio = float(ratio.max())
    k = int(np.argmax(ratio))
    P.expect(ratio.max() <= TOOL_LIMIT_FACTOR,
             f"tool speed {v[k]:.6g} m/s at t = {t[k]:.4f} s on segment {seg[k]} exceeds "
             f"its limit {v_lim[k]:.6g} m/s")  # fmt: skip
    if "angular_speed" in tl:
        k = int(np.argmax(w))
        P.expect(w.max() <= tl["angular_speed"] * TOOL_LIMIT_FACTOR,
                 f"tool angular speed {w[k]:.6g} rad/s at t = {t[k]:.4f} s exceeds "
                 f"{tl['angular_speed']:g}")  # fmt: skip
    if "linear_acceleration" in tl or "angular_acceleration" in tl:
        ha = ACCEL_STEP
        inner = (t - ha >= wt[0]) & (t + ha <= duration)
        Tam, Tap = fk(t[inner] - ha), fk(t[inner] + ha)
        acc = np.linalg.norm(Tap[:, :3, 3] - 2 * x[inner] + Tam[:, :3, 3], axis=1) / ha**2
        if "linear_acceleration" in tl and acc.size:
            P.expect(acc.max() <= tl["linear_acceleration"] * TOOL_LIMIT_FACTOR,
                     f"tool acceleration {acc.max():.6g} m/s^2 exceeds "
                     f"{tl['linear_acceleration']:g}")  # fmt: skip
        if "angular_acceleration" in tl and acc.size:
            Rl = np.einsum("kji,kjl->kil", R[inner], Tap[:, :3, :3])
            Rr = np.einsum("kji,kjl->kil", Tam[:, :3, :3], R[inner])
            wl = Rotation.from_matrix(Rl).as_rotvec()
            wr = Rotation.from_matrix(Rr).as_rotvec()
            alpha = np.linalg.norm(wl - wr, axis=1) / ha**2
            P.expect(alpha.max() <= tl["angular_acceleration"] * TOOL_LIMIT_FACTOR,
                     f"tool angular acceleration {alpha.max():.6g} rad/s^2 exceeds "
                     f"{tl['angular_acceleration']:g}")  # fmt: skip

    # The tool point: near the polyline, or inside a blend zone.
    dist = np.stack([line.nearest(np.full(t.size, s), x)[0] for s in range(m - 1)])
    off = dist.min(axis=0)
    to_wp = np.linalg.norm(x[None, :, :] - W[:, None, :3, 3], axis=2)  # (m, k)
    in_zone = np.zeros(t.size, dtype=bool)
    for i in np.flatnonzero(blended):
        in_zone |= to_wp[i] <= radius[i] + precision
    outside = ~in_zone
    P.max_off_path = float(off[outside].max(initial=0.0))
    P.expect(P.max_off_path <= precision * (1 + 1e-9),
             f"the tool point leaves the path by {P.max_off_path:.4g} m outside the blend zones "
             f"(precision {precision:g} m)")  # fmt: skip
    P.blend_distance = to_wp.min(axis=1)
    for i in np.flatnonzero(blended):
        far = (to_wp[i] <= radius[i] + precision) & (off > precision)
        if far.any():
            P.expect(bool(np.all(to_wp[i][far] <= radius[i] + precision)),
                     f"blend zone of waypoint {i} left")  # fmt: skip

    # The tool axis and the roll about it (outside the blend zones).
    idx = np.flatnonzero(outside)
    if idx.size:
        s = seg[idx]
        axis_err, u = line.best_axis(s, R[idx, :, 2])
        P.max_axis_error = float(axis_err.max())
        k = int(np.argmax(axis_err))
        P.expect(axis_err.max() <= precision_rotation * (1 + 1e-9),
                 f"tool z axis off the path's by {axis_err[k]:.4g} rad at t = {t[idx][k]:.4f} s "
                 f"(precision_rotation {precision_rotation:g})")  # fmt: skip
        psi = _rotz_angle(line.rotation(s, u), R[idx])
        allowed = np.minimum(tol[s], tol[s + 1]) + precision_rotation
        excess = np.abs(psi) - allowed
        P.max_roll_excess = float(excess.max())
        k = int(np.argmax(excess))
        P.expect(excess.max() <= 1e-9,
                 f"rotation about the tool z axis {psi[k]:.4g} rad at t = {t[idx][k]:.4f} s "
                 f"exceeds its tolerance {allowed[k] - precision_rotation:.4g} rad")  # fmt: skip

    # The waypoints.
    Tw = fk(wt)
    rolls = _rotz_angle(W[:, :3, :3], Tw[:, :3, :3])
    P.rolls = rolls
    reported = np.asarray(getattr(traj, "waypoint_rolls", np.zeros(0)), dtype=float)
    if reported.shape != (m,):
        # Empty means "not given", which is 0 at every waypoint only where the roll is fixed.
        P.expect(not np.any(tol > 0), f"waypoint_rolls has shape {reported.shape} with a roll "
                                      f"tolerance given, expected ({m},)")  # fmt: skip
        reported = np.zeros(m)
    for i in range(m):
        if blended[i]:
            d = float(np.linalg.norm(Tw[i, :3, 3] - W[i, :3, 3]))
            P.expect(
                d <= radius[i] + precision,
                f"blended waypoint {i}: passed {d:.4g} m away, radius {radius[i]:g} m",
            )
            continue
        ep = float(np.linalg.norm(Tw[i, :3, 3] - W[i, :3, 3]))
        ez = float(_angle(Tw[i : i + 1, :3, 2], W[i : i + 1, :3, 2])[0])
        P.expect(ep <= WAYPOINT_POSITION_TOL, f"waypoint {i}: tool point missed by {ep:.3g} m")
        P.expect(ez <= WAYPOINT_ROTATION_TOL, f"waypoint {i}: tool axis missed by {ez:.3g} rad")
        P.expect(
            abs(rolls[i]) <= tol[i] + WAYPOINT_ROTATION_TOL,
            f"waypoint {i}: roll {rolls[i]:.6g} rad beyond its tolerance {tol[i]:g}",
        )
        gap = abs(np.angle(np.exp(1j * (rolls[i] - reported[i]))))
        P.expect(
            gap <= WAYPOINT_ROTATION_TOL,
            f"waypoint {i}: reported roll {reported[i]:.9g} rad, measured {rolls[i]:.9g}",
        )
    return P
