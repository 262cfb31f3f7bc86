"""The 3D view (viser, server/viser_view.py): where it is, and replays loaded into it.

``GET /api/viewer`` tells the console the view's URL (on the host the request came to) and its
mode; ``GET /api/trials/{id}/replay`` loads that trial's log into the view and redirects the
browser there (``?redirect=false``: answers the viewer info instead). Loading a replay changes
only what the view shows (the same as its own "load replay" button), so it needs no token.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, HTTPException, Path, Query, Request, status
from fastapi.responses import RedirectResponse, Response
from pydantic import BaseModel, Field

router = APIRouter(tags=["viewer"])

NO_VIEW: dict[int | str, dict[str, Any]] = {409: {"description": "the server runs without the 3D view"}}


class ViewerPublic(BaseModel):
    enabled: bool = Field(description="whether this server runs the 3D view")
    url: str | None = Field(None, description="the view's address for a browser (viser)")
    replay_url: str = Field("/api/trials/{id}/replay", description="open with a trial id to replay it in the view")
    mode: Literal["live", "replay"] | None = Field(None, description="live: follows the running trial; replay: a log")
    live_trial_id: int | None = Field(None, description="the trial the live view follows")
    replay_trial_id: int | None = Field(None, description="the trial whose log is loaded")
    clients: int = Field(0, description="browsers connected to the view")


def _view(request: Request) -> Any:
    view = getattr(request.app.state, "viewer", None)
    if view is None:
        raise HTTPException(status.HTTP_409_CONFLICT, "this server runs without the 3D view "
                            "(prednav serve starts it)")
    return view


@router.get("/viewer", operation_id="getViewer", summary="The 3D view",
            description="Whether this server runs the live 3D view (viser), its address for a browser on "
            "the host the request came to, its mode (live or replay) and how many browsers watch.")
def viewer_info(request: Request) -> ViewerPublic:
    view = getattr(request.app.state, "viewer", None)
    if view is None:
        return ViewerPublic(enabled=False)
    return ViewerPublic(enabled=True, **view.info(request.url.hostname))


@router.get("/trials/{trial_id}/replay", responses={**NO_VIEW, 303: {"description": "to the view"},
                                                     404: {"description": "no such trial, or no log"}},
            response_model=ViewerPublic, operation_id="replayTrial", summary="Replay a trial in the 3D view")
def replay_trial(trial_id: Annotated[int, Path(ge=1, le=2**53, description="the trial's id")], request: Request,
                 redirect: Annotated[bool, Query(description="redirect the browser to the view")] = True) -> Response:
    """Load trial ``trial_id``'s log into the 3D view (replay mode, paused at t = 0)."""
    view = _view(request)
    try:
        view.load_replay(trial_id)
    except LookupError as exc:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(exc)) from None
    except ValueError as exc:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_ENTITY, str(exc)) from None
    info = ViewerPublic(enabled=True, **view.info(request.url.hostname))
    if redirect and info.url:
        return RedirectResponse(info.url, status_code=status.HTTP_303_SEE_OTHER)
    return Response(info.model_dump_json(), media_type="application/json")
