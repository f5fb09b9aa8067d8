// The dashboard's track replay: reads a CSV of scans in the UJIIndoorLoc layout, localizes the
// chosen track three times through POST /v1/sites/{site}:localizeBatch, in batches of at most 1000:
// as one live track (each answer from the scans before it), as a replayed log (`replay`: each
// position revised by the scans after it too) and scan by scan; and animates the three answers step
// by step on the site's plot, beside the truth when the CSV has it. Uses app.js's api(), plot and
// state.
"use strict";

const BATCH_LIMIT = 1000;         // scans per localizeBatch call (the server's limit)
const MAX_REPLAY_SCANS = 20000;   // scans of one track the page replays
const NOT_HEARD = 100;            // UJIIndoorLoc's RSSI for an access point not heard
// TIMESTAMP is in seconds. Relative clocks (WiFine's start at 0) are moved to 2001-09-09, since
// the API reads a timestampMs of 0 as "not given"; intervals, all the filter uses, stay the same.
const RELATIVE_CLOCK_ORIGIN_S = 1e9;

const replay = {
  tracks: [],      // [{label, scans}] of the CSV read last
  scans: [],       // the replayed track: [{line, readings, timestampMs, seconds, truth}]
  tracked: [],     // per scan: its LocalizeResponse in the live track, or null
  replayed: [],    // per scan: its LocalizeResponse in the replayed track, or null
  single: [],      // per scan: its single-scan LocalizeResponse, or null
  trackedErrors: new Map(),  // scan index -> ScanError of the tracked batch
  replayedErrors: new Map(),
  singleErrors: new Map(),
  step: 0,
  timer: null,
};

// ---- Reading the CSV ----

// The tracks of a UJIIndoorLoc-layout CSV, or an Error naming the line and column that is wrong.
function parseReplayCsv(text) {
  const lines = text.split(/\r?\n/).filter((l) => l.trim().length > 0);
  if (lines.length < 2) throw new Error("the CSV needs a header line and at least one scan");
  const header = lines[0].split(",").map((h) => h.trim().replace(/^"|"$/g, "").toUpperCase());
  const column = (name) => header.indexOf(name);
  const waps = [];
  header.forEach((name, i) => { if (/^WAP\d+$/.test(name)) waps.push(i); });
  if (!waps.length) throw new Error("the CSV header names no access point column (WAP001, WAP002, …)");
  const time = column("TIMESTAMP");
  if (time < 0) throw new Error("the CSV header has no TIMESTAMP column");
  const truthColumns = ["LONGITUDE", "LATITUDE", "FLOOR", "BUILDINGID"].map(column);
  const hasTruth = truthColumns.every((i) => i >= 0);
  const phone = column("PHONEID"), user = column("USERID");
  const groups = new Map();
  for (let n = 1; n < lines.length; ++n) {
    const cells = lines[n].split(",");
    if (cells.length !== header.length) {
      throw new Error("CSV line " + (n + 1) + ": " + cells.length + " fields, the header has " + header.length);
    }
    const number = (i) => {
      const v = Number(cells[i]);
      if (cells[i].trim() === "" || !isFinite(v)) throw new Error("CSV line " + (n + 1) + ", " + header[i] + ": '" + cells[i] + "' is not a number");
      return v;
    };
    const readings = [];
    for (const i of waps) {
      const rssi = number(i);
      if (rssi !== NOT_HEARD) readings.push({ bssid: header[i], rssiDbm: rssi });
    }
    const seconds = number(time);
    const truth = hasTruth ? { x: number(truthColumns[0]), y: number(truthColumns[1]),
                               floor: number(truthColumns[2]), building: number(truthColumns[3]) } : null;
    const key = phone >= 0 && user >= 0 ? "phone " + number(phone) + ", user " + number(user) : "all scans";
    if (!groups.has(key)) groups.set(key, []);
    groups.get(key).push({ line: n + 1, readings, seconds, timestampMs: replayTimestampMs(seconds), truth });
  }
  const tracks = [];
  for (const [label, scans] of groups) {
    scans.sort((a, b) => a.seconds - b.seconds || a.line - b.line);
    tracks.push({ label, scans });
  }
  tracks.sort((a, b) => b.scans.length - a.scans.length || a.label.localeCompare(b.label));
  return tracks;
}

