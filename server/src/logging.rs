//! Log output on stderr: `--log-format text` (ANSI colours only when stderr
//! is a terminal, so files and `docker logs` stay plain) or `json` (one
//! object per line), filtered by `--log` (checked when the flags are parsed,
//! see [`crate::config::parse_log_filter`]).

use std::io::IsTerminal as _;

use tracing_subscriber::EnvFilter;

use crate::config::LogFormat;

/// Why logging could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The filter does not parse.
    #[error("--log {filter:?}: {message}")]
    Filter {
        /// The filter.
        filter: String,
        /// What is wrong.
        message: String,
    },
    /// A global subscriber is already installed.
    #[error("logging already set up: {0}")]
    Init(String),
}

/// Installs the global subscriber for `filter` in `format`, writing to stderr.
pub fn init(filter: &str, format: LogFormat) -> Result<(), LogError> {
    let env = EnvFilter::try_new(filter).map_err(|e| LogError::Filter {
        filter: filter.to_owned(),
        message: e.to_string(),
    })?;
    let builder = tracing_subscriber::fmt()
        .with_env_filter(env)
        .with_writer(std::io::stderr);
    let r = match format {
        LogFormat::Text => builder
            .with_ansi(std::io::stderr().is_terminal())
            .try_init(),
        LogFormat::Json => builder.json().with_ansi(false).try_init(),
    };
    r.map_err(|e| LogError::Init(e.to_string()))
}
