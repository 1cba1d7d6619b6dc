"""Ruckig's time-optimal state-to-state move: the jerk-limited approach to the path.

This is the only module that imports :mod:`ruckig`; its types and errors never leave it. Only
state-to-state calls are made: ``intermediate_positions`` is never set (the PyPI edition computes
those in a cloud service).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import ruckig

from planner.types import FloatArray, TimingError


@dataclass(frozen=True)
class JointMove:
    """A rest-to-rest jerk-limited joint move: per joint, piecewise constant jerk.

    Attributes:
        starts: Phase start times, shape (dof, P) [s].
        positions, velocities, accelerations, jerks: State at each phase start and the phase's
            jerk, each shape (dof, P) [rad, rad/s, rad/s^2, rad/s^3].
        target: Final position, shape (dof,) [rad].
        duration: Duration [s].
    """

    starts: FloatArray
    positions: FloatArray
    velocities: FloatArray
    accelerations: FloatArray
    jerks: FloatArray
    target: FloatArray
    duration: float

    def evaluate(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Returns q, qd, qdd, qddd at times t, each shape (n, dof); at rest outside the move."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        dof = self.starts.shape[0]
        q = np.empty((t.size, dof))
        qd, qdd, qddd = np.empty_like(q), np.empty_like(q), np.empty_like(q)
        for d in range(dof):
            i = np.clip(np.searchsorted(self.starts[d], t, side="right") - 1, 0, None)
            dt = t - self.starts[d, i]
            p0, v0, a0 = self.positions[d, i], self.velocities[d, i], self.accelerations[d, i]
            jj = self.jerks[d, i]
            q[:, d] = p0 + v0 * dt + 0.5 * a0 * dt**2 + jj * dt**3 / 6.0
            qd[:, d] = v0 + a0 * dt + 0.5 * jj * dt**2
            qdd[:, d] = a0 + jj * dt
            qddd[:, d] = jj
        end = t >= self.duration
        q[end], qd[end], qdd[end], qddd[end] = self.target, 0.0, 0.0, 0.0
        return q, qd, qdd, qddd


def rest_to_rest(
    current_position: FloatArray,
    target_position: FloatArray,
    max_velocity: FloatArray,
    max_acceleration: FloatArray,
    max_jerk: FloatArray,
) -> JointMove:
    """Returns Ruckig's time-optimal phase-synchronised rest-to-rest move.

    ``Synchronization.Phase`` keeps the move on the straight joint-space line.

    Args:
        current_position, target_position: Joint positions, shape (dof,) [rad].
        max_velocity, max_acceleration, max_jerk: Joint limits, shape (dof,).

    Raises:
        TimingError: stage "ruckig" on a Ruckig error or a negative result.
    """
    dof = len(current_position)
    otg = ruckig.Ruckig(dof)
    inp = ruckig.InputParameter(dof)
    trajectory = ruckig.Trajectory(dof)
    inp.current_position = [float(v) for v in current_position]
    inp.current_velocity = [0.0] * dof
    inp.current_acceleration = [0.0] * dof
    inp.target_position = [float(v) for v in target_position]
    inp.target_velocity = [0.0] * dof
    inp.target_acceleration = [0.0] * dof
    inp.max_velocity = [float(v) for v in max_velocity]
    inp.max_acceleration = [float(v) for v in max_acceleration]
    inp.max_jerk = [float(v) for v in max_jerk]
    inp.synchronization = ruckig.Synchronization.Phase
    try:
        result = otg.calculate(inp, trajectory)
    except (ruckig.RuckigError, RuntimeError) as err:
        raise TimingError("ruckig", f"Ruckig rejected the move: {err}") from err
    if result.value < 0:
        raise TimingError("ruckig", f"Ruckig returned {result.name}")
    profiles = trajectory.profiles[0]
    starts, pos, vel, acc, jer = [], [], [], [], []
    for profile in profiles:
        # Rest to rest: no brake pre-phase; seven phases of constant jerk, then rest.
        durations = np.asarray(profile.t, dtype=float)
        starts.append(np.concatenate([[0.0], np.cumsum(durations)]))
        pos.append(np.asarray(profile.p, dtype=float))
        vel.append(np.asarray(profile.v, dtype=float))
        acc.append(np.asarray(profile.a, dtype=float))
        jer.append(np.concatenate([np.asarray(profile.j, dtype=float), [0.0]]))
    return JointMove(
        starts=np.array(starts), positions=np.array(pos), velocities=np.array(vel),
        accelerations=np.array(acc), jerks=np.array(jer),
        target=np.asarray(target_position, dtype=float).copy(),
        duration=float(trajectory.duration),
    )
