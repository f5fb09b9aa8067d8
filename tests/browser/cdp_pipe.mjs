// A minimal Chrome DevTools Protocol client over Chromium's --remote-debugging-pipe (commands on the
// child's fd 3, answers and events on fd 4, each message JSON ended by a NUL byte): no WebSocket,
// no npm package. Used by the browser tests in this folder.
import { spawn } from "node:child_process";
import fs from "node:fs";
import os from "node:os";
import path from "node:path";

export class Browser {
  // Starts headless Chromium (`binary`, default $CHROMIUM or /usr/bin/chromium).
  static async launch(binary = process.env.CHROMIUM || "/usr/bin/chromium") {
    if (!fs.existsSync(binary)) {
      throw new Error(binary + " not found: install Debian's chromium (tools/install-deps.sh does)");
    }
    const profile = fs.mkdtempSync(path.join(os.tmpdir(), "fabloc-chromium-"));
    const args = [
      "--headless=new", "--remote-debugging-pipe", "--user-data-dir=" + profile,
      "--no-sandbox",  // the tests run as root in CI; the pages are our own
      "--disable-gpu", "--disable-dev-shm-usage", "--no-first-run", "--no-default-browser-check",
      "--disable-extensions", "--disable-background-networking", "--disable-component-update",
      "--disable-sync", "--disable-default-apps", "--hide-scrollbars", "--mute-audio",
      "--font-render-hinting=none", "about:blank",
    ];
    // Its own process group, so close() can stop the helper processes that outlive the browser's
    // main process and would otherwise keep writing into the profile while it is removed.
    const child = spawn(binary, args, { stdio: ["ignore", "ignore", "pipe", "pipe", "pipe"], detached: true });
    let log = "";
    child.stderr.on("data", (d) => { log += d.toString(); if (log.length > 100000) log = log.slice(-50000); });
    const browser = new Browser(child, profile, () => log);
    await browser.send("Target.getTargets");  // answers once the pipe is up
    return browser;
  }

  constructor(child, profile, log) {
    this.child = child;
    this.profile = profile;
    this.log = log;
    this.nextId = 0;
    this.pending = new Map();
    this.listeners = new Set();
    this.exited = false;
    let buffer = Buffer.alloc(0);
    child.stdio[4].on("data", (chunk) => {
      buffer = Buffer.concat([buffer, chunk]);
      for (let end = buffer.indexOf(0); end >= 0; end = buffer.indexOf(0)) {
        const message = JSON.parse(buffer.subarray(0, end).toString("utf8"));
        buffer = buffer.subarray(end + 1);
        this.dispatch(message);
      }
    });
    child.on("exit", (code, signal) => {
      this.exited = true;
      for (const { reject, method } of this.pending.values()) {
        reject(new Error("chromium exited (" + (signal || code) + ") during " + method + "\n" + this.log()));
      }
      this.pending.clear();
    });
  }

  dispatch(message) {
    if (message.id !== undefined) {
      const waiter = this.pending.get(message.id);
      if (!waiter) return;
      this.pending.delete(message.id);
      if (message.error) waiter.reject(new Error(waiter.method + ": " + message.error.message));
      else waiter.resolve(message.result);
      return;
    }
    for (const listener of this.listeners) listener(message);
  }

  send(method, params = {}, sessionId = undefined) {
    if (this.exited) return Promise.reject(new Error("chromium is not running (" + method + ")"));
    const id = ++this.nextId;
    const message = { id, method, params };
    if (sessionId) message.sessionId = sessionId;
    this.child.stdio[3].write(JSON.stringify(message) + "\0");
    return new Promise((resolve, reject) => this.pending.set(id, { resolve, reject, method }));
  }

  // A new tab, attached, with Page, Runtime, Log and Network events on.
  async newPage(width = 1400, height = 1000) {
    const { targetId } = await this.send("Target.createTarget", { url: "about:blank" });
    const { sessionId } = await this.send("Target.attachToTarget", { targetId, flatten: true });
    const page = new Page(this, sessionId);
    for (const domain of ["Page", "Runtime", "Log", "Network"]) await page.send(domain + ".enable");
    await page.send("Emulation.setDeviceMetricsOverride", { width, height, deviceScaleFactor: 1, mobile: false });
    return page;
  }

  async close() {
    if (!this.exited) {
      const exited = new Promise((resolve) => this.child.once("exit", resolve));
      try { await Promise.race([this.send("Browser.close"), sleep(3000)]); } catch (e) { /* gone */ }
      await Promise.race([exited, sleep(5000)]);
    }
    try { process.kill(-this.child.pid, "SIGKILL"); } catch (e) { /* the group is gone already */ }
    try {
      fs.rmSync(this.profile, { recursive: true, force: true, maxRetries: 10, retryDelay: 200 });
    } catch (e) {
      // A leftover temporary profile is untidy, not a failure of the page under test.
      console.error("note: could not remove " + this.profile + ": " + e.message);
    }
  }
}

