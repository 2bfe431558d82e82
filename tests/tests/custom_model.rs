//! A contact model defined outside the workspace's crates runs through the binary-collision
//! API and in the engine, checked against closed forms.
//!
//! The model: a linear elastic normal spring (no dashpot) and a viscously regularised Coulomb
//! friction with no tangential spring, `F_t = −min(μ F_n, γ |v_s|) v̂_s`. It keeps its own
//! history record (the slip distance travelled while sliding) to show that a user-defined
//! history type is stored and reset by the engine; the record has no serde derives (the
//! engine needs none: only checkpoints would).

use dem_contact::{ContactForce, ContactModel, ContactState, Vec3};
use dem_core::collision::{CollisionOptions, Target, collide};
use dem_core::{Particle, PeriodicBox, PlaneWall, Simulation, WallFacing, WallMotion};
use dem_integrators::VelocityVerlet;
use std::f64::consts::PI;

#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct SlidDistance {
    metres: f64,
}

#[derive(Clone, Debug)]
struct ViscousCoulomb {
    stiffness: f64,
    friction: f64,
    regularisation: f64,
}

impl ContactModel for ViscousCoulomb {
    type History = SlidDistance;

    fn force(&self, contact: &ContactState, history: &mut SlidDistance) -> ContactForce {
        let normal = self.stiffness * contact.normal_overlap;
        let speed = contact.slip_velocity.norm();
        let (tangential, sliding) = if speed > 0.0 {
            let viscous = self.regularisation * speed;
            let limit = self.friction * normal.max(0.0);
            history.metres += speed * contact.dt;
            (-(viscous.min(limit)) * contact.slip_velocity / speed, viscous >= limit)
        } else {
            (Vec3::zeros(), false)
        };
        ContactForce::new(normal, tangential, sliding)
    }

    fn contact_time(&self, effective_mass: f64, _radius: f64, _speed: f64) -> f64 {
        PI * (effective_mass / self.stiffness).sqrt()
    }
}

/// Head-on through the binary-collision API: an undamped linear spring restitutes fully and
/// lasts π√(m*/k).
#[test]
fn custom_model_in_the_binary_collision_api() {
    let model = ViscousCoulomb { stiffness: 1.0e6, friction: 0.3, regularisation: 1.0e3 };
    for (target, m_eff) in [(Target::sphere_at_rest(0.5, 1.0), 0.5), (Target::Wall, 1.0)] {
        let t_c = PI * (m_eff / 1.0e6f64).sqrt();
        let options = CollisionOptions::new(t_c / 400.0);
        let c = collide(&model, &VelocityVerlet, 0.5, 1.0, Vec3::new(0.0, 0.0, -0.1), Vec3::zeros(), target, &options)
            .unwrap();
        let q = c.quantities(0.5, 0.3, 1.0);
        assert!((q.e_n_measured - 1.0).abs() < 1e-4, "{}", q.e_n_measured);
        assert!((c.contact_time / t_c - 1.0).abs() < 1e-3, "{} vs {t_c}", c.contact_time);
    }
}

/// In the engine: a sphere sliding on a static base under gravity, started with speed v₀ and
/// no spin, is braked and spun up by friction until it rolls; for a solid sphere the rolling
/// speed is (5/7) v₀ whatever μ (angular momentum about the contact point is conserved).
#[test]
fn custom_model_in_the_engine_reaches_rolling() {
    let model = ViscousCoulomb { stiffness: 1.0e6, friction: 0.3, regularisation: 1.0e4 };
    let base = PlaneWall {
        name: "base".into(),
        height: 0.0,
        facing: WallFacing::Up,
        motion: WallMotion::Fixed,
        model: model.clone(),
    };
    let v0 = 1.0;
    // Start at the static overlap m g/k so that the normal force is steady.
    let z = 0.5 - 1.0 / 1.0e6;
    let particles = vec![Particle::solid_sphere(7, Vec3::new(5.0, 5.0, z), Vec3::new(v0, 0.0, 0.0), 0.5, 1.0)];
    let dt = PI * (1.0f64 / 1.0e6).sqrt() / 50.0;
    let mut sim = Simulation::builder(particles, PeriodicBox::new(10.0, 10.0), model)
        .integrator(VelocityVerlet)
        .wall(base)
        .gravity(Vec3::new(0.0, 0.0, -1.0))
        .skin(0.1)
        .time_step(dt)
        .build()
        .unwrap();
    // Sliding lasts t = 2 v₀/(7 μ g) ≈ 0.95; run 1.5 time units.
    let steps = (1.5 / dt) as u64;
    let mut slid_before_rolling = 0.0;
    for _ in 0..steps {
        sim.step().unwrap();
        slid_before_rolling = f64::max(slid_before_rolling, sim.wall_history(0, 0).metres);
    }
    let p = &sim.particles()[0];
    assert!((p.velocity.x - 5.0 / 7.0 * v0).abs() < 2e-3, "v = {}", p.velocity.x);
    // Rolling without slip: v = ω R.
    assert!((p.velocity.x - p.angular_velocity.y * 0.5).abs() < 2e-3, "{} {}", p.velocity.x, p.angular_velocity.y);
    // Slip distance while sliding: relative slip decelerates uniformly from v₀ at
    // (7/2) μ g, so it covers v₀²/(7 μ g) = 0.476.
    assert!((slid_before_rolling - 1.0 / (7.0 * 0.3)).abs() < 0.01, "{slid_before_rolling}");
}
