// One run's view: the junction to scale on a <canvas>, its vehicles and V2X arrows at the shared
// time (a replay) or at the latest tick (live), the charts beside it, and what the mouse points at.
import { Chart, fitCanvas } from "./charts.js";

const MOVEMENT_COLOUR = { S: "#4f8ff7", L: "#f5a623", R: "#4cc38a" };
const KIND_PALETTE = ["#ff5c8a", "#ffd166", "#06d6a0", "#7aa2ff", "#c77dff", "#ff9f1c", "#2ec4b6", "#e71d36", "#b8f2e6", "#f4a261"];
const FADE_TICKS = 10; // an arrow fades out within a second (ten ticks of 0.1 s)
const CHUNK_S = 10; // a replay is fetched ten seconds at a time
const COL = { id: 0, x: 1, y: 2, heading: 3, speed: 4, lane: 5, movement: 6, delay: 7, s: 8 };
const LANE_FROM = { 1: "N", 3: "E", 5: "S", 7: "W" };

export function kindColour(shared, kind) {
  let i = shared.knownKinds.indexOf(kind);
  if (i < 0) {
    shared.knownKinds.push(kind);
    shared.knownKinds.sort();
    i = shared.knownKinds.indexOf(kind);
    if (shared.onKinds) queueMicrotask(shared.onKinds);
  }
  return KIND_PALETTE[i % KIND_PALETTE.length];
}

export class RunView {
  constructor(parent, runRef, shared) {
    const [runId, origin] = runRef.split("~", 2); // "ID~ORIGIN": one of several origins of an id
    this.runId = runId;
    this.origin = origin || null;
    this.shared = shared;
    this.mode = "loading";
    this.endS = 0;
    this.liveT = 0;
    this.frame = null; // the frame drawn: {tick, t_s, vehicles}
    this.chunks = new Map(); // chunk index -> {frames: Map(tick -> frame), v2x: [...]} | "loading"
    this.liveV2X = []; // recent V2X rows of a live run
    this.liveSeries = { t_s: [], throughput: [], ideal: [], avg_delay_s: [], v2x_per_vehicle: [], v2x_bytes_per_vehicle: [] };
    this.selected = null;
    this.hover = null;
    this.arrows = [];
    this.drawn = 0;
    this.view = null; // {cx, cy, scale px/m}
    this.el = document.createElement("section");
    this.el.className = "panel";
    this.el.innerHTML = `
      <h2>${runId} <span class="dim" data-title></span></h2>
      <div class="body">
        <div class="mapwrap">
          <canvas class="map"></canvas>
          <div class="msg" hidden></div>
          <div class="tooltip"></div>
          <div class="mapbar"><button data-zoom="all">whole roads</button><button data-zoom="junction">junction</button>
            <span class="dim">wheel: zoom · drag: pan · click a vehicle: select</span></div>
        </div>
        <div class="side">
          <canvas data-chart="thr"></canvas><canvas data-chart="delay"></canvas>
          <canvas data-chart="v2x"></canvas><canvas data-chart="bytes"></canvas>
          <div class="info">click a vehicle</div>
        </div>
      </div>`;
    parent.appendChild(this.el);
    this.canvas = this.el.querySelector("canvas.map");
    this.msgEl = this.el.querySelector(".msg");
    this.tipEl = this.el.querySelector(".tooltip");
    this.infoEl = this.el.querySelector(".info");
    const q = (k) => this.el.querySelector(`canvas[data-chart=${k}]`);
    this.charts = [
      new Chart(q("thr"), "exited", [{ key: "throughput", label: "throughput", colour: "#5fb3f9" }, { key: "ideal", label: "ideal", colour: "#8a939e" }]),
      new Chart(q("delay"), "avg delay s", [{ key: "avg_delay_s", label: "exited", colour: "#f5a623" }]),
      new Chart(q("v2x"), "V2X msgs / vehicle", [{ key: "v2x_per_vehicle", label: "", colour: "#ff5c8a" }]),
      new Chart(q("bytes"), "V2X bytes / vehicle", [{ key: "v2x_bytes_per_vehicle", label: "", colour: "#c77dff" }]),
    ];
    this.bindMouse();
  }

  // the URL of one of this run's API routes, with its origin when the page names one
  api(path, query = "") {
    const q = [this.origin ? `origin=${encodeURIComponent(this.origin)}` : "", query].filter(Boolean).join("&");
    return `/api/v1/runs/${encodeURIComponent(this.runId)}/${path}${q ? `?${q}` : ""}`;
  }

