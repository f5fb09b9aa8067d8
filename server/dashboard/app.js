// The fabloc dashboard: lists the sites, plots a site's places per floor, and localizes a pasted
// scan, all through this server's HTTP API (replay.js adds the track replay on the same plot). The API key, when the server needs one, is kept in
// sessionStorage only (gone when the tab closes) and sent only to this server.
"use strict";

const KEY_STORAGE = "fabloc.apiKey";
const NO_KEY_STORAGE = "fabloc.noKey";  // the user chose to go on without a key
const PLACES_PAGE_SIZE = 2000;
const SVG_NS = "http://www.w3.org/2000/svg";

const state = {
  sites: [],
  site: null,         // the selected site's name
  places: [],         // [{placeId, location}] of the selected site
  floors: [],         // [{building, floor, count}]
  floorKey: null,     // "building:floor"
  answer: null,       // the last LocalizeResponse
  frame: null,        // the plot's building, floor and metres-to-pixels maps, once drawn
  refreshTimer: null,
};

// Other panels' parts of the page: layers drawn on top of the plot, called with (svg, frame) after
// every redraw; zooms, called with the plotted building, that may return the part of it to plot
// ({x0, x1, y0, y1, label}); listeners told the site's name when another site is picked, and told when a tried
// scan's answer takes the plot (the plot shows one thing at a time).
const plotLayers = [];
const plotZooms = [];
const siteListeners = [];
const answerListeners = [];

const $ = (id) => document.getElementById(id);

class ApiError extends Error {
  constructor(status, message) {
    super(message);
    this.status = status;
  }
}

function apiKey() { return sessionStorage.getItem(KEY_STORAGE) || ""; }

async function api(method, path, body) {
  const headers = { "Accept": "application/json" };
  const key = apiKey();
  if (key) headers["Authorization"] = "Bearer " + key;
  if (body !== undefined) headers["Content-Type"] = "application/json";
  let response;
  try {
    response = await fetch(path, { method, headers, body: body === undefined ? undefined : JSON.stringify(body), cache: "no-store" });
  } catch (e) {
    throw new ApiError(0, "the server did not answer " + method + " " + path + " (" + e.message + ")");
  }
  let payload = null;
  try { payload = await response.json(); } catch (e) { payload = null; }
  if (!response.ok) {
    const message = payload && payload.error && payload.error.message ? payload.error.message : "HTTP " + response.status;
    throw new ApiError(response.status, message);
  }
  return payload;
}

function showError(message) {
  const box = $("error");
  box.textContent = message;
  box.hidden = !message;
}

function showAuth(message) {
  $("auth-message").textContent = message;
  $("auth").hidden = false;
  $("app").hidden = true;
  $("change-key").hidden = true;
  $("token").value = "";
  $("token").focus();
}

// Errors that mean "this key will not do" send the user back to the key form.
function handleError(e) {
  if (e instanceof ApiError && (e.status === 401 || e.status === 403)) {
    showAuth(apiKey() ? "The server refused this API key: " + e.message : "This server needs an API key: " + e.message);
    return;
  }
  showError(e.message);
}

function keyStateText() {
  $("key-state").textContent = apiKey() ? "API key set for this tab" : "no API key";
  $("change-key").hidden = false;
}

// ---- Sites ----

async function loadSites() {
  const answer = await api("GET", "/v1/sites");
  state.sites = (answer && answer.sites) || [];
  $("auth").hidden = true;
  $("app").hidden = false;
  keyStateText();
  renderSites();
}

function cell(row, text, className) {
  const td = document.createElement("td");
  if (className) {
    const span = document.createElement("span");
    span.className = className;
    span.textContent = text;
    td.appendChild(span);
  } else {
    td.textContent = text;
  }
  row.appendChild(td);
}

