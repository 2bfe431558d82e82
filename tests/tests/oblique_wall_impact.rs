//! The seed's Appendix-C sphere–wall example (docs/physics.md §4 and §8 item 6): a unit sphere hits
//! a static base with `v = (−100, 0, −50)` and a tiny spin, `κ = 2/7`, `μ = 0.5`, `k_n = 1e8`.
//!
//! The contact is in gross sliding (`ψ₁ = κ v_s/(μ v_n) = 1.14 > max(1, 2χ(1+e) − e) = 1`), so
//! the tangential coefficient must follow Walton's sliding branch
//! `β = −1 + (7/2) μ (1 + e_n) |v_n|/|v_s|`, where `7/2 = m*/m_t` is computed here from the
//! sphere's mass and inertia. `β = −(v_s*·k̂_s)/|v_s|` with `v_s` the slip velocity of the
//! contact point relative to the wall and `k̂_s` its pre-collision direction (docs/physics.md §7.1).
//!
//! The damped LSD law differs from Walton's operator by the short initial stick that the
//! dashpot's force jump causes (docs/physics.md §5.3): over a time `(c_n/k_n)/(ψ₁ − 1)` the spring
//! force stays below `μF_n`, which removes a fraction `2ζ²/((1+e)(ψ₁−1))` of the sliding
//! impulse (≈ 1.9e-3 at `e = 0.95`, so `Δβ ≈ −3.3e-3`), partly offset by friction during the
//! tensile tail (`+2ζ²e/(1+e)` of the impulse, `Δβ ≈ +0.9e-3`). Hence the 0.005 tolerance on
//! `β`, and the tolerances of the `e_w = 0.9644` check below.
//!
//! The result is independent of the impact speed only if the wall contact's lever arm is the
//! radius `R` ([`dem_contact::ContactModel::wall_lever_arm`]). With the pair lever arm
//! `R − δ/2` the spin-up would fall short by the force-weighted mean of `δ/2R`, about 0.4 % at
//! `v_n = 50` (peak overlap `5e-3 d`), and `β` by about 5e-3 more.

use dem_core::{Particle, PeriodicBox, Vec3, WallFacing};
use dem_tests::{ContactTimer, lsd, lsd_contact_time, simulation, static_wall, unit_sphere, wall_slip_velocity};

const KN: f64 = 1.0e8;
const KAPPA: f64 = 2.0 / 7.0;
const MU: f64 = 0.5;

/// Contact normal from the sphere to the base.
fn normal() -> Vec3 {
    Vec3::new(0.0, 0.0, -1.0)
}

/// Spin giving the seed's `R r̂ × ω = 6.25e-3 ĵ` (ω = 2.5 î rad/s at d = 5 mm), rescaled to
/// d = 1: `ω = 0.0125 î`.
fn spin() -> Vec3 {
    Vec3::new(0.0125, 0.0, 0.0)
}

/// Runs the impact with wall restitution `e_wall` at `Δt = t_c/steps_per_contact` and returns
/// the sphere before and after.
fn impact(e_wall: f64, steps_per_contact: f64) -> (Particle, Particle) {
    let model = lsd(KN, e_wall, KAPPA, MU);
    let dt = lsd_contact_time(KN, e_wall, 1.0) / steps_per_contact;
    let v = Vec3::new(-100.0, 0.0, -50.0);
    // Gap of 10.3 steps' travel: the contact starts part-way through a step.
    let mut sphere = unit_sphere(0, Vec3::new(10.0, 10.0, 0.5 + 10.3 * 50.0 * dt), v);
    sphere.angular_velocity = spin();
    let base = static_wall("base", 0.0, WallFacing::Up, model);
    let mut sim = simulation(vec![sphere], PeriodicBox::new(20.0, 20.0), model, vec![base], Vec3::zeros(), 0.1, dt);
    let before = sim.particles()[0];
    let mut timer = ContactTimer::default();
    for _ in 0..(3.0 * steps_per_contact) as usize {
        sim.step().unwrap();
        timer.record(sim.time(), 0.5 - sim.particles()[0].position.z);
        if timer.end.is_some() {
            break;
        }
    }
    assert!(timer.end.is_some(), "the sphere left the wall");
    sim.run(3).unwrap();
    assert_eq!(sim.statistics().wall_contacts, 0);
    (before, sim.particles()[0])
}

