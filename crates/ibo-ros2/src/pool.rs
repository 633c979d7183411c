//! Several environment nodes (robots, simulators) running episodes of one session at once.
//!
//! An [`EnvironmentPool`] is a [`ConcurrentObjective`]: the run loop
//! (`ibo_interactive::run::run_concurrent`) keeps up to [`PoolConfig::capacity`] episodes in
//! flight, and the pool sends each one to an idle node.
//!
//! - **Identified nodes.** A node started with a name (`ibo ros2 env --name robot_1`, or a
//!   robot that does the same) announces `{"node": "robot_1", "episode": id or null}` on
//!   `NS/env/announce` every [`HEARTBEAT`] and takes its parameters, in the usual
//!   `[episode, theta..]` layout, from `NS/env/robot_1/parameters`. Returns and errors go to
//!   the shared `NS/episode/return` and `NS/episode/error`, told apart by the episode id.
//! - **The node without a name.** A node written against the shared topic alone (one node,
//!   `[episode, theta..]` in on `NS/episode/parameters`, `[episode, J]` out) is a slot of its
//!   own while no node has identified itself, used while it subscribes, exactly as
//!   [`crate::RemoteEnvironment`] uses it: re-sent when it (re)subscribes and every
//!   `resend_interval`, and no return within `episode_timeout` ends the run with
//!   [`Error::NoReturn`]. Every node without a name runs what is sent there, so there is one
//!   such slot however many subscribe. Once a named node is heard, the shared topic gets no
//!   more episodes: a recorder or `ros2 topic echo` on it must not take work from the robots.
//! - **Idle.** A named node gets an episode when it holds none of the pool's and its last
//!   announce says `"episode": null`, so a node still busy with an episode of an earlier run
//!   (a restarted optimizer) is left alone. An episode's clock (`episode_timeout`) starts
//!   when its node first announces it.
//! - **A node that dies or falls silent.** No announce for `node_timeout`, or no return within
//!   `episode_timeout` of the episode's start while the node keeps announcing (it hangs), and
//!   the node counts as gone: its episode is handed to the next idle node once
//!   ([`Outcome::Reissued`], same episode id, so a late return from the first node is as good
//!   as one from the second), passing over the node that lost it while another is idle, and
//!   abandoned if it is lost a second time ([`Outcome::Abandoned`]). A gone node is used again
//!   once it announces that it is idle. A node that announces it is idle while it holds an
//!   episode (it restarted) gets the episode again at once.
//! - **Time away.** The pool reads its topics while the run loop waits for an evaluation (and
//!   on every submission). Time the loop spends elsewhere, such as waiting for the DM's
//!   answer, counts neither as a node's silence nor as an episode's time.
//! - **Nothing twice.** An episode completes once: later replies with its id are counted in
//!   [`EnvironmentPool::ignored_replies`] and dropped.

use crate::env_node::HEARTBEAT;
use crate::error::{Error, Result};
use crate::messages::{Float64MultiArray, StringMessage};
use crate::node::{take_all, write, Matches, Node, Reader, Writer};
use crate::remote_env::{Event, COUNTER_BITS, PARAMETERS_LABEL, POLL};
use crate::topics::{validate_node_name, TopicName, Topics, DEFAULT_NAMESPACE};
use ibo_core::objective::{Completion, ConcurrentObjective, EvalContext, Outcome};
use ibo_core::ObjectiveError;
use serde::Deserialize;
use std::collections::{BTreeMap, VecDeque};
use std::time::{Duration, Instant};

/// Attempts of one episode before it is abandoned: the first and one re-issue.
const ATTEMPTS: u32 = 2;

