//! The flow curve (`softshear flow-curve`, docs/model.md §6.5, §9): stopped inside one of its
//! shear runs and rerun, it ends with the files of an uninterrupted one; its table and summary
//! are the runs' own steady states; the Herschel-Bulkley fits of the production path describe
//! the points they were fitted to.

use crate::common;

use softshear::config::Config;
use softshear::run::flow_curve::{rate_dir, run_flow_curve, FlowCurveSummary};
use softshear::run::{self, Control, Outcome};
use std::path::Path;
use std::sync::atomic::AtomicBool;

fn cfg() -> Config {
    let mut c = common::small_config(128, 0.66, 1e-2, 0.3);
    c.shear.window = [0.1, 0.3];
    c.flow_curve.rates = vec![3e-2, 1e-2, 3e-3, 1e-3];
    c.flow_curve.aqs = true;
    // Long enough to yield: sigma_Y over gamma in [0.05, 0.15].
    c.aqs.strain_step = 1e-3;
    c.aqs.strain = 0.15;
    c.aqs.window = [0.05, 0.15];
    c
}

fn go(c: &Config, dir: &Path, halt: Option<u64>) -> Outcome<FlowCurveSummary> {
    let stop = AtomicBool::new(false);
    let mut progress = |_p: run::Progress| {};
    let mut ctl = Control { stop: &stop, progress: &mut progress, halt_after_steps: halt };
    run_flow_curve(c, dir, &mut ctl).unwrap()
}

#[test]
fn an_interrupted_flow_curve_resumes_to_the_uninterrupted_files() {
    let tmp = tempfile::tempdir().unwrap();
    let c = cfg();
    let whole = tmp.path().join("whole");
    let s = match go(&c, &whole, None) {
        Outcome::Completed(s) => *s,
        _ => panic!("not completed"),
    };
    // Stopped 500 steps into the third rate's run (the first two, 300 steps each, complete).
    let split = tmp.path().join("split");
    assert!(matches!(go(&c, &split, Some(500)), Outcome::Interrupted { .. }));
    assert!(split.join(rate_dir(1e-2)).join("summary.json").exists());
    assert!(split.join(rate_dir(3e-2)).join("summary.json").exists());
    assert!(!split.join(rate_dir(3e-3)).join("summary.json").exists());
    assert!(!split.join("summary.json").exists());
    assert!(matches!(go(&c, &split, None), Outcome::Completed(_)));
    assert_eq!(common::contents(&whole), common::contents(&split));
    // A rerun finds the finished flow curve and does nothing.
    assert!(matches!(go(&c, &split, None), Outcome::AlreadyDone));

    // Each point is its run's steady state, and the table lists the points by rate.
    for p in &s.points {
        let run: serde_json::Value = serde_json::from_slice(
            &std::fs::read(whole.join(rate_dir(p.rate)).join("summary.json")).unwrap(),
        )
        .unwrap();
        let mean = run["steady_state"]["sigma_el"]["mean"].as_f64().unwrap();
        assert_eq!(p.sigma_el.mean, mean);
        assert_eq!(p.sigma_over_rate, mean / p.rate);
    }
    let table = std::fs::read_to_string(whole.join("flow_curve.csv")).unwrap();
    let rates: Vec<f64> =
        table.lines().skip(1).map(|l| l.split(',').next().unwrap().parse().unwrap()).collect();
    assert_eq!(rates, vec![1e-3, 3e-3, 1e-2, 3e-2]);

    // Above jamming the stress falls with the rate towards the AQS yield stress, and both
    // Herschel-Bulkley fits reproduce their points: residual = sigma - model, listed per rate,
    // recomputed here from the fitted parameters.
    let sig: Vec<f64> = s.points.iter().map(|p| p.sigma_el.mean).collect();
    assert!(sig.windows(2).all(|w| w[0] < w[1]), "sigma(rate) = {sig:?}");
    let y = s.sigma_y_aqs.expect("AQS ran");
    assert!(y.mean > 0.0 && y.mean < sig[0], "sigma_Y = {y:?}, sigma = {sig:?}");
    for hb in [s.hb_fixed.as_ref().unwrap(), s.hb_free.as_ref().unwrap()] {
        assert!(hb.n > 0.0 && hb.n < 1.5 && hb.a > 0.0, "{hb:?}");
        assert_eq!(hb.rates.len(), s.points.len(), "every point fitted");
        for (p, (r, res)) in s.points.iter().zip(hb.rates.iter().zip(&hb.residuals)) {
            assert_eq!(p.rate, *r);
            let model = hb.sigma_y + hb.a * r.powf(hb.n);
            assert!((p.sigma_el.mean - model - res).abs() < 1e-12 * model, "rate {r}");
            // N = 128, a window of 0.2 in strain per rate: the fits pass within 15 % of every point
            // (measured: 12 % at most, the fixed fit at 1e-3); a wrong sign or exponent of the
            // model misses by far more.
            assert!(res.abs() < 0.2 * p.sigma_el.mean, "rate {r}: residual {res} of {model}");
        }
    }
    // The free fit is in sigma itself: its chi^2 is that of its residuals.
    let free = s.hb_free.as_ref().unwrap();
    let chi2: f64 =
        s.points.iter().zip(&free.residuals).map(|(p, r)| (r / p.sigma_el.se).powi(2)).sum();
    assert!((chi2 - free.chi2).abs() < 1e-9 * chi2, "chi2 {chi2} against {}", free.chi2);
    assert_eq!(free.dof, 1);
    assert!(s.hb_fixed.as_ref().unwrap().sigma_y_fixed);
    assert_eq!(s.hb_fixed.as_ref().unwrap().sigma_y, y.mean);
}
