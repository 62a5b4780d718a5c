// mitori's page: frames with zoom and pan, guided clicks of the 12 limb joints, saved on every change.
// Image coordinates follow OpenCV: the centre of the top-left pixel is (0, 0), so pixel i spans [i-0.5, i+0.5].
// View transform (CSS pixels): screen = (image + 0.5) * s + o.
"use strict";

const M = window.mitori = {
  token: document.body.dataset.token, info: null, frame: 0, joint: 0, marks: new Map(), fps: 30, clipId: "",
  view: { s: 1, ox: 0, oy: 0 }, size: [1, 1], frameCount: 1, undo: [], proposals: new Map(), result: null,
  images: new Map(), direction: 1, saving: false, dirty: false, saves: 0, ready: false, navFrames: null,
};
const $ = (id) => document.getElementById(id);
const canvas = $("frame"), ctx = canvas.getContext("2d");
const COLORS = { left: "#1f77ff", right: "#ff6a1f" };
const side = (name) => (name.startsWith("left_") ? "left" : "right");
const mirror = (n) => (n.startsWith("left_") ? "right_" + n.slice(5) : n.startsWith("right_") ? "left_" + n.slice(6) : n);

async function api(path, options = {}) {
  const headers = Object.assign({ "X-Mitori-Token": M.token }, options.headers || {});
  const reply = await fetch(path, Object.assign({}, options, { headers }));
  const body = await reply.json();
  if (!reply.ok) throw new Error(body.error || reply.statusText);
  return body;
}

function status(text, error = false) {
  const el = $("status");
  el.textContent = text;
  el.classList.toggle("error", error);
}

// ---- frames --------------------------------------------------------------------------------------------------
function frameImage(i) {
  if (!M.info.clip) return null;
  let img = M.images.get(i);
  if (!img) {
    img = new Image();
    img.decoding = "async";
    img.onload = () => { if (i === M.frame) { draw(); prefetch(i); } };
    img.src = `/api/frame/${i}.jpg?token=${M.token}`;
    M.images.set(i, img);
    if (M.images.size > 64) M.images.delete(M.images.keys().next().value);
  }
  return img;
}

function goTo(i) {
  const last = M.frameCount - 1;
  const target = Math.max(0, Math.min(last, i));
  M.direction = target < M.frame ? -1 : 1;
  M.frame = target;
  $("slider").value = M.frame;
  const img = frameImage(M.frame);
  if (img && img.complete) prefetch(M.frame);
  const mark = M.marks.get(M.frame);
  if (mark) { M.clipId = mark.clip; $("clip-id").value = mark.clip; }
  M.joint = firstMissing(0);
  if (M.info.detect && !mark && !M.proposals.has(M.frame)) {
    const frame = M.frame;      // ask once the user stays on the frame: stepping through frames queues nothing
    setTimeout(() => { if (M.frame === frame && !M.proposals.has(frame)) fetchProposals(frame); }, 150);
  }
  refresh();
}

// The next two frames in the direction of travel, once the frame itself is in (a video decodes onwards cheaply
// on the server; a request behind the last one read makes it seek).
function prefetch(i) {
  for (const k of [M.direction, 2 * M.direction]) if (i + k >= 0 && i + k < M.frameCount) frameImage(i + k);
}

function stepAnnotated(direction) {
  const frames = [...M.marks.keys()].sort((a, b) => a - b);
  const next = direction > 0 ? frames.find((f) => f > M.frame) : frames.reverse().find((f) => f < M.frame);
  if (next !== undefined) goTo(next);
}

// ---- view: zoom and pan --------------------------------------------------------------------------------------
function resize() {
  const r = canvas.getBoundingClientRect(), dpr = window.devicePixelRatio || 1;
  canvas.width = Math.round(r.width * dpr);
  canvas.height = Math.round(r.height * dpr);
  draw();
}

function fit() {
  const r = canvas.getBoundingClientRect(), [w, h] = M.size;
  const s = Math.min(r.width / w, r.height / h);
  M.view = { s, ox: (r.width - s * w) / 2, oy: (r.height - s * h) / 2 };
  draw();
}

