// node tools/node/browser_check.mjs --url URL --expect-objects N --expect-highlighted M [options] [phases]
//
// Drives Debian's chromium (puppeteer-core, software WebGL through SwiftShader) against the hvs web view
// (server/web/, `hvs serve --web`) and checks the markers the page sets on #hvs-viewer once it has shown a state:
// data-ready="1", data-version, data-objects (accepted objects shown), data-highlighted (new-object points shown).
//
// Options (global):
//   --url URL               the page, e.g. http://127.0.0.1:8080/?token=T
//   --screenshot FILE.png   screenshot after each phase: FILE.png, then FILE_2.png, FILE_3.png, ...
//   --timeout-s S           how long each phase may wait for the page (default 60)
//   --min-pixels P          the canvas must have at least P non-background pixels after each phase (default 500; 0: off)
//   --modules DIR           node_modules holding puppeteer-core (default .cache/node/node_modules of the repository)
//   --chromium PATH         the browser (default /usr/bin/chromium)
// Expectations of the current phase (the first phase is the page load):
//   --expect-objects N | MIN:MAX      data-objects == N, or within [MIN, MAX]
//   --expect-highlighted M | MIN:MAX   data-highlighted == M, or within [MIN, MAX] (either side may be empty)
//   --expect-version-above V           wait until data-version > V (later phases: default the previous version)
//   --expect-version V                 wait until data-version == V (e.g. after a server restart)
// Later phases, each starting a new phase; the options after it apply to it:
//   --then-command "CMD"    runs CMD with bash (its output goes to stderr; it must exit 0), then waits until the page
//                           shows a newer version (data-version > V) and is ready again
//   --open-glb FILE         opens FILE with the page's "Open .glb" input and waits until it is shown
//   --then-expect-objects N, --then-expect-highlighted M   the same as --expect-* of the latest later phase
//
// Prints one JSON line: {ok, objects, highlighted, version, console_errors: [...], screenshots: [...], phases: [...],
// failures: [...], elapsed_s}; exit 0 only when every expectation held and the page logged no error (console errors,
// uncaught exceptions, failed requests, HTTP >= 400 answers to the page's own requests); 1 otherwise, 2 on bad usage.
import { spawn } from 'node:child_process';
import { existsSync } from 'node:fs';
import { createRequire } from 'node:module';
import { dirname, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';

const t0 = Date.now();
const repo = resolve(dirname(fileURLToPath(import.meta.url)), '../..');

function usage(msg) {
  if (msg) console.error(`browser_check: ${msg}`);
  console.error('usage: browser_check.mjs --url URL [--expect-objects N|MIN:MAX] [--expect-highlighted M|MIN:MAX] ' +
    '[--screenshot out.png] [--timeout-s 60] [--min-pixels 500] [--then-command CMD [--expect-version-above V | ' +
    '--expect-version V] [--then-expect-objects N] [--then-expect-highlighted M]]... [--open-glb FILE ' +
    '[--expect-objects N]]...   (see the head of this file)');
  process.exit(2);
}

function parseRange(s, flag) {
  const m = /^(-?\d*)(?::(-?\d*))?$/.exec(String(s));
  if (!m || (m[1] === '' && m[2] === undefined)) usage(`${flag}: expected N or MIN:MAX, got "${s}"`);
  if (m[2] === undefined) return { min: Number(m[1]), max: Number(m[1]), text: s };
  return { min: m[1] === '' ? -Infinity : Number(m[1]), max: m[2] === '' ? Infinity : Number(m[2]), text: s };
}

function parseArgs(argv) {
  const o = { url: null, screenshot: null, timeoutS: 60, minPixels: 500, modules: resolve(repo, '.cache/node/node_modules'),
    chromium: '/usr/bin/chromium', phases: [{ action: 'load' }] };
  const cur = () => o.phases[o.phases.length - 1];
  const later = () => {
    const p = o.phases.length > 1 ? cur() : null;
    if (!p) usage('--then-expect-* needs a --then-command or --open-glb before it');
    return p;
  };
  for (let i = 0; i < argv.length; ++i) {
    const a = argv[i];
    const val = () => {
      if (i + 1 >= argv.length) usage(`${a} needs a value`);
      return argv[++i];
    };
    const int = (s) => {
      if (!/^-?\d+$/.test(s)) usage(`${a}: expected an integer, got "${s}"`);
      return Number(s);
    };
    switch (a) {
      case '--url': o.url = val(); break;
      case '--screenshot': o.screenshot = val(); break;
      case '--timeout-s': o.timeoutS = Number(val()); if (!(o.timeoutS > 0)) usage('--timeout-s must be > 0'); break;
      case '--min-pixels': o.minPixels = int(val()); break;
      case '--modules': o.modules = resolve(val()); break;
      case '--chromium': o.chromium = val(); break;
      case '--expect-objects': cur().objects = parseRange(val(), a); break;
      case '--expect-highlighted': cur().highlighted = parseRange(val(), a); break;
      case '--expect-version-above': cur().versionAbove = int(val()); break;
      case '--expect-version': cur().version = int(val()); break;
      case '--then-command': o.phases.push({ action: 'command', command: val() }); break;
      case '--open-glb': {
        const f = resolve(val());
        if (!existsSync(f)) usage(`--open-glb: no file ${f}`);
        o.phases.push({ action: 'open-glb', file: f });
        break;
      }
      case '--then-expect-objects': later().objects = parseRange(val(), a); break;
      case '--then-expect-highlighted': later().highlighted = parseRange(val(), a); break;
      case '-h': case '--help': usage(); break;
      default: usage(`unknown argument "${a}"`);
    }
  }
  if (!o.url) usage('--url is required');
  return o;
}

const opts = parseArgs(process.argv.slice(2));

let puppeteer;
try {
  const mod = createRequire(resolve(opts.modules, 'noop.js'))('puppeteer-core');
  puppeteer = mod.default ?? mod;
} catch (e) {
  console.error(`browser_check: cannot load puppeteer-core from ${opts.modules} (run scripts/setup.sh): ${e.message}`);
  process.exit(2);
}
if (!existsSync(opts.chromium)) {
  console.error(`browser_check: no browser at ${opts.chromium} (apt-get install chromium, or scripts/setup.sh)`);
  process.exit(2);
}

const consoleErrors = [];
const notes = []; // not failures: aborted requests, warnings of the browser
const failures = [];
const screenshots = [];
const phaseResults = [];
let listening = true;
const pageOrigin = new URL(opts.url).origin;
const stripToken = (u) => String(u).replace(/([?&]token=)[^&#]*/g, '$1…');

function screenshotPath(k) {
  if (!opts.screenshot) return null;
  if (k === 0) return opts.screenshot;
  const m = /^(.*?)(\.png)?$/i.exec(opts.screenshot);
  return `${m[1]}_${k + 1}${m[2] ?? '.png'}`;
}

function runCommand(cmd) {
  return new Promise((res) => {
    const child = spawn('bash', ['-c', cmd], { stdio: ['ignore', 2, 2] });
    child.on('error', (e) => res({ rc: -1, error: e.message }));
    child.on('exit', (code, signal) => res({ rc: code ?? -1, signal }));
  });
}

async function markers(page) {
  return page.evaluate(() => {
    const r = document.getElementById('hvs-viewer');
    if (!r) return null;
    const d = r.dataset;
    return { ready: d.ready ?? null, version: d.version === undefined || d.version === '' ? null : Number(d.version),
      objects: d.objects === undefined ? null : Number(d.objects),
      highlighted: d.highlighted === undefined ? null : Number(d.highlighted),
      error: d.error ?? null, source: d.source ?? null, fileSerial: Number(d.fileSerial ?? 0) };
  });
}

/** Non-background pixels of the WebGL canvas (the most frequent colour is the background). */
async function canvasPixels(page) {
  return page.evaluate(async () => {
    await new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)));
    const c = document.querySelector('#hvs-viewer canvas');
    if (!c || !c.width || !c.height) return { pixels: 0, total: 0, error: 'no canvas' };
    const cv = document.createElement('canvas');
    cv.width = c.width;
    cv.height = c.height;
    const ctx = cv.getContext('2d', { willReadFrequently: true });
    ctx.drawImage(c, 0, 0);
    const d = ctx.getImageData(0, 0, cv.width, cv.height).data;
    const hist = new Map();
    for (let i = 0; i < d.length; i += 4 * 7) {
      const k = ((d[i] >> 3) << 10) | ((d[i + 1] >> 3) << 5) | (d[i + 2] >> 3);
      hist.set(k, (hist.get(k) ?? 0) + 1);
    }
    let bg = 0, best = -1;
    for (const [k, n] of hist) if (n > best) { best = n; bg = k; }
    const br = ((bg >> 10) & 31) * 8 + 4, bgG = ((bg >> 5) & 31) * 8 + 4, bb = (bg & 31) * 8 + 4;
    let n = 0;
    for (let i = 0; i < d.length; i += 4)
      if (Math.abs(d[i] - br) > 16 || Math.abs(d[i + 1] - bgG) > 16 || Math.abs(d[i + 2] - bb) > 16) ++n;
    return { pixels: n, total: cv.width * cv.height, background: [br, bgG, bb] };
  });
}

