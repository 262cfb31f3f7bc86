// A world map on <canvas>: the server's preview PNG (or a grid decoded from a trial log) with
// overlays in world coordinates, and clicks turned back into world coordinates. Zoom with the
// wheel (about the pointer), pan by dragging, double-click to fit again; ``follow`` keeps a
// world point (the car) in the middle.
//
// Geometry follows OccupancyGrid: cell (row 0, col 0) has its corner at ``origin`` (x, y, yaw);
// the picture's top row is the map's +y edge (as stack.world.render draws it).

const MAX_ZOOM = 20;

const CLICK_SLOP_PX = 4; // a press that moves less is a click

export class MapView {
  /** ``maxHeightFrac``: the map's height at most this share of the window's (a page with more to show lowers it). */
  constructor(canvas, { maxHeightFrac = 0.7 } = {}) {
    this.canvas = canvas;
    canvas.mapView = this; // scripts and tests turn world points into pixels with it (toPixel)
    this.maxHeightFrac = maxHeightFrac;
    this.image = null; // an ImageBitmap / HTMLImageElement / canvas, top row = +y
    this.geom = null; // {resolution, origin: [x, y, yaw], width, height}
    this.overlay = null; // fn(ctx, view)
    this.onClick = null; // fn({x, y}) in the world frame [m]
    this.zoom = 1; // 1: the whole map fits; up to MAX_ZOOM
    this.pan = [0, 0]; // CSS px offset of the zoomed picture
    this.follow = null; // [x, y] to keep in the middle, or null
    this.onPan = null; // fn() when the operator starts dragging the map (a page may stop following)
    // rviz's "2D Goal Pose": while poseMode() is true a press places a pose and a drag gives its
    // heading (the map does not pan); onPose({x, y, yaw}) on release, yaw null for a plain click
    this.poseMode = () => false;
    this.onPose = null;
    this.poseDraft = null; // {x, y, yaw} while dragging, for the page's overlay
    let drag = null;
    const at = (ev) => { const r = canvas.getBoundingClientRect(); return this.toWorld(ev.clientX - r.left, ev.clientY - r.top); };
    canvas.addEventListener("click", (ev) => {
      if (!this.onClick || !this.geom || (drag && (drag.moved || drag.pose))) return;
      this.onClick(at(ev));
    });
    canvas.addEventListener("wheel", (ev) => {
      if (!this.geom) return;
      ev.preventDefault();
      const r = canvas.getBoundingClientRect();
      this.zoomAt(ev.clientX - r.left, ev.clientY - r.top, Math.exp(-ev.deltaY / 400));
    }, { passive: false });
    canvas.addEventListener("pointerdown", (ev) => {
      const pose = Boolean(this.geom && this.onPose && this.poseMode());
      drag = { x: ev.clientX, y: ev.clientY, pan: [...this.pan], moved: false, pose, from: pose ? at(ev) : null };
      if (pose) { canvas.setPointerCapture?.(ev.pointerId); this.poseDraft = { ...drag.from, yaw: null }; this.draw(); }
    });
    canvas.addEventListener("pointermove", (ev) => {
      if (!drag || !(ev.buttons & 1)) return;
      const dx = ev.clientX - drag.x, dy = ev.clientY - drag.y;
      if (!drag.moved && Math.hypot(dx, dy) < CLICK_SLOP_PX) return; // a click, not a drag
      if (drag.pose) { // the heading points from the press to the pointer
        drag.moved = true;
        const p = at(ev);
        this.poseDraft = { ...drag.from, yaw: Math.atan2(p.y - drag.from.y, p.x - drag.from.x) };
        this.draw();
        return;
      }
      if (!drag.moved && this.onPan) this.onPan();
      drag.moved = true;
      this.follow = null; // the operator looks elsewhere
      this.pan = [drag.pan[0] + dx, drag.pan[1] + dy];
      this.draw();
    });
    canvas.addEventListener("pointerup", () => {
      const ended = drag;
      if (drag && drag.pose && this.poseDraft) {
        const pose = this.poseDraft;
        this.poseDraft = null;
        this.draw();
        this.onPose(pose);
      }
      // kept until its click has been seen; the browser runs input before timers, so the next
      // press can begin before this runs, and must not lose its drag (it would place a goal)
      setTimeout(() => { if (drag === ended) drag = null; }, 0);
    });
    canvas.addEventListener("dblclick", () => { this.zoom = 1; this.pan = [0, 0]; this.draw(); });
    this._resize = () => this.draw();
    window.addEventListener("resize", this._resize);
  }

  destroy() { window.removeEventListener("resize", this._resize); }

  setImage(image, geom) { this.image = image; this.geom = geom; this.draw(); }

