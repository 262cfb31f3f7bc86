"""Schemathesis over the OpenAPI schema (ASGI, no worker, with and without the token): no input
makes the server answer 5xx, and every answer is one the OpenAPI document lists (status code,
content type, headers, body schema: schemathesis' response-conformance checks).

Bounded: the fast test runs a few dozen examples per operation; the slow one (``-m slow``,
issue 22) at least 5,000 cases in all, in a few minutes.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import pytest
import schemathesis
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from schemathesis import GenerationMode
from schemathesis.checks import (
    content_type_conformance,
    not_a_server_error,
    response_headers_conformance,
    response_schema_conformance,
    status_code_conformance,
)
from server_helpers import AUTH, make_settings

from server.app import create_app

CHECKS = [not_a_server_error, status_code_conformance, content_type_conformance, response_headers_conformance,
          response_schema_conformance]
# in all, over the operations that take input (those that need the token: sent with and without it)
SLOW_CASES = int(os.environ.get("PREDNAV_FUZZ_CASES", "5000"))

# schemathesis parametrises at collection, so the app (its own temp data dir, no worker) is built here
_home = Path(tempfile.mkdtemp(prefix="prednav-fuzz-")) / "home"
schema = schemathesis.openapi.from_asgi("/openapi.json", create_app(make_settings(_home, start_worker=False)))
_operations = [r.ok() for r in schema.get_all_operations() if r.ok().path != "/api/stream"]
_with_input = [op for op in _operations if op.definition.raw.get("parameters") or "requestBody" in op.definition.raw]
SLOW_PER_OPERATION = -(-SLOW_CASES * 11 // 10 // len(_with_input))  # 10% spare: hypothesis may stop early


def _call_and_check(case: schemathesis.Case) -> None:
    secured = bool(case.operation.definition.raw.get("security"))  # without the token: a 401, checked too
    for headers in ((AUTH, {}) if secured else (AUTH,)):
        response = case.call(headers=headers)
        assert response.status_code < 500, f"{case.method} {case.formatted_path} -> {response.status_code}: " \
                                           f"{response.text[:500]}"
        case.validate_response(response, checks=CHECKS)


@schema.exclude(path="/api/stream").parametrize()
@settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))
def test_no_input_gives_a_server_error(case: schemathesis.Case) -> None:
    _call_and_check(case)


@pytest.mark.slow
def test_5000_cases_conform_and_never_500() -> None:
    """At least SLOW_CASES cases (valid and invalid inputs) over the operations that take input,
    each one checked as above; one test so that the count itself is asserted."""
    ran = {"cases": 0}
    seconds: dict[str, float] = {}
    for op in _with_input:
        t0 = time.monotonic()
        strategy = st.one_of(op.as_strategy(GenerationMode.POSITIVE), op.as_strategy(GenerationMode.NEGATIVE))

        @given(case=strategy)
        @settings(max_examples=SLOW_PER_OPERATION, deadline=None, suppress_health_check=list(HealthCheck),
                  database=None, phases=[Phase.generate])
        def run(case: schemathesis.Case) -> None:
            ran["cases"] += 1
            _call_and_check(case)

        run()
        seconds[op.label] = round(time.monotonic() - t0, 1)
    print(f"{ran['cases']} cases; seconds per operation: {seconds}")  # noqa: T201 (shown with -s)
    assert ran["cases"] >= SLOW_CASES, (ran, seconds)