  say(text) {
    this.msgEl.hidden = !text;
    this.msgEl.textContent = text || "";
  }

  fail(e) {
    this.mode = "error";
    this.say(`${this.runId}: ${e.message}`);
  }

  async init() {
    const r = await fetch(this.api("view"));
    if (r.status === 404) {
      // not (yet) known: a run about to start on the bus, or a wrong id; ask again each second
      this.mode = "waiting";
      this.say(`no run ${this.runId} (yet): waiting for it to start…`);
      setTimeout(() => this.init().catch((e) => this.fail(e)), 1000);
      return;
    }
    if (!r.ok) {
      const d = await r.json().catch(() => ({}));
      throw new Error(d.detail || r.statusText);
    }
    this.info = await r.json();
    this.geo = this.info.geometry;
    this.dt = this.geo.dt_s;
    const c = this.info.config;
    this.el.querySelector("[data-title]").textContent =
      `${c.strategy}, λ = ${c.rate_veh_per_lane_h} veh/(lane·h), seed ${c.seed}, ${c.duration_s} s — ${this.info.status}`;
    if (this.info.live) {
      this.startLive();
    } else if (this.info.replay.available) {
      this.mode = "replay";
      this.endS = this.info.replay.end_s;
      for (const k of this.info.replay.v2x_kinds) kindColour(this.shared, k);
      if (!this.info.replay.v2x_kept) this.say("");
      this.ensureChunks(this.shared.t);
    } else {
      this.mode = "no replay";
      this.say(`no replay data: ${this.info.replay.reason}`);
    }
  }

  // --- live ------------------------------------------------------------------------------------
  startLive() {
    this.mode = "live";
    this.say("waiting for the first tick…");
    const es = new EventSource(this.api("live"));
    this.es = es;
    es.addEventListener("frame", (ev) => {
      const f = JSON.parse(ev.data);
      this.frame = f;
      this.liveT = f.t_s;
      for (const m of f.v2x) { this.liveV2X.push(m); kindColour(this.shared, m[1]); }
      const keep = f.tick - FADE_TICKS;
      if (this.liveV2X.length > 5000 || (this.liveV2X.length && this.liveV2X[0][0] <= keep)) {
        this.liveV2X = this.liveV2X.filter((m) => m[0] > keep);
      }
      this.say("");
    });
    es.addEventListener("stats", (ev) => {
      const p = JSON.parse(ev.data);
      for (const k of Object.keys(this.liveSeries)) this.liveSeries[k].push(p[k]);
    });
    es.addEventListener("dropped", (ev) => {
      this.droppedFrames = JSON.parse(ev.data).dropped;
    });
    es.addEventListener("end", async () => {
      es.close();
      this.es = null;
      if (this.mode !== "live") return;
      // the run is over and stored: become its replay, at the time it was shown
      this.say("the run finished: loading its replay…");
      try {
        await this.init();
        if (this.mode === "replay") {
          if (!this.shared.playing) this.shared.t = Math.min(this.liveT, this.endS);
          this.ensureChunks(this.shared.t);
          this.say("");
        }
      } catch (e) {
        this.fail(e);
      }
    });
    es.onerror = () => {
      if (es.readyState === EventSource.CLOSED && this.mode === "live") this.say("live stream closed");
    };
  }

  // --- replay ----------------------------------------------------------------------------------
  ensureChunks(t) {
    const c = Math.floor(t / CHUNK_S);
    for (const k of [c, c + 1]) this.loadChunk(k);
    for (const k of this.chunks.keys()) if (k < c - 2 || k > c + 3) this.chunks.delete(k);
  }

  async loadChunk(k) {
    if (k < 0 || k * CHUNK_S > this.endS + 1e-9 || this.chunks.has(k)) return;
    this.chunks.set(k, "loading");
    const from = k * CHUNK_S;
    const to = from + CHUNK_S - this.dt / 2;
    try {
      const r = await fetch(this.api("replay", `from_s=${from}&to_s=${to}`));
      if (!r.ok) throw new Error((await r.json()).detail);
      const d = await r.json();
      const frames = new Map(d.frames.map((f) => [f.tick, f]));
      this.chunks.set(k, { frames, v2x: d.v2x });
    } catch (e) {
      this.chunks.delete(k);
      this.say(`replay: ${e.message}`);
    }
  }

