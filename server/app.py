"""``create_app(settings)``: the FastAPI app (REST under /api, OpenAPI at /docs) and its worker.

Everything is built here, nothing at import time (STYLE.md, point 10): the data dir, the token,
the database (migrated to head, WAL), the supervisor of the worker process (started with the
app's lifespan, stopped with it) and the routers, one per resource.
"""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from importlib import resources
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from fastapi import FastAPI, Response
from fastapi.middleware.cors import CORSMiddleware
from fastapi.responses import FileResponse, HTMLResponse
from fastapi.staticfiles import StaticFiles

from server import db, errors, storage
from server.hub import Hub
from server.limits import BodyLimit, RateLimiter, StatusFastPath, WrongTokenLimiter
from server.registry import available_models
from server.routes import (
    console,
    control,
    experiments,
    health,
    missions,
    models,
    status,
    stream,
    trials,
    vocabulary,
    worlds,
)
from server.routes import hardware as hardware_routes
from server.routes import logs as log_routes
from server.routes import viewer as viewer_routes
from server.settings import Settings, resolve_token
from server.supervisor import Supervisor

log = logging.getLogger(__name__)

# The operator console (static files), package data of ``server`` so a wheel install serves it too.
WEBUI_DIR = Path(str(resources.files("server") / "webui"))

PLACEHOLDER_PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>prednav</title></head>
<body style="font-family: sans-serif; max-width: 40em; margin: 3em auto">
<h1>prednav server</h1>
<p>The operator console is not installed yet. Meanwhile:</p>
<ul>
<li><a href="/docs">/docs</a>: the REST API (OpenAPI), try requests from the browser</li>
<li><a href="/api/status">/api/status</a>: the run state and the running trial</li>
<li><a href="/api/trials">/api/trials</a>: trials and their outcomes</li>
<li><a href="/api/missions">/api/missions</a>: mission and experiment files</li>
<li>/api/stream: live status (WebSocket, or Server-Sent Events with a plain GET)</li>
</ul>
</body></html>
"""


def _version() -> str:
    try:
        return version("prednav")
    except PackageNotFoundError:
        return "0+unknown"


def create_app(settings: Settings | None = None) -> FastAPI:
    """The app for ``settings`` (default: from ``PREDNAV_*`` variables)."""
    settings = settings or Settings.from_env()
    db.check_database(settings.db_path)  # a bad database or data dir: one clear error, nothing touched
    for d in (settings.home, settings.logs_dir, settings.models_dir):
        d.mkdir(parents=True, exist_ok=True)
    token, generated = resolve_token(settings)
    if generated:
        log.warning("generated an API token into %s", settings.token_path)
    url = db.sqlite_url(settings.db_path)
    db.migrate(url)
    engine = db.make_engine(url)
    sessions = db.session_factory(engine)
    db.mark_interrupted(sessions)
    with sessions() as s:
        models.sync_models(s, available_models(settings.home))
    hub = Hub()
    supervisor = Supervisor(settings, sessions, hub)
    view = None
    if settings.start_viewer:  # the viser 3D view (server/viser_view.py), on its own port
        from server.viser_view import ViserView

        view = ViserView(settings, supervisor, token)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        if view is not None:
            view.start()  # before the worker: the first trial already sends what the view needs
        if settings.start_worker:
            supervisor.start()
        try:
            yield
        finally:
            hub.close()
            supervisor.stop()
            if view is not None:
                view.stop()
            engine.dispose()

    app = FastAPI(title="prednav", version=_version(), lifespan=lifespan,
                  description="High-speed navigation with predicted occupancy maps: run trials and "
                  "experiments, watch them live, record outcomes. Mutating calls need "
                  "`Authorization: Bearer <token>`.")
    app.state.settings = settings
    app.state.token = token
    app.state.token_generated = generated
    app.state.engine = engine
    app.state.sessions = sessions
    app.state.hub = hub
    app.state.supervisor = supervisor
    app.state.viewer = view
    app.state.version = _version()

    if settings.cors_origins:
        app.add_middleware(CORSMiddleware, allow_origins=list(settings.cors_origins),
                           allow_methods=["GET", "POST", "PUT"], allow_headers=["Authorization", "Content-Type"])
    app.add_middleware(BodyLimit, max_bytes=settings.max_body_bytes, timeout_s=settings.body_timeout_s)
    rate = settings.status_rate_per_s
    limiter = RateLimiter(rate, burst=max(1.0, 2 * rate)) if rate else None  # two seconds' worth
    app.add_middleware(StatusFastPath, status_json=supervisor.status_json, limiter=limiter)  # outermost: cheapest
    app.state.auth_limiter = WrongTokenLimiter(settings.auth_free_failures, settings.auth_max_backoff_s)

    errors.install_handlers(app)  # every input error a 4xx JSON body, never an echo JSON cannot carry
    errors.document_errors(app)
    storage.install_handlers(app)  # a full disk -> 507, a hung worker -> 503, as JSON (docs/reliability.md)

    for module in (health, status, trials, control, experiments, missions, models, stream, worlds, console,
                   hardware_routes, viewer_routes, vocabulary, log_routes):
        app.include_router(module.router, prefix="/api")

    has_console = (WEBUI_DIR / "index.html").is_file()
    if has_console:
        app.mount("/ui", StaticFiles(directory=WEBUI_DIR), name="ui")

    @app.get("/", response_class=HTMLResponse, include_in_schema=False)
    def home() -> Response:
        if has_console:
            # Origin-Agent-Cluster: the console gets a renderer process of its own, apart from the embedded
            # viser view (same site, another port): a CPU-drawn 3D view then no longer stalls the page that
            # holds the e-stop (press -> answer p95 455 -> 97 ms, docs/reliability.md)
            return FileResponse(WEBUI_DIR / "index.html", headers={"Cache-Control": "no-cache",
                                                                   "Origin-Agent-Cluster": "?1"})
        return HTMLResponse(PLACEHOLDER_PAGE)

    return app
