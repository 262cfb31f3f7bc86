// Tiny DOM helpers: h(tag, attrs, ...children), formatting of numbers, dates and outcomes.
// The outcome names themselves come from the server (vocabulary.js, GET /api/vocabulary).

import { describeOutcome } from "./vocabulary.js";

export function h(tag, attrs = {}, ...children) {
  const el = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) {
    if (v === undefined || v === null || v === false) continue;
    if (k === "class") el.className = v;
    else if (k.startsWith("on")) el.addEventListener(k.slice(2), v);
    else if (k === "dataset") Object.assign(el.dataset, v);
    else if (k in el && typeof v !== "string") el[k] = v;
    else el.setAttribute(k, v === true ? "" : v);
  }
  for (const c of children.flat()) if (c !== null && c !== undefined && c !== false) el.append(c);
  return el;
}

export function num(v, digits = 2, unit = "") {
  if (v === null || v === undefined || Number.isNaN(v)) return "—";
  return `${Number(v).toFixed(digits)}${unit ? ` ${unit}` : ""}`;
}

export function date(s) {
  if (!s) return "—";
  const d = new Date(s);
  return d.toLocaleString(undefined, { year: "numeric", month: "2-digit", day: "2-digit",
                                       hour: "2-digit", minute: "2-digit", second: "2-digit" });
}

export function outcomeBadge(outcome, operator) {
  const o = outcome || "—";
  const about = outcome ? describeOutcome(outcome) : "";
  const who = operator ? "recorded by the operator" : "automatic";
  return h("span", { class: `badge o-${o}`, title: about ? `${about} (${who})` : who }, o, operator ? " ✎" : "");
}

export function field(label, input, hint) {
  return h("label", { class: "field" }, h("span", { class: "label" }, label), input,
           hint ? h("small", { class: "hint" }, hint) : null);
}

export function card(title, ...children) {
  return h("section", { class: "card" }, title ? h("h2", {}, title) : null, ...children);
}

export function download(filename, text, type = "text/csv") {
  const url = URL.createObjectURL(new Blob([text], { type }));
  const a = h("a", { href: url, download: filename });
  document.body.append(a); a.click(); a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 1000);
}
