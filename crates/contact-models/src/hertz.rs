//! Hertz–Mindlin contact law in the LIGGGHTS form (`model hertz` + `tangential history`;
//! docs/physics.md §1.6 and §3; Tsuji, Tanaka & Ishida 1992).
//!
//! With contact radius `a = √(R* δ)` and the effective moduli `E*`, `G*` of the two materials:
//!
//! * normal: `F_n = (4/3) E* √R* δ^{3/2} + c_n dδ/dt`, `c_n = 2√(5/6) |β_e| √(S_n m*)`,
//!   `S_n = 2 E* a` (the incremental stiffness `dF_ne/dδ`);
//! * tangential: the incremental Coulomb-truncated spring of [`crate::tangential`] with the
//!   *current* Mindlin stiffness `S_t = 8 G* a` and dashpot `c_t = 2√(5/6) |β_e| √(S_t m*)`,
//!   capped at `μ|F_n|`;
//! * `β_e = ln e / √(ln² e + π²)`, with `e` the target normal restitution.
//!
//! The dashpot coefficient grows as `δ^{1/4}`, which makes the equation of a head-on contact
//! scale-free: the restitution it gives does not depend on the impact speed at all (exactly,
//! not approximately; only the contact duration does). The `√(5/6)` prefactor is, moreover,
//! the exact calibration for this form (Antypov & Elliott 2011, EPL 94:50004; generalised by
//! Feng 2026, arXiv:2603.27764). The tests measure the target `e` to within `2e-5` (absolute)
//! for `e = 0.9` and `e = 0.5` at every speed, the residual being the integrator's; a one-off
//! scan at 80 000 steps per contact gave it to within `3e-6` (relative) for `e ∈ [0.01, 0.99]`.
//!
//! Units: moduli are pressures (`m g / d²` in reduced units), so `E* √R* δ^{3/2}` is a force.
//!
//! # Example
//!
//! ```
//! use dem_contact::{ContactModel, ContactState, ElasticMaterial, HertzMindlinParameters, Vec3};
//!
//! // 5 mm glass in reduced units (pressure unit m g / d² ≈ 64 Pa): E ≈ 63 GPa ≈ 1e9.
//! let glass = ElasticMaterial { youngs_modulus: 1.0e9, poisson_ratio: 0.22 };
//! let model = HertzMindlinParameters::from_materials(glass, glass, 0.9, 0.5).build().unwrap();
//!
//! // Two unit spheres (m* = 1/2, R* = 1/4) overlapping by 1e-4 d, approaching and sliding.
//! let mut contact = ContactState::head_on(1.0e-4, 0.5, 0.25, 1.0e-6);
//! contact.normal_velocity = 1.0;
//! contact.slip_velocity = Vec3::new(0.5, 0.0, 0.0);
//! let mut spring = Default::default();
//! let f = model.force(&contact, &mut spring);
//! assert!(f.normal > 0.0);
//! assert!(f.tangential.norm() <= 0.5 * f.normal.abs());
//!
//! // Duration of a head-on impact at unit speed (time, √(d/g)); infinite at zero speed.
//! let t_c = model.contact_time(0.5, 0.25, 1.0);
//! assert!(t_c > 0.0 && t_c < 1.0e-2);
//! assert_eq!(model.contact_time(0.5, 0.25, 0.0), f64::INFINITY);
//! ```

use crate::composite::Composite;
use crate::damping::damping_ratio_from_restitution;
use crate::normal::NormalLaw;
use crate::rolling::ConstantDirectionalTorque;
use crate::tangential::{
    FirstIncrement, FrictionBound, TangentialLaw, TangentialOrdering, TangentialSpring, coulomb_spring_step,
};
use crate::{ContactState, ParameterError, Vec3, check};
use serde::{Deserialize, Serialize};

/// The Hertz–Mindlin contact law: [`HertzNormal`] + [`MindlinTangential`], with rolling
/// resistance of coefficient [`HertzMindlinParameters::rolling_friction`] (none at 0).
pub type HertzMindlin = Composite<HertzNormal, MindlinTangential, ConstantDirectionalTorque>;

/// `√(5/6)`, the prefactor of the LIGGGHTS / Tsuji dashpot.
const SQRT_FIVE_SIXTHS: f64 = 0.912_870_929_175_276_9;

/// Contact radius `a = √(R* δ)` (length); 0 for a non-positive overlap.
#[inline]
fn contact_radius(effective_radius: f64, normal_overlap: f64) -> f64 {
    (effective_radius * normal_overlap.max(0.0)).sqrt()
}

/// `2√(5/6)|β_e|` (dimensionless) for restitution `e`: the dashpot is this times `√(S m*)`.
#[inline]
fn dashpot_factor(restitution: f64) -> f64 {
    2.0 * SQRT_FIVE_SIXTHS * damping_ratio_from_restitution(restitution)
}

fn check_restitution(restitution: f64) -> Result<(), ParameterError> {
    check("restitution", restitution, restitution > 0.0 && restitution <= 1.0, "0 < e_n <= 1")
}

