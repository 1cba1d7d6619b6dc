"""The precision promise: the tool stays within ``precision`` of the Cartesian path.

Two checks keep it, each bisecting the path where it fails:

1. Before timing, MoveIt's 2024 precision check (:func:`refine`): the FK of each step's
   joint-space midpoint (and of the timing stage's spline midpoint) against the Cartesian
   midpoint; a step off by more than the precision is bisected (the Cartesian midpoint inserted
   and solved) and the branch selection run again, at most :data:`MAX_BISECTIONS` rounds.
2. After timing, :func:`deviation`: the FK of the trajectory's samples against the path. The
   deviation found there is the one the diagnostics report; where it exceeds the precision,
   :func:`bisect` splits the steps it lies on before the path is timed again.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NoReturn

import numpy as np
from numpy.typing import NDArray

from hiika import Robot, forward_kinematics

from .budget import admit_bisection, budget_of
from .ik_along_path import PathIK, select_branches, where_on_path
from .path import SampledPath, deviation_from_path, insert_midpoints, midpoint_deviation
from .selection import Selection
from .types import Discontinuity, FloatArray, Limits, PlanOptions, check_deadline

#: Rounds of the precision check's bisection; each round halves the offending steps, so a step
#: can shrink to 1/64 of the sampling step before the plan gives up.
MAX_BISECTIONS = 6


@dataclass(frozen=True)
class SolvedPath:
    """The sampled path, its IK, the selected branch per sample and what bisection inserted.

    Attributes:
        path: The Cartesian samples.
        ik: The IK results of every sample.
        selection: The selected candidate per sample (``selection.q``: (n, 6) [rad]).
        bisected: Which samples the precision checks inserted, shape (n,) (bool).
    """

    path: SampledPath
    ik: PathIK
    selection: Selection
    bisected: NDArray[np.bool_]

    @classmethod
    def unrefined(cls, path: SampledPath, ik: PathIK, selection: Selection) -> SolvedPath:
        """The path as sampled, nothing inserted."""
        return cls(path, ik, selection, np.zeros(len(path), dtype=bool))

    @property
    def exact(self) -> NDArray[np.bool_]:
        """The samples the timed path must pass, shape (n,): request waypoints and bisections.

        The other samples (sampling steps) only need it within the precision: passing them all
        forces sharp, ringing corners on a densely sampled polygon.
        """
        exact = self.bisected.copy()
        exact[self.path.waypoint_samples] = True
        return exact


def refine(robot: Robot, solved: SolvedPath, limits: Limits, start: FloatArray | None,
           o: PlanOptions) -> SolvedPath:  # fmt: skip
    """MoveIt's precision check: bisects the steps whose midpoints stray, selects again.

    Raises:
        Discontinuity: a step still beyond the precision after :data:`MAX_BISECTIONS` rounds.
        UnreachableWaypoint, Discontinuity: from the selection on the bisected path.
    """
    for round_ in range(MAX_BISECTIONS + 1):
        dp, dr = midpoint_deviation(robot, solved.selection.q, solved.path.poses,
                                    roll=solved.path.roll)  # fmt: skip
        check_deadline(o.deadline, "precision")
        bad = np.flatnonzero((dp > o.precision) | (dr > o.precision_rotation))
        if bad.size == 0:
            break
        if round_ == MAX_BISECTIONS:
            k = int(bad[np.argmax(dp[bad] / o.precision + dr[bad] / o.precision_rotation)])
            r, where = where_on_path(solved.path, k + 1)
            raise Discontinuity(
                r,
                f"the joint path leaves the Cartesian path by {dp[k]:.3g} m / {dr[k]:.3g} rad "
                f"{where} even after {MAX_BISECTIONS} bisections (precision {o.precision:g} m / "
                f"{o.precision_rotation:g} rad): a branch change or a singularity",
            )
        solved = bisect(robot, solved, bad, limits, start, o)
    return solved


def bisect(robot: Robot, solved: SolvedPath, steps: NDArray[np.int64], limits: Limits,
           start: FloatArray | None, o: PlanOptions) -> SolvedPath:  # fmt: skip
    """Inserts the Cartesian midpoint of the given path steps, solves it, selects again.

    Each midpoint is solved seeded by the joint-space midpoint of its step's selection.

    Raises:
        BudgetExceeded: the path would hold more samples than the options' budget allows
            (at ``("interpolation", "precision")``), before any is inserted.
    """
    admit_bisection(len(solved.path), int(np.size(steps)), o, budget_of(o))
    path, old_to_new = insert_midpoints(solved.path, steps)
    inserted = np.setdiff1d(np.arange(len(path)), old_to_new)
    bisected = np.zeros(len(path), dtype=bool)
    bisected[old_to_new], bisected[inserted] = solved.bisected, True
    q = solved.selection.q
    seed = 0.5 * (q[steps] + q[steps + 1])
    new = PathIK.solve(robot, path.targets[inserted], o.ik_method, seed=seed, deadline=o.deadline)
    ik = solved.ik.inserted(old_to_new, new)
    check_deadline(o.deadline, "ik")
    selection = select_branches(ik, limits, start, o, path)
    check_deadline(o.deadline, "selection")
    return SolvedPath(path, ik, selection, bisected)


@dataclass(frozen=True)
class Deviation:
    """How far the FK of a trajectory's samples on the path lies from the Cartesian path.

    Attributes:
        position: Distance of each sample's tool from its path step [m], shape (k,).
        rotation: Orientation distance from the slerp at the same fraction [rad], (k,).
        step: The path step (joining samples j and j + 1) each sample lies on, shape (k,).
    """

    position: FloatArray
    rotation: FloatArray
    step: NDArray[np.int64]

    @classmethod
    def none(cls) -> Deviation:
        """No sample on the path (a plan that is only an approach move)."""
        return cls(np.zeros(0), np.zeros(0), np.zeros(0, dtype=np.int64))

    @property
    def max_position(self) -> float:
        """The largest position deviation [m] (0 without samples)."""
        return float(self.position.max()) if self.position.size else 0.0

    @property
    def max_rotation(self) -> float:
        """The largest orientation deviation [rad] (0 without samples)."""
        return float(self.rotation.max()) if self.rotation.size else 0.0

    def beyond(self, o: PlanOptions) -> NDArray[np.bool_]:
        """Which samples exceed the precision, shape (k,)."""
        return (self.position > o.precision) | (self.rotation > o.precision_rotation)


def deviation(robot: Robot, path: SampledPath, times: FloatArray, positions: FloatArray,
              step_times: FloatArray) -> Deviation:  # fmt: skip
    """The deviation of samples from the path.

    Args:
        robot: The arm.
        path: The Cartesian samples.
        times: Sample times, shape (k,) [s].
        positions: Joint positions at those times, shape (k, 6) [rad].
        step_times: When the trajectory passes each path sample, shape (n,) [s]; a sample
            between two of them lies on that step.
    """
    seg = np.clip(np.searchsorted(step_times, times, side="right") - 1, 0, len(path) - 2)
    dp, dr = deviation_from_path(path.poses, forward_kinematics(robot, positions), seg,
                                 roll=path.roll)  # fmt: skip
    return Deviation(dp, dr, seg)


def raise_off_path(solved: SolvedPath, off: Deviation, o: PlanOptions) -> NoReturn:
    """Raises Discontinuity at the sample that leaves the precision the most.

    Raises:
        Discontinuity: always, naming the request waypoint after that sample's step.
    """
    ratio = off.position / o.precision + off.rotation / o.precision_rotation
    i = int(np.argmax(ratio))
    r, where = where_on_path(solved.path, int(off.step[i]) + 1)
    raise Discontinuity(
        r,
        f"the timed joint path leaves the Cartesian path by {off.position[i]:.3g} m / "
        f"{off.rotation[i]:.3g} rad {where} even after {MAX_BISECTIONS} bisections (precision "
        f"{o.precision:g} m / {o.precision_rotation:g} rad)",
    )
