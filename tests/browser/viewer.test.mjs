// The viewer in a real browser: Debian's Chromium driven by playwright-core (no browser is
// downloaded). Needs the release binary (`cargo build --release`); run by `.ci/browser.sh`.
//
//   ISLC=path/to/islc          the binary [default: ../../target/release/islc]
//   ISLC_BROWSER=path          Chromium [default: /usr/bin/chromium]
//   ISLC_VIEW_DIR=DIR          also measure first paint and slider steps on this results
//                              directory (e.g. the reference scenario's full-grid results)
//   ISLC_SCREENSHOTS=DIR       write the screenshots the guide shows
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { spawn, execFileSync } from "node:child_process";
import { mkdtempSync, rmSync, existsSync } from "node:fs";
import { tmpdir } from "node:os";
import { join, resolve, dirname } from "node:path";
import { fileURLToPath } from "node:url";
import { createInterface } from "node:readline";
import { chromium } from "playwright-core";

const here = dirname(fileURLToPath(import.meta.url));
const root = resolve(here, "../..");
const islc = process.env.ISLC || join(root, "target/release/islc");
const work = mkdtempSync(join(tmpdir(), "islc-browser-"));
const cache = join(work, "cache");
const shots = process.env.ISLC_SCREENSHOTS;
let browser;
const children = [];

function run(...args) {
  return execFileSync(islc, args, { cwd: root, stdio: ["ignore", "pipe", "pipe"] }).toString();
}
function verify(example, extra = []) {
  const out = join(work, example);
  try {
    run("verify", `examples/${example}.isl`, "--out", out, "--cache", cache, "--quiet", ...extra);
  } catch (e) {
    if (e.status !== 3) throw e; // 3: some vehicle infeasible, still a results directory
  }
  return out;
}
/** Start a command that prints `PREFIX http://…` on stdout; resolves to that URL. */
function serveUrl(args, prefix) {
  const child = spawn(islc, args, { cwd: root, stdio: ["ignore", "pipe", "inherit"] });
  children.push(child);
  const lines = createInterface({ input: child.stdout });
  return new Promise((ok, fail) => {
    child.on("exit", (code) => fail(new Error(`islc ${args[0]} exited with ${code}`)));
    lines.on("line", (l) => { if (l.startsWith(prefix)) ok(l.slice(prefix.length).trim()); });
  });
}
async function openPage(url, { offline = false } = {}) {
  const context = await browser.newContext({ viewport: { width: 1400, height: 1000 } });
  const errors = [];
  if (offline) {
    await context.setOffline(true);
    await context.route(/^https?:/, (r) => { errors.push(`fetched ${r.request().url()}`); return r.abort(); });
  }
  const page = await context.newPage();
  page.on("console", (m) => { if (m.type() === "error") errors.push(m.text()); });
  page.on("pageerror", (e) => errors.push(String(e)));
  await page.goto(url);
  assert.equal(await page.evaluate(() => window.islc.ready), true, `the page boots: ${errors.join("; ")}`);
  return { page, context, errors };
}
/** The canvas pixel at cell (ix, iy) as [r, g, b]. */
async function pixel(page, ix, iy) {
  return page.evaluate(([ix, iy]) => {
    const [px, py] = window.islc.cellToPixel(ix, iy);
    return Array.from(document.getElementById("map").getContext("2d").getImageData(px, py, 1, 1).data.slice(0, 3));
  }, [ix, iy]);
}
/** Run `action` and wait for the frame it draws (the wait is armed before the action, so a
 *  draw that finishes at once is not missed). */
async function drawnBy(page, action) {
  await page.evaluate(() => { window.__islcDrawn = window.islc.nextFrame(); });
  await action();
  await page.evaluate(() => window.__islcDrawn);
}
async function stepTo(page, t) {
  await page.evaluate((t) => window.islc.step(t), t);
}
function bitsOf(bytes, n) {
  return Array.from({ length: n }, (_, i) => (bytes[i >> 3] >> (i & 7)) & 1);
}
/** Every layer's mask at sample t, as the server gives it. */
async function frameLayers(base, scene, t, slice = "") {
  const r = await fetch(`${base}api/frame?t=${t}&slice=${encodeURIComponent(slice)}`);
  assert.equal(r.status, 200);
  const bytes = new Uint8Array(await r.arrayBuffer());
  const mb = scene.mask_bytes, n = scene.x.n * scene.y.n;
  return scene.layers.map((_, i) => bitsOf(bytes.subarray(i * mb, (i + 1) * mb), n));
}