/// Hertzian normal force with the LIGGGHTS / Tsuji dashpot (docs/physics.md §3):
/// `F_n = (4/3) E* √R* δ^{3/2} + 2√(5/6)|β_e| √(2 E* a m*) dδ/dt`, `a = √(R* δ)`.
///
/// The dashpot is not clipped: the force turns tensile just before separation, as in LIGGGHTS
/// with `limitForce off` (its default). The effective mass and radius are the contact's own
/// ([`ContactState::effective_mass`], [`ContactState::effective_radius`]), so pairs and walls
/// both restitute with (approximately) `e_n`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HertzNormal {
    effective_modulus: f64,
    restitution: f64,
    /// `2√(5/6)|β_e|`, cached so the force loop takes no logarithm.
    dashpot_factor: f64,
}

impl HertzNormal {
    /// A Hertz normal law with effective modulus `E*` (pressure: force per area, `m g / d²` in
    /// reduced units) and target normal restitution `e_n ∈ (0, 1]`; errors name the parameter.
    pub fn new(effective_modulus: f64, restitution: f64) -> Result<Self, ParameterError> {
        check("effective_modulus", effective_modulus, effective_modulus > 0.0, "E* > 0 (pressure)")?;
        check_restitution(restitution)?;
        Ok(Self { effective_modulus, restitution, dashpot_factor: dashpot_factor(restitution) })
    }

    /// Effective modulus `E*` (pressure).
    pub fn effective_modulus(&self) -> f64 {
        self.effective_modulus
    }

    /// Target normal restitution `e_n` (dimensionless).
    pub fn restitution(&self) -> f64 {
        self.restitution
    }

    /// Elastic Hertz force `F_ne = (4/3) E* √R* δ^{3/2}` (force) for effective radius
    /// `effective_radius` (length) and overlap `normal_overlap` (length); 0 for `δ ≤ 0`.
    #[inline]
    pub fn elastic_force(&self, effective_radius: f64, normal_overlap: f64) -> f64 {
        // (4/3) E* √R* δ^{3/2} = (4/3) E* a δ.
        4.0 / 3.0 * self.effective_modulus * contact_radius(effective_radius, normal_overlap) * normal_overlap.max(0.0)
    }

    /// Incremental normal stiffness `S_n = dF_ne/dδ = 2 E* a` (force per length).
    #[inline]
    pub fn stiffness(&self, effective_radius: f64, normal_overlap: f64) -> f64 {
        2.0 * self.effective_modulus * contact_radius(effective_radius, normal_overlap)
    }

    /// Dashpot coefficient `c_n = 2√(5/6)|β_e| √(S_n m*)` (force per velocity) for effective
    /// mass `effective_mass` (mass), effective radius (length) and overlap (length).
    #[inline]
    pub fn damping_coefficient(&self, effective_mass: f64, effective_radius: f64, normal_overlap: f64) -> f64 {
        self.dashpot_factor * (self.stiffness(effective_radius, normal_overlap) * effective_mass).sqrt()
    }
}

impl NormalLaw for HertzNormal {
    #[inline]
    fn normal_force(&self, contact: &ContactState) -> f64 {
        let a = contact_radius(contact.effective_radius, contact.normal_overlap);
        let elastic = 4.0 / 3.0 * self.effective_modulus * a * contact.normal_overlap.max(0.0);
        let damping = self.dashpot_factor * (2.0 * self.effective_modulus * a * contact.effective_mass).sqrt();
        elastic + damping * contact.normal_velocity
    }

    /// `(4/3) E* √R* δ^{3/2}` (force; 0 for `δ ≤ 0`).
    #[inline]
    fn elastic_force(&self, contact: &ContactState) -> f64 {
        HertzNormal::elastic_force(self, contact.effective_radius, contact.normal_overlap)
    }

    /// `∫₀^δ (4/3) E* √R* x^{3/2} dx = (2/5) F_el δ = (8/15) E* √R* δ^{5/2}` (energy).
    #[inline]
    fn elastic_energy(&self, contact: &ContactState) -> Option<f64> {
        let overlap = contact.normal_overlap.max(0.0);
        Some(0.4 * HertzNormal::elastic_force(self, contact.effective_radius, overlap) * overlap)
    }

    /// Elastic Hertz estimate `t_c = 2.87 (m*² / (R* E*² v))^{1/5}` (time; docs/physics.md §3) for
    /// impact speed `v = impact_speed` (length/time). The exact elastic constant is 2.868; the
    /// dashpot lengthens the contact (by 1.05 % at `e = 0.9`, 9 % at `e = 0.5`, measured),
    /// which this ignores.
    ///
    /// A Hertz contact has no intrinsic time scale: `t_c` grows without bound as `v → 0`.
    /// This returns `f64::INFINITY` unless `impact_speed > 0` (so also for NaN); a caller that
    /// sets a time step from it must supply a positive characteristic speed.
    fn contact_time(&self, effective_mass: f64, effective_radius: f64, impact_speed: f64) -> f64 {
        if impact_speed > 0.0 {
            let e = self.effective_modulus;
            2.87 * (effective_mass * effective_mass / (effective_radius * e * e * impact_speed)).powf(0.2)
        } else {
            f64::INFINITY
        }
    }
}

