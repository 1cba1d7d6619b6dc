"""Branch selection along a path: pure functions on arrays, no robot needed.

The IK gives each path sample a rung of candidate joint vectors (:mod:`planner.ladder`: every
in-limit solution, plus its 2*pi copies for joints whose range exceeds 2*pi). :func:`select_dp`
picks one candidate per rung by global dynamic programming over this ladder (Descartes' ladder
graph), minimising the sum of a step cost of :mod:`planner.step_costs` (by default the time-like
``max_j |dq_j| / v_max_j``), with an absolute per-joint jump threshold that no step may exceed.
:func:`select_greedy` is MoveIt-style nearest-branch selection, kept only as a comparison for the
benchmark: it commits to the nearest candidate at every step and may paint itself into a corner
that the DP sees coming.

Indices in this module are sample (rung) indices; the caller maps them to request waypoints.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hiika import SINGULAR_NAMES

from .ladder import Ladder
from .step_costs import joint_cost, path_cost, step_cost
from .types import FloatArray, PlanningError

#: Default absolute jump threshold: the largest change of any joint between neighbouring samples
#: [rad]. With samples 5 mm / 0.05 rad apart a continuous branch moves a few hundredths of a
#: radian per sample; a branch switch (elbow or wrist flip) moves one or more joints by ~1-3 rad.
DEFAULT_JUMP_THRESHOLD = 0.5

#: Rungs per batch when computing edge costs (bounds memory at (chunk, C, C, 6) floats).
_CHUNK = 1024

#: Largest number of edges (chunk * C * C) computed at once: a wide ladder (a redundancy's
#: values times the branch slots) takes fewer rungs per batch, so memory stays bounded (about
#: ten float arrays of this size, 40 MB each).
_CHUNK_EDGES = 5_000_000


class SelectionError(PlanningError):
    """No continuous, in-limit candidate sequence exists; carries the failing sample.

    The subclass says why: :class:`NoSolution`, :class:`OutsideLimits`, :class:`JointJump`
    (:class:`SingularJump` when the jump is at a singularity).

    Attributes:
        sample: The first sample (rung) that cannot be reached.
        detail: A sentence with the numbers.
    """

    def __init__(self, sample: int, detail: str, *, reason: str) -> None:
        self.sample, self.detail = sample, detail
        super().__init__(f"sample {sample}: {detail}", reason=reason)


class NoSolution(SelectionError):
    """The IK found no solution at the sample."""

    def __init__(self, sample: int, detail: str) -> None:
        super().__init__(sample, detail, reason="no_solution")


class OutsideLimits(SelectionError):
    """The IK found solutions at the sample, none within the joint limits."""

    def __init__(self, sample: int, detail: str) -> None:
        super().__init__(sample, detail, reason="outside_limits")


class JointJump(SelectionError):
    """Every way to the sample makes a joint step beyond its jump threshold.

    Attributes:
        joint: The joint (0-based) whose step is the largest.
        jump: The smallest achievable largest joint step at that sample [rad].
        threshold: The jump threshold of that joint [rad].
    """

    def __init__(self, sample: int, detail: str, *, joint: int, jump: float, threshold: float,
                 reason: str = "jump") -> None:  # fmt: skip
        self.joint, self.jump, self.threshold = joint, jump, threshold
        super().__init__(sample, detail, reason=reason)


class ValueJump(SelectionError):
    """Every way to the sample changes the redundancy value by more than allowed (the
    joints could follow, the redundancy may not).

    Attributes:
        change: The smallest achievable change of the value at that sample (its unit).
        max_change: The largest change allowed between neighbouring samples.
    """

    def __init__(self, sample: int, detail: str, *, change: float, max_change: float) -> None:
        self.change, self.max_change = change, max_change
        super().__init__(sample, detail, reason="jump")


@dataclass(frozen=True)
class ValueStep:
    """How far a redundancy value may change between neighbouring samples.

    Attributes:
        max_change: The largest change of :attr:`Ladder.value` between neighbouring rungs
            (the value's unit, e.g. [rad]), > 0.
        period: The value's period (2*pi for an angle), or None for a value that does not
            wrap; the change is then measured the short way round.
    """

    max_change: float
    period: float | None = None

    def change(self, a: FloatArray, b: FloatArray) -> FloatArray:
        """|b - a|, the short way round when the value is periodic (broadcasting)."""
        d = np.abs(b - a)
        if self.period is not None:
            d = np.mod(d, self.period)
            d = np.minimum(d, self.period - d)
        return d

    def allowed(self, a: FloatArray, b: FloatArray) -> NDArray[np.bool_]:
        """Whether the step from a to b is within :attr:`max_change` (1e-9 relative slack for
        the rounding of grid values)."""
        with np.errstate(invalid="ignore"):
            return self.change(a, b) <= self.max_change * (1.0 + 1e-9)


class SingularJump(JointJump):
    """A joint jump where the path passes a singularity (a joint is free there).

    Attributes:
        singular: The names of the singularities there ("shoulder, elbow", ...).
    """

    def __init__(self, sample: int, detail: str, *, joint: int, jump: float, threshold: float,
                 singular: str) -> None:  # fmt: skip
        self.singular = singular
        super().__init__(sample, detail, joint=joint, jump=jump, threshold=threshold,
                         reason="singular")  # fmt: skip


@dataclass(frozen=True)
class Selection:
    """One candidate per rung.

    Attributes:
        choice: Candidate index per rung, shape (n,) (int).
        q: Chosen joint path, shape (n, 6) [rad].
        slot: IK branch slot per rung, shape (n,) (int).
        cost: Total step cost (the anchor step included when a start was given).
        max_step: Largest |dq_j| between neighbouring rungs per joint, shape (6,) [rad].
        jumps: Number of steps where some joint moves more than the jump threshold (0 for DP).
    """

    choice: NDArray[np.int64]
    q: FloatArray
    slot: NDArray[np.int64]
    cost: float
    max_step: FloatArray
    jumps: int

def _thresholds(jump_threshold: float | ArrayLike) -> FloatArray:
    thr = np.broadcast_to(np.asarray(jump_threshold, dtype=np.float64), (6,)).copy()
    if not np.all(thr > 0):
        raise ValueError("jump_threshold must be > 0")
    return thr


def _edges(
    ladder: Ladder,
    k0: int,
    k1: int,
    v_max: FloatArray,
    thr: FloatArray,
    cost: str,
    weights: ArrayLike | None,
    value_step: ValueStep | None = None,
) -> FloatArray:
    """Edge costs from rung k to k + 1 for k in [k0, k1), shape (k1 - k0, C, C); inf = no edge.

    With ``value_step`` (and a ladder with values), an edge whose redundancy value changes by
    more than it allows is no edge either.
    """
    a = ladder.q[k0:k1]
    b = ladder.q[k0 + 1 : k1 + 1]
    with np.errstate(invalid="ignore"):
        # Per joint j: |dq_j| of every pair (k, C_prev, C_next) from two contiguous columns.
        d = [np.abs(b[:, None, :, j] - a[:, :, None, j]) for j in range(6)]
        bad = d[0] > thr[0]
        for j in range(1, 6):
            bad |= d[j] > thr[j]
        e = joint_cost(d, v_max, weights, cost)
        bad |= np.isnan(e)
    if value_step is not None and ladder.value is not None:
        va, vb = ladder.value[k0:k1], ladder.value[k0 + 1 : k1 + 1]
        bad |= ~value_step.allowed(va[:, :, None], vb[:, None, :])
    e[bad] = np.inf
    return e


def _diagnose(
    ladder: Ladder,
    k: int,
    reachable: NDArray[np.bool_],
    thr: FloatArray,
    prev_q: FloatArray | None = None,
    value_step: ValueStep | None = None,
) -> SelectionError:
    """Explain why rung k cannot be reached from the reachable candidates of rung k - 1."""
    if not ladder.valid[k].any():
        if ladder.n_exist[k] == 0:
            why = ladder.reasons[k] or "the IK found no solution"
            return NoSolution(k, f"no IK solution ({why})")
        return OutsideLimits(
            k, f"{int(ladder.n_exist[k])} IK solution(s), none within the joint limits"
        )
    a = ladder.q[k - 1][reachable] if prev_q is None else prev_q[None]
    b = ladder.q[k][ladder.valid[k]]
    dq = np.abs(b[None, :, :] - a[:, None, :])  # (A, B, 6)
    ratio = (dq / thr).max(axis=-1)
    if value_step is not None and ladder.value is not None and prev_q is None:
        va = ladder.value[k - 1][reachable]
        vb = ladder.value[k][ladder.valid[k]]
        ok = value_step.allowed(va[:, None], vb[None, :])
        joints_ok = ratio <= 1.0
        if not (ok & joints_ok).any() and joints_ok.any():
            # The joints could make the step, the redundancy value may not.
            change = np.where(joints_ok, value_step.change(va[:, None], vb[None, :]), np.inf)
            least = float(change.min())
            return ValueJump(
                k,
                f"the redundancy value would change by {least:.4g} between samples {k - 1} "
                f"and {k} (at most {value_step.max_change:.4g})",
                change=least,
                max_change=value_step.max_change,
            )
        ratio = np.where(ok, ratio, np.inf) if ok.any() else ratio
    ia, ib = np.unravel_index(int(np.argmin(ratio)), ratio.shape)
    joint = int(np.argmax(dq[ia, ib] / thr))
    jump = float(dq[ia, ib, joint])
    bits = int(np.bitwise_or.reduce(ladder.singular[max(k - 1, 0) : k + 1].reshape(-1)))
    detail = (
        f"joint {joint + 1} would jump by {jump:.3f} rad between samples {k - 1} and {k} "
        f"(threshold {thr[joint]:.3f} rad)"
    )
    if bits:
        names = ", ".join(v for b_, v in SINGULAR_NAMES.items() if bits & b_)
        return SingularJump(
            k,
            f"only through a singularity ({names}): {detail}",
            joint=joint,
            jump=jump,
            threshold=float(thr[joint]),
            singular=names,
        )
    return JointJump(k, detail, joint=joint, jump=jump, threshold=float(thr[joint]))


def _finish(
    ladder: Ladder,
    choice: NDArray[np.int64],
    v_max: FloatArray,
    thr: FloatArray,
    start: FloatArray | None,
    cost: str,
    weights: ArrayLike | None,
) -> Selection:
    n = len(ladder)
    q = ladder.q[np.arange(n), choice]
    steps = np.abs(np.diff(q, axis=0))
    return Selection(
        choice=choice.astype(np.int64),
        q=q,
        slot=ladder.slot[np.arange(n), choice],
        cost=path_cost(q, v_max, start=start, cost=cost, weights=weights),
        max_step=steps.max(axis=0) if n > 1 else np.zeros(6),
        jumps=int(np.any(steps > thr, axis=1).sum()),
    )


def select_dp(
    ladder: Ladder,
    v_max: ArrayLike,
    *,
    start: ArrayLike | None = None,
    jump_threshold: float | ArrayLike = DEFAULT_JUMP_THRESHOLD,
    cost: str = "time",
    weights: ArrayLike | None = None,
    start_weight: float = 1.0,
    value_step: ValueStep | None = None,
    deadline_check: Callable[[], None] | None = None,
) -> Selection:
    """Globally cheapest continuous candidate sequence (dynamic programming over the ladder).

    Args:
        ladder: Candidates per sample (see :func:`expand_candidates`).
        v_max: Velocity limits, shape (6,) [rad/s], for the "time" cost.
        start: Anchor configuration, shape (6,) [rad], or None. The first rung then costs the
            step from the start (no jump threshold: an approach move joins them), so a candidate
            equal to the start is preferred.
        jump_threshold: Largest allowed |dq_j| between neighbouring samples [rad], scalar or
            shape (6,).
        cost: One of :data:`COSTS` (see :func:`step_cost`).
        weights: Per-joint weights of "l2", shape (6,).
        start_weight: Weight of the anchor step against the path steps.
        value_step: For a ladder over a redundancy's values (:attr:`Ladder.value`), how far
            the value may change between neighbouring rungs; None: no such constraint.
        deadline_check: Called between the chunks of rungs (not before the first); raises
            when the deadline has passed (the error goes through to the caller).

    Returns:
        The selection; ``jumps`` is 0.

    Raises:
        SelectionError: at the first sample no continuous in-limit sequence reaches, with the
            reason (no IK solution, none within limits, a joint jump and its size, only
            through a singularity, or a redundancy value that would change too much).
    """
    vm = np.asarray(v_max, dtype=np.float64)
    thr = _thresholds(jump_threshold)
    n, C = ladder.valid.shape
    st = None if start is None else np.asarray(start, dtype=np.float64)
    if st is not None:
        with np.errstate(invalid="ignore"):
            acc = start_weight * step_cost(ladder.q[0] - st, vm, cost=cost, weights=weights)
        acc = np.where(ladder.valid[0], acc, np.inf)
    else:
        acc = np.where(ladder.valid[0], 0.0, np.inf)
    if not np.isfinite(acc).any():
        raise _diagnose(ladder, 0, np.zeros(0, bool), thr)
    back = np.empty((max(n - 1, 0), C), dtype=np.int64)
    cols = np.arange(C)
    chunk = max(1, min(_CHUNK, _CHUNK_EDGES // (C * C)))
    for k0 in range(0, n - 1, chunk):
        if k0 and deadline_check is not None:
            deadline_check()
        k1 = min(k0 + chunk, n - 1)
        E = _edges(ladder, k0, k1, vm, thr, cost, weights, value_step)
        for i in range(k1 - k0):
            tot = acc[:, None] + E[i]
            b = np.argmin(tot, axis=0)
            new = tot[b, cols]
            if not np.isfinite(new).any():
                raise _diagnose(ladder, k0 + i + 1, np.isfinite(acc), thr,
                                value_step=value_step)  # fmt: skip
            back[k0 + i] = b
            acc = new
    choice = np.empty(n, dtype=np.int64)
    choice[-1] = int(np.argmin(acc))
    for k in range(n - 2, -1, -1):
        choice[k] = back[k, choice[k + 1]]
    return _finish(ladder, choice, vm, thr, st, cost, weights)


def select_greedy(
    ladder: Ladder,
    v_max: ArrayLike,
    *,
    start: ArrayLike | None = None,
    jump_threshold: float | ArrayLike = DEFAULT_JUMP_THRESHOLD,
    cost: str = "time",
    weights: ArrayLike | None = None,
    allow_jumps: bool = True,
) -> Selection:
    """Nearest-branch selection: at each sample the cheapest step from the previous choice.

    For comparison only (MoveIt's computeCartesianPath seeds each IK with the previous state).
    Without a start the first rung takes its first valid candidate.

    Args:
        ladder, v_max, start, jump_threshold, cost, weights: As for :func:`select_dp`.
        allow_jumps: Take the nearest candidate even beyond the threshold and count the jump
            (the benchmark's view); False raises instead.

    Raises:
        SelectionError: a rung without candidates, or (``allow_jumps=False``) a jump.
    """
    vm = np.asarray(v_max, dtype=np.float64)
    thr = _thresholds(jump_threshold)
    n = len(ladder)
    st = None if start is None else np.asarray(start, dtype=np.float64)
    choice = np.empty(n, dtype=np.int64)
    prev = st
    for k in range(n):
        ok = ladder.valid[k]
        if not ok.any():
            raise _diagnose(ladder, k, np.zeros(0, bool), thr)
        if prev is None:
            c = int(np.argmax(ok))
        else:
            with np.errstate(invalid="ignore"):
                e = step_cost(ladder.q[k] - prev, vm, cost=cost, weights=weights)
            e = np.where(ok, e, np.inf)
            c = int(np.argmin(e))
            if k > 0 and not allow_jumps and np.any(np.abs(ladder.q[k, c] - prev) > thr):
                raise _diagnose(ladder, k, np.ones(1, bool), thr, prev_q=prev)
        choice[k] = c
        prev = ladder.q[k, c]
    return _finish(ladder, choice, vm, thr, st, cost, weights)
