// The phone remote's page in headless Chromium at a phone's viewport, against
// `stereopilot sim --remote` over HTTPS with the certificate it generates (in a fresh
// config folder): the three views load and update, holding "drive" with an emulated device
// orientation drives the simulated robot forward, releasing stops it within 500 ms, and the
// joystick drives on plain HTTP (`--remote-http`), where there is no tilt. A screenshot of
// the driving page goes to $SCREENSHOT (default target/remote.png; the README's is
// docs/figures/remote.png).
//
//   node web-tests/remote.test.mjs [path/to/stereopilot]

import { spawn } from "node:child_process";
import { mkdtempSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { strict as assert } from "node:assert";
import { chromium } from "playwright-core";

const bin = process.argv[2] ?? "target/release/stereopilot";
const token = "browsertest123456";
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
const sims = [];

/** `sim --remote` on a free loopback port (HTTPS unless `http`); resolves to the page URL it prints. */
function startSim(http) {
  const port = 20000 + Math.floor(Math.random() * 20000);
  const config = mkdtempSync(join(tmpdir(), "stereopilot-web-"));
  const args = ["sim", "--world", "room", "--seconds", "120", "--remote", `127.0.0.1:${port}`, "--remote-token", token];
  if (http) args.push("--remote-http");
  const proc = spawn(bin, args, { stdio: ["ignore", "ignore", "pipe"], env: { ...process.env, XDG_CONFIG_HOME: config } });
  const sim = { proc, log: "", config };
  sims.push(sim);
  return new Promise((resolve, reject) => {
    const timer = setTimeout(() => reject(new Error(`no URL from sim --remote:\n${sim.log}`)), 20000);
    proc.stderr.on("data", (d) => {
      sim.log += d;
      const m = sim.log.match(/remote: open (\S+)/);
      if (m) { clearTimeout(timer); resolve(m[1]); }
    });
    proc.on("exit", (code) => reject(new Error(`sim exited with ${code}:\n${sim.log}`)));
  });
}
const stopSims = () => {
  for (const s of sims) {
    if (s.proc.exitCode === null) s.proc.kill("SIGINT");
    rmSync(s.config, { recursive: true, force: true });
  }
};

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
  const [secure, plain] = await Promise.all([startSim(false), startSim(true)]);
  assert.ok(secure.startsWith("https://127.0.0.1:"), secure);
  assert.ok(plain.startsWith("http://127.0.0.1:"), plain);
  const browser = await chromium.launch({
    executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium",
    args: ["--no-sandbox"],
  });
  try {
    // A phone: 390x844, touch, over HTTPS with the generated certificate (accepted, as the
    // user does once on the phone).
    const context = await browser.newContext({ viewport: { width: 390, height: 844 }, hasTouch: true, isMobile: true, ignoreHTTPSErrors: true });
    const page = await context.newPage();
    const cdp = await context.newCDPSession(page);
    // Level first: the page calibrates its zero from this.
    await cdp.send("DeviceOrientation.setDeviceOrientationOverride", { alpha: 0, beta: 0, gamma: 0 });
    await page.goto(secure);
    assert.ok(await page.evaluate(() => window.isSecureContext), "a secure page, so tilt is delivered");

    // The three views load and update.
    for (const id of ["left", "right", "disparity"]) {
      await page.waitForFunction((id) => document.getElementById(id).naturalWidth > 0, id, { timeout: 10000 });
    }
    const dims = await page.evaluate(() => ["left", "right", "disparity"].map((id) => {
      const i = document.getElementById(id); return [i.naturalWidth, i.naturalHeight];
    }));
    // The disparity view carries the decision bar below it, as the preview does.
    assert.deepEqual(dims, [[320, 240], [320, 240], [320, 262]]);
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

    // No tilt (a desktop; plain HTTP): the joystick.
    const desk = await browser.newContext({ viewport: { width: 1000, height: 800 } });
    const p2 = await desk.newPage();
    await p2.goto(plain);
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

main().then(() => { stopSims(); console.log("remote page: ok"); }, (e) => {
  stopSims();
  console.error(`FAIL: ${e.stack ?? e}\n--- sim stderr ---\n${sims.map((s) => s.log).join("\n---\n")}`);
  process.exit(1);
});
