"""GET /api/health: is the server up, does the database answer, is the worker alive and answering,
is storage healthy. ``degraded`` (still a 200: the server answers) names what is wrong in the
``worker`` and ``storage`` fields (docs/reliability.md). GET /api/auth: is this bearer token the
server's (the console checks a token when it is entered, before it shows it as set)."""

from __future__ import annotations

from fastapi import APIRouter, Request
from sqlalchemy import text

from server.deps import RequireToken, SessionDep, SupervisorDep
from server.errors import AUTH_RESPONSES
from server.schemas import AuthPublic, HealthPublic, StorageInfo, WorkerInfo

router = APIRouter(tags=["health"])


@router.get("/health", operation_id="getHealth", summary="Health check",
            description="Whether the server is up, its database answers, its trial worker is alive and "
            "storage is healthy; 'degraded' (still a 200) names what is wrong (no token; cheap to poll).")
def health(request: Request, session: SessionDep, supervisor: SupervisorDep) -> HealthPublic:
    session.execute(text("SELECT 1"))
    st = supervisor.status()
    worker = WorkerInfo.model_validate(st["worker"])
    storage = StorageInfo.model_validate(st["storage"])
    runs_worker = request.app.state.settings.start_worker  # without one (API-only), "not alive" is expected
    bad = (runs_worker and (worker.hung or not worker.alive)) or not storage.ok
    return HealthPublic(status="degraded" if bad else "ok", version=request.app.state.version, database="ok",
                        worker=worker, storage=storage, estop=st["estop"])


@router.get("/auth", dependencies=[RequireToken], responses=AUTH_RESPONSES, operation_id="checkToken",
            summary="Check a bearer token",
            description="200 when the request's bearer token is the server's, 401 when it is missing or wrong "
            "(counted like any wrong token: repeated ones are answered 429). Changes nothing.")
async def check_token() -> AuthPublic:
    return AuthPublic(ok=True, detail="the bearer token is right")
