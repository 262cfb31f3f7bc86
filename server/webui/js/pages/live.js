// Live: run state, speed, v_max (changeable), distance to goal, stage rates and latencies, the
// embedded viser 3D view, a 2D map with the car, and a speed-vs-time plot fed by /api/stream.
// The plot, track and event markers come from live.js's ``trace``: they survive page changes
// and reloads.

import { get, put, showInfo } from "../api.js";
import { card, field, h, num } from "../dom.js";
import { bus, live, trace, viewerInfo, viewLive } from "../live.js";
import { loadBitmap, MapView } from "../mapview.js";
import { linePlot, markerOf } from "../plot.js";
import { abortRunning } from "./run.js";

const VIEWER_KEY = "prednav.viewer"; // "on" | "paused", this browser's choice

/** Whether this browser renders WebGL in software (SwiftShader, llvmpipe): then the 3D view is a CPU hog. */
export function softwareGl() {
  try {
    const gl = document.createElement("canvas").getContext("webgl");
    if (!gl) return true;
    const ext = gl.getExtension("WEBGL_debug_renderer_info");
    const name = ext ? gl.getParameter(ext.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER);
    gl.getExtension("WEBGL_lose_context")?.loseContext();
    return /swiftshader|llvmpipe|softpipe|software/i.test(String(name));
  } catch { return true; }
}

const SPLIT_KEY = "prednav.liveSplit"; // the left column's share of the width, this browser's choice

/** The splitter between Live's columns: drag to share the width (25-75 %), double-click to reset. */
function resizableColumns(cols, split) {
  const apply = (f) => {
    if (f) cols.style.setProperty("--left", `${(100 * f).toFixed(1)}%`);
    else cols.style.removeProperty("--left");
    cols.dataset.split = f ? f.toFixed(3) : "";
    window.dispatchEvent(new Event("resize")); // maps and plots redraw at their new width
  };
  const stored = parseFloat(localStorage.getItem(SPLIT_KEY));
  if (stored >= 0.25 && stored <= 0.75) apply(stored);
  split.addEventListener("pointerdown", (ev) => {
    split.setPointerCapture(ev.pointerId);
    const move = (e) => {
      const r = cols.getBoundingClientRect();
      const f = Math.min(0.75, Math.max(0.25, (e.clientX - r.left) / r.width));
      apply(f);
      localStorage.setItem(SPLIT_KEY, String(f));
    };
    const up = () => { split.removeEventListener("pointermove", move); split.removeEventListener("pointerup", up); };
    split.addEventListener("pointermove", move);
    split.addEventListener("pointerup", up);
    ev.preventDefault();
  });
  split.addEventListener("dblclick", () => { localStorage.removeItem(SPLIT_KEY); apply(null); });
}

/** The embedded 3D view draws unless paused; by default it is paused where there is no GPU. */
function viewerMode() {
  const v = localStorage.getItem(VIEWER_KEY);
  return v === "on" || v === "paused" ? v : softwareGl() ? "paused" : "on";
}
export function setViewerMode(v) { localStorage.setItem(VIEWER_KEY, v); }

