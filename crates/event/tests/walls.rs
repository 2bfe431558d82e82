//! First contacts of spheres in free flight with the walls of `dem_event::walls`, against a
//! reference written here from scratch: the gap of each geometry written out (the distance of
//! the centre from the displaced plane, or from the displaced axis, less the radius), the
//! flight `x₀ + v₀ s + ½ g s²`, scanned from the start in steps of `STEP` for the first sign
//! change and bisected to a bracket of rounding width. Each wall gets seeded random flights of
//! four kinds: anywhere in front of it; tangent to it (relative normal velocity zero) at a gap
//! of ±δ a while later (a graze that just touches or just misses); starting a hair from it; and
//! starting on it, receding (the collision just made, which must not be found again).

use dem_core::motion::{Motion, MotionBounds, Sinusoid};
use dem_core::{Rng, Vec3, WallMotion};
use dem_event::flight::Contact;
use dem_event::walls::{Cylinder, Flight, HardWall, Plane, Wall, WallError, motion_bounds};
use std::f64::consts::TAU;

const RADIUS: f64 = 0.5;
/// The reference's scan step (time): a dip below zero lasting longer than this is seen. The
/// grazes made below dip for at least `2√(2δ/M)` ≈ 2e-4 (δ ≥ 1e-6, |gap''| ≤ 61).
const STEP: f64 = 2e-5;
/// The time searched after the start (time).
const SPAN: f64 = 4.0;
/// Flights per wall.
const FLIGHTS: usize = 400;
/// Γ = A ω²/g = 60 at A = 0.3 (g = 1), the paper's strongest shaking.
const AMPLITUDE: f64 = 0.3;
/// Rounding of a gap evaluated at coordinates of a few lengths (length): about 20 ulps of 5.
const DEPTH: f64 = 2e-14;

/// A wall's translation written out: `A sin(ω t + φ) ê` (or none).
#[derive(Clone, Copy, Debug)]
struct Shake {
    direction: Vec3,
    amplitude: f64,
    omega: f64,
    phase: f64,
}

impl Shake {
    fn fixed() -> Self {
        Self { direction: Vec3::z(), amplitude: 0.0, omega: 0.0, phase: 0.0 }
    }

    fn along(direction: Vec3, phase: f64) -> Self {
        Self { direction: direction.normalize(), amplitude: AMPLITUDE, omega: (60.0 / AMPLITUDE).sqrt(), phase }
    }

    fn u(&self, t: f64) -> Vec3 {
        self.direction * (self.amplitude * (self.omega * t + self.phase).sin())
    }

    fn w(&self, t: f64) -> Vec3 {
        self.direction * (self.amplitude * self.omega * (self.omega * t + self.phase).cos())
    }

    /// The same motion for the library: a vertical one as the paper's sinusoid, another as a
    /// custom [`Sinusoid`].
    fn motion(&self) -> WallMotion {
        if self.amplitude == 0.0 {
            WallMotion::Fixed
        } else if self.direction == Vec3::z() {
            WallMotion::Sinusoidal { amplitude: self.amplitude, frequency: self.omega / TAU, phase: self.phase }
        } else {
            WallMotion::custom(Sinusoid::new(self.direction, self.amplitude, self.omega / TAU, self.phase).unwrap())
        }
    }
}

/// The geometries, written out.
#[derive(Clone, Copy, Debug)]
enum Geometry {
    /// Through `point` with unit normal `normal` into the particles' side.
    Plane { point: Vec3, normal: Vec3 },
    /// Vertical axis through `centre`, radius `radius`, particles inside.
    Cylinder { centre: Vec3, radius: f64 },
}

/// A wall under test: its geometry and motion, and gravity.
struct Setup {
    geometry: Geometry,
    shake: Shake,
    gravity: Vec3,
}

impl Setup {
    fn wall(&self, name: &str) -> Wall {
        match self.geometry {
            Geometry::Plane { point, normal } => Plane::new(name, point, normal, self.shake.motion()).unwrap().into(),
            Geometry::Cylinder { centre, radius } => {
                Cylinder::new(name, centre, radius, self.shake.motion()).unwrap().into()
            }
        }
    }

