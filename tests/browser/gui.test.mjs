// Browser tests of the `ibo serve` page in headless Chromium (Debian's package), driven by
// playwright-core. scripts/browser-test.sh installs what they need and builds the binary.
// Every server listens on 127.0.0.1 with a free port; screenshots go to artifacts/browser/.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { spawn } from 'node:child_process';
import { mkdtempSync, mkdirSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join, resolve, dirname } from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';

const root = resolve(dirname(fileURLToPath(import.meta.url)), '..', '..');
const binary = process.env.IBO_BIN || join(root, 'target', 'release', 'ibo');
const artifacts = join(root, 'artifacts', 'browser');
mkdirSync(artifacts, { recursive: true });
const scratch = mkdtempSync(join(tmpdir(), 'ibo-browser-'));
let context;

/** Starts `ibo serve` on a free port and resolves with {url, child} once it prints its URL. */
function serve(args) {
  const child = spawn(binary, ['serve', '--port', '0', ...args], { stdio: ['ignore', 'pipe', 'pipe'] });
  return new Promise((resolvePromise, reject) => {
    let out = '';
    let err = '';
    const timer = setTimeout(() => reject(new Error(`ibo serve printed no URL in 30 s: ${out} ${err}`)), 30000);
    child.stderr.on('data', (d) => { err += d; });
    child.stdout.on('data', (d) => {
      out += d;
      const match = out.match(/open (http:\/\/127\.0\.0\.1:\d+\/\S*)/);
      if (match) { clearTimeout(timer); resolvePromise({ url: match[1], child }); }
    });
    child.on('exit', (code) => { clearTimeout(timer); reject(new Error(`ibo serve exited with ${code}: ${err}`)); });
  });
}

async function stop(child) {
  if (child.exitCode !== null) return;
  const exited = new Promise((r) => child.once('exit', r));
  child.kill('SIGTERM');
  await exited;
}

function waitForQuery(page) {
  return page.waitForFunction(() => window.ibo.status && window.ibo.status.phase === 'waiting' && window.ibo.queryEpisode !== null,
    null, { timeout: 120000 });
}

/** Drags slider `index` to `fraction` of its width with the mouse, as a person would. */
async function dragSlider(page, index, fraction) {
  const slider = page.locator('#parameters tbody tr').nth(index).locator('input[type=range]');
  const box = await slider.boundingBox();
  const y = box.y + box.height / 2;
  await page.mouse.move(box.x + box.width * 0.5, y);
  await page.mouse.down();
  await page.mouse.move(box.x + box.width * (0.5 + fraction) / 2, y, { steps: 4 });
  await page.mouse.move(box.x + box.width * fraction, y, { steps: 4 });
  await page.mouse.up();
}

/** Largest difference between the actions the page's JS representation computes and the ones
 * the Rust rollout applied, over the shown rollout (observation = state before the step). */
function representationMismatch(page) {
  return page.evaluate(() => {
    const { rollout } = window.ibo.shown;
    const trace = rollout.trace;
    const session = window.ibo.session;
    let worst = 0;
    trace.steps.forEach((step, k) => {
      const before = k === 0 ? trace.initial_state : trace.steps[k - 1].state;
      const action = window.ibo.policyAction(rollout.x, k, before);
      action.forEach((u, d) => {
        const lo = session.environment.action_minimum[d];
        const hi = session.environment.action_maximum[d];
        const clipped = Math.max(lo, Math.min(hi, u));
        worst = Math.max(worst, Math.abs(clipped - step.action[d]));
      });
    });
    return { worst, steps: trace.steps.length };
  });
}

// Every page error and console error of `page`, to assert that there are none. `allowed`
// lists console messages a test provokes on purpose (a refused request it sends itself).
function watch(page, allowed = []) {
  const problems = [];
  page.on('pageerror', (error) => problems.push(`page error: ${error.message}`));
  page.on('console', (message) => {
    if (message.type() !== 'error') return;
    const text = `${message.text()} (${message.location().url || 'page'})`;
    if (!allowed.some((pattern) => pattern.test(text))) problems.push(`console error: ${text}`);
  });
  return problems;
}

before(async () => {
  context = await chromium.launchPersistentContext(join(scratch, 'profile'), {
    executablePath: '/usr/bin/chromium',
    headless: true,
    viewport: { width: 1280, height: 1000 },
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
      '--disable-background-networking', '--disable-component-update', '--disable-sync'],
  });
});

after(async () => {
  if (context) await context.close();
  rmSync(scratch, { recursive: true, force: true });
});

