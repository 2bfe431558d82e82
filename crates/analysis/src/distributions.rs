//! Velocity distributions (seed §3.3.2; docs/physics.md §7.5).
//!
//! Each component of `V = v/u_b` and `Ω = dω/(2u_b)` (dimensionless; `d` each particle's own
//! diameter) is histogrammed and its central moments accumulated over every particle of every
//! sample. Reported:
//!
//! * `S_α = (N_s u_b²)⁻¹ Σ (v_α − v̄_α)²` = var(V_α) (`N_s` the number of particle samples);
//! * `S^Ω_α = (d²/(N_s u_b²)) Σ (ω_α − ω̄_α)²` = 4 var(Ω_α) (note the factor 4);
//! * the skewness as the seed prints it, `(N_s u_b³)⁻¹ Σ (v_α − v̄_α)³`, the third central
//!   moment in `u_b³` ([`ComponentMoments::third_moment`]), and the standardised skewness
//!   `m₃/m₂^{3/2}` ([`ComponentMoments::skewness`]);
//! * both readings of "S_z differs from S_x by x %" ([`relative_difference`]).
//!
//! All moments use `1/N_s` (not `1/(N_s − 1)`), as the seed writes them.

use dem_core::{Particle, Vec3};

/// A histogram of equal-width bins over `[lo, hi)`; values outside are counted apart.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Histogram {
    lo: f64,
    hi: f64,
    counts: Vec<u64>,
    below: u64,
    above: u64,
}

impl Histogram {
    /// `bins` bins over `[lo, hi)` (`bins ≥ 1`, `lo < hi`; otherwise one bin over
    /// `[lo, lo + 1)`).
    pub fn new(lo: f64, hi: f64, bins: usize) -> Self {
        let (hi, bins) = if hi > lo && bins > 0 { (hi, bins) } else { (lo + 1.0, 1) };
        Self { lo, hi, counts: vec![0; bins], below: 0, above: 0 }
    }

    /// Counts one value (NaN counts as above).
    pub fn add(&mut self, x: f64) {
        if x < self.lo {
            self.below += 1;
        } else if x >= self.lo && x < self.hi {
            let n = self.counts.len();
            let k = (((x - self.lo) / (self.hi - self.lo)) * n as f64) as usize;
            self.counts[k.min(n - 1)] += 1;
        } else {
            self.above += 1;
        }
    }

    /// Bin width.
    pub fn bin_width(&self) -> f64 {
        (self.hi - self.lo) / self.counts.len() as f64
    }

    /// Bin centres.
    pub fn centres(&self) -> Vec<f64> {
        let w = self.bin_width();
        (0..self.counts.len()).map(|k| self.lo + (k as f64 + 0.5) * w).collect()
    }

    /// Raw counts per bin.
    pub fn counts(&self) -> &[u64] {
        &self.counts
    }

    /// Counts below `lo` and at or above `hi`.
    pub fn outside(&self) -> (u64, u64) {
        (self.below, self.above)
    }

    /// Probability density per bin, normalised so that `Σ density · width = 1` over the
    /// values inside the range (all zeros when the range holds none).
    pub fn density(&self) -> Vec<f64> {
        let inside: u64 = self.counts.iter().sum();
        let w = self.bin_width();
        self.counts.iter().map(|&c| if inside > 0 { c as f64 / (inside as f64 * w) } else { 0.0 }).collect()
    }
}

/// Running central moments up to third order (Pébay 2008 one-pass update).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ComponentMoments {
    n: u64,
    mean: f64,
    m2: f64,
    m3: f64,
}

impl ComponentMoments {
    /// Adds one value.
    pub fn push(&mut self, x: f64) {
        let n1 = self.n as f64;
        self.n += 1;
        let n = self.n as f64;
        let delta = x - self.mean;
        let delta_n = delta / n;
        let term = delta * delta_n * n1;
        self.mean += delta_n;
        self.m3 += term * delta_n * (n - 2.0) - 3.0 * delta_n * self.m2;
        self.m2 += term;
    }

    /// Number of values.
    pub fn count(&self) -> u64 {
        self.n
    }

    /// Mean.
    pub fn mean(&self) -> f64 {
        self.mean
    }

    /// Variance `Σ(x − x̄)²/n` (`NaN` when empty).
    pub fn variance(&self) -> f64 {
        self.m2 / self.n as f64
    }

    /// Third central moment `Σ(x − x̄)³/n` (`NaN` when empty).
    pub fn third_moment(&self) -> f64 {
        self.m3 / self.n as f64
    }

    /// Standardised skewness `m₃/m₂^{3/2}`.
    pub fn skewness(&self) -> f64 {
        self.third_moment() / self.variance().powf(1.5)
    }
}

