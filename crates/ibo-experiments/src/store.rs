//! The results database: one SQLite file, `results.sqlite`, in the results folder.
//!
//! Tables:
//! - `meta(key, value)`: `config_json` (the config's fingerprint, see
//!   [`crate::Experiment::fingerprint`]), `config_toml` (the file as written), `config_file`,
//!   `parameter_names` (JSON array), `wall_seconds` (summed over invocations), `jobs`,
//!   `conditions_run` (JSON array of the condition names run here; absent in stores written
//!   before it existed, which ran every condition of their config).
//! - `episodes(condition, run, episode, source, parameters, return_value, best_so_far,
//!   seconds)`, primary key `(condition, run, episode)`: one row per finished episode, written
//!   as it finishes (its own transaction). `source` is `init` (the quasi-random design), `bo`
//!   or `dm`; `parameters` a JSON array in user units; `best_so_far` the best return up to and
//!   including this episode; `seconds` the episode's wall time (ask + DM + evaluation).
//! - `runs(condition, run, seed, seconds)`: a run is finished once its row exists. Rows of
//!   `episodes` without one belong to an interrupted run; [`Store::discard_unfinished`] deletes
//!   them before a resumed experiment runs that run again from its start (the numbers are the
//!   same: runs are deterministic).
//!
//! One invocation at a time writes a folder: it holds an exclusive lock on `results.lock`
//! beside the database ([`lock_folder`]), which the operating system releases when that process
//! ends, however it ends (`ibo sweep` holds its output folder's too). A second `ibo experiment --resume` on a running folder would delete
//! the rows of the runs the first one is writing as "unfinished", and both would write the same
//! episodes; it is refused instead. Readers (`ibo report`) take no lock.

use crate::condition::Condition;
use crate::config::{Experiment, RawConfig};
use crate::error::{io, Error, Result};
use ibo_interactive::Source;
use rusqlite::{params, Connection, OptionalExtension};
use std::collections::HashSet;
use std::path::{Path, PathBuf};

/// The database file inside a results folder.
pub const DATABASE: &str = "results.sqlite";
/// The `meta` key of the conditions a store has run ([`Store::add_conditions_run`]).
pub const CONDITIONS_RUN: &str = "conditions_run";
/// The lock file inside a results folder (see the module docs).
pub const LOCK: &str = "results.lock";

/// The exclusive lock of a results folder: the folder is written by the holder alone until
/// this is dropped (or the process ends).
#[derive(Debug)]
pub struct FolderLock {
    _file: Option<std::fs::File>,
    warning: Option<String>,
}

impl FolderLock {
    /// Why the folder could not be locked, on a file system without locks (some NFS, FUSE and
    /// SMB mounts): the invocation goes on unlocked, since refusing would stop every experiment
    /// there, and the front end says so.
    pub fn warning(&self) -> Option<&str> {
        self.warning.as_deref()
    }
}

/// Takes the exclusive write lock of the results folder `dir` (created if needed), or refuses
/// with [`Error::InUse`] if another process holds it. Hold it for as long as this invocation
/// writes. On a file system that has no locks it returns an unlocked [`FolderLock`] with a
/// [`FolderLock::warning`]. On NFS a lock holds between the processes of one host only unless
/// the mount has a lock manager.
pub fn lock_folder(dir: &Path) -> Result<FolderLock> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let path = dir.join(LOCK);
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(io(&path))?;
    match file.try_lock() {
        Ok(()) => Ok(FolderLock { _file: Some(file), warning: None }),
        Err(std::fs::TryLockError::WouldBlock) => Err(Error::InUse { dir: dir.to_path_buf() }),
        Err(std::fs::TryLockError::Error(source)) if no_locks(&source) => Ok(FolderLock {
            _file: None,
            warning: Some(format!(
                "{} cannot be locked on this file system ({source}); make sure that no other \
                 ibo experiment or ibo sweep writes {} at the same time",
                path.display(),
                dir.display()
            )),
        }),
        Err(std::fs::TryLockError::Error(source)) => Err(Error::Io { path, source }),
    }
}

/// Whether a lock failed because the file system has none (ENOLCK, EOPNOTSUPP), not because
/// of this file.
fn no_locks(error: &std::io::Error) -> bool {
    const ENOLCK: i32 = 37;
    const EOPNOTSUPP: i32 = 95;
    error.kind() == std::io::ErrorKind::Unsupported
        || (cfg!(target_os = "linux") && matches!(error.raw_os_error(), Some(ENOLCK | EOPNOTSUPP)))
}

