//! Regimes of oblique binary collisions (Maw, Barber & Fawcett 1976; Di Maio & Di Renzo 2004;
//! docs/physics.md §4, §5 and §8) for the soft contact laws, through the public collision API
//! `dem_core::collision::collide` and Walton's operator.
//!
//! Set-up of every collision ([`dem_tests::oblique_collision`]): the unit sphere (d = m = 1)
//! comes from above with velocity `(v_s, 0, −v_n)`, no spin, `v_n = 0.01`, and hits a wall or a
//! unit sphere at rest; `v_s = ψ₁ μ v_n/κ`; `Δt = t_c/200` unless stated, with `t_c` the model's
//! head-on contact time for the contact's `m*` (1 for a wall, 1/2 for a pair); the initial gap
//! is half a step of travel (`θ = 1/2`: contact begins half-way through a step). With `χ = 7κ/4`,
//! `ζ = |ln e|/√(π² + ln² e)` and `ω₀ = √(k_n/m*)`, the results and tolerances below rest on four
//! facts, each derived where it is used:
//!
//! 1. **Coulomb impulse.** Velocity Verlet applies each sampled force for exactly one step in
//!    total (two half kicks), so in a step that slides the tangential impulse is `μ|F_n|Δt`
//!    exactly. A contact that slides at every step therefore has `J_t = μ Σ|F_n|Δt`, and with the
//!    measured restitution `e'` the normal impulse is `m*(1 + e')v_n` exactly. Undamped, this is
//!    `ψ₂ = ψ₁ − 2χ(1 + e')` to rounding.
//! 2. **Damped gross sliding** (docs/physics.md §5.3). The dashpot's jump to `c_n v_n` at first contact
//!    makes the contact stick for `t_s = (c_n/k_n)/(ψ₁ − 1)` while the spring catches up with the
//!    bound; the deficit `∫(μF_n − k_t ξ)dt = ½ μ c_n v_n t_s = 2μζ² m* v_n/(ψ₁ − 1)` is missing
//!    from the tangential impulse. In the tensile tail (`F_n < 0`, impulse `J_T m* v_n`,
//!    [`dem_tests::tensile_impulse`]) the bound `μ|F_n|` still acts: a sliding tail adds
//!    `2μ J_T m* v_n` relative to `μ J_n` (friction `μ|F_n|` while `J_n` counts `F_n < 0`
//!    negatively), a sticking one between 0 and that. In `ψ₂`, a tangential impulse excess
//!    `j μ m* v_n` shifts `ψ₂` by `−2χ j`.
//! 3. **First-step artefact** (docs/physics.md §5.3). With the LAMMPS-faithful full first increment the
//!    spring starts `θΔt` ahead of the overlap: a phase lead `ε = θ ω_n Δt = θπ/N` (normalised
//!    time) of the tangential oscillation.
//! 4. **Pair geometry** (docs/physics.md §5.3). A pair's normal rotates by `≈ v_s t/d` during the
//!    contact, so quantities measured along the first-contact normal pick up relative errors of
//!    order `G = (v_s/v_n)² v_n t_c/d` (measured: `e'` deviates by `≈ G`, `ψ₂` by `≈ 2χG`). Tests
//!    of sphere targets keep `v_s/v_n ≤ 8` (`G ≤ 1.4e-4` for LSD) and add `G`-terms to their
//!    tolerances; walls have `G = 0`.
//!
//! Findings recorded by the table tests (run with `--nocapture`): the undamped near-normal /
//! intermediate transition is at `ψ₁ = 1` to 3e-4; with damping it moves up (e = 0.95: 1.071,
//! 1.098, 1.117 for κ = 0.5, 0.75, 1); the intermediate / gross-sliding transition is at
//! `2χ(1 + e) − e` corrected for the tensile tail and the initial stick (item 2) to 0.1 %.

use dem_contact::regime::{self, DEFAULT_MIN_PHASE_FRACTION, Phase};
use dem_contact::{
    CollisionOperator, CollisionQuantities, HertzMindlin, HertzMindlinParameters, Regime, WaltonOperator,
};
use dem_core::collision::{SoftCollision, bisect_transition};
use dem_tests::{
    OBLIQUE_IMPACT_SPEED, Partner, RADIUS, chi, damping_ratio, gross_sliding_threshold, kinetic_energy, lsd,
    oblique_collision, tensile_impulse,
};
use proptest::prelude::*;
use std::convert::Infallible;
use std::f64::consts::PI;

/// Normal stiffness `k_n` (m g/d).
const KN: f64 = 1.0e8;

/// Default resolution: steps per contact time (`Δt = t_c/200`).
const STEPS: f64 = 200.0;

/// Fraction of a step's travel left as the initial gap by `CollisionOptions::new`: the first
/// overlap is `θ v_n Δt` with `θ = 1 − 0.5`, and the full first shear increment leads the
/// overlap by this fraction of a step.
const GAP_FRACTION: f64 = 0.5;

/// Largest `v_s/v_n` used against a sphere target in quantitative tests (item 4 of the module
/// docs).
const SPHERE_MAX_SLIP_RATIO: f64 = 8.0;

const V_N: f64 = OBLIQUE_IMPACT_SPEED;

/// LSD collision with restitution `e`, stiffness ratio `kappa` and friction `mu` at `ψ₁ = psi1`,
/// `steps` steps per contact time.
fn lsd_collision(e: f64, kappa: f64, mu: f64, partner: Partner, psi1: f64, steps: f64) -> SoftCollision {
    oblique_collision(&lsd(KN, e, kappa, mu), partner, V_N, psi1 * mu * V_N / kappa, steps, mu)
}

