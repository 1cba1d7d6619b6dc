"""The IK result: fixed branch slots per pose, so that a slot means the same arm configuration."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Number of branch slots per pose: 2 elbow points x 2 shoulder flips x 2 elbow-axis flips.
N_SLOTS = 8

#: Singularity flag bits (``IKResult.singular``), with the joints they couple.
SHOULDER = 1  #: axes 1 and 3 collinear (q2 = 0 or pi on the paper arm): q1 and q3 coupled.
ELBOW = 2  #: axes 3 and 5 collinear (q4 = 0, arm stretched): q3 and q5 coupled.
WRIST = 4  #: the two elbow points merge (q5 = +-pi/2): the elbow slots coincide.
SINGULAR_NAMES = {SHOULDER: "shoulder", ELBOW: "elbow", WRIST: "wrist"}
COUPLED_JOINTS = {SHOULDER: (1, 3), ELBOW: (3, 5), WRIST: ()}


def slot_name(slot: int) -> str:
    """A readable name of a slot, e.g. ``"elbow0-shoulder1-flip0"``."""
    return f"elbow{slot >> 2 & 1}-shoulder{slot >> 1 & 1}-flip{slot & 1}"


@dataclass(frozen=True)
class IKResult:
    """All IK solutions of one pose (arrays without the leading n) or a batch of n poses.

    Attributes:
        q: Joint vector of each slot, shape ([n,] 8, 6) [rad]; NaN where the slot is empty.
        exists: Whether the slot holds an exact solution, shape ([n,] 8).
        within_limits: Whether it also lies within the joint limits, shape ([n,] 8).
        position_error: FK position error of each solution, shape ([n,] 8) [m]; NaN if empty.
        orientation_error: FK orientation error, shape ([n,] 8) [rad]; NaN if empty.
        singular: Bit set of SHOULDER, ELBOW, WRIST per slot, shape ([n,] 8) (int).
        reason: Per pose, why there is no solution, or why a branch is missing ("" when all
            are there, or for the paper's method, which fills what it accepts): shape ([n],)
            like the arrays, a str for one pose and an object array of n str for a batch.
        method: The solver that produced it.
        q1_estimates: HIIKA's level-1 estimates of joint 1 per pose, shape ([n,] k) [rad]
            (empty for other methods).
    """

    q: FloatArray
    exists: NDArray[np.bool_]
    within_limits: NDArray[np.bool_]
    position_error: FloatArray
    orientation_error: FloatArray
    singular: NDArray[np.int64]
    reason: str | NDArray[np.object_]
    method: str
    q1_estimates: FloatArray

    @property
    def batched(self) -> bool:
        """True for a batch result (arrays with a leading n)."""
        return self.q.ndim == 3

    @property
    def n_solutions(self) -> NDArray[np.int64] | int:
        """Number of existing slots, per pose for a batch."""
        n = self.exists.sum(axis=-1)
        return n if self.batched else int(n)

    def solutions(self, index: int | None = None, *, within_limits: bool = False) -> FloatArray:
        """The existing solutions of one pose as rows, shape (k, 6) [rad].

        Args:
            index: Pose index for a batch result (must be None for a single-pose result).
            within_limits: Keep only solutions within the joint limits.
        """
        if self.batched:
            if index is None:
                raise ValueError("index is required for a batch result")
            q, ok, lim = self.q[index], self.exists[index], self.within_limits[index]
        else:
            q, ok, lim = self.q, self.exists, self.within_limits
        mask = ok & lim if within_limits else ok
        return q[mask]

    def __getitem__(self, index: int) -> IKResult:
        """The single-pose result of pose ``index`` of a batch."""
        if not self.batched:
            raise TypeError("a single-pose result cannot be indexed")
        return IKResult(
            q=self.q[index],
            exists=self.exists[index],
            within_limits=self.within_limits[index],
            position_error=self.position_error[index],
            orientation_error=self.orientation_error[index],
            singular=self.singular[index],
            reason=str(self.reason[index]),
            method=self.method,
            q1_estimates=self.q1_estimates[index],
        )

    def __len__(self) -> int:
        """Number of poses (1 for a single-pose result)."""
        return self.q.shape[0] if self.batched else 1
