"""Every candidate mapped into the joint limits and measured by FK, against the accuracy bounds.

The bounds are the product's promise: every returned solution reproduces the pose to
:data:`POSITION_TOL` and :data:`ORIENTATION_TOL` by forward kinematics. The few candidates that
miss them (digits lost near two singular sets at once, or spoilt by the clip into the limits)
are refined by Gauss-Newton steps on the full FK residual, and kept only if they then meet them.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .elementary import TWO_PI, cos_sin, helper, kernel, wrap_angle
from .kinematics import forward_kinematics, frame6, link_frames, pose_errors
from .robot import Robot
from .subproblems import cross
from .targets import Targets

FloatArray = NDArray[np.float64]

#: Bounds every returned solution must meet (FK error), the product's accuracy promise.
POSITION_TOL = 1e-10  # m
ORIENTATION_TOL = 1e-9  # rad


def slot_limits_errors(
    robot: Robot, q: FloatArray, filled: NDArray[np.bool_], tg: Targets,
    seed: FloatArray | None,
) -> tuple[NDArray[np.bool_], FloatArray, FloatArray]:
    """Map filled slots q (n, 8, 6) into the limits in place (as :func:`into_limits`), measure FK.

    Args:
        robot: The arm.
        q: Slot joint vectors (n, 8, 6) [rad], C-contiguous; filled slots are mapped in place.
        filled: (n, 8) whether a slot holds a candidate.
        tg: Targets of the n poses (the FK check's targets Tp, TR).
        seed: Reference joint vectors (n, 6) for the 2*pi-equivalents, or None for mid-range.

    Returns:
        ``(within, dp, dr)``, each (n, 8): within the limits, FK position [m] and orientation
        [rad] error (NaN for empty slots).
    """
    has_ref = seed is not None
    return limits_and_errors(
        robot.constants, q, np.ascontiguousarray(filled), tg.Tp, tg.TR,
        np.ascontiguousarray(seed) if has_ref else np.zeros((1, 6)), has_ref,
    )


def newton_refine(
    robot: Robot, q: FloatArray, T: FloatArray, *, ref: FloatArray | None = None,
    iters: int = 40, project: bool = True,
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Gauss-Newton steps on the full FK residual for solutions that miss the bounds.

    Used only for the few solutions that lose digits near two singular sets at once (rounding
    amplified by the near-singular Jacobian), or that the clip into the limits moved off the
    solution; the caller keeps a refined solution only if FK then meets the accuracy bounds, so
    it never passes off a least-squares answer. Near a singular root Newton converges only
    linearly, and its first steps may even raise the error: up to ``iters`` steps, a row
    stopping once FK is at rounding level or after 12 steps without a better iterate; each row's
    best iterate is returned, measured as returned (mapped into the limits).

    ``project``: the iterates stay within the limits (a joint with a 2*pi-equivalent within them
    is clipped to them and, while at a limit, held there if its step points out). An exact
    solution a hair outside a limit, which the clip spoils, is so replaced by one on the limit
    where the (singular) pose admits one. Otherwise the steps are free and each iterate is
    mapped into the limits only to be measured (a path out of the limits and back).

    Args:
        robot: The arm.
        q: Joint vectors (m, 6) [rad].
        T: Target tool poses (m, 4, 4).
        ref: Reference vectors (m, 6) for the 2*pi-equivalents (None: mid-range).
        iters: Most steps per row.
        project: Projected (True) or free steps.

    Returns:
        ``(q, within)``: the refined vectors mapped into the limits (m, 6) and whether all six
        joints are within them, as :func:`into_limits` returns them.
    """
    lo, hi = robot.q_min, robot.q_max
    q = into_limits(robot, q, ref)[0]
    keep_in = (q >= lo) & (q <= hi)  # joints with an in-limit equivalent
    T0 = np.linalg.inv(robot.T_world_base) @ T  # targets in frame 0
    m = q.shape[0]

    def errors(qq: FloatArray, rows: NDArray[np.int64]) -> FloatArray:
        dp, dr = pose_errors(forward_kinematics(robot, qq), T[rows])
        return np.maximum(dp / POSITION_TOL, dr / ORIENTATION_TOL)

    best = q.copy()
    best_err = errors(q, np.arange(m))
    act = np.nonzero(best_err > 1e-4)[0]  # rounding level: nothing to gain
    cur = q[act]
    stall = np.zeros(act.size, dtype=np.int64)
    for _ in range(iters):
        if act.size == 0:
            break
        J, e = _jacobian_residual(robot, cur, T0[act])
        if project:
            new = mapped = _projected_step(J, e, cur, keep_in[act], lo, hi)
        else:
            new = cur + _gauss_newton(J, e)
            # Measured as returned: mapped into the limits (a clip there may cost digits).
            mapped = into_limits(robot, new, None if ref is None else ref[act])[0]
        err = errors(mapped, act)
        better = err < best_err[act]
        best[act[better]] = mapped[better]
        best_err[act[better]] = err[better]
        stall = np.where(better, 0, stall + 1)
        go = (best_err[act] > 1e-4) & (stall < 12) & np.all(np.isfinite(new), axis=1)
        act, cur, stall = act[go], new[go], stall[go]
    return into_limits(robot, best, ref)


def _gauss_newton(J: FloatArray, e: FloatArray) -> FloatArray:
    """The least-squares joint step of each row, (k, 6) [rad], from J (k, 6, 6) and e (k, 6)."""
    return np.einsum("kij,kj->ki", np.linalg.pinv(np.swapaxes(J, 1, 2), rcond=1e-12), e)


def _projected_step(
    J: FloatArray, e: FloatArray, cur: FloatArray, keep_in: NDArray[np.bool_],
    lo: FloatArray, hi: FloatArray,
) -> FloatArray:
    """The next iterate (k, 6) [rad] of :func:`newton_refine`'s projected steps.

    A joint of ``keep_in`` (k, 6) at a limit whose step points out of it is held there (its
    column dropped from the step, up to three passes), and those joints are clipped into the
    limits ``lo``, ``hi`` (6,) [rad].
    """
    held = np.zeros(cur.shape, dtype=bool)
    for _pass in range(3):
        dq = _gauss_newton(np.where(held[:, :, None], 0.0, J), e)
        out = keep_in & ~held & (((cur <= lo) & (dq < 0)) | ((cur >= hi) & (dq > 0)))
        if not out.any():
            break
        held |= out
    new = cur + np.where(held, 0.0, dq)
    return np.where(keep_in, np.clip(new, lo, hi), new)


def _jacobian_residual(
    robot: Robot, q: FloatArray, T0: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """The geometric Jacobian of the tool (k, 6, 6) (rows = joints: linear, angular part) at q
    (k, 6) [rad], and the pose residual (k, 6) [m, rad] towards targets T0 (k, 4, 4) in frame 0.
    """
    F = link_frames(robot, q)
    Tt = F[:, 5] @ robot.T_6_tool
    p = Tt[:, :3, 3]
    z = F[:, :, :3, 2]  # (k, 6, 3) joint axes
    o = F[:, :, :3, 3]
    J = np.concatenate([cross(z, p[:, None, :] - o), z], axis=2)
    dp = T0[:, :3, 3] - p
    Re = T0[:, :3, :3] @ np.swapaxes(Tt[:, :3, :3], 1, 2)
    w = 0.5 * np.stack([Re[:, 2, 1] - Re[:, 1, 2], Re[:, 0, 2] - Re[:, 2, 0],
                        Re[:, 1, 0] - Re[:, 0, 1]], axis=1)
    return J, np.concatenate([dp, w], axis=1)


def into_limits(robot: Robot, q: FloatArray, ref: FloatArray | None) -> tuple[FloatArray, NDArray]:
    """Map each angle to its 2*pi-equivalent within the joint limits, nearest to ``ref``.

    Args:
        robot: The arm.
        q: Joint vectors (..., 6) [rad] (NaN rows pass through).
        ref: Reference vectors broadcastable to ``q`` (a seed), or None for mid-range.

    Returns:
        ``(q_mapped, within)``: angles inside the limits where some equivalent is, else wrapped to
        [-pi, pi] (see :func:`into_limits_one`); ``within`` (...,) whether all six joints fit.
    """
    rows = np.ascontiguousarray(np.reshape(q, (-1, 6)), dtype=np.float64)
    if ref is None:
        out, within = into_limits_batch(robot.constants, rows, np.zeros((1, 6)), False)
    else:
        refs = np.ascontiguousarray(np.broadcast_to(ref, q.shape).reshape(-1, 6), dtype=np.float64)
        out, within = into_limits_batch(robot.constants, rows, refs, True)
    return out.reshape(q.shape), within.reshape(q.shape[:-1])


@kernel
def into_limits_batch(K, q, ref, has_ref):
    """:func:`into_limits_row` for each row of q (m, 6) [rad]: ``(mapped (m, 6), within (m,))``."""
    arm = K[0]
    out = q.copy()
    within = np.empty(q.shape[0], dtype=np.bool_)
    for i in range(q.shape[0]):
        within[i] = into_limits_row(arm, out[i], ref[i] if has_ref else ref[0], has_ref)
    return out, within


@helper
def into_limits_row(arm, qrow, ref, has_ref):
    """Map one joint vector qrow (6,) into the limits in place; whether all six joints fit.

    ``ref`` (6,) picks the 2*pi-equivalents when ``has_ref``, else mid-range.
    """
    lo, hi = arm.lo, arm.hi
    fit_all = True
    for j in range(6):
        mid = ref[j] if has_ref else 0.5 * (lo[j] + hi[j])
        x, fit = into_limits_one(qrow[j], mid, lo[j], hi[j])
        qrow[j] = x
        fit_all &= fit
    return fit_all


@helper
def fk_error(arm, qrow, Tp, TR, S):
    """FK position [m] and orientation [rad] error of one joint vector against a target.

    Args:
        arm: The arm's record (:mod:`hiika.constants`): DH values and the tool point b in
            frame 6 (frame 6 by :func:`hiika.kinematics.frame6`).
        qrow: Joint vector (6,) [rad].
        Tp: Target tool point in frame 0, (3,) [m].
        TR: Target tool rotation in frame 0 times the tool rotation's transpose, (3, 3).
        S: A (2, 6) scratch array.
    """
    off, b = arm.off, arm.b
    for i in range(6):
        S[0, i], S[1, i] = cos_sin(qrow[i] + off[i])
    x0, x1, x2, y0, y1, y2, z0, z1, z2, p0, p1, p2 = frame6(arm, S)
    # The tool point p6 + R6 b against the target's, the rotation R6 against TR = R_0_tool B^T:
    # the distances of the tool pose to the target, as rigid motions preserve them.
    e0 = p0 + x0 * b[0] + y0 * b[1] + z0 * b[2] - Tp[0]
    e1 = p1 + x1 * b[0] + y1 * b[1] + z1 * b[2] - Tp[1]
    e2 = p2 + x2 * b[0] + y2 * b[1] + z2 * b[2] - Tp[2]
    f2 = ((x0 - TR[0, 0]) ** 2 + (x1 - TR[1, 0]) ** 2 + (x2 - TR[2, 0]) ** 2
          + (y0 - TR[0, 1]) ** 2 + (y1 - TR[1, 1]) ** 2 + (y2 - TR[2, 1]) ** 2
          + (z0 - TR[0, 2]) ** 2 + (z1 - TR[1, 2]) ** 2 + (z2 - TR[2, 2]) ** 2)
    # The angle of R_a^T R_b from the Frobenius distance |R_a - R_b| = 2 sqrt(2) sin(angle / 2);
    # asin by its series where that is exact to rounding (s < 1e-3: next term below 1e-19 s).
    s = min(math.sqrt(f2) * (1.0 / (2.0 * math.sqrt(2.0))), 1.0)
    if s < 1e-3:
        s2 = s * s
        ang = s + s * s2 * (1.0 / 6.0 + s2 * (3.0 / 40.0))
    else:
        ang = math.asin(s)
    return math.sqrt(e0 * e0 + e1 * e1 + e2 * e2), 2.0 * ang


@kernel
def limits_and_errors(K, q, filled, Tp, TR, ref, has_ref):
    """Map the slots into the joint limits and measure them by FK, in place.

    Args:
        K: The arm's record (:mod:`hiika.constants`): DH values, tool point, joint limits.
        q: Slot joint vectors (n, 8, 6) [rad], mapped in place (see :func:`into_limits`).
        filled: (n, 8) whether the slot holds a candidate (others are left alone).
        Tp, TR: Requested tool points in frame 0 (n, 3) [m] and tool rotations in frame 0 times
            the tool rotation's transpose (n, 3, 3) (see :func:`fk_error`).
        ref: Reference vectors (n, 6) for the 2*pi-equivalents (mid-range when not ``has_ref``).

    Returns:
        ``(within, dp, dr)``: (n, 8) bool and the FK position [m] and orientation [rad] errors
        (n, 8) (NaN for empty slots).
    """
    arm = K[0]
    n, m = q.shape[0], q.shape[1]
    within = np.zeros((n, m), dtype=np.bool_)
    dp = np.full((n, m), np.nan)
    dr = np.full((n, m), np.nan)
    S = np.empty((2, 6))
    for i in range(n):
        for s in range(m):
            if not filled[i, s]:
                continue
            within[i, s] = into_limits_row(arm, q[i, s], ref[i] if has_ref else ref[0], has_ref)
            dp[i, s], dr[i, s] = fk_error(arm, q[i, s], Tp[i], TR[i], S)
    return within, dp, dr


@helper
def into_limits_one(x, mid, lo, hi):
    """The 2*pi-equivalent of x within [lo, hi] nearest to mid, and whether there is one.

    Where none is, x wrapped to [-pi, pi] (a range narrower than 2*pi holds an equivalent only
    if the one nearest mid is inside it; tolerance 1e-9 rad, removed by a clip).
    """
    tol = 1e-9
    near = mid + wrap_angle(x - mid)
    if lo - tol <= near <= hi + tol:  # the usual case: no whole turn to add
        return min(max(near, lo), hi), True
    up = near + TWO_PI * max(math.ceil((lo - tol - near) / TWO_PI), 0.0)
    down = up - TWO_PI * max(math.ceil((up - hi - tol) / TWO_PI), 0.0)
    if lo - tol <= down <= hi + tol:
        return min(max(down, lo), hi), True
    return wrap_angle(x), False


@helper
def fill_slots(arm, q, within, dp, dr, seed, has_seed, Tp, TR, S, pos_tol, ori_tol):
    """Map a pose's 8 slots q (8, 6) into the limits and measure them by FK, in place.

    ``arm`` is the arm's record (:mod:`hiika.constants`); ``seed`` (6,) picks the
    2*pi-equivalents when ``has_seed`` (else mid-range). Returns whether every slot meets the
    bounds ``pos_tol`` [m] and ``ori_tol`` [rad].
    """
    good = True
    for s in range(8):
        within[s] = into_limits_row(arm, q[s], seed, has_seed)
        ep, er = fk_error(arm, q[s], Tp, TR, S)
        dp[s], dr[s] = ep, er
        if not (ep <= pos_tol and er <= ori_tol):
            good = False
    return good
