//! The library's error type. Every message is one line that names what went wrong, where, and
//! (for configuration) the field and its allowed range.

use thiserror::Error;

#[derive(Debug, Error)]
pub enum Error {
    /// A configuration value is out of range or inconsistent.
    #[error("config error: {0}")]
    Config(String),
    /// The dynamics broke down (NaN, exploding overlap); the last checkpoint is kept.
    #[error("simulation failed at step {step} (strain {strain:.6}): {what}")]
    Blowup { step: u64, strain: f64, what: String },
    /// A minimiser did not reach its tolerance.
    #[error("{what} did not converge: max|F| = {fmax:.3e} after {iterations} iterations (tolerance {tol:.1e})")]
    NotConverged { what: String, fmax: f64, iterations: u64, tol: f64 },
    /// A file could not be parsed.
    #[error("{path}: {what}")]
    Format { path: String, what: String },
    /// (The OS error is part of the message, not a chained source, so that it is printed
    /// once.)
    #[error("{path}: {cause}")]
    Io { path: String, cause: std::io::Error },
    /// Another live process holds the run directory.
    #[error("{0}")]
    Busy(String),
    /// A directory holds a run of another config, protocol or checkpoint layout.
    #[error("{0}")]
    Mismatch(String),
    /// Tasks of a sweep failed (each has its error in its directory).
    #[error("{failed} sweep tasks failed; see softshear sweep status {dir}")]
    TasksFailed { failed: usize, dir: String },
    /// The run was asked to stop (signal); a checkpoint was written.
    #[error("interrupted at step {step}; checkpoint written, rerun the same command to resume")]
    Interrupted { step: u64 },
}

impl Error {
    pub fn io(path: impl AsRef<std::path::Path>, source: std::io::Error) -> Self {
        Error::Io { path: path.as_ref().display().to_string(), cause: source }
    }
}

pub type Result<T> = std::result::Result<T, Error>;
