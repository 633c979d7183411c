//! The environment's side: an [`EnvironmentNode`] subscribes to `NS/episode/parameters`,
//! runs each episode of an [`ibo_envs::Task`] and publishes `[episode, J]` on
//! `NS/episode/return` (a failure as JSON on `NS/episode/error`, and, if asked, the rollout
//! trace as JSON on `NS/episode/trace`).
//!
//! A repeated episode id (the optimizer re-sent the parameters because a reply was lost or
//! late) is answered from the cache of the last episode without running it again.
//!
//! A node with a name ([`EnvironmentNodeConfig::name`]) is one of several robots of a session
//! (see [`crate::pool`]): it takes its parameters from `NS/env/NAME/parameters` instead of the
//! shared topic, and a thread of its own announces `{"node": NAME, "episode": id or null}` on
//! `NS/env/announce` every [`HEARTBEAT`], also while an episode runs, so the optimizer can
//! tell a long episode from a dead node.

use crate::error::Result;
use crate::messages::{Float64MultiArray, StringMessage};
use crate::node::{take_all, write, Matches, Node, Reader, Writer};
use crate::remote_env::{POLL, RETURN_LABEL};
use crate::topics::{Topics, DEFAULT_NAMESPACE};
use ibo_envs::Task;
use serde_json::json;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How often a named node announces itself. The optimizer counts a node as gone after
/// [`crate::pool::PoolConfig::node_timeout`] (default 5 heartbeats) without one.
pub const HEARTBEAT: Duration = Duration::from_secs(1);

/// The announced episode while the node runs none (`"episode": null` on the wire).
const IDLE: u64 = u64::MAX;

/// How long a reply waits for the optimizer's reader to match the return topic before it is
/// written anyway (the optimizer re-sends if it is lost).
const MATCH_WAIT: Duration = Duration::from_secs(2);

/// Settings of an [`EnvironmentNode`].
#[derive(Debug, Clone, PartialEq)]
pub struct EnvironmentNodeConfig {
    /// ROS2 namespace of the topics (default [`DEFAULT_NAMESPACE`]).
    pub namespace: String,
    /// Seed of every episode's start state; `None` uses the task's reference seed.
    pub seed: Option<u64>,
    /// Also publish each rollout's trace on `NS/episode/trace`.
    pub publish_trace: bool,
    /// The node's name among several robots: it then listens on `NS/env/NAME/parameters` and
    /// announces itself on `NS/env/announce`. `None`: the one node of the namespace, on
    /// `NS/episode/parameters`, as before identification existed.
    pub name: Option<String>,
}

impl Default for EnvironmentNodeConfig {
    fn default() -> Self {
        Self {
            namespace: DEFAULT_NAMESPACE.to_string(),
            seed: None,
            publish_trace: false,
            name: None,
        }
    }
}

