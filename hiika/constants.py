"""The solvers' constants of one arm, computed once: one read-only record that every kernel takes.

:func:`arm_constants` derives them from the arm model; :attr:`hiika.Robot.constants` builds them
once per arm and keeps them (the arm is frozen). The record is a numpy structured array of shape
(1,), which numba passes to a kernel as one argument (cheaper per call than the 40 separate
arrays and numbers it replaces) and reads by field name (``c = K[0]; c.hs``).

Fields (frame 0 is the DH base frame, lengths in m, angles in rad):

- joints 3-6 (:mod:`hiika.completion`): ``h`` the axes at q = 0 (6, 3); ``hs`` the same with
  components at rounding level set to 0; ``ax`` their codes (see
  :func:`hiika.subproblems.rot_about`) (6,); ``O``, ``E0`` the shoulder and the elbow point at
  q = 0, ``pel`` = E0 - O, ``p45`` = W0 - E0; ``ua``, ``ub`` R0z^T z6 and R0z^T v for a unit v
  normal to axis 6, ``vs`` v with rounding-level components set to 0; ``n01`` = h1 x h2 (3,);
- ``d3``, ``d5``, ``c56``: the link lengths and (E - W) . z6;
- the targets (:func:`hiika.targets.pose_frame`): ``wrist6``, ``z6`` W and axis 6 in frame 6;
  ``Tbi``, ``Bi`` the inverses of T_world_base and T_6_tool (4, 4); ``BRt`` the tool rotation's
  transpose (3, 3);
- FK and limits (:mod:`hiika.verify`): ``a``, ``ca``, ``sa``, ``d``, ``off`` DH a, cos alpha,
  sin alpha, d, theta offset (6,); ``cr``, ``sr`` cos and sin alpha snapped to 0, +-1 for the
  rotations (:func:`hiika.kinematics.frame6`); ``b`` the tool point in frame 6; ``B``,
  ``Tb`` the top rows (3, 4) of T_6_tool (rounding of 0 dropped) and of T_world_base;
  ``lo``, ``hi`` the limits;
- level 1 (:mod:`hiika.level1`): ``E_start`` the start elbow points (2, 3), joint 1 at
  ``q1_start`` (2,); ``radial`` the elbow's distance from axis 6; ``ch``, ``sh`` cosine and sine
  of the joint-4 cone's half-angle;
- level 2 (:mod:`hiika.level2`): ``cm`` the coefficient vectors m_j (3, 3), ``cmh`` m_j . h1
  (3,), ``cmx`` m_j x h1 (3, 3).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from .kinematics import link_frames
from .subproblems import cross

if TYPE_CHECKING:
    from .robot import Robot

FloatArray = NDArray[np.float64]

_V3, _M3, _V6 = ("f8", (3,)), ("f8", (3, 3)), ("f8", (6,))

#: The record's layout (see the module docstring).
ARM_DTYPE = np.dtype(
    [
        ("h", "f8", (6, 3)), ("hs", "f8", (6, 3)), ("ax", "i8", (6,)),
        ("O", *_V3), ("E0", *_V3), ("pel", *_V3), ("p45", *_V3), ("ua", *_V3), ("ub", *_V3),
        ("vs", *_V3), ("n01", *_V3),
        ("d3", "f8"), ("d5", "f8"), ("c56", "f8"),
        ("wrist6", *_V3), ("z6", *_V3), ("Tbi", "f8", (4, 4)), ("Bi", "f8", (4, 4)),
        ("BRt", *_M3),
        ("a", *_V6), ("ca", *_V6), ("sa", *_V6), ("d", *_V6), ("off", *_V6), ("b", *_V3),
        ("cr", *_V6), ("sr", *_V6), ("B", "f8", (3, 4)), ("Tb", "f8", (3, 4)),
        ("lo", *_V6), ("hi", *_V6),
        ("E_start", "f8", (2, 3)), ("q1_start", "f8", (2,)), ("radial", "f8"), ("ch", "f8"),
        ("sh", "f8"),
        ("cm", *_M3), ("cmh", *_V3), ("cmx", *_M3),
    ],
    align=True,
)  # fmt: skip


def arm_constants(robot: Robot) -> NDArray[np.void]:
    """The solvers' constants of ``robot`` as one read-only record, shape (1,) (see above)."""
    K = np.zeros(1, dtype=ARM_DTYPE)
    c = K[0]
    g = robot.geometry
    h = np.ascontiguousarray(g.axis_dirs)
    c["h"] = h
    # Axis components at rounding level (cos 90 deg = 6e-17) taken as 0 in the chain of joints
    # 3-6: a change of the order of 1e-16 rad, and every solution is verified by FK.
    hs = np.where(np.abs(h) < 1e-15, 0.0, h)
    hs /= np.sqrt(np.sum(hs * hs, axis=1))[:, None]
    c["hs"] = hs
    # Axis codes of the kernels: m for +e_m, m + 3 for -e_m, -1 for any other axis.
    ax = np.full(6, -1, dtype=np.int64)
    for i in range(6):
        nz = np.flatnonzero(hs[i])
        if nz.size == 1 and abs(hs[i, nz[0]]) == 1.0:
            ax[i] = nz[0] + (3 if hs[i, nz[0]] < 0 else 0)
    c["ax"] = ax
    c["O"], c["E0"] = g.shoulder, g.elbow
    c["pel"], c["p45"] = g.elbow - g.shoulder, g.wrist - g.elbow
    # Joints 5 and 6 take (R1 R2 R3 R4)^T R06 R0z^T; only its action on two vectors is needed:
    # on axis 6 (which joint 5 must turn into place) and on a vector v normal to it (joint 6).
    R0z = g.T_0_6_zero[:3, :3]
    v = cross(h[5], np.array([1.0, 0.0, 0.0]))
    if np.linalg.norm(v) < 0.5:
        v = cross(h[5], np.array([0.0, 1.0, 0.0]))
    v /= np.linalg.norm(v)
    vs = np.where(np.abs(v) < 1e-15, 0.0, v)
    vs /= np.linalg.norm(vs)
    c["ua"], c["ub"], c["vs"] = R0z.T @ h[5], R0z.T @ v, vs
    c["n01"] = cross(h[0], h[1])
    c["d3"], c["d5"], c["c56"] = g.d3, g.d5, g.c56
    c["wrist6"], c["z6"] = g.wrist_in_6, g.z6_in_6
    c["Tbi"], c["Bi"] = np.linalg.inv(robot.T_world_base), np.linalg.inv(robot.T_6_tool)
    c["BRt"] = robot.T_6_tool[:3, :3].T
    c["a"], c["d"], c["off"] = robot.dh_a, robot.dh_d, robot.dh_theta_offset
    c["ca"], c["sa"] = np.cos(robot.dh_alpha), np.sin(robot.dh_alpha)
    c["b"] = robot.T_6_tool[:3, 3]
    # The link rotations' cos and sin alpha snapped to 0, +-1 within 1e-15 (6e-17 at 90 deg), and
    # the tool rotation's rounding of a signed permutation dropped: no mixing where none is meant.
    cr, sr = c["ca"].copy(), c["sa"].copy()
    on_x = np.abs(sr) < 1e-15
    on_y = ~on_x & (np.abs(cr) < 1e-15)
    cr[on_x], sr[on_x] = np.where(cr[on_x] > 0, 1.0, -1.0), 0.0
    cr[on_y], sr[on_y] = 0.0, np.where(sr[on_y] > 0, 1.0, -1.0)
    c["cr"], c["sr"] = cr, sr
    B = robot.T_6_tool[:3].copy()
    B[:, :3][np.abs(B[:, :3]) < 1e-15] = 0.0
    c["B"], c["Tb"] = B, robot.T_world_base[:3]
    c["lo"], c["hi"] = robot.q_min, robot.q_max
    _level1(robot, c)
    _level2(robot, c)
    K.setflags(write=False)
    return K