/// Histograms and moments of `V` and `Ω` over many particles and samples.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct VelocityDistributions {
    base_peak_velocity: f64,
    /// Histograms of `V_x, V_y, V_z`.
    pub translational: [Histogram; 3],
    /// Histograms of `Ω_x, Ω_y, Ω_z`.
    pub rotational: [Histogram; 3],
    /// Moments of `V_x, V_y, V_z` (dimensionless).
    pub translational_moments: [ComponentMoments; 3],
    /// Moments of `Ω_x, Ω_y, Ω_z` (dimensionless).
    pub rotational_moments: [ComponentMoments; 3],
}

impl VelocityDistributions {
    /// Empty distributions with velocity scale `u_b` (length/time) and `bins` histogram bins
    /// over `[−range, range)` for every component of `V` and of `Ω`.
    pub fn new(base_peak_velocity: f64, range: f64, bins: usize) -> Self {
        let h = || Histogram::new(-range, range, bins);
        Self {
            base_peak_velocity,
            translational: [h(), h(), h()],
            rotational: [h(), h(), h()],
            translational_moments: Default::default(),
            rotational_moments: Default::default(),
        }
    }

    /// Adds one particle's velocity `v` (length/time), angular velocity `ω` (1/time) and
    /// diameter `d` (length).
    pub fn add_velocity(&mut self, velocity: Vec3, angular_velocity: Vec3, diameter: f64) {
        let big_v = velocity / self.base_peak_velocity;
        let omega = angular_velocity * (diameter / (2.0 * self.base_peak_velocity));
        for a in 0..3 {
            self.translational[a].add(big_v[a]);
            self.rotational[a].add(omega[a]);
            self.translational_moments[a].push(big_v[a]);
            self.rotational_moments[a].push(omega[a]);
        }
    }

    /// Adds every particle of one sample.
    pub fn add_particles(&mut self, particles: &[Particle]) {
        for p in particles {
            self.add_velocity(p.velocity, p.angular_velocity, p.diameter());
        }
    }

    /// `S_α = var(V_α)` for α = x, y, z (seed's variance; docs/physics.md §7.5).
    pub fn variance(&self) -> [f64; 3] {
        self.translational_moments.map(|m| m.variance())
    }

    /// `S^Ω_α = (d²/u_b²) var(ω_α) = 4 var(Ω_α)`.
    pub fn rotational_variance(&self) -> [f64; 3] {
        self.rotational_moments.map(|m| 4.0 * m.variance())
    }

    /// The seed's printed skewness: third central moment of `v_α` in `u_b³`.
    pub fn skewness_paper(&self) -> [f64; 3] {
        self.translational_moments.map(|m| m.third_moment())
    }

    /// Standardised skewness `m₃/m₂^{3/2}` of `V_α`.
    pub fn skewness_standardised(&self) -> [f64; 3] {
        self.translational_moments.map(|m| m.skewness())
    }
}

/// Both readings of a percentage difference between `a` and `b` (docs/physics.md §7.5), in %:
/// `(a − b)/b · 100` (relative to `b`) and `(a − b)/a · 100` (relative to `a`).
pub fn relative_difference(a: f64, b: f64) -> (f64, f64) {
    (100.0 * (a - b) / b, 100.0 * (a - b) / a)
}

#[cfg(test)]
mod tests {
    use super::*;
    use dem_core::Rng;

    /// Asymptotic covariance of the sample central moments m_r, m_s (Kendall & Stuart):
    /// n Cov = μ_{r+s} − μ_r μ_s + r s μ₂ μ_{r−1} μ_{s−1} − r μ_{r−1} μ_{s+1} − s μ_{s−1} μ_{r+1}.
    fn moment_cov(mu: &[f64], r: usize, s: usize) -> f64 {
        let (r_f, s_f) = (r as f64, s as f64);
        mu[r + s] - mu[r] * mu[s] + r_f * s_f * mu[2] * mu[r - 1] * mu[s - 1]
            - r_f * mu[r - 1] * mu[s + 1]
            - s_f * mu[s - 1] * mu[r + 1]
    }

    /// Delta-method standard error of the standardised skewness for central moments `mu`.
    fn skewness_se(mu: &[f64], n: f64) -> f64 {
        let (g2, g3) = (-1.5 * mu[3] / mu[2].powf(2.5), 1.0 / mu[2].powf(1.5));
        let var =
            g2 * g2 * moment_cov(mu, 2, 2) + 2.0 * g2 * g3 * moment_cov(mu, 2, 3) + g3 * g3 * moment_cov(mu, 3, 3);
        (var / n).sqrt()
    }

