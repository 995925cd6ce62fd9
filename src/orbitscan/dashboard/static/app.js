// orbitscan dashboard client: WebSocket feed -> camera canvas with overlays, telemetry,
// top view and command history; buttons POST to /api/*. Plain JS, no build step.
"use strict";

const $ = (id) => document.getElementById(id);
const STATE_TEXT = {
  idle: "IDLE", flying: "FLYING", pausing: "PAUSING…", paused: "PAUSED · HOLDING",
  aborting: "ABORT · LANDING", landed: "LANDED", error: "ERROR",
};
const ACTIVE = new Set(["flying", "pausing", "paused", "aborting"]);
const MAX_ROWS = 300;
const PAINTS = (window.orbitscanPaints = []);

const S = {
  status: null, scene: null, path: [], photos: [], rejected: [], frame: null, img: null,
  lastFrameWall: 0, commands: 0, mode: "live", ws: null, lastState: null,
};

// ---------------------------------------------------------------- the session token
// On loopback the page carries it (meta tag); beyond loopback the printed URL does (#token=...),
// kept for this tab in sessionStorage and as a cookie so links and images of run files load.
function meta(name) { const m = document.querySelector(`meta[name="${name}"]`); return m ? m.content : ""; }
const TOKEN = (() => {
  const frag = new URLSearchParams(location.hash.slice(1)).get("token");
  if (frag) { sessionStorage.setItem("orbitscan-token", frag); history.replaceState(null, "", location.pathname + location.search); }
  return meta("orbitscan-token") || frag || sessionStorage.getItem("orbitscan-token") || "";
})();
if (TOKEN && meta("orbitscan-cookie")) {
  document.cookie = `${meta("orbitscan-cookie")}=${TOKEN}; path=/; SameSite=Strict` + (location.protocol === "https:" ? "; Secure" : "");
}
function authHeaders(extra = {}) { return TOKEN ? { "X-Orbitscan-Token": TOKEN, ...extra } : extra; }
async function post(path, body = {}) {
  return fetch(path, {
    method: "POST", headers: authHeaders({ "Content-Type": "application/json" }), body: JSON.stringify(body),
  });
}
async function getJSON(path) {
  const r = await fetch(path, { headers: authHeaders() });
  if (!r.ok) throw new Error((await r.json().catch(() => ({}))).error || r.statusText);
  return r.json();
}

// ---------------------------------------------------------------- helpers
function fmt(v, nd = 1, unit = "") {
  if (v === null || v === undefined || Number.isNaN(v)) return "-";
  return Number(v).toFixed(nd) + (unit ? " " + unit : "");
}
function signed(v, nd = 1, unit = "") {
  if (v === null || v === undefined) return "-";
  return (v >= 0 ? "+" : "") + Number(v).toFixed(nd) + (unit ? " " + unit : "");
}
function toast(msg) {
  const t = $("toast");
  t.textContent = msg; t.hidden = !msg;
  if (msg) setTimeout(() => { if (t.textContent === msg) t.hidden = true; }, 5000);
}

async function act(name) {
  try {
    const r = await post("/api/" + name);
    const body = await r.json();
    if (!r.ok) { toast(body.error || r.statusText); if (body.state) applyStatus(body.state); return; }
    toast("");
    applyStatus(body);
  } catch (e) { toast("server unreachable: " + e); }
}
$("start").onclick = () => act("start");
$("abort").onclick = () => act("abort");
$("pause").onclick = () => {
  const st = S.status ? S.status.state : "idle";
  act(st === "pausing" || st === "paused" ? "resume" : "pause");
};
for (const id of ["ov-lines", "ov-markers", "ov-hud"]) $(id).onchange = drawVideo;
$("show-vel").onchange = (e) => $("commands").classList.toggle("hide-vel", !e.target.checked);

// ---------------------------------------------------------------- status
function applyStatus(st) {
  S.status = st;
  const state = st.state;
  const badge = $("state");
  badge.textContent = STATE_TEXT[state] || state.toUpperCase();
  badge.className = "state state-" + state;
  badge.dataset.state = state;
  $("phase").textContent = st.phase || "-";
  const tel = st.telemetry || {};
  $("clock").textContent = tel.t_s === null || tel.t_s === undefined ? "-" : "T+" + fmt(tel.t_s, 1) + " s";
  $("run").textContent = st.run ? st.run.name : "-";

  $("start").disabled = ACTIVE.has(state);
  $("start").textContent = state === "idle" ? "START" : (ACTIVE.has(state) ? "START" : "NEW FLIGHT");
  const pause = $("pause");
  pause.disabled = !(state === "flying" || state === "pausing" || state === "paused");
  pause.textContent = state === "pausing" || state === "paused" ? "RESUME" : "PAUSE";
  $("abort").disabled = !(state === "flying" || state === "pausing" || state === "paused");

  showChecks(st.checks);
  $("t-height").textContent = fmt(tel.height_m, 2, "m");
  const batt = tel.battery_frac;
  const bt = $("t-battery");
  bt.textContent = batt === undefined || batt === null ? "-" : (100 * batt).toFixed(1) + " %";
  bt.classList.toggle("bad-text", batt !== undefined && batt !== null && batt < 0.25);
  const bb = $("b-battery");
  bb.style.width = batt ? (100 * batt).toFixed(1) + "%" : "0";
  bb.style.background = batt && batt < 0.25 ? "var(--bad)" : (batt && batt < 0.45 ? "var(--warn)" : "var(--ok)");
  const pr = st.progress || {};
  $("t-images").textContent = pr.images_planned ? `${pr.images ?? 0} / ${pr.images_planned}` : "-";
  $("t-round").textContent = pr.levels ? `${fmt(pr.rounds, 2)} / ${pr.levels}` : "-";
  $("b-round").style.width = pr.fraction ? (100 * pr.fraction).toFixed(1) + "%" : "0";
  $("t-heading").textContent = fmt(tel.heading_deg, 1, "°");
  $("t-speed").textContent = fmt(tel.speed_m_s, 2, "m/s");
  $("t-gimbal").textContent = fmt(tel.gimbal_pitch_deg, 1, "°");
  $("t-wind").textContent = fmt(tel.wind_m_s, 1, "m/s");
  const cfg = st.config || {};
  $("t-controller").textContent = `${cfg.controller || "-"}${cfg.realtime ? "" : " (fast)"}`;
  const c = st.counts || {};
  $("t-frames").textContent = c.frames !== undefined ? `${c.frames} / ${c.lost_frames}` : "-";
  $("t-frames").classList.toggle("warn-text", st.phase === "lost");
  $("decision").textContent = st.decision || "-";
  showSummary(st);
  fillSetup(st.config);
  for (const id of ["s-apply", "c-photo", "c-apply"]) $(id).disabled = ACTIVE.has(state);
  showReconstruction(st.reconstruction);
  if (state !== S.lastState && (state === "landed" || state === "error")) loadRuns();
  S.lastState = state;
}

