//! Finite-rate simple shear (the paper's Sec. 2; docs/model.md §3, §4.1 step 3): velocity Verlet with
//! the affine shift each step under Lees-Edwards boundaries, observing on a schedule and
//! accumulating the steady-state window statistics.
//!
//! The whole run is one serialisable value ([`ShearRun`]): checkpointing is serialising it,
//! and resuming continues with the same bits as an uninterrupted run.

use crate::barostat::{Piston, PistonSettings};
use crate::config::Config;
use crate::error::Error;
use crate::forces::{self, ForceField, Scratch};
use crate::integrate::ShearIntegrator;
use crate::neighbor::NeighborList;
use crate::observe::Observables;
use crate::state::State;
use crate::stats::{PistonWindow, WindowStats};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// An overlap this deep (half the small diameter) means the dynamics has broken down.
pub const MAX_OVERLAP: f64 = 0.5;

/// Receives what the run observes. Errors abort the run.
pub trait ShearObserver {
    /// A row of the strain series (every `series_interval` steps, and at steps 0 and last).
    fn series(&mut self, obs: &Observables) -> Result<(), Error>;
    /// A trajectory frame with per-particle stress and contact number in slot order.
    fn frame(&mut self, state: &State, sigma_i: &[f64], z_i: &[u32]) -> Result<(), Error>;
}

/// An observer that keeps nothing (benchmarks, tests).
pub struct Discard;

impl ShearObserver for Discard {
    fn series(&mut self, _: &Observables) -> Result<(), Error> {
        Ok(())
    }
    fn frame(&mut self, _: &State, _: &[f64], _: &[u32]) -> Result<(), Error> {
        Ok(())
    }
}

/// Everything fixed for the run.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct ShearSettings {
    pub integrator: ShearIntegrator,
    pub field: ForceField,
    pub sample_every: u64,
    pub series_interval: u64,
    /// 0 = no trajectory.
    pub trajectory_interval: u64,
    /// Steps between velocity-correlation samples in the window; 0 = none (and in
    /// checkpoints written before they existed).
    #[serde(default)]
    pub correlation_interval: u64,
    pub total_steps: u64,
    /// Strain of the configuration the run started from; the run's strain is measured from it.
    pub strain0: f64,
    /// The piston of shear at constant pressure (docs/model.md §4.4); none at constant volume.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub piston: Option<PistonSettings>,
}

impl ShearSettings {
    pub fn from_config(cfg: &Config, strain0: f64) -> Self {
        let sh = &cfg.shear;
        let (dt, dgamma) = sh.schedule();
        let steps_for = |strain: f64| ((strain / dgamma).round() as u64).max(1);
        Self {
            integrator: ShearIntegrator {
                dt,
                rate: sh.rate,
                mass: cfg.system.mass,
                dynamics: sh.dynamics,
            },
            field: ForceField {
                law: cfg.contact,
                shear_rate: sh.rate,
                damped: true,
                drag: cfg.drag.coefficient,
                // Frictional contacts advance their history by dt (docs/model.md §2.2).
                dt: if cfg.contact.is_frictional() { dt } else { 0.0 },
                dilation_rate: 0.0,
            },
            sample_every: cfg.output.sample_every,
            series_interval: steps_for(cfg.output.series_every),
            trajectory_interval: if cfg.output.trajectory_every > 0.0 {
                steps_for(cfg.output.trajectory_every)
            } else {
                0
            },
            correlation_interval: if cfg.output.correlation_every > 0.0 {
                steps_for(cfg.output.correlation_every)
            } else {
                0
            },
            total_steps: steps_for(sh.strain),
            strain0,
            piston: sh.piston(),
        }
    }
}

/// Wall time spent per stage (seconds); not part of the deterministic state.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
pub struct StageTimers {
    pub integrate: f64,
    pub neighbor: f64,
    pub force: f64,
    pub observe: f64,
}

impl StageTimers {
    /// The time spent since `earlier` was read.
    pub fn minus(&self, earlier: &StageTimers) -> StageTimers {
        StageTimers {
            integrate: self.integrate - earlier.integrate,
            neighbor: self.neighbor - earlier.neighbor,
            force: self.force - earlier.force,
            observe: self.observe - earlier.observe,
        }
    }