    #[test]
    fn histogram_density_integrates_to_one() {
        let mut h = Histogram::new(-1.0, 1.0, 4);
        for x in [-0.9, -0.1, 0.0, 0.2, 0.3, 0.99, 1.0, -2.0, f64::NAN] {
            h.add(x);
        }
        assert_eq!(h.counts(), &[1, 1, 3, 1]);
        assert_eq!(h.outside(), (1, 2));
        let integral: f64 = h.density().iter().map(|d| d * h.bin_width()).sum();
        assert!((integral - 1.0).abs() < 1e-15);
        assert_eq!(h.centres(), vec![-0.75, -0.25, 0.25, 0.75]);
    }

    /// Gaussian velocities: S = (σ/u_b)², S^Ω = 4 (dσ_ω/(2u_b))², skewness 0 within
    /// √(6/n) (standardised) and √(6/n) s³ (third moment, var(m₃) = 6σ⁶/n for a Gaussian).
    #[test]
    fn gaussian_variance_and_zero_skewness() {
        let (u_b, sigma, sigma_w, d) = (2.0, 1.2, 5.0, 0.8);
        let mut dist = VelocityDistributions::new(u_b, 4.0, 80);
        let mut rng = Rng::seed_from(99);
        let n = 100_000;
        for _ in 0..n {
            let v = Vec3::new(rng.normal(), rng.normal(), rng.normal()) * sigma;
            let w = Vec3::new(rng.normal(), rng.normal(), rng.normal()) * sigma_w;
            dist.add_velocity(v, w, d);
        }
        let nf = n as f64;
        let s = (sigma / u_b).powi(2);
        let s_w = 4.0 * (d * sigma_w / (2.0 * u_b)).powi(2);
        for a in 0..3 {
            // var(sample variance) = 2σ⁴/n.
            assert!((dist.variance()[a] - s).abs() < 5.0 * s * (2.0 / nf).sqrt());
            assert!((dist.rotational_variance()[a] - s_w).abs() < 5.0 * s_w * (2.0 / nf).sqrt());
            assert!(dist.skewness_standardised()[a].abs() < 5.0 * (6.0 / nf).sqrt());
            assert!(dist.skewness_paper()[a].abs() < 5.0 * (6.0 / nf).sqrt() * s.powf(1.5));
            // The histogram of V_x against the normal density at the peak bin.
            let dens = dist.translational[a].density();
            let peak = 1.0 / (2.0 * std::f64::consts::PI * s).sqrt();
            let mid = (dens[39] + dens[40]) / 2.0;
            assert!((mid - peak).abs() < 0.05 * peak, "{mid} vs {peak}");
        }
    }

    /// Exponential(1) values in z: standardised skewness 2 and third central moment 2 (u_b = 1)
    /// within five delta-method standard errors; third moment of rate λ scales as 2/λ³.
    #[test]
    fn exponential_skewness_is_two() {
        let mut dist = VelocityDistributions::new(1.0, 10.0, 100);
        let mut rng = Rng::seed_from(5);
        let n = 200_000;
        for _ in 0..n {
            let e = -(1.0 - rng.uniform()).ln();
            dist.add_velocity(Vec3::new(0.0, 0.0, e), Vec3::zeros(), 1.0);
        }
        // Central moments of Exp(1): μ₂..μ₆ = 1, 2, 9, 44, 265.
        let mu = [1.0, 0.0, 1.0, 2.0, 9.0, 44.0, 265.0];
        let nf = n as f64;
        let se = skewness_se(&mu, nf);
        let se_m3 = (moment_cov(&mu, 3, 3) / nf).sqrt();
        let z = dist.translational_moments[2];
        assert!((z.skewness() - 2.0).abs() < 5.0 * se, "{} ± {se}", z.skewness());
        assert!((z.third_moment() - 2.0).abs() < 5.0 * se_m3, "{} ± {se_m3}", z.third_moment());
        assert!((z.variance() - 1.0).abs() < 5.0 * (moment_cov(&mu, 2, 2) / nf).sqrt());
        assert!((z.mean() - 1.0).abs() < 5.0 / nf.sqrt());
    }

    #[test]
    fn moments_by_hand_and_differences() {
        let mut m = ComponentMoments::default();
        for x in [0.0, 0.0, 3.0] {
            m.push(x);
        }
        // Mean 1; deviations −1, −1, 2: m₂ = 6/3 = 2, m₃ = (−1 −1 + 8)/3 = 2.
        assert_eq!(m.count(), 3);
        assert!((m.variance() - 2.0).abs() < 1e-15);
        assert!((m.third_moment() - 2.0).abs() < 1e-15);
        assert!((m.skewness() - 2.0 / 2.0_f64.powf(1.5)).abs() < 1e-15);
        let (rel_b, rel_a) = relative_difference(1.645, 1.0);
        assert!((rel_b - 64.5).abs() < 1e-12 && (rel_a - 64.5 / 1.645).abs() < 1e-12);
    }
}
