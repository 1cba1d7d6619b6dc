"""The web page's server side: the page, plotly.js from the installed package, the examples."""

from __future__ import annotations

import json
import re
from pathlib import Path

from api_helpers import assert_problem
from fastapi.testclient import TestClient

from api.examples import BUNDLE, SOURCE_DIR, examples, make_bundle
from api.schemas import PlanRequest

STATIC = Path(__file__).resolve().parents[2] / "api" / "static"


def test_index_serves_the_viewer_uncached_and_self_contained(bare_client: TestClient) -> None:
    resp = bare_client.get("/")
    assert resp.status_code == 200 and resp.headers["content-type"].startswith("text/html")
    assert resp.headers["cache-control"] == "no-cache"
    scripts = re.findall(r'<(?:script|link)[^>]+(?:src|href)="([^"]+)"', resp.text)
    assert "/assets/plotly.min.js" in scripts and "/static/viewer.js" in scripts
    # Nothing the page loads comes from another host.
    for name in ("index.html", "viewer.js", "viewer.css"):
        text = (STATIC / name).read_text()
        assert not re.search(r"(?:src|href|url)\s*[=(]\s*[\"']?(?:https?:)?//", text), name
        assert 'fetch("http' not in text and "fetch('http" not in text, name
    for asset in ("/static/viewer.js", "/static/viewer.css"):
        assert bare_client.get(asset).status_code == 200


def test_plotly_is_served_from_the_installed_package_with_caching(bare_client: TestClient) -> None:
    import plotly

    shipped = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"
    resp = bare_client.get("/assets/plotly.min.js")
    assert resp.status_code == 200
    assert resp.headers["content-type"].startswith("text/javascript")
    assert "max-age=86400" in resp.headers["cache-control"]
    assert resp.content == shipped.read_bytes()
    etag = {"if-none-match": resp.headers["etag"]}
    again = bare_client.get("/assets/plotly.min.js", headers=etag)
    assert again.status_code == 304 and again.content == b""


def test_the_shipped_bundle_matches_the_request_files() -> None:
    # A tree without the request files (or a package without the bundle) is broken: no skip.
    assert any(SOURCE_DIR.glob("*.json")), f"no request files in {SOURCE_DIR}"
    shipped = json.loads(BUNDLE.read_text())
    assert shipped == make_bundle(), (
        "api/static/examples.json is stale: run `python -m api.examples_bundle`"
    )


def test_the_bundle_is_package_data() -> None:
    # pyproject ships api/static/* (not recursively): the bundle must sit directly in it.
    assert BUNDLE.parent.name == "static" and BUNDLE.parent.parent.name == "api"
    assert not [p for p in STATIC.iterdir() if p.is_dir()], "subdirectories are not shipped"


def test_examples_are_listed_and_served_as_valid_plan_requests(bare_client: TestClient) -> None:
    listed = bare_client.get("/v1/examples")
    assert listed.status_code == 200
    names = [e["name"] for e in listed.json()["examples"]]
    assert names == sorted(examples()) and "square" in names
    for entry in listed.json()["examples"]:
        resp = bare_client.get(f"/v1/examples/{entry['name']}")
        assert resp.status_code == 200
        doc = resp.json()
        assert doc == examples()[entry["name"]]["request"]
        assert len(doc["waypoints"]) == entry["waypoints"] > 0
        PlanRequest.model_validate_json(resp.content)  # strict, as POST /v1/plan reads it


def test_an_unknown_example_is_a_404_problem(bare_client: TestClient) -> None:
    body = assert_problem(bare_client.get("/v1/examples/nope"), 404, ["path", "name"],
                          "unknown_example")  # fmt: skip
    assert "square" in body["detail"]


def test_every_element_the_script_looks_up_is_on_the_page() -> None:
    # viewer.js finds its elements by id ($("...")); a missing one is a TypeError in the browser
    # only when that branch runs (an error response, a response with blends, ...).
    script = (STATIC / "viewer.js").read_text()
    page = (STATIC / "index.html").read_text()
    wanted = set(re.findall(r'\$\("([\w-]+)"\)', script))
    wanted |= set(re.findall(r'"(plot-[\w-]+)"', script))
    ids = set(re.findall(r'\bid="([\w-]+)"', page))
    assert {"plot-tool-speed", "plot-rotation", "roll-table", "segment-speeds"} <= wanted
    assert wanted - ids == set()