before(async () => {
  browser = await chromium.launch({
    executablePath: process.env.ISLC_BROWSER || "/usr/bin/chromium",
    args: ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
      "--disable-component-update", "--disable-sync"],
  });
});
after(async () => {
  for (const c of children) c.kill("SIGTERM");
  if (browser) await browser.close();
  rmSync(work, { recursive: true, force: true });
});

test("every example opens without console errors and draws its first frame", async () => {
  for (const [example, extra] of [["crossing_2d", []], ["dubins_merge", []], ["four_way", ["--grid-scale", "0.5"]],
    ["t_intersection", ["--grid-scale", "0.4"]]]) {
    const dir = verify(example, extra);
    const url = await serveUrl(["view", dir], "islc view: ");
    const { page, context, errors } = await openPage(url);
    const s = await page.evaluate(() => ({ drawn: window.islc.state.drawn, vehicles: document.querySelectorAll("#vehicles tbody tr").length }));
    assert.ok(s.drawn >= 1, `${example}: a frame is drawn`);
    assert.ok(s.vehicles >= 2, `${example}: the vehicles are listed`);
    assert.deepEqual(errors, [], `${example}: no console errors`);
    await context.close();
  }
});

test("the slider moves the frame: a corridor cell changes colour at the sample its corridor arrives", async () => {
  const dir = verify("crossing_2d");
  run("simulate", dir, "--joint", "--samples", "4");
  const url = await serveUrl(["view", dir], "islc view: ");
  const scene = await (await fetch(`${url}api/scene`)).json();
  const corridor = scene.layers.findIndex((l) => l.kind === "corridor" && l.vehicle === "A");
  assert.ok(corridor >= 0);
  // A cell where only A's corridor changes between two samples (off, then on).
  let found = null;
  let prev = await frameLayers(url, scene, 0);
  for (let t = 1; t < scene.times.length && !found; t++) {
    const cur = await frameLayers(url, scene, t);
    for (let i = 0; i < cur[corridor].length && !found; i++) {
      const others = cur.every((l, j) => j === corridor || l[i] === prev[j][i]);
      const road = scene.road ? bitsOf(Uint8Array.from(atob(scene.road), (c) => c.charCodeAt(0)), cur[0].length)[i] : 1;
      if (!prev[corridor][i] && cur[corridor][i] && others && road) found = { t, i };
    }
    prev = cur;
  }
  assert.ok(found, "the corridor arrives somewhere");
  const { page, context, errors } = await openPage(url);
  await page.evaluate(() => { document.getElementById("show-traj").checked = false; });
  const ix = Math.floor(found.i / scene.y.n), iy = found.i % scene.y.n;
  await stepTo(page, found.t - 1);
  const before = await pixel(page, ix, iy);
  await stepTo(page, found.t);
  const at = await pixel(page, ix, iy);
  assert.notDeepEqual(at, before, `cell (${ix}, ${iy}) changes colour at sample ${found.t}`);
  // The time slider itself: an input event at that sample draws the same pixel.
  await stepTo(page, found.t - 1);
  await drawnBy(page, () => page.evaluate((t) => {
    const s = document.getElementById("time");
    s.value = String(t);
    s.dispatchEvent(new Event("input"));
  }, found.t));
  assert.deepEqual(await pixel(page, ix, iy), at, "the slider draws the sample");
  // The joint trajectories are drawn when shown.
  assert.ok(await page.evaluate(() => window.islc.state.trajectories.tracks.length) >= 2);
  // A click answers the query at that point.
  const [px, py] = await page.evaluate(([ix, iy]) => window.islc.cellToPixel(ix, iy), [ix, iy]);
  const box = await page.locator("#map").boundingBox();
  const scale = box.width / (await page.evaluate(() => document.getElementById("map").width));
  await page.mouse.click(box.x + px * scale, box.y + py * scale);
  // The answer, or the error the page shows instead.
  await page.waitForFunction(() => !document.getElementById("query").textContent.startsWith("Click the map"), null, { timeout: 10000 });
  const q = await page.textContent("#query");
  assert.match(q, /value -?\d[\s\S]*admissible/, `the query's answer: ${q}`);
  if (shots) {
    await stepTo(page, found.t);
    await page.evaluate(() => { document.getElementById("show-traj").checked = true; });
    await stepTo(page, Math.min(found.t + 3, scene.times.length - 1));
    await page.screenshot({ path: join(shots, "view-crossing.png") });
  }
  assert.deepEqual(errors, []);
  await context.close();
});

