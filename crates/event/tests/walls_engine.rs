//! The engine with walls of other shapes than its horizontal planes ([`EventSimulation::with_walls`]):
//! spheres in a vertical cylinder on a tilted floor, elastic and smooth, conserve their energy
//! and never cross a wall, each wall collision along the wall's normal at the contact point
//! (computed here) with the normal velocity reversed; a cylinder shaken along x at Γ = 60 holds
//! an inelastic rough bed; a horizontal plane of the general kind bounces a ball as the
//! engine's base does; a state with such walls restores to the same run; a sphere outside a
//! wall at the start is refused by the wall's name.

use dem_contact::WaltonOperator;
use dem_core::motion::Sinusoid;
use dem_core::{Particle, Rng, Vec3, WallFacing, WallMotion};
use dem_event::walls::{Cylinder, Plane, Wall};
use dem_event::{EventBox, EventError, EventSimulation, HardPlane, PlaneRule};
use std::f64::consts::TAU;

const RADIUS: f64 = 0.5;
const SIDE: f64 = 10.0;
/// The cylinder's axis (x, y) and radius.
const AXIS: (f64, f64) = (5.0, 5.0);
const DRUM: f64 = 4.5;
const LID: f64 = 12.0;

fn floor_normal() -> Vec3 {
    Vec3::new(0.2, -0.1, 1.0).normalize()
}

/// The floor through (5, 5, 0).
fn floor_gap(x: &Vec3) -> f64 {
    floor_normal().dot(&(x - Vec3::new(5.0, 5.0, 0.0))) - RADIUS
}

/// The gap to the cylinder displaced by `dx` along x.
fn drum_gap(x: &Vec3, dx: f64) -> f64 {
    DRUM - RADIUS - ((x.x - AXIS.0 - dx).powi(2) + (x.y - AXIS.1).powi(2)).sqrt()
}

fn lid() -> HardPlane {
    HardPlane {
        name: "lid".into(),
        height: LID,
        facing: WallFacing::Down,
        motion: WallMotion::Fixed,
        rule: PlaneRule::Particles,
        rest_speed: 0.0,
    }
}

/// `n` spheres at random inside the cylinder, above the floor and below the lid, apart.
fn spheres(n: usize, seed: u64) -> Vec<Particle> {
    let mut rng = Rng::seed_from(seed);
    let mut out: Vec<Particle> = Vec::new();
    while out.len() < n {
        let p = Vec3::new(
            AXIS.0 + DRUM * (2.0 * rng.uniform() - 1.0),
            AXIS.1 + DRUM * (2.0 * rng.uniform() - 1.0),
            8.0 * rng.uniform() + 1.0,
        );
        let inside = drum_gap(&p, 0.0) > 0.05 && floor_gap(&p) > 0.05 && LID - RADIUS - p.z > 0.05;
        if inside && out.iter().all(|q| (q.position - p).norm() > 2.0 * RADIUS + 0.05) {
            let v = Vec3::new(rng.normal(), rng.normal(), rng.normal());
            out.push(Particle::solid_sphere(out.len() as u64, p, v, RADIUS, 1.0));
        }
    }
    out
}

fn energy(particles: &[Particle]) -> f64 {
    particles.iter().map(|p| p.mass() * (0.5 * p.velocity.norm_squared() + p.position.z)).sum()
}

