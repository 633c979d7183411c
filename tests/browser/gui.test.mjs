// Browser tests of the `ibo serve` page in headless Chromium (Debian's package), driven by
// playwright-core. scripts/browser-test.sh installs what they need and builds the binary.
// Every server listens on 127.0.0.1 with a free port; screenshots go to artifacts/browser/.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { spawn } from 'node:child_process';
import { mkdtempSync, mkdirSync, readFileSync, rmSync } from 'node:fs';
import { createServer } from 'node:net';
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
const axeSource = readFileSync(join(root, 'tests', 'browser', 'node_modules', 'axe-core', 'axe.min.js'), 'utf8');
const VIEWPORTS = [
  { width: 390, height: 844, name: 'phone' },
  { width: 820, height: 1180, name: 'tablet' },
  { width: 1280, height: 800, name: 'laptop' },
  { width: 1920, height: 1080, name: 'desktop' },
];

/** A free TCP port on 127.0.0.1 (for a server that must come back on the same port). */
function freePort() {
  return new Promise((resolvePromise, reject) => {
    const server = createServer();
    server.once('error', reject);
    server.listen(0, '127.0.0.1', () => { const { port } = server.address(); server.close(() => resolvePromise(port)); });
  });
}

/** Starts `ibo serve` (on a free port unless `port` is given) and resolves with {url, child}
 * once it prints its URL. */
