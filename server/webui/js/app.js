// The operator console: hash router, header (run state, token, e-stop), and the pages.
// E-stop: the red button in the header of every page, or the Esc key anywhere (even in a field).

import { askToken, get, getToken, onTokenChange, post, setToken, showError, showInfo } from "./api.js";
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
  try {
    cleanup = (await page.mount(main, { args, query, config })) || null;
  } catch (e) {
    if (!(e && e.status !== undefined)) showError(`page failed: ${e.message || e}`);
  }
}

// ------------------------------------------------------------------ e-stop

let estopBusy = false;

export async function estop() {
  if (estopBusy) return;
  estopBusy = true;
  const btn = document.getElementById("estop");
  btn.classList.add("pressed");
  if (!getToken()) showError("E-STOP not sent yet: it needs the API token; enter it and the e-stop goes out");
  try {
    const r = await post("/estop");
    showInfo(r.acknowledged ? `E-stop engaged: trial ${r.trial_id} braking (${r.latency_ms?.toFixed(0)} ms)`
                            : "E-stop engaged: nothing new starts until it is cleared");
  } catch { /* banner shown */ } finally {
    estopBusy = false;
    btn.classList.remove("pressed");
    renderHeader(live.status);
  }
}

async function clearEstop() {
  try { await post("/estop/clear"); showInfo("E-stop cleared"); } catch { /* banner shown */ }
}

function renderHeader(s) {
  const el = document.getElementById("runstate");
  const engaged = !!(s && s.estop);
  document.body.classList.toggle("estopped", engaged);
  document.getElementById("estop-clear").hidden = !engaged;
  document.getElementById("estop").classList.toggle("engaged", engaged);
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

function renderToken(token) {
  const b = document.getElementById("token-btn");
  b.textContent = token ? "Token ✓" : "Token: not set";
  b.classList.toggle("missing", !token);
  b.title = token ? "API token set for this tab (click to change or forget)" : "Enter the API token";
}

async function init() {
  document.getElementById("estop").addEventListener("click", estop);
  document.getElementById("estop-clear").addEventListener("click", clearEstop);
  document.getElementById("token-btn").addEventListener("click", async () => {
    if (getToken() && !confirm("Change the API token? (Cancel keeps it; OK asks for a new one)")) return;
    setToken(null);
    await askToken();
  });
  // Esc engages the e-stop on every page, before anything else sees the key (fields included).
  window.addEventListener("keydown", (ev) => {
    if (ev.key === "Escape") {
      ev.preventDefault(); // keeps an open token dialog open: the e-stop is sent once the token is in
      estop();
    }
  }, { capture: true });
  onTokenChange(renderToken);
  renderToken(getToken());
  bus.addEventListener("status", (ev) => renderHeader(ev.detail));
  try {
    Object.assign(config, await get("/console", { quiet: true }));
  } catch { showError("GET /api/console failed: limits unknown (v_max ceiling assumed 6 m/s)"); }
  try {
    await loadVocabulary(); // outcome and state names for the pages' lists, from the server's enums
  } catch { showError("GET /api/vocabulary failed: the outcome and state lists are empty"); }
  startLive();
  window.addEventListener("hashchange", route);
  await route();
  if (!getToken()) askToken("Enter the API token once for this browser session.");
}

init();
