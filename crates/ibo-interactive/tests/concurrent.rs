//! Several evaluations at once: `next_concurrent_step`, tells in any order, `abandon`, the saved
//! state with points in flight, and `run_concurrent` against an objective that answers last
//! in, first out (the most out-of-order a pool can be).

use ibo_core::objective::{Completion, ConcurrentObjective, EvalContext, ObjectiveError, Outcome};
use ibo_core::{Acquisition, Direction, OptimizerConfig, Space};
use ibo_interactive::run::{run, run_concurrent, Flow, Observer, ObserverError};
use ibo_interactive::*;

const X_REF: [f64; 3] = [1.0, 2.0, 0.5];

fn f(x: &[f64]) -> f64 {
    x.iter().zip(X_REF).map(|(a, b)| (a - b).powi(2)).sum()
}

fn space() -> Space {
    Space::from_bounds(&[(-5.0, 10.0), (0.0, 15.0), (-2.0, 2.0)]).unwrap()
}

fn config(mode: Mode, every: usize) -> SessionConfig {
    let mut optimizer = OptimizerConfig::new(space());
    optimizer.direction = Direction::Minimize;
    optimizer.acquisition = Acquisition::Ei { kappa: 0.0 };
    optimizer.initial_points = 4;
    optimizer.candidates = 128;
    optimizer.polish_starts = 0;
    optimizer.seed = 11;
    SessionConfig::new(optimizer, mode, MetricConfig::Regular { every })
}

fn dm() -> SimulatedDecisionMaker {
    SimulatedDecisionMaker::builder(X_REF.to_vec()).seed(2).build(&space()).unwrap()
}

fn evaluate(step: Step) -> Vec<f64> {
    match step {
        Step::Evaluate { x, .. } => x,
        Step::Query(_) => panic!("expected an evaluation"),
    }
}

fn restored(session: &InteractiveOptimizer) -> InteractiveOptimizer {
    serde_json::from_str(&serde_json::to_string(session).unwrap()).unwrap()
}

/// Three design points at once, told in reverse order; tickets count started episodes; a
/// point told twice or never handed out is refused and changes nothing.
#[test]
fn points_in_flight_are_told_in_any_order() {
    let mut session = InteractiveOptimizer::new(config(Mode::Mixture, 5)).unwrap();
    let a = evaluate(session.next_step().unwrap());
    let b = evaluate(session.next_concurrent_step().unwrap());
    let c = evaluate(session.next_concurrent_step().unwrap());
    assert_ne!(a, b);
    assert_ne!(b, c);
    assert_eq!(session.in_flight().len(), 2, "a and b in flight, c open");
    assert_eq!(session.ticket(), 2, "c is the third episode started");
    assert_eq!(session.optimizer().pending().len(), 3);
    for x in [&c, &a, &b] {
        session.tell(x, f(x)).unwrap();
    }
    assert_eq!(session.episode(), 3);
    assert!(session.in_flight().is_empty());
    assert!(session.optimizer().pending().is_empty());
    let observed: Vec<&[f64]> =
        session.optimizer().observations().iter().map(|o| o.x.as_slice()).collect();
    assert_eq!(observed, vec![c.as_slice(), a.as_slice(), b.as_slice()]);
    let before = serde_json::to_string(&session).unwrap();
    let error = session.tell(&a, 1.0).unwrap_err().to_string();
    assert!(error.contains("no point is waiting"), "{error}");
    assert!(session.abandon(&b).is_err());
    assert_eq!(serde_json::to_string(&session).unwrap(), before, "state changed");
}

/// A DM answer whose point goes in flight updates the proposal at once; the next ask counts
/// the DM's point as pending and keeps away from it.
#[test]
fn an_answer_in_flight_updates_the_proposal_for_later_asks() {
    let mut session = InteractiveOptimizer::new(config(Mode::Mixture, 5)).unwrap();
    let mut dm = dm();
    for _ in 0..5 {
        session.run_episode(f, &mut dm).unwrap();
    }
    let Step::Query(query) = session.next_step().unwrap() else { panic!("episode 5 asks") };
    let x_user = session.answer(dm.query(&query)).unwrap().unwrap();
    assert_eq!(session.proposal().interactions(), 0, "not before the point is set going");
    let x = evaluate(session.next_concurrent_step().unwrap());
    assert_eq!(session.proposal().interactions(), 1);
    assert_eq!(session.in_flight()[0].source, Source::Dm);
    assert_eq!(session.in_flight()[0].x, x_user);
    assert_eq!(session.optimizer().pending().len(), 2, "the DM's point and the new one");
    let distance: f64 = x.iter().zip(&x_user).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
    assert!(distance > 1e-3, "the next ask keeps away from the DM's point ({distance})");
    session.tell(&x, f(&x)).unwrap();
    session.tell(&x_user, f(&x_user)).unwrap();
    assert_eq!(session.sources()[5..], [Source::Bo, Source::Dm]);
    assert_eq!(session.proposal().interactions(), 1, "updated once");
}

