//! The native half of the `softshear` Python package: config validation, the protocols and
//! sweeps, readers of run outputs, and a step-by-step `Simulation`, all the same library code
//! as the CLI (same bits for the same config). The Python half (`python/softshear/__init__.py`)
//! wraps these in `Config`, `run`, `aqs`, `jamming_point`, `flow_curve`, `sweep` and `load`.
//!
//! Protocols compute with the GIL released, on a worker thread; the calling thread wakes every
//! 50 ms to let Python handle signals, and on Ctrl-C sets the run's stop flag, so the run
//! checkpoints exactly as the CLI does on SIGINT, then raises `KeyboardInterrupt`.

#[pyo3::pymodule]
mod _softshear {
    use numpy::{PyArray1, PyArray2};
    use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
    use pyo3::prelude::*;
    use pyo3::types::PyDict;
    use softshear::config::Config;
    use softshear::error::Error;
    use softshear::forces::{self, Scratch};
    use softshear::io::xyz;
    use softshear::neighbor::NeighborList;
    use softshear::observe::Observables;
    use softshear::prepare;
    use softshear::protocol::shear::{Discard, ShearRun, ShearSettings};
    use softshear::run::{self, Control, Outcome, Progress};
    use softshear::state::State;
    use softshear::sweep;
    use std::path::PathBuf;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    use std::time::Duration;

