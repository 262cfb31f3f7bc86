// History: trials filtered (outcome, state, prediction, a part of the world's name, v_max range,
// dates, experiment; contradictory ranges are refused with a message), sorted by any column shown
// (server-side), paginated. A row opens the trial's detail page. Each row says
// why a trial failed (its reason, beside the outcome); above the table, failures counted by reason
// over the listed trials.

import { get, query } from "../api.js";
import { card, date, field, h, num, outcomeBadge } from "../dom.js";
import { describeOutcome, describeReason, FAILURE_REASONS, OUTCOMES, TRIAL_STATES } from "../vocabulary.js";

const COLUMNS = [
  ["id", "#", "id"], ["created_at", "date", "created_at"], ["world", "world", "world"],
  ["prediction", "prediction", "prediction"], ["v_max", "v_max [m/s]", "v_max"], ["outcome", "outcome", "outcome"],
  ["reason", "reason"], ["time_to_goal_s", "time to goal [s]"], ["max_speed_mps", "max speed [m/s]"], ["state", "state"],
];

const saved = { sort: "-id", limit: 25, offset: 0, filters: {} }; // kept while the tab lives

/** The listed trials' failures counted by reason ("no_path 3 · dt_infeasible 1"), in the vocabulary's order. */
function reasonCounts(items) {
  const counts = new Map();
  for (const t of items) if (t.reason) counts.set(t.reason, (counts.get(t.reason) || 0) + 1);
  if (!counts.size) return [items.length ? "no failure reasons among the listed trials" : ""];
  const order = [...FAILURE_REASONS, ...[...counts.keys()].filter((r) => !FAILURE_REASONS.includes(r))];
  const parts = order.filter((r) => counts.has(r)).map((r) =>
    h("span", { class: "reason-count", dataset: { reason: r, n: String(counts.get(r)) }, title: describeReason(r) },
      `${r} ${counts.get(r)}`));
  const total = [...counts.values()].reduce((a, b) => a + b, 0);
  return [`${total} of ${items.length} listed trials did not succeed; by reason: `, ...parts.flatMap((p, i) => (i ? [" · ", p] : [p]))];
}

