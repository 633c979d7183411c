//! [`SqliteStore`]: a session in one embedded SQLite file.
//!
//! - Durability: WAL journal with `synchronous = FULL`, so every commit is fsynced before
//!   [`SessionStore::append`] returns. One commit per event; the snapshot is written in the same
//!   commit.
//! - Exclusivity: the connection runs in `locking_mode = EXCLUSIVE` and takes its lock when the
//!   file is opened, so a second server (or `ibo session`) on the same file gets
//!   [`Error::Locked`] at once. The operating system drops the lock when the process dies, also
//!   on `kill -9`.
//! - Identity and version: `PRAGMA application_id` marks an ibo session and `PRAGMA
//!   user_version` holds [`FORMAT`]. A file that is not a database, fails `quick_check`, is
//!   another application's database or has another format is refused before anything is
//!   written to it.
//! - Append-only: triggers abort any `UPDATE` or `DELETE` of the log.

use crate::error::{Error, Result};
use crate::spec::SessionSpec;
use crate::store::{Event, LoggedEvent, SessionStore, Snapshot, StoreInfo};
use rusqlite::{params, Connection, ErrorCode, OpenFlags, OptionalExtension};
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// `PRAGMA application_id` of an ibo session file: "IBO1" in ASCII.
pub const APPLICATION_ID: i32 = 0x4942_4f31;
/// Storage format written and read by this build.
pub const FORMAT: u32 = 1;

const SCHEMA: &str = "
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE spec (id INTEGER PRIMARY KEY CHECK (id = 1), body TEXT NOT NULL);
CREATE TABLE events (
    seq INTEGER PRIMARY KEY,
    episode INTEGER NOT NULL,
    kind TEXT NOT NULL,
    body TEXT NOT NULL,
    recorded_at_ms INTEGER NOT NULL
);
CREATE TABLE snapshot (id INTEGER PRIMARY KEY CHECK (id = 1), seq INTEGER NOT NULL, state TEXT NOT NULL);
CREATE TRIGGER events_append_only_update BEFORE UPDATE ON events
    BEGIN SELECT RAISE(ABORT, 'the session log is append-only'); END;
CREATE TRIGGER events_append_only_delete BEFORE DELETE ON events
    BEGIN SELECT RAISE(ABORT, 'the session log is append-only'); END;
";

/// A session stored in one SQLite file (see the [module docs](self)).
pub struct SqliteStore {
    path: PathBuf,
    connection: Connection,
    spec: SessionSpec,
    info: StoreInfo,
    last_seq: u64,
}

fn now_ms() -> i64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_millis() as i64).unwrap_or(0)
}

impl SqliteStore {
    /// Opens the session at `path`, or creates it with `spec()` if no file is there.
    /// Returns the store and whether it was created.
    pub fn open_or_create(
        path: &Path,
        spec: impl FnOnce() -> Result<SessionSpec>,
    ) -> Result<(Self, bool)> {
        if path.exists() {
            Ok((Self::open(path)?, false))
        } else {
            Ok((Self::create(path, &spec()?)?, true))
        }
    }

    /// Creates a new session file; refuses a path that exists.
    pub fn create(path: &Path, spec: &SessionSpec) -> Result<Self> {
        if path.exists() {
            return Err(Error::InvalidConfig {
                setting: crate::error::Setting::Session,
                reason: format!("{} exists; open it instead of creating it", path.display()),
            });
        }
        let sql = |source| Error::Sqlite { path: path.to_path_buf(), source };
        let flags = OpenFlags::SQLITE_OPEN_READ_WRITE
            | OpenFlags::SQLITE_OPEN_CREATE
            | OpenFlags::SQLITE_OPEN_NO_MUTEX;
        let mut connection = Connection::open_with_flags(path, flags).map_err(sql)?;
        configure(&connection).map_err(sql)?;
        let info = StoreInfo {
            format: FORMAT,
            created_by: format!("ibo {}", env!("CARGO_PKG_VERSION")),
            created_at_ms: now_ms(),
        };
        let tx = connection.transaction().map_err(sql)?;
        tx.execute_batch(SCHEMA).map_err(sql)?;
        tx.pragma_update(None, "application_id", APPLICATION_ID).map_err(sql)?;
        tx.pragma_update(None, "user_version", FORMAT).map_err(sql)?;
        let meta = [
            ("created_by", info.created_by.clone()),
            ("created_at_ms", info.created_at_ms.to_string()),
        ];
        for (key, value) in meta {
            tx.execute("INSERT INTO meta (key, value) VALUES (?1, ?2)", params![key, value])
                .map_err(sql)?;
        }
        tx.execute("INSERT INTO spec (id, body) VALUES (1, ?1)", [serde_json::to_string(spec)?])
            .map_err(sql)?;
        tx.commit().map_err(sql)?;
        Ok(Self { path: path.to_path_buf(), connection, spec: spec.clone(), info, last_seq: 0 })
    }