    /// The reference gap of a sphere of radius `RADIUS` at `x` at time `t`.
    fn gap(&self, x: &Vec3, t: f64) -> f64 {
        let u = self.shake.u(t);
        match self.geometry {
            Geometry::Plane { point, normal } => {
                let r = x - point - u;
                normal.x * r.x + normal.y * r.y + normal.z * r.z - RADIUS
            }
            Geometry::Cylinder { centre, radius } => {
                let (dx, dy) = (x.x - centre.x - u.x, x.y - centre.y - u.y);
                radius - RADIUS - (dx * dx + dy * dy).sqrt()
            }
        }
    }

    /// The flight's centre at `t`, written out.
    fn centre(&self, f: &Flight, t: f64) -> Vec3 {
        let s = t - f.time;
        f.position + f.velocity * s + self.gravity * (0.5 * s * s)
    }

    /// The sphere whose centre is at `x` with velocity `v` at `at`, as a flight stored at
    /// `time` (before): the free flight run backwards.
    fn flight(&self, x: Vec3, v: Vec3, at: f64, time: f64) -> Flight {
        let s = at - time;
        let v0 = v - self.gravity * s;
        Flight {
            position: x - v0 * s - self.gravity * (0.5 * s * s),
            velocity: v0,
            time,
            radius: RADIUS,
            gravity: self.gravity,
        }
    }
}

