//! The isolated binary collision of a soft contact law: a moving sphere hits a sphere or a
//! wall, integrated with a given integrator ([`VelocityVerlet`](dem_integrators::VelocityVerlet)
//! or [`Gear`](dem_integrators::Gear)) and the project's contact kinematics until separation.
//!
//! Geometry: the target (sphere centre or wall plane) is at the origin and the moving sphere
//! starts above it, offset upstream by its tangential travel during the approach, so that
//! when they touch the contact normal from the moving sphere to the target is exactly `−z`
//! (the target's normal to the moving sphere is `+z`). The initial gap is
//! `gap_fraction × v_n Δt` (default 0.5: contact begins half-way through a step). Gravity is
//! off. The post-collision state is taken after the first step that ends with the bodies
//! apart. The contact time is measured between the linearly interpolated zero crossings of the
//! overlap, not by counting steps (docs/physics.md §5.3).
//!
//! ```
//! use dem_contact::{LsdParameters, NormalDamping};
//! use dem_core::collision::{collide, CollisionOptions, Target};
//! use dem_core::Vec3;
//! use dem_integrators::VelocityVerlet;
//!
//! let mut p = LsdParameters::paper();
//! p.normal_damping = NormalDamping::Restitution(0.95);
//! let model = p.build().unwrap();
//! let t_c = dem_contact::ContactModel::contact_time(&model, 1.0, 0.5, 0.0); // sphere–wall
//! let options = CollisionOptions::new(t_c / 200.0);
//! let c = collide(&model, &VelocityVerlet, 0.5, 1.0, Vec3::new(0.0, 0.0, -0.01), Vec3::zeros(), Target::Wall, &options).unwrap();
//! let q = c.quantities(0.75, 0.5, 0.95);
//! assert!((q.e_n_measured - 0.95).abs() < 2e-3);
//! assert!((c.contact_time / t_c - 1.0).abs() < 5e-3);
//! ```

use crate::Vec3;
use crate::boundary::Touch;
use crate::contact::{pair_contact, pair_loads, wall_contact, wall_loads};
use crate::particle::Particle;
use dem_contact::regime::{self, Regime};
use dem_contact::{CollisionBody, CollisionQuantities, ContactModel};
use dem_integrators::Integrator;

/// What the moving sphere hits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Target {
    /// A solid sphere of this radius (length) and mass (mass), with its own initial velocity
    /// (length/time) and angular velocity (1/time).
    Sphere {
        /// Radius (length).
        radius: f64,
        /// Mass (mass).
        mass: f64,
        /// Initial velocity (length/time).
        velocity: Vec3,
        /// Initial angular velocity (1/time).
        angular_velocity: Vec3,
    },
    /// A static plane wall.
    Wall,
}

impl Target {
    /// A sphere at rest.
    pub fn sphere_at_rest(radius: f64, mass: f64) -> Self {
        Target::Sphere { radius, mass, velocity: Vec3::zeros(), angular_velocity: Vec3::zeros() }
    }
}

/// Options of [`collide`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CollisionOptions {
    /// Time step (time).
    pub dt: f64,
    /// Initial gap as a fraction of `v_n Δt` (0.5: contact starts half-way through a step).
    pub gap_fraction: f64,
    /// Record the force history (needed for the regime).
    pub record_history: bool,
    /// Friction coefficient, used only to report `μ|f_n|` in the history.
    pub friction: f64,
    /// Give up after this many steps (a contact that never ends).
    pub max_steps: u64,
}

impl CollisionOptions {
    /// Defaults with time step `dt`: gap fraction 0.5, history recorded, no step limit beyond
    /// ten million.
    pub fn new(dt: f64) -> Self {
        Self { dt, gap_fraction: 0.5, record_history: true, friction: 0.0, max_steps: 10_000_000 }
    }
}

/// One step of a collision's force history.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceSample {
    /// Time since the start of the integration (time).
    pub time: f64,
    /// Overlap (length).
    pub overlap: f64,
    /// Normal force, positive repulsive (force).
    pub normal_force: f64,
    /// Tangential force on the moving sphere projected on minus the pre-collision slip
    /// direction (force; positive while it opposes the initial slip).
    pub tangential_force: f64,
    /// `μ|f_n|` with the friction of [`CollisionOptions::friction`] (force).
    pub friction_limit: f64,
    /// Whether the law reported sliding on this step.
    pub sliding: bool,
}

/// Why a collision could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CollisionError {
    /// The bodies do not approach.
    #[error("the bodies do not approach (normal approach speed {0} <= 0)")]
    NotApproaching(f64),
    /// A parameter is out of range.
    #[error("{name} = {value} is out of range: {allowed}")]
    OutOfRange {
        /// Parameter.
        name: &'static str,
        /// Value.
        value: f64,
        /// Allowed.
        allowed: &'static str,
    },
    /// The contact did not end.
    #[error("the contact did not end within {0} steps")]
    NoSeparation(u64),
}

