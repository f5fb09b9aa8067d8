// The dashboard and the eval report in a real browser (Debian's headless Chromium, driven over
// the DevTools protocol by cdp_pipe.mjs). Run by ctest (tests/CMakeLists.txt), so by tools/test.sh:
//   node dashboard_browser_test.mjs --server BIN --cli BIN --split BIN --source DIR --artifacts DIR
//        [--screenshots DIR]   (also copy the two screenshots there: tools/screenshots.sh, for docs/)
// It starts the real fabloc-server with an API key file, trains a site over HTTP from the bundled
// UJIIndoorLoc data (building 1: 5,196 scans by 12 users), opens /, enters a key, picks the site and a floor, pastes a scan,
// and checks the page shows what the API answers for that scan; then runs `fabloc eval --report`
// on the same building split by user and opens the report. Both pages must log no error and load
// nothing but their own origin (the report: nothing but its own file). Screenshots land in
// --artifacts (build/test-artifacts/).
import { execFileSync, spawn } from "node:child_process";
import crypto from "node:crypto";
import fs from "node:fs";
import os from "node:os";
import path from "node:path";
import zlib from "node:zlib";

import { Browser } from "./cdp_pipe.mjs";

const args = {};
for (let i = 2; i < process.argv.length; i += 2) args[process.argv[i].replace(/^--/, "")] = process.argv[i + 1];
for (const required of ["server", "cli", "split", "source", "artifacts"]) {
  if (!args[required]) {
    console.error("usage: dashboard_browser_test.mjs --server BIN --cli BIN --split BIN --source DIR --artifacts DIR [--screenshots DIR]");
    process.exit(2);
  }
}

let failures = 0;
let passes = 0;
function check(condition, what) {
  if (condition) {
    passes += 1;
    console.log("  ok   " + what);
  } else {
    failures += 1;
    console.log("  FAIL " + what);
  }
}

const work = fs.mkdtempSync(path.join(os.tmpdir(), "fabloc-browser-"));
const cleanups = [() => fs.rmSync(work, { recursive: true, force: true })];

// ---- Data: one building of the bundled training file ----
const BUILDING = 1;
const text = zlib.gunzipSync(fs.readFileSync(path.join(args.source, "data/ujiindoorloc-training.csv.gz"))).toString("utf8");
const lines = text.split(/\r?\n/).filter((l) => l.length > 0);
const header = lines[0].split(",");
const buildingColumn = header.indexOf("BUILDINGID");
const rows = lines.slice(1).filter((l) => Number(l.split(",")[buildingColumn]) === BUILDING);
const siteCsv = [lines[0], ...rows].join("\n") + "\n";
fs.writeFileSync(path.join(work, "building.csv"), siteCsv);

// A scan to try: one row's heard access points as BSSID=RSSI lines.
function scanOf(row) {
  const cells = row.split(",");
  const readings = [];
  header.forEach((name, i) => {
    if (/^WAP\d+$/.test(name) && Number(cells[i]) !== 100) readings.push({ bssid: name, rssiDbm: Number(cells[i]) });
  });
  return readings;
}
const tryRow = rows[Math.floor(rows.length / 3)];
const tryReadings = scanOf(tryRow);

// ---- The server, with API keys ----
const viewerToken = crypto.randomBytes(18).toString("base64url");
const adminToken = crypto.randomBytes(18).toString("base64url");
const sha = (t) => crypto.createHash("sha256").update(t).digest("hex");
fs.writeFileSync(path.join(work, "keys.json"), JSON.stringify({ keys: [
  { name: "dashboard-viewer", sha256: sha(viewerToken), scope: "localize", sites: ["*"] },
  { name: "browser-test-admin", sha256: sha(adminToken), scope: "admin", sites: ["*"] },
] }));