/// The first sign change from + to − of `gap` on `[start, start + span]`, bracketed to
/// rounding by bisection: `(lo, hi)` with `gap(lo) > 0 ≥ gap(hi)`.
fn reference_root(gap: impl Fn(f64) -> f64, start: f64, span: f64) -> Option<(f64, f64)> {
    assert!(gap(start) > 0.0);
    let n = (span / STEP).ceil() as usize;
    let mut previous = start;
    for k in 1..=n {
        let t = start + span * k as f64 / n as f64;
        if gap(t) <= 0.0 {
            let (mut lo, mut hi) = (previous, t);
            for _ in 0..100 {
                let mid = 0.5 * (lo + hi);
                if mid <= lo || mid >= hi {
                    break;
                }
                if gap(mid) > 0.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            return Some((lo, hi));
        }
        previous = t;
    }
    None
}

/// A flight to test: the sphere, the time the search starts, the time the reference scan
/// starts (later for one on the wall receding), and its kind.
struct Trial {
    flight: Flight,
    from: f64,
    scan_from: f64,
    kind: usize,
}

const KINDS: [&str; 4] = ["random", "graze", "near", "receding"];

fn log_uniform(rng: &mut Rng, lo: f64, hi: f64) -> f64 {
    (lo.ln() + (hi.ln() - lo.ln()) * rng.uniform()).exp()
}

fn random_velocity(rng: &mut Rng) -> Vec3 {
    Vec3::new(rng.normal(), rng.normal(), rng.normal()) * 1.5
}

/// Unit vectors spanning the plane normal to `n`.
fn tangents(n: &Vec3) -> (Vec3, Vec3) {
    let helper = if n.x.abs() < 0.9 { Vec3::x() } else { Vec3::y() };
    let e1 = n.cross(&helper).normalize();
    (e1, n.cross(&e1))
}

/// One trial of `kind` for `setup`, or `None` if the flight made starts behind the wall.
fn trial(setup: &Setup, kind: usize, rng: &mut Rng) -> Option<Trial> {
    let from = 3.0 * rng.uniform();
    let time = from - 0.5 * rng.uniform();
    let shake = setup.shake;
    let moving = shake.amplitude != 0.0;
    let sign = if rng.uniform() < 0.5 { 1.0 } else { -1.0 };
    let (x, v, at, scan_from) = match setup.geometry {
        Geometry::Plane { point, normal: n } => {
            let (e1, e2) = tangents(&n);
            let sideways = |rng: &mut Rng| e1 * (4.0 * rng.uniform() - 2.0) + e2 * (4.0 * rng.uniform() - 2.0);
            let on = |t: f64, gap: f64, rng: &mut Rng| point + shake.u(t) + n * (RADIUS + gap) + sideways(rng);
            match kind {
                0 => (on(from, 2.5 * rng.uniform() + 1e-3, rng), random_velocity(rng), from, from),
                1 => {
                    // Tangent at t_c, gap ±δ there, normal velocity the wall's.
                    let t_c = from + 0.02 + 1.5 * rng.uniform();
                    let delta = if moving || rng.uniform() < 0.5 { 1e-6 } else { 1e-8 };
                    let v = e1 * (1.5 * rng.normal()) + e2 * (1.5 * rng.normal()) + n * n.dot(&shake.w(t_c));
                    (on(t_c, sign * delta, rng), v, t_c, from)
                }
                2 => {
                    let v = random_velocity(rng) * 0.1;
                    (on(from, log_uniform(rng, 1e-9, 1e-4), rng), v, from, from)
                }
                _ => {
                    let mut v = random_velocity(rng);
                    let relative = n.dot(&(v - shake.w(from)));
                    v += n * (relative.abs().max(0.05) - relative);
                    (on(from, 0.0, rng), v, from, from + 1e-4)
                }
            }
        }
        Geometry::Cylinder { centre, radius } => {
            let l = radius - RADIUS;
            let at_angle = |t: f64, rho: f64, angle: f64, z: f64| {
                centre + shake.u(t) + Vec3::new(rho * angle.cos(), rho * angle.sin(), z)
            };
            let angle = TAU * rng.uniform();
            let z = 4.0 * rng.uniform() - 2.0;
            let radial = Vec3::new(angle.cos(), angle.sin(), 0.0);
            let around = Vec3::new(-angle.sin(), angle.cos(), 0.0);
            match kind {
                0 => (at_angle(from, l - (l - 1e-3) * rng.uniform(), angle, z), random_velocity(rng), from, from),
                1 => {
                    let delta = if moving || rng.uniform() < 0.5 { 1e-6 } else { 1e-8 };
                    let speed = 1.5 * rng.normal();
                    // A fixed cylinder under gravity along z is grazed only from inside, in
                    // the short chord about t_c where the sphere is inside.
                    let straight = !moving && setup.gravity.x == 0.0 && setup.gravity.y == 0.0;
                    let (t_c, gap) = if straight {
                        (from + 0.9 * rng.uniform() * (2.0 * l * delta).sqrt() / speed.abs(), delta)
                    } else {
                        (from + 0.02 + 1.5 * rng.uniform(), sign * delta)
                    };
                    let w = shake.w(t_c);
                    let v = around * speed + Vec3::new(w.x, w.y, 1.5 * rng.normal());
                    (at_angle(t_c, l - gap, angle, z), v, t_c, from)
                }
                2 => {
                    let v = random_velocity(rng) * 0.1;
                    (at_angle(from, l - log_uniform(rng, 1e-9, 1e-4), angle, z), v, from, from)
                }
                _ => {
                    let mut v = random_velocity(rng);
                    let w = shake.w(from);
                    let outward = radial.dot(&(v - w));
                    v -= radial * (outward + outward.abs().max(0.05));
                    (at_angle(from, l, angle, z), v, from, from + 1e-4)
                }
            }
        }
    };
    let flight = setup.flight(x, v, at, time);
    (setup.gap(&setup.centre(&flight, scan_from), scan_from) > 0.0).then_some(Trial { flight, from, scan_from, kind })
}

/// What a run of trials found.
#[derive(Debug, Default)]
struct Tally {
    /// Contacts per kind.
    contacts: [usize; 4],
    /// Flights without a contact in the span, per kind.
    misses: [usize; 4],
    /// Largest |t − t_ref| (time).
    worst_error: f64,
    /// Largest `t − hi` (time; ≤ 0: never later than the bracket's end).
    latest: f64,
    /// Smallest reference gap at a contact found (length; ≥ −`DEPTH`).
    deepest: f64,
    /// Searches resumed after `Undecided`.
    resumed: usize,
    /// Slowest approach at a contact found (length/time).
    slowest: f64,
}

/// Runs `FLIGHTS` trials of each wall and checks each prediction against the reference.
fn check(setup: &Setup, seed: u64) -> Tally {
    let wall = setup.wall("wall");
    let mut rng = Rng::seed_from(seed);
    let mut tally =
        Tally { latest: f64::NEG_INFINITY, deepest: f64::INFINITY, slowest: f64::INFINITY, ..Tally::default() };
    let mut made = 0;
    let mut attempts = 0;
    while made < FLIGHTS {
        attempts += 1;
        assert!(attempts < 20 * FLIGHTS, "too many flights start behind the wall");
        let Some(Trial { flight, from, scan_from, kind }) = trial(setup, attempts % 4, &mut rng) else { continue };
        made += 1;
        let gap = |t: f64| setup.gap(&setup.centre(&flight, t), t);
        let horizon = from + SPAN;
        let reference = reference_root(gap, scan_from, horizon - scan_from);
        let mut start = from;
        let predicted = loop {
            match wall.first_contact(&flight, start, horizon) {
                Contact::Undecided(t) => {
                    assert!(t >= start, "undecided at {t} before the start {start}");
                    if let Some((_, hi)) = reference {
                        assert!(t <= hi, "{}: undecided at {t}, past the contact at {hi}", KINDS[kind]);
                    }
                    tally.resumed += 1;
                    assert!(tally.resumed < 100 * FLIGHTS, "the search does not end");
                    start = t;
                }
                found => break found,
            }
        };
        match (predicted, reference) {
            (Contact::None, None) => tally.misses[kind] += 1,
            (Contact::At(t), Some((lo, hi))) => {
                // Equal to the reference, and not past its root: the reference's gap at the
                // time found is not below zero by more than rounding (a few ulps of the
                // coordinates; the bracket's end itself is where that rounded gap turns).
                let (error, depth) = ((t - lo).abs(), gap(t));
                assert!(
                    error < 1e-9 && depth >= -DEPTH,
                    "{} flight {flight:?} from {from}: contact at {t} (gap {depth:e}), reference in [{lo}, {hi}]",
                    KINDS[kind]
                );
                tally.worst_error = tally.worst_error.max(error);
                tally.latest = tally.latest.max(t - hi);
                tally.deepest = tally.deepest.min(depth);
                tally.contacts[kind] += 1;
                // The contact normal points into the wall (the gap falls along it at unit
                // rate) and the wall's velocity is its motion's.
                let x = setup.centre(&flight, t);
                let normal = wall.contact_normal(&x, t);
                let h = 1e-6;
                let slope = (setup.gap(&(x + normal * h), t) - setup.gap(&(x - normal * h), t)) / (2.0 * h);
                assert!((slope + 1.0).abs() < 1e-6 && (normal.norm() - 1.0).abs() < 1e-14, "normal {normal:?}");
                assert!((wall.velocity(t) - setup.shake.w(t)).norm() < 1e-9 * (1.0 + setup.shake.w(t).norm()));
                let approach = (gap(t - 1e-7) - gap(t + 1e-7)) / 2e-7;
                assert!(approach > 0.0, "contact at {t} not approaching");
                tally.slowest = tally.slowest.min(approach);
                // A cell about the contact point reaches the wall.
                let margin = Vec3::new(0.1, 0.1, 0.1);
                assert!(wall.reaches(&(x - margin), &(x + margin), RADIUS));
            }
            (found, reference) => {
                panic!("{} flight {flight:?} from {from}: predicted {found:?}, reference {reference:?}", KINDS[kind])
            }
        }
    }
    println!("{tally:?}");
    assert!(tally.contacts.iter().sum::<usize>() >= FLIGHTS / 4, "{tally:?}");
    tally
}

fn tilted_floor() -> Geometry {
    Geometry::Plane { point: Vec3::new(0.3, -0.2, 0.1), normal: Vec3::new(0.3, -0.2, 1.0).normalize() }
}

fn tilted_lid() -> Geometry {
    Geometry::Plane { point: Vec3::new(0.0, 0.5, 3.0), normal: Vec3::new(-0.2, 0.4, -1.0).normalize() }
}

fn drum() -> Geometry {
    Geometry::Cylinder { centre: Vec3::new(1.0, -0.5, 0.2), radius: 3.0 }
}

const DOWN: Vec3 = Vec3::new(0.0, 0.0, -1.0);

/// A fixed floor and a fixed overhang, both tilted (gravity along −z): the exact quadratic.
#[test]
fn fixed_tilted_planes_give_the_first_contact() {
    check(&Setup { geometry: tilted_floor(), shake: Shake::fixed(), gravity: DOWN }, 11);
    // Under the overhang the gap is convex: grazes that touch.
    let tally = check(&Setup { geometry: tilted_lid(), shake: Shake::fixed(), gravity: DOWN }, 12);
    assert!(tally.contacts[1] >= 20, "{tally:?}");
}

/// The same planes shaken at Γ = 60, one along a direction off its normal (a custom
/// sinusoid), the other vertically (the paper's sinusoid): conservative advancement.
#[test]
fn shaken_tilted_planes_give_the_first_contact() {
    let floor = Setup { geometry: tilted_floor(), shake: Shake::along(Vec3::new(0.2, 0.1, 1.0), 0.7), gravity: DOWN };
    let lid = Setup { geometry: tilted_lid(), shake: Shake::along(Vec3::z(), -1.1), gravity: DOWN };
    for (k, setup) in [floor, lid].iter().enumerate() {
        let tally = check(setup, 21 + k as u64);
        assert!(tally.contacts[1] >= 20, "{tally:?}");
    }
}

/// A fixed vertical cylinder under gravity along −z: the exact quadratic of the straight
/// horizontal path.
#[test]
fn fixed_cylinder_gives_the_first_contact() {
    let tally = check(&Setup { geometry: drum(), shake: Shake::fixed(), gravity: DOWN }, 31);
    assert!(tally.contacts[1] >= 20, "{tally:?}");
}

/// The cylinder shaken along x at Γ = 60: conservative advancement with the bound
/// `(|v_xy| + V)²/L + A`.
#[test]
fn cylinder_shaken_along_x_gives_the_first_contact() {
    let tally = check(&Setup { geometry: drum(), shake: Shake::along(Vec3::x(), 0.4), gravity: DOWN }, 41);
    assert!(tally.contacts[1] >= 20, "{tally:?}");
}

/// Gravity with x and y components curves the horizontal path (a quartic): fixed and shaken
/// cylinders are searched window by window.
#[test]
fn cylinder_under_tilted_gravity_gives_the_first_contact() {
    let gravity = Vec3::new(0.3, -0.2, -1.0);
    for (k, shake) in [Shake::fixed(), Shake::along(Vec3::new(1.0, 1.0, 0.5), 2.0)].into_iter().enumerate() {
        let tally = check(&Setup { geometry: drum(), shake, gravity }, 51 + k as u64);
        assert!(tally.contacts[1] >= 10, "{tally:?}");
    }
}

/// Boxes a wall says it cannot reach hold no point that touches it at any time: random
/// boxes about each wall, each answered `false` sampled at random points and times.
#[test]
fn boxes_out_of_reach_never_touch() {
    let setups = [
        Setup { geometry: tilted_floor(), shake: Shake::along(Vec3::new(0.2, 0.1, 1.0), 0.7), gravity: DOWN },
        Setup { geometry: tilted_lid(), shake: Shake::fixed(), gravity: DOWN },
        Setup { geometry: drum(), shake: Shake::along(Vec3::x(), 0.4), gravity: DOWN },
    ];
    let mut rng = Rng::seed_from(61);
    for setup in &setups {
        let wall = setup.wall("wall");
        let (mut out, mut inside) = (0, 0);
        for _ in 0..2000 {
            let corner = Vec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 8.0 - Vec3::new(3.0, 4.0, 2.0);
            let size = Vec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 1.5;
            let (lo, hi) = (corner, corner + size);
            if wall.reaches(&lo, &hi, RADIUS) {
                inside += 1;
                continue;
            }
            out += 1;
            for _ in 0..200 {
                let p = lo + size.component_mul(&Vec3::new(rng.uniform(), rng.uniform(), rng.uniform()));
                let t = 10.0 * rng.uniform();
                assert!(setup.gap(&p, t) > 0.0, "box {lo:?}..{hi:?} touches at {p:?}, t = {t}");
            }
        }
        assert!(out > 100 && inside > 100, "out of reach {out}, in reach {inside}");
        // The outer cells are unbounded: one extending to infinity towards the wall reaches it.
        let far = Vec3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
        assert!(wall.reaches(&-far, &far, RADIUS));
    }
}

/// A motion that jumps (a velocity without a bound on the acceleration).
#[derive(Debug)]
struct Jolt(f64);

impl Motion for Jolt {
    fn displacement(&self, t: f64) -> Vec3 {
        Vec3::new(t.max(0.0), 0.0, 0.0)
    }
    fn velocity(&self, t: f64) -> Vec3 {
        Vec3::new(if t > 0.0 { 1.0 } else { 0.0 }, 0.0, 0.0)
    }
    fn acceleration(&self, _t: f64) -> Vec3 {
        Vec3::zeros()
    }
    fn bounds(&self) -> MotionBounds {
        MotionBounds { displacement: f64::INFINITY, speed: 1.0, acceleration: self.0 }
    }
}

/// Walls whose motion bounds no acceleration (infinite or NaN) are refused, naming the wall
/// and the value; a finite bound is taken.
#[test]
fn a_motion_without_an_acceleration_bound_is_refused() {
    for bad in [f64::INFINITY, f64::NAN, -1.0] {
        let motion = WallMotion::custom(Jolt(bad));
        let plane = Plane::new("ramp", Vec3::zeros(), Vec3::z(), motion.clone()).unwrap_err();
        let cylinder = Cylinder::new("drum", Vec3::zeros(), 2.0, motion.clone()).unwrap_err();
        for (error, name) in [(plane, "ramp"), (cylinder, "drum")] {
            let WallError::UnboundedAcceleration { ref wall, value } = error else { panic!("{error:?}") };
            assert_eq!(wall, name);
            assert!(value.to_bits() == bad.to_bits(), "{value} vs {bad}");
            let message = error.to_string();
            assert!(message.contains(name) && message.contains(&format!("{bad}")), "{message}");
        }
        assert!(motion_bounds("mine", &motion).is_err());
        // A horizontal plane (a base) with such a motion: refused by the engine, by name.
        let base = dem_event::HardPlane {
            name: "shaker".into(),
            height: 0.0,
            facing: dem_core::WallFacing::Up,
            motion: motion.clone(),
            rule: dem_event::PlaneRule::Particles,
            rest_speed: 0.0,
        };
        let sphere = dem_core::Particle::solid_sphere(0, Vec3::new(2.0, 2.0, 2.0), Vec3::zeros(), 0.5, 1.0);
        let rule = dem_contact::WaltonOperator::new(0.9, -1.0, 0.0).unwrap();
        let domain = dem_event::EventBox::bed(4.0, 4.0, 0.0, 8.0);
        let error = dem_event::EventSimulation::new(&[sphere], domain, vec![base], Vec3::zeros(), rule, 0.0)
            .map(|_| ())
            .unwrap_err();
        let dem_event::EventError::UnboundedAcceleration { ref wall, value } = error else { panic!("{error:?}") };
        assert_eq!(wall, "shaker");
        assert!(value.to_bits() == bad.to_bits(), "{value} vs {bad}");
        assert!(error.to_string().contains("shaker"), "{error}");
    }
    let fine = WallMotion::custom(Jolt(3.0));
    assert!(Plane::new("ramp", Vec3::zeros(), Vec3::z(), fine.clone()).is_ok());
    assert_eq!(motion_bounds("mine", &fine).unwrap().acceleration, 3.0);
    // Geometry out of range, by name.
    assert!(matches!(
        Plane::new("ramp", Vec3::zeros(), Vec3::zeros(), WallMotion::Fixed),
        Err(WallError::OutOfRange { name: "normal", .. })
    ));
    assert!(matches!(
        Cylinder::new("drum", Vec3::zeros(), -1.0, WallMotion::Fixed),
        Err(WallError::OutOfRange { name: "radius", .. })
    ));
}
