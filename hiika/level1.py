"""HIIKA level 1: the extended heuristic iterative method (Section IV.A of the paper).

A forward-and-backward reaching estimate (FABRIK, Aristidou and Lasenby 2011) on the chain
shoulder S = O, elbow E, wrist W, with joint constraints in the forward pass:

- the wrist W' is placed on the target (it is fixed by the target pose and the constant T67);
- the elbow E' is pulled towards the current E at distance d5 from W', on the circle that keeps
  axis 5 at its fixed angle to axis 6 (the joint-5 geometry), step 2 of the paper;
- the shoulder S' is pulled towards O at distance d3 from E', inside the cone of the joint-4
  limits about the continuation of the link W' -> E' (a cone with the largest allowed |q4|,
  Fig. 4);
- the backward pass re-anchors S'' = O and places E'', W'' at their link lengths, without
  constraints, as the paper prescribes.

Two starts, joint 1 at its minimum and at its maximum (Fig. 5), give two estimates of q1: the angle
about axis 1 from the elbow's zero-configuration direction to the final E (Fig. 6). Compiled, one
pose at a time (each pose stops on its own criterion). The estimate is coarse (a median error of
several degrees); level 2 is what makes the result exact, the estimate anchors its scan.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .elementary import helper, kernel
from .kinematics import link_frames
from .robot import Robot
from .subproblems import sp2
from .targets import Targets

FloatArray = NDArray[np.float64]


def estimate_q1(robot: Robot, tg: Targets, *, delta: float, tau: int) -> FloatArray:
    """Level-1 estimates of q1 from the two starts, shape (n, 2) [rad].

    Args:
        robot: The arm.
        tg: Targets of n poses.
        delta: Stop when the reached wrist is within this distance of the target [m].
        tau: Maximum number of iterations.
    """
    g = robot.geometry
    n = tg.w.shape[0]
    O = g.shoulder
    W_t = tg.w + O
    z = tg.z
    # Largest |q4| the limits allow, as the cone half-angle at the elbow (kept below 90 deg so that
    # the cone stays a cone).
    q4_lim = float(np.max(np.abs([robot.q_min[3], robot.q_max[3]])))
    half = min(q4_lim, np.deg2rad(89.0))
    radial = np.sqrt(max(g.d5**2 - g.c56**2, 0.0))
    # Both starts; each pose stops on its own criterion (its wrist within delta).
    starts = (robot.q_min[0], robot.q_max[0])
    E = np.empty((2, n, 3))
    for col, q1_start in enumerate(starts):
        E[col] = elbow_at_start(robot, q1_start)
    E = reach_batch(E, np.ascontiguousarray(W_t), np.ascontiguousarray(z),
                    np.ascontiguousarray(O), float(g.c56), float(radial), float(g.d3),
                    float(g.d5), math.cos(half), math.sin(half), float(delta), int(tau))
    # q1 of the final elbow point (Fig. 6): the shoulder subproblem gives two (q1, q2); keep
    # the one whose q2 is within its limits, else the one nearer the start.
    q1s, q2s, _, _ = sp2(g.axis_dirs[0], g.axis_dirs[1], g.elbow - O, (E - O).reshape(-1, 3))
    q1s, q2s = q1s.reshape(2, n, 2), q2s.reshape(2, n, 2)
    ok2 = (q2s >= robot.q_min[1]) & (q2s <= robot.q_max[1])
    start = np.array(starts)[:, None, None]
    d_start = np.abs((q1s - start + np.pi) % (2 * np.pi) - np.pi)
    pick = np.where(ok2[..., 0] != ok2[..., 1], np.where(ok2[..., 0], 0, 1),
                    np.argmin(d_start, axis=-1))
    out = np.take_along_axis(q1s, pick[..., None], axis=-1)[..., 0].T
    return out


@helper
def _unit(x, y, w):
    n = math.sqrt((x * x + y * y) + w * w)
    if n == 0:
        n = 1.0
    return x / n, y / n, w / n


@helper
def reach(e0, e1, e2, W, z, O, c56, radial, d3, d5, ch, sh, delta, tau):
    """Level 1 for one pose from one start elbow point e: the final elbow point [m].

    Args:
        e0, e1, e2: The start elbow point [m].
        W, z: The target wrist point [m] and axis 6, (3,) each; O the shoulder (3,) [m].
        c56, radial: The elbow's offset along axis 6 and its distance from it [m].
        d3, d5: Link lengths [m]; ch, sh: cosine and sine of the joint-4 cone's half-angle.
        delta, tau: Stop when the reached wrist is within delta [m]; at most tau iterations.
    """
    w0, w1, w2 = W[0], W[1], W[2]
    z0, z1, z2 = z[0], z[1], z[2]
    o0, o1, o2 = O[0], O[1], O[2]
    for _ in range(tau):
        # Forward reaching with constraints, from the target back to the base: E' on the
        # circle that keeps axis 5 at its angle to axis 6, S' inside the joint-4 cone.
        v0, v1, v2 = e0 - w0, e1 - w1, e2 - w2
        vz = (v0 * z0 + v1 * z1) + v2 * z2
        p0, p1, p2 = _unit(v0 - vz * z0, v1 - vz * z1, v2 - vz * z2)
        f0 = (w0 + c56 * z0) + radial * p0
        f1 = (w1 + c56 * z1) + radial * p1
        f2 = (w2 + c56 * z2) + radial * p2
        a0, a1, a2 = _unit(f0 - w0, f1 - w1, f2 - w2)
        d0, d1, d2 = _unit(o0 - f0, o1 - f1, o2 - f2)
        c = (d0 * a0 + d1 * a1) + d2 * a2
        if not c >= ch:
            q0, q1, q2 = _unit(d0 - c * a0, d1 - c * a1, d2 - c * a2)
            d0, d1, d2 = ch * a0 + sh * q0, ch * a1 + sh * q1, ch * a2 + sh * q2
        # Backward reaching without constraints, from the base out.
        s0, s1, s2 = o0 - (f0 + d3 * d0), o1 - (f1 + d3 * d1), o2 - (f2 + d3 * d2)
        u0, u1, u2 = _unit((f0 + s0) - o0, (f1 + s1) - o1, (f2 + s2) - o2)
        e0, e1, e2 = o0 + d3 * u0, o1 + d3 * u1, o2 + d3 * u2
        b0, b1, b2 = _unit(w0 - e0, w1 - e1, w2 - e2)
        r0, r1, r2 = (e0 + d5 * b0) - w0, (e1 + d5 * b1) - w1, (e2 + d5 * b2) - w2
        if math.sqrt((r0 * r0 + r1 * r1) + r2 * r2) <= delta:
            break
    return e0, e1, e2


@kernel
def reach_batch(E, W, z, O, c56, radial, d3, d5, ch, sh, delta, tau):
    """:func:`reach` for every pose from both starts: E (2, n, 3) start points -> final [m]."""
    out = np.empty(E.shape)
    for col in range(E.shape[0]):
        for i in range(W.shape[0]):
            out[col, i, 0], out[col, i, 1], out[col, i, 2] = reach(
                E[col, i, 0], E[col, i, 1], E[col, i, 2], W[i], z[i], O, c56, radial, d3, d5,
                ch, sh, delta, tau)
    return out


#: Start elbow points per arm: ``id(robot) -> (robot, {q1_start: E})`` (the arm is frozen; it is
#: kept in the entry so that its id is not reused while the entry lives).
_START_CACHE: dict[int, tuple[Robot, dict[float, FloatArray]]] = {}


def elbow_at_start(robot: Robot, q1_start: float) -> FloatArray:
    """The elbow point E at the home pose with joint 1 at ``q1_start``, frame 0, (3,) [m]."""
    entry = _START_CACHE.get(id(robot))
    if entry is None or entry[0] is not robot:
        if len(_START_CACHE) > 64:
            _START_CACHE.clear()
        entry = _START_CACHE[id(robot)] = (robot, {})
    E = entry[1].get(float(q1_start))
    if E is None:
        g = robot.geometry
        q = np.array(robot.home, dtype=np.float64)
        q[0] = q1_start
        F = link_frames(robot, q[None])[0]
        # E is fixed in link 3: carry its zero-configuration coordinates in frame 3 along.
        T3_zero = link_frames(robot, np.zeros((1, 6)))[0, 2]
        e_in_3 = np.linalg.solve(T3_zero, np.append(g.elbow, 1.0))
        E = entry[1][float(q1_start)] = (F[2] @ e_in_3)[:3]
    return E
