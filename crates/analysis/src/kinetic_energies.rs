//! Bed-averaged fluctuating kinetic energies from a height profile (seed §2.4; docs/physics.md §7.4).
//!
//! The seed defines `KE_T = (1/(2h)) ∫₀ʰ ⟨|V′|²⟩ dz = (1/h) ∫₀ʰ T dz` and
//! `KE_R = (2I/(m d² h)) ∫₀ʰ ⟨|Ω′|²⟩ dz = (1/h) ∫₀ʰ T_R dz`: **unweighted height averages**
//! of the profiles `T(z)`, `T_R(z)` of [`crate::profiles`], with `h` not given in the seed.
//! [`height_averaged`] implements that literal form with an explicit `h`;
//! [`number_weighted`] gives the fluctuating kinetic energy per particle,
//! `Σ_b ⟨n_b⟩ T_b / Σ_b ⟨n_b⟩` over the bins below `h`. Both are dimensionless (`m u_b²`
//! per particle), and every result says which form it is ([`Weighting`]).
//!
//! The profile is taken as constant over each bin; a bin cut by `h` counts with the part of
//! its width below `h`. Empty bins (`T` = NaN) count as zero in the height average (no
//! material, no kinetic energy) and not at all in the number-weighted one.

use crate::profiles::ProfileBin;

/// Which average a [`KineticEnergies`] is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Weighting {
    /// The seed's `(1/h) ∫₀ʰ T dz` with this `h` (length).
    HeightAveraged {
        /// Upper limit of the integral (length, above the base).
        h: f64,
    },
    /// Number-weighted over the bins below `h` (length).
    NumberWeighted {
        /// Upper limit (length, above the base).
        h: f64,
    },
}

/// Translational and rotational fluctuating kinetic energies of the bed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KineticEnergies {
    /// `KE_T` (dimensionless, `m u_b²` per particle).
    pub translational: f64,
    /// `KE_R` (dimensionless, `m u_b²` per particle).
    pub rotational: f64,
    /// How it was averaged.
    pub weighting: Weighting,
}

/// Width of bin `bin` (centre `height`, width `width`) below `h`.
fn width_below(bin: &ProfileBin, width: f64, h: f64) -> f64 {
    let lo = bin.height - 0.5 * width;
    (h.min(lo + width) - lo).max(0.0)
}

fn bin_width(bins: &[ProfileBin]) -> f64 {
    // Centres are at (b + ½) Δz.
    bins.first().map_or(0.0, |b| 2.0 * b.height)
}

/// The seed's height average `(1/h) ∫₀ʰ T dz`, `(1/h) ∫₀ʰ T_R dz` over `bins` (a profile
/// from [`crate::profiles::ProfileAccumulator::profile`], bins from the base up). `None` if
/// `h ≤ 0` or there are no bins.
pub fn height_averaged(bins: &[ProfileBin], h: f64) -> Option<KineticEnergies> {
    let w = bin_width(bins);
    if h <= 0.0 || w <= 0.0 || !h.is_finite() {
        return None;
    }
    let (mut t, mut r) = (0.0, 0.0);
    for b in bins {
        let part = width_below(b, w, h);
        if part > 0.0 && b.temperature.is_finite() {
            t += b.temperature * part;
            r += b.rotational_temperature * part;
        }
    }
    Some(KineticEnergies { translational: t / h, rotational: r / h, weighting: Weighting::HeightAveraged { h } })
}

/// The number-weighted average `Σ ⟨n_b⟩ T_b / Σ ⟨n_b⟩` over the bins below `h` (a bin cut
/// by `h` weighted by the part of it below). `None` if no particle lies below `h`.
pub fn number_weighted(bins: &[ProfileBin], h: f64) -> Option<KineticEnergies> {
    let w = bin_width(bins);
    let (mut n, mut t, mut r) = (0.0, 0.0, 0.0);
    for b in bins {
        let part = if w > 0.0 { width_below(b, w, h) / w } else { 0.0 };
        if part > 0.0 && b.mean_count > 0.0 && b.temperature.is_finite() {
            let weight = part * b.mean_count;
            n += weight;
            t += weight * b.temperature;
            r += weight * b.rotational_temperature;
        }
    }
    (n > 0.0).then(|| KineticEnergies {
        translational: t / n,
        rotational: r / n,
        weighting: Weighting::NumberWeighted { h },
    })
}

/// The first height at which the volume fraction falls below `threshold` above the bed: the
/// lower edge of the first bin, above the densest one, whose `φ` is below it (a natural `h`).
pub fn height_where_dilute(bins: &[ProfileBin], threshold: f64) -> Option<f64> {
    let w = bin_width(bins);
    let densest = bins.iter().enumerate().max_by(|a, b| a.1.volume_fraction.total_cmp(&b.1.volume_fraction))?.0;
    bins[densest..].iter().find(|b| b.volume_fraction < threshold).map(|b| b.height - 0.5 * w)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bin(height: f64, count: f64, t: f64, t_r: f64, phi: f64) -> ProfileBin {
        ProfileBin {
            height,
            mean_count: count,
            temperature: t,
            rotational_temperature: t_r,
            volume_fraction: phi,
            ..Default::default()
        }
    }

    #[test]
    fn both_averages_by_hand() {
        // Bins of width 2: T = 1, 3, NaN (empty), 5; counts 10, 30, 0, 2.
        let bins = [
            bin(1.0, 10.0, 1.0, 0.1, 0.5),
            bin(3.0, 30.0, 3.0, 0.3, 0.6),
            bin(5.0, 0.0, f64::NAN, f64::NAN, 0.0),
            bin(7.0, 2.0, 5.0, 0.5, 0.01),
        ];
        // h = 8 (all four bins whole): ∫T dz = 2·1 + 2·3 + 0 + 2·5.
        let e = height_averaged(&bins, 8.0).unwrap();
        assert!((e.translational - (2.0 + 6.0 + 10.0) / 8.0).abs() < 1e-15);
        assert!((e.rotational - (0.2 + 0.6 + 1.0) / 8.0).abs() < 1e-15);
        assert_eq!(e.weighting, Weighting::HeightAveraged { h: 8.0 });
        // h = 3 cuts bin 1 in half: (2·1 + 1·3)/3.
        let e = height_averaged(&bins, 3.0).unwrap();
        assert!((e.translational - 5.0 / 3.0).abs() < 1e-15);
        // Number-weighted to h = 8: (10·1 + 30·3 + 2·5)/42.
        let e = number_weighted(&bins, 8.0).unwrap();
        assert!((e.translational - 110.0 / 42.0).abs() < 1e-14);
        assert!((e.rotational - 11.0 / 42.0).abs() < 1e-14);
        // To h = 3: (10·1 + 15·3)/25.
        let e = number_weighted(&bins, 3.0).unwrap();
        assert!((e.translational - 55.0 / 25.0).abs() < 1e-14);
        assert_eq!(e.weighting, Weighting::NumberWeighted { h: 3.0 });
        assert!(height_averaged(&bins, 0.0).is_none());
        assert!(number_weighted(&bins, 0.0).is_none());
        assert_eq!(height_where_dilute(&bins, 0.1), Some(4.0));
    }
}