/// Mindlin tangential spring in the LIGGGHTS `tangential history` form: the incremental
/// Coulomb-truncated spring of [`coulomb_spring_step`] with the *current* no-slip stiffness
/// `S_t = 8 G* a`, `a = √(R* δ)`, multiplying the *total* stored spring `ξ`.
///
/// This is a secant law (`F_t = −S_t(δ) ξ − c_t v_s`), not the incremental Mindlin law
/// `ΔF_t = −S_t Δξ`: when the overlap changes at fixed `ξ` the tangential force follows
/// `S_t ∝ δ^{1/2}` (LAMMPS's `mindlin`, not `mindlin/force`; docs/physics.md §3).
///
/// The optional dashpot is `c_t = 2√(5/6)|β_e| √(S_t m*)`, on by default as in LIGGGHTS.
/// One difference from LIGGGHTS: the Coulomb test is applied to the whole trial force
/// `−S_t ξ − c_t v_s` (as for [`crate::LinearTangential`]), where LIGGGHTS tests the spring
/// part only. With `c_t = 0` the two coincide.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MindlinTangential {
    shear_modulus: f64,
    friction: f64,
    restitution: f64,
    /// `2√(5/6)|β_e|`, cached.
    dashpot_factor: f64,
    /// Whether the tangential dashpot `c_t` is applied (LIGGGHTS `tangential_damping`,
    /// default on).
    pub damping: bool,
    /// Order of the update and torque lever arm (as for [`crate::LinearTangential`]).
    pub ordering: TangentialOrdering,
    /// Weighting of the first shear increment of a contact.
    pub first_increment: FirstIncrement,
    /// What the Coulomb bound is taken of.
    pub bound: FrictionBound,
}

impl MindlinTangential {
    /// A Mindlin spring with effective shear modulus `G*` (pressure), the restitution `e_n`
    /// that sets the dashpot (dimensionless, `(0, 1]`) and friction coefficient `μ ≥ 0`; with
    /// the dashpot on, Luding's order, a full first increment and the bound `μ|F_n|`.
    pub fn new(shear_modulus: f64, restitution: f64, friction: f64) -> Result<Self, ParameterError> {
        check("effective_shear_modulus", shear_modulus, shear_modulus > 0.0, "G* > 0 (pressure)")?;
        check_restitution(restitution)?;
        check("mu", friction, friction >= 0.0, "mu >= 0")?;
        Ok(Self {
            shear_modulus,
            friction,
            restitution,
            dashpot_factor: dashpot_factor(restitution),
            damping: true,
            ordering: TangentialOrdering::default(),
            first_increment: FirstIncrement::default(),
            bound: FrictionBound::default(),
        })
    }

    /// Effective shear modulus `G*` (pressure).
    pub fn shear_modulus(&self) -> f64 {
        self.shear_modulus
    }

    /// Friction coefficient `μ` (dimensionless).
    pub fn friction(&self) -> f64 {
        self.friction
    }

    /// Restitution `e_n` (dimensionless) that sets the tangential dashpot.
    pub fn restitution(&self) -> f64 {
        self.restitution
    }

    /// Tangential stiffness `S_t = 8 G* a` (force per length) for effective radius (length)
    /// and overlap (length).
    #[inline]
    pub fn stiffness(&self, effective_radius: f64, normal_overlap: f64) -> f64 {
        8.0 * self.shear_modulus * contact_radius(effective_radius, normal_overlap)
    }

    /// Tangential dashpot `c_t = 2√(5/6)|β_e| √(S_t m*)` (force per velocity), or 0 with the
    /// dashpot off, for effective mass (mass), effective radius (length) and overlap (length).
    #[inline]
    pub fn damping_coefficient(&self, effective_mass: f64, effective_radius: f64, normal_overlap: f64) -> f64 {
        if self.damping {
            self.dashpot_factor * (self.stiffness(effective_radius, normal_overlap) * effective_mass).sqrt()
        } else {
            0.0
        }
    }

    /// Coulomb bound (force) for normal force `normal_force` (force).
    #[inline]
    pub fn friction_limit(&self, normal_force: f64) -> f64 {
        match self.bound {
            FrictionBound::AbsoluteNormal => self.friction * normal_force.abs(),
            FrictionBound::PositiveNormal => self.friction * normal_force.max(0.0),
        }
    }
}

impl TangentialLaw for MindlinTangential {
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
        let stiffness = self.stiffness(contact.effective_radius, contact.normal_overlap);
        let damping =
            if self.damping { self.dashpot_factor * (stiffness * contact.effective_mass).sqrt() } else { 0.0 };
        coulomb_spring_step(
            contact,
            history,
            stiffness,
            damping,
            self.friction_limit(normal_force),
            self.ordering,
            self.first_increment,
        )
    }

    /// `k_t(δ) |ξ|²/2` (energy) with the stiffness at the state's overlap. Mindlin's `k_t`
    /// grows with the contact radius while `ξ` is kept, so this spring is not conservative:
    /// a loading and unloading cycle at fixed `ξ` stores and returns different energies,
    /// which the ledger books as friction (dissipation that can be negative for a while).
    #[inline]
    fn elastic_energy(&self, contact: &ContactState, history: &TangentialSpring) -> Option<f64> {
        let stiffness = self.stiffness(contact.effective_radius, contact.normal_overlap.max(0.0));
        Some(0.5 * stiffness * history.displacement.norm_squared())
    }

    #[inline]
    fn lever_arm(&self, radius: f64, normal_overlap: f64) -> f64 {
        match self.ordering {
            TangentialOrdering::Luding => radius - 0.5 * normal_overlap,
            TangentialOrdering::LammpsClassic => radius,
        }
    }
}

