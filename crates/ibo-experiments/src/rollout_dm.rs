//! A simulated decision maker that looks at the rollout of `x_best` and edits what it sees, as
//! a person at the GUI would. The oracle of `ibo_interactive::SimulatedDecisionMaker` instead
//! moves toward a reference solution it was told.
//!
//! Each query is answered in four steps.
//!
//! 1. **Roll out `x_best`** once more, from a start state seeded by the DM's own random stream,
//!    as a person would watch it run again (the same rollout on the deterministic tasks).
//! 2. **Find what went wrong** and derive an edit Δ of the parameters (user units):
//!    - CartPole (state basis): the pole fell (or the cart left the track). Among the last 10
//!      states before the end, the DM looks at those where the policy pushed the wrong way.
//!      The right push goes under where the pole leans a quarter second ahead, or back toward
//!      the centre near the end of the track. The DM changes the weights as little as it can
//!      so that the weighted sum in those states flips to the right sign with the same size:
//!      a least-norm fit, ridge-regularized by `CARTPOLE_RIDGE`.
//!    - Reacher (time basis over torques): the fingertip missed the target. At the closest
//!      approach the DM compares the arm's joint angles with those that put the fingertip on the
//!      target, by the two-link inverse kinematics with the same elbow sign. Each motor's
//!      weights of the bases active up to that moment then change by `REACHER_GAIN` weight
//!      units per radian of that joint's miss. This is the paper's "the direction is correct,
//!      but the target is missed by a little", corrected by eye.
//!    - Panda with a Cartesian path (ProMP via positions): where the path entered the zone or
//!      left the workspace, the DM moves a part of the path out by `PANDA_MARGIN` past the
//!      edge. Out of the zone means along x, through the nearer of its two sides that a path
//!      can pass. For the zone, the part runs from the crash on, over the via positions up to
//!      the last one, which holds the end. For the workspace, it is the via positions within
//!      one spacing of the exit. When the episode timed out, the DM moves the via positions
//!      active at the end so that the end lands on the goal.
//!
//!    When the rollout shows nothing to fix (the pole stayed up, the target or goal was
//!    reached), the DM skips.
//! 3. **Be a hand, not an oracle**:
//!    - Shaping moves only the `dims` parameters with the largest edits (relative to their
//!      ranges), and only the fraction `step` of the edit.
//!    - Hand noise of sd `noise_sd` of the range is added to each moved parameter.
//!    - With probability `error_rate` an answer is wrong: the edit points the other way, and
//!      the preferred parameters are those the DM would have changed most.
//! 4. **Prefer** the `dims` parameters it would change least, which look right. In mixture mode
//!    these are chosen among those it did not move.

use ibo_core::Rng;
use ibo_envs::representation::PhaseBasis;
use ibo_envs::{RepresentationConfig, Task, Trace};
use ibo_interactive::decision_maker::ranked;
use ibo_interactive::{DecisionMaker, Query, Reply};
use ibo_interactive::{Feedback, FeedbackKind};

/// Torque-weight change per radian of joint miss (Reacher), weight units per rad. The weights
/// are torques in [-1, 1], and a full-range change swings a joint by a few radians, so one unit
/// per radian is the order a person would try first.
pub const REACHER_GAIN: f64 = 1.0;
/// How far beyond the zone's edge, or inside the workspace's, an edited Panda path passes, m.
pub const PANDA_MARGIN: f64 = 0.05;
/// States before the end of a failed CartPole episode that the DM looks at.
pub const CARTPOLE_LOOKBACK: usize = 10;
/// Ridge of the CartPole edit's least-norm fit, relative to the mean squared basis activity:
/// it keeps the change small where the wrong states look alike to the basis.
pub const CARTPOLE_RIDGE: f64 = 0.1;
/// How far ahead the DM reads the pole's lean, s: it would push under `angle + 0.25 s *
/// angular velocity`, which is where the pole will be when a push takes effect.
pub const CARTPOLE_LOOKAHEAD: f64 = 0.25;

/// The rollout-looking DM's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RolloutSettings {
    /// Parameters moved per shaping answer and preferred per preference answer.
    pub dims: usize,
    /// Fraction of the edit applied, in (0, 1].
    pub step: f64,
    /// Hand noise, sd as a fraction of each range.
    pub noise_sd: f64,
    /// Probability that an answer is wrong, in [0, 1].
    pub error_rate: f64,
}

