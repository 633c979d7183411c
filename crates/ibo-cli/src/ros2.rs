//! ROS2 in the CLI: `ibo ros2 env` (an environment node) and the `--env ros2` objective of
//! `ibo optimize`. The DDS code lives in `ibo-ros2`, behind the cargo feature `ros2`; without
//! it these commands explain how to rebuild.

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use ibo_core::Space;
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
    /// Task to run: cartpole | reacher | panda.
    #[arg(long)]
    env: String,
    /// ROS2 namespace of the topics.
    #[arg(long, default_value = "/ibo")]
    namespace: String,
    /// Seed of every episode's start state (default: the task's reference seed).
    #[arg(long)]
    seed: Option<u64>,
    /// Also publish each rollout's trace as JSON on NS/episode/trace.
    #[arg(long)]
    publish_trace: bool,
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

/// The `--env ros2` options of `ibo optimize`.
#[derive(Args, Debug)]
pub struct RemoteArgs {
    /// Environment: `ros2` evaluates each episode on an environment node over ROS2 topics
    /// (`ibo ros2 env`, or a robot). Needs --ros2-task or --bounds.
    #[arg(long, conflicts_with_all = ["function", "objective_cmd"])]
    pub env: Option<String>,
    /// ROS2 namespace of the topics (with --env ros2).
    #[arg(long, default_value = "/ibo", requires = "env")]
    pub namespace: String,
    /// Seconds to wait for each episode's return (with --env ros2).
    #[arg(long, default_value_t = 60.0, requires = "env")]
    pub episode_timeout: f64,
    /// Seconds without a reply after which the parameters are sent again (with --env ros2).
    #[arg(long, default_value_t = 5.0, requires = "env")]
    pub resend_interval: f64,
    /// The remote environment's task (cartpole | reacher | panda): gives the bounds, the
    /// parameter names and the simulated DM's reference. Otherwise give --bounds.
    #[arg(long, requires = "env")]
    pub ros2_task: Option<String>,
    /// Decision maker of the interactive modes: `simulated` (default) or `ros2`, which
    /// publishes each query on NS/dm/query and waits for the answer on NS/dm/answer.
    #[arg(long, default_value = "simulated")]
    pub dm: String,
    /// Seconds to wait for a ROS2 decision maker's answer before skipping the query.
    #[arg(long, default_value_t = 300.0)]
    pub dm_timeout: f64,
}

fn positive_seconds(value: f64, flag: &str) -> Result<Duration> {
    if !(value.is_finite() && value > 0.0) {
        bail!("{flag} must be a positive number of seconds, got {value}");
    }
    Ok(Duration::from_secs_f64(value))
}

impl RemoteArgs {
    /// True if `--env` was given.
    pub fn is_set(&self) -> bool {
        self.env.is_some()
    }

    /// True if the interactive modes should ask over ROS2.
    pub fn remote_dm(&self) -> Result<bool> {
        match self.dm.as_str() {
            "simulated" => Ok(false),
            "ros2" => Ok(true),
            other => bail!("--dm takes `simulated` or `ros2`, got `{other}`"),
        }
    }

    /// The search space (from --ros2-task, or --bounds) and the task's reference point.
    pub fn space(&self, bounds: Option<&str>) -> Result<(Space, Option<Vec<f64>>)> {
        match self.env.as_deref() {
            Some("ros2") => {}
            Some(other) => {
                bail!("--env takes `ros2` (an environment node over ROS2), got `{other}`")
            }
            None => bail!("give --env ros2"),
        }
        positive_seconds(self.episode_timeout, "--episode-timeout")?;
        positive_seconds(self.resend_interval, "--resend-interval")?;
        match (&self.ros2_task, bounds) {
            (Some(_), Some(_)) => bail!("give either --ros2-task or --bounds, not both"),
            (Some(name), None) => {
                let task = ibo_envs::task(name).context("--ros2-task")?;
                let parameters = task
                    .parameter_bounds()
                    .into_iter()
                    .map(|(name, lo, hi)| ibo_core::space::Parameter::new(name, lo, hi))
                    .collect();
                Ok((Space::new(parameters)?, Some(task.x_ref().to_vec())))
            }
            (None, Some(text)) => Ok((Space::parse_bounds(text)?, None)),
            (None, None) => bail!(
                "--env ros2 needs the remote environment's bounds: --ros2-task NAME \
                 (cartpole, reacher, panda) or --bounds \"lo:hi,lo:hi,...\""
            ),
        }
    }