/// An abandoned point adds no observation, is no longer pending, and its ticket is not reused;
/// the saved state keeps the points in flight and the abandoned count.
#[test]
fn abandoned_points_and_the_saved_state() {
    let mut session = InteractiveOptimizer::new(config(Mode::Baseline, 5)).unwrap();
    let a = evaluate(session.next_step().unwrap());
    let b = evaluate(session.next_concurrent_step().unwrap());
    session.abandon(&a).unwrap();
    assert_eq!(session.abandoned(), 1);
    assert_eq!(session.optimizer().pending(), std::slice::from_ref(&b));
    assert_eq!(session.ticket(), 1, "b, open, is ticket 1; a's ticket 0 is spent");
    let c = evaluate(session.next_concurrent_step().unwrap());
    assert_eq!(session.ticket(), 2);
    let mut copy = restored(&session);
    assert_eq!(copy.in_flight(), session.in_flight());
    assert_eq!(copy.abandoned(), 1);
    assert_eq!(copy.ticket(), 2);
    for s in [&mut session, &mut copy] {
        s.tell(&b, f(&b)).unwrap();
        s.tell(&c, f(&c)).unwrap();
    }
    assert_eq!(evaluate(copy.next_step().unwrap()), evaluate(session.next_step().unwrap()));
    assert_eq!(session.episode(), 2);
    // A corrupt saved state (a ticket never issued) is refused when read.
    let mut state: serde_json::Value = serde_json::to_value(&session).unwrap();
    state["in_flight"] = serde_json::json!([{ "ticket": 9, "x": b, "source": "bo" }]);
    let error = serde_json::from_value::<InteractiveOptimizer>(state).unwrap_err().to_string();
    assert!(error.contains("never issued"), "{error}");
    // ... and so is a point in flight that the optimizer does not count as pending.
    let mut state: serde_json::Value = serde_json::to_value(&session).unwrap();
    state["in_flight"] = serde_json::json!([{ "ticket": 1, "x": b, "source": "bo" }]);
    let error = serde_json::from_value::<InteractiveOptimizer>(state).unwrap_err().to_string();
    assert!(error.contains("not pending"), "{error}");
}

/// Two evaluations of the same point (a preference answer is evaluated at x_best, twice in a
/// row with every-1 queries): told and abandoned by ticket, the optimizer's pending list stays
/// in step (telling the open one must not take the pending entry of the one in flight).
#[test]
fn coinciding_points_are_told_and_abandoned_by_ticket() {
    let mut session = InteractiveOptimizer::new(config(Mode::Preference, 1)).unwrap();
    let mut dm = dm();
    for _ in 0..4 {
        session.run_episode(f, &mut dm).unwrap();
    }
    let preferred = Feedback::Preference { preferred: vec![true, false, false] };
    assert!(matches!(session.next_step().unwrap(), Step::Query(_)));
    let first = session.answer(preferred.clone()).unwrap().unwrap();
    let first_ticket = session.ticket();
    assert!(matches!(session.next_concurrent_step().unwrap(), Step::Query(_)), "every 1 asks");
    let second = session.answer(preferred).unwrap().unwrap();
    assert_eq!(first, second, "both at x_best");
    let second_ticket = session.ticket();
    assert_ne!(first_ticket, second_ticket);
    session.tell_ticket(second_ticket, f(&second)).unwrap();
    assert_eq!(session.optimizer().pending().len(), 1, "the one in flight is still pending");
    session.abandon_ticket(first_ticket).unwrap();
    assert!(session.optimizer().pending().is_empty());
    assert!(session.in_flight().is_empty());
    assert!(session.abandon_ticket(first_ticket).is_err(), "abandoned once");
    assert!(session.tell_ticket(second_ticket, 1.0).is_err(), "told once");
    assert_eq!(session.episode(), 5);
    assert_eq!(session.abandoned(), 1);
}

/// Answers last in, first out; `abandon_ticket` is lost once (re-issued) and then abandoned.
struct Lifo {
    capacity: usize,
    stack: Vec<(Vec<f64>, EvalContext)>,
    submitted: Vec<usize>,
    abandon_ticket: Option<usize>,
    losses: usize,
}

impl Lifo {
    fn new(capacity: usize) -> Self {
        Self { capacity, stack: Vec::new(), submitted: Vec::new(), abandon_ticket: None, losses: 0 }
    }
}

impl ConcurrentObjective for Lifo {
    fn capacity(&self) -> usize {
        self.capacity
    }
    fn submit(
        &mut self,
        x: &[f64],
        context: &EvalContext,
    ) -> std::result::Result<(), ObjectiveError> {
        self.stack.push((x.to_vec(), *context));
        self.submitted.push(context.episode);
        Ok(())
    }
    fn wait(&mut self) -> std::result::Result<Completion, ObjectiveError> {
        let (x, context) = self.stack.pop().expect("wait only with points submitted");
        let outcome = if Some(context.episode) == self.abandon_ticket {
            self.losses += 1;
            if self.losses == 1 {
                self.stack.insert(0, (x.clone(), context));
                Outcome::Reissued(ObjectiveError::fatal("worker died"))
            } else {
                Outcome::Abandoned(ObjectiveError::fatal("worker died again"))
            }
        } else {
            Outcome::Value(f(&x))
        };
        Ok(Completion { x, context, outcome, seconds: 0.0 })
    }
    fn describe(&self) -> String {
        "lifo".into()
    }
}

