//! Contact force laws for soft-sphere discrete-element simulation.
//!
//! A contact law is a pure function of the contact's geometry, its kinematics and a small
//! per-contact history record: it knows nothing of neighbour lists, particles or files. The
//! engine (`dem-core`) builds a [`ContactState`] for every touching pair and for every
//! particle touching a wall (the wall being an infinite-mass body), calls
//! [`ContactModel::force`], and applies the returned [`ContactForce`] to both bodies.
//!
//! # Conventions
//!
//! * Body `i` is the first body of the pair; for a wall contact it is the particle.
//! * The unit normal `n̂` points **from i to j** (from the particle towards the wall).
//! * The normal overlap is `δ = R_i + R_j − |x_j − x_i|` (positive in contact).
//! * The overlap rate is `dδ/dt = (v_i − v_j)·n̂`, positive while the bodies approach.
//! * The slip velocity is the velocity of i's contact point relative to j's, tangential part
//!   only: `v_s = v_t + (l_i ω_i + l_j ω_j) × n̂`, with `l` the lever arms of
//!   [`ContactModel::lever_arm`] (of [`ContactModel::wall_lever_arm`] against a wall).
//! * The force on `i` is `F_i = −F_n n̂ + F_t`; the force on `j` is `−F_i`.
//! * The torque on `i` is `l_i n̂ × F_t + C` and on `j` it is `l_j n̂ × F_t − C`, with `C` the
//!   [`ContactForce::couple`]: a pure couple (zero net force), so a pair conserves angular
//!   momentum whatever the couple. A wall receives no torque. Rolling and twisting resistance
//!   are couples (see [`rolling`]).
//! * The relative spin is `ω_i − ω_j` ([`ContactState::relative_spin`]); walls do not spin.
//!
//! Units are whatever the caller uses consistently; the project's default is reduced units
//! with particle diameter `d = 1`, particle mass `m = 1` and gravity `g = 1`, so stiffness is
//! in `m g / d`, damping in `m √(g/d)` and time in `√(d/g)`.
//!
//! # Implementing a model
//!
//! ```
//! use dem_contact::{ContactForce, ContactModel, ContactState, Vec3};
//!
//! /// A frictionless linear spring, F_n = k δ, with a viscous resistance to relative rolling,
//! /// C = −γ ω_r (ω_r: the relative spin less its twisting part). No history, so no serde.
//! #[derive(Clone, Debug)]
//! struct SpringWithRollingDrag { stiffness: f64, rolling_drag: f64 }
//!
//! impl ContactModel for SpringWithRollingDrag {
//!     type History = ();
//!     fn force(&self, contact: &ContactState, _history: &mut ()) -> ContactForce {
//!         let n = contact.normal;
//!         let rolling = contact.relative_spin - contact.relative_spin.dot(&n) * n;
//!         ContactForce::normal_only(self.stiffness * contact.normal_overlap)
//!             .with_couple(-self.rolling_drag * rolling)
//!     }
//!     fn contact_time(&self, effective_mass: f64, _radius: f64, _speed: f64) -> f64 {
//!         std::f64::consts::PI * (effective_mass / self.stiffness).sqrt()
//!     }
//! }
//!
//! let model = SpringWithRollingDrag { stiffness: 1.0e8, rolling_drag: 0.1 };
//! let mut contact = ContactState::head_on(1.0e-4, 0.5, 0.5, 1.0e-5);
//! contact.relative_spin = Vec3::new(2.0, 0.0, 3.0); // 3.0 about n̂ = z is twisting
//! let f = model.force(&contact, &mut ());
//! assert!((f.normal - 1.0e4).abs() < 1e-9);
//! assert_eq!(f.couple, Vec3::new(-0.2, 0.0, 0.0));
//! ```

