//! Walton's hard-sphere collision operator (Walton 1993; Lun & Savage 1987; Foerster et al.
//! 1994; docs/physics.md §4).
//!
//! The operator maps pre- to post-collision velocities directly, with three parameters: the
//! normal restitution `e_n`, the tangential restitution of a sticking contact `β₀`, and the
//! Coulomb friction coefficient `μ`. With the conventions of [`crate::collision`]
//! (`n̂` from the first body to the second, `g = v₁ − v₂ + (R₁ω₁ + R₂ω₂) × n̂`, approach while
//! `g·n̂ > 0`, `g_n = (g·n̂) n̂`, `g_t = g − g_n`) the collision rules are
//!
//! * `n̂·g′ = −e_n n̂·g` and `g_t′ = −β g_t`;
//! * sticking if `m_t (1 + β₀)|g_t| ≤ μ m* (1 + e_n)|g_n|`, and then `β = β₀`;
//! * sliding otherwise: `|J_t| = μ|J_n|`, which gives `β = −1 + μ(1 + e_n)(m*/m_t)|g_n|/|g_t|`;
//!
//! that is, `β = min(β₀, −1 + X)` with `X = μ(1 + e_n)(m*/m_t) v_n/v_s` (`m*/m_t = 7/2` for
//! solid spheres, pair or wall, which is the paper's `X`).
//!
//! # Derivation of the update
//!
//! The first body's contact point sits at `r₁ = +R₁ n̂` from its centre, the second's at
//! `r₂ = −R₂ n̂`; their velocities are `v₁ + ω₁ × r₁ = v₁ + R₁ ω₁ × n̂` and
//! `v₂ + ω₂ × r₂ = v₂ − R₂ ω₂ × n̂`, whose difference is `g`. An impulse `J` on the first body
//! at `r₁`, and `−J` on the second at `r₂`, change the spins by `r₁ × J/I₁ = (R₁/I₁) n̂ × J`
//! and `r₂ × (−J)/I₂ = (R₂/I₂) n̂ × J`. Since `(n̂ × J) × n̂ = J_t`,
//! `Δg = J (1/m₁ + 1/m₂) + (R₁²/I₁ + R₂²/I₂) J_t`, so `Δg_n = J_n/m*` and `Δg_t = J_t/m_t`, and
//!
//! `J = −m*(1 + e_n) g_n − m_t(1 + β) g_t`,
//! `v₁′ = v₁ + J/m₁`, `v₂′ = v₂ − J/m₂`, `ω₁′ = ω₁ + (R₁/I₁) n̂ × J`, `ω₂′ = ω₂ + (R₂/I₂) n̂ × J`.
//!
//! A wall (the second body, zero inverse mass and inertia, radius 0) keeps its velocity.
//! Because the impulse acts at the contact point, each body's angular momentum about that
//! point, `I ω + m r_c × v` with `r_c` from the contact point to the centre, is unchanged;
//! linear momentum of a pair is conserved, and the kinetic energy changes by
//! `−½ m*(1 − e_n²) v_n² − ½ m_t(1 − β²) v_s²` (never positive for `β ∈ [−1, 1]`).

use crate::collision::{CollisionBody, CollisionOperator, CollisionOutcome, contact_velocity, effective_masses};
use crate::{ParameterError, Vec3, check};
use serde::{Deserialize, Serialize};

/// `m*/m_t` for solid spheres (`I = (2/5) m R²`), pair or wall: `1 + 1/K = 7/2`.
pub const SOLID_SPHERE_MASS_RATIO: f64 = 3.5;

/// Walton's three-parameter hard-sphere operator (`e_n`, `β₀`, `μ`).
///
/// Build it with [`WaltonOperator::new`], which checks the ranges; the fields are public for
/// reading and for struct-literal construction in trusted code.
///
/// Behaviour at the edges (no NaN, no panic, for finite input):
/// * bodies that are not approaching (`g·n̂ ≤ 0`, including a grazing `g·n̂ = 0`), or two
///   bodies that are both of infinite mass, are returned unchanged with `sticking = true`;
/// * a head-on collision (`g_t = 0`) sticks (`β = β₀`), but there is no tangential impulse to
///   apply, so only the normal velocities change;
/// * `β₀ = −1` or `μ = 0` give no tangential impulse at all.
///
/// # Example
///
/// The seed's Appendix-C wall example in reduced units (`d = m = 1`): a sphere hits a wall
/// below it with `v = (−100, 0, −50)` and no spin, `e_n = 0.95`, `μ = 0.5`. It slides, with
/// `X = (7/2)(0.5)(1.95)(50/100) = 1.70625`, so `β = 0.70625`.
///
/// ```
/// use dem_contact::{CollisionBody, CollisionOperator, Vec3, WaltonOperator};
///
/// let walton = WaltonOperator::new(0.95, 1.0, 0.5).unwrap();
/// let sphere = CollisionBody::solid_sphere(0.5, 1.0, Vec3::new(-100.0, 0.0, -50.0), Vec3::zeros());
/// let wall = CollisionBody::wall(Vec3::zeros());
/// let down = Vec3::new(0.0, 0.0, -1.0); // from the sphere to the wall
/// let out = walton.collide(&sphere, &wall, &down);
/// assert!(!out.sticking);
/// assert!((out.first.velocity.x + 51.25).abs() < 1e-12); // v_t′ = −51.25
/// assert!((out.first.velocity.z - 47.5).abs() < 1e-12); // −e_n v_n
/// assert!((0.5 * out.first.angular_velocity.norm() - 121.875).abs() < 1e-12); // |R ω′|
/// assert!((walton.beta_solid_spheres(50.0, 100.0) - 0.70625).abs() < 1e-15);
/// assert_eq!(out.second, wall); // the wall keeps its velocity
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct WaltonOperator {
    /// Normal coefficient of restitution `e_n` (dimensionless, in (0, 1]).
    pub restitution: f64,
    /// Tangential coefficient of restitution of a sticking contact `β₀` (dimensionless, in
    /// [−1, 1]): −1 is a perfectly smooth contact, +1 a perfectly rough elastic one.
    pub tangential_restitution: f64,
    /// Coulomb friction coefficient `μ` (dimensionless, ≥ 0).
    pub friction: f64,
}

