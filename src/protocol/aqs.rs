//! Athermal quasistatic shear (docs/model.md §4.2; Heussinger & Barrat 2009): each step applies the
//! affine strain Delta gamma to all particles and the Lees-Edwards offset, then FIRE-minimises
//! the energy, at fixed volume or, for the jamming protocol, at fixed pressure (docs/model.md §4.3).
//!
//! A step whose minimisation fails ends the run with an error naming the step; nothing
//! unconverged is kept. Stress drops (plastic events) are recorded with strain and size.

use crate::contact::SpringDashpot;
use crate::error::Error;
use crate::forces::{self, ForceField, Scratch};
use crate::minimize::{self, FireParams, FireReport, PressureTarget, Watch};
use crate::neighbor::NeighborList;
use crate::observe::Observables;
use crate::state::State;
use crate::stats::WindowStats;
use serde::{Deserialize, Serialize};
use std::sync::atomic::AtomicBool;

#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct AqsSettings {
    pub strain_step: f64,
    pub total_steps: u64,
    pub law: SpringDashpot,
    pub fire: FireParams,
    /// Minimise at this pressure (box free) instead of at fixed volume.
    pub pressure: Option<PressureTarget>,
}

/// The state after one minimised step.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct AqsRow {
    pub step: u64,
    pub strain: f64,
    pub sigma_el: f64,
    pub pressure_el: f64,
    pub energy: f64,
    pub z: f64,
    pub phi: f64,
    pub fire_iterations: u64,
    pub fmax: f64,
}

impl AqsRow {
    pub const COLUMNS: [&'static str; 9] = [
        "step",
        "strain",
        "sigma_el",
        "pressure_el",
        "energy",
        "z",
        "phi",
        "fire_iterations",
        "fmax",
    ];

    pub fn values(&self) -> [f64; 9] {
        [
            self.step as f64,
            self.strain,
            self.sigma_el,
            self.pressure_el,
            self.energy,
            self.z,
            self.phi,
            self.fire_iterations as f64,
            self.fmax,
        ]
    }
}

/// A stress drop between consecutive minimised states.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StressDrop {
    /// Strain of the state after the drop.
    pub strain: f64,
    /// sigma before minus sigma after (> 0).
    pub size: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct AqsRun {
    pub state: State,
    pub nl: NeighborList,
    pub settings: AqsSettings,
    pub stats: WindowStats,
    pub last: AqsRow,
    pub drops: Vec<StressDrop>,
    pub fire_iterations: u64,
}

impl AqsRun {
    /// Start from a minimised state (step 0 is its observation).
    pub fn new(
        state: State,
        nl: NeighborList,
        settings: AqsSettings,
        window: [f64; 2],
        start: &FireReport,
    ) -> Self {
        let n = state.len();
        let mut run = Self {
            stats: WindowStats::new(window[0], window[1], n),
            state,
            nl,
            settings,
            last: AqsRow {
                step: 0,
                strain: 0.0,
                sigma_el: 0.0,
                pressure_el: 0.0,
                energy: 0.0,
                z: 0.0,
                phi: 0.0,
                fire_iterations: 0,
                fmax: 0.0,
            },
            drops: Vec::new(),
            fire_iterations: 0,
        };
        run.state.step = 0;
        run.last = run.observe(start);
        run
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

    fn observe(&mut self, rep: &FireReport) -> AqsRow {
        let field = ForceField::undamped(self.settings.law);
        let mut per = Scratch::default();
        let sums = forces::compute::<true>(&mut self.state, &self.nl, &field, &mut per);
        let mut o = Observables::from_sums(&self.state, &sums, 1.0);
        o.strain = self.state.step as f64 * self.settings.strain_step;
        self.stats.add(&o);
        AqsRow {
            step: self.state.step,
            strain: o.strain,
            sigma_el: o.sigma_el,
            pressure_el: o.pressure_el,
            energy: o.energy,
            z: o.z,
            phi: self.state.phi(),
            fire_iterations: rep.iterations,
            fmax: rep.fmax,
        }
    }

    /// Take AQS steps until `until`, passing each minimised state to `sink`.
    pub fn advance(
        &mut self,
        until: u64,
        sink: &mut impl FnMut(&AqsRow) -> Result<(), Error>,
    ) -> Result<(), Error> {
        self.advance_or_stop(until, None, sink)
    }

    /// [`AqsRun::advance`] that gives up with [`Error::Interrupted`] once `stop` is set, also
    /// inside a step's minimisation (a frictional step under pressure control takes minutes at
    /// N = 1000). The run is then put back at the last finished step, so that a checkpoint
    /// taken there resumes with the same bits.
    pub fn advance_or_stop(
        &mut self,
        until: u64,
        stop: Option<&AtomicBool>,
        sink: &mut impl FnMut(&AqsRow) -> Result<(), Error>,
    ) -> Result<(), Error> {
        let s = self.settings;
        let strain0 = self.state.space.strain - self.state.step as f64 * s.strain_step;
        while self.state.step < until.min(s.total_steps) {
            let before = stop.map(|_| (self.state.clone(), self.nl.clone()));
            // Affine step of all particles and the offset (docs/model.md §4.2), about y = L/2.
            let y0 = 0.5 * self.state.space.l;
            for p in self.state.pos.iter_mut() {
                p.x += s.strain_step * (p.y - y0);
            }
            let st = &mut self.state;
            st.history.shear(&st.id, &st.pos, &st.space, s.strain_step);
            self.state.step += 1;
            self.state.space.strain = strain0 + self.state.step as f64 * s.strain_step;
            self.nl.update(&mut self.state)?;
            let step = self.state.step;
            let (state, nl) = (&mut self.state, &mut self.nl);
            let rep = match (&s.pressure, stop) {
                (None, None) => minimize::fire(state, nl, &s.law, &s.fire),
                (Some(t), None) => minimize::fire_at_pressure(state, nl, &s.law, &s.fire, t),
                (None, Some(stop)) => {
                    let report = &mut |_: u64, _: f64| {};
                    minimize::fire_watched(state, nl, &s.law, &s.fire, Watch { stop, report })
                }
                (Some(t), Some(stop)) => {
                    minimize::fire_at_pressure_or_stop(state, nl, &s.law, &s.fire, t, stop)
                }
            };
            if let (Err(Error::Interrupted { .. }), Some((state, nl))) = (&rep, before) {
                (self.state, self.nl) = (state, nl);
                return Err(Error::Interrupted { step: self.state.step });
            }
            let rep = rep.map_err(|e| Error::Blowup {
                step,
                strain: self.state.space.strain - strain0,
                what: format!("AQS minimisation failed: {e}"),
            })?;
            self.fire_iterations += rep.iterations;
            let row = self.observe(&rep);
            if row.sigma_el < self.last.sigma_el {
                self.drops.push(StressDrop {
                    strain: row.strain,
                    size: self.last.sigma_el - row.sigma_el,
                });
            }
            sink(&row)?;
            self.last = row;
        }
        Ok(())
    }
}
