//! Resting on a fixed plate ([`HardPlane::rest_speed`]): a bouncing ball comes to rest at the
//! time the geometric series of its flights says, less at most the truncated tail; a ball
//! falling onto a resting one is met at the time a scan of the gap finds, both leave as the
//! held collision says, and a ball bouncing back onto a resting one (a receding pair that
//! returns, which a straight-line prediction misses) is met again on time; a small bed on a
//! plate settles without overlaps, its energy never rising, every ball ending at rest.

use dem_contact::WaltonOperator;
use dem_core::{Particle, Rng, Vec3, WallFacing, WallMotion};
use dem_event::{EventBox, EventSimulation, HardPlane, PlaneRule};

const R: f64 = 0.5;

/// A fixed base at z = 0 with rest speed `rest_speed`.
fn plate(rest_speed: f64) -> HardPlane {
    HardPlane {
        name: "base".into(),
        height: 0.0,
        facing: WallFacing::Up,
        motion: WallMotion::Fixed,
        rule: PlaneRule::Particles,
        rest_speed,
    }
}

fn down() -> Vec3 {
    Vec3::new(0.0, 0.0, -1.0)
}

/// The largest overlap of the particles (diameter 1) at time `t`, between pairs (minimum
/// image across the periodic `lx × ly`) and with the plate at z = 0.
fn worst_overlap<O: dem_contact::CollisionOperator>(sim: &EventSimulation<O>, t: f64, lx: f64, ly: f64) -> f64 {
    let state = sim.particles_at(t);
    let mut worst: f64 = 0.0;
    for (k, a) in state.iter().enumerate() {
        worst = worst.max(R - a.position.z);
        for b in &state[k + 1..] {
            let mut r = b.position - a.position;
            r.x -= lx * (r.x / lx).round();
            r.y -= ly * (r.y / ly).round();
            worst = worst.max(1.0 - r.norm());
        }
    }
    worst
}

/// Launched up at `v₀` from the plate, the ball's k-th flight (k = 0, 1, …) starts at
/// `v_k = e^k v₀` and lasts `2 v_k/g`. If impact K is the first to leave it slower than
/// `v_rest` (`v_K < v_rest ≤ v_{K−1}`), it rests at `T = Σ_{k<K} 2 v_k/g = 2 v₀ (1 − e^K)/(g (1 − e))`,
/// short of the Zeno limit `2 v₀/(g (1 − e))` by the tail `2 v_K/(g (1 − e))`; with
/// `e v_rest ≤ v_K < v_rest`, `2 e v_rest/(g (1 − e)) ≤ 2 v₀/(g (1 − e)) − T < 2 v_rest/(g (1 − e))`.
/// After that it stays at z = R with v = 0 exactly, and nothing happens any more.
#[test]
fn a_bouncing_ball_rests_when_the_series_says() {
    let (v0, g, rest_speed) = (1.0, 1.0, 1e-3);
    for e in [0.8, 0.5] {
        let ball = Particle::solid_sphere(0, Vec3::new(2.0, 2.0, R), Vec3::new(0.0, 0.0, v0), R, 1.0);
        let walton = WaltonOperator::new(e, -1.0, 0.0).unwrap();
        let domain = EventBox::bed(4.0, 4.0, 0.0, 20.0);
        let mut sim = EventSimulation::new(&[ball], domain, vec![plate(rest_speed)], down() * g, walton, 0.0).unwrap();
        assert_eq!(sim.resting_on(0), None, "launched, not resting");
        let mut impacts = 0;
        while sim.resting_on(0).is_none() {
            assert_eq!(sim.run_events(1), 1, "e = {e}: the queue ran dry after {impacts} impacts");
            impacts = sim.counts().wall_collisions;
            assert!(impacts < 1000, "e = {e}: no rest after 1000 impacts");
            assert!(worst_overlap(&sim, sim.time(), 4.0, 4.0) < 1e-10, "e = {e}: overlap");
        }
        let rest_time = sim.time();
        // The series: K = the first k with e^k v₀ < v_rest.
        let expected_impacts = (1..).find(|&k| e.powi(k) * v0 < rest_speed).unwrap() as u64;
        assert_eq!(impacts, expected_impacts, "e = {e}: impacts");
        let zeno = 2.0 * v0 / (g * (1.0 - e));
        let short = zeno - rest_time;
        let bound = 2.0 * rest_speed / (g * (1.0 - e));
        println!(
            "e = {e}: rest at {rest_time:.12} after {impacts} impacts; Zeno limit {zeno:.12}, short by {short:.3e} (bound {bound:.3e})"
        );
        assert!(short >= e * bound && short < bound, "e = {e}: short by {short}, bounds [{}, {bound})", e * bound);
        let counts = sim.counts();
        assert_eq!(counts.rests, 1);
        sim.run_until(rest_time + 100.0).unwrap();
        let p = sim.particles_at(sim.time())[0];
        assert_eq!(p.position.z, R, "e = {e}: height at rest");
        assert_eq!(p.velocity, Vec3::zeros(), "e = {e}: velocity at rest");
        assert_eq!((p.position.x, p.position.y), (2.0, 2.0));
        assert_eq!(sim.counts(), counts, "e = {e}: events after rest");
    }
}

