"""The real car over REST: GET /api/hardware (is a VESC configured, where) and
POST /api/trials/{id}/end (the operator finishes a hardware trial, then records its outcome).

Starting, aborting, e-stopping and judging a hardware trial use the common routes
(POST /api/trials with vehicle "vesc", .../abort, /api/estop, PUT .../outcome); see server/hardware.py.
"""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, status

from server.deps import RequireToken, SessionDep, SettingsDep, SupervisorDep
from server.errors import AUTH_RESPONSES, ErrorBody
from server.hardware import hardware_info
from server.messages import End
from server.routes.trials import TrialId, get_trial_or_404, trial_public
from server.schemas import AbortPublic, HardwarePublic
from server.tables import TrialState

router = APIRouter(tags=["hardware"])


@router.get("/hardware", operation_id="getHardware", summary="Hardware (VESC) configuration")
def get_hardware(settings: SettingsDep) -> HardwarePublic:
    """Whether vehicle 'vesc' trials can run, and how to configure them when not."""
    return HardwarePublic.model_validate(hardware_info(settings))


@router.post("/trials/{trial_id}/end", dependencies=[RequireToken], operation_id="endTrial",
             summary="End a running hardware trial",
             responses={**AUTH_RESPONSES, 404: {"description": "no such trial", "model": ErrorBody},
                        409: {"description": "not a running hardware trial", "model": ErrorBody}})
def end_trial(trial_id: TrialId, session: SessionDep, supervisor: SupervisorDep) -> AbortPublic:
    """End a running hardware trial normally (the car brakes); it is then done with no outcome
    (``awaiting_outcome``) until the operator records success or collision with PUT .../outcome."""
    t = get_trial_or_404(session, trial_id)
    if t.vehicle != "vesc":
        raise HTTPException(status.HTTP_409_CONFLICT, f"trial {trial_id} is simulated: it ends by itself "
                            "(or POST .../abort); 'end' is for hardware trials (vehicle 'vesc')")
    if t.state != TrialState.RUNNING.value:
        raise HTTPException(status.HTTP_409_CONFLICT, f"trial {trial_id} is {t.state}, not running")
    cur = supervisor.current()
    if cur is None or cur.trial_id != trial_id or not supervisor.command(End(trial_id)):
        raise HTTPException(status.HTTP_409_CONFLICT, f"trial {trial_id} is not running in the worker now")
    return AbortPublic(trial=trial_public(t), detail="end delivered: the car brakes and the trial awaits the "
                       "operator's outcome (PUT /api/trials/{id}/outcome)")
