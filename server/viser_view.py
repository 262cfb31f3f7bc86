"""The live 3D view (viser) of ``prednav serve``: the running trial as in the paper's Fig. 7, click
to set the goal (token-gated), and replay of any logged trial.

Data flow: the worker sends ``Maps`` (PNG grids, only when they changed, <= 1 Hz), ``View`` (car
state every replan; the plan only when new) and ``Scene`` (the log header with the truth, once per
trial) events (server/messages.py); the supervisor hands View/Scene to ``on_worker_event`` and the Hub hands
``status``/``maps``/``trial`` messages to ``on_hub``. Both only enqueue (they run on the supervisor
thread); the view's own thread coalesces what queued and draws (server/viser_scene.py), so neither
the loop nor the supervisor waits on rendering or on slow browsers.

Each browser has a view of its own (``ClientView``): its own scene (viser's per-client scene), replay,
camera follow, layer toggles and goal token; opening a replay in one tab leaves every other on the
live trial. A view is named by a key in its WebSocket path (``?websocket=ws://host:port/view/<key>``,
the address ``info`` gives): what a view shows is kept under its key, so a reconnect or reload comes
back to it, and the REST replay route can load a trial into one view (the console's) and no other.
The ground grid is the one shared node. Bound to ``Settings.host`` (127.0.0.1 by default) on
``Settings.viser_port``.
"""

from __future__ import annotations

import logging
import math
import queue
import re
import secrets
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from server.messages import Scene, SetGoal, View, ViewEvent
from server.replay import SPEEDS, ReplayLog, ReplayPlayer, load_log
from server.settings import Settings
from server.supervisor import Supervisor
from server.viser_scene import LAYERS, TrialScene
from stack.core import InvalidPoseError, OccupancyGrid, Pose2D
from stack.runtime.telemetry import decode_grid

log = logging.getLogger(__name__)

TICK_S = 0.1  # the view thread's period (replay frame rate, follow camera)
TRAIL_MAX = 5000  # live trail vertices kept
FOLLOW_BACK_M, FOLLOW_UP_M = 3.0, 4.0  # follow camera: behind and above the car [m]
FRAME_WHOLE_MAX_M = 25.0  # a map up to this size is framed whole; a larger one around the car's start
START_BACK_M, START_UP_M = 6.0, 9.0  # that start camera: behind and above the start pose [m]
VIEW_KEY_CHARS = r"[A-Za-z0-9_-]{1,64}"  # a view's key (also the REST routes' pattern)
VIEW_KEY = re.compile(rf"^{VIEW_KEY_CHARS}$")
VIEW_PATH = re.compile(rf"^/view/({VIEW_KEY_CHARS})/?$")
VIEWS_KEPT = 256  # view keys remembered (what each shows); the oldest is forgotten first
LOGS_KEPT = 4  # parsed replay logs kept (several views replaying one trial parse it once)


@dataclass
class ViewPrefs:
    """What one view shows, kept under its key so that a reconnect or reload comes back to it."""

    follow: bool = False
    layers: dict[str, bool] = field(default_factory=lambda: {n: d for n, (_, _, d) in LAYERS.items()})
    replay_id: int | None = None
    replay_t_s: float = 0.0
    speed: float = 1.0


class ClientView:
    """One browser's private view: its scene, its replay player and its GUI handles."""

    def __init__(self, client: Any, key: str, prefs: ViewPrefs) -> None:
        self.client = client
        self.key = key
        self.prefs = prefs
        self.scene = TrialScene(client.scene)
        for name, on in prefs.layers.items():
            self.scene.set_visible(name, on)
        self.player: ReplayPlayer | None = None
        self.armed = False  # may set the goal by clicking (token typed into this browser's field)
        self.gui: dict[str, Any] = {}