/// Settings of an [`EnvironmentPool`].
#[derive(Debug, Clone, PartialEq)]
pub struct PoolConfig {
    /// ROS2 namespace of the topics (default [`DEFAULT_NAMESPACE`]).
    pub namespace: String,
    /// Length of theta.
    pub dimension: usize,
    /// Episodes in flight at most (default 1).
    pub capacity: usize,
    /// Longest wait for one return (default 60 s).
    pub episode_timeout: Duration,
    /// Re-send the parameters after this long without a reply (default 5 s).
    pub resend_interval: Duration,
    /// An identified node without an announce for this long is gone (default 5 heartbeats).
    pub node_timeout: Duration,
    /// The `run` part of the episode ids; `None` draws one from the clock and process id.
    pub run: Option<u32>,
}

impl PoolConfig {
    /// Defaults for a theta of length `dimension`.
    pub fn new(dimension: usize) -> Self {
        Self {
            namespace: DEFAULT_NAMESPACE.to_string(),
            dimension,
            capacity: 1,
            episode_timeout: Duration::from_secs(60),
            resend_interval: Duration::from_secs(5),
            node_timeout: HEARTBEAT * 5,
            run: None,
        }
    }
}

/// Where an episode went.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
enum Target {
    /// `NS/episode/parameters`: the node(s) without a name.
    Shared,
    /// `NS/env/NAME/parameters`.
    Named(String),
}

/// An episode sent and not yet back.
struct Running {
    episode: u64,
    x: Vec<f64>,
    context: EvalContext,
    target: Target,
    attempts: u32,
    /// When it was sent, or when its node first announced it (the episode's clock).
    sent: Instant,
    last_sent: Instant,
    /// Whether its node has announced it (then `sent` is when it started there).
    announced: bool,
    message: Float64MultiArray,
}

/// An episode waiting for an idle node.
struct Queued {
    episode: u64,
    x: Vec<f64>,
    context: EvalContext,
    attempts: u32,
    /// The node that lost it, passed over while another is idle.
    avoid: Option<Target>,
}

/// An identified node as last heard.
struct Known {
    writer: Writer<Float64MultiArray>,
    topic: TopicName,
    matches: Matches,
    heard: Instant,
    /// The episode it last announced (`None`: idle).
    announced: Option<u64>,
    gone: bool,
}

#[derive(Deserialize)]
struct Announce {
    node: String,
    episode: Option<u64>,
}

#[derive(Deserialize)]
struct ErrorReply {
    episode: u64,
    error: String,
}

/// Environment nodes running the episodes of one session at once (see the
/// [module docs](self)).
pub struct EnvironmentPool {
    node: Node,
    config: PoolConfig,
    shared: Writer<Float64MultiArray>,
    shared_matches: Matches,
    returns: Reader<Float64MultiArray>,
    errors: Reader<StringMessage>,
    announces: Reader<StringMessage>,
    nodes: BTreeMap<String, Known>,
    queue: VecDeque<Queued>,
    running: Vec<Running>,
    ready: VecDeque<Completion>,
    /// Since when no slot at all (no node subscribed, no identified node alive) was there
    /// while episodes waited.
    no_slot_since: Option<Instant>,
    /// The last time the pool looked at the topics.
    last_pump: Instant,
    run: u64,
    counter: u64,
    ignored: usize,
    events: Vec<Event>,
}

impl EnvironmentPool {
    /// Joins the domain and creates the endpoints. Errors: a zero dimension, capacity or
    /// duration, the network guard ([`crate::network::check`]), DDS failures.
    pub fn connect(config: PoolConfig) -> Result<Self> {
        if config.dimension == 0 {
            return Err(Error::Input("the remote environment needs at least one parameter".into()));
        }
        if config.capacity == 0 {
            return Err(Error::Input("at least one episode must be allowed in flight".into()));
        }
        if [config.episode_timeout, config.resend_interval, config.node_timeout]
            .iter()
            .any(Duration::is_zero)
        {
            return Err(Error::Input(
                "the episode timeout, the resend interval and the node timeout must be positive"
                    .into(),
            ));
        }
        let node = Node::new(&config.namespace)?;
        let topics = node.topics().clone();
        let shared = node.array_writer(&topics.parameters)?;
        let returns = node.array_reader(&topics.episode_return)?;
        let errors = node.string_reader(&topics.error)?;
        let announces = node.string_reader(&topics.announce)?;
        let run = u64::from(config.run.unwrap_or_else(crate::remote_env::random_run));
        Ok(Self {
            node,
            config,
            shared,
            shared_matches: Matches::default(),
            returns,
            errors,
            announces,
            nodes: BTreeMap::new(),
            queue: VecDeque::new(),
            running: Vec::new(),
            ready: VecDeque::new(),
            no_slot_since: None,
            last_pump: Instant::now(),
            run,
            counter: 0,
            ignored: 0,
            events: Vec::new(),
        })
    }

