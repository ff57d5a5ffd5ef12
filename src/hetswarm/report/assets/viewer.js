// hetswarm replay: draws one traced episode (SPEC §6) on a canvas, with l_t and Φ_t below.
// Plain JavaScript, no build step, no network: hetswarm/report/viewer.py inlines this file and the
// episode data into one HTML page. A test hook, window.hetswarmViewer, lets a browser test seek,
// play and read back where the robots are drawn.
(function () {
  "use strict";

  // ---- data: base64 little-endian arrays, decoded once ----------------------------------------
  const D = JSON.parse(document.getElementById("hetswarm-data").textContent);

  function bytes(b64) {
    const raw = atob(b64);
    const out = new Uint8Array(new ArrayBuffer(raw.length)); // fresh buffer: aligned for typed views
    for (let i = 0; i < raw.length; i++) out[i] = raw.charCodeAt(i);
    return out;
  }
  const u16 = (b64) => new Uint16Array(bytes(b64).buffer);
  const f32 = (b64) => new Float32Array(bytes(b64).buffer);

  const N = D.nRobots, S = D.nFrames, K = D.nGroups;
  const [bx0, bx1, by0, by1] = D.bounds;
  const time = f32(D.time);
  const posQ = u16(D.positions); // (S, N, 2), 0..65535 across the bounding box
  const headQ = bytes(D.headings); // (S, N), 256 steps per turn
  const network = D.network ? bytes(D.network) : null; // (S, N); null: each robot's group
  const light = D.light ? bytes(D.light) : null;
  const groups = D.groups;

  const X = (f, i) => bx0 + (posQ[2 * (f * N + i)] / 65535) * (bx1 - bx0);
  const Y = (f, i) => by0 + (posQ[2 * (f * N + i) + 1] / 65535) * (by1 - by0);
  const H = (f, i) => (headQ[f * N + i] / 256) * 2 * Math.PI;
  const NET = (f, i) => (network ? network[f * N + i] : groups[i]);
  // between two recorded frames (playback), robots glide: positions and headings interpolated
  function pose(f, a, i) {
    if (a <= 0 || f >= S - 1) return [X(f, i), Y(f, i), H(f, i)];
    const dh = ((H(f + 1, i) - H(f, i) + 3 * Math.PI) % (2 * Math.PI)) - Math.PI; // shortest turn
    return [X(f, i) + a * (X(f + 1, i) - X(f, i)), Y(f, i) + a * (Y(f + 1, i) - Y(f, i)), H(f, i) + a * dh];
  }
  const frameStep = S > 1 ? (time[S - 1] - time[0]) / (S - 1) : 1;
  const trailFrames = Math.max(1, Math.round(D.trailSeconds / frameStep));

  // ---- page elements -----------------------------------------------------------------------------
  const $ = (id) => document.getElementById(id);
  const canvas = $("arena"), ctx = canvas.getContext("2d");
  const timeline = $("timeline"), playButton = $("play"), speedSelect = $("speed");
  const clock = $("clock"), trailsBox = $("trails"), sensingBox = $("sensing"), info = $("info");
  $("title").textContent = D.title;
  document.title = D.title;
  $("subtitle").textContent = [
    D.arena && `arena ${D.arena}`, `${N} robot${N === 1 ? "" : "s"}`,
    D.adaptive ? "adaptive controller (colour = network expressed now)" : `groups ${D.counts.join(":")}`,
    D.fitness !== null && `fitness ${D.fitness.toFixed(3)}`,
    D.nEpisodes > 1 && `episode ${D.episode} of 0–${D.nEpisodes - 1}`,
  ].filter(Boolean).join(" · ");
  timeline.max = String(S - 1);
  const legend = $("legend");
  D.labels.forEach((label, k) => legend.appendChild(swatch(label, D.colours[k], false)));
  legend.appendChild(swatch("source ★", "#ffffff", false));
  function swatch(text, colour, line) {
    const span = document.createElement("span");
    span.textContent = text;
    span.style.setProperty("--c", colour);
    if (line) span.className = "line";
    return span;
  }

  // ---- state -------------------------------------------------------------------------------------
  const state = { frame: 0, simTime: time[0], playing: false, selected: -1, last: null };
  let drawn = []; // [[px, py], ...] CSS pixels of each robot at the last draw (test hook)

  // ---- world ↔ canvas: y up in the world, down on the canvas; equal aspect ----------------------
  const view = { scale: 1, ox: 0, oy: 0, width: 0, height: 0, dpr: 1 };
  function layout() {
    const width = canvas.clientWidth || 640;
    const aspect = (by1 - by0) / (bx1 - bx0);
    const height = Math.round(Math.min(width * aspect, window.innerHeight * 0.72 || width));
    view.dpr = window.devicePixelRatio || 1;
    canvas.style.height = height + "px";
    canvas.width = Math.round(width * view.dpr);
    canvas.height = Math.round(height * view.dpr);
    view.width = width;
    view.height = height;
    view.scale = Math.min(width / (bx1 - bx0), height / (by1 - by0));
    view.ox = (width - view.scale * (bx1 - bx0)) / 2;
    view.oy = (height - view.scale * (by1 - by0)) / 2;
  }
  const toCanvas = (x, y) => [view.ox + (x - bx0) * view.scale, view.oy + (by1 - y) * view.scale];

  // ---- the arena picture -------------------------------------------------------------------------
  const fieldImage = new Image();
  fieldImage.onload = () => draw();
  fieldImage.src = D.field;

  function drawArena(f, a) {
    ctx.setTransform(view.dpr, 0, 0, view.dpr, 0, 0);
    ctx.fillStyle = D.outsideColour; // §1: G = 0 outside the arena
    ctx.fillRect(0, 0, view.width, view.height);
    const [ax, ay] = toCanvas(0, D.extent[1]);
    const aw = D.extent[0] * view.scale, ah = D.extent[1] * view.scale;
    if (fieldImage.complete && fieldImage.naturalWidth) {
      ctx.imageSmoothingEnabled = true;
      ctx.drawImage(fieldImage, ax, ay, aw, ah);
    }
    ctx.strokeStyle = "rgba(255,255,255,0.6)";
    ctx.lineWidth = 1;
    ctx.strokeRect(ax, ay, aw, ah);

    const r = Math.max(D.radius * view.scale, D.minRadiusPx); // tiny robots drawn at least this big
    if (trailsBox.checked && f > 0) drawTrails(f);
    if (state.selected >= 0) drawSensing(f, a, state.selected);
    drawn = new Array(N);
    for (let i = 0; i < N; i++) {
      const [x, y, h] = pose(f, a, i);
      const [px, py] = toCanvas(x, y);
      drawn[i] = [px, py];
      const c = Math.cos(h), s = -Math.sin(h); // canvas y is flipped
      ctx.beginPath();
      ctx.arc(px, py, r, 0, 2 * Math.PI);
      ctx.fillStyle = D.colours[NET(f, i)];
      ctx.fill();
      ctx.lineWidth = 0.8;
      ctx.strokeStyle = "#000";
      ctx.stroke();
      ctx.beginPath(); // heading tick, leaving the centre in the group colour
      ctx.moveTo(px + 0.35 * r * c, py + 0.35 * r * s);
      ctx.lineTo(px + 1.7 * r * c, py + 1.7 * r * s);
      ctx.lineWidth = 1.3;
      ctx.stroke();
    }
    if (state.selected >= 0) {
      const [px, py] = drawn[state.selected];
      ctx.beginPath();
      ctx.arc(px, py, r + 3, 0, 2 * Math.PI);
      ctx.strokeStyle = "#fff";
      ctx.lineWidth = 1.5;
      ctx.stroke();
    }
    drawStar(...toCanvas(D.source[0], D.source[1]), 8);
  }

  function drawTrails(f) {
    const start = Math.max(0, f - trailFrames);
    ctx.lineWidth = 1.2;
    ctx.globalAlpha = 0.55;
    for (let i = 0; i < N; i++) {
      ctx.beginPath();
      for (let g = start; g <= f; g++) {
        const [px, py] = toCanvas(X(g, i), Y(g, i));
        if (g === start) ctx.moveTo(px, py); else ctx.lineTo(px, py);
      }
      ctx.strokeStyle = D.colours[NET(f, i)];
      ctx.stroke();
    }
    ctx.globalAlpha = 1;
  }

  function drawSensing(f, a, i) {
    // §4: every robot within sense range is seen; draw the range and a line to each neighbour
    const [xi, yi] = pose(f, a, i);
    const [px, py] = toCanvas(xi, yi);
    if (sensingBox.checked) {
      ctx.beginPath();
      ctx.arc(px, py, D.senseRange * view.scale, 0, 2 * Math.PI);
      ctx.fillStyle = "rgba(255,255,255,0.12)";
      ctx.fill();
      ctx.setLineDash([4, 3]);
      ctx.strokeStyle = "rgba(255,255,255,0.85)";
      ctx.lineWidth = 1;
      ctx.stroke();
      ctx.setLineDash([]);
      ctx.beginPath();
      for (let j = 0; j < N; j++) {
        const [xj, yj] = pose(f, a, j);
        if (j !== i && Math.hypot(xj - xi, yj - yi) < D.senseRange) {
          ctx.moveTo(px, py);
          ctx.lineTo(...toCanvas(xj, yj));
        }
      }
      ctx.strokeStyle = "rgba(255,255,255,0.5)";
      ctx.stroke();
    }
    const net = NET(f, i);
    info.textContent = `robot ${i} · group ${groups[i]}` + (D.adaptive ? ` · expresses network ${net}` : "") +
      ` · position (${xi.toFixed(2)}, ${yi.toFixed(2)}) m` +
      (light ? ` · light ${light[f * N + i]}` : "") + " · click empty space to clear";
  }

  function drawStar(cx, cy, r) {
    ctx.beginPath();
    for (let k = 0; k < 10; k++) {
      const a = -Math.PI / 2 + (k * Math.PI) / 5, rr = k % 2 ? r * 0.45 : r;
      ctx.lineTo(cx + rr * Math.cos(a), cy + rr * Math.sin(a));
    }
    ctx.closePath();
    ctx.fillStyle = "#fff";
    ctx.fill();
    ctx.strokeStyle = "#000";
    ctx.lineWidth = 1;
    ctx.stroke();
  }

  // ---- l_t and Φ_t: curves drawn once off-screen, a cursor per frame -----------------------------
  const C = D.curves;
  const charts = C ? [
    chart($("chart-light"), "light l_t (0–255)", 255, f32(C.swarmLight), C.groupLight && f32(C.groupLight)),
    chart($("chart-order"), "order Φ_t", 1, f32(C.order), C.groupOrder && f32(C.groupOrder)),
  ] : [];
  const curveTime = C ? f32(C.time) : null;
  if (!C) ["chart-light", "chart-order"].forEach((id) => ($(id).style.display = "none"));

  function chart(el, label, ymax, swarm, perGroup) {
    return { el, label, ymax, swarm, perGroup, image: null, pad: { l: 34, r: 8, t: 16, b: 16 } };
  }
  const tEnd = () => (C ? Math.max(curveTime[C.n - 1], time[S - 1]) : time[S - 1]);

  function renderChart(ch) {
    const width = ch.el.clientWidth || 640, height = ch.el.clientHeight || 130, dpr = view.dpr;
    ch.el.width = Math.round(width * dpr);
    ch.el.height = Math.round(height * dpr);
    const off = document.createElement("canvas");
    off.width = ch.el.width;
    off.height = ch.el.height;
    const g = off.getContext("2d");
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    const { l, r, t, b } = ch.pad, w = width - l - r, h = height - t - b;
    ch.box = { l, t, w, h, width, height };
    g.fillStyle = "#fff";
    g.fillRect(0, 0, width, height);
    g.strokeStyle = "#d0d0d0";
    g.lineWidth = 1;
    g.strokeRect(l, t, w, h);
    g.fillStyle = "#666";
    g.font = "11px system-ui, sans-serif";
    g.fillText(ch.label, l, t - 4);
    g.textAlign = "right";
    g.fillText(String(ch.ymax), l - 4, t + 8);
    g.fillText("0", l - 4, t + h);
    g.fillText(`${tEnd().toFixed(0)} s`, l + w, t + h + 13);
    const px = (tt) => l + (tt / tEnd()) * w, py = (v) => t + h - (v / ch.ymax) * h;
    const line = (get, colour, width) => {
      g.beginPath();
      let open = false;
      for (let k = 0; k < C.n; k++) {
        const v = get(k);
        if (!Number.isFinite(v)) { open = false; continue; } // NaN: an empty group (§6)
        if (open) g.lineTo(px(curveTime[k]), py(v)); else g.moveTo(px(curveTime[k]), py(v));
        open = true;
      }
      g.strokeStyle = colour;
      g.lineWidth = width;
      g.stroke();
    };
    if (ch.perGroup) for (let k = 0; k < K; k++) line((j) => ch.perGroup[j * K + k], D.colours[k], 1.1);
    line((j) => ch.swarm[j], D.swarmColour, 1.6);
    ch.image = off;
  }

  function drawChart(ch, tt) {
    const c = ch.el.getContext("2d");
    c.setTransform(1, 0, 0, 1, 0, 0);
    c.drawImage(ch.image, 0, 0);
    c.setTransform(view.dpr, 0, 0, view.dpr, 0, 0);
    const x = ch.box.l + (tt / tEnd()) * ch.box.w;
    c.beginPath();
    c.moveTo(x, ch.box.t);
    c.lineTo(x, ch.box.t + ch.box.h);
    c.strokeStyle = "#000";
    c.lineWidth = 1;
    c.stroke();
  }
  if (C) {
    const row = document.createElement("div");
    row.className = "legend";
    row.appendChild(swatch("swarm", D.swarmColour, true));
    const name = D.adaptive ? "network" : "group"; // adaptive: per-group curves follow the network expressed
    for (let k = 0; k < K; k++) row.appendChild(swatch(`${name} ${k}`, D.colours[k], true));
    $("chart-light").before(row);
  }

  // ---- drawing a frame ---------------------------------------------------------------------------
  function draw() {
    const f = state.frame, t = state.simTime;
    const a = f < S - 1 && t > time[f] ? Math.min(1, (t - time[f]) / (time[f + 1] - time[f])) : 0;
    drawArena(f, a);
    charts.forEach((ch) => drawChart(ch, t));
    clock.textContent = `t = ${t.toFixed(1)} s / ${time[S - 1].toFixed(1)} s`;
    timeline.value = String(f);
    if (state.selected < 0) info.textContent = "Click a robot to see its 2 m sensing range and neighbours.";
  }

  function frameOf(t) { // the last frame at or before t
    let lo = 0, hi = S - 1;
    while (lo < hi) {
      const mid = (lo + hi + 1) >> 1;
      if (time[mid] <= t + 1e-6) lo = mid; else hi = mid - 1;
    }
    return lo;
  }

  function seek(f) {
    state.frame = Math.max(0, Math.min(S - 1, Math.round(f)));
    state.simTime = time[state.frame];
    draw();
  }

  // ---- playback: simulated seconds advance by real seconds × speed -------------------------------
  function tick(now) {
    if (!state.playing) return;
    if (state.last !== null) {
      const real = Math.min(0.25, (now - state.last) / 1000); // a hidden tab does not jump ahead
      state.simTime += real * Number(speedSelect.value);
    }
    state.last = now;
    if (state.simTime >= time[S - 1]) {
      state.simTime = time[S - 1];
      state.frame = S - 1;
      pause();
      draw();
      return;
    }
    state.frame = frameOf(state.simTime);
    draw();
    requestAnimationFrame(tick);
  }
  function play() {
    if (state.playing) return;
    if (state.frame >= S - 1) seek(0); // play again from the start
    state.playing = true;
    state.last = null;
    playButton.textContent = "Pause";
    requestAnimationFrame(tick);
  }
  function pause() {
    state.playing = false;
    playButton.textContent = "Play";
  }
  const toggle = () => (state.playing ? pause() : play());

  // ---- input -------------------------------------------------------------------------------------
  playButton.addEventListener("click", toggle);
  timeline.addEventListener("input", () => { pause(); seek(Number(timeline.value)); });
  trailsBox.addEventListener("change", draw);
  sensingBox.addEventListener("change", draw);
  document.addEventListener("keydown", (ev) => {
    if (ev.target === speedSelect) return;
    const step = ev.shiftKey ? 10 : 1;
    const actions = {
      " ": toggle, ArrowRight: () => { pause(); seek(state.frame + step); },
      ArrowLeft: () => { pause(); seek(state.frame - step); },
      Home: () => { pause(); seek(0); }, End: () => { pause(); seek(S - 1); },
    };
    if (!(ev.key in actions)) return;
    ev.preventDefault(); // no page scroll, no second toggle by a focused button or slider
    actions[ev.key]();
  });
  document.addEventListener("keyup", (ev) => { if (ev.key === " ") ev.preventDefault(); });
  canvas.addEventListener("click", (ev) => {
    const rect = canvas.getBoundingClientRect(), x = ev.clientX - rect.left, y = ev.clientY - rect.top;
    let best = -1, bestD = 12; // pick the nearest robot within 12 px
    drawn.forEach(([px, py], i) => {
      const d = Math.hypot(px - x, py - y);
      if (d < bestD) { best = i; bestD = d; }
    });
    state.selected = best;
    draw();
  });
  charts.forEach((ch) => ch.el.addEventListener("click", (ev) => {
    const rect = ch.el.getBoundingClientRect();
    const frac = (ev.clientX - rect.left - ch.box.l) / ch.box.w;
    pause();
    seek(frameOf(Math.max(0, Math.min(1, frac)) * tEnd()));
  }));
  function resize() {
    layout();
    charts.forEach(renderChart);
    draw();
  }
  window.addEventListener("resize", resize);
  resize();

  // ---- test hook ---------------------------------------------------------------------------------
  window.hetswarmViewer = {
    get frame() { return state.frame; },
    get time() { return state.simTime; }, // simulated seconds shown (between frames while playing)
    get playing() { return state.playing; },
    nFrames: S,
    seek, play, pause,
    seekTime(t) { // show simulated time t, between frames if need be (as playback does)
      state.simTime = Math.max(time[0], Math.min(time[S - 1], t));
      state.frame = frameOf(state.simTime);
      draw();
    },
    select(i) { state.selected = i; draw(); },
    robotsOnCanvas: () => drawn.map((p) => p.slice()), // CSS pixels from the canvas's top-left
    worldToCanvas: (x, y) => toCanvas(x, y),
    fieldLoaded: () => fieldImage.complete && fieldImage.naturalWidth > 0,
  };
})();