/// The heartbeat thread of a named node: announces the episode running (or none) every
/// [`HEARTBEAT`] and at once when it changes; stops when dropped.
struct Heartbeat {
    running: Arc<AtomicU64>,
    changed: Arc<AtomicBool>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Heartbeat {
    fn start(writer: Writer<StringMessage>, topic: crate::topics::TopicName, name: String) -> Self {
        let running = Arc::new(AtomicU64::new(IDLE));
        let changed = Arc::new(AtomicBool::new(true));
        let stop = Arc::new(AtomicBool::new(false));
        let (r, c, s) = (running.clone(), changed.clone(), stop.clone());
        let thread = std::thread::spawn(move || {
            let mut last = Instant::now() - HEARTBEAT;
            while !s.load(Ordering::SeqCst) {
                if c.swap(false, Ordering::SeqCst) || last.elapsed() >= HEARTBEAT {
                    let episode = r.load(Ordering::SeqCst);
                    let episode = (episode != IDLE).then_some(episode);
                    let text = json!({ "node": name, "episode": episode }).to_string();
                    // A lost heartbeat is made up by the next one.
                    let _ = write(&writer, StringMessage { data: text }, &topic);
                    last = Instant::now();
                }
                std::thread::sleep(POLL * 5);
            }
        });
        Self { running, changed, stop, thread: Some(thread) }
    }

    fn set(&self, episode: Option<u64>) {
        self.running.store(episode.unwrap_or(IDLE), Ordering::SeqCst);
        self.changed.store(true, Ordering::SeqCst);
    }
}

impl Drop for Heartbeat {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// What the node did with one parameters message.
#[derive(Debug, Clone, PartialEq)]
pub enum Served {
    /// Ran the episode and published its return.
    Ran {
        /// The episode id.
        episode: u64,
        /// J(theta).
        episode_return: f64,
    },
    /// Answered a repeated id from the cache.
    Repeated {
        /// The episode id.
        episode: u64,
    },
    /// The task rejected theta; the message went to `NS/episode/error`.
    Failed {
        /// The episode id.
        episode: u64,
        /// The task's error.
        message: String,
    },
    /// A message without a valid episode id, dropped.
    Malformed(String),
}

/// Runs episodes of one task for whoever publishes parameters.
pub struct EnvironmentNode {
    node: Node,
    task: Task,
    seed: u64,
    parameters: Reader<Float64MultiArray>,
    returns: Writer<Float64MultiArray>,
    errors: Writer<StringMessage>,
    traces: Option<Writer<StringMessage>>,
    return_matches: Matches,
    /// The last episode served and its return (or the task's error), for repeated ids.
    last: Option<(u64, std::result::Result<f64, String>)>,
    heartbeat: Option<Heartbeat>,
    parameters_topic: crate::topics::TopicName,
}

impl EnvironmentNode {
    /// Joins the domain (after [`crate::network::check`]) and creates the endpoints.
    pub fn new(task: Task, config: &EnvironmentNodeConfig) -> Result<Self> {
        if let Some(name) = &config.name {
            crate::topics::validate_node_name(name)?;
        }
        let node = Node::new(&config.namespace)?;
        let topics = node.topics().clone();
        let (parameters_topic, heartbeat) = match &config.name {
            None => (topics.parameters.clone(), None),
            Some(name) => {
                let own = topics.node_parameters(name)?;
                let announce = node.string_writer(&topics.announce)?;
                (own, Some(Heartbeat::start(announce, topics.announce.clone(), name.clone())))
            }
        };
        let parameters = node.array_reader(&parameters_topic)?;
        let returns = node.array_writer(&topics.episode_return)?;
        let errors = node.string_writer(&topics.error)?;
        let traces =
            if config.publish_trace { Some(node.string_writer(&topics.trace)?) } else { None };
        let seed = config.seed.unwrap_or_else(|| task.reference_seed());
        Ok(Self {
            node,
            task,
            seed,
            parameters,
            returns,
            errors,
            traces,
            return_matches: Matches::default(),
            last: None,
            heartbeat,
            parameters_topic,
        })
    }

    /// The topic this node takes its parameters from.
    pub fn parameters_topic(&self) -> &crate::topics::TopicName {
        &self.parameters_topic
    }

    /// The topics used.
    pub fn topics(&self) -> &Topics {
        self.node.topics()
    }

    /// The task run.
    pub fn task(&self) -> &Task {
        &self.task
    }

    /// Handles every parameters message waiting now, in arrival order.
    pub fn poll(&mut self) -> Result<Vec<Served>> {
        let topic = self.parameters_topic.ros.clone();
        let mut served = Vec::new();
        for message in take_all(&mut self.parameters) {
            served.push(match message.unframe(&topic) {
                Ok(framed) => self.serve(framed.episode, &framed.values)?,
                Err(e) => Served::Malformed(e.to_string()),
            });
        }
        Ok(served)
    }

