//! Shear at constant pressure (docs/model.md §4.4): the piston holds the target pressure and
//! the box finds the volume fraction at which a constant-volume run has that pressure; an
//! interrupted run resumes to the same bits; the constant-pressure flow curve writes mu(I) and
//! phi(I) with fits that describe its points.

use crate::common;

use softshear::config::Config;
use softshear::run::flow_curve::{rheology, run_flow_curve, FlowCurveSummary, FlowPoint, MU_OF_I};
use softshear::run::{self, run_shear, Control, Outcome, Summary};
use softshear::stats::{Estimate, PistonSummary};
use std::path::Path;
use std::sync::atomic::AtomicBool;

/// Target pressure of the tests: above jamming, where P(phi) is steep enough that a wrong
/// volume shows in P, and the piston's period (Eq. 4.4d) lies well inside its window.
const P_T: f64 = 2e-3;
/// I = gammadot d sqrt(rho / P) ~ 27 gammadot at this pressure: I ~ 0.03.
const RATE: f64 = 1e-3;

fn cfg(phi: f64, pressure: Option<f64>) -> Config {
    let mut c = common::small_config(256, phi, RATE, 3.0);
    c.shear.window = [1.0, 3.0];
    c.shear.max_strain_step = 1e-4;
    c.shear.pressure = pressure;
    c.output.series_every = 0.01;
    c
}

fn ctl_run<T>(f: impl FnOnce(&mut Control) -> T, halt: Option<u64>) -> T {
    let stop = AtomicBool::new(false);
    let mut progress = |_p: run::Progress| {};
    let mut ctl = Control { stop: &stop, progress: &mut progress, halt_after_steps: halt };
    f(&mut ctl)
}

fn shear(c: &Config, dir: &Path, halt: Option<u64>) -> Outcome<Summary> {
    ctl_run(|ctl| run_shear(c, dir, ctl).unwrap(), halt)
}

fn summary(dir: &Path) -> Summary {
    run::read_json(&dir.join("summary.json")).unwrap()
}

#[test]
fn the_piston_holds_the_pressure_that_constant_volume_has_at_its_phi() {
    let tmp = tempfile::tempdir().unwrap();
    // Started 0.04 below the volume fraction it finds: the box must shrink by 6 % in volume.
    let npt = tmp.path().join("npt");
    assert!(matches!(shear(&cfg(0.60, Some(P_T)), &npt, None), Outcome::Completed(_)));
    let s = summary(&npt);
    let cp = s.constant_pressure.expect("constant_pressure in summary.json");
    let p = cp.pressure.mean;
    assert!((p - P_T).abs() < 0.02 * P_T, "<P> = {p:e} for P_t = {P_T:e}");
    let phi = cp.phi.mean;
    // Near phi_J = 0.646, a little below it by the dilatancy at I ~ 0.02.
    assert!(phi > 0.63 && phi < 0.66, "phi = {phi}");
    assert!(cp.phi.se < 1e-3, "phi's block error {:e}", cp.phi.se);
    // mu of frictionless spheres is about 0.1 near I -> 0 (Peyneau & Roux 2008) and rises with I.
    assert!(cp.mu.mean > 0.05 && cp.mu.mean < 0.3, "mu = {}", cp.mu.mean);
    let i = cp.inertial_number.mean;
    assert!(i > 0.01 && i < 0.1, "I = {i}");

    // The same shear at constant volume at that phi has that pressure: the piston's P is the
    // equation of state's, not an artefact of the moving box. The total pressure is compared
    // (elastic, dissipative and kinetic, as the piston sees it). dP/dphi ~ 0.2 here, so phi's
    // block error (~7e-4 at N = 256) allows about 7 % in P; the bound is twice that.
    let nvt = tmp.path().join("nvt");
    assert!(matches!(shear(&cfg(phi, None), &nvt, None), Outcome::Completed(_)));
    let ss = summary(&nvt).steady_state;
    let p_v = ss.pressure_el.mean + ss.pressure_dis.mean + ss.pressure_kin.mean;
    assert!(
        (p_v - p).abs() < 0.15 * p,
        "constant volume at phi = {phi}: P = {p_v:e}, piston {p:e}"
    );
    // And a different phi has a different pressure, by more than that tolerance: the check
    // would see a piston that drifted by 0.005 in phi (measured: P falls to 0.42 of it).
    let off = tmp.path().join("off");
    assert!(matches!(shear(&cfg(phi - 0.005, None), &off, None), Outcome::Completed(_)));
    let so = summary(&off).steady_state;
    let p_o = so.pressure_el.mean + so.pressure_dis.mean + so.pressure_kin.mean;
    assert!(p_o < 0.7 * p, "phi - 0.005: P = {p_o:e} against {p:e}");
}