/// The Hertz–Mindlin law (LIGGGHTS form) with `E* = 1e9` (m g/d², glass-like for d = 5 mm) and
/// `G*` from Poisson ratio `nu`, and its stiffness ratio `κ = S_t/S_n = 4G*/E* = 2(1 − ν)/(2 − ν)`.
fn hertz_mindlin(nu: f64, e: f64, mu: f64) -> (HertzMindlin, f64) {
    let kappa = 2.0 * (1.0 - nu) / (2.0 - nu);
    let e_star = 1.0e9;
    let model = HertzMindlinParameters::from_effective_moduli(e_star, 0.25 * kappa * e_star, e, mu)
        .build()
        .expect("valid Hertz-Mindlin parameters");
    (model, kappa)
}

fn partner() -> impl Strategy<Value = Partner> {
    prop_oneof![Just(Partner::Wall), Just(Partner::Sphere)]
}

/// Largest `ψ₁` used against `partner` (item 4 of the module docs).
fn psi1_cap(partner: Partner, kappa: f64, mu: f64) -> f64 {
    match partner {
        Partner::Wall => f64::INFINITY,
        Partner::Sphere => SPHERE_MAX_SLIP_RATIO * kappa / mu,
    }
}

/// `G = (v_s/v_n)² v_n t_c/d` for a sphere target, 0 for a wall (item 4 of the module docs).
fn geometric(c: &SoftCollision, q: &CollisionQuantities, partner: Partner) -> f64 {
    match partner {
        Partner::Wall => 0.0,
        Partner::Sphere => (q.v_s / q.v_n).powi(2) * q.v_n * c.contact_time / (2.0 * RADIUS),
    }
}

/// `ω₀Δt` at `steps` steps per damped contact time `π/ω_d`.
fn omega0_dt(e: f64, steps: f64) -> f64 {
    let zeta = damping_ratio(e);
    PI / (steps * (1.0 - zeta * zeta).sqrt())
}

/// Phases of the contact with those of at most 1 % of the contact time merged, as the
/// classifier sees them.
fn merged_phases(c: &SoftCollision) -> Vec<Phase> {
    let raw = regime::phases(c.history.iter().map(|s| (s.normal_force, s.sliding)), c.dt);
    regime::merge_short_phases(raw, DEFAULT_MIN_PHASE_FRACTION * c.contact_time)
}

fn describe(phases: &[Phase], contact_time: f64) -> String {
    let parts: Vec<String> = phases
        .iter()
        .map(|p| format!("{}{:.3}", if p.sliding { "slip " } else { "stick " }, p.duration / contact_time))
        .collect();
    parts.join(", ")
}

/// Bisects `ψ₁` to 1e-3 between `low` and `high` for the switch of `above` on the regime of
/// `run(ψ₁)`, after checking that the bracket is one.
fn transition(
    low: f64,
    high: f64,
    run: impl Fn(f64) -> SoftCollision,
    above: impl Fn(Regime) -> bool + Copy,
) -> Result<f64, String> {
    let regime_at = |psi1: f64| run(psi1).regime(DEFAULT_MIN_PHASE_FRACTION);
    if above(regime_at(low)) || !above(regime_at(high)) {
        return Err(format!("[{low}, {high}] is no bracket: {} .. {}", regime_at(low), regime_at(high)));
    }
    let x = bisect_transition(low, high, 1e-3, |p| Ok::<_, Infallible>(regime_at(p)), above);
    Ok(x.unwrap_or_else(|never| match never {}))
}

/// Above the intermediate / gross-sliding transition: slip throughout, or (damped) the dashpot's
/// initial stick and then slip, which the 1 % rule calls near-normal once the stick exceeds 1 %
/// of `t_c` (e ≲ 0.9). In the brackets used (`ψ₁ ≥ 0.8 · 2.2`) no Maw near-normal contact exists.
fn slides_after_initial_stick(r: Regime) -> bool {
    matches!(r, Regime::GrossSliding | Regime::NearNormal)
}