/// A decision maker that edits what it sees in the rollout of `x_best` (see the module docs).
pub struct RolloutDecisionMaker {
    task: Task,
    settings: RolloutSettings,
    rng: Rng,
}

/// Whether the rollout DM knows how to read and edit `task`'s rollouts. It needs a task with a
/// CartPole state basis, a Reacher time basis or a Panda ProMP path.
pub fn supports(task: &Task) -> bool {
    let environment = task.environment().map(|e| e.name().to_string()).unwrap_or_default();
    matches!(
        (environment.as_str(), &task.config().representation),
        ("cartpole", RepresentationConfig::StateBasis(_))
            | ("reacher", RepresentationConfig::TimeBasis(_))
            | ("panda", RepresentationConfig::ProMp(_))
    )
}

impl RolloutDecisionMaker {
    /// A DM for `task` (one that [`supports`]), with its own random stream from `seed`.
    /// The error says what to use instead.
    pub fn new(
        task: Task,
        settings: RolloutSettings,
        seed: u64,
    ) -> std::result::Result<Self, String> {
        if !supports(&task) {
            return Err(format!(
                "the rollout decision maker reads CartPole state-basis, Reacher time-basis and \
                 Panda ProMP tasks; `{}` is none of them: use decision_maker.kind = \"oracle\"",
                task.name()
            ));
        }
        Ok(Self { task, settings, rng: Rng::seed_from_u64(seed) })
    }

    /// The answer to `query`.
    pub fn query(&mut self, query: &Query) -> Feedback {
        let space = query.space();
        let x_best = query.x_best();
        // A person watches x_best run once more, from a start state of the DM's own stream.
        let watch = self.rng.next_u64();
        let Ok(rollout) = self.task.evaluate(x_best, watch) else {
            return Feedback::Skip;
        };
        let edit = self.edit(&rollout.trace, x_best);
        let size: Vec<f64> =
            edit.iter().zip(space.parameters()).map(|(d, p)| (d / p.width()).abs()).collect();
        if size.iter().all(|s| *s < 1e-12) {
            return Feedback::Skip;
        }
        // One draw per answer whatever the rate, so that settings that differ only in the
        // rate see the same hand noise.
        let wrong = self.rng.uniform() < self.settings.error_rate;
        let sign = if wrong { -1.0 } else { 1.0 };
        let largest = ranked(&size, true);
        let moved: Vec<usize> =
            largest.iter().copied().filter(|&i| size[i] > 1e-12).take(self.settings.dims).collect();
        let shaped = |rng: &mut Rng| {
            let mut x = x_best.to_vec();
            for &i in &moved {
                let p = &space.parameters()[i];
                let noise = if self.settings.noise_sd > 0.0 {
                    self.settings.noise_sd * p.width() * rng.normal()
                } else {
                    0.0
                };
                x[i] = (x[i] + sign * self.settings.step * edit[i] + noise).clamp(p.lower, p.upper);
            }
            x
        };
        // Looks right: the smallest edits; a wrong answer prefers the largest.
        let prefer = |exclude: &[usize]| {
            let ranked = if wrong { largest.clone() } else { ranked(&size, false) };
            let mut preferred = vec![false; x_best.len()];
            for &i in ranked.iter().filter(|i| !exclude.contains(i)).take(self.settings.dims) {
                preferred[i] = true;
            }
            preferred
        };
        if query.allows(FeedbackKind::Mixture) {
            let x_user = shaped(&mut self.rng);
            Feedback::Mixture { x_user, preferred: prefer(&moved) }
        } else if query.allows(FeedbackKind::Shaping) {
            Feedback::Shaping { x_user: shaped(&mut self.rng) }
        } else if query.allows(FeedbackKind::Preference) {
            Feedback::Preference { preferred: prefer(&[]) }
        } else {
            Feedback::Skip
        }
    }

