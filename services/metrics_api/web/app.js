// The page: the list of runs at "/", the view of one or two runs at "/?run=A&run=B".
// Plain ES modules, no build step; everything it shows comes from the service's REST API and streams.
import { RunView, kindColour } from "./view.js";

const app = document.getElementById("app");
const statusEl = document.getElementById("status");
// a run is "ID", or "ID~ORIGIN" when its id was announced from several origins (the API's ?origin=)
const runIds = new URLSearchParams(location.search).getAll("run").slice(0, 2);

// an API token given in the page's fragment (/#token=…, never sent to a server) goes into the
// cookie the API also reads, so that every fetch and EventSource carries it; then out of sight
const given = location.hash.match(/(?:^#|&)token=([^&]*)/);
if (given) {
  document.cookie = `rowsim_token=${decodeURIComponent(given[1])}; path=/; SameSite=Strict`;
  history.replaceState(null, "", location.pathname + location.search);
}

async function getJSON(url) {
  const r = await fetch(url);
  if (!r.ok) {
    let detail = r.statusText;
    try { detail = (await r.json()).detail; } catch (_) { /* not JSON */ }
    throw new Error(`${r.status}: ${typeof detail === "string" ? detail : JSON.stringify(detail)}`);
  }
  return r.json();
}

// --- the list of runs ------------------------------------------------------------------------------
async function showList() {
  app.innerHTML = `
    <div class="controls">
      <strong>Runs</strong><span class="dim">live and stored; tick two to see them side by side</span>
      <button id="compare" disabled>view selected side by side</button>
    </div>
    <table class="runs"><thead><tr>
      <th></th><th>run</th><th>status</th><th>strategy</th><th>λ veh/(lane·h)</th><th>seed</th><th>duration s</th>
      <th>throughput / ideal</th><th>avg delay s</th><th>V2X / vehicle</th><th>source</th>
    </tr></thead><tbody id="rows"><tr><td colspan="11" class="note">loading…</td></tr></tbody></table>`;
  const selected = new Set();
  const button = document.getElementById("compare");
  button.onclick = () => {
    location.search = [...selected].map((id) => `run=${encodeURIComponent(id)}`).join("&");
  };
  async function refresh() {
    try {
      const data = await getJSON("/api/v1/runs?limit=1000");
      const rows = data.runs.slice().reverse();
      const seen = {};
      for (const r of data.runs) seen[r.run_id] = (seen[r.run_id] || 0) + 1;
      for (const r of rows) r.ref = seen[r.run_id] > 1 ? `${r.run_id}~${r.origin}` : r.run_id;
      const body = document.getElementById("rows");
      if (!rows.length) {
        body.innerHTML = `<tr><td colspan="11" class="note">no runs yet: <code>rowsim run</code> stores one, or start one on the bus this service watches</td></tr>`;
      } else {
        body.innerHTML = rows.map((r) => {
          const s = r.summary || {};
          const c = r.config || {};
          const num = (v, d = 2) => (v == null ? "–" : Number(v).toFixed(d));
          return `<tr data-run="${r.ref}">
            <td><input type="checkbox" ${selected.has(r.ref) ? "checked" : ""}></td>
            <td><a href="/?run=${encodeURIComponent(r.ref)}">${r.ref}</a></td>
            <td><span class="badge ${r.status}">${r.status}</span></td>
            <td>${c.strategy ?? "?"}</td><td class="num">${c.rate_veh_per_lane_h ?? ""}</td>
            <td class="num">${c.seed ?? ""}</td><td class="num">${c.duration_s ?? ""}</td>
            <td class="num">${s.throughput ?? "–"} / ${s.ideal_throughput ?? "–"}</td>
            <td class="num">${num(s.avg_delay_exited_s)}</td><td class="num">${num(s.v2x_messages_per_vehicle)}</td>
            <td>${r.source}</td></tr>`;
        }).join("");
        for (const tr of body.querySelectorAll("tr[data-run]")) {
          tr.querySelector("input").onchange = (e) => {
            if (e.target.checked) selected.add(tr.dataset.run); else selected.delete(tr.dataset.run);
            button.disabled = selected.size < 1 || selected.size > 2;
          };
        }
      }
      statusEl.textContent = `${data.total} run(s)`;
    } catch (e) {
      statusEl.textContent = `cannot list runs: ${e.message}`;
    }
  }
  await refresh();
  setInterval(refresh, 3000);
}

// --- the view of runs, with shared replay controls ------------------------------------------------
const SPEEDS = [1, 2, 5, 10, 20, 50];

async function showRuns(ids) {
  app.innerHTML = `
    <div class="controls">
      <a href="/">← runs</a>
      <button id="play">▶ play</button>
      <label>speed <select id="speed">${SPEEDS.map((s) => `<option value="${s}" ${s === 5 ? "selected" : ""}>${s}×</option>`).join("")}</select></label>
      <input id="seek" type="range" min="0" max="1" step="0.1" value="0" aria-label="time">
      <span class="time" id="time">t = 0.0 s</span>
      <label><input type="checkbox" id="follow"> follow selected</label>
    </div>
    <div class="controls"><span class="dim">V2X kinds:</span><div class="legend" id="legend"><span class="dim">none yet</span></div>
      <span class="keyrow"><span><span class="swatch" style="background:#4f8ff7"></span> straight</span>
      <span><span class="swatch" style="background:#f5a623"></span> left</span>
      <span><span class="swatch" style="background:#4cc38a"></span> right</span>
      <span>red rim: standing · yellow rim: inside the junction</span></span></div>
    <div class="panels" id="panels"></div>`;
  const shared = {
    t: 0,
    playing: false,
    speed: 5,
    follow: false,
    hiddenKinds: new Set(),
    knownKinds: [],
    onKinds: null,
  };
  const panelsEl = document.getElementById("panels");
  const views = ids.map((id) => new RunView(panelsEl, id, shared));
  const playBtn = document.getElementById("play");
  const seek = document.getElementById("seek");
  const timeEl = document.getElementById("time");
  const legend = document.getElementById("legend");

  const endOf = () => Math.max(0, ...views.map((v) => v.endS || 0));
  const setPlaying = (p) => {
    shared.playing = p;
    playBtn.textContent = p ? "❚❚ pause" : "▶ play";
  };
  playBtn.onclick = () => {
    if (!shared.playing && shared.t >= endOf()) shared.t = 0;
    setPlaying(!shared.playing);
  };
  document.getElementById("speed").onchange = (e) => { shared.speed = Number(e.target.value); };
  document.getElementById("follow").onchange = (e) => { shared.follow = e.target.checked; };
  seek.oninput = () => {
    shared.t = Number(seek.value);
    for (const v of views) v.seeked();
  };

  shared.onKinds = () => {
    legend.innerHTML = shared.knownKinds.map((k) => `<label><input type="checkbox" data-kind="${k}" ${shared.hiddenKinds.has(k) ? "" : "checked"}>
      <span class="swatch" style="background:${kindColour(shared, k)}"></span>${k}</label>`).join("") || `<span class="dim">no V2X messages</span>`;
    for (const box of legend.querySelectorAll("input[data-kind]")) {
      box.onchange = () => {
        if (box.checked) shared.hiddenKinds.delete(box.dataset.kind); else shared.hiddenKinds.add(box.dataset.kind);
      };
    }
  };

  await Promise.all(views.map((v) => v.init().catch((e) => v.fail(e))));
  shared.onKinds();
  statusEl.textContent = views.map((v) => `${v.runId}: ${v.mode}`).join(" · ");

  // the animation loop: advance the shared replay clock, draw every panel
  let last = performance.now();
  const drawTimes = [];
  function frame(now) {
    const dt = Math.min(0.25, (now - last) / 1000);
    last = now;
    const end = endOf();
    if (shared.playing && end > 0) {
      shared.t = Math.min(end, shared.t + dt * shared.speed);
      if (shared.t >= end) setPlaying(false);
    }
    seek.max = String(end || 1);
    if (document.activeElement !== seek) seek.value = String(shared.t);
    const live = views.filter((v) => v.mode === "live");
    timeEl.textContent = live.length && !end ? `live t = ${live[0].liveT.toFixed(1)} s` : `t = ${shared.t.toFixed(1)} / ${end.toFixed(1)} s`;
    for (const v of views) v.draw();
    drawTimes.push(now);
    while (drawTimes.length && now - drawTimes[0] > 1000) drawTimes.shift();
    statusEl.textContent = views.map((v) => `${v.runId}: ${v.mode}`).join(" · ");
    requestAnimationFrame(frame);
  }
  requestAnimationFrame(frame);

  // the read-only hook for tests and benchmarks
  window.rowsimView = {
    state: () => {
      const panels = views.map((v) => v.state());
      return { ...(panels[0] || {}), t: shared.t, playing: shared.playing, speed: shared.speed, panels };
    },
    fps: () => drawTimes.length,
  };
}

if (runIds.length) showRuns(runIds); else showList();
