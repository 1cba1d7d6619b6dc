"""plan = sample -> solve -> select -> check precision -> time -> smooth -> report.

A Cartesian tool path (request waypoints) becomes a time-parameterised joint trajectory:

1. :func:`planner.path.sample_path` samples straight lines / slerps between the waypoints.
2. ``hiika.solve_ik`` solves every sample in one batch; samples the IK flags as singular (where a
   joint is free) are solved again seeded, per branch slot, by their nearest regular neighbour's
   solution, so that the free joint stays where the path has it.
3. :func:`planner.selection.select_dp` picks one candidate per sample (Descartes' ladder DP).
4. MoveIt's 2024 precision check: the FK of each step's joint-space midpoint against the
   Cartesian midpoint; a step off by more than the precision is bisected (the Cartesian midpoint
   inserted and solved) and the selection run again, at most :data:`MAX_BISECTIONS` times.
5. ``planner.timing.time_parameterize`` times the joint path (TOPP-RA, then Ruckig), preceded by
   an ``approach_move`` from the start when the start is not the path's first configuration.

Every error index is the request's waypoint index, never an internal sample index.
"""

from __future__ import annotations

import logging
import time
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hiika import solve_ik
from hiika.errors import HiikaError
from hiika.kinematics import forward_kinematics, link_frames, pose_errors
from hiika.result import COUPLED_JOINTS, ELBOW, N_SLOTS, SHOULDER, SINGULAR_NAMES, WRIST
from hiika.robot import Robot

from .path import (
    SampledPath,
    check_waypoints,
    deviation_from_path,
    insert_midpoints,
    midpoint_deviation,
    sample_path,
)
from .request import IK_METHODS, SAMPLE_PERIOD_RANGE
from .selection import Ladder, Selection, SelectionError, expand_candidates, select_dp
from .timing import TimedPath, approach_move, concatenate, time_parameterize
from .types import (
    Diagnostics,
    Discontinuity,
    FloatArray,
    InvalidRequest,
    Limits,
    PlanningError,
    PlanOptions,
    Trajectory,
    UnreachableWaypoint,
    check_deadline,
)

logger = logging.getLogger(__name__)

#: Rounds of the precision check's bisection; each round halves the offending steps, so a step
#: can shrink to 1/64 of the sampling step before the plan gives up.
MAX_BISECTIONS = 6

#: A start closer than this to the path's first configuration is that configuration (no approach
#: move) [rad].
START_TOLERANCE = 1e-9

#: Distance from a singular set below which a path sample gets a warning [rad]: the angle of
#: two axes from collinear (see :func:`near_singular`).
NEAR_SINGULAR = 0.1

STAGES = ("sampling", "ik", "selection", "toppra", "jerk", "approach", "output")


class _IK:
    """IK results along the samples, kept as arrays so that samples can be inserted."""

    def __init__(self, q: FloatArray, exists: NDArray, within: NDArray, singular: NDArray,
                 reasons: tuple[str, ...]) -> None:  # fmt: skip
        self.q, self.exists, self.within, self.singular = q, exists, within, singular
        self.reasons = list(reasons)

    @classmethod
    def solve(cls, robot: Robot, poses: FloatArray, method: str,
              seed: FloatArray | None = None) -> _IK:  # fmt: skip
        try:
            r = solve_ik(robot, poses, method=method, seed=seed)
        except HiikaError as err:  # the poses were checked: this is the IK's own refusal
            raise PlanningError(f"IK failed: {err}", reason="ik_failed") from err
        reasons = r.reason if isinstance(r.reason, tuple) else (r.reason,)
        return cls(
            np.asarray(r.q).reshape(-1, N_SLOTS, 6),
            np.asarray(r.exists).reshape(-1, N_SLOTS),
            np.asarray(r.within_limits).reshape(-1, N_SLOTS),
            np.asarray(r.singular).reshape(-1, N_SLOTS),
            tuple(reasons),
        )

    def insert(self, old_to_new: NDArray[np.int64], new: _IK) -> None:
        n = old_to_new.shape[0] + new.q.shape[0]
        inserted = np.setdiff1d(np.arange(n), old_to_new)
        for name in ("q", "exists", "within", "singular"):
            old, add = getattr(self, name), getattr(new, name)
            out = np.empty((n,) + old.shape[1:], dtype=old.dtype)
            out[old_to_new], out[inserted] = old, add
            setattr(self, name, out)
        reasons = [""] * n
        for i, k in enumerate(old_to_new):
            reasons[k] = self.reasons[i]
        for i, k in enumerate(inserted):
            reasons[k] = new.reasons[i]
        self.reasons = reasons

    def replace_slots(self, samples: NDArray[np.int64], slots: NDArray[np.int64],
                      other: _IK, rows: NDArray[np.int64]) -> None:  # fmt: skip
        ok = other.exists[rows, slots]
        s, sl, r = samples[ok], slots[ok], rows[ok]
        self.q[s, sl] = other.q[r, sl]
        self.exists[s, sl] = True
        self.within[s, sl] = other.within[r, sl]
        self.singular[s, sl] = other.singular[r, sl]

    def ladder(self, limits: Limits) -> Ladder:
        return expand_candidates(self.q, self.exists, self.within, limits.q_min, limits.q_max,
                                 singular=self.singular, reasons=tuple(self.reasons))  # fmt: skip


