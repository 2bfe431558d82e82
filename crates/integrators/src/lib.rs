//! Time integrators for rigid spheres.
//!
//! An [`Integrator`] advances one body's degrees of freedom in two halves around the force
//! computation, as LAMMPS's `fix nve/sphere` does: [`Integrator::pre_force`] runs before the
//! forces of the new step are known, [`Integrator::post_force`] after. The engine calls both
//! once per particle per step through static dispatch, so an integrator costs nothing beyond
//! its arithmetic.
//!
//! The body is seen through [`BodyMut`], a set of borrows of the engine's particle record:
//! this crate knows nothing of how particles are stored. What a scheme keeps per body beyond
//! the record (Gear's higher derivatives) is its [`Integrator::BodyState`], which the engine
//! stores in an array aligned with the particles; velocity Verlet's is `()`, so it costs
//! nothing.
//!
//! Two schemes: [`VelocityVerlet`] (the default, symplectic, second order) and [`Gear`]'s
//! predictor–corrector (five values for translation, four for rotation).
//!
//! ```
//! use dem_integrators::{BodyMut, Integrator, VelocityVerlet, Vec3};
//!
//! // A unit mass falling under unit gravity from rest for 1 time unit: exact for Verlet.
//! let (mut x, mut v, mut w) = (Vec3::zeros(), Vec3::zeros(), Vec3::zeros());
//! let (f, t) = (Vec3::new(0.0, 0.0, -1.0), Vec3::zeros());
//! let dt = 0.01;
//! let mut state = ();
//! for _ in 0..100 {
//!     let mut body = BodyMut { position: &mut x, velocity: &mut v, angular_velocity: &mut w,
//!                              force: &f, torque: &t, inverse_mass: 1.0, inverse_inertia: 10.0 };
//!     VelocityVerlet.pre_force(&mut body, &mut state, dt);
//!     VelocityVerlet.post_force(&mut body, &mut state, dt);
//! }
//! assert!((x.z + 0.5).abs() < 1e-12);
//! assert!((v.z + 1.0).abs() < 1e-12);
//! ```

use serde::{Deserialize, Serialize};

mod gear;

pub use gear::{ForceDependence, Gear, GearState};

/// Three-vector of `f64`.
pub type Vec3 = nalgebra::Vector3<f64>;

/// Mutable view of one rigid sphere's state and the load on it.
#[derive(Debug)]
pub struct BodyMut<'a> {
    /// Centre position (length).
    pub position: &'a mut Vec3,
    /// Centre velocity (length/time).
    pub velocity: &'a mut Vec3,
    /// Angular velocity (1/time).
    pub angular_velocity: &'a mut Vec3,
    /// Total force on the body (force), from the latest force computation.
    pub force: &'a Vec3,
    /// Total torque about the centre (force × length).
    pub torque: &'a Vec3,
    /// `1/m` (1/mass).
    pub inverse_mass: f64,
    /// `1/I` with `I` the moment of inertia about a diameter (1/(mass × length²)).
    pub inverse_inertia: f64,
}

/// The kinematic state of a body as the engine holds it, by value (for
/// [`Integrator::full_step`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kinematics {
    /// Centre position (length).
    pub position: Vec3,
    /// Centre velocity (length/time).
    pub velocity: Vec3,
    /// Angular velocity (1/time).
    pub angular_velocity: Vec3,
}

/// Which full-step state [`Integrator::full_step`] reconstructs from the values the engine
/// holds inside step `n` (between `pre_force` and `post_force`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepEnd {
    /// The state at the end of step `n − 1` (before `pre_force` of step `n`).
    Previous,
    /// The state at the end of step `n` (after `post_force` of step `n`), assuming the body
    /// felt only the free acceleration in step `n`.
    Current,
}

