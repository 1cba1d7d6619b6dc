"""What a plan reports besides its samples: utilisation of each limit, the deviation from the
path, the duration against TOPP-RA's, and warnings of samples near a singularity."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from functools import partial

import numpy as np
from numpy.typing import NDArray

from hiika import (
    COUPLED_JOINTS,
    ELBOW,
    SHOULDER,
    SINGULAR_NAMES,
    WRIST,
    Robot,
    forward_kinematics,
    link_frames,
)

from .motion import Motion
from .precision import Deviation, SolvedPath
from .process import Process, SegmentSpeed
from .tool_limits import ToolConstraint, requested_speeds, segment_speeds, tool_terms
from .types import Diagnostics, FloatArray, Limits

logger = logging.getLogger(__name__)

#: Distance from a singular set below which a path sample gets a warning [rad]: the angle of
#: two axes from collinear (see :func:`near_singular`).
NEAR_SINGULAR = 0.1


def diagnostics(robot: Robot, solved: SolvedPath, motion: Motion, off: Deviation,
                limits: Limits, stage_times: dict[str, float]) -> Diagnostics:  # fmt: skip
    """The plan's diagnostics; ``off`` is the deviation the precision check measured on the
    motion's samples (reused, not measured again)."""
    full = motion.full
    util = {
        "velocity": np.max(np.abs(np.asarray(full.velocities)), axis=0) / limits.v_max,
        "acceleration": np.max(np.abs(np.asarray(full.accelerations)), axis=0) / limits.a_max,
        "jerk": np.max(np.abs(np.asarray(full.jerks)), axis=0) / limits.j_max,
    }
    if motion.timed is not None:
        t_opt = float(motion.timed.time_optimal_duration)
        ratio = float(motion.timed.duration / t_opt) if t_opt > 0 else 1.0
    else:
        t_opt, ratio = 0.0, 1.0
    warnings = singularity_warnings(robot, solved)
    for w in warnings:
        logger.info("plan: %s", w)
    return Diagnostics(
        stage_times=stage_times,
        utilisation=util,
        max_deviation_position=off.max_position,
        max_deviation_rotation=off.max_rotation,
        duration=float(full.duration),
        time_optimal_duration=t_opt,
        duration_ratio=ratio,
        path_samples=len(solved.path),
        warnings=tuple(warnings),
    )


@dataclass(frozen=True)
class ProcessReport:
    """What a plan reports of its process path.

    Attributes:
        tool_speeds: The tool point's linear speed at each output sample, (n,) [m/s].
        waypoint_rolls: The rotation about the tool z axis at each request waypoint, relative
            to the path's orientation there, (m,) [rad] in (-pi, pi].
        blend_deviations: Distance of the path from each request waypoint, (m,) [m]; 0 where
            the waypoint is passed exactly.
        segment_speeds: Per request segment, the speed reached and what limited it (when the
            request limits the tool's motion; else empty).
    """

    tool_speeds: FloatArray
    waypoint_rolls: FloatArray
    blend_deviations: FloatArray
    segment_speeds: tuple[SegmentSpeed, ...]


def process_report(robot: Robot, solved: SolvedPath, motion: Motion, process: Process,
                   limits: Limits, tool: ToolConstraint | None) -> ProcessReport:  # fmt: skip
    """The tool speeds at the samples (from the exact joint state, FK's Jacobian along the
    velocities), the roll and blend deviation per waypoint, and the segment speeds."""
    full, path = motion.full, solved.path
    fk = partial(forward_kinematics, robot)
    terms = tool_terms(fk, np.asarray(motion.positions), np.asarray(full.velocities),
                       np.asarray(full.accelerations), second=False, rotation=False)  # fmt: skip
    speeds = np.linalg.norm(terms.p1, axis=1)
    roll = path.roll[path.waypoint_samples]
    rolls = np.angle(np.exp(1j * roll)) if np.any(roll) else np.zeros(roll.shape[0])
    blend = np.zeros(path.waypoint_samples.shape[0])
    for b in path.blend_reports:
        blend[b.waypoint] = b.deviation
    segments: tuple[SegmentSpeed, ...] = ()
    if tool is not None and motion.timed is not None:
        segments = segment_speeds(motion.timed, fk, path.segment[:-1], requested_speeds(process),
                                  limits, tool=tool)  # fmt: skip
    return ProcessReport(speeds, rolls, blend, segments)


def near_singular(robot: Robot, qs: FloatArray, partner_q: FloatArray | None = None
                  ) -> dict[int, NDArray[np.bool_]]:  # fmt: skip
    """Which joint vectors lie near each singular set of the arm family.

    Args:
        robot: The arm.
        qs: Joint vectors, shape (n, 6) [rad].
        partner_q: The solution on the other elbow point (slot ^ 4) of the same pose, shape
            (n, 6) [rad] (NaN if none), for the wrist set; None skips it.

    Returns:
        Per singularity bit of ``hiika.result`` (SHOULDER, ELBOW, WRIST), a mask (n,): axes 1 and
        3 (shoulder) or 3 and 5 (elbow) within :data:`NEAR_SINGULAR` rad of collinear (they
        meet in one point, so parallel is collinear), or the two elbow points' solutions within
        2 * :data:`NEAR_SINGULAR` rad of each other (wrist).
    """
    z = link_frames(robot, qs)[:, :, :3, 2]

    def off_collinear(i: int, j: int) -> FloatArray:
        c = np.abs(np.einsum("ij,ij->i", z[:, i], z[:, j]))
        return np.arccos(np.clip(c, 0.0, 1.0))

    out = {
        SHOULDER: off_collinear(0, 2) < NEAR_SINGULAR,
        ELBOW: off_collinear(2, 4) < NEAR_SINGULAR,
    }
    if partner_q is not None:
        with np.errstate(invalid="ignore"):
            gap = np.max(np.abs(partner_q - qs), axis=1)
        out[WRIST] = np.nan_to_num(gap, nan=np.inf) < 2 * NEAR_SINGULAR
    return out


def singularity_warnings(robot: Robot, solved: SolvedPath) -> list[str]:
    """One sentence per singular set some selected samples are on or near, by waypoint."""
    path, sel, ik = solved.path, solved.selection, solved.ik
    n = len(path)
    partner = ik.q[np.arange(n), sel.slot ^ 4]
    flags = ik.singular[np.arange(n), sel.slot]
    near = near_singular(robot, sel.q, partner)
    out = []
    for bit, name in SINGULAR_NAMES.items():
        hit = np.flatnonzero((flags & bit).astype(bool) | near.get(bit, False))
        if hit.size == 0:
            continue
        idx = sorted({path.request_index(int(k)) for k in hit})
        joints = COUPLED_JOINTS.get(bit, ())
        coupled = f" (joints {' and '.join(map(str, joints))} coupled)" if joints else ""
        shown = ", ".join(map(str, idx[:10])) + (", ..." if len(idx) > 10 else "")
        out.append(f"{hit.size} of {n} path samples near the {name} singularity{coupled}, "
                   f"by waypoint(s) {shown}")  # fmt: skip
    return out
