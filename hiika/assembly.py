"""The result of a batch: candidates in their slots, verified by FK, failed slots repaired.

:func:`assemble` scatters the candidates into the 8 branch slots (:mod:`hiika.slots`), maps them
into the joint limits and measures them by FK (:mod:`hiika.verify`), and keeps only solutions
that meet the accuracy bounds. A slot whose candidate misses them is refined (:func:`_refine`),
split from its elbow-axis partner (:func:`_split_flips`), given its partner's solution where the
two branches coincide, or given the structural partner of its partner
(:func:`_structural_partners`); a pose left with empty slots gets its reason.
:func:`generic_result` is the result of a compiled generic pass.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from .completion import Candidates, complete
from .elementary import wrapped_gap
from .kinematics import forward_kinematics, pose_errors
from .result import ELBOW, N_SLOTS, SHOULDER, WRIST, IKResult
from .robot import Robot
from .slots import scatter, slot_signs
from .subproblems import shoulder_batch
from .targets import Targets, reach_reasons
from .verify import (
    ORIENTATION_TOL,
    POSITION_TOL,
    into_limits,
    newton_refine,
    slot_limits_errors,
)

FloatArray = NDArray[np.float64]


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
    rank: NDArray[np.int64] | None = None,
    partner_tol: float | None = None,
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
            certain (see :func:`hiika.slots.place`); None: the elbow bit.
        rank: Per candidate, its rank in the placement (see :func:`hiika.slots.place`): 0 for
            exact roots, 1 for starts of the refinement; None: all one rank.
        partner_tol: Where given (the singular tolerance), a slot left empty or holding its
            partner's branch again is given the structural partner (see
            :func:`_structural_partners`).
    """
    n = tg.w.shape[0]
    q, flags, filled = scatter(cand, e_bit, s_bit, n, only_col, flip_first, rank)
    raw = q.copy() if accept else q  # the candidates before the limits' clip
    within, dp, dr = slot_limits_errors(robot, q, filled, tg, seed)
    exists = filled.copy()
    if accept:
        good = (dp <= POSITION_TOL) & (dr <= ORIENTATION_TOL)
        miss = filled & ~good
        if miss.any():
            _refine(robot, tg, seed, raw, miss, q, within, dp, dr)
            _split_flips(robot, tg, seed, miss, filled, q, within, dp, dr)
            good = (dp <= POSITION_TOL) & (dr <= ORIENTATION_TOL)
        exists &= good
        if not exists.all():
            _copy_coinciding(q, exists, within, dp, dr, flags)
        if partner_tol is not None:
            _structural_partners(robot, tg, seed, partner_tol, q, exists, within, dp, dr, flags)
    if not exists.all():  # the usual case: every slot holds a verified solution
        q[~exists] = np.nan
        dp = np.where(exists, dp, np.nan)
        dr = np.where(exists, dr, np.nan)
        within &= exists
        flags[~exists] = 0
    return IKResult(
        q=q,
        exists=exists,
        within_limits=within,
        position_error=dp,
        orientation_error=dr,
        singular=flags,
        reason=_reasons(robot, tg, exists, reasons, accept),
        method=method,
        q1_estimates=q1_estimates,
    )


def _copy_coinciding(
    q: FloatArray, exists: NDArray[np.bool_], within: NDArray[np.bool_], dp: FloatArray,
    dr: FloatArray, flags: NDArray[np.int64],
) -> None:
    """A slot whose own candidate failed, where its branch coincides with the partner slot's
    (the partner flagged on that bit's singular set), holds the partner's verified solution;
    in place (n, 8) arrays."""
    for bit, flag in ((4, WRIST), (2, SHOULDER)):
        for s in range(N_SLOTS):
            partner = s ^ bit
            copy = ~exists[:, s] & exists[:, partner] & ((flags[:, partner] & flag) > 0)
            if copy.any():
                for arr in (q, within, dp, dr, flags):
                    arr[copy, s] = arr[copy, partner]
                exists[copy, s] = True


