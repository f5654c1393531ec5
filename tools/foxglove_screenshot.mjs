// The README's Foxglove screenshot (docs/figures/foxglove.png): docs/foxglove-layout.json
// over a live `stereopilot sim`, rendered by Lichtblick (the open-source fork of Foxglove
// Studio, MPL-2.0) in headless Chromium. Not part of the test command: it needs a web build
// of Lichtblick, which the project does not ship.
//
//   node tools/foxglove_screenshot.mjs LICHTBLICK_WEB_BUILD [OUT.png] [path/to/stereopilot]
//
// LICHTBLICK_WEB_BUILD is the folder Lichtblick's `yarn web:build:prod` (or `:dev`) writes,
// `web/.webpack` in its source tree, the same files its Docker image serves. To get it:
//
//   git clone https://github.com/lichtblick-suite/lichtblick && cd lichtblick
//   corepack enable && yarn install && yarn web:build:prod
//
// (Lichtblick 1.28.1, commit 66adecb, rendered the README's picture. On the project's
// machines the npm registry lacks a few of Lichtblick's exact versions, so it was built
// there with `resolutions` in its package.json for them: @lichtblick/tsconfig 1.0.0 (whose
// base.json then needs "ignoreDeprecations": "6.0" and "rootDir": the checkout's folder,
// for TypeScript 6),
// @lichtblick/eslint-plugin 1.0.4, @lichtblick/rosbag2 and rosbag2-web 1.0.0 and
// flatbuffers_reflection 0.0.7; with corepack pointed at the npm registry
// (COREPACK_NPM_REGISTRY), ELECTRON_SKIP_BINARY_DOWNLOAD=1, the type checker plugin
// (ForkTsCheckerWebpackPlugin in packages/suite-base/webpack.ts) left out and
// TS_NODE_TRANSPILE_ONLY=1, `yarn web:build:prod` took 90 seconds on 2 cores.)
//
// The script serves the build on a free loopback port with the layout put in as the
// default layout (the placeholder in its index.html that Lichtblick's Docker image fills
// the same way), starts `sim --world room --foxglove` on another, opens
// `?ds=foxglove-websocket&ds.url=ws://...` at 1280x800, closes the left sidebar, waits
// $WAIT seconds (default 20, as for the README's) for the panels to fill and writes the
// PNG (through optipng when it is installed). playwright-core comes from web-tests/
// (`npm ci --prefix web-tests`), Chromium from Debian (/usr/bin/chromium, or $CHROMIUM).
//
// Not Foxglove Studio 1.48 (the last open-source one, prebuilt in npm's
// @foxglove/studio-base): its client offers only foxglove.websocket.v1, which the SDK's
// server refuses, and over an MCAP file its Image panel (behind an experimental setting)
// showed none of the three images, only the 3D view, the plots and the messages did.

import { spawn, spawnSync } from "node:child_process";
import { createReadStream, existsSync, readFileSync, statSync } from "node:fs";
import { createServer } from "node:http";
import { createRequire } from "node:module";
import { dirname, extname, join, normalize, resolve } from "node:path";
import { fileURLToPath } from "node:url";

const root = resolve(dirname(fileURLToPath(import.meta.url)), "..");
const { chromium } = createRequire(join(root, "web-tests", "package.json"))("playwright-core");

const [viewer, out = join(root, "docs/figures/foxglove.png"), bin = join(root, "target/release/stereopilot")] =
  process.argv.slice(2);
if (!viewer || !existsSync(join(viewer, "index.html"))) {
  console.error("usage: node tools/foxglove_screenshot.mjs LICHTBLICK_WEB_BUILD [OUT.png] [stereopilot]");
  console.error("(LICHTBLICK_WEB_BUILD: the folder with Lichtblick's index.html, web/.webpack after its web build)");
  process.exit(2);
}
const layout = readFileSync(join(root, "docs/foxglove-layout.json"), "utf8");
const wait = Number(process.env.WAIT ?? 20);
const placeholder = "/*LICHTBLICK_SUITE_DEFAULT_LAYOUT_PLACEHOLDER*/";
const types = {
  ".html": "text/html", ".js": "text/javascript", ".json": "application/json", ".wasm": "application/wasm",
  ".png": "image/png", ".svg": "image/svg+xml", ".ttf": "font/ttf", ".woff2": "font/woff2", ".ico": "image/x-icon",
};

/** The web build as a static site, with the layout as its default layout. */
function serveViewer() {
  const index = readFileSync(join(viewer, "index.html"), "utf8");
  if (!index.includes(placeholder)) throw new Error(`${viewer}/index.html has no ${placeholder}: not a Lichtblick web build?`);
  const html = index.replace(placeholder, layout);
  const server = createServer((req, res) => {
    const path = decodeURIComponent(new URL(req.url, "http://x").pathname);
    if (path === "/" || path === "/index.html") {
      res.writeHead(200, { "content-type": "text/html" });
      return res.end(html);
    }
    const file = join(viewer, normalize(path));
    if (!file.startsWith(resolve(viewer)) || !existsSync(file) || !statSync(file).isFile()) {
      res.writeHead(404);
      return res.end();
    }
    res.writeHead(200, { "content-type": types[extname(file)] ?? "application/octet-stream" });
    createReadStream(file).pipe(res);
  });
  return new Promise((ok) => server.listen(0, "127.0.0.1", () => ok(server)));
}

/** `sim --foxglove` on a free loopback port; resolves to the ws:// address it prints. */
function startSim() {
  const port = 20000 + Math.floor(Math.random() * 20000);
  const args = ["sim", "--world", "room", "--seconds", "600", "--foxglove", `127.0.0.1:${port}`];
  const proc = spawn(bin, args, { stdio: ["ignore", "pipe", "pipe"] });
  let log = "";
  const address = new Promise((ok, fail) => {
    const timer = setTimeout(() => fail(new Error(`no address from sim --foxglove:\n${log}`)), 20000);
    const read = (d) => {
      log += d;
      const m = log.match(/foxglove: live on (ws:\/\/\S+)/);
      if (m) { clearTimeout(timer); ok(m[1]); }
    };
    proc.stdout.on("data", read);
    proc.stderr.on("data", read);
    proc.on("exit", (code) => fail(new Error(`sim exited with ${code}:\n${log}`)));
  });
  return { proc, address };
}

const server = await serveViewer();
const sim = startSim();
let browser;
try {
  const ws = await sim.address;
  const url = `http://127.0.0.1:${server.address().port}/?ds=foxglove-websocket&ds.url=${encodeURIComponent(ws)}`;
  browser = await chromium.launch({
    executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium",
    // WebGL (the image and 3D panels) on the CPU: there is no GPU here
    args: ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist"],
  });
  const page = await browser.newPage({ viewport: { width: 1280, height: 800 } });
  page.on("pageerror", (e) => console.error("page error:", e.message));
  await page.goto(url);
  // the app is up when its sidebar is; closed, the panels get the whole width
  await page.getByTestId("sidebar-close-left").click({ timeout: 120000 });
  await page.waitForTimeout(wait * 1000);
  await page.mouse.move(640, 400);
  // the page is busy with the stream on a small machine: a frame can take a while
  await page.screenshot({ path: out, timeout: 180000 });
  if (spawnSync("optipng", ["-quiet", "-o2", out]).error) console.error("(optipng not found: the PNG is as Chromium wrote it)");
  console.log(`${out}: ${statSync(out).size} bytes, ${ws} in Lichtblick at ${url}`);
} finally {
  await browser?.close();
  if (sim.proc.exitCode === null) sim.proc.kill("SIGINT");
  server.closeAllConnections();
  server.close();
}