function renderSites() {
  const body = $("sites").tBodies[0];
  body.replaceChildren();
  for (const site of state.sites) {
    const row = document.createElement("tr");
    row.dataset.site = site.name;
    if (site.name === state.site) row.classList.add("selected");
    cell(row, site.name);
    cell(row, site.modelVersion || "–");
    cell(row, site.places ? site.places.toLocaleString("en") : "–");
    cell(row, site.accessPoints ? site.accessPoints.toLocaleString("en") : "–");
    const stateName = (site.state || "STATE_UNSPECIFIED");
    cell(row, stateName.toLowerCase(), "state " + stateName);
    const training = site.state === "TRAINING" ? "first training" : (site.retraining ? "retraining" : "–");
    cell(row, training);
    if (site.error) row.title = site.error;
    row.addEventListener("click", () => selectSite(site.name).catch(handleError));
    body.appendChild(row);
  }
  $("sites-empty").hidden = state.sites.length > 0;
}

async function selectSite(name) {
  showError("");
  state.site = name;
  state.answer = null;
  state.places = [];
  renderSites();
  $("site-panel").hidden = false;
  $("scan-panel").hidden = false;
  $("answer").hidden = true;
  $("site-title").textContent = name;
  for (const listener of siteListeners) listener(name);
  $("places-count").textContent = "loading places…";
  const site = state.sites.find((s) => s.name === name);
  if (!site || site.state !== "SERVING") {
    $("places-count").textContent = "This site has no serving model yet.";
    $("floor").replaceChildren();
    drawPlot();
    return;
  }
  const places = [];
  let token = "";
  do {
    const query = "?pageSize=" + PLACES_PAGE_SIZE + (token ? "&pageToken=" + encodeURIComponent(token) : "");
    const page = await api("GET", "/v1/sites/" + encodeURIComponent(name) + "/places" + query);
    if (state.site !== name) return;  // another site was picked meanwhile
    places.push(...(page.places || []));
    token = page.nextPageToken || "";
  } while (token);
  state.places = places;
  const floors = new Map();
  for (const p of places) {
    const key = p.location.building + ":" + p.location.floor;
    const entry = floors.get(key) || { building: p.location.building, floor: p.location.floor, count: 0 };
    entry.count += 1;
    floors.set(key, entry);
  }
  state.floors = [...floors.values()].sort((a, b) => a.building - b.building || a.floor - b.floor);
  const select = $("floor");
  select.replaceChildren();
  for (const f of state.floors) {
    const option = document.createElement("option");
    option.value = f.building + ":" + f.floor;
    option.textContent = "building " + f.building + ", floor " + f.floor + " (" + f.count + " places)";
    select.appendChild(option);
  }
  state.floorKey = state.floors.length ? state.floors[0].building + ":" + state.floors[0].floor : null;
  select.value = state.floorKey || "";
  drawPlot();
}

// ---- The plot ----

function svg(tag, attributes, parent) {
  const element = document.createElementNS(SVG_NS, tag);
  for (const [k, v] of Object.entries(attributes)) element.setAttribute(k, String(v));
  if (parent) parent.appendChild(element);
  return element;
}

function niceStep(span, ticks) {
  const raw = span / ticks;
  const magnitude = Math.pow(10, Math.floor(Math.log10(raw)));
  for (const m of [1, 2, 5, 10]) if (m * magnitude >= raw) return m * magnitude;
  return 10 * magnitude;
}

