"""What every solver shares: targets in frame 0, joints 3-6 from (q1, q2), slots, the result.

The geometry (see ``Geometry`` in :mod:`hiika.robot`): axes 1-3 meet at the shoulder O, axes 3-5
at the elbow E, axes 5-6 at the wrist W. Given the target, W and the axis z6 of joint 6 are known.
Given (q1, q2), E is known; joints 3 and 4 then move W into place (a two-axis subproblem about E:
two branches, the elbow-axis flip) and joints 5 and 6 the orientation (one branch each).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from .kernels import complete_batch, limits_and_errors
from .kinematics import forward_kinematics, pose_errors
from .result import N_SLOTS, SHOULDER, WRIST, IKResult
from .robot import Robot
from .subproblems import cross, dot3, norm3, rotation

FloatArray = NDArray[np.float64]
TWO_PI = 2.0 * np.pi

#: Bounds every returned solution must meet (FK error), the product's accuracy promise.
POSITION_TOL = 1e-10  # m
ORIENTATION_TOL = 1e-9  # rad


@dataclass(frozen=True)
class Targets:
    """Per-pose quantities in the DH base frame (frame 0), batch of n.

    Attributes:
        T_world_tool: The requested poses, (n, 4, 4).
        T06: Frame 6 in frame 0, (n, 4, 4).
        w: W - O, (n, 3) [m].
        z: Axis of joint 6, (n, 3).
        line_dir: Unit direction of the line of possible elbow points (w x z), (n, 3).
    """

    T_world_tool: FloatArray
    T06: FloatArray
    w: FloatArray
    z: FloatArray
    line_dir: FloatArray


def targets(robot: Robot, T: FloatArray) -> Targets:
    """Express the requested tool poses (n, 4, 4) as frame-6 targets in frame 0."""
    g = robot.geometry
    T06 = np.linalg.inv(robot.T_world_base) @ T @ np.linalg.inv(robot.T_6_tool)
    R = T06[:, :3, :3]
    W = R @ g.wrist_in_6 + T06[:, :3, 3]
    z = R @ g.z6_in_6
    w = W - g.shoulder
    L = cross(w, z)
    nL = norm3(L)[:, None]
    return Targets(T, T06, w, z, L / np.where(nL > 0, nL, 1.0))


def elbow_bit(tg: Targets, idx: NDArray[np.int64], E_rel: FloatArray) -> FloatArray:
    """Signed position of the elbow point along its line, (k,) [m]; >= 0 is elbow slot 0."""
    return dot3(E_rel, tg.line_dir[idx])


def shoulder_gamma(robot: Robot, q2: FloatArray) -> FloatArray:
    """Out-of-plane component of R2 p for the shoulder subproblem, (k,); >= 0 is shoulder slot 0."""
    g = robot.geometry
    h1, h2 = g.axis_dirs[0], g.axis_dirs[1]
    p = g.elbow - g.shoulder
    Rp = rotation(h2, q2) @ p
    return Rp @ cross(h1, h2)


@dataclass(frozen=True)
class Candidates:
    """Full solutions built from (q1, q2) per candidate, k candidates x 2 elbow-axis flips.

    Attributes:
        idx: Pose index of each candidate, (k,).
        q: Joint vectors, (k, 2, 6) [rad].
        ok: Whether the elbow-axis subproblem had a solution, (k,).
        flags: Singularity bits per solution, (k, 2).
    """

    idx: NDArray[np.int64]
    q: FloatArray
    ok: NDArray[np.bool_]
    flags: NDArray[np.int64]


_T = TypeVar("_T")

#: Values computed once per arm: ``(function name, id(robot)) -> (robot, value)`` (the arm is
#: frozen; it is kept in the entry so that its id is not reused while the entry lives).
_PER_ROBOT: dict[tuple[str, int], tuple[Robot, Any]] = {}


def per_robot(fn: Callable[[Robot], _T]) -> Callable[[Robot], _T]:
    """Memoise a function of the (frozen) arm alone: the kernels' constants, computed once.

    Its value must not be modified by callers (the kernels only read them).
    """

    @functools.wraps(fn)
    def wrapper(robot: Robot) -> _T:
        key = (fn.__qualname__, id(robot))
        hit = _PER_ROBOT.get(key)
        if hit is not None and hit[0] is robot:
            return hit[1]  # type: ignore[no-any-return]
        if len(_PER_ROBOT) > 256:
            _PER_ROBOT.clear()
        value = fn(robot)
        _PER_ROBOT[key] = (robot, value)
        return value

    return wrapper


@per_robot
def chain_constants(robot: Robot) -> tuple[
    FloatArray, FloatArray, NDArray[np.int64], FloatArray, FloatArray, FloatArray, FloatArray,
    FloatArray, FloatArray,
]:
    """The arm's constants of joints 3-6 for the compiled kernels (see kernels.complete_batch).

    Returns:
        ``(h, hs, ax, O, E0, p45, ua, ub, vs)``: the axes at q = 0 (6, 3), the same with
        components at rounding level set to 0, their codes (see kernels._rot), the shoulder and
        elbow points and W0 - E0 (3,) [m], R0z^T z6 and R0z^T v for a unit v normal to axis 6,
        and v with rounding-level components set to 0.
    """
    g = robot.geometry
    h = np.ascontiguousarray(g.axis_dirs)
    # Joints 5 and 6 take (R1 R2 R3 R4)^T R06 R0z^T; only its action on two vectors is needed:
    # on axis 6 (which joint 5 must turn into place) and on a vector v normal to it (joint 6).
    R0z = g.T_0_6_zero[:3, :3]
    v = cross(h[5], np.array([1.0, 0.0, 0.0]))
    if np.linalg.norm(v) < 0.5:
        v = cross(h[5], np.array([0.0, 1.0, 0.0]))
    v /= np.linalg.norm(v)
    # Axis components at rounding level (cos 90 deg = 6e-17) taken as 0 in this chain: a change
    # of the order of 1e-16 rad, and every solution is verified by FK.
    hs = np.where(np.abs(h) < 1e-15, 0.0, h)
    hs /= np.sqrt(np.sum(hs * hs, axis=1))[:, None]
    vs = np.where(np.abs(v) < 1e-15, 0.0, v)
    vs /= np.linalg.norm(vs)
    # Axis codes of the kernels: m for +e_m, m + 3 for -e_m, -1 for any other axis.
    ax = np.full(6, -1, dtype=np.int64)
    for i in range(6):
        nz = np.flatnonzero(hs[i])
        if nz.size == 1 and abs(hs[i, nz[0]]) == 1.0:
            ax[i] = nz[0] + (3 if hs[i, nz[0]] < 0 else 0)
    return (h, hs, ax, np.ascontiguousarray(g.shoulder), np.ascontiguousarray(g.elbow),
            g.wrist - g.elbow, R0z.T @ h[5], R0z.T @ v, vs)


@per_robot
def dh_constants(robot: Robot) -> tuple[
    FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray,
]:
    """The arm's FK constants for the compiled kernels (see kernels.limits_and_errors).

    Returns:
        ``(a, cos alpha, sin alpha, d, theta offset, b)``, b the tool point in frame 6.
    """
    return (robot.dh_a, np.cos(robot.dh_alpha), np.sin(robot.dh_alpha), robot.dh_d,
            robot.dh_theta_offset, np.ascontiguousarray(robot.T_6_tool[:3, 3]))


@per_robot
def pose_constants(robot: Robot) -> tuple[
    float, float, float, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray,
]:
    """The arm's constants of :func:`hiika.kernels.pose_frame` and the generic passes.

    Returns:
        ``(d3, d5, c56, wrist_in_6, z6_in_6, T_world_base^-1, T_6_tool^-1, R_6_tool^T)``.
    """
    g = robot.geometry
    return (float(g.d3), float(g.d5), float(g.c56), np.ascontiguousarray(g.wrist_in_6),
            np.ascontiguousarray(g.z6_in_6),
            np.linalg.inv(robot.T_world_base).astype(np.float64),
            np.linalg.inv(robot.T_6_tool).astype(np.float64),
            np.ascontiguousarray(robot.T_6_tool[:3, :3].T))


def tool_targets(robot: Robot, T: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The requested tool poses (n, 4, 4) as the kernels' FK check takes them.

    Returns:
        ``(Tp, TR)``: tool points in frame 0 (n, 3) [m]; tool rotations in frame 0 times the
        tool rotation's transpose, R_0_tool B^T (n, 3, 3), so that FK's R_0_6 compares with it.
    """
    T0 = np.linalg.inv(robot.T_world_base) @ T
    return (np.ascontiguousarray(T0[:, :3, 3]),
            np.ascontiguousarray(T0[:, :3, :3] @ robot.T_6_tool[:3, :3].T))