pub mod collision;
pub mod composite;
pub mod damping;
pub mod fitted;
pub mod hertz;
pub mod impulse;
pub mod lsd;
pub mod normal;
pub mod regime;
pub mod rolling;
pub mod tangential;
pub mod wall_law;
pub mod walton;

pub use collision::{CollisionBody, CollisionOperator, CollisionOutcome, CollisionQuantities};
pub use composite::Composite;
pub use damping::NormalDamping;
pub use fitted::{FittedCurves, FittedOperator, FittedTableError, FittedTables, MonotoneCubic, RestitutionTable};
pub use hertz::{ElasticMaterial, ElasticModuli, HertzMindlin, HertzMindlinParameters, HertzNormal, MindlinTangential};
pub use impulse::{ImpulseHistory, ImpulseLaw};
pub use lsd::{LinearSpringDashpot, LsdParameters};
pub use normal::{LinearNormal, NormalLaw};
pub use regime::Regime;
pub use rolling::{ConstantDirectionalTorque, NoRolling, RollingLaw};
pub use tangential::{
    FirstIncrement, FrictionBound, LinearTangential, TangentialLaw, TangentialOrdering, TangentialSpring,
};
pub use wall_law::{SmoothLinear, WallLaw, WallLawHistory};
pub use walton::{WaltonImpulse, WaltonOperator};

use std::fmt::Debug;

/// Three-vector of `f64` used throughout the project's APIs.
pub type Vec3 = nalgebra::Vector3<f64>;

/// Everything a soft contact law needs to know about one contact at one time step.
///
/// See the crate documentation for the sign conventions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactState {
    /// Unit normal pointing from body i to body j (for a wall: from the particle to the wall).
    pub normal: Vec3,
    /// Normal overlap `δ = R_i + R_j − |x_j − x_i|` (length; positive in contact).
    pub normal_overlap: f64,
    /// Overlap rate `dδ/dt = (v_i − v_j)·n̂` (length/time; positive while approaching).
    pub normal_velocity: f64,
    /// Tangential velocity of i's contact point relative to j's (length/time), normal part
    /// removed, spin included.
    pub slip_velocity: Vec3,
    /// Effective mass `m* = m_i m_j/(m_i + m_j)`; `m_i` for a wall (mass).
    pub effective_mass: f64,
    /// Effective radius `R* = R_i R_j/(R_i + R_j)`; `R_i` for a wall (length).
    pub effective_radius: f64,
    /// Time step of the integration that calls the model (time). Incremental tangential
    /// springs add `v_s Δt` per call.
    pub dt: f64,
    /// Relative spin `ω_i − ω_j` (1/time); `ω_i` against a wall (walls do not spin). Its
    /// component along `n̂` is the twisting rate, the rest the rolling rate.
    pub relative_spin: Vec3,
    /// Radius `R_i` of body i (length).
    pub radius_i: f64,
    /// Radius `R_j` of body j (length); `f64::INFINITY` for a plane wall (whose curvature is
    /// zero, so that `R* = R_i R_j/(R_i + R_j)` tends to `R_i`, the
    /// [`ContactState::effective_radius`] given there).
    pub radius_j: f64,
    /// Identity of body i: the particle's global id.
    pub first_id: u64,
    /// Identity of body j.
    pub partner: ContactPartner,
}

/// Identity of body j of a contact (body i is always a particle).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
pub enum ContactPartner {
    /// A particle, by global id.
    Particle(u64),
    /// A wall, by its index in the simulation's wall list.
    Wall(usize),
}

impl ContactState {
    /// A head-on contact along `+z` with the given overlap (length), effective mass (mass),
    /// effective radius (length) and time step (time), at rest. Convenient in examples and
    /// tests. The bodies are two equal spheres, `R_i = R_j = 2R*`, not spinning, particle 0
    /// (body i) and particle 1 (body j).
    pub fn head_on(normal_overlap: f64, effective_mass: f64, effective_radius: f64, dt: f64) -> Self {
        Self {
            normal: Vec3::z(),
            normal_overlap,
            normal_velocity: 0.0,
            slip_velocity: Vec3::zeros(),
            effective_mass,
            effective_radius,
            dt,
            relative_spin: Vec3::zeros(),
            radius_i: 2.0 * effective_radius,
            radius_j: 2.0 * effective_radius,
            first_id: 0,
            partner: ContactPartner::Particle(1),
        }
    }
}

