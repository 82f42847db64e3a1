// Headless Chromium against shbake's CPU preview: the machinery shared by tests/browser/test.mjs
// (the engine integrations on shbake's own bakes) and tests/pipeline/test.mjs (the three.js
// plugin on glTF-Transform outputs). One browser per run: `launch` starts the file server and a
// persistent Chromium context; `harness` drives one engine's example page in test mode
// (spec/EXT_sh_radiance_transfer/<dir>/example.html?test=1: shbake's preview camera, W×H pixels,
// no antialiasing) and compares its pixels with a `shbake render` PNG.
//
// Environment: CHROMIUM (default /usr/bin/chromium).
import assert from 'node:assert/strict';
import { existsSync, mkdtempSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

import { serve } from './serve.mjs';
import { decodePng, encodePng, compareImages } from './png.mjs';

const here = path.dirname(fileURLToPath(import.meta.url));
// The rule of tests/common/mod.rs `ci()`: CI set, not empty, not "false" or "0".
export const CI = !!process.env.CI && !['false', '0'].includes(process.env.CI);
/** The size of every comparison image (pass `--width W --height H` to `shbake render`). */
export const W = 480, H = 360;
/** Mean |Δ| over the object's pixels, fraction of 255 (the acceptance bound of an engine vs the CPU preview). */
export const MEAN_LIMIT = 0.02;
export const CHROMIUM = process.env.CHROMIUM ?? '/usr/bin/chromium';

/** Why the browser comparisons cannot run here (false when they can). */
export function missingPrerequisite() {
  if (!existsSync(CHROMIUM)) return `${CHROMIUM} not found (apt-get install chromium)`;
  for (const p of ['playwright-core', 'three']) {
    if (!existsSync(path.join(here, 'node_modules', p))) return `tests/browser/node_modules/${p} missing (npm ci in tests/browser)`;
  }
  return false;
}

/**
 * Serves the repository (and `dataDir` at /data/) and starts headless Chromium with SwiftShader
 * WebGL at W×H. Resolves to `{ tmp: dataDir, url, page, context, server, close() }`, the `state`
 * that {@link harness} reads.
 */
export async function launch(dataDir) {
  const profile = mkdtempSync(path.join(os.tmpdir(), 'shbake-chromium-'));
  const { server, url } = await serve({ mounts: { '/data/': dataDir } });
  const { chromium: pw } = await import('playwright-core');
  const context = await pw.launchPersistentContext(profile, {
    executablePath: CHROMIUM,
    headless: true,
    viewport: { width: W, height: H },
    deviceScaleFactor: 1,
    args: [
      '--headless', '--no-sandbox', '--disable-gpu', '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
      '--disable-background-networking', '--disable-component-update', '--disable-sync', '--no-first-run',
      '--force-color-profile=srgb',
    ],
  });
  const page = context.pages()[0] ?? (await context.newPage());
  page.on('pageerror', (e) => console.log(`page error: ${e.message}`));
  page.on('console', (m) => m.type() !== 'debug' && console.log(`page ${m.type()}: ${m.text()}`));
  const close = async () => {
    await context.close();
    server.close();
    rmSync(profile, { recursive: true, force: true });
  };
  return { tmp: dataDir, server, url, context, page, close };
}

/** Prints the comparisons a {@link harness} collected as a table. */
export function printResults(title, results) {
  if (!results.length) return;
  console.log(`\n  ${title.padEnd(22)} mean|Δ|    max|Δ|  max|Δ| where both cover  px off by >2/255, >64/255 / object px`);
  for (const r of results) {
    const pct = (v, d) => `${(100 * v).toFixed(d)} %`;
    console.log(`  ${r.name.padEnd(20)} ${pct(r.mean, 3).padStart(8)} ${pct(r.max, 1).padStart(8)} ${pct(r.maxBoth, 1).padStart(10)}  ${r.over2}, ${r.over64} / ${r.maskPixels}`);
  }
}

/**
 * The page-driving helpers of one engine's example page (`spec/EXT_sh_radiance_transfer/<dir>/example.html`
 * in test mode). `state` is what {@link launch} resolved to (filled in later is fine: it is read at
 * each call); models and CPU renders are named relative to `state.tmp`. `results` collects the
 * comparisons for {@link printResults}; each comparison's images go to `artifacts`.
 */
export function harness(dir, state, results, artifacts) {
  const prefix = dir === 'three' ? '' : `${dir}-`;
  async function open(model, extra = '', { primitives = 4, skipped = [], reduced = [] } = {}) {
    const { page, url } = state;
    await page.goto(`${url}/spec/EXT_sh_radiance_transfer/${dir}/example.html?test=1&w=${W}&h=${H}&model=/data/${model}${extra}`);
    await page.waitForFunction(() => window.shbakeReady || window.shbakeError, null, { timeout: 60000 });
    const err = await page.evaluate(() => window.shbakeError);
    assert.equal(err, undefined, `page failed: ${err}`);
    // The page's state, without its functions (setRotationY, setEnvironment, shown, …).
    const info = await page.evaluate(() => Object.fromEntries(Object.entries(window.shbake).filter(([, v]) => typeof v !== 'function')));
    assert.equal(info.skipped.length, skipped.length, `skipped: ${info.skipped.join('; ')}`);
    info.skipped.forEach((msg, k) => assert.match(msg, skipped[k]));
    if (info.reduced) {
      assert.equal(info.reduced.length, reduced.length, `reduced: ${info.reduced.join('; ')}`);
      info.reduced.forEach((msg, k) => assert.match(msg, reduced[k]));
    }
    assert.equal(info.primitives, primitives, `${primitives} baked primitives are SH-lit`);
    return info;
  }

  async function shot() {
    return decodePng(await state.page.screenshot({ clip: { x: 0, y: 0, width: W, height: H }, type: 'png' }));
  }

  /**
   * `expectDifferent`: true (mean |Δ| must exceed 2× the limit) or the mean |Δ| it must exceed;
   * `coverage`: the least fraction of the image the object must cover; `limit`: the bound on the
   * mean |Δ| (default {@link MEAN_LIMIT}); `over64`: the bound on the share of object pixels off
   * by more than 64/255 (default none).
   */
  function check(t, name, browser, cpuFile, { expectDifferent = false, coverage = 0.2, limit = MEAN_LIMIT, over64 = 1 } = {}) {
    const cpu = decodePng(readFileSync(path.join(state.tmp, cpuFile)));
    const c = compareImages(browser, cpu);
    writeFileSync(path.join(artifacts, `${prefix}${name}.browser.png`), encodePng(browser));
    writeFileSync(path.join(artifacts, `${prefix}${name}.cpu.png`), encodePng(cpu));
    writeFileSync(path.join(artifacts, `${prefix}${name}.diff.png`), encodePng(c.diff));
    const msg = `${name}: mean |Δ| ${(100 * c.mean).toFixed(3)} % of 255, max ${(100 * c.max).toFixed(1)} % (${(100 * c.maxBoth).toFixed(1)} % where both cover), ${c.over2} of ${c.maskPixels} object pixels off by > 2/255, ${c.over64} by > 64/255`;
    t.diagnostic(msg);
    if (!expectDifferent) results.push({ name, ...c });
    assert.ok(c.maskPixels > coverage * W * H, `${name}: only ${c.maskPixels} object pixels`);
    const minMean = typeof expectDifferent === 'number' ? expectDifferent : 2 * limit;
    if (expectDifferent) assert.ok(c.mean > minMean, `${msg}: a wrong lighting must not pass`);
    else {
      assert.ok(c.mean < limit, `${msg} (limit ${(100 * limit).toFixed(1)} %)`);
      assert.ok(c.over64 <= over64 * c.maskPixels, `${msg} (limit ${(100 * over64).toFixed(1)} % of the pixels off by > 64/255)`);
    }
    return c;
  }
  return { open, shot, check };
}
