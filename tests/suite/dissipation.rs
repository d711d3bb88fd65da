//! Dissipation beyond the paper's dashpot (docs/model.md §2.1, §3.7): the restitution
//! coefficient as an input in place of the damping, and a background drag on the peculiar
//! velocity.

use crate::common::small_config;
use glam::DVec3;
use softshear::config::Config;
use softshear::contact::SpringDashpot;
use softshear::forces::{self, ForceField, Scratch};
use softshear::integrate::{Dynamics, ShearIntegrator};
use softshear::neighbor::NeighborList;
use softshear::run::{self, Control, Outcome, Protocol, Summary};
use softshear::space::LeesEdwardsBox;
use softshear::state::State;
use std::sync::atomic::AtomicBool;

fn contact_config(contact: &str) -> Result<Config, softshear::error::Error> {
    Config::from_toml(&format!("[contact]\n{contact}\n"), &[])
}

/// Velocity Verlet of two particles under `field` for `steps` steps of `dt` (mass 1/2).
fn integrate(s: &mut State, field: &ForceField, dt: f64, steps: usize) {
    let mut nl = NeighborList::new(s, 0.3).unwrap();
    let integ =
        ShearIntegrator { dt, rate: field.shear_rate, mass: 0.5, dynamics: Dynamics::Paper };
    let mut per = Scratch::default();
    forces::compute::<false>(s, &nl, field, &mut per);
    for _ in 0..steps {
        integ.first_half(s, &mut nl, 0.0);
        nl.update(s).unwrap();
        forces::compute::<false>(s, &nl, field, &mut per);
        integ.second_half(s);
    }
}

#[test]
fn a_head_on_collision_rebounds_with_the_requested_restitution() {
    // A small (R = 0.5) and a large (R = 0.7) sphere just touching, approaching at v0; once
    // they have parted the relative velocity is -e v0 (the linear spring-dashpot's
    // e = exp(-pi / sqrt(2 m k / eta^2 - 1)) with reduced mass m/2, docs/model.md §2.1).
    let v0 = 1e-3;
    for e in [0.1, 0.3, 0.5, 0.7, 0.9] {
        let cfg = contact_config(&format!("restitution = {e}")).unwrap();
        let mut s = State::new(
            LeesEdwardsBox::new(10.0),
            vec![DVec3::new(4.0, 5.0, 5.0), DVec3::new(5.2, 5.0, 5.0)],
        );
        s.vel[0].x = 0.5 * v0;
        s.vel[1].x = -0.5 * v0;
        let field = ForceField {
            law: cfg.contact,
            shear_rate: 0.0,
            damped: true,
            drag: 0.0,
            dt: 0.0,
            dilation_rate: 0.0,
        };
        // 8 t0: the contact lasts pi / omega <= 2.6 t0 for these e.
        integrate(&mut s, &field, 1e-3, 8000);
        let d = s.space.min_image(s.pos[0] - s.pos[1]).length();
        assert!(d > 1.2, "e = {e}: still in contact");
        let measured = -(s.vel[0].x - s.vel[1].x) / v0;
        assert!((measured / e - 1.0).abs() < 5e-3, "e = {e}: measured {measured}");
    }
}

#[test]
fn restitution_zero_is_the_paper_model_and_both_keys_must_agree() {
    let zero = contact_config("restitution = 0.0").unwrap();
    assert_eq!(zero.contact.damping, Config::default().contact.damping, "critical damping");
    assert!(run::same_physics(Protocol::Shear, &zero, &Config::default()));
    assert_eq!(
        run::physics_hash(Protocol::Shear, &zero),
        run::physics_hash(Protocol::Shear, &Config::default())
    );
    // Given with a damping of another value: refused, naming both keys.
    let err = contact_config("damping = 1.0\nrestitution = 0.5").unwrap_err().to_string();
    assert!(err.contains("contact.damping") && err.contains("contact.restitution"), "{err}");
    // The config.toml a run writes holds both, agreeing: it reads back as the same config.
    let half = contact_config("restitution = 0.5").unwrap();
    let again = Config::from_toml(&half.to_toml(), &[]).unwrap();
    assert_eq!(again, half);
    assert!(half.contact.damping < 1.0 && half.contact.restitution == Some(0.5));
}

