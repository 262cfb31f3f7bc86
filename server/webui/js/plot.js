// A small plotting helper on <canvas> (no library): line plots with axes and ticks, and bar
// charts with error bars. Sizes follow the canvas's CSS box and the device pixel ratio.

const FONT = "12px system-ui, sans-serif";
const AXIS = "#444";
const GRID = "#e3e3e3";

/** "Nice" tick values covering [lo, hi] (about n of them). */
export function ticks(lo, hi, n = 5) {
  if (!(hi > lo)) return [lo];
  const raw = (hi - lo) / n;
  const mag = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 2.5, 5, 10].map((m) => m * mag).find((s) => s >= raw) || raw;
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) out.push(+v.toFixed(10));
  return out;
}

function fmt(v) {
  const a = Math.abs(v);
  if (a === 0) return "0";
  if (a >= 100) return v.toFixed(0);
  if (a >= 10) return v.toFixed(1).replace(/\.0$/, "");
  return v.toFixed(2).replace(/0$/, "").replace(/\.0$/, "");
}

/** Size the canvas backing store to its CSS box; returns [ctx, width, height] in CSS pixels. */
export function prepare(canvas) {
  const dpr = window.devicePixelRatio || 1;
  const w = canvas.clientWidth || 600;
  const h = canvas.clientHeight || 240;
  if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
    canvas.width = Math.round(w * dpr);
    canvas.height = Math.round(h * dpr);
  }
  const ctx = canvas.getContext("2d");
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.clearRect(0, 0, w, h);
  return [ctx, w, h];
}

/** How each timeline event is drawn: colour and a short label (plots and maps alike). */
export const EVENT_STYLE = {
  estop: ["#d0021b", "E-STOP"], estop_clear: ["#1b8a3a", "clear"], goal: ["#e07000", "goal"],
  v_max: ["#7a3fbf", "v_max"], recovery: ["#a05a00", "recovery"], plan_failure: ["#555", "no plan"],
  plan_ok: ["#7a7a7a", "plan"], outcome: ["#111", "end"],
};

/** A trace / log event ({t, what, detail}) as a plot marker. */
export function markerOf(e) {
  const [color, label] = EVENT_STYLE[e.what] || ["#888", e.what];
  return { x: e.t, color, label };
}

/**
 * Line plot. ``opts``: series [{points: [[x, y], ...], color, label, dash, width}], xLabel, yLabel,
 * optional xMin/xMax/yMin/yMax, markers [{x, color, label}] (vertical lines: the event timeline),
 * cursor (an x drawn as a line: the time scrubber), empty (text drawn when there is no data).
 */
export function linePlot(canvas, opts) {
  const [ctx, w, h] = prepare(canvas);
  const series = (opts.series || []).filter((s) => s.points && s.points.length);
  const pad = { l: 48, r: 12, t: 22, b: 36 };
  const all = series.flatMap((s) => s.points);
  let xMin = opts.xMin ?? Math.min(...all.map((p) => p[0]));
  let xMax = opts.xMax ?? Math.max(...all.map((p) => p[0]));
  let yMin = opts.yMin ?? Math.min(...all.map((p) => p[1]));
  let yMax = opts.yMax ?? Math.max(...all.map((p) => p[1]));
  if (!all.length) { xMin = 0; xMax = 1; yMin = 0; yMax = 1; }
  if (!(xMax > xMin)) xMax = xMin + 1;
  if (!(yMax > yMin)) yMax = yMin + 1;
  const X = (x) => pad.l + ((x - xMin) / (xMax - xMin)) * (w - pad.l - pad.r);
  const Y = (y) => h - pad.b - ((y - yMin) / (yMax - yMin)) * (h - pad.t - pad.b);
  ctx.font = FONT;
  ctx.lineWidth = 1;
  ctx.fillStyle = AXIS;
  ctx.textAlign = "right"; ctx.textBaseline = "middle";
  for (const v of ticks(yMin, yMax, 4)) {
    ctx.strokeStyle = GRID; ctx.beginPath(); ctx.moveTo(pad.l, Y(v)); ctx.lineTo(w - pad.r, Y(v)); ctx.stroke();
    ctx.fillText(fmt(v), pad.l - 6, Y(v));
  }
  ctx.textAlign = "center"; ctx.textBaseline = "top";
  for (const v of ticks(xMin, xMax, Math.max(2, Math.floor((w - pad.l) / 80)))) {
    ctx.strokeStyle = GRID; ctx.beginPath(); ctx.moveTo(X(v), pad.t); ctx.lineTo(X(v), h - pad.b); ctx.stroke();
    ctx.fillText(fmt(v), X(v), h - pad.b + 4);
  }
  ctx.strokeStyle = AXIS;
  ctx.beginPath(); ctx.moveTo(pad.l, pad.t); ctx.lineTo(pad.l, h - pad.b); ctx.lineTo(w - pad.r, h - pad.b); ctx.stroke();
  if (opts.xLabel) { ctx.fillText(opts.xLabel, (pad.l + w - pad.r) / 2, h - 16); }
  if (opts.yLabel) {
    ctx.save(); ctx.translate(12, (pad.t + h - pad.b) / 2); ctx.rotate(-Math.PI / 2);
    ctx.textBaseline = "middle"; ctx.fillText(opts.yLabel, 0, 0); ctx.restore();
  }
  ctx.save();
  ctx.beginPath(); ctx.rect(pad.l, pad.t - 2, w - pad.l - pad.r, h - pad.t - pad.b + 4); ctx.clip();
  for (const s of series) {
    ctx.strokeStyle = s.color || "#1f77b4"; ctx.lineWidth = s.width || 2; ctx.setLineDash(s.dash || []);
    ctx.beginPath();
    s.points.forEach(([x, y], i) => (i ? ctx.lineTo(X(x), Y(y)) : ctx.moveTo(X(x), Y(y))));
    ctx.stroke();
  }
  ctx.setLineDash([3, 3]);
  ctx.lineWidth = 1;
  ctx.textAlign = "left"; ctx.textBaseline = "top";
  let lastLabelX = -Infinity;
  for (const m of opts.markers || []) {
    if (m.x < xMin || m.x > xMax) continue;
    ctx.strokeStyle = m.color; ctx.beginPath(); ctx.moveTo(X(m.x), pad.t); ctx.lineTo(X(m.x), h - pad.b); ctx.stroke();
    if (X(m.x) - lastLabelX > 40) { ctx.fillStyle = m.color; ctx.fillText(m.label, X(m.x) + 2, pad.t + 1); lastLabelX = X(m.x); }
  }
  ctx.setLineDash([]);
  if (opts.cursor != null && opts.cursor >= xMin && opts.cursor <= xMax) {
    ctx.strokeStyle = "#000"; ctx.lineWidth = 1.5;
    ctx.beginPath(); ctx.moveTo(X(opts.cursor), pad.t); ctx.lineTo(X(opts.cursor), h - pad.b); ctx.stroke();
  }
  ctx.restore();
  ctx.setLineDash([]);
  // what was drawn, for tests and tools: markers, the axes' ranges, the first series' points
  canvas.dataset.markers = String((opts.markers || []).length);
  Object.assign(canvas.dataset, { xMin: String(xMin), yMin: String(yMin), points: String(series[0]?.points.length || 0) });
  let lx = pad.l + 8;
  ctx.textAlign = "left"; ctx.textBaseline = "middle";
  for (const s of series) {
    if (!s.label) continue;
    ctx.fillStyle = s.color || "#1f77b4"; ctx.fillRect(lx, 6, 14, 4);
    ctx.fillStyle = AXIS; ctx.fillText(s.label, lx + 18, 8);
    lx += 26 + ctx.measureText(s.label).width;
  }
  if (!all.length && opts.empty) {
    ctx.fillStyle = "#888"; ctx.textAlign = "center"; ctx.fillText(opts.empty, w / 2, h / 2);
  }
}

