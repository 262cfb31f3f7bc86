// REST client of the console: JSON in and out, the bearer token (session storage, checked with
// the server when it is entered), and an error banner that shows the server's own message for
// every failed call.

const TOKEN_KEY = "prednav.token";
const listeners = new Set();
let pendingToken = null; // a Promise while the token dialog is open
// What the server said of the stored token: "ok" (GET /api/auth took it), "unverified" (not asked
// yet, or the server did not answer), or "unset". A refused token is never kept.
let tokenState = "unset";

export function getToken() { return sessionStorage.getItem(TOKEN_KEY); }

export function tokenStatus() { return getToken() ? tokenState : "unset"; }

export function setToken(token, state = "unverified") {
  if (token) sessionStorage.setItem(TOKEN_KEY, token); else sessionStorage.removeItem(TOKEN_KEY);
  tokenState = token ? state : "unset";
  if (tokenState === "ok") clearBanner("token"); // its cause is gone
  for (const fn of listeners) fn(getToken(), tokenStatus());
}

export function onTokenChange(fn) { listeners.add(fn); }

/**
 * Ask the server whether ``token`` is its own (GET /api/auth, which changes nothing): resolves with
 * {state: "ok" | "wrong" | "unverified", message}. "unverified": the server did not answer, or
 * holds back after wrong tokens (429).
 */
export async function checkToken(token) {
  let res;
  try {
    res = await fetch("/api/auth", { headers: { Authorization: `Bearer ${token}` }, cache: "no-store" });
  } catch (e) {
    return { state: "unverified", message: `the server did not answer (${e.message}); the token is kept unchecked` };
  }
  if (res.ok) return { state: "ok", message: "" };
  let body = null;
  try { body = await res.json(); } catch { /* not JSON */ }
  const msg = detailText(body, res.statusText || "refused");
  if (res.status === 401) return { state: "wrong", message: `the server refused this token (401): ${msg}` };
  return { state: "unverified", message: `the token could not be checked (${res.status}): ${msg}` };
}

/** Check the stored token once (at start-up): a refused one is forgotten, and the header says so. */
export async function verifyStoredToken() {
  const token = getToken();
  if (!token) return "unset";
  const r = await checkToken(token);
  if (getToken() !== token) return tokenStatus(); // changed meanwhile
  if (r.state === "wrong") {
    setToken(null);
    showError(`The stored API token was refused: ${r.message}. Enter the right one (Token button).`, { key: "token" });
    return "wrong";
  }
  setToken(token, r.state);
  return r.state;
}

/**
 * Ask for the token in the dialog; resolves with it once the server took it (or could not be
 * asked), or null when cancelled. A refused token keeps the dialog open with the server's reason.
 * The dialog is not modal: the e-stop in the header stays within reach while it is open.
 */
export function askToken(reason = "") {
  if (pendingToken) return pendingToken;
  const dialog = document.getElementById("token-dialog");
  const input = document.getElementById("token-input");
  const form = document.getElementById("token-form");
  const p = dialog.querySelector("p.reason") || document.createElement("p");
  p.className = "reason error-text";
  p.id = "token-reason";
  p.textContent = reason;
  if (!p.parentNode) form.insertBefore(p, form.querySelector("label"));
  input.value = "";
  pendingToken = new Promise((resolve) => {
    const done = (value) => {
      form.removeEventListener("submit", onSubmit);
      document.getElementById("token-cancel").removeEventListener("click", onCancel);
      if (dialog.open) dialog.close();
      pendingToken = null;
      resolve(value);
    };
    const onSubmit = async (ev) => {
      ev.preventDefault();
      const t = input.value.trim();
      if (!t) return;
      p.textContent = "checking the token with the server …";
      const r = await checkToken(t);
      if (r.state === "wrong") { p.textContent = r.message; input.select(); return; }
      setToken(t, r.state);
      if (r.state !== "ok") showError(r.message);
      done(t);
    };
    const onCancel = (ev) => { ev?.preventDefault?.(); done(null); };
    form.addEventListener("submit", onSubmit);
    document.getElementById("token-cancel").addEventListener("click", onCancel);
  });
  dialog.show();
  input.focus();
  return pendingToken;
}

/** Close the token dialog if it is open (the e-stop's own token field takes over). */
export function cancelTokenDialog() {
  const cancel = document.getElementById("token-cancel");
  if (pendingToken && cancel) cancel.click();
}

export class ApiError extends Error {
  constructor(status, message, method, path) {
    super(message);
    this.status = status; this.method = method; this.path = path;
  }
}

