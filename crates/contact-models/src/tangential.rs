//! Tangential parts of composite contact laws: the incremental Coulomb-truncated spring.
//!
//! The algorithm (docs/physics.md §2; Cundall & Strack 1979, Luding 2008 eq. 17), per contact and
//! step, with the current unit normal `n̂` and slip velocity `v_s`:
//!
//! 1. rotate the stored spring `ξ` into the current tangent plane (Luding: keep its length);
//! 2. increment `ξ ← ξ + v_s Δt`;
//! 3. trial force `f₀ = −k_t ξ − c_t v_s`;
//! 4. if `|f₀| > μ|F_n|` the contact slides: `F_t = μ|F_n| f₀/|f₀|` and the spring is reset
//!    to the elastic part of that force, `ξ = −(F_t + c_t v_s)/k_t`; otherwise `F_t = f₀`.
//!
//! `ξ` is the accumulated slip of body i relative to body j, so the force on i is `−k_t ξ`.
//! Truncation is always along `f₀`, never along `v_s` (they need not be parallel in 3D).

use crate::{ContactState, ParameterError, Vec3, check};
use serde::{Deserialize, Serialize};

/// The tangential half of a composite contact law.
pub trait TangentialLaw: Clone + std::fmt::Debug + Send + Sync {
    /// Per-contact memory. No serde bound: like [`crate::ContactModel::History`], it must be
    /// `Serialize` / `Deserialize` only for runs that are checkpointed.
    type History: Copy + Default + std::fmt::Debug + PartialEq + Send + Sync;

    /// Tangential force on body i (force) and whether the contact slides, given the normal
    /// force `normal_force` (force, positive repulsive) computed for the same contact.
    fn tangential_force(&self, contact: &ContactState, normal_force: f64, history: &mut Self::History) -> (Vec3, bool);

    /// Lever arm (length) from the centre of a body of radius `radius` to the point where the
    /// tangential force acts.
    #[inline]
    fn lever_arm(&self, radius: f64, normal_overlap: f64) -> f64 {
        radius - 0.5 * normal_overlap
    }

    /// Whether `history` belongs to a contact in progress (differs from a fresh one). Laws
    /// with a cheaper test than comparing with the default override it.
    #[inline]
    fn history_loaded(&self, history: &Self::History) -> bool {
        *history != Self::History::default()
    }
    /// Energy stored in the tangential spring (energy) of a contact in state `contact` with
    /// `history`; `None` (the default) for a law that does not say.
    #[inline]
    fn elastic_energy(&self, contact: &ContactState, history: &Self::History) -> Option<f64> {
        let _ = (contact, history);
        None
    }
}

/// Stored tangential spring of one contact.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TangentialSpring {
    /// Spring elongation `ξ` (length): accumulated slip of body i relative to body j, kept
    /// in the tangent plane. The spring force on i is `−k_t ξ`.
    pub displacement: Vec3,
    /// False on the first step of a contact (the history is fresh).
    pub started: bool,
}

/// Order of the operations of the tangential update.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TangentialOrdering {
    /// Luding (2008): rotate the spring into the tangent plane keeping its length, then
    /// increment; torque lever arm `R − δ/2`. The project's default.
    #[default]
    Luding,
    /// LAMMPS `gran/hooke/history`: increment, then project onto the tangent plane without
    /// rescaling; torque lever arm `R`. For comparisons with LAMMPS.
    LammpsClassic,
}

/// How the shear increment of the first step of a contact is weighted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FirstIncrement {
    /// A full `v_s Δt` even if the contact began part-way through the step (LAMMPS).
    #[default]
    Full,
    /// `v_s θΔt` with `θΔt = δ/(dδ/dt)` the time the bodies have overlapped (docs/physics.md §5.3):
    /// converges much faster in `Δt` at large impact angles.
    OverlapWeighted,
}

/// What the Coulomb bound is taken of.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FrictionBound {
    /// `μ|F_n|` with the dashpot included (LAMMPS and the paper).
    #[default]
    AbsoluteNormal,
    /// `μ max(F_n, 0)`: no friction while the normal force is tensile (LAMMPS
    /// `limit_damping` applied to the friction bound only).
    PositiveNormal,
}

/// Linear tangential spring `k_t = κ k_n` with optional dashpot and Coulomb truncation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LinearTangential {
    /// Tangential stiffness `k_t` (force per length).
    pub stiffness: f64,
    /// Tangential dashpot `c_t` (force per velocity); 0 in the paper.
    pub damping: f64,
    /// Coulomb friction coefficient `μ` (dimensionless), static equal to dynamic.
    pub friction: f64,
    /// Order of the update.
    pub ordering: TangentialOrdering,
    /// Weighting of the first increment.
    pub first_increment: FirstIncrement,
    /// What the Coulomb bound is taken of.
    pub bound: FrictionBound,
}

impl LinearTangential {
    /// A tangential spring with stiffness `k_t` (force per length), dashpot `c_t` (force per
    /// velocity) and friction coefficient `μ`, in Luding's order.
    pub fn new(stiffness: f64, damping: f64, friction: f64) -> Result<Self, ParameterError> {
        check("kt", stiffness, stiffness >= 0.0, "kt >= 0 (force per length)")?;
        check("tangential_damping", damping, damping >= 0.0, "c_t >= 0 (force per velocity)")?;
        check("mu", friction, friction >= 0.0, "mu >= 0")?;
        Ok(Self {
            stiffness,
            damping,
            friction,
            ordering: TangentialOrdering::default(),
            first_increment: FirstIncrement::default(),
            bound: FrictionBound::default(),
        })
    }

