// proguide workbench: vanilla JavaScript and a canvas, no libraries.
// The page's state after every redraw is mirrored as JSON in <pre id="state">
// (drawn mean path, band, the modes drawn, slave path, collisions, latencies) for tests.
"use strict";

const $ = (id) => document.getElementById(id);
const canvas = $("world");
const ctx = canvas.getContext("2d");
const params = new URLSearchParams(location.search);

const S = {
  models: [], model: null, view: params.get("view") || "adapt", env: [],
  dist: null, handles: [], drag: null, ws: null, wsReady: false,
  inflight: null, pending: false, nextId: 1, waiters: new Map(),
  latencies: [], queries: 0, altDrawn: 0, activeMode: null,
  // The guide session of this page over HTTP (over the WebSocket the connection is the session).
  session: "page-" + Math.random().toString(36).slice(2, 12),
  demos: [], drawing: null, saved: null,
  job: null, curve: [],
  tele: { running: false, slave: null, master: null, path: [], collisions: 0, inside: false,
          t: 0, steps: 0, phase: null, force: [0, 0], stiffness: [], guide: true, done: false,
          awaiting: false, timer: null, result: null, fresh: true, mode: null, switches: 0 },
};

// ---------------------------------------------------------------- task views
const norm = (s) => s.toLowerCase().replace(/[^a-z0-9]/g, "");
function envIndex(m, names) {
  const n = m.env_names.map(norm);
  for (const name of names) { const i = n.indexOf(name); if (i >= 0) return i; }
  return -1;
}
function dofIndex(m) {
  const n = (m.dof_names || []).map(norm);
  const ix = n.indexOf("x"), iy = n.indexOf("y");
  return ix >= 0 && iy >= 0 ? [ix, iy] : [0, 1];
}

// Particle: world [0,10]^2, wall x in [xc-1, xc+1] with a hole y in (yc-1, yc+1).
function particleView(m) {
  const ixc = envIndex(m, ["xc"]), iyc = envIndex(m, ["yc"]);
  const ixg = envIndex(m, ["xg"]), iyg = envIndex(m, ["yg"]);
  const ixs = envIndex(m, ["xs"]), iys = envIndex(m, ["ys"]);
  const start = (e) => (ixs >= 0 ? [e[ixs], e[iys]] : [0.5, 5.0]);
  const handles = [
    { name: "hole", ix: ixc, iy: iyc, color: "#555" },
    { name: "goal", ix: ixg, iy: iyg, color: "#2a8a2a" },
  ];
  if (ixs >= 0) handles.push({ name: "start", ix: ixs, iy: iys, color: "#1f5fbf" });
  return {
    bounds: [0, 10, 0, 10], handles, start,
    goal: (e) => [e[ixg], e[iyg]], goalRadius: 0.3, radius: 0.12,
    collide(p, e) {
      const xc = e[ixc], yc = e[iyc];
      return p[0] >= xc - 1 && p[0] <= xc + 1 && (p[1] <= yc - 1 || p[1] >= yc + 1);
    },
    scene(e) {
      const xc = e[ixc], yc = e[iyc];
      ctx.fillStyle = "#8a8f99";
      rectW(xc - 1, 0, xc + 1, yc - 1);
      rectW(xc - 1, yc + 1, xc + 1, 10);
      dot(start(e), 6, "#1f5fbf", "start");
      dot([e[ixg], e[iyg]], 7, "#2a8a2a", "goal");
      ring([xc, yc], 5, "#555");
    },
  };
}

