"""HTTP-level behaviour: problem documents for 400/404/405/413/415, headers, auth, CORS, docs."""

from __future__ import annotations

import json
import logging
import time

import pytest
from api_helpers import PROBLEM, assert_problem, make_settings
from fastapi.testclient import TestClient

from api import Settings, create_app
from api.context import request_id_var
from api.examples import POSE_A, Q_A
from api.logs import JsonFormatter, RequestIdFilter


def test_malformed_json_is_400(client: TestClient) -> None:
    resp = client.post(
        "/v1/fk", content=b'{"positions": [[0,0', headers={"content-type": "application/json"}
    )
    assert_problem(resp, 400, ["body"], "json_invalid")


def test_unknown_path_is_404(bare_client: TestClient) -> None:
    assert_problem(bare_client.get("/v1/nothing-here"), 404, ["path"])


def test_wrong_method_is_405_with_allow(bare_client: TestClient) -> None:
    resp = bare_client.post("/v1/robots", json={})
    assert_problem(resp, 405, ["path"])
    assert "GET" in resp.headers["allow"]
    resp = bare_client.get("/v1/plan")
    assert_problem(resp, 405)
    assert resp.headers["allow"] == "POST"


def test_large_body_is_413(bare_client: TestClient) -> None:
    big = json.dumps({"positions": [Q_A] * 20_000})
    assert len(big) > 200_000
    resp = bare_client.post("/v1/fk", content=big, headers={"content-type": "application/json"})
    assert_problem(resp, 413, ["body"], "body_too_large")


def test_large_chunked_body_is_413(bare_client: TestClient) -> None:
    def chunks():
        yield b'{"positions": ['
        for _ in range(20_000):
            yield json.dumps(Q_A).encode() + b","
        yield json.dumps(Q_A).encode() + b"]}"

    resp = bare_client.post(
        "/v1/fk", content=chunks(), headers={"content-type": "application/json"}
    )
    assert "content-length" not in resp.request.headers
    assert_problem(resp, 413, ["body"], "body_too_large")


def test_small_chunked_body_is_replayed(client: TestClient) -> None:
    def chunks():
        yield b'{"positions": '
        yield json.dumps([Q_A]).encode() + b"}"

    resp = client.post(
        "/v1/fk", content=chunks(), headers={"content-type": "application/json"}
    )
    assert resp.status_code == 200, resp.text


@pytest.mark.parametrize("ctype", ["text/plain", "application/x-www-form-urlencoded", None])
def test_non_json_body_is_415(bare_client: TestClient, ctype: str | None) -> None:
    headers = {} if ctype is None else {"content-type": ctype}
    resp = bare_client.post("/v1/fk", content=json.dumps({"positions": [Q_A]}), headers=headers)
    assert_problem(resp, 415, ["header", "content-type"], "unsupported_media_type")


def test_json_with_charset_is_accepted(client: TestClient) -> None:
    headers = {"content-type": "application/json; charset=utf-8"}
    resp = client.post("/v1/fk", content=json.dumps({"positions": [Q_A]}), headers=headers)
    assert resp.status_code == 200


def test_request_id_is_echoed_or_made(bare_client: TestClient) -> None:
    resp = bare_client.get("/healthz", headers={"x-request-id": "cell-7.job-42"})
    assert resp.headers["x-request-id"] == "cell-7.job-42"
    made = bare_client.get("/healthz").headers["x-request-id"]
    assert len(made) == 32
    unsafe = bare_client.get("/healthz", headers={"x-request-id": "a b\x7f" + "x" * 200})
    assert unsafe.headers["x-request-id"] != "a b"
    err = bare_client.get("/v1/robots/nope", headers={"x-request-id": "abc"})
    assert err.headers["x-request-id"] == "abc" and err.json()["request_id"] == "abc"