    /// Coulomb bound (force) for normal force `normal_force`.
    #[inline]
    pub fn friction_limit(&self, normal_force: f64) -> f64 {
        match self.bound {
            FrictionBound::AbsoluteNormal => self.friction * normal_force.abs(),
            FrictionBound::PositiveNormal => self.friction * normal_force.max(0.0),
        }
    }
}

/// One step of the incremental Coulomb-truncated spring with stiffness `k_t`, dashpot `c_t`
/// and bound `limit` (force). Shared by every law with a linear-in-`ξ` tangential spring
/// (LSD, and Hertz–Mindlin with a contact-dependent `k_t`). Returns the force on i and whether
/// the contact slides.
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn coulomb_spring_step(
    contact: &ContactState,
    spring: &mut TangentialSpring,
    stiffness: f64,
    damping: f64,
    limit: f64,
    ordering: TangentialOrdering,
    first_increment: FirstIncrement,
) -> (Vec3, bool) {
    let n = contact.normal;
    let v_s = contact.slip_velocity;
    let dt = if !spring.started && first_increment == FirstIncrement::OverlapWeighted && contact.normal_velocity > 0.0 {
        (contact.normal_overlap / contact.normal_velocity).min(contact.dt)
    } else {
        contact.dt
    };
    spring.started = true;
    let mut xi = spring.displacement;
    match ordering {
        TangentialOrdering::Luding => {
            // Rotate into the current tangent plane and restore the length (Luding 2008), so
            // that a rigid rotation of the pair neither stretches nor shortens the spring.
            let old_len_sq = xi.norm_squared();
            if old_len_sq > 0.0 {
                xi -= xi.dot(&n) * n;
                let new_len_sq = xi.norm_squared();
                if new_len_sq > 0.0 {
                    xi *= (old_len_sq / new_len_sq).sqrt();
                }
            }
            xi += v_s * dt;
            let trial = -stiffness * xi - damping * v_s;
            let trial_sq = trial.norm_squared();
            if trial_sq > limit * limit {
                let tangential = trial * (limit / trial_sq.sqrt());
                if stiffness > 0.0 {
                    xi = -(tangential + damping * v_s) / stiffness;
                }
                spring.displacement = xi;
                (tangential, true)
            } else {
                spring.displacement = xi;
                (trial, false)
            }
        }
        TangentialOrdering::LammpsClassic => {
            // pair_gran_hooke_history.cpp: increment, remember the magnitude, project without
            // rescaling, then truncate.
            xi += v_s * dt;
            let pre_projection_sq = xi.norm_squared();
            xi -= xi.dot(&n) * n;
            let trial = -stiffness * xi - damping * v_s;
            let trial_sq = trial.norm_squared();
            if trial_sq > limit * limit {
                if pre_projection_sq != 0.0 {
                    let scale = limit / trial_sq.sqrt();
                    if stiffness > 0.0 {
                        let viscous = damping * v_s / stiffness;
                        xi = scale * (xi + viscous) - viscous;
                    }
                    spring.displacement = xi;
                    (trial * scale, true)
                } else {
                    spring.displacement = xi;
                    (Vec3::zeros(), true)
                }
            } else {
                spring.displacement = xi;
                (trial, false)
            }
        }
    }
}

impl TangentialLaw for LinearTangential {
    /// Every step of a contact sets `started`; an open contact's spring is reset.
    #[inline]
    fn history_loaded(&self, history: &TangentialSpring) -> bool {
        history.started
    }

    type History = TangentialSpring;

    #[inline]
    fn tangential_force(
        &self,
        contact: &ContactState,
        normal_force: f64,
        history: &mut TangentialSpring,
    ) -> (Vec3, bool) {
        coulomb_spring_step(
            contact,
            history,
            self.stiffness,
            self.damping,
            self.friction_limit(normal_force),
            self.ordering,
            self.first_increment,
        )
    }

    #[inline]
    fn lever_arm(&self, radius: f64, normal_overlap: f64) -> f64 {
        match self.ordering {
            TangentialOrdering::Luding => radius - 0.5 * normal_overlap,
            TangentialOrdering::LammpsClassic => radius,
        }
    }

    /// `k_t |ξ|²/2` (energy).
    #[inline]
    fn elastic_energy(&self, _contact: &ContactState, history: &TangentialSpring) -> Option<f64> {
        Some(0.5 * self.stiffness * history.displacement.norm_squared())
    }
}

/// No tangential force and no history: a frictionless contact. It slides whenever it slips
/// (the μ = 0 limit of Coulomb friction, where any trial spring force exceeds the bound 0), as
/// a linear spring with μ = 0 reports it: the sliding flag is set when the slip over the step,
/// `v_s Δt`, is not zero.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Frictionless;

impl TangentialLaw for Frictionless {
    type History = ();

    #[inline]
    fn tangential_force(&self, contact: &ContactState, _normal_force: f64, _history: &mut ()) -> (Vec3, bool) {
        let slipping = (contact.slip_velocity * contact.dt).norm_squared() > 0.0;
        (Vec3::zeros(), slipping)
    }

    /// No spring: 0.
    #[inline]
    fn elastic_energy(&self, _contact: &ContactState, _history: &()) -> Option<f64> {
        Some(0.0)
    }
}
