// The live state shared by the pages: GET /api/status, kept current by the /api/stream WebSocket
// (status snapshots every replan, trial and e-stop events, a ping every 0.5 s when idle) and a slow
// poll as a safety net. The stream counts as lost when it closes or is silent for STALE_MS: the
// console then says "CONNECTION LOST" and greys out what it shows.
//
// ``trace`` keeps the running trial's speed, v_max, track and events whatever page is open, and
// refills them from the trial's log after a reload, so that the Live page's plots survive both.

import { api, get } from "./api.js";

export const bus = new EventTarget();
export const live = { status: null, connected: null, lastMessageAt: 0 }; // connected: null until known

const STALE_MS = 2000;
const FIRST_MS = 4000; // a page still loading (the 3D view too) may wait longer for the first message
let ws = null;
let wsGen = 0;
let pollTimer = null;
let retryMs = 500;
let lastTick = 0; // the watchdog's previous run
let resumedAt = 0; // when this page last ran again after a stall of its own
let socketAt = 0; // when the current socket was opened; 0 while waiting to reconnect

/** The running (or the last) trial's time series: [[t_s, value], ...], track [[x, y]], events. */
export const trace = { trialId: null, speed: [], vmax: [], track: [], events: [], last: null, refilled: false };

function resetTrace(id) {
  Object.assign(trace, { trialId: id, speed: [], vmax: [], track: [], events: [], last: null, refilled: false });
}

function mark(t, what, detail = "") {
  const at = trace.track[trace.track.length - 1];
  trace.events.push({ t, what, detail, x: at ? at[0] : null, y: at ? at[1] : null });
}

/** Append a status snapshot of the running trial to ``trace`` (and mark what changed). */
function record(s) {
  if (!s || s.state !== "running" || !s.trial_id) return;
  if (s.trial_id !== trace.trialId) { resetTrace(s.trial_id); refill(s.trial_id); }
  const prev = trace.last;
  if (s.pose) trace.last = s;
  if (s.t_s == null) return;
  const lastT = trace.speed.length ? trace.speed[trace.speed.length - 1][0] : -Infinity;
  if (s.t_s <= lastT) return;
  if (prev && prev.t_s != null) {
    if (s.v_max != null && prev.v_max != null && s.v_max !== prev.v_max) mark(s.t_s, "v_max", `${s.v_max} m/s`);
    if (s.goal && prev.goal && (s.goal[0] !== prev.goal[0] || s.goal[1] !== prev.goal[1])) {
      mark(s.t_s, "goal", `(${s.goal[0].toFixed(2)}, ${s.goal[1].toFixed(2)})`);
    }
  }
  if (s.speed_mps != null) trace.speed.push([s.t_s, s.speed_mps]);
  if (s.v_max != null) trace.vmax.push([s.t_s, s.v_max]);
  if (s.pose) trace.track.push([s.pose.x, s.pose.y]);
}

/** After a reload (or a trial that started before this page): what the log holds so far goes first. */
async function refill(id) {
  let text;
  try {
    const res = await fetch(`/api/trials/${id}/log`, { cache: "no-store" });
    if (!res.ok) return;
    text = await res.text();
  } catch { return; }
  if (trace.trialId !== id) return;
  const speed = [], vmax = [], track = [], events = [];
  const times = [];
  let v = null;
  for (const line of text.split("\n")) {
    let r;
    try { r = JSON.parse(line); } catch { continue; }
    if (r.kind === "header") v = r.spec?.v_max ?? null;
    else if (r.kind === "poses") {
      for (const p of r.rows) {
        speed.push([p[0], p[4]]); track.push([p[1], p[2]]); times.push(p[0]);
        if (v != null) vmax.push([p[0], v]);
      }
    } else if (r.kind === "event") {
      if (r.what === "v_max") v = r.v_max;
      events.push({ t: r.t, what: r.what, detail: eventDetail(r) });
    }
  }
  for (const e of events) { const at = track[nearestIndex(times, e.t)]; if (at) { e.x = at[0]; e.y = at[1]; } }
  const first = trace.speed.length ? trace.speed[0][0] : Infinity;
  const before = (pts) => pts.filter((p) => p[0] < first);
  trace.speed = [...before(speed), ...trace.speed];
  trace.vmax = [...before(vmax), ...trace.vmax];
  trace.track = [...track.slice(0, before(speed).length), ...trace.track];
  trace.events = [...events.filter((e) => e.t < first), ...trace.events];
  trace.refilled = true;
  emit("trace", trace);
}

/** Index of the sample in sorted ``times`` nearest to ``t`` (-1 when empty). */
export function nearestIndex(times, t) {
  if (!times.length) return -1;
  let lo = 0, hi = times.length - 1;
  while (lo < hi) { const mid = (lo + hi) >> 1; if (times[mid] < t) lo = mid + 1; else hi = mid; }
  return lo > 0 && Math.abs(times[lo - 1] - t) < Math.abs(times[lo] - t) ? lo - 1 : lo;
}

/** A log event's detail, in a few words. */
export function eventDetail(r) {
  switch (r.what) {
    case "v_max": return `${r.v_max} m/s`;
    case "goal": return r.goal ? `(${(+r.goal[0]).toFixed(2)}, ${(+r.goal[1]).toFixed(2)})` +
      (r.yaw != null ? `, heading ${Math.round((r.yaw * 180) / Math.PI)}°` : "") : "";
    case "recovery": return `attempt ${r.attempt}`;
    case "estop": case "estop_clear": return r.speed_mps != null ? `at ${(+r.speed_mps).toFixed(2)} m/s` : "";
    case "plan_failure": return [r.status, r.dt_status].filter(Boolean).join(", ");
    case "outcome": return [r.outcome, r.reason].filter(Boolean).join(": ");
    default: return "";
  }
}

