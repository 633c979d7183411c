//! Starting and stopping the server: validated options, the store, the restored loop, the
//! driver thread and the HTTP runtime.

use crate::api::{self, App};
use crate::driver::{Driver, Shared};
use crate::error::{invalid, Error, Result, Setting};
use crate::objective::{SharedConcurrent, SharedObjective};
use crate::replay::{restore, Restored};
use crate::spec::SpecRequest;
use crate::sqlite::SqliteStore;
use crate::store::SessionStore;
use serde_json::json;
use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;
use std::time::Duration;

/// Default largest request body, bytes (an answer for 15 parameters is about 600 bytes).
pub const DEFAULT_BODY_LIMIT: usize = 64 * 1024;

/// What `ibo serve` was asked to do; [`Server::start`] validates it.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// The session file: resumed if it exists, created otherwise.
    pub session: PathBuf,
    /// The session's settings (checked against a resumed file's).
    pub request: SpecRequest,
    /// An IP address or `localhost`. A non-loopback address needs `token`.
    pub host: String,
    /// 0 picks a free port.
    pub port: u16,
    /// When set, every request must carry it (header, `?token=` or cookie).
    pub token: Option<String>,
    /// Largest accepted request body, bytes.
    pub body_limit: usize,
    /// Stop on Ctrl-C (the CLI); tests stop with [`Server::shutdown`].
    pub handle_ctrl_c: bool,
    /// Where returns come from; `None` runs the task's own simulator.
    pub objective: Option<SharedObjective>,
    /// Or several episodes at once from here (several robots); takes precedence.
    pub concurrent: Option<SharedConcurrent>,
    /// Episodes of the task's own simulator at once, on as many threads (default 1, the
    /// paper's loop). Each start is then logged, and the page lists the episodes in flight.
    pub workers: usize,
}

impl ServeOptions {
    /// Loopback, a free port, no token, the default body limit.
    pub fn new(session: PathBuf, request: SpecRequest) -> Self {
        Self {
            session,
            request,
            host: "127.0.0.1".into(),
            port: 0,
            token: None,
            body_limit: DEFAULT_BODY_LIMIT,
            handle_ctrl_c: false,
            objective: None,
            concurrent: None,
            workers: 1,
        }
    }

    /// The address to bind, after the loopback/token rule.
    fn address(&self) -> Result<IpAddr> {
        let ip: IpAddr = if self.host.eq_ignore_ascii_case("localhost") {
            IpAddr::V4(Ipv4Addr::LOCALHOST)
        } else {
            self.host.parse().map_err(|_| {
                invalid(
                    Setting::Host,
                    format!("'{}' is not an IP address (e.g. 127.0.0.1)", self.host),
                )
            })?
        };
        if let Some(token) = &self.token {
            let safe = |c: char| c.is_ascii_alphanumeric() || "-._~".contains(c);
            if token.len() < 8 || !token.chars().all(safe) {
                return Err(invalid(
                    Setting::Token,
                    "use at least 8 characters from A-Z a-z 0-9 - . _ ~ (e.g. the output of \
                     `openssl rand -hex 16`)",
                ));
            }
        } else if !ip.is_loopback() {
            return Err(invalid(
                Setting::Host,
                format!(
                    "{ip} is reachable from other machines; give a token as well, so that only \
                     holders of the printed URL can answer"
                ),
            ));
        }
        if self.body_limit < 1024 {
            return Err(invalid(Setting::BodyLimit, "must be at least 1024 bytes"));
        }
        Ok(ip)
    }
}

/// How long a client may take to send a request's head (also while a kept-alive connection
/// waits for its next request): a slow or idle connection is closed after this.
pub const HEADER_READ_TIMEOUT: Duration = Duration::from_secs(10);

/// Accepts connections until the task is dropped; each is served by hyper's HTTP/1 with
/// [`HEADER_READ_TIMEOUT`], no Nagle delay on the small JSON replies.
async fn serve_connections(listener: tokio::net::TcpListener, router: axum::Router) {
    use hyper_util::rt::{TokioIo, TokioTimer};
    loop {
        let Ok((tcp, _)) = listener.accept().await else {
            tokio::time::sleep(Duration::from_millis(10)).await; // out of descriptors: retry
            continue;
        };
        let _ = tcp.set_nodelay(true);
        let service = hyper_util::service::TowerToHyperService::new(router.clone());
        tokio::spawn(async move {
            let _ = hyper::server::conn::http1::Builder::new()
                .timer(TokioTimer::new())
                .header_read_timeout(HEADER_READ_TIMEOUT)
                .serve_connection(TokioIo::new(tcp), service)
                .with_upgrades()
                .await;
        });
    }
}

