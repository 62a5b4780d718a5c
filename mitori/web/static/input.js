// mitori's page, input: a click places the current joint, a drag moves a joint (or pans), the wheel zooms; keys.
// Uses app.js's state (M) and functions; loaded after it.
"use strict";

// ---- pointer and keys ----------------------------------------------------------------------------------------
let gesture = null;

function nearestPoint(sx, sy, points) {
  let best = null, bestD = 8;
  for (const [name, p] of Object.entries(points)) {
    const [x, y] = toScreen(p[0], p[1]), d = Math.hypot(x - sx, y - sy);
    if (d < bestD) { best = name; bestD = d; }
  }
  return best;
}

canvas.addEventListener("pointerdown", (e) => {
  canvas.focus();
  canvas.setPointerCapture(e.pointerId);
  const editing = M.info.mode === "annotate" && e.button === 0;
  const drag = editing && (nearestPoint(e.offsetX, e.offsetY, pointsOf(M.frame)) ||
                           nearestPoint(e.offsetX, e.offsetY, M.proposals.get(M.frame) || {}));
  gesture = { x: e.offsetX, y: e.offsetY, view: { ...M.view }, moved: false, drag, editing };
});

canvas.addEventListener("pointermove", (e) => {
  if (!gesture) return;
  const dx = e.offsetX - gesture.x, dy = e.offsetY - gesture.y;
  if (Math.hypot(dx, dy) > 3) gesture.moved = true;
  if (!gesture.moved) return;
  if (gesture.drag) {
    const xy = toImage(e.offsetX, e.offsetY);
    if (!gesture.started) {
      gesture.started = true;
      const proposed = (M.proposals.get(M.frame) || {})[gesture.drag];
      change((points) => { points[gesture.drag] = points[gesture.drag] || [proposed[0], proposed[1]]; });
    }
    if (inside(xy)) M.marks.get(M.frame).points[gesture.drag] = xy;
    draw();
  } else {
    M.view = { ...gesture.view, ox: gesture.view.ox + dx, oy: gesture.view.oy + dy };
    draw();
  }
});

canvas.addEventListener("pointerup", (e) => {
  const g = gesture;
  gesture = null;
  if (!g) return;
  if (g.drag && g.started) { M.joint = M.info.joints.indexOf(g.drag); save(); refresh(); return; }
  if (g.moved || !g.editing) return;
  const name = M.info.joints[M.joint];   // a click places the current joint, even next to another one
  place(name, toImage(g.x, g.y));
  M.joint = firstMissing(M.info.joints.indexOf(name) + 1);
  refresh();
});

canvas.addEventListener("contextmenu", (e) => e.preventDefault());
canvas.addEventListener("wheel", (e) => {
  e.preventDefault();
  zoomAt(e.offsetX, e.offsetY, Math.pow(1.25, -Math.sign(e.deltaY)));
}, { passive: false });

const KEYS = {
  ArrowRight: () => goTo(M.frame + 1), ArrowLeft: () => goTo(M.frame - 1), PageDown: () => goTo(M.frame + 10),
  PageUp: () => goTo(M.frame - 10), "]": () => stepAnnotated(1), "[": () => stepAnnotated(-1),
  n: () => { M.joint = (M.joint + 1) % 12; refresh(); }, p: () => { M.joint = (M.joint + 11) % 12; refresh(); },
  s: () => skip(), Delete: () => skip(), w: () => swapFrame(), z: () => undo(), a: () => acceptProposals(),
  "+": () => zoomCentre(1.25), "=": () => zoomCentre(1.25), "-": () => zoomCentre(0.8), 0: () => fit(), f: () => fitPoints(),
  m: () => window.mitoriResults && window.mitoriResults.match(),
  d: () => M.info.detect && fetchProposals(M.frame),
};

const EDIT_KEYS = new Set(["n", "p", "s", "Delete", "w", "z", "a", "d"]);

function zoomCentre(f) {
  const r = canvas.getBoundingClientRect();
  zoomAt(r.width / 2, r.height / 2, f);
}

function skip() {
  const name = M.info.joints[M.joint];
  if (pointsOf(M.frame)[name]) change((points) => { delete points[name]; });
  M.joint = (M.joint + 1) % 12;
  refresh();
}

document.addEventListener("keydown", (e) => {
  if (e.target.tagName === "INPUT" || e.altKey || e.metaKey) return;
  const key = e.ctrlKey && e.key === "z" ? "z" : e.ctrlKey ? null : e.key;
  if (!KEYS[key] || (EDIT_KEYS.has(key) && M.info.mode !== "annotate")) return;
  e.preventDefault();
  KEYS[key]();
});
