//! Shared helpers for the cross-crate physics tests of the DEM workspace (`tests/tests/*.rs`).
//!
//! Everything here is set-up and measurement: building the linear spring–dashpot law, walls
//! and unit spheres in reduced units (d = m = g = 1, R = 1/2, I = 1/10), finding particles and
//! pair histories by global id, and timing contacts from interpolated zero crossings of the
//! overlap. The reference values the tests compare with are closed-form formulas written out
//! here independently of `contact-models` (for example [`lsd_contact_time`]), never the code's
//! own earlier output.
//!
//! The oblique-collision helpers ([`Partner`], [`oblique_collision`], [`tensile_impulse`], …)
//! drive `dem_core::collision::collide` for the regime and time-step tests
//! (`tests/tests/regimes.rs`, `tests/tests/dt_convergence.rs`; docs/physics.md §4–5).

use dem_contact::{
    CollisionBody, ContactModel, FirstIncrement, FrictionBound, LinearSpringDashpot, LsdParameters, NormalDamping,
    TangentialOrdering,
};
use dem_core::collision::{CollisionOptions, SoftCollision, Target, collide};
use dem_core::{LatticeBed, Particle, PeriodicBox, PlaneWall, Rng, Simulation, Vec3, WallFacing, WallMotion};
use dem_integrators::VelocityVerlet;
use std::f64::consts::PI;

/// The contact law used by every test.
pub type Model = LinearSpringDashpot;

/// A simulation with the LSD law and velocity Verlet.
pub type Sim = Simulation<Model, VelocityVerlet>;

/// Radius of the unit sphere of reduced units (length d/2).
pub const RADIUS: f64 = 0.5;

/// Mass of the unit sphere (mass m).
pub const MASS: f64 = 1.0;

/// LSD parameters with normal stiffness `kn` (m g/d), target restitution `e` (with each
/// contact's own effective mass), stiffness ratio `kappa`, friction `mu`, no tangential
/// dashpot, Luding's ordering, full first increment and the `μ|F_n|` bound.
pub fn lsd_parameters(kn: f64, e: f64, kappa: f64, mu: f64) -> LsdParameters {
    LsdParameters {
        normal_stiffness: kn,
        normal_damping: NormalDamping::Restitution(e),
        stiffness_ratio: kappa,
        tangential_damping: 0.0,
        friction: mu,
        ordering: TangentialOrdering::Luding,
        first_increment: FirstIncrement::Full,
        bound: FrictionBound::AbsoluteNormal,
        rolling_friction: 0.0,
    }
}

/// The LSD law of [`lsd_parameters`], built (panics on invalid parameters).
pub fn lsd(kn: f64, e: f64, kappa: f64, mu: f64) -> Model {
    lsd_parameters(kn, e, kappa, mu).build().expect("valid LSD parameters")
}

/// Dashpot coefficient (force per velocity) that gives restitution `e` to a contact of
/// stiffness `kn` and effective mass `m_eff`: `c_n = 2√(k_n m*)|ln e|/√(π² + ln² e)`
/// (docs/physics.md §1.1), written out here independently of `contact-models`.
pub fn lsd_damping_coefficient(kn: f64, e: f64, m_eff: f64) -> f64 {
    let ln_e = e.ln();
    2.0 * (kn * m_eff).sqrt() * ln_e.abs() / (PI * PI + ln_e * ln_e).sqrt()
}

/// Duration (time) of a head-on LSD contact, `t_c = π/√(k_n/m* − (c_n/(2m*))²)` with
/// `c_n` from [`lsd_damping_coefficient`] (docs/physics.md §1.1).
pub fn lsd_contact_time(kn: f64, e: f64, m_eff: f64) -> f64 {
    let c = lsd_damping_coefficient(kn, e, m_eff);
    PI / (kn / m_eff - (c / (2.0 * m_eff)).powi(2)).sqrt()
}

/// A unit solid sphere (radius 1/2, mass 1, inertia 1/10) with global id `id`.
pub fn unit_sphere(id: u64, position: Vec3, velocity: Vec3) -> Particle {
    Particle::solid_sphere(id, position, velocity, RADIUS, MASS)
}

