//! Two-body analytic checks (docs/model.md §10 T1, T4): a critically damped head-on collision and the
//! dashpot's relative velocity under pure affine motion.

use glam::DVec3;
use softshear::contact::SpringDashpot;
use softshear::forces::{self, ForceField, Scratch};
use softshear::integrate::{Dynamics, ShearIntegrator};
use softshear::neighbor::NeighborList;
use softshear::space::LeesEdwardsBox;
use softshear::state::State;

/// A small (R = 0.5) and a large (R = 0.7) sphere just touching along x, approaching at v0.
fn pair(v0: f64) -> State {
    let l = 10.0;
    let mut s = State::new(
        LeesEdwardsBox::new(l),
        vec![DVec3::new(4.0, 5.0, 5.0), DVec3::new(5.2, 5.0, 5.0)],
    );
    s.vel[0] = DVec3::new(0.5 * v0, 0.0, 0.0);
    s.vel[1] = DVec3::new(-0.5 * v0, 0.0, 0.0);
    s
}

fn overlap(s: &State) -> f64 {
    let d = s.space.min_image(s.pos[0] - s.pos[1]);
    s.radius[0] + s.radius[1] - d.length()
}

#[test]
fn critically_damped_collision_matches_analytic_overlap() {
    let v0 = 1e-3;
    let dt = 0.01;
    let mut s = pair(v0);
    let mut nl = NeighborList::new(&mut s, 0.3).unwrap();
    let field = ForceField {
        law: SpringDashpot::default(),
        shear_rate: 0.0,
        damped: true,
        drag: 0.0,
        dt: 0.0,
        dilation_rate: 0.0,
    };
    let integ = ShearIntegrator { dt, rate: 0.0, mass: 0.5, dynamics: Dynamics::Paper };
    let mut per = Scratch::default();
    forces::compute::<false>(&mut s, &nl, &field, &mut per);
    let ke0: f64 = s.vel.iter().map(|u| 0.25 * u.length_squared()).sum();
    let (mut xi_max, mut t_max) = (0.0f64, 0.0);
    let mut worst_path: f64 = 0.0;
    for step in 1..=3000 {
        integ.first_half(&mut s, &mut nl, 0.0);
        nl.update(&mut s).unwrap();
        forces::compute::<false>(&mut s, &nl, &field, &mut per);
        integ.second_half(&mut s);
        let t = step as f64 * dt;
        let xi = overlap(&s);
        if xi > xi_max {
            xi_max = xi;
            t_max = t;
        }
        // xi(t) = v0 t exp(-2t/t0) for the critically damped reduced-mass oscillator.
        worst_path = worst_path.max((xi - v0 * t * (-2.0 * t).exp()).abs());
    }
    let expected = v0 / (2.0 * std::f64::consts::E);
    assert!((xi_max / expected - 1.0).abs() < 5e-3, "xi_max = {xi_max:e}, expected {expected:e}");
    assert!((xi_max / v0 - 0.18394).abs() < 0.005 * 0.18394);
    assert!((t_max - 0.5).abs() <= 2.0 * dt, "t_max = {t_max}");
    assert!(worst_path < 0.01 * expected, "path deviates by {worst_path:e}");
    // Zero restitution: after 30 t0 the pair has no finite separation velocity left.
    let w = (s.vel[0] - s.vel[1]).x;
    assert!(w.abs() < 1e-6 * v0, "separation velocity {w:e}");
    let ke: f64 = s.vel.iter().map(|u| 0.25 * u.length_squared()).sum();
    assert!(ke < 1e-10 * ke0, "kinetic energy kept: {ke:e} of {ke0:e}");
}

#[test]
fn wrong_dashpot_sign_would_rebound() {
    // Sanity of the test above: an undamped pair (eta = 0) rebounds at the approach speed.
    let v0 = 1e-3;
    let mut s = pair(v0);
    let mut nl = NeighborList::new(&mut s, 0.3).unwrap();
    let law = SpringDashpot { damping: 0.0, ..Default::default() };
    let field =
        ForceField { law, shear_rate: 0.0, damped: true, drag: 0.0, dt: 0.0, dilation_rate: 0.0 };
    let integ = ShearIntegrator { dt: 0.01, rate: 0.0, mass: 0.5, dynamics: Dynamics::Paper };
    let mut per = Scratch::default();
    for _ in 0..1000 {
        integ.first_half(&mut s, &mut nl, 0.0);
        nl.update(&mut s).unwrap();
        forces::compute::<false>(&mut s, &nl, &field, &mut per);
        integ.second_half(&mut s);
    }
    let w = (s.vel[0] - s.vel[1]).x;
    assert!((w + v0).abs() < 1e-3 * v0, "elastic rebound expected, got {w:e}");
}

#[test]
fn affine_motion_dashpot_velocity_is_minus_overlap_rate() {
    // docs/model.md §10 T4: one overlapping pair separated along x and y, moved only by the affine shift
    // (u = 0). Then w . n with w = gammadot dy e_x equals -d(xi)/dt to O(dt).
    let rate = 1e-2;
    let dt = 1e-3;
    let mut space = LeesEdwardsBox::new(10.0);
    space.strain = 0.3;
    let mut s = State::new(space, vec![DVec3::new(5.0, 5.0, 5.0), DVec3::new(5.6, 5.8, 5.1)]);
    let d0 = s.space.min_image(s.pos[0] - s.pos[1]);
    let n = d0 / d0.length();
    let wn = rate * d0.y * n.x;
    let xi0 = overlap(&s);
    // Affine shift of both particles by dgamma (y - L/2), and the strain.
    let dg = rate * dt;
    for p in s.pos.iter_mut() {
        p.x += dg * (p.y - 5.0);
    }
    s.space.strain += dg;
    let xi1 = overlap(&s);
    let rate_fd = (xi1 - xi0) / dt;
    assert!(xi0 > 0.0);
    assert!((wn + rate_fd).abs() < 1e-2 * wn.abs(), "w.n = {wn:e}, -dxi/dt = {:e}", -rate_fd);
}

