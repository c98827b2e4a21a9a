// The uavsense view: one run folder's maps, tracks and curves, live or afterwards.
// Plain JavaScript, no library: the page must work offline, on a field laptop.
// The server (missions/view/server.py) gives /api/meta, /api/steps, /api/maps/K and a
// WebSocket /ws that says when steps are written and, in flight, how the vehicles are.
"use strict";

const CURVES = [
  ["entropy", "entropy (nats)"], ["mse", "MSE"], ["coverage", "coverage"],
  ["altitude_m", "altitude (m)"], ["misalignment", "misalignment (team)"],
];
const $ = (id) => document.getElementById(id);

const view = {
  meta: null,
  steps: [],          // per whole step: {step, uavs: [...], team}
  stepsDone: -1,
  complete: false,
  shown: -1,          // the step whose maps are drawn
  want: -1,           // the step asked for (maps may still be on their way)
  loading: false,
  playing: false,
  vehicles: [],
  socketOpen: false,
  connects: 0,
};
window.uavsenseView = view;

function colourOf(uav) {  // the server's table, shared with the animations
  const c = view.meta.uav_colours[uav % view.meta.uav_colours.length];
  return `rgb(${c[0]},${c[1]},${c[2]})`;
}

async function getJSON(url) {
  const r = await fetch(url, { cache: "no-store" });
  if (!r.ok) throw new Error(`${url}: ${r.status}`);
  return r.json();
}

// ---- maps ------------------------------------------------------------------------

function panel(id, title) {
  const div = document.createElement("div");
  div.className = "panel";
  div.innerHTML = `<h3 id="title-${id}">${title}</h3><div class="stack">
    <canvas class="cells" id="map-${id}"></canvas><canvas id="overlay-${id}"></canvas></div>`;
  $("maps").appendChild(div);
  const cells = $(`map-${id}`);
  cells.width = view.meta.cols;
  cells.height = view.meta.rows;
  const overlay = $(`overlay-${id}`);
  overlay.width = 640;
  overlay.height = 640;
}

function buildPanels() {
  panel("truth", "ground truth, all tracks");
  for (let i = 0; i < view.meta.uavs; i++) panel(String(i), `UAV ${i}`);
}

function drawCells(canvas, bytes, offset) {
  const ctx = canvas.getContext("2d");
  const n = canvas.width * canvas.height;
  const img = ctx.createImageData(canvas.width, canvas.height);
  const lut = view.meta.lut;
  const px = img.data;
  for (let i = 0; i < n; i++) {
    const c = lut[bytes[offset + i]];
    px[4 * i] = c[0]; px[4 * i + 1] = c[1]; px[4 * i + 2] = c[2]; px[4 * i + 3] = 255;
  }
  ctx.putImageData(img, 0, 0);
}

function toPixel(canvas, north_m, east_m) {
  const s = view.meta.size_m;
  return [east_m / s * canvas.width, (s - north_m) / s * canvas.height];
}

function drawTrack(ctx, canvas, uav, upto) {
  ctx.strokeStyle = colourOf(uav);
  ctx.lineWidth = 2;
  ctx.beginPath();
  let started = false;
  for (let k = 0; k <= upto && k < view.steps.length; k++) {
    const u = view.steps[k].uavs[uav];
    if (u.north_m === null || u.east_m === null) continue;
    const [x, y] = toPixel(canvas, u.north_m, u.east_m);
    if (started) ctx.lineTo(x, y); else ctx.moveTo(x, y);
    started = true;
  }
  ctx.stroke();
}

function drawFootprint(ctx, canvas, uav, step) {
  const u = view.steps[step] && view.steps[step].uavs[uav];
  if (!u || !u.footprint || u.footprint[1] <= u.footprint[0]) return;
  const [r0, r1, c0, c1] = u.footprint;
  const sx = canvas.width / view.meta.cols, sy = canvas.height / view.meta.rows;
  ctx.strokeStyle = colourOf(uav);
  ctx.lineWidth = 2;
  ctx.strokeRect(c0 * sx, r0 * sy, (c1 - c0) * sx, (r1 - r0) * sy);
  if (u.north_m !== null) {
    const [x, y] = toPixel(canvas, u.north_m, u.east_m);
    ctx.fillStyle = colourOf(uav);
    ctx.beginPath();
    ctx.arc(x, y, 5, 0, 2 * Math.PI);
    ctx.fill();
  }
}