/// The intermediate / gross-sliding boundary of the damped LSD contact as the classifier sees it
/// (it ignores the tensile tail): slip persists to the zero of `F_n` at `t*`, where the bound
/// `μF_n` falls at the rate `μ k_n v_n (e + J_T)` (the tail slows the separation from `e + J_T` to
/// `e`) and the slip has lost `μ m* v_n (1 + e + J_T)` less the initial-stick deficit
/// `2μζ² m* v_n/(ψ₁ − 1)` (module docs, item 2). So `ψ₁ − 2χ(1 + e + J_T) + 4χζ²/(ψ₁ − 1) >
/// −(e + J_T)`, i.e. `ψ₁ > 2χ(1 + e) − e + (2χ − 1)J_T − 4χζ²/(ψ₁ − 1)` (evaluated at `ψ₁ = b`).
fn refined_gross_sliding_threshold(kappa: f64, e: f64) -> f64 {
    let b = gross_sliding_threshold(kappa, e);
    let zeta = damping_ratio(e);
    b + (2.0 * chi(kappa) - 1.0) * tensile_impulse(e) - 4.0 * chi(kappa) * zeta * zeta / (b - 1.0)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// Undamped gross sliding (`ψ₁ > max(1, 4χ − 1)`): `ψ₂ = ψ₁ − 4χ`, i.e. `β = −1 + X`, to 1e-3.
    /// Every step slides (fact 1 of the module docs), so walls agree to rounding (measured 1e-9);
    /// the pair's geometric error `≈ 2χG ≤ 3.5 · 1.4e-4` stays below the tolerance.
    #[test]
    fn elastic_gross_sliding_follows_walton(
        kappa in 0.2f64..1.0,
        mu in 0.05f64..1.0,
        u in 0.0f64..1.0,
        partner in partner(),
    ) {
        let b = gross_sliding_threshold(kappa, 1.0);
        let (lo, hi) = (1.01 * b, (3.0 * b).min(psi1_cap(partner, kappa, mu)));
        prop_assume!(hi > lo);
        let c = lsd_collision(1.0, kappa, mu, partner, lo + u * (hi - lo), STEPS);
        let q = c.quantities(kappa, mu, 1.0);
        let psi2 = q.psi1 - 4.0 * chi(kappa);
        prop_assert!((q.psi2 - psi2).abs() < 1e-3, "psi1 = {}: psi2 = {}, theory {psi2}", q.psi1, q.psi2);
        prop_assert!((q.beta - (q.x - 1.0)).abs() < 1e-3, "beta = {}, -1 + X = {}", q.beta, q.x - 1.0);
        prop_assert_eq!(c.regime(DEFAULT_MIN_PHASE_FRACTION), Regime::GrossSliding);
    }

    /// Damped gross sliding: with `Δ = ψ₂ − (ψ₁ − 2χ(1 + e'))` (`e'` measured, fact 1), the
    /// initial stick bounds `Δ` from above by `2χ · 2ζ²/(ψ₁ − 1)` and the tensile tail from below
    /// by `−2χ · 2J_T` (fact 2). Margins: the stick estimate is linear in `t_s`; the slip's decay
    /// during the stick lengthens it by a relative `(ω_t t_s)²/2 ≤ 7 %` for `ψ₁ − 1 ≥ 10ζ`, and the
    /// full first increment and the force's `(1 − 4ζ²)` slope only shorten it, hence the factor 1.2.
    /// The sampled tail may hold up to half a step of the largest tension `c_n e v_n` more than the
    /// continuous one (the contact ends anywhere within the last step), `ζω₀Δt e` in `m* v_n`.
    /// Also checks that the contact slides throughout except for that initial stick.
    #[test]
    fn damped_gross_sliding_deviation_is_bounded(
        kappa in 0.2f64..1.0,
        mu in 0.05f64..1.0,
        e in 0.5f64..0.999,
        u in 0.0f64..1.0,
        partner in partner(),
    ) {
        let zeta = damping_ratio(e);
        let lo = (1.03 * gross_sliding_threshold(kappa, e)).max(1.0 + 10.0 * zeta);
        let hi = (3.0 * lo).min(psi1_cap(partner, kappa, mu));
        prop_assume!(hi > lo);
        let c = lsd_collision(e, kappa, mu, partner, lo + u * (hi - lo), STEPS);
        let q = c.quantities(kappa, mu, e);
        let two_chi = 2.0 * chi(kappa);
        let deviation = q.psi2 - (q.psi1 - two_chi * (1.0 + q.e_n_measured));
        let stick = 1.2 * 2.0 * zeta * zeta / (q.psi1 - 1.0);
        let tail = 2.0 * (tensile_impulse(e) + zeta * omega0_dt(e, STEPS) * e);
        let slack = 1e-4 + 2.0 * two_chi * geometric(&c, &q, partner);
        prop_assert!(
            deviation <= two_chi * stick + slack && deviation >= -two_chi * tail - slack,
            "psi1 = {}, e = {e}: deviation {deviation:+.3e} outside [{:+.3e}, {:+.3e}]",
            q.psi1, -two_chi * tail - slack, two_chi * stick + slack
        );
        // The stick at the start lasts about t_s = (c_n/k_n)/(ψ₁ − 1) = 2ζ/(ω₀(ψ₁ − 1)).
        let omega0 = (KN / partner.effective_mass()).sqrt();
        let t_s = 2.0 * zeta / (omega0 * (q.psi1 - 1.0));
        let phases = merged_phases(&c);
        let shape_ok = match phases.as_slice() {
            [slip] => slip.sliding,
            [stick, slip] => !stick.sliding && slip.sliding && stick.duration <= 1.5 * t_s + 2.0 * c.dt,
            _ => false,
        };
        prop_assert!(shape_ok, "psi1 = {}, e = {e}: phases {}", q.psi1, describe(&phases, c.contact_time));
    }

    /// `κ = 2/7` (`χ = 1/2`, equal normal and tangential periods), `e = 1`: only two regimes, with
    /// `β = 1` for `ψ₁ ≤ 1` and `β = −1 + 2/ψ₁` above (docs/physics.md §5.2). Near `ψ₁ = 1` from below
    /// the first-step artefact (fact 3) truncates the spring at the first step to the bound, which
    /// is *more* than the continuous spring by `θΔt μ v_n (1 − ψ₁)/κ`. That excess is a
    /// displacement of the tangential oscillator, which after half a period (the whole contact at
    /// κ = 2/7) contributes `∝ sin π = 0` to the slip; near the end it forces a reverse slip
    /// shorter than `θ ω_n Δt (1 − ψ₁)/(1 + ψ₁)`, under one step. Its effect on β is second order:
    /// measured below 1e-8 on walls, so 1e-6 plus the pair's geometric and lever-arm terms.
    #[test]
    fn kappa_two_sevenths_has_only_two_regimes(
        mu in 0.05f64..1.0,
        u in 0.0f64..1.0,
        partner in partner(),
    ) {
        let kappa = 2.0 / 7.0;
        let hi = psi1_cap(partner, kappa, mu).min(6.0);
        let psi1 = 0.02 * (hi / 0.02).powf(u);
        let c = lsd_collision(1.0, kappa, mu, partner, psi1, STEPS);
        let q = c.quantities(kappa, mu, 1.0);
        let expected = if q.psi1 <= 1.0 { 1.0 } else { -1.0 + 2.0 / q.psi1 };
        // A pair's lever arm `R − δ/2` changes the rotational part of the tangential compliance by
        // a relative `≤ δ_max/R` (`δ_max = v_n/ω₀`), which moves `β` by up to `2(1 + 1/ψ₁)δ_max/R`.
        let lever = match partner {
            Partner::Wall => 0.0,
            Partner::Sphere => q.v_n / (KN / partner.effective_mass()).sqrt() / RADIUS,
        };
        let tol = 1e-6 + 2.0 * (1.0 + 1.0 / q.psi1) * (geometric(&c, &q, partner) + lever);
        prop_assert!((q.beta - expected).abs() <= tol, "psi1 = {}: beta = {}, expected {expected}", q.psi1, q.beta);
        let r = c.regime(DEFAULT_MIN_PHASE_FRACTION);
        prop_assert_ne!(r, Regime::Intermediate);
        prop_assert_eq!(r, if q.psi1 < 1.0 { Regime::NearNormal } else { Regime::GrossSliding });
    }

    /// `ψ₁ → 0`, `e = 1`: `β → −cos(πω)`, `ω = √(7κ/2)` (docs/physics.md §5.2), within 0.02. Two
    /// corrections, both derived here and checked to 1e-3: the first-step artefact (fact 3) leads
    /// the tangential phase by `ωε`, so `β ≈ −cos(πω + ωε) ≈ −cos(πω) + ωε sin(πω)` (up to
    /// `1.5 · π/400 ≈ 0.012`); and the final slip, which starts where `(ψ₁/ω)|sin πω| = sin τ` and
    /// removes `Ψ`-change `χ(π − τ₁)²`, shifts β by at most `ψ₁ sin²(πω)/2` once it is resolved.
    #[test]
    fn grazing_limit_is_minus_cos_pi_omega(
        kappa in 0.2f64..1.0,
        mu in 0.05f64..1.0,
        log_psi1 in -3.0f64..-2.0,
        partner in partner(),
    ) {
        let psi1 = 10f64.powf(log_psi1);
        let c = lsd_collision(1.0, kappa, mu, partner, psi1, STEPS);
        let beta = c.quantities(kappa, mu, 1.0).beta;
        let omega = (3.5 * kappa).sqrt();
        let limit = -(PI * omega).cos();
        let artefact = omega * GAP_FRACTION * PI / STEPS * (PI * omega).sin();
        prop_assert!((beta - limit).abs() < 0.02, "kappa = {kappa}: beta = {beta}, limit {limit}");
        prop_assert!(
            (beta - limit - artefact).abs() <= 0.5 * psi1 * (PI * omega).sin().powi(2) + 1e-3,
            "kappa = {kappa}, psi1 = {psi1}: beta - limit = {:+.3e}, artefact {artefact:+.3e}",
            beta - limit
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// Invariants of every LSD collision, over all impact angles (`ψ₁ ∈ [0.01, 30]`):
    /// * `β ∈ [−1, 1]` (up to the `(ω₀Δt)²` of the discrete oscillator, see [`check_invariants`]) and
    ///   the kinetic energy (translational + rotational) does not grow. The
    ///   only non-dissipative error is Verlet's energy error at entry and exit, where its shadow
    ///   energy differs from the true one by `(ω₀Δt)² k_n δ²/8` with `δ < v_n Δt`: at most
    ///   `(ω₀Δt)⁴/4` of `½ m* v_n²` (4e-8 at `Δt = t_c/200`).
    /// * The measured `e'` equals `e`: the dashpot sees the half-step velocity, a lag of `Δt/2`
    ///   that acts as an added mass `−c_nΔt/2`, changing `ln e` by `≈ πζ²ω₀Δt/2`; and the contact's
    ///   end falls anywhere in the last step, which misplaces up to half a step of the final
    ///   tension `c_n e v_n` (`ζω₀Δt e`). Bound `eζω₀Δt(1 + πζ)` (2.9e-3 at e = 0.5; measured
    ///   1.8e-3), plus `2G` for pairs.
    /// * Pairs: linear momentum is conserved to rounding; both spheres receive the same torque
    ///   `(R − δ/2) n̂ × F_t` at every step, so their spin changes are equal. With momentum this is
    ///   the pair's angular momentum balance about the origin, but its orbital part needs the
    ///   positions, which `SoftCollision` does not give; so the spin change is checked against
    ///   `R n̂₀ × J` (J = m Δv), up to the lever arm's `δ/2` and the normal's rotation
    ///   `φ ≤ 2 v_s t_c/d`.
    /// * Walls: the sphere's angular momentum about its contact point is conserved exactly,
    ///   `I Δω = R n̂ × J` (lever arm `R`, fixed normal).
    #[test]
    fn lsd_collision_invariants(
        kappa in 0.2f64..1.0,
        mu in 0.05f64..1.0,
        e in 0.5f64..=1.0,
        u in 0.0f64..1.0,
        partner in partner(),
    ) {
        let psi1 = 0.01 * (30.0f64.min(psi1_cap(partner, kappa, mu)) / 0.01).powf(u);
        let c = lsd_collision(e, kappa, mu, partner, psi1, STEPS);
        let q = c.quantities(kappa, mu, e);
        let w0dt = omega0_dt(e, STEPS);
        check_invariants(&c, &q, partner, e, w0dt, true)?;
    }

    /// The invariants of [`lsd_collision_invariants`] for Hertz–Mindlin (LIGGGHTS form;
    /// `ν ∈ [0, 0.5]`). `β ∈ [−1, 1]` and the energy bound are checked only in gross sliding
    /// (`ψ₁ ≥ 1.03(4χ − 2/3)`, see [`hertz_mindlin_secant_law_regime_boundaries`]): the secant
    /// tangential spring `F_t = −S_t(δ) ξ` is not passive while it sticks (its stiffness changes at
    /// fixed `ξ`); near-normal elastic impacts gain energy (β < −1 at `ν ≲ 0.3`). The restitution
    /// bound of the LSD test is used with `ω₀Δt → π/N` (measured errors are smaller: 4e-4 at
    /// e = 0.5).
    #[test]
    fn hertz_mindlin_collision_invariants(
        nu in 0.0f64..0.5,
        mu in 0.05f64..1.0,
        e in 0.5f64..=1.0,
        u in 0.0f64..1.0,
        partner in partner(),
    ) {
        let (model, kappa) = hertz_mindlin(nu, e, mu);
        let psi1 = 0.01 * (30.0f64.min(psi1_cap(partner, kappa, mu)) / 0.01).powf(u);
        let c = oblique_collision(&model, partner, V_N, psi1 * mu * V_N / kappa, STEPS, mu);
        let q = c.quantities(kappa, mu, e);
        let gross = q.psi1 >= 1.03 * (4.0 * chi(kappa) - 2.0 / 3.0);
        check_invariants(&c, &q, partner, e, omega0_dt(e, STEPS), gross)?;
    }

    /// Cross-model check against Walton's operator (`β₀ = 1`) in undamped gross sliding: applied to
    /// the same pre-collision bodies it reproduces its closed form `β = −1 + X`, `e' = e` to
    /// rounding, and the LSD post-collision velocities and spins agree with it to the LSD
    /// accuracy of [`elastic_gross_sliding_follows_walton`] (1e-6 v_n on walls, plus `4G v_n` on
    /// pairs).
    #[test]
    fn walton_operator_agrees_with_lsd_in_gross_sliding(
        kappa in 0.2f64..1.0,
        mu in 0.05f64..1.0,
        u in 0.0f64..1.0,
        partner in partner(),
    ) {
        let b = gross_sliding_threshold(kappa, 1.0);
        let (lo, hi) = (1.01 * b, (3.0 * b).min(psi1_cap(partner, kappa, mu)));
        prop_assume!(hi > lo);
        let c = lsd_collision(1.0, kappa, mu, partner, lo + u * (hi - lo), STEPS);
        let q = c.quantities(kappa, mu, 1.0);
        let walton = WaltonOperator::new(1.0, 1.0, mu).unwrap();
        let out = walton.collide(&c.before.0, &c.before.1, &c.normal);
        prop_assert!(!out.sticking);
        let qw = CollisionQuantities::measure(
            (&c.before.0, &c.before.1), (&out.first, &out.second), &c.normal, kappa, mu, 1.0,
        );
        prop_assert!((qw.beta - (qw.x - 1.0)).abs() < 1e-12, "Walton beta {} vs -1 + X = {}", qw.beta, qw.x - 1.0);
        prop_assert!((qw.e_n_measured - 1.0).abs() < 1e-12);
        let tol = (1e-6 + 4.0 * geometric(&c, &q, partner)) * V_N;
        let lsd_bodies = [c.after.0, c.after.1];
        for (soft, hard) in lsd_bodies.iter().zip([out.first, out.second]) {
            let dv = (soft.velocity - hard.velocity).norm();
            let dw = RADIUS * (soft.angular_velocity - hard.angular_velocity).norm();
            prop_assert!(dv <= tol && dw <= tol, "psi1 = {}: |dv| = {dv:.3e}, R|dw| = {dw:.3e} > {tol:.3e}", q.psi1);
        }
    }

    /// Hertz–Mindlin, `e = 1`, gross sliding (`ψ₁ > 4χ − 2/3` for the secant law, see
    /// [`hertz_mindlin_secant_law_regime_boundaries`]): `ψ₂ = ψ₁ − 4χ` to 1e-3 (fact 1; the
    /// dashpots vanish at e = 1). The pair's geometric term is larger than LSD's because the
    /// Hertz contact at `v_n = 0.01` lasts 8 times longer; the tolerance adds `4χG`.
    #[test]
    fn hertz_mindlin_elastic_gross_sliding_follows_walton(
        nu in 0.0f64..0.5,
        mu in 0.05f64..1.0,
        u in 0.0f64..1.0,
        partner in partner(),
    ) {
        let (model, kappa) = hertz_mindlin(nu, 1.0, mu);
        let b = 4.0 * chi(kappa) - 2.0 / 3.0;
        let (lo, hi) = (1.01 * b, (3.0 * b).min(psi1_cap(partner, kappa, mu)));
        prop_assume!(hi > lo);
        let psi1 = lo + u * (hi - lo);
        let c = oblique_collision(&model, partner, V_N, psi1 * mu * V_N / kappa, STEPS, mu);
        let q = c.quantities(kappa, mu, 1.0);
        let tol = 1e-3 + 4.0 * chi(kappa) * geometric(&c, &q, partner);
        let psi2 = q.psi1 - 4.0 * chi(kappa);
        prop_assert!((q.psi2 - psi2).abs() < tol, "psi1 = {}: psi2 = {}, theory {psi2}", q.psi1, q.psi2);
        prop_assert_eq!(c.regime(DEFAULT_MIN_PHASE_FRACTION), Regime::GrossSliding);
    }
}

/// The invariants documented at [`lsd_collision_invariants`]; `passive` adds `β ∈ [−1, 1]` and
/// the energy bound.
fn check_invariants(
    c: &SoftCollision,
    q: &CollisionQuantities,
    partner: Partner,
    e: f64,
    w0dt: f64,
    passive: bool,
) -> Result<(), TestCaseError> {
    let g = geometric(c, q, partner);
    let zeta = damping_ratio(e);
    let e_tol = e * zeta * w0dt * (1.0 + PI * zeta) + 1e-6 + 2.0 * g;
    prop_assert!(
        (q.e_n_measured - e).abs() <= e_tol,
        "psi1 = {}: e' = {}, e = {e}, tolerance {e_tol:.2e}",
        q.psi1,
        q.e_n_measured
    );
    if passive {
        // A stuck tangential spring is a harmonic oscillator at `ω_t = ω₀√(7κ/2) ≤ 1.9 ω₀`, so
        // `|β| ≤ 1` in continuous time. Discretely its slip amplitude can grow by a relative
        // `(θω_tΔt)²/2` (the full first increment starts the spring `θΔt` ahead, fact 3) plus
        // `(ω_tΔt)²/8` (Verlet's shadow energy): at most `3.5(ω₀Δt)²(θ²/2 + 1/8) < (ω₀Δt)²`
        // (measured 2.2e-5 at κ = 0.284, ψ₁ = 0.01, against the bound 2.5e-4).
        let beta_bound = 1.0 + w0dt * w0dt;
        prop_assert!(q.beta.abs() <= beta_bound, "psi1 = {}: beta = {}, bound {beta_bound}", q.psi1, q.beta);
        let before = kinetic_energy(&c.before.0) + kinetic_energy(&c.before.1);
        let after = kinetic_energy(&c.after.0) + kinetic_energy(&c.after.1);
        let verlet = 0.25 * w0dt.powi(4) * 0.5 * partner.effective_mass() * q.v_n * q.v_n;
        prop_assert!(after <= before * (1.0 + 1e-12) + verlet, "psi1 = {}: KE {before:.6e} -> {after:.6e}", q.psi1);
    }
    let (m0, t0) = (&c.before.0, &c.before.1);
    let (m1, t1) = (&c.after.0, &c.after.1);
    let impulse = (m1.velocity - m0.velocity) / m0.inverse_mass;
    let spin_change = (m1.angular_velocity - m0.angular_velocity) / m0.inverse_inertia;
    let lever = RADIUS * c.normal.cross(&impulse);
    let scale = RADIUS * impulse.norm();
    match partner {
        Partner::Wall => {
            prop_assert!((spin_change - lever).norm() <= 1e-12 * scale, "I dw = {spin_change}, R n x J = {lever}");
        }
        Partner::Sphere => {
            let p0 = m0.velocity / m0.inverse_mass + t0.velocity / t0.inverse_mass;
            let p1 = m1.velocity / m1.inverse_mass + t1.velocity / t1.inverse_mass;
            prop_assert!((p1 - p0).norm() <= 1e-12 * p0.norm(), "momentum {p0} -> {p1}");
            let target_spin_change = (t1.angular_velocity - t0.angular_velocity) / t0.inverse_inertia;
            prop_assert!(
                (spin_change - target_spin_change).norm() <= 1e-12 * spin_change.norm() + 1e-300,
                "spin changes {spin_change} vs {target_spin_change}"
            );
            let max_overlap = q.v_n / (KN / partner.effective_mass()).sqrt();
            let rotation = 2.0 * q.v_s * c.contact_time / (2.0 * RADIUS);
            let tol = scale * rotation + impulse.norm() * max_overlap + 1e-12 * scale;
            prop_assert!((spin_change - lever).norm() <= tol, "I dw = {spin_change}, R n x J = {lever}, tol {tol:.2e}");
        }
    }
    Ok(())
}

/// Bisected regime transitions (docs/physics.md §5.2, item 5, and §8), by proptest:
/// * intermediate / gross sliding, `κ ∈ [0.5, 1]`, `e ∈ [0.6, 1)`: within 2.5 % of
///   `2χ(1 + e) − e` and within 0.5 % of [`refined_gross_sliding_threshold`]. The refinement is
///   −2.3 % at κ = 0.5, e = 0.6 (initial-stick deficit `4χζ²/(b − 1)` against the tail's
///   `(2χ − 1)J_T`), which is why the simple formula's 2 % is exceeded there (measured −2.2 %).
///   For `e ≥ 0.95` the dashpot's initial stick is shorter than 1 % of `t_c` and the classifier's
///   `gross-sliding` alone gives the same transition.
/// * near-normal / intermediate, `e = 1`, `κ ∈ (2/7, 1]`: at `ψ₁ = 1` within 2 % (measured 3e-4;
///   the stick condition at `τ = 0⁺` is `ψ₁τ ≤ τ`, and the first slip phase grows as
///   `arccos((2χ − ψ₁)/(2χ − 1))`, exceeding 1 % of the contact for `ψ₁ − 1 ≳ 1e-3`).
mod transitions {
    use super::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]

        #[test]
        fn gross_sliding_transition_matches_theory(
            kappa in 0.5f64..1.0,
            e in 0.6f64..1.0,
            mu in 0.05f64..1.0,
            partner in partner(),
        ) {
            let b = gross_sliding_threshold(kappa, e);
            let run = |psi1| lsd_collision(e, kappa, mu, partner, psi1, STEPS);
            let x = transition(0.8 * b, 1.5 * b, run, slides_after_initial_stick).map_err(TestCaseError::fail)?;
            let refined = refined_gross_sliding_threshold(kappa, e);
            prop_assert!((x / b - 1.0).abs() < 0.025, "kappa = {kappa}, e = {e}: {x} vs 2chi(1+e)-e = {b}");
            prop_assert!((x / refined - 1.0).abs() < 0.005, "kappa = {kappa}, e = {e}: {x} vs refined {refined}");
            if e >= 0.95 {
                let literal = transition(0.8 * b, 1.5 * b, run, |r| r == Regime::GrossSliding)
                    .map_err(TestCaseError::fail)?;
                prop_assert!((literal - x).abs() <= 2e-3, "gross-sliding alone: {literal}, with initial stick: {x}");
            }
        }

        #[test]
        fn elastic_near_normal_transition_is_at_psi1_one(
            kappa in 0.29f64..1.0,
            mu in 0.05f64..1.0,
            partner in partner(),
        ) {
            let run = |psi1| lsd_collision(1.0, kappa, mu, partner, psi1, STEPS);
            let x = transition(0.5, 1.5, run, |r| r != Regime::NearNormal).map_err(TestCaseError::fail)?;
            prop_assert!((x - 1.0).abs() < 0.02, "kappa = {kappa}: transition at {x}");
        }
    }
}