/// `PRAGMA application_id` of a results database: "IBOX" in ASCII (a session file is "IBO1").
pub const APPLICATION_ID: i32 = 0x4942_4f58;

/// One finished episode.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeRecord {
    /// The condition (stored by its name, [`Condition::name`]).
    pub condition: Condition,
    /// 0-based run index.
    pub run: usize,
    /// 0-based episode index.
    pub episode: usize,
    /// Where the point came from (stored as `init`, `bo` or `dm`).
    pub source: Source,
    /// The evaluated parameters (user units).
    pub parameters: Vec<f64>,
    /// J(theta).
    pub episode_return: f64,
    /// Best return so far in this run.
    pub best_so_far: f64,
    /// Wall time of the episode.
    pub seconds: f64,
}

/// An open results database.
pub struct Store {
    connection: Connection,
    file: PathBuf,
}

impl Store {
    /// Opens (creating if needed) `DIR/results.sqlite` and its tables. Refuses a `DIR` that
    /// is a file and a `results.sqlite` that is another database (an ibo session, another
    /// application's), before writing anything to it.
    pub fn open(dir: &Path) -> Result<Self> {
        if dir.exists() && !dir.is_dir() {
            return Err(Error::NoResults {
                dir: dir.to_path_buf(),
                reason: "it is a file, not a folder; choose a results folder".into(),
            });
        }
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let file = dir.join(DATABASE);
        let existed = file.exists();
        let connection = Connection::open(&file)
            .map_err(|source| Error::Store { file: file.clone(), source })?;
        if existed {
            let id: i32 = connection
                .query_row("PRAGMA application_id", [], |row| row.get(0))
                .map_err(|source| Error::Store { file: file.clone(), source })?;
            if id != 0 && id != APPLICATION_ID {
                return Err(Error::NoResults {
                    dir: dir.to_path_buf(),
                    reason: format!(
                        "its {DATABASE} is another database (application id {id:#x}, e.g. an \
                         ibo session file), which is left untouched; choose another results \
                         folder"
                    ),
                });
            }
        }
        connection
            .pragma_update(None, "application_id", APPLICATION_ID)
            .map_err(|source| Error::Store { file: file.clone(), source })?;
        let store = Self { connection, file };
        store.execute_batch(
            "PRAGMA journal_mode = WAL;
             PRAGMA synchronous = NORMAL;
             PRAGMA busy_timeout = 5000;
             CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
             CREATE TABLE IF NOT EXISTS episodes (
                 condition TEXT NOT NULL,
                 run INTEGER NOT NULL,
                 episode INTEGER NOT NULL,
                 source TEXT NOT NULL CHECK (source IN ('init', 'bo', 'dm')),
                 parameters TEXT NOT NULL,
                 return_value REAL NOT NULL,
                 best_so_far REAL NOT NULL,
                 seconds REAL NOT NULL,
                 PRIMARY KEY (condition, run, episode));
             CREATE TABLE IF NOT EXISTS runs (
                 condition TEXT NOT NULL,
                 run INTEGER NOT NULL,
                 seed TEXT NOT NULL,
                 seconds REAL NOT NULL,
                 PRIMARY KEY (condition, run));",
        )?;
        Ok(store)
    }

    /// Opens an existing database read-mostly (for reports); errors if there is none.
    pub fn open_existing(dir: &Path) -> Result<Self> {
        if !dir.join(DATABASE).is_file() {
            return Err(Error::NoResults {
                dir: dir.to_path_buf(),
                reason: format!("no {DATABASE}"),
            });
        }
        Self::open(dir)
    }

    /// [`lock_folder`] of this store's folder.
    pub fn lock(&self) -> Result<FolderLock> {
        lock_folder(self.file.parent().unwrap_or(Path::new(".")))
    }

    /// The database file.
    pub fn file(&self) -> &Path {
        &self.file
    }

    fn wrap(&self, source: rusqlite::Error) -> Error {
        Error::Store { file: self.file.clone(), source }
    }

    fn execute_batch(&self, sql: &str) -> Result<()> {
        self.connection.execute_batch(sql).map_err(|e| self.wrap(e))
    }

    /// A `meta` value.
    pub fn meta(&self, key: &str) -> Result<Option<String>> {
        self.connection
            .query_row("SELECT value FROM meta WHERE key = ?1", [key], |r| r.get(0))
            .optional()
            .map_err(|e| self.wrap(e))
    }