    /// Opens an existing session file and locks it. Nothing is written to a file that fails a
    /// check (see the [module docs](self)).
    pub fn open(path: &Path) -> Result<Self> {
        let path_buf = path.to_path_buf();
        let classify = |source: rusqlite::Error| classify(path, source);
        if !path.is_file() {
            return Err(Error::Corrupt {
                path: path_buf,
                reason: "it does not exist or is not a regular file".into(),
            });
        }
        let flags = OpenFlags::SQLITE_OPEN_READ_WRITE | OpenFlags::SQLITE_OPEN_NO_MUTEX;
        let connection = Connection::open_with_flags(path, flags).map_err(classify)?;
        connection.busy_timeout(Duration::ZERO).map_err(classify)?;
        connection.pragma_update(None, "locking_mode", "EXCLUSIVE").map_err(classify)?;
        // The first read takes the lock (exclusive in WAL mode) or fails with SQLITE_BUSY.
        let application_id: i32 = connection
            .query_row("PRAGMA application_id", [], |row| row.get(0))
            .map_err(classify)?;
        if application_id != APPLICATION_ID {
            let reason = if std::fs::metadata(path).map(|m| m.len()).unwrap_or(0) == 0 {
                "the file is empty".to_string()
            } else {
                format!("it is an SQLite database of another application (id {application_id:#x})")
            };
            return Err(Error::Corrupt { path: path_buf, reason });
        }
        let format: u32 =
            connection.query_row("PRAGMA user_version", [], |row| row.get(0)).map_err(classify)?;
        if format != FORMAT {
            return Err(Error::Incompatible {
                path: path_buf,
                reason: format!("storage format {format}; this build reads format {FORMAT}"),
            });
        }
        let check: String =
            connection.query_row("PRAGMA quick_check", [], |row| row.get(0)).map_err(classify)?;
        if check != "ok" {
            return Err(Error::Corrupt { path: path_buf, reason: format!("quick_check: {check}") });
        }
        // Take the write lock now, so that a second opener fails at open, not at first write.
        connection.execute_batch("BEGIN EXCLUSIVE; COMMIT;").map_err(classify)?;
        configure(&connection).map_err(classify)?;
        let body: String = connection
            .query_row("SELECT body FROM spec WHERE id = 1", [], |row| row.get(0))
            .map_err(classify)?;
        let spec: SessionSpec = serde_json::from_str(&body).map_err(|e| Error::Incompatible {
            path: path_buf.clone(),
            reason: format!("its stored settings cannot be read by this build: {e}"),
        })?;
        let meta = |key: &str| -> Result<String> {
            connection
                .query_row("SELECT value FROM meta WHERE key = ?1", [key], |row| row.get(0))
                .map_err(classify)
        };
        let info = StoreInfo {
            format,
            created_by: meta("created_by")?,
            created_at_ms: meta("created_at_ms")?.parse().unwrap_or(0),
        };
        let last_seq: i64 = connection
            .query_row("SELECT COALESCE(MAX(seq), 0) FROM events", [], |row| row.get(0))
            .map_err(classify)?;
        Ok(Self { path: path_buf, connection, spec, info, last_seq: last_seq as u64 })
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn sql(&self, source: rusqlite::Error) -> Error {
        classify(&self.path, source)
    }
}

/// WAL, fsync on every commit, exclusive lock, no waiting for locks.
fn configure(connection: &Connection) -> rusqlite::Result<()> {
    connection.busy_timeout(Duration::ZERO)?;
    connection.pragma_update(None, "locking_mode", "EXCLUSIVE")?;
    let mode: String = connection.query_row("PRAGMA journal_mode = WAL", [], |row| row.get(0))?;
    debug_assert_eq!(mode.to_ascii_lowercase(), "wal");
    connection.pragma_update(None, "synchronous", "FULL")?;
    Ok(())
}

/// Maps SQLite's codes to the errors a user can act on.
fn classify(path: &Path, source: rusqlite::Error) -> Error {
    let path = path.to_path_buf();
    if let rusqlite::Error::SqliteFailure(failure, _) = &source {
        match failure.code {
            ErrorCode::DatabaseBusy | ErrorCode::DatabaseLocked => return Error::Locked { path },
            ErrorCode::NotADatabase | ErrorCode::DatabaseCorrupt => {
                return Error::Corrupt { path, reason: source.to_string() }
            }
            _ => {}
        }
    }
    if let rusqlite::Error::QueryReturnedNoRows = source {
        return Error::Corrupt { path, reason: "a required record is missing".into() };
    }
    Error::Sqlite { path, source }
}

impl SessionStore for SqliteStore {
    fn spec(&self) -> &SessionSpec {
        &self.spec
    }