/// The table of regime transitions on a wall (printed for the documentation), with checks:
/// * near-normal / intermediate: 1 within 2 % undamped; with damping it lies above 1 (the
///   dashpot's initial stick must end before Maw's first slip can begin) and grows with the
///   damping and with κ (measured at `Δt = t_c/200`: e = 0.95 gives 1.071, 1.098, 1.117 for
///   κ = 0.5, 0.75, 1; docs/physics.md §8 quotes ≈ 1.07). Also printed at `t_c/1000`;
/// * intermediate / gross sliding: as in [`transitions`], for `e` down to 0.6.
#[test]
fn regime_transition_table() {
    let mu = 0.5;
    let partner = Partner::Wall;
    println!("near-normal / intermediate transition (psi1), wall, mu = {mu}:");
    let kappas = [0.5, 0.75, 1.0];
    let mut previous_e: Option<Vec<f64>> = None;
    for e in [1.0, 0.95, 0.9, 0.8] {
        let mut row = Vec::new();
        for kappa in kappas {
            let at = |steps: f64| {
                transition(0.5, 2.0, |p| lsd_collision(e, kappa, mu, partner, p, steps), |r| r != Regime::NearNormal)
                    .unwrap()
            };
            let (x, fine) = (at(STEPS), at(1000.0));
            let above = lsd_collision(e, kappa, mu, partner, x + 2e-3, STEPS);
            println!(
                "  e = {e:4}, kappa = {kappa:4}: {x:.4} (t_c/1000: {fine:.4}); just above: {} [{}]",
                above.regime(DEFAULT_MIN_PHASE_FRACTION),
                describe(&merged_phases(&above), above.contact_time)
            );
            if e == 1.0 {
                assert!((x - 1.0).abs() < 0.02, "e = 1, kappa = {kappa}: {x}");
            } else {
                assert!(x > 1.02 && x < 1.5, "e = {e}, kappa = {kappa}: {x}");
            }
            if let Some(&left) = row.last() {
                assert!(e == 1.0 || x > left, "e = {e}: not increasing with kappa: {row:?}, {x}");
            }
            row.push(x);
        }
        if let Some(prev) = &previous_e {
            assert!(row.iter().zip(prev).all(|(x, p)| x > p), "not increasing with damping: {prev:?} -> {row:?}");
        }
        previous_e = Some(row);
    }
    println!("intermediate / gross-sliding transition (psi1), wall, mu = {mu}:");
    for e in [1.0, 0.95, 0.9, 0.8, 0.7, 0.6] {
        for kappa in kappas {
            let b = gross_sliding_threshold(kappa, e);
            let refined = refined_gross_sliding_threshold(kappa, e);
            let run = |p| lsd_collision(e, kappa, mu, partner, p, STEPS);
            let x = transition(0.8 * b, 1.5 * b, run, slides_after_initial_stick).unwrap();
            let literal = transition(0.8 * b, 1.5 * b, run, |r| r == Regime::GrossSliding).ok();
            let above = run(x + 2e-3);
            println!(
                "  e = {e:4}, kappa = {kappa:4}: {x:.4}; 2chi(1+e)-e = {b:.4} ({:+.2} %), refined {refined:.4} ({:+.2} %); \
                 'gross-sliding' alone: {}; just above: {} [{}]",
                100.0 * (x / b - 1.0),
                100.0 * (x / refined - 1.0),
                literal.map_or("never below 1.5 b".to_owned(), |l| format!("{l:.4}")),
                above.regime(DEFAULT_MIN_PHASE_FRACTION),
                describe(&merged_phases(&above), above.contact_time)
            );
            assert!((x / b - 1.0).abs() < 0.025 && (x / refined - 1.0).abs() < 0.005, "e = {e}, kappa = {kappa}: {x}");
        }
    }
}

