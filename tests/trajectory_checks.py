"""An independent checker of planned trajectories against the README's planning promises.

Nothing here uses the planner's own numbers as evidence: velocities, accelerations and jerks are
recomputed by finite differences of POSITIONS, the Cartesian path is rebuilt from the request's
waypoints with this module's own geometry (the segments' rotation logs by scipy ``Rotation``,
distances in closed form), and the promised values are
written out below as literals, each citing where the README promises it. Forward kinematics is
``hiika.forward_kinematics`` (``tests/hiika`` checks it against the paper independently); IK, where
used, is ``hiika.solve_ik`` (the same: checked in ``tests/hiika``).

Two levels:

* :func:`check_samples` uses only what a JSON response carries (times, positions, velocities,
  accelerations, waypoint times and joint vectors, branches), as a robot cell would see it. At
  the sample period T only mean values and quadrature relations are exact, so the bounds are
  stated per check (mean value theorem; Peano kernels of the trapezoid rules).
* :func:`check_trajectory` adds, for an in-process plan, the trajectory's evaluator
  (``traj.evaluate``) used for its POSITIONS only, on a fine grid: central differences
  of positions are weighted averages (positive kernels) of the derivative they approximate, so
  they never exceed its supremum; they fall short of it by at most the step's smoothing, and
  the rounding noise of the positions is measured (fourth differences at 1 us) and added as an
  explicit slack.

Every failed promise is collected, filed under one of :data:`PROMISES`, and raised as one
AssertionError naming the promise, where it fails (time, joint, waypoint) and by how much.

:func:`draw_path` at the end makes seeded random paths that are reachable by construction (FK
of regular in-limit configurations and small joint-space excursions), for the property tests
in-process and over HTTP.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

import hiika

# --------------------------------------------------------------------------- promised values
WAYPOINT_POSITION_TOL = 1e-10  # m, README "hiika": each solution reproduces the pose to 1e-10 m
WAYPOINT_ROTATION_TOL = 1e-9  # rad, README "hiika": ... and 1e-9 rad; the plan passes them
PRECISION = 1e-3  # m, README "Planning" 4.: `precision` (1 mm) default
PRECISION_ROTATION = 0.01  # rad, README "Planning" 4.: `precision_rotation` (0.01 rad) default
LIMIT_FACTOR = 1.0 + 1e-6  # README "Planning" 5.: every limit holds (STYLE 8: on dense samples)
REST_TOL = 1e-9  # rad/s, rad/s^2: README "starts and ends at rest" (zero, read in floating point)
SAME_TRAJECTORY_TOL = 1e-12  # rad: the samples are the trajectory's values (sampled, not fitted)
BRANCH_TOL = 1e-6  # rad: a waypoint's joint vector is the IK solution of its slot (README)
#: rad: "within the joint limits" as the IK reads it (README "Python API": within_limits), with
#: hiika's 1e-9 rad slack: a waypoint solved onto a limit may sit that far beyond it.
POSITION_LIMIT_TOL = 1e-9

# ----------------------------------------------------------------------- the checker's grid
FINE_STEP = 5e-5  # s, spacing of the dense grid of the in-process checks
#: Half-widths h of the differences judged against the limits [s]: per quantity, a wide one
#: (rounding noise negligible, the 1 + 1e-6 factor) and for the jerk also a narrow one (it
#: follows the jerk right after a jump to within 1 %, at a noise slack of about 0.1 %).
LIMIT_STEPS = {"velocity": (1e-3,), "acceleration": (5e-4,), "jerk": (1e-3, 2.5e-4)}
CONSISTENCY_STEP = 1e-4  # s, h of the differences compared with the returned samples
NOISE_STEP = 1e-6  # s, step of the fourth differences that measure the positions' noise
DEVIATION_STRIDE = 10  # fine-grid points per deviation point (every 0.5 ms)


@dataclass(frozen=True)
class ArmLimits:
    """The limits a plan must obey, each shape (6,): rad, rad/s, rad/s^2, rad/s^3."""

    q_min: np.ndarray
    q_max: np.ndarray
    v_max: np.ndarray
    a_max: np.ndarray
    j_max: np.ndarray


def arm_limits(
    robot: hiika.Robot,
    *,
    velocity: Any = None,
    acceleration: Any = None,
    jerk: Any = None,
    velocity_scale: float = 1.0,
    acceleration_scale: float = 1.0,
    jerk_scale: float = 1.0,
) -> ArmLimits:
    """The robot's limits (or the request's overrides), times the request's scale factors.

    README "Python API"/"Planning": per-request limits replace the robot's; scale factors in
    (0, 1] apply on top; positions stay the robot's.
    """

    def pick(override: Any, own: np.ndarray) -> np.ndarray:
        return np.array(own if override is None else override, dtype=np.float64)

    return ArmLimits(
        q_min=np.array(robot.q_min, dtype=np.float64),
        q_max=np.array(robot.q_max, dtype=np.float64),
        v_max=pick(velocity, robot.v_max) * velocity_scale,
        a_max=pick(acceleration, robot.a_max) * acceleration_scale,
        j_max=pick(jerk, robot.j_max) * jerk_scale,
    )


def limits_of_request(robot: hiika.Robot, doc: dict[str, Any]) -> ArmLimits:
    """:func:`arm_limits` read from a request document's ``limits`` object."""
    lim = doc.get("limits", {})
    return arm_limits(
        robot,
        velocity=lim.get("velocity"),
        acceleration=lim.get("acceleration"),
        jerk=lim.get("jerk"),
        velocity_scale=lim.get("velocity_scale", 1.0),
        acceleration_scale=lim.get("acceleration_scale", 1.0),
        jerk_scale=lim.get("jerk_scale", 1.0),
    )


def waypoints_of_request(doc: dict[str, Any]) -> np.ndarray:
    """The request's waypoints as poses (m, 4, 4), by scipy (scalar-last: x, y, z, w)."""
    out = np.zeros((len(doc["waypoints"]), 4, 4))
    for i, wp in enumerate(doc["waypoints"]):
        p, o = wp["position"], wp["orientation"]
        out[i, :3, :3] = Rotation.from_quat([o["x"], o["y"], o["z"], o["w"]]).as_matrix()
        out[i, :3, 3] = [p["x"], p["y"], p["z"]]
        out[i, 3, 3] = 1.0
    return out