function showSummary(st) {
  const box = $("summary");
  const done = st.state === "landed" || st.state === "error";
  box.hidden = !done;
  if (!done) return;
  const s = st.summary || {};
  const out = $("outcome");
  out.textContent = (st.outcome || "").toUpperCase();
  out.className = "mono " + (st.outcome === "completed" ? "" : "warn-text");
  const rows = [
    ["land reason", s.land_reason || st.error || "-"],
    ["images", s.images],
    ["rounds", s.rounds],
    ["flight time", fmt(s.duration_s, 0, "s")],
    ["radial error RMS", fmt(s.radial_error_rms_pct, 2, "%")],
    ["heading error RMS", fmt(s.heading_error_rms_deg, 2, "°")],
    ["corrections", s.corrections],
    ["markers lost", s.markers_lost_events],
    ["landed", s.landed === undefined ? "-" : (s.landed ? "yes" : "NO")],
  ];
  const dl = $("summary-list");
  dl.replaceChildren();
  for (const [k, v] of rows) {
    const dt = document.createElement("dt"); dt.textContent = k;
    const dd = document.createElement("dd"); dd.textContent = v === undefined || v === null ? "-" : v;
    dl.append(dt, dd);
  }
  const rep = $("report");
  if (st.run && st.run.report) { rep.href = st.run.report; rep.hidden = false; } else rep.hidden = true;
  if (S.mode === "replay" && R.data) showThumbs(R.data.name, R.data.photos, R.data.rejected);
  else if (st.run) showThumbs(st.run.name, S.photos, S.rejected);
}

// ---------------------------------------------------------------- command history
function addCommands(list) {
  const ol = $("commands");
  for (const c of list) {
    const li = document.createElement("li");
    const t = document.createElement("span"); t.className = "t"; t.textContent = "T+" + fmt(c.t_s, 1);
    const l = document.createElement("span"); l.className = "c-" + c.kind; l.textContent = c.label;
    li.dataset.cmd = c.command || "";
    li.append(t, l);
    ol.prepend(li);
    S.commands += 1;
  }
  while (ol.children.length > MAX_ROWS) ol.lastChild.remove();
  $("ncmd").textContent = S.commands;
}

