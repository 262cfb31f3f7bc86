"""GET /api/trials/{id}/log.mcap: a trial's telemetry log as MCAP with Foxglove's schemas.

The same file ``prednav log export LOG --mcap OUT.mcap`` writes (stack/runtime/tools/mcap_export.py,
default McapExportConfig), made per request from the log as written so far into a temporary file
that is deleted once sent: a running trial's log exports up to its last complete record.
"""

from __future__ import annotations

import logging
import os
import tempfile
from pathlib import Path as FilePath
from typing import Any

from fastapi import APIRouter, HTTPException, status
from fastapi.responses import FileResponse
from starlette.background import BackgroundTask

from server.deps import SessionDep
from server.errors import ErrorBody
from server.routes.trials import TrialId, get_trial_or_404
from stack.core.errors import LogFormatError

log = logging.getLogger(__name__)

router = APIRouter(tags=["trials"])

MCAP_MEDIA_TYPE = "application/octet-stream"  # MCAP has no registered media type; Foxglove opens it by name

_RESPONSES: dict[int | str, dict[str, Any]] = {
    200: {"content": {MCAP_MEDIA_TYPE: {"schema": {"type": "string", "format": "binary"}}},
          "description": "the MCAP file (attachment trial-ID.mcap)"},
    404: {"model": ErrorBody, "description": "no such trial, or it has no log (yet)"},
    409: {"model": ErrorBody, "description": "the log cannot be exported (malformed, or of a newer schema_version)"},
    501: {"model": ErrorBody, "description": "the server lacks the [foxglove] extra (mcap, foxglove-schemas-protobuf)"},
}


@router.get("/trials/{trial_id}/log.mcap", operation_id="getTrialLogMcap", response_class=FileResponse,
            summary="Download a trial's log as MCAP (Foxglove)", responses=_RESPONSES)
def trial_log_mcap(trial_id: TrialId, session: SessionDep) -> FileResponse:
    """The trial's telemetry log converted to MCAP with Foxglove's well-known schemas: the observed,
    predicted and ground-truth maps (foxglove.Grid), map -> base_link (foxglove.FrameTransform on /tf),
    the RRT path, smoothed path and DT trajectory of every replan (foxglove.SceneUpdate), events
    (foxglove.Log) and the command, plan statuses and stage timings on JSON-schema channels; log
    times in ns since the trial's start. Identical to `prednav log export LOG --mcap OUT.mcap`
    (topics, frames and units: docs/log_format.md). Open it in Foxglove: File > Open local file."""
    from stack.runtime.tools.mcap_export import MissingExtraError, export_mcap

    t = get_trial_or_404(session, trial_id)
    path = FilePath(t.log_path) if t.log_path else None
    if path is None or not path.is_file():
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"trial {trial_id} has no log (yet)")
    fd, name = tempfile.mkstemp(prefix=f"prednav-trial-{trial_id}-", suffix=".mcap")
    os.close(fd)
    out = FilePath(name)
    try:
        export_mcap(path, out)
    except MissingExtraError as exc:
        out.unlink(missing_ok=True)
        raise HTTPException(status.HTTP_501_NOT_IMPLEMENTED, str(exc)) from None
    except LogFormatError as exc:
        out.unlink(missing_ok=True)
        raise HTTPException(status.HTTP_409_CONFLICT, f"trial {trial_id}'s log cannot be exported: {exc}") from None
    except BaseException:
        out.unlink(missing_ok=True)
        raise
    return FileResponse(out, media_type=MCAP_MEDIA_TYPE, filename=f"trial-{trial_id}.mcap",
                        background=BackgroundTask(out.unlink, missing_ok=True))