#[test]
fn elastic_spheres_in_a_drum_on_a_tilted_floor_keep_their_energy_and_stay_inside() {
    let drum = Cylinder::new("drum", Vec3::new(AXIS.0, AXIS.1, 0.0), DRUM, WallMotion::Fixed).unwrap();
    let floor = Plane::new("floor", Vec3::new(5.0, 5.0, 0.0), floor_normal(), WallMotion::Fixed).unwrap();
    let start = spheres(40, 7);
    let elastic = WaltonOperator::new(1.0, -1.0, 0.0).unwrap();
    let domain = EventBox::bed(SIDE, SIDE, -2.0, LID);
    let shaped: Vec<Wall> = vec![drum.into(), floor.into()];
    let mut sim =
        EventSimulation::with_walls(&start, domain, vec![lid()], shaped, Vec3::new(0.0, 0.0, -1.0), elastic, 0.0)
            .unwrap();
    assert_eq!((sim.wall_name(0), sim.wall_name(1), sim.wall_name(2)), ("lid", "drum", "floor"));
    sim.record_collisions(true);
    let e0 = energy(&start);
    let (mut on_drum, mut on_floor, mut worst) = (0, 0, 0.0f64);
    for _ in 0..30_000 {
        assert_eq!(sim.run_events(1), 1);
        let t = sim.time();
        let now = sim.particles_at(t);
        for c in sim.take_collisions().iter().filter(|c| c.second.is_none() && c.wall > 0) {
            let x = now[c.first as usize].position;
            // The normal from the sphere into the wall at its contact point.
            let expected = if c.wall == 1 {
                on_drum += 1;
                let (dx, dy) = (x.x - AXIS.0, x.y - AXIS.1);
                Vec3::new(dx, dy, 0.0) / (dx * dx + dy * dy).sqrt()
            } else {
                on_floor += 1;
                -floor_normal()
            };
            assert!(
                (c.normal - expected).norm() < 1e-9,
                "wall {}: normal {:?}, expected {expected:?}",
                c.wall,
                c.normal
            );
            // Elastic and smooth off a fixed wall: v' = v − 2 (v·n̂) n̂.
            let (v, v_after) = (c.before.0.velocity, c.after.0.velocity);
            assert!((v_after - (v - expected * (2.0 * v.dot(&expected)))).norm() < 1e-12 * (1.0 + v.norm()));
        }
        for p in &now {
            let gap = drum_gap(&p.position, 0.0).min(floor_gap(&p.position)).min(LID - RADIUS - p.position.z);
            worst = worst.min(gap);
        }
    }
    let e = energy(&sim.particles_at(sim.time()));
    println!("{on_drum} drum and {on_floor} floor collisions; worst gap {worst:e}; energy {e0} -> {e}");
    assert!(worst >= -1e-10, "a sphere crossed a wall by {}", -worst);
    assert!((e - e0).abs() < 1e-9 * e0.abs(), "energy {e0} -> {e}");
    assert!(on_drum > 500 && on_floor > 500, "{on_drum} drum, {on_floor} floor collisions");
}

#[test]
fn a_rough_bed_in_a_cylinder_shaken_along_x_stays_inside() {
    let (amplitude, gamma): (f64, f64) = (0.3, 60.0);
    let omega: f64 = (gamma / amplitude).sqrt();
    let shake = Sinusoid::new(Vec3::x(), amplitude, omega / TAU, 0.0).unwrap();
    let drum = Cylinder::new("drum", Vec3::new(AXIS.0, AXIS.1, 0.0), DRUM, WallMotion::custom(shake)).unwrap();
    let floor = Plane::new("floor", Vec3::new(5.0, 5.0, 0.0), floor_normal(), WallMotion::Fixed)
        .unwrap()
        .with_rule(PlaneRule::ElasticSmooth);
    let rough = WaltonOperator::new(0.9, 0.35, 0.5).unwrap();
    let domain = EventBox::bed(SIDE, SIDE, -2.0, LID);
    let shaped: Vec<Wall> = vec![drum.into(), floor.into()];
    // Started where the shaken drum (displaced by up to 0.3) leaves them inside.
    let start: Vec<Particle> = spheres(60, 9).into_iter().filter(|p| drum_gap(&p.position, 0.0) > 0.35).collect();
    let mut sim =
        EventSimulation::with_walls(&start, domain, vec![lid()], shaped, Vec3::new(0.0, 0.0, -1.0), rough, 3e-4)
            .unwrap();
    let mut worst = f64::INFINITY;
    for k in 1..=2000 {
        let t = 0.01 * k as f64;
        sim.run_until(t).unwrap();
        let dx = amplitude * (omega * t).sin();
        for p in sim.particles_at(t) {
            worst = worst.min(drum_gap(&p.position, dx)).min(floor_gap(&p.position));
        }
    }
    let counts = sim.counts();
    println!("{} spheres, {counts:?}, worst gap {worst:e}", start.len());
    assert!(worst >= -1e-10, "a sphere crossed a wall by {}", -worst);
    assert!(counts.wall_collisions > 500 && counts.pair_collisions > 500, "{counts:?}");
}