export async function mount(root, { config }) {
  const stats = h("dl", { class: "stats", id: "live-stats" });
  const stages = h("table", { class: "table compact", id: "stage-table" });
  const plot = h("canvas", { id: "speed-plot", class: "plot" });
  const mapCanvas = h("canvas", { id: "live-map", class: "mapcanvas" });
  const view = new MapView(mapCanvas, { maxHeightFrac: 0.42 }); // map and 3D view both above the fold
  const viewer = h("div", { id: "viewer", class: "viewer" });
  const clickGoal = h("input", { id: "click-goal", type: "checkbox" });
  const follow = h("input", { id: "follow-car", type: "checkbox", checked: localStorage.getItem("prednav.follow") === "1" });
  follow.addEventListener("change", () => { localStorage.setItem("prednav.follow", follow.checked ? "1" : "0"); render(live.status); });
  const vRange = h("input", { id: "live-vmax-range", type: "range", min: 0.5, max: config.v_max_ceiling, step: 0.1, value: 3 });
  const vNum = h("input", { id: "live-vmax", type: "number", step: 0.1, value: 3 });
  vRange.addEventListener("input", () => { vNum.value = vRange.value; });
  const applyV = h("button", { id: "apply-vmax", type: "button" }, "Set v_max");
  applyV.addEventListener("click", async () => {
    try { const r = await put("/v_max", { v_max: parseFloat(vNum.value) }); showInfo(r.detail); } catch { /* banner */ }
  });
  const ended = h("p", { id: "live-ended", class: "hint", "aria-live": "polite" });
  const abortBtn = h("button", { id: "live-abort", class: "warn", type: "button", onclick: () => abortRunning() }, "Abort trial");

  const split = h("div", { class: "splitter", id: "live-split", role: "separator", "aria-orientation": "vertical",
                            title: "drag to resize the columns (double-click: as they were)" });
  const cols = h("div", { class: "cols live" }, h("div", { class: "stack" },
      card("Run", stats, ended, h("div", { class: "row actions" }, abortBtn),
        field(`v_max of the running trial [m/s] (ceiling ${config.v_max_ceiling})`,
              h("div", { class: "row tight" }, vRange, vNum, applyV))),
      card("Speed", plot, h("p", { class: "hint" }, "markers: e-stops, clears, goal and v_max changes, recoveries, plan failures")),
      card("Stages", h("p", { class: "hint" }, "latest compute time per stage [ms] of the running (or the last) trial"), stages)),
    split,
    h("div", { class: "stack" },
      card("Map", h("div", { class: "mapwrap" }, mapCanvas),
        h("label", { class: "inline" }, clickGoal, " a click on the map sends the car a new goal, a drag its heading too (PUT /api/goal)"),
        h("label", { class: "inline" }, follow, " follow the car (when zoomed in)"),
        h("p", { class: "hint" }, "wheel: zoom · drag: pan · double-click: the whole map"),
        h("p", { class: "hint" }, "black arrow: car · orange: the car's track · purple: latest plan · red ring: goal (red arrow: its heading)")),
      card("3D view (viser)", viewer)));
  root.append(cols);
  resizableColumns(cols, split);

  // ---------------------------------------------------------------- state
  let trialId = null;
  let mapFor = null;

  async function loadMap(id) {
    mapFor = id;
    try {
      const t = await get(`/trials/${id}`, { quiet: true });
      const info = await get(`/worlds/${encodeURIComponent(t.world)}`, { quiet: true });
      const img = await loadBitmap(`/api/worlds/${encodeURIComponent(t.world)}/preview.png`);
      if (mapFor === id) view.setImage(img, info);
    } catch { if (mapFor === id) view.setImage(null, null); }
  }

  view.overlay = (ctx, v) => {
    const s = trace.last;
    v.polyline(ctx, trace.track, "#f08000", 2);
    if (s && s.path) v.polyline(ctx, s.path, "#8a2be2", 2);
    for (const e of trace.events) if (e.x != null) { const m = markerOf(e); v.flag(ctx, e.x, e.y, m.color, m.label); }
    if (s && s.goal) v.ring(ctx, s.goal[0], s.goal[1], "#e00000", 9);
    if (s && s.goal && s.goal_yaw != null) v.arrow(ctx, s.goal[0], s.goal[1], s.goal_yaw, "#e00000", 22);
    if (s && s.pose) v.arrow(ctx, s.pose.x, s.pose.y, s.pose.yaw, "#111", 12);
  };
  view.onPan = () => { if (follow.checked) { follow.checked = false; localStorage.setItem("prednav.follow", "0"); } };
  // rviz's 2D goal pose: a click sends a position, a press-and-drag a position and the heading dragged
  view.poseMode = () => clickGoal.checked;
  view.onPose = async ({ x, y, yaw }) => {
    const body = { goal: [+x.toFixed(2), +y.toFixed(2)], ...(yaw == null ? {} : { yaw: +yaw.toFixed(4) }) };
    try { const r = await put("/goal", body); showInfo(r.detail); } catch { /* banner */ }
  };

  function render(s) {
    const running = s && s.state === "running";
    if (trace.trialId !== null && trace.trialId !== trialId) {
      trialId = trace.trialId;
      const v = running ? s.v_max : null;
      if (v) { vNum.value = v; vRange.value = Math.min(v, config.v_max_ceiling); }
      loadMap(trialId);
    }
    const last = trace.last;
    view.follow = follow.checked && last && last.pose ? [last.pose.x, last.pose.y] : null;
    const rows = [
      ["State", s ? (s.estop ? `${s.state} (E-STOP engaged)` : s.state) : "no answer"],
      ["Trial", trialId ? h("a", { href: `#/trials/${trialId}` }, `#${trialId}`) : "—"],
      ["Time", running ? num(s.t_s, 1, "s") : "—"],
      ["Speed", running ? num(s.speed_mps, 2, "m/s") : "—"],
      ["v_max", running ? num(s.v_max, 1, "m/s") : "—"],
      ["To goal", running ? num(s.distance_to_goal_m, 2, "m") : "—"],
      ["Prediction", running ? s.prediction || "—" : "—"],
      ["Pace", running ? (s.realtime ? "real time" : "as fast as possible") : "—"],
      ["Replan rate", running && s.rates ? num(s.rates.replan_hz, 1, "Hz") : "—"],
      ["Real-time factor", running && s.rates ? num(s.rates.realtime_factor, 2, "×") : "—"],
      ["Queue", s ? String(s.queue_length ?? 0) : "—"],
      ["Stream", live.connected ? "connected (WebSocket)" : "reconnecting…"],
    ];
    stats.replaceChildren(...rows.flatMap(([k, v]) => [h("dt", {}, k), h("dd", { dataset: { key: k } }, v)]));
    const st = last && last.stage_ms ? Object.entries(last.stage_ms) : [];
    stages.replaceChildren(h("thead", {}, h("tr", {}, h("th", {}, "stage"), h("th", { class: "num" }, "ms"))),
      h("tbody", {}, st.length ? st.map(([k, v]) => h("tr", {}, h("td", {}, k), h("td", { class: "num" }, num(v, 1))))
                               : h("tr", {}, h("td", { colspan: 2, class: "hint" }, "no trial running"))));
    linePlot(plot, { series: [{ points: trace.speed, color: "#1f77b4", label: "speed" },
                              { points: trace.vmax, color: "#d62728", label: "v_max", dash: [6, 4], width: 1.5 }],
                     xLabel: "time [s]", yLabel: "m/s", yMin: trace.speed.reduce((m, p) => Math.min(m, p[1]), 0),
                     markers: trace.events.map(markerOf),
                     empty: trialId ? "waiting for the first snapshot" : "no trial running yet" });
    view.draw();
  }

  const onStatus = (ev) => render(ev.detail);
  bus.addEventListener("status", onStatus);
  const onTrace = () => render(live.status);
  bus.addEventListener("trace", onTrace);
  const onTrial = (ev) => {
    const m = ev.detail;
    if (m.state === "done") {
      ended.replaceChildren(h("a", { href: `#/trials/${m.trial_id}` }, `Trial #${m.trial_id}`), ` ended: ${m.outcome}`);
      ended.dataset.trial = m.trial_id; ended.dataset.outcome = m.outcome;
    } else if (m.state === "running") ended.textContent = `Trial #${m.trial_id} started`;
  };
  bus.addEventListener("trial", onTrial);
  render(live.status);

  // ---------------------------------------------------------------- viser
  const info = await viewerInfo();
  let badgeTimer = null;
  if (info) {
    const frame = h("iframe", { title: "viser 3D view", id: "viser-frame" });
    const note = h("p", { class: "hint", id: "viewer-note" });
    const toggle = h("button", { type: "button", id: "viewer-toggle" });
    // LIVE / REPLAY: what this tab's own view shows (a replay here changes no other browser's view)
    const badge = h("span", { class: "badge", id: "viewer-badge" });
    const back = h("button", { type: "button", id: "viewer-live", hidden: true }, "Back to live");
    const showMode = (v) => {
      const replay = v && v.mode === "replay";
      badge.textContent = replay ? `REPLAY #${v.replay_trial_id}` : "LIVE";
      badge.className = `badge ${replay ? "replay" : "live"}`;
      badge.dataset.mode = replay ? "replay" : "live";
      back.hidden = !replay;
    };
    const pollMode = async () => {
      const v = await viewerInfo({ fresh: true });
      if (v && v.raw) showMode(v.raw);
    };
    back.addEventListener("click", async () => { await viewLive(); await pollMode(); });
    showMode(info.raw);
    const paint = () => {
      const on = viewerMode() === "on";
      // paused: unloaded, not only hidden (a hidden viewer still decodes every scene update)
      frame.hidden = !on;
      if (on && frame.getAttribute("src") !== info.url) frame.src = info.url;
      if (!on && frame.getAttribute("src") !== "about:blank") frame.src = "about:blank";
      toggle.textContent = on ? "Pause the 3D view" : "Show the 3D view";
      viewer.dataset.mode = on ? "on" : "paused";
      note.textContent = on ? "" : `The 3D view is paused${softwareGl() ? ": this browser draws 3D without a GPU, " +
        "a load on this machine's CPU (docs/reliability.md)" : ""}. The 2D map above stays live.`;
      clearInterval(badgeTimer);
      badgeTimer = on ? setInterval(pollMode, 2000) : null; // the view's own "load replay" changes its mode
    };
    toggle.addEventListener("click", () => { setViewerMode(viewerMode() === "on" ? "paused" : "on"); paint(); });
    paint();
    viewer.replaceChildren(h("div", { class: "row tight" }, badge, back),
      h("div", { class: "viewer-box", title: "drag the corner to resize" }, frame), note,
      h("div", { class: "row actions" }, toggle,
      h("a", { href: info.url, target: "_blank", rel: "noopener" }, "open this view in its own tab")));
  } else {
    const guess = `${location.protocol}//${location.hostname}:${config.viser_port}/`;
    viewer.replaceChildren(h("div", { class: "placeholder", id: "viewer-placeholder" },
      h("p", {}, "The 3D view is not announced by this server (GET /api/viewer gives no URL)."),
      h("p", {}, "When the viser publisher runs it is served at ", h("a", { href: guess, target: "_blank", rel: "noopener" }, guess),
        " (PREDNAV_VISER_PORT), and it appears here.")));
  }
  return () => {
    clearInterval(badgeTimer);
    bus.removeEventListener("status", onStatus); bus.removeEventListener("trial", onTrial);
    bus.removeEventListener("trace", onTrace); view.destroy();
  };
}