test('a person shapes the best CartPole policy, marks a parameter preferred and sees the result', async () => {
  const session = join(scratch, 'cartpole.sqlite');
  const { url, child } = await serve(['--env', 'cartpole', '--every', '4', '--init', '4', '--episodes', '40', '--session', session]);
  try {
    const page = await context.newPage();
    const problems = watch(page);
    await page.goto(url);
    await waitForQuery(page);
    await page.waitForFunction(() => window.ibo.shown, null, { timeout: 30000 });
    await page.waitForTimeout(1500); // let the animation play a little
    await page.screenshot({ path: join(artifacts, '1-cartpole-query.png'), fullPage: true });
    const query = await page.evaluate(() => window.ibo.status.query);
    const before = await page.evaluate(() => window.ibo.history.length);

    // Slider moves redraw the preview in the page: no request reaches the server.
    const requests = [];
    page.on('request', (r) => { if (r.url().includes('/api/')) requests.push(r.url()); });
    await dragSlider(page, 2, 0.85);
    await dragSlider(page, 5, 0.15);
    assert.deepEqual(requests, [], 'moving a slider made no API request');
    const edit = await page.evaluate(() => ({ x: window.ibo.xUser.slice(), times: window.ibo.previewTimes.slice() }));
    assert.ok(Math.abs(edit.x[2] - query.x_best[2]) > 0.1, `slider 2 moved: ${edit.x[2]} vs ${query.x_best[2]}`);
    assert.ok(Math.abs(edit.x[5] - query.x_best[5]) > 0.1, `slider 5 moved: ${edit.x[5]} vs ${query.x_best[5]}`);
    assert.equal(edit.x[0], query.x_best[0], 'untouched parameters keep x_best exactly');
    const times = edit.times.sort((a, b) => a - b);
    console.log(`# preview redraw per slider input: median ${times[times.length >> 1].toFixed(2)} ms, max ${times[times.length - 1].toFixed(2)} ms over ${times.length} inputs (one frame = 16.7 ms)`);
    await page.locator('#parameters tbody tr').nth(9).locator('input[type=checkbox]').check();
    await page.screenshot({ path: join(artifacts, '2-cartpole-edited.png'), fullPage: true });

    await page.click('#evaluate');
    await page.locator('#result').waitFor({ state: 'visible', timeout: 30000 });
    const resultText = await page.locator('#result').innerText();
    assert.match(resultText, new RegExp(`[Ee]pisode ${query.episode + 1} ran your edit: return \\d+`));
    await page.waitForFunction((n) => window.ibo.history.some((r) => r.episode === n && r.source === 'dm'), query.episode);
    const timing = await page.evaluate(() => window.ibo.lastAnswer);
    console.log(`# answer acknowledged: request to response ${timing.network_ms.toFixed(1)} ms (resource timing), ${timing.roundtrip_ms.toFixed(1)} ms until the page's handler ran; server ${timing.server_ms.toFixed(2)} ms of which rollout ${timing.evaluation_ms.toFixed(2)} ms`);
    const row = await page.evaluate((n) => window.ibo.history.find((r) => r.episode === n), query.episode);
    assert.equal(row.feedback.kind, 'mixture');
    assert.deepEqual(row.x, edit.x, 'the evaluated point is the edited one');
    assert.deepEqual(row.feedback.preferred.map((p, i) => (p ? i : -1)).filter((i) => i >= 0), [9]);
    assert.ok(row.episode >= before, 'the new episode follows the earlier ones');
    assert.match(await page.locator('#counter').innerText(), /[1-9]\d* ran your edits/);
    await page.waitForFunction(() => window.ibo.shown && window.ibo.shown.caption.startsWith('Your edit'));
    await page.waitForTimeout(1500);
    await page.screenshot({ path: join(artifacts, '3-cartpole-result.png'), fullPage: true });

    // The page's representation (JS) takes the rollout's actions (Rust) at every step.
    const check = await representationMismatch(page);
    assert.equal(check.worst, 0, `JS and Rust policies disagree by ${check.worst}`);

    // A second tab sees the same state; answering the answered query again is refused (409).
    const second = await context.newPage();
    const secondProblems = watch(second, [/status of 409.*api\/answer/]);
    await second.goto(url);
    await second.waitForFunction((n) => window.ibo.history.length > n, query.episode);
    const same = await second.evaluate((n) => window.ibo.history[n], query.episode);
    assert.deepEqual(same.x, row.x);
    const status = await second.evaluate(async (episode) => {
      const r = await fetch('api/answer', { method: 'POST', headers: { 'Content-Type': 'application/json' },
        body: JSON.stringify({ episode, feedback: { kind: 'skip' } }) });
      return { status: r.status, body: await r.json() };
    }, query.episode);
    assert.equal(status.status, 409, JSON.stringify(status.body));
    assert.match(status.body.error, /not open|no query is open/);
    assert.deepEqual(problems, [], 'the first tab had no page or console error');
    assert.deepEqual(secondProblems, [], 'the second tab had no page or console error');
  } finally {
    await stop(child);
  }
});

for (const env of ['panda', 'reacher']) {
  test(`the ${env} page animates the rollout and its JS preview matches the Rust policy`, async () => {
    const session = join(scratch, `${env}.sqlite`);
    const { url, child } = await serve(['--env', env, '--every', '3', '--init', '3', '--session', session]);
    try {
      const page = await context.newPage();
      const problems = watch(page);
      await page.goto(url);
      await waitForQuery(page);
      await page.waitForFunction(() => window.ibo.shown, null, { timeout: 30000 });
      const check = await representationMismatch(page);
      assert.ok(check.worst < 1e-9, `JS and Rust actions differ by ${check.worst} over ${check.steps} steps`);
      await dragSlider(page, 1, 0.9);
      await page.waitForTimeout(2500);
      await page.screenshot({ path: join(artifacts, `4-${env}-query.png`), fullPage: true });
      assert.deepEqual(problems, [], `the ${env} page had no page or console error`);
    } finally {
      await stop(child);
    }
  });
}