/// A running server. Dropping it without [`Server::shutdown`] leaves it running until the
/// process ends.
pub struct Server {
    url: String,
    address: SocketAddr,
    created: bool,
    restored: Restored,
    restarted_in_flight: usize,
    shared: Arc<Shared>,
    driver: Option<JoinHandle<()>>,
    http: Option<JoinHandle<()>>,
    shutdown: Option<tokio::sync::oneshot::Sender<()>>,
}

impl Server {
    /// Validates the options, binds the port, opens (or creates) and restores the session,
    /// then starts the driver and the HTTP server. Nothing is written to an existing session
    /// file that fails a check.
    pub fn start(options: ServeOptions) -> Result<Self> {
        let ip = options.address()?;
        let listener = std::net::TcpListener::bind((ip, options.port)).map_err(|source| {
            Error::Listen { address: format!("{ip}:{}", options.port), source }
        })?;
        let address = listener
            .local_addr()
            .map_err(|source| Error::Io { what: "cannot read the bound address".into(), source })?;
        listener.set_nonblocking(true).map_err(|source| Error::Io {
            what: "cannot configure the listening socket".into(),
            source,
        })?;
        let path = &options.session;
        let (store, created) = SqliteStore::open_or_create(path, || options.request.build())?;
        if !created {
            options.request.check_against(store.spec(), path)?;
        }
        let spec = store.spec().clone();
        let events = store.events()?;
        let snapshot = store.snapshot()?;
        let (session, restored) = restore(&spec, &events, snapshot.as_ref())?;
        let task = Arc::new(spec.task()?);
        let shared = Arc::new(Shared::new(events, spec.episodes));
        let restarted_in_flight = shared.view.read().expect("view lock").in_flight.len();
        let info = store.info().clone();
        let session_info = session_info(&spec, &task, &info, path, &restored)?;
        let (commands, receiver) = mpsc::channel();
        let objective = options.objective.clone();
        let concurrent = options.concurrent.clone();
        let driver = Driver::new(
            session,
            Box::new(store),
            shared.clone(),
            receiver,
            objective,
            concurrent,
            options.workers,
        )?;
        let driver = std::thread::Builder::new()
            .name("ibo-session".into())
            .spawn(move || driver.run())
            .map_err(|source| Error::Io {
                what: "cannot start the session thread".into(),
                source,
            })?;
        let mut allowed_hosts = vec!["127.0.0.1".to_string(), "localhost".into(), "[::1]".into()];
        let bound = match ip {
            IpAddr::V6(v6) => format!("[{v6}]"),
            IpAddr::V4(v4) => v4.to_string(),
        };
        if !allowed_hosts.contains(&bound) {
            allowed_hosts.push(bound);
        }
        let app = Arc::new(App {
            shared: shared.clone(),
            commands,
            spec,
            info,
            task,
            session_info,
            token: options.token.clone(),
            allowed_hosts,
            port: address.port(),
        });
        let router = api::router(app, options.body_limit);
        let (shutdown, shutdown_signal) = tokio::sync::oneshot::channel::<()>();
        let handle_ctrl_c = options.handle_ctrl_c;
        let stop_flag = shared.clone();
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .map_err(|source| Error::Io { what: "cannot start the HTTP runtime".into(), source })?;
        let http = std::thread::Builder::new()
            .name("ibo-http".into())
            .spawn(move || {
                runtime.block_on(async move {
                    let listener = match tokio::net::TcpListener::from_std(listener) {
                        Ok(listener) => listener,
                        Err(error) => {
                            eprintln!("error: cannot serve on the bound socket: {error}");
                            return;
                        }
                    };
                    let serve = serve_connections(listener, router);
                    let ctrl_c = async {
                        if handle_ctrl_c {
                            let _ = tokio::signal::ctrl_c().await;
                        } else {
                            std::future::pending::<()>().await;
                        }
                    };
                    tokio::select! {
                        () = serve => {},
                        _ = shutdown_signal => {},
                        _ = ctrl_c => {},
                    }
                });
                stop_flag.stop.store(true, Ordering::SeqCst);
                runtime.shutdown_timeout(Duration::from_millis(500));
            })
            .map_err(|source| Error::Io { what: "cannot start the HTTP thread".into(), source })?;
        let host = match ip {
            IpAddr::V6(v6) => format!("[{v6}]"),
            IpAddr::V4(v4) => v4.to_string(),
        };
        let mut url = format!("http://{host}:{}/", address.port());
        if let Some(token) = &options.token {
            url.push_str(&format!("?token={token}"));
        }
        Ok(Self {
            url,
            address,
            created,
            restored,
            restarted_in_flight,
            shared,
            driver: Some(driver),
            http: Some(http),
            shutdown: Some(shutdown),
        })
    }