/// The impulse of one Walton collision, as computed by [`WaltonOperator::impulse`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WaltonImpulse {
    /// Impulse on the first body (mass·length/time); the second body receives its negative.
    pub impulse: Vec3,
    /// Tangential restitution `β` applied (dimensionless): `β₀` when sticking (also for a
    /// head-on collision, where it has no effect), `−1 + X` when sliding.
    pub beta: f64,
    /// True if the contact stuck (`β = β₀`, the tangential impulse inside the friction cone).
    pub sticking: bool,
}

impl WaltonOperator {
    /// An operator with normal restitution `e_n ∈ (0, 1]`, sticking tangential restitution
    /// `β₀ ∈ [−1, 1]` and friction coefficient `μ ≥ 0` (all dimensionless, finite).
    pub fn new(restitution: f64, tangential_restitution: f64, friction: f64) -> Result<Self, ParameterError> {
        check("restitution", restitution, restitution > 0.0 && restitution <= 1.0, "0 < e_n <= 1")?;
        check(
            "tangential_restitution",
            tangential_restitution,
            (-1.0..=1.0).contains(&tangential_restitution),
            "-1 <= beta0 <= 1",
        )?;
        check("mu", friction, friction >= 0.0, "mu >= 0")?;
        Ok(Self { restitution, tangential_restitution, friction })
    }

    /// Whether a collision with normal approach speed `v_n` and slip speed `v_s` (both
    /// length/time; their absolute values are used) sticks, for the mass ratio
    /// `mass_ratio = m*/m_t` (dimensionless, [`SOLID_SPHERE_MASS_RATIO`] for solid spheres):
    /// `(1 + β₀) v_s ≤ μ (1 + e_n)(m*/m_t) v_n`. A head-on collision (`v_s = 0`) sticks.
    #[inline]
    pub fn sticks(&self, v_n: f64, v_s: f64, mass_ratio: f64) -> bool {
        (1.0 + self.tangential_restitution) * v_s.abs()
            <= self.friction * (1.0 + self.restitution) * mass_ratio * v_n.abs()
    }

    /// Tangential restitution `β = min(β₀, −1 + X)` (dimensionless) with
    /// `X = μ(1 + e_n)(m*/m_t) v_n/v_s`, for normal approach speed `v_n` and slip speed `v_s`
    /// (length/time; absolute values are used) and mass ratio `mass_ratio = m*/m_t`. The
    /// operator itself uses this with the bodies' actual `m*/m_t`. For `v_s = 0` it returns
    /// `β₀` (the collision sticks; `X = ∞`).
    #[inline]
    pub fn beta(&self, v_n: f64, v_s: f64, mass_ratio: f64) -> f64 {
        self.branch(v_n, v_s, mass_ratio).0
    }

    /// [`WaltonOperator::beta`] for solid spheres (`m*/m_t = 7/2`, pair or wall): the paper's
    /// closed form `β = min(β₀, −1 + (7/2) μ(1 + e_n) v_n/v_s)` (dimensionless).
    #[inline]
    pub fn beta_solid_spheres(&self, v_n: f64, v_s: f64) -> f64 {
        self.beta(v_n, v_s, SOLID_SPHERE_MASS_RATIO)
    }

    /// `(β, 1 + β, sticking)`: `β = β₀` exactly when sticking; when sliding `1 + β = X` is
    /// computed directly, so that a small `X` keeps its relative precision in the impulse.
    #[inline]
    fn branch(&self, v_n: f64, v_s: f64, mass_ratio: f64) -> (f64, f64, bool) {
        if self.sticks(v_n, v_s, mass_ratio) {
            (self.tangential_restitution, 1.0 + self.tangential_restitution, true)
        } else {
            // Sliding implies v_s > 0 (v_s = 0 always sticks), so the division is safe.
            let x = self.friction * (1.0 + self.restitution) * mass_ratio * v_n.abs() / v_s.abs();
            (x - 1.0, x, false)
        }
    }