// Arm: top view of the table, a cylinder (radius 0.04 m) and a target.
function armView(m) {
  const ixp = envIndex(m, ["xp", "xc", "xcyl", "xo"]), iyp = envIndex(m, ["yp", "yc", "ycyl", "yo"]);
  const ixg = envIndex(m, ["xg", "xt"]), iyg = envIndex(m, ["yg", "yt"]);
  const R = 0.04, start = () => [0.45, -0.30];
  return {
    bounds: [0.35, 0.75, -0.40, 0.40], start,
    handles: [
      { name: "cylinder", ix: ixp, iy: iyp, color: "#8a5a2a" },
      { name: "target", ix: ixg, iy: iyg, color: "#2a8a2a" },
    ],
    goal: (e) => [e[ixg], e[iyg]], goalRadius: 0.015, radius: 0.006,
    collide(p, e) { return Math.hypot(p[0] - e[ixp], p[1] - e[iyp]) < R; },
    scene(e) {
      ctx.fillStyle = "#f1ead8";
      rectW(0.40, -0.35, 0.70, 0.35);
      ctx.strokeStyle = "#b9a98a"; ctx.lineWidth = 1;
      const [a, b] = toPx([0.40, 0.35]), [c, d] = toPx([0.70, -0.35]);
      ctx.strokeRect(a, b, c - a, d - b);
      ctx.fillStyle = "rgba(138,90,42,0.8)";
      ctx.beginPath();
      const [cx, cy] = toPx([e[ixp], e[iyp]]);
      ctx.arc(cx, cy, R * scale(), 0, 2 * Math.PI); ctx.fill();
      dot(start(e), 6, "#1f5fbf", "start");
      dot([e[ixg], e[iyg]], 7, "#2a8a2a", "target");
    },
  };
}

// Any other task: no scene; the view fits the drawn distribution.
function genericView() {
  return {
    bounds: null, handles: [], start: () => null, goal: () => null, goalRadius: 0, radius: 0.01,
    collide: () => false, scene() {},
  };
}

function viewOf(m) {
  if (m.task === "particle") return particleView(m);
  if (m.task === "arm") return armView(m);
  return genericView();
}