// ---------------------------------------------------------------- camera view
function drawVideo() {
  const cv = $("video");
  const rect = cv.getBoundingClientRect();
  const dpr = window.devicePixelRatio || 1;
  const W = Math.max(1, Math.round(rect.width * dpr)), H = Math.max(1, Math.round(rect.height * dpr));
  if (cv.width !== W || cv.height !== H) { cv.width = W; cv.height = H; }
  const g = cv.getContext("2d");
  g.fillStyle = "#000"; g.fillRect(0, 0, W, H);
  const f = S.frame, img = S.img;
  if (!f) return;
  const s = Math.min(W / f.width, H / f.height);
  const ox = (W - f.width * s) / 2, oy = (H - f.height * s) / 2;
  // a replayed frame before the first photo has no picture: its overlays on black
  if (img) g.drawImage(img, ox, oy, f.width * s, f.height * s);
  const X = (u) => ox + (u + 0.5) * s, Y = (v) => oy + (v + 0.5) * s;
  const px = dpr;
  g.font = `${Math.round(13 * px)}px ui-monospace, "DejaVu Sans Mono", monospace`;
  g.textBaseline = "top";

  if ($("ov-lines").checked) {
    // (a) mid-line v
    g.setLineDash([8 * px, 6 * px]); g.strokeStyle = "#f2cc60"; g.lineWidth = 1.5 * px;
    g.beginPath(); g.moveTo(X(f.cx), oy); g.lineTo(X(f.cx), oy + f.height * s); g.stroke();
    g.setLineDash([]);
    // (b) target row y_T0 (the baseline); before the baseline, the current y_T
    const target = f.y_t0 ?? f.y_t;
    if (target !== null && target !== undefined) {
      g.strokeStyle = "#39d0d8"; g.lineWidth = 2 * px;
      g.beginPath(); g.moveTo(ox, Y(target)); g.lineTo(ox + f.width * s, Y(target)); g.stroke();
      label(g, `y_T0 ${fmt(target, 0)} px`, ox + 6 * px, Y(target) - 18 * px, "#39d0d8");
    }
    // (c) the near segment and its crossing with v
    if (f.segment) {
      const [a, b] = f.segment;
      g.strokeStyle = "#ff3b30"; g.lineWidth = 3 * px;
      g.beginPath(); g.moveTo(X(a[0]), Y(a[1])); g.lineTo(X(b[0]), Y(b[1])); g.stroke();
    }
    if (f.y_t !== null && f.y_t !== undefined) {
      g.strokeStyle = "#ffffff"; g.lineWidth = 2 * px; g.setLineDash([3 * px, 3 * px]);
      g.beginPath(); g.moveTo(X(f.cx) - 26 * px, Y(f.y_t)); g.lineTo(X(f.cx) + 26 * px, Y(f.y_t)); g.stroke();
      g.setLineDash([]);
      const dy = f.y_t0 !== null && f.y_t0 !== undefined ? `  Δ ${signed(f.y_t - f.y_t0, 1)} px` : "";
      label(g, `y_T ${fmt(f.y_t, 1)}${dy}`, X(f.cx) + 30 * px, Y(f.y_t) + 4 * px, "#ffffff");
    }
  }
  if ($("ov-markers").checked) {
    const rej = new Set(f.rejected || []);
    f.markers_uv.forEach((m, i) => {
      const r = Math.max(7 * px, 9 * px);
      g.lineWidth = 2.5 * px;
      g.strokeStyle = rej.has(i) ? "#ff9f0a" : "#ffffff";
      g.beginPath(); g.arc(X(m[0]), Y(m[1]), r, 0, 2 * Math.PI); g.stroke();
      g.fillStyle = g.strokeStyle;
      g.beginPath(); g.arc(X(m[0]), Y(m[1]), 1.8 * px, 0, 2 * Math.PI); g.fill();
    });
  }
  const tg = f.target;  // tracking mode: the detected box and the point the gimbal aims at
  if (tg && $("ov-markers").checked) {
    if (tg.box) {
      const [u0, v0, u1, v1] = tg.box;
      g.strokeStyle = "#3fb950"; g.lineWidth = 2.5 * px;
      g.strokeRect(X(u0), Y(v0), X(u1) - X(u0), Y(v1) - Y(v0));
      label(g, "target", X(u0), Y(v0) - 18 * px, "#3fb950");
    }
    if (tg.predicted_uv && tg.predicted_uv[0] !== null) {
      const [pu, pv] = tg.predicted_uv, r = 10 * px;
      g.strokeStyle = "#39d0d8"; g.lineWidth = 2 * px;
      g.beginPath(); g.moveTo(X(pu) - r, Y(pv)); g.lineTo(X(pu) + r, Y(pv));
      g.moveTo(X(pu), Y(pv) - r); g.lineTo(X(pu), Y(pv) + r); g.stroke();
    }
  }
  if ($("ov-hud").checked) {
    const lines = tg ? [
      `target ${tg.box ? "detected" : "not seen" + (tg.missed ? ": " + tg.missed : "")}`,
      `phase ${tg.phase || "-"}`,
      `speed ${fmt(tg.speed_m_s, 1, "m/s")}`,
      `centre err ${tg.uv && tg.uv[0] !== null ? fmt(100 * Math.hypot(tg.uv[0] - f.cx, tg.uv[1] - f.cy) / f.width, 1, "% w") : "-"}`,
    ] : [
      `alpha ${signed(f.alpha_deg, 2, "°")}`,
      `heading err ${signed(f.heading_error_deg, 2, "°")}`,
      `distance err ${signed(f.distance_error_m, 3, "m")}`,
      `markers ${f.markers_uv.length}`,
    ];
    lines.forEach((t, i) => label(g, t, ox + 8 * px, oy + 8 * px + i * 18 * px, "#e6edf3"));
    label(g, `T+${fmt(f.t_s, 1)} s  #${f.seq}`, ox + f.width * s - 150 * px, oy + 8 * px, "#8b98a8");
    const st = S.status ? S.status.state : "";
    let banner = null, col = "#f2cc60";
    if (f.phase === "lost") { banner = "MARKERS LOST" + (f.failure ? ": " + f.failure : ""); col = "#ff7b72"; }
    if (st === "paused") banner = "PAUSED · HOLDING POSITION";
    if (st === "pausing") banner = "PAUSING…";
    if (st === "aborting") { banner = "ABORT · LANDING"; col = "#ff7b72"; }
    if (st === "landed" || st === "error") { banner = "LAST FRAME BEFORE LANDING"; col = "#79c0ff"; }
    if (S.mode === "replay") { banner = `REPLAY · ${f.photo_name || "no photo yet"}`; col = "#79c0ff"; }
    if (banner) {
      g.font = `bold ${Math.round(18 * px)}px system-ui, sans-serif`;
      const w = g.measureText(banner).width + 24 * px;
      const bx = ox + (f.width * s - w) / 2, by = oy + 8 * px;
      g.fillStyle = "rgba(0,0,0,.7)"; g.fillRect(bx, by, w, 32 * px);
      g.strokeStyle = col; g.lineWidth = 2 * px; g.strokeRect(bx, by, w, 32 * px);
      g.fillStyle = col; g.fillText(banner, bx + 12 * px, by + 7 * px);
    }
  }
}