// Zoom onto the frame's clicked joints (or the detector's proposals), with a margin: the player in a far view.
function fitPoints() {
  const pts = Object.values(pointsOf(M.frame)).concat(Object.values(M.proposals.get(M.frame) || {}));
  if (pts.length < 2) return fit();
  const r = canvas.getBoundingClientRect(), xs = pts.map((p) => p[0]), ys = pts.map((p) => p[1]);
  const [x0, x1, y0, y1] = [Math.min(...xs), Math.max(...xs), Math.min(...ys), Math.max(...ys)];
  const s = Math.min(64, r.width / (1.6 * (x1 - x0) + 40), r.height / (1.6 * (y1 - y0) + 40));
  M.view = { s, ox: r.width / 2 - s * ((x0 + x1) / 2 + 0.5), oy: r.height / 2 - s * ((y0 + y1) / 2 + 0.5) };
  draw();
}

function zoomAt(sx, sy, factor) {
  const v = M.view, s = Math.max(0.05, Math.min(64, v.s * factor)), k = s / v.s;
  M.view = { s, ox: sx - k * (sx - v.ox), oy: sy - k * (sy - v.oy) };
  draw();
}

const toImage = (sx, sy) => [(sx - M.view.ox) / M.view.s - 0.5, (sy - M.view.oy) / M.view.s - 0.5];
const toScreen = (x, y) => [(x + 0.5) * M.view.s + M.view.ox, (y + 0.5) * M.view.s + M.view.oy];
const inside = ([x, y]) => x >= -0.5 && y >= -0.5 && x <= M.size[0] - 0.5 && y <= M.size[1] - 0.5;

// ---- drawing -------------------------------------------------------------------------------------------------
function drawSkeleton(points, { radius = 5, dashed = false, hollow = false, width = 2 } = {}) {
  ctx.setLineDash(dashed ? [6, 4] : []);
  ctx.lineWidth = width;
  for (const [a, b] of M.info.bones) {
    if (!points[a] || !points[b]) continue;
    ctx.strokeStyle = side(a) === side(b) ? COLORS[side(a)] : "#cfcfcf";
    ctx.beginPath();
    ctx.moveTo(...toScreen(...points[a]));
    ctx.lineTo(...toScreen(...points[b]));
    ctx.stroke();
  }
  ctx.setLineDash([]);
  for (const [name, p] of Object.entries(points)) {
    const [x, y] = toScreen(p[0], p[1]);
    ctx.beginPath();
    ctx.arc(x, y, radius, 0, 2 * Math.PI);
    if (hollow) { ctx.strokeStyle = COLORS[side(name)]; ctx.stroke(); } else { ctx.fillStyle = COLORS[side(name)]; ctx.fill(); }
  }
}

function draw() {
  if (!M.info) return;
  const dpr = window.devicePixelRatio || 1, v = M.view, [w, h] = M.size;
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  ctx.fillStyle = "#000";
  ctx.fillRect(v.ox, v.oy, w * v.s, h * v.s);
  const img = frameImage(M.frame);
  ctx.imageSmoothingEnabled = v.s < 2;   // zoomed in: show the pixels the user is clicking
  if (img && img.complete && img.naturalWidth) {
    ctx.drawImage(img, v.ox, v.oy, w * v.s, h * v.s);
    M.drawn = { frame: M.frame, t: performance.now() };   // read by benchmarks/web.py
  }
  const fitted = window.mitoriResults && window.mitoriResults.fittedPoints(M.frame);
  const showFit = fitted && $("show-fit").checked;
  if (showFit) drawSkeleton(fitted, { radius: 3, dashed: true, width: 1.5 });
  drawSkeleton(M.proposals.get(M.frame) || {}, { hollow: true, radius: 6, width: 1 });
  const points = pointsOf(M.frame);
  drawSkeleton(points);
  const current = M.info.joints[M.joint], p = points[current];
  if (p && M.info.mode === "annotate") {
    ctx.strokeStyle = "#fff";
    ctx.lineWidth = 2;
    ctx.beginPath();
    ctx.arc(...toScreen(p[0], p[1]), 9, 0, 2 * Math.PI);
    ctx.stroke();
  }
  if (showFit) legend();
}

function legend() {
  const r = canvas.getBoundingClientRect();
  ctx.fillStyle = "rgba(0, 0, 0, 0.6)";
  ctx.fillRect(8, r.height - 58, 250, 50);
  ctx.font = "12px system-ui";
  ctx.fillStyle = COLORS.left; ctx.fillText("left", 16, r.height - 40);
  ctx.fillStyle = COLORS.right; ctx.fillText("right", 46, r.height - 40);
  ctx.fillStyle = "#e8e8e8";
  ctx.fillText("\u25cf\u2014 clicked", 86, r.height - 40);
  ctx.fillText("\u2022 - - fitted teaching pose, reprojected", 16, r.height - 20);
}