    /// The full edit Δ the DM reads off the rollout (zeros when nothing needs fixing).
    fn edit(&self, trace: &Trace, x: &[f64]) -> Vec<f64> {
        let space = self.task.space();
        let edit = match &self.task.config().representation {
            RepresentationConfig::StateBasis(basis) => cartpole_edit(trace, x, basis),
            RepresentationConfig::TimeBasis(basis) => reacher_edit(trace, basis),
            RepresentationConfig::ProMp(path) => panda_edit(trace, path),
            _ => None,
        };
        let mut edit = edit.unwrap_or_else(|| vec![0.0; x.len()]);
        // Keep the edited point inside the bounds.
        for ((d, xi), p) in edit.iter_mut().zip(x).zip(space.parameters()) {
            *d = (xi + *d).clamp(p.lower, p.upper) - xi;
        }
        edit
    }
}

impl DecisionMaker for RolloutDecisionMaker {
    fn respond(&mut self, query: &Query) -> Reply {
        Reply::Answer(self.query(query))
    }
}

fn scene_number(trace: &Trace, key: &str) -> Option<f64> {
    trace.scene.get(key).and_then(|v| v.as_f64())
}

fn scene_point(trace: &Trace, key: &str) -> Option<[f64; 2]> {
    let v = trace.scene.get(key)?.as_array()?;
    Some([v.first()?.as_f64()?, v.get(1)?.as_f64()?])
}

/// Whether the episode ended on a positive reward: the goal or target reached.
fn reached(trace: &Trace) -> bool {
    trace.terminated && trace.steps.last().is_some_and(|s| s.reward > 0.0)
}

/// CartPole: make the policy push the catching way in the last states before the fall where
/// it pushed wrong, changing the weights as little as it can (see the module docs).
fn cartpole_edit(trace: &Trace, x: &[f64], basis: &ibo_envs::StateBasisConfig) -> Option<Vec<f64>> {
    if !trace.terminated {
        return None; // the pole stayed up until the time limit
    }
    let x_limit = scene_number(trace, "x_threshold").unwrap_or(2.4);
    // Rows a_k (basis activity of each wrong state) and targets r_k for the change of the
    // weighted sum: from g_k to the catching sign with the same size (at least 0.1).
    let (mut rows, mut targets) = (Vec::new(), Vec::new());
    let mut state = trace.initial_state.clone();
    let mut looked = Vec::new();
    for step in &trace.steps {
        looked.push((state.clone(), step.action.first().copied().unwrap_or(0.0)));
        state = step.state.clone();
    }
    for (state, action) in looked.iter().rev().take(CARTPOLE_LOOKBACK) {
        let (cart, angle, spin) = (state[0], state[2], state[3]);
        // Push under where the pole will lean a moment later; near the end of the track,
        // back toward the centre.
        let lean = angle + CARTPOLE_LOOKAHEAD * spin;
        let right = if cart.abs() >= 0.9 * x_limit { cart < 0.0 } else { lean > 0.0 };
        if (*action >= 0.5) == right {
            continue;
        }
        let a = basis.activations(state);
        let g: f64 = a.iter().zip(x).map(|(a, w)| a * w).sum();
        let goal = if right { 1.0 } else { -1.0 } * g.abs().max(0.1);
        rows.push(a);
        targets.push(goal - g);
    }
    if rows.is_empty() {
        return None;
    }
    // Least-norm change of w with those sums, ridge-regularized: dw = A^T (A A^T + l I)^-1 r.
    let n = rows.len();
    let dot = |u: &[f64], v: &[f64]| u.iter().zip(v).map(|(a, b)| a * b).sum::<f64>();
    let mut gram = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            gram[i * n + j] = dot(&rows[i], &rows[j]);
        }
    }
    let ridge = CARTPOLE_RIDGE * (0..n).map(|i| gram[i * n + i]).sum::<f64>() / n as f64;
    for i in 0..n {
        gram[i * n + i] += ridge.max(1e-12);
    }
    let factor = ibo_core::linalg::Cholesky::factor(&gram, n).ok()?;
    let mut alpha = targets;
    factor.solve_in_place(&mut alpha);
    let mut edit = vec![0.0; x.len()];
    for (row, a) in rows.iter().zip(&alpha) {
        for (e, r) in edit.iter_mut().zip(row) {
            *e += a * r;
        }
    }
    Some(edit)
}