function label(g, text, x, y, color) {
  const w = g.measureText(text).width;
  const h = parseInt(g.font, 10) + 4;
  g.fillStyle = "rgba(0,0,0,.62)"; g.fillRect(x - 3, y - 2, w + 6, h);
  g.fillStyle = color; g.fillText(text, x, y);
}

// a frame's JPEG arrives as the binary message after its JSON; decoded off the main thread. A
// page that falls behind (a slow device) drops frames instead of queueing them: one decode at a
// time, and of the frames that came meanwhile only the newest.
function queueFrame(f, jpeg) {
  if (S.decoding) { S.nextFrame = [f, jpeg]; return; }
  S.decoding = true;
  showFrame(f, jpeg).finally(() => {
    S.decoding = false;
    const next = S.nextFrame; S.nextFrame = null;
    if (next && S.mode === "live") queueFrame(...next);
  });
}
async function showFrame(f, jpeg) {
  let img;
  try { img = await createImageBitmap(new Blob([jpeg], { type: "image/jpeg" })); } catch (e) { return; }
  if (S.mode !== "live") return;
  {
    if (S.img && S.img.close) S.img.close();
    S.frame = f; S.img = img; S.lastFrameWall = performance.now();
    $("video-empty").hidden = true;
    const cv = $("video");
    cv.dataset.frames = String(Number(cv.dataset.frames) + 1);
    $("t-markers").textContent = String(f.markers_uv.length);
    $("t-markers").classList.toggle("warn-text", f.markers_uv.length < 2);
    $("t-alpha").textContent = `${signed(f.alpha_deg, 1, "°")} / ${fmt(f.y_t, 0)}`;
    drawVideo();
    // frame-to-screen latency (benchmarks/dashboard.py): the next animation frame is the paint
    requestAnimationFrame(() => {
      PAINTS.push({ seq: f.seq, captured_ms: f.captured_ms, sent_ms: f.sent_ms, painted_ms: Date.now() });
      if (PAINTS.length > 5000) PAINTS.splice(0, 1000);
    });
  }
}

// ---------------------------------------------------------------- top view
function drawTop() {
  const cv = $("topview");
  const rect = cv.getBoundingClientRect();
  const dpr = window.devicePixelRatio || 1;
  const W = Math.max(1, Math.round(rect.width * dpr)), H = Math.round(W * 300 / 360);
  if (cv.width !== W || cv.height !== H) { cv.width = W; cv.height = H; }
  const g = cv.getContext("2d");
  g.fillStyle = "#0b0e12"; g.fillRect(0, 0, W, H);
  const sc = S.scene;
  if (!sc) return;
  const pts = [...sc.markers_xy, sc.centre_xy, sc.start_xy, ...S.path.map((p) => [p[0], p[1]])];
  let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
  for (const [x, y] of pts) { x0 = Math.min(x0, x); x1 = Math.max(x1, x); y0 = Math.min(y0, y); y1 = Math.max(y1, y); }
  const pad = 1.0;
  x0 -= pad; x1 += pad; y0 -= pad; y1 += pad;
  const s = Math.min(W / (x1 - x0), H / (y1 - y0));
  const cx = (x0 + x1) / 2, cy = (y0 + y1) / 2;
  const X = (x) => W / 2 + (x - cx) * s, Y = (y) => H / 2 - (y - cy) * s;
  // 1 m grid
  g.strokeStyle = "#161c24"; g.lineWidth = 1;
  for (let gx = Math.floor(x0); gx <= x1; gx++) { g.beginPath(); g.moveTo(X(gx), 0); g.lineTo(X(gx), H); g.stroke(); }
  for (let gy = Math.floor(y0); gy <= y1; gy++) { g.beginPath(); g.moveTo(0, Y(gy)); g.lineTo(W, Y(gy)); g.stroke(); }
  // object
  if (sc.object_radius_m) {
    g.fillStyle = "#3a4350";
    g.beginPath(); g.arc(X(sc.centre_xy[0]), Y(sc.centre_xy[1]), sc.object_radius_m * s, 0, 2 * Math.PI); g.fill();
  }
  // markers
  g.fillStyle = "#ff453a";
  for (const [x, y] of sc.markers_xy) { g.beginPath(); g.arc(X(x), Y(y), 3.5 * dpr, 0, 2 * Math.PI); g.fill(); }
  // start
  g.strokeStyle = "#56d364"; g.lineWidth = 2 * dpr;
  const sx = X(sc.start_xy[0]), sy = Y(sc.start_xy[1]), k = 5 * dpr;
  g.beginPath(); g.moveTo(sx - k, sy - k); g.lineTo(sx + k, sy + k); g.moveTo(sx - k, sy + k); g.lineTo(sx + k, sy - k); g.stroke();
  // path
  if (S.path.length > 1) {
    g.strokeStyle = "#39d0d8"; g.lineWidth = 1.6 * dpr;
    g.beginPath(); g.moveTo(X(S.path[0][0]), Y(S.path[0][1]));
    for (const p of S.path) g.lineTo(X(p[0]), Y(p[1]));
    g.stroke();
  }
  // the tracked car (the filter's ground position, tracking mode)
  const tgt = S.frame && S.frame.target;
  if (tgt && tgt.estimate_xy && tgt.estimate_xy[0] !== null) {
    g.fillStyle = "#3fb950";
    g.fillRect(X(tgt.estimate_xy[0]) - 4 * dpr, Y(tgt.estimate_xy[1]) - 4 * dpr, 8 * dpr, 8 * dpr);
  }
  // photos
  g.fillStyle = "#ffffff";
  for (const p of S.photos) if (p.xy[0] !== null) g.fillRect(X(p.xy[0]) - 2 * dpr, Y(p.xy[1]) - 2 * dpr, 4 * dpr, 4 * dpr);
  // drone with heading
  const last = S.path[S.path.length - 1];
  if (last) {
    const [x, y, yaw] = last;
    const L = 11 * dpr;
    g.fillStyle = "#f2cc60";
    g.beginPath();
    g.moveTo(X(x) + L * Math.cos(yaw), Y(y) - L * Math.sin(yaw));
    g.lineTo(X(x) + 0.6 * L * Math.cos(yaw + 2.5), Y(y) - 0.6 * L * Math.sin(yaw + 2.5));
    g.lineTo(X(x) + 0.6 * L * Math.cos(yaw - 2.5), Y(y) - 0.6 * L * Math.sin(yaw - 2.5));
    g.closePath(); g.fill();
  }
  // north arrow, scale bar, legend
  g.fillStyle = "#8b98a8"; g.font = `${Math.round(11 * dpr)}px system-ui, sans-serif`; g.textBaseline = "top";
  g.fillText("N ↑", W - 30 * dpr, H - 24 * dpr);
  const bar = s >= 40 * dpr ? 1 : (s >= 8 * dpr ? 5 : 10);
  g.strokeStyle = "#8b98a8"; g.lineWidth = 2 * dpr;
  g.beginPath(); g.moveTo(8 * dpr, H - 10 * dpr); g.lineTo(8 * dpr + bar * s, H - 10 * dpr); g.stroke();
  g.fillText(`${bar} m`, 8 * dpr, H - 24 * dpr);
  g.fillText("● markers (scene)  ✕ start  — path (telemetry)  ▪ photos", 8 * dpr, 6 * dpr);
}