def _check_options(o: PlanOptions) -> None:
    """Raises InvalidRequest naming the request field of a bad option."""
    positive = {
        "interpolation.max_step_translation": o.max_step_translation,
        "interpolation.max_step_rotation": o.max_step_rotation,
        "interpolation.precision": o.precision,
        "interpolation.precision_rotation": o.precision_rotation,
        "branch.jump_threshold": o.jump_threshold,
    }
    for field, v in positive.items():
        if not (np.isfinite(v) and v > 0):
            raise InvalidRequest(field, f"{field} must be > 0, got {v}")
    for name in ("velocity_scale", "acceleration_scale", "jerk_scale"):
        v = getattr(o, name)
        if not (np.isfinite(v) and 0.0 < v <= 1.0):
            raise InvalidRequest(f"limits.{name}", f"limits.{name} must be in (0, 1], got {v}")
    if o.cost not in ("time", "l2"):
        raise InvalidRequest("branch.cost", f"branch.cost must be 'time' or 'l2', got {o.cost!r}")
    w = np.asarray(o.weights, dtype=np.float64)
    if w.shape != (6,) or not np.all(np.isfinite(w) & (w > 0)):
        raise InvalidRequest("branch.weights", "branch.weights must be 6 numbers > 0")
    lo, hi = SAMPLE_PERIOD_RANGE
    if not (np.isfinite(o.sample_period) and lo <= o.sample_period <= hi):
        raise InvalidRequest("sample_period", f"sample_period must be in [{lo:g}, {hi:g}] s")
    if o.ik_method not in IK_METHODS:
        raise InvalidRequest("ik_method", f"ik_method must be one of {list(IK_METHODS)}")


def effective_limits(robot: Robot, limits: Limits | None, options: PlanOptions) -> Limits:
    """The limits a plan obeys: the robot's (or the given ones), scaled by the options.

    Position limits are the intersection of the robot's and the given ones.

    Raises:
        InvalidRequest: a limit of the wrong shape, non-finite or <= 0 (``"limits.velocity"``,
            ...), empty position ranges, or a scale factor outside (0, 1].
    """
    _check_options(options)
    base = limits or Limits(robot.q_min, robot.q_max, robot.v_max, robot.a_max, robot.j_max)
    arrs = {}
    for name, field in (("q_min", "limits.position"), ("q_max", "limits.position"),
                        ("v_max", "limits.velocity"), ("a_max", "limits.acceleration"),
                        ("j_max", "limits.jerk")):  # fmt: skip
        a = np.asarray(getattr(base, name), dtype=np.float64)
        if a.shape != (6,) or not np.all(np.isfinite(a)):
            raise InvalidRequest(field, f"{field} must be 6 finite numbers")
        if name in ("v_max", "a_max", "j_max"):
            bad = np.flatnonzero(a <= 0)
            if bad.size:
                j = int(bad[0])
                raise InvalidRequest(f"{field}[{j}]", f"{field}[{j}] must be > 0, got {a[j]:g}")
        arrs[name] = a
    q_min = np.maximum(arrs["q_min"], robot.q_min)
    q_max = np.minimum(arrs["q_max"], robot.q_max)
    bad = np.flatnonzero(q_min >= q_max)
    if bad.size:
        j = int(bad[0])
        raise InvalidRequest(f"limits.position[{j}]", f"joint {j + 1}: empty position range")
    return Limits(
        q_min=q_min,
        q_max=q_max,
        v_max=arrs["v_max"] * options.velocity_scale,
        a_max=arrs["a_max"] * options.acceleration_scale,
        j_max=arrs["j_max"] * options.jerk_scale,
    )


