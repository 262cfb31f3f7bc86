// Experiments: launch one from a file in missions/ (the total trial count and an ETA first, and a
// confirmation above CONFIRM_ABOVE trials), watch its progress, read the Table-I-style summary
// (success k/n, rate, 95% Wilson interval per cell; aborted and interrupted trials counted apart,
// never in the rates) and its bar chart.

import { get, post, showInfo } from "../api.js";
import { card, date, field, h, num } from "../dom.js";
import { barChart } from "../plot.js";

export const CONFIRM_ABOVE = 200; // trials: launching more asks first
const FALLBACK_TRIAL_S = 10; // wall seconds per batch trial when no finished trial says better

function progressBar(e) {
  const done = e.progress.done || 0;
  const notRun = e.progress.not_run || 0;
  const ran = done - notRun;
  const frac = e.n_trials ? ran / e.n_trials : 0;
  const text = notRun ? `${ran}/${e.n_trials} ran · ${notRun} not run (aborted)` : `${done}/${e.n_trials}`;
  return h("div", { class: "progress", title: text },
           h("div", { class: "progress-fill", style: `width: ${(100 * frac).toFixed(1)}%` }),
           h("span", {}, text));
}

/** Mean wall time of recent as-fast-as-possible trials [s] and how many it is from. */
async function secondsPerTrial() {
  try {
    const page = await get("/trials?state=done&sort=-id&limit=50", { quiet: true });
    const walls = page.items.filter((t) => !t.realtime && t.started_at && t.finished_at && t.outcome !== "aborted")
      .map((t) => (new Date(t.finished_at) - new Date(t.started_at)) / 1000).filter((s) => s > 0 && s < 3600);
    if (walls.length) return [walls.reduce((a, b) => a + b, 0) / walls.length, walls.length];
  } catch { /* no history */ }
  return [FALLBACK_TRIAL_S, 0];
}

function duration(s) {
  if (s < 90) return `${Math.round(s)} s`;
  if (s < 5400) return `${Math.round(s / 60)} min`;
  return `${(s / 3600).toFixed(1)} h`;
}

export async function mount(root, { args }) {
  return args.length ? detail(root, +args[0]) : overview(root);
}

async function overview(root) {
  const files = (await get("/missions")).filter((m) => m.kind === "experiment");
  const file = h("select", { id: "exp-file" }, files.map((f) => h("option", { value: f.name, disabled: !!f.error },
    `${f.name} — ${f.error ? `does not load: ${f.error}` : `${f.description} (${f.cells} cells × ${f.trials} trials)`}`)));
  const trials = h("input", { id: "exp-trials", type: "number", min: 1, max: 1000, step: 1, placeholder: "file's" });
  const list = h("table", { class: "table", id: "exp-table" });
  const total = h("p", { id: "exp-total", class: "hint", "aria-live": "polite" });
  const [perTrial, basis] = await secondsPerTrial();
  const count = () => {
    const f = files.find((x) => x.name === file.value);
    if (!f || f.error) return null;
    const per = trials.value ? parseInt(trials.value, 10) : f.trials;
    return { n: f.cells * per, cells: f.cells, per };
  };
  const showTotal = () => {
    const c = count();
    total.dataset.n = c ? String(c.n) : "";
    total.textContent = c ? `${c.n} trials (${c.cells} cells × ${c.per}); ETA about ${duration(c.n * perTrial)} ` +
      (basis ? `at the last ${basis} trials' ${perTrial.toFixed(1)} s each` : `at ~${FALLBACK_TRIAL_S} s each (no finished trials yet)`) +
      ", behind any queued trials" : "";
  };
  file.addEventListener("change", showTotal);
  trials.addEventListener("input", showTotal);
  const form = h("form", { id: "exp-form", class: "stack", onsubmit: async (ev) => {
    ev.preventDefault();
    const body = { file: file.value };
    if (trials.value) body.trials = parseInt(trials.value, 10);
    const c = count();
    if (c && c.n > CONFIRM_ABOVE && !confirm(`Queue ${c.n} trials (${c.cells} cells × ${c.per})? ${total.textContent}.`)) {
      showInfo("not launched");
      return;
    }
    try {
      const e = await post("/experiments", body);
      showInfo(`experiment #${e.id} queued: ${e.n_trials} trials`);
      location.hash = `#/experiments/${e.id}`;
    } catch { /* banner */ }
  } }, field("Experiment file (missions/)", file), field("Trials per cell", trials, "leave empty for the file's own"), total,
    h("div", { class: "row actions" }, h("button", { type: "submit", class: "primary", id: "exp-launch" }, "Launch")),
    h("p", { class: "hint" }, "Experiment trials queue behind interactive ones and run as fast as the CPU allows."));

  async function load() {
    let rows;
    try { rows = await get("/experiments?limit=50", { quiet: true }); } catch { return; }
    list.replaceChildren(h("thead", {}, h("tr", {}, ["#", "name", "source", "state", "progress", "created", "finished"]
      .map((c) => h("th", {}, c)))),
      h("tbody", {}, rows.length ? rows.map((e) => h("tr", { class: "clickable", onclick: () => { location.hash = `#/experiments/${e.id}`; } },
        h("td", {}, h("a", { href: `#/experiments/${e.id}` }, String(e.id))), h("td", {}, e.name), h("td", {}, e.source),
        h("td", {}, e.state), h("td", {}, progressBar(e)), h("td", {}, date(e.created_at)), h("td", {}, date(e.finished_at))))
        : h("tr", {}, h("td", { colspan: 7, class: "hint" }, "no experiments yet"))));
  }
  root.append(h("div", { class: "cols wide-right" }, card("Launch an experiment", form),
                card("Experiments", h("div", { class: "scroll" }, list))));
  showTotal();
  await load();
  const timer = setInterval(load, 3000);
  return () => clearInterval(timer);
}