async function waitFor(page, phase, prev) {
  const deadline = Date.now() + opts.timeoutS * 1000;
  const versionAbove = phase.versionAbove ?? (phase.action === 'command' ? prev.version ?? -Infinity : -Infinity);
  let m = null;
  while (Date.now() < deadline) {
    m = await markers(page).catch(() => null);
    if (m && m.error && m.ready !== '1') return { m, why: `the page reports an error: ${m.error}` };
    if (m && m.ready === '1') {
      if (phase.action === 'open-glb') {
        if (m.source === 'file' && m.fileSerial > (prev.fileSerial ?? 0)) return { m };
      } else if (m.version !== null && (phase.version !== undefined ? m.version === phase.version : m.version > versionAbove))
        return { m };
    }
    await new Promise((r) => setTimeout(r, 100));
  }
  const want = phase.action === 'open-glb' ? 'the opened file shown'
    : phase.version !== undefined ? `data-version == ${phase.version}` : `data-version > ${versionAbove}`;
  return { m, why: `timed out after ${opts.timeoutS} s waiting for data-ready="1" and ${want}; markers: ${JSON.stringify(m)}` };
}

function expect(phaseOut, name, got, want) {
  if (!want) return;
  if (!(got !== null && got >= want.min && got <= want.max))
    phaseOut.failures.push(`data-${name} is ${got}, expected ${want.text}`);
}

