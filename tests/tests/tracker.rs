//! The in-run collision tracker (`dem_analysis::tracker`, fed by the engine's contact events)
//! measures the same collision as the binary-collision driver (`dem_core::collision`): an
//! oblique wall impact and an oblique pair impact, set up in a full `Simulation` exactly as
//! the driver sets them up (no gravity, the same initial gap), give the same β, e_n, ψ₁ and
//! regime. Also: a collision with a third body is flagged non-binary, and the observer does
//! not change the trajectory.

use dem_analysis::posthoc::{Body, Wall};
use dem_analysis::tracker::{CollisionTracker, TrackerConfig};
use dem_contact::{ContactModel, Regime};
use dem_core::collision::{CollisionOptions, Target, collide};
use dem_core::{PeriodicBox, Vec3, WallFacing};
use dem_integrators::VelocityVerlet;
use dem_tests::{MASS, RADIUS, Sim, lsd, particle_bits, simulation, sorted_by_id, static_wall, unit_sphere};

const KN: f64 = 1.0e8;
const E: f64 = 0.95;
const KAPPA: f64 = 0.75;
const MU: f64 = 0.5;

fn walls(model: dem_tests::Model) -> Vec<dem_core::PlaneWall<dem_tests::Model>> {
    vec![static_wall("base", 0.0, WallFacing::Up, model), static_wall("lid", 20.0, WallFacing::Down, model)]
}

/// Runs `sim` with a tracker until it has recorded `count` collisions (or 20 000 steps).
fn track(sim: &mut Sim, count: usize) -> CollisionTracker {
    let mut tracker =
        CollisionTracker::new(TrackerConfig::new(KAPPA, MU, E, vec![Wall::Base, Wall::Lid], sim.time_step()));
    for _ in 0..200 {
        sim.run_observed(100, &mut tracker).unwrap();
        if tracker.records().len() >= count {
            break;
        }
    }
    tracker
}

#[test]
fn wall_impact_matches_the_collision_driver() {
    let model = lsd(KN, E, KAPPA, MU);
    let t_c = model.contact_time(MASS, RADIUS, 1.0);
    let dt = t_c / 200.0;
    for psi1 in [0.5, 1.5, 6.0] {
        let (v_n, v_s) = (0.01, psi1 * MU * 0.01 / KAPPA);
        let velocity = Vec3::new(v_s, 0.0, -v_n);
        let reference = collide(
            &model,
            &VelocityVerlet,
            RADIUS,
            MASS,
            velocity,
            Vec3::zeros(),
            Target::Wall,
            &CollisionOptions::new(dt),
        )
        .unwrap();
        let q_ref = reference.quantities(KAPPA, MU, E);
        // The driver's start: a gap of half a step of travel, shifted upstream.
        let gap = 0.5 * v_n * dt;
        let start = Vec3::new(2.0 - v_s * gap / v_n, 2.0, RADIUS + gap);
        let particles = vec![unit_sphere(7, start, velocity)];
        let mut sim = simulation(particles, PeriodicBox::new(5.0, 5.0), model, walls(model), Vec3::zeros(), 0.1, dt);
        let tracker = track(&mut sim, 1);
        let r = &tracker.records()[0];
        assert_eq!((r.record.i, r.record.j), (Body::Wall(Wall::Base), Body::Particle(7)));
        assert!(r.record.binary);
        let q = r.record.quantities;
        assert!((q.beta - q_ref.beta).abs() < 1e-9, "psi1 = {psi1}: tracker beta {} vs driver {}", q.beta, q_ref.beta);
        assert!((q.e_n_measured - q_ref.e_n_measured).abs() < 1e-9, "{} vs {}", q.e_n_measured, q_ref.e_n_measured);
        assert!((q.psi1 - psi1).abs() < 1e-9 && (q.v_n - v_n).abs() < 1e-15);
        assert_eq!(r.regime, Some(reference.regime(0.01)), "psi1 = {psi1}");
        let steps = (reference.contact_time / dt).round() as i64;
        assert!((r.contact_steps as i64 - steps).abs() <= 1, "{} steps vs t_c/dt = {steps}", r.contact_steps);
    }
}

