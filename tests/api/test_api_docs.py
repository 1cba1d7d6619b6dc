"""The ReDoc page loads nothing from outside the server, its footer logo included."""

from __future__ import annotations

import re

from fastapi.testclient import TestClient

#: An absolute address of an image, in a script or a page.
IMAGE_URL = re.compile(rb"https?://[^\s\"'()]+\.(?:svg|png|gif|jpe?g|webp|ico)")


def test_the_redoc_bundle_loads_no_image_from_outside(bare_client: TestClient) -> None:
    resp = bare_client.get("/docs-assets/redoc/redoc.standalone.js")
    assert resp.status_code == 200
    assert resp.headers["content-type"].startswith("text/javascript")
    assert len(resp.content) > 100_000  # the bundle, not a stub
    assert b"cdn.redoc.ly" not in resp.content
    assert IMAGE_URL.findall(resp.content) == []
    assert b"redocly logo" in resp.content  # the footer is still there, with a local image


def test_the_redoc_page_allows_images_from_the_server_only(bare_client: TestClient) -> None:
    resp = bare_client.get("/redoc")
    assert resp.status_code == 200
    csp = resp.headers["content-security-policy"]
    assert csp.split()[0] == "img-src" and "https:" not in csp and "*" not in csp