function serve(args, port = 0) {
  const child = spawn(binary, ['serve', '--port', String(port), ...args], { stdio: ['ignore', 'pipe', 'pipe'] });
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
  // A person scrolls to the slider first; a drag at coordinates outside the viewport misses.
  await slider.scrollIntoViewIfNeeded();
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


/** Runs axe-core in `page` and returns its serious and critical violations, one line each. */
async function accessibility(page) {
  await page.evaluate(axeSource);
  const result = await page.evaluate(async () => window.axe.run(document, { resultTypes: ['violations'] }));
  return result.violations.filter((v) => v.impact === 'serious' || v.impact === 'critical')
    .map((v) => `${v.impact}: ${v.id} (${v.help}) at ${v.nodes.map((n) => n.target.join(' ')).slice(0, 3).join(', ')}`);
}

/** Nothing overflows the viewport sideways, and every visible control can be scrolled to and
 * is the element found at its own centre (not covered, not cut off). */
async function layoutProblems(page) {
  return page.evaluate(async () => {
    const problems = [];
    const width = document.documentElement.clientWidth;
    if (document.documentElement.scrollWidth > width + 1) problems.push(`page is ${document.documentElement.scrollWidth} px wide in a ${width} px viewport`);
    for (const card of document.querySelectorAll('.card')) {
      const r = card.getBoundingClientRect();
      if (r.right > width + 1 || r.left < -1) problems.push(`card #${card.id} spans ${r.left.toFixed(0)}..${r.right.toFixed(0)} px`);
    }
    // The parameter table fits its card: its last column (the preferred marks, all there is to
    // set in preference mode) is not behind a sideways scroll (it was at 390 px).
    const wrap = document.querySelector('#edit-card .table-wrap');
    if (wrap && wrap.scrollWidth > wrap.clientWidth + 1) problems.push(`the parameter table is ${wrap.scrollWidth} px wide in its ${wrap.clientWidth} px box`);
    const controls = [...document.querySelectorAll('button, input, select, a[href], summary')].filter((e) => e.offsetParent !== null && !e.closest('[hidden]'));
    for (const e of controls) {
      e.scrollIntoView({ block: 'center', inline: 'center' });
      await new Promise((r) => requestAnimationFrame(r));
      const r = e.getBoundingClientRect();
      const label = e.id || e.textContent.trim().slice(0, 30) || e.tagName;
      if (r.width < 1 || r.height < 1) { problems.push(`${label} has no size`); continue; }
      const x = Math.min(width - 1, Math.max(0, r.left + r.width / 2)), y = Math.min(window.innerHeight - 1, Math.max(0, r.top + r.height / 2));
      const hit = document.elementFromPoint(x, y);
      if (!hit || !(hit === e || e.contains(hit) || hit.contains(e) || (hit.tagName === 'LABEL' && hit.control === e))) problems.push(`${label} is covered by ${hit ? hit.tagName + '#' + hit.id : 'nothing'}`);
      if (r.left < -1 || r.right > width + 1) {
        // Inside a horizontally scrolling table the control is reachable by scrolling it.
        const scroller = e.closest('.table-wrap');
        if (!scroller) problems.push(`${label} lies outside the viewport (${r.left.toFixed(0)}..${r.right.toFixed(0)})`);
      }
      const small = e.matches('input[type=checkbox], button, a.button, select') && (r.width < 24 || r.height < 24);
      if (small) problems.push(`${label} is ${r.width.toFixed(0)}x${r.height.toFixed(0)} px, under the 24 px target size`);
    }
    window.scrollTo(0, 0);
    return problems;
  });
}

/** Presses Tab until `predicate(document.activeElement)` holds (at most 400 times). */
async function tabTo(page, predicate, argument) {
  for (let i = 0; i < 400; i++) {
    if (await page.evaluate(predicate, argument)) return;
    await page.keyboard.press('Tab');
  }
  throw new Error('Tab never reached the control');
}

/** Drags the preview's first action curve at time `t` (seconds) by `dy` pixels, as a mouse
 * would. Returns the pointer path's start. */
async function dragCurve(page, t, dy) {
  const point = await page.evaluate((time) => {
    const m = window.ibo.previewMap;
    const s = window.ibo.session;
    const u = window.ibo.policyActionAt(window.ibo.xUser, time);
    const rect = document.getElementById('preview').getBoundingClientRect();
    return { x: rect.left + m.sx(time), y: rect.top + m.sy(u[0]), dims: s.environment.action_names.length };
  }, t);
  await page.mouse.move(point.x, point.y);
  await page.mouse.down();
  for (let k = 1; k <= 6; k++) await page.mouse.move(point.x, point.y + (dy * k) / 6);
  await page.mouse.up();
  return point;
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
    // Typed values: garbage and out-of-bounds values are named with the bounds and block
    // Evaluate; a decimal comma is read as one; the slider repairs a bad field; the wheel over
    // a focused field changes nothing.
    const field = page.locator('#p3-value');
    await field.fill('abc');
    assert.match(await page.locator('#message').innerText(), /"abc" is not a number/);
    assert.ok(await page.locator('#evaluate').isDisabled(), 'Evaluate is disabled while a field is bad');
    await field.fill('1,5');
    assert.match(await page.locator('#message').innerText(), /1\.5 is outside its bounds \[-1, 1\]/);
    await dragSlider(page, 3, 0.3);
    assert.ok(!(await page.locator('#evaluate').isDisabled()), 'the slider repaired the field: Evaluate is enabled again');
    assert.equal(await page.locator('#message').innerText(), '');
    await field.fill('0,25');
    assert.equal(await page.evaluate(() => window.ibo.xUser[3]), 0.25, 'a decimal comma');
    await field.focus();
    const box3 = await field.boundingBox();
    await page.mouse.move(box3.x + box3.width / 2, box3.y + box3.height / 2);
    await page.mouse.wheel(0, -300);
    assert.equal(await page.evaluate(() => window.ibo.xUser[3]), 0.25, 'the wheel changed nothing');
    edit.x[3] = 0.25;
    await page.locator('#parameters tbody tr').nth(9).locator('input[type=checkbox]').check();
    assert.match(await page.locator('#parameters tbody tr').nth(1).locator('.what').innerText(), /vote for pushing right near/);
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

for (const env of ['panda', 'reacher', 'panda-cartesian']) {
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
      // Each parameter says what it does: a time-basis weight names its action and window.
      assert.match(await page.locator('#parameters tbody tr').first().locator('.what').innerText(), /around t = 0\.00 s \(±0\.\d+ s\)/);
      await dragSlider(page, 1, 0.9);
      await page.waitForTimeout(2500);
      await page.screenshot({ path: join(artifacts, `4-${env}-query.png`), fullPage: true });
      // The scrubber pauses the animation at the chosen step; the speed applies to the next play.
      const steps = await page.evaluate(() => window.ibo.shown.rollout.trace.steps.length);
      await page.locator('#scrub').evaluate((e, v) => { e.value = v; e.dispatchEvent(new Event('input', { bubbles: true })); }, String(Math.floor(steps / 2)));
      assert.equal(await page.evaluate(() => window.ibo.player.playing), false);
      assert.match(await page.locator('#scene-time').innerText(), new RegExp(`step ${Math.floor(steps / 2)} of ${steps}`));
      await page.selectOption('#speed', '2');
      assert.equal(await page.evaluate(() => window.ibo.player.speed), 2);
      // The history table replays an episode; so does a click on its point of the curve.
      await page.locator('#history tbody tr').nth(1).locator('button').click();
      await page.waitForFunction(() => window.ibo.shown.rollout.episode === 1, null, { timeout: 30000 });
      const point = await page.evaluate(() => {
        const r = window.ibo.history[0];
        const rect = document.getElementById('curve').getBoundingClientRect();
        return { x: rect.left + window.ibo.curveMap.sx(r.episode + 1), y: rect.top + window.ibo.curveMap.sy(r.y) };
      });
      await page.mouse.click(point.x, point.y);
      await page.waitForFunction(() => window.ibo.shown.rollout.episode === 0, null, { timeout: 30000 });
      // An edit's rollout is drawn over the best policy's.
      await page.click('#evaluate');
      await page.waitForFunction(() => window.ibo.shown && window.ibo.shown.caption.startsWith('Your edit') && window.ibo.shown.compare, null, { timeout: 30000 });
      await page.waitForTimeout(1500);
      await page.screenshot({ path: join(artifacts, `5-${env}-edit-over-best.png`), fullPage: true });
      assert.deepEqual(problems, [], `the ${env} page had no page or console error`);
    } finally {
      await stop(child);
    }
  });
}

