"""Live controls of the running trial: e-stop (latched, server-wide), clear, v_max and goal."""

from __future__ import annotations

import math
import threading
from typing import Any

from fastapi import APIRouter, HTTPException, Request, status

from server.deps import RequireToken, SettingsDep, SupervisorDep
from server.errors import AUTH_RESPONSES, ErrorBody
from server.messages import SetGoal, SetVMax
from server.schemas import ControlPublic, EstopPublic, GoalUpdate, VMaxUpdate
from server.specs import check_v_max, spec_from_dict
from server.supervisor import Running, Supervisor
from stack.core import OccupancyGrid, Pose2D

router = APIRouter(tags=["control"])

_grid_lock = threading.Lock()
NO_TRIAL: dict[int | str, dict[str, Any]] = {409: {"description": "no trial is running", "model": ErrorBody}}
# docs/reliability.md: a worker that cannot answer (hung, restarting) is a 503, never "the trial ended"
WORKER_DOWN: dict[int | str, dict[str, Any]] = {
    503: {"description": "the worker is hung or restarting, or did not answer in time; see Retry-After",
          "model": ErrorBody}}
NOT_STORED: dict[int | str, dict[str, Any]] = {
    507: {"description": "the clear could not be stored (e.g. a full disk): the e-stop stays engaged",
          "model": ErrorBody}}


@router.post("/estop", dependencies=[RequireToken], operation_id="engageEstop", summary="Engage the e-stop",
             responses=AUTH_RESPONSES)
async def estop(supervisor: SupervisorDep) -> EstopPublic:
    """Engage the e-stop: the running trial brakes at its next 50 Hz tick (the answer comes when it
    has, or after a bounded wait; at once when the trial has not started driving) and nothing new
    starts until it is cleared. The latch is stored durably (``persisted``): a restart, even after
    a crash, comes up engaged. ``detail`` says why the brake was not acknowledged (no trial, a hung
    or restarting worker, no answer in time). Served on the event loop, never in the thread pool,
    and never rate-limited (docs/reliability.md)."""
    return EstopPublic.model_validate(await supervisor.estop())


@router.post("/estop/clear", dependencies=[RequireToken], operation_id="clearEstop",
             summary="Release the e-stop", responses={**AUTH_RESPONSES, **NOT_STORED})
def clear_estop(supervisor: SupervisorDep) -> EstopPublic:
    """Release the e-stop: the running trial drives on; queued trials may start. The clear is
    stored before it takes effect; one that cannot be stored is refused (507)."""
    supervisor.clear_estop()
    return EstopPublic(engaged=False)


def _running(supervisor: Supervisor) -> Running:
    cur = supervisor.current()
    if cur is None:
        raise HTTPException(status.HTTP_409_CONFLICT, "no trial is running")
    return cur


@router.put("/v_max", dependencies=[RequireToken], responses={**AUTH_RESPONSES, **NO_TRIAL, **WORKER_DOWN},
            operation_id="setVMax", summary="Change the running trial's speed limit")
def set_v_max(body: VMaxUpdate, supervisor: SupervisorDep, settings: SettingsDep) -> ControlPublic:
    """Change the running trial's speed limit (taken at its next replan)."""
    check_v_max(body.v_max, settings.v_max_ceiling)
    cur = _running(supervisor)
    applied = supervisor.command(SetVMax(cur.trial_id, body.v_max))
    return ControlPublic(trial_id=cur.trial_id, applied=applied,
                         detail=f"v_max {body.v_max:g} m/s from the next replan" if applied else "the trial ended")


def _world_grid(request: Request, cur: Running) -> tuple[OccupancyGrid, float]:
    """The running trial's ground truth and the car's half width (cached per trial)."""
    with _grid_lock:
        cached = getattr(request.app.state, "goal_grid", None)
        if cached is not None and cached[0] == cur.trial_id:
            return cached[1], cached[2]
        from stack.runtime.trial import build_world, trial_config

        spec = spec_from_dict(cur.spec)
        config = trial_config(spec)
        grid = build_world(spec, config).grid
        request.app.state.goal_grid = (cur.trial_id, grid, 0.5 * config.vehicle.width_m)
        return grid, 0.5 * config.vehicle.width_m


@router.put("/goal", dependencies=[RequireToken], responses={**AUTH_RESPONSES, **NO_TRIAL, **WORKER_DOWN},
            operation_id="setGoal", summary="Send the running trial to a new goal")
def set_goal(body: GoalUpdate, request: Request, supervisor: SupervisorDep) -> ControlPublic:
    """Send the running trial to a new goal, which must be on the map, free and clear of walls (a
    hardware trial's goal is in the mapper's frame and taken as given); with an optional heading
    ``yaw``, logged and drawn, not planned for (the planner plans to the position)."""
    from stack.runtime.worlds import check_pose

    cur = _running(supervisor)
    if cur.vehicle != "vesc":  # the car has no ground truth: its goal is in the mapper's frame, unchecked
        grid, radius = _world_grid(request, cur)
        check_pose(grid, Pose2D(body.goal[0], body.goal[1], 0.0), radius, "goal")
    yaw = None if body.yaw is None else math.remainder(body.yaw, 2 * math.pi)  # in [-pi, pi]
    applied = supervisor.command(SetGoal(cur.trial_id, body.goal, yaw=yaw))
    heading = "" if yaw is None else f", heading {math.degrees(yaw):.0f} deg"
    return ControlPublic(trial_id=cur.trial_id, applied=applied,
                         detail=f"goal ({body.goal[0]:g}, {body.goal[1]:g}){heading} from the next replan" if applied
                         else "the trial ended")
