"""Fixtures of the API tests: one warm app for the session, small limits to probe."""

from __future__ import annotations

import time
from collections.abc import Iterator

import pytest
from api_helpers import make_settings
from fastapi.testclient import TestClient

from api import create_app


def wait_ready(client: TestClient, timeout: float = 120.0) -> None:
    """Poll /readyz until the worker pool is warm."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if client.get("/readyz").status_code == 200:
            return
        time.sleep(0.1)
    raise AssertionError("the worker pool did not become ready")


@pytest.fixture(scope="session")
def client() -> Iterator[TestClient]:
    """A client of one app whose lifespan (and process pool) lives for the session."""
    with TestClient(create_app(make_settings()), raise_server_exceptions=False) as c:
        wait_ready(c)
        yield c


@pytest.fixture()
def bare_client() -> Iterator[TestClient]:
    """A client of an app without its lifespan (no pool): for what never reaches a worker."""
    yield TestClient(create_app(make_settings()), raise_server_exceptions=False)