test("a slice of θ redraws the satisfaction sets", async () => {
  const dir = verify("dubins_merge");
  const url = await serveUrl(["view", dir], "islc view: ");
  const scene = await (await fetch(`${url}api/scene`)).json();
  assert.equal(scene.slice_axes.length, 1);
  const axis = scene.slice_axes[0];
  const t = Math.floor(scene.times.length / 3);
  const projected = await frameLayers(url, scene, t);
  const sat = scene.layers.findIndex((l) => l.kind === "satisfaction");
  // A node of θ and a cell where the slice and the projection differ, the other layers not.
  let found = null;
  for (let k = 0; k < axis.values.length && !found; k++) {
    const sliced = await frameLayers(url, scene, t, `${axis.name}:${k}`);
    const i = sliced[sat].findIndex((b, i) => b !== projected[sat][i]
      && scene.layers.every((_, j) => j === sat || sliced[j][i] === projected[j][i]));
    if (i >= 0) found = { k, i };
  }
  assert.ok(found, "some θ slice differs from the projection");
  const { page, context, errors } = await openPage(url);
  const ix = Math.floor(found.i / scene.y.n), iy = found.i % scene.y.n;
  await stepTo(page, t);
  const before = await pixel(page, ix, iy);
  await drawnBy(page, () => page.selectOption(`select[data-axis="${axis.name}"]`, String(found.k)));
  assert.notDeepEqual(await pixel(page, ix, iy), before, "the slice redraws the cell");
  if (shots) await page.screenshot({ path: join(shots, "view-slice.png") });
  assert.deepEqual(errors, []);
  await context.close();
});

test("the exported file opens offline and draws the same frames", async () => {
  const dir = verify("dubins_merge");
  const file = join(work, "report.html");
  run("view", dir, "--export", file);
  assert.ok(existsSync(file));
  const url = await serveUrl(["view", dir], "islc view: ");
  const live = await openPage(url);
  const off = await openPage(`file://${file}`, { offline: true });
  const scene = await (await fetch(`${url}api/scene`)).json();
  const cells = [[0, 0], [Math.floor(scene.x.n / 2), Math.floor(scene.y.n / 2)], [3, scene.y.n - 4]];
  for (const t of [0, Math.floor(scene.times.length / 2), scene.times.length - 1]) {
    await stepTo(live.page, t);
    await stepTo(off.page, t);
    for (const [ix, iy] of cells) {
      assert.deepEqual(await pixel(off.page, ix, iy), await pixel(live.page, ix, iy), `sample ${t}, cell (${ix}, ${iy})`);
    }
  }
  // One slice axis at a time in an export: the same pixels as the live slice.
  const axis = scene.slice_axes[0].name;
  for (const p of [live.page, off.page]) {
    await drawnBy(p, () => p.selectOption(`select[data-axis="${axis}"]`, "3"));
  }
  for (const [ix, iy] of cells) {
    assert.deepEqual(await pixel(off.page, ix, iy), await pixel(live.page, ix, iy), `θ node 3, cell (${ix}, ${iy})`);
  }
  assert.deepEqual(off.errors, [], "no console errors and nothing fetched offline");
  assert.deepEqual(live.errors, []);
  await live.context.close();
  await off.context.close();
});