/// A ball dropped on a plate shaken at Γ = 60: the engine's base (a [`HardPlane`]) and the
/// same plane as a [`Plane`] (through the origin, normal +z) give the same first impacts, to
/// 1e-9 in time (the map is chaotic: errors grow a hundredfold an impact).
#[test]
fn a_horizontal_plane_bounces_a_ball_as_the_base_does() {
    let (amplitude, frequency) = (0.3, (60.0f64 / 0.3).sqrt() / TAU);
    let motion = WallMotion::Sinusoidal { amplitude, frequency, phase: 0.0 };
    let ball = Particle::solid_sphere(0, Vec3::new(2.0, 2.0, 2.0), Vec3::zeros(), RADIUS, 1.0);
    let rule = WaltonOperator::new(0.9, -1.0, 0.0).unwrap();
    let domain = EventBox::bed(4.0, 4.0, -amplitude, 40.0);
    let g = Vec3::new(0.0, 0.0, -1.0);
    let base = HardPlane {
        name: "base".into(),
        height: 0.0,
        facing: WallFacing::Up,
        motion: motion.clone(),
        rule: PlaneRule::Particles,
        rest_speed: 0.0,
    };
    let mut planes = EventSimulation::new(&[ball], domain, vec![base], g, rule, 0.0).unwrap();
    let plane: Wall = Plane::new("base", Vec3::zeros(), Vec3::z(), motion).unwrap().into();
    let mut general = EventSimulation::with_walls(&[ball], domain, vec![], vec![plane], g, rule, 0.0).unwrap();
    let impacts = |sim: &mut EventSimulation<WaltonOperator>| {
        sim.record_collisions(true);
        let mut out = Vec::new();
        while out.len() < 3 {
            assert_eq!(sim.run_events(1), 1);
            out.extend(sim.take_collisions().iter().map(|c| (c.time, c.after.0.velocity.z)));
        }
        out
    };
    for (k, ((t, v), (t_plane, v_plane))) in impacts(&mut general).into_iter().zip(impacts(&mut planes)).enumerate() {
        println!("impact {k}: t = {t:.12} ({t_plane:.12} on the base), v = {v:.10} ({v_plane:.10})");
        assert!((t - t_plane).abs() < 1e-9 && (v - v_plane).abs() < 1e-7, "impact {k}");
    }
}

/// The engine restored from a state taken mid-run, with the same walls, runs on to the same
/// bits as the one never stopped.
#[test]
fn a_state_with_shaped_walls_restores_to_the_same_run() {
    let build_walls = || -> Vec<Wall> {
        let shake = Sinusoid::new(Vec3::x(), 0.3, 2.0, 0.5).unwrap();
        vec![
            Cylinder::new("drum", Vec3::new(AXIS.0, AXIS.1, 0.0), DRUM, WallMotion::custom(shake)).unwrap().into(),
            Plane::new("floor", Vec3::new(5.0, 5.0, 0.0), floor_normal(), WallMotion::Fixed).unwrap().into(),
        ]
    };
    let start: Vec<Particle> = spheres(40, 11).into_iter().filter(|p| drum_gap(&p.position, 0.0) > 0.35).collect();
    let rule = WaltonOperator::new(0.9, 0.35, 0.5).unwrap();
    let domain = EventBox::bed(SIDE, SIDE, -2.0, LID);
    let g = Vec3::new(0.0, 0.0, -1.0);
    let mut sim = EventSimulation::with_walls(&start, domain, vec![lid()], build_walls(), g, rule, 3e-4).unwrap();
    sim.run_events(5_000);
    let state = sim.state();
    let mut restored =
        EventSimulation::from_state_with_walls(state, domain, vec![lid()], build_walls(), g, rule, 3e-4).unwrap();
    sim.run_events(20_000);
    restored.run_events(20_000);
    let bits = |s: &EventSimulation<WaltonOperator>| {
        let t = s.time();
        let p: Vec<[u64; 6]> = s
            .particles_at(t)
            .iter()
            .map(|p| {
                [p.position.x, p.position.y, p.position.z, p.velocity.x, p.velocity.y, p.velocity.z].map(f64::to_bits)
            })
            .collect();
        (t.to_bits(), p, s.counts())
    };
    assert!(sim.counts().wall_collisions > 100);
    assert_eq!(bits(&sim), bits(&restored));
}

#[test]
fn a_sphere_outside_a_wall_at_the_start_is_refused() {
    let drum: Wall = Cylinder::new("drum", Vec3::new(AXIS.0, AXIS.1, 0.0), DRUM, WallMotion::Fixed).unwrap().into();
    let outside = Particle::solid_sphere(3, Vec3::new(9.5, 5.0, 2.0), Vec3::zeros(), RADIUS, 1.0);
    let rule = WaltonOperator::new(0.9, -1.0, 0.0).unwrap();
    let error = EventSimulation::with_walls(
        &[outside],
        EventBox::bed(SIDE, SIDE, -2.0, LID),
        vec![],
        vec![drum],
        Vec3::new(0.0, 0.0, -1.0),
        rule,
        0.0,
    )
    .unwrap_err();
    // 4.5 − 0.5 − 4.5 from the axis.
    assert!(
        matches!(&error, EventError::BehindWall { particle: 3, wall, gap } if wall == "drum" && (gap + 0.5).abs() < 1e-12),
        "{error}"
    );
}