    fn info(&self) -> &StoreInfo {
        &self.info
    }

    fn events(&self) -> Result<Vec<LoggedEvent>> {
        let mut statement = self
            .connection
            .prepare("SELECT seq, recorded_at_ms, body FROM events ORDER BY seq")
            .map_err(|e| self.sql(e))?;
        let rows = statement
            .query_map([], |row| {
                Ok((row.get::<_, i64>(0)?, row.get::<_, i64>(1)?, row.get::<_, String>(2)?))
            })
            .map_err(|e| self.sql(e))?;
        let mut events = Vec::new();
        for (index, row) in rows.enumerate() {
            let (seq, recorded_at_ms, body) = row.map_err(|e| self.sql(e))?;
            if seq != index as i64 + 1 {
                return Err(Error::Corrupt {
                    path: self.path.clone(),
                    reason: format!("the log jumps from event {index} to event {seq}"),
                });
            }
            let event = serde_json::from_str(&body).map_err(|e| Error::Incompatible {
                path: self.path.clone(),
                reason: format!("event {seq} cannot be read by this build: {e}"),
            })?;
            events.push(LoggedEvent { seq: seq as u64, recorded_at_ms, event });
        }
        Ok(events)
    }

    fn snapshot(&self) -> Result<Option<Snapshot>> {
        self.connection
            .query_row("SELECT seq, state FROM snapshot WHERE id = 1", [], |row| {
                Ok(Snapshot { seq: row.get::<_, i64>(0)? as u64, state: row.get(1)? })
            })
            .optional()
            .map_err(|e| self.sql(e))
    }