    /// The topics used.
    pub fn topics(&self) -> &Topics {
        self.node.topics()
    }

    /// Replies dropped because their episode was not in flight.
    pub fn ignored_replies(&self) -> usize {
        self.ignored
    }

    /// The events since the last call.
    pub fn drain_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }

    /// The identified nodes heard from and not gone, by name.
    pub fn nodes(&self) -> Vec<String> {
        self.nodes.iter().filter(|(_, k)| !k.gone).map(|(n, _)| n.clone()).collect()
    }

    /// Handles everything that arrived and sends waiting episodes to idle nodes; completions
    /// go to the ready queue.
    fn pump(&mut self) -> Result<()> {
        // Time spent away from the pool (a query to the DM, the optimizer's ask) is no
        // node's silence and no episode's delay: the clocks skip it.
        let gap = self.last_pump.elapsed();
        self.last_pump = Instant::now();
        if gap > HEARTBEAT {
            for known in self.nodes.values_mut() {
                known.heard = (known.heard + gap).min(self.last_pump);
            }
            for r in &mut self.running {
                r.sent = (r.sent + gap).min(self.last_pump);
            }
            if let Some(since) = &mut self.no_slot_since {
                *since = (*since + gap).min(self.last_pump);
            }
        }
        // Returns first: a node that just finished announces itself idle after its reply.
        self.read_errors();
        self.read_returns()?;
        self.read_announces()?;
        self.check_nodes();
        self.resend()?;
        self.dispatch()
    }

    fn read_announces(&mut self) -> Result<()> {
        let topics = self.node.topics().clone();
        for text in take_all(&mut self.announces) {
            let announce = match serde_json::from_str::<Announce>(&text.data) {
                Ok(a) if validate_node_name(&a.node).is_ok() => a,
                Ok(a) => {
                    let reason = validate_node_name(&a.node).unwrap_err();
                    self.events
                        .push(Event::Malformed(format!("{}: {reason}", topics.announce.ros)));
                    continue;
                }
                Err(e) => {
                    self.events.push(Event::Malformed(format!(
                        "{}: {e}; send {{\"node\": \"name\", \"episode\": id or null}}",
                        topics.announce.ros
                    )));
                    continue;
                }
            };
            let name = announce.node;
            if !self.nodes.contains_key(&name) {
                let topic = topics.node_parameters(&name)?;
                let writer = self.node.array_writer(&topic)?;
                let known = Known {
                    writer,
                    topic,
                    matches: Matches::default(),
                    heard: Instant::now(),
                    announced: announce.episode,
                    gone: false,
                };
                self.nodes.insert(name.clone(), known);
                self.events.push(Event::Joined { node: name.clone(), again: false });
            }
            let known = self.nodes.get_mut(&name).expect("inserted");
            known.heard = Instant::now();
            known.announced = announce.episode;
            // A gone node is used again once it says it is idle (a hung one keeps announcing
            // the episode it hangs on).
            if known.gone && announce.episode.is_none() {
                known.gone = false;
                self.events.push(Event::Joined { node: name.clone(), again: true });
            }
            // A node that says it runs nothing (or something else) while it holds an episode
            // restarted or missed the message: send it again, at most once per heartbeat.
            let target = Target::Named(name.clone());
            if let Some(r) = self.running.iter_mut().find(|r| r.target == target) {
                if announce.episode == Some(r.episode) && !r.announced {
                    // It started there now: its clock starts now.
                    r.announced = true;
                    r.sent = Instant::now();
                }
                if announce.episode.is_none() && r.last_sent.elapsed() >= HEARTBEAT {
                    write(&known.writer, r.message.clone(), &known.topic)?;
                    r.last_sent = Instant::now();
                    self.events.push(Event::Resent { episode: r.episode, new_subscriber: false });
                }
            }
        }
        Ok(())
    }

    fn read_errors(&mut self) {
        let topic = self.node.topics().error.ros.clone();
        for text in take_all(&mut self.errors) {
            match serde_json::from_str::<ErrorReply>(&text.data) {
                Ok(reply) => match self.take_running(reply.episode) {
                    Some(r) => {
                        let error = Error::Environment { episode: r.episode, message: reply.error };
                        self.complete(r, Outcome::Failed(ObjectiveError::point(error)));
                    }
                    None => self.ignore(reply.episode),
                },
                Err(e) => self.events.push(Event::Malformed(format!(
                    "{topic}: {e}; send {{\"episode\": id, \"error\": \"message\"}}"
                ))),
            }
        }
    }

    fn read_returns(&mut self) -> Result<()> {
        let topic = self.node.topics().episode_return.ros.clone();
        for message in take_all(&mut self.returns) {
            let framed = match message.unframe(&topic) {
                Ok(framed) => framed,
                Err(e) => {
                    self.events.push(Event::Malformed(e.to_string()));
                    continue;
                }
            };
            let Some(r) =
                self.take_running(framed.episode).or_else(|| self.take_queued(framed.episode))
            else {
                self.ignore(framed.episode);
                continue;
            };
            match framed.values[..] {
                [y] if y.is_finite() => self.complete(r, Outcome::Value(y)),
                _ => {
                    return Err(Error::Message {
                        topic,
                        reason: format!(
                            "the return of episode {} is {:?}; send [episode, J] with one \
                             finite J",
                            r.episode, framed.values
                        ),
                    })
                }
            }
        }
        Ok(())
    }

    /// Identified nodes silent for `node_timeout`, or holding an episode past
    /// `episode_timeout`, are gone; their episodes go back to the queue once.
    fn check_nodes(&mut self) {
        let mut lost = Vec::new();
        for (name, known) in &mut self.nodes {
            let target = Target::Named(name.clone());
            let running = self.running.iter().find(|r| r.target == target);
            let reason = if known.gone {
                None
            } else if known.heard.elapsed() >= self.config.node_timeout {
                Some(format!("no announce for {:?}", self.config.node_timeout))
            } else if running.is_some_and(|r| r.sent.elapsed() >= self.config.episode_timeout) {
                Some(format!("no return within {:?}", self.config.episode_timeout))
            } else {
                None
            };
            if let Some(reason) = reason {
                known.gone = true;
                let episode = running.map(|r| r.episode);
                self.events.push(Event::Lost {
                    node: name.clone(),
                    episode,
                    reason: reason.clone(),
                });
                lost.push((target, name.clone(), reason));
            }
        }
        for (target, name, reason) in lost {
            let Some(i) = self.running.iter().position(|r| r.target == target) else {
                continue;
            };
            let r = self.running.swap_remove(i);
            let error = ObjectiveError::point(format!(
                "environment node {name} is gone ({reason}) with episode {}",
                r.episode
            ));
            if r.attempts < ATTEMPTS {
                let queued = Queued {
                    episode: r.episode,
                    x: r.x.clone(),
                    context: r.context,
                    attempts: r.attempts,
                    avoid: Some(r.target.clone()),
                };
                self.queue.push_front(queued);
                self.complete(r, Outcome::Reissued(error));
            } else {
                self.complete(r, Outcome::Abandoned(error));
            }
        }
    }

    /// Sends again what a (re)subscribed node or `resend_interval` asks for; a shared episode
    /// past `episode_timeout` ends the run.
    fn resend(&mut self) -> Result<()> {
        let new_shared = self.shared_matches.update(&self.shared) > 0;
        let mut renewed = Vec::new();
        for (name, known) in &mut self.nodes {
            if known.matches.update(&known.writer) > 0 {
                renewed.push(name.clone());
            }
        }
        let topics = self.node.topics().clone();
        for r in &mut self.running {
            let (writer, topic, new_subscriber) = match &r.target {
                Target::Shared => (&self.shared, &topics.parameters, new_shared),
                Target::Named(name) => {
                    let known = &self.nodes[name];
                    (&known.writer, &known.topic, renewed.contains(name))
                }
            };
            if r.target == Target::Shared && r.sent.elapsed() >= self.config.episode_timeout {
                return Err(Error::NoReturn {
                    episode: r.episode,
                    return_topic: topics.episode_return.ros.clone(),
                    parameters_topic: topics.parameters.ros.clone(),
                    namespace: topics.namespace.clone(),
                    timeout: self.config.episode_timeout,
                    subscribers: self.shared_matches.current,
                });
            }
            if new_subscriber || r.last_sent.elapsed() >= self.config.resend_interval {
                write(writer, r.message.clone(), topic)?;
                r.last_sent = Instant::now();
                self.events.push(Event::Resent { episode: r.episode, new_subscriber });
            }
        }
        Ok(())
    }

    /// Sends waiting episodes to idle slots: identified nodes first (by name), then the shared
    /// topic if a node subscribes to it.
    fn dispatch(&mut self) -> Result<()> {
        let topics = self.node.topics().clone();
        let busy =
            |running: &[Running], target: &Target| running.iter().any(|r| &r.target == target);
        // Idle: heard from, not gone, holding nothing of ours and saying it runs nothing.
        let mut idle: Vec<Target> = self
            .nodes
            .iter()
            .filter(|(_, k)| !k.gone && k.announced.is_none())
            .map(|(n, _)| Target::Named(n.clone()))
            .filter(|t| !busy(&self.running, t))
            .collect();
        // The shared topic is a slot only while no node has identified itself: a recorder or
        // `ros2 topic echo` on it must not take episodes from named robots.
        let shared = self.nodes.is_empty() && self.shared_matches.current > 0;
        if shared && !busy(&self.running, &Target::Shared) {
            idle.push(Target::Shared);
        }
        let any_slot = shared || self.nodes.values().any(|k| !k.gone);
        if any_slot || self.queue.is_empty() {
            self.no_slot_since = None;
        } else {
            let since = *self.no_slot_since.get_or_insert_with(Instant::now);
            if since.elapsed() >= self.config.episode_timeout {
                let episode = self.queue.front().map_or(0, |q| q.episode);
                return Err(Error::NoReturn {
                    episode,
                    return_topic: topics.episode_return.ros.clone(),
                    parameters_topic: topics.parameters.ros.clone(),
                    namespace: topics.namespace.clone(),
                    timeout: self.config.episode_timeout,
                    subscribers: 0,
                });
            }
        }
        while !idle.is_empty() {
            let Some(queued) = self.queue.pop_front() else { break };
            // The node that lost this episode only if no other is idle.
            let at = idle.iter().position(|t| Some(t) != queued.avoid.as_ref()).unwrap_or(0);
            let target = idle.remove(at);
            let message = Float64MultiArray::framed(queued.episode, &queued.x, PARAMETERS_LABEL);
            match &target {
                Target::Shared => write(&self.shared, message.clone(), &topics.parameters)?,
                Target::Named(name) => {
                    let known = &self.nodes[name];
                    write(&known.writer, message.clone(), &known.topic)?
                }
            }
            let now = Instant::now();
            self.running.push(Running {
                episode: queued.episode,
                x: queued.x,
                context: queued.context,
                target,
                attempts: queued.attempts + 1,
                sent: now,
                last_sent: now,
                announced: false,
                message,
            });
        }
        Ok(())
    }

    /// A late return of an episode handed back to the queue (its node counted as gone) counts
    /// as well: the episode leaves the queue.
    fn take_queued(&mut self, episode: u64) -> Option<Running> {
        let i = self.queue.iter().position(|q| q.episode == episode)?;
        let q = self.queue.remove(i)?;
        let now = Instant::now();
        let message = Float64MultiArray::framed(q.episode, &q.x, PARAMETERS_LABEL);
        Some(Running {
            episode: q.episode,
            x: q.x,
            context: q.context,
            target: Target::Shared,
            attempts: q.attempts,
            sent: now,
            last_sent: now,
            announced: false,
            message,
        })
    }

    fn take_running(&mut self, episode: u64) -> Option<Running> {
        let i = self.running.iter().position(|r| r.episode == episode)?;
        Some(self.running.swap_remove(i))
    }

    fn complete(&mut self, r: Running, outcome: Outcome) {
        let seconds = r.sent.elapsed().as_secs_f64();
        self.ready.push_back(Completion { x: r.x, context: r.context, outcome, seconds });
    }

    fn ignore(&mut self, episode: u64) {
        self.ignored += 1;
        // No single episode is waited for: name the episode alone.
        self.events.push(Event::Ignored { episode, expected: u64::MAX });
    }
}