async function startServer() {
  const readyFile = path.join(work, "ready.json");
  const server = spawn(args.server, [
    "--grpc-addr", "127.0.0.1:0", "--http-addr", "127.0.0.1:0", "--ready-file", readyFile,
    "--default-site", "", "--model-dir", path.join(work, "models"), "--api-keys", path.join(work, "keys.json"),
    "--threads", "2",
  ], { stdio: ["ignore", "pipe", "pipe"] });
  let log = "";
  server.stdout.on("data", (d) => { log += d; });
  server.stderr.on("data", (d) => { log += d; });
  cleanups.push(() => { if (server.exitCode === null) server.kill("SIGTERM"); });
  const deadline = Date.now() + 60000;
  while (!fs.existsSync(readyFile)) {
    if (server.exitCode !== null || Date.now() > deadline) throw new Error("fabloc-server did not start:\n" + log);
    await new Promise((r) => setTimeout(r, 50));
  }
  const ports = JSON.parse(fs.readFileSync(readyFile, "utf8"));
  return { base: "http://127.0.0.1:" + ports.http_port, log: () => log };
}

async function call(base, method, urlPath, token, body, contentType = "application/json") {
  const headers = { Authorization: "Bearer " + token };
  if (body !== undefined) headers["Content-Type"] = contentType;
  const r = await fetch(base + urlPath, { method, headers, body });
  const json = await r.json();
  if (!r.ok) throw new Error(method + " " + urlPath + ": HTTP " + r.status + " " + JSON.stringify(json));
  return json;
}

