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
from .robot import Robot
from .subproblems import sp2_about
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
    W = tg.w + robot.geometry.shoulder
    return estimate_batch(robot.constants, np.ascontiguousarray(W), np.ascontiguousarray(tg.z),
                          float(delta), int(tau))


@helper
def _unit(x, y, w):
    n = math.sqrt((x * x + y * y) + w * w)
    if n == 0:
        n = 1.0
    return x / n, y / n, w / n


@helper
def reach(arm, e0, e1, e2, W, z, delta, tau):
    """Level 1 for one pose from one start elbow point e: the final elbow point [m].

    Args:
        arm: The arm's record (:mod:`hiika.constants`): the shoulder O, c56 and ``radial`` (the
            elbow's offset along axis 6 and its distance from it), the link lengths, and ``ch``,
            ``sh`` (cosine and sine of the joint-4 cone's half-angle).
        e0, e1, e2: The start elbow point [m].
        W, z: The target wrist point [m] and axis 6, (3,) each.
        delta, tau: Stop when the reached wrist is within delta [m]; at most tau iterations.
    """
    O, c56, radial, d3, d5, ch, sh = arm.O, arm.c56, arm.radial, arm.d3, arm.d5, arm.ch, arm.sh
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


@helper
def estimate_one(arm, W, z, col, delta, tau, q12, cs12):
    """Level 1 for one pose from start ``col`` (0: joint 1 at its minimum, 1: maximum) [rad].

    The estimate is q1 of the final elbow point (Fig. 6): the shoulder subproblem gives two
    (q1, q2); the one whose q2 is within its limits is kept, else the one nearer the start.
    ``arm`` is the arm's record, ``W``, ``z`` the target wrist point [m] and axis 6 (3,);
    ``q12`` (1, 2, 2), ``cs12`` (1, 2, 4) are scratch.
    """
    O, E, lo, hi = arm.O, arm.E_start, arm.lo, arm.hi
    e0, e1, e2 = reach(arm, E[col, 0], E[col, 1], E[col, 2], W, z, delta, tau)
    sp2_about(arm.hs, arm.ax, 0, 1, arm.pel, e0 - O[0], e1 - O[1], e2 - O[2], q12, cs12, 0)
    ok0 = lo[1] <= q12[0, 0, 1] <= hi[1]
    ok1 = lo[1] <= q12[0, 1, 1] <= hi[1]
    if ok0 != ok1:
        pick = 0 if ok0 else 1
    else:
        st = arm.q1_start[col]
        da = abs((q12[0, 0, 0] - st + math.pi) % (2.0 * math.pi) - math.pi)
        db = abs((q12[0, 1, 0] - st + math.pi) % (2.0 * math.pi) - math.pi)
        pick = 1 if db < da else 0
    return q12[0, pick, 0]


@kernel
def estimate_batch(K, W, z, delta, tau):
    """:func:`estimate_one` for every pose from both starts, (n, 2) [rad].

    ``K`` is the arm's record (:mod:`hiika.constants`), ``W``, ``z`` the target wrist points
    [m] and axes 6, (n, 3) each.
    """
    arm = K[0]
    n = W.shape[0]
    out = np.empty((n, 2))
    q12 = np.empty((1, 2, 2))
    cs12 = np.empty((1, 2, 4))
    for i in range(n):
        for col in range(2):
            out[i, col] = estimate_one(arm, W[i], z[i], col, delta, tau, q12, cs12)
    return out