/** The server's message from an error body: FastAPI's detail (string or list of field errors). */
export function detailText(body, fallback) {
  if (!body || typeof body !== "object") return fallback;
  const d = body.detail;
  let text;
  if (typeof d === "string") text = d;
  else if (Array.isArray(d)) {
    text = d.map((e) => {
      const loc = (e.loc || []).filter((p) => p !== "body" && p !== "query" && p !== "path").join(".");
      return loc ? `${loc}: ${e.msg}` : e.msg;
    }).join("; ");
  } else text = fallback;
  if (Array.isArray(body.valid) && body.valid.length) text += ` (valid: ${body.valid.join(", ")})`;
  return text;
}

// ------------------------------------------------------------------------- banner

/** An error banner (dismissible). ``key``: a banner of the same key is replaced, and clearBanner(key)
 * removes it when its cause is gone. The same text twice moves the old banner to the top. */
export function showError(message, { key } = {}) {
  const banner = document.getElementById("banner");
  for (const old of banner.querySelectorAll(".banner-item")) {
    if ((key && old.dataset.key === key) || old.querySelector(".banner-text")?.textContent === message) old.remove();
  }
  const item = document.createElement("div");
  item.className = "banner-item";
  if (key) item.dataset.key = key;
  const text = document.createElement("span");
  text.className = "banner-text";
  text.textContent = message;
  const close = document.createElement("button");
  close.type = "button"; close.className = "banner-close"; close.textContent = "✕";
  close.title = "dismiss"; close.setAttribute("aria-label", "dismiss");
  close.addEventListener("click", () => item.remove());
  item.append(text, close);
  banner.prepend(item);
  while (banner.children.length > 5) banner.lastChild.remove();
}

export function clearBanner(key) {
  for (const old of document.querySelectorAll(`#banner .banner-item[data-key="${key}"]`)) old.remove();
}

export function showInfo(message) {
  const banner = document.getElementById("banner");
  const item = document.createElement("div");
  item.className = "banner-item info";
  item.textContent = message;
  banner.prepend(item);
  setTimeout(() => item.remove(), 4000);
}

// ------------------------------------------------------------------------- calls

/**
 * Call ``/api{path}``. Options: ``auth`` (send the token, asking for it first), ``quiet`` (no banner),
 * ``raw`` (return the Response), ``body`` (JSON). Throws ApiError after showing the banner.
 */
export async function api(method, path, { body, auth = false, quiet = false, raw = false } = {}) {
  const headers = {};
  if (body !== undefined) headers["Content-Type"] = "application/json";
  if (auth) {
    let token = getToken();
    if (!token) token = await askToken("This action needs the API token.");
    if (!token) {
      const err = new ApiError(401, "no API token entered", method, path);
      if (!quiet) showError(`${method} /api${path}: not sent, no API token entered`);
      throw err;
    }
    headers.Authorization = `Bearer ${token}`;
  }
  let res;
  try {
    res = await fetch(`/api${path}`, { method, headers, body: body === undefined ? undefined : JSON.stringify(body),
                                       cache: "no-store" });
  } catch (e) {
    const err = new ApiError(0, `the server did not answer (${e.message})`, method, path);
    if (!quiet) showError(`${method} /api${path}: ${err.message}`);
    throw err;
  }
  if (!res.ok) {
    let parsed = null;
    try { parsed = await res.json(); } catch { /* not JSON */ }
    const msg = detailText(parsed, res.statusText || "request failed");
    const err = new ApiError(res.status, msg, method, path);
    if (res.status === 401 && auth) setToken(null);
    if (!quiet) {
      showError(`${method} /api${path} failed (${res.status}): ${msg}` +
                (res.status === 401 ? " — enter the token again (Token button)" : ""));
    }
    throw err;
  }
  if (auth && tokenState !== "ok" && getToken()) setToken(getToken(), "ok");
  if (raw) return res;
  if (res.status === 204) return null;
  const type = res.headers.get("content-type") || "";
  return type.includes("json") ? res.json() : res.text();
}

export const get = (path, opts) => api("GET", path, opts);
export const post = (path, body, opts = {}) => api("POST", path, { ...opts, body, auth: true });
export const put = (path, body, opts = {}) => api("PUT", path, { ...opts, body, auth: true });

/** Query string from an object, skipping empty values. */
export function query(params) {
  const q = new URLSearchParams();
  for (const [k, v] of Object.entries(params)) if (v !== undefined && v !== null && v !== "") q.set(k, v);
  const s = q.toString();
  return s ? `?${s}` : "";
}