def pose_dict(T: np.ndarray) -> dict[str, dict[str, float]]:
    """A request waypoint from a pose (4, 4), by scipy (named w, x, y, z in the request)."""
    x, y, z, w = Rotation.from_matrix(T[:3, :3]).as_quat()
    p = T[:3, 3]
    return {
        "position": {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])},
        "orientation": {"w": float(w), "x": float(x), "y": float(y), "z": float(z)},
    }


# ----------------------------------------------------------------------------- path geometry
def rotation_distance(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    """Angle [rad] of Ra^T Rb, shapes (k, 3, 3) -> (k,).

    ``|Ra - Rb|_F = 2 sqrt(2) sin(angle / 2)`` for rotation matrices: accurate at small angles,
    where the trace formula is not (and cross-checked against scipy in tests/planner/test_path).
    """
    chord = np.sqrt(np.sum((np.asarray(Ra) - np.asarray(Rb)) ** 2, axis=(-2, -1)))
    return 2.0 * np.arcsin(np.minimum(chord / (2.0 * np.sqrt(2.0)), 1.0))


class CartesianPath:
    """The request's path: straight lines in position, slerp in orientation (README 1.).

    Its own geometry, independent of ``planner.path``: segment i joins waypoints i and i + 1;
    the point at fraction u in [0, 1] has position ``p_i + u (p_{i+1} - p_i)`` and rotation
    ``R_i exp(u log(R_i^T R_{i+1}))`` (the shorter geodesic; the log by scipy).
    """

    GRID = 11  # fractions tried per segment before the golden-section refinement
    GOLDEN_STEPS = 32

    def __init__(self, waypoints: np.ndarray) -> None:
        W = np.asarray(waypoints, dtype=np.float64)
        self.W = W
        self.p = W[:, :3, 3]
        self.R = W[:, :3, :3]
        if W.shape[0] > 1:
            rel = np.swapaxes(self.R[:-1], 1, 2) @ self.R[1:]
            self.w = Rotation.from_matrix(rel).as_rotvec()
        else:
            self.w = np.zeros((0, 3))

    def distances(
        self, seg: np.ndarray, X: np.ndarray, precision: float, precision_rotation: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Distances of poses X (k, 4, 4) from segments seg (k,).

        Returns:
            Per pose: the position distance to the segment [m], the rotation distance to the
            segment's geodesic [rad] (each minimised over the fraction on its own), and the
            combined distance ``min_u max(dp(u) / precision, dr(u) / precision_rotation)``
            (<= 1 when one point of the path is within both precisions).

        The rotation at fraction u is ``R_i E(u)``, ``E(u) = I + sin(u t) K + (1 - cos(u t)) K^2``
        (Rodrigues; K the skew matrix of the unit axis, t the angle); with
        ``A = I - R_i^T R_x``, ``|R_i E - R_x|_F^2 = |A + s K + c K^2|_F^2
        = |A|^2 + 2 s^2 + 2 c^2 + 2 s <A, K> + 2 c <A, K^2>`` (|K|^2 = |K^2|^2 = 2,
        <K, K^2> = 0), so each trial fraction costs a few scalars per pose. The terms cancel
        to the squared distance: the rotation distances are good to about 1e-8 rad.
        """
        seg = np.asarray(seg, dtype=np.int64)
        x, Rx = X[:, :3, 3], X[:, :3, :3]
        pa, pb = self.p[seg], self.p[seg + 1]
        d = pb - pa
        dd = np.einsum("ij,ij->i", d, d)
        with np.errstate(invalid="ignore", divide="ignore"):
            u = np.where(dd > 0, np.einsum("ij,ij->i", x - pa, d) / np.where(dd > 0, dd, 1), 0.0)
        u = np.clip(u, 0.0, 1.0)
        dp = np.linalg.norm(x - (pa + u[:, None] * d), axis=1)

        w = self.w[seg]
        angle = np.linalg.norm(w, axis=1)
        k = np.where(angle[:, None] > 0, w / np.where(angle > 0, angle, 1.0)[:, None], [1, 0, 0])
        K = np.zeros((seg.size, 3, 3))
        K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
        K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = k[:, 2], -k[:, 1], k[:, 0]
        K2 = np.einsum("nij,njk->nik", K, K)
        A = np.eye(3) - np.einsum("nji,njk->nik", self.R[seg], Rx)
        a0 = np.sum(A * A, axis=(1, 2))
        a1 = np.sum(A * K, axis=(1, 2))
        a2 = np.sum(A * K2, axis=(1, 2))

        def f_rot(uu: np.ndarray) -> np.ndarray:
            sn, cs = np.sin(uu * angle), 1.0 - np.cos(uu * angle)
            chord2 = np.maximum(a0 + 2 * sn * sn + 2 * cs * cs + 2 * sn * a1 + 2 * cs * a2, 0.0)
            return 2.0 * np.arcsin(np.minimum(np.sqrt(chord2) / (2.0 * np.sqrt(2.0)), 1.0))

        def f_both(uu: np.ndarray) -> np.ndarray:
            ep = np.linalg.norm(x - (pa + uu[:, None] * d), axis=1) / precision
            return np.maximum(ep, f_rot(uu) / precision_rotation)

        return dp, self._minimise(f_rot, seg.size), self._minimise(f_both, seg.size)

    def _minimise(self, f: Any, k: int) -> np.ndarray:
        """min over u in [0, 1] of f (vectorised over k poses): a grid, then golden sections."""
        grid = np.linspace(0.0, 1.0, self.GRID)
        values = np.stack([f(np.full(k, g)) for g in grid])  # (GRID, k)
        best = np.argmin(values, axis=0)
        lo = grid[np.maximum(best - 1, 0)]
        hi = grid[np.minimum(best + 1, self.GRID - 1)]
        g = (np.sqrt(5.0) - 1.0) / 2.0
        a, b = hi - g * (hi - lo), lo + g * (hi - lo)
        fa, fb = f(a), f(b)
        for _ in range(self.GOLDEN_STEPS):
            left = fa < fb
            hi = np.where(left, b, hi)
            lo = np.where(left, lo, a)
            a_new = np.where(left, hi - g * (hi - lo), b)
            b_new = np.where(left, a, lo + g * (hi - lo))
            fa_new = np.where(left, np.nan, fb)
            fb_new = np.where(left, fa, np.nan)
            need_a, need_b = np.isnan(fa_new), np.isnan(fb_new)
            if need_a.any():
                fa_new[need_a] = f(a_new)[need_a]
            if need_b.any():
                fb_new[need_b] = f(b_new)[need_b]
            a, b, fa, fb = a_new, b_new, fa_new, fb_new
        return np.minimum(values.min(axis=0), np.minimum(fa, fb))


# --------------------------------------------------------------------------------- findings
#: What a failure is filed under: the time grid and the samples being the trajectory; start
#: echoed and rest at both ends; joint limits; returned derivatives being those of the
#: positions; waypoints reached at their times; their IK branch slots; the Cartesian path.
PROMISES = ("samples", "rest", "limits", "derivatives", "waypoints", "branches", "path")


@dataclass
class Findings:
    """What the checker measured (independently), and the promises that failed."""

    failures: list[str] = field(default_factory=list)
    #: Peak |value| / limit per joint at the sample instants (from the samples alone) ...
    sampled_peak: dict[str, np.ndarray] = field(default_factory=dict)
    #: ... and on the dense grid (in-process only), from differences of positions.
    dense_peak: dict[str, np.ndarray] = field(default_factory=dict)
    deviation_position: float = 0.0  # m, largest over the checked instants
    deviation_rotation: float = 0.0  # rad
    deviation_combined: float = 0.0  # <= 1: within both precisions
    sampled_deviation_position: float = 0.0  # the same on the output samples only
    sampled_deviation_rotation: float = 0.0
    waypoint_position_error: float = 0.0  # m
    waypoint_rotation_error: float = 0.0  # rad
    derivative_error: dict[str, float] = field(default_factory=dict)  # measured / allowed
    position_noise: float = 0.0  # rad, measured rounding noise of the evaluated positions

    def expect(self, promise: str, ok: Any, message: str) -> None:
        """Records ``[promise] message`` unless ok; promise is one of :data:`PROMISES`."""
        assert promise in PROMISES, promise
        if not ok:
            self.failures.append(f"[{promise}] {message}")

    def broken(self, *promises: str) -> list[str]:
        """The failures of the given promises (all when none is given)."""
        return [f for f in self.failures
                if not promises or f[1 : f.index("]")] in promises]  # fmt: skip

    def raise_failures(self, *promises: str) -> None:
        """Raises one AssertionError listing the failures (of the given promises, or all)."""
        broken = self.broken(*promises)
        if broken:
            raise AssertionError("trajectory breaks promises:\n  " + "\n  ".join(broken))


def _worst(ratio: np.ndarray, times: np.ndarray) -> str:
    """Where a (n, 6) ratio array peaks: 'x at t = ... s, joint j'."""
    k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    return f"{ratio[k, j]:.9g} at t = {times[k]:.6f} s, joint {j + 1}"


# ---------------------------------------------------------------------- JSON-level checks
#: Peano constant of the corrected trapezoid rule on [0, T]:
#: q1 - q0 - T (v0 + v1) / 2 + T^2 (a1 - a0) / 12 = int K(u) jerk(u) du with
#: K(u) = T^2 / 12 - u (T - u) / 2, int |K| = C * T^3 (C below, by quadrature), int K = 0.
CORRECTED_TRAPEZOID = 0.032075014597999996
#: The same for the trapezoid rule on the accelerations: v1 - v0 - T (a0 + a1) / 2 =
#: int (T / 2 - u) jerk(u) du, int |T / 2 - u| du = T^2 / 4.
TRAPEZOID = 0.25


def _expect_waypoints(F: Findings, W: np.ndarray, Tw: np.ndarray, msg: str) -> None:
    """Expect the poses ``Tw`` (m, 4, 4) to be the waypoints ``W`` within the promise.

    Keeps the largest errors seen in ``F``; ``msg`` names the waypoint ``{i}``, the error
    ``{err}`` and its ``{unit}``.
    """
    ep = np.linalg.norm(Tw[:, :3, 3] - W[:, :3, 3], axis=1)
    er = rotation_distance(W[:, :3, :3], Tw[:, :3, :3])
    F.waypoint_position_error = max(F.waypoint_position_error, float(ep.max()))
    F.waypoint_rotation_error = max(F.waypoint_rotation_error, float(er.max()))
    for e, tol, unit in ((ep, WAYPOINT_POSITION_TOL, "m"), (er, WAYPOINT_ROTATION_TOL, "rad")):
        F.expect("waypoints", e.max() <= tol,
                 msg.format(i=int(np.argmax(e)), err=float(e.max()), unit=unit))  # fmt: skip


def check_samples(
    robot: hiika.Robot,
    waypoints: np.ndarray,
    *,
    times: np.ndarray,
    positions: np.ndarray,
    velocities: np.ndarray,
    accelerations: np.ndarray,
    waypoint_times: np.ndarray,
    waypoint_positions: np.ndarray | None,
    branches: np.ndarray | None,
    limits: ArmLimits,
    sample_period: float,
    start: np.ndarray | None = None,
    precision: float = PRECISION,
    precision_rotation: float = PRECISION_ROTATION,
    findings: Findings | None = None,
) -> Findings:
    """The promises that the samples alone can show (what a JSON response carries)."""
    F = findings if findings is not None else Findings()
    t = np.asarray(times, dtype=np.float64)
    q, v, a = (np.asarray(x, dtype=np.float64) for x in (positions, velocities, accelerations))
    W = np.asarray(waypoints, dtype=np.float64)
    wt = np.asarray(waypoint_times, dtype=np.float64)
    T = sample_period
    n = t.size
    F.expect(
        "samples",
        q.shape == v.shape == a.shape == (n, 6),
        f"sample shapes {q.shape} {v.shape} {a.shape} for {n} times",
    )
    F.expect(
        "samples", all(np.all(np.isfinite(x)) for x in (t, q, v, a)), "samples are not all finite"
    )
    if F.broken("samples"):  # nothing below can be read
        return F

    # Time grid: 0, T, 2T, ... and the exact end (README: samples every sample_period).
    dt = np.diff(t)
    F.expect("samples", t[0] == 0.0, f"first sample at t = {t[0]!r}, not 0")
    if n > 1:
        F.expect(
            "samples",
            np.all(np.abs(dt[:-1] - T) <= 1e-9 * max(1.0, t[-1])),
            f"sample spacing {dt[:-1].min():.12g}..{dt[:-1].max():.12g} s, not {T}",
        )
        F.expect(
            "samples", 0.0 < dt[-1] <= T * (1 + 1e-9), f"last step {dt[-1]!r} s not in (0, {T}]"
        )

    # Start echoed exactly, rest at both ends (README "Planning": starts and ends at rest).
    if start is not None:
        F.expect(
            "rest",
            np.array_equal(q[0], np.asarray(start, dtype=np.float64)),
            f"first sample {q[0].tolist()} is not the start {list(start)}",
        )
    for name, x in (("velocity", v), ("acceleration", a)):
        for where, row in (("start", x[0]), ("end", x[-1])):
            F.expect(
                "rest", np.abs(row).max() <= REST_TOL, f"{name} at the {where} is {row.tolist()}"
            )

    # Limits at the samples, and exact mean values between them.
    out = np.maximum(limits.q_min - q, q - limits.q_max)
    F.expect(
        "limits",
        bool(np.all(out <= POSITION_LIMIT_TOL)),
        f"position outside the joint limits by {_worst(out, t)} rad",
    )
    rv, ra = np.abs(v) / limits.v_max, np.abs(a) / limits.a_max
    F.sampled_peak = {"velocity": rv.max(axis=0), "acceleration": ra.max(axis=0)}
    F.expect("limits", rv.max() <= LIMIT_FACTOR, f"sampled velocity / limit {_worst(rv, t)}")
    F.expect("limits", ra.max() <= LIMIT_FACTOR, f"sampled acceleration / limit {_worst(ra, t)}")
    if n > 1:
        h = dt[:, None]
        # Rounding of a difference of two samples: a few units in the last place.
        ulp, ulp_v, ulp_a = (4 * np.spacing(np.abs(x).max() + 1.0) for x in (q, v, a))
        mean_v = np.maximum(np.abs(np.diff(q, axis=0)) - ulp, 0) / h / limits.v_max
        mean_a = np.maximum(np.abs(np.diff(v, axis=0)) - ulp_v, 0) / h / limits.a_max
        mean_j = np.maximum(np.abs(np.diff(a, axis=0)) - ulp_a, 0) / h / limits.j_max
        F.sampled_peak["jerk"] = mean_j.max(axis=0)
        for name, r in (("velocity", mean_v), ("acceleration", mean_a), ("jerk", mean_j)):
            F.expect(
                "limits",
                r.max() <= LIMIT_FACTOR,
                f"mean {name} between samples / limit {_worst(r, t[:-1])}",
            )

        # The returned velocities and accelerations are the derivatives of the positions: the
        # corrected trapezoid rule holds to C T^3 j_max (q from v), the trapezoid rule on the
        # accelerations to T^2 / 4 j_max (v from a); both with the jerk within its limit.
        j = limits.j_max * LIMIT_FACTOR
        e_q = np.diff(q, axis=0) - 0.5 * h * (v[:-1] + v[1:]) + h**2 / 12 * np.diff(a, axis=0)
        allowed_q = CORRECTED_TRAPEZOID * h**3 * j + ulp
        e_v = np.diff(v, axis=0) - 0.5 * h * (a[:-1] + a[1:])
        allowed_v = TRAPEZOID * h**2 * j + ulp_v
        F.derivative_error["sampled velocity"] = float((np.abs(e_q) / allowed_q).max())
        F.derivative_error["sampled acceleration"] = float((np.abs(e_v) / allowed_v).max())
        F.expect(
            "derivatives",
            F.derivative_error["sampled velocity"] <= 1.0,
            "returned velocities are not the derivative of the positions: "
            f"{_worst(np.abs(e_q) / allowed_q, t[:-1])} x the allowed quadrature error",
        )
        F.expect(
            "derivatives",
            F.derivative_error["sampled acceleration"] <= 1.0,
            "returned accelerations are not the derivative of the velocities: "
            f"{_worst(np.abs(e_v) / allowed_v, t[:-1])} x the allowed quadrature error",
        )

    # Waypoints: times ordered within the trajectory, the last at the end.
    m = W.shape[0]
    if wt.shape != (m,):
        F.expect("waypoints", False, f"{wt.shape[0]} waypoint times for {m} waypoints")
        return F
    F.expect(
        "waypoints", bool(np.all(np.diff(wt) >= 0)), f"waypoint times not ordered: {wt.tolist()}"
    )
    F.expect(
        "waypoints",
        wt[0] >= 0 and abs(wt[-1] - t[-1]) <= 1e-9,
        f"waypoint times {wt[0]}..{wt[-1]} not ending at the end {t[-1]}",
    )
    if start is None:
        F.expect(
            "waypoints",
            wt[0] == 0.0,
            f"without a start the first waypoint is at t = {wt[0]}, not 0",
        )
    if waypoint_positions is not None:
        wq = np.asarray(waypoint_positions, dtype=np.float64)
        Tw = hiika.forward_kinematics(robot, wq)
        _expect_waypoints(F, W, Tw, "FK of waypoint {i}'s joint vector is {err:.3g} {unit} off")
        # The trajectory passes there at the waypoint time: Taylor from the nearest sample
        # with the returned q, v, a; the remainder is at most j_max |dt|^3 / 6.
        k = np.clip(np.rint(wt / T).astype(np.int64), 0, n - 1)
        k = np.where(
            np.abs(t[np.minimum(k + 1, n - 1)] - wt) < np.abs(t[k] - wt),
            np.minimum(k + 1, n - 1),
            k,
        )
        d = (wt - t[k])[:, None]
        pred = q[k] + v[k] * d + 0.5 * a[k] * d**2
        allowed = limits.j_max * LIMIT_FACTOR * np.abs(d) ** 3 / 6 + 1e-12
        r = np.abs(pred - wq) / allowed
        F.derivative_error["waypoint time"] = float(r.max())
        F.expect(
            "waypoints",
            r.max() <= 1.0,
            f"the trajectory is not at waypoint {int(np.argmax(r.max(axis=1)))}'s joint "
            f"vector at its waypoint time ({r.max():.3g} x the Taylor bound)",
        )
        if branches is not None:
            _check_branches(robot, W, wq, np.asarray(branches), F)

    # The path: FK of the samples against the request's path, segment by waypoint times.
    if m > 1:
        on = t >= wt[0]
        dp, dr, dc = path_deviation(robot, W, wt, t[on], q[on], precision, precision_rotation)
        F.sampled_deviation_position = float(dp.max(initial=0.0))
        F.sampled_deviation_rotation = float(dr.max(initial=0.0))
        F.deviation_position = max(F.deviation_position, F.sampled_deviation_position)
        F.deviation_rotation = max(F.deviation_rotation, F.sampled_deviation_rotation)
        F.deviation_combined = max(F.deviation_combined, float(dc.max(initial=0.0)))
        _expect_deviation(F, t[on], dp, dr, dc, precision, precision_rotation, "sample")
    return F


#: The keys of a ROS 2 trajectory_msgs/msg/JointTrajectory and of its points (the message
#: definitions of ROS 2 Humble and Jazzy, as rosbridge writes them in JSON).
ROS_MESSAGE_KEYS = {"header", "joint_names", "points"}
ROS_POINT_KEYS = {"positions", "velocities", "accelerations", "effort", "time_from_start"}
_NS = 1_000_000_000


def document_layout(body: dict[str, Any]) -> str:
    """The layout of a plan document, from its keys: "ros", "points" or "columns"."""
    if "trajectory" in body:
        return "ros"
    return "points" if "points" in body else "columns"


def _is_int(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _ros_samples(F: Findings, msg: Any) -> tuple[np.ndarray, ...] | None:
    """The samples of a JointTrajectory message (times [s], q, v, a), its form checked; None
    when they cannot be read."""
    if not isinstance(msg, dict) or set(msg) != ROS_MESSAGE_KEYS:
        keys = sorted(msg) if isinstance(msg, dict) else msg
        F.expect("samples", False, f"trajectory keys {keys!r}, not {sorted(ROS_MESSAGE_KEYS)}")
        return None
    # A trajectory stamped 0 starts on receipt; joint space has no frame.
    F.expect("samples", msg["header"] == {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
             f"header {msg['header']!r}")  # fmt: skip
    pts = msg["points"]
    if not isinstance(pts, list) or not all(isinstance(p, dict) and set(p) == ROS_POINT_KEYS
                                            for p in pts):  # fmt: skip
        bad = [i for i, p in enumerate(pts) if not isinstance(p, dict)
               or set(p) != ROS_POINT_KEYS][:1] if isinstance(pts, list) else "list"  # fmt: skip
        F.expect("samples", False, f"points {bad} not JointTrajectoryPoints "
                                   f"(keys {sorted(ROS_POINT_KEYS)})")  # fmt: skip
        return None
    F.expect("samples", all(p["effort"] == [] for p in pts), "a point has efforts (none planned)")
    ns: list[int] = []
    for i, p in enumerate(pts):
        d = p["time_from_start"]
        ok = (isinstance(d, dict) and set(d) == {"sec", "nanosec"} and _is_int(d["sec"])
              and _is_int(d["nanosec"]) and d["sec"] >= 0 and 0 <= d["nanosec"] < _NS)
        F.expect("samples", ok, f"point {i}: time_from_start {d!r} is no Duration "
                                f"(sec >= 0, 0 <= nanosec < 1e9, integers)")  # fmt: skip
        if not ok:
            return None
        ns.append(d["sec"] * _NS + d["nanosec"])
    F.expect("samples", all(b > a for a, b in zip(ns, ns[1:], strict=False)),
             "time_from_start not strictly increasing")  # fmt: skip
    t = np.array(ns, dtype=np.float64) / 1e9  # as the other layouts write them (whole ns)
    q, v, a = (np.array([p[k] for p in pts], dtype=np.float64).reshape(-1, 6)
               for k in ("positions", "velocities", "accelerations"))  # fmt: skip
    return t, q, v, a


def check_document(
    robot: hiika.Robot,
    waypoints: np.ndarray,
    body: dict[str, Any],
    limits: ArmLimits,
    *,
    sample_period: float,
    start: np.ndarray | None = None,
    precision: float = PRECISION,
    precision_rotation: float = PRECISION_ROTATION,
    layout: str | None = None,
    joint_names: Sequence[str] | None = None,
) -> Findings:
    """:func:`check_samples` on a plan document (the CLI's output, the service's response) in
    any layout: ``columns`` (``time_from_start``, ``positions``, ...), ``points`` (a list of
    ``{"positions", ..., "time_from_start"}``) or ``ros`` (``trajectory``: a
    trajectory_msgs/msg/JointTrajectory, ``time_from_start`` as ``{"sec", "nanosec"}``, its
    header, empty efforts and its joint names checked too).

    Args:
        layout: The layout the document must have (any when None).
        joint_names: The names it must carry (its ``joint_names``, and the message's in the
            ros layout); the robot's when None.
    """
    F = Findings()
    found = document_layout(body)
    if layout is not None:
        F.expect("samples", found == layout and body.get("layout", layout) == layout,
                 f"a {found} document (layout {body.get('layout')!r}), not {layout}")  # fmt: skip
    names = list(robot.joint_names if joint_names is None else joint_names)
    F.expect("samples", body.get("joint_names") == names,
             f"joint_names {body.get('joint_names')!r}, not {names}")  # fmt: skip
    samples = ("time_from_start", "positions", "velocities", "accelerations")
    others = {"columns": {"points", "trajectory"}, "points": {"trajectory", *samples},
              "ros": {"points", *samples}}[found]  # fmt: skip
    F.expect("samples", not others & set(body), f"a {found} document also has "
                                                f"{sorted(others & set(body))}")  # fmt: skip
    if found == "ros":
        msg = body["trajectory"]
        read = _ros_samples(F, msg)
        if read is None:
            return F
        F.expect("samples", isinstance(msg, dict) and msg["joint_names"] == names,
                 f"trajectory.joint_names {msg['joint_names']!r}, not {names}")  # fmt: skip
        t, q, v, a = read
    elif found == "points":
        pts = body["points"]
        t = np.array([p["time_from_start"] for p in pts], dtype=np.float64)
        q, v, a = (np.array([p[k] for p in pts], dtype=np.float64).reshape(-1, 6)
                   for k in ("positions", "velocities", "accelerations"))  # fmt: skip
    else:
        t = np.array(body["time_from_start"], dtype=np.float64)
        q, v, a = (np.array(body[k], dtype=np.float64).reshape(-1, 6)
                   for k in ("positions", "velocities", "accelerations"))  # fmt: skip
    return check_samples(
        robot,
        waypoints,
        times=t,
        positions=q,
        velocities=v,
        accelerations=a,
        waypoint_times=np.array(body["waypoint_times"], dtype=np.float64),
        waypoint_positions=np.array(body["waypoint_positions"], dtype=np.float64).reshape(-1, 6),
        branches=np.array(body["branches"], dtype=np.int64),
        limits=limits,
        sample_period=sample_period,
        start=start,
        precision=precision,
        precision_rotation=precision_rotation,
        findings=F,
    )


def _check_branches(robot: hiika.Robot, W: np.ndarray, wq: np.ndarray, branches: np.ndarray,
                    F: Findings) -> None:  # fmt: skip
    """Each waypoint's joint vector is the IK solution in its reported slot (mod 2 pi)."""
    res = hiika.solve_ik(robot, W)
    qs = np.asarray(res.q).reshape(W.shape[0], -1, 6)
    singular = np.asarray(res.singular).reshape(W.shape[0], -1)
    for i, slot in enumerate(branches):
        if singular[i, slot]:
            continue  # a free joint: the plan takes it from its neighbours
        d = np.angle(np.exp(1j * (wq[i] - qs[i, slot])))
        F.expect(
            "branches",
            bool(np.all(np.abs(d) <= BRANCH_TOL)),
            f"waypoint {i}: joint vector {wq[i].tolist()} is not IK slot {slot}'s "
            f"{qs[i, slot].tolist()}",
        )


def path_deviation(robot: hiika.Robot, W: np.ndarray, wt: np.ndarray, t: np.ndarray,
                   q: np.ndarray, precision: float, precision_rotation: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """Distances of FK(q) at times t from the path segment that the waypoint times assign.

    Between ``wt[i]`` and ``wt[i + 1]`` the tool is on segment i (README: the tool moves on
    straight lines, slerp in orientation, between consecutive waypoints).
    """
    if t.size == 0:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    seg = np.clip(np.searchsorted(wt, t, side="right") - 1, 0, W.shape[0] - 2)
    return CartesianPath(W).distances(seg, hiika.forward_kinematics(robot, q), precision,
                                      precision_rotation)  # fmt: skip


def _expect_deviation(F: Findings, t: np.ndarray, dp: np.ndarray, dr: np.ndarray,
                      dc: np.ndarray, precision: float, precision_rotation: float,
                      what: str) -> None:  # fmt: skip
    if dp.size == 0:
        return
    k = int(np.argmax(dc))
    F.expect(
        "path",
        dc.max() <= 1.0 + 1e-9,
        f"{what} at t = {t[k]:.6f} s is off the path beyond the precision: "
        f"{dp[k]:.4g} m / {dr[k]:.4g} rad (precision {precision:g} m / "
        f"{precision_rotation:g} rad; largest {dp.max():.4g} m, {dr.max():.4g} rad)",
    )


# -------------------------------------------------------------------- in-process (evaluator)
def _positions(evaluate: Any, t: np.ndarray) -> np.ndarray:
    return np.asarray(evaluate(np.asarray(t, dtype=np.float64))[0], dtype=np.float64)


def check_trajectory(
    robot: hiika.Robot,
    waypoints: np.ndarray,
    traj: Any,
    limits: ArmLimits,
    *,
    sample_period: float,
    start: np.ndarray | None = None,
    precision: float = PRECISION,
    precision_rotation: float = PRECISION_ROTATION,
) -> Findings:
    """Every planning promise of an in-process plan (a ``planner.Trajectory``).

    The samples are checked as :func:`check_samples` does; the evaluator
    ``traj.evaluate`` then gives POSITIONS on a 0.1 ms grid (at rest outside the
    trajectory, as the robot is), checked to be the samples' trajectory, and differenced:

    * limits: central differences with half-width h = 1 ms; a first/second/third difference is
      a weighted average (positive kernel) of the velocity/acceleration/jerk over the stencil,
      so it cannot exceed their peak; it misses the peak by at most the smoothing (velocity:
      j h^2 / 6 near a peak; acceleration: j h / 3; jerk: its variation within 3 ms); the
      positions' measured rounding noise d enters as 2^n d / (2h, h^2, h^3);
    * the returned velocities and accelerations at the sample instants: central differences
      with h = 0.1 ms, off by at most j h^2 / 6 (velocity) and j h / 3 (acceleration) with
      the jerk within its limit, plus the noise;
    * jerk limits are judged on both sides of every jerk jump: the stencils slide over the
      whole grid, so each side is seen by stencils that lie entirely on it;
    * rest at both ends from positions: |q(t) - q(0)| <= j t^3 / 6 for small t;
    * each waypoint: FK of q(waypoint_times[i]) is waypoint i to 1e-10 m and 1e-9 rad;
    * the path, also every 0.5 ms between the samples.
    """
    W = np.asarray(waypoints, dtype=np.float64)
    F = check_samples(
        robot,
        W,
        times=traj.times,
        positions=traj.positions,
        velocities=traj.velocities,
        accelerations=traj.accelerations,
        waypoint_times=traj.waypoint_times,
        waypoint_positions=traj.waypoint_positions,
        branches=traj.branches,
        limits=limits,
        sample_period=sample_period,
        start=start,
        precision=precision,
        precision_rotation=precision_rotation,
    )
    evaluate = traj.evaluate
    ts = np.asarray(traj.times, dtype=np.float64)
    duration = float(ts[-1])
    j_bound = limits.j_max * LIMIT_FACTOR

    # The evaluator is the trajectory: its positions at the sample times are the samples.
    q_at = _positions(evaluate, ts)
    gap = np.abs(q_at - traj.positions)
    F.expect(
        "samples",
        gap.max() <= SAME_TRAJECTORY_TOL,
        f"the samples are not the trajectory's positions: {_worst(gap, ts)} rad",
    )

    # Noise of the positions: fourth differences at 1 us see rounding only (the jerk-limited
    # motion contributes j NOISE_STEP^3 < 1e-16 rad); the largest one bounds the noise.
    probe = np.linspace(0.0, duration, min(4001, max(2, int(duration / 1e-3))))
    Q = [_positions(evaluate, probe + k * NOISE_STEP) for k in range(5)]
    d4 = np.abs(Q[4] - 4 * Q[3] + 6 * Q[2] - 4 * Q[1] + Q[0]).max()
    noise = max(float(d4), 16 * float(np.spacing(np.abs(Q[0]).max() + 1.0)))
    F.position_noise = noise

    # The fine grid, padded on both sides: the robot rests before and after.
    widest = max(max(v) for v in LIMIT_STEPS.values())
    pad = int(np.ceil(3 * widest / FINE_STEP)) + 2
    n = int(np.ceil(duration / FINE_STEP))
    tf = np.arange(-pad, n + pad + 1) * FINE_STEP
    qf = _positions(evaluate, tf)
    if not np.all(np.isfinite(qf)):
        F.expect("samples", False, "the trajectory's positions are not finite")
        F.raise_failures()

    # Limits from differences of positions: every stencil position on the grid.
    for name, lim in (("velocity", limits.v_max), ("acceleration", limits.a_max),
                      ("jerk", limits.j_max)):  # fmt: skip
        peak = np.zeros(6)
        for h_wanted in LIMIT_STEPS[name]:
            s = int(round(h_wanted / FINE_STEP))
            h = s * FINE_STEP
            if name == "velocity":
                D, tt, amp = (qf[2 * s :] - qf[: -2 * s]) / (2 * h), tf[s:-s], noise / h
            elif name == "acceleration":
                D = (qf[2 * s :] - 2 * qf[s:-s] + qf[: -2 * s]) / h**2
                tt, amp = tf[s:-s], 4 * noise / h**2
            else:
                D = (qf[3 * s :] - 3 * qf[2 * s : -s] + 3 * qf[s : -2 * s] - qf[: -3 * s]) / h**3
                tt, amp = tf[: -3 * s] + 1.5 * h, 8 * noise / h**3
            r = np.abs(D) / lim
            peak = np.maximum(peak, r.max(axis=0))
            allowed = LIMIT_FACTOR + amp / lim
            F.expect(
                "limits",
                bool(np.all(r <= allowed)),
                f"{name} / limit (differences of positions, h = {h * 1e3:g} ms) "
                f"{_worst(r, tt)}; allowed {allowed.max():.9g} (noise included)",
            )
        F.dense_peak[name] = peak
    out = np.maximum(limits.q_min - qf, qf - limits.q_max)
    F.expect(
        "limits",
        bool(np.all(out <= POSITION_LIMIT_TOL)),
        f"position outside the joint limits between samples by {_worst(out, tf)} rad",
    )

    # The returned velocities and accelerations are the derivatives of the positions.
    hc = CONSISTENCY_STEP
    qm, q0, qp = (_positions(evaluate, ts + c * hc) for c in (-1.0, 0.0, 1.0))
    d1 = (qp - qm) / (2 * hc)
    d2 = (qp - 2 * q0 + qm) / hc**2
    allowed_v = j_bound * hc**2 / 6 + noise / hc
    allowed_a = j_bound * hc / 3 + 4 * noise / hc**2
    ev = np.abs(np.asarray(traj.velocities) - d1) / allowed_v
    ea = np.abs(np.asarray(traj.accelerations) - d2) / allowed_a
    F.derivative_error["velocity"] = float(ev.max())
    F.derivative_error["acceleration"] = float(ea.max())
    F.expect(
        "derivatives",
        ev.max() <= 1.0,
        "returned velocity is not the derivative of the positions: "
        f"{_worst(ev, ts)} x the allowed difference error",
    )
    F.expect(
        "derivatives",
        ea.max() <= 1.0,
        "returned acceleration is not the second derivative of the "
        f"positions: {_worst(ea, ts)} x the allowed difference error",
    )

    # Rest from positions: starting and ending with zero velocity and acceleration, the
    # jerk-limited motion stays within j t^3 / 6 of the end points for a while.
    for where, t_end, sign in (("start", 0.0, 1.0), ("end", duration, -1.0)):
        small = np.array([1e-5, 3e-5, 1e-4, 3e-4])
        small = small[small < 0.5 * duration]
        dq = np.abs(_positions(evaluate, t_end + sign * small) - _positions(evaluate, [t_end]))
        bound = j_bound * small[:, None] ** 3 / 6 + 2 * noise
        F.expect(
            "rest",
            bool(np.all(dq <= bound)),
            f"not at rest at the {where}: q moves {dq.max():.3g} rad within "
            f"{small[int(np.argmax((dq / bound).max(axis=1)))]:.0e} s",
        )

    # Waypoints, exactly at their times, and continuity across them (where the approach
    # move joins the path, where a merged waypoint sits).
    wt = np.asarray(traj.waypoint_times, dtype=np.float64)
    if wt.shape != (W.shape[0],):
        return F  # filed by check_samples
    qw = _positions(evaluate, wt)
    Tw = hiika.forward_kinematics(robot, qw)
    _expect_waypoints(F, W, Tw, "at its time, waypoint {i} is missed by {err:.3g} {unit}")
    eps = 1e-9
    jump = np.abs(_positions(evaluate, wt + eps) - _positions(evaluate, wt - eps))
    allowed_jump = 2 * eps * limits.v_max * LIMIT_FACTOR + 2 * noise
    F.expect(
        "waypoints",
        bool(np.all(jump <= allowed_jump)),
        f"the positions jump by {jump.max():.3g} rad at waypoint "
        f"{int(np.argmax((jump / allowed_jump).max(axis=1)))}",
    )

    # The path between the samples.
    if W.shape[0] > 1:
        on = (tf >= wt[0]) & (tf <= duration)
        idx = np.flatnonzero(on)[::DEVIATION_STRIDE]
        dp, dr, dc = path_deviation(robot, W, wt, tf[idx], qf[idx], precision,
                                    precision_rotation)  # fmt: skip
        F.deviation_position = max(F.deviation_position, float(dp.max(initial=0.0)))
        F.deviation_rotation = max(F.deviation_rotation, float(dr.max(initial=0.0)))
        F.deviation_combined = max(F.deviation_combined, float(dc.max(initial=0.0)))
        _expect_deviation(
            F,
            tf[idx],
            dp,
            dr,
            dc,
            precision,
            precision_rotation,
            "the trajectory (between samples)",
        )
    return F


def assert_plan_keeps_promises(*args: Any, **kwargs: Any) -> Findings:
    """:func:`check_trajectory`, raising on any failed promise; returns the findings."""
    F = check_trajectory(*args, **kwargs)
    F.raise_failures()
    return F


def assert_diagnostics_consistent(traj: Any, F: Findings, limits: ArmLimits) -> None:
    """The plan's own diagnostics agree with the independent findings (consistency only).

    * utilisation (velocity, acceleration): the peak of the returned samples over the limits,
      which the checker recomputed from the samples;
    * utilisation (jerk): no more than the dense peak found from positions, and no less than
      the peak of the mean jerks between samples (a mean is a value the jerk takes);
    * reported deviation: measured on the output samples against the sampled path, so at
      least the checker's distance of the same samples from the request's segments (the
      rotation: to the slerp at the same fraction, at least the closest one);
    * duration and duration ratio: the trajectory's duration; the ratio at least 1.
    """
    d = traj.diagnostics
    u = d.utilisation
    for name in ("velocity", "acceleration"):
        np.testing.assert_allclose(u[name], F.sampled_peak[name], rtol=1e-12, atol=1e-15,
                                   err_msg=f"utilisation[{name}]")  # fmt: skip
    assert np.all(u["jerk"] <= LIMIT_FACTOR), u["jerk"]
    if F.dense_peak:
        # The narrowest jerk difference (0.25 ms) falls short of the jerk just after a jump by
        # its variation within 0.75 ms: under 2 % of the limit on these paths.
        slack = 8 * F.position_noise / min(LIMIT_STEPS["jerk"]) ** 3 / limits.j_max
        assert np.all(u["jerk"] <= F.dense_peak["jerk"] + 0.02 + slack), (
            u["jerk"],
            F.dense_peak["jerk"],
        )
    assert d.max_deviation_position >= F.sampled_deviation_position - 1e-12, (
        d.max_deviation_position,
        F.sampled_deviation_position,
    )
    # The closed form of CartesianPath.distances loses digits to cancellation: its rotation
    # distances are good to about 1e-8 rad (six orders below the 0.01 rad precision).
    assert d.max_deviation_rotation >= F.sampled_deviation_rotation - 1e-8, (
        d.max_deviation_rotation,
        F.sampled_deviation_rotation,
    )
    assert d.duration == traj.times[-1]
    assert d.duration_ratio >= 1.0


# ------------------------------------------------------------------ seeded reachable paths
#: Path kinds of :func:`draw_path`.
KINDS = ("line", "arc", "polyline", "polyline-spin")
MARGIN = 0.3  # rad from the joint limits for the first configuration
SIGMA_MIN = 0.08  # smallest singular value of the Jacobian (m and rad per rad) of every vertex


def _fk(robot: hiika.Robot, q: np.ndarray) -> np.ndarray:
    return hiika.forward_kinematics(robot, np.asarray(q, dtype=np.float64))


def sigma_min(robot: hiika.Robot, q: np.ndarray, eps: float = 1e-6) -> float:
    """Smallest singular value of the numeric Jacobian (position; rotation vector) at q."""
    J = np.empty((6, 6))
    for j in range(6):
        d = np.zeros(6)
        d[j] = eps
        A, B = _fk(robot, q - d), _fk(robot, q + d)
        J[:3, j] = (B[:3, 3] - A[:3, 3]) / (2 * eps)
        J[3:, j] = Rotation.from_matrix(A[:3, :3].T @ B[:3, :3]).as_rotvec() / (2 * eps)
    return float(np.linalg.svd(J, compute_uv=False)[-1])


def _regular(robot: hiika.Robot, q: np.ndarray, margin: float) -> bool:
    inside = np.all((q > robot.q_min + margin) & (q < robot.q_max - margin))
    return bool(inside) and sigma_min(robot, q) > SIGMA_MIN


def _config(rng: np.random.Generator, robot: hiika.Robot) -> np.ndarray:
    for _ in range(500):
        q = rng.uniform(robot.q_min + MARGIN, robot.q_max - MARGIN)
        if _regular(robot, q, MARGIN):
            return q
    raise AssertionError("no regular configuration drawn")


def _excursion(rng: np.random.Generator, robot: hiika.Robot, q: np.ndarray,
               size: float) -> np.ndarray:  # fmt: skip
    for _ in range(500):
        q2 = q + rng.uniform(-size, size, 6)
        if _regular(robot, q2, 0.05):
            return q2
    raise AssertionError("no regular excursion drawn")


def _arc(rng: np.random.Generator, T0: np.ndarray, T1: np.ndarray, T2: np.ndarray) -> np.ndarray:
    """Waypoints on the circle through the positions of T0, T1, T2 from T0 to T2 (through T1's
    side), orientations slerped from T0's to T2's."""
    p0, p1, p2 = T0[:3, 3], T1[:3, 3], T2[:3, 3]
    a, b = p1 - p0, p2 - p0
    n = np.cross(a, b)
    centre = p0 + np.linalg.solve(np.array([a, b, n]), [a @ a / 2, b @ b / 2, 0.0])
    e1 = p0 - centre
    r = np.linalg.norm(e1)
    e1 /= r
    e2 = np.cross(n / np.linalg.norm(n), e1)
    if (p1 - centre) @ e2 < 0:  # go round through T1's side
        e2 = -e2
    v2 = p2 - centre
    sweep = np.arctan2(v2 @ e2, v2 @ e1) % (2 * np.pi)
    m = int(rng.integers(6, 12))
    u = np.linspace(0.0, 1.0, m)
    W = np.repeat(T0[None], m, axis=0)
    W[:, :3, :3] = Slerp([0.0, 1.0], Rotation.from_matrix([T0[:3, :3], T2[:3, :3]]))(u).as_matrix()
    W[:, :3, 3] = centre + r * (np.cos(u * sweep)[:, None] * e1 + np.sin(u * sweep)[:, None] * e2)
    W[0], W[-1] = T0, T2
    return W


def draw_path(rng: np.random.Generator, robot: hiika.Robot, kind: str
              ) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """A reachable path of the kind: (its first configuration q0, waypoints (m, 4, 4))."""
    q0 = _config(rng, robot)
    if kind in ("line", "arc"):
        q2 = _excursion(rng, robot, q0, 0.25)
        T0, T2 = _fk(robot, q0), _fk(robot, q2)
        if kind == "line":
            return q0, np.stack([T0, T2])
        return q0, _arc(rng, T0, _fk(robot, 0.5 * (q0 + q2)), T2)
    qs = [q0]
    for _ in range(int(rng.integers(2, 5))):
        qs.append(_excursion(rng, robot, qs[-1], 0.2))
    W = _fk(robot, np.stack(qs))
    if kind == "polyline-spin":  # a rotation in place at one vertex
        k = int(rng.integers(0, len(qs)))
        S = W[k].copy()
        S[:3, :3] = S[:3, :3] @ Rotation.from_rotvec(rng.uniform(-0.3, 0.3, 3)).as_matrix()
        W = np.concatenate([W[: k + 1], S[None], W[k + 1 :]])
    return q0, W