#[test]
fn an_interrupted_constant_pressure_run_resumes_to_the_same_files() {
    let tmp = tempfile::tempdir().unwrap();
    let mut c = cfg(0.66, Some(P_T));
    c.shear.strain = 0.4;
    c.shear.window = [0.2, 0.4];
    let whole = tmp.path().join("whole");
    assert!(matches!(shear(&c, &whole, None), Outcome::Completed(_)));
    let split = tmp.path().join("split");
    assert!(matches!(shear(&c, &split, Some(1777)), Outcome::Interrupted { .. }));
    assert!(matches!(shear(&c, &split, None), Outcome::Completed(_)));
    assert_eq!(common::contents(&whole), common::contents(&split));
    // The series carries the piston's columns, and phi moves in it.
    let series = std::fs::read_to_string(whole.join("timeseries.csv")).unwrap();
    let head: Vec<&str> = series.lines().next().unwrap().split(',').collect();
    assert_eq!(&head[head.len() - 3..], &["phi", "mu", "inertial_number"]);
    let phis: Vec<f64> = series
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(head.len() - 3).unwrap().parse().unwrap())
        .collect();
    let spread = phis.iter().cloned().fold(f64::MIN, f64::max)
        - phis.iter().cloned().fold(f64::MAX, f64::min);
    assert!(spread > 1e-4, "phi moved by {spread:e}");
}

#[test]
fn the_constant_pressure_flow_curve_writes_mu_and_phi_of_i() {
    let tmp = tempfile::tempdir().unwrap();
    let mut c = cfg(0.64, Some(P_T));
    c.shear.strain = 1.5;
    c.shear.window = [0.5, 1.5];
    // A factor 4 between rates: I from 0.01 to 0.3, where mu and phi change by many errors.
    c.flow_curve.rates = vec![1.6e-2, 4e-3, 1e-3, 2.5e-4];
    c.flow_curve.aqs = false;
    let s: FlowCurveSummary =
        match ctl_run(|ctl| run_flow_curve(&c, tmp.path(), ctl).unwrap(), None) {
            Outcome::Completed(s) => *s,
            _ => panic!("not completed"),
        };
    assert!(s.rheology.is_some(), "rheology of a constant-pressure flow curve");
    // Every rate held the pressure; mu rises with I and phi falls (dilatancy).
    let pts: Vec<_> = s.points.iter().map(|p| p.constant_pressure.clone().unwrap()).collect();
    for p in &pts {
        assert!((p.pressure.mean - P_T).abs() < 0.02 * P_T, "P = {:e}", p.pressure.mean);
    }
    for w in pts.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        assert!(a.inertial_number.mean < b.inertial_number.mean);
        assert!(
            a.mu.mean < b.mu.mean,
            "mu {} at I = {}, then {}",
            a.mu.mean,
            a.inertial_number.mean,
            b.mu.mean
        );
        assert!(
            a.phi.mean > b.phi.mean,
            "phi {} at I = {}, then {}",
            a.phi.mean,
            a.inertial_number.mean,
            b.phi.mean
        );
    }
    let table = std::fs::read_to_string(tmp.path().join(MU_OF_I)).unwrap();
    assert_eq!(table.lines().count(), 1 + c.flow_curve.rates.len());
}

/// Flow points on exact power laws in I (with errors of 1e-4 as weights).
fn synthetic(mu: impl Fn(f64) -> f64, phi: impl Fn(f64) -> f64) -> Vec<FlowPoint> {
    let e = |mean: f64| Estimate { mean, se: 1e-4 };
    (0..8)
        .map(|k| {
            let i = 1e-4 * 3f64.powi(k);
            FlowPoint {
                rate: i,
                sigma_el: e(0.0),
                z: e(0.0),
                pressure_el: e(1.0),
                sigma_over_rate: 0.0,
                sigma_over_rate2: 0.0,
                constant_pressure: Some(PistonSummary {
                    target_pressure: 1.0,
                    barostat_mass: 1.0,
                    period_estimate: 1.0,
                    pressure: e(1.0),
                    phi: e(phi(i)),
                    mu: e(mu(i)),
                    inertial_number: e(i),
                }),
            }
        })
        .collect()
}

#[test]
fn the_rheology_fits_recover_the_power_laws_they_are_given() {
    // Peyneau & Roux's numbers: mu_0 = 0.10, phi_c = 0.646, with exponents 0.5 and 0.6.
    let pts = synthetic(|i| 0.10 + 0.5 * i.powf(0.5), |i| 0.646 - 0.2 * i.powf(0.6));
    let r = rheology(1.0, &pts, Some(0.106));
    let (mu, phi) = (r.mu_fit.unwrap(), r.phi_fit.unwrap());
    assert!((r.mu_0.unwrap() - 0.10).abs() < 1e-6, "mu_0 = {:?}", r.mu_0);
    assert!((mu.n - 0.5).abs() < 1e-4 && (mu.a - 0.5).abs() < 1e-3, "{mu:?}");
    assert!((r.phi_c.unwrap() - 0.646).abs() < 1e-6, "phi_c = {:?}", r.phi_c);
    assert!((phi.n - 0.6).abs() < 1e-4 && (phi.a - 0.2).abs() < 1e-3, "{phi:?}");
    assert_eq!(r.mu_aqs, Some(0.106));
    // A rheology without a yield friction has mu_0 = 0 (pure Bagnold-like power law).
    let r = rheology(1.0, &synthetic(|i| 0.8 * i.powf(0.7), |i| 0.6 - 0.1 * i), None);
    assert!(r.mu_0.unwrap().abs() < 1e-5, "mu_0 = {:?}", r.mu_0);
}