function drawOverlays(step) {
  const all = $("overlay-truth");
  const ctxAll = all.getContext("2d");
  ctxAll.clearRect(0, 0, all.width, all.height);
  for (let i = 0; i < view.meta.uavs; i++) {
    const c = $(`overlay-${i}`);
    const ctx = c.getContext("2d");
    ctx.clearRect(0, 0, c.width, c.height);
    drawTrack(ctx, c, i, step);
    drawFootprint(ctx, c, i, step);
    drawTrack(ctxAll, all, i, step);
    drawFootprint(ctxAll, all, i, step);
    const u = view.steps[step] && view.steps[step].uavs[i];
    const alt = u && u.altitude_m !== null ? `${u.altitude_m.toFixed(1)} m` : "–";
    $(`title-${i}`).textContent = `UAV ${i} · altitude ${alt}`;
    $(`title-${i}`).style.color = colourOf(i);
  }
}

function shownWithout(step) {  // no maps recorded: the tracks and curves still are
  view.want = view.shown = step;
  for (const c of document.querySelectorAll("canvas.cells")) {
    c.getContext("2d").clearRect(0, 0, c.width, c.height);  // no other step's maps
  }
  drawOverlays(step);
  $("step").textContent = String(step);
  drawCharts();
}

async function loadMaps(step) {
  if (!view.meta.recorded) { shownWithout(step); return; }
  view.want = step;
  if (view.loading) return;  // the newest wish is fetched when this one lands
  view.loading = true;
  try {
    while (view.want !== view.shown) {
      const k = view.want;
      const r = await fetch(`/api/maps/${k}`, { cache: "no-store" });
      if (!r.ok) { shownWithout(k); break; }  // not recorded: tracks and curves only
      const bytes = new Uint8Array(await r.arrayBuffer());
      const n = view.meta.rows * view.meta.cols;
      drawCells($("map-truth"), bytes, 0);
      for (let i = 0; i < view.meta.uavs; i++) drawCells($(`map-${i}`), bytes, (i + 1) * n);
      view.shown = k;
      drawOverlays(k);
      $("step").textContent = String(k);
      drawCharts();
    }
  } catch (e) {
    console.warn("maps:", e);
  } finally {
    view.loading = false;
  }
}

function show(step) {
  if (view.stepsDone < 0) return;  // nothing recorded yet
  step = Math.max(0, Math.min(step, view.stepsDone));
  $("slider").value = String(step);
  loadMaps(step);
}

// ---- curves ----------------------------------------------------------------------

function series(key) {
  // One line per UAV (and the team's mean for a team): [{label, colour, values}]
  // The team's line first, so that the UAVs' lines are drawn over it.
  const lines = [];
  const n = view.meta.uavs;
  if (n > 1) {
    lines.push({ label: "team", colour: "#000",
      values: view.steps.map((s) => (s.team ? s.team[key] : null)) });
  }
  if (key !== "misalignment") {
    for (let i = 0; i < n; i++) {
      lines.push({ label: `UAV ${i}`, colour: colourOf(i),
        values: view.steps.map((s) => s.uavs[i][key]) });
    }
  }
  return lines;
}

function buildCharts() {
  for (const [key, label] of CURVES) {
    if (key === "misalignment" && view.meta.uavs < 2) continue;
    const c = document.createElement("canvas");
    c.id = `chart-${key}`;
    c.width = 640;
    c.height = 360;
    c.title = label;
    $("charts").appendChild(c);
  }
}

