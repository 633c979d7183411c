//! The crate's one error type. Every message says what went wrong and what to do about it.

use std::path::PathBuf;

/// Everything that can go wrong in an experiment, a store or a report.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The config file could not be read.
    #[error("cannot read the config {file}: {source}; check the path")]
    ReadConfig {
        /// The file.
        file: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The config is not valid TOML, has an unknown or missing key, or a value of the wrong
    /// type. `message` comes from the TOML parser and shows the line.
    #[error("{file}: {message}")]
    ConfigSyntax {
        /// The file.
        file: String,
        /// The parser's message (line, key, what was expected).
        message: String,
    },
    /// A key has an impossible value.
    #[error("{file}: `{key}` = {value}: {allowed}")]
    ConfigValue {
        /// The file.
        file: String,
        /// The key, dotted (`interaction.regular.every`).
        key: String,
        /// The value as given.
        value: String,
        /// What is allowed instead.
        allowed: String,
    },
    /// The results folder holds results of another config.
    #[error(
        "{dir} holds results of a different config (differences: {differences}); resuming \
         never mixes configs: resume with the config that made them, or choose another \
         results folder"
    )]
    ConfigMismatch {
        /// The results folder.
        dir: PathBuf,
        /// The top-level keys whose values differ.
        differences: String,
    },
    /// The results folder already holds results and resuming was not asked for.
    #[error(
        "{dir} already holds results; resume them to continue, or choose another results \
         folder (or delete this one) to start afresh"
    )]
    AlreadyExists {
        /// The results folder.
        dir: PathBuf,
    },
    /// Another process is writing the results folder.
    #[error(
        "{dir} is in use by another running `ibo experiment` or `ibo sweep` (it holds \
         {dir}/results.lock); wait until it ends, or choose another results folder"
    )]
    InUse {
        /// The results folder.
        dir: PathBuf,
    },
    /// There are no results to report on.
    #[error("{dir} holds no experiment results ({reason}); run `ibo experiment CONFIG --out {dir}` first")]
    NoResults {
        /// The results folder.
        dir: PathBuf,
        /// Why.
        reason: String,
    },
    /// The SQLite store failed.
    #[error("results database {file}: {source}")]
    Store {
        /// The database file.
        file: PathBuf,
        /// The SQLite error.
        source: rusqlite::Error,
    },
    /// A file could not be written or read.
    #[error("{path}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// One run failed (an optimizer or environment error).
    #[error("condition {condition}, run {run}")]
    Run {
        /// The condition's name.
        condition: String,
        /// The 0-based run index.
        run: usize,
        /// What failed.
        #[source]
        source: Box<ibo_interactive::RunError>,
    },
    /// A figure could not be rendered.
    #[error("rendering {figure}: {message}")]
    Render {
        /// The figure's file name.
        figure: String,
        /// What failed.
        message: String,
    },
    /// A statistic was asked of unsuitable data.
    #[error("statistics: {0}")]
    Statistics(String),
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// An [`Error::Io`] for `path`.
pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Error {
    let path = path.into();
    move |source| Error::Io { path, source }
}
