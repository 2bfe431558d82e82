//! A hard-sphere collision operator as a contact law of the time-driven engine (issue 18):
//! [`ImpulseLaw`] applies, in the step a collision begins, the force whose impulse over that
//! step is the operator's impulse, and nothing while the bodies separate.
//!
//! # What the engine does with one force (velocity Verlet)
//!
//! `dem-core` integrates with velocity Verlet (`dem_integrators::VelocityVerlet`, kick–drift–
//! kick). Step `n` of size `Δt`, for a body of mass `m` and inertia `I`:
//!
//! 1. `u = v⁽ⁿ⁻¹⁾ + (Δt/2m) F⁽ⁿ⁻¹⁾`, `x⁽ⁿ⁾ = x⁽ⁿ⁻¹⁾ + Δt u` (the opening half kick, the drift);
//! 2. the contact laws are evaluated at `x⁽ⁿ⁾` with the half-step velocity `u = v⁽ⁿ⁻¹ᐟ²⁾`
//!    (spins likewise: `ω⁽ⁿ⁻¹ᐟ²⁾`); this is what a [`ContactState`] carries, in the engine's
//!    force loops and in the binary-collision driver `dem_core::collision::collide` alike;
//! 3. `v⁽ⁿ⁾ = u + (Δt/2m) F⁽ⁿ⁾` (the closing half kick);
//!
//! and the opening half kick of step `n + 1` adds `(Δt/2m) F⁽ⁿ⁾` again. So the force evaluated
//! once in step `n` changes the velocity the laws see at their next evaluation by exactly
//!
//! `v⁽ⁿ⁺¹ᐟ²⁾ − v⁽ⁿ⁻¹ᐟ²⁾ = (Δt/m) F⁽ⁿ⁾` (plus the other forces of the step),
//!
//! and the spin by `(Δt/I) T⁽ⁿ⁾`: a force evaluated once acts for one full step. Hence the
//! law returns `F = J/Δt` (normal and tangential parts), with `J` the operator's impulse on
//! body i computed from the velocities `u` it is given; with the lever arms `l = R` (see
//! below) the torques are `R n̂ × J_t/Δt`, and
//!
//! `v_i⁽ⁿ⁺¹ᐟ²⁾ = u_i + J/m_i`, `v_j⁽ⁿ⁺¹ᐟ²⁾ = u_j − J/m_j`,
//! `ω_i⁽ⁿ⁺¹ᐟ²⁾ = ω_i + (R_i/I_i) n̂ × J`, `ω_j⁽ⁿ⁺¹ᐟ²⁾ = ω_j + (R_j/I_j) n̂ × J`,
//!
//! which is the operator's update (`crate::walton`, "Derivation of the update") applied to
//! `u`, exact to rounding. No other velocity is needed for exactness: the operator acts on
//! the velocities the law is given. In a gravity-free binary collision nothing acts before the
//! contact, `F⁽ⁿ⁻¹⁾ = 0`, so `u` is the flight velocity itself and the bodies leave with the
//! operator's post-collision velocities (from `v⁽ⁿ⁺¹ᐟ²⁾` on; the driver reports them after the
//! first step apart). Two consequences of the half kicks:
//!
//! * the full-step velocity at the end of the impact step, `v⁽ⁿ⁾ = u + J/(2m)`, carries half the
//!   impulse: anything that reads full-step states at that instant (energy rows, contact
//!   observers) sees a collision half done, for one step;
//! * with other forces (gravity `g`, other contacts) the operator acts on the half-step `u`,
//!   not on the full-step `v⁽ⁿ⁾` (which would need those forces, and the impulse itself: no
//!   single contact law knows them). Under uniform gravity a pair's relative velocity is the
//!   same at both instants; against a wall it differs by up to `|g|Δt/2`, an `O(Δt)` error in
//!   the pre-collision velocity, as in the event-driven engine's choice of collision instant.
//!
//! The geometry is that of `x⁽ⁿ⁾`, the end of the step in which the bodies touched: they have
//! interpenetrated by up to `|g_n|Δt`, and a pair's normal is tilted from the normal at the
//! instant of touching by up to about `|g_t|Δt/(R_i + R_j)` (a plane wall's normal is exact).
//! The law is exact for the normal it is given; the tilt is an `O(Δt)` property of the
//! time-driven geometry.
//!
//! Gear's predictor–corrector (`dem_integrators::Gear`) does not apply a force evaluated once
//! as `(Δt/m) F`: with it this law is not exact (use velocity Verlet).
//!
//! # The bodies given to the operator
//!
//! A [`ContactState`] holds `m*`, the radii, the normal, `v_n = (u_i − u_j)·n̂` and the slip
//! `g_t = v_t + (l_i ω_i + l_j ω_j) × n̂` with lever arms `l = R` (this law's
//! [`ContactModel::lever_arm`] and [`ContactModel::wall_lever_arm`]), i.e. the operator's
//! contact-point velocity `g = v_n n̂ + g_t` (`crate::collision`). It does not hold the two
//! masses. For solid spheres (`I = K m R²`, `K = 2/5`, which the engine's particles are) only
//! `m*` matters: `R²/I = 1/(K m)`, so
//!
//! `1/m_t = 1/m* + R_i²/I_i + R_j²/I_j = (1/m*)(1 + 1/K) = (7/2)/m*`,
//!
//! pair or wall (a wall adds nothing), and Walton's impulse
//! `J = −m*(1 + e_n) g_n − m_t(1 + β) g_t` (and the fitted operator's, the same form) depends
//! on `m*`, `m_t` and `g` only. The law therefore builds body i as a solid sphere of radius
//! `R_i` and mass `2m*` (pair) or `m*` (wall) at rest, and body j as a solid sphere of radius
//! `R_j` and mass `2m*` moving with `−g` (pair: `1/m* = 1/(2m*) + 1/(2m*)`), or as
//! [`CollisionBody::wall`] moving with `−g`; the operator's `g` is then the contact's, and the
//! impulse is read from body i's velocity change, which starts from zero:
//! `J = m_i v_i′` (no cancellation). An operator whose rule depends on the bodies' individual
//! masses, on inertias other than solid spheres', or on absolute velocities, gets the relative
//! data only.
//!
//! # When is an impulse applied
//!
//! At every evaluation (with `Δt > 0`) at which the bodies approach, `v_n > 0`. In a binary
//! collision that is the first step of the contact only: after the impulse the bodies
//! separate (`v_n = −e_n v_n,before < 0` for Walton), and the law returns zero until they are
//! apart, when the engine resets the history. A contact still overlapping that approaches
//! again gets a new impulse: a particle resting on another or on a wall under gravity would
//! otherwise sink into it, since nothing else pushes back (the event-driven engine's
//! repeated collisions of a resting contact, one per step here). The history counts the
//! impulses ([`ImpulseHistory::impulses`]).
//!
//! # Limits
//!
//! * Exact for a binary collision (to rounding, velocity Verlet, gravity-free; see above for
//!   gravity).
//! * Approximate when a particle begins several contacts in the same step: each impulse is
//!   computed from the same half-step velocities, independently, as for simultaneous but
//!   independent binary collisions. Momentum is conserved (each impulse acts on both bodies of
//!   its pair); the energy is not bounded by the binary result: a particle of mass `m`
//!   receiving impulses `J_a`, `J_b` gains the cross term `J_a·J_b/m` in addition, positive
//!   when their directions make an acute angle. A pair still approaching at the next step is
//!   struck again (see above), so the overlap cannot grow without bound. Contacts beginning in
//!   later steps see the earlier impulses in full (`v⁽ⁿ⁺¹ᐟ²⁾` includes them): sequential
//!   collisions one or more steps apart are resolved one by one, as binary collisions.
//! * Set-up and `Simulation::refresh` evaluate with `Δt = 0`: the law returns zero there (an
//!   impulse has no finite force in zero time). A refresh in the step after an impulse
//!   therefore drops the impulse's second half kick.
//! * [`ContactModel::contact_time`] is [`ImpulseLaw::contact_time`], a number the user sets:
//!   the collision itself is instantaneous, and the field is only the duration that the
//!   engine's time step `Δt = t_c/N` divides (for an operator fitted to a soft law, e.g. the
//!   soft law's contact time). A binary collision's result does not depend on it.
//!
//! ```
//! use dem_contact::{ContactModel, ContactState, ImpulseLaw, Vec3, WaltonOperator};
//!
//! // A unit sphere (m* = 1) hits a wall below it: v_n = 2, slip 1 along x, e_n = 0.9,
//! // β₀ = 0.4, μ = 0.5: (1 + β₀)·1 ≤ μ(1 + e_n)(7/2)·2, so it sticks.
//! let law = ImpulseLaw::new(WaltonOperator::new(0.9, 0.4, 0.5).unwrap(), 1e-4).unwrap();
//! let mut contact = ContactState::head_on(1e-6, 1.0, 0.5, 1e-5);
//! contact.normal_velocity = 2.0;
//! contact.slip_velocity = Vec3::new(1.0, 0.0, 0.0);
//! contact.radius_i = 0.5;
//! contact.radius_j = f64::INFINITY;
//! contact.partner = dem_contact::ContactPartner::Wall(0);
//! let mut history = Default::default();
//! let f = law.force(&contact, &mut history);
//! // J_n = m*(1 + e_n) v_n = 3.8, J_t = −m_t(1 + β₀) g_t with m_t = m*/(7/2).
//! assert!((f.normal * contact.dt - 3.8).abs() < 1e-12);
//! assert!((f.tangential.x * contact.dt + 1.4 / 3.5).abs() < 1e-12);
//! assert!(!f.sliding && history.impulses == 1);
//! // The next step sees the bodies separating: no second impulse.
//! contact.normal_velocity = -1.8;
//! assert_eq!(law.force(&contact, &mut history).normal, 0.0);
//! ```

