"""Dependencies of the routes, as ``Annotated`` aliases (``SessionDep``, ``SupervisorDep``, ...).

Everything lives on ``app.state`` (built by ``create_app``); nothing here is global.
Mutating routes depend on ``RequireToken``: ``Authorization: Bearer <token>``. The cheap ones are
``async`` so that they run on the event loop, not a thread-pool hop each (the e-stop path counts).
"""

from __future__ import annotations

import hmac
import math
from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, HTTPException, Request, status
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy.orm import Session

from server.limits import WrongTokenLimiter
from server.settings import Settings
from server.supervisor import Supervisor

_bearer = HTTPBearer(auto_error=False, description="the server's token (printed at first start; "
                                                   "PREDNAV_HOME/token or PREDNAV_TOKEN)")


def get_session(request: Request) -> Iterator[Session]:
    with request.app.state.sessions() as session:
        yield session


async def get_settings(request: Request) -> Settings:
    return request.app.state.settings


async def get_supervisor(request: Request) -> Supervisor:
    return request.app.state.supervisor


async def require_token(request: Request,
                  creds: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]) -> None:
    """401 without the right token; 429 while this client waits out its wrong ones (server/limits.py)."""
    if creds is None or creds.scheme.lower() != "bearer":
        raise HTTPException(status.HTTP_401_UNAUTHORIZED, "missing bearer token: send 'Authorization: Bearer <token>'",
                            headers={"WWW-Authenticate": "Bearer"})
    limiter: WrongTokenLimiter | None = getattr(request.app.state, "auth_limiter", None)
    client = request.client.host if request.client is not None else "unknown"
    if limiter is not None and (wait := limiter.wait_s(client)) > 0:
        raise HTTPException(status.HTTP_429_TOO_MANY_REQUESTS,
                            f"too many wrong bearer tokens from {client}: retry in {math.ceil(wait)} s",
                            headers={"Retry-After": str(math.ceil(wait))})
    given = creds.credentials.encode("utf-8", "backslashreplace")
    if not hmac.compare_digest(given, request.app.state.token.encode()):
        if limiter is not None:
            limiter.failed(client)
        raise HTTPException(status.HTTP_401_UNAUTHORIZED, "wrong bearer token", headers={"WWW-Authenticate": "Bearer"})
    if limiter is not None:
        limiter.succeeded(client)


SessionDep = Annotated[Session, Depends(get_session)]
SettingsDep = Annotated[Settings, Depends(get_settings)]
SupervisorDep = Annotated[Supervisor, Depends(get_supervisor)]
RequireToken = Depends(require_token)