    /// The impulse on `first` (mass·length/time) when it collides with `second` along
    /// `normal` (unit, from first to second), with the β used and whether it stuck. `None`
    /// when the bodies are not approaching (`g·n̂ ≤ 0`, or `g·n̂` not a number) or are both of
    /// infinite mass: there is nothing to apply.
    pub fn impulse(&self, first: &CollisionBody, second: &CollisionBody, normal: &Vec3) -> Option<WaltonImpulse> {
        let g = contact_velocity(first, second, normal);
        let g_n = g.dot(normal);
        // `g_n > 0` is false for NaN too, so non-finite input is returned unchanged.
        let approaching = g_n > 0.0;
        if !approaching || first.inverse_mass + second.inverse_mass <= 0.0 {
            return None;
        }
        let (m_n, m_t) = effective_masses(first, second);
        let g_t = g - g_n * normal;
        let (beta, one_plus_beta, sticking) = self.branch(g_n, g_t.norm(), m_n / m_t);
        let impulse = -m_n * (1.0 + self.restitution) * g_n * normal - m_t * one_plus_beta * g_t;
        Some(WaltonImpulse { impulse, beta, sticking })
    }
}

/// Applies impulse `j` to `first` at its contact point `+R₁ n̂` and `−j` to `second` at
/// `−R₂ n̂`.
pub(crate) fn apply(
    first: &CollisionBody,
    second: &CollisionBody,
    normal: &Vec3,
    j: &Vec3,
) -> (CollisionBody, CollisionBody) {
    let n_cross_j = normal.cross(j);
    let mut a = *first;
    let mut b = *second;
    a.velocity += first.inverse_mass * j;
    b.velocity -= second.inverse_mass * j;
    a.angular_velocity += (first.radius * first.inverse_inertia) * n_cross_j;
    b.angular_velocity += (second.radius * second.inverse_inertia) * n_cross_j;
    (a, b)
}