/// Hertz–Mindlin in the LIGGGHTS form, `e = 1`: the secant spring `F_t = −S_t(δ)ξ` with
/// `S_t = 8G*a ∝ δ^{1/2}` moves both of Maw's boundaries, derived here:
/// * at `τ → 0⁺` the stuck spring is `8G* a v_s t` against `μ (4/3) E* a v_n t`, so the contact
///   sticks iff `6G* v_s ≤ μE* v_n`, i.e. `ψ₁ ≤ 2/3` (Maw's incremental law: `ψ₁ ≤ 1`);
/// * in slip `S_t ξ = μF_n`; slip persists while `d(S_t ξ)/dt = S_t' ξ δ̇ + S_t u ≥ μ S_n δ̇` with
///   `S_t' ξ = μF_n/(2δ) = (2/3)μE*a` and `μS_n = 2μE*a`, i.e. `κu/(μ δ̇) > 2/3`; at the end
///   (`δ̇ = −v_n`) that is `ψ₂ > −2/3`, so gross sliding needs `ψ₁ > 4χ − 2/3` (Maw: `4χ − 1`).
///
/// Measured at `Δt = t_c/200` for ν = 0, 0.25, 0.5, wall and sphere; checked to 0.5 %.
#[test]
fn hertz_mindlin_secant_law_regime_boundaries() {
    let mu = 0.5;
    for nu in [0.0, 0.25, 0.5] {
        let (model, kappa) = hertz_mindlin(nu, 1.0, mu);
        let gross = 4.0 * chi(kappa) - 2.0 / 3.0;
        for partner in [Partner::Wall, Partner::Sphere] {
            let run = |psi1: f64| oblique_collision(&model, partner, V_N, psi1 * mu * V_N / kappa, STEPS, mu);
            let first = transition(0.3, 1.5, run, |r| r != Regime::NearNormal).unwrap();
            let last = transition(0.8 * gross, 1.5 * gross, run, |r| r == Regime::GrossSliding).unwrap();
            println!(
                "Hertz-Mindlin nu = {nu}, kappa = {kappa:.4}, {partner:?}: near-normal/intermediate at {first:.4} \
                 (2/3), gross sliding from {last:.4} (4chi - 2/3 = {gross:.4}; Maw 4chi - 1 = {:.4})",
                4.0 * chi(kappa) - 1.0
            );
            assert!((first / (2.0 / 3.0) - 1.0).abs() < 0.005, "{first}");
            assert!((last / gross - 1.0).abs() < 0.005, "{last} vs {gross}");
        }
    }
}