function replayTimestampMs(seconds) {
  return Math.round(1000 * (seconds < RELATIVE_CLOCK_ORIGIN_S ? seconds + RELATIVE_CLOCK_ORIGIN_S : seconds));
}

async function readReplayFile(file) {
  if (/\.gz$/i.test(file.name)) {
    const stream = file.stream().pipeThrough(new DecompressionStream("gzip"));
    return await new Response(stream).text();
  }
  return await file.text();
}

function loadReplayText(text) {
  replay.tracks = [];
  const select = $("replay-track");
  select.replaceChildren();
  try {
    replay.tracks = parseReplayCsv(text);
  } catch (e) {
    $("replay-status").textContent = "";
    showError(e.message);
    return false;
  }
  replay.tracks.forEach((t, i) => {
    const option = document.createElement("option");
    option.value = String(i);
    option.textContent = t.label + " (" + t.scans.length + " scans)";
    select.appendChild(option);
  });
  const scans = replay.tracks.reduce((n, t) => n + t.scans.length, 0);
  $("replay-status").textContent = scans + " scans in " + replay.tracks.length + " track" + (replay.tracks.length === 1 ? "" : "s") +
    (replay.tracks[0].scans[0].truth ? ", with the truth" : ", without the truth");
  return true;
}

// ---- Localizing ----

// The scans of `scans` localized through localizeBatch with `how` ({track, replay}, the request's
// fields), in calls of at most BATCH_LIMIT scans (a track goes on from one call to the next through
// its last token; a replayed one is revised within each call). Fills `answers` and `errors` (scan
// index -> ScanError).
async function localizeAll(site, scans, how, answers, errors) {
  const track = how.track;
  let token = "";
  for (let begin = 0; begin < scans.length; begin += BATCH_LIMIT) {
    const chunk = scans.slice(begin, begin + BATCH_LIMIT).map((s, i) => {
      const scan = { readings: s.readings };
      if (track) {
        scan.timestampMs = String(s.timestampMs);
        if (i === 0 && token) scan.trackToken = token;
      }
      return scan;
    });
    const answer = await api("POST", "/v1/sites/" + encodeURIComponent(site) + ":localizeBatch", { ...how, scans: chunk });
    const failed = new Set();
    for (const e of answer.errors || []) {
      errors.set(begin + e.index, e);
      failed.add(e.index);
    }
    (answer.answers || []).forEach((a, i) => {
      answers[begin + i] = failed.has(i) ? null : a;
      if (!failed.has(i) && a.trackToken) token = a.trackToken;
    });
  }
}

async function runReplay() {
  showError("");
  const track = replay.tracks[Number($("replay-track").value)];
  if (!track) {
    showError("nothing to replay: paste a CSV of scans or pick a file");
    return;
  }
  if (track.scans.length > MAX_REPLAY_SCANS) {
    showError("the track has " + track.scans.length + " scans; the page replays at most " + MAX_REPLAY_SCANS);
    return;
  }
  const site = state.site;
  stopReplay();
  $("replay-submit").disabled = true;
  $("replay-status").textContent = "localizing " + track.scans.length + " scans as a live track, as a replayed log and one by one…";
  try {
    const answers = () => new Array(track.scans.length).fill(null);
    const tracked = answers(), replayed = answers(), single = answers();
    const trackedErrors = new Map(), replayedErrors = new Map(), singleErrors = new Map();
    await localizeAll(site, track.scans, { track: true }, tracked, trackedErrors);
    await localizeAll(site, track.scans, { track: true, replay: true }, replayed, replayedErrors);
    await localizeAll(site, track.scans, { track: false }, single, singleErrors);
    if (state.site !== site) return;
    Object.assign(replay, { scans: track.scans, tracked, replayed, single, trackedErrors, replayedErrors, singleErrors, step: 0 });
    state.answer = null;  // the replay takes the plot from a tried scan
    $("answer").hidden = true;
    drawPlot();
    const failed = new Set([...trackedErrors.keys(), ...replayedErrors.keys(), ...singleErrors.keys()]).size;
    $("replay-status").textContent = track.label + ": " + track.scans.length + " scans" +
      (failed ? ", " + failed + " without an answer (see their steps)" : "");
    $("replay").hidden = false;
    $("replay-legend").hidden = false;
    $("replay-slider").max = String(track.scans.length - 1);
    renderReplaySummary();
    showStep(0);
    playReplay();
  } finally {
    $("replay-submit").disabled = false;
  }
}