function emit(type, detail) { bus.dispatchEvent(new CustomEvent(type, { detail })); }

export async function refreshStatus() {
  try {
    const s = await get("/status", { quiet: true });
    setStatus(s);
  } catch { /* the stream or the next poll will tell */ }
}

function setStatus(s) {
  live.status = s;
  record(s);
  emit("status", s);
}

function setConnected(up) {
  if (live.connected === up) return;
  live.connected = up;
  emit("connection", up);
}

function onMessage(msg) {
  if (msg.type === "status") {
    const prev = live.status || {};
    // stream snapshots carry the running trial's live fields only: keep the run state from before
    setStatus({ ...prev, ...msg, state: msg.trial_id ? "running" : prev.state });
  } else if (msg.type === "trial" || msg.type === "estop" || msg.type === "estop_ack") {
    if (msg.type === "estop" && trace.trialId !== null && live.status?.state === "running") {
      // the server's own word (engaged / released), at the running trial's latest time
      mark(trace.last?.t_s ?? 0, msg.engaged ? "estop" : "estop_clear");
    }
    emit(msg.type, msg);
    refreshStatus();
  }
  emit("message", msg);
}

function connect() {
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  const gen = ++wsGen;
  socketAt = Date.now();
  const sock = new WebSocket(`${proto}//${location.host}/api/stream`);
  ws = sock;
  sock.onmessage = (ev) => {
    if (gen !== wsGen) return;
    live.lastMessageAt = Date.now();
    retryMs = 500;
    setConnected(true); // the first message (a status snapshot) says the server is there
    try { onMessage(JSON.parse(ev.data)); } catch { /* ignore malformed */ }
  };
  sock.onclose = () => { if (gen === wsGen) lost(); };
}

/** The stream is gone (closed, or silent too long): say so at once, then reconnect with backoff. */
function lost() {
  wsGen += 1; // a late close of the old socket changes nothing
  socketAt = 0;
  try { ws?.close(); } catch { /* closing */ }
  setConnected(false);
  setTimeout(connect, retryMs);
  retryMs = Math.min(retryMs * 2, 4000);
}

function watchdog() {
  const now = Date.now();
  // a page that did not run for a while (its thread stalled, a background tab) cannot tell a
  // silent stream from messages still waiting to be read: it judges again from when it runs
  if (now - lastTick > 1000) resumedAt = now;
  lastTick = now;
  if (!socketAt) return; // waiting to reconnect
  // connected: silent since its last message; not yet: no first message since this socket opened
  const heard = live.connected ? live.lastMessageAt : socketAt;
  if (now - Math.max(heard, resumedAt) > (live.connected ? STALE_MS : FIRST_MS)) lost();
}

export function startLive() {
  connect();
  refreshStatus();
  pollTimer = setInterval(refreshStatus, 2000);
  setInterval(watchdog, 250);
}

export function stopLive() { clearInterval(pollTimer); ws?.close(); }

// ------------------------------------------------------------------ the 3D view (viser)

let viewerCache = null;
let viewerAt = 0;
const VIEW_KEY = "prednav.view"; // this tab's 3D view: private to it, kept across reloads

/** This tab's view key: the embedded 3D view's replay, follow and layers are this tab's alone. */
export function viewKey() {
  let k = sessionStorage.getItem(VIEW_KEY);
  if (!k || !/^[A-Za-z0-9_-]{1,64}$/.test(k)) {
    const b = crypto.getRandomValues(new Uint8Array(12));
    k = "console-" + Array.from(b, (x) => x.toString(16).padStart(2, "0")).join("");
    sessionStorage.setItem(VIEW_KEY, k);
  }
  return k;
}

/**
 * Where this tab's viser 3D view is, as the server announces it: GET /api/viewer?view=<key>
 * ({url, replay_url, mode, replay_trial_id}) or a ``viewer_url`` in the status. null when the server
 * announces none (the page then names the port it would be on). ``fresh``: skip the 10 s cache.
 */
export async function viewerInfo({ fresh = false } = {}) {
  if (!fresh && viewerCache !== null && Date.now() - viewerAt < 10000) return viewerCache || null;
  let info = null;
  try {
    const v = await get(`/viewer?view=${viewKey()}`, { quiet: true });
    const url = v && (v.url || v.viewer_url || v.viser_url);
    if (url) info = { url: absolute(url), replayUrl: v.replay_url || null, raw: v };
  } catch { /* not offered */ }
  const s = live.status || {};
  const su = s.viewer_url || s.viser_url || (s.viewer && s.viewer.url);
  if (!info && su) info = { url: absolute(su), replayUrl: null, raw: s.viewer || null };
  viewerCache = info || false;
  viewerAt = Date.now();
  return info;
}

/** Load trial ``id`` into this tab's 3D view (the Live page's), no other browser's. */
export async function replayHere(id) {
  await get(`/trials/${id}/replay?view=${viewKey()}&redirect=false`);
  viewerCache = null;
}

/** This tab's 3D view back on the live trial. */
export async function viewLive() {
  await api("POST", `/viewer/views/${viewKey()}/live`);
  viewerCache = null;
}

function absolute(url) {
  if (/^https?:\/\//.test(url)) return url;
  if (/^:\d+/.test(url)) return `${location.protocol}//${location.hostname}${url}`;
  return new URL(url, location.href).href;
}

/** The replay link of trial ``id`` in the 3D view, when the server offers one. */
export function replayUrl(info, id) {
  if (!info || !info.replayUrl) return null;
  const u = info.replayUrl.includes("{id}") ? info.replayUrl.replace("{id}", id)
                                            : `${info.replayUrl}${info.replayUrl.includes("?") ? "&" : "?"}trial=${id}`;
  return absolute(u);
}
