"""A Python client generated from the served document (openapi-python-client), unpatched.

The document is fetched from a real server on loopback (with a bearer token configured), checked
with openapi-spec-validator, turned into a client package, imported, and every operation is
called with it; each response must parse into its typed model (a crash in a generated
``from_dict``, such as a DH ``d`` shadowing the generator's dict ``d``, fails here). A plan is
also sent with an inline robot built from the generated models (the paper arm's data, from its
preset file) and with a request's own joint names.
"""

from __future__ import annotations

import importlib
import json
import math
import os
import subprocess
import sys
import tomllib
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType
from typing import Any

import httpx
import pytest
from openapi_spec_validator import validate

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "system"))
from live_server import LiveServer, live_server  # noqa: E402

pytestmark = pytest.mark.system

TOKEN = "generated-client-token"
GENERATOR = Path(sys.executable).with_name("openapi-python-client")
PRESET = Path(__file__).resolve().parents[2] / "hiika" / "robots" / "paper-arm.toml"
NAMES = ["shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3"]


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    log = tmp_path_factory.mktemp("server") / "server.log"
    with live_server(log, HIIKA_AUTH_TOKEN=TOKEN, HIIKA_WORKERS="1") as s:
        yield s


@pytest.fixture(scope="module")
def document(server: LiveServer) -> dict[str, Any]:
    doc: dict[str, Any] = httpx.get(f"{server.base}/openapi.json", timeout=10).json()
    return doc


@pytest.fixture(scope="module")
def pkg(document: dict[str, Any], tmp_path_factory: pytest.TempPathFactory) -> ModuleType:
    """The generated package ``hiika_client``, imported."""
    root = tmp_path_factory.mktemp("client")
    spec = root / "openapi.json"
    spec.write_text(json.dumps(document))
    out = root / "hiika_client"
    run = subprocess.run(
        [str(GENERATOR), "generate", "--path", str(spec), "--output-path", str(out),
         "--meta", "none"],
        capture_output=True, text=True, timeout=120,
        # The generator formats its output with ruff, the venv's.
        env={**os.environ, "PATH": f"{GENERATOR.parent}{os.pathsep}{os.environ.get('PATH', '')}"},
    )  # fmt: skip
    assert run.returncode == 0, run.stdout + run.stderr
    assert "Warning" not in run.stdout + run.stderr, run.stdout + run.stderr
    sys.path.insert(0, str(root))
    try:
        return importlib.import_module("hiika_client")
    finally:
        sys.path.remove(str(root))


def _api(pkg: ModuleType, tag: str, op: str) -> Any:
    return importlib.import_module(f"{pkg.__name__}.api.{tag}.{op}")


def _models(pkg: ModuleType) -> Any:
    return importlib.import_module(f"{pkg.__name__}.models")


def _authed(pkg: ModuleType, server: LiveServer) -> Any:
    return pkg.AuthenticatedClient(base_url=server.base, token=TOKEN, timeout=60.0)


def _example(document: dict[str, Any], path: str) -> dict[str, Any]:
    examples = document["paths"][path]["post"]["requestBody"]["content"]["application/json"]
    value: dict[str, Any] = next(iter(examples["examples"].values()))["value"]
    return value


def test_the_document_validates(document: dict[str, Any]) -> None:
    validate(document)
    assert document["components"]["securitySchemes"]["HTTPBearer"]["scheme"] == "bearer"
    for path, item in document["paths"].items():
        for op in item.values():
            assert (op.get("security") is not None) == path.startswith("/v1/"), path


def test_every_operation_parses_into_its_model(
    pkg: ModuleType, server: LiveServer, document: dict[str, Any]
) -> None:
    m, client = _models(pkg), _authed(pkg, server)
    robots = _api(pkg, "robots", "list_robots").sync(client=client)
    assert isinstance(robots, m.RobotList) and robots.robots
    name = robots.robots[0].name
    robot = _api(pkg, "robots", "get_robot").sync(name, client=client)
    assert isinstance(robot, m.RobotInfo) and robot.name == name
    assert len(robot.dh.d) == 6
    missing = _api(pkg, "robots", "get_robot").sync("no-such-arm", client=client)
    assert isinstance(missing, m.Problem) and missing.status == 404

    examples = _api(pkg, "examples", "list_examples").sync(client=client)
    assert isinstance(examples, m.ExampleList) and examples.examples
    request = _api(pkg, "examples", "get_example").sync(examples.examples[0].name, client=client)
    assert isinstance(request, m.PlanRequest)

    fk = _api(pkg, "kinematics", "forward_kinematics").sync(
        client=client, body=m.FKRequest.from_dict(_example(document, "/v1/fk")))
    assert isinstance(fk, m.FKResponse)
    ik = _api(pkg, "kinematics", "inverse_kinematics").sync(
        client=client, body=m.IKRequest.from_dict(_example(document, "/v1/ik")))
    assert isinstance(ik, m.IKResponse)

    plan = _api(pkg, "planning", "plan")
    for layout, model in (("columns", m.PlanColumns), ("points", m.PlanPoints),
                          ("ros", m.PlanRos)):  # fmt: skip
        body = m.PlanRequest.from_dict({**request.to_dict(), "layout": layout})
        result = plan.sync(client=client, body=body)
        assert isinstance(result, model), (layout, result)

    ops = "operations"
    assert isinstance(_api(pkg, ops, "healthz").sync(client=client), m.Health)
    assert isinstance(_api(pkg, ops, "readyz").sync(client=client), m.Readiness)
    metrics = _api(pkg, ops, "metrics").sync_detailed(client=client)
    assert metrics.status_code == 200 and b"# TYPE" in metrics.content


