"""Error bodies the API sends, their handlers and their OpenAPI entries, in one place.

Every refused request gets a 4xx with a JSON body ``{"detail": ...}``:

    400  the body is not parseable (FastAPI: e.g. JSON nested too deep)
    408  the body did not arrive within the timeout (server/limits.py)
    401  a missing or wrong bearer token (server/deps.py)
    413  the body is too large (server/limits.py)
    422  a body/query/path that fails validation (``detail``: a list naming each field by ``loc``),
         or a request the stack refuses (ConfigError, InvalidPoseError: ``detail`` a sentence;
         UnknownNameError adds ``valid``, the names that exist)
    429  too many wrong tokens from one client (server/deps.py); ``Retry-After`` says when to retry

A validation error may quote what the client sent (``input``); values that JSON cannot carry
(NaN, Infinity, lone UTF-16 surrogates, bytes, objects) are replaced by a safe ``repr`` first,
so the answer is always a 422 and never a 500 from encoding it (issue 22, item 4).

``ERROR_RESPONSES`` and friends are the ``responses=`` entries of these bodies, for route
decorators; ``document_errors(app)`` adds them where a route does not say otherwise.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field

from stack.core import ConfigError, InvalidPoseError, UnknownNameError

MAX_ECHO = 200  # characters of a quoted input kept in an error body


class FieldError(BaseModel):
    """One failed check, as pydantic reports it (``loc``: where, e.g. ["body", "v_max"])."""

    loc: list[str | int] = Field(description="where: body/query/path, then the field's name or index at each level")
    msg: str = Field(description="what is wrong, in a sentence")
    type: str = Field(description="pydantic's error type, e.g. missing, greater_than")
    input: Any = Field(None, description="what was sent there (non-JSON values as safe text)")
    ctx: dict[str, Any] | None = Field(None, description="the check's parameters, e.g. {\"gt\": 0}")


class ErrorBody(BaseModel):
    """The body of every 4xx answer."""

    detail: str | list[FieldError] = Field(description="a sentence, or (422 validation) one entry per field")
    valid: list[str] | None = Field(None, description="UnknownNameError: the names that exist")


def _doc(description: str) -> dict[str, Any]:
    return {"description": description, "model": ErrorBody}


BAD_INPUT = _doc("a field fails validation (detail names it by loc), or the stack refuses the request")
ERROR_RESPONSES: dict[int | str, dict[str, Any]] = {422: BAD_INPUT}
BODY_RESPONSES: dict[int | str, dict[str, Any]] = {
    400: _doc("the body cannot be parsed"), 408: _doc("the body did not arrive in time"),
    413: _doc("the body is larger than the server's limit"), 422: BAD_INPUT}
AUTH_RESPONSES: dict[int | str, dict[str, Any]] = {
    401: _doc("missing or wrong bearer token"), 429: _doc("too many wrong tokens from this client; see Retry-After")}


def safe_text(text: str) -> str:
    """``text`` encodable as UTF-8: a lone surrogate becomes its backslash escape (``\\ud800``)."""
    return text.encode("utf-8", "backslashreplace").decode("utf-8")


def json_safe(value: Any, depth: int = 0) -> Any:
    """``value`` as plain JSON data: non-finite floats, surrogates, bytes and objects as safe text."""
    if value is None or isinstance(value, bool | int):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else repr(value)
    if isinstance(value, str):
        text = safe_text(value)
        return text if len(text) <= MAX_ECHO else text[:MAX_ECHO] + "..."
    if depth > 8:
        return "..."
    if isinstance(value, dict):
        return {str(json_safe(str(k), depth + 1)): json_safe(v, depth + 1) for k, v in list(value.items())[:50]}
    if isinstance(value, list | tuple | set | frozenset):
        return [json_safe(v, depth + 1) for v in list(value)[:50]]
    if isinstance(value, bytes | bytearray):
        return json_safe(bytes(value[:MAX_ECHO]).decode("utf-8", "backslashreplace"), depth + 1)
    return json_safe(str(value) if isinstance(value, BaseException) else repr(value), depth + 1)


def field_errors(errors: Any) -> list[dict[str, Any]]:
    """pydantic's error dicts with every value JSON-safe (``url`` dropped)."""
    out = []
    for e in errors:
        item = {"loc": [p if isinstance(p, int) and not isinstance(p, bool) else json_safe(str(p))
                        for p in e.get("loc", ())],
                "msg": json_safe(str(e.get("msg", ""))), "type": json_safe(str(e.get("type", "")))}
        if "input" in e:
            item["input"] = json_safe(e["input"])
        if e.get("ctx"):
            item["ctx"] = json_safe(e["ctx"])
        out.append(item)
    return out


