"""schemathesis against the live server's /openapi.json: generated requests, positive and
negative, for every operation. No reply may be a 5xx, and every reply must match the
status codes, headers and schemas the document declares."""

from __future__ import annotations

from collections import Counter

import httpx
import pytest
import schemathesis
from hypothesis import HealthCheck, Phase, settings
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    response_headers_conformance,
    response_schema_conformance,
    status_code_conformance,
)

from wayplan.server import BackgroundServer
from wayplan.settings import WayplanSettings
from wayplan.transports.http import create_app

CHECKS = [
    not_a_server_error,
    status_code_conformance,
    content_type_conformance,
    response_headers_conformance,
    response_schema_conformance,
]
MIN_REQUESTS = 300
SENT: Counter[str] = Counter()


def _load_schema() -> schemathesis.BaseSchema:
    # The document the server will serve, built without a server so pytest can create one
    # test per operation at collection time (schemathesis' lazy fixture loader does not
    # work with pytest 9); test_live_document_is_the_one_tested pins the two together.
    config = schemathesis.Config.from_dict(
        {
            "seed": 20260101,  # reproducible runs
            "phases": {
                "examples": {"enabled": True},
                "coverage": {"enabled": True},
                "fuzzing": {"enabled": True},
                "stateful": {"enabled": False},
            },
        }
    )
    return schemathesis.openapi.from_dict(DOCUMENT, config=config)


DOCUMENT = create_app(WayplanSettings(zenoh_enabled=False)).openapi()
schema = _load_schema()


def test_live_document_is_the_one_tested(client: httpx.Client) -> None:
    assert client.get("/openapi.json").json() == DOCUMENT


@schema.parametrize()
@settings(
    max_examples=120,
    phases=[Phase.explicit, Phase.generate],
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=list(HealthCheck),
)
def test_generated_requests_get_documented_replies(case, live: BackgroundServer) -> None:
    SENT[case.operation.label] += 1
    case.call_and_validate(base_url=live.url, checks=CHECKS, timeout=30)


def test_enough_requests_were_generated() -> None:
    """Runs after the generated tests (file order); 300 requests at least, mostly bodies."""
    if not SENT:
        pytest.skip("run together with test_generated_requests_get_documented_replies")
    print(dict(SENT))
    assert sum(SENT.values()) >= MIN_REQUESTS, dict(SENT)
    assert SENT["POST /v1/plan"] >= 100 and SENT["POST /v1/validate-path"] >= 100, dict(SENT)