def _behind(client: Any, x: float, y: float, yaw: float, back_m: float, up_m: float, ahead_m: float = 0.0) -> None:
    """A browser's camera ``back_m`` behind and ``up_m`` above a pose, looking ``ahead_m`` past it
    (position first: setting it shifts look_at along, viser's CameraHandle; call inside atomic())."""
    c, sn = math.cos(yaw), math.sin(yaw)
    client.camera.position = (x - back_m * c, y - back_m * sn, up_m)
    client.camera.look_at = (x + ahead_m * c, y + ahead_m * sn, 0.0)


class ViserView:
    """Owns the viser server, the live trial's state and one ClientView per connected browser."""

    def __init__(self, settings: Settings, supervisor: Supervisor, token: str) -> None:
        self.settings = settings
        self.supervisor = supervisor
        self._token = token
        self._inbox: queue.Queue[ViewEvent | dict[str, Any]] = queue.Queue()  # worker events, hub messages
        self._stop = threading.Event()
        self._lock = threading.RLock()  # one writer of the scenes at a time (view thread, API, GUI)
        self._thread: threading.Thread | None = None
        self.server: Any = None
        self.views: dict[int, ClientView] = {}  # client id -> its view
        self._prefs: OrderedDict[str, ViewPrefs] = OrderedDict()  # view key -> what it shows
        self._logs: OrderedDict[int, ReplayLog] = OrderedDict()
        self._live: dict[str, Any] = self._empty_live(None)
        self.received: dict[str, int] = {}  # message kind -> count (tests, readouts)

    # ------------------------------------------------------------------ life cycle

    def start(self) -> None:
        import viser

        # viser 1.1 checks neither Origin nor Host on its WebSocket and offers no hook to add the
        # check (server/limits.py does it for /api/stream), so the view binds its own address,
        # loopback unless PREDNAV_VISER_HOST says otherwise (docs/hostile-input.md)
        self.server = viser.ViserServer(host=self.settings.viser_host, port=self.settings.viser_port,
                                        label="prednav", verbose=False)
        # a narrow panel that folds away: in the console's embedded view the default one covered ~40 %
        self.server.gui.configure_theme(control_layout="collapsible", control_width="small", show_share_button=False)
        self.server.scene.set_up_direction("+z")
        self.server.scene.add_grid("/ground", width=40.0, height=40.0, cell_size=1.0, section_size=5.0,
                                   position=(0.0, 0.0, -0.01), shadow_opacity=0.0)
        self.server.on_client_connect(self._client_connected)
        self.server.on_client_disconnect(self._client_disconnected)
        self.server.scene.on_click()(self._clicked)
        self.supervisor.view_sink = self.on_worker_event
        self.supervisor.hub.add_listener(self.on_hub)
        self._thread = threading.Thread(target=self._run, name="prednav-viser", daemon=True)
        self._thread.start()
        log.info("3D view on http://%s:%d", self.settings.host, self.port)

    def stop(self) -> None:
        self.supervisor.view_sink = None
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
        if self.server is not None:
            self.server.stop()

    @property
    def port(self) -> int:
        return int(self.server.get_port()) if self.server is not None else self.settings.viser_port

    def url(self, hostname: str | None = None, key: str | None = None) -> str:
        """The view's address for a browser on ``hostname``; with ``key``, the address of that view
        (viser's client takes its WebSocket address from ``?websocket=``; the path names the view)."""
        base = f"{hostname or self.settings.host}:{self.port}"
        return f"http://{base}/" + (f"?websocket=ws://{base}/view/{key}" if key else "")

    def info(self, hostname: str | None = None, key: str | None = None) -> dict[str, Any]:
        """What GET /api/viewer answers: the URL for a browser on ``hostname`` and, for a view key,
        that view's mode (a view never seen is live: it opens on the running trial)."""
        prefs = self._prefs.get(key) if key else None
        replay_id = prefs.replay_id if prefs is not None else None
        return {"url": self.url(hostname, key), "view": key, "mode": "replay" if replay_id else "live",
                "replay_trial_id": replay_id, "live_trial_id": self._live["trial_id"],
                "clients": len(self.views),
                "view_clients": sum(1 for cv in list(self.views.values()) if key and cv.key == key)}

    # ------------------------------------------------------------------ inputs (supervisor thread)

    def on_worker_event(self, msg: ViewEvent) -> None:
        self._inbox.put_nowait(msg)

    def on_hub(self, msg: dict[str, Any]) -> None:
        if msg.get("type") in ("status", "maps", "trial"):
            self._inbox.put_nowait(msg)

    # ------------------------------------------------------------------ the view thread

    def _run(self) -> None:
        last = time.monotonic()
        while not self._stop.is_set():
            try:
                msgs = [self._inbox.get(timeout=TICK_S)]
            except queue.Empty:
                msgs = []
            while True:
                try:
                    msgs.append(self._inbox.get_nowait())
                except queue.Empty:
                    break
            try:
                with self._lock:
                    self._absorb(msgs)
                    now = time.monotonic()
                    for cv in list(self.views.values()):
                        if cv.player is not None and cv.player.advance(now - last):
                            self._replay_gui_sync(cv)
                    last = now
                    self._prune()
                    self._follow()
            except Exception:  # a bad message must not end the view
                log.exception("3D view update failed")

    @staticmethod
    def _empty_live(trial_id: int | None) -> dict[str, Any]:
        return {"trial_id": trial_id, "truth": None, "maps": None, "plan": None, "trail": [], "car": None,
                "goal": None, "start": None, "status": {}, "outcome": None}

    def _absorb(self, msgs: list[ViewEvent | dict[str, Any]]) -> None:
        """Fold the queued messages into the live state; draw what changed (coalesced)."""
        dirty: set[str] = set()
        live = self._live
        for m in msgs:
            kind: str
            tid: int | None
            if isinstance(m, Scene | View):
                kind, tid = ("scene" if isinstance(m, Scene) else "view"), m.trial_id
            else:
                kind, tid = str(m.get("type")), m.get("trial_id")
            self.received[kind] = self.received.get(kind, 0) + 1
            if isinstance(m, dict) and kind == "trial":
                if m.get("state") == "running" and tid != live["trial_id"]:
                    live = self._live = self._empty_live(tid)
                    dirty.add("all")
                elif m.get("state") == "done" and tid == live["trial_id"]:
                    live["outcome"] = m.get("outcome")
                    dirty.add("status")
                continue
            if tid is None:
                continue
            if tid != live["trial_id"]:
                live = self._live = self._empty_live(tid)
                dirty.add("all")
            if isinstance(m, Scene):
                live["truth"] = m.header.get("truth")
                live["goal"] = m.header.get("goal")
                live["start"] = m.header.get("start")
                dirty |= {"truth", "goal"}
            elif isinstance(m, View):
                car = m.car
                live["car"] = car
                live["trail"].append((car["x"], car["y"]))
                del live["trail"][:-TRAIL_MAX]
                if m.plan is not None:
                    live["plan"] = m.plan
                    dirty.add("plan")
                if m.goal != live["goal"]:
                    live["goal"] = m.goal
                    dirty.add("goal")
                live["status"]["v_max"] = m.v_max
                dirty |= {"car", "status"}
            elif kind == "maps":
                obs, plan = m.get("observed"), m.get("planning")
                live["maps"] = (decode_grid(obs) if obs else None, decode_grid(plan) if plan else None)
                dirty.add("maps")
            elif kind == "status":
                live["status"].update({k: m.get(k) for k in ("t_s", "speed_mps", "v_max", "distance_to_goal_m",
                                                             "rates")})
                dirty.add("status")
        if dirty:
            self._draw_live(dirty)
        if "status" in dirty or "all" in dirty:
            text = self._status_text()
            for cv in self._live_views():
                cv.gui["status_md"].content = text

    def _live_views(self) -> list[ClientView]:
        return [cv for cv in list(self.views.values()) if cv.player is None]

    def _draw_live(self, dirty: set[str], views: list[ClientView] | None = None) -> None:
        """Draw the live trial's changed layers into every view that shows it (each its own scene)."""
        live = self._live
        every = "all" in dirty
        for cv in self._live_views() if views is None else views:
            sc = cv.scene
            if every:
                sc.clear()
            if every or "truth" in dirty:
                sc.set_truth(self._truth_grid())
                self.frame_camera(cv.client, self._truth_grid(), live["start"])
            if (every or "maps" in dirty) and live["maps"] is not None:
                sc.set_maps(*live["maps"])
            if every or "plan" in dirty:
                sc.set_plan(live["plan"])
            if every or "goal" in dirty:
                sc.set_goal(live["goal"])
            if (every or "car" in dirty) and live["car"] is not None:
                c = live["car"]
                sc.set_car(c["x"], c["y"], c["yaw"], c["delta"], c["cmd_steer"])
                sc.set_trail(live["trail"])

    # ------------------------------------------------------------------ one browser's view

    def _view_key(self, client: Any) -> str | None:
        """The key in the client's WebSocket path (``/view/<key>``), None without one. viser 1.1 does
        not hand the request to its callbacks: read it off the connection it keeps (pinned viser)."""
        conns = getattr(getattr(self.server, "_websock_server", None), "_live_connections", None)
        conn = conns.get(client.client_id) if isinstance(conns, dict) else None
        path = str(getattr(getattr(conn, "request", None), "path", "") or "")
        m = VIEW_PATH.match(path.partition("?")[0])
        return m.group(1) if m else None

    def _prefs_of(self, key: str) -> ViewPrefs:
        prefs = self._prefs.get(key)
        if prefs is None:
            prefs = self._prefs[key] = ViewPrefs()
            while len(self._prefs) > VIEWS_KEPT:
                self._prefs.popitem(last=False)
        self._prefs.move_to_end(key)
        return prefs

    def _client_connected(self, client: Any) -> None:
        key = self._view_key(client) or f"client-{client.client_id}"
        with self._lock:
            cv = ClientView(client, key, self._prefs_of(key))
            self.views[client.client_id] = cv
            self._build_gui(cv)
            if cv.prefs.replay_id is not None:
                try:
                    self._start_replay(cv, self._log(cv.prefs.replay_id), cv.prefs.replay_t_s)
                except (LookupError, ValueError) as exc:
                    cv.prefs.replay_id = None
                    cv.gui["replay_md"].content = f"cannot replay: {exc}"
            if cv.player is None:
                self._draw_live({"all"}, [cv])
                self._status_gui(cv)

    def _prune(self) -> None:
        """Views of browsers gone: viser runs connect and disconnect callbacks on a thread pool, so a
        disconnect can be handled before the connect that it follows."""
        for cid in set(self.views) - set(self.server.get_clients()):
            self._drop(cid)

    def _client_disconnected(self, client: Any) -> None:
        with self._lock:
            self._drop(client.client_id)

    def _drop(self, client_id: int) -> None:
        cv = self.views.pop(client_id, None)
        if cv is not None and cv.player is not None:
            cv.prefs.replay_t_s = cv.player.t_s  # a reload comes back to the same moment

    def _build_gui(self, cv: ClientView) -> None:
        gui, p = cv.client.gui, cv.prefs
        with gui.add_folder("Status"):
            cv.gui["status_md"] = gui.add_markdown("**LIVE** — no trial yet")  # the mode first: LIVE or REPLAY
        with gui.add_folder("Layers"):
            for name, (label, _, _) in LAYERS.items():
                cb = gui.add_checkbox(label, p.layers[name])
                cb.on_update(lambda ev, name=name: self._layer_toggled(cv, name, bool(ev.target.value)))
        with gui.add_folder("Camera"):
            follow = gui.add_checkbox("follow the car", p.follow)
        follow.on_update(lambda ev: setattr(cv.prefs, "follow", bool(ev.target.value)))
        with gui.add_folder("Replay"):
            rid = gui.add_number("trial id", p.replay_id or 1, min=1, step=1)
            load = gui.add_button("load replay")
            cv.gui["play"] = play = gui.add_button("play / pause", disabled=True)
            cv.gui["slider"] = slider = gui.add_slider("time [s]", min=0.0, max=1.0, step=0.05, initial_value=0.0,
                                                       disabled=True)
            speed = gui.add_dropdown("speed", [f"{s:g}x" for s in SPEEDS], initial_value=f"{p.speed:g}x"
                                     if p.speed in SPEEDS else "1x")
            back = gui.add_button("back to live")
            cv.gui["replay_md"] = gui.add_markdown("")
        cv.gui["replay_id"] = rid
        load.on_click(lambda ev: self._gui_load(cv, int(rid.value)))
        play.on_click(lambda ev: self._toggle_play(cv))
        slider.on_update(lambda ev: self._slider_moved(cv, ev))
        speed.on_update(lambda ev: self._speed_chosen(cv, str(ev.target.value)))
        back.on_click(lambda ev: self.show_live(cv.key))
        with gui.add_folder("Goal (operator)"):
            tok = gui.add_text("API token", "", hint="paste the server's token to set goals by clicking")
            arm = gui.add_checkbox("click on the ground sets the goal", False, disabled=True)
            cv.gui["note"] = note = gui.add_markdown("Paste the API token to enable.")

        def token_changed(ev: Any) -> None:
            ok = secrets.compare_digest(str(tok.value).strip().encode(), self._token.encode())
            arm.disabled = not ok
            if not ok:
                arm.value = False
            cv.armed = bool(arm.value) and ok
            note.content = "Token accepted: tick the box, then click the ground." if ok else "Wrong token."

        def arm_changed(ev: Any) -> None:
            cv.armed = bool(arm.value) and not arm.disabled

        tok.on_update(token_changed)
        arm.on_update(arm_changed)

    def _layer_toggled(self, cv: ClientView, name: str, on: bool) -> None:
        cv.prefs.layers[name] = on
        cv.scene.set_visible(name, on)

    def _slider_moved(self, cv: ClientView, ev: Any) -> None:
        if ev.client is not None and cv.player is not None:  # the browser moved it, not _replay_gui_sync
            cv.player.seek(ev.target.value)

    def _speed_chosen(self, cv: ClientView, label: str) -> None:
        cv.prefs.speed = float(label[:-1])  # "2x" -> 2.0
        if cv.player is not None:
            cv.player.set_speed(cv.prefs.speed)

    def frame_camera(self, client: Any, grid: OccupancyGrid | None, start: Any = None) -> None:
        """Point a browser's camera at the whole map from above and south of it; a map larger than
        FRAME_WHOLE_MAX_M at the car's start from behind (the whole of a building hid the car)."""
        if grid is None:
            return
        h, w = grid.data.shape
        lo = grid.origin.transform(np.array([[0.0, 0.0]]))[0]
        hi = grid.origin.transform(np.array([[w * grid.resolution, h * grid.resolution]]))[0]
        c, extent = 0.5 * (lo + hi), float(np.max(np.abs(hi - lo)))
        with client.atomic():  # position first: setting it shifts look_at along (viser's CameraHandle)
            if extent > FRAME_WHOLE_MAX_M and start is not None and len(start) >= 3:
                x, y, yaw = (float(v) for v in start[:3])
                _behind(client, x, y, yaw, START_BACK_M, START_UP_M, ahead_m=2.0)
            else:
                client.camera.position = (c[0], c[1] - 0.35 * extent, 1.05 * extent)
                client.camera.look_at = (c[0], c[1], 0.0)

    def _truth_grid(self) -> OccupancyGrid | None:
        live = self._live
        if live.get("truth_grid") is None and live["truth"]:
            live["truth_grid"] = decode_grid(live["truth"])
        return live.get("truth_grid")

    def _status_gui(self, cv: ClientView) -> None:
        if cv.player is None:
            cv.gui["status_md"].content = self._status_text()

    def _status_text(self) -> str:
        """The Status field of a view on the live trial."""
        live, s = self._live, self._live["status"]
        if live["trial_id"] is None:
            return "**LIVE** — no trial yet"
        rates = s.get("rates") or {}

        def f(v: Any, nd: int = 2) -> str:
            return "–" if v is None else f"{v:.{nd}f}"

        return (
            f"**LIVE** trial {live['trial_id']}" + (f" — **{live['outcome']}**" if live["outcome"] else "") + "\n\n"
            f"t {f(s.get('t_s'))} s · speed {f(s.get('speed_mps'))} m/s · **v_max {f(s.get('v_max'))} m/s**\n\n"
            f"to goal {f(s.get('distance_to_goal_m'))} m · replan {f(rates.get('replan_hz'), 1)} Hz · "
            f"real-time factor {f(rates.get('realtime_factor'))}")

    def _follow(self) -> None:
        for cv in list(self.views.values()):
            if not cv.prefs.follow:
                continue
            if cv.player is not None:
                row = cv.player.pose_at_now()
                car = None if row is None else {"x": row[1], "y": row[2], "yaw": row[3]}
            else:
                car = self._live["car"]
            if car is None:
                continue
            with cv.client.atomic():
                _behind(cv.client, car["x"], car["y"], car["yaw"], FOLLOW_BACK_M, FOLLOW_UP_M)

    # ------------------------------------------------------------------ goal by click

    def goal_error(self, xy: tuple[float, float]) -> str | None:
        """None when ``xy`` is a valid goal for the live trial: the REST PUT /api/goal check (on the
        map, free, the car's half width from walls), on the same ground truth."""
        from server.specs import spec_from_dict
        from stack.runtime.trial import trial_config
        from stack.runtime.worlds import check_pose

        cur = self.supervisor.current()
        truth = self._live["truth"]
        if cur is None or cur.trial_id != self._live["trial_id"] or truth is None:
            return "no trial is running"
        grid = self._truth_grid()
        if grid is None:
            return "no trial is running"
        radius = 0.5 * trial_config(spec_from_dict(cur.spec)).vehicle.width_m
        try:
            check_pose(grid, Pose2D(xy[0], xy[1], 0.0), radius, "goal")
        except InvalidPoseError as exc:
            return str(exc)
        return None

    def _clicked(self, ev: Any) -> None:
        cv = self.views.get(ev.client_id)
        if cv is None or not cv.armed:
            return
        note = cv.gui["note"]
        o, d = np.asarray(ev.ray_origin, float), np.asarray(ev.ray_direction, float)
        if d[2] >= -1e-6:
            return
        p = o - d * (o[2] / d[2])  # the ray meets the ground z = 0
        xy = (round(float(p[0]), 3), round(float(p[1]), 3))
        err = "this view shows a replay: go back to live first" if cv.player is not None else self.goal_error(xy)
        if err is None:
            try:
                applied = self.supervisor.command(SetGoal(self._live["trial_id"], xy))
                err = None if applied else "the trial ended"
            except RuntimeError as exc:  # WorkerUnavailable: hung or restarting (docs/reliability.md)
                err = str(exc)
        note.content = f"Goal ({xy[0]:.2f}, {xy[1]:.2f}) " + ("sent." if err is None else f"refused: {err}")
        log.info("goal by click from viewer client %d: %s %s", ev.client_id, xy, err or "sent")

    # ------------------------------------------------------------------ replay

    def _log(self, trial_id: int) -> ReplayLog:
        """Trial ``trial_id``'s log, parsed once for every view that replays it. LookupError: no such
        trial or no log; ValueError: not a trial log."""
        from server.tables import Trial

        if trial_id in self._logs:
            self._logs.move_to_end(trial_id)
            return self._logs[trial_id]
        with self.supervisor.sessions() as s:
            t = s.get(Trial, trial_id)
            path = t.log_path if t is not None else None
        if path is None:
            raise LookupError(f"trial {trial_id} has no log")
        try:
            replay = load_log(path, trial_id)
        except FileNotFoundError:
            raise LookupError(f"the log of trial {trial_id} is gone ({path})") from None
        self._logs[trial_id] = replay
        while len(self._logs) > LOGS_KEPT:
            self._logs.popitem(last=False)
        return replay

    def load_replay(self, trial_id: int, key: str | None = None) -> str:
        """Load a trial's log into view ``key`` (a new view when None) and the browsers showing it,
        paused at t = 0; every other view is untouched. Returns the key. LookupError: no such trial or
        no log; ValueError: a bad key or not a trial log."""
        if key is None:
            key = secrets.token_urlsafe(12)
        elif not VIEW_KEY.match(key):
            raise ValueError(f"view key {key!r}: 1-64 letters, digits, '-' or '_'")
        with self._lock:
            replay = self._log(trial_id)
            prefs = self._prefs_of(key)
            prefs.replay_id, prefs.replay_t_s = trial_id, 0.0
            for cv in list(self.views.values()):
                if cv.key == key:
                    self._start_replay(cv, replay, 0.0)
        return key

    def _start_replay(self, cv: ClientView, replay: ReplayLog, t_s: float) -> None:
        cv.player = ReplayPlayer(replay, cv.scene)
        cv.player.set_speed(cv.prefs.speed)
        if t_s > 0:
            cv.player.seek(t_s)
        g = cv.gui
        g["slider"].max = max(replay.duration_s, 0.05)
        g["slider"].disabled = g["play"].disabled = False
        g["replay_id"].value = replay.trial_id
        self.frame_camera(cv.client, replay.truth, replay.header.get("start"))
        self._replay_gui_sync(cv)

    def _gui_load(self, cv: ClientView, trial_id: int) -> None:
        try:
            self.load_replay(trial_id, cv.key)
        except (LookupError, ValueError) as exc:
            cv.gui["replay_md"].content = f"cannot replay: {exc}"

    def _toggle_play(self, cv: ClientView) -> None:
        if cv.player is not None:
            cv.player.pause() if cv.player.playing else cv.player.play()

    def _replay_gui_sync(self, cv: ClientView) -> None:
        p = cv.player
        if p is None:
            return
        cv.gui["slider"].value = round(p.t_s, 2)
        cv.prefs.replay_t_s = p.t_s
        res = p.log.result or {}
        cv.gui["status_md"].content = (f"**REPLAY** trial {p.log.trial_id} ({p.log.header.get('world', '?')}) — "
                                       f"{res.get('outcome', 'no result')}\n\n"
                                       f"t {p.t_s:.2f} / {p.log.duration_s:.2f} s · {p.speed:g}x · "
                                       f"{'playing' if p.playing else 'paused'}")
        cv.gui["replay_md"].content = ""

    def players(self, key: str) -> list[ReplayPlayer]:
        """The replay players of the browsers showing view ``key`` (readouts and tests)."""
        return [cv.player for cv in list(self.views.values()) if cv.key == key and cv.player is not None]

    def show_live(self, key: str) -> None:
        """View ``key`` leaves its replay: the live trial's layers again, in its browsers only."""
        with self._lock:
            prefs = self._prefs.get(key)
            if prefs is not None:
                prefs.replay_id, prefs.replay_t_s = None, 0.0
            for cv in list(self.views.values()):
                if cv.key != key or cv.player is None:
                    continue
                cv.player = None
                cv.gui["slider"].disabled = cv.gui["play"].disabled = True
                self._draw_live({"all"}, [cv])
                self._status_gui(cv)