// ---- Figures ----

function distance(answer, truth) {
  return Math.hypot(answer.location.x - truth.x, answer.location.y - truth.y);
}

const METHODS = ["tracked", "replayed", "single"];

// Per method, the summed 2D error and the floor hits over the scans that every method answered and
// that have a truth (`scans` of them).
function replayFigures() {
  const figures = { scans: 0 };
  for (const m of METHODS) figures[m] = { error: 0, floors: 0 };
  replay.scans.forEach((s, i) => {
    const answers = METHODS.map((m) => replay[m][i]);
    if (!s.truth || answers.some((a) => !a)) return;
    figures.scans += 1;
    METHODS.forEach((m, j) => {
      const l = answers[j].location;
      figures[m].error += distance(answers[j], s.truth);
      if (l.building === s.truth.building && l.floor === s.truth.floor) figures[m].floors += 1;
    });
  });
  return figures;
}

function resetsOf() {
  const resets = [];
  replay.tracked.forEach((a, i) => { if (a && a.trackReset) resets.push(i); });
  return resets;
}

function renderReplaySummary() {
  const body = $("replay-summary").tBodies[0];
  body.replaceChildren();
  // One row: its label, then a cell per method (METHODS' order).
  const row = (label, cells) => {
    const tr = document.createElement("tr");
    const th = document.createElement("th");
    th.textContent = label;
    tr.appendChild(th);
    for (const text of cells) cell(tr, text);
    body.appendChild(tr);
    return tr;
  };
  row("answered scans", METHODS.map((m) => replay[m].filter(Boolean).length + " / " + replay.scans.length));
  const f = replayFigures();
  const box = $("replay");
  box.dataset.scans = replay.scans.length;
  for (const m of METHODS) delete box.dataset[m + "MeanErrorM"];
  if (f.scans) {
    for (const m of METHODS) box.dataset[m + "MeanErrorM"] = f[m].error / f.scans;
    row("mean error (" + f.scans + " scans)", METHODS.map((m) => (f[m].error / f.scans).toFixed(2) + " m")).id = "replay-mean-error";
    row("right floor", METHODS.map((m) => percent(f[m].floors / f.scans)));
  }
  const resets = resetsOf();
  row("filter resets", [String(resets.length), "–", "–"]);
  const list = $("replay-resets");
  list.replaceChildren();
  if (!resets.length) return;
  const label = document.createElement("span");
  label.className = "hint";
  label.textContent = "resets at step: ";
  list.appendChild(label);
  for (const i of resets.slice(0, 60)) {
    const jump = document.createElement("button");
    jump.type = "button";
    jump.className = "link";
    jump.textContent = String(i + 1);
    jump.title = replay.tracked[i].trackReset.reason + ": " + replay.tracked[i].trackReset.message;
    jump.addEventListener("click", () => { stopReplay(); showStep(i); });
    list.appendChild(jump);
  }
  if (resets.length > 60) list.appendChild(document.createTextNode(" …"));
}

// ---- The animation ----

function playReplay() {
  stopReplay();
  if (replay.step >= replay.scans.length - 1) showStep(0);
  const interval = 1000 / Number($("replay-speed").value);
  replay.timer = setInterval(() => {
    if (replay.step >= replay.scans.length - 1) {
      stopReplay();
      return;
    }
    showStep(replay.step + 1);
  }, interval);
  $("replay-play").textContent = "Pause";
}

