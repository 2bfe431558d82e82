//! Normal parts of composite contact laws.

use crate::damping::{
    NormalDamping, damping_ratio_from_restitution, linear_contact_time, restitution_from_coefficient,
};
use crate::{ContactState, ParameterError, check};

/// The normal half of a composite contact law: a scalar normal force from the overlap and its
/// rate.
pub trait NormalLaw: Clone + std::fmt::Debug + Send + Sync {
    /// Normal force `F_n` (force, positive repulsive) for the contact `contact`.
    fn normal_force(&self, contact: &ContactState) -> f64;
    /// Elastic part of the normal force (force): the spring alone, without the dashpot. Used
    /// by rolling resistance ([`crate::ConstantDirectionalTorque`]). The default is the whole
    /// [`NormalLaw::normal_force`]; laws with a dashpot override it.
    #[inline]
    fn elastic_force(&self, contact: &ContactState) -> f64 {
        self.normal_force(contact)
    }
    /// Energy stored in the normal spring (energy) at the state's overlap: the work of
    /// [`NormalLaw::elastic_force`] from first touch, `∫₀^δ F_el dδ'`. `None` (the default)
    /// for a law that does not say.
    #[inline]
    fn elastic_energy(&self, contact: &ContactState) -> Option<f64> {
        let _ = contact;
        None
    }
    /// Duration (time) of a head-on contact at impact speed `impact_speed` (length/time).
    fn contact_time(&self, effective_mass: f64, effective_radius: f64, impact_speed: f64) -> f64;
}

/// Linear spring–dashpot normal force `F_n = k_n δ + c_n dδ/dt` (docs/physics.md §1.1; Cundall &
/// Strack 1979).
///
/// The dashpot is not clipped: the force turns tensile shortly before separation, as in
/// LAMMPS's `gran/hooke/history` without `limit_damping`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearNormal {
    stiffness: f64,
    damping: NormalDamping,
    /// `2ζ√k_n` when the damping is a target restitution, so that `c_n = factor·√m*`: one
    /// square root per contact in the force loop and no logarithm.
    restitution_factor: f64,
}

impl LinearNormal {
    /// A linear normal law with stiffness `k_n` (force per length); errors name the offending
    /// parameter.
    pub fn new(stiffness: f64, damping: NormalDamping) -> Result<Self, ParameterError> {
        check("kn", stiffness, stiffness > 0.0, "kn > 0 (force per length)")?;
        let restitution_factor = match damping {
            NormalDamping::Restitution(e) => {
                check("restitution", e, e > 0.0 && e <= 1.0, "0 < e_n <= 1")?;
                2.0 * damping_ratio_from_restitution(e) * stiffness.sqrt()
            }
            NormalDamping::Coefficient(c) => {
                check("damping", c, c >= 0.0, "c_n >= 0 (force per velocity)")?;
                0.0
            }
            NormalDamping::PerUnitMass(g) => {
                check("gamma_n", g, g >= 0.0, "gamma_n >= 0 (1/time)")?;
                0.0
            }
        };
        Ok(Self { stiffness, damping, restitution_factor })
    }

    /// Normal stiffness `k_n` (force per length).
    pub fn stiffness(&self) -> f64 {
        self.stiffness
    }

    /// The damping specification.
    pub fn damping(&self) -> NormalDamping {
        self.damping
    }

    /// Dashpot coefficient `c_n` (force per velocity) for a contact of effective mass
    /// `effective_mass` (mass).
    #[inline]
    pub fn damping_coefficient(&self, effective_mass: f64) -> f64 {
        match self.damping {
            NormalDamping::Restitution(_) => self.restitution_factor * effective_mass.sqrt(),
            NormalDamping::Coefficient(c) => c,
            NormalDamping::PerUnitMass(g) => g * effective_mass,
        }
    }

    /// Restitution (dimensionless) this law gives a head-on contact of effective mass
    /// `effective_mass`.
    pub fn restitution(&self, effective_mass: f64) -> f64 {
        restitution_from_coefficient(self.stiffness, self.damping_coefficient(effective_mass), effective_mass)
    }
}

impl NormalLaw for LinearNormal {
    #[inline]
    fn normal_force(&self, contact: &ContactState) -> f64 {
        self.stiffness * contact.normal_overlap
            + self.damping_coefficient(contact.effective_mass) * contact.normal_velocity
    }

    /// `k_n δ` (force).
    #[inline]
    fn elastic_force(&self, contact: &ContactState) -> f64 {
        self.stiffness * contact.normal_overlap
    }

    /// `k_n δ²/2` (energy; 0 for `δ ≤ 0`).
    #[inline]
    fn elastic_energy(&self, contact: &ContactState) -> Option<f64> {
        let overlap = contact.normal_overlap.max(0.0);
        Some(0.5 * self.stiffness * overlap * overlap)
    }

    fn contact_time(&self, effective_mass: f64, _effective_radius: f64, _impact_speed: f64) -> f64 {
        linear_contact_time(self.stiffness, self.damping_coefficient(effective_mass), effective_mass)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// `k_n δ²/2`, whatever the dashpot and the normal velocity (the dashpot stores nothing);
    /// the work of `k_n x` from 0 to δ by the trapezoidal rule (exact for a linear force).
    #[test]
    fn elastic_energy_is_the_spring_work() {
        let law = LinearNormal::new(2.0e5, NormalDamping::Restitution(0.7)).unwrap();
        let mut c = ContactState::head_on(3.0e-3, 0.5, 0.25, 1e-6);
        c.normal_velocity = -2.0;
        let work = 0.5 * (0.0 + 2.0e5 * 3.0e-3) * 3.0e-3;
        assert_relative_eq!(law.elastic_energy(&c).unwrap(), work, max_relative = 1e-14);
    }

    #[test]
    fn force_is_spring_plus_dashpot() {
        for damping in [
            NormalDamping::Restitution(0.95),
            NormalDamping::Restitution(1.0),
            NormalDamping::Coefficient(12.0),
            NormalDamping::PerUnitMass(300.0),
        ] {
            let law = LinearNormal::new(1.0e8, damping).unwrap();
            let mut c = ContactState::head_on(1e-4, 0.5, 0.25, 1e-6);
            c.normal_velocity = 3.0;
            // Independent: F = k δ + c δ̇ with c from the closed form of each convention.
            let c_n = match damping {
                NormalDamping::Restitution(e) => {
                    let l = e.ln();
                    2.0 * (1.0e8f64 * 0.5).sqrt() * l.abs() / (std::f64::consts::PI.powi(2) + l * l).sqrt()
                }
                NormalDamping::Coefficient(c) => c,
                NormalDamping::PerUnitMass(g) => g * 0.5,
            };
            assert_relative_eq!(law.normal_force(&c), 1.0e8 * 1e-4 + c_n * 3.0, max_relative = 1e-13);
        }
    }

    #[test]
    fn rejects_bad_parameters() {
        assert!(LinearNormal::new(-1.0, NormalDamping::Restitution(0.9)).is_err());
        assert!(LinearNormal::new(1.0, NormalDamping::Restitution(0.0)).is_err());
        assert!(LinearNormal::new(1.0, NormalDamping::Restitution(1.2)).is_err());
        assert!(LinearNormal::new(1.0, NormalDamping::Coefficient(-3.0)).is_err());
        assert!(LinearNormal::new(f64::NAN, NormalDamping::Coefficient(3.0)).is_err());
    }
}
