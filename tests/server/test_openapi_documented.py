"""The OpenAPI document is complete: every operation has a summary, a description and an
explicit camelCase operationId; every secured operation documents 401; every property of every
schema has a description. No exceptions list: a new route or field without docs fails here."""

from __future__ import annotations

import re
from typing import Any

import pytest
from fastapi.testclient import TestClient
from server_helpers import make_settings

from server.app import create_app

METHODS = ("get", "post", "put", "delete", "patch")
OPERATION_ID = re.compile(r"^[a-z][A-Za-z0-9]*$")  # camelCase; FastAPI's generated ones have '_'


@pytest.fixture(scope="module")
def spec(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    app = create_app(make_settings(tmp_path_factory.mktemp("home"), start_worker=False))
    with TestClient(app) as c:
        return c.get("/openapi.json").json()


def operations(spec: dict[str, Any]) -> list[tuple[str, str, dict[str, Any]]]:
    return [(method.upper(), path, op) for path, item in spec["paths"].items()
            for method, op in item.items() if method in METHODS]


def test_every_operation_has_summary_description_and_explicit_operation_id(spec: dict[str, Any]) -> None:
    ops = operations(spec)
    assert len(ops) >= 28  # the walk sees the routes (a broken fixture would pass vacuously)
    bad = [f"{m} {p}: summary={op.get('summary')!r} description={op.get('description')!r} "
           f"operationId={op.get('operationId')!r}"
           for m, p, op in ops
           if not op.get("summary") or not op.get("description")
           or not OPERATION_ID.match(op.get("operationId", ""))]
    assert bad == [], "\n".join(bad)
    ids = [op["operationId"] for _, _, op in ops]
    assert len(ids) == len(set(ids)), "operationIds must be unique"


def test_every_secured_operation_documents_401(spec: dict[str, Any]) -> None:
    secured = [(m, p, op) for m, p, op in operations(spec) if op.get("security")]
    assert len(secured) >= 10  # the mutating routes (POST /api/trials, /api/estop, ...)
    bad = [f"{m} {p}" for m, p, op in secured if "401" not in op.get("responses", {})]
    assert bad == [], "secured operations without a 401 response: " + ", ".join(bad)


def _undocumented(name: str, schema: dict[str, Any], where: str, out: list[str]) -> None:
    for prop, sub in (schema.get("properties") or {}).items():
        if not sub.get("description"):
            out.append(f"{where}.{prop}")


def test_every_schema_property_has_a_description(spec: dict[str, Any]) -> None:
    schemas = spec["components"]["schemas"]
    assert "TrialPublic" in schemas and "TrialMetrics" in schemas
    bad: list[str] = []
    for name, schema in schemas.items():
        _undocumented(name, schema, name, bad)
    for m, p, op in operations(spec):  # inline parameters too (query filters, path ids)
        for param in op.get("parameters", []):
            if not param.get("description"):
                bad.append(f"{m} {p} parameter {param['name']}")
    assert bad == [], f"{len(bad)} undocumented:\n" + "\n".join(bad)


def test_responses_are_typed_not_free_form(spec: dict[str, Any]) -> None:
    """metrics, config and spec say what is in them (no bare ``object``)."""
    props = spec["components"]["schemas"]
    trial = props["TrialPublic"]["properties"]
    assert "TrialMetrics" in str(trial["metrics"])
    assert "$ref" in str(trial["config"])
    assert "$ref" in str(props["ExperimentPublic"]["properties"]["spec"])
    assert "Outcome" in str(trial["outcome"])


def test_trial_metrics_mirror_the_runtime_summary() -> None:
    """Every key of TrialResult.summary() (and the hardware summary) that the server stores as metrics
    is a TrialMetrics field, so a new runtime figure cannot be dropped from responses silently."""
    from server.schemas import TrialMetrics
    from server.supervisor import SUMMARY_DROP
    from stack.runtime.hardware_spec import HardwareTrialResult
    from stack.runtime.outcome import Outcome, StageLatency, TrialResult
    from stack.runtime.outcome import TrialMetrics as RuntimeMetrics

    m = RuntimeMetrics(time_to_goal_s=1.0, duration_s=2.0, path_length_m=3.0, max_speed_mps=2.0, mean_speed_mps=1.5,
                       min_clearance_m=0.4, replans=10, plan_failures=1, unknown_share=0.2, predicted_share=0.1,
                       wall_time_s=0.5, mean_tracking_error_m=0.01, max_tracking_error_m=0.03,
                       stage_latency={"rrt": StageLatency(1.0, 2.0, 3.0, 10)})
    for summary in (TrialResult(Outcome.SUCCESS, m, "none", None).summary(),
                    HardwareTrialResult(None, True, m, "none", None).summary()):
        stored = {k: v for k, v in summary.items() if k not in SUMMARY_DROP}
        assert set(stored) <= set(TrialMetrics.model_fields), set(stored) - set(TrialMetrics.model_fields)
        parsed = TrialMetrics.model_validate(stored).model_dump()
        assert all(parsed[k] == v for k, v in stored.items() if k != "stage_latency_ms")
        assert parsed["stage_latency_ms"]["rrt"] == {"p50": 1.0, "p95": 2.0, "max": 3.0}