// ---------------------------------------------------------------- before the flight
let setupFilled = false;
function fillSetup(cfg) {
  if (setupFilled || !cfg || !$("s-scene").options.length) return;
  setupFilled = true;
  const sel = $("s-scene");
  if (![...sel.options].some((o) => o.value === cfg.scene_file)) sel.append(new Option(cfg.scene_file, cfg.scene_file));
  sel.value = cfg.scene_file; sel.dataset.initial = cfg.scene_file;
  $("s-controller").value = cfg.controller || "servo";
  const overlap = cfg.side_overlap !== null && cfg.side_overlap !== undefined;
  $("s-spacing").value = overlap ? "side_overlap" : "shots";
  $("s-spacing-value").value = overlap ? cfg.side_overlap : cfg.shots_per_round;
  $("s-levels").value = cfg.levels;
  const mav = cfg.vehicle && cfg.vehicle !== "simulator";
  $("s-vehicle-kind").value = mav ? "mavlink" : "simulator";
  if (mav) $("s-url").value = cfg.vehicle;
  if (cfg.video) $("s-video").value = cfg.video;
  showVehicleRows();
}
function showVehicleRows() {
  const mav = $("s-vehicle-kind").value === "mavlink";
  $("s-url-row").hidden = !mav; $("s-video-row").hidden = !mav; $("checks-box").hidden = !mav;
}

// the pre-flight checks of a real drone (dashboard/preflight.py): each PASS / FAIL / FORCED with
// the value read; a failed check can be forced by name (its box), which the settings keep
function showChecks(ch) {
  const box = $("checks-list"), note = $("checks-note");
  if (!ch) { box.replaceChildren(); box.dataset.key = ""; return; }
  const key = JSON.stringify([ch.state, ch.checks, ch.force, ch.error]);
  note.textContent = ch.state === "running" ? "reading the vehicle ..."
    : ch.state === "failed" ? `could not read the vehicle: ${ch.error}`
    : ch.state === "none" ? "not run yet: Start needs them"
    : ch.refusal ? `Start refused: ${ch.refusal}` : `all passed or forced (${fmt(ch.age_s, 0)} s ago)`;
  note.className = ch.state === "done" && !ch.refusal ? "ok-text" : (ch.state === "none" || ch.state === "running" ? "dim" : "bad-text");
  box.dataset.state = ch.state; box.dataset.ready = ch.state === "done" && !ch.refusal ? "1" : "0";
  if (box.dataset.key === key) return;
  box.dataset.key = key;
  box.replaceChildren();
  for (const c of ch.checks) {
    const li = document.createElement("li");
    li.dataset.name = c.name; li.dataset.result = c.ok ? "pass" : (c.forced ? "forced" : "fail");
    li.className = "check check-" + li.dataset.result;
    li.append(document.createTextNode(c.line));
    if (!c.ok) {
      const lab = document.createElement("label"); lab.className = "force";
      const cb = document.createElement("input"); cb.type = "checkbox"; cb.checked = c.forced; cb.dataset.name = c.name;
      cb.onchange = setForce;
      lab.append(cb, document.createTextNode(" force"));
      li.append(lab);
    }
    box.append(li);
  }
}
async function setForce() {
  const force = [...document.querySelectorAll("#checks-list input[type=checkbox]")].filter((x) => x.checked).map((x) => x.dataset.name);
  const r = await post("/api/settings", { force });
  const body = await r.json().catch(() => ({}));
  if (!r.ok) { toast(body.error || r.statusText); return; }
  applyStatus(body);
}
$("s-checks").onclick = async () => {
  $("checks-note").textContent = "reading the vehicle ..."; $("checks-note").className = "dim";
  const r = await post("/api/checks");
  const body = await r.json().catch(() => ({}));
  if (!r.ok) { toast(body.error || r.statusText); return; }
  applyStatus(body);
};
$("s-vehicle-kind").onchange = showVehicleRows;