#[test]
fn pair_impact_matches_the_collision_driver() {
    let model = lsd(KN, E, KAPPA, MU);
    let t_c = model.contact_time(0.5 * MASS, 0.5 * RADIUS, 1.0);
    let dt = t_c / 200.0;
    let mut regimes = Vec::new();
    for psi1 in [0.5, 2.0, 8.0] {
        let (v_n, v_s) = (0.01, psi1 * MU * 0.01 / KAPPA);
        let velocity = Vec3::new(v_s, 0.0, -v_n);
        let target = Target::sphere_at_rest(RADIUS, MASS);
        let reference =
            collide(&model, &VelocityVerlet, RADIUS, MASS, velocity, Vec3::zeros(), target, &CollisionOptions::new(dt))
                .unwrap();
        let q_ref = reference.quantities(KAPPA, MU, E);
        let gap = 0.5 * v_n * dt;
        let below = Vec3::new(2.5, 2.5, 5.0);
        let above = below + Vec3::new(-v_s * gap / v_n, 0.0, 2.0 * RADIUS + gap);
        // The moving sphere has the larger id: the tracker's i is the target, j the mover.
        let particles = vec![unit_sphere(3, below, Vec3::zeros()), unit_sphere(9, above, velocity)];
        let mut sim = simulation(particles, PeriodicBox::new(5.0, 5.0), model, walls(model), Vec3::zeros(), 0.1, dt);
        let tracker = track(&mut sim, 1);
        let r = &tracker.records()[0];
        assert_eq!((r.record.i, r.record.j), (Body::Particle(3), Body::Particle(9)));
        assert!(r.record.binary);
        let q = r.record.quantities;
        // The tracker's normal is the one at the first step with overlap, the driver's the one
        // at touch: they differ by the pair's rotation v_s Δt/(2d) ≈ 3e-9 rad.
        assert!((q.beta - q_ref.beta).abs() < 1e-6, "psi1 = {psi1}: tracker beta {} vs driver {}", q.beta, q_ref.beta);
        assert!((q.e_n_measured - q_ref.e_n_measured).abs() < 1e-6);
        assert!((q.psi1 / psi1 - 1.0).abs() < 1e-6, "{}", q.psi1);
        assert_eq!(r.regime, Some(reference.regime(0.01)));
        regimes.push(r.regime.unwrap());
    }
    assert_eq!(regimes, [Regime::NearNormal, Regime::Intermediate, Regime::GrossSliding]);
}

#[test]
fn third_bodies_make_collisions_non_binary_and_observing_changes_nothing() {
    let model = lsd(1.0e5, E, KAPPA, MU);
    let dt = model.contact_time(0.5, 0.25, 1.0) / 50.0;
    // A sphere falls onto a pair resting on the base: the falling sphere touches both (and the
    // resting ones touch the base), so none of those collisions is binary.
    let build = || {
        let particles = vec![
            unit_sphere(0, Vec3::new(2.0, 2.5, 0.5), Vec3::zeros()),
            unit_sphere(1, Vec3::new(3.0, 2.5, 0.5), Vec3::zeros()),
            unit_sphere(2, Vec3::new(2.5, 2.5, 1.6), Vec3::new(0.0, 0.0, -0.5)),
        ];
        simulation(particles, PeriodicBox::new(6.0, 6.0), model, walls(model), Vec3::new(0.0, 0.0, -1.0), 0.1, dt)
    };
    let mut observed = build();
    let mut tracker = CollisionTracker::new(TrackerConfig::new(KAPPA, MU, E, vec![Wall::Base, Wall::Lid], dt));
    observed.run_observed(3000, &mut tracker).unwrap();
    let mut plain = build();
    plain.run(3000).unwrap();
    let bits = |s: &Sim| sorted_by_id(s.particles()).iter().flat_map(particle_bits).collect::<Vec<u64>>();
    assert_eq!(bits(&observed), bits(&plain), "the observer changed the trajectory");
    let pair_records: Vec<_> = tracker.records().iter().filter(|r| r.record.j == Body::Particle(2)).collect();
    assert!(!pair_records.is_empty(), "the falling sphere's impacts were not recorded: {:?}", tracker.records().len());
    assert!(pair_records.iter().all(|r| !r.record.binary), "an impact on a resting pair was called binary");
}

/// Records the engine's contact events.
#[derive(Default)]
struct Events(Vec<(bool, dem_core::ContactEvent)>);

impl dem_core::ContactObserver for Events {
    fn contact_begin(&mut self, e: &dem_core::ContactEvent) {
        self.0.push((true, *e));
    }
    fn contact_end(&mut self, e: &dem_core::ContactEvent) {
        self.0.push((false, *e));
    }
}

/// The full-step states of contact events (reconstructed from the half-step state inside a
/// step, `v − gΔt/2` before and `v + gΔt/2` after) are the states the engine reports at the
/// end of those steps: a sphere falling under gravity onto the base, run once observed and
/// once one step at a time.
#[test]
fn event_states_are_the_full_step_states_under_gravity() {
    let model = lsd(1.0e5, E, KAPPA, MU);
    let dt = model.contact_time(MASS, RADIUS, 1.0) / 50.0;
    let g = Vec3::new(0.0, 0.0, -1.0);
    let build = || {
        let particles = vec![unit_sphere(4, Vec3::new(2.0, 2.0, 0.6), Vec3::new(0.3, 0.1, -0.5))];
        simulation(particles, PeriodicBox::new(5.0, 5.0), model, walls(model), g, 0.1, dt)
    };
    let steps = 3000;
    let mut observed = build();
    let mut events = Events::default();
    observed.run_observed(steps, &mut events).unwrap();
    let mut stepped = build();
    let mut states = vec![(stepped.particles()[0].position, stepped.particles()[0].velocity)];
    for _ in 0..steps {
        stepped.run(1).unwrap();
        states.push((stepped.particles()[0].position, stepped.particles()[0].velocity));
    }
    let bounces: Vec<_> =
        events.0.iter().filter(|(_, e)| matches!(e.second, dem_core::Partner::Wall { index: 0, .. })).collect();
    assert!(bounces.len() >= 2, "expected the sphere to hit and leave the base: {} events", bounces.len());
    for (begin, e) in bounces {
        let (position, velocity) = states[e.state_step as usize];
        let scale = velocity.norm();
        assert!(
            (e.first.velocity - velocity).norm() <= 1e-12 * scale,
            "{} at step {}: event velocity {} vs the step's {velocity}",
            if *begin { "begin" } else { "end" },
            e.state_step,
            e.first.velocity
        );
        assert!((e.first.position - position).norm() <= 1e-12, "event position {} vs {position}", e.first.position);
        assert_eq!(e.state_step, if *begin { e.step - 1 } else { e.step });
    }
}

