"""The public IK entry point: one pose or a batch, three methods, fixed branch slots."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .algorithm1 import solve_paper
from .closed_form import solve_analytic, solve_analytic_generic
from .elementary import TWO_PI
from .errors import DeadlinePassed, InvalidJoints
from .hierarchical import solve_hiika, solve_hiika_generic
from .kinematics import check_poses
from .result import IKResult
from .robot import Robot
from .targets import targets

METHODS = ("hiika", "paper", "analytic")

#: Default relative tolerance (times the link length) that flags a solution as singular.
SINGULAR_TOL = 1e-7

#: Poses per block of a batch (see :func:`solve_ik`).
_BLOCK = 1024

#: Largest seed magnitude accepted per joint [rad]: the bound a robot model's joint limits
#: themselves must meet (``hiika.robot``), so that a seed anywhere within any arm's limits
#: passes, and a value no joint reading could be (1e308, an overflowed counter) is refused.
SEED_BOUND = 1e3


def check_deadline(deadline: float | None, solved: int) -> None:
    """Raises :class:`DeadlinePassed` once ``time.monotonic()`` is past ``deadline`` (None:
    never)."""
    if deadline is not None and time.monotonic() > deadline:
        raise DeadlinePassed(solved)


def solve_ik(
    robot: Robot,
    T: ArrayLike,
    *,
    method: str = "hiika",
    seed: ArrayLike | None = None,
    singular_tol: float = SINGULAR_TOL,
    deadline: float | None = None,
    **params: Any,
) -> IKResult:
    """Every IK solution of one tool pose or a batch, in 8 fixed branch slots per pose.

    Args:
        robot: The arm.
        T: Tool pose(s) ``T_world_tool``, shape (4, 4) or (n, 4, 4) [m].
        method: ``"hiika"`` (exact and complete, the default), ``"paper"`` (Algorithm 1 as
            printed, approximate) or ``"analytic"`` (closed form, the cross-check).
        seed: A joint vector (6,) or one per pose (n, 6) [rad], each joint finite and within
            +-:data:`SEED_BOUND`: the first level-1 estimate, the choice among a solution's
            2*pi-equivalents within the limits (the nearest to the seed) and of the free joint
            at a singularity (the seed's angle). It never decides whether a solution is within
            the limits (see :func:`_seeds`).
        singular_tol: Distance to a singular set, relative to the link length, that is flagged.
        deadline: Absolute ``time.monotonic()`` after which to stop, or None: checked between
            blocks of poses and, for ``"paper"``, between the chunks of its scan of joint 1.
        **params: Method parameters: ``delta``, ``tau``, ``grid`` (hiika); ``delta``, ``tau``,
            ``sigma``, ``epsilon``, ``gamma``, ``alpha`` (paper, SI units, Table 4 defaults).

    Returns:
        An :class:`IKResult` with arrays shaped like the input (no leading n for one pose).

    Raises:
        InvalidPose: a pose that is not a finite rigid transform (naming its index).
        InvalidJoints: a malformed seed, or one with a joint not finite or beyond
            :data:`SEED_BOUND` (naming the pose index of a per-pose seed, and the joint).
        ValueError: an unknown method.
        DeadlinePassed: ``deadline`` passed.
    """
    if method not in METHODS:
        raise ValueError(f"unknown IK method {method!r}; choose one of {', '.join(METHODS)}")
    arr = check_poses(T)
    single = arr.ndim == 2
    # C-contiguous and writable: the compiled kernels are specialised (and cached) per array
    # layout, and a read-only or strided input would compile a second version.
    stack = np.require(arr.reshape(-1, 4, 4), np.float64, ["C", "W"])
    n = stack.shape[0]
    seeds = None if seed is None else _seeds(robot, seed, n)
    solvers: dict[str, Callable[..., IKResult]] = {
        "hiika": solve_hiika, "paper": solve_paper, "analytic": solve_analytic,
    }
    solver = solvers[method]
    if method == "paper" and deadline is not None:
        params = {**params, "deadline": deadline}
    # Blocks of poses small enough that the solver's working arrays stay in the CPU caches: the
    # solvers are many passes of simple element-wise operations, bound by memory traffic on
    # large arrays. Poses are independent, so the result does not depend on the blocking
    # (except HIIKA's level-1 estimates, whose early stop is per block as it was per call).
    def blocks(poses: np.ndarray, sd: np.ndarray | None) -> IKResult:
        parts = []
        for i in range(0, poses.shape[0], _BLOCK):
            if i:
                check_deadline(deadline, i)
            tg = targets(robot, poses[i : i + _BLOCK])
            blk = None if sd is None else sd[i : i + _BLOCK]
            parts.append(solver(robot, tg, seed=blk, singular_tol=singular_tol, **params))
        return parts[0] if len(parts) == 1 else _concat(parts)

    if method in ("analytic", "hiika"):
        # Generic poses in one compiled pass; the special cases by the general path.
        generic = solve_analytic_generic if method == "analytic" else solve_hiika_generic
        res, special = generic(robot, stack, seed=seeds, singular_tol=singular_tol, **params)
        sp = np.nonzero(special)[0]
        if sp.size:
            res = _splice(res, sp, blocks(stack[sp], None if seeds is None else seeds[sp]))
    else:
        res = blocks(stack, seeds)
    return res[0] if single else res


def _seeds(robot: Robot, seed: ArrayLike, n: int) -> np.ndarray:
    """The seed checked and reduced by whole turns towards the limits, (n, 6) [rad].

    A joint more than a turn beyond a limit is moved by whole turns to within one turn of that
    limit, on the same side of it (others are left alone). It keeps its angle modulo 2*pi (the
    level-1 estimate, the free joint at a singularity), and the 2*pi-equivalents within the
    limits nearest it are those nearest the seed as given (beyond a limit they all lie on one
    side of either); only the arithmetic that picks them (``seed + wrap(q - seed)``) stays at
    the limits' magnitude instead of losing ``|seed| * 1e-16`` rad. Whether a solution is
    within the limits is whether some 2*pi-equivalent is: no seed changes it.

    Raises:
        InvalidJoints: wrong shape or row count, or a joint not finite or beyond
            :data:`SEED_BOUND` (the pose index of a per-pose seed, and the joint, 1-based).
    """
    arr = np.asarray(seed, dtype=np.float64)
    if arr.ndim not in (1, 2) or arr.shape[-1] != 6:
        raise InvalidJoints(None, f"seed: expected shape (6,) or (n, 6), got {arr.shape}")
    if arr.ndim == 2 and arr.shape[0] != n:
        raise InvalidJoints(None, f"seed has {arr.shape[0]} rows for {n} poses")
    with np.errstate(invalid="ignore"):
        bad = ~(np.abs(arr) <= SEED_BOUND)  # NaN included
    if bad.any():
        at = tuple(int(i) for i in np.argwhere(bad)[0])
        value = float(arr[at])
        what = ("not finite" if not np.isfinite(value)
                else f"{value:.6g} rad, beyond +-{SEED_BOUND:g} rad")
        raise InvalidJoints(at[0] if arr.ndim == 2 else None, f"seed joint {at[-1] + 1} is {what}")
    s = np.broadcast_to(arr, (n, 6))
    lo, hi = robot.q_min, robot.q_max
    # Only seeds more than a turn out move (those within one, a path's seeds among them, are
    # used bit for bit as given). fmod is exact: the only rounding is that of s - hi (lo - s),
    # |s| * 1e-16 <= 1e-13 rad.
    s = np.where(s > hi + TWO_PI, hi + np.fmod(s - hi, TWO_PI),
                 np.where(s < lo - TWO_PI, lo - np.fmod(lo - s, TWO_PI), s))
    return np.require(s, np.float64, ["C", "W"])


def _splice(res: IKResult, idx: np.ndarray, part: IKResult) -> IKResult:
    """``res`` with the poses ``idx`` (k,) replaced by the k poses of ``part``, in place."""
    for name in ("q", "exists", "within_limits", "position_error", "orientation_error",
                 "singular", "q1_estimates", "reason"):
        getattr(res, name)[idx] = getattr(part, name)
    return res


def _concat(parts: list[IKResult]) -> IKResult:
    """One batch result from the results of consecutive blocks."""
    return IKResult(
        q=np.concatenate([r.q for r in parts]),
        exists=np.concatenate([r.exists for r in parts]),
        within_limits=np.concatenate([r.within_limits for r in parts]),
        position_error=np.concatenate([r.position_error for r in parts]),
        orientation_error=np.concatenate([r.orientation_error for r in parts]),
        singular=np.concatenate([r.singular for r in parts]),
        reason=np.concatenate([r.reason for r in parts]),
        method=parts[0].method,
        q1_estimates=np.concatenate([r.q1_estimates for r in parts]),
    )


def warm_up(robot: Robot | None = None) -> None:
    """Compile the solvers' kernels now (or load them from numba's cache), not at first use.

    The first call in a fresh environment compiles for some seconds (about 10-20 s on 2 cores);
    afterwards the cache on disk makes this about a second. Call it where a slow first request
    would hurt: a service's start-up, a benchmark's set-up.

    Args:
        robot: An arm to solve for; the built-in paper-arm by default (the kernels do not depend
            on the arm).
    """
    from .kinematics import forward_kinematics
    from .robot import load_robot

    robot = load_robot("paper-arm") if robot is None else robot
    mid = 0.5 * (robot.q_min + robot.q_max)
    # Two generic poses (the compiled passes) and one at full stretch, q4 = 0 (the general
    # path, which compiles the other kernels).
    stretched = mid.copy()
    stretched[3] = 0.0
    q = np.stack([mid + 0.3, mid - 0.2, stretched])
    T = forward_kinematics(robot, q)
    for method in ("hiika", "analytic"):
        for seed in (None, q):
            solve_ik(robot, T, method=method, seed=seed)
