//! ROS2 in the CLI: `ibo ros2 env` (an environment node) and the `--env ros2` objective of
//! `ibo optimize`. The DDS code lives in `ibo-ros2`, behind the cargo feature `ros2`; without
//! it these commands explain how to rebuild.

use crate::args::{positive_seconds, Ros2EnvArgs};
use crate::choices::{Choice, TaskArg};
#[cfg(not(feature = "ros2"))]
use anyhow::bail;
use anyhow::Result;
use clap::{Args, Subcommand};
use ibo_core::objective::ConcurrentObjective;
use ibo_core::{EvalContext, Objective, ObjectiveError};
#[cfg(feature = "ros2")]
use std::time::Duration;

/// `ibo ros2 ...`.
#[derive(Args, Debug)]
pub struct Ros2Args {
    #[command(subcommand)]
    command: Ros2Command,
}

#[derive(Subcommand, Debug)]
enum Ros2Command {
    /// Run an environment node: episodes of a task for parameters received over ROS2.
    Env(EnvNodeArgs),
}

#[derive(Args, Debug)]
struct EnvNodeArgs {
    /// Task to run: cartpole | reacher | panda | cartpole-halton | reacher-near |
    /// panda-cartesian.
    #[arg(long, value_parser = Choice::<TaskArg>::new("task"))]
    env: TaskArg,
    /// ROS2 namespace of the topics.
    #[arg(long, default_value = "/ibo")]
    namespace: String,
    /// Seed of every episode's start state (default: the task's reference seed).
    #[arg(long)]
    seed: Option<u64>,
    /// Also publish each rollout's trace as JSON on NS/episode/trace.
    #[arg(long)]
    publish_trace: bool,
    /// Name of this node among several robots of one session: it then takes its episodes
    /// from NS/env/NAME/parameters and announces itself every second on NS/env/announce, so
    /// `ibo optimize --env ros2 --workers N` can run episodes on several nodes at once and
    /// replace one that dies. Without it, the node serves NS/episode/parameters alone.
    #[arg(long)]
    name: Option<String>,
    /// Exit after running this many episodes (default: run until killed).
    #[arg(long)]
    episodes: Option<usize>,
    /// Testing: after this many episodes, exit with status 3 on the next new episode without
    /// answering it, as a crash mid-episode would.
    #[arg(long, hide = true)]
    crash_after: Option<usize>,
}

#[cfg(not(feature = "ros2"))]
const NO_FEATURE: &str = "this ibo was built without ROS2 support; rebuild it with \
    `cargo build --release -p ibo-cli --features ros2`";

/// Connects to the environment nodes' topics for a theta of length `dimension`, one episode
/// at a time (`ibo serve --env ros2`).
pub fn connect(args: &Ros2EnvArgs, dimension: usize) -> Result<RemoteObjective> {
    #[cfg(feature = "ros2")]
    {
        Ok(RemoteObjective(Box::new(pool_of(args, dimension, 1)?)))
    }
    #[cfg(not(feature = "ros2"))]
    {
        pool(args, dimension, 1)?;
        unreachable!("pool() fails without the ros2 feature")
    }
}

/// The environment nodes' topics for `capacity` episodes at once of a theta of length
/// `dimension`: identified nodes and the node without a name (`ibo_ros2::pool`).
pub fn pool(
    args: &Ros2EnvArgs,
    dimension: usize,
    capacity: usize,
) -> Result<Box<dyn ConcurrentObjective + Send>> {
    #[cfg(feature = "ros2")]
    {
        Ok(Box::new(ReportingPool(Box::new(pool_of(args, dimension, capacity)?))))
    }
    #[cfg(not(feature = "ros2"))]
    {
        positive_seconds(args.episode_timeout, "--episode-timeout")?;
        positive_seconds(args.resend_interval, "--resend-interval")?;
        positive_seconds(args.node_timeout, "--node-timeout")?;
        let _ = (dimension, capacity);
        bail!("{NO_FEATURE}")
    }
}

