//! The per-plane collision rule: a spinning ball sliding into a smooth elastic lid leaves with
//! its normal velocity reversed and everything else as it was; the same ball against a lid
//! that uses the particles' rule (Walton, μ > 0) has its tangential velocity changed by
//! friction, so the first check can fail.

use dem_contact::WaltonOperator;
use dem_core::{Particle, Vec3, WallFacing, WallMotion};
use dem_event::{CollisionRecord, EventBox, EventSimulation, HardPlane, PlaneRule};

/// The first collision of a ball of mass 1 thrown up from z = 2 at a fixed lid at z = 5
/// (g = 1 downwards) whose rule is `rule`, colliding by Walton's e_n = 0.9, β₀ = 0.35, μ = 0.5.
fn lid_collision(rule: PlaneRule) -> CollisionRecord {
    let mut ball = Particle::solid_sphere(0, Vec3::new(2.0, 2.0, 2.0), Vec3::new(0.4, -0.2, 3.0), 0.5, 1.0);
    ball.angular_velocity = Vec3::new(0.3, -1.2, 0.7);
    let lid = HardPlane {
        name: "lid".into(),
        height: 5.0,
        facing: WallFacing::Down,
        motion: WallMotion::Fixed,
        rule,
        rest_speed: 0.0,
    };
    let walton = WaltonOperator::new(0.9, 0.35, 0.5).unwrap();
    let domain = EventBox::bed(4.0, 4.0, 0.0, 5.0);
    let mut sim = EventSimulation::new(&[ball], domain, vec![lid], Vec3::new(0.0, 0.0, -1.0), walton, 0.0).unwrap();
    sim.record_collisions(true);
    for _ in 0..1000 {
        assert_eq!(sim.run_events(1), 1, "the queue ran dry");
        if let Some(c) = sim.take_collisions().first() {
            assert_eq!(c.second, None, "a wall collision");
            return *c;
        }
    }
    panic!("no collision with the lid");
}

#[test]
fn an_elastic_smooth_lid_reverses_only_the_normal_velocity() {
    let c = lid_collision(PlaneRule::ElasticSmooth);
    let (before, after) = (c.before.0, c.after.0);
    // It arrives rising at √(3² − 2·1·(4.5 − 2)) = 2.
    assert!((before.velocity.z - 2.0).abs() < 1e-12, "{}", before.velocity.z);
    assert_eq!(after.velocity.z, -before.velocity.z);
    assert_eq!(after.velocity.x, before.velocity.x);
    assert_eq!(after.velocity.y, before.velocity.y);
    assert_eq!(after.angular_velocity, before.angular_velocity);
    assert!(!c.tc && !c.sticking);
}

#[test]
fn a_lid_with_the_particles_rule_applies_friction() {
    let c = lid_collision(PlaneRule::Particles);
    let (before, after) = (c.before.0, c.after.0);
    // Walton's normal rule still holds, v_z' = −e_n v_z, but the slip at the contact point
    // (v_t + R ω × n̂, nonzero here) is changed by a tangential impulse.
    assert!((after.velocity.z + 0.9 * before.velocity.z).abs() < 1e-12);
    assert!((after.velocity.x - before.velocity.x).abs() > 1e-3, "v_x {} -> {}", before.velocity.x, after.velocity.x);
    assert!((after.angular_velocity - before.angular_velocity).norm() > 1e-3);
}
