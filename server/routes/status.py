"""GET /api/status: the run state and the running trial's latest snapshot, from memory (no I/O).

The JSON is cached by the supervisor and rebuilt only when the state changes (about 5 Hz while a
trial runs). ``server.limits.StatusFastPath`` answers it before the router, with a per-client
rate limit (``Settings.status_rate_per_s``); this route documents it and answers without it.
"""

from __future__ import annotations

from fastapi import APIRouter, Response

from server.deps import SupervisorDep
from server.errors import ErrorBody
from server.schemas import StatusPublic

router = APIRouter(tags=["status"])


@router.get("/status", response_model=StatusPublic, operation_id="getStatus", summary="Run state",
            description="Idle or running, the e-stop, the queue length, and the running trial's latest "
            "snapshot (pose, speed, goal, path, stage times). Served from memory; rebuilt about 5 Hz "
            "while a trial runs. Rate-limited per client address (default 20 requests/s, bursts of 40; "
            "`PREDNAV_STATUS_RATE_PER_S`, 0 for none): beyond it 429 with `Retry-After`, so that a "
            "runaway poller cannot starve the control routes. Follow `/api/stream` for live updates.",
            responses={429: {"description": "over the per-client rate limit; see Retry-After", "model": ErrorBody}})
async def get_status(supervisor: SupervisorDep) -> Response:
    return Response(supervisor.status_json(), media_type="application/json")
