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

#: Period of the grid on which :func:`check_position_limits` checks a move [s] (1 kHz), on top
#: of the move's exact position extrema.
POSITION_CHECK_PERIOD = 1e-3


@dataclass(frozen=True)
class JointMove:
    """A jerk-limited joint move to rest: per joint, piecewise constant jerk.

    Each joint's phases are Ruckig's: the brake pre-phases when Ruckig must first bring the
    start state within its limits (two, possibly of zero length, present for every joint as
    soon as one joint brakes), then its seven-phase profile, then rest (a last phase of zero
    jerk). A phase of zero length is never evaluated.

    Attributes:
        starts: Phase start times, shape (dof, P) [s], non-decreasing per joint.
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

    def critical_times(self) -> FloatArray:
        """Every phase start and every instant a joint's velocity crosses zero inside a phase:
        where the joints' positions take their extrema, sorted, shape (k,) [s]."""
        times = [self.starts.ravel(), np.array([0.0, self.duration])]
        ends = np.append(self.starts[:, 1:], np.full((self.starts.shape[0], 1), self.duration),
                         axis=1)  # fmt: skip
        # v(dt) = v0 + a0 dt + j dt^2 / 2 in each phase: its real roots inside the phase.
        v0, a0, jj = self.velocities.ravel(), self.accelerations.ravel(), self.jerks.ravel()
        t0, length = self.starts.ravel(), np.clip((ends - self.starts).ravel(), 0.0, None)
        for k in np.flatnonzero(length > 0.0):
            if jj[k] == 0.0 and a0[k] == 0.0:
                continue  # constant velocity: the extrema are at the phase's ends
            for r in np.roots([0.5 * jj[k], a0[k], v0[k]]):
                if abs(r.imag) < 1e-12 and 0.0 < r.real < length[k]:
                    times.append(np.array([t0[k] + r.real]))
        return np.unique(np.clip(np.concatenate(times), 0.0, self.duration))


def check_position_limits(move: JointMove, q_min: FloatArray, q_max: FloatArray) -> None:
    """Checks a move against the position limits on a 1 kHz grid and at its exact extrema.

    Ruckig here does not hold position limits, and a start that moves towards a limit may be
    carried beyond it before the move can turn back.

    Args:
        move: The move.
        q_min, q_max: Position limits, shape (dof,) [rad].

    Raises:
        TimingError: stage "ruckig", naming the first joint beyond its limit, how far the
            move takes it and the limit.
    """
    n = int(np.ceil(move.duration / POSITION_CHECK_PERIOD))
    t = np.unique(np.concatenate([np.arange(n + 1) * POSITION_CHECK_PERIOD,
                                  move.critical_times()]))  # fmt: skip
    q = move.evaluate(t[t <= move.duration])[0]
    q_lo, q_hi = q.min(axis=0), q.max(axis=0)
    bad = np.flatnonzero((q_lo < q_min - 1e-9) | (q_hi > q_max + 1e-9))
    if bad.size:
        j = int(bad[0])
        reach = q_lo[j] if q_lo[j] < q_min[j] - 1e-9 else q_hi[j]
        raise TimingError(
            "ruckig",
            f"joint {j + 1}: the start's velocity carries it to {reach:.6g} rad, beyond its "
            f"limit [{q_min[j]:.6g}, {q_max[j]:.6g}], before the approach move can stop it",
        )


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
    zeros = np.zeros(len(current_position))
    return state_to_state(current_position, zeros, zeros, target_position, max_velocity,
                          max_acceleration, max_jerk)  # fmt: skip


