// The phone remote's page in headless Chromium at a phone's viewport, against
// `stereopilot sim --remote` on loopback (a secure context for the browser, so tilt is
// delivered): the three views load and update, holding "drive" with an emulated device
// orientation drives the simulated robot forward, releasing stops it within 500 ms, and the
// joystick drives when there is no tilt. A screenshot of the driving page goes to
// $SCREENSHOT (default target/remote.png; the README's is docs/figures/remote.png).
//
//   node web-tests/remote.test.mjs [path/to/stereopilot]

import { spawn } from "node:child_process";
import { strict as assert } from "node:assert";
import { chromium } from "playwright-core";

const bin = process.argv[2] ?? "target/release/stereopilot";
const token = "browsertest123456";
const port = 20000 + Math.floor(Math.random() * 20000);
const base = `http://127.0.0.1:${port}`;
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

const sim = spawn(bin, ["sim", "--world", "room", "--seconds", "120", "--remote", `127.0.0.1:${port}`,
  "--remote-token", token], { stdio: ["ignore", "ignore", "pipe"] });
let simLog = "";
sim.stderr.on("data", (d) => { simLog += d; });
const stopSim = () => { if (sim.exitCode === null) sim.kill("SIGINT"); };

async function waitForServer() {
  for (let i = 0; i < 100; i++) {
    try { if ((await fetch(`${base}/`)).status === 401) return; } catch (_) {}
    await sleep(100);
  }
  throw new Error(`the remote did not come up:\n${simLog}`);
}

/** The status line, parsed: fields from "sent manual L7 R7 | mode manual". */
async function status(page) {
  const text = await page.textContent("#status");
  const m = text.match(/sent (\S+) L(-?\d+) R(-?\d+) \| mode (\S+)/);
  return m ? { text, sent: m[1], left: +m[2], right: +m[3], mode: m[4] } : { text };
}

async function until(page, what, pred, ms = 5000) {
  const t0 = Date.now();
  let s;
  while (Date.now() - t0 < ms) {
    s = await status(page);
    if (pred(s)) return { status: s, ms: Date.now() - t0 };
    await sleep(25);
  }
  throw new Error(`${what}: not within ${ms} ms; last status: ${JSON.stringify(s)}`);
}

async function main() {
  await waitForServer();
  const browser = await chromium.launch({
    executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium",
    args: ["--no-sandbox"],
  });
  try {
    // A phone: 390x844, touch.
    const context = await browser.newContext({ viewport: { width: 390, height: 844 }, hasTouch: true, isMobile: true });
    const page = await context.newPage();
    const cdp = await context.newCDPSession(page);
    // Level first: the page calibrates its zero from this.
    await cdp.send("DeviceOrientation.setDeviceOrientationOverride", { alpha: 0, beta: 0, gamma: 0 });
    await page.goto(`${base}/?token=${token}`);

    // The three views load and update.
    for (const id of ["left", "right", "disparity"]) {
      await page.waitForFunction((id) => document.getElementById(id).naturalWidth > 0, id, { timeout: 10000 });
    }
    const dims = await page.evaluate(() => ["left", "right", "disparity"].map((id) => {
      const i = document.getElementById(id); return [i.naturalWidth, i.naturalHeight];
    }));
    assert.deepEqual(dims, [[320, 240], [320, 240], [320, 240]]);
    const first = await until(page, "status", (s) => s.mode === "auto");
    await sleep(500);
    const later = await status(page);
    assert.notEqual(first.status.text, later.text, "the status line updates");

    // Tilted forward (the top edge down: beta negative), "drive" held: forward.
    await page.click("#level");
    await cdp.send("DeviceOrientation.setDeviceOrientationOverride", { alpha: 0, beta: -25, gamma: 0 });
    const hold = await page.$("#hold");
    const box = await hold.boundingBox();
    await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
    await page.mouse.down();
    const driving = await until(page, "tilt drives forward", (s) => s.sent === "manual" && s.left > 0 && s.right > 0);
    assert.equal(driving.status.left, driving.status.right, "straight: both wheels alike");
    await page.screenshot({ path: process.env.SCREENSHOT ?? "target/remote.png" });
    // Tilted right as well: the left wheel faster.
    await cdp.send("DeviceOrientation.setDeviceOrientationOverride", { alpha: 0, beta: -25, gamma: 20 });
    await until(page, "tilt steers right", (s) => s.sent === "manual" && s.left > s.right);
    await page.mouse.up();
    const stopped = await until(page, "release stops", (s) => s.sent === "stop" && s.left === 0 && s.right === 0, 2000);
    assert.ok(stopped.ms <= 500, `stopped ${stopped.ms} ms after release (at most 500)`);
    console.log(`tilt drove forward; stopped ${stopped.ms} ms after release`);
    await context.close();

    // No tilt (a desktop, or a page without it): the joystick.
    const desk = await browser.newContext({ viewport: { width: 1000, height: 800 } });
    const p2 = await desk.newPage();
    await p2.goto(`${base}/?token=${token}`);
    await p2.waitForSelector("#pad", { state: "visible", timeout: 5000 });
    const pad = await (await p2.$("#pad")).boundingBox();
    await p2.mouse.move(pad.x + pad.width / 2, pad.y + pad.height / 2);
    await p2.mouse.down();
    await p2.mouse.move(pad.x + pad.width / 2, pad.y + 5, { steps: 4 });
    const joy = await until(p2, "the joystick drives forward", (s) => s.sent === "manual" && s.left > 0 && s.right > 0);
    await p2.mouse.up();
    const joyStop = await until(p2, "joystick release stops", (s) => s.sent === "stop", 2000);
    assert.ok(joyStop.ms <= 500, `stopped ${joyStop.ms} ms after release`);
    console.log(`joystick drove L${joy.status.left} R${joy.status.right}; stopped ${joyStop.ms} ms after release`);
    await desk.close();
  } finally {
    await browser.close();
  }
}

main().then(() => { stopSim(); console.log("remote page: ok"); }, (e) => {
  stopSim();
  console.error(`FAIL: ${e.stack ?? e}\n--- sim stderr ---\n${simLog}`);
  process.exit(1);
});