// ------------------------------------------------------------- coordinates
let V = genericView();
function bounds() {
  if (V.bounds) return V.bounds;
  if (!S.dist) return [0, 1, 0, 1];
  const [ix, iy] = dofIndex(S.model);
  let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
  S.dist.mean.forEach((p, t) => {
    const sx = 2 * S.dist.std[t][ix], sy = 2 * S.dist.std[t][iy];
    x0 = Math.min(x0, p[ix] - sx); x1 = Math.max(x1, p[ix] + sx);
    y0 = Math.min(y0, p[iy] - sy); y1 = Math.max(y1, p[iy] + sy);
  });
  const pad = 0.1 * Math.max(x1 - x0, y1 - y0, 1e-9);
  return [x0 - pad, x1 + pad, y0 - pad, y1 + pad];
}
function scale() {
  const [x0, x1, y0, y1] = bounds();
  return Math.min((canvas.width - 20) / (x1 - x0), (canvas.height - 20) / (y1 - y0));
}
function toPx(p) {
  const [x0, x1, y0, y1] = bounds(), s = scale();
  const ox = (canvas.width - s * (x1 - x0)) / 2, oy = (canvas.height - s * (y1 - y0)) / 2;
  return [ox + (p[0] - x0) * s, canvas.height - oy - (p[1] - y0) * s];
}
function fromPx(px, py) {
  const [x0, x1, y0, y1] = bounds(), s = scale();
  const ox = (canvas.width - s * (x1 - x0)) / 2, oy = (canvas.height - s * (y1 - y0)) / 2;
  return [x0 + (px - ox) / s, y0 + (canvas.height - oy - py) / s];
}
function eventWorld(ev) {
  const r = canvas.getBoundingClientRect();
  return fromPx((ev.clientX - r.left) * canvas.width / r.width, (ev.clientY - r.top) * canvas.height / r.height);
}
function rectW(x0, y0, x1, y1) {
  const [a, b] = toPx([x0, y1]), [c, d] = toPx([x1, y0]);
  ctx.fillRect(a, b, c - a, d - b);
}
function dot(p, r, color, label) {
  const [x, y] = toPx(p);
  ctx.fillStyle = color; ctx.beginPath(); ctx.arc(x, y, r, 0, 2 * Math.PI); ctx.fill();
  if (label) { ctx.font = "12px sans-serif"; ctx.fillText(label, x + 9, y - 7); }
}
function ring(p, r, color) {
  const [x, y] = toPx(p);
  ctx.strokeStyle = color; ctx.lineWidth = 2; ctx.beginPath(); ctx.arc(x, y, r, 0, 2 * Math.PI); ctx.stroke();
}
function polyline(pts, color, width, dash) {
  if (pts.length < 2) return;
  ctx.strokeStyle = color; ctx.lineWidth = width; ctx.beginPath();
  if (dash) ctx.setLineDash(dash);
  pts.forEach((p, i) => { const [x, y] = toPx(p); i ? ctx.lineTo(x, y) : ctx.moveTo(x, y); });
  ctx.stroke();
  if (dash) ctx.setLineDash([]);
}
// The ±2σ band of a distribution as one polygon: at each step the mean ± twice the
// standard deviation along the normal of the mean's direction (the variances are per DoF).
function band(mean, std, ix, iy, fill) {
  const m = mean.map((p) => [p[ix], p[iy]]), up = [], lo = [];
  m.forEach((p, t) => {
    const a = m[Math.max(0, t - 1)], b = m[Math.min(m.length - 1, t + 1)];
    let tx = b[0] - a[0], ty = b[1] - a[1];
    const l = Math.hypot(tx, ty) || 1; tx /= l; ty /= l;
    const nx = -ty, ny = tx, sx = std[t][ix], sy = std[t][iy];
    const w = 2 * Math.hypot(nx * sx, ny * sy);
    up.push([p[0] + w * nx, p[1] + w * ny]); lo.push([p[0] - w * nx, p[1] - w * ny]);
  });
  ctx.fillStyle = fill;
  ctx.beginPath();
  up.concat(lo.reverse()).forEach((p, i) => { const [x, y] = toPx(p); i ? ctx.lineTo(x, y) : ctx.moveTo(x, y); });
  ctx.closePath(); ctx.fill();
}
// A mode's score in words: solved or not, and its cost.
function scoreText(m) {
  if (m.solved === null || m.solved === undefined) return "not scored";
  return (m.solved ? "solved" : "not solved") + ", cost " + (m.cost === null ? "–" : m.cost.toFixed(2));
}
// A label at the point of a mean farthest from its start-to-end line, pushed outwards.
function modeLabel(mean, ix, iy, text, color) {
  const m = mean.map((p) => [p[ix], p[iy]]), a = m[0], b = m[m.length - 1];
  let dx = b[0] - a[0], dy = b[1] - a[1];
  const l = Math.hypot(dx, dy) || 1; dx /= l; dy /= l;
  let best = Math.floor(m.length / 2), bd = 0;
  m.forEach((p, t) => { const d = (p[0] - a[0]) * -dy + (p[1] - a[1]) * dx; if (Math.abs(d) > Math.abs(bd)) { bd = d; best = t; } });
  const [x, y] = toPx(m[best]);
  const side = bd >= 0 ? 1 : -1;
  // World normal (-dy, dx) in pixels: y flips.
  const px = x + side * -dy * 14, py = y - side * dx * 14;
  ctx.font = "11px sans-serif"; ctx.fillStyle = color;
  const w = ctx.measureText(text).width;
  ctx.fillText(text, px - (side * -dy < 0 ? w : 0), py);
}

