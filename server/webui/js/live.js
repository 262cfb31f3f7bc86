// The live state shared by the pages: GET /api/status, kept current by the /api/stream WebSocket
// (status snapshots every replan, trial and e-stop events) and a slow poll as a safety net.

import { get } from "./api.js";

export const bus = new EventTarget();
export const live = { status: null, connected: false };

let ws = null;
let pollTimer = null;
let retryMs = 500;

function emit(type, detail) { bus.dispatchEvent(new CustomEvent(type, { detail })); }

export async function refreshStatus() {
  try {
    const s = await get("/status", { quiet: true });
    setStatus(s);
  } catch { /* the stream or the next poll will tell */ }
}

function setStatus(s) {
  live.status = s;
  emit("status", s);
}

function onMessage(msg) {
  if (msg.type === "status") {
    const prev = live.status || {};
    // stream snapshots carry the running trial's live fields only: keep the run state from before
    setStatus({ ...prev, ...msg, state: msg.trial_id ? "running" : prev.state });
  } else if (msg.type === "trial" || msg.type === "estop" || msg.type === "estop_ack") {
    emit(msg.type, msg);
    refreshStatus();
  }
  emit("message", msg);
}

function connect() {
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  ws = new WebSocket(`${proto}//${location.host}/api/stream`);
  ws.onopen = () => { live.connected = true; retryMs = 500; emit("connection", true); };
  ws.onmessage = (ev) => { try { onMessage(JSON.parse(ev.data)); } catch { /* ignore malformed */ } };
  ws.onclose = () => {
    live.connected = false; emit("connection", false);
    setTimeout(connect, retryMs);
    retryMs = Math.min(retryMs * 2, 5000);
  };
}

export function startLive() {
  connect();
  refreshStatus();
  pollTimer = setInterval(refreshStatus, 2000);
}

export function stopLive() { clearInterval(pollTimer); ws?.close(); }

// ------------------------------------------------------------------ the 3D view (viser)

let viewerCache = null;
let viewerAt = 0;

/**
 * Where the viser 3D view is, as the server announces it: GET /api/viewer ({url, replay_url?}) or
 * a ``viewer_url`` in the status. null when the server announces none (the page then names the
 * port it would be on).
 */
export async function viewerInfo() {
  if (viewerCache !== null && Date.now() - viewerAt < 10000) return viewerCache || null;
  let info = null;
  try {
    const v = await get("/viewer", { quiet: true });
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