  seeked() {
    if (this.mode === "replay") this.ensureChunks(this.shared.t);
  }

  replayFrame(t) {
    const tick = Math.round(t / this.dt);
    const ch = this.chunks.get(Math.floor((tick * this.dt + 1e-9) / CHUNK_S));
    if (!ch || ch === "loading") return null;
    return ch.frames.get(tick) || { tick, t_s: tick * this.dt, vehicles: [] };
  }

  replayV2X(tick) {
    const out = [];
    const lo = tick - FADE_TICKS + 1;
    const cs = new Set([Math.floor((lo * this.dt + 1e-9) / CHUNK_S), Math.floor((tick * this.dt + 1e-9) / CHUNK_S)]);
    for (const c of cs) {
      const ch = this.chunks.get(c);
      if (!ch || ch === "loading") continue;
      for (const m of ch.v2x) if (m[0] >= lo && m[0] <= tick) out.push(m);
    }
    return out;
  }

  // --- drawing ---------------------------------------------------------------------------------
  draw() {
    if (!this.geo) return;
    let v2x = [];
    if (this.mode === "replay") {
      this.ensureChunks(this.shared.t);
      const f = this.replayFrame(this.shared.t);
      if (f) this.frame = f;
      this.loading = !f;
      if (this.frame) v2x = this.replayV2X(this.frame.tick);
    } else if (this.mode === "live" && this.frame) {
      v2x = this.liveV2X.filter((m) => m[0] > this.frame.tick - FADE_TICKS);
    }
    const byId = new Map();
    for (const v of this.frame ? this.frame.vehicles : []) byId.set(v[COL.id], v);
    this.byId = byId;
    this.drawnFrame = this.frame; // a live frame may arrive before the next draw: state() tells what is drawn
    // arrows: sender to each receiver, at the positions drawn now, fading with their age
    const arrows = [];
    const tick = this.frame ? this.frame.tick : 0;
    for (const m of v2x) {
      if (this.shared.hiddenKinds.has(m[1])) continue;
      const from = byId.get(m[2]);
      if (!from) continue;
      const alpha = Math.max(0, 1 - (tick - m[0]) / FADE_TICKS);
      for (const rid of m[3]) {
        const to = byId.get(rid);
        if (to) arrows.push({ kind: m[1], from: m[2], to: rid, tick: m[0], alpha, x0: from[COL.x], y0: from[COL.y], x1: to[COL.x], y1: to[COL.y] });
      }
    }
    this.arrows = arrows;
    this.render();
    const series = this.mode === "live" ? this.liveSeries : this.info && this.info.series;
    const cursor = this.mode === "live" ? null : this.shared.t;
    if (this.drawn % 8 === 0 || cursor !== this.chartCursor) {  // charts: a few times a second, or on a seek
      this.chartCursor = cursor;
      for (const ch of this.charts) ch.draw(series, cursor, this.mode === "live" ? Math.max(this.info.config.duration_s, this.liveT) : this.endS);
    }
    this.updateInfo();
    this.drawn++;
  }

  fit(which) {
    const w = this.canvas.clientWidth || 500;
    const extent = which === "junction" ? 25 : Math.max(this.geo.spawn_distance_m, this.geo.exit_distance_m) + 5;
    const h = this.canvas.clientHeight || w;
    this.view = { cx: 0, cy: 0, scale: Math.min(w, h) / (2 * extent) };
  }