#[derive(Default)]
struct Record {
    episodes: Vec<Episode>,
    lost: Vec<bool>,
}

impl Observer for Record {
    fn episode(
        &mut self,
        _session: &InteractiveOptimizer,
        episode: &Episode,
    ) -> std::result::Result<Flow, ObserverError> {
        self.episodes.push(episode.clone());
        Ok(Flow::Continue(()))
    }
    fn lost(
        &mut self,
        _session: &InteractiveOptimizer,
        _x: &[f64],
        _error: &ObjectiveError,
        reissued: bool,
    ) -> std::result::Result<(), ObserverError> {
        self.lost.push(reissued);
        Ok(())
    }
}

/// `run_concurrent` with three in flight, answered last in, first out: every value belongs to
/// its point, the budget counts told episodes, the metric asks at tickets that are multiples of
/// its period (not at told counts), and a lost point is re-issued, then abandoned.
#[test]
fn run_concurrent_tells_values_in_any_order() {
    let mut session = InteractiveOptimizer::new(config(Mode::Mixture, 5)).unwrap();
    let mut objective = Lifo::new(3);
    objective.abandon_ticket = Some(7);
    let mut record = Record::default();
    let summary =
        run_concurrent(&mut session, &mut objective, &mut dm(), 24, &mut [&mut record]).unwrap();
    assert_eq!(summary.episodes, 24);
    assert_eq!(session.episode(), 24);
    assert_eq!(session.abandoned(), 1);
    assert_eq!(record.lost, vec![true, false]);
    assert!(session.in_flight().is_empty() && session.optimizer().pending().is_empty());
    let mut out_of_order = 0;
    for (i, episode) in record.episodes.iter().enumerate() {
        assert_eq!(episode.episode, i);
        assert_eq!(episode.y.to_bits(), f(&episode.x).to_bits(), "episode {i}: its own value");
        assert_eq!(session.sources()[i], episode.source);
        assert_eq!(episode.seed, ibo_core::evaluation_seed(11, episode.ticket));
        assert_ne!(episode.ticket, 7, "ticket 7 was abandoned");
        out_of_order += usize::from(episode.ticket != episode.episode);
        if episode.source == Source::Dm {
            assert_eq!(episode.ticket % 5, 0, "a query at ticket {}", episode.ticket);
        }
    }
    assert!(out_of_order > 10, "{out_of_order} told out of order");
    let dm_episodes = record.episodes.iter().filter(|e| e.source == Source::Dm).count();
    assert!(dm_episodes >= 3, "queries at tickets 5, 10, 15, 20: {dm_episodes}");
    assert_eq!(session.proposal().interactions(), dm_episodes);
    let mut tickets: Vec<usize> = record.episodes.iter().map(|e| e.ticket).collect();
    tickets.sort_unstable();
    tickets.dedup();
    assert_eq!(tickets.len(), 24, "each ticket told once");
    for pair in record.episodes.windows(2) {
        assert_ne!(pair[0].x, pair[1].x);
    }
}

/// A session saved with points in flight hands them to the objective again, first, and then
/// carries on; with capacity 1 `run_concurrent` takes exactly the steps of `run`.
#[test]
fn restored_points_in_flight_run_again_first() {
    let mut session = InteractiveOptimizer::new(config(Mode::Baseline, 5)).unwrap();
    let a = evaluate(session.next_step().unwrap());
    let _b = evaluate(session.next_concurrent_step().unwrap());
    let _c = evaluate(session.next_concurrent_step().unwrap());
    session.tell(&a, f(&a)).unwrap();
    let mut copy = restored(&session);
    let mut objective = Lifo::new(2);
    run_concurrent(&mut copy, &mut objective, &mut dm(), 8, &mut []).unwrap();
    assert_eq!(objective.submitted[..2], [1, 2], "b (in flight) and c (open) first");
    assert_eq!(copy.episode(), 8);

    let mut sequential = InteractiveOptimizer::new(config(Mode::Mixture, 5)).unwrap();
    let mut one = InteractiveOptimizer::new(config(Mode::Mixture, 5)).unwrap();
    let mut sphere = f;
    run(&mut sequential, &mut sphere, &mut dm(), 12, &mut []).unwrap();
    run_concurrent(&mut one, &mut Lifo::new(1), &mut dm(), 12, &mut []).unwrap();
    assert_eq!(serde_json::to_string(&sequential).unwrap(), serde_json::to_string(&one).unwrap());
}