let browser;
try {
  browser = await puppeteer.launch({
    executablePath: opts.chromium,
    headless: true, // --headless=new
    args: ['--no-sandbox', '--disable-gpu', '--enable-unsafe-swiftshader', '--use-angle=swiftshader', '--window-size=1280,800'],
    defaultViewport: { width: 1280, height: 800 },
  });
  const page = await browser.newPage();
  page.on('console', (msg) => {
    if (!listening) return;
    const loc = msg.location?.();
    const where = loc && loc.url ? ` (${stripToken(loc.url)}${loc.lineNumber !== undefined ? `:${loc.lineNumber + 1}` : ''})` : '';
    if (msg.type() === 'error') consoleErrors.push(`console.error: ${stripToken(msg.text())}${where}`);
    else if ((msg.type() === 'warn' || msg.type() === 'warning') && !/GPU stall due to ReadPixels/.test(msg.text()))
      notes.push(`warning: ${stripToken(msg.text())}`); // (that one is SwiftShader's answer to the read-back)
  });
  page.on('pageerror', (err) => { if (listening) consoleErrors.push(`page error: ${err?.message ?? err}`); });
  page.on('requestfailed', (req) => {
    if (!listening) return;
    const why = req.failure()?.errorText ?? 'failed';
    const line = `request failed: ${req.method()} ${stripToken(req.url())}: ${why}`;
    // a request the page itself cancelled (an EventSource closed, an image replaced) is not a failure
    if (why === 'net::ERR_ABORTED') notes.push(line);
    else consoleErrors.push(line);
  });
  page.on('response', (res) => {
    if (!listening) return;
    let origin;
    try { origin = new URL(res.url()).origin; } catch { return; }
    if (origin === pageOrigin && res.status() >= 400)
      consoleErrors.push(`HTTP ${res.status()}: ${res.request().method()} ${stripToken(res.url())}`);
  });

  let prev = { version: null, fileSerial: 0 };
  for (let k = 0; k < opts.phases.length; ++k) {
    const phase = opts.phases[k];
    const tp = Date.now();
    const out = { action: phase.action, failures: [] };
    if (phase.command) out.command = phase.command;
    if (phase.file) out.file = phase.file;
    if (phase.action === 'load') {
      const res = await page.goto(opts.url, { waitUntil: 'domcontentloaded', timeout: opts.timeoutS * 1000 }).catch((e) => {
        out.failures.push(`cannot load ${stripToken(opts.url)}: ${e.message}`);
        return null;
      });
      if (res && !res.ok()) out.failures.push(`${stripToken(opts.url)} answered HTTP ${res.status()}`);
    } else if (phase.action === 'command') {
      const r = await runCommand(phase.command);
      out.command_rc = r.rc;
      if (r.rc !== 0) out.failures.push(`--then-command exited with ${r.rc}${r.signal ? ` (${r.signal})` : ''}${r.error ? `: ${r.error}` : ''}`);
    } else if (phase.action === 'open-glb') {
      const input = await page.$('#hvs-open-glb');
      if (!input) out.failures.push('the page has no #hvs-open-glb file input');
      else await input.uploadFile(phase.file);
    }
    if (!out.failures.length) {
      const { m, why } = await waitFor(page, phase, prev);
      if (why) out.failures.push(why);
      if (m) {
        out.ready = m.ready;
        out.version = m.version;
        out.objects = m.objects;
        out.highlighted = m.highlighted;
        if (m.error) out.page_error = m.error;
        if (!why) {
          expect(out, 'objects', m.objects, phase.objects);
          expect(out, 'highlighted', m.highlighted, phase.highlighted);
          prev = { version: m.version ?? prev.version, fileSerial: m.fileSerial };
        }
      }
      const px = await canvasPixels(page).catch((e) => ({ pixels: 0, total: 0, error: e.message }));
      out.pixels = px.pixels;
      out.canvas_pixels = px.total;
      if (px.error) out.failures.push(`canvas read-back: ${px.error}`);
      else if (opts.minPixels > 0 && px.pixels < opts.minPixels)
        out.failures.push(`the canvas looks blank: ${px.pixels} non-background pixels of ${px.total} (need ${opts.minPixels})`);
      out.memory = await page.evaluate(() => window.hvsViewer?.memory?.() ?? null).catch(() => null);
      const pm = await page.metrics().catch(() => null);
      if (pm && out.memory) out.memory.js_heap_mb = Number((pm.JSHeapUsedSize / 2 ** 20).toFixed(1));
    }
    const shot = screenshotPath(k);
    if (shot) {
      await page.screenshot({ path: shot }).then(() => screenshots.push(shot),
        (e) => out.failures.push(`screenshot ${shot}: ${e.message}`));
    }
    out.elapsed_s = Number(((Date.now() - tp) / 1000).toFixed(2));
    phaseResults.push(out);
    for (const f of out.failures) failures.push(`phase ${k + 1} (${phase.action}): ${f}`);
    if (out.failures.length) break; // later phases build on this one
  }
} catch (e) {
  failures.push(`browser: ${e.message}`);
} finally {
  listening = false;
  if (browser) await browser.close().catch(() => {});
}

const last = phaseResults[phaseResults.length - 1] ?? {};
const ok = failures.length === 0 && consoleErrors.length === 0;
console.log(JSON.stringify({
  ok,
  objects: last.objects ?? null,
  highlighted: last.highlighted ?? null,
  version: last.version ?? null,
  console_errors: consoleErrors,
  screenshots,
  failures,
  phases: phaseResults,
  notes: notes.slice(0, 20),
  elapsed_s: Number(((Date.now() - t0) / 1000).toFixed(2)),
}));
process.exit(ok ? 0 : 1);