/// LSD converges to Walton's operator in gross sliding (`ψ₁ = 3(4χ − 1)`, e = 0.95, μ = 0.5).
/// The continuous damped LSD is *not* Walton's operator: by fact 2 of the module docs it differs
/// by `Δβ_c = (2χ/ψ₁)(2J_T − 2ζ²/(ψ₁ − 1))` (≈ 2e-4 here; matched by `Δt = t_c/51200` runs to
/// 1e-6). So `|β_LSD − β_W|` does not decrease monotonically with Δt (at `t_c/50` the Δt error
/// partly cancels `Δβ_c`: measured 6.5e-5, then 2.1e-4 at `t_c/200` and `t_c/800`, κ = 3/4,
/// wall). What decreases is the distance to the continuous LSD value, `|β_LSD − β_W − Δβ_c|`,
/// checked over `t_c/50 → t_c/200 → t_c/800` on walls; `|β_LSD − β_W| < 5e-3` (indeed < 1e-3) at
/// every Δt and both targets.
#[test]
fn lsd_converges_to_walton_in_gross_sliding() {
    let (mu, e) = (0.5, 0.95);
    let zeta = damping_ratio(e);
    let resolutions = [50.0, 200.0, 800.0, 3200.0];
    println!("beta_LSD - beta_Walton in gross sliding, e = {e}, mu = {mu} (dt = t_c/N):");
    for kappa in [0.3, 0.5, 0.75, 1.0] {
        let psi1 = 3.0 * (4.0 * chi(kappa) - 1.0);
        let offset = 2.0 * chi(kappa) / psi1 * (2.0 * tensile_impulse(e) - 2.0 * zeta * zeta / (psi1 - 1.0));
        for partner in [Partner::Wall, Partner::Sphere] {
            let differences: Vec<f64> = resolutions
                .iter()
                .map(|&n| {
                    let c = lsd_collision(e, kappa, mu, partner, psi1, n);
                    let q = c.quantities(kappa, mu, e);
                    let walton = WaltonOperator::new(e, 1.0, mu).unwrap().beta_solid_spheres(q.v_n, q.v_s);
                    q.beta - walton
                })
                .collect();
            let cells: Vec<String> =
                resolutions.iter().zip(&differences).map(|(n, d)| format!("N = {n}: {d:+.3e}")).collect();
            println!(
                "  kappa = {kappa:4}, psi1 = {psi1:6.3}, {partner:?}: {}; continuous {offset:+.3e}",
                cells.join(", ")
            );
            assert!(differences.iter().all(|d| d.abs() < 1e-3), "{differences:?}");
            let to_continuous: Vec<f64> = differences.iter().map(|d| (d - offset).abs()).collect();
            if partner == Partner::Wall {
                assert!(
                    to_continuous[0] > to_continuous[1] && to_continuous[1] > to_continuous[2],
                    "kappa = {kappa}: |beta - beta_W - offset| = {to_continuous:?}"
                );
                assert!(to_continuous[2] < 0.15 * offset, "kappa = {kappa}: {to_continuous:?} vs offset {offset}");
            }
        }
    }
}
