// dom dashboard: receives the rig's state from /events (Server-Sent Events) and draws it.
// Plain JavaScript, no dependencies. window.domState tells what was drawn (for tests).
"use strict";

const MAX_SAMPLES = 20000;
const MAX_TRAIL = 3000;

const st = {
  rig: null, scene: null, plan: null, status: null, perception: null, observation: null,
  ee_path: null, services: [], rejected: 0, series: [], eeTrail: {}, sigmaTrail: {}, messages: 0,
};

window.domState = {
  connected: false, updates: 0, renders: 0, rig: null, services: [], phase: null,
  activation: [false, false, false], sigmaEeActive: false, t: null,
  eePathsSeen: 0, eePathPointsDrawnMax: 0,
  drawn: { obstacles: 0, passages: 0, paths: 0, pivotPathPoints: 0, contourPoints: 0,
           feedback: 0, targets: 0, ee: 0, clearances: 0, eeTrailPoints: 0, eePathPoints: 0 },
  plots: { tracking: 0, target: 0, doObstacle: 0, eeObstacle: 0, width: 0 },
};

const $ = (id) => document.getElementById(id);
const fmt = (v, d = 1) => (v === null || v === undefined || !isFinite(v)) ? "—" : Number(v).toFixed(d);

function merge(d) {
  for (const k of ["rig", "scene", "plan", "perception", "services", "rejected", "messages", "ee_path"]) {
    if (k in d) st[k] = d[k];
  }
  if ("ee_path" in d && d.ee_path.paths.length) window.domState.eePathsSeen++;
  if ("status" in d) st.status = d.status;
  if ("observation" in d) {
    st.observation = d.observation;
    const sigma = st.status && st.status.phase === "ee_path";
    for (const e of d.observation.ee || []) {
      const trail = (st.eeTrail[e.arm] = st.eeTrail[e.arm] || []);
      trail.push(e.px);
      if (trail.length > MAX_TRAIL) trail.shift();
      if (sigma) {
        const s = (st.sigmaTrail[e.arm] = st.sigmaTrail[e.arm] || []);
        s.push(e.px);
        if (s.length > MAX_TRAIL) s.shift();
      }
    }
  }
  if (d.series) {
    for (const p of d.series) st.series.push(p);
    if (st.series.length > MAX_SAMPLES) st.series.splice(0, st.series.length - MAX_SAMPLES);
  }
}

let pending = false;
function schedule() {
  if (!pending) {
    pending = true;
    requestAnimationFrame(() => { pending = false; render(); });
  }
}

function connect() {
  const es = new EventSource("/events");
  es.addEventListener("open", () => { window.domState.connected = true; header(); });
  es.addEventListener("error", () => { window.domState.connected = false; header(); });
  es.addEventListener("update", (ev) => {
    try {
      merge(JSON.parse(ev.data));
      window.domState.updates += 1;
      schedule();
    } catch (e) {
      console.error("bad update", e);
    }
  });
}

// ---- header, side panel -----------------------------------------------------------------

function header() {
  const ds = window.domState;
  $("rig").textContent = "rig " + (st.rig || "—");
  const c = $("conn");
  c.textContent = ds.connected ? "live" : "disconnected";
  c.className = "chip " + (ds.connected ? "on" : "off");
  const s = st.status;
  const phase = s ? s.phase : "idle";
  $("phase").textContent = phase.replace("_", " ");
  $("phase").className = "chip phase " + phase;
  const a = s ? s.activation : [false, false, false];
  ["a1", "a2", "a3"].forEach((id, i) => $(id).className = "bit" + (a[i] ? " on" : ""));
  $("sigma").className = "chip sigma" + (phase === "ee_path" ? "" : " hidden");
  $("clock").textContent = "t = " + (s ? fmt(s.t, 2) + " s" : "—");
  ds.rig = st.rig; ds.phase = s ? s.phase : null; ds.activation = a.slice();
  ds.sigmaEeActive = phase === "ee_path"; ds.t = s ? s.t : null;
}

