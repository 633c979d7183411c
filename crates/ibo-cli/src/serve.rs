//! `ibo serve` (the web GUI as the decision maker) and `ibo session` (summary and export of a
//! session file). Both only parse arguments and call `ibo_web`.

use crate::args::{MetricArgs, Ros2EnvArgs};
use crate::choices::{Choice, EnvArg, InteractiveModeArg};
use anyhow::{Context, Result};
use clap::Args;
use ibo_envs::TaskName;
use ibo_interactive::Mode;
use ibo_web::{ServeOptions, Server, SessionStore, SpecRequest, SqliteStore};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct ServeArgs {
    /// A shipped task (cartpole, the default, reacher, panda, cartpole-halton, reacher-near,
    /// panda-cartesian), or `ros2`: episodes run on an environment node over ROS2 topics
    /// (`ibo ros2 env`, or a robot; needs --ros2-task and a build with `--features ros2`).
    #[arg(long, value_parser = Choice::<EnvArg>::new("environment"))]
    pub env: Option<EnvArg>,
    #[command(flatten)]
    pub ros2: Ros2EnvArgs,
    /// preference | shaping | mixture (default mixture).
    #[arg(long, value_parser = Choice::<InteractiveModeArg>::new("mode"))]
    pub mode: Option<InteractiveModeArg>,
    #[command(flatten)]
    pub metric: MetricArgs,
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
    /// Episodes at once: rollouts of the local simulator on as many threads, or with --env
    /// ros2 episodes on several environment nodes (`ibo ros2 env --name`). The page lists the
    /// episodes in flight; queries are asked while they run.
    #[arg(long, default_value_t = 1)]
    pub workers: usize,
}

impl ServeArgs {
    /// The local task the session is about: --env, or --ros2-task with --env ros2.
    fn task_name(&self) -> Result<Option<TaskName>> {
        match (self.env, self.ros2.ros2_task) {
            (Some(EnvArg::Ros2), Some(task)) => Ok(Some(task.into())),
            (Some(EnvArg::Ros2), None) => anyhow::bail!(
                "--env ros2 needs --ros2-task NAME (a task of `ibo env`): the remote environment's \
                 task gives the bounds and what the page draws"
            ),
            (_, Some(_)) => anyhow::bail!("--ros2-task goes with --env ros2"),
            (env, None) => Ok(env.and_then(EnvArg::task)),
        }
    }

    /// With --env ros2, the objective that sends each episode to an environment node: one
    /// at a time, or `--workers` at once.
    fn objective(
        &self,
        dimension: usize,
    ) -> Result<(Option<ibo_web::SharedObjective>, Option<ibo_web::SharedConcurrent>)> {
        if self.env != Some(EnvArg::Ros2) {
            return Ok((None, None));
        }
        self.ros2.space(None)?;
        if self.workers > 1 {
            let pool = crate::ros2::pool(&self.ros2, dimension, self.workers)?;
            return Ok((None, Some(ibo_web::SharedConcurrent::new(pool))));
        }
        let objective = crate::ros2::connect(&self.ros2, dimension)?;
        Ok((Some(ibo_web::SharedObjective::new(Box::new(objective))), None))
    }

    /// The settings given. `stored` is the metric of the session file being resumed, if any:
    /// the metric's flags are read over it ([`MetricArgs::metric_over`]).
    fn request(&self, stored: Option<&ibo_interactive::MetricConfig>) -> Result<SpecRequest> {
        Ok(SpecRequest {
            env: self.task_name()?.map(|t| t.name().to_string()),
            mode: self.mode.map(Mode::from),
            metric: self.metric.metric_over(stored)?,
            episodes: self.episodes,
            initial_points: self.init,
            candidates: self.candidates,
            seed: self.seed,
            sigma_pref: self.metric.sigma_pref,
        })
    }
}

/// Says so on stderr when a new session's regular metric would first ask after its last
/// episode (the episodes would run, and nobody would be asked).
fn note_first_query(request: &SpecRequest, env: &TaskName) {
    let metric = request.metric.clone().unwrap_or_else(ibo_interactive::MetricConfig::regular);
    let initial = request.initial_points.unwrap_or(10);
    let episodes = request.episodes.unwrap_or_else(|| ibo_web::default_episodes(env.name()));
    // Episodes within the design are refused when the session is made; no note before that.
    if episodes <= initial {
        return;
    }
    if let Some(first) = metric.first_query(initial).filter(|&first| first >= episodes) {
        // Episodes as the page counts them, from 1.
        eprintln!(
            "note: the regular metric asks first at episode {}, and the session has {episodes} \
             episodes: you will not be asked; give --episodes {} or more, or a smaller --every",
            first + 1,
            first + 1
        );
    }
}

