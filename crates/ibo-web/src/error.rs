//! The one error type of the web crate. Every message says what went wrong and what to do.

use std::path::PathBuf;

/// Errors of the session store, the session driver and the server.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A setting of `ibo serve` is invalid (names the flag).
    #[error("invalid setting {flag}: {reason}")]
    InvalidConfig { flag: &'static str, reason: String },
    /// The session file is held by another running server.
    #[error(
        "{path} is in use by another running `ibo serve` (the file is locked); open that \
         server's page, stop it first, or pass another --session FILE"
    )]
    Locked { path: PathBuf },
    /// The session file is not a readable ibo session.
    #[error(
        "{path} is not a readable ibo session file: {reason}; it was left untouched. Restore \
         an intact copy or pass another --session FILE"
    )]
    Corrupt { path: PathBuf, reason: String },
    /// The session file was written by an incompatible build of ibo.
    #[error(
        "{path} was written by an incompatible ibo ({reason}); it was left untouched. Open it \
         with the ibo version that wrote it (`ibo session FILE --json OUT` exports it), or pass \
         another --session FILE"
    )]
    Incompatible { path: PathBuf, reason: String },
    /// The settings given on the command line differ from the stored session's.
    #[error(
        "{path} holds a session with {flag} {stored}, not {given}; drop {flag} to resume it, \
         or pass another --session FILE to start a new one"
    )]
    ConfigMismatch { path: PathBuf, flag: &'static str, stored: String, given: String },
    /// The episode's return could not be obtained from a plugged-in evaluator.
    #[error("the episode could not be evaluated: {0}")]
    Evaluation(String),
    /// SQLite failed (disk full, I/O error).
    #[error("session file {path}: {source}; check the disk and the file's permissions")]
    Sqlite {
        path: PathBuf,
        #[source]
        source: rusqlite::Error,
    },
    /// Replaying the log did not reproduce a logged step.
    #[error(
        "replaying the session log diverged at event {seq} (episode {episode}): {reason}; the \
         file was written by another build of ibo or was edited. Open it with that build, or \
         export it with `ibo session FILE --json OUT`"
    )]
    Diverged { seq: u64, episode: usize, reason: String },
    /// The interactive loop rejected a call.
    #[error(transparent)]
    Interactive(#[from] ibo_interactive::Error),
    /// The environment failed.
    #[error(transparent)]
    Env(#[from] ibo_envs::EnvError),
    /// Serialization of a stored record failed.
    #[error("stored record is not valid JSON ({0}); the session file is corrupt")]
    Json(#[from] serde_json::Error),
    /// Network or file I/O.
    #[error("{what}: {source}")]
    Io {
        what: String,
        #[source]
        source: std::io::Error,
    },
}

/// Result alias of the web crate.
pub type Result<T> = std::result::Result<T, Error>;

/// Shorthand for an [`Error::InvalidConfig`].
pub(crate) fn invalid(flag: &'static str, reason: impl Into<String>) -> Error {
    Error::InvalidConfig { flag, reason: reason.into() }
}
