//! `ibo serve` (the web GUI as the decision maker) and `ibo session` (summary and export of a
//! session file). Both only parse arguments and call `ibo_web`.

use anyhow::{Context, Result};
use clap::Args;
use ibo_interactive::MetricConfig;
use ibo_web::{ServeOptions, Server, SessionStore, SpecRequest, SqliteStore};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct ServeArgs {
    /// cartpole | reacher | panda (default cartpole), or `ros2`: episodes run on an
    /// environment node over ROS2 topics (`ibo ros2 env`, or a robot; needs --ros2-task and a
    /// build with `--features ros2`).
    #[arg(long)]
    pub env: Option<String>,
    /// With --env ros2: the remote environment's task (cartpole | reacher | panda), which gives
    /// the bounds, the parameter names and what the page draws.
    #[arg(long)]
    pub ros2_task: Option<String>,
    /// With --env ros2: namespace of the topics.
    #[arg(long, default_value = "/ibo")]
    pub namespace: String,
    /// With --env ros2: seconds to wait for each episode's return.
    #[arg(long, default_value_t = 60.0)]
    pub episode_timeout: f64,
    /// With --env ros2: seconds without a reply after which the parameters are sent again.
    #[arg(long, default_value_t = 5.0)]
    pub resend_interval: f64,
    /// preference | shaping | mixture (default mixture).
    #[arg(long)]
    pub mode: Option<String>,
    /// When to ask you: random | regular | improvement (default regular).
    #[arg(long)]
    pub metric: Option<String>,
    /// Random metric: ask when a uniform draw exceeds epsilon, in [0, 1].
    #[arg(long, allow_negative_numbers = true)]
    pub epsilon: Option<f64>,
    /// Regular metric: ask every N episodes (default 25).
    #[arg(long)]
    pub every: Option<usize>,
    /// Improvement metric: window in episodes.
    #[arg(long)]
    pub window: Option<usize>,
    /// Improvement metric: ask when the relative improvement per episode falls below this.
    #[arg(long, allow_negative_numbers = true)]
    pub threshold: Option<f64>,
    /// Episodes of the session (default 150 for cartpole, 50 otherwise).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Quasi-random initial episodes before the GP takes over (default 10).
    #[arg(long)]
    pub init: Option<usize>,
    /// Acquisition candidates per ask (default 1024).
    #[arg(long)]
    pub candidates: Option<usize>,
    /// Seed of the optimizer, the metric and the episodes' start states (default 0).
    #[arg(long)]
    pub seed: Option<u64>,
    /// sigma_pref of eq. 9: variance of a preferred parameter in unit-cube units (default 0.01).
    #[arg(long, allow_negative_numbers = true)]
    pub sigma_pref: Option<f64>,
    /// Session file: resumed if it exists, created otherwise (default ./ibo-ENV.sqlite).
    #[arg(long)]
    pub session: Option<PathBuf>,
    /// Port (0 picks a free one).
    #[arg(long, default_value_t = 8080)]
    pub port: u16,
    /// Address to listen on. Anything but loopback needs --token.
    #[arg(long, default_value = "127.0.0.1")]
    pub host: String,
    /// Access token every request must carry (the printed URL does).
    #[arg(long)]
    pub token: Option<String>,
}

impl ServeArgs {
    /// The metric from --metric and its options; `None` when none of them is given.
    fn metric(&self) -> Result<Option<MetricConfig>> {
        let given = self.metric.is_some()
            || self.epsilon.is_some()
            || self.every.is_some()
            || self.window.is_some()
            || self.threshold.is_some();
        if !given {
            return Ok(None);
        }
        let name = self.metric.as_deref().unwrap_or("regular");
        let metric = match name.parse::<MetricConfig>().context("--metric")? {
            MetricConfig::Random { epsilon } => {
                MetricConfig::Random { epsilon: self.epsilon.unwrap_or(epsilon) }
            }
            MetricConfig::Regular { every } => {
                MetricConfig::Regular { every: self.every.unwrap_or(every) }
            }
            MetricConfig::Improvement { window, threshold } => MetricConfig::Improvement {
                window: self.window.unwrap_or(window),
                threshold: self.threshold.unwrap_or(threshold),
            },
        };
        Ok(Some(metric))
    }

