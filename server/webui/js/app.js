// The operator console: hash router, header (run state, token, e-stop), and the pages.
// E-stop: the red button in the header of every page, or the Esc key anywhere (even in a field);
// estop.js sends it and keeps sending it until the server has it.

import { askToken, get, getToken, onTokenChange, post, setToken, showError, showInfo, tokenStatus,
         verifyStoredToken } from "./api.js";
import { deliveredInfo, engage, initEstop } from "./estop.js";
import { bus, live, startLive } from "./live.js";
import * as experiments from "./pages/experiments.js";
import * as history from "./pages/history.js";
import * as livePage from "./pages/live.js";
import * as run from "./pages/run.js";
import * as trial from "./pages/trial.js";
import { loadVocabulary } from "./vocabulary.js";

export const config = { v_max_ceiling: 6, viser_port: 8080, vehicles: ["sim"], version: "" };

const routes = [
  [/^\/run$/, run, "run"],
  [/^\/live$/, livePage, "live"],
  [/^\/history$/, history, "history"],
  [/^\/trials\/(\d+)$/, trial, "history"],
  [/^\/experiments$/, experiments, "experiments"],
  [/^\/experiments\/(\d+)$/, experiments, "experiments"],
];

let cleanup = null;

function parseHash() {
  const h = location.hash.replace(/^#/, "") || "/run";
  const [path, q] = h.split("?");
  return { path, query: new URLSearchParams(q || "") };
}

async function route() {
  const { path, query } = parseHash();
  const hit = routes.find(([re]) => re.test(path));
  if (!hit) { location.hash = "#/run"; return; }
  const [re, page, nav] = hit;
  const args = path.match(re).slice(1);
  if (cleanup) { try { cleanup(); } catch { /* page gone */ } cleanup = null; }
  for (const a of document.querySelectorAll("#nav a")) a.classList.toggle("active", a.dataset.page === nav);
  const main = document.getElementById("page");
  main.replaceChildren();
  main.dataset.page = nav;
  window.scrollTo(0, 0); // a new page starts at its top (Start lands on Live with the map in view)
  try {
    cleanup = (await page.mount(main, { args, query, config })) || null;
  } catch (e) {
    if (!(e && e.status !== undefined)) showError(`page failed: ${e.message || e}`);
  }
}

// ------------------------------------------------------------------ e-stop

async function clearEstop() {
  try { await post("/estop/clear"); showInfo("E-stop cleared"); } catch { /* banner shown */ }
}

let lostSince = null;

function renderHeader(s) {
  const el = document.getElementById("runstate");
  const engaged = !!(s && s.estop);
  document.body.classList.toggle("estopped", engaged);
  document.getElementById("estop-clear").classList.toggle("gone", !engaged); // keeps its place: E-STOP never moves
  document.getElementById("estop-clear").disabled = !engaged;
  document.getElementById("estop").classList.toggle("engaged", engaged);
  if (live.connected === false && lostSince !== null) {
    const was = s && s.state === "running" ? `running #${s.trial_id}` : (s ? s.state : "unknown");
    el.textContent = `CONNECTION LOST · state unknown (last seen: ${was})`;
    el.dataset.state = "lost";
    return;
  }
  if (!s) { el.textContent = "server: no answer"; el.dataset.state = "down"; return; }
  const parts = [];
  if (engaged) parts.push("E-STOP ENGAGED");
  if (s.state === "running") {
    parts.push(`running #${s.trial_id}`);
    if (s.speed_mps != null) parts.push(`${s.speed_mps.toFixed(2)} m/s`);
  } else parts.push("idle");
  if (s.queue_length) parts.push(`${s.queue_length} queued`);
  if (s.worker && !s.worker.ready) parts.push("worker starting");
  el.textContent = parts.join(" · ");
  el.dataset.state = engaged ? "estop" : s.state;
}

function renderToken() {
  const b = document.getElementById("token-btn");
  const st = tokenStatus();
  b.textContent = { ok: "Token ✓", unverified: "Token: unchecked", unset: "Token: not set" }[st] || "Token";
  b.dataset.state = st;
  b.classList.toggle("missing", st !== "ok");
  b.title = { ok: "the server took this tab's API token (click to change or forget)",
              unverified: "a token is stored but the server has not confirmed it yet (click to change)",
              unset: "Enter the API token" }[st] || "";
}

/** The stream is lost: a full-width bar within a second, stale values greyed out. */
function renderConnection(up) {
  const bar = document.getElementById("conn-lost");
  if (up) {
    lostSince = null;
    bar.hidden = true;
    document.body.classList.remove("stale");
  } else {
    if (lostSince === null) lostSince = Date.now();
    bar.hidden = false;
    document.body.classList.add("stale");
  }
  renderHeader(live.status);
}

function tickConnection() {
  if (lostSince === null) return;
  const last = live.lastMessageAt ? new Date(live.lastMessageAt).toLocaleTimeString() : "never";
  document.getElementById("conn-lost-detail").textContent =
    `no word from the server for ${((Date.now() - (live.lastMessageAt || lostSince)) / 1000).toFixed(0)} s ` +
    `(last update ${last}); the values below are stale; reconnecting …`;
}

async function init() {
  initEstop({ delivered: (body, ms) => { deliveredInfo(body, ms); renderHeader(live.status); } });
  document.getElementById("estop-clear").addEventListener("click", clearEstop);
  document.getElementById("token-btn").addEventListener("click", async () => {
    if (getToken() && !confirm("Change the API token? (Cancel keeps it; OK asks for a new one)")) return;
    setToken(null);
    await askToken();
  });
  // Esc engages the e-stop on every page, before anything else sees the key (fields included).
  window.addEventListener("keydown", (ev) => {
    if (ev.key === "Escape") {
      ev.preventDefault();
      engage(ev);
    }
  }, { capture: true });
  onTokenChange(renderToken);
  renderToken();
  bus.addEventListener("status", (ev) => renderHeader(ev.detail));
  bus.addEventListener("connection", (ev) => renderConnection(ev.detail));
  setInterval(tickConnection, 500);
  startLive(); // first: a server that does not answer shows as lost even before the page loads
  try {
    Object.assign(config, await get("/console", { quiet: true }));
  } catch { showError("GET /api/console failed: limits unknown (v_max ceiling assumed 6 m/s)"); }
  try {
    await loadVocabulary(); // outcome and state names for the pages' lists, from the server's enums
  } catch { showError("GET /api/vocabulary failed: the outcome and state lists are empty"); }
  window.addEventListener("hashchange", route);
  await route();
  if (getToken()) verifyStoredToken();
  else askToken("Enter the API token once for this browser session.");
}

init();