/** Answers every query of the page until the session is finished, with `answer(page, query)`. */
async function finishSession(page, answer) {
  let answered = 0;
  for (;;) {
    await page.waitForFunction(() => {
      const s = window.ibo.status;
      return s && (s.phase === 'finished' || (s.phase === 'waiting' && window.ibo.queryEpisode === s.query.episode &&
        window.ibo.answeredHere !== s.query.episode && !window.ibo.busy));
    }, null, { timeout: 120000 });
    const status = await page.evaluate(() => window.ibo.status);
    if (status.phase === 'finished') return answered;
    await answer(page, status.query, answered);
    answered += 1;
    await page.waitForFunction((n) => !window.ibo.status || window.ibo.status.phase !== 'waiting' || window.ibo.status.query.episode !== n, status.query.episode, { timeout: 120000 });
  }
}

test('every viewport: nothing overflows, every control is reachable, no serious accessibility violation', async () => {
  for (const viewport of VIEWPORTS) {
    const session = join(scratch, `viewport-${viewport.name}.sqlite`);
    const { url, child } = await serve(['--env', 'reacher', '--every', '3', '--init', '3', '--episodes', '8', '--session', session]);
    const page = await context.newPage();
    try {
      await page.setViewportSize({ width: viewport.width, height: viewport.height });
      const problems = watch(page);
      await page.goto(url);
      await waitForQuery(page);
      await page.waitForFunction(() => window.ibo.shown, null, { timeout: 30000 });
      const tag = `${viewport.name}-${viewport.width}x${viewport.height}`;
      assert.deepEqual(await layoutProblems(page), [], `${tag}: layout with a query open`);
      assert.deepEqual(await accessibility(page), [], `${tag}: accessibility with a query open`);
      await page.screenshot({ path: join(artifacts, `viewport-${tag}-1-query.png`), fullPage: true });
      // The optimizer-running state, rendered from the real status with the phase changed.
      const real = await page.evaluate(() => window.ibo.status);
      await page.evaluate((s) => window.ibo.applyStatus(Object.assign({}, s, { phase: 'running', source: 'bo', x: null, episode: s.completed })), real);
      assert.deepEqual(await accessibility(page), [], `${tag}: accessibility while the optimizer runs`);
      await page.screenshot({ path: join(artifacts, `viewport-${tag}-0-running.png`), fullPage: true });
      await page.evaluate((s) => window.ibo.applyStatus(s), real);
      await waitForQuery(page);
      await dragSlider(page, 0, 0.7);
      await page.click('#evaluate');
      await page.locator('#result').waitFor({ state: 'visible', timeout: 30000 });
      await page.waitForFunction(() => document.activeElement && document.activeElement.id === 'result', null, { timeout: 30000 });
      assert.deepEqual(await accessibility(page), [], `${tag}: accessibility with the result shown`);
      await page.screenshot({ path: join(artifacts, `viewport-${tag}-2-result.png`), fullPage: true });
      await finishSession(page, async (p) => { await p.click('#skip'); });
      await page.waitForFunction(() => window.ibo.status.phase === 'finished', null, { timeout: 60000 });
      assert.match(await page.locator('#instructions').innerText(), /finished.*CSV.*JSON/s);
      assert.ok(await page.locator('#p0-slider').isDisabled(), 'finished: the sliders are disabled');
      assert.match(await page.locator('#result').innerText(), /The session is finished\./, 'the last answer\'s box does not promise another query');
      assert.deepEqual(await layoutProblems(page), [], `${tag}: layout when finished`);
      assert.deepEqual(await accessibility(page), [], `${tag}: accessibility when finished`);
      await page.screenshot({ path: join(artifacts, `viewport-${tag}-3-finished.png`), fullPage: true });
      // The download buttons serve the log.
      const csv = await page.evaluate(async () => (await fetch(document.getElementById('download-csv').href)).text());
      assert.equal(csv.trim().split('\n').length, 1 + 8, 'CSV: a header and one line per episode');
      assert.deepEqual(problems, [], `${tag}: no page or console error`);
    } finally {
      await page.close();
      await stop(child);
    }
  }
});

