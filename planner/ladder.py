"""The candidate ladder of branch selection: per path sample, every in-limit IK solution and its
2*pi copies, padded to a fixed width (Descartes' ladder graph, whose rungs are the samples).

Pure functions on arrays, no robot needed; :mod:`planner.selection` picks one candidate per rung.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .types import FloatArray

TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class Ladder:
    """Candidate joint vectors per path sample, padded to a fixed width C.

    Attributes:
        q: Candidates, shape (n, C, 6) [rad]; NaN where invalid.
        valid: Whether a candidate exists within the limits, shape (n, C).
        slot: IK branch slot each candidate comes from, shape (n, C) (int, -1 where invalid).
        singular: Singularity bits of the candidate's solution, shape (n, C) (int).
        n_exist: Exact IK solutions per sample before the limit filter, shape (n,) (int).
        n_within: Solutions per sample within the limits, shape (n,) (int).
        reasons: Per sample, the IK's reason when it found no solution ("" otherwise).
        value: Where the path has a redundancy (:mod:`planner.redundancy`), the value of the
            redundancy parameter each candidate was solved at, shape (n, C) (its unit, e.g.
            [rad]; NaN where invalid); None for a path without one.
        value_index: The index of that value in the sample's grid of values, shape (n, C)
            (int, -1 where invalid); None without a redundancy.
    """

    q: FloatArray
    valid: NDArray[np.bool_]
    slot: NDArray[np.int64]
    singular: NDArray[np.int64]
    n_exist: NDArray[np.int64]
    n_within: NDArray[np.int64]
    reasons: tuple[str, ...]
    value: FloatArray | None = None
    value_index: NDArray[np.int64] | None = None

    def __len__(self) -> int:
        """Number of rungs n."""
        return int(self.q.shape[0])


def compact(ladder: Ladder) -> Ladder:
    """The same candidates, the valid ones first in each rung, padded to the widest rung.

    A ladder over many redundancy values is mostly empty (most values and slots have no
    in-limit solution); the DP's edge cost is quadratic in the width, so it runs on this.
    The order of the valid candidates within a rung is kept.
    """
    n, C = ladder.valid.shape
    width = max(int(ladder.valid.sum(axis=1).max()) if n else 0, 1)
    order = np.argsort(~ladder.valid, axis=1, kind="stable")[:, :width]  # (n, width)

    def take(a: NDArray[Any]) -> NDArray[Any]:
        idx = order.reshape(order.shape + (1,) * (a.ndim - 2))
        return np.take_along_axis(a, idx, axis=1)

    valid = take(ladder.valid)
    return Ladder(
        q=take(ladder.q),
        valid=valid,
        slot=np.where(valid, take(ladder.slot), -1),
        singular=np.where(valid, take(ladder.singular), 0),
        n_exist=ladder.n_exist,
        n_within=ladder.n_within,
        reasons=ladder.reasons,
        value=None if ladder.value is None else np.where(valid, take(ladder.value), np.nan),
        value_index=None if ladder.value_index is None
        else np.where(valid, take(ladder.value_index), -1),
    )


def expand_candidates(
    q: ArrayLike,
    exists: ArrayLike,
    within_limits: ArrayLike,
    q_min: ArrayLike,
    q_max: ArrayLike,
    *,
    singular: ArrayLike | None = None,
    reasons: tuple[str, ...] | None = None,
    tol: float = 1e-9,
) -> Ladder:
    """Build the ladder: every in-limit IK solution per sample plus its 2*pi copies.

    Args:
        q: IK solutions per sample and slot, shape (n, S, 6) [rad]; NaN for empty slots.
        exists: Slot holds an exact solution, shape (n, S).
        within_limits: The solution lies within the limits, shape (n, S).
        q_min, q_max: Joint position limits, shape (6,) [rad]. A solution outside them is
            dropped even if ``within_limits`` says otherwise (narrower request limits).
        singular: Singularity bits per slot, shape (n, S) (int), or None.
        reasons: The IK's reason per sample, or None.
        tol: Slack on the position limits [rad].

    Returns:
        The ladder with C = S * P candidates per rung, P the number of 2*pi offset combinations
        of the joints whose range exceeds 2*pi (P = 1 when none does). Candidate ``c`` comes from
        slot ``c // P``.
    """
    Q = np.asarray(q, dtype=np.float64)
    n, S, _ = Q.shape
    ex = np.asarray(exists, dtype=bool)
    ok = ex & np.asarray(within_limits, dtype=bool)
    lo = np.asarray(q_min, dtype=np.float64)
    hi = np.asarray(q_max, dtype=np.float64)
    sing = np.zeros((n, S), np.int64) if singular is None else np.asarray(singular, np.int64)
    wide = np.flatnonzero(hi - lo > TWO_PI)
    copies = [int(np.floor((hi[j] - lo[j]) / TWO_PI)) + 1 for j in wide]
    # Offsets (P, 6) in turns: the Cartesian product over the wide joints.
    grids = np.meshgrid(*[np.arange(c) for c in copies], indexing="ij") if wide.size else []
    P = int(np.prod(copies)) if wide.size else 1
    turns = np.zeros((P, 6))
    for j, g in zip(wide, grids, strict=True):
        turns[:, j] = g.reshape(-1)
    base = np.where(ok[..., None], Q, np.nan)
    if wide.size:
        # The lowest 2*pi-equivalent within the limits, then whole turns upwards from it.
        base[..., wide] = lo[wide] + np.mod(base[..., wide] - lo[wide], TWO_PI)
    cand = base[:, :, None, :] + TWO_PI * turns[None, None, :, :]  # (n, S, P, 6)
    inside = np.all((cand >= lo - tol) & (cand <= hi + tol), axis=-1)
    valid = ok[:, :, None] & inside
    C = S * P
    cand = np.where(valid[..., None], cand, np.nan).reshape(n, C, 6)
    slot = np.where(valid, np.arange(S)[None, :, None], -1).reshape(n, C)
    sing_c = np.broadcast_to(sing[:, :, None], (n, S, P)).reshape(n, C)
    n_within = valid.any(axis=2).sum(axis=1)
    valid = valid.reshape(n, C)
    return Ladder(
        q=cand,
        valid=valid,
        slot=slot.astype(np.int64),
        singular=np.where(valid, sing_c, 0).astype(np.int64),
        n_exist=ex.sum(axis=1).astype(np.int64),
        n_within=n_within.astype(np.int64),
        reasons=tuple(reasons) if reasons is not None else ("",) * n,
    )
