//! The optimizer's side of an episode: publish theta, wait for J(theta).
//!
//! [`RemoteEnvironment::evaluate`] is a blocking `theta -> J` for any front end (the CLI, the
//! web server): it publishes `[episode, theta..]` on `NS/episode/parameters` and waits for
//! `[episode, J]` on `NS/episode/return`.
//!
//! - **Episode ids.** Each evaluation gets a fresh id `run * 2^20 + k` (`k` counts this
//!   run's evaluations, `run` is a random 32-bit number per [`RemoteEnvironment`]), so ids
//!   stay below 2^53 and a reply meant for an earlier run or an earlier episode never matches.
//!   A reply with another id is counted in [`RemoteEnvironment::ignored_replies`] and dropped;
//!   only the first reply with the current id is returned, so nothing is recorded twice.
//! - **Re-sending.** The parameters are sent again when a new subscription matches the
//!   parameters topic (an environment node that started or restarted) and every
//!   `resend_interval` without a reply. Environment nodes answer a repeated id from their
//!   cache instead of running the episode again.
//! - **Timeout.** Without a reply within `episode_timeout` the call fails with
//!   [`Error::NoReturn`], which says how many nodes subscribe and how to start one.

use crate::error::{Error, Result};
use crate::messages::{Float64MultiArray, StringMessage};
use crate::node::{take_all, write, Matches, Node, Reader, Writer};
use crate::topics::{Topics, DEFAULT_NAMESPACE};
use serde::Deserialize;
use std::time::{Duration, Instant};

/// Label of the parameters message's dimension.
pub const PARAMETERS_LABEL: &str = "episode,theta";
/// Label of the return message's dimension.
pub const RETURN_LABEL: &str = "episode,return";

/// Bits of the per-run counter in an episode id.
pub(crate) const COUNTER_BITS: u32 = 20;

/// How often the reply topics are polled.
pub(crate) const POLL: Duration = Duration::from_millis(2);

/// Settings of a [`RemoteEnvironment`].
#[derive(Debug, Clone, PartialEq)]
pub struct RemoteEnvironmentConfig {
    /// ROS2 namespace of the topics (default [`DEFAULT_NAMESPACE`]).
    pub namespace: String,
    /// Length of theta.
    pub dimension: usize,
    /// Longest wait for one return (default 60 s).
    pub episode_timeout: Duration,
    /// Re-send the parameters after this long without a reply (default 5 s).
    pub resend_interval: Duration,
    /// The `run` part of the episode ids; `None` draws one from the clock and process id.
    pub run: Option<u32>,
}

impl RemoteEnvironmentConfig {
    /// Defaults for a theta of length `dimension`.
    pub fn new(dimension: usize) -> Self {
        Self {
            namespace: DEFAULT_NAMESPACE.to_string(),
            dimension,
            episode_timeout: Duration::from_secs(60),
            resend_interval: Duration::from_secs(5),
            run: None,
        }
    }
}

/// Something that happened while waiting, for the front end to report.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// The parameters of `episode` were sent again.
    Resent {
        /// The episode id.
        episode: u64,
        /// True: a new subscription matched; false: no reply within the resend interval.
        new_subscriber: bool,
    },
    /// A reply for another episode (late, duplicated or from another run) was dropped.
    Ignored {
        /// Its episode id.
        episode: u64,
        /// The id being waited for.
        expected: u64,
    },
    /// A message that does not follow the layout was dropped.
    Malformed(String),
    /// An identified environment node announced itself ([`crate::pool`]).
    Joined {
        /// Its name.
        node: String,
        /// True: it had been counted as gone.
        again: bool,
    },
    /// An identified environment node counts as gone ([`crate::pool`]).
    Lost {
        /// Its name.
        node: String,
        /// The episode it held, handed to another node (or abandoned).
        episode: Option<u64>,
        /// Why: how long it was silent, or how long its episode took.
        reason: String,
    },
}

/// A theta-to-return function whose environment runs elsewhere, reached over ROS2 topics.
pub struct RemoteEnvironment {
    node: Node,
    config: RemoteEnvironmentConfig,
    parameters: Writer<Float64MultiArray>,
    returns: Reader<Float64MultiArray>,
    errors: Reader<StringMessage>,
    matches: Matches,
    run: u64,
    counter: u64,
    ignored: usize,
    events: Vec<Event>,
}

#[derive(Deserialize)]
struct ErrorReply {
    episode: u64,
    error: String,
}

/// A run number from the clock and the process id (no cryptographic claim: it only has to
/// differ between runs).
pub(crate) fn random_run() -> u32 {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0);
    let mut rng = ibo_core::Rng::seed_from_u64(nanos ^ (u64::from(std::process::id()) << 32));
    (rng.next_u64() >> 32) as u32
}

