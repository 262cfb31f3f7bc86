"""The live 3D view (viser) of ``prednav serve``: the running trial as in the paper's Fig. 7, click
to set the goal (token-gated), and replay of any logged trial.

Data flow: the worker sends ``Maps`` (PNG grids, only when they changed, <= 1 Hz), ``View`` (car
state every replan; the plan only when new) and ``Scene`` (the log header with the truth, once per
trial) events (server/messages.py); the supervisor hands View/Scene to ``on_worker_event`` and the Hub hands
``status``/``maps``/``trial`` messages to ``on_hub``. Both only enqueue (they run on the supervisor
thread); the view's own thread coalesces what queued and draws (server/viser_scene.py), so neither
the loop nor the supervisor waits on rendering or on slow browsers.

The scene is shared by every browser; the goal token is per browser (typed into a per-client
field, never shown to the others). Bound to ``Settings.host`` (127.0.0.1 by default) on
``Settings.viser_port``.
"""

from __future__ import annotations

import logging
import math
import queue
import secrets
import threading
import time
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


class ViserView:
    """Owns the viser server, its GUI and the scene of the live trial or of a replay."""

    def __init__(self, settings: Settings, supervisor: Supervisor, token: str) -> None:
        self.settings = settings
        self.supervisor = supervisor
        self._token = token
        self._inbox: queue.Queue[ViewEvent | dict[str, Any]] = queue.Queue()  # worker events, hub messages
        self._stop = threading.Event()
        self._lock = threading.RLock()  # one writer of the scene at a time (view thread, API, GUI)
        self._thread: threading.Thread | None = None
        self.server: Any = None
        self.scene: TrialScene | None = None
        self.player: ReplayPlayer | None = None
        self._armed: dict[int, bool] = {}  # client id -> may set the goal by clicking
        self._notes: dict[int, Any] = {}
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
        self.scene = scene = TrialScene(self.server.scene)
        self._build_gui(scene)
        self.server.on_client_connect(self._client_connected)
        self.server.on_client_disconnect(lambda c: (self._armed.pop(c.client_id, None),
                                                    self._notes.pop(c.client_id, None)))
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

    def info(self, hostname: str | None = None) -> dict[str, Any]:
        """What GET /api/viewer answers: the URL for a browser on ``hostname`` and the mode."""
        host = hostname or self.settings.host
        return {"url": f"http://{host}:{self.port}/", "mode": "replay" if self.player else "live",
                "replay_trial_id": self.player.log.trial_id if self.player else None,
                "live_trial_id": self._live["trial_id"],
                "clients": len(self.server.get_clients()) if self.server is not None else 0}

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
                    if self.player is not None and self.player.advance(now - last):
                        self._replay_gui_sync()
                    last = now
                    self._follow()
            except Exception:  # a bad message must not end the view
                log.exception("3D view update failed")

    @staticmethod
    def _empty_live(trial_id: int | None) -> dict[str, Any]:
        return {"trial_id": trial_id, "truth": None, "maps": None, "plan": None, "trail": [], "car": None,
                "goal": None, "status": {}, "outcome": None}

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
                live["maps"] = (m.get("observed"), m.get("planning"))
                dirty.add("maps")
            elif kind == "status":
                live["status"].update({k: m.get(k) for k in ("t_s", "speed_mps", "v_max", "distance_to_goal_m",
                                                             "rates")})
                dirty.add("status")
        if dirty and self.player is None:
            self._draw_live(dirty)
        if "status" in dirty or "all" in dirty:
            self._status_gui()

    def _draw_live(self, dirty: set[str]) -> None:
        sc, live = self.scene, self._live
        if sc is None:
            return
        every = "all" in dirty
        if every:
            sc.clear()
        if every or "truth" in dirty:
            sc.set_truth(self._truth_grid())
            for client in self.server.get_clients().values():
                self.frame_camera(client)
        if (every or "maps" in dirty) and live["maps"] is not None:
            obs, plan = live["maps"]
            sc.set_maps(decode_grid(obs) if obs else None, decode_grid(plan) if plan else None)
        if every or "plan" in dirty:
            sc.set_plan(live["plan"])
        if every or "goal" in dirty:
            sc.set_goal(live["goal"])
        if (every or "car" in dirty) and live["car"] is not None:
            c = live["car"]
            sc.set_car(c["x"], c["y"], c["yaw"], c["delta"], c["cmd_steer"])
            sc.set_trail(live["trail"])

    # ------------------------------------------------------------------ GUI

    def _build_gui(self, scene: TrialScene) -> None:
        gui = self.server.gui
        with gui.add_folder("Status"):
            self._status_md = gui.add_markdown("waiting for a trial")
        with gui.add_folder("Layers"):
            for name, (label, _, default) in LAYERS.items():
                cb = gui.add_checkbox(label, default)
                cb.on_update(lambda ev, name=name: scene.set_visible(name, bool(ev.target.value)))
        with gui.add_folder("Camera"):
            self._follow_cb = gui.add_checkbox("follow the car", False)
        with gui.add_folder("Replay"):
            self._replay_id = gui.add_number("trial id", 1, min=1, step=1)
            load = gui.add_button("load replay")
            self._play = gui.add_button("play / pause", disabled=True)
            self._slider = gui.add_slider("time [s]", min=0.0, max=1.0, step=0.05, initial_value=0.0, disabled=True)
            self._speed = gui.add_dropdown("speed", [f"{s:g}x" for s in SPEEDS], initial_value="1x")
            live = gui.add_button("back to live")
            self._replay_md = gui.add_markdown("")
        load.on_click(lambda ev: self._gui_load(int(self._replay_id.value)))
        self._play.on_click(lambda ev: self._toggle_play())
        self._slider.on_update(self._slider_moved)
        self._speed.on_update(self._speed_chosen)
        live.on_click(lambda ev: self.show_live())

    def _slider_moved(self, ev: Any) -> None:
        if ev.client is not None and self.player is not None:  # a browser moved it, not _replay_gui_sync
            self.player.seek(ev.target.value)

    def _speed_chosen(self, ev: Any) -> None:
        if self.player is not None:
            self.player.set_speed(float(ev.target.value[:-1]))  # "2x" -> 2.0

    def _client_connected(self, client: Any) -> None:
        """Per browser: the token field that arms click-to-set-goal for that browser only."""
        with client.gui.add_folder("Goal (operator)"):
            tok = client.gui.add_text("API token", "", hint="paste the server's token to set goals by clicking")
            arm = client.gui.add_checkbox("click on the ground sets the goal", False, disabled=True)
            note = client.gui.add_markdown("Paste the API token to enable.")
        self._notes[client.client_id] = note
        self._armed[client.client_id] = False

        def token_changed(ev: Any) -> None:
            ok = secrets.compare_digest(str(tok.value).strip().encode(), self._token.encode())
            arm.disabled = not ok
            if not ok:
                arm.value = False
            self._armed[client.client_id] = bool(arm.value) and ok
            note.content = "Token accepted: tick the box, then click the ground." if ok else "Wrong token."

        def arm_changed(ev: Any) -> None:
            self._armed[client.client_id] = bool(arm.value) and not arm.disabled

        tok.on_update(token_changed)
        arm.on_update(arm_changed)
        self.frame_camera(client)

    def frame_camera(self, client: Any) -> None:
        """Point a browser's camera at the whole map, from above and south of it."""
        grid = self._truth_grid()
        if grid is None:
            return
        h, w = grid.data.shape
        lo = grid.origin.transform(np.array([[0.0, 0.0]]))[0]
        hi = grid.origin.transform(np.array([[w * grid.resolution, h * grid.resolution]]))[0]
        c, extent = 0.5 * (lo + hi), float(np.max(np.abs(hi - lo)))
        with client.atomic():  # position first: setting it shifts look_at along (viser's CameraHandle)
            client.camera.position = (c[0], c[1] - 0.35 * extent, 1.05 * extent)
            client.camera.look_at = (c[0], c[1], 0.0)

    def _truth_grid(self) -> OccupancyGrid | None:
        live = self._live
        if live.get("truth_grid") is None and live["truth"]:
            live["truth_grid"] = decode_grid(live["truth"])
        return live.get("truth_grid")

    def _status_gui(self) -> None:
        if self.player is not None:
            return
        live, s = self._live, self._live["status"]
        if live["trial_id"] is None:
            self._status_md.content = "**live** — no trial yet"
            return
        rates = s.get("rates") or {}

        def f(v: Any, nd: int = 2) -> str:
            return "–" if v is None else f"{v:.{nd}f}"

        self._status_md.content = (
            f"**live** trial {live['trial_id']}" + (f" — **{live['outcome']}**" if live["outcome"] else "") + "\n\n"
            f"t {f(s.get('t_s'))} s · speed {f(s.get('speed_mps'))} m/s · **v_max {f(s.get('v_max'))} m/s**\n\n"
            f"to goal {f(s.get('distance_to_goal_m'))} m · replan {f(rates.get('replan_hz'), 1)} Hz · "
            f"real-time factor {f(rates.get('realtime_factor'))}")

    def _follow(self) -> None:
        if not self._follow_cb.value:
            return
        if self.player is not None:
            row = self.player.pose_at_now()
            car = None if row is None else {"x": row[1], "y": row[2], "yaw": row[3]}
        else:
            car = self._live["car"]
        if car is None:
            return
        x, y, yaw = car["x"], car["y"], car["yaw"]
        for client in self.server.get_clients().values():
            with client.atomic():  # position first: setting it shifts look_at along
                client.camera.position = (x - FOLLOW_BACK_M * math.cos(yaw), y - FOLLOW_BACK_M * math.sin(yaw),
                                          FOLLOW_UP_M)
                client.camera.look_at = (x, y, 0.0)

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
        note = self._notes.get(ev.client_id)
        if not self._armed.get(ev.client_id):
            return
        o, d = np.asarray(ev.ray_origin, float), np.asarray(ev.ray_direction, float)
        if d[2] >= -1e-6:
            return
        p = o - d * (o[2] / d[2])  # the ray meets the ground z = 0
        xy = (round(float(p[0]), 3), round(float(p[1]), 3))
        err = self.goal_error(xy)
        if err is None:
            try:
                applied = self.supervisor.command(SetGoal(self._live["trial_id"], xy))
                err = None if applied else "the trial ended"
            except RuntimeError as exc:  # WorkerUnavailable: hung or restarting (docs/reliability.md)
                err = str(exc)
        if note is not None:
            note.content = f"Goal ({xy[0]:.2f}, {xy[1]:.2f}) " + ("sent." if err is None else f"refused: {err}")
        log.info("goal by click from viewer client %d: %s %s", ev.client_id, xy, err or "sent")

    # ------------------------------------------------------------------ replay

    def load_replay(self, trial_id: int) -> ReplayLog:
        """Load a trial's log into the view (replay mode). LookupError: no such trial or no log."""
        from server.tables import Trial

        with self.supervisor.sessions() as s:
            t = s.get(Trial, trial_id)
            path = t.log_path if t is not None else None
        if path is None:
            raise LookupError(f"trial {trial_id} has no log")
        try:
            replay = load_log(path, trial_id)
        except FileNotFoundError:
            raise LookupError(f"the log of trial {trial_id} is gone ({path})") from None
        if self.scene is None:
            return replay
        with self._lock:
            self.player = ReplayPlayer(replay, self.scene)
            self._slider.max = max(replay.duration_s, 0.05)
            self._slider.value = 0.0
            self._slider.disabled = self._play.disabled = False
            self._replay_id.value = trial_id
            self._replay_gui_sync()
        return replay

    def _gui_load(self, trial_id: int) -> None:
        try:
            self.load_replay(trial_id)
        except (LookupError, ValueError) as exc:
            self._replay_md.content = f"cannot replay: {exc}"

    def _toggle_play(self) -> None:
        if self.player is not None:
            self.player.pause() if self.player.playing else self.player.play()

    def _replay_gui_sync(self) -> None:
        p = self.player
        if p is None:
            return
        self._slider.value = round(p.t_s, 2)
        res = p.log.result or {}
        self._status_md.content = (f"**replay** trial {p.log.trial_id} ({p.log.header.get('world', '?')}) — "
                                   f"{res.get('outcome', 'no result')}\n\n"
                                   f"t {p.t_s:.2f} / {p.log.duration_s:.2f} s · {p.speed:g}x · "
                                   f"{'playing' if p.playing else 'paused'}")
        self._replay_md.content = ""

    def show_live(self) -> None:
        """Leave the replay: the live trial's layers again."""
        with self._lock:
            self.player = None
            self._slider.disabled = self._play.disabled = True
            self._draw_live({"all"})
            self._status_gui()
