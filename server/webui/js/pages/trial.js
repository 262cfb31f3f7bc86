// One trial: metrics, the trajectory over the map (from its telemetry log), speed and clearance over
// time with the log's events as markers (e-stops, clears, goal and v_max changes, recoveries, plan
// failures, the outcome) and one time scrubber across map and plots, the operator's outcome and
// notes, a replay link, CSV export of the poses.

import { api, get, put, showInfo } from "../api.js";
import { card, date, download, field, h, num, outcomeBadge } from "../dom.js";
import { eventDetail, nearestIndex, replayHere, replayUrl, viewerInfo } from "../live.js";
import { clearanceAt, decodeGrid, MapView, rampColor } from "../mapview.js";
import { EVENT_STYLE, linePlot, markerOf } from "../plot.js";
import { describeOutcome, OUTCOMES } from "../vocabulary.js";
import { setViewerMode } from "./live.js";

const POSE_COLUMNS = ["t_s", "x_m", "y_m", "yaw_rad", "v_mps", "delta_rad", "cmd_speed_mps", "cmd_steering_rad", "brake"];
const CLEARANCE_CAP_M = 3.0;

/** Parse the JSON-lines log: {header, poses: rows, result, events, plans}. */
export function parseLog(text) {
  const out = { header: null, poses: [], result: null, events: [], plans: 0 };
  for (const line of text.split("\n")) {
    if (!line.trim()) continue;
    let r;
    try { r = JSON.parse(line); } catch { continue; } // a line being written
    if (r.kind === "header") out.header = r;
    else if (r.kind === "poses") out.poses.push(...r.rows);
    else if (r.kind === "result") out.result = r;
    else if (r.kind === "event") out.events.push(r);
    else if (r.kind === "plan") out.plans += 1;
  }
  return out;
}