    fn config_of(text: &str, overrides: Vec<String>) -> PyResult<Config> {
        Config::from_toml(text, &overrides).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    fn runtime(e: impl std::fmt::Display) -> PyErr {
        PyRuntimeError::new_err(e.to_string())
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
        serde_json::to_string(&config_of(text, Vec::new())?).map_err(runtime)
    }

    /// The tables a run directory's `timeseries` is read from, in the order tried: the
    /// shear series (and its committed .gz form), then the AQS, flow-curve and jamming tables.
    #[pyfunction]
    fn series_tables() -> Vec<String> {
        let s = softshear::io::SERIES;
        vec![
            s.to_string(),
            format!("{s}.gz"),
            run::aqs::TABLE.into(),
            run::flow_curve::TABLE.into(),
            run::jamming::TABLE.into(),
        ]
    }

    /// Finished (or already done) as against stopped at a checkpoint.
    fn finished<S>(outcome: Outcome<S>) -> bool {
        !matches!(outcome, Outcome::Interrupted { .. })
    }

    /// Run `work` on a worker thread with the GIL released, polling for signals; Ctrl-C sets
    /// the stop flag `work` watches. Ok(true) when it finished, else the KeyboardInterrupt.
    fn interruptible(
        py: Python<'_>,
        work: impl FnOnce(&AtomicBool) -> Result<bool, Error> + Send + 'static,
    ) -> PyResult<()> {
        let stop = Arc::new(AtomicBool::new(false));
        let worker = {
            let stop = Arc::clone(&stop);
            std::thread::spawn(move || work(&stop))
        };
        let mut interrupted = None;
        while !worker.is_finished() {
            py.detach(|| std::thread::sleep(Duration::from_millis(50)));
            if let Err(e) = py.check_signals() {
                stop.store(true, Ordering::SeqCst);
                interrupted = Some(e);
            }
        }
        let result = worker.join().map_err(|_| runtime("the computation panicked"))?;
        match (result, interrupted) {
            (Ok(true), _) => Ok(()),
            (Ok(false), Some(e)) | (Err(Error::Interrupted { .. }), Some(e)) => Err(e),
            (Ok(false), None) => Err(PyKeyboardInterrupt::new_err("stopped")),
            (Err(e), _) => Err(runtime(e)),
        }
    }

    /// Run `protocol` ("shear", "aqs", "jamming_point" or "flow_curve") for the TOML config
    /// into `out`, resuming a checkpoint there, as the CLI command of that name does.
    #[pyfunction]
    fn execute(py: Python<'_>, protocol: &str, text: &str, out: PathBuf) -> PyResult<()> {
        let cfg = config_of(text, Vec::new())?;
        let protocol = match protocol {
            "shear" | "aqs" | "jamming_point" | "flow_curve" => protocol.to_string(),
            _ => {
                return Err(PyValueError::new_err(format!(
                    "protocol {protocol}: shear, aqs, jamming_point or flow_curve"
                )))
            }
        };
        interruptible(py, move |stop| {
            let mut quiet = |_: Progress| {};
            let mut ctl = Control { stop, progress: &mut quiet, halt_after_steps: None };
            Ok(match protocol.as_str() {
                "shear" => finished(run::run_shear(&cfg, &out, &mut ctl)?),
                "aqs" => finished(run::aqs::run_aqs(&cfg, &out, &mut ctl)?),
                "jamming_point" => finished(run::jamming::run_jamming_point(&cfg, &out, &mut ctl)?),
                _ => finished(run::flow_curve::run_flow_curve(&cfg, &out, &mut ctl)?),
            })
        })
    }

    /// `softshear sweep plan SWEEP --out OUT`, `sweep run OUT --jobs JOBS` and `sweep collect
    /// OUT` in one call; returns (done, total, failed). Ctrl-C checkpoints the running tasks.
    #[pyfunction]
    fn run_sweep(
        py: Python<'_>,
        sweep_file: PathBuf,
        out: PathBuf,
        jobs: usize,
    ) -> PyResult<(usize, usize, usize)> {
        sweep::create(&sweep_file, &out).map_err(|e| PyValueError::new_err(e.to_string()))?;
        let counts = Arc::new(std::sync::Mutex::new((0, 0, 0)));
        {
            let (counts, out) = (Arc::clone(&counts), out.clone());
            interruptible(py, move |stop| {
                let p = sweep::run_local(&out, jobs, stop, &|_| {})?;
                *counts.lock().expect("counts") = (p.done, p.total, p.failed);
                Ok(p.done + p.failed == p.total)
            })?;
        }
        sweep::collect::collect(&out).map_err(runtime)?;
        let c = *counts.lock().expect("counts");
        Ok(c)
    }

    /// Positions, velocities, radii and ids as numpy arrays in particle-id order, with the
    /// box, into `d` (a copy: particles are re-sorted in memory at each neighbour-list build,
    /// so a view of the engine's arrays would not keep its meaning). A 2D state gives (N, 2)
    /// positions and velocities and its spins about z as an (N,) `omega` (docs/model.md §16).
    fn put_state(py: Python<'_>, d: &Bound<'_, PyDict>, s: &State) -> PyResult<()> {
        let mut order: Vec<usize> = (0..s.len()).collect();
        order.sort_by_key(|&k| s.id[k]);
        let planar = s.space.is_planar();
        let rows = |v: &[glam::DVec3], wrap: bool| -> Vec<Vec<f64>> {
            order
                .iter()
                .map(|&k| {
                    let p = if wrap { s.space.wrap(v[k]) } else { v[k] };
                    if planar {
                        vec![p.x, p.y]
                    } else {
                        vec![p.x, p.y, p.z]
                    }
                })
                .collect()
        };
        let arr2 = |r: Vec<Vec<f64>>| PyArray2::from_vec2(py, &r).map_err(runtime);
        d.set_item("positions", arr2(rows(&s.pos, true))?)?;
        d.set_item("velocities", arr2(rows(&s.vel, false))?)?;
        if !s.omega.is_empty() && planar {
            let spins: Vec<f64> = order.iter().map(|&k| s.omega[k].z).collect();
            d.set_item("omega", PyArray1::from_vec(py, spins))?;
        } else if !s.omega.is_empty() {
            d.set_item("omega", arr2(rows(&s.omega, false))?)?;
        }
        d.set_item("dimension", s.space.dimension)?;
        let radii: Vec<f64> = order.iter().map(|&k| s.radius[k]).collect();
        d.set_item("radii", PyArray1::from_vec(py, radii))?;
        d.set_item("box_length", s.space.l)?;
        d.set_item("offset", s.space.offset())?;
        d.set_item("strain", s.space.strain)?;
        d.set_item("step", s.step)?;
        Ok(())
    }

    /// Every frame of an extended XYZ file written by softshear (final.xyz, trajectory.xyz),
    /// read by the library's reader: a list of dicts of numpy arrays, with `sigma_i` and `z_i`
    /// when the frame has them.
    #[pyfunction]
    fn read_xyz<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let text = std::fs::read_to_string(&path)
            .map_err(|e| runtime(format!("{}: {e}", path.display())))?;
        let frames = xyz::parse_frames(&text)
            .map_err(|e| PyValueError::new_err(format!("{}: {e}", path.display())))?;
        frames
            .into_iter()
            .map(|f| {
                let d = PyDict::new(py);
                put_state(py, &d, &f.state)?;
                if let Some(s) = f.sigma_i {
                    d.set_item("sigma_i", PyArray1::from_vec(py, s))?;
                }
                if let Some(z) = f.z_i {
                    d.set_item("z_i", PyArray1::from_vec(py, z))?;
                }
                Ok(d)
            })
            .collect()
    }