def test_a_bug_is_a_500_problem_without_internals(
    client: TestClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    import api.worker

    def broken(spec: object) -> object:
        raise RuntimeError("secret detail in /opt/internal/path.py")

    # In the worker (the job runs in the pool; here called in process with the same patch).
    monkeypatch.setattr(api.worker, "resolve_robot", broken)
    body = json.dumps({"positions": [Q_A]}).encode()
    result = api.worker.run_fk(body, 10, 10.0, time.time())
    assert result.problem is not None and result.problem.status == 500
    assert "secret" in result.log_detail  # logged, never answered
    # In the server: a route whose job raises answers a problem without internals.
    from api.pool import WorkerPool

    async def raising(self: object, fn: object, *args: object, timeout: float) -> object:
        raise RuntimeError("secret detail in /opt/internal/path.py")

    monkeypatch.setattr(WorkerPool, "run", raising)
    resp = client.post("/v1/fk", json={"positions": [Q_A]})
    out = assert_problem(resp, 500, ["server"], "internal_error")
    assert "secret" not in resp.text and "/opt" not in resp.text and "Traceback" not in resp.text
    assert out["request_id"] == resp.headers["x-request-id"]


def test_bearer_token_guards_v1_only() -> None:
    c = TestClient(create_app(make_settings(auth_token="s3cret")), raise_server_exceptions=False)
    resp = c.get("/v1/robots")
    assert_problem(resp, 401, ["header", "authorization"], "unauthorized")
    assert resp.headers["www-authenticate"].startswith("Bearer")
    assert_problem(c.get("/v1/robots", headers={"authorization": "Bearer wrong"}), 401)
    assert c.get("/v1/robots", headers={"authorization": "Bearer s3cret"}).status_code == 200
    assert c.get("/healthz").status_code == 200
    assert c.get("/openapi.json").status_code == 200


def test_cors_is_off_unless_configured(bare_client: TestClient) -> None:
    pre = {"origin": "http://cell.local", "access-control-request-method": "POST"}
    resp = bare_client.options("/v1/fk", headers=pre)
    assert "access-control-allow-origin" not in resp.headers
    c = TestClient(create_app(make_settings(cors_origins=["http://cell.local"])))
    resp = c.options("/v1/fk", headers=pre)
    assert resp.headers["access-control-allow-origin"] == "http://cell.local"


def test_settings_come_from_prefixed_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HIIKA_WORKERS", "3")
    monkeypatch.setenv("HIIKA_MAX_WAYPOINTS", "7")
    monkeypatch.setenv("HIIKA_CORS_ORIGINS", '["http://a.local"]')
    monkeypatch.setenv("HIIKA_AUTH_TOKEN", "tok3n-xyz")
    s = Settings()
    assert (s.workers, s.max_waypoints, s.cors_origins) == (3, 7, ["http://a.local"])
    assert s.auth_token is not None and s.auth_token.get_secret_value() == "tok3n-xyz"
    assert "tok3n" not in repr(s) + repr(s.auth_token)
    monkeypatch.setenv("HIIKA_WORKERS", "0")
    with pytest.raises(ValueError):
        Settings()


def test_json_log_lines_carry_the_request_id() -> None:
    record = logging.makeLogRecord({"name": "api", "levelno": 20, "levelname": "INFO",
                                    "msg": "plan %s", "args": ("ok",), "status": 200})  # fmt: skip
    token = request_id_var.set("rid-1")
    try:
        RequestIdFilter().filter(record)
    finally:
        request_id_var.reset(token)
    line = json.loads(JsonFormatter().format(record))
    assert line["request_id"] == "rid-1" and line["msg"] == "plan ok" and line["status"] == 200


def test_access_log_line_has_the_request_id(
    bare_client: TestClient, caplog: pytest.LogCaptureFixture
) -> None:
    with caplog.at_level(logging.INFO, logger="api.access"):
        bare_client.get("/healthz", headers={"x-request-id": "log-me"})
    records = [r for r in caplog.records if r.name == "api.access"]
    assert records and records[-1].status == 200  # type: ignore[attr-defined]
    assert "/healthz" in records[-1].getMessage()
    assert records[-1].request_id == "log-me"  # type: ignore[attr-defined]


def test_docs_pages_use_local_assets_only(bare_client: TestClient) -> None:
    for page in ("/docs", "/redoc"):
        resp = bare_client.get(page)
        assert resp.status_code == 200, page
        html = resp.text
        assert "cdn." not in html and "fonts.googleapis" not in html
        assert "https://" not in html.replace("https://fastapi.tiangolo.com", "")
    html = bare_client.get("/docs").text
    assert "/docs-assets/swagger/swagger-ui-bundle.js" in html
    assert bare_client.get("/docs-assets/swagger/swagger-ui-bundle.js").status_code == 200
    assert bare_client.get("/docs-assets/swagger/swagger-ui.css").status_code == 200
    assert "/docs-assets/redoc/redoc.standalone.js" in bare_client.get("/redoc").text
    assert bare_client.get("/docs-assets/redoc/redoc.standalone.js").status_code == 200


def test_root_leaves_room_for_the_web_page(bare_client: TestClient) -> None:
    resp = bare_client.get("/", follow_redirects=False)
    assert resp.status_code in (200, 307)


def test_openapi_documents_problems_and_examples(bare_client: TestClient) -> None:
    spec = bare_client.get("/openapi.json").json()
    for path, item in spec["paths"].items():
        for method, op in item.items():
            for code, resp in op["responses"].items():
                if code[0] in "45":
                    assert list(resp["content"]) == [PROBLEM], (path, method, code)
            if "requestBody" in op:
                content = op["requestBody"]["content"]["application/json"]
                assert content.get("examples"), (path, method)
                assert {"400", "413", "415", "422"} <= set(op["responses"]), (path, method)
    plan = spec["paths"]["/v1/plan"]["post"]
    assert {"503", "504"} <= set(plan["responses"])
    assert "Problem" in spec["components"]["schemas"]


def test_examples_validate_against_their_models() -> None:
    from api.examples import FK_EXAMPLES, IK_EXAMPLES, plan_examples
    from api.schemas import FKRequest, IKRequest, PlanRequest

    for model, examples in ((FKRequest, FK_EXAMPLES), (IKRequest, IK_EXAMPLES),
                            (PlanRequest, plan_examples())):  # fmt: skip
        for ex in examples.values():
            model.model_validate_json(json.dumps(ex["value"]))


def test_pose_conversion_round_trips() -> None:
    import numpy as np

    from api.convert import matrices_to_pose_dicts
    from api.schemas import Pose
    from planner.request import pose_matrices as poses_to_matrices

    rng = np.random.default_rng(7)
    q = rng.normal(size=(500, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[:4] = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]  # each Shepperd branch
    poses = [Pose.model_validate({"position": {"x": 0.1, "y": -0.2, "z": 0.3},
                                  "orientation": dict(zip("wxyz", qi.tolist(), strict=True))})
             for qi in q]  # fmt: skip
    T = poses_to_matrices(poses)
    back = poses_to_matrices([Pose.model_validate(d) for d in matrices_to_pose_dicts(T)])
    assert np.allclose(back, T, atol=1e-12)
    R = T[:, :3, :3]
    assert np.allclose(np.swapaxes(R, 1, 2) @ R, np.eye(3), atol=1e-12)


def test_example_pose_is_within_schema(bare_client: TestClient) -> None:
    from api.schemas import Pose

    Pose.model_validate(POSE_A)
