// islc view: the page of `islc view DIR`, of its `--export` file and of `islc serve` at `/`.
// One script, no dependencies. A mask is one bit per x–y cell, cell (ix, iy) at bit
// ix·ny + iy, least significant bit first (set: the value there is ≤ 0, inside the set).
"use strict";
(function () {
  const BOOT = window.ISLC_BOOT || { mode: "results" };
  const PALETTE = [[31, 119, 180], [255, 127, 14], [44, 160, 44], [148, 103, 189], [140, 86, 75],
    [227, 119, 194], [23, 190, 207], [188, 189, 34], [127, 127, 127]];
  const DANGER = [200, 0, 40];
  const $ = (id) => document.getElementById(id);
  const canvas = $("map");
  const ctx = canvas.getContext("2d");
  const state = {
    scene: null, t: 0, slice: [], frames: new Map(), shown: {}, queryVehicle: null,
    trajectories: null, marker: null, playing: null, drawn: 0, firstPaint: null, lastStepMs: null,
    // manager mode
    clock: 0, reservations: [], cells: new Map(), lastEvent: 0, latest: null,
  };
  const api = { frameDrawn: [] };

  function status(msg) { $("status").textContent = msg || ""; }
  function fail(e) { console.error(e); status(String(e && e.message ? e.message : e)); }

  function b64bytes(s) {
    const bin = atob(s);
    const out = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
    return out;
  }
  function bit(mask, i) { return (mask[i >> 3] >> (i & 7)) & 1; }
  function colour(i) { return PALETTE[i % PALETTE.length]; }
  function css([r, g, b], a) { return `rgba(${r},${g},${b},${a === undefined ? 1 : a})`; }
  function fmt(x, d) { return x === null || x === undefined ? "–" : Number(x).toFixed(d === undefined ? 2 : d); }
  function secs(x) { return `${fmt(x, 2)} s`; }
  function win(w) { return w ? `${fmt(w[0], 1)}–${fmt(w[1], 1)} s` : "–"; }

  // ---- geometry: world ↔ canvas ----------------------------------------------------------------
  function spacing(a) { return (a.hi - a.lo) / Math.max(a.n - 1, 1); }
  function layout() {
    const { x, y } = state.scene;
    const hx = spacing(x), hy = spacing(y);
    // The cells' outer edges: half a cell beyond the first and last nodes.
    const x0 = x.lo - hx / 2, x1 = x.hi + hx / 2, y0 = y.lo - hy / 2, y1 = y.hi + hy / 2;
    const w = 720, h = Math.max(120, Math.round(720 * (y1 - y0) / (x1 - x0)));
    if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
    state.geo = { x0, x1, y0, y1, sx: w / (x1 - x0), sy: h / (y1 - y0), hx, hy };
  }
  function toPx([wx, wy]) { const g = state.geo; return [(wx - g.x0) * g.sx, (g.y1 - wy) * g.sy]; }
  function toWorld(px, py) { const g = state.geo; return [g.x0 + px / g.sx, g.y1 - py / g.sy]; }
  function cellToPixel(ix, iy) {
    const { x, y } = state.scene;
    return toPx([x.lo + ix * spacing(x), y.lo + iy * spacing(y)]).map(Math.round);
  }

  // ---- drawing ----------------------------------------------------------------------------------
  const cellCanvas = document.createElement("canvas");
  function drawMasks(layers) {
    // layers: [{mask, rgb, alpha}], composited at one pixel per cell, then scaled up.
    const { x, y } = state.scene;
    const nx = x.n, ny = y.n;
    cellCanvas.width = nx; cellCanvas.height = ny;
    const c = cellCanvas.getContext("2d");
    const img = c.createImageData(nx, ny);
    const px = img.data;
    for (let i = 0; i < nx * ny; i++) {
      const ix = Math.floor(i / ny), iy = i % ny;
      let r = 255, g = 255, b = 255;
      for (const l of layers) {
        if (l.mask && bit(l.mask, i)) {
          r = r * (1 - l.alpha) + l.rgb[0] * l.alpha;
          g = g * (1 - l.alpha) + l.rgb[1] * l.alpha;
          b = b * (1 - l.alpha) + l.rgb[2] * l.alpha;
        }
      }
      const o = ((ny - 1 - iy) * nx + ix) * 4;
      px[o] = r; px[o + 1] = g; px[o + 2] = b; px[o + 3] = 255;
    }
    c.putImageData(img, 0, 0);
    ctx.imageSmoothingEnabled = false;
    ctx.drawImage(cellCanvas, 0, 0, canvas.width, canvas.height);
  }
  function polygon(points, stroke, dash, fill) {
    if (!points || !points.length) return;
    ctx.beginPath();
    points.forEach((p, k) => { const [a, b] = toPx(p); if (k) ctx.lineTo(a, b); else ctx.moveTo(a, b); });
    ctx.closePath();
    if (fill) { ctx.fillStyle = fill; ctx.fill(); }
    ctx.setLineDash(dash || []); ctx.strokeStyle = stroke; ctx.lineWidth = 2; ctx.stroke(); ctx.setLineDash([]);
  }
  function circle(p, r, stroke, fill) {
    const [a, b] = toPx(p);
    ctx.beginPath();
    ctx.arc(a, b, Math.max(r * state.geo.sx, 2), 0, 2 * Math.PI);
    if (fill) { ctx.fillStyle = fill; ctx.fill(); }
    if (stroke) { ctx.strokeStyle = stroke; ctx.lineWidth = 1.5; ctx.stroke(); }
  }
  function trackAt(tr, t) {
    const n = tr.t.length;
    if (t <= tr.t[0]) return tr.xy[0];
    if (t >= tr.t[n - 1]) return tr.xy[n - 1];
    let k = 0;
    while (k < n - 2 && tr.t[k + 1] <= t) k++;
    const w = (t - tr.t[k]) / (tr.t[k + 1] - tr.t[k] || 1);
    return [tr.xy[k][0] + w * (tr.xy[k + 1][0] - tr.xy[k][0]), tr.xy[k][1] + w * (tr.xy[k + 1][1] - tr.xy[k][1])];
  }

  // ---- results and export: frames --------------------------------------------------------------
  function sliceString() {
    return state.slice.map((k, j) => (k === null ? null : `${state.scene.slice_axes[j].name}:${k}`))
      .filter((s) => s).join(",");
  }
  let exportMasks = null;
  function exportFrame(t) {
    // The export's layout: sample by sample, layer by layer; a satisfaction layer holds the
    // projection, then each node of each slice axis (the other axes projected).
    const s = state.scene, mb = s.mask_bytes;
    const stride = (l) => (l.kind === "satisfaction" ? 1 + s.slice_axes.reduce((n, a) => n + a.values.length, 0) : 1);
    const perSample = s.layers.reduce((n, l) => n + stride(l), 0);
    const out = new Uint8Array(mb * s.layers.length);
    let at = t * perSample;
    const held = state.slice.findIndex((k) => k !== null);
    s.layers.forEach((l, i) => {
      let k = at;
      if (l.kind === "satisfaction" && held >= 0) {
        k += 1 + s.slice_axes.slice(0, held).reduce((n, a) => n + a.values.length, 0) + state.slice[held];
      }
      out.set(exportMasks.subarray(k * mb, (k + 1) * mb), i * mb);
      at += stride(l);
    });
    return out;
  }
  async function frame(t) {
    const key = `${t}|${sliceString()}`;
    let f = state.frames.get(key);
    if (!f) {
      if (BOOT.mode === "export") {
        f = exportFrame(t);
      } else {
        const r = await fetch(`api/frame?t=${t}&slice=${encodeURIComponent(sliceString())}`);
        if (!r.ok) throw new Error((await r.json()).error.message);
        f = new Uint8Array(await r.arrayBuffer());
      }
      if (state.frames.size > 400) state.frames.clear();
      state.frames.set(key, f);
    }
    return f;
  }

  async function drawResults() {
    const started = performance.now();
    const s = state.scene, t = state.t, mb = s.mask_bytes;
    const f = await frame(t);
    if (t !== state.t) return; // a later step is being drawn
    const layers = [];
    if (s.road) layers.push({ mask: state.road, rgb: [222, 222, 222], alpha: 1 });
    s.layers.forEach((l, i) => {
      const v = s.vehicles.findIndex((x) => x.name === l.vehicle);
      if (!state.shown[`${l.vehicle}.${l.kind}`]) return;
      const mask = f.subarray(i * mb, (i + 1) * mb);
      const rgb = l.kind === "danger" ? DANGER : colour(v);
      const alpha = l.kind === "satisfaction" ? 0.3 : l.kind === "corridor" ? 0.6 : 0.45;
      layers.push({ mask, rgb, alpha, order: l.kind === "satisfaction" ? 0 : l.kind === "corridor" ? 1 : 2 });
    });
    layers.sort((a, b) => (a.order || 0) - (b.order || 0));
    drawMasks(layers);
    const now = s.times[t];
    for (const b of s.boxes) {
      const v = s.vehicles.findIndex((x) => x.name === b.vehicle);
      polygon(b.polygon, css(colour(v)), b.kind === "exit" ? [6, 4] : null);
    }
    s.vehicles.forEach((v) => {
      const r = v.reason;
      if (!r || !r.region) return;
      if (r.times && (now < r.times[0] - 1e-9 || now > r.times[1] + 1e-9)) return;
      const { x, y } = r.region;
      polygon([[x[0], y[0]], [x[1], y[0]], [x[1], y[1]], [x[0], y[1]]], "#b00020", [3, 3], "rgba(176,0,32,0.08)");
    });
    if (state.trajectories && $("show-traj") && $("show-traj").checked) {
      const tj = state.trajectories;
      for (const tr of tj.tracks) {
        const v = s.vehicles.findIndex((x) => x.name === tr.vehicle);
        const veh = s.vehicles[v] || {};
        if (now < tr.t[0] - 1e-9) continue;
        ctx.beginPath();
        tr.xy.forEach((p, k) => {
          if (tr.t[k] > now) return;
          const [a, b] = toPx(p); if (k) ctx.lineTo(a, b); else ctx.moveTo(a, b);
        });
        const p = trackAt(tr, now);
        const [a, b] = toPx(p); ctx.lineTo(a, b);
        ctx.strokeStyle = css(colour(v)); ctx.lineWidth = 2; ctx.stroke();
        const gone = now > tr.t[tr.t.length - 1] + 1e-9;
        if (!gone) {
          circle(p, veh.footprint || 0, css(colour(v)), css(colour(v), 0.8));
          circle(p, (veh.footprint || 0) + tj.clearance / 2, css(colour(v), 0.9), null);
        }
      }
    }
    if (state.marker) circle(state.marker, 0, "#000", "#000");
    $("clock").textContent = `t = ${fmt(now, 2)} s  (${t + 1}/${s.times.length})`;
    state.drawn++;
    state.lastStepMs = performance.now() - started;
    if (state.firstPaint === null) state.firstPaint = performance.now();
    for (const w of api.frameDrawn.splice(0)) w();
  }

  function step(t) {
    state.t = Math.max(0, Math.min(t, state.scene.times.length - 1));
    $("time").value = String(state.t);
    return draw().then(() => {
      // Fetch the next frame while this one is looked at.
      if (BOOT.mode === "results" && state.t + 1 < state.scene.times.length) frame(state.t + 1).catch(() => {});
    });
  }
  function draw() { return (BOOT.mode === "manager" ? drawManager() : drawResults()).catch(fail); }

  function buildVehicles() {
    const s = state.scene, body = $("vehicles").tBodies[0];
    body.innerHTML = "";
    s.vehicles.forEach((v, i) => {
      const tr = document.createElement("tr");
      const kinds = s.layers.filter((l) => l.vehicle === v.name).map((l) => l.kind);
      const boxes = kinds.map((k) => {
        const key = `${v.name}.${k}`;
        if (state.shown[key] === undefined) state.shown[key] = true;
        return `<label><input type="checkbox" data-layer="${key}" ${state.shown[key] ? "checked" : ""}> ${k}</label>`;
      }).join(" ");
      const verdict = v.feasible === null ? "" : v.feasible ? '<span class="yes">feasible</span>' : '<span class="no">infeasible</span>';
      const reason = v.reason ? `<div class="reason">${escapeHtml(v.reason.message)}</div>` : "";
      const m = v.margins ? `<div class="reason">safety distance ${fmt(v.margins.total, 3)} m</div>` : "";
      tr.innerHTML = `<td><input type="radio" name="qv" value="${v.name}" ${i === 0 ? "checked" : ""} title="query this vehicle"></td>
        <td><span class="swatch" style="background:${css(colour(i))}"></span> <b>${v.name}</b></td>
        <td>${verdict} ${v.entry_fraction === null ? "" : `entry ${fmt(100 * v.entry_fraction, 1)}%`}
        <div class="reason">depart ${win(v.departure)}, arrive ${win(v.arrival)}</div>${m}${reason}</td>
        <td>${boxes}</td>`;
      body.appendChild(tr);
    });
    state.queryVehicle = s.vehicles.length ? s.vehicles[0].name : null;
    body.querySelectorAll("input[data-layer]").forEach((el) => el.addEventListener("change", () => {
      state.shown[el.dataset.layer] = el.checked; draw();
    }));
    body.querySelectorAll("input[name=qv]").forEach((el) => el.addEventListener("change", () => { state.queryVehicle = el.value; }));
    $("legend").innerHTML = '<span>filled: corridor cells</span><span>light: satisfaction set</span>' +
      `<span style="color:${css(DANGER)}">red: danger set</span><span>solid box: entry, dashed: exit</span>`;
  }
  function escapeHtml(s) { return String(s).replace(/[&<>"]/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;" }[c])); }

  function buildSlices() {
    const s = state.scene, el = $("slices");
    el.innerHTML = "";
    state.slice = s.slice_axes.map(() => null);
    s.slice_axes.forEach((a, j) => {
      const label = document.createElement("label");
      label.textContent = `${a.name} (${a.unit})`;
      const sel = document.createElement("select");
      sel.dataset.axis = a.name;
      sel.innerHTML = `<option value="">all (projected)</option>` +
        a.values.map((v, k) => `<option value="${k}">${fmt(v, 3)}</option>`).join("");
      sel.addEventListener("change", () => {
        state.slice[j] = sel.value === "" ? null : Number(sel.value);
        if (BOOT.mode === "export" && state.slice[j] !== null) {
          // An exported file holds slices along one axis at a time.
          state.slice.forEach((_, i) => { if (i !== j) state.slice[i] = null; });
          el.querySelectorAll("select").forEach((o, i) => { if (i !== j) o.value = ""; });
        }
        draw();
      });
      el.appendChild(label); el.appendChild(sel);
    });
  }

  async function onClick(ev) {
    const r = canvas.getBoundingClientRect();
    const [wx, wy] = toWorld((ev.clientX - r.left) * canvas.width / r.width, (ev.clientY - r.top) * canvas.height / r.height);
    state.marker = [wx, wy];
    if (BOOT.mode !== "results") {
      $("query").textContent = BOOT.mode === "export"
        ? `x = ${fmt(wx, 3)}, y = ${fmt(wy, 3)}: queries need the viewer's server (islc view DIR)`
        : `x = ${fmt(wx, 3)}, y = ${fmt(wy, 3)}`;
      draw();
      return;
    }
    draw();
    try {
      const q = `api/query?vehicle=${encodeURIComponent(state.queryVehicle)}&t=${state.t}&x=${wx}&y=${wy}&slice=${encodeURIComponent(sliceString())}`;
      const resp = await fetch(q);
      const a = await resp.json();
      if (!resp.ok) { $("query").textContent = a.error.message; return; }
      const lines = [
        `${a.vehicle} at t = ${fmt(a.time, 2)} s`,
        a.state.map(([n, v]) => `${n}=${fmt(v, 3)}`).join(", "),
        `value ${fmt(a.query.value, 4)} (${a.query.inside ? "inside" : "outside"} the satisfaction set)`,
        `optimal ${a.inputs.map((u, k) => `${u.name}=${fmt(a.query.optimal[k], 3)} ${u.unit}`).join(", ")}`,
        "admissible (the others optimal):",
        ...a.inputs.map((u, k) => {
          const iv = a.query.intervals[k];
          return `  ${u.name} ${iv ? `[${fmt(iv[0], 3)}, ${fmt(iv[1], 3)}]` : "empty"} ${u.unit} of [${u.lo}, ${u.hi}]`;
        }),
      ];
      $("query").textContent = lines.join("\n");
    } catch (e) { fail(e); }
  }

  function startResults(scene) {
    state.scene = scene;
    document.title = `islc view: ${scene.title}`;
    $("title").textContent = scene.title;
    const ok = scene.vehicles.filter((v) => v.feasible).length;
    $("summary").textContent = `${ok} of ${scene.vehicles.length} vehicles feasible · ${scene.times.length} samples · grid ${scene.x.n}×${scene.y.n} in x–y`;
    state.road = scene.road ? b64bytes(scene.road) : null;
    layout();
    buildVehicles();
    buildSlices();
    $("time").max = String(scene.times.length - 1);
    $("time").addEventListener("input", () => step(Number($("time").value)));
    $("play").addEventListener("click", togglePlay);
    canvas.addEventListener("click", onClick);
  }
  function togglePlay() {
    if (state.playing) { clearInterval(state.playing); state.playing = null; $("play").textContent = "▶"; return; }
    $("play").textContent = "⏸";
    const last = BOOT.mode === "manager" ? Number($("time").max) : state.scene.times.length - 1;
    state.playing = setInterval(() => {
      const next = Number($("time").value) + 1;
      if (next > last) { togglePlay(); return; }
      if (BOOT.mode === "manager") { $("follow").checked = false; setClock(next); } else step(next);
    }, 200);
  }
  function buildTrajectories(tj) {
    state.trajectories = tj;
    $("traj-title").hidden = false;
    const c = tj.closest ? `; closest: ${tj.closest.a}–${tj.closest.b} ${fmt(tj.closest.distance, 3)} m at ${fmt(tj.closest.at, 2)} s` : "";
    $("traj").innerHTML = `<label><input id="show-traj" type="checkbox" checked> scenario ${tj.index} of ${tj.scenarios}
      (${tj.scenarios_passed} passed)${c}; discs: footprints, circles: clearance/2</label>`;
    $("show-traj").addEventListener("change", draw);
  }

  async function bootResults() {
    const r = await fetch("api/scene");
    if (!r.ok) throw new Error(`api/scene: ${r.status}`);
    startResults(await r.json());
    if (state.scene.trajectories) {
      const t = await fetch("api/trajectories");
      if (t.ok) buildTrajectories(await t.json());
    }
    await step(0);
  }
  async function bootExport() {
    const packed = b64bytes(BOOT.masks);
    const stream = new Blob([packed]).stream().pipeThrough(new DecompressionStream("deflate"));
    exportMasks = new Uint8Array(await new Response(stream).arrayBuffer());
    if (exportMasks.length !== BOOT.masks_bytes) throw new Error("the embedded masks are damaged");
    startResults(BOOT.scene);
    if (BOOT.trajectories) buildTrajectories(BOOT.trajectories);
    await step(0);
  }

  // ---- manager --------------------------------------------------------------------------------
  async function getJson(url) {
    const r = await fetch(url);
    const body = await r.json();
    if (!r.ok) throw new Error(body.error ? body.error.message : `${url}: ${r.status}`);
    return body;
  }
  function setClock(c) {
    state.clock = c;
    $("time").value = String(c);
    draw();
  }
  async function drawManager() {
    const started = performance.now();
    const m = state.scene;
    const layers = [];
    m.routes.forEach((r, i) => { if (r.mask) layers.push({ mask: r.mask, rgb: colour(i), alpha: 0.12 }); });
    const rows = [];
    for (const res of state.reservations) {
      const cells = state.cells.get(res.id);
      const i = m.routes.findIndex((r) => r.route === res.route);
      if (!cells) continue;
      const k = Math.round((state.clock - cells.origin) / m.step);
      const on = k >= 0 && k < cells.samples;
      if (on) layers.push({ mask: cells.masks.subarray(k * m.mask_bytes, (k + 1) * m.mask_bytes), rgb: colour(i), alpha: 0.7 });
      rows.push(`<tr data-id="${escapeHtml(res.id)}"><td><span class="swatch" style="background:${css(colour(i))}"></span> ${escapeHtml(res.id)}</td>
        <td>${escapeHtml(res.route)}</td><td>depart ${win(res.departure)}</td><td>arrive ${win(res.arrival)}</td><td>${on ? "on the map" : ""}</td></tr>`);
    }
    drawMasks(layers);
    $("vehicles").tBodies[0].innerHTML = rows.join("") || '<tr><td colspan="5">no active reservation</td></tr>';
    $("clock").textContent = `t = ${fmt(state.clock, 1)} s` + (state.latest === null ? "" : ` (latest request ${fmt(state.latest, 1)} s)`);
    state.drawn++;
    state.lastStepMs = performance.now() - started;
    if (state.firstPaint === null) state.firstPaint = performance.now();
    for (const w of api.frameDrawn.splice(0)) w();
  }
  async function poll() {
    try {
      const [res, ev] = await Promise.all([getJson("reservations"), getJson(`events?after=${state.lastEvent}`)]);
      state.latest = res.latest;
      for (const r of res.reservations) {
        if (!state.cells.has(r.id)) {
          const c = await getJson(`cells/${encodeURIComponent(r.id)}`);
          state.cells.set(r.id, { origin: c.origin, samples: c.samples, masks: b64bytes(c.masks) });
        }
      }
      const live = new Set(res.reservations.map((r) => r.id));
      for (const id of [...state.cells.keys()]) if (!live.has(id)) state.cells.delete(id);
      state.reservations = res.reservations;
      for (const e of ev.events) {
        const li = document.createElement("li");
        li.className = e.kind;
        const why = e.reason ? `: ${e.reason.message}` : "";
        li.textContent = `${e.kind} ${e.id} (${e.route}, from ${fmt(e.earliest_departure, 1)} s${e.departure ? `, depart ${win(e.departure)}` : ""})${why}`;
        $("events").prepend(li);
      }
      state.lastEvent = ev.last;
      // The slider spans every reservation's frame.
      const ends = [...state.cells.values()].map((c) => c.origin + (c.samples - 1) * state.scene.step);
      const lo = Math.min(0, ...[...state.cells.values()].map((c) => c.origin));
      const hi = Math.max(state.scene.step * (state.scene.samples - 1), ...ends, state.latest || 0);
      $("time").min = String(Math.floor(lo)); $("time").max = String(Math.ceil(hi));
      if ($("follow").checked && state.latest !== null) state.clock = state.latest;
      await draw();
      status("");
    } catch (e) { status(`the manager does not answer: ${e.message}`); }
    setTimeout(poll, 250);
  }
  async function pollMetrics() {
    try {
      const r = await fetch("metrics");
      const text = await r.text();
      $("metrics").textContent = text.split("\n").filter((l) => l.startsWith("islc_") && !l.includes("_bucket")).join("\n");
    } catch (e) { /* shown by poll */ }
    setTimeout(pollMetrics, 2000);
  }
  async function bootManager() {
    const m = await getJson("map");
    m.mask_bytes = Math.ceil(m.x.n * m.y.n / 8);
    m.routes.forEach((r) => { r.mask = r.lane ? b64bytes(r.lane) : null; });
    state.scene = m;
    document.title = "islc serve";
    $("title").textContent = "islc serve: the manager";
    $("summary").textContent = `${m.routes.length} routes · step ${m.step} s · grid ${m.x.n}×${m.y.n} in x–y`;
    $("follow-box").hidden = false;
    $("query-title").hidden = true; $("query").hidden = true;
    $("events-title").hidden = false; $("metrics-title").hidden = false; $("metrics").hidden = false;
    document.querySelector("#side h2").textContent = "Active reservations";
    $("time").step = "0.1";
    $("time").addEventListener("input", () => { $("follow").checked = false; setClock(Number($("time").value)); });
    $("play").addEventListener("click", togglePlay);
    layout();
    $("legend").innerHTML = m.routes.map((r, i) => `<span><span class="swatch" style="background:${css(colour(i))}"></span> ${escapeHtml(r.route)}</span>`).join("") +
      "<span>light: a route's lane, strong: a reservation's corridor at the clock</span>";
    await drawManager();
    poll();
    pollMetrics();
  }

  // For tests and scripts: where a cell is drawn, how to step, when a frame is drawn.
  window.islc = {
    get state() { return state; },
    cellToPixel,
    step: (t) => step(t),
    setClock,
    nextFrame: () => new Promise((ok) => api.frameDrawn.push(ok)),
    ready: (BOOT.mode === "manager" ? bootManager() : BOOT.mode === "export" ? bootExport() : bootResults())
      .then(() => true, (e) => { fail(e); return false; }),
  };
})();