// ---- annotation state ----------------------------------------------------------------------------------------
const pointsOf = (frame) => (M.marks.get(frame) || { points: {} }).points;

function firstMissing(from) {
  const points = pointsOf(M.frame), n = M.info.joints.length;
  for (let k = 0; k < n; k++) if (!points[M.info.joints[(from + k) % n]]) return (from + k) % n;
  return from % n;
}

function change(mutate) {
  const before = M.marks.has(M.frame) ? JSON.parse(JSON.stringify(M.marks.get(M.frame))) : null;
  M.undo.push({ frame: M.frame, before });
  const mark = M.marks.get(M.frame) || { clip: M.clipId, points: {} };
  mutate(mark.points);
  if (Object.keys(mark.points).length) M.marks.set(M.frame, mark); else M.marks.delete(M.frame);
  save();
  refresh();
}

function place(name, xy) {
  if (!inside(xy)) { status(`outside the image: ${xy[0].toFixed(1)}, ${xy[1].toFixed(1)}`, true); return; }
  change((points) => { points[name] = [xy[0], xy[1]]; });
}

function undo() {
  const step = M.undo.pop();
  if (!step) return;
  if (step.before) M.marks.set(step.frame, step.before); else M.marks.delete(step.frame);
  if (step.frame !== M.frame) goTo(step.frame);
  save();
  refresh();
}

function swapFrame() {
  change((points) => {
    const swapped = {};
    for (const [n, p] of Object.entries(points)) swapped[mirror(n)] = p;
    for (const n of Object.keys(points)) delete points[n];
    Object.assign(points, swapped);
  });
}

function acceptProposals() {
  const proposed = M.proposals.get(M.frame);
  if (!proposed) return;
  change((points) => { for (const [n, p] of Object.entries(proposed)) if (!points[n]) points[n] = [p[0], p[1]]; });
  M.proposals.delete(M.frame);
}

// Where the detector should look: around the frame's clicks (before any, the nearest annotated frame's: the same
// player), and in the part of the frame on screen when zoomed in (a far view's player is too small for the whole
// frame). The server keeps the person nearest those clicks.
function detectRequest(frame) {
  let near = pointsOf(frame);
  if (Object.keys(near).length < 2) {
    const others = [...M.marks.keys()].filter((f) => f !== frame).sort((a, b) => Math.abs(a - frame) - Math.abs(b - frame));
    near = others.length ? M.marks.get(others[0]).points : {};
  }
  const r = canvas.getBoundingClientRect(), [w, h] = M.size;
  const [x0, y0] = toImage(0, 0), [x1, y1] = toImage(r.width, r.height);
  const view = [Math.max(x0, -0.5), Math.max(y0, -0.5), Math.min(x1, w - 0.5), Math.min(y1, h - 0.5)];
  const zoomed = (view[0] > -0.5 || view[1] > -0.5 || view[2] < w - 0.5 || view[3] < h - 0.5) &&
    view[0] < view[2] && view[1] < view[3];
  return { near, view: zoomed ? view : null };
}

async function fetchProposals(frame) {
  try {
    const reply = await api(`/api/detect/${frame}`, { method: "POST", headers: { "Content-Type": "application/json" },
                                                      body: JSON.stringify(detectRequest(frame)) });
    M.proposals.set(frame, reply.joints);
    if (frame === M.frame) { status(reply.message, !Object.keys(reply.joints).length); refresh(); }
  } catch (err) { status(`detector: ${err.message}`, true); }
}

function documentNow() {
  const frames = [...M.marks.entries()].sort((a, b) => a[0] - b[0])
    .map(([frame, m]) => ({ frame, clip: m.clip, points: m.points }));
  return { image_size: M.size, fps: M.fps, frames };
}

async function save() {
  if (M.info.mode !== "annotate") return;
  if (M.saving) { M.dirty = true; return; }
  M.saving = true;
  try {
    const reply = await api("/api/annotations", { method: "PUT", headers: { "Content-Type": "application/json" },
                                                  body: JSON.stringify(documentNow()) });
    M.saves++;
    status(`${reply.message} \u2192 ${M.info.annotations_path}`, !reply.saved);
  } catch (err) {
    status(`not saved: ${err.message}`, true);
  } finally {
    M.saving = false;
    if (M.dirty) { M.dirty = false; save(); }
  }
}