export async function mount(root, { args }) {
  const id = +args[0];
  const t = await get(`/trials/${id}`);
  const metrics = t.metrics || {};
  const title = h("h1", {}, `Trial #${t.id} `, outcomeBadge(t.outcome, t.operator_outcome),
                  t.name ? h("small", {}, ` ${t.name}`) : null);

  // ---------------------------------------------------------------- facts and metrics
  const facts = [["State", t.state], ["World", t.world], ["Mission", t.mission || "—"], ["Prediction", t.prediction],
    ["Model", t.model || "—"], ["v_max", num(t.v_max, 1, "m/s")], ["Seed", String(t.seed)], ["Vehicle", t.vehicle],
    ["Pace", t.realtime ? "real time" : "as fast as possible"], ["Created", date(t.created_at)],
    ["Started", date(t.started_at)], ["Finished", date(t.finished_at)],
    ["Automatic outcome", t.automatic_outcome || "—"], ["Reason", t.reason || "—"], ["Operator outcome", t.operator_outcome || "—"],
    ["Experiment", t.experiment_id ? h("a", { href: `#/experiments/${t.experiment_id}` }, `#${t.experiment_id}`) : "—"],
    ["Message", t.message || "—"]];
  const m = [["time to goal", num(metrics.time_to_goal_s, 2, "s")], ["path length", num(metrics.path_length_m, 2, "m")],
    ["max speed", num(metrics.max_speed_mps, 2, "m/s")], ["mean speed", num(metrics.mean_speed_mps, 2, "m/s")],
    ["min clearance (footprint)", num(metrics.min_clearance_m, 3, "m")], ["duration", num(metrics.duration_s, 2, "s")],
    ["replans", metrics.replans ?? "—"], ["plan failures", metrics.plan_failures ?? "—"],
    ["real-time factor", num(metrics.realtime_factor, 2, "×")],
    ["tracking error mean / max", metrics.mean_tracking_error_m != null
      ? `${num(metrics.mean_tracking_error_m, 3)} / ${num(metrics.max_tracking_error_m, 3)} m` : "—"],
    ["unknown / predicted share", metrics.unknown_share != null
      ? `${num(metrics.unknown_share, 3)} / ${num(metrics.predicted_share, 3)}` : "—"]];
  const dl = (rows, id_) => h("dl", { class: "stats", id: id_ }, rows.flatMap(([k, v]) => [h("dt", {}, k), h("dd", {}, v)]));
  const lat = metrics.stage_latency_ms ? h("table", { class: "table compact" },
    h("thead", {}, h("tr", {}, h("th", {}, "stage"), h("th", { class: "num" }, "p50 ms"), h("th", { class: "num" }, "p95 ms"),
                     h("th", { class: "num" }, "max ms"))),
    h("tbody", {}, Object.entries(metrics.stage_latency_ms).map(([k, v]) => h("tr", {}, h("td", {}, k),
      h("td", { class: "num" }, num(v.p50, 1)), h("td", { class: "num" }, num(v.p95, 1)), h("td", { class: "num" }, num(v.max, 1))))))
    : h("p", { class: "hint" }, "no stage latencies (the trial has not finished)");

  // ---------------------------------------------------------------- outcome form
  const outSel = h("select", { id: "operator-outcome" },
    h("option", { value: "" }, `— automatic (${t.automatic_outcome || "none yet"})`),
    OUTCOMES.map((o) => h("option", { value: o, selected: t.operator_outcome === o, title: describeOutcome(o) }, o)));
  const notes = h("textarea", { id: "notes", rows: 4, maxlength: 10000 }, t.notes || "");
  const saved = h("span", { id: "outcome-saved", class: "hint" },
                  t.outcome_recorded_at ? `recorded ${date(t.outcome_recorded_at)}` : "");
  const outForm = h("form", { id: "outcome-form", class: "stack", onsubmit: async (ev) => {
    ev.preventDefault();
    try {
      const r = await put(`/trials/${id}/outcome`, { outcome: outSel.value || null, notes: notes.value });
      saved.textContent = `saved: ${r.outcome}${r.operator_outcome ? " (operator)" : " (automatic)"}`;
      title.replaceChildren(`Trial #${r.id} `, outcomeBadge(r.outcome, r.operator_outcome));
      showInfo(`trial #${id}: outcome saved`);
    } catch { saved.textContent = "not saved: see the message above"; }
  } }, field("Operator outcome", outSel), field("Notes", notes),
    h("div", { class: "row actions" }, h("button", { type: "submit", class: "primary", id: "save-outcome",
                                                     disabled: t.state !== "done" }, "Save outcome"), saved),
    t.state !== "done" ? h("p", { class: "hint" }, "An outcome can be recorded once the trial has ended.") : null);

  // ---------------------------------------------------------------- log: map, plots
  const mapCanvas = h("canvas", { id: "trial-map", class: "mapcanvas" });
  const view = new MapView(mapCanvas);
  const speedPlot = h("canvas", { id: "trial-speed", class: "plot" });
  const clrPlot = h("canvas", { id: "trial-clearance", class: "plot" });
  const logNote = h("p", { class: "hint", id: "log-note" });
  const scrub = h("input", { id: "scrubber", type: "range", min: 0, max: 1, step: "any", value: 0, disabled: true,
                             "aria-label": "time across the map and the plots" });
  const scrubTime = h("span", { id: "scrub-time", class: "hint" }, "—");
  const timeline = h("table", { class: "table compact", id: "event-table" });
  const csvBtn = h("button", { type: "button", id: "csv-btn", disabled: true }, "Export poses (CSV)");
  const replay = h("span", { id: "replay" }, "replay: checking…");
  const actions = h("div", { class: "row actions" }, csvBtn,
    t.has_log ? h("a", { class: "button", href: `/api/trials/${id}/log`, download: `trial-${id}.jsonl` }, "Download log (JSONL)") : null,
    replay);

  root.append(title, h("div", { class: "cols" },
    h("div", { class: "stack" }, card("Trajectory", h("div", { class: "mapwrap" }, mapCanvas),
        h("div", { class: "row tight scrub" }, h("span", { class: "hint" }, "time"), scrub, scrubTime), logNote, actions),
      card("Speed", speedPlot), card("Events", h("div", { class: "scroll short" }, timeline)), card("Clearance", clrPlot,
        h("p", { class: "hint" }, "Distance from the car's reference point to the nearest occupied cell of the true map, " +
          `computed here from the log's truth grid and poses (capped at ${CLEARANCE_CAP_M} m): the log holds no per-sample ` +
          "clearance. The server's min clearance above is the footprint's (car outline), hence smaller."))),
    h("div", { class: "stack" }, card("Operator outcome", outForm), card("Trial", dl(facts, "facts")),
      card("Metrics", dl(m, "metrics")), card("Stage latency", lat))));

  viewerInfo().then((info) => {
    const url = replayUrl(info, id);
    if (!url) {
      replay.replaceChildren(h("span", { class: "hint" }, "replay in the 3D view: not offered by this server yet"));
      return;
    }
    // a new tab gets a view of its own; "on the Live page" loads this tab's view: no other browser's changes
    const here = h("button", { type: "button", id: "replay-here" }, "Replay on the Live page");
    here.addEventListener("click", async () => {
      try { await replayHere(id); } catch { return; } // the banner says why (no log, no view)
      setViewerMode("on");
      location.hash = "#/live";
    });
    replay.replaceChildren(here, " ",
      h("a", { href: url, target: "_blank", rel: "noopener", id: "replay-link" }, "Replay in a new tab"));
  });

  if (!t.has_log) {
    logNote.textContent = "This trial has no log (yet).";
    view.setImage(null, null);
    linePlot(speedPlot, { series: [], empty: "no log" }); linePlot(clrPlot, { series: [], empty: "no log" });
    return () => view.destroy();
  }
  let log;
  try {
    const res = await api("GET", `/trials/${id}/log`, { raw: true });
    log = parseLog(await res.text());
  } catch { return () => view.destroy(); }
  const poses = log.poses;
  const times = poses.map((p) => p[0]);
  const events = log.events.map((e) => {
    const at = poses[nearestIndex(times, e.t)];
    return { t: e.t, what: e.what, detail: eventDetail(e), x: e.x ?? (at ? at[1] : null), y: e.y ?? (at ? at[2] : null),
             raw: e };
  });
  const markers = events.map(markerOf);
  // the limits as they were: v_max from the spec, then each change; the goals, each from when it was given
  const v0 = log.header?.spec?.v_max ?? t.v_max;
  const tEnd = poses.length ? poses[poses.length - 1][0] : 0;
  const vmaxLine = [[poses.length ? poses[0][0] : 0, v0]];
  for (const e of log.events) if (e.what === "v_max") vmaxLine.push([e.t, vmaxLine[vmaxLine.length - 1][1]], [e.t, e.v_max]);
  vmaxLine.push([tEnd, vmaxLine[vmaxLine.length - 1][1]]);
  speedPlot.dataset.vmax = [...new Set(vmaxLine.map((p) => p[1]))].join(","); // the limits drawn, in order
  // [x, y] or, from an operator's 2D goal pose, [x, y, yaw]
  const goals = [log.header?.goal, ...log.events.filter((e) => e.what === "goal")
    .map((e) => (e.goal && e.yaw != null ? [...e.goal, e.yaw] : e.goal))].filter(Boolean);
  let cursor = null; // the scrubber's time [s]
  let clrSeries = []; // the clearance plot's (needs the log's truth grid)
  if (log.header && log.header.truth) {
    const grid = await decodeGrid(log.header.truth);
    const vTop = poses.reduce((m, p) => Math.max(m, Math.abs(p[4])), t.v_max);
    view.overlay = (ctx, v) => {
      if (log.header.route) v.polyline(ctx, log.header.route, "rgba(40,90,230,0.35)", 1.5);
      for (let i = 1; i < poses.length; i++) {
        v.polyline(ctx, [[poses[i - 1][1], poses[i - 1][2]], [poses[i][1], poses[i][2]]], rampColor(Math.abs(poses[i][4]) / vTop), 3);
      }
      const s = log.header.start;
      if (s) v.arrow(ctx, s[0], s[1], s[2], "#00b000", 13);
      goals.forEach((g, i) => {
        const color = i === goals.length - 1 ? "#e00000" : "rgba(224,0,0,0.35)";
        v.ring(ctx, g[0], g[1], color, 9);
        if (g.length > 2 && g[2] != null) v.arrow(ctx, g[0], g[1], g[2], color, 22);
      });
      for (const e of events) if (e.x != null && e.what !== "plan_ok") { const m = markerOf(e); v.flag(ctx, e.x, e.y, m.color, m.label); }
      const at = cursor === null ? poses[poses.length - 1] : poses[nearestIndex(times, cursor)];
      if (at) v.arrow(ctx, at[1], at[2], at[3], "#111", 11);
    };
    view.setImage(grid.image, grid);
    const step = Math.max(1, Math.round(poses.length / 600));
    const clr = [];
    for (let i = 0; i < poses.length; i += step) clr.push([poses[i][0], clearanceAt(grid, poses[i][1], poses[i][2], CLEARANCE_CAP_M)]);
    clrSeries = [{ points: clr, color: "#2ca02c", label: "centre clearance" }];
    poses.forEach((p, i) => { p.clr = i % step === 0 ? clr[i / step][1] : null; });
  }
  logNote.textContent = `${poses.length} pose samples, ${log.plans} plans, ${log.events.length} events` +
    (log.result ? `; result: ${log.result.outcome}` : "; no result yet (running or interrupted)") +
    ". Track colour: speed, blue slow → red fast; squares: events.";
  const speedPts = poses.map((p) => [p[0], p[4]]);
  const drawPlots = () => {
    linePlot(speedPlot, { series: [{ points: speedPts, color: "#1f77b4", label: "speed" },
                                   { points: poses.length ? vmaxLine : [], color: "#d62728", label: "v_max", dash: [6, 4], width: 1.5 }],
                          xLabel: "time [s]", yLabel: "m/s (negative: reversing)", yMin: speedPts.reduce((m, p) => Math.min(m, p[1]), 0),
                          markers, cursor, empty: "no poses" });
    linePlot(clrPlot, { series: clrSeries, xLabel: "time [s]", yLabel: "m", yMin: 0, markers, cursor,
                        empty: clrSeries.length ? "no poses" : "no truth grid in this log" });
  };
  drawPlots();
  const setCursor = (tc) => {
    cursor = tc;
    scrub.value = String(tc);
    const i = nearestIndex(times, tc);
    scrubTime.textContent = i < 0 ? "—" : `t = ${tc.toFixed(2)} s · ${num(poses[i][4], 2, "m/s")}`;
    drawPlots(); view.draw();
  };
  if (poses.length) {
    scrub.min = String(poses[0][0]); scrub.max = String(tEnd); scrub.disabled = false;
    scrub.addEventListener("input", () => setCursor(+scrub.value));
  }
  timeline.replaceChildren(h("thead", {}, h("tr", {}, h("th", { class: "num" }, "t [s]"), h("th", {}, "event"), h("th", {}, "detail"))),
    h("tbody", {}, events.length ? events.map((e) => h("tr", { class: "clickable", dataset: { what: e.what, t: String(e.t) },
                                                                onclick: () => setCursor(e.t) },
      h("td", { class: "num" }, num(e.t, 2)),
      h("td", {}, h("span", { class: "dot", style: `background: ${(EVENT_STYLE[e.what] || ["#888"])[0]}` }), ` ${markerOf(e).label}`),
      h("td", {}, e.detail)))
      : h("tr", {}, h("td", { colspan: 3, class: "hint" }, "no events in this log"))));
  csvBtn.disabled = !poses.length;
  csvBtn.addEventListener("click", () => {
    const lines = [[...POSE_COLUMNS, "centre_clearance_m"].join(",")];
    for (const p of poses) lines.push([...p.slice(0, POSE_COLUMNS.length), p.clr == null ? "" : p.clr.toFixed(3)].join(","));
    download(`trial-${id}-poses.csv`, `${lines.join("\n")}\n`);
  });
  return () => view.destroy();
}