def _check_start(start: ArrayLike | None, limits: Limits) -> FloatArray | None:
    if start is None:
        return None
    try:
        s = np.asarray(start, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InvalidRequest("start.positions", "start must be 6 numbers") from err
    if s.shape != (6,):
        raise InvalidRequest("start.positions", f"start must have shape (6,), got {s.shape}")
    if not np.all(np.isfinite(s)):
        raise InvalidRequest("start.positions", "start must be finite")
    out = np.flatnonzero((s < limits.q_min - 1e-9) | (s > limits.q_max + 1e-9))
    if out.size:
        j = int(out[0])
        raise InvalidRequest(
            f"start.positions[{j}]",
            f"start joint {j + 1} = {s[j]:.6g} rad is outside its limits "
            f"[{limits.q_min[j]:.6g}, {limits.q_max[j]:.6g}]",
        )
    return s


def _where(path: SampledPath, k: int) -> tuple[int, str]:
    """Request index of sample k and a phrase placing it on the path."""
    r = path.request_index(k)
    ws = path.waypoint_samples
    if k == ws[r] or r == 0:
        return r, f"at waypoint {r}"
    a = int(ws[r - 1])
    A, B, X = path.poses[a], path.poses[ws[r]], path.poses[k]
    dab, rab = pose_errors(A, B)
    dax, rax = pose_errors(A, X)
    frac = dax / dab if dab > 0 else (rax / rab if rab > 0 else 0.0)
    return r, f"between waypoints {r - 1} and {r} ({100 * frac:.0f} % along the segment)"


def _raise_for(err: SelectionError, path: SampledPath) -> None:
    r, where = _where(path, err.sample)
    if err.kind == "no_solution":
        raise UnreachableWaypoint(r, f"{err.detail} {where}", reason="unreachable") from err
    if err.kind == "outside_limits":
        raise UnreachableWaypoint(r, f"{err.detail} {where}", reason="outside_limits") from err
    assert err.joint is not None  # a jump names its joint
    jump = f"joint {err.joint + 1} would jump by {err.jump:.3f} rad (threshold {err.threshold:.3f})"
    prefix = f"only through a {err.singular} singularity: " if err.kind == "singular" else ""
    d = Discontinuity(r, f"{prefix}{jump} {where}", joint=err.joint, jump=err.jump)
    raise d from err


def _reseed_singular(robot: Robot, ik: _IK, poses: FloatArray, method: str) -> int:
    """Solve singular samples again, per slot seeded by the nearest regular sample's solution.

    At a singularity one joint is free (q3 with the arm stretched, q1 on the shoulder axis) and
    the IK takes it from the seed; the neighbour's value keeps the joint path continuous.
    Returns the number of samples re-solved.
    """
    sing = np.flatnonzero((ik.singular != 0).any(axis=1))
    regular = np.flatnonzero(~(ik.singular != 0).any(axis=1) & ik.exists.any(axis=1))
    if sing.size == 0 or regular.size == 0:
        return 0
    pos = np.clip(np.searchsorted(regular, sing), 1, regular.size) - 1
    left = regular[pos]
    right = regular[np.minimum(pos + 1, regular.size - 1)]
    nb = np.where(np.abs(sing - left) <= np.abs(right - sing), left, right)
    samples = np.repeat(sing, N_SLOTS)
    slots = np.tile(np.arange(N_SLOTS), sing.size)
    have = ik.exists[np.repeat(nb, N_SLOTS), slots]
    samples, slots, src = samples[have], slots[have], np.repeat(nb, N_SLOTS)[have]
    if samples.size == 0:
        return 0
    again = _IK.solve(robot, poses[samples], method, seed=ik.q[src, slots])
    ik.replace_slots(samples, slots, again, np.arange(samples.size))
    return int(sing.size)


def _select(ik: _IK, limits: Limits, start: FloatArray | None, o: PlanOptions,
            path: SampledPath) -> Selection:  # fmt: skip
    try:
        return select_dp(ik.ladder(limits), limits.v_max, start=start,
                         jump_threshold=o.jump_threshold, cost=o.cost,
                         weights=np.asarray(o.weights))  # fmt: skip
    except SelectionError as err:
        _raise_for(err, path)
        raise  # unreachable: _raise_for always raises


def near_singular(robot: Robot, qs: FloatArray, partner_q: FloatArray | None = None
                  ) -> dict[int, NDArray[np.bool_]]:  # fmt: skip
    """Which joint vectors lie near each singular set of the arm family.

    Args:
        robot: The arm.
        qs: Joint vectors, shape (n, 6) [rad].
        partner_q: The solution on the other elbow point (slot ^ 4) of the same pose, shape
            (n, 6) [rad] (NaN if none), for the wrist set; None skips it.

    Returns:
        Per singularity bit of ``hiika.result`` (SHOULDER, ELBOW, WRIST), a mask (n,): axes 1 and
        3 (shoulder) or 3 and 5 (elbow) within :data:`NEAR_SINGULAR` rad of collinear (they
        meet in one point, so parallel is collinear), or the two elbow points' solutions within
        2 * :data:`NEAR_SINGULAR` rad of each other (wrist).
    """
    z = link_frames(robot, qs)[:, :, :3, 2]

    def off_collinear(i: int, j: int) -> FloatArray:
        c = np.abs(np.einsum("ij,ij->i", z[:, i], z[:, j]))
        return np.arccos(np.clip(c, 0.0, 1.0))

    out = {
        SHOULDER: off_collinear(0, 2) < NEAR_SINGULAR,
        ELBOW: off_collinear(2, 4) < NEAR_SINGULAR,
    }
    if partner_q is not None:
        with np.errstate(invalid="ignore"):
            gap = np.max(np.abs(partner_q - qs), axis=1)
        out[WRIST] = np.nan_to_num(gap, nan=np.inf) < 2 * NEAR_SINGULAR
    return out


def _warnings(robot: Robot, path: SampledPath, sel: Selection, ik: _IK) -> list[str]:
    n = len(path)
    partner = ik.q[np.arange(n), sel.slot ^ 4]
    flags = ik.singular[np.arange(n), sel.slot]
    near = near_singular(robot, sel.q, partner)
    out = []
    for bit, name in SINGULAR_NAMES.items():
        hit = np.flatnonzero((flags & bit).astype(bool) | near.get(bit, False))
        if hit.size == 0:
            continue
        idx = sorted({path.request_index(int(k)) for k in hit})
        joints = COUPLED_JOINTS.get(bit, ())
        coupled = f" (joints {' and '.join(map(str, joints))} coupled)" if joints else ""
        shown = ", ".join(map(str, idx[:10])) + (", ..." if len(idx) > 10 else "")
        out.append(f"{hit.size} of {n} path samples near the {name} singularity{coupled}, "
                   f"by waypoint(s) {shown}")  # fmt: skip
    return out


def _off_path(
    robot: Robot, path: SampledPath, timed: TimedPath, o: PlanOptions
) -> tuple[NDArray[np.int64], FloatArray, FloatArray] | None:
    """Where the FK of the timed path's samples leaves the path by more than the precision.

    Returns:
        None when every sample is within the precision; else the path steps the samples beyond
        it lie on (unique, sorted), and the largest position [m] and orientation [rad]
        deviation of a sample on each, each shape (k,).
    """
    seg = np.clip(np.searchsorted(timed.waypoint_times, timed.times, side="right") - 1, 0,
                  len(path) - 2)  # fmt: skip
    dp, dr = deviation_from_path(path.poses, forward_kinematics(robot, timed.positions), seg)
    bad = (dp > o.precision) | (dr > o.precision_rotation)
    if not bad.any():
        return None
    steps, first = np.unique(seg[bad], return_inverse=True)
    worst_p, worst_r = np.zeros(steps.size), np.zeros(steps.size)
    np.maximum.at(worst_p, first, dp[bad])
    np.maximum.at(worst_r, first, dr[bad])
    return steps, worst_p, worst_r


def _bisect(robot: Robot, path: SampledPath, ik: _IK, sel: Selection, bisected: NDArray,
            steps: NDArray[np.int64], o: PlanOptions) -> tuple[SampledPath, NDArray]:  # fmt: skip
    """Inserts the Cartesian midpoint of the given path steps and solves it (into ``ik``).

    Each midpoint is solved seeded by the joint-space midpoint of the step's selection.
    Returns the new path and which of its samples bisection inserted.
    """
    path, old_to_new = insert_midpoints(path, steps)
    inserted = np.setdiff1d(np.arange(len(path)), old_to_new)
    grown = np.zeros(len(path), dtype=bool)
    grown[old_to_new], grown[inserted] = bisected, True
    seed = 0.5 * (sel.q[steps] + sel.q[steps + 1])
    ik.insert(old_to_new, _IK.solve(robot, path.poses[inserted], o.ik_method, seed=seed))
    check_deadline(o.deadline, "ik")
    return path, grown


def _refine(robot: Robot, path: SampledPath, ik: _IK, sel: Selection, bisected: NDArray,
            lim: Limits, q_start: FloatArray | None, o: PlanOptions,
            times: dict[str, float]) -> tuple[SampledPath, _IK, Selection, NDArray]:  # fmt: skip
    """MoveIt's precision check: bisects the steps whose midpoints stray, selects again.

    Raises:
        Discontinuity: a step still beyond the precision after :data:`MAX_BISECTIONS` rounds.
    """
    for round_ in range(MAX_BISECTIONS + 1):
        dp, dr = midpoint_deviation(robot, sel.q, path.poses)
        check_deadline(o.deadline, "precision")
        bad = np.flatnonzero((dp > o.precision) | (dr > o.precision_rotation))
        if bad.size == 0:
            break
        if round_ == MAX_BISECTIONS:
            k = int(bad[np.argmax(dp[bad] / o.precision + dr[bad] / o.precision_rotation)])
            r, where = _where(path, k + 1)
            raise Discontinuity(
                r,
                f"the joint path leaves the Cartesian path by {dp[k]:.3g} m / {dr[k]:.3g} rad "
                f"{where} even after {MAX_BISECTIONS} bisections (precision {o.precision:g} m / "
                f"{o.precision_rotation:g} rad): a branch change or a singularity",
            )
        ta = time.perf_counter()
        path, bisected = _bisect(robot, path, ik, sel, bisected, bad, o)
        tb = time.perf_counter()
        sel = _select(ik, lim, q_start, o, path)
        check_deadline(o.deadline, "selection")
        times["ik"] += tb - ta
        times["selection"] += time.perf_counter() - tb
    return path, ik, sel, bisected


def plan(
    robot: Robot,
    waypoints: ArrayLike,
    *,
    start: ArrayLike | None = None,
    options: PlanOptions = PlanOptions(),  # noqa: B008 (a frozen dataclass)
    limits: Limits | None = None,
) -> Trajectory:
    """Plan a jerk-limited joint trajectory along a Cartesian tool path.

    Args:
        robot: The arm.
        waypoints: Tool poses ``T_world_tool``, shape (m, 4, 4) [m]; m >= 2, or m >= 1 with a
            start. The tool moves on straight lines (slerp in orientation) between them.
        start: Configuration the trajectory starts from, shape (6,) [rad]; the first output
            point equals it exactly. When it is not the path's first configuration, an
            approach move (joint space, jerk-limited) leads to the path.
        options: Sampling, branch-selection and timing options.
        limits: Per-request limits replacing the robot's (position limits are intersected with
            the robot's); the options' scale factors apply on top.

    Returns:
        The trajectory: samples every ``options.sample_period`` (the last at the exact end), the
        time, joint vector and IK branch slot of each request waypoint, and diagnostics.
        ``extras`` holds ``"evaluate"`` (t -> positions, velocities, accelerations, jerks at
        any times), ``"jerks"`` (n, 6), ``"start"``, ``"approach_duration"``, ``"limits"``
        (the effective :class:`Limits`) and ``"max_joint_step"`` (6,).

    Raises:
        InvalidRequest: too few waypoints, malformed waypoints (naming the waypoint), limits
            <= 0, scale factors outside (0, 1], a start outside the joint limits.
        UnreachableWaypoint: a waypoint (or the path just before it) without an IK solution
            within the limits, with the reason.
        Discontinuity: no continuous branch sequence, with the joint and the size of the jump.
        TimingError: TOPP-RA or Ruckig failed.
        DeadlineExceeded: ``options.deadline`` passed, with the stage it passed in.
    """
    o = options
    times: dict[str, float] = dict.fromkeys(STAGES, 0.0)
    t0 = time.perf_counter()
    lim = effective_limits(robot, limits, o)
    q_start = _check_start(start, lim)
    W = check_waypoints(waypoints)
    m = W.shape[0]
    if m < 2 and q_start is None:
        raise InvalidRequest("waypoints", f"at least 2 waypoints are needed (or 1 with a start), "
                                          f"got {m}")  # fmt: skip
    if m < 1:
        raise InvalidRequest("waypoints", "at least 1 waypoint is needed with a start")
    path = sample_path(W, max_step_translation=o.max_step_translation,
                       max_step_rotation=o.max_step_rotation, densify=o.densify)  # fmt: skip
    if len(path) == 1 and m > 1 and q_start is None:
        raise InvalidRequest("waypoints", "all waypoints are the same pose: nothing to plan")
    # Each stage checks the deadline when its work is done (and the precision check between
    # its rounds), naming itself: the stage named is the one the deadline passed in.
    check_deadline(o.deadline, "sampling")
    t1 = time.perf_counter()
    times["sampling"] = t1 - t0

    ik = _IK.solve(robot, path.poses, o.ik_method)
    _reseed_singular(robot, ik, path.poses, o.ik_method)
    check_deadline(o.deadline, "ik")
    t2 = time.perf_counter()
    times["ik"] += t2 - t1

    sel = _select(ik, lim, q_start, o, path)
    check_deadline(o.deadline, "selection")
    times["selection"] += time.perf_counter() - t2
    bisected = np.zeros(len(path), dtype=bool)  # samples the precision check inserted
    path, ik, sel, bisected = _refine(robot, path, ik, sel, bisected, lim, q_start, o, times)

    timed: TimedPath | None = None
    for round_ in range(MAX_BISECTIONS + 1):
        qs = sel.q
        approach = None
        if q_start is not None and np.max(np.abs(qs[0] - q_start)) > START_TOLERANCE:
            approach = approach_move(q_start, qs[0], lim, sample_period=o.sample_period)
        if len(path) == 1:
            break
        # The spline passes the request waypoints and the samples the precision check
        # inserted; the other samples (sampling steps) only need it within the precision:
        # passing them all forces sharp, ringing corners on a densely sampled polygon. When
        # it strays beyond the precision, every sample is passed; when even that strays, the
        # steps it leaves the path on are bisected and the whole path timed again.
        exact = bisected.copy()
        exact[path.waypoint_samples] = True
        timed = time_parameterize(qs, lim, sample_period=o.sample_period, deadline=o.deadline,
                                  exact=exact)
        off = _off_path(robot, path, timed, o)
        if off is not None and not exact.all():
            timed = time_parameterize(qs, lim, sample_period=o.sample_period,
                                      deadline=o.deadline)
            off = _off_path(robot, path, timed, o)
        if off is None:
            break
        steps, dp, dr = off
        if round_ == MAX_BISECTIONS:
            i = int(np.argmax(dp / o.precision + dr / o.precision_rotation))
            r, where = _where(path, int(steps[i]) + 1)
            raise Discontinuity(
                r,
                f"the timed joint path leaves the Cartesian path by {dp[i]:.3g} m / "
                f"{dr[i]:.3g} rad {where} even after {MAX_BISECTIONS} bisections (precision "
                f"{o.precision:g} m / {o.precision_rotation:g} rad)",
            )
        ta = time.perf_counter()
        path, bisected = _bisect(robot, path, ik, sel, bisected, steps, o)
        tb = time.perf_counter()
        sel = _select(ik, lim, q_start, o, path)
        check_deadline(o.deadline, "selection")
        times["ik"] += tb - ta
        times["selection"] += time.perf_counter() - tb
        path, ik, sel, bisected = _refine(robot, path, ik, sel, bisected, lim, q_start, o, times)
    qs = sel.q

    if timed is not None:
        full = timed if approach is None else concatenate(approach, timed)
        offset = float(full.duration - timed.duration)
        wp_times = offset + np.asarray(timed.waypoint_times)[path.waypoint_samples]
        t_opt = float(timed.time_optimal_duration)
        ratio = float(timed.duration / t_opt) if t_opt > 0 else 1.0
    elif approach is not None:
        full, timed, offset = approach, None, float(approach.duration)
        wp_times = np.full(m, float(approach.duration))
        t_opt, ratio = 0.0, 1.0
    else:
        raise InvalidRequest(
            "waypoints", "the start is the only waypoint's configuration: nothing to plan"
        )
    for stage, seconds in full.stage_times.items():
        times[stage] = times.get(stage, 0.0) + float(seconds)
    t4 = time.perf_counter()

    ts = np.asarray(full.times, dtype=np.float64)
    qo = np.array(full.positions, dtype=np.float64)
    vo = np.asarray(full.velocities, dtype=np.float64)
    ao = np.asarray(full.accelerations, dtype=np.float64)
    jo = np.asarray(full.jerks, dtype=np.float64)
    if q_start is not None:
        # Ruckig starts at the start state; this removes any rounding so the echo is exact.
        assert np.max(np.abs(qo[0] - q_start)) < 1e-9
        qo[0] = q_start
    util = {
        "velocity": np.max(np.abs(vo), axis=0) / lim.v_max,
        "acceleration": np.max(np.abs(ao), axis=0) / lim.a_max,
        "jerk": np.max(np.abs(jo), axis=0) / lim.j_max,
    }
    on_path = ts >= offset - 1e-12
    if timed is not None and on_path.any():
        seg_times = offset + np.asarray(timed.waypoint_times)
        seg = np.clip(np.searchsorted(seg_times, ts[on_path], side="right") - 1, 0, len(path) - 2)
        T_out = forward_kinematics(robot, qo[on_path])
        dev_p, dev_r = deviation_from_path(path.poses, T_out, seg)
        max_p, max_r = float(dev_p.max()), float(dev_r.max())
    else:
        max_p, max_r = 0.0, 0.0
    warnings = _warnings(robot, path, sel, ik)
    check_deadline(o.deadline, "output")
    times["output"] += time.perf_counter() - t4
    wp_q = qs[path.waypoint_samples]
    diag = Diagnostics(
        stage_times=times,
        utilisation=util,
        max_deviation_position=max_p,
        max_deviation_rotation=max_r,
        duration=float(full.duration),
        time_optimal_duration=t_opt,
        duration_ratio=ratio,
        path_samples=len(path),
        warnings=tuple(warnings),
    )
    extras: dict[str, Any] = {
        "evaluate": full.evaluate,
        "jerks": jo,
        "start": qo[0].copy(),
        "approach_duration": offset,
        "limits": lim,
        "max_joint_step": sel.max_step,
        "path_poses": path.poses,
    }
    for w in warnings:
        logger.info("plan: %s", w)
    return Trajectory(
        times=ts,
        positions=qo,
        velocities=vo,
        accelerations=ao,
        waypoint_times=wp_times,
        branches=sel.slot[path.waypoint_samples].astype(np.int64),
        waypoint_positions=wp_q,
        joint_names=tuple(robot.joint_names),
        diagnostics=diag,
        extras=extras,
    )