/// The contact height of tracked collisions (`CollisionRecord::contact_z`, the `z` column of
/// `collisions.csv`) is taken at the pre-collision state: checked against the engine's own
/// full-step state at `step_begin` (the run advanced one step at a time, positions kept). A
/// sphere of radius 0.3 falls obliquely onto one of radius 0.5, both under gravity, and both
/// then bounce on the base: a pair's z lies strictly between the two centres' heights and is
/// `z_i + (R_i − δ/2) n_z` with `δ = R_i + R_j − |r_ij|` and `n = r_ij/|r_ij|` from those
/// centres, to within the normal's turn in the one step between that state and the contact's
/// first step (the tracker takes that step's normal); a base impact's z is the centre's height
/// minus the radius.
#[test]
fn contact_heights_are_those_of_the_pre_collision_state() {
    let model = lsd(1.0e5, E, KAPPA, MU);
    let dt = model.contact_time(MASS, RADIUS, 1.0) / 50.0;
    let small = 0.3;
    let small_mass = MASS * (small / RADIUS).powi(3);
    let particles = vec![
        unit_sphere(2, Vec3::new(2.0, 2.5, 1.2), Vec3::zeros()),
        dem_core::Particle::solid_sphere(5, Vec3::new(2.3, 2.5, 2.7), Vec3::new(0.0, 0.0, -2.0), small, small_mass),
    ];
    let mut sim =
        simulation(particles, PeriodicBox::new(5.0, 5.0), model, walls(model), Vec3::new(0.0, 0.0, -1.0), 0.1, dt);
    let mut tracker = CollisionTracker::new(TrackerConfig::new(KAPPA, MU, E, vec![Wall::Base, Wall::Lid], dt));
    // states[k]: (position, radius, velocity) by id after k steps.
    let state = |s: &Sim| {
        let mut v: Vec<(u64, Vec3, f64, Vec3)> =
            s.particles().iter().map(|p| (p.id, p.position, p.radius, p.velocity)).collect();
        v.sort_by_key(|p| p.0);
        v
    };
    let mut states = vec![state(&sim)];
    for _ in 0..25_000 {
        sim.run_observed(1, &mut tracker).unwrap();
        states.push(state(&sim));
    }
    let at = |step: u64, id: u64| *states[step as usize].iter().find(|p| p.0 == id).unwrap();
    let (mut pairs, mut base) = (0, 0);
    for r in tracker.records() {
        let rec = &r.record;
        match (rec.i, rec.j) {
            (Body::Particle(i), Body::Particle(j)) => {
                pairs += 1;
                let ((_, xi, ri, vi), (_, xj, rj, vj)) = (at(rec.step_begin, i), at(rec.step_begin, j));
                let (lo, hi) = (xi.z.min(xj.z), xi.z.max(xj.z));
                assert!(rec.contact_z > lo && rec.contact_z < hi, "pair z {} not within ({lo}, {hi})", rec.contact_z);
                let d = (xj - xi).norm();
                let n = (xj - xi) / d;
                let expected = xi.z + (ri - 0.5 * (ri + rj - d)) * n.z;
                // The normal turns by at most |v_ij| Δt / |r_ij| in a step; the tracker's value
                // depends on it through (R_i − R_j) n_z / 2.
                let turn = (vj - vi).norm() * dt / d;
                let tolerance = 0.5 * (ri - rj).abs() * turn + 1e-12;
                assert!(
                    (rec.contact_z - expected).abs() <= tolerance,
                    "pair z {} vs {expected} (tolerance {tolerance:e})",
                    rec.contact_z
                );
            }
            (Body::Wall(Wall::Base), Body::Particle(j)) => {
                base += 1;
                let (_, x, radius, _) = at(rec.step_begin, j);
                assert!((rec.contact_z - (x.z - radius)).abs() < 1e-12, "base z {} vs {}", rec.contact_z, x.z - radius);
            }
            other => panic!("unexpected collision {other:?}"),
        }
    }
    assert!(pairs >= 2 && base >= 3, "{pairs} pair and {base} base collisions recorded");
}
