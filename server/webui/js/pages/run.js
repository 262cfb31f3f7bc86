// Trial control: pick a mission or a world (generator or shipped map), start and goal (numbers, or
// clicks on the map preview), v_max, prediction mode, seed, vehicle; Start and Abort.

import { get, post, showError, showInfo } from "../api.js";
import { card, field, h } from "../dom.js";
import { live } from "../live.js";
import { loadBitmap, MapView } from "../mapview.js";

const DEG = Math.PI / 180;

export async function mount(root, { config }) {
  const [missions, worlds, models] = await Promise.all([get("/missions"), get("/worlds"), get("/models")]);
  const missionFiles = missions.filter((m) => m.kind === "mission" && !m.error);

  // ---------------------------------------------------------------- inputs
  const srcMission = h("input", { type: "radio", name: "src", id: "src-mission", value: "mission" });
  const srcWorld = h("input", { type: "radio", name: "src", id: "src-world", value: "world", checked: true });
  const mission = h("select", { id: "mission" },
                    missionFiles.map((m) => h("option", { value: m.name }, `${m.name} — ${m.description || m.world}`)));
  const worldKind = h("select", { id: "world-kind" }, h("option", { value: "generator" }, "generated"),
                      h("option", { value: "map" }, "map file (shipped)"));
  const generator = h("select", { id: "generator" }, worlds.generators.map((g) => h("option", { value: g }, g)));
  const map = h("select", { id: "map" }, worlds.maps.map((m) => h("option", { value: m }, m)));
  const worldSeed = h("input", { id: "world-seed", type: "number", min: 0, step: 1, value: 3 });
  const custom = h("input", { id: "custom-poses", type: "checkbox" });
  const sx = h("input", { id: "start-x", type: "number", step: "any" });
  const sy = h("input", { id: "start-y", type: "number", step: "any" });
  const syaw = h("input", { id: "start-yaw", type: "number", step: "any", min: -360, max: 360, value: 0 });
  const gx = h("input", { id: "goal-x", type: "number", step: "any" });
  const gy = h("input", { id: "goal-y", type: "number", step: "any" });
  const clickMode = h("select", { id: "click-mode" }, h("option", { value: "goal" }, "sets the goal"),
                      h("option", { value: "start" }, "sets the start"));
  const ceiling = config.v_max_ceiling;
  const vRange = h("input", { id: "vmax-range", type: "range", min: 0.5, max: ceiling, step: 0.1, value: Math.min(3, ceiling) });
  const vNum = h("input", { id: "vmax", type: "number", step: 0.1, min: 0.1, value: vRange.value });
  const prediction = h("select", { id: "prediction" },
    h("optgroup", { label: "built-in" }, models.filter((m) => m.kind === "builtin")
      .map((m) => h("option", { value: m.id, title: m.description }, `${m.id} — ${m.description}`))),
    h("optgroup", { label: "learned (zero-shot / fine-tuned, from the registry)" },
      models.filter((m) => m.kind !== "builtin").map((m) => h("option", { value: m.id, title: m.description },
                                                          `${m.id} — ${m.description}`))));
  const seed = h("input", { id: "seed", type: "number", min: 0, step: 1, value: 0 });
  const vehicle = h("select", { id: "vehicle" }, h("option", { value: "sim" }, "sim (simulator)"),
                    h("option", { value: "vesc" }, "vesc (the real car)"));
  const timeout = h("input", { id: "timeout", type: "number", min: 1, max: 3600, step: 1, placeholder: "mission / 60" });
  const realtime = h("input", { id: "realtime", type: "checkbox", checked: true });
  const name = h("input", { id: "trial-name", type: "text", maxlength: 200, placeholder: "optional label" });
  const startBtn = h("button", { id: "start-btn", class: "primary big", type: "submit" }, "Start trial");
  const abortBtn = h("button", { id: "abort-btn", class: "warn big", type: "button" }, "Abort running trial");
  const worldNote = h("p", { class: "hint", id: "world-note" });

  vRange.addEventListener("input", () => { vNum.value = vRange.value; });
  vNum.addEventListener("input", () => { const v = parseFloat(vNum.value); if (v > 0 && v <= ceiling) vRange.value = v; });

  // ---------------------------------------------------------------- preview
  const canvas = h("canvas", { id: "preview", class: "mapcanvas", title: "click to place the start or goal" });
  const view = new MapView(canvas);
  let info = null; // GET /api/worlds/{spec}
  let loadSeq = 0;
  let shownSpec = null; // the world whose start and goal the inputs hold

  const worldSpec = () => {
    if (srcMission.checked) return (missionFiles.find((m) => m.name === mission.value) || {}).world;
    const seedV = Math.max(0, parseInt(worldSeed.value || "0", 10));
    return worldKind.value === "generator" ? `${generator.value}:${seedV}` : `${map.value}@${seedV}`;
  };

  view.overlay = (ctx, v) => {
    if (!info) return;
    const useCustom = custom.checked && !custom.disabled;
    const s = useCustom && sx.value !== "" && sy.value !== "" ? [+sx.value, +sy.value, +syaw.value * DEG] : info.start;
    const g = useCustom && gx.value !== "" && gy.value !== "" ? [+gx.value, +gy.value] : info.goal;
    v.arrow(ctx, s[0], s[1], s[2], "#00b000", 14);
    v.ring(ctx, g[0], g[1], "#e00000", 9);
  };
  view.onClick = ({ x, y }) => {
    if (srcMission.checked || worldKind.value !== "map") return;
    custom.checked = true; syncPoses();
    const [ix, iy] = clickMode.value === "start" ? [sx, sy] : [gx, gy];
    ix.value = x.toFixed(2); iy.value = y.toFixed(2);
    view.draw();
  };
  for (const el of [sx, sy, syaw, gx, gy]) el.addEventListener("input", () => view.draw());

  async function loadPreview() {
    const spec = worldSpec();
    const seq = ++loadSeq;
    if (!spec) { info = null; view.setImage(null, null); return; }
    worldNote.textContent = `loading ${spec} …`;
    try {
      const i = await get(`/worlds/${encodeURIComponent(spec)}`);
      const img = await loadBitmap(`/api/worlds/${encodeURIComponent(spec)}/preview.png`);
      if (seq !== loadSeq) return;
      info = i;
      view.setImage(img, info);
      worldNote.textContent = `${info.name}: ${(info.width * info.resolution).toFixed(1)} × ` +
        `${(info.height * info.resolution).toFixed(1)} m, route ${info.route_length_m.toFixed(1)} m; ` +
        `start (${info.start[0].toFixed(2)}, ${info.start[1].toFixed(2)}), goal (${info.goal[0].toFixed(2)}, ${info.goal[1].toFixed(2)})`;
      if (!custom.checked || spec !== shownSpec) fillDefaults(); // another world's poses mean nothing here
      shownSpec = spec;
    } catch (e) {
      if (seq === loadSeq) worldNote.textContent = `no preview of ${spec}: ${e.message}`;
    }
  }

  function fillDefaults() {
    if (!info) return;
    sx.value = info.start[0].toFixed(2); sy.value = info.start[1].toFixed(2);
    syaw.value = (info.start[2] / DEG).toFixed(0);
    gx.value = info.goal[0].toFixed(2); gy.value = info.goal[1].toFixed(2);
  }

  function syncPoses() {
    const isMap = !srcMission.checked && worldKind.value === "map";
    custom.disabled = !isMap;
    if (!isMap) custom.checked = false;
    for (const el of [sx, sy, syaw, gx, gy]) el.disabled = !(isMap && custom.checked);
    clickMode.disabled = !isMap;
    for (const el of [worldKind, worldSeed]) el.disabled = srcMission.checked;
    generator.closest(".field").hidden = srcMission.checked || worldKind.value !== "generator";
    map.closest(".field").hidden = srcMission.checked || worldKind.value !== "map";
    mission.closest(".field").hidden = !srcMission.checked;
    worldKind.closest(".field").hidden = srcMission.checked;
    worldSeed.closest(".field").hidden = srcMission.checked;
    posesNote.textContent = isMap ? "Click the map to place the start or the goal (yaw in degrees, 0 = +x)."
      : "Generated worlds and missions choose their own start and goal (shown on the map).";
  }
  const posesNote = h("p", { class: "hint" });
  custom.addEventListener("change", () => { if (!custom.checked) fillDefaults(); syncPoses(); view.draw(); });

  let debounce = null;
  const changed = () => { syncPoses(); clearTimeout(debounce); debounce = setTimeout(loadPreview, 250); };
  for (const el of [srcMission, srcWorld, mission, worldKind, generator, map, worldSeed]) el.addEventListener("change", changed);
  mission.addEventListener("change", () => {
    const m = missionFiles.find((x) => x.name === mission.value);
    if (m && m.v_max) { vNum.value = m.v_max; vRange.value = Math.min(m.v_max, ceiling); }
    if (m && m.prediction) prediction.value = m.prediction;
  });

  // ---------------------------------------------------------------- start / abort
  const result = h("p", { id: "start-result", class: "hint" });
  const form = h("form", { id: "trial-form", class: "stack", onsubmit: async (ev) => {
    ev.preventDefault();
    const body = { v_max: parseFloat(vNum.value), prediction: prediction.value, seed: parseInt(seed.value || "0", 10),
                   vehicle: vehicle.value, realtime: realtime.checked };
    if (Number.isNaN(body.v_max)) delete body.v_max;
    if (name.value) body.name = name.value;
    if (timeout.value) body.timeout_s = parseFloat(timeout.value);
    if (srcMission.checked) body.mission = mission.value;
    else {
      body.world = worldSpec();
      if (custom.checked && !custom.disabled) {
        body.start = [parseFloat(sx.value), parseFloat(sy.value), parseFloat(syaw.value || "0") * DEG];
        body.goal = [parseFloat(gx.value), parseFloat(gy.value)];
      }
    }
    startBtn.disabled = true;
    try {
      const t = await post("/trials", body);
      result.replaceChildren(`Trial #${t.id} queued (${t.world}, v_max ${t.v_max} m/s, ${t.prediction}). `,
                             h("a", { href: `#/trials/${t.id}` }, "details"), " · ", h("a", { href: "#/live" }, "watch live"));
      showInfo(`trial #${t.id} queued`);
      location.hash = "#/live";
    } catch { result.textContent = "Not started: see the message above."; } finally { startBtn.disabled = false; }
  } });
  abortBtn.addEventListener("click", () => abortRunning());

  form.append(
    h("fieldset", {}, h("legend", {}, "What to run"),
      h("div", { class: "row" }, h("label", { class: "inline" }, srcWorld, " a world"),
        h("label", { class: "inline" }, srcMission, ` a mission file (${missionFiles.length})`)),
      field("Mission", mission),
      h("div", { class: "row" }, field("World", worldKind), field("Generator", generator), field("Map", map),
        field("World seed", worldSeed, "generator draw, or which start/goal on a map"))),
    h("fieldset", {}, h("legend", {}, "Start and goal"),
      h("label", { class: "inline" }, custom, " custom start/goal (maps only)"), posesNote,
      h("div", { class: "row" }, field("Start x [m]", sx), field("Start y [m]", sy), field("Start yaw [°]", syaw)),
      h("div", { class: "row" }, field("Goal x [m]", gx), field("Goal y [m]", gy), field("A click on the map", clickMode))),
    h("fieldset", {}, h("legend", {}, "How"),
      field(`v_max [m/s] (ceiling ${ceiling} m/s)`, h("div", { class: "row tight" }, vRange, vNum)),
      h("div", { class: "row" }, field("Prediction", prediction), field("Seed", seed, "planner randomness")),
      h("div", { class: "row" }, field("Vehicle", vehicle), field("Time limit [s]", timeout)),
      h("label", { class: "inline" }, realtime, " real time (watch at 1×; off: as fast as the CPU allows)"),
      field("Name", name)),
    h("div", { class: "row actions" }, startBtn, abortBtn), result);

  root.append(h("div", { class: "cols" },
    card("Trial", form),
    card("Map preview", h("div", { class: "mapwrap" }, canvas), worldNote,
         h("p", { class: "hint" }, "green arrow: start (along its heading) · red ring: goal · blue: the generator's reference route"))));
  syncPoses();
  await loadPreview();
  return () => view.destroy();
}

/** Abort the running trial (from any page). */
export async function abortRunning() {
  const s = live.status;
  if (!s || s.state !== "running" || !s.trial_id) {
    showError("Abort: no trial is running");
    return;
  }
  try {
    const r = await post(`/trials/${s.trial_id}/abort`);
    showInfo(r.detail);
  } catch { /* banner shown */ }
}
