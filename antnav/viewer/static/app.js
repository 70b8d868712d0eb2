// antnav viewer page: frames arrive on a WebSocket; everything is drawn on two canvases.
// What was last drawn is kept in window.antnavDrawn, so tests can compare it with the
// world's own state.
"use strict";

const COLORS = ["#2e7d32", "#6a1b9a", "#00838f", "#ef6c00", "#5d4037", "#283593", "#ad1457",
                "#827717", "#37474f", "#1565c0"];
const view = { info: null, field: null, frame: null, frames: 0, socket: "connecting", ws: null };
window.antnavView = view;

function $(id) { return document.getElementById(id); }

function connect() {
  const ws = new WebSocket(`ws://${location.host}/ws`);
  view.ws = ws;
  ws.onopen = () => { view.socket = "open"; };
  ws.onmessage = (event) => {
    const f = JSON.parse(event.data);
    if (f.info) view.info = f.info;
    if (f.field) view.field = decodeField(f.field, f.field_version);
    view.frame = f;
    view.frames += 1;
    render();
  };
  ws.onclose = () => {
    view.socket = "closed";
    render();
    setTimeout(connect, 1000);
  };
}

function decodeField(f, version) {
  const bytes = (b64) => Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
  const kinds = bytes(f.kinds), conc = bytes(f.conc);
  const img = document.createElement("canvas");
  img.width = f.cols; img.height = f.rows;
  const ctx = img.getContext("2d");
  const data = ctx.createImageData(f.cols, f.rows);
  const cells = [];
  for (let r = 0; r < f.rows; r++) {
    for (let c = 0; c < f.cols; c++) {
      const i = r * f.cols + c, k = kinds[i];
      if (!k) continue;
      cells.push([r, c, k, conc[i]]);
      const o = ((f.rows - 1 - r) * f.cols + c) * 4; // row 0 is y = 0: the bottom
      const rgb = k === 1 ? [30, 90, 255] : [230, 40, 40];
      data.data.set([...rgb, Math.round(255 * (0.3 + 0.7 * conc[i] / f.sigma_max))], o);
    }
  }
  ctx.putImageData(data, 0, 0);
  return { ...f, version, img, cells };
}

function render() {
  const f = view.frame;
  const gone = view.socket === "closed";
  const state = gone ? "viewer gone" : (f ? f.state : "connecting");
  const badge = $("state");
  badge.textContent = f && f.mode === "replay" ? `replay · ${state}` : state;
  badge.className = "badge " + (f ? f.state : "");
  const banner = $("banner");
  if (gone) {
    banner.textContent = "The viewer process is not reachable: showing the last state it sent.";
  } else if (f && f.state === "unreachable") {
    banner.textContent = `World not reachable at ${f.source}: waiting for it ` +
      "(this page updates by itself when it comes up).";
  }
  banner.hidden = !(gone || (f && f.state === "unreachable"));
  if (!f) return;
  $("tick").textContent = `tick ${f.tick} / ${f.ticks}`;
  $("rate").textContent = f.mode === "live" && f.state === "running" ?
    `${f.ticks_per_s.toFixed(0)} ticks/s` : "";
  $("source").textContent = f.mode === "replay" ? replayText(f.replay) : f.source;
  const pause = $("pause");
  const paused = f.mode === "replay" ? f.replay && f.replay.paused : f.state === "paused";
  pause.textContent = paused ? "Resume" : "Pause";
  pause.disabled = gone || !(f.mode === "replay" || f.state === "running" ||
                             f.state === "paused");
  $("speed-box").hidden = f.mode !== "replay";
  $("restart").hidden = f.mode !== "replay";
  const speed = $("speed");
  if (f.replay && document.activeElement !== speed) {
    const value = String(f.replay.speed);
    if (![...speed.options].some((o) => o.value === value)) speed.add(new Option(value));
    speed.value = value;
  }
  drawArena(f);
  drawTable(f);
  drawPlot(f.series);
  setHTML("log", f.log.slice().reverse().map((l) =>
    `<li>${l.time}${l.tick === null ? "" : " · tick " + l.tick} · ${esc(l.text)}</li>`).join(""));
  const fld = view.field;
  $("field-info").textContent = fld ? `pheromone field ${fld.cols} × ${fld.rows} cells of ` +
    `${fld.cell} d.u.: ${fld.attractive} attractive, ${fld.repulsive} repulsive` : "";
  publishDrawn(f);
}

function replayText(r) {
  if (!r) return "";
  return `${r.position_s.toFixed(1)} / ${r.duration_s.toFixed(1)} s of recording` +
    (r.done ? " (end)" : "");
}

