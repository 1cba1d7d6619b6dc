"""Seeded arms of the HIIKA family beyond the paper arm as shipped, for parametrised tests.

The README promises any tool and base transform, theta offsets, other link lengths and joint
ranges of any width (over 2*pi included). Every IK and planning property is run on these too.
Each arm is built from the preset layout (``robot_from_dict``), as an inline arm of the API is.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

import hiika

PAPER_ALPHA_DEG = [0.0, 90.0, -90.0, -90.0, 90.0, -90.0]
#: The paper arm's preset file, as data (degrees as written there).
PAPER_PRESET = tomllib.loads(
    (Path(__file__).resolve().parents[1] / "hiika" / "robots" / "paper-arm.toml").read_text()
)


def inline_paper_arm(**extra: Any) -> dict[str, Any]:
    """The paper arm as a request's inline model, from its preset file (degrees converted
    here, not by the code under test), with ``extra`` keys on top."""
    dh, fl, lim = PAPER_PRESET["dh"], PAPER_PRESET["flange"], PAPER_PRESET["limits"]
    return {
        "name": "inline-paper-arm",
        "dh": {"a": dh["a"], "alpha": [math.radians(x) for x in dh["alpha_deg"]], "d": dh["d"],
               "theta_offset": [math.radians(x) for x in dh["theta_offset_deg"]]},
        "flange": {"a": fl["a"], "alpha": math.radians(fl["alpha_deg"]),
                   "theta": math.radians(fl["theta_deg"]), "d": fl["d"]},
        "limits": {"position": [[math.radians(lo), math.radians(hi)]
                                for lo, hi in lim["position_deg"]],
                   "velocity": lim["velocity"], "acceleration": lim["acceleration"],
                   "jerk": lim["jerk"]},
        **extra,
    }  # fmt: skip


def random_rigid(rng: np.random.Generator, translation: float) -> list[list[float]]:
    """A random rigid transform (uniform rotation by QR, translation within a cube), (4, 4)."""
    A = rng.normal(size=(3, 3))
    Q, R = np.linalg.qr(A)
    Q = Q @ np.diag(np.sign(np.diag(R)))
    if np.linalg.det(Q) < 0:
        Q[:, 0] = -Q[:, 0]
    T = np.eye(4)
    T[:3, :3] = Q
    T[:3, 3] = rng.uniform(-translation, translation, size=3)
    return T.tolist()


def _arm(name: str, seed: int) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    paper = hiika.load_robot("paper-arm").to_dict()
    lim = np.array(paper["limits"]["position"])
    data: dict[str, Any] = {
        "name": name,
        "dh": {"a": [0.0] * 6, "alpha_deg": PAPER_ALPHA_DEG,
               "d": [0.0, 0.0, 0.2551, 0.0, 0.2828, 0.0]},
        "flange": {"a": 0.1415, "alpha_deg": 90.0, "d": 0.0, "theta_deg": 180.0},
        "limits": {"velocity": paper["limits"]["velocity"],
                   "acceleration": paper["limits"]["acceleration"],
                   "jerk": paper["limits"]["jerk"]},
    }  # fmt: skip
    if name == "offset-base-tool":
        # Paper links; base and tool moved and turned; theta offsets with the limits moved
        # by them, so that the physical arm is the paper's.
        off = rng.uniform(-np.pi, np.pi, size=6)
        data["dh"]["theta_offset"] = off.tolist()
        data["T_world_base"] = random_rigid(rng, 0.5)
        data["T_flange_tool"] = random_rigid(rng, 0.12)
        data["limits"]["position"] = (lim - off[:, None]).tolist()
    elif name == "long-wide":
        # Longer links, d5 < d3; joints 1 and 6 turn through more than 2*pi.
        data["dh"]["d"] = [0.0, 0.0, 0.42, 0.0, 0.31, 0.0]
        data["flange"] = {"a": 0.09, "alpha_deg": 90.0, "d": 0.02, "theta_deg": 180.0}
        lim[0] = [-4.0, 4.0]
        lim[5] = [-2 * np.pi - 0.6, 2 * np.pi - 0.2]
        data["limits"]["position"] = lim.tolist()
        data["T_flange_tool"] = random_rigid(rng, 0.1)
    elif name == "ceiling-short":
        # Upper arm shorter than the forearm (d5 > d3), hung from the ceiling, theta offsets,
        # and joint 4 with a range over 2*pi.
        off = rng.uniform(-1.0, 1.0, size=6)
        data["dh"]["d"] = [0.0, 0.0, 0.21, 0.0, 0.33, 0.0]
        data["dh"]["theta_offset"] = off.tolist()
        base = np.eye(4)
        base[:3, :3] = np.diag([1.0, -1.0, -1.0])
        base[:3, 3] = [0.2, -0.1, 1.4]
        data["T_world_base"] = base.tolist()
        data["T_flange_tool"] = random_rigid(rng, 0.08)
        lim = lim - off[:, None]
        lim[3] = [-3.5 - off[3], 3.5 - off[3]]
        data["limits"]["position"] = lim.tolist()
    else:
        raise ValueError(name)
    return data


ARM_NAMES = ("offset-base-tool", "long-wide", "ceiling-short")
_SEEDS = {"offset-base-tool": 101, "long-wide": 202, "ceiling-short": 303}


def arm_dict(name: str) -> dict[str, Any]:
    """The preset-layout description of a test arm (what an inline API arm carries)."""
    return _arm(name, _SEEDS[name])


def arm(name: str) -> hiika.Robot:
    """A test arm by name: ``paper-arm`` (the preset) or one of :data:`ARM_NAMES`."""
    if name == "paper-arm":
        return hiika.load_robot("paper-arm")
    return hiika.robot_from_dict(arm_dict(name))


ALL_ARMS = ("paper-arm", *ARM_NAMES)