  /** CSS pixels per cell, zoom included. */
  get cellPx() { return this.geom ? (this.zoom * this.canvas.clientWidth) / this.geom.width : 1; }

  /** Zoom by ``factor`` keeping the point under canvas pixel (px, py) where it is. */
  zoomAt(px, py, factor) {
    const z = Math.min(MAX_ZOOM, Math.max(1, this.zoom * factor));
    const k = z / this.zoom;
    this.pan = [px - (px - this.pan[0]) * k, py - (py - this.pan[1]) * k];
    this.zoom = z;
    if (z === 1) this.pan = [0, 0];
    this.draw();
  }

  /** World xy [m] -> canvas CSS pixels. */
  toPixel(x, y) {
    const { resolution, origin, height } = this.geom;
    const [ox, oy, yaw] = origin;
    const dx = x - ox, dy = y - oy, c = Math.cos(yaw), s = Math.sin(yaw);
    const gx = (c * dx + s * dy) / resolution, gy = (-s * dx + c * dy) / resolution;
    return [gx * this.cellPx + this.pan[0], (height - gy) * this.cellPx + this.pan[1]];
  }

  /** Canvas CSS pixels -> world xy [m]. */
  toWorld(px, py) {
    const { resolution, origin, height } = this.geom;
    const [ox, oy, yaw] = origin;
    const gx = (px - this.pan[0]) / this.cellPx, gy = height - (py - this.pan[1]) / this.cellPx;
    const lx = gx * resolution, ly = gy * resolution, c = Math.cos(yaw), s = Math.sin(yaw);
    return { x: ox + c * lx - s * ly, y: oy + s * lx + c * ly };
  }

  draw() {
    const cv = this.canvas;
    const dpr = window.devicePixelRatio || 1;
    const w = cv.parentElement ? cv.parentElement.clientWidth : 600;
    const aspect = this.geom ? this.geom.height / this.geom.width : 0.5;
    const h = this.geom ? Math.max(60, Math.min(w * aspect, window.innerHeight * this.maxHeightFrac)) : 120;
    const cssW = this.geom ? h / aspect : w;
    // resize the backing store only when the size changed: reallocating it on every draw (5 Hz on
    // the Live page) made each draw a long task that held the e-stop's handler back
    const bw = Math.round(cssW * dpr), bh = Math.round(h * dpr);
    if (cv.width !== bw || cv.height !== bh) {
      cv.style.width = `${cssW}px`; cv.style.height = `${h}px`;
      cv.width = bw; cv.height = bh;
    }
    const ctx = cv.getContext("2d");
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, cssW, h);
    if (!this.image) {
      ctx.fillStyle = "#888"; ctx.font = "14px system-ui"; ctx.textAlign = "center";
      ctx.fillText("no map", cssW / 2, h / 2);
      return;
    }
    if (this.follow && this.zoom > 1) { // the followed point in the middle
      const [u, v] = this.toPixel(this.follow[0], this.follow[1]);
      this.pan = [this.pan[0] + cssW / 2 - u, this.pan[1] + h / 2 - v];
    }
    cv.dataset.zoom = this.zoom.toFixed(2);
    ctx.imageSmoothingEnabled = false;
    ctx.drawImage(this.image, this.pan[0], this.pan[1], cssW * this.zoom, h * this.zoom);
    if (this.overlay) this.overlay(ctx, this);
    const d = this.poseDraft;
    if (d) { this.ring(ctx, d.x, d.y, "#e00000", 9); if (d.yaw != null) this.arrow(ctx, d.x, d.y, d.yaw, "#e00000", 26); }
  }

  // ------------------------------------------------------------------ overlay helpers

  polyline(ctx, points, color, width = 2) {
    if (!points || points.length < 2) return;
    ctx.strokeStyle = color; ctx.lineWidth = width; ctx.beginPath();
    points.forEach(([x, y], i) => { const [u, v] = this.toPixel(x, y); i ? ctx.lineTo(u, v) : ctx.moveTo(u, v); });
    ctx.stroke();
  }

  /** A car / start marker: a triangle pointing along yaw. */
  arrow(ctx, x, y, yaw, color, sizePx = 12) {
    const [u, v] = this.toPixel(x, y);
    const a = -yaw; // image v points down
    ctx.fillStyle = color; ctx.strokeStyle = "#000"; ctx.lineWidth = 1;
    ctx.beginPath();
    ctx.moveTo(u + sizePx * Math.cos(a), v + sizePx * Math.sin(a));
    ctx.lineTo(u + 0.6 * sizePx * Math.cos(a + 2.4), v + 0.6 * sizePx * Math.sin(a + 2.4));
    ctx.lineTo(u + 0.6 * sizePx * Math.cos(a - 2.4), v + 0.6 * sizePx * Math.sin(a - 2.4));
    ctx.closePath(); ctx.fill(); ctx.stroke();
  }

  /** An event marker: a small square with a short label. */
  flag(ctx, x, y, color, text) {
    const [u, v] = this.toPixel(x, y);
    ctx.fillStyle = color; ctx.strokeStyle = "#fff"; ctx.lineWidth = 1.5;
    ctx.fillRect(u - 5, v - 5, 10, 10); ctx.strokeRect(u - 5, v - 5, 10, 10);
    if (text) {
      ctx.font = "11px system-ui, sans-serif"; ctx.textAlign = "left"; ctx.textBaseline = "bottom";
      ctx.lineWidth = 3; ctx.strokeStyle = "rgba(255,255,255,0.85)"; ctx.strokeText(text, u + 7, v - 3);
      ctx.fillStyle = color; ctx.fillText(text, u + 7, v - 3);
    }
  }

  ring(ctx, x, y, color, rPx = 8) {
    const [u, v] = this.toPixel(x, y);
    ctx.strokeStyle = color; ctx.lineWidth = 3;
    ctx.beginPath(); ctx.arc(u, v, rPx, 0, 2 * Math.PI); ctx.stroke();
  }
}

