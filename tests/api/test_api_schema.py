"""schemathesis against the app's own OpenAPI schema, in-process and deterministic.

Every documented operation gets examples generated from the schema (valid and invalid ones,
plus the documented examples, which include real plans); each response must not be a server
error and must match the documented status codes, media types, headers and schemas.
"""

from __future__ import annotations

import time

import hypothesis
import pytest
import schemathesis
from api_helpers import make_settings
from schemathesis.python import asgi
from schemathesis.specs.openapi import checks as openapi_checks

from api import create_app

#: Examples per operation; about 8 operations, so a few hundred cases in all.
MAX_EXAMPLES = 40

app = create_app(make_settings(max_deadline_s=10.0))
schema = schemathesis.openapi.from_asgi("/openapi.json", app)
schema.config.generation.update(max_examples=MAX_EXAMPLES)


@schemathesis.check
def no_internal_error(
    ctx: object, response: schemathesis.Response, case: schemathesis.Case
) -> None:
    """No 500 (a bug) and no 5xx other than the documented 503 (saturated) and 504 (deadline).

    Replaces schemathesis' not_a_server_error, which flags every 5xx: 503 and 504 are part of
    the contract here (bounded admission, enforced deadlines).
    """
    if response.status_code >= 500 and response.status_code not in (503, 504):
        raise AssertionError(f"server error {response.status_code}: {response.text[:500]}")


@pytest.fixture(scope="module", autouse=True)
def _warm_pool() -> None:
    """Start the app's lifespan (schemathesis keeps it for the process) and wait until ready."""
    with asgi.get_client(app) as c:
        end = time.monotonic() + 120
        while c.get("/readyz").status_code != 200:
            assert time.monotonic() < end, "the worker pool did not become ready"
            time.sleep(0.1)


CHECKS = [
    no_internal_error,
    openapi_checks.status_code_conformance,
    openapi_checks.content_type_conformance,
    openapi_checks.response_headers_conformance,
    openapi_checks.response_schema_conformance,
    openapi_checks.negative_data_rejection,
]


@schema.parametrize()
@hypothesis.settings(
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=list(hypothesis.HealthCheck),
    max_examples=MAX_EXAMPLES,
)
def test_every_response_matches_the_schema(case: schemathesis.Case) -> None:
    case.call_and_validate(checks=CHECKS)