/// A two-stage time integrator for translation and rotation of spheres.
///
/// Contract, per step of size `dt`: `pre_force` for every body; then the engine moves the
/// boundaries, computes forces and torques at the new positions; then `post_force` for every
/// body. Positions must change only in `pre_force`. The engine may fuse `post_force` of one
/// step with `pre_force` of the next in one pass over the particles; a run ends with
/// `post_force`, so between runs the bodies hold full-step states.
///
/// Per-body state ([`Integrator::BodyState`]) is kept by the engine in an array aligned with
/// the particles (re-ordered with them, split with them between threads, saved in
/// checkpoints when the state type is serialisable). It is set by
/// [`Integrator::initialise`] at set-up, after the particles are changed by hand
/// (`Simulation::refresh`) and after a restore from a state that does not hold it; it must
/// not depend on the time step except through [`Integrator::time_step_changed`].
pub trait Integrator: Clone + std::fmt::Debug + Send + Sync {
    /// What the scheme keeps per body between steps (`()` for a one-step scheme).
    type BodyState: Copy + Default + std::fmt::Debug + PartialEq + Send + Sync;

    /// Name of the scheme as scenarios and checkpoints spell it (`"velocity-verlet"`, `"gear"`).
    fn name(&self) -> &'static str;

    /// Sets `state` for a body at a full-step state whose force and torque (`body.force`,
    /// `body.torque`) are those of the current positions and velocities.
    fn initialise(&self, body: &BodyMut<'_>, state: &mut Self::BodyState);

    /// The time step changes from `old_dt` to `new_dt` (time) before the next step. The
    /// default does nothing, right for a state that holds time derivatives (not scaled by
    /// powers of `dt`).
    fn time_step_changed(&self, _state: &mut Self::BodyState, _old_dt: f64, _new_dt: f64) {}

    /// First stage of the step, before the forces are computed (time step `dt`, time).
    fn pre_force(&self, body: &mut BodyMut<'_>, state: &mut Self::BodyState, dt: f64);

    /// Second stage of the step, after the forces are computed (time step `dt`, time).
    fn post_force(&self, body: &mut BodyMut<'_>, state: &mut Self::BodyState, dt: f64);

    /// The full-step state `end` of a body from the values the engine holds inside a step of
    /// size `dt` (time), after `pre_force` and before `post_force` (`held`, with `state`):
    /// what contact observers report (dem-core's `observer` module). `free_acceleration`
    /// (length/time²) is the acceleration of a body with no contact (gravity); for
    /// [`StepEnd::Current`] the body is assumed to have felt only it (and no torque).
    fn full_step(
        &self,
        held: &Kinematics,
        state: &Self::BodyState,
        free_acceleration: &Vec3,
        dt: f64,
        end: StepEnd,
    ) -> Kinematics;

    /// Order of accuracy of the trajectory for smooth forces (2 for velocity Verlet).
    fn order(&self) -> u32;
}

/// Velocity Verlet (kick–drift–kick) for translation and rotation, as LAMMPS `fix
/// nve/sphere`: `v += (F/m) Δt/2; ω += (T/I) Δt/2; x += v Δt` before the force computation,
/// `v += (F/m) Δt/2; ω += (T/I) Δt/2` after. Forces are therefore evaluated with positions at
/// `t + Δt` and velocities at `t + Δt/2`, which is what velocity-dependent contact forces see.
///
/// Symplectic and second order for position-dependent forces. The orientation of a sphere is
/// not tracked: nothing in a sphere contact depends on it. No per-body state
/// (`BodyState = ()`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct VelocityVerlet;

impl Integrator for VelocityVerlet {
    type BodyState = ();

    fn name(&self) -> &'static str {
        "velocity-verlet"
    }

    #[inline(always)]
    fn initialise(&self, _body: &BodyMut<'_>, _state: &mut ()) {}

    #[inline(always)]
    fn pre_force(&self, body: &mut BodyMut<'_>, _state: &mut (), dt: f64) {
        let half = 0.5 * dt;
        *body.velocity += body.force * (half * body.inverse_mass);
        *body.angular_velocity += body.torque * (half * body.inverse_inertia);
        *body.position += *body.velocity * dt;
    }

    #[inline(always)]
    fn post_force(&self, body: &mut BodyMut<'_>, _state: &mut (), dt: f64) {
        let half = 0.5 * dt;
        *body.velocity += body.force * (half * body.inverse_mass);
        *body.angular_velocity += body.torque * (half * body.inverse_inertia);
    }

    /// Inside step `n` the engine holds `x(t_n)` and the half-step velocity `v(t_n − Δt/2)`
    /// (after the opening kick and drift): [`StepEnd::Previous`] is `(x − v Δt, v − g Δt/2)`,
    /// [`StepEnd::Current`] `(x, v + g Δt/2)`; the spin is reported as held.
    #[inline]
    fn full_step(&self, held: &Kinematics, _state: &(), gravity: &Vec3, dt: f64, end: StepEnd) -> Kinematics {
        let half_kick = *gravity * (0.5 * dt);
        let (position, velocity) = match end {
            StepEnd::Previous => (held.position - held.velocity * dt, held.velocity - half_kick),
            StepEnd::Current => (held.position, held.velocity + half_kick),
        };
        Kinematics { position, velocity, angular_velocity: held.angular_velocity }
    }

    fn order(&self) -> u32 {
        2
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run_oscillator(dt: f64, t_end: f64) -> (f64, f64) {
        // Harmonic oscillator m = 1, k = 1: x(0) = 1, v(0) = 0; exact x = cos t.
        let (mut x, mut v, mut w) = (Vec3::new(1.0, 0.0, 0.0), Vec3::zeros(), Vec3::zeros());
        let mut f = -x;
        let torque = Vec3::zeros();
        let steps = (t_end / dt).round() as usize;
        let mut max_energy_error: f64 = 0.0;
        for _ in 0..steps {
            {
                let mut b = BodyMut {
                    position: &mut x,
                    velocity: &mut v,
                    angular_velocity: &mut w,
                    force: &f,
                    torque: &torque,
                    inverse_mass: 1.0,
                    inverse_inertia: 1.0,
                };
                VelocityVerlet.pre_force(&mut b, &mut (), dt);
            }
            f = -x;
            let mut b = BodyMut {
                position: &mut x,
                velocity: &mut v,
                angular_velocity: &mut w,
                force: &f,
                torque: &torque,
                inverse_mass: 1.0,
                inverse_inertia: 1.0,
            };
            VelocityVerlet.post_force(&mut b, &mut (), dt);
            let energy = 0.5 * v.norm_squared() + 0.5 * x.norm_squared();
            max_energy_error = max_energy_error.max((energy - 0.5).abs());
        }
        ((x.x - t_end.cos()).abs(), max_energy_error)
    }

    /// Second order: halving dt divides the phase error and the energy error by about 4.
    #[test]
    fn second_order_on_oscillator() {
        let (e1, h1) = run_oscillator(0.02, 10.0);
        let (e2, h2) = run_oscillator(0.01, 10.0);
        assert!(e1 / e2 > 3.8 && e1 / e2 < 4.2, "position error ratio {}", e1 / e2);
        assert!(h1 / h2 > 3.8 && h1 / h2 < 4.2, "energy error ratio {}", h1 / h2);
        // Kick-drift-kick conserves H̃ = v²/2 + (1 − dt²/4) x²/2 exactly on this oscillator,
        // so |E − E₀| ≤ (dt²/8) max x² = dt²/8.
        assert!(h2 <= 0.01f64.powi(2) / 8.0 * (1.0 + 1e-6), "{h2}");
    }

    #[test]
    fn constant_torque_spins_up_linearly() {
        let (mut x, mut v, mut w) = (Vec3::zeros(), Vec3::zeros(), Vec3::zeros());
        let f = Vec3::zeros();
        let t = Vec3::new(0.0, 2.0, 0.0);
        let mut b = BodyMut {
            position: &mut x,
            velocity: &mut v,
            angular_velocity: &mut w,
            force: &f,
            torque: &t,
            inverse_mass: 1.0,
            inverse_inertia: 10.0,
        };
        for _ in 0..10 {
            VelocityVerlet.pre_force(&mut b, &mut (), 0.1);
            VelocityVerlet.post_force(&mut b, &mut (), 0.1);
        }
        assert!((w.y - 20.0).abs() < 1e-12);
    }
}

/// The examples of the crate's README.md, compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
