//! Regime theory lines for the β–X and ψ₂–ψ₁ figures (docs/physics.md §5.2, §4): Walton's sliding
//! line, the Maw–Barber–Fawcett boundaries in their LSD form and the κ = 2/7 closed form.
//!
//! All quantities are dimensionless: κ = k_t/k_n, `e` the nominal normal restitution.
//!
//! ```
//! use dem_analysis::theory::RegimeTheory;
//!
//! let t = RegimeTheory { kappa: 0.75, e: 0.95 };
//! assert!((t.chi() - 1.3125).abs() < 1e-15);
//! assert!((t.x_of_psi1(1.0) - 5.11875).abs() < 1e-12); // docs/physics.md §8: X = 5.119 at ψ₁ = 1
//! assert_eq!(t.gross_sliding_boundary(), Some(4.25));
//! ```

/// Theory of the collision regimes for stiffness ratio `kappa` and nominal restitution `e`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RegimeTheory {
    /// Stiffness ratio κ = k_t/k_n.
    pub kappa: f64,
    /// Nominal normal restitution e_n.
    pub e: f64,
}

impl RegimeTheory {
    /// χ = (7/4) κ for solid spheres, pair or wall (docs/physics.md §5.2).
    pub fn chi(&self) -> f64 {
        1.75 * self.kappa
    }

    /// The X of a given ψ₁, from X ψ₁ = 2χ(1 + e).
    pub fn x_of_psi1(&self, psi1: f64) -> f64 {
        2.0 * self.chi() * (1.0 + self.e) / psi1
    }

    /// Maw's gross-sliding boundary ψ₁ = 4χ − 1, where it lies above ψ₁ = 1 (κ > 2/7).
    pub fn gross_sliding_boundary(&self) -> Option<f64> {
        let b = 4.0 * self.chi() - 1.0;
        (b > 1.0 + 1e-9).then_some(b)
    }

    /// Whether κ = 2/7, where the closed form β(ψ₁) of [`RegimeTheory::two_sevenths_beta`] holds.
    pub fn is_two_sevenths(&self) -> bool {
        (self.kappa - 2.0 / 7.0).abs() < 1e-6
    }

    /// κ = 2/7, e = 1 closed form: β = 1 for ψ₁ ≤ 1 and −1 + 2/ψ₁ above.
    pub fn two_sevenths_beta(psi1: f64) -> f64 {
        if psi1 <= 1.0 { 1.0 } else { -1.0 + 2.0 / psi1 }
    }

    /// Walton's sliding line β = −1 + X at the given X values, where it is at most 1.
    pub fn sliding_line(xs: &[f64]) -> Vec<(f64, f64)> {
        xs.iter().filter(|&&x| x <= 2.0).map(|&x| (x, -1.0 + x)).collect()
    }

    /// The gross-sliding line ψ₂ = ψ₁ − 2χ(1 + e) at the given ψ₁ values.
    pub fn gross_sliding_line(&self, psi1: &[f64]) -> Vec<(f64, f64)> {
        let shift = 2.0 * self.chi() * (1.0 + self.e);
        psi1.iter().map(|&p| (p, p - shift)).collect()
    }
}

/// `n ≥ 2` points spaced evenly in log between `low` and `high` (both > 0).
pub fn log_space(low: f64, high: f64, n: usize) -> Vec<f64> {
    let n = n.max(2);
    (0..n).map(|k| low * (high / low).powf(k as f64 / (n - 1) as f64)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identities() {
        let t = RegimeTheory { kappa: 2.0 / 7.0, e: 1.0 };
        assert!(t.is_two_sevenths());
        assert_eq!(t.gross_sliding_boundary(), None);
        assert_eq!(RegimeTheory::two_sevenths_beta(0.5), 1.0);
        assert!((RegimeTheory::two_sevenths_beta(4.0) + 0.5).abs() < 1e-15);
        // X ψ₁ = (7/2) κ (1 + e).
        let t = RegimeTheory { kappa: 0.75, e: 0.95 };
        assert!((t.x_of_psi1(2.0) * 2.0 - 3.5 * 0.75 * 1.95).abs() < 1e-12);
        let line = t.gross_sliding_line(&[10.0]);
        assert!((line[0].1 - (10.0 - 2.0 * 1.3125 * 1.95)).abs() < 1e-12);
        assert_eq!(RegimeTheory::sliding_line(&[0.5, 3.0]), vec![(0.5, -0.5)]);
        let xs = log_space(0.1, 10.0, 3);
        assert!((xs[1] - 1.0).abs() < 1e-12 && (xs[2] - 10.0).abs() < 1e-12);
    }
}