#[test]
fn production_dashpot_under_affine_motion_damps_the_overlap_rate() {
    // T4 through the force loop: the same pair with u = 0 at shear rate 1e-2. The force on
    // particle 0 must be [k xi + eta dxi/dt] n, with dxi/dt measured by finite differences of
    // the affine shift alone: the dashpot sees the affine part of the relative velocity, with
    // the sign that opposes the overlap's change (docs/model.md §2, §3.2).
    let (rate, dt) = (1e-2, 1e-4);
    let mut space = LeesEdwardsBox::new(10.0);
    space.strain = 0.3;
    let mut s = State::new(space, vec![DVec3::new(5.0, 5.0, 5.0), DVec3::new(5.6, 5.8, 5.1)]);
    let nl = NeighborList::new(&mut s, 0.3).unwrap();
    let law = SpringDashpot::default();
    let field =
        ForceField { law, shear_rate: rate, damped: true, drag: 0.0, dt: 0.0, dilation_rate: 0.0 };
    forces::compute::<false>(&mut s, &nl, &field, &mut Scratch::default());
    let f0 = s.force[0];
    let d0 = s.space.min_image(s.pos[0] - s.pos[1]);
    let n = d0 / d0.length();
    let xi_of = |s: &State| overlap(s);
    let xi0 = xi_of(&s);
    // Central difference of the affine motion about the current configuration.
    let moved = |sign: f64| {
        let mut m = s.clone();
        let dg = sign * rate * dt;
        for p in m.pos.iter_mut() {
            p.x += dg * (p.y - 5.0);
        }
        m.space.strain += dg;
        xi_of(&m)
    };
    let dxi_dt = (moved(1.0) - moved(-1.0)) / (2.0 * dt);
    let expect = n * (law.stiffness * xi0 + law.damping * dxi_dt);
    assert!(dxi_dt.abs() > 1e-4, "the affine flow must change this overlap: {dxi_dt:e}");
    assert!((f0 - expect).length() < 1e-6 * expect.length(), "force {f0} vs {expect}");
    // Newton's third law in the loop.
    assert!((s.force[1] + f0).length() < 1e-15);
    // Without the affine part (dashpot_affine = false) the dashpot is silent at u = 0.
    let field = ForceField { law: SpringDashpot { dashpot_affine: false, ..law }, ..field };
    forces::compute::<false>(&mut s, &nl, &field, &mut Scratch::default());
    assert!((s.force[0] - n * law.stiffness * xi0).length() < 1e-14, "{}", s.force[0]);
}

/// The restitution of a head-on collision at approach speed `v0` under `law` (the relative
/// velocity after the pair has separated, over v0) and the contact's duration (velocity
/// Verlet at dt = 0.001 t0: a few thousand steps per contact at these speeds).
fn collision(law: SpringDashpot, v0: f64) -> (f64, f64) {
    let mut s = pair(v0);
    let mut nl = NeighborList::new(&mut s, 0.3).unwrap();
    let field =
        ForceField { law, shear_rate: 0.0, damped: true, drag: 0.0, dt: 0.0, dilation_rate: 0.0 };
    let dt = 0.001;
    let integ = ShearIntegrator { dt, rate: 0.0, mass: 0.5, dynamics: Dynamics::Paper };
    let mut per = Scratch::default();
    forces::compute::<false>(&mut s, &nl, &field, &mut per);
    let (mut touched, mut steps) = (false, 0);
    for _ in 0..200_000 {
        integ.first_half(&mut s, &mut nl, 0.0);
        nl.update(&mut s).unwrap();
        forces::compute::<false>(&mut s, &nl, &field, &mut per);
        integ.second_half(&mut s);
        let xi = overlap(&s);
        touched |= xi > 0.0;
        steps += touched as u32;
        if touched && xi < 0.0 {
            return (-(s.vel[0] - s.vel[1]).x / v0, steps as f64 * dt);
        }
    }
    panic!("the pair never separated at v0 = {v0}");
}

#[test]
fn a_hertzian_collision_has_the_configured_restitution_at_every_speed() {
    use softshear::contact::{hertz_damping_for_restitution, Law};
    // docs/model.md §2.4: with the Tsuji dashpot, e does not depend on the impact speed. Over
    // two decades of speed the measured e is the configured one within 1 %.
    for e in [0.3, 0.7] {
        let law = SpringDashpot {
            law: Law::Hertz,
            damping: hertz_damping_for_restitution(e, 1.0, 0.5),
            ..Default::default()
        };
        let mut durations = Vec::new();
        for v0 in [1e-3, 1e-2, 1e-1] {
            let (got, duration) = collision(law, v0);
            assert!((got / e - 1.0).abs() < 0.01, "e = {e}, v0 = {v0}: measured {got}");
            durations.push(duration);
        }
        // Hertz's contact time scales as v0^(-1/5) (the harmonic one not at all): 100^(1/5)
        // between the slowest and the fastest collision.
        let ratio = durations[0] / durations[2];
        assert!((ratio / 100f64.powf(0.2) - 1.0).abs() < 0.02, "{durations:?}");
    }
    let (_, a) = collision(SpringDashpot { damping: 0.3, ..Default::default() }, 1e-3);
    let (_, b) = collision(SpringDashpot { damping: 0.3, ..Default::default() }, 1e-1);
    assert!((a / b - 1.0).abs() < 0.01, "harmonic durations {a}, {b}");
}