impl CollisionOperator for WaltonOperator {
    /// Walton's collision. Bodies that are not approaching (`g·n̂ ≤ 0`) or both of infinite
    /// mass come back unchanged with `sticking = true`.
    fn collide(&self, first: &CollisionBody, second: &CollisionBody, normal: &Vec3) -> CollisionOutcome {
        match self.impulse(first, second, normal) {
            Some(WaltonImpulse { impulse, sticking, .. }) => {
                let (a, b) = apply(first, second, normal, &impulse);
                CollisionOutcome { first: a, second: b, sticking }
            }
            None => CollisionOutcome { first: *first, second: *second, sticking: true },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::CollisionQuantities;
    use approx::assert_abs_diff_eq;
    use proptest::prelude::*;

    const TOL: f64 = 1e-12;

    fn vec3(a: f64) -> impl Strategy<Value = Vec3> {
        prop::array::uniform3(-a..a).prop_map(|c| Vec3::new(c[0], c[1], c[2]))
    }

    fn unit() -> impl Strategy<Value = Vec3> {
        (-1.0..1.0f64, 0.0..std::f64::consts::TAU).prop_map(|(c, phi)| {
            let s = (1.0 - c * c).sqrt();
            Vec3::new(s * phi.cos(), s * phi.sin(), c)
        })
    }

    /// A sphere of radius in [0.2, 1], mass in [0.1, 10], inertia `I = K m R²` with
    /// `K ∈ [0.1, 1]` (any inertia), and bounded velocity and spin.
    fn sphere() -> impl Strategy<Value = CollisionBody> {
        (0.2..1.0f64, 0.1..10.0f64, 0.1..1.0f64, vec3(5.0), vec3(5.0)).prop_map(|(r, m, k, v, w)| CollisionBody {
            velocity: v,
            angular_velocity: w,
            radius: r,
            inverse_mass: 1.0 / m,
            inverse_inertia: 1.0 / (k * m * r * r),
        })
    }

    fn solid_sphere() -> impl Strategy<Value = CollisionBody> {
        (0.2..1.0f64, 0.1..10.0f64, vec3(5.0), vec3(5.0))
            .prop_map(|(r, m, v, w)| CollisionBody::solid_sphere(r, m, v, w))
    }

    /// A second body: a sphere or a (moving) wall.
    fn partner(s: BoxedStrategy<CollisionBody>) -> impl Strategy<Value = CollisionBody> {
        prop_oneof![s, vec3(5.0).prop_map(CollisionBody::wall)]
    }

    fn operator() -> impl Strategy<Value = WaltonOperator> {
        (0.5..=1.0f64, -1.0..=1.0f64, 0.05..=1.0f64).prop_map(|(e, b, mu)| WaltonOperator::new(e, b, mu).unwrap())
    }

    /// Orients `n` so that the bodies approach: `g·n̂ = (v₁ − v₂)·n̂` (the spin term is
    /// perpendicular to `n̂`), so flipping `n̂` flips its sign.
    fn approaching(a: &CollisionBody, b: &CollisionBody, n: Vec3) -> Vec3 {
        if (a.velocity - b.velocity).dot(&n) < 0.0 { -n } else { n }
    }

    /// `g`, `g·n̂` and `g_t` recomputed by hand from the definition.
    fn slip(a: &CollisionBody, b: &CollisionBody, n: &Vec3) -> (f64, Vec3) {
        let g =
            a.velocity - b.velocity + a.radius * a.angular_velocity.cross(n) + b.radius * b.angular_velocity.cross(n);
        let g_n = g.dot(n);
        (g_n, g - g_n * n)
    }

    /// `(m*, m_t)` by hand: `1/m* = 1/m₁ + 1/m₂`, `1/m_t = 1/m* + R₁²/I₁ + R₂²/I₂`.
    fn masses(a: &CollisionBody, b: &CollisionBody) -> (f64, f64) {
        let inv_n = a.inverse_mass + b.inverse_mass;
        let inv_t = inv_n + a.radius.powi(2) * a.inverse_inertia + b.radius.powi(2) * b.inverse_inertia;
        (1.0 / inv_n, 1.0 / inv_t)
    }

    /// Kinetic energy of the bodies in the frame moving with `frame` (walls excluded).
    fn kinetic_energy(bodies: &[&CollisionBody], frame: &Vec3) -> f64 {
        bodies
            .iter()
            .filter(|b| !b.is_wall())
            .map(|b| {
                0.5 * (b.velocity - frame).norm_squared() / b.inverse_mass
                    + 0.5 * b.angular_velocity.norm_squared() / b.inverse_inertia
            })
            .sum()
    }

    /// Angular momentum of `b` (centre at `x`) about point `c`: `I ω + m (x − c) × v`.
    fn angular_momentum(b: &CollisionBody, x: &Vec3, c: &Vec3) -> Vec3 {
        b.angular_velocity / b.inverse_inertia + (x - c).cross(&b.velocity) / b.inverse_mass
    }

    #[test]
    fn constructor_checks_ranges() {
        assert!(WaltonOperator::new(0.95, 0.4, 0.5).is_ok());
        assert!(WaltonOperator::new(1.0, -1.0, 0.0).is_ok());
        assert!(WaltonOperator::new(1.0, 1.0, 10.0).is_ok());
        for (e, b, mu) in [
            (0.0, 0.0, 0.5),
            (1.01, 0.0, 0.5),
            (f64::NAN, 0.0, 0.5),
            (0.9, -1.01, 0.5),
            (0.9, 1.01, 0.5),
            (0.9, f64::NAN, 0.5),
            (0.9, 0.0, -0.1),
            (0.9, 0.0, f64::INFINITY),
            (0.9, 0.0, f64::NAN),
        ] {
            assert!(WaltonOperator::new(e, b, mu).is_err(), "({e}, {b}, {mu}) accepted");
        }
        let err = WaltonOperator::new(0.9, 2.0, 0.5).unwrap_err();
        assert!(matches!(err, ParameterError::OutOfRange { name: "tangential_restitution", .. }), "{err}");
    }

    /// docs/physics.md §4 / Appendix C of the seed: v = (−100, 0, −50) onto a wall, no spin,
    /// e = 0.95, μ = 0.5 (d = m = 1).
    #[test]
    fn seed_appendix_c_wall_example() {
        let w = WaltonOperator::new(0.95, 1.0, 0.5).unwrap();
        let sphere = CollisionBody::solid_sphere(0.5, 1.0, Vec3::new(-100.0, 0.0, -50.0), Vec3::zeros());
        let wall = CollisionBody::wall(Vec3::zeros());
        let n = Vec3::new(0.0, 0.0, -1.0);
        let out = w.collide(&sphere, &wall, &n);
        assert!(!out.sticking);
        // X = 3.5 · 0.5 · 1.95 · 50/100.
        let x = 3.5 * 0.5 * 1.95 * 0.5;
        assert_abs_diff_eq!(x, 1.70625, epsilon = 1e-15);
        // v_t′ = −100 + (2/7) X · 100, |R ω′| = (5/7) X · 100.
        assert_abs_diff_eq!(out.first.velocity.x, -51.25, epsilon = TOL);
        assert_abs_diff_eq!(out.first.velocity.y, 0.0, epsilon = TOL);
        assert_abs_diff_eq!(out.first.velocity.z, 47.5, epsilon = TOL);
        assert_abs_diff_eq!(0.5 * out.first.angular_velocity.norm(), 121.875, epsilon = TOL);
        // The spin is about −ĵ: rolling forward in −x on a wall below.
        assert_abs_diff_eq!(0.5 * out.first.angular_velocity.y, -121.875, epsilon = TOL);
        assert_eq!(out.second, wall);
        let q = CollisionQuantities::measure((&sphere, &wall), (&out.first, &out.second), &n, 2.0 / 7.0, 0.5, 0.95);
        assert_abs_diff_eq!(q.x, 1.70625, epsilon = TOL);
        assert_abs_diff_eq!(q.beta, 0.70625, epsilon = TOL);
        assert_abs_diff_eq!(q.e_n_measured, 0.95, epsilon = TOL);
        assert_abs_diff_eq!(w.beta_solid_spheres(50.0, 100.0), 0.70625, epsilon = 1e-15);
        let imp = w.impulse(&sphere, &wall, &n).unwrap();
        assert!(!imp.sticking);
        assert_abs_diff_eq!(imp.beta, 0.70625, epsilon = 1e-15);
        // Sliding: |J_t| = μ |J_n| = 0.5 · 1.95 · 50.
        assert_abs_diff_eq!(imp.impulse.x, 0.5 * 1.95 * 50.0, epsilon = TOL);
        assert_abs_diff_eq!(imp.impulse.z, 1.95 * 50.0, epsilon = TOL);

        // With β₀ below −1 + X the same collision sticks at β₀.
        let sticky = WaltonOperator::new(0.95, 0.5, 0.5).unwrap();
        let out = sticky.collide(&sphere, &wall, &n);
        assert!(out.sticking);
        let q = CollisionQuantities::measure((&sphere, &wall), (&out.first, &out.second), &n, 2.0 / 7.0, 0.5, 0.95);
        assert_abs_diff_eq!(q.beta, 0.5, epsilon = TOL);
    }

    /// The seed's example with its small spin ω = 2.5 î scaled to d = 1 (R ω = 1.25 ĵ-slip):
    /// still sliding, β = −1 + X with the slip speed including the spin term.
    #[test]
    fn seed_example_with_spin() {
        let w = WaltonOperator::new(0.95, 1.0, 0.5).unwrap();
        let sphere = CollisionBody::solid_sphere(0.5, 1.0, Vec3::new(-100.0, 0.0, -50.0), Vec3::new(2.5, 0.0, 0.0));
        let wall = CollisionBody::wall(Vec3::zeros());
        let n = Vec3::new(0.0, 0.0, -1.0);
        let out = w.collide(&sphere, &wall, &n);
        let v_s = (100.0f64.powi(2) + 1.25f64.powi(2)).sqrt();
        let q = CollisionQuantities::measure((&sphere, &wall), (&out.first, &out.second), &n, 2.0 / 7.0, 0.5, 0.95);
        assert!(!out.sticking);
        assert_abs_diff_eq!(q.v_s, v_s, epsilon = TOL);
        assert_abs_diff_eq!(q.beta, -1.0 + 3.5 * 0.5 * 1.95 * 50.0 / v_s, epsilon = TOL);
    }

    #[test]
    fn sticking_branch_gives_beta0() {
        let w = WaltonOperator::new(0.9, 0.4, 0.5).unwrap();
        let a = CollisionBody::solid_sphere(0.5, 1.0, Vec3::new(0.1, 0.0, 2.0), Vec3::new(0.0, 0.3, 0.0));
        let b = CollisionBody::solid_sphere(0.5, 1.0, Vec3::new(0.0, 0.05, -1.0), Vec3::new(-0.2, 0.0, 0.1));
        let n = Vec3::z();
        let out = w.collide(&a, &b, &n);
        assert!(out.sticking);
        let q = CollisionQuantities::measure((&a, &b), (&out.first, &out.second), &n, 1.0, 0.5, 0.9);
        // Hand check that the sticking condition holds with margin: (1+β₀)v_s < μ(1+e)(7/2)v_n.
        assert!(1.4 * q.v_s < 0.5 * 1.9 * 3.5 * q.v_n);
        assert_abs_diff_eq!(q.beta, 0.4, epsilon = TOL);
        assert_abs_diff_eq!(q.e_n_measured, 0.9, epsilon = TOL);
        // The closed form returns β₀ exactly in the sticking branch, bit for bit.
        assert_eq!(w.beta_solid_spheres(q.v_n, q.v_s), 0.4);
        assert_eq!(w.impulse(&a, &b, &n).unwrap().beta, 0.4);
        // Just inside and just outside the cone edge, β = β₀ exactly / −1 + X.
        let edge = 0.5 * 1.9 * 3.5 / 1.4; // v_s/v_n at which −1 + X = β₀
        assert_eq!(w.beta_solid_spheres(1.0, 0.999 * edge), 0.4);
        assert!(w.sticks(1.0, 0.999 * edge, 3.5) && !w.sticks(1.0, 1.001 * edge, 3.5));
        assert_abs_diff_eq!(w.beta_solid_spheres(1.0, 1.001 * edge), -1.0 + 1.4 / 1.001, epsilon = 1e-14);
    }

    #[test]
    fn head_on_collision_has_no_tangential_impulse() {
        let w = WaltonOperator::new(0.8, 0.3, 0.5).unwrap();
        let n = Vec3::new(1.0, 2.0, -2.0) / 3.0;
        // Spins parallel to n̂ contribute nothing to g: v_s = 0 exactly.
        let a = CollisionBody::solid_sphere(0.5, 1.0, 2.0 * n, 1.5 * n);
        let b = CollisionBody::solid_sphere(0.3, 0.4, -n, -0.5 * n);
        let out = w.collide(&a, &b, &n);
        assert!(out.sticking);
        assert_eq!(out.first.angular_velocity, a.angular_velocity);
        assert_eq!(out.second.angular_velocity, b.angular_velocity);
        let q = CollisionQuantities::measure((&a, &b), (&out.first, &out.second), &n, 1.0, 0.5, 0.8);
        assert_eq!(q.v_s, 0.0);
        assert_abs_diff_eq!(q.e_n_measured, 0.8, epsilon = TOL);
        assert!(out.first.velocity.iter().chain(out.second.velocity.iter()).all(|c| c.is_finite()));
        // Tangential components of the centre velocities are untouched.
        let t = |v: Vec3| v - v.dot(&n) * n;
        assert_abs_diff_eq!(t(out.first.velocity).norm(), 0.0, epsilon = TOL);
        assert_eq!(w.beta_solid_spheres(3.0, 0.0), 0.3);
        assert_eq!(w.beta_solid_spheres(0.0, 0.0), 0.3);
        // Head-on onto a wall.
        let wall = CollisionBody::wall(Vec3::zeros());
        let out = w.collide(&a, &wall, &n);
        assert_abs_diff_eq!(out.first.velocity, -1.6 * n, epsilon = TOL);
    }

    #[test]
    fn non_approaching_bodies_are_returned_unchanged() {
        let w = WaltonOperator::new(0.8, 0.3, 0.5).unwrap();
        let n = Vec3::z();
        let a = CollisionBody::solid_sphere(0.5, 1.0, Vec3::new(1.0, 0.0, -1.0), Vec3::new(0.0, 3.0, 0.0));
        let b = CollisionBody::solid_sphere(0.5, 1.0, Vec3::zeros(), Vec3::zeros());
        let wall = CollisionBody::wall(Vec3::new(0.0, 0.0, 0.5));
        let grazing = CollisionBody::solid_sphere(0.5, 1.0, Vec3::new(1.0, 0.0, 0.0), Vec3::zeros());
        for (first, second) in [(&a, &b), (&a, &wall), (&grazing, &b)] {
            let out = w.collide(first, second, &n);
            assert_eq!(out, CollisionOutcome { first: *first, second: *second, sticking: true });
            assert!(w.impulse(first, second, &n).is_none());
        }
        // Two infinite masses: nothing can move.
        let other = CollisionBody::wall(Vec3::new(0.0, 0.0, -1.0));
        let out = w.collide(&wall, &other, &n);
        assert_eq!((out.first, out.second, out.sticking), (wall, other, true));
    }

    #[test]
    fn smooth_and_elastic_limits_conserve_energy() {
        let n = Vec3::new(0.0, 0.6, 0.8);
        let a = CollisionBody::solid_sphere(0.5, 1.0, Vec3::new(1.0, 0.5, 2.0), Vec3::new(0.3, -2.0, 1.0));
        let b = CollisionBody::solid_sphere(0.4, 2.0, Vec3::new(-0.5, 0.0, -1.0), Vec3::new(1.0, 0.0, 0.0));
        let ke0 = kinetic_energy(&[&a, &b], &Vec3::zeros());
        // β = −1 (smooth: β₀ = −1, or μ = 0) and β = +1 (rough, sticking with a large μ).
        for (beta0, mu, expected_beta) in [(-1.0, 0.5, -1.0), (0.7, 0.0, -1.0), (1.0, 1e3, 1.0)] {
            let w = WaltonOperator::new(1.0, beta0, mu).unwrap();
            let out = w.collide(&a, &b, &n);
            let q = CollisionQuantities::measure((&a, &b), (&out.first, &out.second), &n, 1.0, mu, 1.0);
            assert_abs_diff_eq!(q.beta, expected_beta, epsilon = TOL);
            let ke1 = kinetic_energy(&[&out.first, &out.second], &Vec3::zeros());
            assert_abs_diff_eq!(ke1, ke0, epsilon = TOL * ke0);
            if expected_beta == -1.0 {
                assert_eq!(out.first.angular_velocity, a.angular_velocity);
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]

        /// e_n measured = e_n and β = min(β₀, −1 + X), X with the bodies' own m*/m_t, for
        /// pairs and walls of any radii, masses and inertias; the sliding impulse lies on the
        /// friction cone and the sticking one inside it.
        #[test]
        fn closed_form_beta_and_restitution(
            a in sphere(), b in partner(sphere().boxed()), n in unit(), w in operator()
        ) {
            let n = approaching(&a, &b, n);
            let (g_n, g_t) = slip(&a, &b, &n);
            prop_assume!(g_n > 0.5 && g_t.norm() > 0.5);
            let out = w.collide(&a, &b, &n);
            let q = CollisionQuantities::measure((&a, &b), (&out.first, &out.second), &n, 1.0, w.friction, w.restitution);
            let (m_n, m_t) = masses(&a, &b);
            let x = w.friction * (1.0 + w.restitution) * (m_n / m_t) * g_n / g_t.norm();
            let beta = w.tangential_restitution.min(-1.0 + x);
            prop_assert!((q.e_n_measured - w.restitution).abs() < TOL, "e {} vs {}", q.e_n_measured, w.restitution);
            prop_assert!((q.beta - beta).abs() < TOL, "beta {} vs {beta}", q.beta);
            prop_assert_eq!(out.sticking, w.tangential_restitution <= -1.0 + x);
            prop_assert!((w.beta(g_n, g_t.norm(), m_n / m_t) - beta).abs() < 1e-14);
            // Post-collision slip is antiparallel/parallel to the pre-collision slip: no
            // component perpendicular to k̂_s.
            let (_, g_t_post) = slip(&out.first, &out.second, &n);
            let k = g_t / g_t.norm();
            prop_assert!((g_t_post - g_t_post.dot(&k) * k).norm() < TOL);
            // Impulse from the first body's momentum change, J = m₁ Δv₁.
            let j = (out.first.velocity - a.velocity) / a.inverse_mass;
            let (j_n, j_t) = (j.dot(&n).abs(), (j - j.dot(&n) * n).norm());
            if out.sticking {
                prop_assert!(j_t <= w.friction * j_n * (1.0 + 1e-12) + 1e-12);
            } else {
                prop_assert!((j_t - w.friction * j_n).abs() < 1e-10 * (1.0 + j_n));
            }
            // The wall keeps its velocity.
            if b.is_wall() {
                prop_assert_eq!(out.second, b);
            }
        }

        /// Solid spheres: the paper's X (`CollisionQuantities::x`, with 7/2) gives β.
        #[test]
        fn solid_spheres_follow_the_paper_closed_form(
            a in solid_sphere(), b in partner(solid_sphere().boxed()), n in unit(), w in operator()
        ) {
            let n = approaching(&a, &b, n);
            let (g_n, g_t) = slip(&a, &b, &n);
            prop_assume!(g_n > 0.5 && g_t.norm() > 0.5);
            let out = w.collide(&a, &b, &n);
            let q = CollisionQuantities::measure((&a, &b), (&out.first, &out.second), &n, 1.0, w.friction, w.restitution);
            let beta = w.tangential_restitution.min(-1.0 + q.x);
            prop_assert!((q.beta - beta).abs() < TOL, "beta {} vs {beta}", q.beta);
            prop_assert!((w.beta_solid_spheres(q.v_n, q.v_s) - beta).abs() < 1e-14);
            prop_assert!((q.e_n_measured - w.restitution).abs() < TOL);
        }

        /// Pair: total linear momentum is conserved; each body's angular momentum about the
        /// contact point is conserved (pairs and walls); the pair's total angular momentum
        /// about an arbitrary origin is conserved.
        #[test]
        fn momentum_and_angular_momentum_about_contact_point(
            a in sphere(), b in partner(sphere().boxed()), n in unit(), w in operator(), origin in vec3(3.0)
        ) {
            let n = approaching(&a, &b, n);
            let out = w.collide(&a, &b, &n);
            // Centres: x₁ at the origin of the test, x₂ = (R₁ + R₂) n̂; contact point R₁ n̂.
            let x1 = Vec3::zeros();
            let x2 = (a.radius + b.radius) * n;
            let c = a.radius * n;
            let l1 = angular_momentum(&a, &x1, &c);
            let l1_post = angular_momentum(&out.first, &x1, &c);
            prop_assert!((l1_post - l1).norm() < TOL * (1.0 + l1.norm()), "{l1} -> {l1_post}");
            if b.is_wall() {
                prop_assert_eq!(out.second, b);
            } else {
                let p = a.velocity / a.inverse_mass + b.velocity / b.inverse_mass;
                let p_post = out.first.velocity / out.first.inverse_mass + out.second.velocity / out.second.inverse_mass;
                prop_assert!((p_post - p).norm() < TOL * (1.0 + p.norm()), "{p} -> {p_post}");
                let l2 = angular_momentum(&b, &x2, &c);
                let l2_post = angular_momentum(&out.second, &x2, &c);
                prop_assert!((l2_post - l2).norm() < TOL * (1.0 + l2.norm()), "{l2} -> {l2_post}");
                let total = angular_momentum(&a, &x1, &origin) + angular_momentum(&b, &x2, &origin);
                let total_post =
                    angular_momentum(&out.first, &x1, &origin) + angular_momentum(&out.second, &x2, &origin);
                prop_assert!((total_post - total).norm() < TOL * (1.0 + total.norm()));
            }
        }

        /// Kinetic energy (in the wall's frame for a wall) never increases, and its change is
        /// `−½ m*(1 − e²) v_n² − ½ m_t(1 − β²) v_s²`.
        #[test]
        fn kinetic_energy_never_increases(
            a in sphere(), b in partner(sphere().boxed()), n in unit(), w in operator()
        ) {
            let n = approaching(&a, &b, n);
            prop_assume!(slip(&a, &b, &n).0 > 0.0);
            let out = w.collide(&a, &b, &n);
            let frame = if b.is_wall() { b.velocity } else { Vec3::zeros() };
            let ke0 = kinetic_energy(&[&a, &b], &frame);
            let ke1 = kinetic_energy(&[&out.first, &out.second], &frame);
            prop_assert!(ke1 <= ke0 * (1.0 + 1e-12), "{ke0} -> {ke1}");
            let (g_n, g_t) = slip(&a, &b, &n);
            let (m_n, m_t) = masses(&a, &b);
            let v_s = g_t.norm();
            let beta = if v_s > 0.0 {
                w.tangential_restitution.min(-1.0 + w.friction * (1.0 + w.restitution) * (m_n / m_t) * g_n / v_s)
            } else {
                w.tangential_restitution
            };
            let loss = 0.5 * m_n * (1.0 - w.restitution.powi(2)) * g_n * g_n + 0.5 * m_t * (1.0 - beta * beta) * v_s * v_s;
            prop_assert!(loss >= 0.0);
            prop_assert!(((ke0 - ke1) - loss).abs() < 1e-11 * (1.0 + ke0), "{} vs {loss}", ke0 - ke1);
        }

        /// docs/physics.md §4, equal solid spheres (m = 1, R = 1/2):
        /// v₁′ = v₁ − ½(1+e)g_n − (1/7)(1+β)g_t, v₂′ = v₂ + ½(1+e)g_n + (1/7)(1+β)g_t,
        /// ω₁,₂′ = ω₁,₂ − [5(1+β)/(14R)] n̂×g_t.
        #[test]
        fn equal_sphere_explicit_formulas(v1 in vec3(5.0), v2 in vec3(5.0), w1 in vec3(5.0), w2 in vec3(5.0),
                                          n in unit(), w in operator()) {
            let r = 0.5;
            let a = CollisionBody::solid_sphere(r, 1.0, v1, w1);
            let b = CollisionBody::solid_sphere(r, 1.0, v2, w2);
            let n = approaching(&a, &b, n);
            let (g_n, g_t) = slip(&a, &b, &n);
            prop_assume!(g_n > 0.0);
            let v_s = g_t.norm();
            let beta = if v_s > 0.0 {
                w.tangential_restitution.min(-1.0 + 3.5 * w.friction * (1.0 + w.restitution) * g_n / v_s)
            } else {
                w.tangential_restitution
            };
            let e = w.restitution;
            let out = w.collide(&a, &b, &n);
            let dv = 0.5 * (1.0 + e) * g_n * n + (1.0 + beta) / 7.0 * g_t;
            let dw = -(5.0 * (1.0 + beta) / (14.0 * r)) * n.cross(&g_t);
            prop_assert!((out.first.velocity - (v1 - dv)).norm() < TOL);
            prop_assert!((out.second.velocity - (v2 + dv)).norm() < TOL);
            prop_assert!((out.first.angular_velocity - (w1 + dw)).norm() < TOL);
            prop_assert!((out.second.angular_velocity - (w2 + dw)).norm() < TOL);
        }

        /// docs/physics.md §4, sphere on a (moving) wall, g = v − V_w + R ω × n̂:
        /// v′ = v − (1+e)g_n − (2/7)(1+β)g_t, ω′ = ω − [5(1+β)/(7R)] n̂×g_t.
        #[test]
        fn wall_explicit_formulas(r in 0.2..1.0f64, m in 0.1..10.0f64, v in vec3(5.0), om in vec3(5.0),
                                  vw in vec3(5.0), n in unit(), w in operator()) {
            let s = CollisionBody::solid_sphere(r, m, v, om);
            let wall = CollisionBody::wall(vw);
            let n = if (v - vw).dot(&n) < 0.0 { -n } else { n };
            let g = v - vw + r * om.cross(&n);
            let g_n = g.dot(&n);
            prop_assume!(g_n > 0.0);
            let g_t = g - g_n * n;
            let v_s = g_t.norm();
            let beta = if v_s > 0.0 {
                w.tangential_restitution.min(-1.0 + 3.5 * w.friction * (1.0 + w.restitution) * g_n / v_s)
            } else {
                w.tangential_restitution
            };
            let out = w.collide(&s, &wall, &n);
            let v_post = v - (1.0 + w.restitution) * g_n * n - (2.0 / 7.0) * (1.0 + beta) * g_t;
            let om_post = om - (5.0 * (1.0 + beta) / (7.0 * r)) * n.cross(&g_t);
            prop_assert!((out.first.velocity - v_post).norm() < TOL);
            prop_assert!((out.first.angular_velocity - om_post).norm() < TOL * (1.0 + 1.0 / r));
            prop_assert_eq!(out.second, wall);
        }

        /// Swapping the bodies and reversing n̂ describes the same collision.
        #[test]
        fn swapping_bodies_mirrors_the_outcome(
            a in sphere(), b in partner(sphere().boxed()), n in unit(), w in operator()
        ) {
            let n = approaching(&a, &b, n);
            let out = w.collide(&a, &b, &n);
            let mirrored = w.collide(&b, &a, &-n);
            prop_assert_eq!(out.sticking, mirrored.sticking);
            prop_assert!((out.first.velocity - mirrored.second.velocity).norm() < TOL);
            prop_assert!((out.second.velocity - mirrored.first.velocity).norm() < TOL);
            prop_assert!((out.first.angular_velocity - mirrored.second.angular_velocity).norm() < 1e-11);
            prop_assert!((out.second.angular_velocity - mirrored.first.angular_velocity).norm() < 1e-11);
        }
    }
}
