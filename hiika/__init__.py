"""HIIKA: exact, complete inverse kinematics for 6-DOF arms with a reduced (offset) wrist.

Public names: :func:`load_robot`, :func:`robot_names`, :func:`robot_from_dict`,
:func:`forward_kinematics`, :func:`solve_ik` (alias :func:`solve`), :class:`Robot`,
:class:`IKResult`, :func:`warm_up` and the errors. See the README for conventions (modified
DH, frames, SI units).
"""

from .errors import HiikaError, InvalidJoints, InvalidPose, InvalidRobot, UnknownRobot
from .kinematics import forward_kinematics, pose_errors
from .result import ELBOW, N_SLOTS, SHOULDER, WRIST, IKResult, slot_name
from .robot import Robot, load_robot, robot_from_dict, robot_names
from .solve import METHODS, solve_ik, warm_up

solve = solve_ik

__all__ = [
    "ELBOW",
    "METHODS",
    "N_SLOTS",
    "SHOULDER",
    "WRIST",
    "HiikaError",
    "IKResult",
    "InvalidJoints",
    "InvalidPose",
    "InvalidRobot",
    "Robot",
    "UnknownRobot",
    "forward_kinematics",
    "load_robot",
    "pose_errors",
    "robot_from_dict",
    "robot_names",
    "slot_name",
    "solve",
    "solve_ik",
    "warm_up",
]
