// The decision maker's page of `ibo serve`. Plain JS, no build step. It reads the session
// (GET api/session), follows the state (GET api/state, then server-sent events on api/events),
// animates rollouts (GET api/episodes/{n}/rollout) and answers queries (POST api/answer).
// The policy preview is computed here from the representation's parameters, so that a slider
// move redraws without a server round trip. Episodes are 0-based in the API, 1-based on screen.
'use strict';

const token = new URLSearchParams(location.search).get('token');
const ui = {};
const app = {
  session: null,
  history: [],
  status: null,
  queryEpisode: null, // episode of the query the controls were built for
  xBest: null,
  xUser: null,
  preferred: null,
  shown: null, // {rollout, caption}
  animation: { start: 0, frame: null },
  previewTimes: [], // ms per slider-driven preview redraw
  lastAnswer: null,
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
  const response = await fetch(path, Object.assign({}, options, { headers }));
  let body = null;
  try { body = await response.json(); } catch (e) { body = null; }
  if (!response.ok) {
    const message = body && body.error ? body.error : response.status + ' ' + response.statusText;
    const error = new Error(message);
    error.status = response.status;
    throw error;
  }
  return body;
}

// ---------- representation models (the same formulas as crates/ibo-envs) ----------
// Normalized Gaussian bases over a phase s in [0, 1] (representation/basis.rs).
function phaseBasis(n, width) {
  const centres = n === 1 ? [0.5] : Array.from({ length: n }, (_, i) => i / (n - 1));
  const sigma = width * (n === 1 ? 1 : 1 / (n - 1));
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
  return null;
}
app.policyAction = policyAction;