/// The flag of a setting the web library names (`None`: the CLI has no flag for it).
fn flag(setting: ibo_web::Setting) -> Option<&'static str> {
    use ibo_web::Setting;
    Some(match setting {
        Setting::Env => "--env",
        Setting::Mode => "--mode",
        Setting::Metric => {
            "--metric and its --every, --epsilon, --window, --threshold, --relative-to"
        }
        Setting::Episodes => "--episodes",
        Setting::InitialPoints => "--init",
        Setting::Candidates => "--candidates",
        Setting::Seed => "--seed",
        Setting::SigmaPref => "--sigma-pref",
        Setting::Session => "--session FILE",
        Setting::Host => "--host, with --token TOKEN",
        Setting::Token => "--token",
        Setting::Port => "--port",
        Setting::BodyLimit => return None,
    })
}

/// The web library's error in the CLI's words: the setting it names gets its flag.
fn with_flags(error: ibo_web::Error) -> anyhow::Error {
    match error.setting().and_then(flag) {
        Some(flag) => anyhow::anyhow!("{error} [{flag}]"),
        None => error.into(),
    }
}

pub fn run(args: ServeArgs) -> Result<()> {
    if args.mode == Some(InteractiveModeArg::Shaping) && args.metric.sigma_pref.is_some() {
        return Err(crate::dropped_flags(
            &["--sigma-pref"],
            "--mode preference and mixture (how a preference narrows the proposal), and --mode \
             shaping has no preferences",
            "",
        ));
    }
    let stray: Vec<&str> = args.ros2.given().into_iter().filter(|f| *f != "--ros2-task").collect();
    if args.env != Some(EnvArg::Ros2) && !stray.is_empty() {
        return Err(crate::dropped_flags(&stray, crate::optimize::ROS2_ENV, ""));
    }
    let env = args.task_name()?.unwrap_or(TaskName::Cartpole);
    let session =
        args.session.clone().unwrap_or_else(|| PathBuf::from(format!("ibo-{env}.sqlite")));
    // A file that cannot be read is reported when the server opens it.
    let stored = session
        .exists()
        .then(|| SqliteStore::inspect(&session).ok())
        .flatten()
        .map(|store| store.spec().session.metric.clone());
    let request = args.request(stored.as_ref())?;
    if stored.is_none() {
        note_first_query(&request, &env);
    }
    let mut options = ServeOptions::new(session.clone(), request);
    options.host = args.host.clone();
    options.port = args.port;
    options.token = args.token.clone();
    options.handle_ctrl_c = true;
    if args.workers == 0 {
        anyhow::bail!("--workers must be at least 1 (episodes at once)");
    }
    (options.objective, options.concurrent) = args.objective(env.task().dimension())?;
    options.workers = args.workers;
    let server = Server::start(options).map_err(with_flags)?;
    let state = match (server.created(), server.restarted_in_flight()) {
        (true, _) => "new session".to_string(),
        (false, 0) => format!("resumed after {} episodes", server.completed()),
        (false, 1) => format!(
            "resumed after {} episodes; the one that was in flight runs again first",
            server.completed()
        ),
        (false, n) => format!(
            "resumed after {} episodes; the {n} that were in flight run again first",
            server.completed()
        ),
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

/// Writes an export to `path` without ever replacing the session file (or its `-wal` and
/// `-shm`) or another SQLite database: the text goes to a temporary file beside `path` and is
/// renamed into place.
fn write_export(path: &std::path::Path, session: &std::path::Path, text: &str) -> Result<()> {
    let canonical = |p: &std::path::Path| std::fs::canonicalize(p).ok();
    if let (Some(out), Some(session)) = (canonical(path), canonical(session)) {
        let name = session.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
        let guarded = [
            session.clone(),
            session.with_file_name(format!("{name}-wal")),
            session.with_file_name(format!("{name}-shm")),
        ];
        if guarded.contains(&out) {
            anyhow::bail!(
                "{} is the session file (or its journal); write the export to another file",
                path.display()
            );
        }
    }
    if let Ok(head) = std::fs::read(path).map(|b| b.into_iter().take(16).collect::<Vec<u8>>()) {
        if head == b"SQLite format 3\0" {
            anyhow::bail!(
                "{} is an SQLite database; it is left untouched: write the export to another file",
                path.display()
            );
        }
    }
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path.file_name().context("the export path names no file")?;
    let temporary =
        folder.join(format!(".{}.writing-{}", name.to_string_lossy(), std::process::id()));
    std::fs::write(&temporary, text)
        .and_then(|()| std::fs::rename(&temporary, path))
        .inspect_err(|_| {
            let _ = std::fs::remove_file(&temporary);
        })
        .with_context(|| format!("cannot write {}", path.display()))
}

pub fn run_session(args: SessionArgs) -> Result<()> {
    let store = SqliteStore::inspect(&args.file).map_err(with_flags)?;
    let events = store.events()?;
    print!("{}", ibo_web::export::summary(store.spec(), store.info(), &events));
    if let Some(path) = &args.csv {
        write_export(path, &args.file, &ibo_web::export::csv(store.spec(), &events))?;
        println!("wrote {}", path.display());
    }
    if let Some(path) = &args.json {
        let json = ibo_web::export::json(store.spec(), store.info(), &events);
        write_export(path, &args.file, &serde_json::to_string_pretty(&json)?)?;
        println!("wrote {}", path.display());
    }
    Ok(())
}