/// A static horizontal wall named `name` at height `height` with particles on the side
/// `facing`, touching them through `model`.
pub fn static_wall(name: &str, height: f64, facing: WallFacing, model: Model) -> PlaneWall<Model> {
    PlaneWall { name: name.to_owned(), height, facing, motion: WallMotion::Fixed, model }
}

/// Builds a simulation in the box `domain` with skin `skin` (length) and time step `dt`
/// (time); panics if the set-up is rejected.
pub fn simulation(
    particles: Vec<Particle>,
    domain: PeriodicBox,
    model: Model,
    walls: Vec<PlaneWall<Model>>,
    gravity: Vec3,
    skin: f64,
    dt: f64,
) -> Sim {
    Simulation::builder(particles, domain, model)
        .integrator(VelocityVerlet)
        .walls(walls)
        .gravity(gravity)
        .skin(skin)
        .time_step(dt)
        .spatial_sort_interval(0)
        .build()
        .expect("valid set-up")
}

/// A copy of `particles` sorted by global id, for comparing runs whose memory orders differ.
pub fn sorted_by_id(particles: &[Particle]) -> Vec<Particle> {
    let mut v = particles.to_vec();
    v.sort_by_key(|p| p.id);
    v
}

/// Stored pair history of the particles with global ids `a` and `b`, if the pair is in the
/// neighbour list.
pub fn pair_history(sim: &Sim, a: u64, b: u64) -> Option<<Model as dem_contact::ContactModel>::History> {
    let particles = sim.particles();
    let list = sim.neighbours();
    let key = (a.min(b), a.max(b));
    list.pairs.iter().zip(&list.histories).find_map(|(pair, h)| {
        let ids = (particles[pair.i as usize].id, particles[pair.j as usize].id);
        (ids == key).then_some(*h)
    })
}

/// Bit pattern of every field of a particle: equal bits means bit-identical state.
pub fn particle_bits(p: &Particle) -> Vec<u64> {
    let mut bits = vec![p.id, p.radius.to_bits(), p.inverse_mass.to_bits(), p.inverse_inertia.to_bits()];
    for v in [p.position, p.velocity, p.angular_velocity, p.force, p.torque] {
        bits.extend(v.iter().map(|x| x.to_bits()));
    }
    bits
}

/// Contact timer: fed the overlap `δ(t)` at every step, it records the times at which `δ`
/// first turns positive and then returns to zero, each by linear interpolation between the
/// two samples on either side of the crossing (docs/physics.md §5.3: a step count is biased by up to
/// a step).
#[derive(Clone, Debug, Default)]
pub struct ContactTimer {
    last: Option<(f64, f64)>,
    /// Interpolated time (time) of the first crossing of `δ = 0` upwards.
    pub start: Option<f64>,
    /// Interpolated time (time) of the next crossing of `δ = 0` downwards.
    pub end: Option<f64>,
}

impl ContactTimer {
    /// Records the overlap `overlap` (length) at time `time`.
    pub fn record(&mut self, time: f64, overlap: f64) {
        if let Some((t0, d0)) = self.last {
            let crossing = || t0 + (time - t0) * d0 / (d0 - overlap);
            if self.start.is_none() && d0 <= 0.0 && overlap > 0.0 {
                self.start = Some(crossing());
            } else if self.start.is_some() && self.end.is_none() && d0 > 0.0 && overlap <= 0.0 {
                self.end = Some(crossing());
            }
        }
        self.last = Some((time, overlap));
    }

    /// Measured contact duration (time), once the contact has ended.
    pub fn duration(&self) -> Option<f64> {
        Some(self.end? - self.start?)
    }
}

/// Slip velocity of a sphere's contact point relative to a static wall whose unit normal from
/// the sphere towards the wall is `normal`: `v − (v·n̂)n̂ + R ω × n̂` (docs/physics.md §4, §7.1).
pub fn wall_slip_velocity(p: &Particle, normal: Vec3) -> Vec3 {
    let v = p.velocity;
    v - v.dot(&normal) * normal + p.radius * p.angular_velocity.cross(&normal)
}

/// Normal approach speed (length/time, units of √(g d)) of the oblique-collision tests. It is
/// small so that the pair geometry barely changes during a contact (docs/physics.md §5.3): the peak
/// overlap is about `v_n/ω₀ ≈ 1e-6 d` at `k_n = 1e8`, and the tangential travel `v_s t_c`
/// rotates a pair's normal by `≈ v_s t_c/d`.
pub const OBLIQUE_IMPACT_SPEED: f64 = 0.01;

