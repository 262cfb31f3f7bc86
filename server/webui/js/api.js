// REST client of the console: JSON in and out, the bearer token (session storage), and an error
// banner that shows the server's own message for every failed call.

const TOKEN_KEY = "prednav.token";
const listeners = new Set();
let pendingToken = null; // a Promise while the token dialog is open

export function getToken() { return sessionStorage.getItem(TOKEN_KEY); }

export function setToken(token) {
  if (token) sessionStorage.setItem(TOKEN_KEY, token); else sessionStorage.removeItem(TOKEN_KEY);
  for (const fn of listeners) fn(getToken());
}

export function onTokenChange(fn) { listeners.add(fn); }

/** Ask for the token in the dialog; resolves with it, or null when cancelled. */
export function askToken(reason = "") {
  if (pendingToken) return pendingToken;
  const dialog = document.getElementById("token-dialog");
  const input = document.getElementById("token-input");
  const form = document.getElementById("token-form");
  const p = dialog.querySelector("p.reason") || document.createElement("p");
  p.className = "reason error-text";
  p.textContent = reason;
  if (!p.parentNode) form.insertBefore(p, form.querySelector("label"));
  input.value = "";
  pendingToken = new Promise((resolve) => {
    const done = (value) => {
      form.removeEventListener("submit", onSubmit);
      document.getElementById("token-cancel").removeEventListener("click", onCancel);
      dialog.removeEventListener("cancel", onCancel);
      if (dialog.open) dialog.close();
      pendingToken = null;
      resolve(value);
    };
    const onSubmit = (ev) => { ev.preventDefault(); const t = input.value.trim(); setToken(t); done(t); };
    const onCancel = (ev) => { ev?.preventDefault?.(); done(null); };
    form.addEventListener("submit", onSubmit);
    document.getElementById("token-cancel").addEventListener("click", onCancel);
    dialog.addEventListener("cancel", onCancel);
  });
  dialog.showModal();
  input.focus();
  return pendingToken;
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

export function showError(message) {
  const banner = document.getElementById("banner");
  const item = document.createElement("div");
  item.className = "banner-item";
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