def _level1(robot: Robot, c: np.void) -> None:
    """Level 1's starts (Fig. 5 of the paper) and the joint-4 cone into the record ``c``."""
    g = robot.geometry
    starts = np.array([robot.q_min[0], robot.q_max[0]])
    c["q1_start"] = starts
    # E is fixed in link 3: carry its zero-configuration coordinates in frame 3 along to the
    # home pose with joint 1 at each start.
    T3_zero = link_frames(robot, np.zeros((1, 6)))[0, 2]
    e_in_3 = np.linalg.solve(T3_zero, np.append(g.elbow, 1.0))
    for col, q1 in enumerate(starts):
        q = np.array(robot.home, dtype=np.float64)
        q[0] = q1
        c["E_start"][col] = (link_frames(robot, q[None])[0, 2] @ e_in_3)[:3]
    # Largest |q4| the limits allow, as the cone half-angle at the elbow (kept below 90 deg so
    # that the cone stays a cone).
    half = min(float(np.max(np.abs([robot.q_min[3], robot.q_max[3]]))), float(np.deg2rad(89.0)))
    c["ch"], c["sh"] = math.cos(half), math.sin(half)
    c["radial"] = math.sqrt(max(g.d5**2 - g.c56**2, 0.0))


def _level2(robot: Robot, c: np.void) -> None:
    """The level-2 coefficient vectors (see :func:`hiika.level2.coefficients`) into ``c``."""
    g = robot.geometry
    h1, h2 = g.axis_dirs[0], g.axis_dirs[1]
    p = g.elbow - g.shoulder
    m_a = (p @ h2) * h2
    cm = np.array([m_a, p - m_a, cross(h2, p)])
    c["cm"], c["cmh"] = cm, cm @ h1
    c["cmx"] = np.array([cross(mj, h1) for mj in cm])