#[cfg(feature = "ros2")]
fn pool_of(
    args: &Ros2EnvArgs,
    dimension: usize,
    capacity: usize,
) -> Result<ibo_ros2::EnvironmentPool> {
    let mut config = ibo_ros2::PoolConfig::new(dimension);
    config.namespace = args.namespace.clone();
    config.capacity = capacity;
    config.episode_timeout = positive_seconds(args.episode_timeout, "--episode-timeout")?;
    config.resend_interval = positive_seconds(args.resend_interval, "--resend-interval")?;
    config.node_timeout = positive_seconds(args.node_timeout, "--node-timeout")?;
    Ok(ibo_ros2::EnvironmentPool::connect(config)?)
}

/// The pool, reporting nodes joining and gone, re-sends and dropped replies on stderr.
#[cfg(feature = "ros2")]
struct ReportingPool(Box<ibo_ros2::EnvironmentPool>);

#[cfg(feature = "ros2")]
impl ReportingPool {
    fn report(&mut self) {
        for event in self.0.drain_events() {
            eprintln!("ros2: {}", describe(&event));
        }
    }
}

#[cfg(feature = "ros2")]
impl ConcurrentObjective for ReportingPool {
    fn capacity(&self) -> usize {
        self.0.capacity()
    }

    fn submit(
        &mut self,
        x: &[f64],
        context: &EvalContext,
    ) -> std::result::Result<(), ObjectiveError> {
        let result = self.0.submit(x, context);
        self.report();
        result
    }

    fn wait(&mut self) -> std::result::Result<ibo_core::objective::Completion, ObjectiveError> {
        let result = self.0.wait();
        self.report();
        result
    }

    fn describe(&self) -> String {
        ConcurrentObjective::describe(self.0.as_ref())
    }
}

/// The ROS2 decision maker on `namespace`, skipping a query after `timeout` seconds.
pub fn decision_maker(
    namespace: &str,
    timeout: f64,
) -> Result<Box<dyn ibo_interactive::DecisionMaker>> {
    let timeout = positive_seconds(timeout, "--dm-timeout")?;
    #[cfg(feature = "ros2")]
    {
        let dm = ibo_ros2::RemoteDecisionMaker::connect(namespace, timeout)?;
        Ok(Box::new(ReportingDm(dm)))
    }
    #[cfg(not(feature = "ros2"))]
    {
        let _ = (namespace, timeout);
        bail!("{NO_FEATURE}")
    }
}

/// The `--env ros2` objective of `ibo serve`: J(theta) from an environment node, one episode
/// at a time, reporting re-sends, nodes and dropped replies on stderr.
#[cfg(feature = "ros2")]
pub struct RemoteObjective(Box<ibo_ros2::EnvironmentPool>);
/// The `--env ros2` objective (never built without the `ros2` feature).
#[cfg(not(feature = "ros2"))]
pub struct RemoteObjective(std::convert::Infallible);

impl Objective for RemoteObjective {
    fn evaluate(
        &mut self,
        x: &[f64],
        context: &EvalContext,
    ) -> std::result::Result<f64, ObjectiveError> {
        #[cfg(feature = "ros2")]
        {
            let result = Objective::evaluate(self.0.as_mut(), x, context);
            for event in self.0.drain_events() {
                eprintln!("ros2: {}", describe(&event));
            }
            result
        }
        #[cfg(not(feature = "ros2"))]
        {
            let _ = (x, context);
            match self.0 {}
        }
    }

    fn describe(&self) -> String {
        "the ROS2 environment".into()
    }
}

#[cfg(feature = "ros2")]
fn describe(event: &ibo_ros2::Event) -> String {
    use ibo_ros2::Event;
    match event {
        Event::Resent { episode, new_subscriber: true } => {
            format!("an environment node (re)joined; sent episode {episode} again")
        }
        Event::Resent { episode, new_subscriber: false } => {
            format!("no reply yet; sent episode {episode} again")
        }
        Event::Ignored { episode, expected: u64::MAX } => {
            format!("dropped a reply for episode {episode}, which is not in flight")
        }
        Event::Ignored { episode, expected } => {
            format!("dropped a reply for episode {episode} while waiting for {expected}")
        }
        Event::Joined { node, again: false } => format!("environment node {node} joined"),
        Event::Joined { node, again: true } => format!("environment node {node} is back"),
        Event::Lost { node, episode: Some(episode), reason } => {
            format!("environment node {node} is gone ({reason}) with episode {episode}")
        }
        Event::Lost { node, episode: None, reason } => {
            format!("environment node {node} is gone ({reason})")
        }
        Event::Malformed(text) => format!("dropped a malformed message: {text}"),
    }
}