/// The result of a soft collision.
#[derive(Clone, Debug, PartialEq)]
pub struct SoftCollision {
    /// Moving sphere and target just before contact.
    pub before: (CollisionBody, CollisionBody),
    /// Moving sphere and target after separation.
    pub after: (CollisionBody, CollisionBody),
    /// Unit normal from the moving sphere to the target at the instant they touch (`−z` by
    /// construction); the quantities are measured along it before and after.
    pub normal: Vec3,
    /// Contact duration from interpolated zero crossings of the overlap (time).
    pub contact_time: f64,
    /// Time step used (time).
    pub dt: f64,
    /// Steps with overlap.
    pub contact_steps: usize,
    /// Force history (empty unless recorded).
    pub history: Vec<ForceSample>,
}

impl SoftCollision {
    /// The paper's quantities for stiffness ratio `kappa`, friction `mu` and nominal
    /// restitution `restitution` (docs/physics.md §7.1).
    pub fn quantities(&self, kappa: f64, mu: f64, restitution: f64) -> CollisionQuantities {
        CollisionQuantities::measure(
            (&self.before.0, &self.before.1),
            (&self.after.0, &self.after.1),
            &self.normal,
            kappa,
            mu,
            restitution,
        )
    }

    /// The regime from the recorded history (docs/physics.md §5.3; [`regime::classify`]) with
    /// phases of at most `min_phase_fraction` of the contact time merged.
    pub fn regime(&self, min_phase_fraction: f64) -> Regime {
        regime::classify(
            self.history.iter().map(|s| (s.normal_force, s.sliding)),
            self.dt,
            self.contact_time,
            min_phase_fraction,
        )
    }
}

fn body_of(p: &Particle) -> CollisionBody {
    CollisionBody {
        velocity: p.velocity,
        angular_velocity: p.angular_velocity,
        radius: p.radius,
        inverse_mass: p.inverse_mass,
        inverse_inertia: p.inverse_inertia,
    }
}