    /// Sets a `meta` value.
    pub fn set_meta(&self, key: &str, value: &str) -> Result<()> {
        self.connection
            .execute(
                "INSERT INTO meta (key, value) VALUES (?1, ?2)
                 ON CONFLICT(key) DO UPDATE SET value = excluded.value",
                params![key, value],
            )
            .map(|_| ())
            .map_err(|e| self.wrap(e))
    }

    /// Whether any episode or run is stored.
    pub fn has_results(&self) -> Result<bool> {
        let n: i64 = self
            .connection
            .query_row(
                "SELECT (SELECT COUNT(*) FROM episodes) + (SELECT COUNT(*) FROM runs)",
                [],
                |r| r.get(0),
            )
            .map_err(|e| self.wrap(e))?;
        Ok(n > 0 || self.meta("config_json")?.is_some())
    }

    /// Records one episode (its own transaction: durable once this returns). A duplicate
    /// `(condition, run, episode)` is an error, never a second row.
    pub fn insert_episode(&self, e: &EpisodeRecord) -> Result<()> {
        let parameters = serde_json::to_string(&e.parameters).expect("numbers serialize");
        self.connection
            .prepare_cached(
                "INSERT INTO episodes (condition, run, episode, source, parameters, \
                 return_value, best_so_far, seconds) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)",
            )
            .and_then(|mut s| {
                s.execute(params![
                    e.condition.name(),
                    e.run as i64,
                    e.episode as i64,
                    e.source.name(),
                    parameters,
                    e.episode_return,
                    e.best_so_far,
                    e.seconds
                ])
            })
            .map(|_| ())
            .map_err(|err| self.wrap(err))
    }

    /// Marks a run finished.
    pub fn finish_run(
        &self,
        condition: &Condition,
        run: usize,
        seed: u64,
        seconds: f64,
    ) -> Result<()> {
        self.connection
            .execute(
                "INSERT INTO runs (condition, run, seed, seconds) VALUES (?1, ?2, ?3, ?4)",
                params![condition.name(), run as i64, format!("{seed:#018x}"), seconds],
            )
            .map(|_| ())
            .map_err(|e| self.wrap(e))
    }

    /// The finished `(condition, run)` pairs.
    pub fn finished_runs(&self) -> Result<HashSet<(String, usize)>> {
        let mut statement =
            self.connection.prepare("SELECT condition, run FROM runs").map_err(|e| self.wrap(e))?;
        let rows = statement
            .query_map([], |r| Ok((r.get::<_, String>(0)?, r.get::<_, i64>(1)? as usize)))
            .map_err(|e| self.wrap(e))?;
        rows.collect::<std::result::Result<_, _>>().map_err(|e| self.wrap(e))
    }

    /// Deletes the episodes of runs that did not finish; returns how many rows went.
    pub fn discard_unfinished(&self) -> Result<usize> {
        self.connection
            .execute(
                "DELETE FROM episodes WHERE NOT EXISTS (SELECT 1 FROM runs \
                 WHERE runs.condition = episodes.condition AND runs.run = episodes.run)",
                [],
            )
            .map_err(|e| self.wrap(e))
    }

    /// The experiment whose results these are, from the stored config.
    pub fn experiment(&self) -> Result<Experiment> {
        let dir = self.file.parent().unwrap_or(Path::new(".")).to_path_buf();
        let json = self.meta("config_json")?.ok_or_else(|| Error::NoResults {
            dir: dir.clone(),
            reason: "the database has no config".into(),
        })?;
        let bad = |e: serde_json::Error| Error::NoResults {
            dir: dir.clone(),
            reason: format!(
                "the stored config does not parse ({e}); was it made by another version?"
            ),
        };
        let mut value: serde_json::Value = serde_json::from_str(&json).map_err(bad)?;
        // A stored improvement metric without a base was written before the base existed,
        // when the rate was relative to |best| (a new config always stores its base).
        if let Some(improvement) =
            value.pointer_mut("/interaction/improvement").and_then(|v| v.as_object_mut())
        {
            improvement.entry("relative_to").or_insert_with(|| "best".into());
        }
        let raw: RawConfig = serde_json::from_value(value).map_err(bad)?;
        let mut experiment = Experiment::from_raw(raw, &self.file.display().to_string())?;
        // A store that ran only some of its config's conditions (each store of `ibo sweep`)
        // names them; older stores ran all.
        if let Some(names) = self.meta(CONDITIONS_RUN)? {
            let names: Vec<String> = serde_json::from_str(&names).map_err(bad)?;
            experiment.conditions.retain(|c| names.contains(&c.name()));
        }
        Ok(experiment)
    }