/** Colour of a speed on a blue (slow) -> red (fast) ramp; ``f`` in [0, 1]. */
export function rampColor(f) {
  const t = Math.max(0, Math.min(1, f));
  return `hsl(${Math.round(240 * (1 - t))}, 85%, 45%)`;
}

/** Load an image URL as a bitmap (no colour conversion: cell codes stay exact). */
export async function loadBitmap(url) {
  const res = await fetch(url);
  if (!res.ok) throw new Error(`${url}: ${res.status}`);
  return createImageBitmap(await res.blob(), { colorSpaceConversion: "none", premultiplyAlpha: "none" });
}

/**
 * A grid from a trial log (stack.runtime.telemetry.encode_grid: PNG of code + 1, row 0 = lowest y).
 * Returns {codes: Int8Array (row-major, row 0 = lowest y), width, height, resolution, origin, image}
 * where ``image`` is a canvas drawn like the server's previews (free white, occupied black, unknown grey).
 */
export async function decodeGrid(encoded) {
  const bmp = await loadBitmap(`data:image/png;base64,${encoded.png}`);
  const { width, height } = bmp;
  const tmp = new OffscreenCanvas(width, height);
  const tctx = tmp.getContext("2d", { willReadFrequently: true });
  tctx.drawImage(bmp, 0, 0);
  const px = tctx.getImageData(0, 0, width, height).data;
  const codes = new Int8Array(width * height);
  const out = new ImageData(width, height);
  for (let r = 0; r < height; r++) {
    for (let c = 0; c < width; c++) {
      const code = px[(r * width + c) * 4] - 1;
      codes[r * width + c] = code;
      const rgb = code === 0 ? 255 : code === 100 ? 0 : code === -1 ? 160 : 96;
      const o = ((height - 1 - r) * width + c) * 4; // flip: picture top = +y
      out.data[o] = out.data[o + 1] = out.data[o + 2] = rgb; out.data[o + 3] = 255;
    }
  }
  const image = document.createElement("canvas");
  image.width = width; image.height = height;
  image.getContext("2d").putImageData(out, 0, 0);
  return { codes, width, height, resolution: encoded.resolution, origin: encoded.origin, image };
}

/**
 * Distance [m] from world point (x, y) to the nearest occupied cell centre of ``grid`` (decodeGrid),
 * searched within ``capM``; returns capM when none is nearer. Off-map counts as occupied.
 */
export function clearanceAt(grid, x, y, capM = 3.0) {
  const { resolution: res, origin, width, height, codes } = grid;
  const [ox, oy, yaw] = origin;
  const dx = x - ox, dy = y - oy, c = Math.cos(yaw), s = Math.sin(yaw);
  const gx = (c * dx + s * dy) / res, gy = (-s * dx + c * dy) / res;
  const R = Math.ceil(capM / res);
  const c0 = Math.floor(gx), r0 = Math.floor(gy);
  let best = capM / res;
  for (let r = r0 - R; r <= r0 + R; r++) {
    for (let k = c0 - R; k <= c0 + R; k++) {
      const off = r < 0 || r >= height || k < 0 || k >= width;
      if (!off && codes[r * width + k] !== 100) continue;
      const d = Math.hypot(k + 0.5 - gx, r + 0.5 - gy);
      if (d < best) best = d;
    }
  }
  return best * res;
}