function side() {
  const ul = $("services");
  ul.innerHTML = "";
  if (!st.services.length) {
    const li = document.createElement("li"); li.className = "dim"; li.textContent = "none yet"; ul.appendChild(li);
  }
  for (const name of st.services) {
    const li = document.createElement("li"); li.textContent = name; ul.appendChild(li);
  }
  window.domState.services = st.services.slice();
  const s = st.status;
  if (s) {
    $("s-controller").textContent = s.controller;
    $("s-frame").textContent = s.frame;
    $("s-feature").textContent = fmt(s.feature_error);
    $("s-pivot").textContent = fmt(s.pivot_error_px) + " px";
    $("s-tracking").textContent = fmt(s.tracking_error_px) + " px";
    $("s-tau").textContent = fmt(s.tau_pivot, 3);
    $("s-width").textContent = fmt(s.local_path_width_px) + " px";
    $("s-risky").textContent = s.in_risky_segment ? "yes" : "no";
    $("s-stuck").textContent = s.stuck_events;
    $("s-relaxed").textContent = fmt(s.relaxed_s, 2) + " s";
    $("s-message").textContent = s.message || "";
  }
  const oc = st.perception && st.perception.object_clearance;
  $("s-do").textContent = oc ? fmt(oc.distance_px) + " px (" + oc.obstacle + ")" : "—";
  const p = st.plan;
  $("s-plan").textContent = p ? p.method + (p.feasible ? "" : ", infeasible") +
    (p.strong_homotopic_like ? ", SHL" : "") : "—";
  $("s-rejected").textContent = st.rejected || 0;
}

// ---- the scene --------------------------------------------------------------------------

function sceneView(cv) {
  const W = st.scene ? st.scene.width : 640, H = st.scene ? st.scene.height : 480;
  const want = Math.round(cv.width * H / W);
  if (cv.height !== want) cv.height = want;
  const k = Math.min(cv.width / W, cv.height / H);
  return { k, X: (p) => p[0] * k, Y: (p) => p[1] * k };
}

function polyline(g, v, pts, close) {
  if (!pts || pts.length === 0) return 0;
  g.beginPath();
  g.moveTo(v.X(pts[0]), v.Y(pts[0]));
  for (let i = 1; i < pts.length; i++) g.lineTo(v.X(pts[i]), v.Y(pts[i]));
  if (close) g.closePath();
  return pts.length;
}

function dot(g, v, p, r, fill, stroke) {
  g.beginPath();
  g.arc(v.X(p), v.Y(p), r, 0, 2 * Math.PI);
  if (fill) { g.fillStyle = fill; g.fill(); }
  if (stroke) { g.strokeStyle = stroke; g.lineWidth = 2; g.stroke(); }
}

function label(g, v, p, text, color) {
  g.fillStyle = color || "#1d2430";
  g.font = "12px system-ui, sans-serif";
  g.fillText(text, v.X(p) + 6, v.Y(p) - 6);
}