test('a full session by keyboard only', async () => {
  const session = join(scratch, 'keyboard.sqlite');
  const { url, child } = await serve(['--env', 'reacher', '--every', '4', '--init', '4', '--episodes', '12', '--session', session]);
  try {
    const page = await context.newPage();
    const problems = watch(page);
    await page.goto(url);
    const answered = await finishSession(page, async (p, query, n) => {
      const value = n === 0 ? '0.25' : '-0,5';
      await tabTo(p, () => document.activeElement && document.activeElement.id === 'p1-value');
      await p.keyboard.press('Control+A');
      await p.keyboard.type(value);
      await p.keyboard.press('Tab'); // to the preferred box of the same row
      assert.equal(await p.evaluate(() => document.activeElement.id), 'p1-preferred');
      await p.keyboard.press('Space');
      await tabTo(p, () => document.activeElement && document.activeElement.id === 'evaluate');
      await p.keyboard.press('Enter');
      await p.waitForFunction((e) => window.ibo.history.some((r) => r.episode === e && r.source === 'dm'), query.episode, { timeout: 30000 });
      const row = await p.evaluate((e) => window.ibo.history.find((r) => r.episode === e), query.episode);
      assert.equal(row.x[1], n === 0 ? 0.25 : -0.5, 'the typed value was evaluated');
      assert.deepEqual(row.feedback.preferred.map((f, i) => (f ? i : -1)).filter((i) => i >= 0), [1]);
      // Focus goes to the result once the answer is acknowledged, not to the page's body.
      await p.waitForFunction(() => document.activeElement && document.activeElement.id === 'result', null, { timeout: 30000 });
    });
    assert.equal(answered, 2);
    await page.screenshot({ path: join(artifacts, 'keyboard-finished.png'), fullPage: true });
    assert.deepEqual(problems, []);
  } finally {
    await stop(child);
  }
});

test('a full session on a 390 px wide phone', async () => {
  const session = join(scratch, 'phone.sqlite');
  const { url, child } = await serve(['--env', 'cartpole', '--every', '4', '--init', '4', '--episodes', '13', '--session', session]);
  const page = await context.newPage();
  try {
    await page.setViewportSize({ width: 390, height: 844 });
    const problems = watch(page);
    await page.goto(url);
    const answered = await finishSession(page, async (p, query, n) => {
      assert.deepEqual(await layoutProblems(p), [], 'phone layout');
      await dragSlider(p, n + 1, 0.8);
      await p.locator('#p0-preferred').check();
      await p.locator('#evaluate').click();
      await p.waitForFunction((e) => window.ibo.history.some((r) => r.episode === e && r.source === 'dm'), query.episode, { timeout: 30000 });
    });
    assert.equal(answered, 3);
    await page.screenshot({ path: join(artifacts, 'phone-finished.png'), fullPage: true });
    assert.deepEqual(problems, []);
  } finally {
    await page.close();
    await stop(child);
  }
});

