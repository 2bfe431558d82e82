//! Binary collisions: the bodies, the derived quantities of the paper, and the trait of
//! operators that map pre-collision to post-collision velocities directly (hard-sphere
//! rules such as Walton's).
//!
//! Conventions (docs/physics.md §4 and §7.1):
//! * `normal` points from the first body to the second; for a sphere–wall collision the sphere
//!   is the first body and the wall the second (a wall is a body with zero inverse mass and
//!   inertia, and zero radius);
//! * the contact-point velocity of the first body relative to the second is
//!   `g = v₁ − v₂ + (R₁ω₁ + R₂ω₂) × n̂`; it approaches while `g·n̂ > 0`;
//! * `v_n = |g·n̂|` and `v_s = |g_t|` before the collision; `k̂_s = g_t/|g_t|`;
//! * `β = −(g_t*·k̂_s)/v_s` with the *pre*-collision direction, `e_n = −(g*·n̂)/(g·n̂)`;
//! * `ψ₁ = κ v_s/(μ v_n)`, `ψ₂ = −β ψ₁`, `X = (7/2) μ (1 + e_n) v_n/v_s` with the nominal
//!   `e_n`.
//!
//! (docs/physics.md §7.1 writes the slip of j relative to i, `v_j − v_i + …`; for a pair that is
//! `−g`, with the same magnitudes, so every quantity above is the same; for a wall, where
//! docs/physics.md takes the wall as i, it is `g` itself.)

use crate::Vec3;
use serde::{Deserialize, Serialize};

/// One body of a binary collision at an instant.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CollisionBody {
    /// Centre velocity (length/time); for a wall, the wall's velocity.
    pub velocity: Vec3,
    /// Angular velocity (1/time); zero for a wall.
    pub angular_velocity: Vec3,
    /// Radius (length); 0 for a wall (its contact point has no lever arm).
    pub radius: f64,
    /// `1/m` (1/mass); 0 for a wall.
    pub inverse_mass: f64,
    /// `1/I` (1/(mass length²)); 0 for a wall.
    pub inverse_inertia: f64,
}

impl CollisionBody {
    /// A solid sphere (`I = (2/5) m R²`) of radius `radius` and mass `mass`.
    pub fn solid_sphere(radius: f64, mass: f64, velocity: Vec3, angular_velocity: Vec3) -> Self {
        Self {
            velocity,
            angular_velocity,
            radius,
            inverse_mass: 1.0 / mass,
            inverse_inertia: 1.0 / (0.4 * mass * radius * radius),
        }
    }

    /// A wall moving with velocity `velocity`: infinite mass and inertia, no spin.
    pub fn wall(velocity: Vec3) -> Self {
        Self { velocity, angular_velocity: Vec3::zeros(), radius: 0.0, inverse_mass: 0.0, inverse_inertia: 0.0 }
    }

    /// Whether this body is a wall (infinite mass).
    pub fn is_wall(&self) -> bool {
        self.inverse_mass == 0.0
    }
}

/// Velocity of the first body's contact point relative to the second's, `g` (length/time),
/// with lever arms equal to the radii.
pub fn contact_velocity(first: &CollisionBody, second: &CollisionBody, normal: &Vec3) -> Vec3 {
    first.velocity - second.velocity
        + (first.radius * first.angular_velocity + second.radius * second.angular_velocity).cross(normal)
}

/// Normal and tangential effective masses of a contact (mass): `1/m* = 1/m₁ + 1/m₂` and
/// `1/m_t = 1/m* + R₁²/I₁ + R₂²/I₂` (docs/physics.md notation). `m*/m_t = 7/2` for solid spheres.
pub fn effective_masses(first: &CollisionBody, second: &CollisionBody) -> (f64, f64) {
    let inv_normal = first.inverse_mass + second.inverse_mass;
    let inv_tangential = inv_normal
        + first.radius * first.radius * first.inverse_inertia
        + second.radius * second.radius * second.inverse_inertia;
    (1.0 / inv_normal, 1.0 / inv_tangential)
}

/// The result of an operator's collision.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CollisionOutcome {
    /// First body after the collision.
    pub first: CollisionBody,
    /// Second body after the collision.
    pub second: CollisionBody,
    /// True if the contact stuck (the tangential impulse fitted inside the friction cone).
    pub sticking: bool,
}

/// A rule that maps pre- to post-collision velocities directly, without forces.
pub trait CollisionOperator {
    /// Collides `first` with `second` along `normal` (unit, from first to second), which
    /// must be approaching (`g·n̂ > 0`).
    fn collide(&self, first: &CollisionBody, second: &CollisionBody, normal: &Vec3) -> CollisionOutcome;
}