async def _validation(request: Request, exc: Exception) -> JSONResponse:
    errors = exc.errors() if isinstance(exc, RequestValidationError) else []
    return JSONResponse({"detail": field_errors(errors)}, status_code=422)


async def _unknown(request: Request, exc: Exception) -> JSONResponse:
    valid = list(exc.valid) if isinstance(exc, UnknownNameError) else []
    return JSONResponse({"detail": safe_text(str(exc)), "valid": [safe_text(str(v)) for v in valid]},
                        status_code=422)


async def _bad_input(request: Request, exc: Exception) -> JSONResponse:
    return JSONResponse({"detail": safe_text(str(exc))}, status_code=422)


def install_handlers(app: FastAPI) -> None:
    """The handlers above on ``app`` (the 422 one replaces FastAPI's, which echoes inputs raw)."""
    app.add_exception_handler(RequestValidationError, _validation)
    app.add_exception_handler(UnknownNameError, _unknown)
    app.add_exception_handler(ConfigError, _bad_input)
    app.add_exception_handler(InvalidPoseError, _bad_input)


def document_errors(app: FastAPI, secured: Callable[[dict[str, Any]], bool] | None = None) -> None:
    """Make ``app.openapi()`` list the error answers every operation can give, where its route
    does not list them itself: 422 (with ErrorBody, for routes with parameters or a body), 400, 408
    and 413 (routes with a body), 401 and 429 (routes that need the token)."""

    build = app.openapi  # FastAPI's own (title, tags, servers ... as the app was made), then ours on top
    done = False

    def openapi() -> dict[str, Any]:
        nonlocal done
        schema = build()
        if done:
            return schema
        comps = schema.setdefault("components", {}).setdefault("schemas", {})
        comps.update({k: v for k, v in _component_schemas().items() if k not in comps})
        ref = {"$ref": "#/components/schemas/ErrorBody"}
        for item in schema.get("paths", {}).values():
            for method, op in item.items():
                if method not in ("get", "post", "put", "delete", "patch"):
                    continue
                responses = op.setdefault("responses", {})
                # FastAPI documents its own HTTPValidationError for 422; ours also carries the
                # stack's one-sentence refusals, so the 422 body is ErrorBody everywhere
                wanted: dict[str, str] = {}
                if op.get("parameters") or "requestBody" in op:
                    wanted["422"] = BAD_INPUT["description"]
                if "requestBody" in op:
                    wanted["400"] = "the body cannot be parsed"
                    wanted["408"] = "the body did not arrive in time"
                    wanted["413"] = "the body is larger than the server's limit"
                if op.get("security") or (secured is not None and secured(op)):
                    wanted["401"] = "missing or wrong bearer token"
                    wanted["429"] = "too many wrong tokens from this client; see Retry-After"
                for code, description in wanted.items():
                    entry = responses.setdefault(code, {"description": description})
                    content = entry.setdefault("content", {}).setdefault("application/json", {})
                    schema_ref = content.get("schema")
                    if schema_ref is None or schema_ref == {"$ref": "#/components/schemas/HTTPValidationError"}:
                        content["schema"] = ref
        # FastAPI's own 422 body is referenced nowhere now: drop it (and its item) from the document
        if "HTTPValidationError" not in str(schema.get("paths", {})):
            for name in ("HTTPValidationError", "ValidationError"):
                comps.pop(name, None)
        done = True
        return schema

    app.openapi = openapi  # type: ignore[method-assign]


def _component_schemas() -> dict[str, Any]:
    """ErrorBody and FieldError as OpenAPI component schemas."""
    from pydantic.json_schema import models_json_schema

    _, top = models_json_schema([(ErrorBody, "validation")], ref_template="#/components/schemas/{model}")
    return dict(top.get("$defs", {}))