export async function mount(root, { query: hashQuery }) {
  const models = await get("/models", { quiet: true }).catch(() => []);
  for (const k of ["experiment_id", "outcome", "world", "prediction"]) {
    if (hashQuery.get(k)) { saved.filters = { ...saved.filters, [k]: hashQuery.get(k) }; saved.offset = 0; }
  }
  const f = saved.filters;
  const outcome = h("select", { id: "f-outcome" }, h("option", { value: "" }, "any"),
                    OUTCOMES.map((o) => h("option", { value: o, selected: f.outcome === o, title: describeOutcome(o) }, o)));
  const state = h("select", { id: "f-state" }, ["", ...TRIAL_STATES]
    .map((o) => h("option", { value: o, selected: f.state === o }, o || "any")));
  const prediction = h("select", { id: "f-prediction" }, h("option", { value: "" }, "any"),
                       models.map((m) => h("option", { value: m.id, selected: f.prediction === m.id }, m.id)));
  const world = h("input", { id: "f-world", type: "search", placeholder: "part of the name, e.g. building_31",
                             value: f.world || "" });
  const formError = h("p", { id: "filter-error", class: "error-text", role: "alert" });
  const vmin = h("input", { id: "f-vmin", type: "number", step: 0.1, min: 0, value: f.v_max_min || "" });
  const vmax = h("input", { id: "f-vmax", type: "number", step: 0.1, min: 0, value: f.v_max_max || "" });
  const after = h("input", { id: "f-after", type: "date", value: f.after || "" });
  const before = h("input", { id: "f-before", type: "date", value: f.before || "" });
  const exp = h("input", { id: "f-exp", type: "number", min: 1, step: 1, value: f.experiment_id || "" });
  const pageSize = h("select", { id: "page-size" }, [10, 25, 50, 100]
    .map((n) => h("option", { value: n, selected: saved.limit === n }, `${n} per page`)));
  const table = h("table", { class: "table", id: "trials-table" });
  const pager = h("div", { class: "row pager" });

  const form = h("form", { class: "filters", id: "filters", onsubmit: (ev) => { ev.preventDefault(); apply(); } },
    field("Outcome", outcome), field("State", state), field("Prediction", prediction), field("World", world),
    field("v_max ≥", vmin), field("v_max ≤", vmax), field("Created from", after), field("Created until", before),
    field("Experiment", exp),
    h("div", { class: "row actions" }, formError, h("button", { type: "submit", class: "primary" }, "Apply"),
      h("button", { type: "button", onclick: () => { saved.filters = {}; saved.offset = 0; location.hash = "#/history"; reload(true); } },
        "Reset")));

  function apply() {
    const problem = rangeProblem();
    formError.textContent = problem;
    if (problem) return; // nothing changes: the list stays as it was
    saved.filters = { outcome: outcome.value, state: state.value, prediction: prediction.value, world: world.value.trim(),
                      v_max_min: vmin.value, v_max_max: vmax.value, after: after.value, before: before.value,
                      experiment_id: exp.value };
    saved.offset = 0;
    load();
  }
  function rangeProblem() {
    const lo = vmin.value === "" ? null : +vmin.value, hi = vmax.value === "" ? null : +vmax.value;
    if (lo !== null && hi !== null && lo > hi) return `v_max ≥ ${lo} and ≤ ${hi} cannot both hold: no trial could match`;
    if (after.value && before.value && after.value > before.value) {
      return `created from ${after.value} until ${before.value}: the range ends before it starts`;
    }
    return "";
  }
  function reload(clear) {
    formError.textContent = "";
    if (clear) for (const el of [outcome, state, prediction, world, vmin, vmax, after, before, exp]) el.value = "";
    load();
  }
  pageSize.addEventListener("change", () => { saved.limit = +pageSize.value; saved.offset = 0; load(); });

  let pending = false; // a listed trial is queued or running: refresh the page now and then
  let loads = 0; // the latest load's number: an answer to an older one (a slow server) is dropped
  async function load() {
    const mine = ++loads;
    const q = saved.filters;
    const params = { outcome: q.outcome, state: q.state, prediction: q.prediction, world_contains: q.world,
                     v_max_min: q.v_max_min, v_max_max: q.v_max_max, experiment_id: q.experiment_id,
                     created_after: q.after ? new Date(`${q.after}T00:00:00`).toISOString() : "",
                     created_before: q.before ? new Date(`${q.before}T23:59:59`).toISOString() : "",
                     sort: saved.sort, limit: saved.limit, offset: saved.offset };
    let page;
    pending = false;
    try { page = await get(`/trials${query(params)}`); } catch { return; }
    if (mine !== loads) return; // filters or sorting changed meanwhile: the newer answer draws
    const head = h("tr", {}, COLUMNS.map(([key, label]) => {
      if (!key) return h("th", {}, label);
      const active = saved.sort.replace("-", "") === key;
      const arrow = active ? (saved.sort.startsWith("-") ? " ▼" : " ▲") : "";
      return h("th", { class: "sortable", dataset: { sort: key }, title: "sort by this column",
                       onclick: () => { saved.sort = active && !saved.sort.startsWith("-") ? `-${key}` : key; saved.offset = 0; load(); } },
               label + arrow);
    }));
    const rows = page.items.map((t) => h("tr", { class: "clickable", dataset: { id: t.id },
                                                 onclick: () => { location.hash = `#/trials/${t.id}`; } },
      h("td", {}, h("a", { href: `#/trials/${t.id}` }, String(t.id))), h("td", {}, date(t.created_at)),
      h("td", {}, t.world), h("td", {}, t.prediction), h("td", { class: "num" }, num(t.v_max, 1)),
      h("td", {}, outcomeBadge(t.outcome, t.operator_outcome)),
      h("td", { class: "reason", title: t.reason ? describeReason(t.reason) : "" }, t.reason || ""),
      h("td", { class: "num" }, num(t.metrics?.time_to_goal_s, 2)), h("td", { class: "num" }, num(t.metrics?.max_speed_mps, 2)),
      h("td", {}, t.state)));
    table.dataset.query = query(params); // which question the rows answer (a test, or a look in devtools, reads it)
    table.replaceChildren(h("thead", {}, head),
      h("tbody", {}, rows.length ? rows : h("tr", {}, h("td", { colspan: COLUMNS.length, class: "hint" }, "no trials match"))));
    pending = page.items.some((t) => t.state !== "done");
    reasons.replaceChildren(...reasonCounts(page.items));
    const first = page.total ? page.offset + 1 : 0;
    const last = page.offset + page.items.length;
    pager.replaceChildren(
      h("button", { type: "button", id: "prev-page", disabled: page.offset === 0,
                    onclick: () => { saved.offset = Math.max(0, saved.offset - saved.limit); load(); } }, "‹ Prev"),
      h("span", { id: "page-info" }, `${first}–${last} of ${page.total}`),
      h("button", { type: "button", id: "next-page", disabled: last >= page.total,
                    onclick: () => { saved.offset += saved.limit; load(); } }, "Next ›"),
      pageSize);
  }

  const reasons = h("p", { id: "reason-counts", class: "hint" });
  root.append(card("Filters", form), card("Trials", reasons, h("div", { class: "scroll" }, table), pager));
  await load();
  const timer = setInterval(() => { if (pending && document.visibilityState === "visible") load(); }, 5000);
  return () => clearInterval(timer);
}
