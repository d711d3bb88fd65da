//! Physics invariants: stress consistency (docs/model.md §10 T3), energy conservation without damping
//! or shear, momentum conservation with and without damping, FIRE convergence (T5).

use crate::common::{brute_contacts, small_config};
use glam::DVec3;
use softshear::contact::SpringDashpot;
use softshear::forces::{self, ForceField, Scratch};
use softshear::integrate::{Dynamics, ShearIntegrator};
use softshear::minimize::{self, FireParams, FireVariant};
use softshear::neighbor::NeighborList;
use softshear::observe::Observables;
use softshear::prepare::random_packing;
use softshear::protocol::shear::{Discard, ShearRun, ShearSettings};
use softshear::rng::Stream;
use softshear::state::State;

fn sheared_state() -> (ShearRun, ForceField) {
    let cfg = small_config(500, 0.66, 1e-3, 0.05);
    let mut state = random_packing(500, 0.66, 11);
    let mut nl = NeighborList::new(&mut state, 0.3).unwrap();
    minimize::fire(&mut state, &mut nl, &cfg.contact, &cfg.fire).unwrap();
    let settings = ShearSettings::from_config(&cfg, 0.0);
    let mut run = ShearRun::new(state, nl, settings, cfg.shear.window);
    run.advance(300, &mut Discard).unwrap();
    (run, settings.field)
}

#[test]
fn per_particle_stress_averages_to_global_and_pairs_count_once() {
    let (mut run, field) = sheared_state();
    let mut per = Scratch::default();
    let sums = forces::compute::<true>(&mut run.state, &run.nl, &field, &mut per);
    let s = &run.state;
    let obs = Observables::from_sums(s, &sums, 0.5);
    let sigma_i = Observables::sigma_i(s, &per);
    let mean_i = sigma_i.iter().sum::<f64>() / s.len() as f64;
    assert!(obs.sigma_el > 0.0, "positive shear must give positive stress");
    assert!(
        (mean_i - obs.sigma_el).abs() <= 1e-12 * obs.sigma_el.abs(),
        "{mean_i} vs {}",
        obs.sigma_el
    );
    // Brute force over i < j (each contact once) and, separately, over all ordered pairs
    // (i, j) with i != j, each with its own minimum image: the ordered sum is twice the half
    // one, and each particle's own sum is its sigma_i (docs/model.md §6.2).
    let v = s.space.volume();
    let (mut half, mut p_el) = (0.0, 0.0);
    let mut z = vec![0u32; s.len()];
    for (i, j, d) in brute_contacts(s) {
        let r = d.length();
        let xi = s.radius[i] + s.radius[j] - r;
        half += field.law.stiffness * xi * d.x * d.y / r;
        p_el += field.law.stiffness * xi * r;
        z[i] += 1;
        z[j] += 1;
    }
    let mut ordered = 0.0;
    let n = s.len();
    for (i, &sigma) in sigma_i.iter().enumerate() {
        let mut own = 0.0;
        for j in (0..n).filter(|&j| j != i) {
            let d = s.space.min_image(s.space.wrap(s.pos[i]) - s.space.wrap(s.pos[j]));
            let (r, c) = (d.length(), s.radius[i] + s.radius[j]);
            if r < c {
                own += field.law.stiffness * (c - r) * d.x * d.y / r;
            }
        }
        ordered += own;
        let brute_sigma_i = -(n as f64 / (2.0 * v)) * own;
        let tol = 1e-10 * obs.sigma_el.abs().max(brute_sigma_i.abs());
        assert!((brute_sigma_i - sigma).abs() <= tol, "sigma_{i}: {brute_sigma_i} vs {sigma}");
    }
    assert!((half - 0.5 * ordered).abs() <= 1e-12 * ordered.abs(), "{half} vs {ordered} / 2");
    assert!((-half / v - obs.sigma_el).abs() <= 1e-10 * obs.sigma_el.abs());
    assert!((p_el / (3.0 * v) - obs.pressure_el).abs() <= 1e-10 * obs.pressure_el);
    assert_eq!(z, per.z);
    let zmean = z.iter().sum::<u32>() as f64 / s.len() as f64;
    assert_eq!(zmean, obs.z);
}

