"""IK along the sampled path, and the branch selection on it with errors placed on the request.

``hiika.solve_ik`` solves every sample in one batch; samples the IK flags as singular (where a
joint is free) are solved again seeded, per branch slot, by their nearest regular neighbour's
solution, so that the free joint stays where the path has it. :func:`select_branches` runs
:func:`planner.selection.select_dp` on the candidates and turns its failures into
:class:`UnreachableWaypoint` or :class:`Discontinuity` at the request's waypoint index.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import NoReturn

import numpy as np
from numpy.typing import NDArray

from hiika import N_SLOTS, DeadlinePassed, HiikaError, Robot, pose_errors, solve_ik

from .ladder import Ladder, expand_candidates
from .path import SampledPath
from .selection import (
    JointJump,
    NoSolution,
    OutsideLimits,
    Selection,
    SelectionError,
    SingularJump,
    ValueJump,
    select_dp,
)
from .types import (
    DeadlineExceeded,
    Discontinuity,
    FloatArray,
    IKRefused,
    Limits,
    PlanOptions,
    UnreachableWaypoint,
    check_deadline,
)

#: Poses per IK batch: the deadline is checked between batches (about 0.1 s of HIIKA each on
#: an idle core).
IK_CHUNK = 4_096


@dataclass(frozen=True)
class PathIK:
    """IK results along the samples, kept as arrays so that samples can be inserted.

    Attributes:
        q: Solutions, shape (n, N_SLOTS, 6) [rad] (NaN where a slot has none).
        exists, within, singular: Per sample and slot, shape (n, N_SLOTS): a solution exists,
            it is within the robot's limits, its singularity bits.
        reasons: The IK's reason per sample ("" where it found solutions), length n.
    """

    q: FloatArray
    exists: NDArray[np.bool_]
    within: NDArray[np.bool_]
    singular: NDArray[np.integer]
    reasons: tuple[str, ...]

    @classmethod
    def solve(cls, robot: Robot, poses: FloatArray, method: str,
              seed: FloatArray | None = None, deadline: float | None = None) -> PathIK:  # fmt: skip
        """Solves poses (n, 4, 4) [m], seeded per pose (n, 6) [rad] if given, in batches of
        :data:`IK_CHUNK`; ``deadline`` (absolute ``time.monotonic()``) is checked between
        batches and inside hiika's (stage "ik")."""
        if poses.shape[0] > IK_CHUNK:
            parts = []
            for i in range(0, poses.shape[0], IK_CHUNK):
                if i:
                    check_deadline(deadline, "ik")
                sd = None if seed is None else seed[i : i + IK_CHUNK]
                parts.append(cls.solve(robot, poses[i : i + IK_CHUNK], method, sd, deadline))
            return cls.concatenated(parts)
        try:
            r = solve_ik(robot, poses, method=method, seed=seed, deadline=deadline)
        except DeadlinePassed:
            raise DeadlineExceeded("ik") from None
        except HiikaError as err:  # the poses were checked: this is the IK's own refusal
            raise IKRefused(err) from err
        reasons = np.atleast_1d(r.reason).tolist()
        return cls(
            np.asarray(r.q).reshape(-1, N_SLOTS, 6),
            np.asarray(r.exists).reshape(-1, N_SLOTS),
            np.asarray(r.within_limits).reshape(-1, N_SLOTS),
            np.asarray(r.singular).reshape(-1, N_SLOTS),
            tuple(reasons),
        )

    def inserted(self, old_to_new: NDArray[np.int64], new: PathIK) -> PathIK:
        """These results at samples ``old_to_new`` (n,), ``new``'s at the missing indices."""
        n = old_to_new.shape[0] + new.q.shape[0]
        inserted = np.setdiff1d(np.arange(n), old_to_new)
        arrays = {}
        for name in ("q", "exists", "within", "singular"):
            old, add = getattr(self, name), getattr(new, name)
            out = np.empty((n,) + old.shape[1:], dtype=old.dtype)
            out[old_to_new], out[inserted] = old, add
            arrays[name] = out
        reasons = [""] * n
        for i, k in enumerate(old_to_new):
            reasons[k] = self.reasons[i]
        for i, k in enumerate(inserted):
            reasons[k] = new.reasons[i]
        return replace(self, **arrays, reasons=tuple(reasons))

    def with_slots(self, samples: NDArray[np.int64], slots: NDArray[np.int64],
                   other: PathIK, rows: NDArray[np.int64]) -> PathIK:  # fmt: skip
        """These results with ``other``'s slot ``slots[i]`` of row ``rows[i]`` at sample
        ``samples[i]``, where ``other`` has a solution there."""
        ok = other.exists[rows, slots]
        s, sl, r = samples[ok], slots[ok], rows[ok]
        q, exists = self.q.copy(), self.exists.copy()
        within, singular = self.within.copy(), self.singular.copy()
        q[s, sl] = other.q[r, sl]
        exists[s, sl] = True
        within[s, sl] = other.within[r, sl]
        singular[s, sl] = other.singular[r, sl]
        return replace(self, q=q, exists=exists, within=within, singular=singular)

    def rows(self, index: NDArray[np.int64]) -> PathIK:
        """These results at the given rows (samples), shape (k,) (int), in that order."""
        idx = np.asarray(index, dtype=np.int64)
        return PathIK(self.q[idx], self.exists[idx], self.within[idx], self.singular[idx],
                      tuple(self.reasons[int(i)] for i in idx))  # fmt: skip

    @classmethod
    def concatenated(cls, parts: list[PathIK]) -> PathIK:
        """The rows of several results, one after the other."""
        return cls(np.concatenate([p.q for p in parts]),
                   np.concatenate([p.exists for p in parts]),
                   np.concatenate([p.within for p in parts]),
                   np.concatenate([p.singular for p in parts]),
                   tuple(r for p in parts for r in p.reasons))  # fmt: skip

    def ladder(self, limits: Limits) -> Ladder:
        """The candidates of branch selection: in-limit solutions and their 2*pi copies."""
        return expand_candidates(self.q, self.exists, self.within, limits.q_min, limits.q_max,
                                 singular=self.singular, reasons=self.reasons)  # fmt: skip