def test_without_the_token_a_problem(pkg: ModuleType, server: LiveServer) -> None:
    m = _models(pkg)
    anonymous = pkg.Client(base_url=server.base, timeout=30.0)
    answer = _api(pkg, "robots", "list_robots").sync(client=anonymous)
    assert isinstance(answer, m.Problem) and answer.status == 401


def _inline_paper_arm(m: Any, joint_names: list[str]) -> Any:
    """The paper arm as the generated ``RobotModel``, from its preset file (degrees converted)."""
    arm = tomllib.loads(PRESET.read_text())
    dh, fl, lim = arm["dh"], arm["flange"], arm["limits"]
    return m.RobotModel(
        name="inline-paper-arm",
        joint_names=joint_names,
        # The DH table is documented as a closed map of its columns (api.app._d_last).
        dh=m.DHTable.from_dict({
            "a": dh["a"], "alpha": [math.radians(x) for x in dh["alpha_deg"]], "d": dh["d"],
            "theta_offset": [math.radians(x) for x in dh["theta_offset_deg"]]}),
        flange=m.Flange(a=fl["a"], alpha=math.radians(fl["alpha_deg"]),
                        theta=math.radians(fl["theta_deg"]), d=fl["d"]),
        limits=m.RobotLimits(
            position=[[math.radians(lo), math.radians(hi)] for lo, hi in lim["position_deg"]],
            velocity=lim["velocity"], acceleration=lim["acceleration"], jerk=lim["jerk"]),
    )  # fmt: skip


def _names(result: Any) -> list[list[str]]:
    """Every list of joint names a typed plan result carries."""
    names = [result.joint_names]
    if hasattr(result, "trajectory"):
        names.append(result.trajectory.joint_names)
    return names


def test_an_inline_robot_and_named_joints(
    pkg: ModuleType, server: LiveServer, document: dict[str, Any]
) -> None:
    m, client = _models(pkg), _authed(pkg, server)
    plan = _api(pkg, "planning", "plan")
    example = _example(document, "/v1/plan")
    preset = plan.sync(client=client, body=m.PlanRequest.from_dict(
        {**example, "robot": "paper-arm", "layout": "columns"}))  # fmt: skip
    assert isinstance(preset, m.PlanColumns), preset
    assert preset.joint_names == [f"joint_{i}" for i in range(1, 7)]

    # An inline robot with its own names, typed end to end: the same arm, so the same plan.
    own = [f"axis_{i}" for i in range(1, 7)]
    body = m.PlanRequest.from_dict({**example, "layout": "columns"})
    body.robot = _inline_paper_arm(m, own)
    assert body.to_dict()["robot"]["dh"]["d"] == tomllib.loads(PRESET.read_text())["dh"]["d"]
    inline = plan.sync(client=client, body=body)
    assert isinstance(inline, m.PlanColumns), inline
    assert inline.joint_names == own
    assert len(inline.positions) == len(preset.positions)
    for row, ref in zip(inline.positions, preset.positions, strict=True):
        assert max(abs(x - y) for x, y in zip(row, ref, strict=True)) <= 1e-9

    # A request's names win over the inline model's, in every layout.
    for layout, model in (("columns", m.PlanColumns), ("points", m.PlanPoints),
                          ("ros", m.PlanRos)):  # fmt: skip
        body = m.PlanRequest.from_dict({**example, "layout": layout})
        body.robot, body.joint_names = _inline_paper_arm(m, own), NAMES
        result = plan.sync(client=client, body=body)
        assert isinstance(result, model), (layout, result)
        assert _names(result) == [NAMES] * len(_names(result)), layout

    # And over a preset's; a repeated name is a typed problem located at its index.
    body = m.PlanRequest.from_dict({**example, "layout": "ros", "joint_names": NAMES})
    result = plan.sync(client=client, body=body)
    assert isinstance(result, m.PlanRos) and _names(result) == [NAMES, NAMES]
    body = m.PlanRequest.from_dict({**example, "joint_names": [*NAMES[:5], NAMES[1]]})
    problem = plan.sync(client=client, body=body)
    assert isinstance(problem, m.Problem) and problem.status == 422, problem
    assert [e.loc for e in problem.errors] == [["body", "joint_names", 5]]