test('three episodes at once (--workers 3): the page lists those in flight and takes answers while they run', async () => {
  for (const viewport of [{ width: 1280, height: 1000 }, { width: 390, height: 844 }]) {
    const session = join(scratch, `workers-${viewport.width}.sqlite`);
    const { url, child } = await serve(['--env', 'cartpole', '--every', '4', '--init', '4', '--episodes', '14', '--workers', '3', '--session', session]);
    const page = await context.newPage();
    try {
      await page.setViewportSize(viewport);
      const problems = watch(page);
      await page.goto(url);
      const shownBest = new Map(); // query episode (ticket) -> the best policy it showed
      const answered = await finishSession(page, async (p, query, n) => {
        shownBest.set(query.episode, query.x_best);
        // The two episodes started before the query run beside it.
        const status = await p.evaluate(() => window.ibo.status);
        assert.equal(status.in_flight.length, 2, JSON.stringify(status));
        const counter = await p.locator('#counter').textContent();
        const listed = status.in_flight.map((f) => f.episode + 1).join(', ');
        assert.ok(counter.includes(`in flight: episodes ${listed}`), counter);
        const dm = await p.evaluate(() => window.ibo.history.filter((r) => r.source === 'dm').length);
        await dragSlider(p, n + 1, 0.8);
        assert.deepEqual(await layoutProblems(p), [], `layout at ${viewport.width} px`);
        if (n === 0) await p.screenshot({ path: join(artifacts, `workers-${viewport.width}-query.png`), fullPage: true });
        await p.locator('#evaluate').click();
        // Acknowledged once saved; the box then reports the episode's return when it is back.
        await p.waitForFunction((k) => window.ibo.history.filter((r) => r.source === 'dm').length > k, dm, { timeout: 30000 });
        await p.waitForFunction(() => /Episode \d+ ran your edit: return/.test(document.getElementById('result').textContent), null, { timeout: 30000 });
      });
      assert.ok(answered >= 2, `answered ${answered} queries`);
      const final = await page.evaluate(() => ({ status: window.ibo.status, rows: window.ibo.history.length }));
      assert.equal(final.rows, 14);
      assert.equal(final.status.in_flight, undefined, 'nothing in flight at the end');
      assert.ok(!(await page.locator('#counter').textContent()).includes('in flight'));
      // Each answer's "moved" count is against the best policy its query showed.
      const texts = await page.locator('#history tr.dm').allTextContents();
      const rows = await page.evaluate(() => window.ibo.history.filter((r) => r.source === 'dm'));
      assert.equal(rows.length, answered);
      rows.forEach((row, i) => {
        const best = shownBest.get(row.ticket);
        const moved = row.feedback.x_user.filter((v, k) => Math.abs(v - best[k]) > 1e-12).length;
        assert.ok(moved >= 1, `the drag moved nothing: ${JSON.stringify(row.feedback)} ${best}`);
        assert.ok(texts[i].includes(`${moved} moved`), `${texts[i]} (expected ${moved} moved)`);
      });
      await page.screenshot({ path: join(artifacts, `workers-${viewport.width}-finished.png`), fullPage: true });
      assert.deepEqual(problems, []);
    } finally {
      await page.close();
      await stop(child);
    }
  }
});

