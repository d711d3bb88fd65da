//! The native half of the `softshear` Python package: config validation and the run
//! protocols, the same library code as the CLI (same bits for the same config). The Python
//! half (`python/softshear/__init__.py`) wraps these in `Config`, `run`, `aqs` and `load`.
//!
//! A run computes with the GIL released, on a worker thread; the calling thread wakes every
//! 50 ms to let Python handle signals, and on Ctrl-C sets the run's stop flag, so the run
//! checkpoints exactly as the CLI does on SIGINT, then raises `KeyboardInterrupt`.

#[pyo3::pymodule]
mod _softshear {
    use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
    use pyo3::prelude::*;
    use softshear::config::Config;
    use softshear::error::Error;
    use softshear::run::{self, Control, Outcome, Progress};
    use std::path::{Path, PathBuf};
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    use std::time::Duration;

    fn config_of(text: &str, overrides: Vec<String>) -> PyResult<Config> {
        Config::from_toml(text, &overrides).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// Validate a TOML config with `key=value` overrides (the CLI's `--set`); return the
    /// resolved config as TOML. Raises ValueError with the CLI's one-line message.
    #[pyfunction]
    #[pyo3(signature = (text, overrides = Vec::new()))]
    fn resolve(text: &str, overrides: Vec<String>) -> PyResult<String> {
        Ok(config_of(text, overrides)?.to_toml())
    }

    /// The resolved config as JSON (for `Config.to_dict`).
    #[pyfunction]
    fn config_json(text: &str) -> PyResult<String> {
        serde_json::to_string(&config_of(text, Vec::new())?)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }

    /// The summary's JSON text of a finished run directory.
    fn summary_text(dir: &Path) -> PyResult<String> {
        std::fs::read_to_string(dir.join(run::SUMMARY))
            .map_err(|e| PyRuntimeError::new_err(format!("{}: {e}", dir.display())))
    }

    /// Run `protocol` ("shear" or "aqs") for the TOML config into `out`, resuming a
    /// checkpoint there; return the summary as JSON text.
    #[pyfunction]
    fn execute(py: Python<'_>, protocol: &str, text: &str, out: PathBuf) -> PyResult<String> {
        let cfg = config_of(text, Vec::new())?;
        if !matches!(protocol, "shear" | "aqs") {
            return Err(PyValueError::new_err(format!("protocol {protocol}: shear or aqs")));
        }
        let stop = Arc::new(AtomicBool::new(false));
        let worker = {
            let (stop, out, protocol) = (Arc::clone(&stop), out.clone(), protocol.to_string());
            std::thread::spawn(move || -> Result<bool, Error> {
                let mut quiet = |_: Progress| {};
                let mut ctl = Control { stop: &stop, progress: &mut quiet, halt_after_steps: None };
                // Finished (or already done), as against stopped at a checkpoint.
                Ok(match protocol.as_str() {
                    "shear" => !matches!(
                        run::run_shear(&cfg, &out, &mut ctl)?,
                        Outcome::Interrupted { .. }
                    ),
                    _ => !matches!(
                        run::aqs::run_aqs(&cfg, &out, &mut ctl)?,
                        Outcome::Interrupted { .. }
                    ),
                })
            })
        };
        let mut interrupted = None;
        while !worker.is_finished() {
            py.detach(|| std::thread::sleep(Duration::from_millis(50)));
            if let Err(e) = py.check_signals() {
                stop.store(true, Ordering::SeqCst);
                interrupted = Some(e);
            }
        }
        let result = worker.join().map_err(|_| PyRuntimeError::new_err("the run panicked"))?;
        match (result, interrupted) {
            (Ok(true), _) => summary_text(&out),
            (Ok(false), Some(e)) => Err(e),
            (Ok(false), None) => Err(PyKeyboardInterrupt::new_err("run stopped")),
            (Err(Error::Interrupted { .. }), Some(i)) => Err(i),
            (Err(e), _) => Err(PyRuntimeError::new_err(e.to_string())),
        }
    }
}
