// The fail-safe e-stop. Pressing E-STOP (a press, not a click: it goes out on pointerdown) or Esc
// sends POST /api/estop with the stored token at once. Nothing stands in its way: no dialog opens
// first. If it cannot be delivered (no token, a refused token, no answer) a full-screen
// "E-STOP NOT DELIVERED" takes the page, with a token field, and the e-stop is re-sent every
// RETRY_MS until the server acknowledges it or the operator gives up on purpose.

import { cancelTokenDialog, detailText, getToken, setToken, showInfo } from "./api.js";

const RETRY_MS = 500;
const SEND_TIMEOUT_MS = 2000;

let pending = false; // an e-stop is wanted and not yet delivered
let inFlight = false;
let timer = null;
let attempts = 0;
let pressedAt = 0;
let pressStamp = null; // the press's event timeStamp (performance.now's clock): latencies are measured from it
let onDelivered = () => {};

/** ``delivered(body, ms)`` is called with the server's answer once an e-stop got through. */
export function initEstop({ delivered }) {
  onDelivered = delivered;
  const btn = document.getElementById("estop");
  // pointerdown: the press itself sends it (a click waits for the release); click: keyboard activation
  btn.addEventListener("pointerdown", (ev) => { if (ev.button === 0) { pressedAt = performance.now(); engage(ev); } });
  btn.addEventListener("click", (ev) => { if (performance.now() - pressedAt > 1000) engage(ev); });
  document.getElementById("estop-fail-form").addEventListener("submit", (ev) => {
    ev.preventDefault();
    const input = document.getElementById("estop-fail-token");
    const t = input.value.trim();
    if (t) setToken(t); // the e-stop itself checks it: a refusal comes straight back here
    input.value = "";
    attempts = 0;
    send();
  });
  document.getElementById("estop-fail-giveup").addEventListener("click", () => {
    pending = false;
    clearTimeout(timer);
    hide();
  });
}

/** Engage the e-stop (the button, Esc, or any page's code); ``ev``: the input event, if any. */
export function engage(ev = null) {
  pressStamp = ev && ev.timeStamp ? ev.timeStamp : performance.now();
  document.getElementById("estop").classList.add("pressed");
  setTimeout(() => document.getElementById("estop").classList.remove("pressed"), 150);
  pending = true;
  attempts = 0;
  send();
}

async function send() {
  if (!pending || inFlight) return;
  clearTimeout(timer);
  const token = getToken();
  if (!token) {
    fail("this tab has no API token: type it below and the e-stop goes out at once", true);
    return;
  }
  inFlight = true;
  attempts += 1;
  const t0 = performance.now();
  const btn = document.getElementById("estop");
  if (attempts === 1) btn.dataset.pressToSendMs = (t0 - pressStamp).toFixed(1); // how long the page took to act
  const abort = new AbortController();
  const killer = setTimeout(() => abort.abort(), SEND_TIMEOUT_MS);
  let res = null;
  let error = null;
  try {
    res = await fetch("/api/estop", { method: "POST", headers: { Authorization: `Bearer ${token}` },
                                      cache: "no-store", signal: abort.signal });
  } catch (e) {
    error = abort.signal.aborted ? `no answer in ${SEND_TIMEOUT_MS / 1000} s` : e.message;
  } finally {
    clearTimeout(killer);
    inFlight = false;
  }
  if (!pending) return; // given up meanwhile
  if (res && res.ok) {
    pending = false;
    hide();
    btn.dataset.pressToAnswerMs = (performance.now() - pressStamp).toFixed(1); // includes the brake's acknowledgement
    btn.dataset.delivered = String(Number(btn.dataset.delivered || 0) + 1);
    let body = {};
    try { body = await res.json(); } catch { /* empty */ }
    onDelivered(body, performance.now() - t0);
    return;
  }
  if (res) {
    let body = null;
    try { body = await res.json(); } catch { /* not JSON */ }
    const msg = detailText(body, res.statusText || "refused");
    if (res.status === 401) {
      if (getToken() === token) setToken(null);
      fail(`the server refused the token (401: ${msg}): type the right one below`, true);
      return;
    }
    fail(`the server answered ${res.status}: ${msg}`, res.status === 429);
    return;
  }
  fail(`the server did not answer (${error})`, false);
}

function fail(why, needsToken) {
  cancelTokenDialog(); // this screen has its own token field
  const box = document.getElementById("estop-fail");
  document.getElementById("estop-fail-why").textContent = why;
  document.getElementById("estop-fail-tries").textContent =
    `${attempts} ${attempts === 1 ? "try" : "tries"} so far; retrying every ${RETRY_MS / 1000} s until the server takes it`;
  box.dataset.needsToken = needsToken ? "yes" : "no";
  const wasHidden = box.hidden;
  box.hidden = false;
  document.body.classList.add("estop-undelivered");
  if (wasHidden || needsToken) {
    const input = document.getElementById("estop-fail-token");
    if (document.activeElement !== input) input.focus();
  }
  timer = setTimeout(send, RETRY_MS);
}

function hide() {
  document.getElementById("estop-fail").hidden = true;
  document.body.classList.remove("estop-undelivered");
}

export function deliveredInfo(body, ms) {
  showInfo(body.acknowledged ? `E-stop engaged: trial ${body.trial_id} braking (server ${body.latency_ms?.toFixed(0)} ms, ` +
                               `round trip ${ms.toFixed(0)} ms)`
                             : `E-stop engaged: nothing new starts until it is cleared (round trip ${ms.toFixed(0)} ms)`);
}