function setupBody() {
  const body = {
    controller: $("s-controller").value,
    levels: Number($("s-levels").value),
    vehicle: $("s-vehicle-kind").value === "mavlink" ? $("s-url").value.trim() : "simulator",
  };
  const v = $("s-spacing-value").value;
  if ($("s-spacing").value === "shots") body.shots = Number(v); else body.side_overlap = Number(v);
  if (body.vehicle !== "simulator" && $("s-video").value.trim()) body.video = $("s-video").value.trim();
  const scene = $("s-scene");
  if (scene.value !== scene.dataset.initial) body.scene = scene.value;  // a scene file given on the CLI stays
  return body;
}
$("s-apply").onclick = async () => {
  const r = await post("/api/settings", setupBody());
  const body = await r.json().catch(() => ({}));
  if (!r.ok) { toast(body.error || r.statusText); $("setup-note").textContent = "refused"; return; }
  toast(""); $("setup-note").textContent = "applied"; applyStatus(body);
  $("s-scene").dataset.initial = body.config.scene_file;
};

async function loadOptions() {
  try {
    const o = await getJSON("/api/options");
    const sel = $("s-scene");
    sel.replaceChildren(...o.scenes.map((n) => new Option(n, n)));
  } catch (e) { /* a viewer without the token */ }
}

// the calibration: a reference photo, the ball picked by a tap, the thresholds editable
const C = { view: null, img: null };
function showCalib(view) {
  C.view = view;
  const cv = $("calib");
  cv.hidden = !view.photo;
  $("c-table").hidden = !view.table;
  if (view.table) {
    for (const k of ["hue_tol", "saturation_min", "value_min", "delta_min", "delta_max"]) $("c-" + k).value = view.table[k];
    $("c-note").textContent = `calibrated: ${view.found_uv.length} ball(s) found in the photo`;
  } else if (view.photo) $("c-note").textContent = "tap the ball in the photo";
  if (!view.photo) return;
  const img = new Image();
  img.onload = () => { C.img = img; drawCalib(); };
  img.src = view.photo;
}
function drawCalib() {
  const cv = $("calib"), v = C.view;
  if (!v || !C.img) return;
  cv.width = v.width; cv.height = v.height;
  const g = cv.getContext("2d");
  g.drawImage(C.img, 0, 0);
  g.lineWidth = Math.max(2, v.width / 200); g.strokeStyle = "#39d0d8";
  for (const [u, w] of v.found_uv) { g.beginPath(); g.arc(u, w, Math.max(6, v.width / 60), 0, 2 * Math.PI); g.stroke(); }
}
async function calibPost(path, body) {
  const r = await post(path, body);
  const out = await r.json().catch(() => ({}));
  if (!r.ok) { toast(out.error || r.statusText); return; }
  toast(""); showCalib(out);
}
$("c-photo").onclick = () => { $("c-note").textContent = "taking the reference photo…"; calibPost("/api/calibration/photo", {}); };
$("calib").onclick = (e) => {
  const cv = $("calib"), rect = cv.getBoundingClientRect();
  const u = ((e.clientX - rect.left) / rect.width) * cv.width, v = ((e.clientY - rect.top) / rect.height) * cv.height;
  calibPost("/api/calibration", { marker_uv: [Math.round(u * 10) / 10, Math.round(v * 10) / 10] });
};
$("c-apply").onclick = () => {
  const edit = {};
  for (const k of ["hue_tol", "saturation_min", "value_min", "delta_min", "delta_max"]) edit[k] = Number($("c-" + k).value);
  calibPost("/api/calibration", { edit });
};