def _refine(
    robot: Robot, tg: Targets, seed: FloatArray | None, raw: FloatArray,
    miss: NDArray[np.bool_], q: FloatArray, within: NDArray[np.bool_], dp: FloatArray,
    dr: FloatArray,
) -> None:
    """Refine the slots ``miss`` (n, m) from their candidates ``raw``; results into q ... dr.

    Last digits lost near two singular sets at once, or an exact solution a hair outside a limit
    that the clip into the limits spoilt (near a singular set the solutions are determined only
    to ~1e-10 rad, q2 = pi is a limit of the paper arm): the caller keeps only what then meets
    the bounds (an exact solution, not a least-squares one).
    """
    n, m = q.shape[0], q.shape[1]
    Tm = np.broadcast_to(tg.T_world_tool[:, None], (n, m, 4, 4))[miss]
    ref = None if seed is None else np.broadcast_to(seed[:, None], (n, m, 6))[miss]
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


def _split_flips(
    robot: Robot, tg: Targets, seed: FloatArray | None, miss: NDArray[np.bool_],
    filled: NDArray[np.bool_], q: FloatArray, within: NDArray[np.bool_], dp: FloatArray,
    dr: FloatArray,
) -> None:
    """A refined slot that became its elbow-axis flip partner gets the other flip instead.

    Near full stretch a candidate started from the stretched elbow point has both flips equal,
    and its refinement lands on the partner's solution. The refined (q1, q2) is exact, and
    joints 3-6 of its two flips follow from it (:func:`hiika.completion.complete`); the slot
    takes the flip that differs from its partner, measured by FK as the caller then checks.
    """
    for s in range(N_SLOTS):
        p = s ^ 1
        rows = np.nonzero(miss[:, s] & filled[:, p])[0]
        if rows.size == 0:
            continue
        same = wrapped_gap(np.ascontiguousarray(q[rows, s]), np.ascontiguousarray(q[rows, p]))
        rows = rows[same < 1e-9]
        if rows.size == 0:
            continue
        cand = complete(robot, tg, rows, q[rows, s, 0], q[rows, s, 1], seed=seed,
                        singular_tol=0.0)
        gaps = np.stack([wrapped_gap(np.ascontiguousarray(cand.q[:, c]),
                                     np.ascontiguousarray(q[rows, p])) for c in range(2)])
        col = np.argmax(gaps, axis=0)
        new = cand.q[np.arange(rows.size), col]
        ok = cand.ok & (gaps.max(axis=0) > 1e-9)
        rows, new = rows[ok], new[ok]
        if rows.size == 0:
            continue
        ref = None if seed is None else seed[rows]
        new, w = into_limits(robot, new, ref)
        ep, er = pose_errors(forward_kinematics(robot, new), tg.T_world_tool[rows])
        q[rows, s], within[rows, s], dp[rows, s], dr[rows, s] = new, w, ep, er


def _structural_partners(
    robot: Robot, tg: Targets, seed: FloatArray | None, singular_tol: float, q: FloatArray,
    exists: NDArray[np.bool_], within: NDArray[np.bool_], dp: FloatArray, dr: FloatArray,
    flags: NDArray[np.int64],
) -> None:
    """Slots left empty, or holding the branch of their partner across the shoulder or the
    elbow-axis bit again, given that partner's structural partner; in place (n, 8) arrays.

    Near two singular sets at once the hierarchical method can resolve a branch to a slot that
    its partner already holds (two candidates refined onto one branch, a shoulder sign lost in
    rounding), or not at all. The partner of a verified solution X is closed form given X: the
    other elbow-axis column of joints 3-6 for X's (q1, q2) (bit 1), or the other shoulder
    column of joints 1-2 for X's elbow point, with joints 3-6 for it (bit 2), the same
    subproblems that build every slot. A slot is taken to hold X's branch again where its
    solution is nearer X than X's partner, unless X is flagged on that bit's singular set
    (there the branches meet and the copy is the exact representative). The partner is mapped
    into the limits and checked by FK (refined if it misses the bounds, as every slot); a slot
    whose partner fails stays or becomes empty (its reason says so).
    """
    for bit, flag in ((2, SHOULDER), (1, ELBOW)):
        for s in range(N_SLOTS):
            a = s ^ bit
            rows = np.nonzero(exists[:, a])[0]
            if not rows.size:
                continue
            X = q[rows, a]
            P, pflags, ok, on_set = _partner(robot, tg, seed, singular_tol, rows, X, bit, flag)
            gap_xy = wrapped_gap(q[rows, s], X)
            gap_py = wrapped_gap(q[rows, s], P)
            fix = ok & ~on_set & (~exists[rows, s] | (gap_xy < gap_py))
            if not fix.any():  # the usual case: every slot its own branch
                continue
            rows, P, pflags = rows[fix], P[fix], pflags[fix]
            slot_q = P[:, None].copy()
            filled = np.ones((rows.size, 1), dtype=bool)
            sub = _rows(tg, rows)
            sd = None if seed is None else seed[rows]
            w, ep, er = slot_limits_errors(robot, slot_q, filled, sub, sd)
            miss = ~((ep <= POSITION_TOL) & (er <= ORIENTATION_TOL))
            if miss.any():
                _refine(robot, sub, sd, P[:, None].copy(), miss, slot_q, w, ep, er)
            good = ((ep <= POSITION_TOL) & (er <= ORIENTATION_TOL))[:, 0]
            q[rows, s] = np.where(good[:, None], slot_q[:, 0], q[rows, s])
            within[rows, s] = np.where(good, w[:, 0], within[rows, s])
            dp[rows, s] = np.where(good, ep[:, 0], dp[rows, s])
            dr[rows, s] = np.where(good, er[:, 0], dr[rows, s])
            flags[rows, s] = np.where(good, pflags, flags[rows, s])
            exists[rows, s] = good