  render() {
    const c = this.canvas;
    const { dpr, w, h } = fitCanvas(c);
    if (!this.view) this.fit("junction");
    if (this.shared.follow && this.selected != null && this.byId.has(this.selected)) {
      const v = this.byId.get(this.selected);
      this.view.cx = v[COL.x];
      this.view.cy = v[COL.y];
      this.view.scale = Math.max(this.view.scale, w / 60);
    }
    const { cx, cy, scale } = this.view;
    const g = c.getContext("2d");
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.fillStyle = "#243024";
    g.fillRect(0, 0, w, h);
    // world -> screen: x east, y north (up)
    // the junction is drawn once per view (an offscreen layer), the traffic over it every frame
    const key = `${c.width}x${c.height}:${cx}:${cy}:${scale}`;
    if (this.layerKey !== key) {
      this.layer = this.layer || document.createElement("canvas");
      this.layer.width = c.width;
      this.layer.height = c.height;
      const lg = this.layer.getContext("2d");
      lg.setTransform(dpr * scale, 0, 0, -dpr * scale, dpr * (w / 2 - cx * scale), dpr * (h / 2 + cy * scale));
      this.drawJunction(lg, 1 / scale);
      this.layerKey = key;
    }
    g.setTransform(1, 0, 0, 1, 0, 0);
    g.drawImage(this.layer, 0, 0);
    g.setTransform(dpr * scale, 0, 0, -dpr * scale, dpr * (w / 2 - cx * scale), dpr * (h / 2 + cy * scale));
    this.drawVehicles(g, 1 / scale);
    this.drawArrows(g, 1 / scale);
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.fillStyle = "#e4e7eb";
    g.font = "12px system-ui, sans-serif";
    const t = this.frame ? this.frame.t_s : this.shared.t;
    g.fillText(`t = ${t.toFixed(1)} s · ${this.byId.size} vehicles · ${this.arrows.length} arrows${this.loading ? " · loading…" : ""}${this.droppedFrames ? ` · ${this.droppedFrames} frames skipped` : ""}`, 8, 16);
    // scale bar: 10 m
    g.fillRect(8, h - 12, 10 * scale, 3);
    g.fillText("10 m", 12 + 10 * scale, h - 8);
  }

  drawJunction(g, px) {
    const G = this.geo;
    const jh = G.junction_half_m, lw = G.lane_width_m;
    const far = Math.max(G.spawn_distance_m, G.exit_distance_m) + 10;
    g.fillStyle = "#3b3f45";
    g.fillRect(-lw, jh, 2 * lw, far); // north arm
    g.fillRect(-lw, -jh - far, 2 * lw, far); // south
    g.fillRect(jh, -lw, far, 2 * lw); // east
    g.fillRect(-jh - far, -lw, far, 2 * lw); // west
    g.fillStyle = "#34383e";
    g.fillRect(-jh, -jh, 2 * jh, 2 * jh); // the junction box
    // conflict zones: how many pairs of movements can overlap in each cell
    const cg = G.conflict_grid;
    let max = 0;
    for (const n of cg.counts) if (n > max) max = n;
    for (let i = 0; i < cg.counts.length; i++) {
      const n = cg.counts[i];
      if (!n) continue;
      const row = Math.floor(i / cg.n), col = i % cg.n;
      g.fillStyle = `rgba(255, 120, 60, ${(0.12 + 0.5 * n / max).toFixed(3)})`;
      g.fillRect(cg.origin[0] + col * cg.cell_m, cg.origin[1] + row * cg.cell_m, cg.cell_m, cg.cell_m);
    }
    // centre lines of the arms (dashed white), the edge of the junction box
    g.strokeStyle = "#d8d8d8";
    g.lineWidth = 1.2 * px;
    g.setLineDash([3, 3]);
    g.beginPath();
    g.moveTo(0, jh); g.lineTo(0, far); g.moveTo(0, -jh); g.lineTo(0, -far);
    g.moveTo(jh, 0); g.lineTo(far, 0); g.moveTo(-jh, 0); g.lineTo(-far, 0);
    g.stroke();
    g.setLineDash([]);
    g.strokeStyle = "#6a7079";
    g.strokeRect(-jh, -jh, 2 * jh, 2 * jh);
    // stop lines across the inbound lanes at the junction's edge (lanes 1, 3, 5, 7 from N, E, S, W)
    g.strokeStyle = "#ffffff";
    g.lineWidth = Math.max(0.4, 2 * px);
    g.beginPath();
    g.moveTo(-lw, jh); g.lineTo(0, jh); // from N, at x = -lw/2
    g.moveTo(jh, 0); g.lineTo(jh, lw); // from E, at y = +lw/2
    g.moveTo(0, -jh); g.lineTo(lw, -jh); // from S, at x = +lw/2
    g.moveTo(-jh, -lw); g.lineTo(-jh, 0); // from W, at y = -lw/2
    g.stroke();
    // the twelve paths' centrelines
    g.strokeStyle = "#ffffff22";
    g.lineWidth = px;
    for (const pts of Object.values(G.paths)) {
      g.beginPath();
      pts.forEach(([x, y], i) => (i ? g.lineTo(x, y) : g.moveTo(x, y)));
      g.stroke();
    }
    for (const p of G.conflict_points) {
      g.fillStyle = p.kind === "merge" ? "#ffd166" : p.kind === "near" ? "#c77dff" : "#ff5c5c";
      g.beginPath();
      g.arc(p.xy[0], p.xy[1], Math.max(0.12, 2.5 * px), 0, 2 * Math.PI);
      g.fill();
    }
  }