#[test]
fn drag_damps_a_free_peculiar_velocity_as_exp_minus_zeta_t_over_m() {
    // Two particles far apart (no contact), sheared at 1e-2 (the affine flow does not act on
    // the peculiar velocity in the paper's dynamics). With the drag evaluated at half-step
    // velocities, u_n = u_0 (1 - h zeta)^2 (1 - zeta dt / m)^(n - 1) with h = dt / 2m,
    // which tends to exp(-zeta t / m).
    let (zeta, dt, m, steps) = (0.05, 0.1, 0.5, 100);
    let mut s = State::new(
        LeesEdwardsBox::new(10.0),
        vec![DVec3::new(2.0, 2.0, 2.0), DVec3::new(7.0, 7.0, 7.0)],
    );
    let u0 = DVec3::new(1e-3, -2e-3, 5e-4);
    s.vel[0] = u0;
    s.vel[1] = -u0;
    let field = ForceField {
        law: SpringDashpot::default(),
        shear_rate: 1e-2,
        damped: true,
        drag: zeta,
        dt: 0.0,
        dilation_rate: 0.0,
    };
    integrate(&mut s, &field, dt, steps);
    let h = dt / (2.0 * m);
    let discrete = (1.0 - h * zeta).powi(2) * (1.0 - zeta * dt / m).powi(steps as i32 - 1);
    for (u, sign) in [(s.vel[0], 1.0), (s.vel[1], -1.0)] {
        assert!((u - u0 * sign * discrete).length() < 1e-12 * u0.length(), "{u:?}");
    }
    let t = steps as f64 * dt;
    let continuum = (-zeta * t / m).exp();
    assert!((discrete / continuum - 1.0).abs() < 0.01, "{discrete} against {continuum}");
    // Without drag the peculiar velocity is kept.
    let mut free = State::new(s.space, vec![DVec3::new(2.0, 2.0, 2.0), DVec3::new(7.0, 7.0, 7.0)]);
    free.vel[0] = u0;
    integrate(&mut free, &ForceField { drag: 0.0, ..field }, dt, 10);
    assert_eq!(free.vel[0], u0);
}

#[test]
fn drag_alone_gives_newtonian_stress_and_the_dashpot_alone_bagnold_in_a_dilute_packing() {
    // At phi = 0.45, far below jamming, the stress is carried by binary collisions. With the
    // drag as the only dissipation (the bubble model) a particle's velocity relaxes on the
    // drag time whatever the rate, so sigma ~ rate (Newtonian); with the dashpot alone
    // collisions set the only time scale 1/rate, so sigma ~ rate^2 (Bagnold). A rate ten
    // times higher must raise sigma about 10x in the first and about 100x in the second.
    let sigma = |rate: f64, damping: f64, drag: f64| -> f64 {
        let mut c = small_config(256, 0.45, rate, 2.0);
        c.shear.window = [0.5, 2.0];
        c.shear.max_strain_step = 1e-3 * rate / 1e-2;
        c.shear.max_dt = 0.1;
        c.contact.damping = damping;
        c.drag.coefficient = drag;
        c.output.sample_every = 1;
        let tmp = tempfile::tempdir().unwrap();
        let stop = AtomicBool::new(false);
        let mut progress = |_p: run::Progress| {};
        let mut ctl = Control { stop: &stop, progress: &mut progress, halt_after_steps: None };
        assert!(matches!(run::run_shear(&c, tmp.path(), &mut ctl).unwrap(), Outcome::Completed(_)));
        let s: Summary = run::read_json(&tmp.path().join(run::SUMMARY)).unwrap();
        let total = s.steady_state.sigma_el.mean + s.steady_state.sigma_dis.mean;
        assert!(total > 0.0);
        total
    };
    let newtonian = sigma(1e-2, 0.0, 1.0) / sigma(1e-3, 0.0, 1.0);
    assert!((5.0..20.0).contains(&newtonian), "drag only: ratio {newtonian}");
    let bagnold = sigma(1e-2, 1.0, 0.0) / sigma(1e-3, 1.0, 0.0);
    assert!((50.0..200.0).contains(&bagnold), "dashpot only: ratio {bagnold}");
}