/// Collides a solid sphere of radius `radius` (length) and mass `mass` (mass), moving with
/// `velocity` (length/time) and spinning with `angular_velocity` (1/time), with `target`,
/// using contact law `model` and integrator `integrator`. The normal approach speed is
/// `−velocity_z` relative to the target.
#[allow(clippy::too_many_arguments)]
pub fn collide<M: ContactModel, I: Integrator>(
    model: &M,
    integrator: &I,
    radius: f64,
    mass: f64,
    velocity: Vec3,
    angular_velocity: Vec3,
    target: Target,
    options: &CollisionOptions,
) -> Result<SoftCollision, CollisionError> {
    let dt = options.dt;
    let positive = |name, value: f64| {
        if value > 0.0 && value.is_finite() {
            Ok(())
        } else {
            Err(CollisionError::OutOfRange { name, value, allowed: "a finite value > 0" })
        }
    };
    positive("dt", dt)?;
    positive("radius", radius)?;
    positive("mass", mass)?;
    if !(options.gap_fraction >= 0.0 && options.gap_fraction.is_finite()) {
        return Err(CollisionError::OutOfRange {
            name: "gap_fraction",
            value: options.gap_fraction,
            allowed: "a finite value >= 0",
        });
    }
    let normal = Vec3::new(0.0, 0.0, -1.0);
    let (target_radius, target_velocity) = match target {
        Target::Sphere { radius, mass, velocity, .. } => {
            positive("target radius", radius)?;
            positive("target mass", mass)?;
            (radius, velocity)
        }
        Target::Wall => (0.0, Vec3::zeros()),
    };
    let approach = (velocity - target_velocity).dot(&normal);
    if approach.is_nan() || approach <= 0.0 {
        return Err(CollisionError::NotApproaching(approach));
    }
    let gap = options.gap_fraction * approach * dt;
    // Start upstream by the tangential travel during the approach, so that the line of
    // centres is exactly the normal −z when the spheres touch (no forces act before then).
    let relative = velocity - target_velocity;
    let tangential_travel = (relative - relative.dot(&normal) * normal) * (gap / approach);
    let start = Vec3::new(0.0, 0.0, radius + target_radius + gap) - tangential_travel;
    let mut moving = Particle::solid_sphere(0, start, velocity, radius, mass);
    moving.angular_velocity = angular_velocity;
    let mut partner = match target {
        Target::Sphere { radius, mass, velocity, angular_velocity } => {
            let mut p = Particle::solid_sphere(1, Vec3::zeros(), velocity, radius, mass);
            p.angular_velocity = angular_velocity;
            Some(p)
        }
        Target::Wall => None,
    };
    // The wall: the plane z = 0 with the particles above, at rest.
    let wall_velocity = Vec3::zeros();
    let before = (body_of(&moving), partner.as_ref().map_or(CollisionBody::wall(Vec3::zeros()), body_of));
    let slip_before = {
        let g = dem_contact::collision::contact_velocity(&before.0, &before.1, &normal);
        g - g.dot(&normal) * normal
    };
    let slip_direction = if slip_before.norm() > 0.0 { slip_before / slip_before.norm() } else { Vec3::zeros() };

    // The integrator's per-body states, set from the initial loads (none: the bodies start
    // apart).
    let mut moving_state = I::BodyState::default();
    let mut partner_state = I::BodyState::default();
    integrator.initialise(&moving.body(), &mut moving_state);
    if let Some(p) = partner.as_mut() {
        integrator.initialise(&p.body(), &mut partner_state);
    }
    let mut history = M::History::default();
    let mut samples = Vec::new();
    let mut previous_overlap = -gap;
    let mut entry_time = None;
    let mut contact_steps = 0usize;
    for step in 0..options.max_steps {
        integrator.pre_force(&mut moving.body(), &mut moving_state, dt);
        if let Some(p) = partner.as_mut() {
            integrator.pre_force(&mut p.body(), &mut partner_state, dt);
        }
        let time = (step + 1) as f64 * dt;
        moving.force = Vec3::zeros();
        moving.torque = Vec3::zeros();
        let overlap = match partner.as_mut() {
            Some(p) => {
                p.force = Vec3::zeros();
                p.torque = Vec3::zeros();
                let separation = p.position - moving.position;
                match pair_contact(model, &moving, p, &separation, dt) {
                    Some(contact) => {
                        let f = model.force(&contact.state, &mut history);
                        let loads = pair_loads(&contact, &f);
                        moving.force += loads.force_on_i;
                        moving.torque += loads.torque_on_i;
                        p.force -= loads.force_on_i;
                        p.torque += loads.torque_on_j;
                        record(&mut samples, options, time, &contact.state, &f, &slip_direction);
                        contact.state.normal_overlap
                    }
                    None => moving.radius + p.radius - separation.norm(),
                }
            }
            None => match (moving.radius - moving.position.z > 0.0).then_some(moving.radius - moving.position.z) {
                Some(overlap) => {
                    let touch = Touch { normal: Vec3::new(0.0, 0.0, -1.0), overlap };
                    let contact = wall_contact(model, &moving, 0, &touch, &wall_velocity, dt);
                    let f = model.force(&contact.state, &mut history);
                    let (force, torque) = wall_loads(&contact, &f);
                    moving.force += force;
                    moving.torque += torque;
                    record(&mut samples, options, time, &contact.state, &f, &slip_direction);
                    contact.state.normal_overlap
                }
                None => moving.radius - moving.position.z,
            },
        };
        integrator.post_force(&mut moving.body(), &mut moving_state, dt);
        if let Some(p) = partner.as_mut() {
            integrator.post_force(&mut p.body(), &mut partner_state, dt);
        }
        if overlap > 0.0 {
            if entry_time.is_none() {
                entry_time = Some(time - dt * overlap / (overlap - previous_overlap));
            }
            contact_steps += 1;
        } else if let Some(t_in) = entry_time {
            let t_out = time - dt + dt * previous_overlap / (previous_overlap - overlap);
            let after = (body_of(&moving), partner.as_ref().map_or(CollisionBody::wall(Vec3::zeros()), body_of));
            return Ok(SoftCollision {
                before,
                after,
                normal,
                contact_time: t_out - t_in,
                dt,
                contact_steps,
                history: samples,
            });
        }
        previous_overlap = overlap;
    }
    Err(CollisionError::NoSeparation(options.max_steps))
}

fn record(
    samples: &mut Vec<ForceSample>,
    options: &CollisionOptions,
    time: f64,
    state: &dem_contact::ContactState,
    force: &dem_contact::ContactForce,
    slip_direction: &Vec3,
) {
    if !options.record_history {
        return;
    }
    let tangential_force = if slip_direction.norm_squared() > 0.0 {
        -force.tangential.dot(slip_direction)
    } else {
        force.tangential.norm()
    };
    samples.push(ForceSample {
        time,
        overlap: state.normal_overlap,
        normal_force: force.normal,
        tangential_force,
        friction_limit: options.friction * force.normal.abs(),
        sliding: force.sliding,
    });
}

/// Bisects for the value of a parameter (for example ψ₁) where `is_above` switches from false
/// to true, between `low` (false) and `high` (true), to within `tolerance`. `evaluate` runs a
/// collision at the parameter and returns its regime. Returns the midpoint of the final
/// bracket.
pub fn bisect_transition<E>(
    mut low: f64,
    mut high: f64,
    tolerance: f64,
    mut evaluate: impl FnMut(f64) -> Result<Regime, E>,
    is_above: impl Fn(Regime) -> bool,
) -> Result<f64, E> {
    while high - low > tolerance {
        let mid = 0.5 * (low + high);
        if is_above(evaluate(mid)?) {
            high = mid;
        } else {
            low = mid;
        }
    }
    Ok(0.5 * (low + high))
}
