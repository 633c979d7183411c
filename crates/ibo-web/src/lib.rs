//! # ibo-web: the browser as the decision maker
//!
//! `ibo serve` runs Algorithm 1 of Feith and Rueckert with a web page as the decision maker
//! (DM). The page shows the current best policy as movement, lets the DM shape its parameters
//! with sliders and mark some as preferred, and shows the learning curve while the optimizer
//! runs the non-interactive episodes. The parts:
//!
//! * [`SessionSpec`] ([`spec`]): the task, the budget and the loop's configuration, validated
//!   once from a [`SpecRequest`].
//! * [`SessionStore`] ([`store`]) and [`SqliteStore`] ([`sqlite`]): the durable session, an
//!   append-only log of observations and answers in one SQLite file (WAL, fsync on commit),
//!   locked while a server holds it.
//! * [`replay`]: the loop's state rebuilt from the log, so that a restarted server continues
//!   with the same history and the same next point.
//! * [`driver`]: the one thread that calls `next_step`/`answer`/`tell` and commits each event
//!   before it is shown or acknowledged.
//! * [`api`]: the JSON HTTP API and server-sent events (documented in `assets/openapi.json`,
//!   served at `/openapi.json`) and the embedded page.
//! * [`Server`] ([`server`]): validated [`ServeOptions`] (loopback unless a token is given),
//!   start and stop.
//! * [`export`]: summaries and CSV/JSON exports for `ibo session`.

#![deny(missing_docs)]

pub mod api;
pub mod driver;
pub mod error;
pub mod export;
pub mod objective;
pub mod replay;
pub mod server;
pub mod spec;
pub mod sqlite;
pub mod store;
pub mod view;

pub use error::{Error, Result, Setting};
pub use objective::{SharedConcurrent, SharedObjective};
pub use replay::{replay, restore, Restored};
pub use server::{ServeOptions, Server, DEFAULT_BODY_LIMIT};
pub use spec::{default_episodes, evaluation_seed, SessionSpec, SpecRequest};
pub use sqlite::SqliteStore;
pub use store::{Event, LoggedEvent, SessionStore, Snapshot, StoreInfo};