function sleep(ms) {
  return new Promise((resolve) => setTimeout(resolve, ms));
}

export class Page {
  constructor(browser, sessionId) {
    this.browser = browser;
    this.sessionId = sessionId;
    this.requests = [];   // every URL the page asked for
    this.problems = [];   // console errors, uncaught exceptions, failed loads
    browser.listeners.add((m) => {
      if (m.sessionId !== sessionId) return;
      const p = m.params;
      if (m.method === "Network.requestWillBeSent") this.requests.push(p.request.url);
      if (m.method === "Runtime.consoleAPICalled" && (p.type === "error" || p.type === "assert")) {
        this.problems.push("console." + p.type + ": " + p.args.map((a) => a.value ?? a.description).join(" "));
      }
      if (m.method === "Runtime.exceptionThrown") {
        this.problems.push("uncaught: " + (p.exceptionDetails.exception?.description || p.exceptionDetails.text));
      }
      if (m.method === "Log.entryAdded" && p.entry.level === "error") {
        this.problems.push("log: " + p.entry.text + (p.entry.url ? " (" + p.entry.url + ")" : ""));
      }
      if (m.method === "Network.loadingFailed" && !p.canceled) this.problems.push("load failed: " + p.errorText);
    });
  }

  send(method, params = {}) { return this.browser.send(method, params, this.sessionId); }

  async goto(url) {
    await this.send("Page.navigate", { url });
    await this.waitFor("document.readyState === 'complete'", 30000, "the page " + url + " to load");
  }

  // The value of `expression` in the page (promises awaited). Throws on a page exception.
  async evaluate(expression) {
    const r = await this.send("Runtime.evaluate", { expression, awaitPromise: true, returnByValue: true });
    if (r.exceptionDetails) {
      throw new Error("in the page: " + (r.exceptionDetails.exception?.description || r.exceptionDetails.text) + "\n  " + expression);
    }
    return r.result.value;
  }

  // Polls `expression` until it is truthy; returns its value.
  async waitFor(expression, timeoutMs = 15000, what = expression) {
    const deadline = Date.now() + timeoutMs;
    for (;;) {
      const value = await this.evaluate(expression);
      if (value) return value;
      if (Date.now() > deadline) throw new Error("timed out waiting for " + what);
      await new Promise((r) => setTimeout(r, 100));
    }
  }

  // A real mouse click in the middle of the element `selector` (which must be visible).
  async click(selector) {
    const box = await this.evaluate(`(() => {
      const e = document.querySelector(${JSON.stringify(selector)});
      if (!e) return null;
      e.scrollIntoView({block: "center"});
      const r = e.getBoundingClientRect();
      return r.width > 0 && r.height > 0 ? {x: r.x + r.width / 2, y: r.y + r.height / 2} : null;
    })()`);
    if (!box) throw new Error("nothing visible to click at " + selector);
    for (const type of ["mouseMoved", "mousePressed", "mouseReleased"]) {
      await this.send("Input.dispatchMouseEvent", { type, x: box.x, y: box.y, button: "left", clickCount: 1 });
    }
  }

  // Focuses `selector`, clears it, and types `text` as keyboard input would insert it.
  async type(selector, text) {
    const found = await this.evaluate(`(() => { const e = document.querySelector(${JSON.stringify(selector)});
      if (!e) return false; e.focus(); e.select && e.select(); return true; })()`);
    if (!found) throw new Error("no element " + selector + " to type into");
    await this.send("Input.insertText", { text });
  }

  // Picks `files` (paths) in the file input `selector`, as the user's file dialog would.
  async setFiles(selector, files) {
    const { root } = await this.send("DOM.getDocument", { depth: 0 });
    const { nodeId } = await this.send("DOM.querySelector", { nodeId: root.nodeId, selector });
    if (!nodeId) throw new Error("no file input " + selector);
    await this.send("DOM.setFileInputFiles", { files, nodeId });
  }

  // A PNG of the whole page (up to `maxHeight` pixels tall) written to `file`.
  async screenshot(file, maxHeight = 4000) {
    const metrics = await this.send("Page.getLayoutMetrics");
    const size = metrics.cssContentSize || metrics.contentSize;
    const clip = { x: 0, y: 0, width: Math.ceil(size.width), height: Math.min(maxHeight, Math.ceil(size.height)), scale: 1 };
    const shot = await this.send("Page.captureScreenshot", { format: "png", clip, captureBeyondViewport: true });
    fs.mkdirSync(path.dirname(file), { recursive: true });
    fs.writeFileSync(file, Buffer.from(shot.data, "base64"));
  }
}