function drawPlot() {
  const plot = $("plot");
  plot.replaceChildren();
  state.frame = null;
  const [building, floor] = (state.floorKey || "").split(":").map(Number);
  const inBuilding = state.places.filter((p) => p.location.building === building);
  const onFloor = inBuilding.filter((p) => p.location.floor === floor);
  $("places-count").textContent = state.floorKey === null ? "" :
    onFloor.length + " known places on building " + building + ", floor " + floor + " (of " + state.places.length + " in the site)";
  if (!inBuilding.length) {
    plot.setAttribute("viewBox", "0 0 800 200");
    return;
  }
  // One frame per building (every floor on the same axes), metres from its south-west corner,
  // unless a panel zooms in on what it shows.
  let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
  const zoom = plotZooms.map((z) => z(building)).find(Boolean);
  if (zoom) {
    ({ x0, x1, y0, y1 } = zoom);
    $("places-count").textContent += ", " + zoom.label;
  } else {
    for (const p of inBuilding) {
      x0 = Math.min(x0, p.location.x); x1 = Math.max(x1, p.location.x);
      y0 = Math.min(y0, p.location.y); y1 = Math.max(y1, p.location.y);
    }
  }
  const pad = 5;
  const spanX = Math.max(1, x1 - x0) + 2 * pad, spanY = Math.max(1, y1 - y0) + 2 * pad;
  const margin = { left: 58, right: 16, top: 14, bottom: 44 };
  const width = 820;
  const plotW = width - margin.left - margin.right;
  const plotH = Math.min(720, Math.max(260, plotW * spanY / spanX));
  const scale = Math.min(plotW / spanX, plotH / spanY);
  const height = plotH + margin.top + margin.bottom;
  plot.setAttribute("viewBox", "0 0 " + width + " " + height);
  const X = (x) => margin.left + (x - x0 + pad) * scale;
  const Y = (y) => margin.top + plotH - (y - y0 + pad) * scale;
  state.frame = { building, floor, X, Y, scale, x0, y0 };
  const metresX = plotW / scale, metresY = plotH / scale;
  const step = niceStep(Math.max(metresX, metresY), 8);
  for (let m = 0; m <= metresX - pad; m += step) {
    const px = margin.left + (m + pad) * scale;
    svg("line", { x1: px, y1: margin.top, x2: px, y2: margin.top + plotH, class: "grid" }, plot);
    svg("text", { x: px, y: margin.top + plotH + 16, "text-anchor": "middle" }, plot).textContent = String(m);
  }
  for (let m = 0; m <= metresY - pad; m += step) {
    const py = margin.top + plotH - (m + pad) * scale;
    svg("line", { x1: margin.left, y1: py, x2: margin.left + plotW, y2: py, class: "grid" }, plot);
    svg("text", { x: margin.left - 6, y: py + 4, "text-anchor": "end" }, plot).textContent = String(m);
  }
  svg("rect", { x: margin.left, y: margin.top, width: plotW, height: plotH, class: "frame" }, plot);
  svg("text", { x: margin.left + plotW / 2, y: height - 8, "text-anchor": "middle", class: "axis-label" }, plot).textContent =
    "x (m, east of " + x0.toFixed(1) + ")";
  const yLabel = svg("text", { x: 0, y: 0, "text-anchor": "middle", class: "axis-label",
    transform: "translate(14 " + (margin.top + plotH / 2) + ") rotate(-90)" }, plot);
  yLabel.textContent = "y (m, north of " + y0.toFixed(1) + ")";

  const answer = state.answer;
  const matchRank = new Map();
  if (answer) (answer.matches || []).forEach((m, i) => matchRank.set(m.placeId, i + 1));
  const places = svg("g", { id: "places" }, plot);
  const inFrame = (l) => X(l.x) >= margin.left && X(l.x) <= margin.left + plotW && Y(l.y) >= margin.top && Y(l.y) <= margin.top + plotH;
  for (const p of onFloor) {
    if (zoom && !inFrame(p.location)) continue;
    const isMatch = matchRank.has(p.placeId);
    const dot = svg("circle", { cx: X(p.location.x), cy: Y(p.location.y), r: isMatch ? 4 : 2.4,
      class: isMatch ? "place match" : "place", "data-place-id": p.placeId }, places);
    svg("title", {}, dot).textContent = "place " + p.placeId + " (" + (p.location.x - x0).toFixed(1) + ", " + (p.location.y - y0).toFixed(1) + ") m";
  }
  drawAnswer(plot, answer, building, floor, X, Y, scale, matchRank);
  for (const layer of plotLayers) layer(plot, state.frame);
}