function drawChart(key, label) {
  const c = $(`chart-${key}`);
  if (!c) return;
  const ctx = c.getContext("2d");
  const W = c.width, H = c.height, L = 90, R = 20, T = 40, B = 40;
  ctx.clearRect(0, 0, W, H);
  const lines = series(key);
  let lo = Infinity, hi = -Infinity;
  for (const l of lines) for (const v of l.values) if (v !== null) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
  ctx.fillStyle = "#222";
  ctx.font = "24px system-ui, sans-serif";
  ctx.fillText(label, L, 28);
  if (!isFinite(lo)) return;
  if (hi === lo) { hi += 1e-9 + Math.abs(hi) * 0.01; lo -= 1e-9 + Math.abs(lo) * 0.01; }
  const last = Math.max(view.meta.steps_planned, view.stepsDone, 1);
  const x = (k) => L + (W - L - R) * k / last;
  const y = (v) => H - B - (H - T - B) * (v - lo) / (hi - lo);
  ctx.strokeStyle = "#bbb";
  ctx.lineWidth = 1;
  ctx.strokeRect(L, T, W - L - R, H - T - B);
  ctx.font = "18px system-ui, sans-serif";
  ctx.fillText(hi.toPrecision(4), 4, T + 12);
  ctx.fillText(lo.toPrecision(4), 4, H - B);
  ctx.fillText("0", L, H - 12);
  ctx.fillText(String(last), W - R - 40, H - 12);
  for (const l of lines) {
    ctx.strokeStyle = l.colour;
    ctx.lineWidth = l.label === "team" ? 5 : 2;
    ctx.beginPath();
    let started = false;
    l.values.forEach((v, k) => {
      if (v === null) { started = false; return; }
      if (started) ctx.lineTo(x(k), y(v)); else ctx.moveTo(x(k), y(v));
      started = true;
    });
    ctx.stroke();
  }
  if (view.shown >= 0) {  // where the slider is
    ctx.strokeStyle = "#555";
    ctx.setLineDash([6, 4]);
    ctx.beginPath();
    ctx.moveTo(x(view.shown), T);
    ctx.lineTo(x(view.shown), H - B);
    ctx.stroke();
    ctx.setLineDash([]);
  }
}

function drawCharts() { for (const [key, label] of CURVES) drawChart(key, label); }

// ---- steps and the socket -----------------------------------------------------------

async function fetchSteps() {
  const body = await getJSON(`/api/steps?from=${view.steps.length}`);
  for (const s of body.steps) if (s.step === view.steps.length) view.steps.push(s);
  view.stepsDone = view.steps.length - 1;
  view.complete = body.complete;
  $("done").textContent = String(view.stepsDone + 1);
  $("slider").max = String(Math.max(view.stepsDone, 0));
  $("live").hidden = !(view.meta.live && !view.complete);
}

let fetching = null;
let latest = null;  // the newest progress message heard
async function onProgress(msg) {
  latest = msg;
  if (fetching) return;  // the fetch in flight looks at `latest` again when it lands
  if (msg.steps_done <= view.stepsDone && msg.complete === view.complete) return;
  fetching = (async () => {
    // Until we hold what the newest message announced (messages come only on change).
    while (latest.steps_done > view.stepsDone || latest.complete !== view.complete) {
      const before = [view.stepsDone, view.complete];
      await fetchSteps();
      if (view.stepsDone === before[0] && view.complete === before[1]) break;
    }
  })();
  try {
    await fetching;
  } catch (e) {
    console.warn("steps:", e);  // the server went away: the next message tries again
    return;
  } finally {
    fetching = null;
  }
  if ($("follow").checked && !view.playing) show(view.stepsDone);
  else drawCharts();
}