use crate::collision::{CollisionBody, CollisionOperator};
use crate::{ContactForce, ContactModel, ContactPartner, ContactState, ParameterError, Vec3, check};
use serde::{Deserialize, Serialize};

/// A [`CollisionOperator`] (Walton's, a fitted one, a user's) as a time-driven contact law:
/// the operator's impulse `J` applied as the force `J/Δt` in the step the bodies approach, zero
/// while they separate (module documentation for the derivation and the limits).
///
/// The lever arms are the undeformed radii `R` for pairs and walls, as the operator's
/// contact point `±R n̂`, so that the torque's impulse `R n̂ × J_t` is the operator's.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImpulseLaw<O> {
    /// The collision rule (for example [`crate::WaltonOperator`]).
    pub operator: O,
    /// What [`ContactModel::contact_time`] returns (time, > 0): the duration the time step
    /// `Δt = t_c/N` divides. The collision is instantaneous; this only sets the resolution.
    pub contact_time: f64,
}

/// Per-contact record of an [`ImpulseLaw`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ImpulseHistory {
    /// Set at the first evaluation of the contact in a step (`Δt > 0`): the engine sees the
    /// contact as begun, whether or not it was struck.
    pub touching: bool,
    /// Impulses applied during this contact (1 for a binary collision; more for a contact
    /// that approached again while still overlapping).
    pub impulses: u32,
}