// ------------------------------------------------------------- transport
function connect() {
  const ws = new WebSocket((location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws");
  S.ws = ws;
  ws.onopen = () => { S.wsReady = true; $("conn").textContent = "live"; requestQuery(); };
  ws.onclose = () => { S.wsReady = false; $("conn").textContent = "reconnecting…"; setTimeout(connect, 1000); };
  ws.onmessage = (ev) => {
    const msg = JSON.parse(ev.data);
    if (msg.type === "job") return onJob(msg);
    if (msg.type === "models") return reloadModels();
    const w = S.waiters.get(msg.id);
    if (w) { S.waiters.delete(msg.id); msg.type === "error" ? w.reject(new Error(msg.error)) : w.resolve(msg); }
  };
}
// One request over the WebSocket when it is open, else over HTTP.
function call(type, body) {
  if (S.wsReady) {
    const id = S.nextId++;
    return new Promise((resolve, reject) => {
      S.waiters.set(id, { resolve, reject });
      S.ws.send(JSON.stringify(Object.assign({ type, id }, body)));
    });
  }
  return fetch("/api/" + type, { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body) })
    .then(async (r) => { const j = await r.json(); if (!r.ok) throw new Error(j.error); return j; });
}

// Latest-wins queries: one in flight; a move during it queues one more.
// The latency is measured from the move that asked for the query (for a
// queued one, the first move while the previous was in flight) to the redrawn band.
function requestQuery(since) {
  if (!S.model) return;
  const asked = since === undefined ? performance.now() : since;
  if (S.inflight) { if (!S.pending) { S.pending = true; S.pendingSince = asked; } return; }
  const t0 = asked;
  const env = S.env.slice();
  S.inflight = call("query", { model: S.model.name, env, samples: $("showsamples").checked ? 5 : 0 })
    .then((d) => {
      S.dist = d; S.distEnv = env;
      draw();
      const ms = performance.now() - t0;
      S.latencies.push(ms); if (S.latencies.length > 200) S.latencies.shift();
      S.queries++;
      $("latency").textContent = ms.toFixed(1) + " ms (median " + median(S.latencies).toFixed(1) + " ms, server " + (d.micros / 1000).toFixed(2) + " ms)";
      publish();
    })
    .catch((e) => { $("latency").textContent = "error: " + e.message; })
    .finally(() => { S.inflight = null; if (S.pending) { S.pending = false; requestQuery(S.pendingSince); } });
}
const median = (a) => { if (!a.length) return NaN; const s = a.slice().sort((x, y) => x - y); return s[Math.floor(s.length / 2)]; };

// ------------------------------------------------------------- drawing
function draw() {
  const t0 = performance.now();
  drawAll();
  S.drawMs = performance.now() - t0;
}
function drawAll() {
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  if (!S.model) return;
  V.scene(S.env);
  const d = S.dist;
  const [ix, iy] = dofIndex(S.model);
  S.altDrawn = 0; S.activeMode = null;
  if (d) {
    // Every mode, best first: the drawn one (the best; in Teleoperate the one the
    // guide follows) in orange with its samples, the others faint and dashed.
    const modes = d.modes && d.modes.length ? d.modes : [{ name: d.mode || "single", mean: d.mean, std: d.std, solved: null, cost: null }];
    const T = S.tele;
    const active = S.view === "teleoperate" && T.mode && modes.some((m) => m.name === T.mode) ? T.mode : modes[0].name;
    S.activeMode = active;
    const alts = modes.filter((m) => m.name !== active), act = modes.find((m) => m.name === active);
    alts.forEach((m) => band(m.mean, m.std, ix, iy, "rgba(100,100,110,0.10)"));
    alts.forEach((m) => {
      polyline(m.mean.map((p) => [p[ix], p[iy]]), "rgba(80,80,90,0.55)", 1.2, [6, 4]);
      S.altDrawn++;
    });
    band(act.mean, act.std, ix, iy, "rgba(232,163,61,0.30)");
    if ($("showsamples").checked && act === modes[0]) d.samples.forEach((tr) => polyline(tr.map((p) => [p[ix], p[iy]]), "rgba(80,80,200,0.35)", 1));
    polyline(act.mean.map((p) => [p[ix], p[iy]]), "#d0641b", 2.5);
    if (modes.length > 1) {
      alts.forEach((m) => modeLabel(m.mean, ix, iy, m.name + " (" + scoreText(m) + ")", "#555"));
      modeLabel(act.mean, ix, iy, act.name + " (" + scoreText(act) + ")", "#b0500f");
    }
  }
  showModes();
  if (S.view === "demonstrate") {
    S.demos.forEach((dm) => polyline(dm, "#1f5fbf", 2));
    if (S.drawing) polyline(S.drawing, "#4a90e2", 2);
  }
  if (S.view === "teleoperate") drawTele();
  S.handles = V.handles.filter((h) => h.ix >= 0).map((h) => Object.assign({}, h, { p: [S.env[h.ix], S.env[h.iy]] }));
  if (S.view !== "teleoperate") S.handles.forEach((h) => ring(h.p, 10, h.color));
}

// The modes' legend under the canvas (text nodes: mode names come from the model file).
function showModes() {
  const box = $("modes"), d = S.dist;
  box.textContent = "";
  if (!d || !d.modes || d.modes.length < 2) return;
  d.modes.forEach((m, k) => {
    const line = document.createElement("div");
    const drawn = m.name === S.activeMode;
    line.className = drawn ? "mode drawn" : "mode";
    line.textContent = (drawn ? "━ " : "┄ ") + m.name + ": " + scoreText(m) +
      (k === 0 ? " (best)" : "") + (drawn ? (S.view === "teleoperate" && S.tele.mode ? " (guiding)" : " (drawn)") : "");
    box.appendChild(line);
  });
}

function drawTele() {
  const T = S.tele;
  polyline(T.path, "#1f5fbf", 2);
  if (T.master) {
    const [x, y] = toPx(T.master);
    ctx.strokeStyle = "#333"; ctx.lineWidth = 1.5; ctx.beginPath();
    ctx.moveTo(x - 8, y); ctx.lineTo(x + 8, y); ctx.moveTo(x, y - 8); ctx.lineTo(x, y + 8); ctx.stroke();
  }
  if (T.slave) {
    const inside = V.collide(T.slave, S.env);
    dot(T.slave, 7, inside ? "#d22" : "#1f5fbf");
    if (T.guide && T.force) {
      const f = T.force, s = 0.03 * (V.bounds ? V.bounds[1] - V.bounds[0] : 1);
      const [x0, y0] = toPx(T.slave), [x1, y1] = toPx([T.slave[0] + f[0] * s, T.slave[1] + f[1] * s]);
      ctx.strokeStyle = "#c0392b"; ctx.lineWidth = 2; ctx.beginPath(); ctx.moveTo(x0, y0); ctx.lineTo(x1, y1); ctx.stroke();
      const a = Math.atan2(y1 - y0, x1 - x0);
      ctx.beginPath(); ctx.moveTo(x1, y1);
      ctx.lineTo(x1 - 8 * Math.cos(a - 0.4), y1 - 8 * Math.sin(a - 0.4));
      ctx.lineTo(x1 - 8 * Math.cos(a + 0.4), y1 - 8 * Math.sin(a + 0.4)); ctx.fillStyle = "#c0392b"; ctx.fill();
    }
  }
}

// The state for tests and scripts.
function publish() {
  const r4 = (v) => Math.round(v * 1e4) / 1e4;
  const d = S.dist, [ix, iy] = S.model ? dofIndex(S.model) : [0, 1];
  const T = S.tele;
  const st = {
    view: S.view, model: S.model && S.model.name, task: S.model && S.model.task, env: S.env,
    dist_env: S.distEnv || null,
    mean: d ? d.mean.map((p) => [r4(p[ix]), r4(p[iy])]) : [],
    band: d ? d.std.map((s) => [r4(2 * s[ix]), r4(2 * s[iy])]) : [],
    samples: d ? d.samples.length : 0,
    // Every mode of the distribution (best first), the one drawn in orange and the
    // number drawn faintly as alternatives.
    modes: d && d.modes ? d.modes.map((m) => ({ name: m.name, solved: m.solved, cost: m.cost,
      mean: m.mean.map((p) => [r4(p[ix]), r4(p[iy])]) })) : [],
    active_mode: S.activeMode, alternatives_drawn: S.altDrawn,
    handles: S.handles.map((h) => ({ name: h.name, x: h.p[0], y: h.p[1], px: toPx(h.p) })),
    latency_ms: S.latencies.length ? S.latencies[S.latencies.length - 1] : null,
    latency_median_ms: S.latencies.length ? median(S.latencies) : null,
    latencies_ms: S.latencies.slice(-50), queries: S.queries, draw_ms: S.drawMs,
    demos: S.demos.length, saved: S.saved, job: S.job, curve: S.curve,
    tele: { running: T.running, done: T.done, guide: T.guide, collisions: T.collisions, steps: T.steps,
            time: r4(T.t), path: T.path.map((p) => [r4(p[0]), r4(p[1])]), result: T.result,
            stiffness: T.stiffness, force: T.force, mode: T.mode, mode_switches: T.switches },
  };
  $("state").textContent = JSON.stringify(st);
}

// ------------------------------------------------------------- interaction
function nearestHandle(p) {
  const s = scale();
  let best = null, bd = 18;
  S.handles.forEach((h) => {
    const d = Math.hypot(h.p[0] - p[0], h.p[1] - p[1]) * s;
    if (d < bd) { bd = d; best = h; }
  });
  return best;
}
canvas.addEventListener("pointerdown", (ev) => {
  const p = eventWorld(ev);
  canvas.setPointerCapture && canvas.setPointerCapture(ev.pointerId);
  if (S.view === "teleoperate") { S.tele.master = p; return; }
  const h = nearestHandle(p);
  if (h) { S.drag = h; return; }
  if (S.view === "demonstrate") { S.drawing = [p]; draw(); }
});
canvas.addEventListener("pointermove", (ev) => {
  const p = eventWorld(ev);
  if (S.view === "teleoperate") { S.tele.master = p; if (!S.tele.running) draw(); return; }
  if (S.drag) {
    S.env[S.drag.ix] = p[0]; S.env[S.drag.iy] = p[1];
    syncInputs(); requestQuery(); return;
  }
  if (S.drawing) { S.drawing.push(p); draw(); }
});
canvas.addEventListener("pointerup", () => {
  if (S.drag) { S.drag = null; requestQuery(); return; }
  if (S.drawing) {
    if (S.drawing.length >= 2) S.demos.push(S.drawing);
    S.drawing = null; $("democount").textContent = S.demos.length; draw(); publish();
  }
});

function syncInputs() {
  S.model.env_names.forEach((n, i) => { const el = $("env-" + i); if (el) el.value = (+S.env[i]).toFixed(3); });
}
function buildInputs() {
  const box = $("envinputs");
  box.innerHTML = "";
  S.model.env_names.forEach((n, i) => {
    const l = document.createElement("label");
    const r = S.model.env_ranges[i];
    l.textContent = n + (r ? " [" + r[0] + ", " + r[1] + "] " : " ");
    const inp = document.createElement("input");
    inp.type = "number"; inp.step = "any"; inp.id = "env-" + i; inp.value = S.env[i];
    inp.addEventListener("change", () => { const v = parseFloat(inp.value); if (isFinite(v)) { S.env[i] = v; newEnv(); } });
    l.appendChild(inp); box.appendChild(l);
  });
}
function defaultEnv(m) {
  if (params.get("env")) {
    const e = params.get("env").split(",").map(Number);
    if (e.length === m.env_names.length && e.every(isFinite)) return e;
  }
  if (m.task === "particle" && m.env_names.length === 4) return [5, 7, 8.5, 3];
  if (m.task === "arm" && m.env_names.length === 4) return [0.55, 0.0, 0.6, 0.25];
  return m.env_ranges.length ? m.env_ranges.map((r) => (r[0] + r[1]) / 2) : m.env_names.map(() => 0);
}
function randomEnv() {
  S.env = S.model.env_ranges.map((r) => r[0] + Math.random() * (r[1] - r[0]));
  if (S.model.task === "particle") {
    const ixc = envIndex(S.model, ["xc"]), ixg = envIndex(S.model, ["xg"]);
    if (ixc >= 0 && ixg >= 0) S.env[ixg] = Math.min(10, Math.max(S.env[ixg], S.env[ixc] + 1.5));
  }
  newEnv();
}
function newEnv() { S.demos = []; $("democount").textContent = "0"; syncInputs(); stopTele(); requestQuery(); }

function selectModel(name) {
  S.model = S.models.find((m) => m.name === name) || S.models[0];
  if (!S.model) return;
  V = viewOf(S.model);
  S.env = defaultEnv(S.model);
  S.dist = null;
  buildInputs();
  $("legend").textContent = S.model.name + ": task " + S.model.task + ", " + S.model.environments +
    " environments, " + S.model.dofs + " DoFs, " + S.model.steps + " steps. Orange: mean and ±2σ band (the best mode); blue: samples; grey dashed: the other modes.";
  requestQuery();
}
async function reloadModels() {
  const r = await fetch("/api/models");
  S.models = await r.json();
  const sel = $("model"), cur = S.model && S.model.name;
  sel.innerHTML = "";
  S.models.forEach((m) => { const o = document.createElement("option"); o.value = m.name; o.textContent = m.name + " (" + m.task + ")"; sel.appendChild(o); });
  const keep = cur && S.models.some((m) => m.name === cur) ? cur : params.get("model") || (S.models[0] && S.models[0].name);
  sel.value = keep;
  if (cur === keep && S.model) {
    const env = S.env;
    S.model = S.models.find((m) => m.name === keep); V = viewOf(S.model); S.env = env; requestQuery();
  } else selectModel(keep);
}
$("model").addEventListener("change", (ev) => selectModel(ev.target.value));
$("random").addEventListener("click", randomEnv);
$("showsamples").addEventListener("change", requestQuery);

function setView(v) {
  S.view = v;
  document.querySelectorAll(".tab").forEach((b) => b.classList.toggle("active", b.dataset.view === v));
  document.querySelectorAll(".panel").forEach((p) => { p.hidden = p.dataset.panel !== v; });
  if (v !== "teleoperate") stopTele();
  draw(); publish();
}
document.querySelectorAll(".tab").forEach((b) => b.addEventListener("click", () => setView(b.dataset.view)));

// ------------------------------------------------------------- demonstrate
$("undo").addEventListener("click", () => { S.demos.pop(); $("democount").textContent = S.demos.length; draw(); publish(); });
$("save").addEventListener("click", async () => {
  if (S.demos.length < 2) { $("savemsg").textContent = "draw at least two demonstrations (three recommended)"; return; }
  const [ix, iy] = dofIndex(S.model), d = S.model.dofs;
  const demos = S.demos.map((dm) => dm.map((p) => { const q = new Array(d).fill(0); q[ix] = p[0]; q[iy] = p[1]; return q; }));
  try {
    const r = await fetch("/api/demos", { method: "POST", headers: { "Content-Type": "application/json" },
      body: JSON.stringify({ model: S.model.name, env: S.env, demos }) });
    const j = await r.json();
    if (!r.ok) throw new Error(j.error);
    S.saved = j; S.demos = []; $("democount").textContent = "0";
    $("savemsg").textContent = "saved: " + j.dataset + " now has " + j.demos + " demonstrations in " + j.environments + " environments";
  } catch (e) { $("savemsg").textContent = "error: " + e.message; }
  draw(); publish();
});
$("train").addEventListener("click", async () => {
  const iterations = parseInt($("iterations").value, 10);
  try {
    const r = await fetch("/api/train", { method: "POST", headers: { "Content-Type": "application/json" },
      body: JSON.stringify({ task: S.model.task, dataset: S.model.name, iterations, model: S.model.name }) });
    const j = await r.json();
    if (!r.ok) throw new Error(j.error);
    S.job = { job: j.job, state: "running", done: 0, total: iterations }; S.curve = [];
    $("trainmsg").textContent = "job " + j.job + " started";
  } catch (e) { $("trainmsg").textContent = "error: " + e.message; }
  publish();
});
function onJob(msg) {
  S.job = msg;
  if (msg.success_rate !== undefined) S.curve.push([msg.done, msg.success_rate]);
  $("trainmsg").textContent = msg.state === "done"
    ? "done: " + msg.environments + " environments, held-out success " + (100 * msg.held_out_success).toFixed(0) + " %; model " + msg.model + " replaced"
    : msg.state === "failed" ? "failed: " + msg.error
    : "running: " + msg.done + "/" + msg.total + (msg.solved !== undefined ? ", " + msg.solved + " solved" : "");
  drawCurve(); publish();
}
function drawCurve() {
  const c = $("curve"), g = c.getContext("2d");
  g.clearRect(0, 0, c.width, c.height);
  g.strokeStyle = "#ccc"; g.strokeRect(30, 10, c.width - 40, c.height - 30);
  g.fillStyle = "#666"; g.font = "10px sans-serif";
  g.fillText("1", 18, 14); g.fillText("0", 18, c.height - 20); g.fillText("success rate of the loop", 40, c.height - 6);
  const total = S.job ? S.job.total : 1;
  g.strokeStyle = "#d0641b"; g.lineWidth = 2; g.beginPath();
  S.curve.forEach(([x, y], i) => {
    const px = 30 + (x / total) * (c.width - 40), py = c.height - 20 - y * (c.height - 30);
    i ? g.lineTo(px, py) : g.moveTo(px, py);
  });
  g.stroke();
}

// ------------------------------------------------------------- teleoperate
// The slave is a first-order (overdamped) point pulled by a spring towards the
// master (the mouse) plus the guide's force: dx/dt = kc (master - x) + F. Across the
// mean (the force's direction) the guide is a spring of the stiffness k the server
// reports; that component of the step is implicit, / (1 + dt (kc + k)), so the step
// stays stable for the arm's stiff guides (k up to 1600: explicit needs dt k < 2).
const KC = 5.0, DT = 0.02;
$("guideon").addEventListener("change", () => { S.tele.guide = $("guideon").checked; publish(); });
$("start").addEventListener("click", startTele);
$("stop").addEventListener("click", () => finishTele("stopped"));
function startTele() {
  stopTele();
  const T = S.tele, s = V.start(S.env) || (S.dist ? S.dist.mean[0].slice(0, 2) : [0, 0]);
  Object.assign(T, { running: true, done: false, slave: s.slice(), master: T.master || s.slice(), path: [s.slice()],
    collisions: 0, inside: false, t: 0, steps: 0, phase: null, force: [0, 0], stiffness: [],
    guide: $("guideon").checked, awaiting: false, result: null, fresh: true, mode: null, switches: 0 });
  $("telemsg").textContent = "running";
  T.timer = setInterval(teleTick, DT * 1000);
  publish();
}
function stopTele() { const T = S.tele; if (T.timer) clearInterval(T.timer); T.timer = null; T.running = false; }
function finishTele(why) {
  const T = S.tele; if (!T.running) return;
  stopTele(); T.done = true;
  T.result = { reason: why, collisions: T.collisions, time: Math.round(T.t * 100) / 100, guide: T.guide, mode: T.mode };
  $("telemsg").textContent = why + ": " + T.collisions + " collision(s), " + T.t.toFixed(2) + " s, guide " + (T.guide ? "on" + (T.mode ? " (mode " + T.mode + ")" : "") : "off");
  draw(); publish();
}
async function teleTick() {
  const T = S.tele;
  if (!T.running || T.awaiting) return;
  let f = [0, 0];
  if (T.guide) {
    T.awaiting = true;
    try {
      // The slave is where the force acts; the mouse (the master) chooses the mode.
      const p = Math.min(3, S.model.dofs);
      const g = await call("guide", { model: S.model.name, env: S.env, pos: T.slave.slice(0, p),
        master: T.master.slice(0, p), prev_phase: T.phase, session: S.session, reset: T.fresh });
      f = g.force; T.phase = g.phase; T.stiffness = g.stiffness; T.fresh = false;
      if (g.mode !== T.mode) { T.mode = g.mode; T.switches = g.mode_switches; draw(); }
    } catch (e) { $("telemsg").textContent = "guide error: " + e.message; }
    T.awaiting = false;
    if (!T.running) return;
  }
  T.force = f;
  const m = T.master;
  const v = [KC * (m[0] - T.slave[0]) + f[0], KC * (m[1] - T.slave[1]) + f[1]];
  const fl = Math.hypot(f[0], f[1]), k = T.guide && T.stiffness.length ? Math.max(...T.stiffness) : 0;
  if (fl > 0 && k > 0) {
    const n = [f[0] / fl, f[1] / fl], vn = v[0] * n[0] + v[1] * n[1];
    const c = vn / (1 + DT * (KC + k)) - vn;
    v[0] += c * n[0]; v[1] += c * n[1];
  }
  T.slave = [T.slave[0] + DT * v[0], T.slave[1] + DT * v[1]];
  T.t += DT; T.steps++;
  T.path.push(T.slave.slice());
  const inside = V.collide(T.slave, S.env);
  if (inside && !T.inside) T.collisions++;
  T.inside = inside;
  const goal = V.goal(S.env);
  if (goal && Math.hypot(T.slave[0] - goal[0], T.slave[1] - goal[1]) < V.goalRadius) { finishTele("goal reached"); return; }
  $("telemsg").textContent = "running: " + T.t.toFixed(1) + " s, " + T.collisions + " collision(s)" +
    (T.guide && T.mode ? ", mode " + T.mode : "") +
    (T.guide && T.stiffness.length ? ", stiffness " + T.stiffness.map((k) => k.toFixed(1)).join(", ") : "");
  draw(); publish();
}

// ------------------------------------------------------------- start
window.wb = { S, toPx, fromPx, publish, setView };
reloadModels().then(() => { setView(S.view); connect(); });
