// mitori's answer: the match button, the chosen and runner-up teaching frames, the fitted joints over the frame,
// the score curve per motion and the 3D pose (orthographic, drag to rotate; starts from the fitted camera's view).
"use strict";
(function () {
  const M = window.mitori, $ = (id) => document.getElementById(id);
  const R = window.mitoriResults = { frames: [], rows: null, rot: null, shown: null, busy: false };
  const PALETTE = ["#4cc9f0", "#f72585", "#b8f35a", "#ffd166", "#c77dff", "#ff9f1c", "#2ec4b6", "#e0e0e0"];
  const finite = (p) => Array.isArray(p) && p.every((v) => v !== null && Number.isFinite(v));

  function entryFor(frame) {
    const mark = M.marks.get(frame);
    const same = R.frames.filter((f) => f.query_frame === frame);
    return (mark && same.find((f) => (f.clip || "") === mark.clip)) || same[0] || null;
  }

  R.fittedPoints = (frame) => {
    const entry = entryFor(frame);
    if (!entry || !entry.ok) return null;
    const points = {};
    for (const n of M.info.joints) if (finite(entry.joints2d[n])) points[n] = entry.joints2d[n];
    return points;
  };

  R.match = async () => {
    if (R.busy || !M.info.teaching || M.info.mode !== "annotate") return;
    R.busy = true;
    $("match").disabled = true;
    const started = performance.now();
    try {
      while (M.saving) await new Promise((ok) => setTimeout(ok, 20));   // match what is on disk
      const reply = await fetch("/api/match", { method: "POST", headers: { "X-Mitori-Token": M.token } });
      const body = await reply.json();
      if (!reply.ok) throw new Error(body.error);
      R.frames = body.frames;
      R.rows = body.rows;
      M.matches = (M.matches || 0) + 1;
      M.lastMatchMs = performance.now() - started;
      const { status } = statusLine();
      document.getElementById("status").textContent = `matched ${R.frames.length} frames in ${Math.round(M.lastMatchMs)} ms: ${status}`;
      R.shown = null;
      M.refresh();
    } catch (err) {
      const el = $("status");
      el.textContent = `match failed: ${err.message}`;
      el.classList.add("error");
    } finally {
      R.busy = false;
      $("match").disabled = false;
    }
  };

  function statusLine() {
    const ok = R.frames.filter((f) => f.ok);
    const motions = [...new Set(ok.map((f) => f.motion))];
    return { status: ok.length ? `motion ${motions.join(", ")}` : "no fit" };
  }

  // ---- the answer panel --------------------------------------------------------------------------------------
  R.show = (frame) => {
    const entry = entryFor(frame), el = $("answer");
    if (!R.frames.length) { el.textContent = ""; return; }
    $("curves").style.display = "flex";
    if (!entry) { el.textContent = `frame ${frame}: not in the match (annotate it and match again)`; drawCurve(null); drawPose(null); return; }
    if (!entry.ok) { el.textContent = `frame ${frame}: no fit: ${entry.reason}`; drawCurve(entry); drawPose(null); return; }
    const r = entry.runner_up;
    const lines = [`frame ${frame}${entry.clip ? ` (clip ${entry.clip})` : ""} \u2192 ${entry.motion} frame ${entry.teaching_frame}`,
      `score ${entry.score.toFixed(2)} px${smoothed(entry) ? " (its 3-tap mean: the coloured curve's minimum)" : ""}`,
      r ? `runner-up: ${r.motion} frame ${r.teaching_frame} (score \u00d7${r.ratio === null ? "\u221e" : r.ratio.toFixed(2)})` : "runner-up: none"];
    el.innerHTML = "";
    for (const line of lines) el.appendChild(document.createTextNode(line + "\n"));
    const flags = [entry.swapped ? "left/right swapped" : "", entry.mirrored ? "depth-flipped (mirrored)" : ""].filter(Boolean);
    const flag = document.createElement("span");
    flag.className = flags.length ? "flag" : "";
    flag.id = "flags";
    flag.textContent = flags.length ? flags.join(" \u00b7 ") : "labels as clicked, not mirrored";
    el.appendChild(flag);
    if (R.shown !== entry) { R.rot = entry.camera ? entry.camera.R.map((row) => row.slice()) : null; R.shown = entry; }
    drawPose(entry);
    drawCurve(entry);
  };

  // ---- score curve per motion --------------------------------------------------------------------------------
  // The score of each teaching frame, and (3-tap smoothing, the paper's e_w) the mean over its neighbours, which
  // is what the choice minimises: both are drawn, the minimised one bold, as match/figures.py does.
  const smoothed = (entry) => Array.isArray(entry.smoothed_scores) && (entry.smoothing ? entry.smoothing === "3tap" :
    entry.smoothed_scores.some((v, i) => v !== entry.scores[i]));
  function panels(entry) {
    const n = entry.scores.length, rows = R.rows && R.rows.motion_index.length === n ? R.rows : null;
    if (!rows) return [{ name: "library rows", idx: [...Array(n).keys()], x: [...Array(n).keys()] }];
    return rows.motions.map((name, m) => {
      const idx = [];
      rows.motion_index.forEach((v, i) => { if (v === m) idx.push(i); });
      return { name, idx, x: idx.map((i) => rows.frame_index[i]) };
    }).filter((p) => p.idx.length);
  }

  function drawCurve(entry) {
    const c = $("curve"), dpr = window.devicePixelRatio || 1, W = c.clientWidth, H = c.clientHeight;
    c.width = W * dpr; c.height = H * dpr;
    const g = c.getContext("2d");
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.clearRect(0, 0, W, H);
    if (!entry || !entry.scores) return;
    g.fillStyle = "#9aa0a8"; g.font = "11px system-ui";
    const both = smoothed(entry), chosenBy = entry.smoothing === "viterbi" ? "; chosen: the clip's best path" : "";
    const caption = (both ? "grey: score per teaching frame (\u25cb its minimum) \u00b7 colour: its 3-tap mean, the " +
      "curve minimised (\u25cf chosen)" : "score per teaching frame") + `${chosenBy}; lower is better, gaps: not scored`;
    g.fillText(caption, W - 8 - g.measureText(caption).width, H - 6);
    // [values, line width, colour or null for the motion's]: the score thin and grey under its mean
    const curves = both ? [[entry.scores, 1, "#8a9099"], [entry.smoothed_scores, 2, null]] : [[entry.scores, 1.2, null]];
    const argmin = (c) => c.reduce((best, v, i) => (v !== null && (best < 0 || v < c[best]) ? i : best), -1);
    R.drawn = { frame: entry.query_frame, curves: both ? ["scores", "smoothed_scores"] : ["scores"],
                bold: both ? "smoothed_scores" : "scores", chosen: entry.ok ? entry.library_index : null };
    const values = curves.flatMap(([c]) => c).filter((v) => v !== null).sort((a, b) => a - b);
    if (!values.length) return;
    const lo = 0, hi = values[Math.floor(0.95 * (values.length - 1))] * 1.1 || 1;
    const ps = panels(entry), total = ps.reduce((s, p) => s + p.idx.length, 0), left = 44, gap = 12;
    const width = W - left - 8 - gap * (ps.length - 1);
    const y = (v) => 18 + (H - 38) * (1 - Math.min(1, (v - lo) / (hi - lo)));
    g.font = "11px system-ui"; g.fillStyle = "#9aa0a8";
    g.fillText(`${hi.toFixed(1)}`, 4, 24); g.fillText("px", 4, 38); g.fillText("0", 4, H - 20);
    let x0 = left;
    ps.forEach((p, k) => {
      const pw = (width * p.idx.length) / total, xmin = Math.min(...p.x), xmax = Math.max(...p.x, xmin + 1);
      const x = (f) => x0 + (pw * (f - xmin)) / (xmax - xmin);
      g.strokeStyle = "#333"; g.strokeRect(x0, 18, pw, H - 38);
      g.fillStyle = PALETTE[k % PALETTE.length];
      g.fillText(`${p.name} (frames ${xmin}\u2013${xmax})`, x0 + 2, 14);
      for (const [curve, width, colour] of curves) {
        g.strokeStyle = colour || PALETTE[k % PALETTE.length]; g.lineWidth = width; g.beginPath();
        let pen = false;
        p.idx.forEach((i, j) => {
          const v = curve[i];
          if (v === null) { pen = false; return; }        // not scored: a gap, never a zero
          if (pen) g.lineTo(x(p.x[j]), y(v)); else g.moveTo(x(p.x[j]), y(v));
          pen = true;
        });
        g.stroke();
      }
      const dot = (curve, row, filled) => {
        const j = p.idx.indexOf(row);
        if (j < 0 || curve[row] === null) return;
        g.beginPath(); g.arc(x(p.x[j]), y(curve[row]), 3.5, 0, 2 * Math.PI);
        if (filled) { g.fillStyle = "#ff4d4d"; g.fill(); } else { g.strokeStyle = "#e8e8e8"; g.lineWidth = 1; g.stroke(); }
      };
      if (entry.ok) dot(curves[curves.length - 1][0], entry.library_index, true);
      if (both && argmin(entry.scores) !== entry.library_index) dot(entry.scores, argmin(entry.scores), false);
      const mark = (row, colour, label) => {
        const j = p.idx.indexOf(row);
        if (j < 0) return;
        g.strokeStyle = colour; g.setLineDash(label === "runner-up" ? [4, 3] : []);
        g.beginPath(); g.moveTo(x(p.x[j]), 18); g.lineTo(x(p.x[j]), H - 20); g.stroke(); g.setLineDash([]);
        g.fillStyle = colour;
        g.fillText(`${label} ${p.x[j]}`, Math.min(x(p.x[j]) + 3, x0 + pw - 80), label === "chosen" ? 30 : 44);
      };
      if (entry.ok) mark(entry.library_index, "#ff4d4d", "chosen");
      if (entry.runner_up) mark(entry.runner_up.library_index, "#bbbbbb", "runner-up");
      x0 += pw + gap;
    });
  }

  // ---- 3D pose -----------------------------------------------------------------------------------------------
  const mul = (A, B) => A.map((r) => B[0].map((_, j) => r.reduce((s, v, k) => s + v * B[k][j], 0)));
  const rotX = (a) => [[1, 0, 0], [0, Math.cos(a), -Math.sin(a)], [0, Math.sin(a), Math.cos(a)]];
  const rotZ = (a) => [[Math.cos(a), -Math.sin(a), 0], [Math.sin(a), Math.cos(a), 0], [0, 0, 1]];

  function drawPose(entry) {
    const c = $("pose3d");
    c.style.display = entry && entry.ok ? "block" : "none";
    if (!entry || !entry.ok || !R.rot) return;
    const g = c.getContext("2d"), W = c.width, H = c.height;
    const pts = Object.entries(entry.joints3d).filter(([, p]) => finite(p));
    const centre = [0, 1, 2].map((k) => pts.reduce((s, [, p]) => s + p[k], 0) / pts.length);
    const span = Math.max(...pts.map(([, p]) => Math.hypot(p[0] - centre[0], p[1] - centre[1], p[2] - centre[2])), 0.1);
    const k = (0.42 * Math.min(W, H)) / span;
    const project = (p) => {
      const d = [p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]];
      const q = R.rot.map((r) => r[0] * d[0] + r[1] * d[1] + r[2] * d[2]);
      return [W / 2 + k * q[0], H / 2 + k * q[1]];       // camera axes: x right, y down
    };
    g.clearRect(0, 0, W, H);
    const floor = Math.min(...pts.map(([, p]) => p[2]));
    g.strokeStyle = "#333"; g.lineWidth = 1;
    for (let t = -1; t <= 1.001; t += 0.5) {             // a 2 m floor grid under the pose (teaching axes, z up)
      for (const [a, b] of [[[t, -1], [t, 1]], [[-1, t], [1, t]]]) {
        g.beginPath();
        g.moveTo(...project([centre[0] + a[0], centre[1] + a[1], floor]));
        g.lineTo(...project([centre[0] + b[0], centre[1] + b[1], floor]));
        g.stroke();
      }
    }
    const joints = Object.fromEntries(pts);
    g.lineWidth = 3;
    for (const [a, b] of M.info.bones) {
      if (!joints[a] || !joints[b]) continue;
      const colour = a.startsWith("left_") && b.startsWith("left_") ? "#1f77ff" :
        a.startsWith("right_") && b.startsWith("right_") ? "#ff6a1f" : "#cfcfcf";
      g.strokeStyle = colour; g.beginPath(); g.moveTo(...project(joints[a])); g.lineTo(...project(joints[b])); g.stroke();
    }
    g.fillStyle = "#9aa0a8"; g.font = "11px system-ui";
    g.fillText(`${entry.motion} frame ${entry.teaching_frame} \u00b7 drag to rotate`, 6, 14);
  }

  let drag = null;
  const pose = $("pose3d");
  pose.addEventListener("pointerdown", (ev) => { drag = [ev.offsetX, ev.offsetY]; pose.setPointerCapture(ev.pointerId); });
  pose.addEventListener("pointerup", () => { drag = null; });
  pose.addEventListener("pointermove", (ev) => {
    if (!drag || !R.rot) return;
    const dx = ev.offsetX - drag[0], dy = ev.offsetY - drag[1];
    drag = [ev.offsetX, ev.offsetY];
    R.rot = mul(rotX(-dy * 0.01), mul(R.rot, rotZ(dx * 0.01)));   // tilt about the screen, turn about world up
    drawPose(R.shown);
  });

  $("match").onclick = R.match;
  document.addEventListener("mitori-ready", () => {
    $("match").disabled = !(M.info.teaching && M.info.mode === "annotate");
    if (M.info.mode === "view" && M.info.result) {
      R.frames = M.info.result.frames;
      R.rows = M.info.rows;
      M.refresh();
    }
  });
})();