def solve_along_path(robot: Robot, poses: FloatArray, method: str,
                     group: NDArray[np.int64] | None = None, *,
                     deadline: float | None = None) -> PathIK:  # fmt: skip
    """Solves every sample pose (n, 4, 4) [m]; singular samples again, seeded (see module).

    Args:
        robot, poses, method: The arm, the poses in path order, the IK method.
        group: For poses of several paths in one batch (a redundancy's values, see
            :mod:`planner.redundancy`), the path each pose lies on, shape (n,) (int); the poses
            of one group are contiguous and in path order. A singular pose is reseeded only
            from a regular neighbour of its own group. None: one path.
        deadline: Absolute ``time.monotonic()``, or None: checked between IK batches.

    Raises:
        DeadlineExceeded: stage "ik".
    """
    ik = PathIK.solve(robot, poses, method, deadline=deadline)
    return _reseed_singular(robot, ik, poses, method, group, deadline)


def _reseed_singular(robot: Robot, ik: PathIK, poses: FloatArray, method: str,
                     group: NDArray[np.int64] | None = None,
                     deadline: float | None = None) -> PathIK:  # fmt: skip
    """Solve singular samples again, per slot seeded by the nearest regular sample's solution
    (of the same ``group``, when given: see :func:`solve_along_path`).

    At a singularity one joint is free (q3 with the arm stretched, q1 on the shoulder axis) and
    the IK takes it from the seed; the neighbour's value keeps the joint path continuous.
    """
    sing = np.flatnonzero((ik.singular != 0).any(axis=1))
    regular = np.flatnonzero(~(ik.singular != 0).any(axis=1) & ik.exists.any(axis=1))
    if sing.size == 0 or regular.size == 0:
        return ik
    pos = np.clip(np.searchsorted(regular, sing), 1, regular.size) - 1
    left = regular[pos]
    right = regular[np.minimum(pos + 1, regular.size - 1)]
    if group is not None:
        # Groups are contiguous: the nearest regular row on either side is the group's
        # nearest there if it is in the group at all.
        same_l, same_r = group[left] == group[sing], group[right] == group[sing]
        keep = same_l | same_r
        sing, left, right = sing[keep], left[keep], right[keep]
        right = np.where(same_r[keep], right, left)
        left = np.where(same_l[keep], left, right)
        if sing.size == 0:
            return ik
    nb = np.where(np.abs(sing - left) <= np.abs(right - sing), left, right)
    samples = np.repeat(sing, N_SLOTS)
    slots = np.tile(np.arange(N_SLOTS), sing.size)
    have = ik.exists[np.repeat(nb, N_SLOTS), slots]
    samples, slots, src = samples[have], slots[have], np.repeat(nb, N_SLOTS)[have]
    if samples.size == 0:
        return ik
    again = PathIK.solve(robot, poses[samples], method, seed=ik.q[src, slots], deadline=deadline)
    return ik.with_slots(samples, slots, again, np.arange(samples.size))


def select_branches(ik: PathIK, limits: Limits, start: FloatArray | None, o: PlanOptions,
                    path: SampledPath) -> Selection:  # fmt: skip
    """One IK candidate per sample by Descartes' ladder DP, anchored at ``start`` (6,) [rad].

    Raises:
        UnreachableWaypoint: a sample without a solution (within the limits), by waypoint.
        Discontinuity: no branch sequence without a jump over ``o.jump_threshold``.
        DeadlineExceeded: stage "selection", between the DP's chunks.
    """
    try:
        return select_dp(ik.ladder(limits), limits.v_max, start=start,
                         jump_threshold=o.jump_threshold, cost=o.cost,
                         weights=np.asarray(o.weights),
                         deadline_check=lambda: check_deadline(o.deadline, "selection"))
    except SelectionError as err:
        raise_on_path(err, path)


def where_on_path(path: SampledPath, k: int) -> tuple[int, str]:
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


def raise_on_path(err: SelectionError, path: SampledPath) -> NoReturn:
    """Raises the selection's failure as :class:`UnreachableWaypoint` or :class:`Discontinuity`
    at the request's waypoint, with the place on the path."""
    r, where = where_on_path(path, err.sample)
    if isinstance(err, NoSolution):
        raise UnreachableWaypoint(r, f"{err.detail} {where}", reason="unreachable") from err
    if isinstance(err, OutsideLimits):
        raise UnreachableWaypoint(r, f"{err.detail} {where}", reason="outside_limits") from err
    if isinstance(err, ValueJump):
        raise Discontinuity(r, f"{err.detail} {where}") from err
    assert isinstance(err, JointJump), type(err)  # the selection's failures are these four
    jump = f"joint {err.joint + 1} would jump by {err.jump:.3f} rad (threshold {err.threshold:.3f})"
    prefix = f"only through a {err.singular} singularity: " if isinstance(err, SingularJump) else ""
    d = Discontinuity(r, f"{prefix}{jump} {where}", joint=err.joint, jump=err.jump)
    raise d from err