// ---------------------------------------------------------------- after the flight
// the photos kept and those the in-flight checks put aside (images/rejected/), in the order they
// were taken, each with its verdict (keep, reshoot, mark) and the reasons in its tooltip
function showThumbs(run, photos, rejected) {
  const box = $("thumbs");
  rejected = rejected || [];
  if (box.dataset.key === `${run}:${photos.length}:${rejected.length}`) return;
  box.dataset.key = `${run}:${photos.length}:${rejected.length}`;
  box.replaceChildren();
  const all = photos.concat(rejected).sort((a, b) => (a.t_s ?? 0) - (b.t_s ?? 0));
  for (const p of all) {
    const url = p.url || (run && p.image ? `/runs/${run}/images/${p.image}` : null);
    if (!url) continue;
    const a = document.createElement("a"); a.href = url; a.target = "_blank";
    a.title = (p.image || "") + (p.reasons && p.reasons.length ? ": " + p.reasons.join("; ") : "");
    if (p.verdict) a.dataset.verdict = p.verdict;
    const img = document.createElement("img"); img.loading = "lazy"; img.src = url; img.alt = p.image || "photo";
    a.append(img);
    if (p.verdict) { const s = document.createElement("span"); s.className = "verdict verdict-" + p.verdict; s.textContent = p.verdict; a.append(s); }
    box.append(a);
  }
}
function showReconstruction(job) {
  const st = $("recon-status"), bar = $("b-recon");
  if (!job) { st.textContent = ""; bar.style.width = "0"; $("recon-model").hidden = true; return; }
  const frac = job.state === "done" ? 1 : (job.total ? job.done / job.total : 0);
  bar.style.width = (100 * frac).toFixed(0) + "%";
  st.textContent = job.state === "running" ? `${job.run}: ${job.stage} ${job.done}/${job.total} · ${fmt(job.elapsed_s, 0)} s`
    : job.state === "done" ? `${job.run}: ${job.result.images_registered}/${job.result.images_total} images, ${job.result.points} points, ${fmt(job.elapsed_s, 0)} s`
    : `${job.run}: failed: ${job.error}`;
  st.dataset.state = job.state;
  $("recon-model").hidden = !job.model; if (job.model) $("recon-model").href = job.model;
  $("reconstruct").disabled = job.state === "running";
}
$("reconstruct").onclick = async () => {
  const run = S.mode === "replay" && R.data ? R.data.name : (S.status && S.status.run ? S.status.run.name : null);
  if (!run) return;
  const r = await post("/api/reconstruct", { run });
  const out = await r.json().catch(() => ({}));
  if (!r.ok) { toast(out.error || r.statusText); return; }
  showReconstruction(out);
};

// ---------------------------------------------------------------- replay of a finished run
// The whole run comes in one request (GET /api/replay/NAME); the page plays it itself: at time t
// the newest photo taken by then, under the overlays of the frame analysed then, the commands
// and the path up to t.
const R = { data: null, t: 0, playing: false, timer: null, images: new Map(), shown: -1, ncmd: -1 };

async function loadRuns() {
  try {
    const { runs } = await getJSON("/api/runs");
    const sel = $("run-list"), keep = sel.value;
    sel.replaceChildren();
    if (!runs.length) sel.append(new Option("(no finished run)", ""));
    for (const r of runs) sel.append(new Option(`${r.name} · ${r.images} photos${r.model ? " · 3D" : ""}`, r.name));
    if (keep && runs.some((r) => r.name === keep)) sel.value = keep;
  } catch (e) { /* a viewer without the token, or the server is gone: the list stays */ }
}

function lastIndexAtOrBefore(list, t) {
  let lo = 0, hi = list.length - 1, best = -1;
  while (lo <= hi) { const mid = (lo + hi) >> 1; if (list[mid].t_s <= t + 1e-6) { best = mid; lo = mid + 1; } else hi = mid - 1; }
  return best;
}

function replayImage(url) {
  let img = R.images.get(url);
  if (!img) { img = new Image(); img.src = url; R.images.set(url, img); }
  return img;
}

async function openReplay(name) {
  if (!name) return;
  let data;
  try { data = await getJSON("/api/replay/" + encodeURIComponent(name)); } catch (e) { toast("replay: " + e.message); return; }
  S.mode = "replay"; R.data = data; R.shown = -1; R.ncmd = -1;
  document.body.classList.add("replay");
  S.scene = data.scene; S.frame = null; S.img = null;
  $("replay-bar").hidden = false;
  $("replay-name").textContent = "replaying " + data.name;
  const slider = $("replay-t");
  slider.min = String(data.t0_s); slider.max = String(Math.max(data.t1_s, data.t0_s + 0.1));
  for (const [id, href] of [["replay-report", data.report], ["replay-model", data.model]]) {
    $(id).hidden = !href; if (href) $(id).href = href;
  }
  showSummary({ state: "landed", summary: data.summary || {}, outcome: "replay", run: { report: data.report } });
  seekReplay(data.timeline.length ? data.timeline[0].t_s : data.t0_s);
}

function seekReplay(t) {
  const d = R.data; if (!d) return;
  R.t = Math.min(Math.max(t, d.t0_s), d.t1_s);
  $("replay-t").value = String(R.t);
  $("replay-time").textContent = "T+" + fmt(R.t, 1) + " s";
  $("clock").textContent = "T+" + fmt(R.t, 1) + " s";
  const i = lastIndexAtOrBefore(d.timeline, R.t);
  const e = i >= 0 ? d.timeline[i] : null;
  const n = lastIndexAtOrBefore(d.commands, R.t) + 1;
  if (n !== R.ncmd) {
    $("commands").replaceChildren(); S.commands = 0;
    addCommands(d.commands.slice(Math.max(0, n - MAX_ROWS), n));
    R.ncmd = n;
  }
  S.path = e && e.path_n ? d.path.slice(0, e.path_n) : [];
  S.photos = d.photos.filter((p) => p.t_s <= R.t + 1e-6);
  $("t-images").textContent = `${S.photos.length} / ${d.photos.length}`;
  if (e) {
    $("t-height").textContent = fmt(e.height_m, 2, "m");
    $("t-battery").textContent = e.battery_frac === null ? "-" : (100 * e.battery_frac).toFixed(1) + " %";
    $("t-wind").textContent = fmt(e.wind_m_s, 1, "m/s");
    $("decision").textContent = e.decision || "-";
    $("phase").textContent = e.phase || "-";
  }
  if (e && i !== R.shown) {
    R.shown = i;
    const photo = e.photo >= 0 ? d.photos[e.photo] : null;
    const frame = { ...e, seq: i + 1, photo_name: photo ? photo.image : null };
    if (photo && photo.url) {
      const img = replayImage(photo.url);
      const show = () => { if (R.shown === i) { S.frame = frame; S.img = img; markFrame(frame); drawVideo(); } };
      if (img.complete && img.naturalWidth) show(); else img.addEventListener("load", show, { once: true });
    } else { S.frame = frame; S.img = null; markFrame(frame); drawVideo(); }
  }
  drawTop();
}

