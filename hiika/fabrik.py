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
about axis 1 from the elbow's zero-configuration direction to the final E (Fig. 6). Vectorised over
the batch. The estimate is coarse (a median error of several degrees); level 2 is what makes the
result exact, the estimate anchors its scan.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .core import Targets
from .kinematics import link_frames
from .robot import Robot
from .subproblems import dot3, norm3, sp2

FloatArray = NDArray[np.float64]


def _unit(v: FloatArray) -> FloatArray:
    """v / |v| along the last axis (0 stays 0), one component at a time (see ``rot_vec``)."""
    n = norm3(v)
    n[n == 0] = 1.0
    out = np.empty(v.shape)
    for i in range(3):
        np.divide(v[..., i], n, out=out[..., i])
    return out


def _cone(apex: FloatArray, axis: FloatArray, point: FloatArray, half_angle: float) -> FloatArray:
    """Direction from ``apex`` towards ``point`` clamped into the cone about ``axis``, (..., 3)."""
    d = _unit(point - apex)
    c = dot3(d, axis)[..., None]
    inside = c >= np.cos(half_angle)
    if inside.all():  # the usual case: no clamping
        return d
    perp = _unit(d - c * axis)
    # A direction exactly on the axis' far side has no preferred perpendicular: any one will do.
    clamped = np.cos(half_angle) * axis + np.sin(half_angle) * perp
    return np.where(inside, d, clamped)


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
    # Both starts at once, as a leading axis of 2: each start stops on its own criterion (all
    # of its wrists within delta), as if it ran alone; a stopped start is no longer updated.
    starts = (robot.q_min[0], robot.q_max[0])
    E = np.empty((2, n, 3))
    for col, q1_start in enumerate(starts):
        E[col] = _elbow_at(robot, q1_start)
    if n <= _SCALAR_POSES:
        consts = (float(g.c56), float(radial), float(g.d3), float(g.d5), float(half))
        for col in range(2):
            E[col] = _reach_floats(E[col].tolist(), W_t.tolist(), z.tolist(), O.tolist(), consts,
                                   float(delta), tau)
    else:
        E = _reach(E, W_t, z, O, g.c56, radial, g.d3, g.d5, half, delta, tau)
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


def _reach(
    E: FloatArray, W_t: FloatArray, z: FloatArray, O: FloatArray, c56: float, radial: float,
    d3: float, d5: float, half: float, delta: float, tau: int,
) -> FloatArray:
    """The reaching iterations for both starts at once: elbow points E (2, n, 3) [m]."""
    live = [True, True]
    for _ in range(tau):
        # Forward reaching with constraints, from the target back to the base.
        Wf = W_t
        v = E - Wf
        v_perp = _unit(v - dot3(v, z)[..., None] * z)
        Ef = Wf + c56 * z + radial * v_perp
        Sdir = _cone(Ef, _unit(Ef - Wf), O, half)
        Sf = Ef + d3 * Sdir
        # Backward reaching without constraints, from the base out.
        shift = O - Sf
        E_new = O + d3 * _unit(Ef + shift - O)
        Wb = E_new + d5 * _unit(Wf - E_new)
        d = Wb - W_t
        conv = norm3(d) <= delta
        for col in range(2):
            if live[col]:
                E[col] = E_new[col]
                live[col] = not conv[col].all()
        if not (live[0] or live[1]):
            break
    return E


#: Poses up to which the reaching runs on Python floats (the same operations in the same order:
#: the same result, without the fixed cost of a numpy call per operation).
_SCALAR_POSES = 4


def _unit_f(x: float, y: float, w: float) -> tuple[float, float, float]:
    n = math.sqrt((x * x + y * y) + w * w)
    if n == 0:
        n = 1.0
    return x / n, y / n, w / n


def _reach_floats(
    E: list[list[float]], W_t: list[list[float]], z: list[list[float]], O: list[float],
    consts: tuple[float, float, float, float, float], delta: float, tau: int,
) -> list[list[float]]:
    """:func:`_reach` for one start on floats: elbow points per pose, n x 3 [m]."""
    c56, radial, d3, d5, half = consts
    ch, sh = math.cos(half), math.sin(half)
    o0, o1, o2 = O
    for _ in range(tau):
        E_new = []
        conv = True
        for (e0, e1, e2), (w0, w1, w2), (z0, z1, z2) in zip(E, W_t, z, strict=True):
            v0, v1, v2 = e0 - w0, e1 - w1, e2 - w2
            vz = (v0 * z0 + v1 * z1) + v2 * z2
            p0, p1, p2 = _unit_f(v0 - vz * z0, v1 - vz * z1, v2 - vz * z2)
            f0 = (w0 + c56 * z0) + radial * p0
            f1 = (w1 + c56 * z1) + radial * p1
            f2 = (w2 + c56 * z2) + radial * p2
            a0, a1, a2 = _unit_f(f0 - w0, f1 - w1, f2 - w2)
            d0, d1, d2 = _unit_f(o0 - f0, o1 - f1, o2 - f2)
            c = (d0 * a0 + d1 * a1) + d2 * a2
            if not c >= ch:
                q0, q1, q2 = _unit_f(d0 - c * a0, d1 - c * a1, d2 - c * a2)
                d0, d1, d2 = ch * a0 + sh * q0, ch * a1 + sh * q1, ch * a2 + sh * q2
            s0, s1, s2 = o0 - (f0 + d3 * d0), o1 - (f1 + d3 * d1), o2 - (f2 + d3 * d2)
            u0, u1, u2 = _unit_f((f0 + s0) - o0, (f1 + s1) - o1, (f2 + s2) - o2)
            n0, n1, n2 = o0 + d3 * u0, o1 + d3 * u1, o2 + d3 * u2
            b0, b1, b2 = _unit_f(w0 - n0, w1 - n1, w2 - n2)
            r0, r1, r2 = (n0 + d5 * b0) - w0, (n1 + d5 * b1) - w1, (n2 + d5 * b2) - w2
            conv = conv and math.sqrt((r0 * r0 + r1 * r1) + r2 * r2) <= delta
            E_new.append([n0, n1, n2])
        E = E_new
        if conv:
            break
    return E


#: Start elbow points per arm: ``id(robot) -> (robot, {q1_start: E})`` (the arm is frozen; it is
#: kept in the entry so that its id is not reused while the entry lives).
_START_CACHE: dict[int, tuple[Robot, dict[float, FloatArray]]] = {}


def _elbow_at(robot: Robot, q1_start: float) -> FloatArray:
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