/// Isotropic elastic constants of one material (a wall is just another material).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ElasticMaterial {
    /// Young's modulus `E` (pressure, `m g / d²` in reduced units; > 0).
    pub youngs_modulus: f64,
    /// Poisson ratio `ν` (dimensionless, in `(−1, 0.5]`).
    pub poisson_ratio: f64,
}

impl ElasticMaterial {
    fn validate(&self, youngs_name: &'static str, poisson_name: &'static str) -> Result<(), ParameterError> {
        let (e, nu) = (self.youngs_modulus, self.poisson_ratio);
        check(youngs_name, e, e > 0.0, "E > 0 (pressure)")?;
        check(poisson_name, nu, nu > -1.0 && nu <= 0.5, "-1 < nu <= 0.5")
    }
}

/// Effective modulus `E*` (pressure) of a contact between two materials:
/// `1/E* = (1 − ν₁²)/E₁ + (1 − ν₂²)/E₂` (docs/physics.md §1.6). Unchecked.
pub fn effective_modulus(first: &ElasticMaterial, second: &ElasticMaterial) -> f64 {
    let compliance = |m: &ElasticMaterial| (1.0 - m.poisson_ratio * m.poisson_ratio) / m.youngs_modulus;
    1.0 / (compliance(first) + compliance(second))
}

/// Effective shear modulus `G*` (pressure) of a contact between two materials:
/// `1/G* = 2(2 − ν₁)(1 + ν₁)/E₁ + 2(2 − ν₂)(1 + ν₂)/E₂` (docs/physics.md §1.6). Unchecked.
pub fn effective_shear_modulus(first: &ElasticMaterial, second: &ElasticMaterial) -> f64 {
    let compliance = |m: &ElasticMaterial| 2.0 * (2.0 - m.poisson_ratio) * (1.0 + m.poisson_ratio) / m.youngs_modulus;
    1.0 / (compliance(first) + compliance(second))
}

/// Where the effective moduli of a Hertz–Mindlin contact come from.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ElasticModuli {
    /// Mixed from two materials (for a wall contact the second is the wall's).
    Materials {
        /// Body i's material (the particle, for a wall contact).
        first: ElasticMaterial,
        /// Body j's material (the wall, for a wall contact).
        second: ElasticMaterial,
    },
    /// Given directly.
    Effective {
        /// Effective modulus `E*` (pressure; > 0).
        effective_modulus: f64,
        /// Effective shear modulus `G*` (pressure; > 0).
        effective_shear_modulus: f64,
    },
}

/// Parameters of the Hertz–Mindlin model, as a user gives them.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HertzMindlinParameters {
    /// Elastic constants.
    pub moduli: ElasticModuli,
    /// Target normal restitution `e_n` (dimensionless, `(0, 1]`); sets both dashpots.
    pub restitution: f64,
    /// Friction coefficient `μ` (dimensionless, ≥ 0).
    pub friction: f64,
    /// Whether the tangential dashpot is on (LIGGGHTS `tangential_damping`, default on).
    pub tangential_damping: bool,
    /// Order of the tangential update and torque lever arm.
    pub ordering: TangentialOrdering,
    /// Weighting of the first shear increment of a contact.
    pub first_increment: FirstIncrement,
    /// What the Coulomb bound is taken of.
    pub bound: FrictionBound,
    /// Coefficient of rolling friction `μ_r` (dimensionless, ≥ 0) of the constant
    /// directional torque `−μ_r R* F_ne ω_r/|ω_r|` with the elastic Hertz force `F_ne`
    /// ([`ConstantDirectionalTorque`]); 0 (no rolling resistance) by default.
    #[serde(default)]
    pub rolling_friction: f64,
}

impl HertzMindlinParameters {
    fn with_moduli(moduli: ElasticModuli, restitution: f64, friction: f64) -> Self {
        Self {
            moduli,
            restitution,
            friction,
            tangential_damping: true,
            ordering: TangentialOrdering::default(),
            first_increment: FirstIncrement::default(),
            bound: FrictionBound::default(),
            rolling_friction: 0.0,
        }
    }

    /// Contact between materials `first` and `second` (Young's moduli in pressure units),
    /// restitution `e_n` and friction `μ`; tangential dashpot on, Luding's order.
    pub fn from_materials(first: ElasticMaterial, second: ElasticMaterial, restitution: f64, friction: f64) -> Self {
        Self::with_moduli(ElasticModuli::Materials { first, second }, restitution, friction)
    }

    /// Contact with effective moduli `E*` and `G*` (pressure) given directly, restitution
    /// `e_n` and friction `μ`; tangential dashpot on, Luding's order.
    pub fn from_effective_moduli(
        effective_modulus: f64,
        effective_shear_modulus: f64,
        restitution: f64,
        friction: f64,
    ) -> Self {
        Self::with_moduli(
            ElasticModuli::Effective { effective_modulus, effective_shear_modulus },
            restitution,
            friction,
        )
    }

    /// The effective moduli `(E*, G*)` (pressure), after checking the elastic constants.
    pub fn effective_moduli(&self) -> Result<(f64, f64), ParameterError> {
        match self.moduli {
            ElasticModuli::Materials { first, second } => {
                first.validate("youngs_modulus_1", "poisson_ratio_1")?;
                second.validate("youngs_modulus_2", "poisson_ratio_2")?;
                Ok((effective_modulus(&first, &second), effective_shear_modulus(&first, &second)))
            }
            ElasticModuli::Effective { effective_modulus, effective_shear_modulus } => {
                check("effective_modulus", effective_modulus, effective_modulus > 0.0, "E* > 0 (pressure)")?;
                check(
                    "effective_shear_modulus",
                    effective_shear_modulus,
                    effective_shear_modulus > 0.0,
                    "G* > 0 (pressure)",
                )?;
                Ok((effective_modulus, effective_shear_modulus))
            }
        }
    }

