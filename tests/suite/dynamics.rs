//! The two equations of motion for the peculiar velocity (docs/model.md §3.2) on particles
//! without contacts, where each has an exact answer: SLLOD, m du/dt = F - m gammadot u_y e_x,
//! is Newton's law in the lab frame, so a free particle's lab velocity u + gammadot (y - L/2)
//! e_x stays constant and it moves on a straight line; the paper's scheme, m du/dt = F, keeps
//! the peculiar velocity itself constant, so the affine shift bends the lab path into a
//! parabola. Each scheme is checked against its own answer and shown to miss the other's.

use glam::DVec3;
use softshear::contact::SpringDashpot;
use softshear::forces::{self, ForceField, Scratch};
use softshear::integrate::{Dynamics, ShearIntegrator};
use softshear::neighbor::NeighborList;
use softshear::space::LeesEdwardsBox;
use softshear::state::State;

const L: f64 = 20.0;
const RATE: f64 = 1e-2;
const DT: f64 = 0.01;
const STEPS: usize = 1000;

/// Two far-apart particles, the first at height y - L/2 = 4 moving along y at 0.05, run for
/// STEPS steps: the first particle's (x, u) at every step.
fn free_flight(dynamics: Dynamics) -> Vec<(DVec3, DVec3)> {
    let mut s = State::new(
        LeesEdwardsBox::new(L),
        vec![DVec3::new(6.0, 14.0, 10.0), DVec3::new(3.0, 3.0, 3.0)],
    );
    s.vel[0] = DVec3::new(0.0, 0.05, 0.0);
    let mut nl = NeighborList::new(&mut s, 0.3).unwrap();
    let law = SpringDashpot::default();
    let field =
        ForceField { law, shear_rate: RATE, damped: true, drag: 0.0, dt: 0.0, dilation_rate: 0.0 };
    let integ = ShearIntegrator { dt: DT, rate: RATE, mass: 0.5, dynamics };
    let mut per = Scratch::default();
    // Slots are in cell order (the list sorts them): find particle 0 by its id.
    let slot = |s: &State| s.id.iter().position(|&i| i == 0).unwrap();
    let k = slot(&s);
    let mut path = vec![(s.pos[k], s.vel[k])];
    for _ in 0..STEPS {
        integ.first_half(&mut s, &mut nl, 0.0);
        nl.update(&mut s).unwrap();
        forces::compute::<false>(&mut s, &nl, &field, &mut per);
        integ.second_half(&mut s);
        let k = slot(&s);
        assert_eq!(s.force[k], DVec3::ZERO);
        path.push((s.pos[k], s.vel[k]));
    }
    path
}

fn lab_velocity(x: DVec3, u: DVec3) -> DVec3 {
    u + DVec3::X * RATE * (x.y - 0.5 * L)
}

#[test]
fn sllod_moves_a_free_particle_on_a_straight_lab_line() {
    let path = free_flight(Dynamics::Sllod);
    let (x0, u0) = path[0];
    let v0 = lab_velocity(x0, u0);
    for (k, &(x, u)) in path.iter().enumerate() {
        let t = k as f64 * DT;
        assert!((lab_velocity(x, u) - v0).length() < 1e-12, "step {k}: v = {}", lab_velocity(x, u));
        // The lab line x0 + v0 t, less the O(dt) of the shift taken at the pre-drift height:
        // each step lags it by gammadot u_y dt^2 / 2, so gammadot u_y dt t / 2 by time t.
        let off = (x - (x0 + v0 * t)).length();
        assert!(off <= 0.5 * RATE * u0.y * DT * t + 1e-12, "step {k}: x = {x}");
    }
    // The peculiar velocity does change: u_x = -gammadot u_y t.
    let (_, u) = path[STEPS];
    assert!((u.x + RATE * 0.05 * STEPS as f64 * DT).abs() < 1e-12, "u_x = {}", u.x);
}

#[test]
fn the_papers_scheme_keeps_a_free_particles_peculiar_velocity() {
    let path = free_flight(Dynamics::Paper);
    let (x0, u0) = path[0];
    let dg = RATE * DT;
    let mut bend = 0.0;
    for (k, &(x, u)) in path.iter().enumerate() {
        assert_eq!(u, u0, "step {k}");
        // Each step shifts x by dgamma (y - L/2) at the pre-drift height y0 + j u_y dt.
        let kf = k as f64;
        let shift = dg * (kf * (x0.y - 0.5 * L) + u0.y * DT * kf * (kf - 1.0) / 2.0);
        assert!((x.x - x0.x - shift).abs() < 1e-11, "step {k}: x = {}", x.x);
        bend = (x.x - x0.x) - lab_velocity(x0, u0).x * kf * DT;
    }
    // The lab path is not the straight line SLLOD gives: it lags by gammadot u_y t^2 / 2.
    let t = STEPS as f64 * DT;
    assert!((bend - 0.5 * RATE * u0.y * t * t).abs() < 0.02 * bend, "bend {bend}");
}
