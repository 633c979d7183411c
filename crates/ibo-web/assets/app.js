// The decision maker's page of `ibo serve`. Plain JS, no build step. It reads the session
// (GET api/session), follows the state (GET api/state, then server-sent events on api/events),
// animates rollouts (GET api/episodes/{n}/rollout) and answers queries (POST api/answer).
// The policy preview is computed here from the representation's parameters, so that a slider
// move or a drag of the action curve redraws without a server round trip; the browser test
// checks these formulas against the actions of the Rust rollouts. Episodes are 0-based in the
// API, 1-based on screen.
'use strict';

const token = new URLSearchParams(location.search).get('token');
const ui = {};
const app = {
  session: null,
  history: [],
  status: null,
  queryEpisode: null, // episode of the query the controls were built for
  answeredHere: null, // episode this tab answered (so its closing is no surprise)
  xBest: null,
  xUser: null,
  preferred: null,
  invalid: new Map(), // parameter index -> what is wrong with its typed value
  dragged: new Set(), // parameters a drag of the action curve changed
  draft: null, // an unsent edit of a query another tab answered
  // After a query this tab showed was answered elsewhere, the next query this tab loads is
  // not answered by a click meant for the old one: its buttons wait until the person has
  // looked (review button or restored draft). Its episode, or null.
  review: null,
  replacedElsewhere: false,
  shown: null, // {rollout, caption, compare}
  player: { k: 0, playing: false, speed: 0.5, last: 0, frame: null },
  offline: false,
  outcome: null, // the last answer of this tab: {episode, skipped, y, best}
  previewTimes: [], // ms per input-driven preview redraw
  lastAnswer: null,
  lastDrag: null,
};
window.ibo = app; // for scripts and the browser test

// ---------- HTTP ----------
function withToken(path) {
  if (!token) return path;
  return path + (path.includes('?') ? '&' : '?') + 'token=' + encodeURIComponent(token);
}
async function api(path, options = {}) {
  const headers = Object.assign({}, options.headers || {});
  if (token) headers.Authorization = 'Bearer ' + token;
  let response;
  try {
    response = await fetch(path, Object.assign({}, options, { headers }));
  } catch (cause) {
    const error = new Error('the server cannot be reached');
    error.status = 0;
    throw error;
  }
  let body = null;
  try { body = await response.json(); } catch (e) { body = null; }
  if (!response.ok) {
    let message = body && body.error ? body.error : response.status + ' ' + response.statusText;
    if (response.status === 401) message = 'this server needs its access token: open the URL that `ibo serve` printed (it ends in ?token=…)';
    const error = new Error(message);
    error.status = response.status;
    throw error;
  }
  return body;
}

// ---------- representation models (the same formulas as crates/ibo-envs) ----------
// Normalized Gaussian bases over a phase s in [0, 1] (representation/basis.rs).
function phaseBasisShape(n, width) {
  const centres = n === 1 ? [0.5] : Array.from({ length: n }, (_, i) => i / (n - 1));
  return { centres, sigma: width * (n === 1 ? 1 : 1 / (n - 1)) };
}
function phaseBasis(n, width) {
  const { centres, sigma } = phaseBasisShape(n, width);
  return function values(s) {
    const v = centres.map((c) => Math.exp(-0.5 * ((s - c) / sigma) ** 2));
    const total = v.reduce((a, b) => a + b, 0);
    return v.map((x) => x / total);
  };
}
// TimeBasis: u_d(t) = sum_i theta[d n + i] phi_i(t / T) for t < T, else 0 (time_basis.rs).
function timeBasisPolicy(rep, theta, dims) {
  const n = rep.bases_per_dimension;
  const phi = phaseBasis(n, rep.width);
  return function action(t) {
    if (t >= rep.duration) return new Array(dims).fill(0);
    const p = phi(t / rep.duration);
    const out = [];
    for (let d = 0; d < dims; d++) {
      let u = 0;
      for (let i = 0; i < n; i++) u += theta[d * n + i] * p[i];
      out.push(u);
    }
    return out;
  };
}
// d phi_i / ds of the normalized bases: phi_i (sum_j phi_j (s - c_j) - (s - c_i)) / sigma^2.
function phaseBasisDerivative(n, width) {
  const { centres, sigma } = phaseBasisShape(n, width);
  const values = phaseBasis(n, width);
  return function derivatives(s) {
    const phi = values(s);
    const mean = phi.reduce((a, p, j) => a + p * (s - centres[j]), 0);
    return phi.map((p, i) => p * (mean - (s - centres[i])) / (sigma * sigma));
  };
}
// ProMp (promp.rs): y_d(s) = sum_i theta[d n + i] phi_i(s), s = t / T. With `velocity` output
// the action is dy/dt for t < T, 0 after; with `position` output it is y(min(s, 1)).
function proMpPolicy(rep, theta, dims) {
  const n = rep.bases_per_dimension;
  const phi = phaseBasis(n, rep.width);
  const dphi = phaseBasisDerivative(n, rep.width);
  return function action(t) {
    const s = t / rep.duration;
    let p, scale = 1;
    if (rep.output === 'velocity') {
      if (s >= 1) return new Array(dims).fill(0);
      p = dphi(s); scale = 1 / rep.duration;
    } else {
      p = phi(Math.min(s, 1));
    }
    const out = [];
    for (let d = 0; d < dims; d++) {
      let u = 0;
      for (let i = 0; i < n; i++) u += theta[d * n + i] * p[i];
      out.push(scale * u);
    }
    return out;
  };
}
// The Cartesian path a velocity ProMP commands from `start`: start + y(s) - y(0), over [0, T].
function proMpPath(rep, theta, start, samples) {
  const n = rep.bases_per_dimension;
  const phi = phaseBasis(n, rep.width);
  const at = (s) => { const p = phi(s); return start.map((_, d) => p.reduce((a, v, i) => a + theta[d * n + i] * v, 0)); };
  const origin = at(0);
  const path = [];
  for (let k = 0; k <= samples; k++) { const y = at(k / samples); path.push(start.map((v, d) => v + y[d] - origin[d])); }
  return path;
}
// StateBasis: g(o) = sum_i w_i exp(-|o / scales - c_i|^2 / (2 width^2)); push right if g > 0
// (state_basis.rs).
function stateBasisValue(rep, theta, observation) {
  const k = 0.5 / (rep.width * rep.width);
  let total = 0;
  for (let i = 0; i < rep.centres.length; i++) {
    const c = rep.centres[i];
    let r2 = 0;
    for (let j = 0; j < c.length; j++) {
      const z = observation[j] / rep.scales[j] - c[j];
      r2 += z * z;
    }
    total += theta[i] * Math.exp(-r2 * k);
  }
  return total;
}
// The action the policy takes at step `step` (time t) in state `observation`, for checks.
function policyAction(theta, step, observation) {
  const s = app.session;
  const rep = s.representation;
  const dt = s.environment.control_period;
  if (rep.kind === 'time_basis') return timeBasisPolicy(rep, theta, s.environment.action_names.length)(step * dt);
  if (rep.kind === 'state_basis') {
    const g = stateBasisValue(rep, theta, observation);
    return [g > 0 ? rep.output.above : rep.output.below];
  }
  if (rep.kind === 'pro_mp') return proMpPolicy(rep, theta, s.environment.action_names.length)(step * dt);
  return null;
}
app.policyAction = policyAction;
// The action of a time-basis policy at time t (seconds), for the browser test's drags.
app.policyActionAt = (theta, t) => timeBasisPolicy(app.session.representation, theta, app.session.environment.action_names.length)(t);

// ---------- canvas helpers ----------
function setupCanvas(canvas, minHeight) {
  const ratio = window.devicePixelRatio || 1;
  if (!canvas.dataset.aspect) canvas.dataset.aspect = String(canvas.height / canvas.width);
  const width = canvas.clientWidth || canvas.width;
  const height = Math.max(minHeight || 0, Math.round(width * Number(canvas.dataset.aspect)));
  const key = `${width * ratio}x${height * ratio}`;
  if (canvas.dataset.size !== key) {
    canvas.width = width * ratio;
    canvas.height = height * ratio;
    canvas.dataset.size = key;
    canvas.style.height = height + 'px';
  }
  const ctx = canvas.getContext('2d');
  ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
  ctx.clearRect(0, 0, width, height);
  return { ctx, width, height };
}
function niceTicks(lo, hi, count) {
  if (!(hi > lo)) { hi = lo + 1; }
  const raw = (hi - lo) / count;
  const mag = Math.pow(10, Math.floor(Math.log10(raw)));
  const step = [1, 2, 2.5, 5, 10].map((m) => m * mag).find((s) => s >= raw) || 10 * mag;
  const ticks = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) ticks.push(Math.abs(v) < step * 1e-9 ? 0 : v);
  return ticks;
}
function formatTick(v) {
  const a = Math.abs(v);
  if (a >= 1000) return v.toFixed(0);
  if (a >= 10 || Number.isInteger(v)) return String(Math.round(v * 100) / 100);
  return String(Math.round(v * 1000) / 1000);
}
// Axes with ticks and labels; returns the mapping from data to pixels.
function axes(ctx, box, xRange, yRange, xLabel, yLabel) {
  const { left, top, width, height } = box;
  const sx = (x) => left + ((x - xRange[0]) / (xRange[1] - xRange[0])) * width;
  const sy = (y) => top + height - ((y - yRange[0]) / (yRange[1] - yRange[0])) * height;
  ctx.strokeStyle = '#d9dee7';
  ctx.fillStyle = '#545e6f';
  ctx.lineWidth = 1;
  ctx.font = '11px system-ui, sans-serif';
  ctx.textAlign = 'center';
  ctx.textBaseline = 'top';
  for (const t of niceTicks(xRange[0], xRange[1], 8)) {
    ctx.beginPath(); ctx.moveTo(sx(t), top); ctx.lineTo(sx(t), top + height); ctx.stroke();
    ctx.fillText(formatTick(t), sx(t), top + height + 3);
  }
  ctx.textAlign = 'right';
  ctx.textBaseline = 'middle';
  for (const t of niceTicks(yRange[0], yRange[1], 5)) {
    ctx.beginPath(); ctx.moveTo(left, sy(t)); ctx.lineTo(left + width, sy(t)); ctx.stroke();
    ctx.fillText(formatTick(t), left - 4, sy(t));
  }
  ctx.strokeStyle = '#8a93a3';
  ctx.strokeRect(left, top, width, height);
  ctx.fillStyle = '#1d2430';
  ctx.font = '12px system-ui, sans-serif';
  ctx.textAlign = 'center';
  ctx.textBaseline = 'bottom';
  ctx.fillText(xLabel, left + width / 2, top + height + 32);
  ctx.save();
  ctx.translate(left - 40, top + height / 2);
  ctx.rotate(-Math.PI / 2);
  ctx.textBaseline = 'bottom';
  ctx.fillText(yLabel, 0, 0);
  ctx.restore();
  return { sx, sy };
}
// How many rows `legend` takes for these labels from `x` in a canvas `width` wide.
function legendRows(ctx, x, labels, width) {
  ctx.font = '12px system-ui, sans-serif';
  const start = x;
  let rows = 1;
  for (const label of labels) {
    const w = 28 + ctx.measureText(label).width;
    if (width && x > start && x + w > width - 4) { x = start; rows += 1; }
    x += w;
  }
  return rows;
}
// A plot box of `box`'s shape whose top lies below a legend of `labels` drawn at y = 10 (or 12):
// every row after the first moves the top down by one row (they overlapped the plot when the
// legend wrapped on a narrow screen).
function belowLegend(ctx, box, labels, width) {
  const extra = 16 * (legendRows(ctx, box.left, labels, width) - 1);
  return Object.assign({}, box, { top: box.top + extra, height: box.height - extra });
}
function legend(ctx, x, y, items, width) {
  ctx.font = '12px system-ui, sans-serif';
  ctx.textAlign = 'left';
  ctx.textBaseline = 'middle';
  const start = x;
  for (const item of items) {
    const w = 28 + ctx.measureText(item.label).width;
    if (width && x > start && x + w > width - 4) { x = start; y += 16; }
    item.draw(ctx, x + 8, y);
    ctx.fillStyle = '#1d2430';
    ctx.fillText(item.label, x + 20, y);
    x += w;
  }
}