fn total_momentum(s: &State, m: f64) -> DVec3 {
    s.vel.iter().fold(DVec3::ZERO, |a, u| a + *u * m)
}

fn md(
    state: &mut State,
    law: SpringDashpot,
    rate: f64,
    steps: u64,
    mut each: impl FnMut(&State, f64),
) {
    let mut nl = NeighborList::new(state, 0.3).unwrap();
    let field =
        ForceField { law, shear_rate: rate, damped: true, drag: 0.0, dt: 0.0, dilation_rate: 0.0 };
    let integ = ShearIntegrator { dt: 0.01, rate, mass: 0.5, dynamics: Dynamics::Paper };
    let mut per = Scratch::default();
    forces::compute::<false>(state, &nl, &field, &mut per);
    for _ in 0..steps {
        integ.first_half(state, &mut nl, 0.0);
        nl.update(state).unwrap();
        let sums = forces::compute::<true>(state, &nl, &field, &mut per);
        integ.second_half(state);
        each(state, Observables::from_sums(state, &sums, 0.5).energy * state.len() as f64);
    }
}

fn random_velocities(s: &mut State, scale: f64, seed: u64) {
    let mut rng = Stream::new(seed);
    for u in s.vel.iter_mut() {
        *u = DVec3::new(rng.symmetric(), rng.symmetric(), rng.symmetric()) * scale;
    }
    // Zero total momentum.
    let p = s.vel.iter().fold(DVec3::ZERO, |a, u| a + *u) / s.len() as f64;
    for u in s.vel.iter_mut() {
        *u -= p;
    }
}

#[test]
fn energy_is_conserved_without_damping_or_shear() {
    // Overlapping random packing at phi = 0.7 with random velocities, eta = 0, no shear:
    // velocity Verlet conserves E = K + U up to O(dt^2) fluctuations without drift.
    let mut s = random_packing(400, 0.7, 3);
    random_velocities(&mut s, 0.05, 4);
    let law = SpringDashpot { damping: 0.0, ..Default::default() };
    let mut energies = Vec::new();
    md(&mut s, law, 0.0, 20000, |st, u| {
        let k: f64 = st.vel.iter().map(|v| 0.25 * v.length_squared()).sum();
        energies.push(k + u);
    });
    let e0 = energies[0];
    let worst = energies.iter().map(|e| (e - e0).abs()).fold(0.0, f64::max);
    // Bound: 1e-4 relative over 2e4 steps at dt = 0.01; measured 8.0e-5 (6.83e-3 of 85.2,
    // the same bits on every build), the O(dt^2) excursion of velocity Verlet at this
    // overlap. A first-order integrator or a wrong force leaves it by far more.
    assert!(worst < 1e-4 * e0, "energy drift {worst:e} of {e0:e}");
}

#[test]
fn momentum_is_conserved_with_and_without_damping_under_shear() {
    for damping in [0.0, 1.0] {
        let mut s = random_packing(400, 0.68, 8);
        random_velocities(&mut s, 0.01, 9);
        let p0 = total_momentum(&s, 0.5);
        let law = SpringDashpot { damping, ..Default::default() };
        let mut worst: f64 = 0.0;
        md(&mut s, law, 1e-2, 3000, |st, _| {
            worst = worst.max((total_momentum(st, 0.5) - p0).length());
        });
        // Pair forces are exactly antisymmetric; what is left is summation round-off.
        assert!(worst < 1e-13, "eta = {damping}: momentum changed by {worst:e}");
    }
}