/// The force one contact exerts, expressed on body i.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactForce {
    /// Normal force `F_n` (force): the force on i is `−F_n n̂`, so positive is repulsive. It
    /// is negative in the tensile tail of a damped contact just before separation.
    pub normal: f64,
    /// Tangential force on i (force), perpendicular to `n̂`.
    pub tangential: Vec3,
    /// True when the Coulomb limit was reached on this step (the contact slides).
    pub sliding: bool,
    /// Couple on body i (force × length), besides the moment `l_i n̂ × F_t` of the
    /// tangential force; body j receives `−couple`. A pure couple, so a pair contact still
    /// conserves angular momentum. Zero for laws without rolling or twisting resistance. The
    /// engine adds it only when some component is non-zero, so a zero couple leaves the
    /// torques exactly as they would be without it (a `−0.0` stays `−0.0`).
    pub couple: Vec3,
}

impl ContactForce {
    /// A purely normal force `F_n` (force, positive repulsive): no tangential force, no
    /// couple, not sliding.
    #[inline]
    pub fn normal_only(normal: f64) -> Self {
        Self { normal, tangential: Vec3::zeros(), sliding: false, couple: Vec3::zeros() }
    }

    /// Normal force `F_n` (force) and tangential force `F_t` on i (force), sliding or not,
    /// with no couple.
    #[inline]
    pub fn new(normal: f64, tangential: Vec3, sliding: bool) -> Self {
        Self { normal, tangential, sliding, couple: Vec3::zeros() }
    }

    /// This force with couple `couple` on body i (force × length; `−couple` on j).
    #[inline]
    pub fn with_couple(self, couple: Vec3) -> Self {
        Self { couple, ..self }
    }

    /// Whether the couple has a non-zero component (NaN counts as non-zero): the engine adds
    /// a couple to the torques only then.
    #[inline(always)]
    pub fn has_couple(&self) -> bool {
        self.couple.x != 0.0 || self.couple.y != 0.0 || self.couple.z != 0.0
    }

    /// Total force on body i (force): `−F_n n̂ + F_t`.
    #[inline]
    pub fn on_first(&self, normal: &Vec3) -> Vec3 {
        self.tangential - self.normal * normal
    }
}

/// Energy stored in the springs of one contact (energy), for the energy ledger: what the
/// normal and tangential work on the bodies has not dissipated.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ElasticEnergy {
    /// In the normal spring (energy): `k_n δ²/2` for a linear spring, `(2/5) F_n,el δ` for
    /// Hertz.
    pub normal: f64,
    /// In the tangential spring (energy): `k_t |ξ|²/2`.
    pub tangential: f64,
}

/// A soft contact law: force from contact geometry, kinematics and per-contact history.
///
/// The engine is generic over `M: ContactModel`, so the model is chosen once and inlined into
/// the force loop; nothing is dispatched dynamically per contact. A model with no memory uses
/// `History = ()`, which costs nothing.
///
/// Contract:
/// * `force` is called once per contact per step while the bodies overlap, with the history
///   left by the previous call (or `History::default()` on the first step of a contact);
/// * the engine resets the history to its default when the contact opens;
/// * outside the step loop (set-up, and `Simulation::refresh` after a change by hand) the
///   engine evaluates forces with `dt = 0` on a copy of the history, which it then discards:
///   time does not advance there, so neither may the history;
/// * `force` must not read anything but its arguments, so that results are reproducible.
pub trait ContactModel: Clone + Debug + Send + Sync {
    /// Per-contact memory (for example the tangential spring). Stored by the engine in arrays
    /// aligned with its pair list. The engine needs no serialisation: a checkpoint
    /// (`dem_core::SimulationState<History>`) is `Serialize` / `Deserialize` exactly when the
    /// history is, so derive serde on a history only if runs
    /// with it are checkpointed. The built-in histories derive it.
    type History: Copy + Default + Debug + PartialEq + Send + Sync;