function drawScene() {
  const cv = $("scene"), g = cv.getContext("2d");
  const v = sceneView(cv);
  const drawn = { obstacles: 0, passages: 0, paths: 0, pivotPathPoints: 0, contourPoints: 0,
                  feedback: 0, targets: 0, ee: 0, clearances: 0, eeTrailPoints: 0, eePathPoints: 0 };
  g.clearRect(0, 0, cv.width, cv.height);
  g.fillStyle = "#fbfbfc"; g.fillRect(0, 0, cv.width, cv.height);
  g.lineJoin = "round"; g.lineCap = "round";
  if (st.scene) {
    for (const o of st.scene.obstacles) {
      polyline(g, v, o.polygon, true);
      g.fillStyle = "#5a6070"; g.fill();
      drawn.obstacles++;
      const c = o.polygon.reduce((a, p) => [a[0] + p[0] / o.polygon.length, a[1] + p[1] / o.polygon.length], [0, 0]);
      g.fillStyle = "#fff"; g.font = "12px system-ui, sans-serif"; g.textAlign = "center";
      g.fillText(o.name, v.X(c), v.Y(c) + 4); g.textAlign = "start";
    }
  }
  const p = st.plan;
  if (p) {
    g.strokeStyle = "#b9bec8"; g.lineWidth = 1;
    for (const q of p.passages) {
      polyline(g, v, [q.segment.a, q.segment.b], false); g.stroke(); drawn.passages++;
    }
    for (const pp of p.path_set.paths) {
      if (pp.point === p.path_set.pivot) continue;
      g.strokeStyle = "#3a73e6"; g.lineWidth = 1.6; g.setLineDash([]);
      polyline(g, v, pp.path, false); g.stroke(); drawn.paths++;
    }
    const piv = p.path_set.paths.find((pp) => pp.point === p.path_set.pivot);
    if (piv) {
      g.strokeStyle = "#1a9c41"; g.lineWidth = 3;
      drawn.pivotPathPoints = polyline(g, v, piv.path, false); g.stroke(); drawn.paths++;
    }
    p.ids.forEach((id, i) => {
      if (p.s0[i]) dot(g, v, p.s0[i], 4, null, "#9aa1ad");
      if (p.sd[i]) { dot(g, v, p.sd[i], 6, null, "#1a9c41"); label(g, v, p.sd[i], id + "*", "#1a9c41"); drawn.targets++; }
    });
  }
  const o = st.observation;
  if (o && o.contour.length) {
    drawn.contourPoints = polyline(g, v, o.contour, true);
    g.fillStyle = "rgba(242,140,26,0.30)"; g.fill();
    g.strokeStyle = "#f28c1a"; g.lineWidth = 2; g.stroke();
  }
  g.setLineDash([4, 4]); g.lineWidth = 1.5;
  for (const arm in st.eeTrail) {
    g.strokeStyle = "rgba(140,51,191,0.25)";
    polyline(g, v, st.eeTrail[arm], false); g.stroke();
  }
  g.lineWidth = 2.5;
  for (const arm in st.sigmaTrail) {
    g.strokeStyle = "#8c33bf";
    drawn.eeTrailPoints += polyline(g, v, st.sigmaTrail[arm], false); g.stroke();
  }
  // σ_EE as planned (regulation/ee_path), while it is tracked
  const ep = st.ee_path;
  if (ep && ep.paths.length && st.status && st.status.phase === "ee_path") {
    g.setLineDash([8, 4]); g.lineWidth = 2; g.strokeStyle = "#5b1f82";
    for (const a of ep.paths) {
      drawn.eePathPoints += polyline(g, v, a.path, false); g.stroke();
      const end = a.path[a.path.length - 1];
      dot(g, v, end, 5, null, "#5b1f82"); label(g, v, end, "σ_EE " + a.arm, "#5b1f82");
    }
  }
  g.setLineDash([]);
  const pc = st.perception;
  if (pc) {
    g.strokeStyle = "#e01a1a"; g.lineWidth = 1.5; g.setLineDash([2, 3]);
    if (pc.object_clearance) {
      polyline(g, v, [pc.object_clearance.on_object, pc.object_clearance.on_obstacle], false); g.stroke(); drawn.clearances++;
    }
    for (const e of pc.ee) { polyline(g, v, [e.at, e.on_obstacle], false); g.stroke(); drawn.clearances++; }
    g.setLineDash([]);
  }
  if (o) {
    for (const f of o.feedback) {
      if (!f.px) continue;
      dot(g, v, f.px, 5, "#d92626"); label(g, v, f.px, f.id); drawn.feedback++;
    }
    for (const e of o.ee) {
      g.fillStyle = "#8c33bf";
      g.fillRect(v.X(e.px) - 6, v.Y(e.px) - 6, 12, 12);
      label(g, v, e.px, e.arm, "#8c33bf"); drawn.ee++;
    }
  } else if (pc) {
    for (const f of pc.points) { dot(g, v, f.at, 5, "#d92626"); label(g, v, f.at, f.id); drawn.feedback++; }
  }
  if (!st.scene) {
    g.fillStyle = "#7a8394"; g.font = "16px system-ui, sans-serif";
    g.fillText("waiting for the scene (plant/scene)…", 20, 30);
  }
  window.domState.drawn = drawn;
  window.domState.eePathPointsDrawnMax = Math.max(window.domState.eePathPointsDrawnMax, drawn.eePathPoints);
}