test('a session in which every answer is a drag of the action curve', async () => {
  const session = join(scratch, 'drag.sqlite');
  const { url, child } = await serve(['--env', 'reacher', '--every', '3', '--init', '3', '--episodes', '10', '--session', session]);
  try {
    const page = await context.newPage();
    const problems = watch(page);
    await page.goto(url);
    const answered = await finishSession(page, async (p, query, n) => {
      const before = await p.evaluate(() => window.ibo.xUser.slice());
      await dragCurve(p, 0.25 + 0.2 * n, n % 2 ? 35 : -35);
      const drag = await p.evaluate(() => ({ drag: window.ibo.lastDrag, x: window.ibo.xUser.slice(), dragged: [...window.ibo.dragged].sort((a, b) => a - b), times: window.ibo.previewTimes.slice(-6) }));
      assert.ok(drag.drag, 'the drag was projected');
      assert.ok(drag.dragged.length > 0 && drag.dragged.every((i) => drag.drag.indices.includes(i)), `dragged ${drag.dragged}`);
      assert.ok(drag.x.some((v, i) => Math.abs(v - before[i]) > 1e-6), 'the parameters followed the drag');
      // The projection is the bounded least-squares optimum (KKT: zero gradient inside the
      // bounds, pointing outward at an active bound) and fits the target better than the
      // policy it started from.
      const bounds = await p.evaluate((idx) => idx.map((i) => window.ibo.session.parameters[i]), drag.drag.indices);
      drag.drag.weights.forEach((w, j) => {
        const g = drag.drag.gradient[j];
        const { lower, upper } = bounds[j];
        if (w > lower + 1e-9 && w < upper - 1e-9) assert.ok(Math.abs(g) < 1e-8, `interior weight ${j}: gradient ${g}`);
        else if (w <= lower + 1e-9) assert.ok(g >= -1e-7, `weight ${j} at its lower bound: gradient ${g}`);
        else assert.ok(g <= 1e-7, `weight ${j} at its upper bound: gradient ${g}`);
      });
      const startResidual = await p.evaluate(({ before: theta, drag: d }) => d.samples.reduce((a, t, k) => a + (window.ibo.policyActionAt(theta, t)[d.d] - d.target[k]) ** 2, 0), { before, drag: drag.drag });
      assert.ok(drag.drag.residual < startResidual, `the projection fits the drag (${drag.drag.residual} < ${startResidual})`);
      await p.click('#prefer-dragged');
      await p.click('#evaluate');
      await p.waitForFunction((e) => window.ibo.history.some((r) => r.episode === e && r.source === 'dm'), query.episode, { timeout: 30000 });
      const row = await p.evaluate((e) => window.ibo.history.find((r) => r.episode === e), query.episode);
      assert.deepEqual(row.x, drag.x, 'the dragged parameters were evaluated');
      assert.deepEqual(row.feedback.preferred.map((f, i) => (f ? i : -1)).filter((i) => i >= 0), drag.dragged);
      // The Rust rollout of the dragged parameters takes the actions the page's projection
      // computed with its JS representation.
      await p.waitForFunction((e) => window.ibo.shown && window.ibo.shown.rollout.episode === e, query.episode, { timeout: 30000 });
      const check = await representationMismatch(p);
      assert.ok(check.worst < 1e-9, `JS and Rust actions differ by ${check.worst}`);
      if (n === 0) await p.screenshot({ path: join(artifacts, 'drag-result.png'), fullPage: true });
    });
    assert.equal(answered, 3);
    const times = (await page.evaluate(() => window.ibo.previewTimes.slice())).sort((a, b) => a - b);
    console.log(`# drag: projection and redraw per pointer move: median ${times[times.length >> 1].toFixed(2)} ms, max ${times[times.length - 1].toFixed(2)} ms over ${times.length} moves (one frame = 16.7 ms)`);
    assert.deepEqual(problems, []);
  } finally {
    await stop(child);
  }
});

test('two tabs: the one that did not answer keeps its draft and says so', async () => {
  const session = join(scratch, 'tabs.sqlite');
  const { url, child } = await serve(['--env', 'cartpole', '--every', '4', '--init', '4', '--episodes', '12', '--session', session]);
  try {
    const a = await context.newPage();
    const b = await context.newPage();
    const problems = watch(a).concat(watch(b));
    await a.goto(url);
    await b.goto(url);
    await waitForQuery(a);
    await waitForQuery(b);
    const query = await a.evaluate(() => window.ibo.status.query);
    await dragSlider(b, 4, 0.9);
    const draft = await b.evaluate(() => window.ibo.xUser.slice());
    await a.click('#skip');
    await b.waitForFunction(() => /answered in another tab/.test(document.getElementById('message').textContent), null, { timeout: 30000 });
    assert.match(await b.locator('#message').innerText(), /1 value moved.*kept/s);
    assert.match(await b.locator('#message').innerText(), new RegExp(`episode ${query.episode + 1}\\b`), 'episodes count from 1');
    // The stale tab never offers Evaluate for the closed query: its controls belong to the
    // next query, if the optimizer has already reached it, or are disabled.
    const stale = await b.evaluate(() => ({ shown: window.ibo.queryEpisode, open: window.ibo.status.phase === 'waiting' ? window.ibo.status.query.episode : null, disabled: document.getElementById('evaluate').disabled }));
    assert.notEqual(stale.shown, query.episode, 'the closed query is no longer shown');
    assert.ok(stale.disabled || stale.open === stale.shown, `Evaluate is enabled only for an open query: ${JSON.stringify(stale)}`);
    assert.ok(await b.locator('#restore').isVisible() || stale.shown === null, 'the draft can be restored at the next query');
    await b.screenshot({ path: join(artifacts, 'tabs-stale.png'), fullPage: true });
    assert.match(await a.locator('#result').innerText(), /You skipped the query of episode/);
    await waitForQuery(b);
    await b.click('#restore');
    const restored = await b.evaluate(() => window.ibo.xUser.slice());
    assert.equal(restored[4], draft[4], 'the draft came back');
    await b.click('#evaluate');
    await b.locator('#result').waitFor({ state: 'visible', timeout: 30000 });
    await a.waitForFunction(() => /answered in another tab/.test(document.getElementById('message').textContent), null, { timeout: 30000 });
    assert.deepEqual(problems, []);
  } finally {
    await stop(child);
  }
});