async function testDashboard(browser, base) {
  console.log("dashboard at " + base + "/");
  await call(base, "POST", "/v1/sites/campus:train?pzge=0.99&pzgne=0.00034", adminToken, siteCsv, "text/csv");
  // The API's own view, to hold the page to.
  const places = [];
  let token = "";
  do {
    const page = await call(base, "GET", "/v1/sites/campus/places?pageSize=500" + (token ? "&pageToken=" + encodeURIComponent(token) : ""), viewerToken);
    places.push(...page.places);
    token = page.nextPageToken;
  } while (token);
  const site = await call(base, "GET", "/v1/sites/campus", viewerToken);
  check(places.length === site.places && places.length > 100, "ListPlaces pages cover the site's " + site.places + " places");

  const page = await browser.newPage(1440, 1000);
  await page.goto(base + "/");
  await page.waitFor("document.readyState === 'complete' && !document.getElementById('auth').hidden", 10000, "the API key form");
  check(await page.evaluate("document.getElementById('app').hidden"), "without a key the page shows only the key form");
  await page.type("#token", viewerToken);
  await page.click("#token-submit");
  await page.waitFor("document.querySelector('#sites tr[data-site=\"campus\"]')", 10000, "the site list");
  check(await page.evaluate(`sessionStorage.getItem('fabloc.apiKey') === ${JSON.stringify(viewerToken)} && localStorage.length === 0`),
        "the key is kept in sessionStorage only");
  const row = await page.evaluate("[...document.querySelectorAll('#sites tr[data-site=\"campus\"] td')].map((td) => td.textContent)");
  check(row[1] === site.modelVersion && row[2] === site.places.toLocaleString("en") && row[4] === "serving",
        "the site row shows version, places and state (" + row.join(" | ") + ")");

  await page.click("#sites tr[data-site=\"campus\"]");
  await page.waitFor("document.querySelectorAll('#floor option').length > 0", 15000, "the floor selector");
  const floors = [...new Set(places.map((p) => p.location.floor))].sort((a, b) => a - b);
  const options = await page.evaluate("[...document.querySelectorAll('#floor option')].map((o) => o.value)");
  check(options.length === floors.length, "the floor selector lists the " + floors.length + " floors of the places");
  const truthFloor = Number(tryRow.split(",")[header.indexOf("FLOOR")]);
  const otherFloor = floors.find((f) => f !== truthFloor) ?? truthFloor;
  await page.evaluate(`(() => { const s = document.getElementById('floor'); s.value = '${BUILDING}:${otherFloor}';
    s.dispatchEvent(new Event('change')); })()`);
  const drawn = await page.evaluate("document.querySelectorAll('#places circle').length");
  const expected = places.filter((p) => p.location.building === BUILDING && p.location.floor === otherFloor).length;
  check(drawn === expected && drawn > 0, "floor " + otherFloor + " plots its " + expected + " places (drew " + drawn + ")");
  const axis = await page.evaluate("[...document.querySelectorAll('#plot .axis-label')].map((t) => t.textContent).join(' / ')");
  check(/\(m, east of/.test(axis) && /\(m, north of/.test(axis), "the plot's axes are in metres (" + axis + ")");

  const scanText = tryReadings.map((r) => r.bssid + "=" + r.rssiDbm).join("\n");
  await page.type("#scan", scanText);
  await page.type("#topk", "5");
  await page.click("#scan-submit");
  await page.waitFor("!document.getElementById('answer').hidden && document.getElementById('answer').dataset.x", 15000, "the answer");
  const shown = await page.evaluate("({...document.getElementById('answer').dataset})");
  const api = await call(base, "POST", "/v1/sites/campus:localize", viewerToken, JSON.stringify({ readings: tryReadings, topK: 5 }));
  check(Number(shown.building) === api.location.building && Number(shown.floor) === api.location.floor,
        "the page answers building " + shown.building + " floor " + shown.floor + " as the API does");
  check(Number(shown.x) === api.location.x && Number(shown.y) === api.location.y, "the page shows the API's position");
  check(Number(shown.confidence) === api.confidence && Number(shown.newPlaceProbability) === api.newPlaceProbability,
        "the page shows the API's confidence and new-place probability");
  check(await page.evaluate("document.getElementById('floor').value") === BUILDING + ":" + api.location.floor,
        "the floor selector follows the answer to its floor");
  check(await page.evaluate("!!document.getElementById('answer-dot')"), "the answer is drawn on the plot");
  const onFloorMatches = api.matches.filter((m) => m.location.building === api.location.building && m.location.floor === api.location.floor);
  const rings = await page.evaluate("[...document.querySelectorAll('#matches-layer circle')].map((c) => Number(c.dataset.placeId))");
  check(rings.length === onFloorMatches.length && onFloorMatches.every((m) => rings.includes(m.placeId)),
        "the plot highlights the " + onFloorMatches.length + " top-k matches on the answer's floor");
  check(await page.evaluate("document.querySelectorAll('#matches tbody tr').length") === api.matches.length,
        "the match table lists all " + api.matches.length + " top-k matches");
  if (api.accuracyM > 0) {
    check(await page.evaluate("!!document.querySelector('#answer-layer .accuracy')"), "the accuracy circle is drawn");
  }
  await page.type("#scan", "WAP001=loud");
  await page.click("#scan-submit");
  await page.waitFor("!document.getElementById('error').hidden", 5000, "the scan error");
  check(/line 1/.test(await page.evaluate("document.getElementById('error').textContent")), "a bad scan line is named");
  await page.type("#scan", scanText);
  await page.click("#scan-submit");
  await page.waitFor("document.getElementById('error').hidden", 5000, "the error to clear");

  const foreign = page.requests.filter((u) => !u.startsWith(base + "/") && !u.startsWith("data:"));
  check(foreign.length === 0, "the dashboard fetched nothing outside the server" + (foreign.length ? ": " + foreign.join(", ") : ""));
  check(page.problems.length === 0, "the dashboard logged no error" + (page.problems.length ? ": " + page.problems.join("; ") : ""));
  const shot = path.join(args.artifacts, "dashboard.png");
  await page.screenshot(shot);
  console.log("  screenshot " + shot);
  return shot;
}

function reportIsSelfContained(html) {
  const external = [];
  for (const m of html.matchAll(/\b(?:src|href|xlink:href|action|poster|srcset)\s*=\s*["']?([^"'\s>]+)/gi)) {
    if (!m[1].startsWith("#")) external.push(m[0]);
  }
  for (const m of html.matchAll(/url\(|@import|<script|<iframe|<link|<img|[a-z][a-z0-9+.-]*:\/\//gi)) external.push(m[0]);
  return external;
}

async function testReport(browser) {
  const csv = path.join(work, "building.csv");
  const train = path.join(work, "train.csv"), test = path.join(work, "test.csv");
  execFileSync(args.split, [csv, train, test, "--fraction", "0.2", "--seed", "7"], { stdio: "inherit" });
  const dir = path.join(work, "report");
  const started = Date.now();
  const out = execFileSync(args.cli, ["eval", "--train", train, "--test", test, "--compare", "knn", "--report", dir, "--json"],
                           { encoding: "utf8", stdio: ["ignore", "pipe", "inherit"] });
  console.log("eval report in " + ((Date.now() - started) / 1000).toFixed(1) + " s");
  const summary = JSON.parse(out);
  const html = fs.readFileSync(path.join(dir, "index.html"), "utf8");
  const external = reportIsSelfContained(html);
  check(external.length === 0, "the report's HTML references nothing outside itself" + (external.length ? ": " + external.slice(0, 5).join(", ") : ""));
  const csvRows = fs.readFileSync(path.join(dir, "predictions.csv"), "utf8").trim().split("\n");
  check(csvRows.length === 1 + 2 * summary.test_scans, "predictions.csv has a row per test scan and method");

  const page = await browser.newPage(1280, 1000);
  const url = "file://" + path.join(dir, "index.html");
  await page.goto(url);
  const headings = await page.evaluate("[...document.querySelectorAll('h2')].map((h) => h.textContent)");
  for (const section of ["Summary", "Error CDF", "Calibration", "Tuning surface", "Floor confusion", "Assignments"]) {
    check(headings.some((h) => h.startsWith(section)), "the report has its " + section + " section");
  }
  const cells = await page.evaluate("[...document.querySelectorAll('table.summary tbody tr')].map((r) => r.cells[0].textContent)");
  check(Object.keys(summary).filter((k) => k !== "compare").every((k) => cells.includes(k)), "the summary table has every --json key");
  check(await page.evaluate("document.querySelectorAll('table.summary thead th').length") === 3, "the summary compares fabmap with knn");
  const testFloors = new Set(csvRows.slice(1).map((r) => r.split(",").slice(2, 4).join(":")));
  check(await page.evaluate("document.querySelectorAll('.maps figure svg').length") === testFloors.size,
        "an assignment map per building and floor of the test scans (" + testFloors.size + ")");
  const foreign = page.requests.filter((u) => u !== url);
  check(foreign.length === 0, "the report loads nothing but itself" + (foreign.length ? ": " + foreign.join(", ") : ""));
  check(page.problems.length === 0, "the report logged no error" + (page.problems.length ? ": " + page.problems.join("; ") : ""));
  const shot = path.join(args.artifacts, "eval-report.png");
  await page.screenshot(shot, 3400);
  console.log("  screenshot " + shot);
  return shot;
}

let browser;
try {
  fs.mkdirSync(args.artifacts, { recursive: true });
  const server = await startServer();
  browser = await Browser.launch();
  const shots = [await testDashboard(browser, server.base), await testReport(browser)];
  if (args.screenshots) {
    fs.mkdirSync(args.screenshots, { recursive: true });
    for (const shot of shots) fs.copyFileSync(shot, path.join(args.screenshots, path.basename(shot)));
  }
} catch (e) {
  failures += 1;
  console.log("  FAIL " + (e.stack || e.message));
} finally {
  if (browser) await browser.close();
  for (const cleanup of cleanups.reverse()) cleanup();
}
console.log(passes + " passed, " + failures + " failed");
process.exit(failures ? 1 : 0);