    /// The page's URL (with `?token=` when a token is set).
    pub fn url(&self) -> &str {
        &self.url
    }

    /// The bound address.
    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// True when the session file was created by this start.
    pub fn created(&self) -> bool {
        self.created
    }

    /// How the loop's state was rebuilt.
    pub fn restored(&self) -> &Restored {
        &self.restored
    }

    /// Completed episodes at this moment.
    pub fn completed(&self) -> usize {
        self.shared.status().completed
    }

    /// Episodes that the log shows started and not observed when the server started: they
    /// run again first.
    pub fn restarted_in_flight(&self) -> usize {
        self.restarted_in_flight
    }

    /// Blocks until the HTTP server stops (Ctrl-C when enabled), then stops the session.
    pub fn wait(mut self) {
        if let Some(http) = self.http.take() {
            let _ = http.join();
        }
        self.stop_driver();
    }

    /// Stops the HTTP server and the session thread (which finishes the rollout it is in; no
    /// committed record is lost) and releases the session file.
    pub fn shutdown(mut self) {
        if let Some(shutdown) = self.shutdown.take() {
            let _ = shutdown.send(());
        }
        if let Some(http) = self.http.take() {
            let _ = http.join();
        }
        self.stop_driver();
    }

    fn stop_driver(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        if let Some(driver) = self.driver.take() {
            let _ = driver.join();
        }
    }
}

/// `GET /api/session`: what the page needs to draw the task and preview policies.
fn session_info(
    spec: &crate::spec::SessionSpec,
    task: &ibo_envs::Task,
    info: &crate::store::StoreInfo,
    path: &std::path::Path,
    restored: &Restored,
) -> Result<serde_json::Value> {
    let mut env = task.environment()?;
    env.reset(0);
    let action = env.action_spec();
    let parameters: Vec<_> = spec
        .session
        .optimizer
        .space
        .parameters()
        .iter()
        .map(|p| json!({ "name": p.name, "lower": p.lower, "upper": p.upper }))
        .collect();
    let restored = match restored {
        Restored::Fresh => json!({ "how": "fresh" }),
        Restored::Snapshot { seq } => json!({ "how": "snapshot", "seq": seq }),
        Restored::Replayed { events, reason } => {
            json!({ "how": "replayed", "events": events, "reason": reason })
        }
    };
    Ok(json!({
        "env": spec.env,
        "scene_kind": env.name(),
        "description": task.config().description,
        "mode": spec.session.mode,
        "allowed": spec.session.mode.allowed_feedback(),
        "metric": spec.session.metric,
        "episodes": spec.episodes,
        "initial_points": spec.session.optimizer.initial_points,
        "seed": spec.seed(),
        "parameters": parameters,
        "representation": task.config().representation,
        "environment": {
            "config": task.config().environment,
            "control_period": env.control_period(),
            "max_steps": env.max_steps(),
            "action_names": action.names,
            "action_minimum": action.minimum,
            "action_maximum": action.maximum,
            "state_names": env.state_names(),
            "scene": env.scene(),
            "start_state": env.start_state(),
        },
        "return_label": return_label(&spec.env, env.name()),
        "session_file": path.display().to_string(),
        "created_by": info.created_by,
        "format": info.format,
        "restored": restored,
    }))
}

/// How the page labels a task's return axis.
fn return_label(task: &str, environment: &str) -> &'static str {
    match (task, environment) {
        ("panda-cartesian", _) => {
            "return (-1 per 50 ms step, +10 at the goal, -100 in the zone, -30/m left at timeout)"
        }
        (_, "cartpole") => "return = steps the pole stayed up (max 500)",
        (_, "reacher") => "return (-1 per 20 ms step, -0.1 |torque|, +10 at the target)",
        (_, "panda") => "return (-1 per 50 ms step, +10 at the goal, -100 in the zone)",
        _ => "return",
    }
}