async function detail(root, id) {
  const head = h("div");
  const table = h("table", { class: "table", id: "summary-table" });
  const chart = h("canvas", { id: "summary-chart", class: "plot tall" });
  const abort = h("button", { type: "button", class: "warn", id: "exp-abort", onclick: async () => {
    try { await post(`/experiments/${id}/abort`); showInfo(`experiment #${id} aborted`); load(); } catch { /* banner */ }
  } }, "Abort experiment");
  root.append(head, h("div", { class: "stack" }, // full width: the summary table has many columns
    card("Summary (Table I style)", h("div", { class: "scroll" }, table),
      h("p", { class: "hint" }, "success k/n per cell over the finished trials, with the 95% Wilson score interval; " +
        "an operator's recorded outcome replaces the automatic one; aborted and interrupted trials are not in n (column not run)."),
      h("div", { class: "row actions" }, h("a", { class: "button", href: `/api/experiments/${id}/summary.csv`, id: "summary-csv" },
                                            "Summary CSV"),
        h("a", { class: "button", href: `#/history?experiment_id=${id}` }, "Its trials in History"), abort)),
    card("Success rate per cell", chart)));

  let timer = null;
  async function load() {
    let e;
    try { e = await get(`/experiments/${id}`); } catch { clearInterval(timer); return; }
    head.replaceChildren(h("h1", {}, `Experiment #${e.id}: ${e.name} `, h("span", { class: `badge s-${e.state}`, id: "exp-state" }, e.state)),
      h("div", { class: "row" }, progressBar(e),
        h("span", { class: "hint" }, `queued ${e.progress.queued || 0} · running ${e.progress.running || 0} · done ${e.progress.done || 0}` +
          (e.progress.not_run ? ` (${e.progress.not_run} not run)` : "") +
          ` · source ${e.source} · created ${date(e.created_at)}${e.finished_at ? ` · finished ${date(e.finished_at)}` : ""}`)));
    abort.disabled = e.state === "done" || e.state === "aborted";
    table.replaceChildren(h("thead", {}, h("tr", {}, ["cell", "prediction", "v_max [m/s]", "success k/n", "rate", "95% Wilson",
      "mean time to goal [s]", "outcomes", "not run"].map((c) => h("th", {}, c)))),
      h("tbody", {}, e.cells.map((c) => h("tr", {}, h("td", {}, c.label), h("td", {}, c.prediction), h("td", { class: "num" }, num(c.v_max, 1)),
        h("td", { class: "num" }, `${c.successes}/${c.n}`), h("td", { class: "num" }, c.n ? num(c.rate, 2) : "—"),
        h("td", { class: "num" }, c.n ? `[${num(c.ci_low, 2)}, ${num(c.ci_high, 2)}]` : "—"),
        h("td", { class: "num" }, num(c.mean_time_to_goal_s, 2)),
        h("td", {}, Object.entries(c.outcomes || {}).map(([k, v]) => `${k} ${v}`).join(", ") || "—"),
        h("td", { class: "num", dataset: { key: "not_run" } }, String(c.not_run || 0))))));
    barChart(chart, { yMax: 1, yLabel: "success rate",
      bars: e.cells.map((c) => ({ label: `${c.prediction}\n${c.v_max} m/s`, value: c.n ? c.rate : 0, lo: c.n ? c.ci_low : undefined,
                                  hi: c.n ? c.ci_high : undefined, note: `${c.successes}/${c.n}` })),
      empty: "no cells" });
    // an aborted experiment's running trial ends a moment later: keep reading until nothing runs
    if ((e.state === "done" || e.state === "aborted") && !e.progress.running && !e.progress.queued) clearInterval(timer);
  }
  await load();
  timer = setInterval(load, 2000);
  return () => clearInterval(timer);
}