    pub fn total(&self) -> f64 {
        self.integrate + self.neighbor + self.force + self.observe
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ShearRun {
    pub state: State,
    pub nl: NeighborList,
    pub stats: WindowStats,
    pub settings: ShearSettings,
    pub timers: StageTimers,
    /// The most recent observation.
    pub last: Observables,
    /// Velocity correlations over the window (empty unless sampled).
    #[serde(default)]
    pub correlation: crate::correlation::VelocityCorrelation,
    /// The sliding fraction over the window (frictional runs only).
    #[serde(default, skip_serializing_if = "crate::friction::WindowMean::is_empty")]
    pub sliding: crate::friction::WindowMean,
    /// The piston and its window, under constant pressure (docs/model.md §4.4).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub constant_pressure: Option<ConstantPressure>,
    #[serde(skip)]
    per: Scratch,
    /// Threaded or serial stretches, from the machine's timing (not part of the state).
    #[serde(skip)]
    governor: crate::parallel::Governor,
}

/// The piston of a run at constant pressure and the window statistics of phi, mu and I.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ConstantPressure {
    pub piston: Piston,
    pub window: PistonWindow,
}

impl ConstantPressure {
    /// The piston's first half kick and the affine dilation after the particles' drift
    /// (docs/model.md Eq. 4.4a); returns the dilation rate the dashpots see (Eq. 4.4b).
    fn drift(
        &mut self,
        state: &mut State,
        nl: &mut NeighborList,
        s: &ShearSettings,
    ) -> Result<f64, Error> {
        let dt = s.integrator.dt;
        self.piston.kick(0.5 * dt);
        self.piston.drift(state, nl, dt);
        let l = state.space.l;
        if !(l > 2.0 * nl.cutoff_max()) {
            return Err(Error::Blowup {
                step: state.step,
                strain: state.space.strain - s.strain0,
                what: format!(
                    "the box under constant pressure shrank to L = {l:.4}, below twice the \
                     neighbour cutoff: start nearer the target (system.phi) or raise system.n"
                ),
            });
        }
        Ok(self.piston.dilation_rate(state))
    }
}

impl ShearRun {
    /// Start shearing `state` (relaxed, u = 0 by the protocol of docs/model.md §4.1) at step 0.
    pub fn new(
        mut state: State,
        nl: NeighborList,
        settings: ShearSettings,
        window: [f64; 2],
    ) -> Self {
        state.step = 0;
        if settings.field.law.tangential().is_some() {
            state.enable_rotations();
        }
        let mut per = Scratch::default();
        let sums = forces::compute::<true>(&mut state, &nl, &settings.field.reading(), &mut per);
        let mut last = Observables::from_sums(&state, &sums, settings.integrator.mass);
        last.strain -= settings.strain0;
        let constant_pressure = settings.piston.map(|p| {
            let mut piston = Piston::new(p, &state, settings.integrator.mass);
            piston.set_force(&state, &last);
            piston.observe(&state, settings.integrator.rate, &mut last);
            ConstantPressure { piston, window: PistonWindow::new(window) }
        });
        let n = state.len();
        Self {
            state,
            nl,
            stats: WindowStats::new(window[0], window[1], n),
            settings,
            timers: StageTimers::default(),
            last,
            correlation: Default::default(),
            sliding: Default::default(),
            constant_pressure,
            per,
            governor: Default::default(),
        }
    }

    /// Run every later step threaded (or serially) without the governor's probes
    /// ([`crate::parallel::Governor::pinned`]); the bits are the same either way.
    pub fn pin_threads(&mut self, threaded: bool) {
        self.governor = crate::parallel::Governor::pinned(threaded);
    }

    pub fn done(&self) -> bool {
        self.at().done()
    }

    /// Steps done and planned, and the strain of the last observation.
    pub fn at(&self) -> super::At {
        super::At {
            step: self.state.step,
            total_steps: self.settings.total_steps,
            strain: self.last.strain,
        }
    }

    /// Emit the step-0 observation (call once before the first `advance` of a fresh run).
    pub fn observe_start(&mut self, obs: &mut impl ShearObserver) -> Result<(), Error> {
        obs.series(&self.last)?;
        if self.settings.trajectory_interval > 0 {
            let field = self.settings.field.reading();
            forces::compute::<true>(&mut self.state, &self.nl, &field, &mut self.per);
            obs.frame(&self.state, &Observables::sigma_i(&self.state, &self.per), &self.per.z)?;
        }
        Ok(())
    }

    /// Take steps until `until` (or the end of the run).
    pub fn advance(
        &mut self,
        until: u64,
        obs: &mut (impl ShearObserver + Send),
    ) -> Result<(), Error> {
        let n = self.state.len();
        let until = until.min(self.settings.total_steps);
        if crate::parallel::parallel_blocks(n) < 2 {
            return self.steps(until, obs);
        }
        // Stretches of the governor's choosing, threaded or serial (same bits either way).
        while self.state.step < until {
            let (threaded, left) = self.governor.next();
            let end = until.min(self.state.step.saturating_add(left));
            crate::parallel::run_threaded(threaded, n, || self.steps(end, obs))?;
        }
        Ok(())
    }