// ---------- what each parameter does ----------
// A time-basis weight scales one Gaussian bump of one action component in time; a state-basis
// weight is the vote, for pushing right, of the states near its centre.
function stripUnit(name) { return name.replace(/\s*\[.*\]\s*$/, ''); }
function readable(name) { return stripUnit(name).replace(/_/g, ' '); }
function unitOf(name) { const m = name.match(/\[(.*)\]/); return m ? m[1] : ''; }
function timeBasisWindow(rep, j) {
  const { centres, sigma } = phaseBasisShape(rep.bases_per_dimension, rep.width);
  return { centre: centres[j] * rep.duration, sigma: sigma * rep.duration };
}
function parameterMeaning(i) {
  const s = app.session;
  const rep = s.representation;
  if (rep.kind === 'time_basis') {
    const n = rep.bases_per_dimension;
    const d = Math.floor(i / n);
    const { centre, sigma } = timeBasisWindow(rep, i % n);
    const action = readable(s.environment.action_names[d] || `action ${d}`);
    const unit = unitOf(s.environment.action_names[d] || '');
    return `${action}${unit ? ' [' + unit + ']' : ''} around t = ${centre.toFixed(2)} s (±${sigma.toFixed(2)} s)`;
  }
  if (rep.kind === 'pro_mp') {
    const n = rep.bases_per_dimension;
    const { centre, sigma } = timeBasisWindow(rep, i % n);
    const name = s.parameters[i] ? s.parameters[i].name : `w${i}`;
    const axis = stripUnit(name).split(' ')[0];
    return `${axis} of the path around t = ${centre.toFixed(2)} s (±${sigma.toFixed(2)} s)` + (i % n === 0 ? ', relative to the start' : '');
  }
  if (rep.kind === 'state_basis') {
    const c = rep.centres[i] || [];
    const names = s.environment.state_names || [];
    const parts = c.map((v, j) => ({ v: v * rep.scales[j], j })).filter((p) => Math.abs(p.v) > 1e-12)
        .map((p) => `${readable(names[p.j] || 'x' + p.j)} ${formatTick(p.v)}${unitOf(names[p.j] || '') ? ' ' + unitOf(names[p.j]) : ''}`);
    return 'vote for pushing right near ' + (parts.length ? parts.join(', ') : 'the upright rest state');
  }
  return '';
}

