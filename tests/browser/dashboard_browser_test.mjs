// The dashboard and the eval report in a real browser (Debian's headless Chromium, driven over
// the DevTools protocol by cdp_pipe.mjs). Run by ctest (tests/CMakeLists.txt), so by tools/test.sh:
//   node dashboard_browser_test.mjs --server BIN --cli BIN --split BIN --source DIR --artifacts DIR
//        [--screenshots DIR]   (also copy the three screenshots there: tools/screenshots.sh, for docs/)
// It starts the real fabloc-server with an API key file, trains a site over HTTP from the bundled
// UJIIndoorLoc data (building 1: 5,196 scans by 12 users), opens /, enters a key, picks the site and a floor, pastes a scan,
// and checks the page shows what the API answers for that scan; replays a real walk from a CSV file
// (two walks of one phone, one scan with no known access point between) and checks the animation
// draws what localizeBatch answers, tracked and scan by scan; then runs `fabloc eval --report`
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

// A walk to replay: one phone and user's scans in time order, cut into walks at gaps over 120 s;
// the first 45 scans of one walk and 30 of the next (the gap resets the track between them), and,
// at step 20, a copy of a scan hearing only an access point building 1 never heard (no answer).
const col = (name) => header.indexOf(name);
const cellsOf = (row) => row.split(",");
function replayRows() {
  const byPhoneUser = new Map();
  for (const row of rows) {
    const c = cellsOf(row);
    const key = c[col("PHONEID")] + "/" + c[col("USERID")];
    if (!byPhoneUser.has(key)) byPhoneUser.set(key, []);
    byPhoneUser.get(key).push(row);
  }
  const time = (row) => Number(cellsOf(row)[col("TIMESTAMP")]);
  for (const key of [...byPhoneUser.keys()].sort()) {
    const scans = byPhoneUser.get(key).sort((a, b) => time(a) - time(b));
    const walks = [[scans[0]]];
    for (let i = 1; i < scans.length; ++i) {
      if (time(scans[i]) - time(scans[i - 1]) > 120) walks.push([]);
      walks[walks.length - 1].push(scans[i]);
    }
    const long = walks.filter((w) => w.length >= 45);
    if (long.length >= 2) return [...long[0].slice(0, 45), ...long[1].slice(0, 30)];
  }
  throw new Error("no phone and user of building " + BUILDING + " walked twice");
}
const unheard = header.find((name, i) => /^WAP\d+$/.test(name) && rows.every((r) => cellsOf(r)[i] === "100"));
const walkRows = replayRows();
const lonely = cellsOf(walkRows[20]).map((v, i) => (/^WAP\d+$/.test(header[i]) ? (header[i] === unheard ? "-60" : "100") : v)).join(",");
const replayCsvRows = [...walkRows.slice(0, 20), lonely, ...walkRows.slice(20)];
const replayFile = path.join(work, "walk.csv");
fs.writeFileSync(replayFile, [lines[0], ...replayCsvRows].join("\n") + "\n");
// The scans as the page sends them: TIMESTAMP (Unix seconds here) in ms.
const replayScans = replayCsvRows.map((row) => ({ readings: scanOf(row), timestampMs: String(1000 * Number(cellsOf(row)[col("TIMESTAMP")])) }));
const replayTruth = replayCsvRows.map((row) => {
  const c = cellsOf(row);
  return { x: Number(c[col("LONGITUDE")]), y: Number(c[col("LATITUDE")]), floor: Number(c[col("FLOOR")]) };
});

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
  return [shot, await testReplay(page, base)];
}