#[test]
fn fire_relaxes_a_random_dense_packing() {
    // docs/model.md §10 T5: N = 1000 random packing at phi = 0.65 to max|F| < 1e-9.
    for variant in [FireVariant::Fire, FireVariant::Fire2] {
        let mut s = random_packing(1000, 0.65, 21);
        let mut nl = NeighborList::new(&mut s, 0.3).unwrap();
        let params = FireParams { variant, max_iter: 200_000, ..Default::default() };
        let r = minimize::fire(&mut s, &mut nl, &SpringDashpot::default(), &params)
            .unwrap_or_else(|e| panic!("{variant:?}: {e}"));
        assert!(r.fmax < 1e-9, "{variant:?}: fmax {}", r.fmax);
        // Checked independently of FIRE's own exit test: the net force on every particle summed
        // by brute force over all contacts (no neighbour list) is below the tolerance too.
        let mut net = vec![DVec3::ZERO; s.len()];
        for (i, j, d) in brute_contacts(&s) {
            let r = d.length();
            let f = d / r * (s.radius[i] + s.radius[j] - r);
            net[i] += f;
            net[j] -= f;
        }
        let fmax = net.iter().map(|f| f.length()).fold(0.0, f64::max);
        assert!(fmax < 1e-9, "{variant:?}: brute-force max|F| {fmax:e}");
        assert!(r.energy > 0.0, "phi = 0.65 is above jamming: a jammed packing keeps energy");
        // A small random displacement raises the energy: a local minimum.
        let mut probe = s.clone();
        let mut rng = Stream::new(5);
        for p in probe.pos.iter_mut() {
            *p += DVec3::new(rng.symmetric(), rng.symmetric(), rng.symmetric()) * 1e-5;
        }
        let nl2 = NeighborList::new(&mut probe, 0.3).unwrap();
        let field = ForceField::undamped(SpringDashpot::default());
        let sums = forces::compute::<true>(&mut probe, &nl2, &field, &mut Scratch::default());
        let e = Observables::from_sums(&probe, &sums, 1.0).energy;
        assert!(e > r.energy, "{variant:?}: perturbed energy {e:e} <= minimum {:e}", r.energy);
    }
}

#[test]
fn fire_reports_non_convergence() {
    let mut s = random_packing(200, 0.68, 2);
    let mut nl = NeighborList::new(&mut s, 0.3).unwrap();
    let params = FireParams { max_iter: 50, ..Default::default() };
    let e = minimize::fire(&mut s, &mut nl, &SpringDashpot::default(), &params).unwrap_err();
    assert!(e.to_string().contains("did not converge"), "{e}");
}

#[test]
fn fire_reports_its_progress_while_relaxing_the_start() {
    // Issue 16.9: the progress display read "0/0 steps" during FIRE.
    let mut cfg = softshear::config::Config::default();
    cfg.system.phi = 0.65;
    let stop = std::sync::atomic::AtomicBool::new(false);
    let seen = std::sync::Mutex::new(Vec::new());
    let mut progress = |p: softshear::run::Progress| {
        if p.phase == softshear::run::Phase::Relax {
            seen.lock().unwrap().push((p.step, p.total_steps, p.fmax));
        }
    };
    let mut ctl =
        softshear::run::Control { stop: &stop, progress: &mut progress, halt_after_steps: None };
    let (_, _, prep) = softshear::run::relaxed_start(&cfg, &mut ctl).unwrap();
    let seen = seen.into_inner().unwrap();
    let iterations = prep.fire.unwrap().iterations;
    // One report before FIRE, then one every REPORT_EVERY iterations with max|F| above the
    // tolerance (it has not converged yet when it reports).
    let every = softshear::minimize::REPORT_EVERY;
    assert_eq!(seen.len() as u64, 1 + iterations.div_ceil(every), "{seen:?}");
    for (k, &(step, total, fmax)) in seen.iter().enumerate().skip(1) {
        assert_eq!(step, (k as u64 - 1) * every);
        assert_eq!(total, cfg.fire.max_iter);
        assert!(fmax > cfg.fire.force_tol && fmax.is_finite(), "{fmax}");
    }
}