/// What the moving unit sphere of an oblique collision hits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Partner {
    /// A static plane wall (`m* = m`, `R* = R`).
    Wall,
    /// A unit sphere at rest (`m* = m/2`, `R* = R/2`).
    Sphere,
}

impl Partner {
    /// The target of `dem_core::collision::collide`.
    pub fn target(self) -> Target {
        match self {
            Partner::Wall => Target::Wall,
            Partner::Sphere => Target::sphere_at_rest(RADIUS, MASS),
        }
    }

    /// Normal effective mass `m*` of the contact (mass): `m` against a wall, `m/2` for a pair.
    pub fn effective_mass(self) -> f64 {
        match self {
            Partner::Wall => MASS,
            Partner::Sphere => 0.5 * MASS,
        }
    }

    /// Effective radius `R*` of the contact (length): `R` against a wall, `R/2` for a pair.
    pub fn effective_radius(self) -> f64 {
        match self {
            Partner::Wall => RADIUS,
            Partner::Sphere => 0.5 * RADIUS,
        }
    }
}

/// Collides the unit sphere (radius 1/2, mass 1, no spin), coming from above with velocity
/// `(slip_speed, 0, −normal_speed)` (length/time), with `partner` through `model`, using velocity
/// Verlet with `Δt = t_c/steps_per_contact`, where `t_c = model.contact_time(m*, R*, normal_speed)`.
/// The initial gap is the default half step of travel; the force history is recorded, with
/// `friction` (dimensionless) used for its `μ|f_n|` column. Panics if the collision fails.
pub fn oblique_collision<M: ContactModel>(
    model: &M,
    partner: Partner,
    normal_speed: f64,
    slip_speed: f64,
    steps_per_contact: f64,
    friction: f64,
) -> SoftCollision {
    let t_c = model.contact_time(partner.effective_mass(), partner.effective_radius(), normal_speed);
    let mut options = CollisionOptions::new(t_c / steps_per_contact);
    options.friction = friction;
    let velocity = Vec3::new(slip_speed, 0.0, -normal_speed);
    collide(model, &VelocityVerlet, RADIUS, MASS, velocity, Vec3::zeros(), partner.target(), &options)
        .expect("the oblique collision runs")
}

/// Damping ratio `ζ = |ln e|/√(π² + ln² e)` (dimensionless) of a linear spring–dashpot contact
/// with restitution `e` (docs/physics.md §1.1), written out independently of `contact-models`.
pub fn damping_ratio(e: f64) -> f64 {
    let ln_e = e.ln();
    ln_e.abs() / (PI * PI + ln_e * ln_e).sqrt()
}

/// Tensile impulse of a head-on LSD contact with restitution `e`, in units of `m* v_n`
/// (dimensionless): the impulse of the attractive normal force `k_n δ + c_n δ̇ < 0` between its
/// zero at `t*` and separation (docs/physics.md §1.1).
///
/// In units `m* = v_n = ω₀ = 1`, `δ = e^{−ζt} sin(ω_d t)/ω_d` and the force is `−δ̈`, so the
/// impulse after `t*` is `|δ̇(t*)| − e`; `t*` is where `(1 − 2ζ²) sin(ω_d t)/ω_d + 2ζ cos(ω_d t)`
/// vanishes, `ω_d t* = π − atan(2ζω_d/(1 − 2ζ²))`. To leading order it is `2ζ²e`.
pub fn tensile_impulse(e: f64) -> f64 {
    let zeta = damping_ratio(e);
    let omega_d = (1.0 - zeta * zeta).sqrt();
    let phase = PI - (2.0 * zeta * omega_d / (1.0 - 2.0 * zeta * zeta)).atan();
    let rate = (-zeta * phase / omega_d).exp() * (phase.cos() - zeta * phase.sin() / omega_d);
    rate.abs() - e
}

/// Kinetic energy (mass·length²/time²), translational plus rotational, of a collision body; 0
/// for a wall.
pub fn kinetic_energy(body: &CollisionBody) -> f64 {
    if body.is_wall() {
        return 0.0;
    }
    0.5 * body.velocity.norm_squared() / body.inverse_mass
        + 0.5 * body.angular_velocity.norm_squared() / body.inverse_inertia
}