function drawAnswer(plot, answer, building, floor, X, Y, scale, matchRank) {
  if (!answer) return;
  const highlighted = svg("g", { id: "matches-layer" }, plot);
  const ranksAt = new Map();  // places often share a spot: one label lists their ranks
  for (const m of answer.matches || []) {
    const l = m.location;
    if (l.building !== building || l.floor !== floor) continue;
    svg("circle", { cx: X(l.x), cy: Y(l.y), r: 8, class: "match-ring", "data-place-id": m.placeId }, highlighted);
    const spot = X(l.x).toFixed(0) + "," + Y(l.y).toFixed(0);
    const entry = ranksAt.get(spot) || { x: X(l.x), y: Y(l.y), ranks: [] };
    entry.ranks.push(matchRank.get(m.placeId));
    ranksAt.set(spot, entry);
  }
  for (const { x, y, ranks } of ranksAt.values()) {
    svg("text", { x: x + 10, y: y - 8, class: "match-rank" }, highlighted).textContent = "#" + ranks.join(",");
  }
  const l = answer.location;
  if (l.building === building && l.floor === floor) {
    const layer = svg("g", { id: "answer-layer" }, plot);
    if (answer.accuracyM > 0) {
      svg("circle", { cx: X(l.x), cy: Y(l.y), r: Math.max(2, answer.accuracyM * scale), class: "accuracy" }, layer);
    }
    const dot = svg("circle", { cx: X(l.x), cy: Y(l.y), r: 6, class: "answer", id: "answer-dot" }, layer);
    svg("title", {}, dot).textContent = "answer (" + (l.x - state.frame.x0).toFixed(1) + ", " + (l.y - state.frame.y0).toFixed(1) + ") m";
  }
}

// ---- Try a scan ----

// Readings from JSON ({"readings": [...]}, or the array itself) or BSSID=RSSI lines. Throws an
// Error naming the line or entry that is wrong.
function parseScan(text) {
  const trimmed = text.trim();
  if (!trimmed) throw new Error("the scan is empty: paste BSSID=RSSI lines or JSON");
  const readings = [];
  if (trimmed[0] === "{" || trimmed[0] === "[") {
    let parsed;
    try { parsed = JSON.parse(trimmed); } catch (e) { throw new Error("the scan is not valid JSON: " + e.message); }
    const list = Array.isArray(parsed) ? parsed : parsed.readings;
    if (!Array.isArray(list)) throw new Error("the JSON scan needs a \"readings\" array");
    list.forEach((r, i) => {
      const rssi = r.rssiDbm !== undefined ? r.rssiDbm : (r.rssi_dbm !== undefined ? r.rssi_dbm : r.rssi);
      if (typeof r.bssid !== "string" || !r.bssid) throw new Error("readings[" + i + "]: no bssid");
      if (typeof rssi !== "number" || !isFinite(rssi)) throw new Error("readings[" + i + "]: rssiDbm is not a number");
      readings.push({ bssid: r.bssid, rssiDbm: rssi });
    });
  } else {
    trimmed.split(/\r?\n/).forEach((line, i) => {
      for (const item of line.split(/[\s,;]+/).filter(Boolean)) {
        const at = item.lastIndexOf("=");
        const bssid = at > 0 ? item.slice(0, at) : "";
        const rssi = at > 0 ? Number(item.slice(at + 1)) : NaN;
        if (!bssid || item.slice(at + 1) === "" || !isFinite(rssi)) {
          throw new Error("line " + (i + 1) + ": '" + item + "' is not BSSID=RSSI");
        }
        readings.push({ bssid, rssiDbm: rssi });
      }
    });
  }
  return readings;
}

function percent(p) { return (100 * p).toFixed(1) + " %"; }