function onVehicles(msg) {
  view.vehicles = msg.vehicles;
  const body = $("vehicles").querySelector("tbody");
  body.innerHTML = "";
  for (const v of msg.vehicles) {
    const tr = document.createElement("tr");
    const f = (x, d) => (x === null || x === undefined ? "–" : Number(x).toFixed(d));
    const cells = [v.uav, v.mode, v.armed ? "armed" : "disarmed",
      v.battery_percent === null ? "–" : `${v.battery_percent} %`, v.link,
      f(v.north_m, 1), f(v.east_m, 1), f(v.up_m, 1)];
    cells.forEach((text, j) => {
      const td = document.createElement("td");
      td.textContent = String(text);
      if (j === 4 && v.link !== "ok") td.className = "lost";
      tr.appendChild(td);
    });
    tr.style.color = colourOf(v.uav);
    body.appendChild(tr);
  }
}

function connect() {
  const ws = new WebSocket(`ws://${location.host}/ws`);
  ws.onopen = async () => {
    if (view.connects > 0) {  // back after a break: the same run, or another one?
      try {
        const meta = await getJSON("/api/meta");
        if (meta.run !== view.meta.run) { location.reload(); return; }
      } catch (e) {
        console.warn("meta:", e);
      }
    }
    view.socketOpen = true;
    view.connects += 1;
    $("conn").textContent = "connected";
    $("conn").className = "badge";
  };
  ws.onmessage = (e) => {
    const msg = JSON.parse(e.data);
    if (msg.type === "steps") onProgress(msg);
    else if (msg.type === "vehicles") onVehicles(msg);
  };
  ws.onclose = () => {
    view.socketOpen = false;
    $("conn").textContent = view.complete ? "run over" : "reconnecting";
    $("conn").className = "badge off";
    setTimeout(connect, 1000);  // the server may be back (a restarted view, a flaky tunnel)
  };
}

// ---- controls -----------------------------------------------------------------------

let timer = null;
function setPlaying(on, fromStart = true) {
  view.playing = on;
  $("play").textContent = on ? "❚❚ pause" : "▶ play";
  if (timer) { clearInterval(timer); timer = null; }
  if (!on) return;
  if (fromStart && view.shown >= view.stepsDone) show(0);  // play again from the start
  timer = setInterval(() => {
    if (view.want >= view.stepsDone) { if (view.complete) setPlaying(false); return; }
    show(view.want + 1);
  }, 1000 / Number($("speed").value));
}

function bindControls() {
  $("slider").addEventListener("input", () => {
    $("follow").checked = false;
    show(Number($("slider").value));
  });
  $("play").addEventListener("click", () => setPlaying(!view.playing));
  $("speed").addEventListener("change", () => { if (view.playing) setPlaying(true, false); });
  $("follow").addEventListener("change", () => { if ($("follow").checked) show(view.stepsDone); });
  document.addEventListener("keydown", (e) => {
    if (e.target.tagName === "INPUT" || e.target.tagName === "SELECT") return;
    if (e.key === " ") { e.preventDefault(); setPlaying(!view.playing); }
    if (e.key === "ArrowRight") { $("follow").checked = false; show(view.want + 1); }
    if (e.key === "ArrowLeft") { $("follow").checked = false; show(view.want - 1); }
  });
}

function legend() {
  const lut = view.meta.lut;
  const stops = [0, 64, 128, 191, 255].map((q, i) => `rgb(${lut[q].join(",")}) ${i * 25}%`);
  $("legend").style.background = `linear-gradient(to right, ${stops.join(",")})`;
}

async function main() {
  view.meta = await getJSON("/api/meta");
  const m = view.meta;
  document.title = `${m.name} · uavsense view`;
  $("title").textContent = m.name;
  $("tool").textContent = `${m.tool} · ${m.uavs} UAV${m.uavs > 1 ? "s" : ""} · FoV ${m.fov_deg}°`;
  $("planned").textContent = String(m.steps_planned);
  $("vehicles-panel").hidden = !m.vehicles;
  legend();
  buildPanels();
  buildCharts();
  bindControls();
  await fetchSteps();
  if (!m.recorded) $("maps").insertAdjacentHTML("beforebegin",
    "<p>This run folder has no belief_steps.bin (an experiment's run without --plots, " +
    "or an older run): its curves and tracks only.</p>");
  if (view.stepsDone >= 0) show(view.stepsDone);
  connect();
}

main();
