"""Request examples shown on the docs page; each one runs as it is.

The two-waypoint path is the forward kinematics of two in-limit, non-singular joint vectors of
``paper-arm`` (degrees (60, 120, 90, 30, -60, -90) and (75, 115, 95, 35, -55, -95)), rounded
to 6 decimals. The paper's square is read from ``examples/square.json`` when the repository
holds it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

_SQUARE = Path(__file__).resolve().parents[1] / "examples" / "square.json"

Q_A = [1.047198, 2.094395, 1.570796, 0.523599, -1.047198, -1.570796]
Q_B = [1.308997, 2.007129, 1.658063, 0.610865, -0.959931, -1.658063]
POSE_A = {
    "position": {"x": -0.453301, "y": -0.360841, "z": -0.311277},
    "orientation": {"w": 0.064705, "x": 0.948588, "y": 0.194114, "z": 0.241481},
}
POSE_B = {
    "position": {"x": -0.366311, "y": -0.457258, "z": -0.284088},
    "orientation": {"w": 0.119398, "x": 0.911374, "y": 0.267372, "z": 0.289231},
}

TWO_POINTS: dict[str, Any] = {
    "robot": "paper-arm",
    "start": {"positions": Q_A},
    "waypoints": [POSE_A, POSE_B],
    "sample_period": 0.004,
    "layout": "columns",
}


def square() -> dict[str, Any] | None:
    """The paper's square request, or None when ``examples/square.json`` is absent."""
    try:
        doc = json.loads(_SQUARE.read_text())
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) else None


def plan_examples() -> dict[str, dict[str, Any]]:
    """Named OpenAPI examples of the plan request."""
    out = {
        "two_points": {
            "summary": "A short straight move on paper-arm",
            "value": TWO_POINTS,
        },
        "two_points_as_points": {
            "summary": "The same, as trajectory_msgs/JointTrajectory points",
            "value": {**TWO_POINTS, "layout": "points"},
        },
    }
    sq = square()
    if sq is not None:
        out = {"square": {"summary": "The paper's square (examples/square.json)", "value": sq},
               **out}  # fmt: skip
    return out


FK_EXAMPLES = {
    "two_vectors": {
        "summary": "Two joint vectors of paper-arm",
        "value": {"robot": "paper-arm", "positions": [Q_A, Q_B]},
    }
}

IK_EXAMPLES = {
    "two_poses": {
        "summary": "Every solution of two poses of paper-arm",
        "value": {"robot": "paper-arm", "poses": [POSE_A, POSE_B], "method": "hiika"},
    },
    "analytic_with_seed": {
        "summary": "The analytic solver with a seed",
        "value": {"robot": "paper-arm", "poses": [POSE_A], "method": "analytic", "seed": Q_A},
    },
}
