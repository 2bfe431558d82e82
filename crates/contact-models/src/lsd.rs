//! The linear spring–dashpot (LSD) model of the paper: linear normal spring and dashpot,
//! linear tangential spring `k_t = κ k_n` with Coulomb truncation (docs/physics.md §1–2), and
//! optionally rolling resistance by a constant directional torque (model A of Ai et al. 2011:
//! [`ConstantDirectionalTorque`]).

use crate::composite::Composite;
use crate::damping::NormalDamping;
use crate::normal::LinearNormal;
use crate::rolling::ConstantDirectionalTorque;
use crate::tangential::{FirstIncrement, FrictionBound, LinearTangential, TangentialOrdering};
use crate::{ParameterError, check};
use serde::{Deserialize, Serialize};

/// The LSD contact law, with rolling resistance of coefficient
/// [`LsdParameters::rolling_friction`] (none at 0).
pub type LinearSpringDashpot = Composite<LinearNormal, LinearTangential, ConstantDirectionalTorque>;

/// Parameters of the LSD model, as a user gives them.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LsdParameters {
    /// Normal stiffness `k_n` (force per length; `m g/d` in reduced units).
    pub normal_stiffness: f64,
    /// Normal dashpot specification.
    pub normal_damping: NormalDamping,
    /// Stiffness ratio `κ = k_t/k_n` (dimensionless, > 0).
    pub stiffness_ratio: f64,
    /// Tangential dashpot `c_t` (force per velocity); 0 (the paper) by default.
    pub tangential_damping: f64,
    /// Friction coefficient `μ` (dimensionless, ≥ 0).
    pub friction: f64,
    /// Order of the tangential update and torque lever arm.
    pub ordering: TangentialOrdering,
    /// Weighting of the first shear increment of a contact.
    pub first_increment: FirstIncrement,
    /// What the Coulomb bound is taken of.
    pub bound: FrictionBound,
    /// Coefficient of rolling friction `μ_r` (dimensionless, ≥ 0) of the constant
    /// directional torque `−μ_r R* F_ne ω_r/|ω_r|` ([`ConstantDirectionalTorque`]); 0 (no
    /// rolling resistance, the paper) by default.
    #[serde(default)]
    pub rolling_friction: f64,
}

impl LsdParameters {
    /// The paper's particle contact: `k_n = 1e8`, `e_n = 0.95`, `κ = 3/4`, `μ = 0.5`, no
    /// tangential damping, Luding's order.
    pub fn paper() -> Self {
        Self {
            normal_stiffness: 1.0e8,
            normal_damping: NormalDamping::Restitution(0.95),
            stiffness_ratio: 0.75,
            tangential_damping: 0.0,
            friction: 0.5,
            ordering: TangentialOrdering::Luding,
            first_increment: FirstIncrement::Full,
            bound: FrictionBound::AbsoluteNormal,
            rolling_friction: 0.0,
        }
    }

    /// Builds the contact law, checking every parameter.
    pub fn build(&self) -> Result<LinearSpringDashpot, ParameterError> {
        let kappa = self.stiffness_ratio;
        check("kappa", kappa, kappa > 0.0, "kappa > 0")?;
        let normal = LinearNormal::new(self.normal_stiffness, self.normal_damping)?;
        let mut tangential =
            LinearTangential::new(kappa * self.normal_stiffness, self.tangential_damping, self.friction)?;
        tangential.ordering = self.ordering;
        tangential.first_increment = self.first_increment;
        tangential.bound = self.bound;
        let rolling = ConstantDirectionalTorque::new(self.rolling_friction)?;
        Ok(Composite { normal, tangential, rolling })
    }
}

#[cfg(test)]
mod tests;