def complete(
    robot: Robot,
    tg: Targets,
    idx: NDArray[np.int64],
    q1: FloatArray,
    q2: FloatArray,
    *,
    seed: FloatArray | None,
    singular_tol: float,
    cs12: tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None = None,
) -> Candidates:
    """Joints 3-6 for each (q1, q2) candidate, both elbow-axis branches.

    Args:
        robot: The arm.
        tg: Targets of the batch.
        idx: Pose index per candidate, (k,).
        q1, q2: Joint 1 and 2 per candidate, (k,) [rad].
        seed: Seed joint vectors per pose (n, 6) or None: picks the free joint at a singularity.
        singular_tol: Relative tolerance (times the link length) that flags a singularity.
        cs12: cos q1, sin q1, cos q2, sin q2 if known (k,) each; else computed here.
    """
    g = robot.geometry
    k = idx.shape[0]
    cs = np.empty((k, 4))
    if cs12 is None:
        cs[:, 0], cs[:, 1] = np.cos(q1), np.sin(q1)
        cs[:, 2], cs[:, 3] = np.cos(q2), np.sin(q2)
    else:
        for i in range(4):
            cs[:, i] = cs12[i]
    has_seed = seed is not None
    q, ok, flags = complete_batch(
        *chain_constants(robot), float(g.d3), float(g.d5), float(singular_tol),
        np.ascontiguousarray(tg.w), np.ascontiguousarray(tg.T06[:, :3, :3]),
        np.ascontiguousarray(tg.line_dir), np.ascontiguousarray(idx, dtype=np.int64),
        np.ascontiguousarray(q1, dtype=np.float64), np.ascontiguousarray(q2, dtype=np.float64),
        cs, np.ascontiguousarray(seed) if has_seed else np.zeros((1, 6)), has_seed,
    )
    return Candidates(idx, q, ok, flags)


