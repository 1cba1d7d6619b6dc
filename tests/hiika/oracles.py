"""Independent references for the IK tests, written from the geometry, not from hiika's code.

- :func:`frames`: eq. (1) of the paper link by link (modified DH), in plain numpy.
- :func:`closed_form`: every IK solution by product-of-exponentials subproblems (Paden-Kahan),
  vectorised over poses: the elbow point E on the line of two planes cut by a sphere
  (:func:`elbow_line`), then joints 1-2 (two rotations about the shoulder O), joints 3-4 (two
  rotations about E), joint 5 and joint 6 (one each).
- :func:`eaik_solver`: EAIK (a C++ analytical solver, a test-only dependency) for the same arm.
- :func:`sigma_min`: the smallest singular value of the geometric Jacobian.

Only the arm's public data fields are used here, never hiika's solvers or FK.
"""

from __future__ import annotations

import numpy as np

import hiika


def wrapped(d: np.ndarray) -> np.ndarray:
    """Angle differences wrapped to [-pi, pi)."""
    return (d + np.pi) % (2 * np.pi) - np.pi


def frames(robot: hiika.Robot, q: np.ndarray) -> np.ndarray:
    """Frames 1..6 and the tool in the DH base frame, (n, 7, 4, 4), for q (n, 6) [rad].

    RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(theta_i) TransZ(d_i), theta_i = q_i + offset_i.
    """
    q = np.atleast_2d(q)
    n = q.shape[0]
    out = np.empty((n, 7, 4, 4))
    T = np.broadcast_to(np.eye(4), (n, 4, 4))
    for i in range(6):
        a, al, d = robot.dh_a[i], robot.dh_alpha[i], robot.dh_d[i]
        th = q[:, i] + robot.dh_theta_offset[i]
        ca, sa, ct, st = np.cos(al), np.sin(al), np.cos(th), np.sin(th)
        L = np.zeros((n, 4, 4))
        L[:, 0, 0], L[:, 0, 1], L[:, 0, 3] = ct, -st, a
        L[:, 1, 0], L[:, 1, 1], L[:, 1, 2], L[:, 1, 3] = st * ca, ct * ca, -sa, -d * sa
        L[:, 2, 0], L[:, 2, 1], L[:, 2, 2], L[:, 2, 3] = st * sa, ct * sa, ca, d * ca
        L[:, 3, 3] = 1.0
        T = T @ L
        out[:, i] = T
    out[:, 6] = T @ (robot.T_6_flange @ robot.T_flange_tool)
    return out


def fk(robot: hiika.Robot, q: np.ndarray) -> np.ndarray:
    """Tool poses in the world frame, (n, 4, 4): T_world_base @ T_base_tool(q)."""
    return robot.T_world_base @ frames(robot, q)[:, 6]


def elbow_points(robot: hiika.Robot, q: np.ndarray) -> np.ndarray:
    """The elbow point E (origin of frame 3, on axes 3-5) in the DH base frame, (n, 3) [m]."""
    return frames(robot, q)[:, 2, :3, 3]


def sigma_min(robot: hiika.Robot, q: np.ndarray) -> np.ndarray:
    """Smallest singular value of the geometric Jacobian at q (n, 6), (n,) [m or rad per rad].

    Rows: tool-point velocity [m/s] and angular velocity [rad/s]. An exact solution within
    the promised 1e-10 m and 1e-9 rad can sit about 1e-10 / sigma_min [rad] from another exact
    solution of the same branch: the joints are determined no better than that.
    """
    F = frames(robot, q)
    p = F[:, 6, :3, 3]
    z = F[:, :6, :3, 2]
    o = F[:, :6, :3, 3]
    J = np.concatenate([np.cross(z, p[:, None, :] - o), z], axis=2)  # (n, joint, 6)
    return np.linalg.svd(J, compute_uv=False)[:, -1]


# ---- shoulder and elbow-axis flips of the family (README "Branch slots") --------------------


def shoulder_flip(robot: hiika.Robot, q: np.ndarray) -> np.ndarray:
    """The other joints 1-2 solution for the same elbow point, (..., 6) [rad].

    In DH angles (theta = q + offset) of the paper's axis layout (alpha 0, 90, -90, -90, 90,
    -90 deg, every arm of tests/arms.py): (theta1 + pi, -theta2, theta3 + pi, theta4..6), the
    frames from 3 on unchanged (axis 3 runs through O and E).
    """
    th = q + robot.dh_theta_offset
    th = th.copy()
    th[..., 0] += np.pi
    th[..., 1] = -th[..., 1]
    th[..., 2] += np.pi
    return th - robot.dh_theta_offset