/// Mean of each normalized basis over the phases `[0, until]`, scaled so the largest is 1.
fn active_share(basis: &PhaseBasis, until: f64) -> Vec<f64> {
    let n = basis.len();
    let mut share = vec![0.0; n];
    let mut phi = vec![0.0; n];
    let samples = 50;
    for k in 0..=samples {
        basis.values(until * k as f64 / samples as f64, &mut phi);
        for (s, p) in share.iter_mut().zip(&phi) {
            *s += p;
        }
    }
    let most = share.iter().cloned().fold(0.0, f64::max);
    share.iter().map(|s| s / most).collect()
}

/// Reacher: change each motor's torque weights by the joint's miss at the closest approach.
fn reacher_edit(trace: &Trace, config: &ibo_envs::TimeBasisConfig) -> Option<Vec<f64>> {
    if reached(trace) {
        return None;
    }
    let target = scene_point(trace, "target")?;
    let (l1, l2) = (scene_number(trace, "arm_length")?, scene_number(trace, "hand_length")?);
    let (k, step) = trace.steps.iter().enumerate().min_by(|(_, a), (_, b)| {
        let d = |s: &ibo_envs::TraceStep| {
            s.effector.map_or(f64::INFINITY, |[x, y]| (x - target[0]).hypot(y - target[1]))
        };
        d(a).total_cmp(&d(b))
    })?;
    let (q1, q2) = (step.state[0], step.state[1]);
    // Two-link inverse kinematics of the target, with the elbow bent the way it is now.
    let r2 = target[0] * target[0] + target[1] * target[1];
    let cos2 = ((r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)).clamp(-1.0, 1.0);
    let bend = if q2 < 0.0 { -1.0 } else { 1.0 };
    let q2_goal = bend * cos2.acos();
    let q1_goal = target[1].atan2(target[0]) - (l2 * q2_goal.sin()).atan2(l1 + l2 * q2_goal.cos());
    let wrap = |a: f64| {
        (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
    };
    let miss = [wrap(q1_goal - q1), q2_goal - q2];
    let basis = PhaseBasis::new(config.bases_per_dimension, config.width).ok()?;
    let until = (((k + 1) as f64 * trace.control_period) / config.duration).min(1.0);
    let share = active_share(&basis, until);
    Some(miss.iter().flat_map(|m| share.iter().map(move |s| REACHER_GAIN * m * s)).collect())
}

/// Panda with a Cartesian path: move the via positions near a crash out of the zone (or back
/// into the workspace), or the last ones onto the goal after a timeout.
fn panda_edit(trace: &Trace, config: &ibo_envs::ProMpConfig) -> Option<Vec<f64>> {
    if reached(trace) {
        return None;
    }
    let goal = scene_point(trace, "goal")?;
    let last = trace.steps.last()?;
    let position = last.effector?;
    let basis = PhaseBasis::new(config.bases_per_dimension, config.width).ok()?;
    let n = basis.len();
    let (mut at, mut at_start) = (vec![0.0; n], vec![0.0; n]);
    basis.values(0.0, &mut at_start);
    // The path is start + y(s) - y(0): weight i moves the path at phase s by
    // phi_i(s) - phi_i(0) per unit. The first via position mostly sets the offset y(0), so the
    // DM leaves it alone.
    let moved_by = |h: &[f64], s: f64, at: &mut [f64]| {
        basis.values(s, at);
        h.iter().zip(at.iter().zip(&at_start)).map(|(h, (a, b))| h * (a - b)).sum::<f64>()
    };
    let h: Vec<f64> = if trace.terminated {
        // A crash: into the zone, or out of the workspace.
        let centre = scene_point(trace, "zone_centre")?;
        let half = 0.5 * scene_number(trace, "zone_side")?;
        let workspace: Vec<f64> =
            trace.scene.get("workspace")?.as_array()?.iter().filter_map(|v| v.as_f64()).collect();
        let inside_zone = (position[0] - centre[0]).abs() <= half + 1e-9
            && (position[1] - centre[1]).abs() <= half + 1e-9;
        let shift = if inside_zone {
            // Out through the nearer side of the square, in x (the sides a path can pass).
            let side = if position[0] >= centre[0] { 1.0 } else { -1.0 };
            [centre[0] + side * (half + PANDA_MARGIN) - position[0], 0.0]
        } else {
            let inside = |v: f64, lo: f64, hi: f64| v.clamp(lo + PANDA_MARGIN, hi - PANDA_MARGIN);
            [
                inside(position[0], workspace[0], workspace[2]) - position[0],
                inside(position[1], workspace[1], workspace[3]) - position[1],
            ]
        };
        // The part of the path from the crash on, up to the last via position (which holds
        // the end), moves by `shift`.
        let time = trace.steps.len() as f64 * trace.control_period;
        let phase = (time / config.duration).min(1.0);
        let spacing = basis.centres().get(1).copied().unwrap_or(1.0);
        let part: Vec<f64> = basis
            .centres()
            .iter()
            .enumerate()
            .map(|(i, c)| {
                // Into the zone: the rest of the path must pass it. Out of the workspace: the
                // part around the exit is what ran out.
                let inside = if inside_zone {
                    i > 0 && i + 1 < n && *c + 0.5 * spacing >= phase
                } else {
                    i > 0 && (*c - phase).abs() <= spacing
                };
                if inside {
                    1.0
                } else {
                    0.0
                }
            })
            .collect();
        let part = if part.iter().all(|p| *p == 0.0) {
            // A crash near the end: the last via position is the part.
            (0..n).map(|i| if i + 1 == n { 1.0 } else { 0.0 }).collect()
        } else {
            part
        };
        let gain = moved_by(&part, phase, &mut at);
        if gain < 1e-6 {
            return None;
        }
        return Some(shift.iter().flat_map(|d| part.iter().map(move |p| d * p / gain)).collect());
    } else {
        // A timeout: the end moves onto the goal, by the via positions active at the end.
        basis.values(1.0, &mut at);
        at.iter().enumerate().map(|(i, a)| if i == 0 { 0.0 } else { *a }).collect()
    };
    let shift = [goal[0] - position[0], goal[1] - position[1]];
    let gain = moved_by(&h, 1.0, &mut at);
    if gain < 1e-6 {
        return None;
    }
    Some(shift.iter().flat_map(|d| h.iter().map(move |hi| d * hi / gain)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use ibo_interactive::Mode;

    fn settings() -> RolloutSettings {
        RolloutSettings { dims: 2, step: 1.0, noise_sd: 0.0, error_rate: 0.0 }
    }

    /// What a task's rollout is judged by in the sanity check: the return for CartPole, the
    /// closest approach to the target or goal (negated, m) for the reaching tasks.
    fn score(task: &Task, x: &[f64], seed: u64) -> f64 {
        let trace = task.evaluate(x, seed).unwrap().trace;
        match scene_point(&trace, "target").or_else(|| scene_point(&trace, "goal")) {
            Some(g) => -trace
                .steps
                .iter()
                .filter_map(|s| s.effector)
                .map(|[x, y]| (x - g[0]).hypot(y - g[1]))
                .fold(f64::INFINITY, f64::min),
            None => trace.episode_return,
        }
    }

    /// Mean score over `starts` random points of `task`, before and after one shaping answer
    /// of the DM with `dims` parameters moved.
    fn before_after(name: &str, dims: usize, starts: usize) -> (f64, f64) {
        let task = ibo_envs::task(name).unwrap();
        let space = task.space().clone();
        let mut dm =
            RolloutDecisionMaker::new(task.clone(), RolloutSettings { dims, ..settings() }, 1)
                .unwrap();
        let mut rng = Rng::seed_from_u64(7);
        let (mut before, mut after) = (0.0, 0.0);
        for start in 0..starts {
            let x: Vec<f64> =
                space.parameters().iter().map(|p| p.lower + rng.uniform() * p.width()).collect();
            let j = task.evaluate(&x, start as u64).unwrap().episode_return;
            let query = Query::new(start, x.clone(), j, space.clone(), Mode::Shaping).unwrap();
            let x_user = match dm.query(&query) {
                Feedback::Shaping { x_user } => x_user,
                Feedback::Skip => x.clone(),
                other => panic!("shaping mode, got {other:?}"),
            };
            before += score(&task, &x, start as u64);
            after += score(&task, &x_user, start as u64);
        }
        (before / starts as f64, after / starts as f64)
    }

    /// The edits are read off the rollout and help: one full shaping answer (every parameter,
    /// the whole edit, no noise) raises the mean return over random CartPole points and brings
    /// the reaching tasks' closest approach nearer on average. This is a sanity check of the
    /// edit rules, not a claim about a person.
    #[test]
    fn one_edit_helps_on_average() {
        for (name, dims) in [("cartpole-halton", 15), ("reacher-near", 10), ("panda-cartesian", 10)]
        {
            let (before, after) = before_after(name, dims, 40);
            eprintln!("{name}: mean score {before:.4} before one edit, {after:.4} after");
            assert!(after > before, "{name}: mean score {before} before, {after} after");
        }
    }

    /// A wrong answer edits the other way: with error_rate 1 the moved parameters go the
    /// opposite way from the right answer's, by the same amount.
    #[test]
    fn a_wrong_answer_points_the_other_way() {
        let task = ibo_envs::task("panda-cartesian").unwrap();
        let space = task.space().clone();
        let x: Vec<f64> = space.parameters().iter().map(|p| 0.5 * (p.lower + p.upper)).collect();
        let j = task.evaluate(&x, 0).unwrap().episode_return;
        let query = Query::new(0, x.clone(), j, space.clone(), Mode::Shaping).unwrap();
        let step = RolloutSettings { step: 0.2, ..settings() };
        let mut right = RolloutDecisionMaker::new(task.clone(), step, 1).unwrap();
        let mut wrong =
            RolloutDecisionMaker::new(task, RolloutSettings { error_rate: 1.0, ..step }, 1)
                .unwrap();
        let (Feedback::Shaping { x_user: a }, Feedback::Shaping { x_user: b }) =
            (right.query(&query), wrong.query(&query))
        else {
            panic!("shaping answers expected")
        };
        let moved: Vec<usize> = (0..x.len()).filter(|&i| (a[i] - x[i]).abs() > 1e-12).collect();
        assert!(!moved.is_empty() && moved.len() <= 2, "{moved:?}");
        for i in moved {
            assert!(((a[i] - x[i]) + (b[i] - x[i])).abs() < 1e-9, "dim {i}: {a:?} vs {b:?}");
        }
    }

    /// Five answers in a row, each on the point the last one made (all parameters, half the
    /// edit, no noise), raise the mean return over 20 random points on CartPole and Reacher.
    /// The Panda path does not improve this way from random points (its crashes move later,
    /// which scores lower), so it has only the closest-approach check above.
    #[test]
    fn repeated_edits_improve_cartpole_and_reacher() {
        for name in ["cartpole-halton", "reacher-near"] {
            let task = ibo_envs::task(name).unwrap();
            let space = task.space().clone();
            let d = space.dim();
            let mut dm = RolloutDecisionMaker::new(
                task.clone(),
                RolloutSettings { dims: d, step: 0.5, ..settings() },
                1,
            )
            .unwrap();
            let mut rng = Rng::seed_from_u64(3);
            let mut totals = [0.0; 6];
            for start in 0..20u64 {
                let mut x: Vec<f64> = space
                    .parameters()
                    .iter()
                    .map(|p| p.lower + rng.uniform() * p.width())
                    .collect();
                for (t, total) in totals.iter_mut().enumerate() {
                    let j = task.evaluate(&x, start).unwrap().episode_return;
                    *total += j / 20.0;
                    let query = Query::new(t, x.clone(), j, space.clone(), Mode::Shaping).unwrap();
                    if let Feedback::Shaping { x_user } = dm.query(&query) {
                        x = x_user;
                    }
                }
            }
            eprintln!("{name}: mean return after 0..5 answers {totals:.1?}");
            assert!(totals[5] > totals[0] + 10.0, "{name}: {totals:?}");
        }
    }

    /// Tasks the DM cannot read are refused with a pointer to the oracle.
    #[test]
    fn unreadable_tasks_are_refused() {
        let task = ibo_envs::task("panda").unwrap();
        let error = RolloutDecisionMaker::new(task, settings(), 0).err().unwrap();
        assert!(error.to_string().contains("oracle"), "{error}");
    }
}
