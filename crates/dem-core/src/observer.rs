//! Contact events of a running simulation, for in-run collision tracking
//! ([`Simulation::run_observed`](crate::Simulation::run_observed)).
//!
//! An observer is a type parameter of the step loop: the loop calls it where a contact begins
//! or ends, and (if it asks) with the force of every contact at every step. With
//! [`NoObserver`], whose [`ContactObserver::ACTIVE`] is `false`, every call is compiled out:
//! [`Simulation::run`](crate::Simulation::run) is `run_observed` with `NoObserver`.
//!
//! A contact *begins* at the first step whose force computation finds the bodies overlapping
//! with a fresh contact history, and *ends* at the first step that finds them apart with a
//! loaded one. Events therefore need a contact law that keeps a history
//! ([`ContactModel::has_history`](dem_contact::ContactModel::has_history)); with one that
//! does not, no events are emitted.
//!
//! **Velocities in events.** Inside a step the engine holds the integrator's intermediate
//! values: half-step velocities for velocity Verlet, the predicted state at the end of the step
//! for Gear. The bodies of an event carry the full-step state that collision analysis wants
//! (docs/physics.md §7.2): for a begin event, the state at the end of the last step *before* the
//! bodies touched; for an end event, the state at the end of the first step *after* they
//! separated. The integrator reconstructs both ([`dem_integrators::Integrator::full_step`]),
//! assuming for an end event that the body felt only gravity in that step (no other contact):
//! exact, up to rounding, for the binary collisions of a dilute bed; a tracker that flags
//! collisions with a third body as non-binary knows which records to trust.

use crate::Vec3;
use crate::boundary::WallState;

/// A particle as an event reports it (full-step state, see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EventBody {
    /// Global id.
    pub id: u64,
    /// Centre position (length).
    pub position: Vec3,
    /// Centre velocity (length/time).
    pub velocity: Vec3,
    /// Angular velocity (1/time).
    pub angular_velocity: Vec3,
    /// Radius (length).
    pub radius: f64,
    /// `1/m` (1/mass).
    pub inverse_mass: f64,
    /// `1/I` (1/(mass length²)).
    pub inverse_inertia: f64,
}

/// The other body of a contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Partner {
    /// A particle (the one with the larger id: pairs are reported smaller id first).
    Particle(EventBody),
    /// Wall number `index` of the simulation, in the given state (height and velocity at the
    /// time of the event's full-step state).
    Wall {
        /// Index among the simulation's walls.
        index: usize,
        /// The wall's state.
        state: WallState,
    },
}

/// A contact beginning or ending.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactEvent {
    /// The step whose force computation saw the change (the contact's first step with
    /// overlap, or its first step without).
    pub step: u64,
    /// The step of the bodies' full-step state: `step − 1` for a begin, `step` for an end.
    pub state_step: u64,
    /// Time of that state (time).
    pub time: f64,
    /// The particle (for a pair, the one with the smaller id).
    pub first: EventBody,
    /// The other body.
    pub second: Partner,
    /// Unit normal from `first` towards `second` at the step that saw the change.
    pub normal: Vec3,
}

/// Identity of the other body of a contact, for force samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
pub enum PartnerId {
    /// A particle, by global id.
    Particle(u64),
    /// A wall, by index.
    Wall(usize),
}

/// The force of one contact at one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceEvent {
    /// Step.
    pub step: u64,
    /// Id of the particle (the smaller id of a pair).
    pub first: u64,
    /// The other body.
    pub second: PartnerId,
    /// Overlap (length).
    pub overlap: f64,
    /// Normal force `F_n` (force), positive when repulsive.
    pub normal_force: f64,
    /// `|F_t|` (force).
    pub tangential_force: f64,
    /// Whether the Coulomb limit was reached (the contact slides).
    pub sliding: bool,
    /// Unit normal from the particle `first` towards the other body.
    pub normal: Vec3,
    /// Total force of this contact on `first` (force); the other body gets minus it.
    pub force_on_first: Vec3,
    /// For a pair, the branch vector from `first`'s centre to the other's (minimum image,
    /// length); for a wall, from `first`'s centre to the contact point.
    pub branch: Vec3,
    /// Height of the contact point (length): on the line of centres at the lever arm from
    /// `first`'s centre.
    pub contact_point_z: f64,
    /// Height of `first`'s centre (length).
    pub first_z: f64,
}