/// The ROS2 decision maker, reporting rejected answers and timeouts on stderr.
#[cfg(feature = "ros2")]
struct ReportingDm(ibo_ros2::RemoteDecisionMaker);

#[cfg(feature = "ros2")]
impl ibo_interactive::DecisionMaker for ReportingDm {
    fn respond(&mut self, query: &ibo_interactive::Query) -> ibo_interactive::Reply {
        let reply = self.0.respond(query);
        for event in self.0.drain_events() {
            match event {
                ibo_ros2::DmEvent::Rejected { query_id, reason } => {
                    eprintln!("ros2: rejected the answer to query {query_id}: {reason}")
                }
                ibo_ros2::DmEvent::TimedOut { query_id } => {
                    eprintln!("ros2: no answer to query {query_id}; skipped")
                }
            }
        }
        reply
    }
}

/// `ibo ros2 env`: serves episodes until killed (or `--episodes`), one line per episode.
pub fn run(args: Ros2Args) -> Result<()> {
    let Ros2Command::Env(args) = args.command;
    let task = ibo_envs::TaskName::from(args.env).task();
    #[cfg(feature = "ros2")]
    {
        serve(task, &args)
    }
    #[cfg(not(feature = "ros2"))]
    {
        let _ = task;
        bail!("{NO_FEATURE}")
    }
}

#[cfg(feature = "ros2")]
fn serve(task: ibo_envs::Task, args: &EnvNodeArgs) -> Result<()> {
    use ibo_ros2::{EnvironmentNode, EnvironmentNodeConfig, Served};
    use std::io::Write;
    /// Exit status of `--crash-after`.
    const CRASH_STATUS: i32 = 3;
    let config = EnvironmentNodeConfig {
        namespace: args.namespace.clone(),
        seed: args.seed,
        publish_trace: args.publish_trace,
        name: args.name.clone(),
    };
    let name = task.name().to_string();
    let mut node = EnvironmentNode::new(task, &config)?;
    let topics = node.topics().clone();
    eprintln!(
        "ibo ros2 env: {name} on {} -> {} (ROS_DOMAIN_ID {})",
        node.parameters_topic().ros,
        topics.episode_return.ros,
        ibo_ros2::node::domain_id()?
    );
    let mut ran = 0;
    let stdout = std::io::stdout();
    loop {
        if args.episodes.is_some_and(|n| ran >= n) {
            // Acknowledged is not yet taken: a reader may drop what it has not taken when
            // the writer's participant leaves, so stay a moment longer.
            node.flush(Duration::from_secs(5));
            std::thread::sleep(Duration::from_secs(1));
            return Ok(());
        }
        let crash_next = args.crash_after.is_some_and(|n| ran >= n);
        let served = if crash_next {
            // Read the next parameters without answering, then die.
            if node.take_parameters()? {
                eprintln!("ibo ros2 env: crashing on purpose (--crash-after)");
                std::process::exit(CRASH_STATUS);
            }
            std::thread::sleep(Duration::from_millis(2));
            continue;
        } else {
            node.poll_wait(Duration::from_millis(200))?
        };
        let mut out = stdout.lock();
        for item in served {
            match item {
                Served::Ran { episode, episode_return } => {
                    ran += 1;
                    writeln!(out, "episode {episode}: return {episode_return:.6}")?;
                }
                Served::Repeated { episode } => {
                    writeln!(out, "episode {episode}: repeated, answered from the cache")?
                }
                Served::Failed { episode, message } => {
                    writeln!(out, "episode {episode}: failed: {message}")?
                }
                Served::Malformed(text) => eprintln!("ibo ros2 env: dropped: {text}"),
            }
        }
        out.flush()?;
    }
}
