//! Time-step convergence of β(X) for the paper's LSD contact (κ = 3/4, μ = 0.5, e_n = 0.95,
//! k_n = 1e8 m g/d; the seed's appendix B), with the default initial gap of half a step of
//! travel (`θ = 1/2`), both first-increment options (docs/physics.md §5.3), sphere and wall targets.
//!
//! Why large X converges slowly with the LAMMPS-faithful full first increment: the spring's first
//! increment is `v_s Δt` although the surfaces overlapped only for `θΔt` of that step, so the
//! tangential oscillation starts with a phase lead `ε = θ π/N` (N = t_c/Δt, normalised time
//! `ω_n t`). In near-normal impacts (large X, small ψ₁) the contact sticks and
//! `β ≈ −cos(πω + ωε)`, `ω = √(7κ/2)`, so the error is first order in Δt:
//! `δβ ≈ ωε sin(πω) = ω θ π sin(πω)/N` (−0.118 at N = 20 for κ = 3/4 as ψ₁ → 0). Gross
//! sliding (small X) truncates the spring to the Coulomb bound at every step, so the lead is
//! erased and β converges fast there. Weighting the first increment by the overlapped fraction
//! of the step removes the lead, leaving the smaller errors of the normal force's sampling.

use dem_contact::{FirstIncrement, LsdParameters};
use dem_tests::{OBLIQUE_IMPACT_SPEED, Partner, lsd_parameters, oblique_collision};
use std::f64::consts::PI;

const KN: f64 = 1.0e8;
const KAPPA: f64 = 0.75;
const MU: f64 = 0.5;
const E: f64 = 0.95;

fn parameters(first_increment: FirstIncrement) -> LsdParameters {
    let mut p = lsd_parameters(KN, E, KAPPA, MU);
    p.first_increment = first_increment;
    p
}

/// β at `X = x` (nominal e_n in X), `Δt = t_c/steps`.
fn beta(first_increment: FirstIncrement, partner: Partner, x: f64, steps: f64) -> f64 {
    let model = parameters(first_increment).build().expect("valid LSD parameters");
    // X = 3.5 μ (1 + e) v_n / v_s.
    let slip = 3.5 * MU * (1.0 + E) * OBLIQUE_IMPACT_SPEED / x;
    let c = oblique_collision(&model, partner, OBLIQUE_IMPACT_SPEED, slip, steps, MU);
    let q = c.quantities(KAPPA, MU, E);
    assert!((q.x / x - 1.0).abs() < 1e-9, "X = {} instead of {x}", q.x);
    q.beta
}

fn log_space(low: f64, high: f64, n: usize) -> Vec<f64> {
    (0..n).map(|k| low * (high / low).powf(k as f64 / (n - 1) as f64)).collect()
}

/// The paper's appendix B claim: with the full first increment and the default gap, β(X)
/// changes by less than 0.02 between t_c/20 and t_c/100 for X ≤ 4 (measured: 0.006).
#[test]
fn beta_changes_little_between_tc_over_20_and_100_for_x_up_to_4() {
    for partner in [Partner::Sphere, Partner::Wall] {
        for first_increment in [FirstIncrement::Full, FirstIncrement::OverlapWeighted] {
            let worst = log_space(0.1, 4.0, 40)
                .into_iter()
                .map(|x| {
                    (x, (beta(first_increment, partner, x, 20.0) - beta(first_increment, partner, x, 100.0)).abs())
                })
                .fold((0.0, 0.0), |a: (f64, f64), b| if b.1 > a.1 { b } else { a });
            println!(
                "{partner:?}, {first_increment:?}: max |beta(t_c/20) - beta(t_c/100)| = {:.4} at X = {:.3}",
                worst.1, worst.0
            );
            assert!(worst.1 < 0.02, "{partner:?}, {first_increment:?}: change {} at X = {}", worst.1, worst.0);
        }
    }
}

/// At large X the full first increment converges at first order with the coefficient derived in
/// the module docs, while the overlap-weighted one is several times closer at every resolution.
/// Reference: the overlap-weighted value at t_c/4000 (both options converge to the same limit;
/// the full option's error there is `≈ 0.118 · 20/4000 ≈ 6e-4`).
#[test]
fn full_first_increment_converges_at_first_order_for_large_x() {
    let omega = (3.5 * KAPPA).sqrt();
    // δβ(N) ≈ ω θ π sin(πω)/N as ψ₁ → 0 (module docs); at X = 20 (ψ₁ = 0.26) the stick phase
    // covers most of the contact, so expect the same sign and a comparable size.
    let lead_coefficient = omega * 0.5 * PI * (PI * omega).sin();
    for partner in [Partner::Sphere, Partner::Wall] {
        for x in [10.0, 20.0] {
            let reference = beta(FirstIncrement::OverlapWeighted, partner, x, 4000.0);
            let full_reference = beta(FirstIncrement::Full, partner, x, 4000.0);
            assert!(
                (full_reference - reference).abs() < 2e-3,
                "the options disagree at t_c/4000: {full_reference} vs {reference}"
            );
            let error = |fi, n| beta(fi, partner, x, n) - reference;
            let (full_20, full_100) = (error(FirstIncrement::Full, 20.0), error(FirstIncrement::Full, 100.0));
            let (weighted_20, weighted_100) =
                (error(FirstIncrement::OverlapWeighted, 20.0), error(FirstIncrement::OverlapWeighted, 100.0));
            println!(
                "{partner:?}, X = {x}: full error {full_20:+.4} (t_c/20), {full_100:+.4} (t_c/100); \
                 overlap-weighted {weighted_20:+.4}, {weighted_100:+.4}; lead estimate {:+.4} at t_c/20",
                lead_coefficient / 20.0
            );
            // First order: the error shrinks about five-fold from N = 20 to N = 100.
            let ratio = full_20 / full_100;
            assert!((3.5..7.0).contains(&ratio), "{partner:?}, X = {x}: error ratio {ratio}");
            // The sign and size of the phase lead.
            assert!(full_20 * lead_coefficient > 0.0, "{partner:?}, X = {x}: sign of {full_20}");
            assert!(
                full_20.abs() > 0.8 * (lead_coefficient / 20.0).abs()
                    && full_20.abs() < 1.3 * (lead_coefficient / 20.0).abs(),
                "{partner:?}, X = {x}: {full_20} against the lead estimate {}",
                lead_coefficient / 20.0
            );
            // The overlap-weighted increment removes most of it.
            assert!(weighted_20.abs() < 0.25 * full_20.abs(), "{partner:?}, X = {x}: {weighted_20} vs {full_20}");
            assert!(weighted_100.abs() < 0.25 * full_100.abs(), "{partner:?}, X = {x}: {weighted_100} vs {full_100}");
        }
    }
}
