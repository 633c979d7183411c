//! The one error type of the web crate. Every message says what went wrong and what to do.

use std::path::PathBuf;

/// A setting of a session or a server, as the library names it; a front end maps it to its
/// own spelling (the CLI to a flag).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Setting {
    /// The task ([`crate::SpecRequest::env`]).
    Env,
    /// The IBO mode.
    Mode,
    /// The interaction metric and its settings.
    Metric,
    /// The episode budget.
    Episodes,
    /// The quasi-random initial design.
    InitialPoints,
    /// Acquisition candidates per ask.
    Candidates,
    /// The session seed.
    Seed,
    /// The preference variance of eq. 9.
    SigmaPref,
    /// The session file.
    Session,
    /// The address to listen on.
    Host,
    /// The access token.
    Token,
    /// The port to listen on.
    Port,
    /// The largest request body.
    BodyLimit,
}

impl Setting {
    /// The setting's name in messages.
    pub fn name(self) -> &'static str {
        match self {
            Self::Env => "env",
            Self::Mode => "mode",
            Self::Metric => "metric",
            Self::Episodes => "episodes",
            Self::InitialPoints => "initial points",
            Self::Candidates => "candidates",
            Self::Seed => "seed",
            Self::SigmaPref => "sigma_pref",
            Self::Session => "session file",
            Self::Host => "host",
            Self::Token => "token",
            Self::Port => "port",
            Self::BodyLimit => "body limit",
        }
    }
}

impl std::fmt::Display for Setting {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Errors of the session store, the session driver and the server.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A setting is invalid.
    #[error("invalid {setting}: {reason}")]
    InvalidConfig {
        /// Which setting.
        setting: Setting,
        /// Why, and what to give instead.
        reason: String,
    },
    /// The session file is held by another running server.
    #[error(
        "{path} is in use by another running `ibo serve` (the file is locked); open that \
         server's page, stop it first, or choose another session file"
    )]
    Locked {
        /// The file.
        path: PathBuf,
    },
    /// The session file is not a readable ibo session.
    #[error(
        "{path} is not a readable ibo session file: {reason}; it was left untouched. Restore \
         an intact copy or choose another session file"
    )]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// The file is the results database of `ibo experiment`, not a session file.
    #[error(
        "{path} is the results database of `ibo experiment`, not a session file; it was left \
         untouched. Read it with `ibo report {folder}`, or choose a session file"
    )]
    ExperimentResults {
        /// The file.
        path: PathBuf,
        /// The results folder that holds it (`ibo report` takes the folder).
        folder: String,
    },
    /// The session file was written by an incompatible build of ibo.
    #[error(
        "{path} was written by an incompatible ibo ({reason}); it was left untouched. Open it \
         with the ibo version that wrote it (`ibo session FILE --json OUT` exports it), or \
         choose another session file"
    )]
    Incompatible {
        /// The file.
        path: PathBuf,
        /// Which part does not fit.
        reason: String,
    },
    /// The settings given differ from the stored session's.
    #[error(
        "{path} holds a session with {setting} {stored}, not {given}; leave {setting} unset \
         to resume it, or choose another session file to start a new one"
    )]
    ConfigMismatch {
        /// The file.
        path: PathBuf,
        /// Which setting differs.
        setting: Setting,
        /// The stored value.
        stored: String,
        /// The value given.
        given: String,
    },
    /// The server cannot listen on the address.
    #[error("cannot listen on {address}: {source}; choose another port (0 picks a free one)")]
    Listen {
        /// `ip:port`.
        address: String,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// SQLite failed (disk full, I/O error).
    #[error("session file {path}: {source}; check the disk and the file's permissions")]
    Sqlite {
        /// The file.
        path: PathBuf,
        /// SQLite's error.
        #[source]
        source: rusqlite::Error,
    },
    /// Replaying the log did not reproduce a logged step.
    #[error(
        "replaying the session log diverged at event {seq} (episode {episode}): {reason}; the \
         file was written by another build of ibo or was edited. Open it with that build, or \
         export it with `ibo session FILE --json OUT`"
    )]
    Diverged {
        /// The event.
        seq: u64,
        /// Its episode.
        episode: usize,
        /// What differed.
        reason: String,
    },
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
        /// What was being done.
        what: String,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
}

/// Result alias of the web crate.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// The setting the error is about, if it is about one (for a front end to name it).
    pub fn setting(&self) -> Option<Setting> {
        match self {
            Self::InvalidConfig { setting, .. } | Self::ConfigMismatch { setting, .. } => {
                Some(*setting)
            }
            Self::Locked { .. }
            | Self::Corrupt { .. }
            | Self::ExperimentResults { .. }
            | Self::Incompatible { .. } => Some(Setting::Session),
            Self::Listen { .. } => Some(Setting::Port),
            _ => None,
        }
    }
}

/// Shorthand for an [`Error::InvalidConfig`].
pub(crate) fn invalid(setting: Setting, reason: impl Into<String>) -> Error {
    Error::InvalidConfig { setting, reason: reason.into() }
}