test("the manager's page shows a reservation within a second of its admission", async () => {
  const db = join(work, "manager.db");
  const url = await serveUrl(["serve", "examples/crossing_2d.isl", "--listen", "127.0.0.1:0", "--db", db,
    "--cache", cache], "islc serve: listening on ");
  const base = url.endsWith("/") ? url : `${url}/`;
  for (;;) {
    const h = await (await fetch(`${base}health`)).json();
    if (h.status === "ready") break;
    await new Promise((r) => setTimeout(r, 100));
  }
  const { page, context, errors } = await openPage(base);
  const sent = Date.now();
  const r = await fetch(`${base}requests`, {
    method: "POST", headers: { "content-type": "application/json" },
    body: JSON.stringify({ route: "A", earliest_departure: 0, id: "car-1" }),
  });
  const answer = await r.json();
  assert.equal(answer.admitted, true, JSON.stringify(answer));
  const admitted = Date.now();
  await page.waitForSelector('#vehicles tr[data-id="car-1"]', { timeout: 1000 });
  // Its corridor is on the map at the clock (the latest request's time): a cell of its first
  // sample is drawn in the reservation's colour.
  const cells = await (await fetch(`${base}cells/car-1`)).json();
  const scene = await page.evaluate(() => ({ n: window.islc.state.scene.x.n * window.islc.state.scene.y.n, ny: window.islc.state.scene.y.n }));
  const first = bitsOf(Uint8Array.from(atob(cells.masks), (c) => c.charCodeAt(0)), scene.n);
  const i = first.findIndex((b) => b);
  assert.ok(i >= 0, "the reservation has cells at its first sample");
  const px = await pixel(page, Math.floor(i / scene.ny), i % scene.ny);
  assert.ok(px[0] < 200 || px[1] < 200 || px[2] < 200, `the corridor is drawn: ${px}`);
  await page.waitForFunction(() => document.querySelectorAll("#events li").length >= 1, null, { timeout: 1000 });
  const shown = Date.now() - admitted;
  console.log(`# manager page: the reservation shown ${shown} ms after its admission (${admitted - sent} ms to admit)`);
  assert.ok(shown <= 1000, `${shown} ms`);
  // The metrics panel follows within its 2 s poll.
  await page.waitForFunction(() => /^islc_active_reservations 1$/m.test(document.getElementById("metrics").textContent), null, { timeout: 3000 });
  if (shots) await page.screenshot({ path: join(shots, "view-manager.png") });
  assert.deepEqual(errors, []);
  await context.close();
});

test("first paint and slider steps (measured, reported)", async () => {
  const dir = process.env.ISLC_VIEW_DIR || verify("t_intersection", ["--grid-scale", "0.4"]);
  const url = await serveUrl(["view", dir], "islc view: ");
  const context = await browser.newContext({ viewport: { width: 1400, height: 1000 } });
  const page = await context.newPage();
  const started = Date.now();
  await page.goto(url);
  await page.evaluate(() => window.islc.ready);
  const paint = await page.evaluate(() => window.islc.state.firstPaint);
  const loadMs = Date.now() - started;
  const steps = await page.evaluate(async () => {
    const n = window.islc.state.scene.times.length, out = [];
    for (let t = 1; t < n; t++) {
      const t0 = performance.now();
      await window.islc.step(t);
      out.push(performance.now() - t0);
    }
    return out.sort((a, b) => a - b);
  });
  const median = steps[Math.floor(steps.length / 2)], worst = steps[steps.length - 1];
  console.log(`# ${dir}: first paint ${paint.toFixed(0)} ms after navigation (${loadMs} ms to ready), slider step median ${median.toFixed(1)} ms, worst ${worst.toFixed(1)} ms over ${steps.length}`);
  assert.ok(paint > 0 && steps.length > 0);
  if (shots && process.env.ISLC_VIEW_DIR) {
    await page.evaluate(async () => {
      const s = window.islc.state.scene;
      await window.islc.step(s.times.findIndex((t) => t >= 2.6 - 1e-9));
    });
    await page.screenshot({ path: join(shots, "view_reference.png") });
  }
  await context.close();
});
