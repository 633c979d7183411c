//! [`SqliteStore`]: a session in one embedded SQLite file.
//!
//! - Durability: WAL journal with `synchronous = FULL`, one commit per event (the snapshot in
//!   the same commit), and a `wal_checkpoint(TRUNCATE)` after it, before
//!   [`SessionStore::append`] returns: an acknowledged event is always in the main file, so no
//!   damage to `-wal` or `-shm` (a flipped byte, a cut, a deletion) can lose it. At most the
//!   one event that was being written when the process died, never acknowledged, lives only in
//!   the WAL.
//! - Integrity: every event carries a SHA-256 hash chained to the previous one (the first to
//!   the stored settings); every open verifies the chain and `quick_check`, and a mismatch is
//!   refused with the events that are intact named.
//! - Touching nothing that is refused: an existing file is first inspected through a
//!   read-only connection (no WAL conversion, no checkpoint, no deletion of `-wal`); only a
//!   file that passes every check is opened for writing. A new file is written under a
//!   temporary name and linked into place once complete, so a failed creation (a full disk)
//!   leaves no file behind.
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
/// `PRAGMA application_id` of the results database of `ibo experiment` ("IBOX",
/// `ibo_experiments::store::APPLICATION_ID`; this crate does not depend on that one): such a
/// file given as a session is refused with the command that reads it.
const EXPERIMENT_RESULTS_ID: i32 = 0x4942_4f58;
/// Storage format written and read by this build (2: events carry a hash chain, and every
/// commit is checkpointed into the main file).
pub const FORMAT: u32 = 2;

const SCHEMA: &str = "
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE spec (id INTEGER PRIMARY KEY CHECK (id = 1), body TEXT NOT NULL);
CREATE TABLE events (
    seq INTEGER PRIMARY KEY,
    episode INTEGER NOT NULL,
    kind TEXT NOT NULL,
    body TEXT NOT NULL,
    recorded_at_ms INTEGER NOT NULL,
    hash TEXT NOT NULL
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
    /// The hash of the last event (of the settings before the first event).
    last_hash: String,
}