test('two tabs: a click meant for a query answered elsewhere does not answer the next one', async () => {
  // Tab B shows a query with an edit; tab A answers it; the optimizer reaches the next query,
  // which B loads. A person in B who was about to press Evaluate for the old query must not
  // send the new one's unedited best: B's buttons wait until the person has looked (a helper
  // trying the page found such clicks recorded as answers to a query never looked at).
  const session = join(scratch, 'late-click.sqlite');
  const { url, child } = await serve(['--env', 'cartpole', '--every', '4', '--init', '4', '--episodes', '16', '--session', session]);
  try {
    const a = await context.newPage();
    const b = await context.newPage();
    const problems = watch(a).concat(watch(b));
    await a.goto(url);
    await b.goto(url);
    await waitForQuery(a);
    await waitForQuery(b);
    const first = await a.evaluate(() => window.ibo.status.query.episode);
    await dragSlider(b, 4, 0.9);
    await a.click('#skip');
    await b.waitForFunction((e) => window.ibo.queryEpisode !== null && window.ibo.queryEpisode > e, first, { timeout: 60000 });
    const next = await b.evaluate(() => window.ibo.queryEpisode);
    assert.ok(await b.locator('#evaluate').isDisabled(), 'Evaluate waits for a look at the new query');
    assert.ok(await b.locator('#skip').isDisabled(), 'so does Skip');
    assert.ok(await b.locator('#review').isVisible());
    assert.match(await b.locator('#message').innerText(), new RegExp(`episode ${first + 1} was answered in another tab.*episode ${next + 1}: look at it`, 's'));
    // A click that lands now (a disabled button) sends nothing.
    await b.evaluate(() => document.getElementById('evaluate').click());
    await b.waitForTimeout(300);
    const sent = await b.evaluate(() => fetch('api/episodes' + location.search).then((r) => r.json()));
    assert.ok(!sent.some((r) => r.source === 'dm'), 'nothing was answered for the new query');
    await b.click('#review');
    assert.ok(await b.locator('#review').isHidden());
    await b.click('#evaluate');
    await b.locator('#result').waitFor({ state: 'visible', timeout: 30000 });
    assert.match(await b.locator('#result').innerText(), new RegExp(`[Ee]pisode ${next + 1} ran your edit`));
    assert.deepEqual(problems, []);
  } finally {
    await stop(child);
  }
});

test('two tabs: an answer refused because another tab answered first keeps the edit sent', async () => {
  // Tab B does not hear of A's answer (its event stream is held), so it sends its edit for the
  // query A answered: the server refuses it (409). The draft is the edit B sent, the message
  // names B's query, and at the open query B can restore it (it said "kept as a draft" with no
  // way to reach it, or named another episode).
  const session = join(scratch, 'refused.sqlite');
  const { url, child } = await serve(['--env', 'cartpole', '--every', '4', '--init', '4', '--episodes', '16', '--session', session]);
  try {
    const a = await context.newPage();
    const b = await context.newPage();
    const problems = watch(a).concat(watch(b, [/status of 409/]));
    // B's event stream never connects (the request is held, not failed: a failed stream
    // would put the page offline).
    await b.route('**/api/events**', () => {});
    await a.goto(url);
    await b.goto(url);
    await waitForQuery(a);
    await waitForQuery(b);
    const first = await b.evaluate(() => window.ibo.queryEpisode);
    await dragSlider(b, 4, 0.9);
    const edit = await b.evaluate(() => window.ibo.xUser.slice());
    await a.click('#skip');
    await a.waitForFunction((e) => window.ibo.queryEpisode !== null && window.ibo.queryEpisode > e, first, { timeout: 60000 });
    const refused = b.waitForResponse((r) => r.url().includes('/api/answer'));
    await b.click('#evaluate');
    assert.equal((await refused).status(), 409);
    // The refusal makes B read the state again: it then shows the open query.
    await b.waitForFunction((e) => window.ibo.queryEpisode !== null && window.ibo.queryEpisode > e, first, { timeout: 30000 });
    assert.match(await b.locator('#message').innerText(), new RegExp(`episode ${first + 1}\\b.*not applied.*kept`, 's'));
    assert.ok(await b.locator('#restore').isVisible(), 'the draft can be restored at the open query');
    assert.ok(await b.locator('#evaluate').isDisabled(), 'the open query waits for a look');
    await b.click('#restore');
    assert.equal((await b.evaluate(() => window.ibo.xUser.slice()))[4], edit[4], 'the edit sent came back');
    assert.ok(!(await b.locator('#evaluate').isDisabled()), 'restoring is the look');
    assert.deepEqual(problems, []);
  } finally {
    await stop(child);
  }
});