// ---------- the scene (animation of a rollout) ----------
function describeRollout(rollout, caption) {
  const t = rollout.trace;
  return `${caption}. ${t.steps.length} steps of ${t.control_period} s, return ${fmt(t.episode_return)}` +
    (t.terminated ? ', the episode ended early' : ', ran to its time limit') + '.';
}
function drawScene(rollout, stepIndex) {
  const { ctx, width, height } = setupCanvas(ui.scene, 200);
  if (!rollout) {
    ctx.fillStyle = '#545e6f';
    ctx.font = '14px system-ui, sans-serif';
    ctx.textAlign = 'center';
    ctx.fillText('The animation appears after the first episodes.', width / 2, height / 2);
    return;
  }
  const trace = rollout.trace;
  const steps = trace.steps;
  const k = Math.max(0, Math.min(Math.floor(stepIndex), steps.length));
  const state = k === 0 ? trace.initial_state : steps[k - 1].state;
  const compare = app.shown && app.shown.rollout === rollout ? app.shown.compare : null;
  const env = app.session.scene_kind;
  if (env === 'cartpole') drawCartpole(ctx, width, height, trace, state, compare, k);
  else if (env === 'reacher') drawReacher(ctx, width, height, trace, state, k, compare);
  else if (env === 'panda') drawPanda(ctx, width, height, trace, k, compare);
  const t = k * trace.control_period;
  const total = steps.length * trace.control_period;
  const reward = steps.slice(0, k).reduce((a, s) => a + s.reward, 0);
  ui.sceneTime.textContent = `t = ${t.toFixed(2)} s of ${total.toFixed(2)} s · step ${k} of ${steps.length} · return so far ${reward.toFixed(1)}` + (k === steps.length && trace.terminated ? ' · episode ended' : '');
  if (Number(ui.scrub.value) !== k) ui.scrub.value = String(k);
  ui.scrub.setAttribute('aria-valuetext', `step ${k} of ${steps.length}, t = ${t.toFixed(2)} s`);
}
function drawCartpole(ctx, width, height, trace, state, compare, k) {
  const scene = trace.scene;
  const xMax = scene.x_threshold;
  const margin = 30;
  const scale = (width - 2 * margin) / (2 * xMax + 0.6);
  const cx = (x) => width / 2 + x * scale;
  const ground = height - 60;
  ctx.strokeStyle = '#8a93a3'; ctx.lineWidth = 2;
  ctx.beginPath(); ctx.moveTo(cx(-xMax - 0.3), ground); ctx.lineTo(cx(xMax + 0.3), ground); ctx.stroke();
  ctx.fillStyle = '#545e6f'; ctx.font = '11px system-ui, sans-serif'; ctx.textAlign = 'center'; ctx.textBaseline = 'top';
  for (let x = -2; x <= 2; x += 1) {
    ctx.beginPath(); ctx.moveTo(cx(x), ground); ctx.lineTo(cx(x), ground + 5); ctx.stroke();
    ctx.fillText(x + ' m', cx(x), ground + 7);
  }
  ctx.fillStyle = '#c83a3a';
  for (const x of [-xMax, xMax]) ctx.fillRect(cx(x) - 1.5, ground - 30, 3, 30);
  ctx.fillStyle = '#545e6f';
  const note = 'cart position [m]; red marks: the episode ends past ±' + xMax + ' m or a tilt past ±12°';
  ctx.fillText(width < 420 ? 'red: the episode ends past ±' + xMax + ' m or ±12°' : note, width / 2, ground + 24);
  const cartW = 0.5 * scale, cartH = 0.28 * scale;
  const drawCart = (s, alpha, dashed) => {
    const [x, , theta] = s;
    ctx.globalAlpha = alpha;
    ctx.fillStyle = dashed ? '#8a93a3' : '#2f6fdb';
    ctx.fillRect(cx(x) - cartW / 2, ground - cartH - 6, cartW, cartH);
    ctx.fillStyle = '#1d2430';
    for (const dx of [-cartW / 3, cartW / 3]) { ctx.beginPath(); ctx.arc(cx(x) + dx, ground - 5, 5, 0, 2 * Math.PI); ctx.fill(); }
    const pivot = [cx(x), ground - cartH - 6];
    const length = 2 * scene.pole_half_length * scale;
    ctx.strokeStyle = dashed ? '#8a93a3' : '#e07b1a'; ctx.lineWidth = 8; ctx.lineCap = 'round';
    ctx.beginPath(); ctx.moveTo(pivot[0], pivot[1]);
    ctx.lineTo(pivot[0] + length * Math.sin(theta), pivot[1] - length * Math.cos(theta)); ctx.stroke();
    ctx.lineCap = 'butt'; ctx.globalAlpha = 1;
  };
  if (compare) {
    const cs = compare.trace.steps;
    const j = Math.min(k, cs.length);
    drawCart(j === 0 ? compare.trace.initial_state : cs[j - 1].state, 0.35, true);
  }
  drawCart(state, 1, false);
  const [x, , theta] = state;
  ctx.fillStyle = '#1d2430';
  ctx.textAlign = 'left'; ctx.textBaseline = 'top'; ctx.font = '12px system-ui, sans-serif';
  ctx.fillText(`pole angle ${(theta * 180 / Math.PI).toFixed(1)}°, cart at ${x.toFixed(2)} m`, 8, 8);
  if (compare) { ctx.fillStyle = '#545e6f'; ctx.fillText(width < 460 ? 'grey: best before your edit' : 'grey: the best policy before your edit, at the same time', 8, 24); }
}
function worldBox(width, height, xRange, yRange) {
  const scale = Math.min((width - 40) / (xRange[1] - xRange[0]), (height - 40) / (yRange[1] - yRange[0]));
  const ox = width / 2 - ((xRange[0] + xRange[1]) / 2) * scale;
  const oy = height / 2 + ((yRange[0] + yRange[1]) / 2) * scale;
  return { px: (x) => ox + x * scale, py: (y) => oy - y * scale, scale };
}
function drawScaleBar(ctx, w, px, py, x, y, metres) {
  ctx.strokeStyle = '#1d2430'; ctx.lineWidth = 2;
  ctx.beginPath(); ctx.moveTo(px(x), py(y)); ctx.lineTo(px(x + metres), py(y)); ctx.stroke();
  ctx.fillStyle = '#1d2430'; ctx.font = '11px system-ui, sans-serif'; ctx.textAlign = 'center'; ctx.textBaseline = 'top';
  ctx.fillText(metres * 100 + ' cm', (px(x) + px(x + metres)) / 2, py(y) + 3);
}
function drawPath(ctx, points, map, style, width, dash) {
  if (!points.length) return;
  ctx.strokeStyle = style; ctx.lineWidth = width; ctx.setLineDash(dash || []);
  ctx.beginPath();
  points.forEach((p, i) => { const q = map(p); i ? ctx.lineTo(q[0], q[1]) : ctx.moveTo(q[0], q[1]); });
  ctx.stroke(); ctx.setLineDash([]);
}
function effectorPath(trace, k) {
  return [trace.initial_effector].concat(trace.steps.slice(0, k).map((st) => st.effector)).filter(Boolean);
}
function drawReacher(ctx, width, height, trace, state, k, compare) {
  const s = trace.scene;
  const reach = s.arm_length + s.hand_length + 0.02;
  const { px, py, scale } = worldBox(width, height - 30, [-reach, reach], [-reach, reach]);
  const oy = 30; // room for the caption
  const P = (p) => [px(p[0]), py(p[1]) + oy];
  ctx.strokeStyle = '#d9dee7'; ctx.lineWidth = 1;
  ctx.beginPath(); ctx.arc(px(0), py(0) + oy, (s.arm_length + s.hand_length) * scale, 0, 2 * Math.PI); ctx.stroke();
  ctx.fillStyle = 'rgba(46,154,90,0.25)'; ctx.strokeStyle = '#2e9a5a'; ctx.lineWidth = 2;
  const target = P(s.target);
  ctx.beginPath(); ctx.arc(target[0], target[1], Math.max(3, s.target_radius * scale), 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
  if (compare) drawPath(ctx, effectorPath(compare.trace, compare.trace.steps.length), P, 'rgba(84,94,111,0.8)', 1.5, [5, 4]);
  const path = effectorPath(trace, k);
  drawPath(ctx, path, P, 'rgba(47,111,219,0.7)', 1.8);
  const q0 = state[0];
  const elbow = P([s.arm_length * Math.cos(q0), s.arm_length * Math.sin(q0)]);
  const finger = P(path[path.length - 1]);
  const base = P([0, 0]);
  ctx.strokeStyle = '#1d2430'; ctx.lineWidth = 6; ctx.lineCap = 'round';
  ctx.beginPath(); ctx.moveTo(base[0], base[1]); ctx.lineTo(elbow[0], elbow[1]); ctx.lineTo(finger[0], finger[1]); ctx.stroke();
  ctx.lineCap = 'butt';
  ctx.fillStyle = '#e07b1a'; ctx.beginPath(); ctx.arc(finger[0], finger[1], Math.max(3, s.finger_radius * scale), 0, 2 * Math.PI); ctx.fill();
  drawScaleBar(ctx, width, (x) => px(x), (y) => py(y) + oy, -reach + 0.01, -reach + 0.03, 0.1);
  ctx.fillStyle = '#1d2430'; ctx.textAlign = 'left'; ctx.textBaseline = 'top'; ctx.font = '12px system-ui, sans-serif';
  const narrow = width < 460;
  ctx.fillText(narrow ? 'arm from above; green: target; blue: path' : 'two-link arm seen from above; green: target; blue: fingertip path', 8, 4);
  if (compare) { ctx.fillStyle = '#545e6f'; ctx.fillText(narrow ? 'dashed grey: best before your edit' : 'dashed grey: the best policy\'s path before your edit', 8, 18); }
}
function drawPanda(ctx, width, height, trace, k, compare) {
  const s = trace.scene;
  const [w0, v0, w1, v1] = s.workspace;
  // The view is the workspace, widened to the commanded path where that leaves it (the path
  // ran off the plot, so where it went could not be seen); the workspace is drawn inside.
  let [x0, y0, x1, y1] = [w0, v0, w1, v1];
  for (const p of app.plannedPath || []) {
    x0 = Math.min(x0, p[0] - 0.02); x1 = Math.max(x1, p[0] + 0.02);
    y0 = Math.min(y0, p[1] - 0.02); y1 = Math.max(y1, p[1] + 0.02);
  }
  // Seen from above with the robot's x axis pointing up the screen and its y axis to the left.
  // The plot box leaves room for the caption above and the axes below and to the left.
  const box = { left: 48, top: 40, width: width - 60, height: height - 80 };
  const spanY = y1 - y0, spanX = x1 - x0;
  const scale = Math.min(box.width / spanY, box.height / spanX);
  const ox = box.left + (box.width - spanY * scale) / 2, oy = box.top + (box.height - spanX * scale) / 2;
  const P = (p) => [ox + (y1 - p[1]) * scale, oy + (x1 - p[0]) * scale];
  const [left, top] = P([x1, y1]);
  const [right, bottom] = P([x0, y0]);
  ctx.strokeStyle = '#8a93a3'; ctx.lineWidth = 1;
  ctx.strokeRect(left, top, right - left, bottom - top);
  if (x0 < w0 || y0 < v0 || x1 > w1 || y1 > v1) {
    const [wl, wt] = P([w1, v1]), [wr, wb] = P([w0, v0]);
    ctx.setLineDash([2, 3]); ctx.strokeRect(wl, wt, wr - wl, wb - wt); ctx.setLineDash([]);
  }
  // Axes in metres along the workspace's edges.
  ctx.fillStyle = '#545e6f'; ctx.font = '11px system-ui, sans-serif';
  ctx.textAlign = 'center'; ctx.textBaseline = 'top';
  for (const t of niceTicks(y0, y1, Math.max(3, Math.floor((right - left) / 60)))) {
    const [xp] = P([x0, t]);
    ctx.beginPath(); ctx.moveTo(xp, bottom); ctx.lineTo(xp, bottom + 4); ctx.stroke();
    ctx.fillText(formatTick(t), xp, bottom + 5);
  }
  ctx.fillText('y [m] (robot base frame)', (left + right) / 2, bottom + 18);
  ctx.textAlign = 'right'; ctx.textBaseline = 'middle';
  for (const t of niceTicks(x0, x1, Math.max(3, Math.floor((bottom - top) / 40)))) {
    const [, yp] = P([t, y1]);
    ctx.beginPath(); ctx.moveTo(left - 4, yp); ctx.lineTo(left, yp); ctx.stroke();
    ctx.fillText(formatTick(t), left - 6, yp);
  }
  ctx.save(); ctx.translate(12, (top + bottom) / 2); ctx.rotate(-Math.PI / 2); ctx.textAlign = 'center'; ctx.fillText('x [m]', 0, 0); ctx.restore();
  ctx.save();
  ctx.beginPath(); ctx.rect(left, top, right - left, bottom - top); ctx.clip();
  const half = s.zone_side / 2;
  const [zl, zt] = P([s.zone_centre[0] + half, s.zone_centre[1] + half]);
  const [zr, zb] = P([s.zone_centre[0] - half, s.zone_centre[1] - half]);
  ctx.fillStyle = 'rgba(200,58,58,0.18)'; ctx.strokeStyle = '#c83a3a'; ctx.lineWidth = 2;
  ctx.fillRect(zl, zt, zr - zl, zb - zt); ctx.strokeRect(zl, zt, zr - zl, zb - zt);
  ctx.fillStyle = '#a32020'; ctx.font = '11px system-ui, sans-serif'; ctx.textAlign = 'center'; ctx.textBaseline = 'middle';
  // The label fits its box (at 390 px "exclusion zone" spilled out of it).
  const zoneLabel = ctx.measureText('exclusion zone').width <= zr - zl - 4 ? 'exclusion zone' : 'zone';
  ctx.fillText(zoneLabel, (zl + zr) / 2, (zt + zb) / 2);
  const goal = P(s.goal);
  ctx.fillStyle = 'rgba(46,154,90,0.25)'; ctx.strokeStyle = '#2e9a5a';
  ctx.beginPath(); ctx.arc(goal[0], goal[1], Math.max(4, s.goal_radius * scale), 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
  ctx.fillStyle = '#1e6e3e'; ctx.fillText('goal', goal[0], goal[1] - 14);
  const start = P(s.start);
  ctx.fillStyle = '#545e6f'; ctx.fillText('start', start[0], start[1] + 14);
  if (compare) drawPath(ctx, effectorPath(compare.trace, compare.trace.steps.length), P, 'rgba(84,94,111,0.8)', 1.5, [2, 3]);
  if (app.plannedPath) drawPath(ctx, app.plannedPath, P, '#e07b1a', 2, [5, 4]);
  const path = effectorPath(trace, k);
  drawPath(ctx, path, P, '#2f6fdb', 2);
  const here = P(path[path.length - 1]);
  ctx.fillStyle = '#2f6fdb'; ctx.beginPath(); ctx.arc(here[0], here[1], 6, 0, 2 * Math.PI); ctx.fill();
  ctx.restore();
  ctx.fillStyle = '#1d2430'; ctx.textAlign = 'left'; ctx.textBaseline = 'top'; ctx.font = '12px system-ui, sans-serif';
  const narrow = width < 460;
  ctx.fillText(narrow ? 'from above; blue: this rollout' : 'end effector seen from above; blue: this rollout\'s path', 8, 4);
  ctx.fillStyle = '#8a3f00';
  ctx.fillText(narrow ? 'orange: your edit' + (compare ? '; grey: best before' : '') : 'dashed orange: the path your edit commands' + (compare ? '; dotted grey: the best before it' : ''), 8, 20);
}

// ---------- playback: play, pause, scrub, speed ----------
function animate(rollout, caption, compare) {
  app.shown = { rollout, caption, compare: compare || null };
  ui.sceneTitle.textContent = caption;
  ui.scene.setAttribute('aria-label', describeRollout(rollout, caption));
  ui.scrub.max = String(rollout.trace.steps.length);
  app.player.k = 0;
  play();
  markShownRow();
}
function play() {
  const p = app.player;
  if (!app.shown) return;
  if (p.k >= app.shown.rollout.trace.steps.length) p.k = 0;
  p.playing = true;
  p.last = null;
  ui.play.textContent = 'Pause';
  if (p.frame) cancelAnimationFrame(p.frame);
  p.frame = requestAnimationFrame(tick);
}
function pause() {
  const p = app.player;
  p.playing = false;
  if (p.frame) cancelAnimationFrame(p.frame);
  p.frame = null;
  ui.play.textContent = app.shown && p.k >= app.shown.rollout.trace.steps.length ? 'Replay' : 'Play';
}
function tick(now) {
  const p = app.player;
  const rollout = app.shown.rollout;
  const steps = rollout.trace.steps.length;
  // A frame's timestamp can precede the one of the frame before: never step backwards.
  if (p.last !== null) p.k += Math.max(0, now - p.last) * p.speed / (rollout.trace.control_period * 1000);
  p.last = now;
  p.k = Math.max(0, Math.min(steps, p.k));
  drawScene(rollout, p.k);
  if (p.k < steps && p.playing) p.frame = requestAnimationFrame(tick);
  else { p.frame = null; pause(); }
}
async function showEpisode(episode, caption, compareEpisode) {
  const request = (app.showRequest = (app.showRequest || 0) + 1);
  try {
    const rollout = await api(`api/episodes/${episode}/rollout`);
    let compare = null;
    if (compareEpisode != null && compareEpisode !== episode) compare = await api(`api/episodes/${compareEpisode}/rollout`);
    if (request !== app.showRequest) return; // a later request wins, whatever answers first
    animate(rollout, caption, compare);
    drawPreview();
  } catch (error) {
    if (error.status !== 0) setMessage('Could not load the rollout: ' + error.message, true);
  }
}
// ---------- the policy preview, and dragging the action curve ----------
function currentTheta() { return app.xUser || (app.status && app.status.best && app.status.best.x); }
function drawPreview() {
  const started = performance.now();
  const s = app.session;
  if (!s) return 0;
  const { ctx, width, height } = setupCanvas(ui.preview, 190);
  const theta = currentTheta();
  const rep = s.representation;
  if (!theta) {
    ctx.fillStyle = '#545e6f'; ctx.font = '14px system-ui, sans-serif'; ctx.textAlign = 'center';
    ctx.fillText('The preview appears once there is a best policy.', width / 2, height / 2);
    return 0;
  }
  const reference = app.xBest || (app.status.best && app.status.best.x);
  if (rep.kind === 'time_basis') drawTimeBasisPreview(ctx, width, height, rep, theta, reference);
  else if (rep.kind === 'state_basis') drawStateBasisPreview(ctx, width, height, rep, theta);
  else if (rep.kind === 'pro_mp' && rep.output === 'velocity' && s.scene_kind === 'panda') drawPathPreview(ctx, width, height, rep, theta, reference);
  else { ctx.fillText('No preview for the ' + rep.kind + ' representation.', 20, 20); }
  if (s.scene_kind === 'panda' && app.shown) drawScene(app.shown.rollout, app.player.k);
  return performance.now() - started;
}
function drawTimeBasisPreview(ctx, width, height, rep, theta, reference) {
  const env = app.session.environment;
  const names = env.action_names;
  const dims = names.length;
  const dt = env.control_period;
  const horizon = Math.max(rep.duration * 1.25, rep.duration + dt);
  const policy = timeBasisPolicy(rep, theta, dims);
  const best = reference ? timeBasisPolicy(rep, reference, dims) : null;
  const times = []; for (let t = 0; t <= horizon + 1e-9; t += horizon / 200) times.push(t);
  const lo = Math.min(...env.action_minimum), hi = Math.max(...env.action_maximum);
  // The axis keeps its range during a drag, so that the curve moves under the pointer.
  let ymin = lo, ymax = hi;
  if (app.drag && app.previewMap) { ymin = app.previewMap.yRange[0]; ymax = app.previewMap.yRange[1]; } else {
    for (const t of times) for (const u of policy(t)) { ymin = Math.min(ymin, u); ymax = Math.max(ymax, u); }
    const pad = (ymax - ymin) * 0.05; ymin -= pad; ymax += pad;
  }
  const box = belowLegend(ctx, { left: 56, top: 40, width: width - 70, height: height - 84 },
    names.map(stripUnit).concat(['best (dashed)', 'limits']), width);
  const unit = unitOf(names[0]);
  const { sx, sy } = axes(ctx, box, [0, horizon], [ymin, ymax], 'time [s]', 'action' + (unit ? ' [' + unit + ']' : ''));
  app.previewMap = { box, horizon, yRange: [ymin, ymax], sx, sy, dims,
    ix: (px) => (px - box.left) / box.width * horizon, iy: (py) => ymin + (box.top + box.height - py) / box.height * (ymax - ymin) };
  ctx.save(); ctx.beginPath(); ctx.rect(box.left, box.top, box.width, box.height); ctx.clip();
  ctx.setLineDash([3, 3]); ctx.strokeStyle = '#c83a3a'; ctx.lineWidth = 1;
  for (const b of [lo, hi]) { ctx.beginPath(); ctx.moveTo(sx(0), sy(b)); ctx.lineTo(sx(horizon), sy(b)); ctx.stroke(); }
  ctx.setLineDash([]);
  const colours = ['#2f6fdb', '#e07b1a', '#2e9a5a'];
  for (let d = 0; d < dims; d++) {
    if (best) {
      ctx.strokeStyle = colours[d % 3]; ctx.globalAlpha = 0.4; ctx.setLineDash([4, 3]); ctx.lineWidth = 1.5;
      ctx.beginPath(); times.forEach((t, i) => { const y = sy(best(t)[d]); i ? ctx.lineTo(sx(t), y) : ctx.moveTo(sx(t), y); }); ctx.stroke();
      ctx.setLineDash([]); ctx.globalAlpha = 1;
    }
    ctx.strokeStyle = colours[d % 3]; ctx.lineWidth = 2.5;
    ctx.beginPath(); times.forEach((t, i) => { const y = sy(policy(t)[d]); i ? ctx.lineTo(sx(t), y) : ctx.moveTo(sx(t), y); }); ctx.stroke();
  }
  if (app.drag && app.drag.target) {
    const { d, samples } = app.drag;
    ctx.strokeStyle = '#1d2430'; ctx.setLineDash([1, 3]); ctx.lineWidth = 1.5;
    ctx.beginPath(); samples.forEach((t, i) => { const y = sy(app.drag.target[i]); i ? ctx.lineTo(sx(t), y) : ctx.moveTo(sx(t), y); }); ctx.stroke();
    ctx.setLineDash([]);
    ctx.fillStyle = colours[d % 3];
    ctx.beginPath(); ctx.arc(sx(app.drag.t0), sy(app.drag.y), 5, 0, 2 * Math.PI); ctx.fill();
  }
  ctx.restore();
  const items = names.map((n, d) => ({ label: stripUnit(n), draw: (c, x, y) => { c.strokeStyle = colours[d % 3]; c.lineWidth = 2; c.beginPath(); c.moveTo(x - 7, y); c.lineTo(x + 7, y); c.stroke(); } }));
  items.push({ label: 'best (dashed)', draw: (c, x, y) => { c.strokeStyle = '#8a93a3'; c.setLineDash([4, 3]); c.beginPath(); c.moveTo(x - 7, y); c.lineTo(x + 7, y); c.stroke(); c.setLineDash([]); } });
  items.push({ label: 'limits', draw: (c, x, y) => { c.strokeStyle = '#c83a3a'; c.setLineDash([3, 3]); c.beginPath(); c.moveTo(x - 7, y); c.lineTo(x + 7, y); c.stroke(); c.setLineDash([]); } });
  legend(ctx, box.left, 10, items, width);
  if (app.session.scene_kind === 'panda') {
    // Planned path: the commanded velocity (clipped to the limits) integrated from the start.
    const start = env.scene.start;
    const p = [start[0], start[1]];
    const path = [p.slice()];
    for (let k = 0; k < env.max_steps; k++) {
      const u = policy(k * dt).map((v, dd) => Math.max(env.action_minimum[dd], Math.min(env.action_maximum[dd], v)));
      p[0] += u[0] * dt; p[1] += u[1] * dt; path.push(p.slice());
    }
    app.plannedPath = path;
  }
}

// A Cartesian path (ProMP via positions): x and y of the commanded path over time, and the
// path itself drawn in the scene (app.plannedPath).
function drawPathPreview(ctx, width, height, rep, theta, reference) {
  const env = app.session.environment;
  const start = env.scene.start;
  const samples = 200;
  const path = proMpPath(rep, theta, start, samples);
  const best = reference ? proMpPath(rep, reference, start, samples) : null;
  app.plannedPath = path;
  let ymin = Infinity, ymax = -Infinity;
  for (const p of path.concat(best || [])) for (const v of p) { ymin = Math.min(ymin, v); ymax = Math.max(ymax, v); }
  const pad = Math.max(0.02, (ymax - ymin) * 0.05); ymin -= pad; ymax += pad;
  const box = belowLegend(ctx, { left: 56, top: 40, width: width - 70, height: height - 84 }, ['x', 'y', 'best (dashed)'], width);
  const { sx, sy } = axes(ctx, box, [0, rep.duration], [ymin, ymax], 'time [s]', 'position [m]');
  const colours = ['#2f6fdb', '#e07b1a'];
  ctx.save(); ctx.beginPath(); ctx.rect(box.left, box.top, box.width, box.height); ctx.clip();
  for (let d = 0; d < 2; d++) {
    const line = (points, dashed) => {
      ctx.strokeStyle = colours[d]; ctx.lineWidth = dashed ? 1.5 : 2.5; ctx.globalAlpha = dashed ? 0.4 : 1; ctx.setLineDash(dashed ? [4, 3] : []);
      ctx.beginPath(); points.forEach((p, k) => { const x = sx(k / samples * rep.duration), y = sy(p[d]); k ? ctx.lineTo(x, y) : ctx.moveTo(x, y); }); ctx.stroke();
      ctx.setLineDash([]); ctx.globalAlpha = 1;
    };
    if (best) line(best, true);
    line(path, false);
  }
  ctx.restore();
  const items = ['x', 'y'].map((n, d) => ({ label: n, draw: (c, x, y) => { c.strokeStyle = colours[d]; c.lineWidth = 2; c.beginPath(); c.moveTo(x - 7, y); c.lineTo(x + 7, y); c.stroke(); } }));
  items.push({ label: 'best (dashed)', draw: (c, x, y) => { c.strokeStyle = '#8a93a3'; c.setLineDash([4, 3]); c.beginPath(); c.moveTo(x - 7, y); c.lineTo(x + 7, y); c.stroke(); c.setLineDash([]); } });
  legend(ctx, box.left, 10, items, width);
}

// Bounded least squares of one action component's weights onto a target curve: minimize
// sum_k (sum_i w_i phi_i(t_k) - target_k)^2 over lower_i <= w_i <= upper_i, by cyclic
// coordinate descent on the normal equations (a convex QP: it converges to the optimum).
function projectTimeBasis(rep, samples, target, lower, upper, start) {
  const n = rep.bases_per_dimension;
  const phi = phaseBasis(n, rep.width);
  const rows = samples.map((t) => phi(t / rep.duration));
  const A = Array.from({ length: n }, () => new Array(n).fill(0));
  const b = new Array(n).fill(0);
  rows.forEach((r, k) => { for (let i = 0; i < n; i++) { b[i] += r[i] * target[k]; for (let j = 0; j < n; j++) A[i][j] += r[i] * r[j]; } });
  const w = start.slice();
  for (let sweep = 0; sweep < 500; sweep++) {
    let change = 0;
    for (let i = 0; i < n; i++) {
      let r = b[i];
      for (let j = 0; j < n; j++) if (j !== i) r -= A[i][j] * w[j];
      const next = Math.max(lower[i], Math.min(upper[i], r / A[i][i]));
      change = Math.max(change, Math.abs(next - w[i]));
      w[i] = next;
    }
    if (change < 1e-13) break;
  }
  const gradient = b.map((bi, i) => A[i].reduce((a, Aij, j) => a + Aij * w[j], 0) - bi);
  const residual = rows.reduce((a, r, k) => a + (r.reduce((s, ri, i) => s + ri * w[i], 0) - target[k]) ** 2, 0);
  return { w, gradient, residual };
}
app.projectTimeBasis = projectTimeBasis;
function dragAllowed() {
  const q = app.status && app.status.query;
  return app.session && app.session.representation.kind === 'time_basis' && queryOpenHere() &&
    canMove(q.allowed) && !app.busy && !app.offline;
}
function startDrag(event) {
  if (!dragAllowed() || !app.previewMap) return;
  const rect = ui.preview.getBoundingClientRect();
  const px = event.clientX - rect.left, py = event.clientY - rect.top;
  const m = app.previewMap;
  const rep = app.session.representation;
  const t0 = m.ix(px);
  if (t0 < 0 || t0 >= rep.duration) return;
  const policy = timeBasisPolicy(rep, app.xUser, m.dims);
  const u = policy(t0);
  let d = 0;
  for (let j = 1; j < m.dims; j++) if (Math.abs(m.sy(u[j]) - py) < Math.abs(m.sy(u[d]) - py)) d = j;
  if (Math.abs(m.sy(u[d]) - py) > 24) return; // not on a curve
  event.preventDefault();
  ui.preview.setPointerCapture(event.pointerId);
  const samples = []; const count = 120;
  for (let k = 0; k < count; k++) samples.push((k + 0.5) * rep.duration / count);
  const base = samples.map((t) => policy(t)[d]);
  app.drag = { d, t0, y: u[d], y0: u[d], samples, base, target: null, startTheta: app.xUser.slice() };
  ui.preview.style.cursor = 'grabbing';
}
function moveDrag(event) {
  const drag = app.drag;
  if (!drag) return;
  const started = performance.now();
  const rect = ui.preview.getBoundingClientRect();
  const m = app.previewMap;
  drag.y = m.iy(event.clientY - rect.top);
  const delta = drag.y - drag.y0;
  const rep = app.session.representation;
  const { sigma } = timeBasisWindow(rep, 0);
  drag.target = drag.samples.map((t, k) => drag.base[k] + delta * Math.exp(-0.5 * ((t - drag.t0) / sigma) ** 2));
  const n = rep.bases_per_dimension;
  const params = app.session.parameters.slice(drag.d * n, drag.d * n + n);
  const start = drag.startTheta.slice(drag.d * n, drag.d * n + n);
  const fit = projectTimeBasis(rep, drag.samples, drag.target, params.map((p) => p.lower), params.map((p) => p.upper), start);
  fit.w.forEach((w, j) => {
    const i = drag.d * n + j;
    app.xUser[i] = w;
    if (Math.abs(w - drag.startTheta[i]) > 1e-12) app.dragged.add(i);
    app.invalid.delete(i);
    syncControl(i);
  });
  app.lastDrag = { d: drag.d, t0: drag.t0, delta, samples: drag.samples.slice(), target: drag.target.slice(),
    weights: fit.w.slice(), gradient: fit.gradient, residual: fit.residual, indices: params.map((_, j) => drag.d * n + j) };
  drawPreview();
  updateButtons();
  app.previewTimes.push(performance.now() - started);
}
function endDrag() {
  if (!app.drag) return;
  app.drag = null;
  ui.preview.style.cursor = '';
  drawPreview();
  if (app.dragged.size) {
    const prefer = app.status && app.status.query && canPrefer(app.status.query.allowed);
    setMessage(`Dragged: ${app.dragged.size} ${app.dragged.size === 1 ? 'parameter' : 'parameters'} changed (marked "dragged" in the table).${prefer ? ' Press "Prefer what I dragged" to keep the search near them.' : ''}`);
  }
}

function drawStateBasisPreview(ctx, width, height, rep, theta) {
  // Push direction over pole angle x pole angular velocity, cart at rest in the middle.
  const thetaMax = rep.scales[2];
  const omegaMax = rep.scales[3];
  // Short labels on a phone, so that the legend keeps to one row and the plot its height.
  const narrow = width < 460;
  const labels = narrow ? ['push right', 'push left (cart at 0 m)', 'rollout'] : ['push right', 'push left (cart at rest at 0 m)', 'the animated rollout'];
  const box = belowLegend(ctx, { left: 56, top: 40, width: width - 70, height: height - 84 }, labels, width);
  const xr = [-thetaMax * 180 / Math.PI, thetaMax * 180 / Math.PI], yr = [-omegaMax, omegaMax];
  const nx = 72, ny = 36;
  const cw = box.width / nx, ch = box.height / ny;
  for (let i = 0; i < nx; i++) {
    for (let j = 0; j < ny; j++) {
      const angle = (xr[0] + (i + 0.5) * (xr[1] - xr[0]) / nx) * Math.PI / 180;
      const omega = yr[1] - (j + 0.5) * (yr[1] - yr[0]) / ny;
      const g = stateBasisValue(rep, theta, [0, 0, angle, omega]);
      ctx.fillStyle = g > 0 ? '#cfe0fb' : '#fbe1c7';
      ctx.fillRect(box.left + i * cw, box.top + j * ch, cw + 0.5, ch + 0.5);
    }
  }
  const { sx, sy } = axes(ctx, box, xr, yr, narrow ? 'pole angle [deg] (+: right)' : 'pole angle [deg] (positive: leaning right)', narrow ? 'ang. vel. [rad/s]' : 'pole angular velocity [rad/s]');
  const shown = app.shown && app.shown.rollout;
  if (shown) {
    const states = [shown.trace.initial_state].concat(shown.trace.steps.map((s) => s.state));
    ctx.save();
    ctx.beginPath(); ctx.rect(box.left, box.top, box.width, box.height); ctx.clip();
    ctx.strokeStyle = 'rgba(29,36,48,0.7)'; ctx.lineWidth = 1.2;
    ctx.beginPath();
    states.forEach((s, i) => { const x = sx(s[2] * 180 / Math.PI), y = sy(s[3]); i ? ctx.lineTo(x, y) : ctx.moveTo(x, y); });
    ctx.stroke();
    ctx.restore();
  }
  legend(ctx, box.left, 10, [
    { label: labels[0], draw: (c, x, y) => { c.fillStyle = '#cfe0fb'; c.fillRect(x - 6, y - 6, 12, 12); } },
    { label: labels[1], draw: (c, x, y) => { c.fillStyle = '#fbe1c7'; c.fillRect(x - 6, y - 6, 12, 12); } },
    { label: labels[2], draw: (c, x, y) => { c.strokeStyle = '#1d2430'; c.beginPath(); c.moveTo(x - 7, y); c.lineTo(x + 7, y); c.stroke(); } },
  ], width);
}

// ---------- the learning curve ----------
function drawCurve() {
  const { ctx, width, height } = setupCanvas(ui.curve, 200);
  const rows = app.history;
  const budget = app.session ? app.session.episodes : 1;
  const box = belowLegend(ctx, { left: 64, top: 40, width: width - 84, height: height - 84 },
    ['best so far', 'initial design', 'optimizer (BO)', 'your edit'], width);
  let ymin = Infinity, ymax = -Infinity;
  for (const r of rows) { ymin = Math.min(ymin, r.y); ymax = Math.max(ymax, r.y); }
  if (!isFinite(ymin)) { ymin = 0; ymax = 1; }
  const pad = (ymax - ymin) * 0.06 || 1;
  const label = app.session ? app.session.return_label : 'return';
  const { sx, sy } = axes(ctx, box, [0, budget + 1], [ymin - pad, ymax + pad], 'episode', label.length > 40 ? 'return' : label);
  app.curveMap = { sx, sy, box };
  for (const r of rows) {
    if (r.source !== 'dm') continue;
    ctx.strokeStyle = 'rgba(224,123,26,0.35)'; ctx.lineWidth = 1;
    ctx.beginPath(); ctx.moveTo(sx(r.episode + 1), box.top); ctx.lineTo(sx(r.episode + 1), box.top + box.height); ctx.stroke();
  }
  ctx.strokeStyle = '#2e9a5a'; ctx.lineWidth = 2;
  ctx.beginPath();
  rows.forEach((r, i) => {
    const x = sx(r.episode + 1), y = sy(r.best_y);
    if (i === 0) ctx.moveTo(x, y); else { ctx.lineTo(x, sy(rows[i - 1].best_y)); ctx.lineTo(x, y); }
  });
  ctx.stroke();
  const shown = app.shown && app.shown.rollout.episode;
  for (const r of rows) {
    const x = sx(r.episode + 1), y = sy(r.y);
    if (r.source === 'dm') {
      ctx.fillStyle = '#e07b1a';
      ctx.beginPath(); ctx.moveTo(x, y - 6); ctx.lineTo(x + 6, y); ctx.lineTo(x, y + 6); ctx.lineTo(x - 6, y); ctx.closePath(); ctx.fill();
    } else {
      ctx.fillStyle = r.source === 'init' ? '#a3abb8' : '#2f6fdb';
      ctx.beginPath(); ctx.arc(x, y, 2.8, 0, 2 * Math.PI); ctx.fill();
    }
    if (r.episode === shown) { ctx.strokeStyle = '#1d2430'; ctx.lineWidth = 1.5; ctx.beginPath(); ctx.arc(x, y, 7, 0, 2 * Math.PI); ctx.stroke(); }
  }
  legend(ctx, box.left, 12, [
    { label: 'best so far', draw: (c, x, y) => { c.strokeStyle = '#2e9a5a'; c.lineWidth = 2; c.beginPath(); c.moveTo(x - 7, y); c.lineTo(x + 7, y); c.stroke(); } },
    { label: 'initial design', draw: (c, x, y) => { c.fillStyle = '#a3abb8'; c.beginPath(); c.arc(x, y, 3, 0, 7); c.fill(); } },
    { label: 'optimizer (BO)', draw: (c, x, y) => { c.fillStyle = '#2f6fdb'; c.beginPath(); c.arc(x, y, 3, 0, 7); c.fill(); } },
    { label: 'your edit', draw: (c, x, y) => { c.fillStyle = '#e07b1a'; c.beginPath(); c.moveTo(x, y - 5); c.lineTo(x + 5, y); c.lineTo(x, y + 5); c.lineTo(x - 5, y); c.fill(); } },
  ], width);
  const best = app.status && app.status.best;
  ui.curve.setAttribute('aria-label', `learning curve: ${rows.length} episodes` + (best ? `, best return ${fmt(best.y)} in episode ${best.episode + 1}` : '') +
    `, ${rows.filter((r) => r.source === 'dm').length} ${ranYours(true)}. The history table below lists every episode.`);
}
function curveClick(event) {
  if (!app.curveMap || !app.history.length) return;
  const rect = ui.curve.getBoundingClientRect();
  const px = event.clientX - rect.left, py = event.clientY - rect.top;
  let nearest = null, distance = Infinity;
  for (const r of app.history) {
    const dx = app.curveMap.sx(r.episode + 1) - px, dy = app.curveMap.sy(r.y) - py;
    const dist = Math.hypot(dx, dy);
    if (dist < distance) { distance = dist; nearest = r; }
  }
  if (nearest && distance <= 14) replayEpisode(nearest.episode);
}
function replayEpisode(episode) {
  const row = app.history[episode];
  if (!row) return;
  showEpisode(episode, `Episode ${episode + 1} (${sourceName(row)}): return ${fmt(row.y)}`);
}

// ---------- the history table ----------
function sourceName(row) {
  return row.source === 'dm' ? 'your edit' : row.source === 'init' ? 'initial design' : 'optimizer';
}
function bestBefore(episode) {
  let best = null; // tasks maximize their return
  for (const r of app.history) {
    if (r.episode >= episode) break;
    if (!best || r.y > best.y) best = r;
  }
  return best;
}
function answerText(row) {
  const f = row.feedback;
  if (!f) return '';
  if (f.kind === 'skip') return 'skipped';
  const parts = [f.kind];
  // With episodes in flight the query showed the best of those observed when it was answered.
  const before = bestBefore(row.asked_after ?? row.episode);
  if (f.x_user && before) {
    const moved = f.x_user.filter((v, i) => Math.abs(v - before.x[i]) > 1e-12).length;
    parts.push(`${moved} moved`);
  }
  if (f.preferred) parts.push(`${f.preferred.filter(Boolean).length} preferred`);
  return parts.join(', ');
}
function historyRow(row) {
  const tr = document.createElement('tr');
  tr.className = row.source;
  tr.dataset.episode = String(row.episode);
  tr.innerHTML = `<td class="num">${row.episode + 1}</td><td>${sourceName(row)}</td><td class="num">${fmt(row.y)}</td>` +
    `<td class="num">${fmt(row.best_y)}</td><td>${answerText(row)}</td><td><button type="button" class="small">Replay</button></td>`;
  const button = tr.querySelector('button');
  button.setAttribute('aria-label', `replay episode ${row.episode + 1}`);
  button.addEventListener('click', () => replayEpisode(row.episode));
  return tr;
}
function renderHistory() {
  const tbody = ui.history.querySelector('tbody');
  if (tbody.children.length > app.history.length) tbody.innerHTML = '';
  for (let i = tbody.children.length; i < app.history.length; i++) tbody.appendChild(historyRow(app.history[i]));
  markShownRow();
}
function markShownRow() {
  const shown = app.shown && app.shown.rollout.episode;
  for (const tr of ui.history.querySelectorAll('tbody tr')) tr.classList.toggle('shown', Number(tr.dataset.episode) === shown);
}

// ---------- the parameter controls ----------
function parseTyped(text) {
  let t = text.trim();
  if (/^[+-]?\d*,\d+$/.test(t)) t = t.replace(',', '.'); // a decimal comma, as many people type it
  if (!/^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$/.test(t)) return null;
  const v = Number(t);
  return Number.isFinite(v) ? v : null;
}
function buildControls() {
  const tbody = ui.parameters.querySelector('tbody');
  tbody.innerHTML = '';
  app.sliders = [];
  app.session.parameters.forEach((p, i) => {
    const tr = document.createElement('tr');
    const id = `p${i}`;
    const meaning = parameterMeaning(i);
    tr.innerHTML = `<td class="name"><label for="${id}-value"><span class="param">${p.name}</span><span class="what">${meaning}</span></label></td>` +
      `<td><input id="${id}-slider" type="range" min="${p.lower}" max="${p.upper}" step="${(p.upper - p.lower) / 1000}"></td>` +
      `<td><input id="${id}-value" class="value" type="text" inputmode="decimal" autocomplete="off" spellcheck="false" aria-describedby="message"></td>` +
      `<td class="best"></td><td class="check"><input id="${id}-preferred" type="checkbox"></td>`;
    const [slider, number, box] = tr.querySelectorAll('input');
    slider.setAttribute('aria-label', `${p.name}: ${meaning}`);
    box.setAttribute('aria-label', `prefer ${p.name} (${meaning})`);
    slider.addEventListener('input', () => setValue(i, slider.valueAsNumber, 'slider'));
    number.addEventListener('input', () => typed(i));
    number.addEventListener('change', () => typed(i, true));
    box.addEventListener('change', () => { app.preferred[i] = box.checked; tr.classList.toggle('preferred', box.checked); });
    tbody.appendChild(tr);
    app.sliders.push({ tr, slider, number, box, best: tr.querySelector('td.best'), p });
  });
}
function typed(i, committed) {
  const c = app.sliders[i];
  const text = c.number.value;
  const v = parseTyped(text);
  const p = c.p;
  let problem = null;
  if (v === null) problem = `${p.name}: "${text}" is not a number; type a value such as ${formatTick((p.lower + p.upper) / 2)}`;
  else if (v < p.lower || v > p.upper) problem = `${p.name}: ${formatTick(v)} is outside its bounds [${formatTick(p.lower)}, ${formatTick(p.upper)}]; type a value within them or move the slider`;
  if (problem) app.invalid.set(i, problem); else app.invalid.delete(i);
  c.number.setAttribute('aria-invalid', problem ? 'true' : 'false');
  c.tr.classList.toggle('invalid', !!problem);
  if (!problem) {
    setValue(i, v, 'number');
    if (committed) c.number.value = String(v);
  }
  showInvalid();
  updateButtons();
}
function showInvalid() {
  if (app.invalid.size) {
    setMessage([...app.invalid.values()][0] + (app.invalid.size > 1 ? ` (and ${app.invalid.size - 1} more)` : ''), true);
    ui.message.dataset.kind = 'typed';
  } else if (ui.message.dataset.kind === 'typed') {
    setMessage('');
  }
}
function syncControl(i) {
  const c = app.sliders[i];
  const value = app.xUser[i];
  c.number.value = formatValue(value);
  c.number.setAttribute('aria-invalid', 'false');
  c.tr.classList.remove('invalid');
  c.slider.value = String(value);
  c.slider.setAttribute('aria-valuetext', `${formatValue(value)} (bounds ${formatTick(c.p.lower)} to ${formatTick(c.p.upper)})`);
  c.tr.classList.toggle('moved', Math.abs(value - app.xBest[i]) > 1e-12);
  c.tr.classList.toggle('touched', app.dragged.has(i));
}
function formatValue(v) { return Math.abs(v) >= 1000 ? v.toFixed(1) : v.toFixed(3); }
function setValue(i, value, from) {
  const started = performance.now();
  app.xUser[i] = value;
  const c = app.sliders[i];
  if (from !== 'number') {
    // The slider fixes what the field said: the field shows the value, valid again.
    app.invalid.delete(i);
    c.number.value = formatValue(value);
    c.number.setAttribute('aria-invalid', 'false');
    c.tr.classList.remove('invalid');
    showInvalid();
  }
  if (from !== 'slider') c.slider.value = String(value);
  c.slider.setAttribute('aria-valuetext', `${formatValue(value)} (bounds ${formatTick(c.p.lower)} to ${formatTick(c.p.upper)})`);
  c.tr.classList.toggle('moved', Math.abs(value - app.xBest[i]) > 1e-12);
  drawPreview();
  updateButtons();
  app.previewTimes.push(performance.now() - started);
}
// What an answer of this session is called: an edit where values can move, marks otherwise.
function ranYours(plural) {
  const move = app.session && canMove(app.session.allowed);
  return move ? (plural ? 'ran your edits' : 'ran your edit') : 'ran with your marks';
}
function canMove(allowed) { return allowed.includes('shaping') || allowed.includes('mixture'); }
function canPrefer(allowed) { return allowed.includes('preference') || allowed.includes('mixture'); }
function loadQuery(query) {
  // An unsent edit of an earlier query that another tab answered is kept as a draft.
  app.queryEpisode = query.episode;
  app.answeredHere = null;
  app.xBest = query.x_best.slice();
  app.xUser = query.x_best.slice();
  app.preferred = query.x_best.map(() => false);
  app.invalid.clear();
  app.dragged.clear();
  app.sliders.forEach((c, i) => {
    c.best.textContent = formatValue(query.x_best[i]);
    c.box.checked = false;
    c.tr.classList.remove('moved', 'preferred', 'touched');
    syncControl(i);
  });
  setControlsEnabled(true);
  const d = app.draft;
  // (The same query shown again, say after a status that briefly said otherwise, needs no look.)
  app.review = app.replacedElsewhere && query.episode !== app.lastShown ? query.episode : null;
  app.replacedElsewhere = false;
  const was = d ? d.episode : app.lastShown;
  const look = app.review !== null ? ` This is the query of episode ${query.episode + 1}: look at it, then press "Answer this new query"${d ? ' or restore your draft' : ''}.` : '';
  if (d) setMessage(`The query of episode ${d.episode + 1} was answered in another tab. Your unsent edit of it (${moved(d)}, ${d.prefers} preferred) was not applied; it is kept: "Restore my draft" brings it back here.${look}`);
  else if (app.review !== null) setMessage(`The query of episode ${was + 1} was answered in another tab.${look}`);
  else setMessage('');
  renderResult();
  drawPreview();
  ui.restore.hidden = !d;
  ui.review.hidden = app.review === null;
  const from = query.best_episode != null ? ` (episode ${query.best_episode + 1})` : '';
  if (query.best_episode == null) return;
  // Let the rollout of the DM's own edit play to its end before the new best replaces it.
  const wait = Math.max(0, (app.holdUntil || 0) - performance.now());
  setTimeout(() => {
    if (app.queryEpisode === query.episode) showEpisode(query.best_episode, `Current best policy${from}: return ${fmt(query.best_return)}`);
  }, wait);
}
function setControlsEnabled(enabled) {
  const q = app.status && app.status.query;
  const allowed = (q && q.allowed) || [];
  const move = enabled && canMove(allowed), prefer = enabled && canPrefer(allowed);
  (app.sliders || []).forEach((c) => { c.slider.disabled = !move; c.number.disabled = !move; c.box.disabled = !prefer; });
  ui.preview.classList.toggle('draggable', move && app.session.representation.kind === 'time_basis');
}
function moved(draft) { return `${draft.moved} ${draft.moved === 1 ? 'value' : 'values'} moved`; }
function reviewed() {
  app.review = null;
  ui.review.hidden = true;
  setMessage('');
  updateButtons();
  ui.evaluate.focus();
}
function draftOf() {
  if (app.xUser == null || app.xBest == null) return null;
  const moved = app.xUser.filter((v, i) => Math.abs(v - app.xBest[i]) > 1e-12).length;
  const preferred = app.preferred.filter(Boolean).length;
  if (!moved && !preferred) return null;
  return { episode: app.queryEpisode, xUser: app.xUser.slice(), preferred: app.preferred.slice(), moved, prefers: preferred };
}
function restoreDraft() {
  const draft = app.draft;
  if (!draft || app.queryEpisode === null) return;
  const allowed = app.status.query.allowed;
  if (canMove(allowed)) draft.xUser.forEach((v, i) => { const p = app.session.parameters[i]; app.xUser[i] = Math.max(p.lower, Math.min(p.upper, v)); syncControl(i); });
  if (canPrefer(allowed)) draft.preferred.forEach((v, i) => { app.preferred[i] = v; app.sliders[i].box.checked = v; app.sliders[i].tr.classList.toggle('preferred', v); });
  app.draft = null;
  app.review = null;
  ui.restore.hidden = true;
  ui.review.hidden = true;
  setMessage(`Your draft from episode ${draft.episode + 1} is restored: check it against the new best policy before you evaluate it.`);
  drawPreview();
  updateButtons();
}
// Whether the query this tab shows is still open and this tab has not answered it yet.
function queryOpenHere() {
  const q = app.status && app.status.query;
  return !!(app.status && app.status.phase === 'waiting' && q && q.episode === app.queryEpisode && app.answeredHere !== q.episode);
}
function updateButtons() {
  const q = app.status && app.status.query;
  const waiting = queryOpenHere();
  const live = waiting && !app.busy && !app.offline && app.review !== app.queryEpisode;
  ui.evaluate.disabled = !live || app.invalid.size > 0;
  ui.skip.disabled = !live;
  ui.reset.disabled = !live;
  const prefer = live && canPrefer(q.allowed) && app.dragged.size > 0;
  ui.preferDragged.hidden = !(app.session && app.session.representation.kind === 'time_basis' && waiting && canPrefer(q.allowed));
  ui.preferDragged.disabled = !prefer;
}
function preferDragged() {
  for (const i of app.dragged) { app.preferred[i] = true; app.sliders[i].box.checked = true; app.sliders[i].tr.classList.add('preferred'); }
  setMessage(`${app.dragged.size} dragged parameters are now preferred.`);
}
function feedback() {
  const allowed = app.status.query.allowed;
  if (allowed.includes('mixture')) return { kind: 'mixture', x_user: app.xUser.slice(), preferred: app.preferred.slice() };
  if (allowed.includes('shaping')) return { kind: 'shaping', x_user: app.xUser.slice() };
  return { kind: 'preference', preferred: app.preferred.slice() };
}
async function submit(answer) {
  const episode = app.queryEpisode;
  // The edit as sent: if the answer is refused, this is the draft (the controls may belong to
  // the next query by then).
  const sent = answer.kind === 'skip' ? null : draftOf();
  const compare = app.status.query && app.status.query.best_episode; // the best shown with the query
  app.busy = true; updateButtons(); setControlsEnabled(false);
  if (answer.kind !== 'skip') app.holdUntil = performance.now() + 3000; // see loadQuery
  setMessage(answer.kind === 'skip' ? 'Skipping…' : 'Running your edit…');
  const started = performance.now();
  try {
    const outcome = await api('api/answer', {
      method: 'POST', headers: { 'Content-Type': 'application/json' },
      body: JSON.stringify({ episode, feedback: answer }),
    });
    const roundtrip = performance.now() - started;
    const timings = performance.getEntriesByType('resource').filter((e) => e.name.endsWith('/api/answer'));
    const network = timings.length ? timings[timings.length - 1].responseEnd - timings[timings.length - 1].startTime : null;
    app.lastAnswer = { roundtrip_ms: roundtrip, network_ms: network, server_ms: outcome.server_ms, evaluation_ms: outcome.evaluation_ms };
    app.answeredHere = episode;
    if (outcome.skipped) {
      app.outcome = { episode, skipped: true };
      setMessage('');
    } else if (!outcome.row) {
      // Several episodes in flight: the answer is saved, its episode runs beside the others
      // (its row may already have come on the event stream).
      const back = app.history.find((r) => r.ticket === episode);
      app.outcome = back ? { episode: back.episode, skipped: false, y: back.y, best: Math.max(back.y, back.best_y) } : { episode, skipped: false, running: true };
      setMessage('');
    } else {
      const row = outcome.row;
      app.outcome = { episode: row.episode, skipped: false, y: row.y, best: Math.max(row.y, row.best_y) };
      setMessage('');
      app.holdUntil = performance.now() + 3000;
      showEpisode(row.episode, `Your edit (episode ${row.episode + 1}): return ${fmt(row.y)}`, compare).then(() => {
        if (app.shown) app.holdUntil = performance.now() + app.shown.rollout.trace.steps.length * app.shown.rollout.trace.control_period * 1000 / app.player.speed + 1500;
      });
    }
    renderResult();
    ui.result.focus();
  } catch (error) {
    if (error.status === 409) {
      app.draft = sent;
      app.answeredHere = null;
      setMessage(`Not applied: the query of episode ${episode + 1} is no longer open (it was answered in another tab, or the session moved on).${sent ? ' Your edit is kept as a draft: "Restore my draft" brings it back at the open query.' : ''}`, true);
      // A query that is open now came after the one answered elsewhere: it waits for a look.
      if (app.queryEpisode !== null && app.queryEpisode !== episode) { app.review = app.queryEpisode; ui.review.hidden = false; }
      else app.replacedElsewhere = true;
      ui.restore.hidden = !(sent && app.queryEpisode !== null && app.queryEpisode !== episode);
      resync().catch(() => {});
    } else if (error.status === 0) {
      setMessage('Not sent: the server cannot be reached. Your edit is kept; the page reconnects by itself, then press the button again.', true);
    } else {
      setMessage('Rejected: ' + error.message, true);
    }
    ui.message.dataset.kind = 'answer';
  } finally {
    app.busy = false;
    if (queryOpenHere()) setControlsEnabled(!app.offline);
    updateButtons();
  }
}
function renderResult() {
  const o = app.outcome;
  if (!o) { ui.result.hidden = true; return; }
  const phase = app.status ? app.status.phase : 'running';
  let next;
  if (phase === 'finished') next = 'The session is finished.';
  else if (phase === 'waiting' && app.status.query.episode !== o.episode) next = `The optimizer asks you again now (episode ${app.status.query.episode + 1}).`;
  else if (phase === 'failed') next = 'The session stopped on an error.';
  else next = `The optimizer continues on its own and asks you again ${describeMetric(app.session.metric)}.`;
  ui.result.hidden = false;
  ui.result.classList.toggle('skipped', o.skipped);
  ui.result.innerHTML = o.skipped
    ? `<b>You skipped the query of episode ${o.episode + 1}</b>: the optimizer ran that episode on its own. ${next}`
    : o.running
      ? `<b>Episode ${o.episode + 1} runs ${canMove(app.session.allowed) ? 'your edit' : 'with your marks'}</b> beside the other episodes in flight; its return appears in the table when it comes back. ${next}`
      : `<b>Episode ${o.episode + 1} ${ranYours(false)}: return ${fmt(o.y)}</b> (best so far ${fmt(o.best)}). ${next}`;
}
function setMessage(text, isError) {
  ui.message.textContent = text;
  ui.message.classList.toggle('error', !!isError);
  ui.message.dataset.kind = '';
}
function fmt(v) { return Math.abs(v) >= 100 ? v.toFixed(0) : v.toFixed(2); }

// ---------- status ----------
function exportLink(format) { return withToken(`api/export?format=${format}`); }
function applyStatus(status) {
  app.status = status;
  const s = app.session;
  const pill = ui.status;
  pill.className = 'pill ' + (status.phase === 'starting' ? 'running' : status.phase);
  ui.counter.textContent = `${status.completed} of ${status.budget} episodes done · ${status.interactions} ${ranYours(true)}` +
    (status.best ? ` · best return ${fmt(status.best.y)}` : '') +
    (status.in_flight && status.in_flight.length ? ` · in flight: episode${status.in_flight.length > 1 ? 's' : ''} ${status.in_flight.map((f) => f.episode + 1).join(', ')}` +
      (status.phase === 'waiting' ? ' (their returns are recorded after your answer)' : '') : '');
  ui.instructions.classList.toggle('waiting', status.phase === 'waiting');
  const metric = describeMetric(s.metric);
  // A query this tab had open closed without this tab's answer: another tab answered it.
  if (app.queryEpisode !== null && !(status.phase === 'waiting' && status.query.episode === app.queryEpisode) && app.answeredHere !== app.queryEpisode && !app.busy) {
    const draft = draftOf();
    if (draft) {
      app.draft = draft;
      setMessage(`The query of episode ${app.queryEpisode + 1} was answered in another tab. Your unsent edit (${moved(draft)}, ${draft.prefers} preferred) was not applied; it is kept, and "Restore my draft" brings it back at the next query.`, true);
    } else {
      setMessage(`The query of episode ${app.queryEpisode + 1} was answered in another tab.`);
    }
    app.lastShown = app.queryEpisode;
    app.replacedElsewhere = true;
    app.queryEpisode = null;
    setControlsEnabled(false);
  } else if (app.queryEpisode !== null && status.phase !== 'waiting') {
    app.queryEpisode = null;
    setControlsEnabled(false);
  }
  if (status.phase === 'running' || status.phase === 'starting') {
    const what = status.source === 'dm' ? 'running your edit' : status.source === 'init' ? 'trying an initial-design policy' : status.x ? 'trying a policy it chose' : 'choosing the next policy';
    pill.textContent = `Optimizer running · episode ${status.episode + 1} (${what})`;
    ui.instructions.textContent = `The optimizer is running episodes on its own and will ask you ${metric}. Until then you can watch the learning curve and replay any episode; this page updates by itself.`;
  } else if (status.phase === 'waiting') {
    pill.textContent = `Waiting for you · episode ${status.query.episode + 1}`;
    ui.instructions.innerHTML = instructionsFor(status.query.allowed);
    if (status.query.episode !== app.queryEpisode) loadQuery(status.query);
  } else if (status.phase === 'finished') {
    if (app.finishedShown !== true && status.best) {
      // The session's result, once the rollout playing now (the DM's last edit) has ended.
      app.finishedShown = true;
      const best = status.best;
      const wait = Math.max(0, (app.holdUntil || 0) - performance.now());
      setTimeout(() => showEpisode(best.episode, `Best policy of the session (episode ${best.episode + 1}): return ${fmt(best.y)}`), wait);
    }
    pill.textContent = 'Finished';
    ui.instructions.innerHTML = `The session is finished: all ${status.budget} episodes ran. Download its log as <a href="${exportLink('csv')}" download="ibo-session.csv">CSV</a> or <a href="${exportLink('json')}" download="ibo-session.json">JSON</a>, or replay any episode below.`;
    setControlsEnabled(false);
  } else if (status.phase === 'failed') {
    pill.textContent = 'Stopped on an error';
    ui.instructions.textContent = status.message;
    setControlsEnabled(false);
  }
  if (app.offline) { pill.className = 'pill offline'; pill.textContent = 'Connection lost · reconnecting…'; }
  renderResult();
  updateButtons();
  scheduleRedraw();
  if (!app.shown && status.best && status.phase !== 'waiting') showEpisode(status.best.episode, `Best policy so far (episode ${status.best.episode + 1}): return ${fmt(status.best.y)}`);
}
// A burst of episode events (the optimizer runs several episodes after an answer) redraws the
// curve and the table once per frame, not once per event.
function scheduleRedraw() {
  if (app.redrawPending) return;
  app.redrawPending = true;
  requestAnimationFrame(() => { app.redrawPending = false; renderHistory(); drawCurve(); });
}
function describeMetric(metric) {
  if (metric.kind === 'regular') return `every ${metric.every} episodes`;
  if (metric.kind === 'random') return `at random (in about ${Math.round((1 - metric.epsilon) * 100)} % of the episodes)`;
  if (metric.kind === 'improvement') return 'when the best return stops improving';
  return 'from time to time';
}
function instructionsFor(allowed) {
  const move = canMove(allowed), prefer = canPrefer(allowed);
  const drag = app.session.representation.kind === 'time_basis';
  const parts = ['<b>Your turn.</b> Shown is the best policy the optimizer has found so far.'];
  if (move) parts.push(drag ? 'Change it by dragging a curve of the preview, or with the sliders and fields (the preview redraws at once).' : 'Change it with the sliders or by typing values (the preview redraws at once).');
  if (prefer) parts.push('Tick <i>preferred</i> on parameters whose value looks right: the optimizer will then search close to those values and explore the others.');
  parts.push(move ? 'Press <b>Evaluate my edit</b> to run one episode with it, or <b>Skip</b> to let the optimizer go on alone.' : 'Press <b>Evaluate my edit</b> to send your marks, or <b>Skip</b>.');
  return parts.join(' ');
}
function setModeTexts() {
  const allowed = app.session.allowed;
  const move = canMove(allowed), prefer = canPrefer(allowed);
  ui.editTitle.textContent = move ? 'Your edit of the best policy' : 'Mark what looks right in the best policy';
  ui.valueHeader.textContent = move ? (app.session.representation.kind === 'time_basis' ? 'value (slider, field, or drag the curve)' : 'value (slider or field)') : 'value (fixed in preference mode)';
  ui.preferredHeader.textContent = prefer ? 'preferred' : 'preferred (not in shaping mode)';
  ui.evaluate.textContent = move ? 'Evaluate my edit' : 'Send my marks';
  ui.editHint.textContent = move
    ? 'One row per policy parameter, labelled by what it does. The values start at the best policy\'s (column "best").'
    : 'One row per policy parameter, labelled by what it does. In preference mode the values stay the best policy\'s; you mark the ones that look right.';
}

// ---------- connection ----------
function setOffline(offline) {
  if (app.offline === offline) return;
  app.offline = offline;
  ui.connection.hidden = !offline;
  ui.connection.textContent = offline ? 'The server cannot be reached. Your edit is kept here; the page reconnects by itself and the buttons come back when it has.' : '';
  if (offline) setControlsEnabled(false);
  else if (queryOpenHere()) setControlsEnabled(true);
  if (app.status) applyStatus(app.status);
}
async function resync() {
  const state = await api('api/state');
  if (state.history.length < app.history.length) ui.history.querySelector('tbody').innerHTML = '';
  app.history = state.history;
  applyStatus(state.status);
}
function connect() {
  const events = new EventSource(withToken('api/events'));
  events.addEventListener('state', (e) => {
    const d = JSON.parse(e.data);
    if (d.history.length < app.history.length) ui.history.querySelector('tbody').innerHTML = '';
    app.history = d.history;
    app.offline && setOffline(false);
    applyStatus(d.status);
  });
  events.addEventListener('status', (e) => applyStatus(JSON.parse(e.data).status));
  events.addEventListener('episode', (e) => {
    const d = JSON.parse(e.data);
    if (d.row.episode === app.history.length) app.history.push(d.row);
    else if (d.row.episode > app.history.length) { resync(); return; }
    // The episode of an answer acknowledged while episodes were in flight came back.
    if (app.outcome && app.outcome.running && d.row.ticket === app.outcome.episode) {
      app.outcome = { episode: d.row.episode, skipped: false, y: d.row.y, best: Math.max(d.row.y, d.row.best_y) };
    }
    applyStatus(d.status);
  });
  events.addEventListener('resync', () => resync());
  events.onerror = () => setOffline(true);
}
async function main() {
  for (const id of ['status', 'counter', 'instructions', 'scene', 'preview', 'curve', 'parameters', 'evaluate', 'skip', 'reset', 'message', 'result', 'play', 'scrub', 'speed', 'history', 'connection', 'restore', 'review']) ui[id] = document.getElementById(id);
  ui.sceneTitle = document.getElementById('scene-title');
  ui.sceneTime = document.getElementById('scene-time');
  ui.preferDragged = document.getElementById('prefer-dragged');
  ui.editTitle = document.getElementById('edit-title');
  ui.editHint = document.getElementById('edit-hint');
  ui.valueHeader = document.getElementById('value-header');
  ui.preferredHeader = document.getElementById('preferred-header');
  for (const [id, format] of [['download-csv', 'csv'], ['download-json', 'json']]) document.getElementById(id).href = exportLink(format);
  try {
    app.session = await api('api/session');
  } catch (error) {
    document.getElementById('instructions').textContent = 'Could not load the session: ' + error.message + '.';
    ui.status.textContent = error.status === 401 ? 'access token needed' : 'not connected';
    ui.status.className = 'pill failed';
    return;
  }
  const s = app.session;
  const names = { cartpole: 'CartPole', reacher: 'Reacher', panda: 'Panda reach', 'cartpole-halton': 'CartPole (Halton basis)', 'reacher-near': 'Reacher (near target)', 'panda-cartesian': 'Panda reach (Cartesian path)' };
  document.getElementById('task-line').textContent = `${names[s.env] || s.env} · ${s.parameters.length} policy parameters · ${s.mode} mode · ${s.episodes} episodes`;
  document.getElementById('session-file').textContent = s.session_file;
  document.getElementById('task-description').textContent = s.description;
  const facts = document.getElementById('task-facts');
  const env = s.environment;
  const items = [
    `${env.max_steps} steps of ${env.control_period} s at most per episode.`,
    `Actions: ${env.action_names.map((n, d) => `${n} in [${formatTick(env.action_minimum[d])}, ${formatTick(env.action_maximum[d])}]`).join('; ')} (values outside are clipped).`,
    `Return: ${s.return_label}.`,
    `The optimizer asks you ${describeMetric(s.metric)}, after ${s.initial_points} initial-design episodes.`,
  ];
  for (const text of items) { const li = document.createElement('li'); li.textContent = text; facts.appendChild(li); }
  const hints = {
    time_basis: `Action over time computed from the parameters: each parameter weights one Gaussian bump in time (${s.representation.bases_per_dimension} per action). Solid: your edit; dashed: the best policy. Drag a solid curve up or down to reshape it around that time; the parameters follow (least squares within their bounds).`,
    state_basis: 'Which way the policy pushes the cart for each pole angle and angular velocity. Each parameter is the vote of one region of the state space for pushing right (positive) or left (negative). Redrawn as you move a slider.',
  };
  document.getElementById('preview-hint').textContent = hints[s.representation.kind] || '';
  ui.preview.setAttribute('aria-label', s.representation.kind === 'time_basis' ? 'the actions of your edit over time (solid) and of the best policy (dashed); the table lists the same parameters' : 'the push direction of your edit over pole angle and angular velocity; the table lists the same parameters');
  setModeTexts();
  buildControls();
  setControlsEnabled(false);
  ui.evaluate.addEventListener('click', () => submit(feedback()));
  ui.skip.addEventListener('click', () => submit({ kind: 'skip' }));
  ui.reset.addEventListener('click', () => { if (app.status.query) { const q = app.status.query; app.queryEpisode = null; loadQuery(q); updateButtons(); } });
  ui.preferDragged.addEventListener('click', preferDragged);
  ui.restore.addEventListener('click', restoreDraft);
  ui.review.addEventListener('click', reviewed);
  ui.play.addEventListener('click', () => (app.player.playing ? pause() : play()));
  ui.scrub.addEventListener('input', () => { if (!app.shown) return; pause(); app.player.k = Number(ui.scrub.value); drawScene(app.shown.rollout, app.player.k); });
  ui.speed.addEventListener('change', () => { app.player.speed = Number(ui.speed.value); });
  ui.preview.addEventListener('pointerdown', startDrag);
  ui.preview.addEventListener('pointermove', moveDrag);
  ui.preview.addEventListener('pointerup', endDrag);
  ui.preview.addEventListener('pointercancel', endDrag);
  ui.curve.addEventListener('click', curveClick);
  window.addEventListener('resize', () => { drawCurve(); drawPreview(); if (app.shown) drawScene(app.shown.rollout, app.player.k); });
  await resync();
  connect();
}
app.applyStatus = applyStatus; // the browser test renders a running state with it
main().catch((error) => {
  document.getElementById('instructions').textContent = 'Could not load the session: ' + error.message;
});
