"""Request examples shown on the docs page and the web page; each one runs as it is.

The two-waypoint path is the forward kinematics of two in-limit, non-singular joint vectors of
``paper-arm`` (degrees (60, 120, 90, 30, -60, -90) and (75, 115, 95, 35, -55, -95)), rounded
to 6 decimals; ``Q_A`` and ``Q_B`` are those degrees in radians, rounded to 6 decimals too.
``tests/api/test_examples_module.py`` checks the poses against an FK of its own.

The request files of the repository's ``examples/`` (the paper's square, a circle, a helix, a
line near the wrist singularity) are shipped inside the package as one file,
``api/static/examples.json``, so that an installed (non-editable) service, in a container for
instance, still has them: ``examples/`` lies outside the package. ``python -m
api.examples_bundle`` rewrites that file from ``examples/*.json``; a test checks that they
agree. A bundle that is missing, unreadable or lacks the square is a broken package: reading it
raises :class:`BundleError` (at the import of the routes, which put the square in the docs), so
the service does not start without its examples.
"""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path
from typing import Any

#: The bundle of example requests shipped as package data.
BUNDLE = Path(__file__).resolve().parent / "static" / "examples.json"
#: Where the repository keeps the request files the bundle is made from.
SOURCE_DIR = Path(__file__).resolve().parents[1] / "examples"

#: One line per example file, for the web page and the docs.
SUMMARIES = {
    "square": "The paper's experiment: a 0.2 m square of 100 points, constant orientation",
    "circle": "A closed circle of radius 0.1 m",
    "helix": "A helix: two turns of radius 0.06 m over 0.08 m",
    "near_singular": "A line passing 0.03 rad from the wrist singularity q5 = -pi/2",
    "sealant_bead": "A sealant bead round a 0.2 x 0.12 m part at 50 mm/s, 5 mm blended "
                    "corners, free rotation about the nozzle axis",
    "square_tool_up": "The paper's square with the tool pointing straight up, made plannable "
                      "by the free rotation about the tool axis",
}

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


class BundleError(RuntimeError):
    """The shipped bundle of example requests is missing, unreadable or malformed."""

    def __init__(self, path: Path, reason: str) -> None:
        """Keep the bundle's path and what is wrong with it."""
        self.path, self.reason = path, reason
        super().__init__(f"example bundle {path}: {reason} (a broken package: the bundle is "
                         "package data, written by `python -m api.examples_bundle`)")  # fmt: skip


def make_bundle(source_dir: Path = SOURCE_DIR) -> dict[str, dict[str, Any]]:
    """The bundle document of ``source_dir/*.json``: name -> ``{"summary", "request"}``."""
    out: dict[str, dict[str, Any]] = {}
    for path in sorted(source_dir.glob("*.json")):
        request = json.loads(path.read_text())
        n = len(request.get("waypoints", []))
        summary = SUMMARIES.get(path.stem, path.stem.replace("_", " "))
        out[path.stem] = {"summary": f"{summary} ({n} waypoints)", "request": request}
    return out


def read_bundle(path: Path) -> dict[str, dict[str, Any]]:
    """The bundle document at ``path``: name -> ``{"summary": str, "request": dict}``.

    Raises:
        BundleError: the file is missing or unreadable, is not JSON, or is not such a mapping.
    """
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise BundleError(path, f"cannot be read: {err}") from err
    if not isinstance(doc, dict) or not doc:
        raise BundleError(path, "is not a non-empty JSON object")
    for name, entry in doc.items():
        if not (isinstance(entry, dict) and isinstance(entry.get("summary"), str)
                and isinstance(entry.get("request"), dict)):  # fmt: skip
            raise BundleError(path, f"entry {name!r} is not {{'summary': str, 'request': {{...}}}}")
    return doc


@lru_cache(maxsize=1)
def examples() -> dict[str, dict[str, Any]]:
    """The shipped example requests: name -> ``{"summary": str, "request": dict}``.

    Raises:
        BundleError: the shipped bundle (:data:`BUNDLE`) is missing, unreadable or malformed.
    """
    return read_bundle(BUNDLE)


def example(name: str) -> dict[str, Any] | None:
    """The request of one shipped example, or None when there is no example of that name.

    Raises:
        BundleError: the shipped bundle is missing, unreadable or malformed.
    """
    entry = examples().get(name)
    return None if entry is None else entry["request"]


def square() -> dict[str, Any]:
    """The paper's square request (``examples/square.json``, as shipped in the bundle).

    Raises:
        BundleError: the shipped bundle is missing, unreadable, malformed or has no square.
    """
    doc = example("square")
    if doc is None:
        raise BundleError(BUNDLE, f"has no 'square' example (it has: {', '.join(examples())})")
    return doc


def plan_examples() -> dict[str, dict[str, Any]]:
    """Named OpenAPI examples of the plan request."""
    return {
        "square": {"summary": "The paper's square (examples/square.json)", "value": square()},
        "two_points": {
            "summary": "A short straight move on paper-arm",
            "value": TWO_POINTS,
        },
        "two_points_as_points": {
            "summary": "The same, as trajectory_msgs/JointTrajectory points",
            "value": {**TWO_POINTS, "layout": "points"},
        },
    }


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
