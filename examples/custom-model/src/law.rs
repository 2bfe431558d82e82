//! A contact law written outside the engine's crates: linear spring–dashpot normal force,
//! an incremental tangential spring with Coulomb truncation kept in a history type of our own
//! (serde-serialisable, so that runs of scenario files with it checkpoint and resume), and a
//! *viscous* rolling couple
//! `C = −η_r ω_r`, a law the built-in models do not have.

use dem_contact::{ContactForce, ContactModel, ContactState, Vec3};

/// The per-contact memory: the tangential spring's displacement (length). The engine needs
/// only `Copy + Default + Debug + PartialEq + Send + Sync`; `Serialize`/`Deserialize` are for
/// the checkpoints of scenario runs (module `scenario`).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ShearSpring {
    /// Spring displacement `ξ` (length), kept in the tangent plane.
    pub displacement: Vec3,
}

/// Linear spring–dashpot with a tangential spring and a viscous rolling couple.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViscousRollingLaw {
    /// Normal stiffness `k_n` (force per length).
    pub normal_stiffness: f64,
    /// Damping ratio `ζ` of the normal dashpot (dimensionless): `c_n = 2ζ√(k_n m*)`.
    pub damping_ratio: f64,
    /// Tangential stiffness `k_t` (force per length).
    pub tangential_stiffness: f64,
    /// Coulomb friction coefficient `μ` (dimensionless).
    pub friction: f64,
    /// Rolling viscosity `η_r` (force × length × time): the couple on body i is
    /// `C = −η_r ω_r`, `ω_r` the relative spin less its twisting part along `n̂`.
    pub rolling_viscosity: f64,
}

impl ViscousRollingLaw {
    /// A law with normal restitution `e_n` (`0 < e_n ≤ 1`) for stiffness `k_n`: the damping
    /// ratio `ζ = −ln e_n / √(π² + ln² e_n)` of the linear oscillator.
    pub fn with_restitution(
        normal_stiffness: f64,
        restitution: f64,
        stiffness_ratio: f64,
        friction: f64,
        rolling_viscosity: f64,
    ) -> Self {
        let log = restitution.ln();
        Self {
            normal_stiffness,
            damping_ratio: -log / (std::f64::consts::PI.powi(2) + log * log).sqrt(),
            tangential_stiffness: stiffness_ratio * normal_stiffness,
            friction,
            rolling_viscosity,
        }
    }

    fn damping(&self, effective_mass: f64) -> f64 {
        2.0 * self.damping_ratio * (self.normal_stiffness * effective_mass).sqrt()
    }
}

impl ContactModel for ViscousRollingLaw {
    type History = ShearSpring;

    fn force(&self, contact: &ContactState, history: &mut ShearSpring) -> ContactForce {
        let n = contact.normal;
        let normal = self.normal_stiffness * contact.normal_overlap
            + self.damping(contact.effective_mass) * contact.normal_velocity;
        // Incremental spring: add v_s Δt, then rotate it back into the current tangent plane
        // (drop the normal part, keep the length), as the contact normal turns.
        let mut spring = history.displacement + contact.slip_velocity * contact.dt;
        let length = spring.norm();
        spring -= spring.dot(&n) * n;
        let in_plane = spring.norm();
        if in_plane > 0.0 {
            spring *= length / in_plane;
        }
        let mut tangential = -self.tangential_stiffness * spring;
        let bound = self.friction * normal.abs();
        let sliding = tangential.norm() > bound;
        if sliding {
            // Coulomb: the force is cut to μ|F_n| and the spring to the length that gives it.
            tangential *= bound / tangential.norm();
            spring = -tangential / self.tangential_stiffness;
        }
        history.displacement = spring;
        let rolling = contact.relative_spin - contact.relative_spin.dot(&n) * n;
        ContactForce::new(normal, tangential, sliding).with_couple(-self.rolling_viscosity * rolling)
    }

    fn contact_time(&self, effective_mass: f64, _effective_radius: f64, _impact_speed: f64) -> f64 {
        // Damped linear oscillator: t_c = π/√(k/m* − (c/2m*)²).
        let c = self.damping(effective_mass);
        let omega_sq = self.normal_stiffness / effective_mass - (c / (2.0 * effective_mass)).powi(2);
        std::f64::consts::PI / omega_sq.sqrt()
    }
}
