"""GET /api/status: the run state and the running trial's latest snapshot, from memory (no I/O).

The JSON is cached by the supervisor and rebuilt only when the state changes (about 5 Hz while a
trial runs), so that many clients polling it cost little.
"""

from __future__ import annotations

from fastapi import APIRouter, Response

from server.deps import SupervisorDep
from server.schemas import StatusPublic

router = APIRouter(tags=["status"])


@router.get("/status", response_model=StatusPublic, operation_id="getStatus", summary="Run state",
            description="Idle or running, the e-stop, the queue length, and the running trial's latest "
            "snapshot (pose, speed, goal, path, stage times). Served from memory; rebuilt about 5 Hz "
            "while a trial runs, so polling it is cheap.")
async def get_status(supervisor: SupervisorDep) -> Response:
    return Response(supervisor.status_json(), media_type="application/json")