/// Free flight under g = 1 downwards.
fn fly(x: Vec3, v: Vec3, t: f64) -> (Vec3, Vec3) {
    (x + v * t + down() * (0.5 * t * t), v + down() * t)
}

/// The first time after `from` (+ a step) at which the distance between a ball at `x_a` at
/// rest and a ball flying from `x_b` with `v_b` (at time `from`) falls to 1: the gap scanned in
/// steps of 1e-5 for a sign change, then bisected.
fn scan_contact(x_a: Vec3, x_b: Vec3, v_b: Vec3, from: f64) -> f64 {
    let gap = |t: f64| (fly(x_b, v_b, t - from).0 - x_a).norm() - 1.0;
    let h = 1e-5;
    let mut t = from + h;
    while gap(t) > 0.0 {
        t += h;
        assert!(t < from + 100.0, "no contact in the scan");
    }
    let (mut lo, mut hi) = (t - h, t);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if gap(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// The collision of a ball `b` (velocity `v_b`) falling onto a resting ball `a` (velocity
/// `v_a`, held vertically by the plate), equal masses, smooth, restitution `e`, along `n̂` from
/// b to a: the plate takes a's vertical share, so a moves by the in-plane part of `n̂` only;
/// the impulse `J` on a (along `n̂`, `−J` on b) makes the normal relative velocity
/// `(v_b − v_a)·n̂ = g_n` leave as `−e g_n`: `J (1/m + (1 − n_z²)/m) = (1 + e) g_n`.
fn held_collision(v_a: Vec3, v_b: Vec3, n: Vec3, e: f64) -> (Vec3, Vec3) {
    let g_n = (v_b - v_a).dot(&n);
    let j = (1.0 + e) * g_n / (2.0 - n.z * n.z);
    (v_a + Vec3::new(n.x, n.y, 0.0) * j, v_b - n * j)
}

/// Ball 0 rests on the plate (placed on it at rest); ball 1 is thrown up beside it and falls
/// onto it off-centre. The contact comes at the scan's time; after it the resting ball is
/// still resting (v_z = 0, z = R), the velocities are the held collision's, the pair's
/// momentum along x and y is what it was, and both fly on freely (checked a while later).
#[test]
fn a_ball_falling_on_a_resting_one_is_met_on_time() {
    let e = 0.8;
    let x_a = Vec3::new(3.0, 3.0, R);
    let (x_b, v_b) = (Vec3::new(3.3, 3.2, 3.0), Vec3::new(-0.1, 0.05, 0.5));
    let a = Particle::solid_sphere(0, x_a, Vec3::zeros(), R, 1.0);
    let b = Particle::solid_sphere(1, x_b, v_b, R, 1.0);
    let walton = WaltonOperator::new(e, -1.0, 0.0).unwrap();
    let domain = EventBox::bed(6.0, 6.0, 0.0, 20.0);
    let mut sim = EventSimulation::new(&[a, b], domain, vec![plate(0.05)], down(), walton, 0.0).unwrap();
    assert_eq!(sim.resting_on(0), Some(0), "placed on the plate at rest");
    assert_eq!(sim.resting_on(1), None);
    sim.record_collisions(true);
    let t_ref = scan_contact(x_a, x_b, v_b, 0.0);
    let collision = loop {
        assert_eq!(sim.run_events(1), 1, "the queue ran dry");
        assert!(sim.counts().events() < 10_000, "no collision in 10000 events");
        assert!(worst_overlap(&sim, sim.time(), 6.0, 6.0) < 1e-10, "overlap at {}", sim.time());
        if let Some(c) = sim.take_collisions().first() {
            break *c;
        }
    };
    assert!(collision.second.is_some(), "the first collision is the pair's");
    println!("contact at {:.15} (scan {t_ref:.15})", collision.time);
    assert!((collision.time - t_ref).abs() < 1e-10, "contact at {} vs {t_ref}", collision.time);
    let t = collision.time;
    let state = sim.particles_at(t);
    let (pb, vb_in) = fly(x_b, v_b, t_ref);
    let n = (x_a - pb).normalize();
    let (va, vb) = held_collision(Vec3::zeros(), vb_in, n, e);
    println!("after: a {:?} (held model {va:?}), b {:?} (held model {vb:?})", state[0].velocity, state[1].velocity);
    assert!((state[0].velocity - va).norm() < 1e-8 && (state[1].velocity - vb).norm() < 1e-8);
    assert_eq!(sim.resting_on(0), Some(0), "still resting");
    assert_eq!((state[0].position.z, state[0].velocity.z), (R, 0.0));
    let (before, after) =
        (collision.before.0.velocity + collision.before.1.velocity, state[0].velocity + state[1].velocity);
    assert!((before.x - after.x).abs() < 1e-14 && (before.y - after.y).abs() < 1e-14, "{before:?} vs {after:?}");
    // Apart after, normal relative velocity −e g_n.
    let g_n = (vb_in - Vec3::zeros()).dot(&n);
    assert!(((state[1].velocity - state[0].velocity).dot(&n) + e * g_n).abs() < 1e-10);
    // They fly on: a along the plate in a straight line, b in its parabola.
    let collisions = (sim.counts().pair_collisions, sim.counts().wall_collisions);
    let later = t + 0.2;
    sim.run_until(later).unwrap();
    assert_eq!((sim.counts().pair_collisions, sim.counts().wall_collisions), collisions, "nothing met in 0.2");
    let now = sim.particles_at(later);
    let (xb_later, _) = fly(state[1].position, state[1].velocity, 0.2);
    assert!((now[0].position - (state[0].position + state[0].velocity * 0.2)).norm() < 1e-12);
    assert!((now[1].position - xb_later).norm() < 1e-12);
}

/// Ball 1 dropped from rest nearly over the centre of the resting ball 0 (offset 0.01): it
/// bounces off (receding, with relative acceleration g), rises and falls back onto ball 0,
/// which has slid a little along the plate. Both contacts come at the times a scan of the
/// gap finds, from the test's own held collision, and there is no overlap at any event.
#[test]
fn a_ball_bouncing_on_a_resting_one_comes_back_on_time() {
    let e = 0.8;
    let x_a = Vec3::new(3.0, 3.0, R);
    let x_b = Vec3::new(3.01, 3.0, 2.5);
    let a = Particle::solid_sphere(0, x_a, Vec3::zeros(), R, 1.0);
    let b = Particle::solid_sphere(1, x_b, Vec3::zeros(), R, 1.0);
    let walton = WaltonOperator::new(e, -1.0, 0.0).unwrap();
    let domain = EventBox::bed(6.0, 6.0, 0.0, 20.0);
    let mut sim = EventSimulation::new(&[a, b], domain, vec![plate(0.05)], down(), walton, 0.0).unwrap();
    sim.record_collisions(true);
    // The reference: first contact, held collision, second contact with ball 0 sliding
    // (the scan in ball 0's frame, which moves uniformly along the plate: the same gap).
    let t1 = scan_contact(x_a, x_b, Vec3::zeros(), 0.0);
    let (pb1, vb1_in) = fly(x_b, Vec3::zeros(), t1);
    let n1 = (x_a - pb1).normalize();
    let (va1, vb1) = held_collision(Vec3::zeros(), vb1_in, n1, e);
    let t2 = scan_contact(x_a, pb1, vb1 - va1, t1);
    let mut times = Vec::new();
    while times.len() < 2 {
        assert_eq!(sim.run_events(1), 1, "the queue ran dry");
        assert!(sim.counts().events() < 10_000, "not two collisions in 10000 events");
        assert!(worst_overlap(&sim, sim.time(), 6.0, 6.0) < 1e-10, "overlap at {}", sim.time());
        for c in sim.take_collisions() {
            assert!(c.second.is_some(), "a wall collision at {} before the second contact", c.time);
            times.push(c.time);
        }
    }
    println!("contacts at {:.12}, {:.12} (scan {t1:.12}, {t2:.12})", times[0], times[1]);
    assert!((times[0] - t1).abs() < 1e-10, "first contact {} vs {t1}", times[0]);
    assert!((times[1] - t2).abs() < 1e-8, "second contact {} vs {t2}", times[1]);
    assert_eq!(sim.resting_on(0), Some(0));
}

/// 50 balls (diameter 1, mass 1) dropped at random onto a fixed plate 12 × 12 (periodic;
/// about a quarter of it covered at rest), e_n = 0.7 with friction `mu` and `beta0`, no TC,
/// v_rest = 1e-3, run to time 200: at rows every 0.5 no overlap above 1e-10, and the energy
/// (kinetic, rotational, potential) never rising beyond rounding. Returns the simulation.
fn settled_bed(mu: f64, beta0: f64, seed: u64) -> EventSimulation<WaltonOperator> {
    let (lx, ly, n) = (12.0, 12.0, 50);
    let mut rng = Rng::seed_from(seed);
    let mut particles: Vec<Particle> = Vec::new();
    while particles.len() < n {
        let x = Vec3::new(rng.uniform() * lx, rng.uniform() * ly, 1.0 + 7.0 * rng.uniform());
        let apart = particles.iter().all(|q| {
            let mut r = q.position - x;
            r.x -= lx * (r.x / lx).round();
            r.y -= ly * (r.y / ly).round();
            r.norm() > 1.05
        });
        if apart {
            let v = Vec3::new(rng.normal(), rng.normal(), rng.normal()) * 0.3;
            let mut p = Particle::solid_sphere(particles.len() as u64, x, v, R, 1.0);
            p.angular_velocity = Vec3::new(rng.normal(), rng.normal(), rng.normal());
            particles.push(p);
        }
    }
    let walton = WaltonOperator::new(0.7, beta0, mu).unwrap();
    let domain = EventBox::bed(lx, ly, 0.0, 12.0);
    let mut sim = EventSimulation::new(&particles, domain, vec![plate(1e-3)], down(), walton, 0.0).unwrap();
    let energy = |p: &[Particle]| -> f64 {
        p.iter()
            .map(|q| {
                let m = q.mass();
                let inertia = 0.4 * m * R * R;
                0.5 * m * q.velocity.norm_squared()
                    + 0.5 * inertia * q.angular_velocity.norm_squared()
                    + m * q.position.z
            })
            .sum()
    };
    let mut last = energy(&sim.particles_at(0.0));
    let mut worst: f64 = 0.0;
    for row in 1..=400 {
        let t = 0.5 * row as f64;
        sim.run_until(t).unwrap();
        worst = worst.max(worst_overlap(&sim, t, lx, ly));
        let now = energy(&sim.particles_at(t));
        assert!(now <= last + 1e-9, "row {row}: energy rose from {last} to {now}");
        last = now;
    }
    println!("mu {mu}: {:?}; worst overlap {worst:.2e}; final energy {last:.6}", sim.counts());
    assert!(worst < 1e-10, "overlap {worst}");
    sim
}

/// Smooth balls: every one ends resting on the plate (a ball that lands on a resting one is
/// pushed off it along the held collision's normal).
#[test]
fn a_small_smooth_bed_settles_on_the_plate() {
    let sim = settled_bed(0.0, -1.0, 11);
    let resting = (0..50).filter(|&i| sim.resting_on(i) == Some(0)).count();
    assert_eq!(resting, 50, "not all resting");
    let counts = sim.counts();
    assert!(counts.pair_collisions > 100 && counts.rests >= 50, "{counts:?}");
}

/// Rough balls (μ = 0.5, β₀ = 0.35): friction in collisions between resting balls tilts their
/// impulses out of the plane, so a ball can be lifted off and land again, and one may lie on
/// resting ones in small elastic bounces; every ball ends resting, or slower than 10 v_rest
/// and within 1e-4 of the plate or of a resting ball (a stack).
#[test]
fn a_small_rough_bed_settles_on_the_plate_or_in_stacks() {
    for seed in [11, 2] {
        let sim = settled_bed(0.5, 0.35, seed);
        let state = sim.particles_at(sim.time());
        for (i, p) in state.iter().enumerate() {
            if sim.resting_on(i).is_some() {
                continue;
            }
            let on_resting = state.iter().enumerate().any(|(k, q)| {
                let mut r = q.position - p.position;
                r.x -= 12.0 * (r.x / 12.0).round();
                r.y -= 12.0 * (r.y / 12.0).round();
                k != i && sim.resting_on(k).is_some() && r.norm() - 1.0 < 1e-4
            });
            let on_plate = p.position.z - R < 1e-4;
            assert!(
                p.velocity.norm() < 1e-2 && (on_resting || on_plate),
                "seed {seed}: ball {i} at z = {} moving at {:?}",
                p.position.z,
                p.velocity
            );
        }
        let resting = (0..50).filter(|&i| sim.resting_on(i).is_some()).count();
        println!("seed {seed}: {resting} of 50 resting");
        assert!(resting >= 45, "seed {seed}: only {resting} resting");
    }
}

/// A sphere placed on a fixed plate at rest (gap 0, v = 0) with resting off is not let through:
/// its first contact comes once it has sunk by one wall tolerance, and it bounces on the plate
/// instead of falling below it (elastic: an inelastic one would bounce ever faster, Zeno's
/// series that `rest_speed` is for).
#[test]
fn a_sphere_placed_at_rest_on_a_fixed_plate_does_not_fall_through() {
    let ball = Particle::solid_sphere(0, Vec3::new(2.0, 2.0, R), Vec3::zeros(), R, 1.0);
    let walton = WaltonOperator::new(1.0, -1.0, 0.0).unwrap();
    let mut sim =
        EventSimulation::new(&[ball], EventBox::bed(4.0, 4.0, 0.0, 20.0), vec![plate(0.0)], down(), walton, 0.0)
            .unwrap();
    for k in 1..=100 {
        let t = 0.01 * k as f64;
        sim.run_until(t).unwrap();
        let z = sim.particles_at(t)[0].position.z;
        assert!(z > R - 1e-10, "at t = {t}: z = {z}, below the plate by {}", R - z);
    }
    assert!(sim.counts().wall_collisions >= 1, "{:?}", sim.counts());
}
