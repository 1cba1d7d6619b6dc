"""The arm model: presets, read-only arrays, and the family conditions."""

from __future__ import annotations

import tomllib
from importlib import resources

import numpy as np
import pytest

import hiika
from hiika import InvalidRobot, UnknownRobot, robot_from_dict


def paper_dict() -> dict:
    text = (resources.files("hiika") / "robots" / "paper-arm.toml").read_text()
    return tomllib.loads(text)


def test_preset_matches_the_paper_tables(robot):
    assert robot.name == "paper-arm"
    np.testing.assert_allclose(robot.dh_d, [0, 0, 0.2551, 0, 0.2828, 0])
    np.testing.assert_allclose(np.rad2deg(robot.dh_alpha), [0, 90, -90, -90, 90, -90])
    np.testing.assert_allclose(
        np.rad2deg(np.stack([robot.q_min, robot.q_max], 1)),
        [[0, 135], [90, 180], [0, 180], [-45, 90], [-180, 90], [-180, 0]],
    )
    # Appendix A's 6T7.
    np.testing.assert_allclose(
        robot.T_6_flange,
        [[-1, 0, 0, 0.1415], [0, 0, -1, 0], [0, -1, 0, 0], [0, 0, 0, 1]], atol=1e-15,
    )
    g = robot.geometry
    assert g.d3 == pytest.approx(0.2551) and g.d5 == pytest.approx(0.2828)
    assert g.c56 == pytest.approx(0.0, abs=1e-15)


def test_arrays_are_read_only(robot):
    with pytest.raises(ValueError):
        robot.q_min[0] = 1.0
    with pytest.raises(AttributeError):
        robot.name = "other"  # type: ignore[misc]


def test_unknown_preset_lists_the_known_ones():
    with pytest.raises(UnknownRobot, match="paper-arm"):
        hiika.load_robot("no-such-arm")


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda d: d["dh"].__setitem__("a", [0, 0.1, 0, 0, 0, 0]), "shoulder"),
        (lambda d: d["dh"].__setitem__("d", [0, 0, 0.2551, 0.05, 0.2828, 0]), "elbow"),
        (lambda d: d["dh"].__setitem__("a", [0, 0, 0, 0, 0, 0.1]), "wrist"),
        (lambda d: d["dh"].__setitem__("d", [0, 0, 0.0, 0, 0.2828, 0]), "d3"),
        (lambda d: d["dh"].__setitem__("alpha_deg", [0, 0, -90, -90, 90, -90]), "parallel"),
        (lambda d: d["limits"].__setitem__("velocity", [2, 2, 0, 3, 3, 3]), "v_max"),
        (lambda d: d["limits"].__setitem__("position_deg", [[0, 135], [90, 90]] + [[0, 1]] * 4),
         "q_min"),
        (lambda d: d.__setitem__("T_flange_tool", np.diag([2.0, 1, 1, 1]).tolist()), "rigid"),
        # Magnitudes that overflow the geometry in float64: refused, saying which and where.
        (lambda d: d["dh"].__setitem__("d", [0, 0, 1e300, 0, 0.2828, 0]),
         r"dh_d.*entry 3 is 1e\+300: at most 1000 m"),
        (lambda d: d.__setitem__("T_world_base", np.diag([1e200, 1, 1, 1]).tolist()), "rigid"),
        (lambda d: d["limits"].__setitem__("position_deg", [[-1e9, 1e9]] * 6),
         r"q_min.*at most 1000 rad"),
    ],
)
def test_tables_outside_the_family_say_which_condition_fails(edit, match):
    d = paper_dict()
    edit(d)
    with pytest.raises(InvalidRobot, match=match):
        robot_from_dict(d)


def test_tool_and_base_transforms_enter_fk(robot):
    d = paper_dict()
    base = np.eye(4)
    base[:3, 3] = [0.1, -0.2, 0.3]
    tool = np.eye(4)
    tool[2, 3] = 0.05
    d["T_world_base"], d["T_flange_tool"] = base.tolist(), tool.tolist()
    other = robot_from_dict(d)
    q = np.array([0.5, 2.0, 1.0, 0.3, -1.0, -0.5])
    np.testing.assert_allclose(
        hiika.forward_kinematics(other, q), base @ hiika.forward_kinematics(robot, q) @ tool,
        atol=1e-15,
    )


def test_wide_joint_ranges_are_accepted():
    d = paper_dict()
    d["limits"]["position_deg"][5] = [-720, 720]
    r = robot_from_dict(d)
    assert r.q_max[5] - r.q_min[5] > 2 * np.pi