    fn steps(&mut self, until: u64, obs: &mut impl ShearObserver) -> Result<(), Error> {
        let s = self.settings;
        let until = until.min(s.total_steps);
        // The second half kick of an unobserved step is deferred into the next step's first
        // pass (same arithmetic, one sweep over the particles fewer).
        let mut deferred = false;
        let mut field = s.field;
        while self.state.step < until {
            let t0 = Instant::now();
            let builds = self.nl.builds;
            if deferred {
                s.integrator.second_and_first_half(&mut self.state, &mut self.nl, s.strain0);
            } else {
                s.integrator.first_half(&mut self.state, &mut self.nl, s.strain0);
            }
            if let Some(cp) = &mut self.constant_pressure {
                field.dilation_rate = cp.drift(&mut self.state, &mut self.nl, &s)?;
            }
            let t1 = Instant::now();
            self.nl.update(&mut self.state)?;
            let t2 = Instant::now();
            let step = self.state.step;
            // Window samples only inside the window: outside it the observing pass would be
            // thrown away (the series and frames still observe on their own schedule).
            let sample = step.is_multiple_of(s.sample_every)
                && self.stats.contains(self.state.space.strain - s.strain0);
            let series = step.is_multiple_of(s.series_interval) || step == s.total_steps;
            let frame = s.trajectory_interval > 0
                && (step.is_multiple_of(s.trajectory_interval) || step == s.total_steps);
            // Correlations of full-step velocities, so on an observed step.
            let correlate = s.correlation_interval > 0
                && step.is_multiple_of(s.correlation_interval)
                && self.stats.contains(self.state.space.strain - s.strain0);
            // The piston needs the pressure of every step.
            let piston = self.constant_pressure.is_some();
            // Samples and frames read the per-particle terms; the rest only the pair sums.
            let full = sample || frame;
            let sums = if full {
                Some(forces::compute::<true>(&mut self.state, &self.nl, &field, &mut self.per))
            } else if series || correlate || piston {
                Some(forces::compute_sums(&mut self.state, &self.nl, &field, &mut self.per))
            } else {
                forces::compute::<false>(&mut self.state, &self.nl, &field, &mut self.per);
                None
            };
            let t3 = Instant::now();
            deferred = sums.is_none();
            if !deferred {
                s.integrator.second_half(&mut self.state);
            }
            let t4 = Instant::now();
            if let Some(sums) = sums {
                let mut o = Observables::from_sums(&self.state, &sums, s.integrator.mass);
                o.strain -= s.strain0;
                if !full {
                    // Not measured on this step: `last` keeps the last full observation's.
                    (o.sigma_local_sq, o.z_local_sq) =
                        (self.last.sigma_local_sq, self.last.z_local_sq);
                }
                if let Some(cp) = &mut self.constant_pressure {
                    cp.piston.set_force(&self.state, &o);
                    cp.piston.kick(0.5 * s.integrator.dt);
                    cp.piston.observe(&self.state, s.integrator.rate, &mut o);
                    if sample {
                        cp.window.add(&o);
                    }
                }
                if !(o.max_overlap < MAX_OVERLAP && o.sigma_el.is_finite()) {
                    return Err(Error::Blowup {
                        step,
                        strain: o.strain,
                        what: format!(
                            "overlap {:.3e} d exceeds {MAX_OVERLAP} d or stress not finite \
                             (sigma_el = {:e}). The step passed the stability check of each \
                             contact, so look first at the start (deep overlaps of an init file \
                             or of system.relax = false), the rate and contact.damping against \
                             system.mass; a smaller shear.max_dt helps only an unresolved step",
                            o.max_overlap, o.sigma_el
                        ),
                    });
                }
                if sample {
                    self.stats.add(&o);
                    if s.field.law.is_frictional() {
                        self.sliding.add(o.sliding);
                    }
                }
                if correlate {
                    self.correlation.add(&self.state);
                }
                if series {
                    obs.series(&o)?;
                }
                if frame {
                    obs.frame(
                        &self.state,
                        &Observables::sigma_i(&self.state, &self.per),
                        &self.per.z,
                    )?;
                }
                self.last = o;
            }
            let t5 = Instant::now();
            self.timers.integrate += (t1 - t0).as_secs_f64() + (t4 - t3).as_secs_f64();
            self.timers.neighbor += (t2 - t1).as_secs_f64();
            self.timers.force += (t3 - t2).as_secs_f64();
            self.timers.observe += (t5 - t4).as_secs_f64();
            self.governor.step((t5 - t0).as_secs_f64(), self.nl.builds != builds);
        }
        if deferred {
            let t = Instant::now();
            s.integrator.second_half(&mut self.state);
            self.timers.integrate += t.elapsed().as_secs_f64();
        }
        Ok(())
    }
}