/// Maw's `χ = (κ/2)(1 + 1/K) = 7κ/4` for solid spheres and the LSD stiffness ratio `κ`
/// (docs/physics.md §5.2; the Hertz–Mindlin ratio `2(1 − ν)/(2 − ν)` plays the role of `κ`).
pub fn chi(kappa: f64) -> f64 {
    1.75 * kappa
}

/// `ψ₁` above which an LSD contact with stiffness ratio `κ` and restitution `e` slides
/// throughout: `max(1, 2χ(1 + e) − e)` (docs/physics.md §5.2, item 5).
pub fn gross_sliding_threshold(kappa: f64, e: f64) -> f64 {
    f64::max(1.0, 2.0 * chi(kappa) * (1.0 + e) - e)
}

/// A shaken bed for whole-step tests (threads, wavefront): `count` spheres (d = 1 ± 10 %) on a
/// lattice from z = 0.6 d with layer spacing `layer_spacing` (d) in a `side` × `side` box,
/// Gaussian velocities of spread 1 d/τ, over a base shaken at A = 0.3 d, f = 2.26/τ and, with
/// `lid`, under a lid at 30 d. LSD with k_n = 1e5 mg/d (the base `base_kn`), κ = 3/4, μ = 0.5,
/// Δt = t_c/10 (contacts last ten steps), gravity −1, skin `skin` (d), re-sorted every
/// `sort_every` builds: dense at first, then fluidised.
#[derive(Clone, Copy, Debug)]
pub struct ShakenBed {
    /// Spheres.
    pub count: usize,
    /// Box side (d).
    pub side: f64,
    /// Seed of the lattice's sizes and velocities.
    pub seed: u64,
    /// Lattice spacing between layers (d).
    pub layer_spacing: f64,
    /// Normal stiffness of the base contact (m g/d).
    pub base_kn: f64,
    /// With a fixed lid at 30 d.
    pub lid: bool,
    /// Verlet skin (d).
    pub skin: f64,
    /// Re-sort the particles every this many builds.
    pub sort_every: u64,
}

impl ShakenBed {
    /// The simulation; panics if the set-up is rejected.
    pub fn build(&self) -> Sim {
        self.build_with_ledger(false)
    }

    /// The simulation, keeping the energy ledger if `ledger`; panics if the set-up is
    /// rejected.
    pub fn build_with_ledger(&self, ledger: bool) -> Sim {
        let domain = PeriodicBox::new(self.side, self.side);
        let particles = LatticeBed {
            count: self.count,
            diameter: 1.0,
            polydispersity: 0.1,
            density: 6.0 / PI,
            bottom: 0.6,
            top: 60.0,
            layer_spacing: self.layer_spacing,
            velocity_spread: 1.0,
        }
        .place(&domain, &mut Rng::seed_from(self.seed))
        .expect("the bed fits");
        let parameters = LsdParameters { normal_stiffness: 1.0e5, friction: 0.5, ..LsdParameters::paper() };
        let model = parameters.build().expect("valid");
        let base_model = LsdParameters { normal_stiffness: self.base_kn, ..parameters }.build().expect("valid");
        let base = PlaneWall {
            name: "base".into(),
            height: 0.0,
            facing: WallFacing::Up,
            motion: WallMotion::Sinusoidal { amplitude: 0.3, frequency: 2.26, phase: 0.0 },
            model: base_model,
        };
        let mut walls = vec![base];
        if self.lid {
            walls.push(static_wall("lid", 30.0, WallFacing::Down, model));
        }
        let dt = PI / (1.0e5f64 / 0.5).sqrt() / 10.0;
        let mut sim = Simulation::builder(particles, domain, model)
            .integrator(VelocityVerlet)
            .walls(walls)
            .gravity(Vec3::new(0.0, 0.0, -1.0))
            .skin(self.skin)
            .time_step(dt)
            .spatial_sort_interval(self.sort_every)
            .energy_ledger(ledger)
            .build()
            .expect("valid set-up");
        sim.set_spatial_sort_interval(self.sort_every);
        sim
    }
}