    /// The local task the session is about: --env, or --ros2-task with --env ros2.
    fn task_name(&self) -> Result<Option<String>> {
        match (self.env.as_deref(), &self.ros2_task) {
            (Some("ros2"), Some(task)) => Ok(Some(task.clone())),
            (Some("ros2"), None) => anyhow::bail!(
                "--env ros2 needs --ros2-task cartpole|reacher|panda: the remote environment's \
                 task gives the bounds and what the page draws"
            ),
            (_, Some(_)) => anyhow::bail!("--ros2-task goes with --env ros2"),
            (env, None) => Ok(env.map(str::to_string)),
        }
    }

    /// With --env ros2, the evaluator that sends each episode to an environment node.
    fn evaluator(&self, dimension: usize) -> Result<Option<ibo_web::SharedEvaluator>> {
        if self.env.as_deref() != Some("ros2") {
            return Ok(None);
        }
        let remote = crate::ros2::RemoteArgs {
            env: Some("ros2".into()),
            namespace: self.namespace.clone(),
            episode_timeout: self.episode_timeout,
            resend_interval: self.resend_interval,
            ros2_task: self.ros2_task.clone(),
            dm: "simulated".into(),
            dm_timeout: 300.0,
        };
        remote.space(None)?;
        let objective = remote.connect(dimension)?;
        let evaluator = RemoteEvaluator { objective, namespace: self.namespace.clone() };
        Ok(Some(ibo_web::SharedEvaluator::new(Box::new(evaluator))))
    }

    fn request(&self) -> Result<SpecRequest> {
        Ok(SpecRequest {
            env: self.task_name()?,
            mode: self.mode.as_deref().map(str::parse).transpose().context("--mode")?,
            metric: self.metric()?,
            episodes: self.episodes,
            initial_points: self.init,
            candidates: self.candidates,
            seed: self.seed,
            sigma_pref: self.sigma_pref,
        })
    }
}

/// Episodes on an environment node over ROS2 (`ibo serve --env ros2`).
struct RemoteEvaluator {
    objective: crate::ros2::RemoteObjective,
    namespace: String,
}

impl ibo_web::Evaluator for RemoteEvaluator {
    fn evaluate(&mut self, x: &[f64], _seed: u64) -> std::result::Result<f64, String> {
        self.objective.evaluate(x).map_err(|error| format!("{error:#}"))
    }

    fn describe(&self) -> String {
        format!("an environment node over ROS2 topics in {}", self.namespace)
    }
}

pub fn run(args: ServeArgs) -> Result<()> {
    let request = args.request()?;
    let env = args.task_name()?.unwrap_or_else(|| "cartpole".into());
    let session =
        args.session.clone().unwrap_or_else(|| PathBuf::from(format!("ibo-{env}.sqlite")));
    let mut options = ServeOptions::new(session.clone(), request);
    options.host = args.host.clone();
    options.port = args.port;
    options.token = args.token.clone();
    options.handle_ctrl_c = true;
    options.evaluator = args.evaluator(ibo_envs::task(&env)?.dimension())?;
    let server = Server::start(options)?;
    let state = if server.created() {
        "new session".to_string()
    } else {
        format!("resumed after {} episodes", server.completed())
    };
    println!("ibo serve: {} ({state})", session.display());
    println!("open {}", server.url());
    println!("press Ctrl-C to stop; every answer and episode is saved as it happens");
    server.wait();
    Ok(())
}

#[derive(Args, Debug)]
pub struct SessionArgs {
    /// The session file written by `ibo serve`.
    pub file: PathBuf,
    /// Write one CSV line per episode to this file.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Write the whole session (settings, log, episodes) as JSON to this file.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

pub fn run_session(args: SessionArgs) -> Result<()> {
    let store = SqliteStore::open(&args.file)?;
    let events = store.events()?;
    print!("{}", ibo_web::export::summary(store.spec(), store.info(), &events));
    if let Some(path) = &args.csv {
        std::fs::write(path, ibo_web::export::csv(store.spec(), &events))
            .with_context(|| format!("cannot write {}", path.display()))?;
        println!("wrote {}", path.display());
    }
    if let Some(path) = &args.json {
        let json = ibo_web::export::json(store.spec(), store.info(), &events);
        std::fs::write(path, serde_json::to_string_pretty(&json)?)
            .with_context(|| format!("cannot write {}", path.display()))?;
        println!("wrote {}", path.display());
    }
    Ok(())
}
