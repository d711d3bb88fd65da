//! chi_sigma and chi_z on the production path (window accumulation every step, the (N/2V)
//! scale of the local second moment, the jackknife's centre) against a direct computation of
//! paper Eq. 2 from the stored per-particle sigma_i(t) and z_i(t) of every observed step.

use crate::common::{bin, fixture};

struct Frame {
    strain: f64,
    sigma_i: Vec<f64>,
    z_i: Vec<f64>,
}

fn frames(text: &str) -> Vec<Frame> {
    let mut lines = text.lines();
    let mut out = Vec::new();
    while let Some(first) = lines.next() {
        let n: usize = first.trim().parse().unwrap();
        let comment = lines.next().unwrap();
        let strain: f64 = comment
            .split_whitespace()
            .find_map(|f| f.strip_prefix("strain="))
            .unwrap()
            .parse()
            .unwrap();
        let (mut sigma_i, mut z_i) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for _ in 0..n {
            let f: Vec<&str> = lines.next().unwrap().split_whitespace().collect();
            // sigma_i and z_i are the last two columns.
            sigma_i.push(f[f.len() - 2].parse().unwrap());
            z_i.push(f[f.len() - 1].parse().unwrap());
        }
        out.push(Frame { strain, sigma_i, z_i });
    }
    out
}

/// N (S2 - S1^2) / (Q2 - S1^2) with x(t) = mean_i x_i(t) and Q2 = mean_t mean_i x_i^2.
fn chi(n: usize, series: &[&Vec<f64>]) -> f64 {
    let t = series.len() as f64;
    let x: Vec<f64> = series.iter().map(|v| v.iter().sum::<f64>() / n as f64).collect();
    let s1 = x.iter().sum::<f64>() / t;
    let s2 = x.iter().map(|v| v * v).sum::<f64>() / t;
    let q2 =
        series.iter().map(|v| v.iter().map(|a| a * a).sum::<f64>() / n as f64).sum::<f64>() / t;
    n as f64 * (s2 - s1 * s1) / (q2 - s1 * s1)
}

#[test]
fn chi_of_the_run_equals_eq_2_from_the_stored_per_particle_values() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("chi");
    let (lo, hi) = (0.05, 0.2);
    let o = bin()
        .arg("run")
        .arg(fixture("good/minimal.toml"))
        .args(["--set", "system.n=64", "--set", "system.phi=0.66", "--set", "shear.strain=0.2"])
        .args(["--set", &format!("shear.window=[{lo},{hi}]"), "--set", "output.sample_every=1"])
        .args(["--set", "output.trajectory_every=1e-3", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let all = frames(&std::fs::read_to_string(out.join("trajectory.xyz")).unwrap());
    let window: Vec<&Frame> = all.iter().filter(|f| f.strain > lo && f.strain <= hi).collect();
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let ss = &s["steady_state"];
    // One frame per step (Delta gamma = 1e-3) and one window sample per step.
    assert_eq!(window.len() as u64, ss["samples"].as_u64().unwrap());
    assert_eq!(window.len(), 150);
    let n = 64;
    let sig: Vec<&Vec<f64>> = window.iter().map(|f| &f.sigma_i).collect();
    let z: Vec<&Vec<f64>> = window.iter().map(|f| &f.z_i).collect();
    let direct = [chi(n, &sig), chi(n, &z)];
    let run = [ss["chi_sigma"]["mean"].as_f64().unwrap(), ss["chi_z"]["mean"].as_f64().unwrap()];
    for (name, d, r) in [("chi_sigma", direct[0], run[0]), ("chi_z", direct[1], run[1])] {
        assert!(d.is_finite() && d > 0.0, "{name}: {d}");
        assert!((d - r).abs() < 1e-6 * d.abs(), "{name}: direct {d}, run {r}");
    }
    // The mean stress is the particle mean of sigma_i (paper: sigma = (1/N) sum_i sigma_i).
    let mean: f64 = sig.iter().map(|v| v.iter().sum::<f64>() / n as f64).sum::<f64>() / 150.0;
    let run_mean = ss["sigma_el"]["mean"].as_f64().unwrap();
    assert!((mean - run_mean).abs() < 1e-9 * run_mean.abs(), "{mean} vs {run_mean}");
}