impl ConcurrentObjective for EnvironmentPool {
    fn capacity(&self) -> usize {
        self.config.capacity
    }

    fn submit(
        &mut self,
        x: &[f64],
        context: &EvalContext,
    ) -> std::result::Result<(), ObjectiveError> {
        if x.len() != self.config.dimension {
            return Err(ObjectiveError::fatal(Error::Input(format!(
                "theta has {} values but the remote environment takes {}",
                x.len(),
                self.config.dimension
            ))));
        }
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(ObjectiveError::fatal(Error::Input(format!(
                "theta[{i}] = {} is not finite",
                x[i]
            ))));
        }
        let episode = (self.run << COUNTER_BITS) + self.counter;
        self.counter += 1;
        self.queue.push_back(Queued {
            episode,
            x: x.to_vec(),
            context: *context,
            attempts: 0,
            avoid: None,
        });
        self.pump().map_err(ObjectiveError::fatal)
    }

    fn wait(&mut self) -> std::result::Result<Completion, ObjectiveError> {
        loop {
            if let Some(completion) = self.ready.pop_front() {
                return Ok(completion);
            }
            if self.running.is_empty() && self.queue.is_empty() {
                return Err(ObjectiveError::fatal("wait() was called with nothing submitted"));
            }
            self.pump().map_err(ObjectiveError::fatal)?;
            if self.ready.is_empty() {
                std::thread::sleep(POLL);
            }
        }
    }

    fn describe(&self) -> String {
        format!("the ROS2 environment nodes (up to {} episodes at once)", self.config.capacity)
    }
}

/// One episode at a time (capacity 1 or not): submit, and wait until it comes back. A node
/// that is gone hands the episode to another as in the pool; an abandoned episode ends the
/// objective, as a return that never came does.
impl ibo_core::Objective for EnvironmentPool {
    fn evaluate(
        &mut self,
        x: &[f64],
        context: &EvalContext,
    ) -> std::result::Result<f64, ObjectiveError> {
        self.submit(x, context)?;
        loop {
            match self.wait()?.outcome {
                Outcome::Value(y) => return Ok(y),
                Outcome::Failed(error) => return Err(error),
                Outcome::Reissued(_) => {}
                Outcome::Abandoned(error) => return Err(ObjectiveError::fatal(error)),
            }
        }
    }

    fn describe(&self) -> String {
        "the ROS2 environment".into()
    }
}