// ---- side panel and frame strip ------------------------------------------------------------------------------
function refresh() {
  const points = pointsOf(M.frame), proposed = M.proposals.get(M.frame) || {};
  $("joints").querySelectorAll("li").forEach((li, k) => {
    const name = M.info.joints[k];
    li.className = `${side(name)}${k === M.joint ? " current" : ""}${points[name] ? " done" : proposed[name] ? " proposed" : ""}`;
  });
  const current = M.info.joints[M.joint];
  $("prompt").innerHTML = M.info.mode === "annotate" ?
    `click the <b class="${side(current)}">${current.replace("_", " ")}</b>${points[current] ? " (placed: click to move it)" : ""}` : "";
  const annotated = M.marks.has(M.frame) ? `annotated (${Object.keys(points).length}/12)` : "not annotated";
  $("frame-label").textContent = `frame ${M.frame} / ${M.frameCount - 1} \u00b7 ${annotated}`;
  $("marks").innerHTML = "";
  for (const f of M.marks.keys()) {
    const tick = document.createElement("span");
    tick.style.left = `${(100 * f) / Math.max(1, M.frameCount - 1)}%`;
    $("marks").appendChild(tick);
  }
  if (window.mitoriResults) window.mitoriResults.show(M.frame);
  draw();
}

function buildPanel() {
  for (const [k, name] of M.info.joints.entries()) {
    const li = document.createElement("li");
    li.textContent = name.replace("_", " ");
    li.onclick = () => { M.joint = k; refresh(); canvas.focus(); };
    $("joints").appendChild(li);
  }
  $("clip-id").onchange = (e) => {
    M.clipId = e.target.value.trim();
    if (M.marks.has(M.frame)) change(() => { M.marks.get(M.frame).clip = M.clipId; });
  };
  $("fps").onchange = (e) => {
    const fps = Number(e.target.value);
    if (!(fps > 0)) { status("fps must be a positive number", true); e.target.value = M.fps; return; }
    M.fps = fps;
    save();
  };
  $("slider").oninput = (e) => goTo(Number(e.target.value));
  $("prev").onclick = () => goTo(M.frame - 1);
  $("next").onclick = () => goTo(M.frame + 1);
  $("show-fit").onchange = draw;
}

// ---- start ---------------------------------------------------------------------------------------------------
async function start() {
  M.info = await api("/api/state");
  const notes = M.info.annotations;
  for (const f of (notes && notes.frames) || []) M.marks.set(f.frame, { clip: f.clip || "", points: f.points });
  M.fps = notes ? notes.fps : (M.info.clip && M.info.clip.fps) || 30;
  M.size = M.info.clip ? M.info.clip.size_wh : notes ? notes.image_size : [1920, 1080];
  const resultFrames = M.info.result ? M.info.result.frames.map((f) => f.query_frame) : [];
  M.frameCount = M.info.clip ? M.info.clip.frame_count : Math.max(1, ...resultFrames.map((f) => f + 1), ...M.marks.keys());
  $("slider").max = M.frameCount - 1;
  $("fps").value = M.fps;
  $("clip-name").textContent = M.info.clip ? `${M.info.clip.name} \u00b7 ${M.size[0]}\u00d7${M.size[1]}` : "(no clip)";
  const source = M.info.clip && M.info.clip.fps_source;
  $("fps").title = notes ? "the annotation file's frame rate" : source === "container" ? "the video's frame rate" :
    source === "default" ? "assumed: images carry no frame rate; set the clip's" : "the frame rate given";
  if (M.info.mode === "view") {
    document.body.classList.add("view");
    $("clip-id").disabled = $("fps").disabled = true;
  }
  buildPanel();
  resize();
  fit();
  const starts = M.info.mode === "view" ? resultFrames : [...M.marks.keys()];
  goTo(starts.length ? Math.min(...starts) : 0);
  status(M.info.mode === "view" ? "result view (read-only)" : M.marks.size ?
    `${M.info.resumed ? "resumed" : "reloaded"} ${M.info.annotations_path} (${M.marks.size} annotated frames)` :
    `new file: ${M.info.annotations_path}`);
  M.ready = true;
  document.dispatchEvent(new Event("mitori-ready"));
}

M.draw = draw;
M.goTo = goTo;
M.fetchProposals = fetchProposals;
M.refresh = refresh;
M.toScreen = toScreen;
new ResizeObserver(() => resize()).observe(canvas);     // the window, or the answer panel opening below
start().catch((err) => status(`could not start: ${err.message}`, true));