    /// Builds the contact law, checking every parameter; errors name the offending one.
    pub fn build(&self) -> Result<HertzMindlin, ParameterError> {
        let (e_star, g_star) = self.effective_moduli()?;
        let normal = HertzNormal::new(e_star, self.restitution)?;
        let mut tangential = MindlinTangential::new(g_star, self.restitution, self.friction)?;
        tangential.damping = self.tangential_damping;
        tangential.ordering = self.ordering;
        tangential.first_increment = self.first_increment;
        tangential.bound = self.bound;
        let rolling = ConstantDirectionalTorque::new(self.rolling_friction)?;
        Ok(Composite { normal, tangential, rolling })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ContactModel;
    use approx::assert_relative_eq;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    const E_STAR: f64 = 5.0e8;
    const G_STAR: f64 = 2.0e8;

    /// Independent `2√(5/6)|ln e|/√(ln² e + π²)`.
    fn liggghts_factor(e: f64) -> f64 {
        let l = e.ln();
        2.0 * (5.0f64 / 6.0).sqrt() * l.abs() / (l * l + PI * PI).sqrt()
    }

    fn model(e: f64, mu: f64) -> HertzMindlin {
        HertzMindlinParameters::from_effective_moduli(E_STAR, G_STAR, e, mu).build().unwrap()
    }

    /// The spring energies the energy ledger reads: the normal one is the work of the elastic
    /// force from first touch (Simpson's rule on `(4/3) E* √R* x^{3/2}`, written out here),
    /// the tangential one `k_t |ξ|²/2` with Mindlin's `k_t = 8 G* √(R* δ)`.
    #[test]
    fn elastic_energies_are_the_springs_work() {
        let law = model(0.8, 0.5);
        for (r, d) in [(0.25f64, 1e-4f64), (0.5, 3e-5), (0.1, 2e-3)] {
            let force = |x: f64| 4.0 / 3.0 * E_STAR * r.sqrt() * x.powf(1.5);
            let n = 2000;
            let h = d / n as f64;
            let simpson: f64 = (0..=n)
                .map(|k| {
                    let weight = if k == 0 || k == n {
                        1.0
                    } else if k % 2 == 1 {
                        4.0
                    } else {
                        2.0
                    };
                    weight * force(k as f64 * h)
                })
                .sum::<f64>()
                * h
                / 3.0;
            let mut c = ContactState::head_on(d, 0.5, r, 1e-6);
            c.normal_velocity = 0.3;
            let spring = TangentialSpring { displacement: crate::Vec3::new(0.0, 1.0e-5, -2.0e-5), started: true };
            let stored = law.elastic_energy(&c, &spring).expect("Hertz-Mindlin gives it");
            assert_relative_eq!(stored.normal, simpson, max_relative = 1e-6);
            let k_t = 8.0 * G_STAR * (r * d).sqrt();
            assert_relative_eq!(stored.tangential, 0.5 * k_t * 5.0e-10, max_relative = 1e-12);
        }
    }

    #[test]
    fn elastic_force_and_incremental_stiffness() {
        let law = model(1.0, 0.5).normal;
        for (r, d) in [(0.25f64, 1e-4f64), (0.5, 3e-5), (0.1, 2e-3)] {
            let f = 4.0 / 3.0 * E_STAR * r.sqrt() * d.powf(1.5);
            assert_relative_eq!(law.elastic_force(r, d), f, max_relative = 1e-13);
            let c = ContactState::head_on(d, 0.5, r, 1e-6);
            assert_relative_eq!(law.normal_force(&c), f, max_relative = 1e-13);
            // S_n = dF_ne/dδ by a central difference.
            let h = d * 1e-5;
            let fd = (law.elastic_force(r, d + h) - law.elastic_force(r, d - h)) / (2.0 * h);
            assert_relative_eq!(law.stiffness(r, d), fd, max_relative = 1e-8);
            assert_relative_eq!(law.stiffness(r, d), 2.0 * E_STAR * (r * d).sqrt(), max_relative = 1e-13);
        }
        assert_eq!(law.elastic_force(0.25, -1e-5), 0.0);
    }

    #[test]
    fn normal_damping_matches_formula() {
        for e in [0.3, 0.7, 0.9, 0.99] {
            let law = model(e, 0.5).normal;
            let (m, r, d, v) = (0.5f64, 0.25f64, 1e-4f64, -2.5f64);
            let beta = e.ln() / (e.ln().powi(2) + PI * PI).sqrt();
            let s_n = 2.0 * E_STAR * (r * d).sqrt();
            let c_n = 2.0 * (5.0f64 / 6.0).sqrt() * beta.abs() * (s_n * m).sqrt();
            assert_relative_eq!(law.damping_coefficient(m, r, d), c_n, max_relative = 1e-13);
            let mut c = ContactState::head_on(d, m, r, 1e-6);
            c.normal_velocity = v;
            let f_ne = 4.0 / 3.0 * E_STAR * r.sqrt() * d.powf(1.5);
            assert_relative_eq!(law.normal_force(&c), f_ne + c_n * v, max_relative = 1e-12);
        }
        assert_eq!(model(1.0, 0.5).normal.damping_coefficient(0.5, 0.25, 1e-4), 0.0);
    }

    #[test]
    fn identical_materials_mixing_and_stiffness_ratio() {
        for nu in [-0.5, 0.0, 0.22, 0.4, 0.5] {
            let e = 7.0e8;
            let mat = ElasticMaterial { youngs_modulus: e, poisson_ratio: nu };
            let p = HertzMindlinParameters::from_materials(mat, mat, 0.9, 0.5);
            let (e_star, g_star) = p.effective_moduli().unwrap();
            assert_relative_eq!(e_star, e / (2.0 * (1.0 - nu * nu)), max_relative = 1e-14);
            assert_relative_eq!(g_star, e / (4.0 * (2.0 - nu) * (1.0 + nu)), max_relative = 1e-14);
            let m = p.build().unwrap();
            let (r, d) = (0.25, 1e-4);
            let ratio = m.tangential.stiffness(r, d) / m.normal.stiffness(r, d);
            assert_relative_eq!(ratio, 2.0 * (1.0 - nu) / (2.0 - nu), max_relative = 1e-13);
            if nu == 0.4 {
                assert_relative_eq!(ratio, 0.75, max_relative = 1e-13);
            }
        }
    }

    #[test]
    fn different_materials_mixing_is_symmetric_sum_of_compliances() {
        let glass = ElasticMaterial { youngs_modulus: 1.0e9, poisson_ratio: 0.22 };
        let steel = ElasticMaterial { youngs_modulus: 3.0e9, poisson_ratio: 0.3 };
        let e_star = 1.0 / ((1.0 - 0.22f64.powi(2)) / 1.0e9 + (1.0 - 0.3f64.powi(2)) / 3.0e9);
        let g_star = 1.0 / (2.0 * 1.78 * 1.22 / 1.0e9 + 2.0 * 1.7 * 1.3 / 3.0e9);
        assert_relative_eq!(effective_modulus(&glass, &steel), e_star, max_relative = 1e-14);
        assert_relative_eq!(effective_modulus(&steel, &glass), e_star, max_relative = 1e-14);
        assert_relative_eq!(effective_shear_modulus(&glass, &steel), g_star, max_relative = 1e-14);
        assert_relative_eq!(effective_shear_modulus(&steel, &glass), g_star, max_relative = 1e-14);
    }

    #[test]
    fn tangential_damping_and_secant_form() {
        let (m, r, d) = (0.5f64, 0.25f64, 1e-4f64);
        for e in [0.5, 0.9] {
            let law = model(e, 0.5).tangential;
            let s_t = 8.0 * G_STAR * (r * d).sqrt();
            assert_relative_eq!(law.stiffness(r, d), s_t, max_relative = 1e-13);
            assert_relative_eq!(
                law.damping_coefficient(m, r, d),
                liggghts_factor(e) * (s_t * m).sqrt(),
                max_relative = 1e-13
            );
            let mut off = law;
            off.damping = false;
            assert_eq!(off.damping_coefficient(m, r, d), 0.0);
        }
        // Secant form: a stored spring with no slip gives −S_t(δ) ξ, so quadrupling δ at fixed ξ
        // doubles the force.
        let law = model(1.0, 10.0);
        let xi = Vec3::new(1e-7, 0.0, 0.0);
        let mut forces = Vec::new();
        for d in [1e-4, 4e-4] {
            let c = ContactState::head_on(d, m, r, 1e-6);
            let mut h = TangentialSpring { displacement: xi, started: true };
            let f = law.force(&c, &mut h);
            assert!(!f.sliding);
            assert_relative_eq!(f.tangential.x, -8.0 * G_STAR * (r * d).sqrt() * 1e-7, max_relative = 1e-12);
            assert_eq!(h.displacement, xi);
            forces.push(f.tangential.x);
        }
        assert_relative_eq!(forces[1] / forces[0], 2.0, max_relative = 1e-12);
    }

    /// Integrates `m* δ'' = −F_n(δ, δ')` from `δ = 0`, `δ' = v` with velocity Verlet (the force
    /// evaluated at the predicted velocity `v + a Δt`) until the bodies separate. Returns the
    /// measured restitution `−δ'_out/v` and contact duration, both interpolated to `δ = 0`.
    fn collide(model: &HertzMindlin, m: f64, r: f64, v: f64, steps_per_contact: f64) -> (f64, f64) {
        let dt = model.contact_time(m, r, v) / steps_per_contact;
        let force = |d: f64, dd: f64| {
            if d > 0.0 {
                let mut c = ContactState::head_on(d, m, r, dt);
                c.normal_velocity = dd;
                model.force(&c, &mut TangentialSpring::default()).normal
            } else {
                0.0
            }
        };
        let (mut d, mut dd, mut t) = (0.0f64, v, 0.0f64);
        let mut a = -force(d, dd) / m;
        loop {
            let d_new = d + dd * dt + 0.5 * a * dt * dt;
            let a_new = -force(d_new, dd + a * dt) / m;
            let dd_new = dd + 0.5 * (a + a_new) * dt;
            if d_new <= 0.0 && t > 0.0 {
                let s = d / (d - d_new);
                return (-(dd + s * (dd_new - dd)) / v, t + s * dt);
            }
            (d, dd, a, t) = (d_new, dd_new, a_new, t + dt);
            assert!(t < 100.0 * dt * steps_per_contact, "no separation");
        }
    }

    #[test]
    fn elastic_collision_restitution_and_duration() {
        let hm = model(1.0, 0.5);
        for (m, r, v) in [(0.5, 0.25, 1.0), (1.0, 0.5, 4.2555), (0.5, 0.25, 0.05)] {
            let (e, t_c) = collide(&hm, m, r, v, 4000.0);
            let estimate = 2.87 * (m * m / (r * E_STAR * E_STAR * v)).powf(0.2);
            assert!((e - 1.0).abs() < 1e-4, "e = {e}");
            assert_relative_eq!(t_c, estimate, max_relative = 0.01);
            // The exact elastic constant is 2(15/16)^{2/5} ∫₀¹(1 − x^{5/2})^{−1/2}dx = 2.8683.
            assert_relative_eq!(t_c / estimate, 2.8683 / 2.87, max_relative = 2e-4);
            assert_relative_eq!(hm.contact_time(m, r, v), estimate, max_relative = 1e-14);
        }
    }

    /// The Tsuji / LIGGGHTS dashpot grows as `δ^{1/4}`, which makes the head-on equation
    /// scale-free: with the step a fixed fraction of the contact time the dimensionless
    /// trajectory is the same at every speed, so the restitution agrees to rounding over a
    /// factor 100 in speed and for pair and wall masses. The `√(5/6)` calibration is exact for
    /// this form (Antypov & Elliott 2011), so the only error left is the integrator's:
    /// measured `e = 0.9000052` (target 0.9) and `0.5000174` (target 0.5) at 4000 steps per
    /// contact, `0.9000007` and `0.5000024` at 16000 (the error shrinks with Δt; the dashpot
    /// sees the predicted velocity `v + a Δt`). Tolerance `1e-4`, five times the larger of them.
    #[test]
    fn damped_collision_restitution() {
        for target in [0.9, 0.5] {
            let hm = model(target, 0.5);
            let (e_ref, t_ref) = collide(&hm, 0.5, 0.25, 1.0, 4000.0);
            for (m, r, v) in [(0.5, 0.25, 0.1), (0.5, 0.25, 10.0), (1.0, 0.5, 4.2555)] {
                let (e, t_c) = collide(&hm, m, r, v, 4000.0);
                assert_relative_eq!(e, e_ref, max_relative = 1e-9);
                // The contact time scales with v^{-1/5} exactly, as the elastic estimate does.
                assert_relative_eq!(
                    t_c / hm.contact_time(m, r, v),
                    t_ref / hm.contact_time(0.5, 0.25, 1.0),
                    max_relative = 1e-9
                );
            }
            assert_relative_eq!(e_ref, target, max_relative = 1e-4);
        }
        // The dashpot lengthens the contact beyond the elastic estimate: measured +1.05 % at
        // e = 0.9, so the estimate is an underestimate for damped contacts.
        let hm = model(0.9, 0.5);
        let (_, t_c) = collide(&hm, 0.5, 0.25, 1.0, 4000.0);
        let ratio = t_c / hm.contact_time(0.5, 0.25, 1.0);
        assert!(ratio > 1.0 && ratio < 1.02, "t_c / estimate = {ratio}");
    }

    #[test]
    fn contact_time_at_zero_speed_is_infinite() {
        let hm = model(0.9, 0.5);
        assert_eq!(hm.contact_time(0.5, 0.25, 0.0), f64::INFINITY);
        assert_eq!(hm.contact_time(0.5, 0.25, -1.0), f64::INFINITY);
        assert_eq!(hm.contact_time(0.5, 0.25, f64::NAN), f64::INFINITY);
        assert!(hm.contact_time(0.5, 0.25, 1e-12).is_finite());
    }

    #[test]
    fn lever_arms() {
        let mut p = HertzMindlinParameters::from_effective_moduli(E_STAR, G_STAR, 0.9, 0.5);
        assert_eq!(p.build().unwrap().lever_arm(0.5, 0.01), 0.495);
        p.ordering = TangentialOrdering::LammpsClassic;
        assert_eq!(p.build().unwrap().lever_arm(0.5, 0.01), 0.5);
    }

    #[test]
    fn rejects_bad_parameters_by_name() {
        let good = ElasticMaterial { youngs_modulus: 1.0e9, poisson_ratio: 0.3 };
        let name = |p: HertzMindlinParameters| p.build().unwrap_err().to_string();
        let bad_e = ElasticMaterial { youngs_modulus: 0.0, ..good };
        assert!(name(HertzMindlinParameters::from_materials(bad_e, good, 0.9, 0.5)).contains("youngs_modulus_1"));
        assert!(name(HertzMindlinParameters::from_materials(good, bad_e, 0.9, 0.5)).contains("youngs_modulus_2"));
        for nu in [-1.0, 0.51, f64::NAN] {
            let bad_nu = ElasticMaterial { poisson_ratio: nu, ..good };
            assert!(name(HertzMindlinParameters::from_materials(good, bad_nu, 0.9, 0.5)).contains("poisson_ratio_2"));
        }
        let half = ElasticMaterial { poisson_ratio: 0.5, ..good };
        assert!(HertzMindlinParameters::from_materials(half, half, 0.9, 0.5).build().is_ok());
        for e in [0.0, 1.01, -0.5] {
            assert!(name(HertzMindlinParameters::from_materials(good, good, e, 0.5)).contains("restitution"));
        }
        assert!(name(HertzMindlinParameters::from_materials(good, good, 0.9, -0.1)).contains("mu"));
        assert!(name(HertzMindlinParameters::from_effective_moduli(-1.0, 1.0, 0.9, 0.5)).contains("effective_modulus"));
        assert!(
            name(HertzMindlinParameters::from_effective_moduli(1.0, 0.0, 0.9, 0.5)).contains("effective_shear_modulus")
        );
        assert!(HertzMindlinParameters::from_effective_moduli(1.0, 1.0, 1.0, 0.0).build().is_ok());
    }

    fn unit(v: [f64; 3]) -> Option<Vec3> {
        let v = Vec3::new(v[0], v[1], v[2]);
        let n = v.norm();
        (n > 1e-3).then(|| v / n)
    }

    prop_compose! {
        fn contact_strategy()(
            normal in prop::array::uniform3(-1.0f64..1.0),
            overlap in 1e-7f64..1e-3,
            normal_velocity in -5.0f64..5.0,
            slip in prop::array::uniform3(-10.0f64..10.0),
            effective_mass in 0.1f64..2.0,
            effective_radius in 0.1f64..1.0,
            dt_exp in -7.0f64..-4.0,
        ) -> Option<ContactState> {
            let n = unit(normal)?;
            let slip = Vec3::new(slip[0], slip[1], slip[2]);
            Some(ContactState {
                normal: n,
                normal_overlap: overlap,
                normal_velocity,
                slip_velocity: slip - slip.dot(&n) * n,
                effective_mass,
                effective_radius,
                dt: 10f64.powf(dt_exp),
                ..ContactState::head_on(0.0, 1.0, effective_radius, 0.0)
            })
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]

        /// |F_t| <= μ|F_n| always; equality (and sliding) whenever the trial force exceeds the
        /// limit, and exactly the trial force below it. The trial force is written out here
        /// independently (Luding rotation, increment, −S_t ξ − c_t v_s).
        #[test]
        fn coulomb_bound(
            contact in contact_strategy(),
            mu in 0.0f64..1.0,
            e in 0.3f64..1.0,
            damping in any::<bool>(),
            history in prop::array::uniform3(-1e-4f64..1e-4),
        ) {
            let Some(contact) = contact else { return Ok(()) };
            let mut p = HertzMindlinParameters::from_effective_moduli(E_STAR, G_STAR, e, mu);
            p.tangential_damping = damping;
            let hm = p.build().unwrap();
            let n = contact.normal;
            let stored = Vec3::new(history[0], history[1], history[2]);
            let mut h = TangentialSpring { displacement: stored, started: true };
            let f = hm.force(&contact, &mut h);

            let (m, r, d) = (contact.effective_mass, contact.effective_radius, contact.normal_overlap);
            let a = (r * d).sqrt();
            let elastic = 4.0 / 3.0 * E_STAR * r.sqrt() * d.powf(1.5);
            let dashpot = liggghts_factor(e) * (2.0 * E_STAR * a * m).sqrt() * contact.normal_velocity;
            let f_n = elastic + dashpot;
            // Where the dashpot nearly cancels the spring, F_n carries the rounding of the two
            // terms, not of itself: the bounds below allow that much (a few ulp of each).
            let rounding = mu * 1e-12 * (elastic.abs() + dashpot.abs());
            prop_assert!((f.normal - f_n).abs() <= 1e-9 * f_n.abs().max(1e-300));
            let s_t = 8.0 * G_STAR * a;
            let c_t = if damping { liggghts_factor(e) * (s_t * m).sqrt() } else { 0.0 };
            let rotated = {
                let t = stored - stored.dot(&n) * n;
                if t.norm() > 0.0 { t * (stored.norm() / t.norm()) } else { t }
            };
            let xi = rotated + contact.slip_velocity * contact.dt;
            let trial = -s_t * xi - c_t * contact.slip_velocity;
            let limit = mu * f_n.abs();
            let ft = f.tangential.norm();
            prop_assert!(ft <= limit * (1.0 + 1e-12) + rounding + 1e-300);
            if trial.norm() > limit * (1.0 + 1e-9) + rounding {
                prop_assert!(f.sliding);
                prop_assert!((ft - limit).abs() <= 1e-9 * limit.max(1e-300) + rounding);
                if limit > 0.0 {
                    prop_assert!((f.tangential / ft - trial / trial.norm()).norm() < 1e-9);
                    // The spring is reset so that −S_t ξ − c_t v_s is the capped force.
                    let reset = -s_t * h.displacement - c_t * contact.slip_velocity;
                    prop_assert!((reset - f.tangential).norm() <= 1e-9 * limit);
                }
            } else if trial.norm() < limit * (1.0 - 1e-9) - rounding {
                prop_assert!(!f.sliding);
                prop_assert!((f.tangential - trial).norm() <= 1e-9 * trial.norm().max(1e-300));
            }
            prop_assert!(f.tangential.dot(&n).abs() <= 1e-9 * ft.max(1e-300));
        }
    }
}
