//! Normal dashpot of the linear spring–dashpot model and its relation to restitution.
//!
//! For `m* δ̈ + c_n δ̇ + k_n δ = 0` (docs/physics.md §1.1), with `ω₀ = √(k_n/m*)` and damping
//! ratio `ζ = c_n / (2√(k_n m*))`:
//!
//! * restitution `e_n = exp(−π ζ / √(1 − ζ²))`,
//! * inverse `ζ = |ln e_n| / √(π² + ln² e_n)`, so `c_n = 2 ζ √(k_n m*)`,
//! * contact duration `t_c = π / √(k_n/m* − c_n²/(4 m*²))`.
//!
//! The mass in these formulas is the effective mass `m*` of the contact: `m/2` for equal
//! spheres, `m` for a sphere on a wall. The same dimensional `c_n` therefore gives different
//! restitution for pairs and walls.

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// How the normal dashpot coefficient `c_n` (force per velocity) of a contact is obtained.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NormalDamping {
    /// Target coefficient of normal restitution `e_n ∈ (0, 1]`; `c_n = 2ζ√(k_n m*)` with the
    /// contact's own effective mass, so pairs and walls both restitute with `e_n`.
    Restitution(f64),
    /// Dimensional dashpot coefficient `c_n` (force per velocity), the same for every contact.
    Coefficient(f64),
    /// LAMMPS's per-unit-mass `γ_n` (1/time): `c_n = γ_n m*` (`pair_style gran/hooke/history`).
    PerUnitMass(f64),
}

impl NormalDamping {
    /// Dashpot coefficient `c_n` (force per velocity) for normal stiffness `normal_stiffness`
    /// (force per length) and effective mass `effective_mass` (mass).
    #[inline]
    pub fn coefficient(&self, normal_stiffness: f64, effective_mass: f64) -> f64 {
        match *self {
            NormalDamping::Restitution(e) => {
                2.0 * damping_ratio_from_restitution(e) * (normal_stiffness * effective_mass).sqrt()
            }
            NormalDamping::Coefficient(c) => c,
            NormalDamping::PerUnitMass(gamma) => gamma * effective_mass,
        }
    }
}

/// Damping ratio `ζ = |ln e| / √(π² + ln² e)` that gives restitution `e` (dimensionless).
#[inline]
pub fn damping_ratio_from_restitution(restitution: f64) -> f64 {
    let ln_e = restitution.ln();
    ln_e.abs() / (PI * PI + ln_e * ln_e).sqrt()
}

/// Restitution of a linear spring–dashpot contact with stiffness `k_n`, dashpot `c_n` and
/// effective mass `m*`: `exp(−π ζ/√(1 − ζ²))`. Returns 0 for an overdamped contact (ζ ≥ 1).
pub fn restitution_from_coefficient(normal_stiffness: f64, damping: f64, effective_mass: f64) -> f64 {
    let zeta = damping / (2.0 * (normal_stiffness * effective_mass).sqrt());
    if zeta >= 1.0 { 0.0 } else { (-PI * zeta / (1.0 - zeta * zeta).sqrt()).exp() }
}

/// Duration of a head-on linear spring–dashpot contact (time):
/// `t_c = π / √(k_n/m* − c_n²/(4 m*²))`. Infinite for an overdamped contact.
pub fn linear_contact_time(normal_stiffness: f64, damping: f64, effective_mass: f64) -> f64 {
    let omega_sq = normal_stiffness / effective_mass - damping * damping / (4.0 * effective_mass * effective_mass);
    if omega_sq <= 0.0 { f64::INFINITY } else { PI / omega_sq.sqrt() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// docs/physics.md §1.1 table, computed here from the closed forms with k_n = 1e8, e = 0.95.
    #[test]
    fn paper_table_pair_and_wall() {
        let kn = 1.0e8;
        let ln_e = 0.95f64.ln();
        for (m_eff, c_ref, tc_ref) in [(0.5f64, 230.87, 2.22174e-4), (1.0, 326.50, 3.14201e-4)] {
            // Independent: c = 2 sqrt(k m) |ln e| / sqrt(pi^2 + ln^2 e)
            let c_indep = 2.0 * (kn * m_eff).sqrt() * ln_e.abs() / (PI * PI + ln_e * ln_e).sqrt();
            let c = NormalDamping::Restitution(0.95).coefficient(kn, m_eff);
            assert_relative_eq!(c, c_indep, max_relative = 1e-14);
            assert_relative_eq!(c, c_ref, max_relative = 2e-5);
            assert_relative_eq!(linear_contact_time(kn, c, m_eff), tc_ref, max_relative = 5e-6);
            assert_relative_eq!(restitution_from_coefficient(kn, c, m_eff), 0.95, max_relative = 1e-12);
            // LAMMPS gamma_n = c/m*.
            let gamma = c / m_eff;
            assert_relative_eq!(NormalDamping::PerUnitMass(gamma).coefficient(kn, m_eff), c, max_relative = 1e-14);
        }
    }

    /// Mass-convention mismatches of docs/physics.md §1.1: γ_n tuned for walls used on pairs gives
    /// e^{1/√2}; tuned for pairs used on walls gives e^{√2}.
    #[test]
    fn mass_convention_mismatch() {
        let kn = 1.0e8;
        let gamma_wall = NormalDamping::Restitution(0.95).coefficient(kn, 1.0) / 1.0;
        let e_pair = restitution_from_coefficient(kn, gamma_wall * 0.5, 0.5);
        assert_relative_eq!(e_pair, 0.95f64.powf(1.0 / 2f64.sqrt()), max_relative = 1e-5);
        let gamma_pair = NormalDamping::Restitution(0.95).coefficient(kn, 0.5) / 0.5;
        let e_wall = restitution_from_coefficient(kn, gamma_pair * 1.0, 1.0);
        assert_relative_eq!(e_wall, 0.95f64.powf(2f64.sqrt()), max_relative = 1e-5);
    }

    /// docs/physics.md §1.7: Silbert et al. (2001) parameters, LAMMPS per-unit-mass convention.
    #[test]
    fn silbert_per_unit_mass() {
        let kn = 2.0e5;
        let damping = NormalDamping::PerUnitMass(50.0);
        let c_pair = damping.coefficient(kn, 0.5);
        let tc = linear_contact_time(kn, c_pair, 0.5);
        assert_relative_eq!(tc, 4.971e-3, max_relative = 2e-4);
        assert_relative_eq!(restitution_from_coefficient(kn, c_pair, 0.5), 0.8831, max_relative = 1e-4);
        let c_wall = damping.coefficient(kn, 1.0);
        assert_relative_eq!(restitution_from_coefficient(kn, c_wall, 1.0), 0.8387, max_relative = 1e-4);
    }

    #[test]
    fn elastic_has_no_damping() {
        assert_eq!(NormalDamping::Restitution(1.0).coefficient(1.0e8, 0.5), 0.0);
        assert_eq!(restitution_from_coefficient(1.0e8, 0.0, 0.5), 1.0);
    }
}