def _partner(
    robot: Robot, tg: Targets, seed: FloatArray | None, singular_tol: float,
    rows: NDArray[np.int64], X: FloatArray, bit: int, flag: int,
) -> tuple[FloatArray, NDArray[np.int64], NDArray[np.bool_], NDArray[np.bool_]]:
    """The structural partner of the solutions X (k, 6) of poses ``rows`` across ``bit``.

    Returns ``(P (k, 6), flags (k,), ok (k,), on_set (k,))``: the partner, its singularity
    bits, whether its subproblems had a solution, and whether X itself is flagged ``flag`` (on
    the bit's singular set). See :func:`_structural_partners`.
    """
    k = rows.size
    at = np.arange(k)
    if bit == 1:  # the other elbow-axis column for X's (q1, q2)
        own = complete(robot, tg, rows, X[:, 0], X[:, 1], seed=seed, singular_tol=singular_tol)
        col = np.argmax(np.stack([wrapped_gap(own.q[:, c], X) for c in range(2)], axis=1),
                        axis=1)
        return own.q[at, col], own.flags[:, 0], own.ok, (own.flags[:, 0] & flag) > 0
    # The other shoulder column for X's elbow point, then joints 3-6 for it: the column
    # with X's joints 4-6 (the shoulder branches differ in joints 1-3 only). The shoulder
    # flag depends on the elbow point alone: the partner's is X's.
    E = slot_signs(robot, tg, rows, X[:, 0], X[:, 1])[0]
    qs, _, gam2 = shoulder_batch(robot.constants, np.ascontiguousarray(E))
    col = np.argmax(np.stack([wrapped_gap(qs[:, c], X[:, :2]) for c in range(2)], axis=1),
                    axis=1)
    other = complete(robot, tg, rows, qs[at, col, 0], qs[at, col, 1], seed=seed,
                     singular_tol=singular_tol)
    c3 = np.argmin(np.stack([wrapped_gap(other.q[:, c, 3:], X[:, 3:]) for c in range(2)],
                            axis=1), axis=1)
    ok = other.ok & (gam2 >= -(1e-12 * robot.geometry.d3) ** 2)
    return other.q[at, c3], other.flags[:, 0], ok, (other.flags[:, 0] & flag) > 0


def _rows(tg: Targets, rows: NDArray[np.int64]) -> Targets:
    """The targets of the poses ``rows``."""
    return Targets(**{f.name: getattr(tg, f.name)[rows] for f in dataclasses.fields(tg)})


def _reasons(
    robot: Robot, tg: Targets, exists: NDArray[np.bool_], reasons: list[str] | None,
    accept: bool,
) -> NDArray[np.object_]:
    """Per pose (n,): "" where every slot is filled, else why not (see :func:`assemble`)."""
    n = exists.shape[0]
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
    return np.array(out, dtype=object)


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
        reason=np.full(n, "", dtype=object),
        method=method,
        q1_estimates=q1_estimates,
    )