/// The chain's hash of one event: SHA-256 over the previous hash, the sequence number, the
/// commit time and the event's JSON, hex-encoded.
pub fn chain_hash(previous: &str, seq: u64, recorded_at_ms: i64, body: &str) -> String {
    use sha2::{Digest, Sha256};
    let mut hasher = Sha256::new();
    for part in [previous, &seq.to_string(), &recorded_at_ms.to_string(), body] {
        hasher.update(part.as_bytes());
        hasher.update(b"\n");
    }
    hasher.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// The hash the chain starts from: that of the stored settings.
fn genesis(spec_body: &str) -> String {
    chain_hash("", 0, 0, spec_body)
}

/// What an inspection of an existing file found.
struct Inspected {
    spec: SessionSpec,
    info: StoreInfo,
    events: Vec<LoggedEvent>,
    last_hash: String,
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

    /// Creates a new session file; refuses a path that exists. The file is written under a
    /// temporary name in the same folder and linked into place once complete, so an error
    /// (a full disk, a missing folder) leaves nothing at `path`.
    pub fn create(path: &Path, spec: &SessionSpec) -> Result<Self> {
        let refuse = |reason: String| Error::InvalidConfig {
            setting: crate::error::Setting::Session,
            reason,
        };
        if path.exists() {
            return Err(refuse(format!(
                "{} exists; open it instead of creating it",
                path.display()
            )));
        }
        let parent = match path.parent() {
            Some(parent) if !parent.as_os_str().is_empty() => parent,
            _ => Path::new("."),
        };
        let folder = std::fs::canonicalize(parent).map_err(|e| {
            refuse(format!(
                "the folder of {} cannot be used ({e}); create the folder first",
                path.display()
            ))
        })?;
        let name = path
            .file_name()
            .ok_or_else(|| refuse(format!("{} does not name a file", path.display())))?;
        let target = folder.join(name);
        let temporary =
            folder.join(format!(".{}.creating-{}", name.to_string_lossy(), std::process::id()));
        let _ = std::fs::remove_file(&temporary);
        let written = Self::write_new(&temporary, spec).and_then(|()| {
            std::fs::hard_link(&temporary, &target).map_err(|source| Error::Io {
                what: format!("cannot put the new session file at {}", target.display()),
                source,
            })
        });
        let _ = std::fs::remove_file(&temporary);
        written?;
        Self::open(&target)
    }

    /// Writes a complete new session file at `path` (which must not exist) and closes it.
    fn write_new(path: &Path, spec: &SessionSpec) -> Result<()> {
        let sql = |source| Error::Sqlite { path: path.to_path_buf(), source };
        let flags = OpenFlags::SQLITE_OPEN_READ_WRITE
            | OpenFlags::SQLITE_OPEN_CREATE
            | OpenFlags::SQLITE_OPEN_NO_MUTEX;
        let mut connection = Connection::open_with_flags(path, flags).map_err(sql)?;
        configure(&connection).map_err(sql)?;
        let tx = connection.transaction().map_err(sql)?;
        tx.execute_batch(SCHEMA).map_err(sql)?;
        tx.pragma_update(None, "application_id", APPLICATION_ID).map_err(sql)?;
        tx.pragma_update(None, "user_version", FORMAT).map_err(sql)?;
        let meta = [
            ("created_by", format!("ibo {}", env!("CARGO_PKG_VERSION"))),
            ("created_at_ms", now_ms().to_string()),
        ];
        for (key, value) in meta {
            tx.execute("INSERT INTO meta (key, value) VALUES (?1, ?2)", params![key, value])
                .map_err(sql)?;
        }
        tx.execute("INSERT INTO spec (id, body) VALUES (1, ?1)", [serde_json::to_string(spec)?])
            .map_err(sql)?;
        tx.commit().map_err(sql)?;
        checkpoint(&connection).map_err(sql)?;
        connection.close().map_err(|(_, e)| sql(e))
    }

    /// Reads a session file without changing a byte of it, its `-wal` or its `-shm`: for
    /// `ibo session` and exports. A file another server holds is read as of its last commit.
    pub fn inspect(path: &Path) -> Result<Self> {
        let connection = read_only(path)?;
        let found = inspect(path, &connection)?;
        Ok(Self {
            path: path.to_path_buf(),
            connection,
            spec: found.spec,
            info: found.info,
            last_seq: found.events.len() as u64,
            last_hash: found.last_hash,
        })
    }

    /// Opens an existing session file and locks it. The file is inspected read-only first;
    /// nothing is written to a file that fails a check (see the [module docs](self)).
    pub fn open(path: &Path) -> Result<Self> {
        let path_buf = path.to_path_buf();
        if !path.is_file() {
            return Err(Error::Corrupt {
                path: path_buf,
                reason: "it does not exist or is not a regular file".into(),
            });
        }
        // Refuses a file that is damaged or of another format before anything can write to
        // it. A server writing the file meanwhile can make this read see a torn commit: read
        // again before refusing; a file in use is then refused as Locked below.
        if let Err(error) = read_only(path).and_then(|c| inspect(path, &c)) {
            std::thread::sleep(Duration::from_millis(100));
            if read_only(path).and_then(|c| inspect(path, &c)).is_err() {
                return Err(error);
            }
        }
        let classify = |source: rusqlite::Error| classify(path, source);
        let flags = OpenFlags::SQLITE_OPEN_READ_WRITE | OpenFlags::SQLITE_OPEN_NO_MUTEX;
        let connection = Connection::open_with_flags(path, flags).map_err(classify)?;
        lock(path, &connection)?;
        if connection.is_readonly(rusqlite::DatabaseName::Main).map_err(classify)? {
            return Err(Error::Corrupt {
                path: path_buf,
                reason: "it can only be opened read-only (file permissions, or a damaged \
                         header); `ibo session FILE` can still read it"
                    .into(),
            });
        }
        // Take the write lock now, so that a second opener fails at open, not at first write.
        connection.execute_batch("BEGIN EXCLUSIVE; COMMIT;").map_err(classify)?;
        configure(&connection).map_err(classify)?;
        // A transaction committed but not yet checkpointed when the last server died is in the
        // WAL: move it into the main file, then check the whole log again.
        checkpoint(&connection).map_err(classify)?;
        let found = inspect(path, &connection)?;
        Ok(Self {
            path: path_buf,
            connection,
            spec: found.spec,
            info: found.info,
            last_seq: found.events.len() as u64,
            last_hash: found.last_hash,
        })
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn sql(&self, source: rusqlite::Error) -> Error {
        classify(&self.path, source)
    }
}

/// An immutable read-only connection: no lock, no `-wal`, no `-shm` is read, made or changed.
/// It sees what the main file holds, which is every acknowledged event (see the module docs).
fn read_only(path: &Path) -> Result<Connection> {
    let classify = |source: rusqlite::Error| classify(path, source);
    let absolute = std::fs::canonicalize(path).map_err(|source| Error::Io {
        what: format!("cannot resolve {}", path.display()),
        source,
    })?;
    let mut uri = String::from("file:");
    for byte in absolute.to_string_lossy().bytes() {
        match byte {
            b'?' | b'#' | b'%' => uri.push_str(&format!("%{byte:02X}")),
            _ => uri.push(byte as char),
        }
    }
    uri.push_str("?immutable=1");
    let flags = OpenFlags::SQLITE_OPEN_READ_ONLY
        | OpenFlags::SQLITE_OPEN_NO_MUTEX
        | OpenFlags::SQLITE_OPEN_URI;
    Connection::open_with_flags(uri, flags).map_err(classify)
}

/// Takes (or fails to take) the connection's lock with its first read.
fn lock(path: &Path, connection: &Connection) -> Result<()> {
    connection.busy_timeout(Duration::ZERO).map_err(|e| classify(path, e))?;
    connection.pragma_update(None, "locking_mode", "EXCLUSIVE").map_err(|e| classify(path, e))?;
    connection
        .query_row("PRAGMA application_id", [], |row| row.get::<_, i32>(0))
        .map(|_| ())
        .map_err(|e| classify(path, e))
}

/// Every check of an existing file: identity, format, `quick_check`, the settings, the
/// metadata and the hash chain of the log. Reads only.
fn inspect(path: &Path, connection: &Connection) -> Result<Inspected> {
    let path_buf = path.to_path_buf();
    let classify = |source: rusqlite::Error| classify(path, source);
    let application_id: i32 =
        connection.query_row("PRAGMA application_id", [], |row| row.get(0)).map_err(classify)?;
    if application_id == EXPERIMENT_RESULTS_ID {
        let folder = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.display().to_string(),
            _ => ".".to_string(),
        };
        return Err(Error::ExperimentResults { path: path_buf, folder });
    }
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
    let mut last_hash = genesis(&body);
    let mut statement = connection
        .prepare("SELECT seq, recorded_at_ms, body, hash FROM events ORDER BY seq")
        .map_err(classify)?;
    let rows = statement
        .query_map([], |row| {
            Ok((
                row.get::<_, i64>(0)?,
                row.get::<_, i64>(1)?,
                row.get::<_, String>(2)?,
                row.get::<_, String>(3)?,
            ))
        })
        .map_err(classify)?;
    let mut events = Vec::new();
    for (index, row) in rows.enumerate() {
        let (seq, recorded_at_ms, body, hash) = row.map_err(classify)?;
        let intact = |what: String| Error::Corrupt {
            path: path_buf.clone(),
            reason: format!(
                "{what}; events 1 to {index} are intact (restore a backup of the file, or read \
                 them with `sqlite3 FILE \"SELECT body FROM events WHERE seq <= {index}\"`)"
            ),
        };
        if seq != index as i64 + 1 {
            return Err(intact(format!("the log jumps from event {index} to event {seq}")));
        }
        if chain_hash(&last_hash, seq as u64, recorded_at_ms, &body) != hash {
            return Err(intact(format!("event {seq} does not match its hash")));
        }
        let event = serde_json::from_str(&body).map_err(|e| Error::Incompatible {
            path: path_buf.clone(),
            reason: format!("event {seq} cannot be read by this build: {e}"),
        })?;
        events.push(LoggedEvent { seq: seq as u64, recorded_at_ms, event });
        last_hash = hash;
    }
    Ok(Inspected { spec, info, events, last_hash })
}

/// Moves every committed transaction from the WAL into the main file and empties the WAL.
fn checkpoint(connection: &Connection) -> rusqlite::Result<()> {
    let busy: i64 =
        connection.query_row("PRAGMA wal_checkpoint(TRUNCATE)", [], |row| row.get(0))?;
    if busy != 0 {
        return Err(rusqlite::Error::SqliteFailure(
            rusqlite::ffi::Error::new(rusqlite::ffi::SQLITE_BUSY),
            Some("the checkpoint could not complete".into()),
        ));
    }
    Ok(())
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
        Ok(inspect(&self.path, &self.connection)?.events)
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
        let hash = chain_hash(&self.last_hash, seq, recorded_at_ms, &body);
        let tx = self.connection.transaction().map_err(sql)?;
        tx.execute(
            "INSERT INTO events (seq, episode, kind, body, recorded_at_ms, hash) \
             VALUES (?1, ?2, ?3, ?4, ?5, ?6)",
            params![seq as i64, event.episode() as i64, event.kind(), body, recorded_at_ms, hash],
        )
        .map_err(sql)?;
        tx.execute(
            "INSERT OR REPLACE INTO snapshot (id, seq, state) VALUES (1, ?1, ?2)",
            params![seq as i64, state],
        )
        .map_err(sql)?;
        tx.commit().map_err(sql)?; // synchronous = FULL: the WAL is fsynced here
        checkpoint(&self.connection).map_err(sql)?; // and now the main file holds it
        self.last_seq = seq;
        self.last_hash = hash;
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
            ticket: None,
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
            (&newer, "storage format 3; this build reads format 2"),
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

    /// Inspecting a file (as `ibo session` does) changes no byte of it or of its `-wal`, makes
    /// no `-shm`, and works on a read-only file; a frame left in the WAL by a crash stays.
    #[test]
    fn inspecting_touches_nothing() {
        let path = temp_path("inspect");
        let spec = SpecRequest::default().build().unwrap();
        {
            let mut store = SqliteStore::create(&path, &spec).unwrap();
            store.append(&observation(0), "{}").unwrap();
        }
        // A crash after a commit that was not checkpointed leaves frames in the WAL.
        let raw = Connection::open(&path).unwrap();
        raw.execute("INSERT INTO meta (key, value) VALUES ('crash', 'x')", []).unwrap();
        std::mem::forget(raw);
        let wal = path.with_file_name("session.sqlite-wal");
        let shm = path.with_file_name("session.sqlite-shm");
        let _ = std::fs::remove_file(&shm);
        let (main, log) = (std::fs::read(&path).unwrap(), std::fs::read(&wal).unwrap());
        assert!(!log.is_empty(), "the WAL holds the crashed commit");
        let mut permissions = std::fs::metadata(&path).unwrap().permissions();
        permissions.set_readonly(true);
        std::fs::set_permissions(&path, permissions.clone()).unwrap();
        let store = SqliteStore::inspect(&path).unwrap();
        assert_eq!(store.events().unwrap().len(), 1);
        drop(store);
        assert_eq!(std::fs::read(&path).unwrap(), main);
        assert_eq!(std::fs::read(&wal).unwrap(), log);
        assert!(!shm.exists(), "inspecting made a -shm file");
        #[allow(clippy::permissions_set_readonly_false)]
        permissions.set_readonly(false);
        std::fs::set_permissions(&path, permissions).unwrap();
    }

    /// A byte changed inside an event (the file stays a valid database, so quick_check passes)
    /// breaks the hash chain: the file is refused, untouched, naming the intact events.
    #[test]
    fn a_changed_event_breaks_the_chain_and_names_the_intact_events() {
        let path = temp_path("chain");
        let spec = SpecRequest::default().build().unwrap();
        {
            let mut store = SqliteStore::create(&path, &spec).unwrap();
            for episode in 0..5 {
                let event = Event::Observation {
                    episode,
                    ticket: None,
                    x: vec![0.5; 15],
                    y: 40.0 + episode as f64,
                    source: Source::Init,
                    seed: 9,
                    evaluation_ms: 1.0,
                };
                store.append(&event, "{}").unwrap();
            }
        }
        let mut bytes = std::fs::read(&path).unwrap();
        let needle = b"\"y\":43.0";
        let at = bytes.windows(needle.len()).position(|w| w == needle).expect("event 4's body");
        bytes[at + 5] = b'9'; // y = 49.0: still valid JSON, still a valid page
        std::fs::write(&path, &bytes).unwrap();
        let error = SqliteStore::open(&path).err().expect("refused").to_string();
        assert!(error.contains("event 4 does not match its hash"), "{error}");
        assert!(error.contains("events 1 to 3 are intact"), "{error}");
        assert_eq!(std::fs::read(&path).unwrap(), bytes, "a refused file was changed");
    }

    /// A creation that fails (here: the folder does not exist, as with `nodir/../x.sqlite`)
    /// leaves no file behind, and a path through a missing folder never reaches another file.
    #[test]
    fn a_failed_creation_leaves_nothing() {
        let dir = temp_path("create").parent().unwrap().to_path_buf();
        let foreign = dir.join("foreign.sqlite");
        Connection::open(&foreign).unwrap().execute_batch("CREATE TABLE t (x);").unwrap();
        let before = std::fs::read(&foreign).unwrap();
        let through_missing = dir.join("nodir").join("..").join("foreign.sqlite");
        let spec = SpecRequest::default().build().unwrap();
        let error = SqliteStore::open_or_create(&through_missing, || Ok(spec.clone()))
            .err()
            .expect("refused")
            .to_string();
        assert!(error.contains("create the folder first"), "{error}");
        assert_eq!(std::fs::read(&foreign).unwrap(), before, "the foreign database was changed");
        let leftovers: Vec<_> =
            std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert!(
            leftovers.iter().all(|n| !n.to_string_lossy().contains("creating")),
            "{leftovers:?}"
        );
    }

    /// A damaged header that leaves the file readable but not writable (the write-version
    /// byte, offset 18, raised above 2) is refused at open, untouched; it used to start and
    /// fail at the first write with 503 "readonly database".
    #[test]
    fn a_header_that_forbids_writing_is_refused_at_open() {
        let path = temp_path("readonly-header");
        let spec = SpecRequest::default().build().unwrap();
        {
            let mut store = SqliteStore::create(&path, &spec).unwrap();
            store.append(&observation(0), "{}").unwrap();
        }
        let mut bytes = std::fs::read(&path).unwrap();
        bytes[18] = 3;
        std::fs::write(&path, &bytes).unwrap();
        let error = SqliteStore::open(&path).err().expect("refused").to_string();
        assert!(error.contains("read-only"), "{error}");
        assert_eq!(std::fs::read(&path).unwrap(), bytes, "a refused file was changed");
        assert_eq!(SqliteStore::inspect(&path).unwrap().events().unwrap().len(), 1);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
        /// Fuzzing the session opener: a session file with bytes changed anywhere is opened or
        /// refused without a panic; a refused file is left as it was, and an opened one holds
        /// no event the original did not.
        #[test]
        fn damaged_files_are_opened_or_refused_never_panicking(
            flips in proptest::collection::vec((0usize..1 << 20, 1u8..=255), 1..6)
        ) {
            use std::sync::OnceLock;
            static TEMPLATE: OnceLock<Vec<u8>> = OnceLock::new();
            let template = TEMPLATE.get_or_init(|| {
                let path = temp_path("fuzz-template");
                let spec = SpecRequest::default().build().unwrap();
                let mut store = SqliteStore::create(&path, &spec).unwrap();
                for episode in 0..20 {
                    store.append(&observation(episode), "{}").unwrap();
                }
                drop(store);
                std::fs::read(&path).unwrap()
            });
            let mut bytes = template.clone();
            for (at, mask) in flips {
                let at = at % bytes.len();
                bytes[at] ^= mask;
            }
            let path = temp_path("fuzz-case");
            std::fs::write(&path, &bytes).unwrap();
            match SqliteStore::open(&path) {
                Ok(store) => proptest::prop_assert!(store.events().unwrap().len() <= 20),
                Err(_) => proptest::prop_assert_eq!(std::fs::read(&path).unwrap(), bytes),
            }
        }
    }
}