/**
 * Bar chart with error bars. ``opts``: bars [{label, value, lo, hi, color, note}], yLabel, yMax,
 * empty (text when there are no bars).
 */
export function barChart(canvas, opts) {
  const [ctx, w, h] = prepare(canvas);
  const bars = opts.bars || [];
  const pad = { l: 48, r: 12, t: 16, b: 64 };
  const yMax = opts.yMax ?? Math.max(1e-9, ...bars.map((b) => b.hi ?? b.value));
  const Y = (y) => h - pad.b - (y / yMax) * (h - pad.t - pad.b);
  ctx.font = FONT; ctx.lineWidth = 1;
  ctx.fillStyle = AXIS; ctx.textAlign = "right"; ctx.textBaseline = "middle";
  for (const v of ticks(0, yMax, 5)) {
    ctx.strokeStyle = GRID; ctx.beginPath(); ctx.moveTo(pad.l, Y(v)); ctx.lineTo(w - pad.r, Y(v)); ctx.stroke();
    ctx.fillText(fmt(v), pad.l - 6, Y(v));
  }
  ctx.strokeStyle = AXIS;
  ctx.beginPath(); ctx.moveTo(pad.l, pad.t); ctx.lineTo(pad.l, h - pad.b); ctx.lineTo(w - pad.r, h - pad.b); ctx.stroke();
  if (opts.yLabel) {
    ctx.save(); ctx.translate(12, (pad.t + h - pad.b) / 2); ctx.rotate(-Math.PI / 2);
    ctx.textAlign = "center"; ctx.fillText(opts.yLabel, 0, 0); ctx.restore();
  }
  if (!bars.length) {
    ctx.fillStyle = "#888"; ctx.textAlign = "center"; ctx.fillText(opts.empty || "no data", w / 2, h / 2);
    return;
  }
  const slot = (w - pad.l - pad.r) / bars.length;
  const bw = Math.min(60, slot * 0.6);
  bars.forEach((b, i) => {
    const cx = pad.l + slot * (i + 0.5);
    ctx.fillStyle = b.color || "#4a78c2";
    ctx.fillRect(cx - bw / 2, Y(b.value), bw, Y(0) - Y(b.value));
    if (b.lo !== undefined && b.hi !== undefined) {
      ctx.strokeStyle = "#111"; ctx.lineWidth = 1.5; ctx.beginPath();
      ctx.moveTo(cx, Y(b.lo)); ctx.lineTo(cx, Y(b.hi));
      ctx.moveTo(cx - 6, Y(b.lo)); ctx.lineTo(cx + 6, Y(b.lo));
      ctx.moveTo(cx - 6, Y(b.hi)); ctx.lineTo(cx + 6, Y(b.hi));
      ctx.stroke(); ctx.lineWidth = 1;
    }
    ctx.fillStyle = AXIS; ctx.textAlign = "center"; ctx.textBaseline = "top";
    const lines = String(b.label).split("\n");
    lines.forEach((line, k) => ctx.fillText(line, cx, h - pad.b + 6 + 14 * k, slot - 4));
    if (b.note) { ctx.textBaseline = "bottom"; ctx.fillText(b.note, cx, Y(b.hi ?? b.value) - 3); }
  });
}