// ---------- canvas helpers ----------
function setupCanvas(canvas) {
  const ratio = window.devicePixelRatio || 1;
  const width = canvas.clientWidth || canvas.width;
  const height = Math.round(width * (canvas.height / canvas.width));
  if (canvas.dataset.w !== String(width * ratio)) {
    canvas.dataset.baseHeight = canvas.dataset.baseHeight || canvas.height;
    canvas.width = width * ratio;
    canvas.height = height * ratio;
    canvas.dataset.w = String(width * ratio);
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
  ctx.fillStyle = '#5d6778';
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
function legend(ctx, x, y, items) {
  ctx.font = '12px system-ui, sans-serif';
  ctx.textAlign = 'left';
  ctx.textBaseline = 'middle';
  for (const item of items) {
    item.draw(ctx, x + 8, y);
    ctx.fillStyle = '#1d2430';
    ctx.fillText(item.label, x + 20, y);
    x += 28 + ctx.measureText(item.label).width;
  }
}

// ---------- the scene (animation of a rollout) ----------
function drawScene(rollout, stepIndex) {
  const { ctx, width, height } = setupCanvas(ui.scene);
  if (!rollout) {
    ctx.fillStyle = '#5d6778';
    ctx.font = '14px system-ui, sans-serif';
    ctx.textAlign = 'center';
    ctx.fillText('The animation appears after the first episodes.', width / 2, height / 2);
    return;
  }
  const trace = rollout.trace;
  const steps = trace.steps;
  const k = Math.max(0, Math.min(stepIndex, steps.length));
  const state = k === 0 ? trace.initial_state : steps[k - 1].state;
  const env = app.session.env;
  if (env === 'cartpole') drawCartpole(ctx, width, height, trace, state);
  else if (env === 'reacher') drawReacher(ctx, width, height, trace, state, k);
  else if (env === 'panda') drawPanda(ctx, width, height, trace, k);
  const t = k * trace.control_period;
  const total = steps.length * trace.control_period;
  const reward = steps.slice(0, k).reduce((a, s) => a + s.reward, 0);
  ui.sceneTime.textContent = `t = ${t.toFixed(2)} s of ${total.toFixed(2)} s · step ${k} of ${steps.length} · return so far ${reward.toFixed(1)}` + (k === steps.length && trace.terminated ? ' · episode ended' : '');
}
function drawCartpole(ctx, width, height, trace, state) {
  const scene = trace.scene;
  const xMax = scene.x_threshold;
  const margin = 30;
  const scale = (width - 2 * margin) / (2 * xMax + 0.6);
  const cx = (x) => width / 2 + x * scale;
  const ground = height - 60;
  ctx.strokeStyle = '#8a93a3'; ctx.lineWidth = 2;
  ctx.beginPath(); ctx.moveTo(cx(-xMax - 0.3), ground); ctx.lineTo(cx(xMax + 0.3), ground); ctx.stroke();
  ctx.fillStyle = '#5d6778'; ctx.font = '11px system-ui, sans-serif'; ctx.textAlign = 'center'; ctx.textBaseline = 'top';
  for (let x = -2; x <= 2; x += 1) {
    ctx.beginPath(); ctx.moveTo(cx(x), ground); ctx.lineTo(cx(x), ground + 5); ctx.stroke();
    ctx.fillText(x + ' m', cx(x), ground + 7);
  }
  ctx.fillStyle = '#c83a3a';
  for (const x of [-xMax, xMax]) ctx.fillRect(cx(x) - 1.5, ground - 30, 3, 30);
  ctx.fillStyle = '#5d6778';
  ctx.fillText('cart position [m]; red marks: the episode ends if the cart passes ±' + xMax + ' m or the pole tilts past ±12°', width / 2, ground + 24);
  const [x, , theta] = state;
  const cartW = 0.5 * scale, cartH = 0.28 * scale;
  ctx.fillStyle = '#2f6fdb';
  ctx.fillRect(cx(x) - cartW / 2, ground - cartH - 6, cartW, cartH);
  ctx.fillStyle = '#1d2430';
  for (const dx of [-cartW / 3, cartW / 3]) { ctx.beginPath(); ctx.arc(cx(x) + dx, ground - 5, 5, 0, 2 * Math.PI); ctx.fill(); }
  const pivot = [cx(x), ground - cartH - 6];
  const length = 2 * scene.pole_half_length * scale;
  ctx.strokeStyle = '#e07b1a'; ctx.lineWidth = 8; ctx.lineCap = 'round';
  ctx.beginPath(); ctx.moveTo(pivot[0], pivot[1]);
  ctx.lineTo(pivot[0] + length * Math.sin(theta), pivot[1] - length * Math.cos(theta)); ctx.stroke();
  ctx.lineCap = 'butt';
  ctx.fillStyle = '#1d2430';
  ctx.textAlign = 'left'; ctx.textBaseline = 'top'; ctx.font = '12px system-ui, sans-serif';
  ctx.fillText(`pole angle ${(theta * 180 / Math.PI).toFixed(1)}°, cart at ${x.toFixed(2)} m`, 8, 8);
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
function drawReacher(ctx, width, height, trace, state, k) {
  const s = trace.scene;
  const reach = s.arm_length + s.hand_length + 0.02;
  const { px, py, scale } = worldBox(width, height, [-reach, reach], [-reach, reach]);
  ctx.strokeStyle = '#d9dee7'; ctx.lineWidth = 1;
  ctx.beginPath(); ctx.arc(px(0), py(0), (s.arm_length + s.hand_length) * scale, 0, 2 * Math.PI); ctx.stroke();
  ctx.fillStyle = 'rgba(46,154,90,0.25)'; ctx.strokeStyle = '#2e9a5a'; ctx.lineWidth = 2;
  ctx.beginPath(); ctx.arc(px(s.target[0]), py(s.target[1]), Math.max(3, s.target_radius * scale), 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
  const path = [trace.initial_effector].concat(trace.steps.slice(0, k).map((st) => st.effector));
  ctx.strokeStyle = 'rgba(47,111,219,0.5)'; ctx.lineWidth = 1.5;
  ctx.beginPath(); path.forEach((p, i) => (i ? ctx.lineTo(px(p[0]), py(p[1])) : ctx.moveTo(px(p[0]), py(p[1])))); ctx.stroke();
  const q0 = state[0];
  const elbow = [s.arm_length * Math.cos(q0), s.arm_length * Math.sin(q0)];
  const finger = path[path.length - 1];
  ctx.strokeStyle = '#1d2430'; ctx.lineWidth = 6; ctx.lineCap = 'round';
  ctx.beginPath(); ctx.moveTo(px(0), py(0)); ctx.lineTo(px(elbow[0]), py(elbow[1])); ctx.lineTo(px(finger[0]), py(finger[1])); ctx.stroke();
  ctx.lineCap = 'butt';
  ctx.fillStyle = '#e07b1a'; ctx.beginPath(); ctx.arc(px(finger[0]), py(finger[1]), Math.max(3, s.finger_radius * scale), 0, 2 * Math.PI); ctx.fill();
  drawScaleBar(ctx, width, px, py, -reach + 0.01, -reach + 0.03, 0.1);
  ctx.fillStyle = '#1d2430'; ctx.textAlign = 'left'; ctx.textBaseline = 'top'; ctx.font = '12px system-ui, sans-serif';
  ctx.fillText('two-link arm seen from above; green: target; blue: fingertip path', 8, 8);
}
function drawPanda(ctx, width, height, trace, k) {
  const s = trace.scene;
  const [x0, y0, x1, y1] = s.workspace;
  // Seen from above with the robot's x axis pointing up the screen and its y axis to the left.
  const { px, py, scale } = worldBox(width, height, [-y1, -y0], [x0, x1]);
  const P = (p) => [px(-p[1]), py(p[0])];
  const rect = (cxw, cyw, wx, wy) => {
    const a = P([cxw + wx / 2, cyw + wy / 2]); // top left: largest x and y
    return [a[0], a[1], wy * scale, wx * scale];
  };
  ctx.strokeStyle = '#8a93a3'; ctx.lineWidth = 1;
  const ws = rect((x0 + x1) / 2, (y0 + y1) / 2, x1 - x0, y1 - y0);
  ctx.strokeRect(ws[0], ws[1], ws[2], ws[3]);
  ctx.fillStyle = 'rgba(200,58,58,0.18)'; ctx.strokeStyle = '#c83a3a'; ctx.lineWidth = 2;
  const z = rect(s.zone_centre[0], s.zone_centre[1], s.zone_side, s.zone_side);
  ctx.fillRect(z[0], z[1], z[2], z[3]); ctx.strokeRect(z[0], z[1], z[2], z[3]);
  ctx.fillStyle = '#c83a3a'; ctx.font = '11px system-ui, sans-serif'; ctx.textAlign = 'center'; ctx.textBaseline = 'middle';
  ctx.fillText('exclusion zone (-100)', z[0] + z[2] / 2, z[1] + z[3] / 2);
  const goal = P(s.goal);
  ctx.fillStyle = 'rgba(46,154,90,0.25)'; ctx.strokeStyle = '#2e9a5a';
  ctx.beginPath(); ctx.arc(goal[0], goal[1], Math.max(4, s.goal_radius * scale), 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
  ctx.fillStyle = '#2e9a5a'; ctx.fillText('goal', goal[0], goal[1] - 14);
  const start = P(s.start);
  ctx.fillStyle = '#5d6778'; ctx.fillText('start', start[0], start[1] + 14);
  if (app.plannedPath) {
    ctx.setLineDash([5, 4]); ctx.strokeStyle = '#e07b1a'; ctx.lineWidth = 2;
    ctx.beginPath(); app.plannedPath.forEach((p, i) => { const q = P(p); i ? ctx.lineTo(q[0], q[1]) : ctx.moveTo(q[0], q[1]); }); ctx.stroke();
    ctx.setLineDash([]);
  }
  const path = [trace.initial_effector].concat(trace.steps.slice(0, k).map((st) => st.effector));
  ctx.strokeStyle = '#2f6fdb'; ctx.lineWidth = 2;
  ctx.beginPath(); path.forEach((p, i) => { const q = P(p); i ? ctx.lineTo(q[0], q[1]) : ctx.moveTo(q[0], q[1]); }); ctx.stroke();
  const here = P(path[path.length - 1]);
  ctx.fillStyle = '#2f6fdb'; ctx.beginPath(); ctx.arc(here[0], here[1], 6, 0, 2 * Math.PI); ctx.fill();
  ctx.fillStyle = '#1d2430'; ctx.textAlign = 'left'; ctx.textBaseline = 'top'; ctx.font = '12px system-ui, sans-serif';
  ctx.fillText('end effector seen from above; blue: path of this rollout', 8, 8);
  ctx.fillStyle = '#e07b1a';
  ctx.fillText('dashed orange: path your edit commands (preview)', 8, 24);
  const corner = P([x0, y0]);
  drawScaleBar(ctx, width, (x) => corner[0] - 10 - (0.1 - x) * scale, () => corner[1] + 6, 0, 0, 0.1);
  ctx.fillStyle = '#5d6778'; ctx.textAlign = 'left'; ctx.textBaseline = 'top';
  ctx.fillText('grey box: workspace (leaving it: -100)', P([x0, y1])[0], corner[1] + 6);
}
function animate(rollout, caption) {
  app.shown = { rollout, caption };
  ui.sceneTitle.textContent = caption;
  if (app.animation.frame) cancelAnimationFrame(app.animation.frame);
  app.animation.start = performance.now();
  const steps = rollout.trace.steps.length;
  const period = rollout.trace.control_period * 1000;
  const tick = (now) => {
    // A frame's timestamp can precede the start taken just before it was requested.
    const k = Math.max(0, Math.min(steps, Math.floor((now - app.animation.start) / period)));
    drawScene(rollout, k);
    drawPreview();
    if (k < steps) app.animation.frame = requestAnimationFrame(tick);
    else app.animation.frame = null;
  };
  app.animation.frame = requestAnimationFrame(tick);
}
async function showEpisode(episode, caption) {
  const request = (app.showRequest = (app.showRequest || 0) + 1);
  try {
    const rollout = await api(`api/episodes/${episode}/rollout`);
    if (request !== app.showRequest) return; // a later request wins, whatever answers first
    animate(rollout, caption);
  } catch (error) {
    setMessage('Could not load the rollout: ' + error.message, true);
  }
}

// ---------- the policy preview ----------
function currentTheta() { return app.xUser || (app.status && app.status.best && app.status.best.x); }
function drawPreview() {
  const started = performance.now();
  const s = app.session;
  if (!s) return 0;
  const { ctx, width, height } = setupCanvas(ui.preview);
  const theta = currentTheta();
  const rep = s.representation;
  if (!theta) {
    ctx.fillStyle = '#5d6778'; ctx.font = '14px system-ui, sans-serif'; ctx.textAlign = 'center';
    ctx.fillText('The preview appears once there is a best policy.', width / 2, height / 2);
    return 0;
  }
  const reference = app.xBest || (app.status.best && app.status.best.x);
  if (rep.kind === 'time_basis') drawTimeBasisPreview(ctx, width, height, rep, theta, reference);
  else if (rep.kind === 'state_basis') drawStateBasisPreview(ctx, width, height, rep, theta);
  else { ctx.fillText('No preview for the ' + rep.kind + ' representation.', 20, 20); }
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
  let ymin = lo, ymax = hi;
  for (const t of times) for (const u of policy(t)) { ymin = Math.min(ymin, u); ymax = Math.max(ymax, u); }
  const pad = (ymax - ymin) * 0.05;
  const box = { left: 56, top: 24, width: width - 70, height: height - 68 };
  const unit = (names[0].match(/\[(.*)\]/) || [null, ''])[1];
  const { sx, sy } = axes(ctx, box, [0, horizon], [ymin - pad, ymax + pad], 'time [s]', 'action' + (unit ? ' [' + unit + ']' : ''));
  ctx.setLineDash([3, 3]); ctx.strokeStyle = '#c83a3a'; ctx.lineWidth = 1;
  for (const b of [lo, hi]) { ctx.beginPath(); ctx.moveTo(sx(0), sy(b)); ctx.lineTo(sx(horizon), sy(b)); ctx.stroke(); }
  ctx.setLineDash([]);
  const colours = ['#2f6fdb', '#e07b1a', '#2e9a5a'];
  for (let d = 0; d < dims; d++) {
    if (best) {
      ctx.strokeStyle = colours[d % 3]; ctx.globalAlpha = 0.35; ctx.setLineDash([4, 3]); ctx.lineWidth = 1.5;
      ctx.beginPath(); times.forEach((t, i) => { const y = sy(best(t)[d]); i ? ctx.lineTo(sx(t), y) : ctx.moveTo(sx(t), y); }); ctx.stroke();
      ctx.setLineDash([]); ctx.globalAlpha = 1;
    }
    ctx.strokeStyle = colours[d % 3]; ctx.lineWidth = 2;
    ctx.beginPath(); times.forEach((t, i) => { const y = sy(policy(t)[d]); i ? ctx.lineTo(sx(t), y) : ctx.moveTo(sx(t), y); }); ctx.stroke();
  }
  const items = names.map((n, d) => ({ label: n.replace(/ \[.*\]/, ''), draw: (c, x, y) => { c.strokeStyle = colours[d % 3]; c.lineWidth = 2; c.beginPath(); c.moveTo(x - 7, y); c.lineTo(x + 7, y); c.stroke(); } }));
  items.push({ label: 'best (dashed)', draw: (c, x, y) => { c.strokeStyle = '#8a93a3'; c.setLineDash([4, 3]); c.beginPath(); c.moveTo(x - 7, y); c.lineTo(x + 7, y); c.stroke(); c.setLineDash([]); } });
  items.push({ label: 'action limits', draw: (c, x, y) => { c.strokeStyle = '#c83a3a'; c.setLineDash([3, 3]); c.beginPath(); c.moveTo(x - 7, y); c.lineTo(x + 7, y); c.stroke(); c.setLineDash([]); } });
  legend(ctx, box.left, 10, items);
  if (app.session.env === 'panda') {
    // Planned path: the commanded velocity (clipped to the limits) integrated from the start.
    const start = env.scene.start;
    const p = [start[0], start[1]];
    const path = [p.slice()];
    for (let k = 0; k < env.max_steps; k++) {
      const u = policy(k * dt).map((v, d) => Math.max(env.action_minimum[d], Math.min(env.action_maximum[d], v)));
      p[0] += u[0] * dt; p[1] += u[1] * dt; path.push(p.slice());
    }
    app.plannedPath = path;
  }
}
function drawStateBasisPreview(ctx, width, height, rep, theta) {
  // Push direction over pole angle x pole angular velocity, cart at rest in the middle.
  const thetaMax = rep.scales[2];
  const omegaMax = rep.scales[3];
  const box = { left: 56, top: 24, width: width - 70, height: height - 68 };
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
  const { sx, sy } = axes(ctx, box, xr, yr, 'pole angle [deg] (positive: leaning right)', 'pole angular velocity [rad/s]');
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
    { label: 'push right', draw: (c, x, y) => { c.fillStyle = '#cfe0fb'; c.fillRect(x - 6, y - 6, 12, 12); } },
    { label: 'push left (cart at rest at 0 m)', draw: (c, x, y) => { c.fillStyle = '#fbe1c7'; c.fillRect(x - 6, y - 6, 12, 12); } },
    { label: 'the animated rollout', draw: (c, x, y) => { c.strokeStyle = '#1d2430'; c.beginPath(); c.moveTo(x - 7, y); c.lineTo(x + 7, y); c.stroke(); } },
  ]);
}

// ---------- the learning curve ----------
function drawCurve() {
  const { ctx, width, height } = setupCanvas(ui.curve);
  const rows = app.history;
  const budget = app.session ? app.session.episodes : 1;
  const box = { left: 64, top: 26, width: width - 84, height: height - 70 };
  let ymin = Infinity, ymax = -Infinity;
  for (const r of rows) { ymin = Math.min(ymin, r.y); ymax = Math.max(ymax, r.y); }
  if (!isFinite(ymin)) { ymin = 0; ymax = 1; }
  const pad = (ymax - ymin) * 0.06 || 1;
  const label = app.session ? app.session.return_label : 'return';
  const { sx, sy } = axes(ctx, box, [0, budget + 1], [ymin - pad, ymax + pad], 'episode', label.length > 40 ? 'return' : label);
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
  for (const r of rows) {
    const x = sx(r.episode + 1), y = sy(r.y);
    if (r.source === 'dm') {
      ctx.fillStyle = '#e07b1a';
      ctx.beginPath(); ctx.moveTo(x, y - 6); ctx.lineTo(x + 6, y); ctx.lineTo(x, y + 6); ctx.lineTo(x - 6, y); ctx.closePath(); ctx.fill();
    } else {
      ctx.fillStyle = r.source === 'init' ? '#a3abb8' : '#2f6fdb';
      ctx.beginPath(); ctx.arc(x, y, 2.6, 0, 2 * Math.PI); ctx.fill();
    }
  }
  legend(ctx, box.left, 12, [
    { label: 'best return so far', draw: (c, x, y) => { c.strokeStyle = '#2e9a5a'; c.lineWidth = 2; c.beginPath(); c.moveTo(x - 7, y); c.lineTo(x + 7, y); c.stroke(); } },
    { label: 'initial design', draw: (c, x, y) => { c.fillStyle = '#a3abb8'; c.beginPath(); c.arc(x, y, 3, 0, 7); c.fill(); } },
    { label: 'optimizer (BO)', draw: (c, x, y) => { c.fillStyle = '#2f6fdb'; c.beginPath(); c.arc(x, y, 3, 0, 7); c.fill(); } },
    { label: 'your edit', draw: (c, x, y) => { c.fillStyle = '#e07b1a'; c.beginPath(); c.moveTo(x, y - 5); c.lineTo(x + 5, y); c.lineTo(x, y + 5); c.lineTo(x - 5, y); c.fill(); } },
  ]);
  if (label.length > 40) {
    ctx.fillStyle = '#5d6778'; ctx.font = '11px system-ui, sans-serif'; ctx.textAlign = 'right'; ctx.textBaseline = 'top';
    ctx.fillText(label, box.left + box.width, 6);
  }
}

// ---------- the parameter controls ----------
function buildControls() {
  const tbody = ui.parameters.querySelector('tbody');
  tbody.innerHTML = '';
  app.sliders = [];
  app.session.parameters.forEach((p, i) => {
    const tr = document.createElement('tr');
    tr.innerHTML = `<td class="name">${p.name}</td><td><input type="range" min="${p.lower}" max="${p.upper}" step="any" aria-label="${p.name}"></td>` +
      `<td><input type="number" min="${p.lower}" max="${p.upper}" step="0.01" aria-label="${p.name} value"></td><td class="best"></td>` +
      `<td><input type="checkbox" aria-label="${p.name} preferred"></td>`;
    const [slider, number, box] = tr.querySelectorAll('input');
    slider.addEventListener('input', () => { setValue(i, slider.valueAsNumber, 'slider'); });
    number.addEventListener('input', () => {
      const v = Number(number.value);
      const ok = number.value.trim() !== '' && Number.isFinite(v) && v >= p.lower && v <= p.upper;
      number.classList.toggle('invalid', !ok);
      if (ok) setValue(i, v, 'number');
      updateButtons();
    });
    box.addEventListener('change', () => { app.preferred[i] = box.checked; tr.classList.toggle('preferred', box.checked); });
    tbody.appendChild(tr);
    app.sliders.push({ tr, slider, number, box, best: tr.querySelector('td.best') });
  });
}
function setValue(i, value, from) {
  const started = performance.now();
  app.xUser[i] = value;
  const c = app.sliders[i];
  if (from !== 'number') { c.number.value = value.toFixed(3); c.number.classList.remove('invalid'); }
  if (from !== 'slider') c.slider.value = String(value);
  c.tr.classList.toggle('moved', Math.abs(value - app.xBest[i]) > 1e-12);
  drawPreview();
  if (app.session.env === 'panda' && app.shown) drawScene(app.shown.rollout, app.shown.rollout.trace.steps.length);
  app.previewTimes.push(performance.now() - started);
}
function loadQuery(query) {
  app.queryEpisode = query.episode;
  app.xBest = query.x_best.slice();
  app.xUser = query.x_best.slice();
  app.preferred = query.x_best.map(() => false);
  const allowed = query.allowed;
  const canMove = allowed.includes('shaping') || allowed.includes('mixture');
  const canPrefer = allowed.includes('preference') || allowed.includes('mixture');
  app.sliders.forEach((c, i) => {
    c.slider.value = String(query.x_best[i]);
    c.number.value = query.x_best[i].toFixed(3);
    c.number.classList.remove('invalid');
    c.best.textContent = query.x_best[i].toFixed(3);
    c.box.checked = false;
    c.tr.classList.remove('moved', 'preferred');
    c.slider.disabled = !canMove; c.number.disabled = !canMove; c.box.disabled = !canPrefer;
  });
  if (!ui.result.hidden) {
    ui.result.innerHTML = ui.result.innerHTML.replace('<b>Episode', '<b>Last time: episode')
      .replace(' The optimizer continues on its own and will ask you again later.', '');
  }
  setMessage('');
  drawPreview();
  const from = query.best_episode != null ? ` (episode ${query.best_episode + 1})` : '';
  if (query.best_episode == null) return;
  // Let the rollout of the DM's own edit play to its end before the new best replaces it.
  const wait = Math.max(0, (app.holdUntil || 0) - performance.now());
  setTimeout(() => {
    if (app.queryEpisode === query.episode) showEpisode(query.best_episode, `Current best policy${from}: return ${fmt(query.best_return)}`);
  }, wait);
}
function updateButtons() {
  const waiting = app.status && app.status.phase === 'waiting' && app.status.query.episode === app.queryEpisode;
  const invalid = app.sliders && app.sliders.some((c) => c.number.classList.contains('invalid'));
  ui.evaluate.disabled = !waiting || invalid || app.busy;
  ui.skip.disabled = !waiting || app.busy;
  ui.reset.disabled = !waiting || app.busy;
}
function feedback() {
  const allowed = app.status.query.allowed;
  if (allowed.includes('mixture')) return { kind: 'mixture', x_user: app.xUser.slice(), preferred: app.preferred.slice() };
  if (allowed.includes('shaping')) return { kind: 'shaping', x_user: app.xUser.slice() };
  return { kind: 'preference', preferred: app.preferred.slice() };
}
async function submit(answer) {
  const episode = app.queryEpisode;
  app.busy = true; updateButtons();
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
    if (outcome.skipped) {
      setMessage('Skipped: the optimizer runs this episode on its own.');
    } else {
      const row = outcome.row;
      const best = Math.max(row.y, row.best_y);
      ui.result.hidden = false;
      ui.result.innerHTML = `<b>Episode ${row.episode + 1} ran your edit: return ${fmt(row.y)}</b> (best so far ${fmt(best)}).` +
        ` The optimizer continues on its own and will ask you again later.`;
      ui.result.id = 'result';
      setMessage('');
      app.holdUntil = performance.now() + 3000;
      showEpisode(row.episode, `Your edit (episode ${row.episode + 1}): return ${fmt(row.y)}`).then(() => {
        if (app.shown) app.holdUntil = performance.now() + app.shown.rollout.trace.steps.length * app.shown.rollout.trace.control_period * 1000 + 1500;
      });
    }
  } catch (error) {
    setMessage((error.status === 409 ? 'Not applied: ' : 'Rejected: ') + error.message, true);
  } finally {
    app.busy = false; updateButtons();
  }
}
function setMessage(text, isError) {
  ui.message.textContent = text;
  ui.message.classList.toggle('error', !!isError);
}
function fmt(v) { return Math.abs(v) >= 100 ? v.toFixed(0) : v.toFixed(2); }

// ---------- status ----------
function applyStatus(status) {
  app.status = status;
  const s = app.session;
  const pill = ui.status;
  pill.className = 'pill ' + (status.phase === 'starting' ? 'running' : status.phase);
  ui.counter.textContent = `${status.completed} of ${status.budget} episodes done · ${status.interactions} ran your edits` +
    (status.best ? ` · best return ${fmt(status.best.y)}` : '');
  ui.instructions.classList.toggle('waiting', status.phase === 'waiting');
  const metric = describeMetric(s.metric);
  if (status.phase === 'running' || status.phase === 'starting') {
    const what = status.source === 'dm' ? 'running your edit' : status.source === 'init' ? 'trying an initial-design policy' : status.x ? 'trying a policy it chose' : 'choosing the next policy';
    pill.textContent = `Optimizer running · episode ${status.episode + 1} (${what})`;
    ui.instructions.textContent = `The optimizer is running episodes on its own and will ask you ${metric}. Until then you can watch the learning curve; this page updates by itself.`;
  } else if (status.phase === 'waiting') {
    pill.textContent = `Waiting for you · episode ${status.query.episode + 1}`;
    ui.instructions.innerHTML = instructionsFor(status.query.allowed);
    if (status.query.episode !== app.queryEpisode) loadQuery(status.query);
  } else if (status.phase === 'finished') {
    pill.textContent = 'Finished';
    ui.instructions.textContent = `The session is finished: all ${status.budget} episodes ran. Export it with \`ibo session FILE --csv OUT\`.`;
  } else if (status.phase === 'failed') {
    pill.textContent = 'Stopped on an error';
    ui.instructions.textContent = status.message;
  }
  if (status.phase !== 'waiting' && app.queryEpisode !== null && !app.busy && ui.result.hidden) {
    setMessage('This query was answered (in this or another tab).');
    app.queryEpisode = null;
  }
  updateButtons();
  drawCurve();
  if (!app.shown && status.best && status.phase !== 'waiting') showEpisode(status.best.episode, `Best policy so far (episode ${status.best.episode + 1}): return ${fmt(status.best.y)}`);
}
function describeMetric(metric) {
  if (metric.kind === 'regular') return `every ${metric.every} episodes`;
  if (metric.kind === 'random') return `at random (in about ${Math.round((1 - metric.epsilon) * 100)} % of the episodes)`;
  if (metric.kind === 'improvement') return 'when the best return stops improving';
  return 'from time to time';
}
function instructionsFor(allowed) {
  const move = allowed.includes('shaping') || allowed.includes('mixture');
  const prefer = allowed.includes('preference') || allowed.includes('mixture');
  const parts = ['<b>Your turn.</b> On the left is the best policy the optimizer has found so far.'];
  if (move) parts.push('Change it by moving the sliders (the preview redraws at once).');
  if (prefer) parts.push('Tick <i>preferred</i> on parameters whose value looks right: the optimizer will then search close to those values and explore the others.');
  parts.push('Press <b>Evaluate my edit</b> to run one episode with it, or <b>Skip</b> to let the optimizer go on alone.');
  return parts.join(' ');
}

// ---------- start ----------
async function resync() {
  const state = await api('api/state');
  app.history = state.history;
  applyStatus(state.status);
}
function connect() {
  const events = new EventSource(withToken('api/events'));
  events.addEventListener('state', (e) => { const d = JSON.parse(e.data); app.history = d.history; applyStatus(d.status); });
  events.addEventListener('status', (e) => applyStatus(JSON.parse(e.data).status));
  events.addEventListener('episode', (e) => {
    const d = JSON.parse(e.data);
    if (d.row.episode === app.history.length) app.history.push(d.row);
    else if (d.row.episode > app.history.length) { resync(); return; }
    applyStatus(d.status);
  });
  events.addEventListener('resync', () => resync());
  events.onerror = () => { ui.status.textContent = 'reconnecting…'; ui.status.className = 'pill'; };
}
async function main() {
  for (const id of ['status', 'counter', 'instructions', 'scene', 'preview', 'curve', 'parameters', 'evaluate', 'skip', 'reset', 'message', 'result', 'replay']) ui[id] = document.getElementById(id);
  ui.sceneTitle = document.getElementById('scene-title');
  ui.sceneTime = document.getElementById('scene-time');
  app.session = await api('api/session');
  const s = app.session;
  const names = { cartpole: 'CartPole', reacher: 'Reacher', panda: 'Panda reach' };
  document.getElementById('task-line').textContent = `${names[s.env] || s.env} · ${s.parameters.length} policy parameters · ${s.mode} mode · ${s.episodes} episodes`;
  document.getElementById('session-file').textContent = s.session_file;
  const hints = {
    time_basis: `Action over time computed from the parameters: each parameter weights one Gaussian bump in time (${s.representation.bases_per_dimension} per action). Solid: your edit; dashed: the best policy. Redrawn as you move a slider.`,
    state_basis: 'Which way the policy pushes the cart for each pole angle and angular velocity. Each parameter is the vote of one region of the state space for pushing right (positive) or left (negative). Redrawn as you move a slider.',
  };
  document.getElementById('preview-hint').textContent = hints[s.representation.kind] || '';
  document.getElementById('edit-hint').textContent = 'One row per policy parameter. The sliders start at the best policy\'s values (column "best").';
  buildControls();
  ui.evaluate.addEventListener('click', () => submit(feedback()));
  ui.skip.addEventListener('click', () => submit({ kind: 'skip' }));
  ui.reset.addEventListener('click', () => { if (app.status.query) { const q = app.status.query; app.queryEpisode = null; loadQuery(q); updateButtons(); } });
  ui.replay.addEventListener('click', () => { if (app.shown) animate(app.shown.rollout, app.shown.caption); });
  window.addEventListener('resize', () => { drawCurve(); drawPreview(); if (app.shown) drawScene(app.shown.rollout, app.shown.rollout.trace.steps.length); });
  await resync();
  connect();
}
main().catch((error) => {
  document.getElementById('instructions').textContent = 'Could not load the session: ' + error.message;
});