def state_to_state(
    current_position: FloatArray,
    current_velocity: FloatArray,
    current_acceleration: FloatArray,
    target_position: FloatArray,
    max_velocity: FloatArray,
    max_acceleration: FloatArray,
    max_jerk: FloatArray,
) -> JointMove:
    """Returns Ruckig's time-optimal move from a state to rest at ``target_position``.

    From rest, ``Synchronization.Phase`` keeps the move on the straight joint-space line. From
    a moving state the line is not reachable in general (the start velocity need not point
    along it), so every joint is ``Synchronization.Time``: all arrive together, each on its
    own profile. A start beyond a limit, or one whose velocity a jerk-limited stop of its
    acceleration would carry beyond the velocity limit, gets Ruckig's brake pre-phase.

    Args:
        current_position, current_velocity, current_acceleration: Start state, each shape
            (dof,) [rad, rad/s, rad/s^2].
        target_position: Target position (reached at rest), shape (dof,) [rad].
        max_velocity, max_acceleration, max_jerk: Joint limits, shape (dof,), symmetric.

    Raises:
        TimingError: stage "ruckig" on a Ruckig error or a negative result.
    """
    dof = len(current_position)
    moving = bool(np.any(np.asarray(current_velocity) != 0.0)
                  or np.any(np.asarray(current_acceleration) != 0.0))  # fmt: skip
    otg = ruckig.Ruckig(dof)
    inp = ruckig.InputParameter(dof)
    trajectory = ruckig.Trajectory(dof)
    inp.current_position = [float(v) for v in current_position]
    inp.current_velocity = [float(v) for v in current_velocity]
    inp.current_acceleration = [float(v) for v in current_acceleration]
    inp.target_position = [float(v) for v in target_position]
    inp.target_velocity = [0.0] * dof
    inp.target_acceleration = [0.0] * dof
    inp.max_velocity = [float(v) for v in max_velocity]
    inp.max_acceleration = [float(v) for v in max_acceleration]
    inp.max_jerk = [float(v) for v in max_jerk]
    inp.synchronization = ruckig.Synchronization.Time if moving else ruckig.Synchronization.Phase
    try:
        result = otg.calculate(inp, trajectory)
    except (ruckig.RuckigError, RuntimeError) as err:
        raise TimingError("ruckig", f"Ruckig rejected the move: {err}") from err
    if result.value < 0:
        raise TimingError("ruckig", f"Ruckig returned {result.name}")
    profiles = trajectory.profiles[0]  # one section: no intermediate positions
    braking = any(profile.brake.duration > 0.0 for profile in profiles)
    starts, pos, vel, acc, jer = [], [], [], [], []
    for profile in profiles:
        durations = np.asarray(profile.t, dtype=float)
        p, v = np.asarray(profile.p, dtype=float), np.asarray(profile.v, dtype=float)
        a = np.asarray(profile.a, dtype=float)
        j = np.concatenate([np.asarray(profile.j, dtype=float), [0.0]])
        if braking:
            # As Ruckig's Trajectory.at_time: brake phase 0 until brake.t[0], phase 1 until
            # brake.duration (brake.t[1] may be 0), then the profile from brake.duration on.
            # A joint that does not brake gets two empty phases at 0, never evaluated.
            brake = profile.brake
            b = float(brake.duration)
            if b > 0.0:
                durations = np.concatenate([np.asarray(brake.t, dtype=float), durations])
                p, v, a, j = (np.concatenate([np.asarray(pre, dtype=float), x]) for pre, x in
                              ((brake.p, p), (brake.v, v), (brake.a, a), (brake.j, j)))
            else:
                durations = np.concatenate([[0.0, 0.0], durations])
                p, v, a = (np.concatenate([[x[0], x[0]], x]) for x in (p, v, a))
                j = np.concatenate([[0.0, 0.0], j])
        # Seven phases of constant jerk (after any brake phases), then rest.
        starts.append(np.concatenate([[0.0], np.cumsum(durations)]))
        pos.append(p)
        vel.append(v)
        acc.append(a)
        jer.append(j)
    return JointMove(
        starts=np.array(starts), positions=np.array(pos), velocities=np.array(vel),
        accelerations=np.array(acc), jerks=np.array(jer),
        target=np.asarray(target_position, dtype=float).copy(),
        duration=float(trajectory.duration),
    )