async function testReplay(page, base) {
  console.log("replay of a walk of " + replayScans.length + " scans");
  const batch = (body) => call(base, "POST", "/v1/sites/campus:localizeBatch", viewerToken, JSON.stringify(body));
  const tracked = await batch({ track: true, scans: replayScans });
  const replayed = await batch({ track: true, replay: true, scans: replayScans });
  const single = await batch({ track: false, scans: replayScans.map((s) => ({ readings: s.readings })) });
  check(tracked.answers.length === replayScans.length && replayed.answers.length === replayScans.length &&
        single.answers.length === replayScans.length, "localizeBatch answers every scan, tracked, replayed and alone");
  const movedByReplay = replayed.answers.filter((a, i) => a.location && (a.location.x !== tracked.answers[i].location.x ||
    a.location.y !== tracked.answers[i].location.y)).length;
  check(movedByReplay > 0, "the replay moves " + movedByReplay + " of the tracked answers");
  // Besides step 20, the data's own scans that heard nothing fail alone too.
  const failedIn = (answer) => (answer.errors || []).map((e) => e.index);
  const failed = failedIn(tracked);
  const heardNothing = replayScans.map((s, i) => (s.readings.length === 0 ? i : -1)).filter((i) => i >= 0);
  check(failed.join() === [...heardNothing, 20].sort((a, b) => a - b).join() && failedIn(single).join() === failed.join() &&
        tracked.errors.find((e) => e.index === 20).reason === "NO_KNOWN_ACCESS_POINT",
        "the scan with no known access point and the " + heardNothing.length + " that heard nothing fail alone");
  const resets = tracked.answers.map((a, i) => (a.trackReset ? i : -1)).filter((i) => i >= 0);
  check(tracked.answers[46].trackReset && tracked.answers[46].trackReset.reason === "GAP",
        "the API resets the track at the gap between the walks (resets at " + resets.join(", ") + ")");

  await page.type("#replay-csv", "WAP001,WAP002,TIMESTAMP\n-60,100,1371713733\n-61,100,soon\n");
  await page.click("#replay-submit");
  await page.waitFor("!document.getElementById('error').hidden", 5000, "the CSV error");
  const csvError = await page.evaluate("document.getElementById('error').textContent");
  check(/CSV line 3, TIMESTAMP: 'soon'/.test(csvError), "a pasted CSV's bad field is named (" + csvError + ")");
  await page.setFiles("#replay-file", [replayFile]);
  await page.waitFor("document.querySelectorAll('#replay-track option').length > 0 && document.getElementById('error').hidden", 10000, "the CSV's tracks");
  await page.click("#replay-submit");
  await page.waitFor("!document.getElementById('replay').hidden && Number(document.getElementById('replay').dataset.step) > 0",
                     30000, "the replay to play");
  check(await page.evaluate("document.getElementById('replay-play').textContent") === "Pause", "the replay plays");
  await page.click("#replay-play");
  const paused = await page.evaluate("document.getElementById('replay').dataset.step");
  await new Promise((r) => setTimeout(r, 600));
  check(await page.evaluate("document.getElementById('replay').dataset.step") === paused, "Pause stops the animation at step " + paused);

  const stepTo = (i) => page.evaluate(`(() => { const s = document.getElementById('replay-slider'); s.value = '${i}';
    s.dispatchEvent(new Event('input')); return document.getElementById('replay').dataset.step; })()`);
  const marker = () => page.evaluate("(() => { const m = document.getElementById('replay-now-tracked'); return m ? m.getAttribute('cx') + ',' + m.getAttribute('cy') : null; })()");
  await stepTo(replayScans.length - 1);
  const drawn = (name) => page.evaluate(`[...document.querySelectorAll('#replay-layer circle.step.${name}')].map((c) =>
    ({ step: Number(c.dataset.step), x: Number(c.dataset.x), y: Number(c.dataset.y), floor: Number(c.dataset.floor),
       reset: c.classList.contains('reset') }))`);
  const pageTracked = await drawn("tracked"), pageReplayed = await drawn("replayed"), pageSingle = await drawn("single");
  const pageTruth = await drawn("truth");
  const answered = replayScans.length - failed.length;
  check(pageTracked.length === answered && pageReplayed.length === answered && pageSingle.length === answered &&
        pageTruth.length === replayScans.length,
        "at the last step the plot has " + answered + " tracked, replayed and single-scan steps and " + replayScans.length +
        " truths (drew " + pageTracked.length + ", " + pageReplayed.length + ", " + pageSingle.length + ", " + pageTruth.length + ")");
  const same = (drawnSteps, answers) => drawnSteps.every((d) => answers[d.step].location &&
    d.x === answers[d.step].location.x && d.y === answers[d.step].location.y && d.floor === answers[d.step].location.floor);
  check(same(pageTracked, tracked.answers) && !pageTracked.some((d) => d.step === 20),
        "every tracked step is drawn where the tracked localizeBatch put it");
  check(same(pageReplayed, replayed.answers), "every replayed step is drawn where the replayed localizeBatch put it");
  check(same(pageSingle, single.answers), "every single-scan step is drawn where the untracked localizeBatch put it");
  const pageResets = pageTracked.filter((d) => d.reset).map((d) => d.step);
  check(pageResets.join() === resets.join(), "the plot marks the API's resets (steps " + pageResets.join(", ") + ")");
  check(await page.evaluate("document.getElementById('floor').value") === BUILDING + ":" + tracked.answers[replayScans.length - 1].location.floor,
        "the floor selector follows the replay to the last step's floor");

  await stepTo(46);
  check(/reset: GAP/.test(await page.evaluate("document.getElementById('replay-reset').textContent")), "step 47 names its reset, GAP");
  await stepTo(20);
  check(/NO_KNOWN_ACCESS_POINT/.test(await page.evaluate("document.getElementById('replay-tracked').textContent")),
        "the failed step says why it has no answer");
  const moving = [...Array(replayScans.length - 1).keys()].find((i) => tracked.answers[i].location && tracked.answers[i + 1].location &&
    tracked.answers[i].location.floor === tracked.answers[i + 1].location.floor &&
    (tracked.answers[i].location.x !== tracked.answers[i + 1].location.x || tracked.answers[i].location.y !== tracked.answers[i + 1].location.y));
  await stepTo(moving);
  const before = await marker();
  await stepTo(moving + 1);
  const after = await marker();
  check(before && after && before !== after, "stepping from " + (moving + 1) + " to " + (moving + 2) + " moves the tracked marker (" + before + " -> " + after + ")");
  check(await page.evaluate("document.querySelectorAll('#replay-layer circle.step.tracked').length") === moving + 2 - failed.filter((i) => i <= moving + 1).length,
        "the path is drawn up to the current step");

  const sums = { tracked: 0, replayed: 0, single: 0 };
  let all = 0;
  replayTruth.forEach((t, i) => {
    const located = { tracked: tracked.answers[i].location, replayed: replayed.answers[i].location, single: single.answers[i].location };
    if (Object.values(located).some((l) => !l)) return;
    all += 1;
    for (const [m, l] of Object.entries(located)) sums[m] += Math.hypot(l.x - t.x, l.y - t.y);
  });
  const shownErrors = await page.evaluate("({...document.getElementById('replay').dataset})");
  check(Object.keys(sums).every((m) => Math.abs(Number(shownErrors[m + "MeanErrorM"]) - sums[m] / all) < 1e-9),
        "the page shows the three mean errors against the truth (" +
        Object.keys(sums).map((m) => m + " " + (sums[m] / all).toFixed(2) + " m").join(", ") + ")");

  // The picture: the first walk up to its last answered step, its answers beside the truth.
  await stepTo(Math.max(...[...Array(46).keys()].filter((i) => tracked.answers[i].location)));
  const shot = path.join(args.artifacts, "dashboard-replay.png");
  await page.screenshot(shot);
  console.log("  screenshot " + shot);

  // A track longer than one call: the page sends it in calls of 1000 scans, each continuing the
  // track from the last token of the call before, as a client of the API would.
  const LONG_TRACK = 1020;
  const longRows = rows.slice(0, LONG_TRACK).map((row, i) => {
    const c = cellsOf(row);
    c[col("PHONEID")] = "0";
    c[col("USERID")] = "0";
    c[col("TIMESTAMP")] = String(1371700000 + 2 * i);
    return c.join(",");
  });
  const longFile = path.join(work, "long.csv");
  fs.writeFileSync(longFile, [lines[0], ...longRows].join("\n") + "\n");
  const longScans = longRows.map((row) => ({ readings: scanOf(row), timestampMs: String(1000 * Number(cellsOf(row)[col("TIMESTAMP")])) }));
  const first = await batch({ track: true, scans: longScans.slice(0, 1000) });
  const lastToken = first.answers.filter((a) => a.trackToken).pop().trackToken;
  const rest = await batch({ track: true, scans: [{ ...longScans[1000], trackToken: lastToken }, ...longScans.slice(1001)] });
  const longTracked = [...first.answers, ...rest.answers];
  const fresh = await batch({ track: true, scans: longScans.slice(1000) });
  check(fresh.answers.some((a, i) => a.location && JSON.stringify(a.location) !== JSON.stringify(rest.answers[i].location)),
        "the second call's answers depend on the token carried from the first");
  await page.setFiles("#replay-file", [longFile]);
  await page.waitFor(`/${LONG_TRACK} scans/.test(document.getElementById("replay-track").textContent)`, 10000, "the long CSV's track");
  await page.click("#replay-submit");
  await page.waitFor("!document.getElementById('replay').hidden && document.getElementById('replay').dataset.scans === '" + LONG_TRACK + "'",
                     60000, "the long replay");
  await page.click("#replay-play");
  await stepTo(longScans.length - 1);
  const longDrawn = await drawn("tracked");
  check(longDrawn.length === longTracked.filter((a) => a.location).length && same(longDrawn, longTracked),
        "a track of " + LONG_TRACK + " scans, sent in two calls, is drawn as the API tracks it over two calls (" + longDrawn.length + " steps)");
  const foreign = page.requests.filter((u) => !u.startsWith(base + "/") && !u.startsWith("data:"));
  check(foreign.length === 0, "the replay fetched nothing outside the server" + (foreign.length ? ": " + foreign.join(", ") : ""));
  check(page.problems.length === 0, "the replay logged no error" + (page.problems.length ? ": " + page.problems.join("; ") : ""));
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
  const shots = [...await testDashboard(browser, server.base), await testReport(browser)];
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