  inJunction(v) {
    const jh = this.geo.junction_half_m;
    return Math.abs(v[COL.x]) <= jh + 1 && Math.abs(v[COL.y]) <= jh + 1;
  }

  drawVehicles(g, px) {
    const L = this.geo.vehicle_length_m, W = this.geo.vehicle_width_m;
    for (const v of this.byId.values()) {
      g.save();
      g.translate(v[COL.x], v[COL.y]);
      g.rotate(v[COL.heading]);
      g.fillStyle = MOVEMENT_COLOUR[v[COL.movement]] || "#ccc";
      g.fillRect(-L / 2, -W / 2, L, W);
      const standing = v[COL.speed] < 0.1;
      const inside = this.inJunction(v);
      if (v[COL.id] === this.selected || v[COL.id] === this.hover || standing || inside) {
        g.strokeStyle = v[COL.id] === this.selected ? "#ffffff" : inside ? "#ffe14d" : standing ? "#ff4d4d" : "#ffffffaa";
        g.lineWidth = Math.max(0.15, (v[COL.id] === this.selected ? 3 : 1.5) * px);
        g.strokeRect(-L / 2, -W / 2, L, W);
      }
      // the front: a dark stripe
      g.fillStyle = "#00000055";
      g.fillRect(L / 2 - 0.5, -W / 2, 0.5, W);
      g.restore();
    }
  }

  drawArrows(g, px) {
    g.lineWidth = Math.max(0.08, 1.6 * px);
    for (const a of this.arrows) {
      const col = kindColour(this.shared, a.kind);
      g.globalAlpha = a.alpha;
      g.strokeStyle = col;
      g.fillStyle = col;
      const dx = a.x1 - a.x0, dy = a.y1 - a.y0;
      const d = Math.hypot(dx, dy) || 1;
      const ux = dx / d, uy = dy / d;
      const head = Math.min(1.6, Math.max(0.6, 9 * px));
      g.beginPath();
      g.moveTo(a.x0, a.y0);
      g.lineTo(a.x1 - ux * head, a.y1 - uy * head);
      g.stroke();
      g.beginPath();
      g.moveTo(a.x1, a.y1);
      g.lineTo(a.x1 - ux * head * 1.6 - uy * head * 0.6, a.y1 - uy * head * 1.6 + ux * head * 0.6);
      g.lineTo(a.x1 - ux * head * 1.6 + uy * head * 0.6, a.y1 - uy * head * 1.6 - ux * head * 0.6);
      g.fill();
    }
    g.globalAlpha = 1;
  }

  // --- mouse -------------------------------------------------------------------------------------
  toWorld(ev) {
    const r = this.canvas.getBoundingClientRect();
    const { cx, cy, scale } = this.view;
    return [cx + (ev.clientX - r.left - r.width / 2) / scale, cy - (ev.clientY - r.top - r.height / 2) / scale];
  }

  vehicleAt(x, y) {
    const L = this.geo.vehicle_length_m, W = this.geo.vehicle_width_m;
    let best = null, bestD = Math.max(1.0, 6 / this.view.scale);
    for (const v of (this.byId || new Map()).values()) {
      const dx = x - v[COL.x], dy = y - v[COL.y];
      const c = Math.cos(v[COL.heading]), s = Math.sin(v[COL.heading]);
      const u = Math.abs(dx * c + dy * s) - L / 2, w = Math.abs(-dx * s + dy * c) - W / 2;
      const d = Math.hypot(Math.max(u, 0), Math.max(w, 0));
      if (d < bestD) { best = v[COL.id]; bestD = d; }
    }
    return best;
  }