/// `m*/m_t = 1 + m R²/I` for a sphere on a wall, from the particle's own mass and inertia.
fn mass_ratio(p: &Particle) -> f64 {
    1.0 + p.mass() * p.radius * p.radius / p.inertia()
}

/// Measured β and Walton's sliding β for the given pre/post states and nominal `e`.
fn betas(before: &Particle, after: &Particle, e: f64) -> (f64, f64) {
    let n = normal();
    let slip_before = wall_slip_velocity(before, n);
    let slip_after = wall_slip_velocity(after, n);
    let direction = slip_before / slip_before.norm();
    let measured = -slip_after.dot(&direction) / slip_before.norm();
    let v_n = before.velocity.dot(&n).abs();
    let walton = -1.0 + mass_ratio(before) * MU * (1.0 + e) * v_n / slip_before.norm();
    (measured, walton)
}

#[test]
fn sliding_beta_follows_walton() {
    let e = 0.95;
    for steps in [100.0, 1000.0] {
        let (before, after) = impact(e, steps);
        let (beta, walton) = betas(&before, &after, e);
        let e_meas = after.velocity.z / -before.velocity.z;
        println!(
            "dt = t_c/{steps}: beta = {beta:.5}, Walton {walton:.5}, diff {:+.2e}; e = {e_meas:.5}",
            beta - walton
        );
        // docs/physics.md §4: Walton's operator gives β = 0.70625 for this example.
        assert!((walton - 0.70625).abs() < 1e-6, "{walton}");
        assert!((beta - walton).abs() < 5e-3, "beta = {beta}, Walton {walton}");
        assert!((e_meas - e).abs() < 2e-3 * e, "e = {e_meas}");
    }
}

/// docs/physics.md §8 item 6: with the wall restitution `e_w = 0.9644` (≈ 0.95^{1/√2}, the LAMMPS
/// mass-convention mismatch) the seed's `‖v_t*‖ = 50.89` and `‖R r̂ × ω*‖ = 122.76` follow from
/// Walton's sliding operator: `‖v_t*‖ = 100 − J` and `‖Rω*‖ = (mR²/I) J` with the sliding
/// impulse per unit mass `J = μ(1+e_w)·50`. The LSD values differ from Walton's by the
/// initial-stick impulse deficit, a fraction `f = 2ζ²/((1+e_w)(ψ₁−1)) ≈ 9.5e-4` of `J` (module
/// docs), i.e. by `≈ 0.05` and `≈ 0.12`; the tolerances are twice those, and `2(1+β)f` for `β`.
#[test]
fn seed_example_with_mismatched_wall_restitution() {
    let e_w = 0.9644;
    let v_n = 50.0;
    let impulse = MU * (1.0 + e_w) * v_n;
    let ln_e = e_w.ln();
    let zeta = ln_e.abs() / (std::f64::consts::PI.powi(2) + ln_e * ln_e).sqrt();
    let psi1 = KAPPA * 100.0 / (MU * v_n);
    let deficit = 2.0 * zeta * zeta / ((1.0 + e_w) * (psi1 - 1.0));
    for steps in [100.0, 1000.0] {
        let (before, after) = impact(e_w, steps);
        let n = normal();
        let v_t = (after.velocity - after.velocity.dot(&n) * n).norm();
        let r_omega = (after.radius * n.cross(&after.angular_velocity)).norm();
        let (beta, walton) = betas(&before, &after, e_w);
        let spin_factor = before.mass() * before.radius.powi(2) / before.inertia();
        let vt_walton = 100.0 - impulse;
        let r_omega_walton = spin_factor * impulse;
        println!(
            "e_w = {e_w}, dt = t_c/{steps}: |v_t*| = {v_t:.4} (Walton {vt_walton:.4}, seed 50.89), \
             |R w*| = {r_omega:.4} (Walton {r_omega_walton:.4}, seed 122.76), \
             beta = {beta:.5} (Walton {walton:.5}); deficit estimate {deficit:.2e}"
        );
        assert!((vt_walton - 50.89).abs() < 0.01 && (r_omega_walton - 122.76).abs() < 0.02);
        assert!((v_t - vt_walton).abs() < 2.0 * deficit * impulse, "|v_t*| = {v_t}");
        assert!((r_omega - r_omega_walton).abs() < 2.0 * deficit * spin_factor * impulse, "|R w*| = {r_omega}");
        assert!((beta - walton).abs() < 2.0 * (1.0 + walton) * deficit, "beta = {beta}, Walton {walton}");
    }
}