    fn append(&mut self, event: &Event, state: &str) -> Result<LoggedEvent> {
        let seq = self.last_seq + 1;
        let recorded_at_ms = now_ms();
        let body = serde_json::to_string(event)?;
        let path = self.path.clone();
        let sql = |e| classify(&path, e);
        let tx = self.connection.transaction().map_err(sql)?;
        tx.execute(
            "INSERT INTO events (seq, episode, kind, body, recorded_at_ms) \
             VALUES (?1, ?2, ?3, ?4, ?5)",
            params![seq as i64, event.episode() as i64, event.kind(), body, recorded_at_ms],
        )
        .map_err(sql)?;
        tx.execute(
            "INSERT OR REPLACE INTO snapshot (id, seq, state) VALUES (1, ?1, ?2)",
            params![seq as i64, state],
        )
        .map_err(sql)?;
        tx.commit().map_err(sql)?; // synchronous = FULL: the WAL is fsynced here
        self.last_seq = seq;
        Ok(LoggedEvent { seq, recorded_at_ms, event: event.clone() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::SpecRequest;
    use ibo_interactive::{Feedback, Source};

    pub(crate) fn temp_path(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("ibo-web-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir.join("session.sqlite")
    }

    fn observation(episode: usize) -> Event {
        Event::Observation {
            episode,
            x: vec![0.5; 15],
            y: 42.0,
            source: Source::Init,
            seed: 9,
            evaluation_ms: 1.0,
        }
    }

    #[test]
    fn round_trips_spec_events_and_snapshot() {
        let path = temp_path("roundtrip");
        let spec = SpecRequest::default().build().unwrap();
        {
            let mut store = SqliteStore::create(&path, &spec).unwrap();
            store.append(&observation(0), "{\"a\":1}").unwrap();
            let answer = Event::Answer { episode: 1, feedback: Feedback::Skip };
            assert_eq!(store.append(&answer, "{\"a\":2}").unwrap().seq, 2);
        }
        let store = SqliteStore::open(&path).unwrap();
        assert_eq!(store.spec(), &spec);
        let events = store.events().unwrap();
        assert_eq!(events.len(), 2);
        assert_eq!(events[0].event, observation(0));
        assert_eq!(
            store.snapshot().unwrap().unwrap(),
            Snapshot { seq: 2, state: "{\"a\":2}".into() }
        );
        assert_eq!(store.info().format, FORMAT);
    }

    #[test]
    fn a_second_opener_is_refused_while_the_first_holds_the_file() {
        let path = temp_path("locked");
        let spec = SpecRequest::default().build().unwrap();
        let _first = SqliteStore::create(&path, &spec).unwrap();
        let error = SqliteStore::open(&path).err().expect("locked");
        assert!(matches!(error, Error::Locked { .. }), "{error}");
        assert!(error.to_string().contains("in use by another running `ibo serve`"));
    }

    #[test]
    fn the_log_refuses_updates_and_deletes() {
        let path = temp_path("append-only");
        let spec = SpecRequest::default().build().unwrap();
        let mut store = SqliteStore::create(&path, &spec).unwrap();
        store.append(&observation(0), "{}").unwrap();
        for sql in ["UPDATE events SET episode = 3", "DELETE FROM events"] {
            let error = store.connection.execute(sql, []).unwrap_err().to_string();
            assert!(error.contains("append-only"), "{error}");
        }
    }

    /// Garbage, an empty file, another application's database and a newer format are refused
    /// with their reason, and the file's bytes stay as they were.
    #[test]
    fn unreadable_files_are_refused_and_left_untouched() {
        let garbage = temp_path("garbage");
        std::fs::write(&garbage, vec![0x5a; 8192]).unwrap();
        let empty = temp_path("empty");
        std::fs::write(&empty, b"").unwrap();
        let other = temp_path("other");
        Connection::open(&other).unwrap().execute_batch("CREATE TABLE t (x);").unwrap();
        let newer = temp_path("newer");
        {
            let spec = SpecRequest::default().build().unwrap();
            let store = SqliteStore::create(&newer, &spec).unwrap();
            store.connection.pragma_update(None, "user_version", FORMAT + 1).unwrap();
        }
        let cases = [
            (&garbage, "not a readable ibo session file"),
            (&empty, "the file is empty"),
            (&other, "another application"),
            (&newer, "storage format 2; this build reads format 1"),
        ];
        for (path, message) in cases {
            let before = std::fs::read(path).unwrap();
            let error = SqliteStore::open(path).err().expect("refused").to_string();
            assert!(error.contains(message), "{error}");
            assert!(error.contains("left untouched"), "{error}");
            assert_eq!(std::fs::read(path).unwrap(), before, "{} was modified", path.display());
        }
    }

    /// A flipped page in the middle of an intact file is found by quick_check.
    #[test]
    fn a_damaged_page_is_found() {
        let path = temp_path("damaged");
        let spec = SpecRequest::default().build().unwrap();
        {
            let mut store = SqliteStore::create(&path, &spec).unwrap();
            for episode in 0..200 {
                store.append(&observation(episode), &"s".repeat(2000)).unwrap();
            }
            store.connection.execute_batch("PRAGMA wal_checkpoint(TRUNCATE);").unwrap();
        }
        let mut bytes = std::fs::read(&path).unwrap();
        let page = 4096;
        let middle = (bytes.len() / page / 2) * page;
        for b in &mut bytes[middle..middle + page] {
            *b = 0xff;
        }
        std::fs::write(&path, &bytes).unwrap();
        let error = SqliteStore::open(&path).err().expect("refused");
        assert!(matches!(error, Error::Corrupt { .. }), "{error}");
        assert_eq!(std::fs::read(&path).unwrap(), bytes);
    }
}
