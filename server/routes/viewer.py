"""The 3D view (viser, server/viser_view.py): where it is, and replays loaded into it.

Every browser has a view of its own, named by a key (server/viser_view.py). ``GET /api/viewer``
tells the console the view's URL (on the host the request came to) and, with ``?view=<key>``, that
view's address and mode; ``GET /api/trials/{id}/replay`` loads that trial's log into view ``key``
(a new view when none is given, so a replay opened in a new tab leaves every other browser live) and
redirects the browser there (``?redirect=false``: answers the viewer info instead);
``POST /api/viewer/views/{key}/live`` takes a view back to the live trial. These change only what
one view shows (the same as its own "load replay" button), so they need no token.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, HTTPException, Path, Query, Request, status
from fastapi.responses import RedirectResponse, Response
from pydantic import BaseModel, Field

from server.viser_view import VIEW_KEY

router = APIRouter(tags=["viewer"])

NO_VIEW: dict[int | str, dict[str, Any]] = {409: {"description": "the server runs without the 3D view"}}


class ViewerPublic(BaseModel):
    enabled: bool = Field(description="whether this server runs the 3D view")
    url: str | None = Field(None, description="the view's address for a browser (viser)")
    replay_url: str = Field("/api/trials/{id}/replay", description="open with a trial id to replay it in the view")
    view: str | None = Field(None, description="the view these fields describe (its key), when one was named")
    mode: Literal["live", "replay"] | None = Field(None, description="the view's mode: live follows the running "
                                                   "trial, replay shows a log")
    live_trial_id: int | None = Field(None, description="the trial the live view follows")
    replay_trial_id: int | None = Field(None, description="the trial whose log is loaded")
    clients: int = Field(0, description="browsers connected to the 3D view")
    view_clients: int = Field(0, description="browsers showing the named view")


ViewKey = Annotated[str | None, Query(pattern=VIEW_KEY.pattern,
                                      description="a view's key (1-64 letters, digits, '-' or '_'): each "
                                      "browser's view is private, the console names its own")]


def _view(request: Request) -> Any:
    view = getattr(request.app.state, "viewer", None)
    if view is None:
        raise HTTPException(status.HTTP_409_CONFLICT, "this server runs without the 3D view "
                            "(prednav serve starts it)")
    return view


@router.get("/viewer", operation_id="getViewer", summary="The 3D view",
            description="Whether this server runs the live 3D view (viser), its address for a browser on "
            "the host the request came to, its mode (live or replay) and how many browsers watch.")
def viewer_info(request: Request, view: ViewKey = None) -> ViewerPublic:
    viewer = getattr(request.app.state, "viewer", None)
    if viewer is None:
        return ViewerPublic(enabled=False)
    return ViewerPublic(enabled=True, **viewer.info(request.url.hostname, view))


@router.get("/trials/{trial_id}/replay", responses={**NO_VIEW, 303: {"description": "to the view"},
                                                     404: {"description": "no such trial, or no log"}},
            response_model=ViewerPublic, operation_id="replayTrial", summary="Replay a trial in the 3D view")
def replay_trial(trial_id: Annotated[int, Path(ge=1, le=2**53, description="the trial's id")], request: Request,
                 redirect: Annotated[bool, Query(description="redirect the browser to the view")] = True,
                 view: ViewKey = None) -> Response:
    """Load trial ``trial_id``'s log into view ``view`` (a new view when none is named; replay mode,
    paused at t = 0). Other browsers' views are untouched."""
    viewer = _view(request)
    try:
        key = viewer.load_replay(trial_id, view)
    except LookupError as exc:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(exc)) from None
    except ValueError as exc:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_ENTITY, str(exc)) from None
    info = ViewerPublic(enabled=True, **viewer.info(request.url.hostname, key))
    if redirect and info.url:
        return RedirectResponse(info.url, status_code=status.HTTP_303_SEE_OTHER)
    return Response(info.model_dump_json(), media_type="application/json")


@router.post("/viewer/views/{key}/live", responses=NO_VIEW, response_model=ViewerPublic,
             operation_id="viewLive", summary="Take a view back to the live trial")
def view_live(key: Annotated[str, Path(pattern=VIEW_KEY.pattern, description="the view's key")],
              request: Request) -> ViewerPublic:
    """View ``key`` leaves its replay and follows the running trial again (its browsers only)."""
    viewer = _view(request)
    viewer.show_live(key)
    return ViewerPublic(enabled=True, **viewer.info(request.url.hostname, key))