    /// Waits up to `timeout` until the optimizer has acknowledged every reply; call it before
    /// exiting so the last return is not lost with the process. True if all were.
    pub fn flush(&self, timeout: Duration) -> bool {
        let returns = self.returns.wait_for_acknowledgments(timeout).unwrap_or(false);
        let errors = self.errors.wait_for_acknowledgments(timeout).unwrap_or(false);
        returns && errors
    }

    /// For crash tests: takes the waiting parameters messages without answering any. True if
    /// one of them was a new episode (not a repeat of the last one answered).
    pub fn take_parameters(&mut self) -> Result<bool> {
        let topic = self.parameters_topic.ros.clone();
        let last = self.last.as_ref().map(|(episode, _)| *episode);
        Ok(take_all(&mut self.parameters)
            .iter()
            .filter_map(|message| message.unframe(&topic).ok())
            .any(|framed| Some(framed.episode) != last))
    }

    /// Waits up to `timeout` for at least one message and handles what arrived.
    pub fn poll_wait(&mut self, timeout: Duration) -> Result<Vec<Served>> {
        let start = Instant::now();
        loop {
            let served = self.poll()?;
            if !served.is_empty() || start.elapsed() >= timeout {
                return Ok(served);
            }
            std::thread::sleep(POLL);
        }
    }

    fn serve(&mut self, episode: u64, theta: &[f64]) -> Result<Served> {
        if let Some((last, outcome)) = self.last.clone() {
            if last == episode {
                match outcome {
                    Ok(episode_return) => self.publish_return(episode, episode_return)?,
                    Err(message) => self.publish_error(episode, &message)?,
                }
                return Ok(Served::Repeated { episode });
            }
        }
        if let Some(heartbeat) = &self.heartbeat {
            heartbeat.set(Some(episode));
        }
        let served = self.run_episode(episode, theta);
        // Idle only once the reply is out, so the optimizer never reads "idle" while the
        // reply is on its way and sends the episode again.
        if let Some(heartbeat) = &self.heartbeat {
            heartbeat.set(None);
        }
        served
    }

    fn run_episode(&mut self, episode: u64, theta: &[f64]) -> Result<Served> {
        let topics = self.node.topics().clone();
        match self.task.evaluate(theta, self.seed) {
            Ok(rollout) => {
                let episode_return = rollout.episode_return;
                if let Some(traces) = &self.traces {
                    let text = json!({
                        "episode": episode, "task": self.task.name(),
                        "return": episode_return, "trace": rollout.trace,
                    });
                    write(traces, StringMessage { data: text.to_string() }, &topics.trace)?;
                }
                self.last = Some((episode, Ok(episode_return)));
                self.publish_return(episode, episode_return)?;
                Ok(Served::Ran { episode, episode_return })
            }
            Err(error) => {
                let message = error.to_string();
                // A repeated id gets the same error, not a second run.
                self.last = Some((episode, Err(message.clone())));
                self.publish_error(episode, &message)?;
                Ok(Served::Failed { episode, message })
            }
        }
    }

    fn publish_error(&mut self, episode: u64, message: &str) -> Result<()> {
        let text = json!({ "episode": episode, "error": message });
        self.wait_for_optimizer();
        write(&self.errors, StringMessage { data: text.to_string() }, &self.node.topics().error)
    }

    fn publish_return(&mut self, episode: u64, episode_return: f64) -> Result<()> {
        self.wait_for_optimizer();
        let message = Float64MultiArray::framed(episode, &[episode_return], RETURN_LABEL);
        write(&self.returns, message, &self.node.topics().episode_return)
    }

    /// A node that just started may hear the parameters before its return writer has matched
    /// the optimizer's reader; a volatile write before that would reach nobody.
    fn wait_for_optimizer(&mut self) {
        let start = Instant::now();
        self.return_matches.update(&self.returns);
        while self.return_matches.current < 1 && start.elapsed() < MATCH_WAIT {
            std::thread::sleep(POLL);
            self.return_matches.update(&self.returns);
        }
    }
}