def polish_q12(
    robot: Robot, tg: Targets, idx: NDArray[np.int64], q1: FloatArray, q2: FloatArray,
    iters: int = 3,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Newton steps on (q1, q2) for the two elbow conditions, kept only where they help.

    The conditions: E . w = k (so |E - W| = d5) and (E - W) . z = c56. A root of the 1-D residual
    can carry the rounding of sqrt(D) into q2 when the pose is near a branch point (the arm near
    full stretch); these steps bring both residuals to rounding level. Shapes (k,) [rad].

    Returns:
        ``(q1, q2, residual)``, the last a relative size of the two conditions' residual (k,).
    """
    g = robot.geometry
    h1, h2 = g.axis_dirs[0], g.axis_dirs[1]
    p = g.elbow - g.shoulder
    w, z = tg.w[idx], tg.z[idx]
    k = 0.5 * (g.d3**2 + dot3(w, w) - g.d5**2)
    kz = dot3(w, z) + g.c56

    def residual(a: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        R1 = rotation(h1, a)
        E = np.einsum("kij,kj->ki", R1, rotation(h2, b) @ p)
        return E, dot3(E, w) - k, dot3(E, z) - kz

    E, f1, f2 = residual(q1, q2)
    q1, q2 = q1.copy(), q2.copy()
    tol = 1e-15 * (g.d3 + g.d5) ** 2
    act = np.nonzero(np.hypot(f1, f2) > tol)[0]  # most roots are already at rounding level
    for _ in range(iters):
        if act.size == 0:
            break
        a1, a2, Ea, fa1, fa2 = q1[act], q2[act], E[act], f1[act], f2[act]
        wa, za = w[act], z[act]
        dE1 = cross(h1, Ea)
        dE2 = cross(rotation(h1, a1) @ h2, Ea)
        j11, j12 = dot3(dE1, wa), dot3(dE2, wa)
        j21, j22 = dot3(dE1, za), dot3(dE2, za)
        det = j11 * j22 - j12 * j21
        ok = np.abs(det) > 1e-300
        sd = np.where(ok, det, 1.0)
        d1 = np.where(ok, (j22 * fa1 - j12 * fa2) / sd, 0.0)
        d2 = np.where(ok, (j11 * fa2 - j21 * fa1) / sd, 0.0)
        # Only small corrections: the root is already located, this is the last digits.
        small = (np.abs(d1) < 1e-5) & (np.abs(d2) < 1e-5)
        n1, n2 = a1 - np.where(small, d1, 0.0), a2 - np.where(small, d2, 0.0)
        R1 = rotation(h1, n1)
        En = np.einsum("kij,kj->ki", R1, rotation(h2, n2) @ p)
        g1 = dot3(En, wa) - k[act]
        g2 = dot3(En, za) - kz[act]
        better = np.hypot(g1, g2) < np.hypot(fa1, fa2)
        q1[act] = np.where(better, n1, a1)
        q2[act] = np.where(better, n2, a2)
        E[act] = np.where(better[:, None], En, Ea)
        f1[act] = np.where(better, g1, fa1)
        f2[act] = np.where(better, g2, fa2)
        act = act[better & (np.hypot(g1, g2) > tol)]
    return q1, q2, np.hypot(f1, f2) / (g.d3 + g.d5) ** 2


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
    from .kinematics import link_frames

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
        F = link_frames(robot, cur)
        Tt = F[:, 5] @ robot.T_6_tool
        p = Tt[:, :3, 3]
        z = F[:, :, :3, 2]  # (k, 6, 3) joint axes
        o = F[:, :, :3, 3]
        J = np.concatenate([cross(z, p[:, None, :] - o), z], axis=2)  # (k, 6, 6) rows=joints
        dp = T0[act, :3, 3] - p
        Re = T0[act, :3, :3] @ np.swapaxes(Tt[:, :3, :3], 1, 2)
        w = 0.5 * np.stack([Re[:, 2, 1] - Re[:, 1, 2], Re[:, 0, 2] - Re[:, 2, 0],
                            Re[:, 1, 0] - Re[:, 0, 1]], axis=1)
        e = np.concatenate([dp, w], axis=1)
        if project:
            ka = keep_in[act]
            held = np.zeros(cur.shape, dtype=bool)
            for _pass in range(3):  # a joint at a limit whose step points out is held there
                Jf = np.where(held[:, :, None], 0.0, J)
                dq = np.einsum("kij,kj->ki",
                               np.linalg.pinv(np.swapaxes(Jf, 1, 2), rcond=1e-12), e)
                out = ka & ~held & (((cur <= lo) & (dq < 0)) | ((cur >= hi) & (dq > 0)))
                if not out.any():
                    break
                held |= out
            new = cur + np.where(held, 0.0, dq)
            new = mapped = np.where(ka, np.clip(new, lo, hi), new)
        else:
            new = cur + np.einsum("kij,kj->ki",
                                  np.linalg.pinv(np.swapaxes(J, 1, 2), rcond=1e-12), e)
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


def wrap(q: FloatArray) -> FloatArray:
    """Angles wrapped to [-pi, pi] (the nearest whole-turn equivalent of 0)."""
    return q - TWO_PI * np.round(q * (1.0 / TWO_PI))


def into_limits(robot: Robot, q: FloatArray, ref: FloatArray | None) -> tuple[FloatArray, NDArray]:
    """Map each angle to its 2*pi-equivalent within the joint limits, nearest to ``ref``.

    Args:
        robot: The arm.
        q: Joint vectors (..., 6) [rad] (NaN rows pass through).
        ref: Reference vectors broadcastable to ``q`` (a seed), or None for mid-range.

    Returns:
        ``(q_mapped, within)``: angles inside the limits where some equivalent is, else wrapped to
        [-pi, pi) (nearest to the range); ``within`` (...,) whether all six joints fit.
    """
    lo, hi = robot.q_min, robot.q_max
    tol = 1e-9
    if ref is None:
        # The equivalent nearest to mid-range is mid + x with x = wrap(q - mid) in [-pi, pi]; a
        # range narrower than 2 pi holds an equivalent only if that one is inside (any other is
        # at least pi from mid), a wider range always holds it. Same result as the general
        # branch below, in a third of the operations.
        # Joint by joint: numpy broadcasts a short trailing axis row by row, several times
        # slower than a strided column with a scalar.
        qf = q.reshape(-1, 6)
        out = np.empty(qf.shape)
        ok = np.ones(qf.shape[0], dtype=bool)
        for j in range(6):
            m, half = 0.5 * (lo[j] + hi[j]), 0.5 * (hi[j] - lo[j]) + tol
            qj = qf[:, j]
            x = qj - m
            y = x * (1.0 / TWO_PI)
            np.round(y, out=y)
            y *= TWO_PI
            x -= y
            fit = None
            if half < np.pi:
                fit = np.abs(x, out=y) <= half
                ok &= fit
            x += m
            np.clip(x, lo[j], hi[j], out=x)
            if fit is not None and not fit.all():
                bad = ~fit
                x[bad] = wrap(qj[bad])
            out[:, j] = x
        return out.reshape(q.shape), ok.reshape(q.shape[:-1])
    mid = ref
    # Equivalent nearest to the reference, then pulled into the range by whole turns if possible.
    near = mid + wrap(q - mid)
    up = near + TWO_PI * np.ceil((lo - tol - near) / TWO_PI).clip(min=0)
    down = up - TWO_PI * np.ceil((up - hi - tol) / TWO_PI).clip(min=0)
    fits = (down >= lo - tol) & (down <= hi + tol)
    out = np.where(fits, np.clip(down, lo, hi), wrap(q))
    # Clipping only removes the tolerance band, never more than 1e-9 rad.
    return out, np.all(fits, axis=-1)


def place(
    cand: Candidates, base: NDArray[np.int64], n: int, flip_first: NDArray[np.int64]
) -> NDArray[np.int64]:
    """Final slot key per candidate, or -1 to drop it.

    The first candidate aimed at a slot takes it. A later one that is the same configuration is
    dropped (a root found twice); a different one goes to the partner slot across the bit its
    sign was least sure of (``flip_first``: 4 for the elbow point, 2 for the shoulder), then
    across the other: where two branches nearly coincide, the sign that tells them apart is lost
    in rounding.
    """
    out = np.full(base.shape, -1, dtype=np.int64)
    taken = np.full((n, N_SLOTS), -1, dtype=np.int64)
    for attempt in range(3):
        todo = np.nonzero((out < 0) & (base >= 0))[0]
        if todo.size == 0:  # the usual case after the first attempt: every candidate placed
            break
        if attempt == 0:
            target = base[todo]
        else:
            occ = taken[cand.idx[todo], base[todo]]
            same = np.max(np.abs(wrap(cand.q[todo, 0] - cand.q[occ, 0])), axis=1) < 1e-11
            base[todo[same]] = -1
            todo = todo[~same]
            bit = flip_first[todo] if attempt == 1 else 6 - flip_first[todo]
            target = base[todo] ^ bit
        free = taken[cand.idx[todo], target] < 0
        todo, target = todo[free], target[free]
        _, first = np.unique(cand.idx[todo] * N_SLOTS + target, return_index=True)
        todo, target = todo[first], target[first]
        out[todo] = target
        taken[cand.idx[todo], target] = todo
    return out


def assemble(
    robot: Robot,
    tg: Targets,
    cand: Candidates,
    e_bit: NDArray[np.int64],
    s_bit: NDArray[np.int64],
    *,
    seed: FloatArray | None,
    method: str,
    reasons: list[str] | None,
    q1_estimates: FloatArray,
    accept: bool = True,
    only_col: NDArray[np.int64] | None = None,
    flip_first: NDArray[np.int64] | None = None,
) -> IKResult:
    """Scatter candidates into the 8 fixed slots, measure them by FK, build the batch result.

    Args:
        robot: The arm.
        tg: Targets of the batch (n poses).
        cand: Candidate solutions (k, 2, 6).
        e_bit, s_bit: Elbow and shoulder slot bit per candidate, (k,).
        seed: Seed (n, 6) or None.
        method: Name for the result.
        reasons: Per pose reason used when no slot is filled ("" otherwise filled in here), or
            None to take them from :func:`reach_reasons` (only when some pose needs one).
        q1_estimates: Level-1 estimates (n, m) [rad].
        accept: Keep only solutions meeting the accuracy bounds (False for the paper's method,
            which returns what its own acceptance test accepts).
        only_col: Per candidate, the one elbow-axis column to place (None: both).
        flip_first: Per candidate, the slot bit (4 elbow, 2 shoulder) whose sign was least
            certain (see :func:`place`); None: the elbow bit.
    """
    n = tg.T06.shape[0]
    q = np.full((n, N_SLOTS, 6), np.nan)
    flags = np.zeros((n, N_SLOTS), dtype=np.int64)
    filled = np.zeros((n, N_SLOTS), dtype=bool)
    extra = 0 if only_col is None else only_col
    if flip_first is None:
        flip_first = np.full(cand.idx.shape, 4, dtype=np.int64)
    base = place(cand, np.where(cand.ok, 4 * e_bit + 2 * s_bit + extra, -1), n, flip_first)
    keep = base >= 0
    # Scatter by flat slot index (one fancy index instead of two).
    q_flat, flags_flat, filled_flat = q.reshape(-1, 6), flags.reshape(-1), filled.reshape(-1)
    for col in range(2):
        sel = keep if only_col is None else keep & (only_col == col)
        i, sl = cand.idx[sel], (base[sel] + col) if only_col is None else base[sel]
        flat = i * N_SLOTS + sl
        q_flat[flat] = cand.q[sel, col]
        flags_flat[flat] = cand.flags[sel, col]
        filled_flat[flat] = True
    # Where the two elbow points (or the two shoulder branches) coincide, the partner slot holds
    # the same configuration: fill it rather than leave a branch empty.
    for bit, flag in ((4, WRIST), (2, SHOULDER)):
        if not (flags & flag).any():  # the usual case: nothing to copy
            continue
        for s in range(N_SLOTS):
            partner = s ^ bit
            copy = ~filled[:, s] & filled[:, partner] & ((flags[:, partner] & flag) > 0)
            q[copy, s] = q[copy, partner]
            flags[copy, s] = flags[copy, partner]
            filled[copy, s] = True
    raw = q.copy() if accept else q  # the candidates before the limits' clip
    within, dp, dr = slot_limits_errors(robot, q, filled, tg.T_world_tool, seed)
    exists = filled.copy()
    if accept:
        good = (dp <= POSITION_TOL) & (dr <= ORIENTATION_TOL)
        miss = filled & ~good
        if miss.any():
            # Last digits lost near two singular sets at once, or an exact solution a hair
            # outside a limit that the clip into the limits spoilt (near a singular set the
            # solutions are determined only to ~1e-10 rad, q2 = pi is a limit of the paper arm):
            # refine from the candidate, keep only what then meets the bounds (it is an exact
            # solution, not a least-squares one).
            Tm = np.broadcast_to(tg.T_world_tool[:, None], (n, N_SLOTS, 4, 4))[miss]
            ref = None if seed is None else np.broadcast_to(seed[:, None], (n, N_SLOTS, 6))[miss]
            qi, wi = newton_refine(robot, raw[miss], Tm, ref=ref, project=True)
            dpi, dri = pose_errors(forward_kinematics(robot, qi), Tm)
            bad = np.nonzero((dpi > POSITION_TOL) | (dri > ORIENTATION_TOL))[0]
            if bad.size:
                # Unconstrained steps (out of the limits and back) where held joints are stuck.
                qb, wb = newton_refine(robot, raw[miss][bad], Tm[bad],
                                       ref=None if ref is None else ref[bad], project=False)
                qi[bad], wi[bad] = qb, wb
                dpi[bad], dri[bad] = pose_errors(forward_kinematics(robot, qb), Tm[bad])
            q[miss], within[miss], dp[miss], dr[miss] = qi, wi, dpi, dri
            good = (dp <= POSITION_TOL) & (dr <= ORIENTATION_TOL)
        exists &= good
        if not exists.all():
            # A slot whose own candidate failed, where its branch coincides with the partner
            # slot's (flagged as above), holds the partner's verified solution.
            for bit, flag in ((4, WRIST), (2, SHOULDER)):
                for s in range(N_SLOTS):
                    partner = s ^ bit
                    copy = ~exists[:, s] & exists[:, partner] & (
                        (flags[:, partner] & flag) > 0)
                    if copy.any():
                        for arr in (q, within, dp, dr, flags):
                            arr[copy, s] = arr[copy, partner]
                        exists[copy, s] = True
    if not exists.all():  # the usual case: every slot holds a verified solution
        q[~exists] = np.nan
        dp = np.where(exists, dp, np.nan)
        dr = np.where(exists, dr, np.nan)
        within &= exists
        flags[~exists] = 0
    count = np.count_nonzero(exists, axis=1)
    # Strings only for the (few) poses with a missing branch.
    lacking = np.nonzero(count < N_SLOTS)[0]
    if lacking.size and reasons is None:
        reasons = reach_reasons(robot, tg)[0]
    out = [""] * n
    for i in lacking:
        if count[i] == 0:
            out[i] = (reasons[i] if reasons is not None else "") or "no exact solution"
        elif accept:
            out[i] = (
                f"{N_SLOTS - count[i]} of {N_SLOTS} branches not resolved to {POSITION_TOL:g} m "
                f"and {ORIENTATION_TOL:g} rad (a pose at two singular sets at once)"
            )
    out_reasons = tuple(out)
    return IKResult(
        q=q,
        exists=exists,
        within_limits=within,
        position_error=dp,
        orientation_error=dr,
        singular=flags,
        reason=out_reasons,
        method=method,
        q1_estimates=q1_estimates,
    )


def generic_result(
    q: FloatArray, within: NDArray[np.bool_], dp: FloatArray, dr: FloatArray, method: str,
    q1_estimates: FloatArray,
) -> IKResult:
    """The batch result of a generic pass: every slot exact, nothing singular, no reason.

    Rows of the poses the pass left special are filled in later (see ``solve._splice``).
    """
    n = q.shape[0]
    return IKResult(
        q=q,
        exists=np.ones((n, N_SLOTS), dtype=bool),
        within_limits=within,
        position_error=dp,
        orientation_error=dr,
        singular=np.zeros((n, N_SLOTS), dtype=np.int64),
        reason=("",) * n,
        method=method,
        q1_estimates=q1_estimates,
    )


def slot_limits_errors(
    robot: Robot, q: FloatArray, filled: NDArray[np.bool_], T: FloatArray,
    seed: FloatArray | None,
) -> tuple[NDArray[np.bool_], FloatArray, FloatArray]:
    """Map filled slots q (n, 8, 6) into the limits in place (as :func:`into_limits`), measure FK.

    Args:
        robot: The arm.
        q: Slot joint vectors (n, 8, 6) [rad], C-contiguous; filled slots are mapped in place.
        filled: (n, 8) whether a slot holds a candidate.
        T: Requested tool poses (n, 4, 4).
        seed: Reference joint vectors (n, 6) for the 2*pi-equivalents, or None for mid-range.

    Returns:
        ``(within, dp, dr)``, each (n, 8): within the limits, FK position [m] and orientation
        [rad] error (NaN for empty slots).
    """
    has_ref = seed is not None
    return limits_and_errors(
        *dh_constants(robot), robot.q_min, robot.q_max, q,
        np.ascontiguousarray(filled), *tool_targets(robot, T),
        np.ascontiguousarray(seed) if has_ref else np.zeros((1, 6)), has_ref,
    )


def reach_reasons(robot: Robot, tg: Targets) -> tuple[list[str], FloatArray, FloatArray]:
    """Why a pose has no elbow point, and the line-sphere data (shared by the solvers' reports).

    Returns:
        ``(reasons, P0, t2)``: per pose "" or the reason; the line point closest to O (n, 3) [m];
        the squared half chord t^2 (n,) [m^2] (negative: the line misses the sphere).
    """
    g = robot.geometry
    w, z = tg.w, tg.z
    nw = norm3(w)
    kw = 0.5 * (g.d3**2 + nw**2 - g.d5**2)
    kz = dot3(w, z) + g.c56
    ww, wz, zz = nw**2, dot3(w, z), dot3(z, z)
    det = ww * zz - wz**2
    safe = np.where(det > 0, det, 1.0)
    alpha = (kw * zz - kz * wz) / safe
    beta = (kz * ww - kw * wz) / safe
    P0 = alpha[:, None] * w + beta[:, None] * z
    t2 = g.d3**2 - dot3(P0, P0)
    tol = 1e-9 * (g.d3 + g.d5)
    far = nw > g.d3 + g.d5 + tol
    close = ~far & (nw < abs(g.d3 - g.d5) - tol)
    plane = ~far & ~close & ((det <= 1e-24 * np.maximum(ww, 1e-300)) | (t2 < -2.0 * g.d3 * tol))
    reasons = [""] * w.shape[0]
    # Strings only for the (few) poses out of reach.
    for i in np.nonzero(far)[0]:
        reasons[i] = (
            f"wrist point too far: {nw[i]:.6g} m from the shoulder, reach {g.d3 + g.d5:.6g} m"
        )
    for i in np.nonzero(close)[0]:
        reasons[i] = (
            f"wrist point too near: {nw[i]:.6g} m from the shoulder, "
            f"minimum {abs(g.d3 - g.d5):.6g} m"
        )
    for i in np.nonzero(plane)[0]:
        reasons[i] = "orientation not reachable at this wrist position"
    return reasons, P0, t2