impl<O> ImpulseLaw<O> {
    /// The law of `operator` with contact time `contact_time` (time, finite, > 0; see
    /// [`ImpulseLaw::contact_time`]).
    pub fn new(operator: O, contact_time: f64) -> Result<Self, ParameterError> {
        check("contact_time", contact_time, contact_time > 0.0, "a finite contact time > 0")?;
        Ok(Self { operator, contact_time })
    }
}

impl<O: CollisionOperator> ImpulseLaw<O> {
    /// The operator's impulse on body i (mass·length/time) for the contact `contact`, and
    /// whether it stuck; `None` when the bodies do not approach (`v_n ≤ 0`, or not a number).
    /// The bodies are built as the module documentation says (only `m*`, the radii and the
    /// contact-point velocity matter for solid spheres).
    pub fn impulse(&self, contact: &ContactState) -> Option<(Vec3, bool)> {
        let approaching = contact.normal_velocity > 0.0;
        if !approaching {
            return None;
        }
        let n = contact.normal;
        let m = contact.effective_mass;
        // g = v_n n̂ + g_t, the contact-point velocity of i relative to j (crate::collision).
        let g = contact.normal_velocity * n + contact.slip_velocity;
        let (first_mass, second) = match contact.partner {
            ContactPartner::Wall(_) => (m, CollisionBody::wall(-g)),
            ContactPartner::Particle(_) => {
                (2.0 * m, CollisionBody::solid_sphere(contact.radius_j, 2.0 * m, -g, Vec3::zeros()))
            }
        };
        let first = CollisionBody::solid_sphere(contact.radius_i, first_mass, Vec3::zeros(), Vec3::zeros());
        let outcome = self.operator.collide(&first, &second, &n);
        Some((first_mass * outcome.first.velocity, outcome.sticking))
    }
}

impl<O> ContactModel for ImpulseLaw<O>
where
    O: CollisionOperator + Clone + std::fmt::Debug + Send + Sync,
{
    type History = ImpulseHistory;

    /// `J/Δt` in a step where the bodies approach (`J` from [`ImpulseLaw::impulse`]: on i,
    /// normal part `−F_n n̂`, the rest tangential; `sliding` when the operator did not stick),
    /// zero otherwise and always for `Δt = 0` (set-up, refresh).
    fn force(&self, contact: &ContactState, history: &mut ImpulseHistory) -> ContactForce {
        let dt = contact.dt;
        if dt <= 0.0 {
            return ContactForce::normal_only(0.0);
        }
        history.touching = true;
        match self.impulse(contact) {
            Some((j, sticking)) => {
                history.impulses = history.impulses.saturating_add(1);
                let j_n = j.dot(&contact.normal);
                let j_t = j - j_n * contact.normal;
                // The force on i is −F_n n̂ + F_t, so F_n = −J·n̂/Δt (positive: repulsive).
                ContactForce::new(-j_n / dt, j_t / dt, !sticking)
            }
            None => ContactForce::normal_only(0.0),
        }
    }

    /// [`ImpulseLaw::contact_time`], whatever the masses, radii and speed.
    fn contact_time(&self, _effective_mass: f64, _effective_radius: f64, _impact_speed: f64) -> f64 {
        self.contact_time
    }

    /// `R`: the operator's contact point is at `R n̂` from the centre, whatever the overlap.
    #[inline]
    fn lever_arm(&self, radius: f64, _normal_overlap: f64) -> f64 {
        radius
    }

    /// `R`, as for pairs.
    #[inline]
    fn wall_lever_arm(&self, radius: f64, _normal_overlap: f64) -> f64 {
        radius
    }

    #[inline]
    fn history_loaded(&self, history: &ImpulseHistory) -> bool {
        history.touching
    }
}