    /// Force on body i for the contact `contact`, updating `history`.
    fn force(&self, contact: &ContactState, history: &mut Self::History) -> ContactForce;

    /// Duration (time) of a head-on collision between bodies of effective mass
    /// `effective_mass` and effective radius `effective_radius` at impact speed
    /// `impact_speed`. Linear models ignore the speed. Used to set time steps as fractions
    /// of the contact time.
    fn contact_time(&self, effective_mass: f64, effective_radius: f64, impact_speed: f64) -> f64;

    /// Distance (length) from the centre of a body of radius `radius` to the point where the
    /// tangential force acts, for overlap `normal_overlap`. The default, `R − δ/2`, is the
    /// centre of the overlap lens; it makes pair contacts conserve angular momentum exactly.
    #[inline]
    fn lever_arm(&self, radius: f64, normal_overlap: f64) -> f64 {
        radius - 0.5 * normal_overlap
    }

    /// Lever arm (length) of a particle of radius `radius` against a wall, for overlap
    /// `normal_overlap`: used for the wall contact's torque and for the spin part of its slip
    /// velocity. The default is the undeformed radius `R`, as LAMMPS's `fix wall/gran` and its
    /// `granular` framework use for walls (docs/physics.md §1.5): a wall has no angular momentum to
    /// balance, so the pair argument for `R − δ/2` does not apply, and `R` keeps the
    /// tangential impulse's spin-up equal to that of Walton's hard-sphere operator (§4, §8).
    #[inline]
    fn wall_lever_arm(&self, radius: f64, _normal_overlap: f64) -> f64 {
        radius
    }

    /// Whether the model keeps per-contact history at all. Engines may skip storing and
    /// resetting history for models that return `false`.
    #[inline]
    fn has_history(&self) -> bool {
        std::mem::size_of::<Self::History>() != 0
    }

    /// Whether `history` belongs to a contact in progress, i.e. differs from a fresh one
    /// (engines use it to see contacts begin and end). Override it with a cheaper test where
    /// the history has one (a flag set at every step of a contact).
    #[inline]
    fn history_loaded(&self, history: &Self::History) -> bool {
        *history != Self::History::default()
    }

    /// Energy stored in the contact's springs (energy) in state `contact` with the history
    /// `history` left by the last [`ContactModel::force`] call: what the engine's energy ledger
    /// (`dem_core::Simulation::energy_ledger`) needs to split the contact forces' work into
    /// stored and dissipated energy. `None` (the default) for a law that does not say: the
    /// ledger then reports no split. The state is evaluated at the current positions, so the
    /// tangential spring is read as stored (no increment).
    #[inline]
    fn elastic_energy(&self, contact: &ContactState, history: &Self::History) -> Option<ElasticEnergy> {
        let _ = (contact, history);
        None
    }
}

/// Errors in contact-model parameters.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParameterError {
    /// A parameter is outside its allowed range.
    #[error("{name} = {value} is out of range: {allowed}")]
    OutOfRange {
        /// Parameter name as the user writes it.
        name: &'static str,
        /// The rejected value.
        value: f64,
        /// Human-readable allowed range.
        allowed: &'static str,
    },
}

pub(crate) fn check(name: &'static str, value: f64, ok: bool, allowed: &'static str) -> Result<(), ParameterError> {
    if ok && value.is_finite() { Ok(()) } else { Err(ParameterError::OutOfRange { name, value, allowed }) }
}

/// The examples of the crate's README.md, compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
