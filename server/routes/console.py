"""GET /api/console: what the operator console needs to know about this server (limits, ports).

The console itself (server/webui/, static files) is served at ``/`` by ``create_app``.
"""

from __future__ import annotations

from fastapi import APIRouter, Request
from pydantic import BaseModel, Field

from server.deps import SettingsDep

router = APIRouter(tags=["console"])


class ConsolePublic(BaseModel):
    version: str = Field(description="the prednav package version serving")
    v_max_ceiling: float = Field(description="largest v_max a request may ask for [m/s]")
    viser_port: int = Field(description="port of the live 3D view (viser), on this server's host")
    vehicles: list[str] = Field(description="vehicles a trial may name")


@router.get("/console", operation_id="getConsoleInfo", summary="Console settings",
            description="What the operator console needs at start-up: the server's version, its v_max "
            "ceiling, the 3D view's port and the vehicles a trial may name (no token).")
def console_info(request: Request, settings: SettingsDep) -> ConsolePublic:
    return ConsolePublic(version=request.app.state.version, v_max_ceiling=settings.v_max_ceiling,
                         viser_port=settings.viser_port,
                         vehicles=["sim", "vesc"] if getattr(settings, "vesc_configured", False) else ["sim"])