    /// Connects to the topics for a theta of length `dimension`.
    pub fn connect(&self, dimension: usize) -> Result<RemoteObjective> {
        #[cfg(feature = "ros2")]
        {
            let mut config = ibo_ros2::RemoteEnvironmentConfig::new(dimension);
            config.namespace = self.namespace.clone();
            config.episode_timeout = positive_seconds(self.episode_timeout, "--episode-timeout")?;
            config.resend_interval = positive_seconds(self.resend_interval, "--resend-interval")?;
            let remote = ibo_ros2::RemoteEnvironment::connect(config)?;
            Ok(RemoteObjective(Box::new(remote)))
        }
        #[cfg(not(feature = "ros2"))]
        {
            let _ = dimension;
            bail!("{NO_FEATURE}")
        }
    }

    /// The ROS2 decision maker.
    pub fn decision_maker(&self) -> Result<Box<dyn ibo_interactive::DecisionMaker>> {
        let timeout = positive_seconds(self.dm_timeout, "--dm-timeout")?;
        #[cfg(feature = "ros2")]
        {
            let dm = ibo_ros2::RemoteDecisionMaker::connect(&self.namespace, timeout)?;
            Ok(Box::new(ReportingDm(dm)))
        }
        #[cfg(not(feature = "ros2"))]
        {
            let _ = timeout;
            bail!("{NO_FEATURE}")
        }
    }
}

/// The `--env ros2` objective: J(theta) from an environment node.
#[cfg(feature = "ros2")]
pub struct RemoteObjective(Box<ibo_ros2::RemoteEnvironment>);
/// The `--env ros2` objective (never built without the `ros2` feature).
#[cfg(not(feature = "ros2"))]
pub struct RemoteObjective(std::convert::Infallible);

impl RemoteObjective {
    /// J(theta), reporting re-sends and dropped replies on stderr.
    pub fn evaluate(&mut self, x: &[f64]) -> Result<f64> {
        #[cfg(feature = "ros2")]
        {
            let result = self.0.evaluate(x);
            for event in self.0.drain_events() {
                eprintln!("ros2: {}", describe(&event));
            }
            Ok(result?)
        }
        #[cfg(not(feature = "ros2"))]
        {
            let _ = x;
            match self.0 {}
        }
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
        Event::Ignored { episode, expected } => {
            format!("dropped a reply for episode {episode} while waiting for {expected}")
        }
        Event::Malformed(text) => format!("dropped a malformed message: {text}"),
    }
}

/// The ROS2 decision maker, reporting rejected answers and timeouts on stderr.
#[cfg(feature = "ros2")]
struct ReportingDm(ibo_ros2::RemoteDecisionMaker);

#[cfg(feature = "ros2")]
impl ibo_interactive::DecisionMaker for ReportingDm {
    fn query(&mut self, query: &ibo_interactive::Query) -> ibo_interactive::Feedback {
        let feedback = self.0.query(query);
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
        feedback
    }
}

/// `ibo ros2 env`: serves episodes until killed (or `--episodes`), one line per episode.
pub fn run(args: Ros2Args) -> Result<()> {
    let Ros2Command::Env(args) = args.command;
    let task = ibo_envs::task(&args.env).context("--env")?;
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
    };
    let name = task.name().to_string();
    let mut node = EnvironmentNode::new(task, &config)?;
    let topics = node.topics().clone();
    eprintln!(
        "ibo ros2 env: {name} on {} -> {} (ROS_DOMAIN_ID {})",
        topics.parameters.ros,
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