    /// Adds `conditions` to the conditions this store has run ([`CONDITIONS_RUN`]).
    pub fn add_conditions_run(&self, conditions: &[Condition]) -> Result<()> {
        let mut names: Vec<String> = match self.meta(CONDITIONS_RUN)? {
            Some(text) => serde_json::from_str(&text).unwrap_or_default(),
            None => Vec::new(),
        };
        for condition in conditions {
            if !names.contains(&condition.name()) {
                names.push(condition.name());
            }
        }
        self.set_meta(CONDITIONS_RUN, &serde_json::to_string(&names).expect("strings"))
    }

    /// Every episode of finished runs, ordered by condition, run, episode. A row whose
    /// condition is not one of the stored config's, or whose source is unknown, is an error.
    pub fn episodes(&self) -> Result<Vec<EpisodeRecord>> {
        self.episodes_of(&self.experiment()?.conditions)
    }

    /// [`Store::episodes`] for a caller that already holds the stored config's `conditions`.
    pub fn episodes_of(&self, conditions: &[Condition]) -> Result<Vec<EpisodeRecord>> {
        let corrupt = |what: String| Error::NoResults {
            dir: self.file.parent().unwrap_or(Path::new(".")).to_path_buf(),
            reason: format!("{what}; the results database is damaged or from another version"),
        };
        let mut statement = self
            .connection
            .prepare(
                "SELECT e.condition, e.run, e.episode, e.source, e.parameters, e.return_value, \
                 e.best_so_far, e.seconds FROM episodes e JOIN runs r \
                 ON r.condition = e.condition AND r.run = e.run \
                 ORDER BY e.condition, e.run, e.episode",
            )
            .map_err(|e| self.wrap(e))?;
        let rows = statement
            .query_map([], |r| {
                let parameters: String = r.get(4)?;
                Ok((
                    r.get::<_, String>(0)?,
                    r.get::<_, i64>(1)? as usize,
                    r.get::<_, i64>(2)? as usize,
                    r.get::<_, String>(3)?,
                    serde_json::from_str(&parameters).unwrap_or_default(),
                    r.get(5)?,
                    r.get(6)?,
                    r.get(7)?,
                ))
            })
            .map_err(|e| self.wrap(e))?;
        let mut records = Vec::new();
        for row in rows {
            let (name, run, episode, source, parameters, episode_return, best_so_far, seconds) =
                row.map_err(|e| self.wrap(e))?;
            let condition = conditions
                .iter()
                .find(|c| c.name() == name)
                .cloned()
                .ok_or_else(|| corrupt(format!("condition `{name}` is not in the config")))?;
            let source = source
                .parse::<Source>()
                .map_err(|_| corrupt(format!("episode source `{source}` is unknown")))?;
            records.push(EpisodeRecord {
                condition,
                run,
                episode,
                source,
                parameters,
                episode_return,
                best_so_far,
                seconds,
            });
        }
        Ok(records)
    }

    /// Number of episode rows (finished or not).
    pub fn episode_rows(&self) -> Result<usize> {
        self.connection
            .query_row("SELECT COUNT(*) FROM episodes", [], |r| r.get::<_, i64>(0))
            .map(|n| n as usize)
            .map_err(|e| self.wrap(e))
    }

    /// Writes every episode of finished runs as CSV: `condition,run,episode,source,return,
    /// best_so_far,seconds` and one column per parameter (named from `parameter_names`).
    pub fn export_csv(&self, path: &Path, parameter_names: &[String]) -> Result<()> {
        let mut out = String::from("condition,run,episode,source,return,best_so_far,seconds");
        for name in parameter_names {
            out.push(',');
            out.push_str(&csv_field(name));
        }
        out.push('\n');
        for e in self.episodes()? {
            out.push_str(&format!(
                "{},{},{},{},{},{},{:.6}",
                csv_field(&e.condition.name()),
                e.run,
                e.episode,
                e.source.name(),
                e.episode_return,
                e.best_so_far,
                e.seconds
            ));
            for p in &e.parameters {
                out.push_str(&format!(",{p}"));
            }
            out.push('\n');
        }
        std::fs::write(path, out).map_err(io(path))
    }
}

/// Quotes a CSV field when it holds a comma, a quote or a line break.
pub fn csv_field(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}
