"""HIIKA: exact, complete inverse kinematics for 6-DOF arms with a reduced (offset) wrist.

What the package holds: the arm model and its presets (data files), forward kinematics, the
rotation conversions of the project, and three IK methods: HIIKA (``method="hiika"``, the
paper's two levels made exact and complete), the closed form (``"analytic"``, the cross-check)
and the paper's Algorithm 1 as printed (``"paper"``). It imports numpy, scipy and numba only;
planner and api import it, through the names below, never its modules.

Modules, in pipeline order (all private but through this file):

- ``robot`` the arm model, presets, and ``constants`` the solvers' per-arm record built from it;
  ``kinematics`` FK and the checks of poses and joint vectors; ``rotations`` matrix <->
  quaternion, log and exp; ``errors``.
- ``elementary`` (numba decorator, atan2, cos/sin) and ``subproblems`` (rotations about an axis,
  Paden-Kahan subproblems): the maths every kernel uses.
- ``targets``: a tool pose as W, z6 and the line of elbow points in frame 0.
- ``level1``: the paper's level 1, the constrained reaching estimate of joint 1.
- ``level2`` (the equations in q1, their coefficients, the Newton polish) and ``level2_search``
  (every root over the joint-1 circle): the paper's level 2.
- ``completion``: joints 3-6 from (q1, q2), both elbow-axis branches, singularity flags.
- ``verify``: the limits' 2*pi-equivalents and the FK check against the accuracy bounds.
- ``slots`` the 8 branch slots (which slot a candidate goes to); ``assembly`` the result (the
  FK check of every slot, the repair of failed slots, the reasons); ``result`` the IKResult type.
- ``special_poses``: an elbow point on axis 1, full stretch, partners lost to rounding.
- ``hierarchical`` (HIIKA, both paths), ``closed_form``, ``algorithm1``: the three methods;
  ``solve`` the entry point that batches and routes to them.

Public names: :func:`load_robot`, :func:`robot_names`, :func:`robot_from_dict`,
:func:`forward_kinematics`, :func:`link_frames`, :func:`pose_errors`, :func:`check_poses`,
:func:`check_joints`, :func:`solve_ik` (alias :func:`solve`), :class:`Robot`,
:class:`IKResult`, the slot and singularity names, the accuracy bounds, the rotation
conversions, :func:`warm_up` and the errors. See the README for conventions (modified DH,
frames, SI units).
"""

from .errors import (
    DeadlinePassed,
    HiikaError,
    InvalidJoints,
    InvalidPose,
    InvalidRobot,
    UnknownRobot,
)
from .kinematics import check_joints, check_poses, forward_kinematics, link_frames, pose_errors
from .result import (
    COUPLED_JOINTS,
    ELBOW,
    N_SLOTS,
    SHOULDER,
    SINGULAR_NAMES,
    WRIST,
    IKResult,
    slot_name,
)
from .robot import Robot, load_robot, robot_from_dict, robot_names
from .rotations import (
    matrices_to_quaternions,
    quaternions_to_matrices,
    rotation_exp,
    rotation_log,
)
from .solve import METHODS, SEED_BOUND, solve_ik, warm_up
from .verify import ORIENTATION_TOL, POSITION_TOL

solve = solve_ik

__all__ = [
    "COUPLED_JOINTS",
    "ELBOW",
    "METHODS",
    "N_SLOTS",
    "ORIENTATION_TOL",
    "POSITION_TOL",
    "SHOULDER",
    "SINGULAR_NAMES",
    "WRIST",
    "HiikaError",
    "IKResult",
    "InvalidJoints",
    "InvalidPose",
    "DeadlinePassed",
    "InvalidRobot",
    "Robot",
    "UnknownRobot",
    "check_joints",
    "check_poses",
    "forward_kinematics",
    "link_frames",
    "load_robot",
    "matrices_to_quaternions",
    "pose_errors",
    "quaternions_to_matrices",
    "robot_from_dict",
    "robot_names",
    "rotation_exp",
    "rotation_log",
    "slot_name",
    "solve",
    "SEED_BOUND",
    "solve_ik",
    "warm_up",
]