function markFrame(f) {
  $("video-empty").hidden = true;
  const cv = $("video");
  cv.dataset.frames = String(Number(cv.dataset.frames) + 1);
  cv.dataset.seq = String(f.seq);
  $("t-markers").textContent = String(f.markers_uv.length);
  $("t-alpha").textContent = `${signed(f.alpha_deg, 1, "°")} / ${fmt(f.y_t, 0)}`;
}

function playReplay(on) {
  R.playing = on; $("replay-play").textContent = on ? "PAUSE" : "PLAY";
  clearInterval(R.timer);
  if (!on) return;
  if (R.data && R.t >= R.data.t1_s) seekReplay(R.data.t0_s);
  let last = performance.now();
  R.timer = setInterval(() => {
    const now = performance.now();
    seekReplay(R.t + ((now - last) / 1000) * Number($("replay-speed").value));
    last = now;
    if (R.data && R.t >= R.data.t1_s) playReplay(false);
  }, 100);
}

function leaveReplay() {
  playReplay(false);
  S.mode = "live"; R.data = null;
  document.body.classList.remove("replay");
  $("replay-bar").hidden = true; $("replay-name").textContent = "";
  S.frame = null; S.img = null; drawVideo();
  if (S.ws) S.ws.close();  // the reconnect starts over from the whole live view
}

$("replay-open").onclick = () => openReplay($("run-list").value);
$("replay-t").oninput = (e) => { playReplay(false); seekReplay(Number(e.target.value)); };
$("replay-play").onclick = () => playReplay(!R.playing);
$("replay-live").onclick = leaveReplay;

// ---------------------------------------------------------------- feed
function onMessage(msg) {
  if (S.mode === "replay") {  // the live feed only updates the state badge meanwhile
    if (msg.status) { const b = $("state"); b.dataset.live = msg.status.state; }
    return;
  }
  if (msg.reset) {
    S.path = []; S.photos = []; S.rejected = []; S.frame = null; S.img = null; S.commands = 0;
    $("commands").replaceChildren(); $("ncmd").textContent = "0";
    $("video-empty").hidden = false;
    $("video").dataset.frames = "0";
    drawVideo();
  }
  if (msg.scene) S.scene = msg.scene;
  if (msg.stream) showStream(msg.stream);
  if (msg.commands && msg.commands.length) addCommands(msg.commands);
  if (msg.path) S.path.push(...msg.path);
  if (msg.photos) S.photos.push(...msg.photos);
  if (msg.rejected) S.rejected.push(...msg.rejected);
  if (msg.status) applyStatus(msg.status);
  if (msg.frame) S.pendingFrame = msg.frame;  // its JPEG follows
  else if (S.frame && S.status && ACTIVE.has(S.status.state)) drawVideo();
  drawTop();
  const age = S.lastFrameWall ? (performance.now() - S.lastFrameWall) / 1000 : null;
  $("tel-age").textContent = age !== null && age > 2 && S.status && ACTIVE.has(S.status.state)
    ? `last frame ${age.toFixed(0)} s ago` : "";
}

// the stream this page gets: the full one, or the light one (a smaller image, 2 frames/s) when
// the first viewers have the full one (dashboard/streams.py)
function showStream(st) {
  const l = $("link");
  l.dataset.tier = st.tier;
  l.textContent = st.tier === "light" ? "LIVE (light)" : "LIVE";
  l.title = `${st.full} viewer(s) on the full stream, ${st.light} on the light one`;
}

let backoff = 500;
function connect() {
  const protocols = TOKEN ? ["orbitscan", "orbitscan.token." + TOKEN] : ["orbitscan"];
  // ?view=light in the page's address asks for the light stream (a phone, a slow link)
  const view = new URLSearchParams(location.search).get("view") === "light" ? "?view=light" : "";
  const ws = new WebSocket((location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws" + view, protocols);
  S.ws = ws;
  ws.onopen = () => { backoff = 500; const l = $("link"); l.textContent = "LIVE"; l.className = "link link-up"; };
  ws.binaryType = "arraybuffer";
  ws.onmessage = (ev) => {
    if (typeof ev.data !== "string") {
      const f = S.pendingFrame; S.pendingFrame = null;
      if (f && S.mode === "live") queueFrame(f, ev.data);
      return;
    }
    onMessage(JSON.parse(ev.data));
  };
  ws.onclose = () => {
    const l = $("link"); l.textContent = "OFFLINE"; l.className = "link link-down";
    setTimeout(connect, S.mode === "live" && backoff === 500 ? 100 : backoff);
    backoff = Math.min(5000, backoff * 2);
  };
}
window.addEventListener("resize", () => { drawVideo(); drawTop(); });
getJSON("/api/state").then(applyStatus).catch((e) => toast(TOKEN ? String(e) : "read-only: open the URL with #token=... to control"));
connect();
loadOptions().then(() => getJSON("/api/state").then((st) => fillSetup(st.config)).catch(() => {}));
loadRuns().then(() => { const name = meta("orbitscan-replay"); if (name) { $("run-list").value = name; openReplay(name); } });