test('the server dies and comes back: the page says so, keeps the edit, and goes on', async () => {
  const session = join(scratch, 'dies.sqlite');
  const port = await freePort();
  const args = ['--env', 'reacher', '--every', '3', '--init', '3', '--episodes', '9', '--session', session];
  let { url, child } = await serve(args, port);
  try {
    const page = await context.newPage();
    // Requests that fail while the server is down are logged by the browser itself.
    const problems = watch(page, [/ERR_CONNECTION_REFUSED/, /Failed to load resource/]);
    await page.goto(url);
    await waitForQuery(page);
    await dragSlider(page, 2, 0.8);
    const edit = await page.evaluate(() => window.ibo.xUser.slice());
    child.kill('SIGKILL');
    await new Promise((r) => child.once('exit', r));
    await page.locator('#connection').waitFor({ state: 'visible', timeout: 30000 });
    assert.match(await page.locator('#connection').innerText(), /cannot be reached/);
    assert.ok(await page.locator('#evaluate').isDisabled(), 'no answer can be sent while the server is down');
    await page.screenshot({ path: join(artifacts, 'server-down.png'), fullPage: true });
    assert.deepEqual(await accessibility(page), [], 'accessibility while the server is down');
    ({ url, child } = await serve(args, port));
    await page.locator('#connection').waitFor({ state: 'hidden', timeout: 30000 });
    await page.waitForFunction(() => !document.getElementById('evaluate').disabled, null, { timeout: 30000 });
    assert.deepEqual(await page.evaluate(() => window.ibo.xUser.slice()), edit, 'the edit survived');
    await page.click('#evaluate');
    await page.locator('#result').waitFor({ state: 'visible', timeout: 30000 });
    assert.match(await page.locator('#result').innerText(), /ran your edit/);
    assert.deepEqual(problems, []);
  } finally {
    await stop(child);
  }
});

test('preference mode says what it does; a page opened without the token explains itself', async () => {
  const session = join(scratch, 'preference.sqlite');
  const { url, child } = await serve(['--env', 'reacher', '--mode', 'preference', '--every', '3', '--init', '3', '--episodes', '6', '--session', session, '--token', 'browser-token-1']);
  try {
    const page = await context.newPage();
    const problems = watch(page, [/status of 401/]);
    // Without the token: a readable page, not raw JSON.
    const response = await page.goto(url.split('?')[0]);
    assert.equal(response.status(), 401);
    assert.match(await page.locator('h1').innerText(), /needs its access token/);
    assert.match(await page.locator('body').innerText(), /\?token=/);
    await page.goto(url);
    await waitForQuery(page);
    assert.equal(await page.locator('#edit-title').innerText(), 'Mark what looks right in the best policy');
    assert.match(await page.locator('#value-header').innerText(), /fixed in preference mode/);
    assert.equal(await page.locator('#evaluate').innerText(), 'Send my marks');
    assert.ok(await page.locator('#p0-slider').isDisabled(), 'values stay the best policy\'s');
    assert.ok(!(await page.locator('#p0-preferred').isDisabled()), 'the marks can be set');
    assert.ok(await page.locator('#prefer-dragged').isHidden() || await page.locator('#prefer-dragged').isDisabled());
    await page.locator('#p2-preferred').check();
    await page.click('#evaluate');
    await page.locator('#result').waitFor({ state: 'visible', timeout: 30000 });
    // Nothing was edited: the episode ran the best policy with the marks.
    assert.match(await page.locator('#result').innerText(), /ran with your marks: return/);
    assert.match(await page.locator('#counter').innerText(), /1 ran with your marks/);
    assert.deepEqual(await accessibility(page), [], 'accessibility in preference mode');
    await page.screenshot({ path: join(artifacts, 'preference-result.png'), fullPage: true });
    assert.deepEqual(problems, []);
  } finally {
    await stop(child);
  }
});