impl RemoteEnvironment {
    /// Joins the domain and creates the endpoints. Errors: a zero dimension or timeout, the
    /// network guard ([`crate::network::check`]), DDS failures.
    pub fn connect(config: RemoteEnvironmentConfig) -> Result<Self> {
        if config.dimension == 0 {
            return Err(Error::Input("the remote environment needs at least one parameter".into()));
        }
        if config.episode_timeout.is_zero() || config.resend_interval.is_zero() {
            return Err(Error::Input(
                "the episode timeout and the resend interval must be positive".into(),
            ));
        }
        let node = Node::new(&config.namespace)?;
        let topics = node.topics().clone();
        let parameters = node.array_writer(&topics.parameters)?;
        let returns = node.array_reader(&topics.episode_return)?;
        let errors = node.string_reader(&topics.error)?;
        let run = u64::from(config.run.unwrap_or_else(random_run));
        Ok(Self {
            node,
            config,
            parameters,
            returns,
            errors,
            matches: Matches::default(),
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

    /// Replies dropped because their id was not the one waited for.
    pub fn ignored_replies(&self) -> usize {
        self.ignored
    }

    /// Subscriptions matched to the parameters topic now.
    pub fn subscribers(&mut self) -> i32 {
        self.matches.update(&self.parameters);
        self.matches.current
    }

    /// Waits up to `timeout` for at least one subscriber of the parameters topic.
    pub fn wait_for_subscriber(&mut self, timeout: Duration) -> bool {
        let start = Instant::now();
        while self.subscribers() < 1 {
            if start.elapsed() >= timeout {
                return false;
            }
            std::thread::sleep(POLL);
        }
        true
    }

    /// The events since the last call.
    pub fn drain_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }

    /// The id the next evaluation will use.
    pub fn next_episode(&self) -> u64 {
        (self.run << COUNTER_BITS) + self.counter
    }

    /// J(theta): theta (length `dimension`, finite) goes out as a new episode and this
    /// blocks until its return arrives (see the [module docs](self)). Errors: a wrong length
    /// or non-finite theta, [`Error::NoReturn`] after the timeout, [`Error::Environment`] if
    /// the node reports a failure, [`Error::Message`] for a return that is not one finite
    /// number.
    pub fn evaluate(&mut self, theta: &[f64]) -> Result<f64> {
        if theta.len() != self.config.dimension {
            return Err(Error::Input(format!(
                "theta has {} values but the remote environment takes {}",
                theta.len(),
                self.config.dimension
            )));
        }
        if let Some(i) = theta.iter().position(|v| !v.is_finite()) {
            return Err(Error::Input(format!("theta[{i}] = {} is not finite", theta[i])));
        }
        let episode = self.next_episode();
        self.counter += 1;
        let topics = self.node.topics().clone();
        let message = Float64MultiArray::framed(episode, theta, PARAMETERS_LABEL);
        self.matches.update(&self.parameters);
        write(&self.parameters, message.clone(), &topics.parameters)?;
        let start = Instant::now();
        let mut last_sent = start;
        loop {
            if let Some(value) = self.reply(episode)? {
                return Ok(value);
            }
            let new_subscriber = self.matches.update(&self.parameters) > 0;
            if new_subscriber || last_sent.elapsed() >= self.config.resend_interval {
                write(&self.parameters, message.clone(), &topics.parameters)?;
                last_sent = Instant::now();
                self.events.push(Event::Resent { episode, new_subscriber });
            }
            if start.elapsed() >= self.config.episode_timeout {
                return Err(Error::NoReturn {
                    episode,
                    return_topic: topics.episode_return.ros.clone(),
                    parameters_topic: topics.parameters.ros.clone(),
                    namespace: topics.namespace.clone(),
                    timeout: self.config.episode_timeout,
                    subscribers: self.matches.current,
                });
            }
            std::thread::sleep(POLL);
        }
    }

    /// The return of `episode` if it arrived; drops every other reply.
    fn reply(&mut self, episode: u64) -> Result<Option<f64>> {
        let topics = self.node.topics().clone();
        for text in take_all(&mut self.errors) {
            match serde_json::from_str::<ErrorReply>(&text.data) {
                Ok(reply) if reply.episode == episode => {
                    return Err(Error::Environment { episode, message: reply.error });
                }
                Ok(reply) => self.ignore(reply.episode, episode),
                Err(e) => self.events.push(Event::Malformed(format!(
                    "{}: {e}; send {{\"episode\": id, \"error\": \"message\"}}",
                    topics.error.ros
                ))),
            }
        }
        let mut value = None;
        for message in take_all(&mut self.returns) {
            let framed = match message.unframe(&topics.episode_return.ros) {
                Ok(framed) => framed,
                Err(e) => {
                    self.events.push(Event::Malformed(e.to_string()));
                    continue;
                }
            };
            if framed.episode != episode || value.is_some() {
                self.ignore(framed.episode, episode);
                continue;
            }
            match framed.values[..] {
                [y] if y.is_finite() => value = Some(y),
                _ => {
                    return Err(Error::Message {
                        topic: topics.episode_return.ros.clone(),
                        reason: format!(
                            "the return of episode {episode} is {:?}; send [episode, J] with \
                             one finite J",
                            framed.values
                        ),
                    })
                }
            }
        }
        Ok(value)
    }

    fn ignore(&mut self, episode: u64, expected: u64) {
        self.ignored += 1;
        self.events.push(Event::Ignored { episode, expected });
    }
}

/// J(theta) from the environment node ([`RemoteEnvironment::evaluate`]). An error the node
/// reports concerns the point; every other error (timeout, DDS) ends the objective.
impl ibo_core::Objective for RemoteEnvironment {
    fn evaluate(
        &mut self,
        x: &[f64],
        _context: &ibo_core::EvalContext,
    ) -> std::result::Result<f64, ibo_core::ObjectiveError> {
        RemoteEnvironment::evaluate(self, x).map_err(|error| match error {
            crate::Error::Environment { .. } => ibo_core::ObjectiveError::point(error),
            other => ibo_core::ObjectiveError::fatal(other),
        })
    }

    fn describe(&self) -> String {
        "the ROS2 environment".into()
    }
}