  bindMouse() {
    const c = this.canvas;
    let drag = null;
    c.addEventListener("wheel", (ev) => {
      if (!this.view) return;
      ev.preventDefault();
      const [wx, wy] = this.toWorld(ev);
      const f = Math.exp(-ev.deltaY * 0.0015);
      const v = this.view;
      v.scale = Math.min(200, Math.max(0.5, v.scale * f));
      const [nx, ny] = this.toWorld(ev);
      v.cx += wx - nx;
      v.cy += wy - ny;
    }, { passive: false });
    c.addEventListener("mousedown", (ev) => { drag = { x: ev.clientX, y: ev.clientY, moved: false }; });
    window.addEventListener("mouseup", () => { setTimeout(() => { drag = null; }, 0); });
    c.addEventListener("mousemove", (ev) => {
      if (!this.view || !this.geo) return;
      if (drag && (ev.buttons & 1)) {
        const dx = ev.clientX - drag.x, dy = ev.clientY - drag.y;
        if (Math.abs(dx) + Math.abs(dy) > 2) drag.moved = true;
        this.view.cx -= dx / this.view.scale;
        this.view.cy += dy / this.view.scale;
        drag.x = ev.clientX; drag.y = ev.clientY;
        return;
      }
      const [x, y] = this.toWorld(ev);
      this.hover = this.vehicleAt(x, y);
      const r = c.getBoundingClientRect();
      if (this.hover != null) {
        this.tipEl.style.display = "block";
        this.tipEl.style.left = `${ev.clientX - r.left + 12}px`;
        this.tipEl.style.top = `${ev.clientY - r.top + 12}px`;
        this.tipEl.textContent = this.describe(this.hover, false);
      } else this.tipEl.style.display = "none";
    });
    c.addEventListener("mouseleave", () => { this.hover = null; this.tipEl.style.display = "none"; });
    c.addEventListener("click", (ev) => {
      if (drag && drag.moved) return;
      const [x, y] = this.toWorld(ev);
      this.selected = this.vehicleAt(x, y);
    });
    for (const b of this.el.querySelectorAll("button[data-zoom]")) b.onclick = () => this.fit(b.dataset.zoom);
  }

  describe(id, long) {
    const v = this.byId && this.byId.get(id);
    if (!v) return `vehicle ${id}: not on the road now`;
    const state = v[COL.speed] < 0.1 ? "standing" : this.inJunction(v) ? "inside the junction" : "moving";
    let text = `vehicle ${id}\nlane ${v[COL.lane]} (from ${LANE_FROM[v[COL.lane]]}), movement ${v[COL.movement]}\n` +
      `speed ${v[COL.speed].toFixed(1)} m/s, ${state}\ndelay so far ${v[COL.delay].toFixed(1)} s\ns = ${v[COL.s].toFixed(1)} m`;
    const sent = this.arrows.filter((a) => a.from === id), got = this.arrows.filter((a) => a.to === id);
    const kinds = (as) => [...new Set(as.map((a) => a.kind))].join(", ") || "–";
    text += `\nlast second: sent ${sent.length} (${kinds(sent)}), received ${got.length} (${kinds(got)})`;
    if (long) {
      const mine = this.messagesOf(id);
      text += `\nmessages in the last ${CHUNK_S} s loaded: ${mine.length}`;
      for (const m of mine.slice(-8)) text += `\n  t=${(m[0] * this.dt).toFixed(1)} ${m[1]} ${m[2]} → ${m[3].join(",")} (${m[4]} B)`;
    }
    return text;
  }

  messagesOf(id) {
    const tick = this.frame ? this.frame.tick : 0;
    const lo = tick - CHUNK_S / this.dt;
    let rows = [];
    if (this.mode === "live") rows = this.liveV2X;
    else for (const ch of this.chunks.values()) if (ch !== "loading") rows = rows.concat(ch.v2x);
    return rows.filter((m) => m[0] > lo && m[0] <= tick && (m[2] === id || m[3].includes(id)));
  }

  updateInfo() {
    if (this.drawn % 6) return; // a few times a second is enough for text
    this.infoEl.textContent = this.selected == null ? "click a vehicle: its id, lane, movement, speed, delay and messages" : this.describe(this.selected, true);
  }

  state() {
    const vehicles = [...(this.byId || new Map()).values()].map((v) => ({
      id: v[COL.id], x: v[COL.x], y: v[COL.y], heading: v[COL.heading], speed: v[COL.speed], lane: v[COL.lane], movement: v[COL.movement],
    }));
    return {
      run_id: this.runId,
      origin: this.info ? this.info.origin : this.origin,
      strategy: this.info ? this.info.config.strategy : null,
      mode: this.mode,
      message: this.msgEl.hidden ? "" : this.msgEl.textContent,
      tick: this.drawnFrame ? this.drawnFrame.tick : null,
      t_s: this.drawnFrame ? this.drawnFrame.t_s : null,
      loading: !!this.loading,
      vehicles,
      arrows: this.arrows.map(({ kind, from, to, tick, alpha }) => ({ kind, from, to, tick, alpha })),
      drawn: this.drawn,
      dropped: this.droppedFrames || 0,
    };
  }
}