// ---- plots ------------------------------------------------------------------------------

// One plot: `get` gives a sample's value (or an array of getters, one line each, with
// `color` an array of colours); `shade` marks samples with a band.
function plot(id, get, color, shade) {
  const cv = $(id), g = cv.getContext("2d");
  const W = cv.width, H = cv.height, L = 44, R = 8, T = 8, B = 20;
  const gets = Array.isArray(get) ? get : [get];
  const colors = Array.isArray(color) ? color : [color];
  g.clearRect(0, 0, W, H);
  const lines = gets.map((f) => {
    const pts = [];
    for (const s of st.series) {
      const y = f(s);
      if (y !== null && y !== undefined && isFinite(y)) pts.push([s.t, y, s]);
    }
    return pts;
  });
  g.strokeStyle = "#e2e5ea"; g.lineWidth = 1; g.strokeRect(L, T, W - L - R, H - T - B);
  if (!st.series.length) return 0;
  const t0 = st.series[0].t, t1 = Math.max(st.series[st.series.length - 1].t, t0 + 1e-3);
  let ymax = 0;
  for (const pts of lines) for (const p of pts) ymax = Math.max(ymax, p[1]);
  ymax = ymax > 0 ? ymax * 1.1 : 1;
  const X = (t) => L + (t - t0) / (t1 - t0) * (W - L - R);
  const Y = (y) => T + (1 - Math.min(y, ymax) / ymax) * (H - T - B);
  if (shade) {
    g.fillStyle = "rgba(247,201,72,0.28)";
    for (let i = 0; i + 1 < st.series.length; i++) {
      const s = st.series[i];
      if (shade(s)) g.fillRect(X(s.t), T, Math.max(1, X(st.series[i + 1].t) - X(s.t)), H - T - B);
    }
  }
  g.fillStyle = "#7a8394"; g.font = "11px system-ui, sans-serif";
  g.textAlign = "right";
  g.fillText(fmt(ymax, ymax < 10 ? 2 : 0), L - 4, T + 9);
  g.fillText("0", L - 4, H - B);
  g.textAlign = "start"; g.fillText(fmt(t0, 1) + " s", L, H - 5);
  g.textAlign = "right"; g.fillText(fmt(t1, 1) + " s", W - R, H - 5); g.textAlign = "start";
  g.lineWidth = 1.6;
  lines.forEach((pts, k) => {
    g.strokeStyle = colors[k % colors.length];
    g.beginPath();
    pts.forEach((p, i) => (i ? g.lineTo(X(p[0]), Y(p[1])) : g.moveTo(X(p[0]), Y(p[1]))));
    g.stroke();
  });
  return lines.reduce((n, pts) => n + pts.length, 0);
}

function drawPlots() {
  const n = window.domState.plots;
  n.tracking = plot("p-tracking", (s) => s.tracking_px, "#3a73e6");
  n.target = plot("p-target", (s) => s.target_err, "#1a9c41");
  n.doObstacle = plot("p-do", (s) => s.do_obstacle_px, "#f28c1a", (s) => s.activation[0]);
  // d(r, E) per grasping arm (the idle arm is not in the series)
  n.eeObstacle = plot("p-ee", [(s) => s.ee_obstacle_px.left, (s) => s.ee_obstacle_px.right],
    ["#8c33bf", "#1a9c9c"]);
  n.width = plot("p-width", (s) => s.width_px, "#5a6070", (s) => s.activation[0]);
}

function render() {
  header();
  side();
  drawScene();
  drawPlots();
  window.domState.renders += 1;
}

render();
connect();