    /// The state a shear run's checkpoint holds, as `read_xyz` gives a frame.
    #[pyfunction]
    fn read_checkpoint<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
        let state = run::shear::checkpointed_state(&path).map_err(runtime)?;
        let d = PyDict::new(py);
        put_state(py, &d, &state)?;
        Ok(d)
    }

    /// A packing to work on step by step: relax it with FIRE, shear it at the config's rate
    /// with the paper's step bounds, read per-particle stress and contacts between steps.
    /// `Simulation(config).relax()` then `shear(n)` for the run's step count is the CLI's
    /// `run` (same bits), without its files.
    #[pyclass(module = "softshear._softshear")]
    struct Simulation {
        cfg: Config,
        /// The state and its list before shearing (or after a relax); exactly one of
        /// `still` and `shear` holds them.
        still: Option<(State, NeighborList)>,
        /// The shear run once shearing has begun, until the next relax.
        shear: Option<ShearRun>,
    }

    impl Simulation {
        /// The state and list wherever they live now.
        fn parts(&self) -> (&State, &NeighborList) {
            match (&self.still, &self.shear) {
                (Some((s, nl)), _) => (s, nl),
                (None, Some(r)) => (&r.state, &r.nl),
                (None, None) => unreachable!("a simulation holds its state"),
            }
        }

        /// Per-particle observables on a copy of the state (an observing force evaluation
        /// rewrites the forces, which the next step's kick must not see).
        fn observe(&self) -> (State, Scratch, Observables) {
            let (s, nl) = self.parts();
            let mut s = s.clone();
            let mut per = Scratch::default();
            let field = ShearSettings::from_config(&self.cfg, s.space.strain).field;
            let sums = forces::compute::<true>(&mut s, nl, &field, &mut per);
            let o = Observables::from_sums(&s, &sums, self.cfg.system.mass);
            (s, per, o)
        }
    }

    #[pymethods]
    impl Simulation {
        /// The config's initial configuration (a random packing of `system.n` spheres at
        /// `system.phi` from `system.seed`, or `system.init_file`), not yet relaxed.
        #[new]
        fn new(text: &str) -> PyResult<Self> {
            let cfg = config_of(text, Vec::new())?;
            let (mut state, _) = prepare::initial_state(&cfg, cfg.system.seed).map_err(runtime)?;
            let nl = NeighborList::with(&mut state, &cfg.neighbor).map_err(runtime)?;
            Ok(Self { cfg, still: Some((state, nl)), shear: None })
        }

        /// FIRE at fixed volume and strain to `fire.force_tol` (docs/model.md §4.1 step 2),
        /// then u = 0; returns the FIRE report as a dict. Ends any shear run: the next
        /// `shear` starts a new one from here.
        fn relax<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
            if let Some(r) = self.shear.take() {
                self.still = Some((r.state, r.nl));
            }
            let cfg = &self.cfg;
            let (state, nl) = self.still.as_mut().expect("a still state");
            // As `run` prepares its start: frictionless FIRE, then at rest.
            let relax = || prepare::relax(state, nl, &cfg.contact, &cfg.fire, None);
            let report = py.detach(|| run::in_pool(cfg, relax)).map_err(runtime)?;
            prepare::at_rest(state);
            let d = PyDict::new(py);
            d.set_item("iterations", report.iterations)?;
            d.set_item("force_evaluations", report.force_evaluations)?;
            d.set_item("fmax", report.fmax)?;
            d.set_item("energy", report.energy)?;
            d.set_item("pressure", report.pressure)?;
            Ok(d)
        }

        /// Advance `steps` shear steps (the config's rate, dt and strain step; the shear
        /// strain counts from where shearing began). Ctrl-C stops after the current block
        /// of 1000 steps, with the state consistent, and raises KeyboardInterrupt.
        fn shear(&mut self, py: Python<'_>, steps: u64) -> PyResult<()> {
            if let Some((state, nl)) = self.still.take() {
                let mut settings = ShearSettings::from_config(&self.cfg, state.space.strain);
                // Open-ended: the caller decides when to stop.
                settings.total_steps = u64::MAX;
                self.shear = Some(ShearRun::new(state, nl, settings, self.cfg.shear.window));
            }
            let cfg = &self.cfg;
            let run = self.shear.as_mut().expect("a shear run");
            let end = run.state.step + steps;
            while run.state.step < end {
                let until = (run.state.step + 1000).min(end);
                py.detach(|| run::in_pool(cfg, || run.advance(until, &mut Discard)))
                    .map_err(runtime)?;
                py.check_signals()?;
            }
            Ok(())
        }

        /// Shear steps taken since shearing began.
        #[getter]
        fn step(&self) -> u64 {
            self.shear.as_ref().map_or(0, |r| r.state.step)
        }

        /// The state now: positions (wrapped into the box), velocities (peculiar), radii,
        /// box length, Lees-Edwards offset, accumulated strain.
        fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
            let d = PyDict::new(py);
            put_state(py, &d, self.parts().0)?;
            Ok(d)
        }

        /// The instantaneous observables (docs/model.md §6) and, in particle-id order, the
        /// per-particle stress sigma_i and contact number z_i.
        fn observables<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
            let (s, per, o) = self.observe();
            let sigma = Observables::sigma_i(&s, &per);
            let mut order: Vec<usize> = (0..s.len()).collect();
            order.sort_by_key(|&k| s.id[k]);
            let d = PyDict::new(py);
            for (k, v) in [
                ("sigma_el", o.sigma_el),
                ("sigma_dis", o.sigma_dis),
                ("sigma_kin", o.sigma_kin),
                ("pressure_el", o.pressure_el),
                ("pressure_dis", o.pressure_dis),
                ("pressure_kin", o.pressure_kin),
                ("energy", o.energy),
                ("z", o.z),
                ("max_overlap", o.max_overlap),
            ] {
                d.set_item(k, v)?;
            }
            d.set_item("strain", s.space.strain)?;
            let sigma_i: Vec<f64> = order.iter().map(|&k| sigma[k]).collect();
            let z_i: Vec<u32> = order.iter().map(|&k| per.z[k]).collect();
            d.set_item("sigma_i", PyArray1::from_vec(py, sigma_i))?;
            d.set_item("z_i", PyArray1::from_vec(py, z_i))?;
            Ok(d)
        }

        /// Write the state as extended XYZ (what `final.xyz` holds; `system.init_file` reads it).
        fn write_xyz(&self, path: PathBuf) -> PyResult<()> {
            softshear::io::write_atomic(&path, xyz::frame(self.parts().0, None).as_bytes())
                .map_err(runtime)
        }

        fn __len__(&self) -> usize {
            self.parts().0.len()
        }
    }
}