const shown = {};
function setHTML(id, html) {  // only touch the DOM when something changed
  if (shown[id] === html) return;
  shown[id] = html;
  const el = id === "counters-body" ? $("counters").tBodies[0] :
    id === "counters-foot" ? $("counters").tFoot : $(id);
  el.innerHTML = html;
}

function esc(s) {
  return String(s).replace(/[&<>]/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;" }[c]));
}

function drawArena(f) {
  const canvas = $("arena"), ctx = canvas.getContext("2d");
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  const info = view.info;
  if (!info) return;
  const sc = info.scenario, W = sc.width, H = sc.height, m = 10;
  const wanted = Math.round(Math.min(760, 860 * H / W) * W / H + 2 * m);
  if (canvas.width !== wanted) {  // the canvas takes the arena's shape
    canvas.width = wanted;
    canvas.height = Math.round((wanted - 2 * m) * H / W + 2 * m);
  }
  const s = Math.min((canvas.width - 2 * m) / W, (canvas.height - 2 * m) / H);
  const X = (x) => m + x * s, Y = (y) => m + (H - y) * s;
  view.toCanvas = (x, y) => [X(x), Y(y)];  // for tests that look at the pixels
  ctx.fillStyle = "#fdfdfb";
  ctx.fillRect(X(0), Y(H), W * s, H * s);
  if (view.field) {
    ctx.imageSmoothingEnabled = false;
    const fl = view.field;
    ctx.drawImage(fl.img, X(0), Y(fl.rows * fl.cell), fl.cols * fl.cell * s, fl.rows * fl.cell * s);
  }
  ctx.strokeStyle = "#333"; ctx.lineWidth = 2;
  ctx.strokeRect(X(0), Y(H), W * s, H * s);
  ctx.fillStyle = "#5a5f66";
  for (const o of sc.obstacles) ctx.fillRect(X(o.x0), Y(o.y1), (o.x1 - o.x0) * s, (o.y1 - o.y0) * s);
  const capture = (info.config && info.config.capture_radius) || 50;
  sc.targets.forEach((t, i) => {
    ctx.beginPath(); ctx.arc(X(t.x), Y(t.y), capture * s, 0, 2 * Math.PI);
    ctx.fillStyle = "rgba(255,179,0,0.35)"; ctx.fill();
    ctx.strokeStyle = "#c68400"; ctx.lineWidth = 1.5; ctx.stroke();
    ctx.fillStyle = "#7a5200"; ctx.font = "bold 13px system-ui"; ctx.textAlign = "center";
    ctx.textBaseline = "middle"; ctx.fillText(`T${i + 1}`, X(t.x), Y(t.y));
  });
  const radius = (info.config && info.config.body && info.config.body.radius) || 35;
  for (const r of f.robots) {  // first every robot's line to its target, under all bodies
    const t = sc.targets[r.target];
    if (!t) continue;
    ctx.setLineDash([4, 5]); ctx.strokeStyle = COLORS[r.robot % COLORS.length];
    ctx.globalAlpha = 0.45; ctx.lineWidth = 1;
    ctx.beginPath(); ctx.moveTo(X(r.x), Y(r.y)); ctx.lineTo(X(t.x), Y(t.y)); ctx.stroke();
    ctx.setLineDash([]); ctx.globalAlpha = 1;
  }
  for (const r of f.robots) {
    ctx.beginPath(); ctx.arc(X(r.x), Y(r.y), radius * s, 0, 2 * Math.PI);
    ctx.fillStyle = COLORS[r.robot % COLORS.length]; ctx.fill();
    const h = r.heading * Math.PI / 180;
    ctx.strokeStyle = "#fff"; ctx.lineWidth = 2.5;
    ctx.beginPath(); ctx.moveTo(X(r.x), Y(r.y));
    ctx.lineTo(X(r.x + 1.3 * radius * Math.cos(h)), Y(r.y + 1.3 * radius * Math.sin(h)));
    ctx.stroke();
  }
  ctx.fillStyle = "#111"; ctx.font = "bold 12px system-ui"; ctx.textAlign = "left";
  for (const r of f.robots) {
    ctx.fillText(`${r.robot} → T${r.target + 1}`, X(r.x) + radius * s + 3, Y(r.y) - radius * s);
  }
}

function drawTable(f) {
  const rows = f.per_robot.map((r) => {
    const pose = f.robots.find((p) => p.robot === r.robot);
    return `<tr class="${r.present ? "" : "left"}"><td style="color:${COLORS[r.robot % COLORS.length]}">` +
      `● ${r.robot}${r.present ? "" : " (left)"}</td><td>${pose ? "T" + (pose.target + 1) : "–"}</td>` +
      `<td>${r.captures}</td><td>${r.collisions}</td><td>${r.monotony}</td>` +
      `<td>${r.robot_contacts}</td><td>${r.intact_trails}</td>` +
      `<td>${r.attractive_deposits}/${r.repulsive_deposits}</td></tr>`;
  });
  setHTML("counters-body", rows.join(""));
  const t = f.totals || {};
  const dep = f.per_robot.reduce((a, r) => [a[0] + r.attractive_deposits, a[1] + r.repulsive_deposits], [0, 0]);
  setHTML("counters-foot", `<tr><td>total</td><td></td><td>${t.captures ?? 0}</td>` +
    `<td>${t.collisions ?? 0}</td><td>${t.monotony ?? 0}</td><td>${t.robot_contacts ?? 0}</td>` +
    `<td>${t.intact_trails ?? 0}</td><td>${dep[0]}/${dep[1]}</td></tr>`);
}

function drawPlot(series) {
  const canvas = $("plot"), ctx = canvas.getContext("2d");
  const w = canvas.width, h = canvas.height, l = 44, b = 18, top = 16;
  ctx.clearRect(0, 0, w, h);
  const lines = [["captures", "#2e7d32"], ["collisions", "#c62828"], ["monotony", "#6a1b9a"]];
  const ticks = series.tick;
  ctx.font = "11px system-ui"; ctx.textBaseline = "alphabetic";
  lines.forEach(([name, color], i) => {
    ctx.fillStyle = color; ctx.textAlign = "left"; ctx.fillText(name, l + 8 + i * 90, 12);
  });
  if (ticks.length < 2) return;
  const x0 = ticks[0], x1 = ticks[ticks.length - 1];
  const ymax = Math.max(1, ...lines.map(([n]) => Math.max(...series[n])));
  const X = (t) => l + (t - x0) / Math.max(1, x1 - x0) * (w - l - 8);
  const Y = (v) => h - b - v / ymax * (h - b - top);
  ctx.strokeStyle = "#999"; ctx.lineWidth = 1;
  ctx.beginPath(); ctx.moveTo(l, top); ctx.lineTo(l, h - b); ctx.lineTo(w - 8, h - b); ctx.stroke();
  ctx.fillStyle = "#555"; ctx.textAlign = "right";
  ctx.fillText(String(ymax), l - 4, top + 8); ctx.fillText("0", l - 4, h - b);
  ctx.textAlign = "left"; ctx.fillText(`tick ${x0}`, l, h - 4);
  ctx.textAlign = "right"; ctx.fillText(`${x1}`, w - 8, h - 4);
  for (const [name, color] of lines) {
    ctx.strokeStyle = color; ctx.lineWidth = 1.5; ctx.beginPath();
    series[name].forEach((v, i) => (i ? ctx.lineTo : ctx.moveTo).call(ctx, X(ticks[i]), Y(v)));
    ctx.stroke();
  }
}

function publishDrawn(f) {
  const fl = view.field;
  const drawn = {
    frames: view.frames, mode: f.mode, state: f.state, reachable: f.reachable,
    socket: view.socket, tick: f.tick,
    arena: view.info ? { width: view.info.scenario.width, height: view.info.scenario.height,
                         obstacles: view.info.scenario.obstacles.length,
                         targets: view.info.scenario.targets.length } : null,
    robots: f.robots.map((r) => ({ robot: r.robot, x: r.x, y: r.y, heading: r.heading,
                                   target: r.target })),
    totals: f.totals,
    field: fl ? { version: fl.version, rows: fl.rows, cols: fl.cols, attractive: fl.attractive,
                  repulsive: fl.repulsive, cells: fl.cells } : null,
    replay: f.replay,
  };
  window.antnavDrawn = drawn;
}

$("pause").onclick = () => {
  const f = view.frame;
  if (!f || !view.ws) return;
  const paused = f.mode === "replay" ? f.replay && f.replay.paused : f.state === "paused";
  view.ws.send(JSON.stringify({ command: paused ? "resume" : "pause" }));
};
$("restart").onclick = () => {
  if (view.ws) view.ws.send(JSON.stringify({ command: "restart" }));
};
$("speed").onchange = (e) => {
  if (view.ws) view.ws.send(JSON.stringify({ command: "speed", value: Number(e.target.value) }));
};

connect();