function stopReplay() {
  if (replay.timer !== null) clearInterval(replay.timer);
  replay.timer = null;
  $("replay-play").textContent = "Play";
}

function where(answer, truth) {
  const l = answer.location;
  let text = "building " + l.building + ", floor " + l.floor + " at " + l.x.toFixed(2) + ", " + l.y.toFixed(2);
  if (truth) text += " – " + distance(answer, truth).toFixed(1) + " m off" +
    (l.building !== truth.building || l.floor !== truth.floor ? ", wrong floor" : "");
  return text;
}

function showStep(step) {
  replay.step = Math.max(0, Math.min(replay.scans.length - 1, step));
  const i = replay.step;
  const s = replay.scans[i], t = replay.tracked[i], r = replay.replayed[i], o = replay.single[i];
  $("replay-slider").value = String(i);
  const previous = i > 0 ? replay.scans[i - 1] : null;
  const clock = s.seconds >= RELATIVE_CLOCK_ORIGIN_S ? new Date(s.seconds * 1000).toISOString().replace(".000Z", "Z") : "t = " + s.seconds + " s";
  $("replay-step").textContent = (i + 1) + " of " + replay.scans.length + ", " + clock +
    (previous ? " (+" + (s.seconds - previous.seconds) + " s)" : "") + ", CSV line " + s.line;
  const failure = (errors) => errors.has(i) ? "no answer: " + errors.get(i).reason + ": " + errors.get(i).message : "no answer";
  $("replay-tracked").textContent = t ? where(t, s.truth) : failure(replay.trackedErrors);
  $("replay-replayed").textContent = r ? where(r, s.truth) : failure(replay.replayedErrors);
  $("replay-single").textContent = o ? where(o, s.truth) : failure(replay.singleErrors);
  $("replay-truth").textContent = s.truth ? "building " + s.truth.building + ", floor " + s.truth.floor + " at " +
    s.truth.x.toFixed(2) + ", " + s.truth.y.toFixed(2) : "not in the CSV";
  const reset = t && t.trackReset;
  $("replay-reset").textContent = reset ? "reset: " + reset.reason + " – " + reset.message : (t ? "continues the track" : "–");
  $("replay-reset").className = reset ? "reset-reason" : "";
  const box = $("replay");
  box.dataset.step = i;
  box.dataset.reset = reset ? reset.reason : "";
  // The plot follows the step to its floor, as it follows a tried scan's answer.
  const shown = t || o;
  const key = shown ? shown.location.building + ":" + shown.location.floor : null;
  if (key && key !== state.floorKey && state.floors.some((f) => f.building + ":" + f.floor === key)) {
    state.floorKey = key;
    $("floor").value = key;
    drawPlot();
  } else {
    drawReplayLayer($("plot"), state.frame);
  }
}

// The steps up to the current one: polylines and dots of the truth, the single-scan answers, the
// tracked path and the replayed one, in the plotted building; another floor's dots faded; the
// step's markers.
function drawReplayLayer(plot, frame) {
  const old = document.getElementById("replay-layer");
  if (old) old.remove();
  if (!frame || !replay.scans.length) return;
  const layer = svg("g", { id: "replay-layer" }, plot);
  const upTo = replay.step;
  const series = [
    { name: "truth", at: (i) => replay.scans[i].truth },
    { name: "single", at: (i) => replay.single[i] && replay.single[i].location },
    { name: "tracked", at: (i) => replay.tracked[i] && replay.tracked[i].location },
    { name: "replayed", at: (i) => replay.replayed[i] && replay.replayed[i].location },
  ];
  const current = {};
  for (const { name, at } of series) {
    const points = [];
    const dots = svg("g", { class: "series " + name }, layer);
    for (let i = 0; i <= upTo; ++i) {
      const l = at(i);
      if (!l || l.building !== frame.building) continue;
      const x = frame.X(l.x), y = frame.Y(l.y);
      points.push(x.toFixed(1) + "," + y.toFixed(1));
      const reset = name === "tracked" && replay.tracked[i].trackReset;
      const dot = svg("circle", { cx: x, cy: y, r: reset ? 4 : 2.6,
        class: "step " + name + (l.floor !== frame.floor ? " off-floor" : "") + (reset ? " reset" : ""),
        "data-step": i, "data-x": l.x, "data-y": l.y, "data-floor": l.floor }, dots);
      if (reset) svg("title", {}, dot).textContent = "step " + (i + 1) + ": reset, " + reset.reason;
      if (i === upTo) current[name] = { x, y, onFloor: l.floor === frame.floor };
    }
    if (points.length > 1) layer.insertBefore(svg("polyline", { points: points.join(" "), class: "path " + name }), dots);
  }
  if (current.truth) {
    for (const name of ["single", "tracked", "replayed"]) {
      if (current[name]) svg("line", { x1: current.truth.x, y1: current.truth.y, x2: current[name].x, y2: current[name].y, class: "miss " + name }, layer);
    }
  }
  for (const name of ["truth", "single", "tracked", "replayed"]) {
    const c = current[name];
    if (c) svg("circle", { cx: c.x, cy: c.y, r: 7, id: "replay-now-" + name, class: "now " + name + (c.onFloor ? "" : " off-floor") }, layer);
  }
}