async function submitScan() {
  showError("");
  let readings;
  try {
    readings = parseScan($("scan").value);
  } catch (e) {
    showError(e.message);
    return;
  }
  const topK = Math.max(0, Math.min(50, Number($("topk").value) || 0));
  const site = state.site;
  $("scan-submit").disabled = true;
  try {
    const answer = await api("POST", "/v1/sites/" + encodeURIComponent(site) + ":localize", { readings, topK });
    if (state.site !== site) return;
    state.answer = answer;
    for (const listener of answerListeners) listener();
    const key = answer.location.building + ":" + answer.location.floor;
    if (state.floors.some((f) => f.building + ":" + f.floor === key)) {
      state.floorKey = key;
      $("floor").value = key;
    }
    renderAnswer();
    drawPlot();
  } finally {
    $("scan-submit").disabled = false;
  }
}

function renderAnswer() {
  const a = state.answer;
  const l = a.location;
  const box = $("answer");
  box.hidden = false;
  box.dataset.building = l.building;
  box.dataset.floor = l.floor;
  box.dataset.x = l.x;
  box.dataset.y = l.y;
  box.dataset.confidence = a.confidence;
  box.dataset.newPlaceProbability = a.newPlaceProbability;
  box.dataset.matches = (a.matches || []).length;
  $("answer-floor").textContent = "building " + l.building + ", floor " + l.floor;
  $("answer-position").textContent = l.x.toFixed(2) + ", " + l.y.toFixed(2);
  $("answer-accuracy").textContent = a.accuracyM > 0 ? "± " + a.accuracyM.toFixed(1) + " m" : "not given by this server";
  $("answer-confidence").textContent = percent(a.confidence);
  $("answer-new-place").textContent = percent(a.newPlaceProbability);
  $("answer-readings").textContent = a.knownReadings + " / " + a.unknownBssids;
  $("answer-version").textContent = a.modelVersion;
  const body = $("matches").tBodies[0];
  body.replaceChildren();
  (a.matches || []).forEach((m, i) => {
    const row = document.createElement("tr");
    if (m.location.building !== l.building || m.location.floor !== l.floor) row.className = "off-floor";
    cell(row, String(i + 1));
    cell(row, String(m.placeId));
    cell(row, percent(m.probability));
    cell(row, m.location.building + " / " + m.location.floor);
    cell(row, m.location.x.toFixed(1) + ", " + m.location.y.toFixed(1));
    body.appendChild(row);
  });
}

// ---- Start ----

function start() {
  $("auth-form").addEventListener("submit", (event) => {
    event.preventDefault();
    const key = $("token").value.trim();
    if (key) {
      sessionStorage.setItem(KEY_STORAGE, key);
      sessionStorage.removeItem(NO_KEY_STORAGE);
    } else {
      sessionStorage.removeItem(KEY_STORAGE);
      sessionStorage.setItem(NO_KEY_STORAGE, "1");
    }
    showError("");
    loadSites().catch(handleError);
  });
  $("change-key").addEventListener("click", () => {
    sessionStorage.removeItem(KEY_STORAGE);
    sessionStorage.removeItem(NO_KEY_STORAGE);
    showAuth("Enter another API key (or none, if the server has no keys).");
  });
  $("refresh").addEventListener("click", () => loadSites().catch(handleError));
  $("floor").addEventListener("change", () => { state.floorKey = $("floor").value; drawPlot(); });
  $("scan-submit").addEventListener("click", () => submitScan().catch(handleError));
  // The site list keeps up with trainings while the page is open.
  state.refreshTimer = setInterval(() => {
    if (!$("app").hidden && !document.hidden) loadSites().catch(() => {});
  }, 10000);
  // Without a key, ask first: a request bound to be refused would only log an error.
  if (apiKey() || sessionStorage.getItem(NO_KEY_STORAGE)) {
    loadSites().catch(handleError);
  } else {
    showAuth("Enter your API key (leave it empty if this server runs without keys).");
  }
}

document.addEventListener("DOMContentLoaded", start);