/// Receives contact events from the step loop.
pub trait ContactObserver {
    /// `false` compiles every call out of the loop.
    const ACTIVE: bool = true;
    /// Whether [`ContactObserver::contact_force`] is wanted (a call per contact per step).
    fn wants_forces(&self) -> bool {
        false
    }
    /// A contact began.
    fn contact_begin(&mut self, event: &ContactEvent);
    /// A contact ended.
    fn contact_end(&mut self, event: &ContactEvent);
    /// The force of a contact in progress (only if [`ContactObserver::wants_forces`]), called
    /// after its begin event and before its end event.
    fn contact_force(&mut self, _event: &ForceEvent) {}
}

/// Two observers listening together (for example a collision tracker and a profile sampler).
impl<A: ContactObserver, B: ContactObserver> ContactObserver for (A, B) {
    const ACTIVE: bool = A::ACTIVE || B::ACTIVE;
    fn wants_forces(&self) -> bool {
        self.0.wants_forces() || self.1.wants_forces()
    }
    fn contact_begin(&mut self, event: &ContactEvent) {
        self.0.contact_begin(event);
        self.1.contact_begin(event);
    }
    fn contact_end(&mut self, event: &ContactEvent) {
        self.0.contact_end(event);
        self.1.contact_end(event);
    }
    fn contact_force(&mut self, event: &ForceEvent) {
        if self.0.wants_forces() {
            self.0.contact_force(event);
        }
        if self.1.wants_forces() {
            self.1.contact_force(event);
        }
    }
}

/// Forwards to the observer behind a mutable reference.
impl<O: ContactObserver> ContactObserver for &mut O {
    const ACTIVE: bool = O::ACTIVE;
    fn wants_forces(&self) -> bool {
        (**self).wants_forces()
    }
    fn contact_begin(&mut self, event: &ContactEvent) {
        (**self).contact_begin(event);
    }
    fn contact_end(&mut self, event: &ContactEvent) {
        (**self).contact_end(event);
    }
    fn contact_force(&mut self, event: &ForceEvent) {
        (**self).contact_force(event);
    }
}

/// The observer that listens to nothing; the loop it is given to carries no observer code.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoObserver;

impl ContactObserver for NoObserver {
    const ACTIVE: bool = false;
    #[inline(always)]
    fn contact_begin(&mut self, _event: &ContactEvent) {}
    #[inline(always)]
    fn contact_end(&mut self, _event: &ContactEvent) {}
}

/// Full-step state of a body from the state the engine holds inside step `n` (module docs),
/// reconstructed by the integrator ([`dem_integrators::Integrator::full_step`]): `before = true`
/// gives the end of step `n − 1`, `false` the end of step `n` assuming only gravity acted.
/// For velocity Verlet (half-step velocities held) that is `(x − v Δt, v − g Δt/2)` and
/// `(x, v + g Δt/2)`; for Gear (predicted values held) the predictor run back by `Δt`, and
/// the corrector for the force `m g`.
#[inline]
pub(crate) fn full_step_body<I: dem_integrators::Integrator>(
    integrator: &I,
    p: &crate::Particle,
    state: &I::BodyState,
    gravity: &Vec3,
    dt: f64,
    before: bool,
) -> EventBody {
    let held = dem_integrators::Kinematics {
        position: p.position,
        velocity: p.velocity,
        angular_velocity: p.angular_velocity,
    };
    let end = if before { dem_integrators::StepEnd::Previous } else { dem_integrators::StepEnd::Current };
    let full = integrator.full_step(&held, state, gravity, dt, end);
    EventBody {
        id: p.id,
        position: full.position,
        velocity: full.velocity,
        angular_velocity: full.angular_velocity,
        radius: p.radius,
        inverse_mass: p.inverse_mass,
        inverse_inertia: p.inverse_inertia,
    }
}