// The plot zoomed to every step of the replay in `building` (all floors, so the axes hold still
// while it plays), with a margin, at least ZOOM_MIN_SPAN_M wide.
const ZOOM_MARGIN_M = 8;
const ZOOM_MIN_SPAN_M = 40;
function replayZoom(building) {
  if (!replay.scans.length) return null;
  let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
  replay.scans.forEach((s, i) => {
    for (const l of [s.truth, ...METHODS.map((m) => replay[m][i] && replay[m][i].location)]) {
      if (!l || l.building !== building) continue;
      x0 = Math.min(x0, l.x); x1 = Math.max(x1, l.x);
      y0 = Math.min(y0, l.y); y1 = Math.max(y1, l.y);
    }
  });
  if (x0 === Infinity) return null;
  const grow = (lo, hi) => {
    const extra = Math.max(ZOOM_MARGIN_M, (ZOOM_MIN_SPAN_M - (hi - lo)) / 2);
    return [lo - extra, hi + extra];
  };
  [x0, x1] = grow(x0, x1);
  [y0, y1] = grow(y0, y1);
  return { x0, x1, y0, y1, label: "zoomed to the replay" };
}

// ---- Start ----

function clearReplay() {
  stopReplay();
  Object.assign(replay, { scans: [], tracked: [], replayed: [], single: [], trackedErrors: new Map(), replayedErrors: new Map(),
    singleErrors: new Map(), step: 0 });
  $("replay").hidden = true;
  $("replay-legend").hidden = true;
}

document.addEventListener("DOMContentLoaded", () => {
  plotLayers.push(drawReplayLayer);
  plotZooms.push(replayZoom);
  answerListeners.push(clearReplay);
  siteListeners.push(() => {
    clearReplay();
    $("replay-panel").hidden = false;
  });
  $("replay-file").addEventListener("change", () => {
    const file = $("replay-file").files[0];
    if (!file) return;
    showError("");
    $("replay-status").textContent = "reading " + file.name + "…";
    readReplayFile(file).then((text) => {
      $("replay-csv").value = "";
      loadReplayText(text);
    }).catch((e) => showError("cannot read " + file.name + ": " + e.message));
  });
  $("replay-csv").addEventListener("change", () => {
    if ($("replay-csv").value.trim()) {
      $("replay-file").value = "";
      showError("");
      loadReplayText($("replay-csv").value);
    }
  });
  $("replay-submit").addEventListener("click", () => {
    if ($("replay-csv").value.trim() && !replay.tracks.length && !loadReplayText($("replay-csv").value)) return;
    runReplay().catch(handleError);
  });
  $("replay-play").addEventListener("click", () => (replay.timer === null ? playReplay() : stopReplay()));
  $("replay-slider").addEventListener("input", () => { stopReplay(); showStep(Number($("replay-slider").value)); });
  $("replay-speed").addEventListener("change", () => { if (replay.timer !== null) playReplay(); });
});
