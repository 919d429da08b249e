#!/usr/bin/env node
// Drives a headless Chromium (started with --remote-debugging-port=0 and
// --user-data-dir=DIR, on the live page) over the DevTools protocol:
//   node check_page.js DIR SCREENSHOT.png STEPS [RUN.mcap]
// waits until the page's state (window.casPageState()) shows the live run's
// last step with a curve point per step, a drawn map and the robots; saves
// a screenshot; then, with RUN.mcap, opens it in the page (window.casOpenMcap)
// and checks the replay reaches the same. Prints the states as JSON; exits
// 1 with a message otherwise. NODE_PATH must reach `ws`.
"use strict";
const fs = require("fs");
const http = require("http");
const path = require("path");
const { WebSocket } = require("ws");

function fail(msg) {
  console.error(`check_page: ${msg}`);
  process.exit(1);
}
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

async function devtoolsPort(dir) {
  const file = path.join(dir, "DevToolsActivePort");
  for (let i = 0; i < 300; i++) {
    if (fs.existsSync(file)) {
      const port = fs.readFileSync(file, "utf8").split("\n")[0];
      if (port) return Number(port);
    }
    await sleep(100);
  }
  fail("Chromium wrote no DevToolsActivePort in 30 s");
}

function getJson(port, what) {
  return new Promise((resolve, reject) => {
    http.get({ host: "127.0.0.1", port, path: what }, (res) => {
      let body = "";
      res.on("data", (d) => (body += d));
      res.on("end", () => resolve(JSON.parse(body)));
    }).on("error", reject);
  });
}

async function main() {
  const [dir, png, stepsText, mcap] = process.argv.slice(2);
  const steps = Number(stepsText);
  const port = await devtoolsPort(dir);
  let target;
  for (let i = 0; i < 100 && !target; i++) {
    target = (await getJson(port, "/json/list")).find((t) => t.type === "page");
    if (!target) await sleep(100);
  }
  if (!target) fail("no page in the browser");
  const ws = new WebSocket(target.webSocketDebuggerUrl, { maxPayload: 256 << 20 });
  await new Promise((r, j) => (ws.once("open", r), ws.once("error", j)));
  let next = 1;
  const waiting = new Map();
  ws.on("message", (raw) => {
    const m = JSON.parse(raw);
    if (m.id && waiting.has(m.id)) {
      waiting.get(m.id)(m);
      waiting.delete(m.id);
    }
  });
  const call = (method, params = {}) =>
    new Promise((resolve) => {
      const id = next++;
      waiting.set(id, resolve);
      ws.send(JSON.stringify({ id, method, params }));
    });
  const evaluate = async (expr) => {
    const r = await call("Runtime.evaluate", { expression: expr, returnByValue: true, awaitPromise: true });
    if (r.error || r.result.exceptionDetails) fail(`evaluate ${expr.slice(0, 60)}: ${JSON.stringify(r.error || r.result.exceptionDetails)}`);
    return r.result.result.value;
  };
  const state = async () => JSON.parse(await evaluate("JSON.stringify(typeof casPageState === 'function' ? casPageState() : null)"));
  const until = async (what, ok, seconds) => {
    let s;
    for (let i = 0; i < seconds * 10; i++) {
      s = await state();
      if (s && ok(s)) return s;
      await sleep(100);
    }
    fail(`${what}: the page shows ${JSON.stringify(s)} after ${seconds} s`);
  };
  const done = (source) => (s) =>
    s.source === source && s.step === steps && s.steps === steps && s.points === steps && s.robots > 0;
  const live = await until("live", done("live"), 90);
  await sleep(300);  // the last frame drawn
  const shot = await call("Page.captureScreenshot", { format: "png" });
  fs.writeFileSync(png, Buffer.from(shot.result.data, "base64"));
  // The map: the page counts its non-white pixels (every 4th); most of it drawn.
  const dom = await evaluate(
    "JSON.stringify({step: document.getElementById('step').textContent, points: document.body.dataset.points," +
      " title: document.getElementById('title').textContent})");
  const d = JSON.parse(dom);
  if (Number(d.step) !== steps || Number(d.points) !== steps) fail(`the DOM shows ${dom}`);
  const mapPixels = await evaluate("document.getElementById('map').width * document.getElementById('map').height / 4");
  if (live.mapInk < 0.3 * mapPixels) fail(`the map is nearly blank: ${live.mapInk} of ${mapPixels} pixels drawn`);
  const out = { live, dom: d };
  if (mcap) {
    // Written when the run ends (after its last step reached the page).
    for (let i = 0; i < 300 && !fs.existsSync(mcap); i++) await sleep(100);
    if (!fs.existsSync(mcap)) fail(`no ${mcap} 30 s after the last step`);
    const b64 = fs.readFileSync(mcap).toString("base64");
    await evaluate(`casOpenMcap(Uint8Array.from(atob("${b64}"), (c) => c.charCodeAt(0)).buffer, "run.mcap")`);
    out.replay = await until("replay", done("replay"), 30);
    // Back to step 10 on the slider: the curve has 10 points.
    await evaluate("(() => { const s = document.getElementById('slider'); s.value = 10; s.dispatchEvent(new Event('input')); })()");
    out.replay10 = await until("replay at step 10", (s) => s.step === 10 && s.points === 10, 10);
  }
  console.log(JSON.stringify(out));
  ws.close();
  process.exit(0);
}
main().catch((e) => fail(e.stack || String(e)));