/// The paper's quantities of one binary collision (docs/physics.md §7.1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CollisionQuantities {
    /// Normal approach speed `|g·n̂|` before (length/time).
    pub v_n: f64,
    /// Slip speed `|g_t|` before (length/time).
    pub v_s: f64,
    /// Post-collision slip projected on the pre-collision slip direction, `g_t*·k̂_s`
    /// (length/time, signed): `β = −v_s_post/v_s`.
    pub v_s_post: f64,
    /// Tangential coefficient of restitution `β` (dimensionless, in [−1, 1] for passive
    /// contacts).
    pub beta: f64,
    /// Measured normal restitution `−(g*·n̂)/(g·n̂)`.
    pub e_n_measured: f64,
    /// `ψ₁ = κ v_s/(μ v_n)`.
    pub psi1: f64,
    /// `ψ₂ = −β ψ₁`.
    pub psi2: f64,
    /// `X = (7/2) μ (1 + e_n) v_n/v_s` with the nominal `e_n`.
    pub x: f64,
}

impl CollisionQuantities {
    /// Computes the quantities from the states before and after a collision along `normal`,
    /// for stiffness ratio `kappa`, friction `mu` and nominal restitution `restitution`.
    /// A head-on collision (`v_s = 0`) gives `β = 0`, `ψ₁ = ψ₂ = 0` and `X = ∞`.
    #[allow(clippy::too_many_arguments)]
    pub fn measure(
        before: (&CollisionBody, &CollisionBody),
        after: (&CollisionBody, &CollisionBody),
        normal: &Vec3,
        kappa: f64,
        mu: f64,
        restitution: f64,
    ) -> Self {
        let g = contact_velocity(before.0, before.1, normal);
        let g_post = contact_velocity(after.0, after.1, normal);
        let g_n = g.dot(normal);
        let g_t = g - g_n * normal;
        let v_n = g_n.abs();
        let v_s = g_t.norm();
        let g_t_post = g_post - g_post.dot(normal) * normal;
        let (v_s_post, beta) = if v_s > 0.0 {
            let k_s = g_t / v_s;
            let post = g_t_post.dot(&k_s);
            (post, -post / v_s)
        } else {
            (0.0, 0.0)
        };
        let psi1 = if mu > 0.0 && v_n > 0.0 { kappa * v_s / (mu * v_n) } else { f64::INFINITY };
        Self {
            v_n,
            v_s,
            v_s_post,
            beta,
            e_n_measured: if g_n != 0.0 { -g_post.dot(normal) / g_n } else { 0.0 },
            psi1,
            psi2: -beta * psi1,
            x: if v_s > 0.0 { 3.5 * mu * (1.0 + restitution) * v_n / v_s } else { f64::INFINITY },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn effective_mass_ratio_is_seven_halves() {
        let a = CollisionBody::solid_sphere(0.5, 1.0, Vec3::zeros(), Vec3::zeros());
        let b = CollisionBody::solid_sphere(0.3, 0.2, Vec3::zeros(), Vec3::zeros());
        let (m_n, m_t) = effective_masses(&a, &b);
        assert!((m_n / m_t - 3.5).abs() < 1e-12);
        let (m_n, m_t) = effective_masses(&a, &CollisionBody::wall(Vec3::zeros()));
        assert!((m_n - 1.0).abs() < 1e-15 && (m_t - 2.0 / 7.0).abs() < 1e-15);
    }

    /// The seed's wall example: v = (−100, 0, −50), ω = 2.5 î, d = 5 mm (R = 2.5e-3) gives a
    /// spin term +6.25e-3 ĵ relative to the wall (docs/physics.md §7.1: with the wall as body i
    /// there, its slip of the sphere relative to the wall is exactly our `g`).
    #[test]
    fn seed_wall_example_slip() {
        let s = CollisionBody::solid_sphere(2.5e-3, 1.0, Vec3::new(-100.0, 0.0, -50.0), Vec3::new(2.5, 0.0, 0.0));
        let n = Vec3::new(0.0, 0.0, -1.0);
        let g = contact_velocity(&s, &CollisionBody::wall(Vec3::zeros()), &n);
        assert!((g.y - 6.25e-3).abs() < 1e-15, "{g}");
        assert!((g.dot(&n) - 50.0).abs() < 1e-12);
    }

    #[test]
    fn quantities_of_a_reversed_slip() {
        let n = Vec3::z();
        let wall = CollisionBody::wall(Vec3::zeros());
        let before = CollisionBody::solid_sphere(0.5, 1.0, Vec3::new(2.0, 0.0, 1.0), Vec3::zeros());
        // After: normal velocity reversed with e = 0.9, slip reversed to −1 (β = 0.5).
        let after = CollisionBody::solid_sphere(0.5, 1.0, Vec3::new(-1.0, 0.0, -0.9), Vec3::zeros());
        let q = CollisionQuantities::measure((&before, &wall), (&after, &wall), &n, 0.75, 0.5, 0.9);
        assert!((q.v_n - 1.0).abs() < 1e-15 && (q.v_s - 2.0).abs() < 1e-15);
        assert!((q.beta - 0.5).abs() < 1e-15 && (q.v_s_post + 1.0).abs() < 1e-15);
        assert!((q.e_n_measured - 0.9).abs() < 1e-15);
        assert!((q.psi1 - 0.75 * 2.0 / 0.5).abs() < 1e-15);
        assert!((q.psi2 + 0.5 * 3.0).abs() < 1e-15);
        assert!((q.x - 3.5 * 0.5 * 1.9 / 2.0).abs() < 1e-15);
    }
}