def elbow_axis_flip(robot: hiika.Robot, q: np.ndarray) -> np.ndarray:
    """The other joints 3-4 solution for the same joints 1-2: theta3 + pi, -theta4, theta5 + pi."""
    th = (q + robot.dh_theta_offset).copy()
    th[..., 2] += np.pi
    th[..., 3] = -th[..., 3]
    th[..., 4] += np.pi
    return th - robot.dh_theta_offset


# ---- independent closed form -----------------------------------------------------------------


class Chain:
    """The arm as product-of-exponentials data at q = 0, in the DH base frame.

    Joint i turns about axis h_i; axes 1-3 meet at O, axes 3-5 at E0, axes 5-6 at W0 (the
    family every test arm belongs to), so T_base_6(q) = exp(h1 q1) ... exp(h6 q6) T_base_6(0)
    with exp(h_i q_i) a rotation about the axis through its point at q = 0.
    """

    def __init__(self, robot: hiika.Robot) -> None:
        F0 = frames(robot, np.zeros((1, 6)))[0]
        self.h = F0[:6, :3, 2]
        self.O, self.E0, self.W0 = F0[0, :3, 3], F0[2, :3, 3], F0[4, :3, 3]
        self.d3 = float(np.linalg.norm(self.E0 - self.O))
        self.d5 = float(np.linalg.norm(self.W0 - self.E0))
        self.c56 = float((self.E0 - self.W0) @ self.h[5])  # (E - W) . z6, fixed in link 5
        self.R0 = F0[5, :3, :3]
        self.wrist_in_6 = self.R0.T @ (self.W0 - F0[5, :3, 3])
        self.z6_in_6 = self.R0.T @ self.h[5]
        self.T_base_world = np.linalg.inv(robot.T_world_base)
        self.T_tool_6 = np.linalg.inv(robot.T_6_flange @ robot.T_flange_tool)

    def targets(self, T: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Frame 6 in the base frame (n, 4, 4), W (n, 3) and z6 (n, 3) of world tool poses."""
        T06 = self.T_base_world @ T @ self.T_tool_6
        R = T06[:, :3, :3]
        return T06, R @ self.wrist_in_6 + T06[:, :3, 3], R @ self.z6_in_6


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _rotm(w: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Rotations about unit axis w (3,) by angles t (n,), (n, 3, 3) (Rodrigues)."""
    K = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    s, c = np.sin(t)[:, None, None], np.cos(t)[:, None, None]
    return np.eye(3) + s * K + (1 - c) * (K @ K)


def _sp1(w: np.ndarray, p: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Angles (n,) of the rotations about unit axis w (3,) taking p towards r, (n, 3) each."""
    pp = p - np.multiply.outer(p @ w, w)
    rr = r - np.multiply.outer(r @ w, w)
    return np.arctan2(np.cross(pp, rr) @ w, (pp * rr).sum(-1))


def _sp2(w1: np.ndarray, w2: np.ndarray, p: np.ndarray, r: np.ndarray):
    """Rot(w1, t1) Rot(w2, t2) p = r, axes through 0 (Paden-Kahan): both solutions.

    p (3,) or (n, 3), r (n, 3). Returns ``(t1 (n, 2), t2 (n, 2), ok (n,))``; column 0 takes
    the intermediate point c = Rot(w2, t2) p with c . (w1 x w2) >= 0.
    """
    p = np.broadcast_to(p, r.shape)
    c12 = w1 @ w2
    den = c12 * c12 - 1.0
    alpha = (c12 * (p @ w2) - r @ w1) / den
    beta = (c12 * (r @ w1) - p @ w2) / den
    n = np.cross(w1, w2)
    g2 = ((p * p).sum(-1) - alpha**2 - beta**2 - 2 * alpha * beta * c12) / (n @ n)
    ok = g2 >= -1e-12 * (p * p).sum(-1)
    g = np.sqrt(np.maximum(g2, 0.0))
    t1, t2 = np.empty((r.shape[0], 2)), np.empty((r.shape[0], 2))
    for col, sg in enumerate((g, -g)):
        c = alpha[:, None] * w1 + beta[:, None] * w2 + sg[:, None] * n
        t1[:, col], t2[:, col] = _sp1(w1, c, r), _sp1(w2, p, c)
    return t1, t2, ok


def elbow_line(robot: hiika.Robot, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The two elbow points of world poses T (n, 4, 4), (n, 2, 3) [m], and the half chord t (n,).

    E - O lies on the sphere |x| = d3, on x . w = (d3^2 + |w|^2 - d5^2) / 2 (|E - W| = d5) and
    on x . z6 = c56 + w . z6: a line P0 + s u, u = w x z6 / |w x z6|, meeting the sphere at
    s = +-t (t^2 < 0 beyond rounding: no elbow point; NaN then). Point 0 is the one at +t.
    """
    ch = Chain(robot)
    _, W, z = ch.targets(T)
    w = W - ch.O
    ww, wz, zz = (w * w).sum(1), (w * z).sum(1), (z * z).sum(1)
    k, kz = 0.5 * (ch.d3**2 + ww - ch.d5**2), ch.c56 + wz
    det = ww * zz - wz**2
    a = (k * zz - kz * wz) / det
    b = (kz * ww - k * wz) / det
    P0 = a[:, None] * w + b[:, None] * z
    u = _unit(np.cross(w, z))
    t2 = ch.d3**2 - (P0 * P0).sum(1)
    # A pose made by FK has its elbow points: a t^2 below 0 by rounding is a tangent line.
    t = np.sqrt(np.where(t2 >= -1e-12 * ch.d3**2, np.maximum(t2, 0.0), np.nan))
    E = ch.O + P0[:, None, :] + np.array([1.0, -1.0])[None, :, None] * t[:, None, None] * u[:, None]
    return E, t


def closed_form(robot: hiika.Robot, T: np.ndarray) -> np.ndarray:
    """Every IK solution of world poses T (n, 4, 4), (n, 8, 6) [rad] in slot order.

    Slot 4 e + 2 s + f: e the elbow point (0: at +t along w x z6, see :func:`elbow_line`),
    s the column of the joints 1-2 subproblem, f that of the joints 3-4 subproblem (0: the
    intermediate point on the + side of the two axes' cross product). These are hiika's
    documented conventions (hiika/core.py ``elbow_bit``, ``shoulder_gamma``; hiika/kernels.py
    ``_sp2``: column 0 takes +gamma), so the slots compare one to one.
    NaN rows where a subproblem has no solution. Angles in (-pi, pi].
    """
    ch = Chain(robot)
    h = ch.h
    T06, W, _ = ch.targets(T)
    E, _ = elbow_line(robot, T)
    n = T.shape[0]
    out = np.full((n, 8, 6), np.nan)
    v = np.cross(h[5], [1.0, 0.0, 0.0])
    if np.linalg.norm(v) < 0.5:
        v = np.cross(h[5], [0.0, 1.0, 0.0])
    for e in range(2):
        t1, t2, ok12 = _sp2(h[0], h[1], ch.E0 - ch.O, E[:, e] - ch.O)
        for s in range(2):
            R12 = _rotm(h[0], t1[:, s]) @ _rotm(h[1], t2[:, s])
            # W = O + R12 (E0 - O + R3 R4 (W0 - E0)): joints 3-4 about E0.
            target = np.einsum("nji,nj->ni", R12, W - ch.O) + ch.O - ch.E0
            t3, t4, ok34 = _sp2(h[2], h[3], ch.W0 - ch.E0, target)
            for f in range(2):
                R14 = R12 @ _rotm(h[2], t3[:, f]) @ _rotm(h[3], t4[:, f])
                Rr = np.swapaxes(R14, 1, 2) @ T06[:, :3, :3] @ ch.R0.T  # = R5 R6
                t5 = _sp1(h[4], np.broadcast_to(h[5], (n, 3)), Rr @ h[5])
                vr = np.einsum("nji,nj->ni", _rotm(h[4], t5), Rr @ v)  # R5^T Rr v = R6 v
                t6 = _sp1(h[5], np.broadcast_to(v, (n, 3)), vr)
                q = np.stack([t1[:, s], t2[:, s], t3[:, f], t4[:, f], t5, t6], axis=1)
                good = ok12 & ok34 & np.isfinite(q).all(axis=1)
                out[good, 4 * e + 2 * s + f] = q[good]
    return out


# ---- EAIK --------------------------------------------------------------------------------------


def eaik_solver(robot: hiika.Robot):
    """EAIK's analytical solver for the arm: HomogeneousRobot from frames 1..6 and the tool at q=0.

    EAIK solves for T_base_tool: world poses must first be taken into the base frame.
    """
    from eaik.IK_Homogeneous import HomogeneousRobot

    bot = HomogeneousRobot(frames(robot, np.zeros((1, 6)))[0])
    assert bot.hasKnownDecomposition()
    return bot
