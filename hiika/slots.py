"""Branch slots: which of the 8 fixed slots each candidate solution goes to.

Slot ``4 e + 2 s + f``: ``e`` which of the two elbow points (the sign of its position along the
line of elbow points), ``s`` the shoulder flip (see :func:`slot_signs`), ``f`` the elbow-axis
flip (the column of :mod:`hiika.completion`). A slot means the same arm
configuration from pose to pose. :func:`scatter` places a batch's candidates
(:func:`place` settles two aimed at one slot); :mod:`hiika.assembly` verifies them and builds
the result.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .completion import Candidates
from .elementary import helper, kernel, wrapped_gap
from .level2 import elbow_point
from .result import N_SLOTS, SHOULDER, WRIST
from .robot import Robot
from .subproblems import rot_about
from .targets import Targets

FloatArray = NDArray[np.float64]


def slot_signs(
    robot: Robot, tg: Targets, idx: NDArray[np.int64], q1: FloatArray, q2: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The elbow point and the signs that choose the slot of each (q1, q2) candidate.

    Args:
        robot: The arm.
        tg: Targets of the batch.
        idx: Pose of each candidate, (k,).
        q1, q2: Joints 1 and 2, (k,) [rad].

    Returns:
        ``(E, t, gamma)``: E - O (k, 3) [m]; t, the signed position of E along its line (k,)
        [m] (>= 0 is elbow slot 0); gamma, the out-of-plane component of R2 p in the shoulder
        subproblem (k,) (>= 0 is shoulder slot 0). See :func:`slot_signs_one`.
    """
    return slot_signs_batch(robot.constants, np.ascontiguousarray(tg.line_dir),
                            np.ascontiguousarray(idx, dtype=np.int64),
                            np.ascontiguousarray(q1, dtype=np.float64),
                            np.ascontiguousarray(q2, dtype=np.float64))


@helper
def slot_signs_one(arm, ld, c1, s1, c2, s2):
    """E - O (three components), t and gamma of one candidate (see :func:`slot_signs`).

    ``arm`` is the arm's record, ``ld`` (3,) the pose's line of elbow points, c1 ... s2 the
    cosines and sines of q1 and q2.
    """
    pel, n01 = arm.pel, arm.n01
    e0, e1, e2 = elbow_point(arm, c1, s1, c2, s2)
    t = e0 * ld[0] + e1 * ld[1] + e2 * ld[2]
    b0, b1, b2 = rot_about(arm.hs, arm.ax, 1, c2, s2, pel[0], pel[1], pel[2])
    return e0, e1, e2, t, b0 * n01[0] + b1 * n01[1] + b2 * n01[2]


@kernel
def slot_signs_batch(K, line_dir, idx, q1, q2):
    """:func:`slot_signs_one` for each candidate: ``(E (k, 3), t (k,), gamma (k,))``."""
    arm = K[0]
    k = idx.shape[0]
    E = np.empty((k, 3))
    t = np.empty(k)
    gam = np.empty(k)
    for i in range(k):
        c1, s1, c2, s2 = math.cos(q1[i]), math.sin(q1[i]), math.cos(q2[i]), math.sin(q2[i])
        E[i, 0], E[i, 1], E[i, 2], t[i], gam[i] = slot_signs_one(arm, line_dir[idx[i]], c1, s1,
                                                                 c2, s2)
    return E, t, gam


def place(
    cand: Candidates, base: NDArray[np.int64], n: int, flip_first: NDArray[np.int64],
    rank: NDArray[np.int64] | None = None,
) -> NDArray[np.int64]:
    """Final slot key per candidate, or -1 to drop it.

    The first candidate aimed at a slot takes it. A later one that is the same configuration is
    dropped (a root found twice); a different one goes to the partner slot across the bit its
    sign was least sure of (``flip_first``: 4 for the elbow point, 2 for the shoulder), then
    across the other: where two branches nearly coincide, the sign that tells them apart is lost
    in rounding.

    ``rank`` (None: all 0): candidates of a lower rank are placed first, all three attempts,
    before any of a higher rank aims at a slot, so that an exact root moved across a bit wins
    its slot against a mere start for the refinement that aims at it directly.
    """
    out = np.full(base.shape, -1, dtype=np.int64)
    taken = np.full((n, N_SLOTS), -1, dtype=np.int64)
    if rank is None or not rank.any():  # the usual case: one rank
        _place_rank(cand, base, flip_first, base >= 0, out, taken)
        return out
    for r in np.unique(rank):
        _place_rank(cand, base, flip_first, (base >= 0) & (rank == r), out, taken)
    return out


def _place_rank(
    cand: Candidates, base: NDArray[np.int64], flip_first: NDArray[np.int64],
    mine: NDArray[np.bool_], out: NDArray[np.int64], taken: NDArray[np.int64],
) -> None:
    """The three attempts of :func:`place` for the candidates ``mine``, into out and taken."""
    for attempt in range(3):
        todo = np.nonzero((out < 0) & mine & (base >= 0))[0]
        if todo.size == 0:  # the usual case after the first attempt: every candidate placed
            break
        if attempt == 0:
            target = base[todo]
        else:
            occ = taken[cand.idx[todo], base[todo]]
            same = wrapped_gap(cand.q[todo, 0], cand.q[occ, 0]) < 1e-11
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


def scatter(
    cand: Candidates, e_bit: NDArray[np.int64], s_bit: NDArray[np.int64], n: int,
    only_col: NDArray[np.int64] | None, flip_first: NDArray[np.int64] | None,
    rank: NDArray[np.int64] | None = None,
) -> tuple[FloatArray, NDArray[np.int64], NDArray[np.bool_]]:
    """The candidates placed in their slots: ``(q (n, 8, 6), flags (n, 8), filled (n, 8))``.

    See :func:`hiika.assembly.assemble` for the arguments. Where the two elbow points (or the two
    shoulder branches) coincide, the partner slot gets the same configuration rather than stay
    empty.
    """
    q = np.full((n, N_SLOTS, 6), np.nan)
    flags = np.zeros((n, N_SLOTS), dtype=np.int64)
    filled = np.zeros((n, N_SLOTS), dtype=bool)
    extra = 0 if only_col is None else only_col
    if flip_first is None:
        flip_first = np.full(cand.idx.shape, 4, dtype=np.int64)
    base = place(cand, np.where(cand.ok, 4 * e_bit + 2 * s_bit + extra, -1), n, flip_first,
                 rank)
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
    for bit, flag in ((4, WRIST), (2, SHOULDER)):
        if not (flags & flag).any():  # the usual case: nothing to copy
            continue
        for s in range(N_SLOTS):
            partner = s ^ bit
            copy = ~filled[:, s] & filled[:, partner] & ((flags[:, partner] & flag) > 0)
            q[copy, s] = q[copy, partner]
            flags[copy, s] = flags[copy, partner]
            filled[copy, s] = True
    return q, flags, filled
