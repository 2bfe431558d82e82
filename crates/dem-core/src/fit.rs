//! Fitting a hard-sphere collision operator to a soft contact law (issue 18): the tables of
//! `β(X)` and `e_n(v_n)` that [`dem_contact::FittedOperator`] interpolates, measured with the
//! binary-collision driver [`collide`].
//!
//! Each entry is one isolated collision of a unit sphere (by default `d = 1`, `m = 1`, no spin)
//! with a target at rest, a sphere or a wall, integrated with velocity Verlet (the engine's
//! default) at `Δt = t_c/1000`, `t_c = model.contact_time(m*, R*, v_n)` of that contact
//! and speed, and read with the conventions of docs/physics.md §7.1
//! ([`CollisionQuantities`](dem_contact::CollisionQuantities)):
//!
//! * `β(X)`: impacts with normal speed `v_n` = [`FitOptions::beta_speed`] and slip
//!   `v_s = (7/2) μ (1 + ê) v_n/X` (the moving sphere's centre velocity `(v_s, 0, −v_n)`, as
//!   `dem collide --x` sets it up), on a log-spaced grid of `X`;
//! * `e_n(v_n)`: head-on impacts (`v_s = 0`). The law's restitution counts as independent of
//!   the speed when the head-on collisions at the two ends of the speed grid give values
//!   within [`FitOptions::restitution_tolerance`] (1e-6) of each other: the table is then the
//!   single value at the lowest speed. Otherwise every speed of the grid is measured. (A
//!   linear spring–dashpot restitutes the same at every speed, to rounding, because its
//!   collision is a linear problem and `Δt` scales with `t_c`; Hertz with the Tsuji dashpot
//!   is scale-invariant in the same way; a Hertz spring with a constant dashpot is not.)
//!
//! ```
//! use dem_contact::{CollisionOperator, FittedOperator, LsdParameters, RestitutionTable};
//! use dem_core::collision::Target;
//! use dem_core::fit::{FitOptions, fit_tables};
//!
//! let model = LsdParameters::paper().build().unwrap(); // κ = 3/4, μ = 0.5, e_n = 0.95
//! let options = FitOptions { x_points: 5, ..FitOptions::default() };
//! let pair = fit_tables(&model, Target::sphere_at_rest(0.5, 1.0), 0.5, 0.75, 0.95, &options).unwrap();
//! let wall = fit_tables(&model, Target::Wall, 0.5, 0.75, 0.95, &options).unwrap();
//! assert!(matches!(pair.restitution, RestitutionTable::Constant(e) if (e - 0.95).abs() < 1e-3));
//! let operator = FittedOperator::new(pair, wall).unwrap();
//! // Far on the sliding side, β follows Walton's line −1 + X.
//! let beta = operator.pair().beta(1.0, 3.5 * 0.5 * 1.95 / 0.005, 3.5);
//! assert!((beta - (-1.0 + 0.005)).abs() < 1e-5);
//! ```

use crate::Vec3;
use crate::collision::{CollisionError, CollisionOptions, SoftCollision, Target, collide};
use dem_contact::{ContactModel, FittedTableError, FittedTables, RestitutionTable};
use dem_integrators::VelocityVerlet;

/// Options of [`fit_tables`]. Speeds are in the model's units: `√(g d)` in the project's
/// reduced units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitOptions {
    /// Smallest `X` of the `β` grid (dimensionless, > 0); default 1e-2. Below it the operator
    /// uses the sliding line.
    pub x_min: f64,
    /// Largest `X` of the `β` grid (dimensionless, > `x_min`); default 1e2. Above it the
    /// operator holds the last value.
    pub x_max: f64,
    /// Nodes of the log-spaced `X` grid (at least 2); default 41 (ten a decade).
    pub x_points: usize,
    /// Normal speed `v_n` of the `β(X)` collisions (length/time, > 0); default 1e-5.
    ///
    /// Small, because a pair's tangential travel during contact, `v_s t_c` with
    /// `v_s = (7/2) μ (1 + ê) v_n/X`, turns the line of centres and perturbs the normal
    /// dynamics by a relative amount of order `v_s² t_c/(v_n d) ∝ v_n/X²`
    /// (docs/physics.md §5.3, geometric caveat; a wall has none): the small-speed limit is
    /// the law's own `β(X)`. Not too small, because the overlap, `≈ v_n t_c/π`, must stay
    /// well above the rounding of positions near `d`. For the paper's LSD law (`k_n = 1e8`,
    /// `t_c ≈ 2.2e-4`) at `X = 0.01`, the pair's `β` is off the wall's (which does not
    /// depend on `v_n`) by 1.2e-3 at `v_n = 1e-2`, 1.3e-5 at 1e-4 and 1.3e-6 at 1e-5, while
    /// rounding moves `β` by about 1e-7 at 1e-5 and 1e-6 at 1e-6.
    pub beta_speed: f64,
    /// Lowest normal speed of the `e_n` grid (length/time, > 0); default 0.1.
    pub speed_min: f64,
    /// Highest normal speed of the `e_n` grid (length/time, > `speed_min`); default 10.
    pub speed_max: f64,
    /// Nodes of the log-spaced speed grid (at least 2); default 9. Measured only when the
    /// law's `e_n` depends on the speed.
    pub speed_points: usize,
    /// Time step as `t_c / dt_over_tc` (> 0); default 1000.
    pub dt_over_tc: f64,
    /// Initial gap as a fraction of `v_n Δt` ([`CollisionOptions::gap_fraction`]); default
    /// 0.5.
    pub gap_fraction: f64,
    /// Step limit of one collision ([`CollisionOptions::max_steps`]); default 100 000, a
    /// hundred contact times at the default step.
    pub max_steps: u64,
    /// Largest difference of the head-on `e_n` at `speed_min` and `speed_max`
    /// (dimensionless, ≥ 0) for which the law's restitution counts as speed-independent;
    /// default 1e-6.
    pub restitution_tolerance: f64,
    /// Radius of the moving sphere (length, > 0); default 0.5 (`d = 1`).
    pub radius: f64,
    /// Mass of the moving sphere (mass, > 0); default 1.
    pub mass: f64,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            x_min: 1e-2,
            x_max: 1e2,
            x_points: 41,
            beta_speed: 1e-5,
            speed_min: 0.1,
            speed_max: 10.0,
            speed_points: 9,
            dt_over_tc: 1000.0,
            gap_fraction: 0.5,
            max_steps: 100_000,
            restitution_tolerance: 1e-6,
            radius: 0.5,
            mass: 1.0,
        }
    }
}

/// Why [`fit_tables`] failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    /// An argument or option is out of range.
    #[error("{name} = {value} is out of range: {allowed}")]
    OutOfRange {
        /// The argument or option.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
    /// The target sphere moves or spins: the impacts are defined relative to a target at rest.
    #[error("the target sphere must be at rest, not moving with {velocity:?} and spinning with {angular_velocity:?}")]
    MovingTarget {
        /// Its velocity (length/time).
        velocity: Vec3,
        /// Its angular velocity (1/time).
        angular_velocity: Vec3,
    },
    /// The law's contact time is not a finite positive number (an overdamped contact).
    #[error("the contact at X = {x}, v_n = {v_n} has no finite duration (t_c = {contact_time})")]
    NoContactTime {
        /// `X` of the impact (`inf` for a head-on one).
        x: f64,
        /// Normal speed (length/time).
        v_n: f64,
        /// What the law returned (time).
        contact_time: f64,
    },
    /// A collision did not end within [`FitOptions::max_steps`].
    #[error("the collision at X = {x}, v_n = {v_n} did not end within {steps} steps")]
    NoSeparation {
        /// `X` of the impact (`inf` for a head-on one).
        x: f64,
        /// Normal speed (length/time).
        v_n: f64,
        /// The step limit.
        steps: u64,
    },
    /// The driver refused a collision.
    #[error("the collision at X = {x}, v_n = {v_n}: {source}")]
    Collision {
        /// `X` of the impact (`inf` for a head-on one).
        x: f64,
        /// Normal speed (length/time).
        v_n: f64,
        /// The driver's error.
        source: CollisionError,
    },
    /// The measured values do not make valid tables (a `β` outside [−1, 1], say).
    #[error("the measured tables are invalid: {0}")]
    Table(#[from] FittedTableError),
}

fn check(name: &'static str, value: f64, ok: bool, allowed: &'static str) -> Result<(), FitError> {
    if ok && value.is_finite() { Ok(()) } else { Err(FitError::OutOfRange { name, value, allowed }) }
}

/// `points` log-spaced values from `lo` to `hi`, the ends exactly `lo` and `hi`.
fn log_spaced(lo: f64, hi: f64, points: usize) -> Vec<f64> {
    (0..points)
        .map(|k| if k + 1 == points { hi } else { lo * (hi / lo).powf(k as f64 / (points - 1) as f64) })
        .collect()
}

/// The impacts of one fit: the law, the target and the options, with the contact's effective
/// mass and radius.
struct Impacts<'a, M> {
    model: &'a M,
    target: Target,
    options: &'a FitOptions,
    friction: f64,
    effective_mass: f64,
    effective_radius: f64,
}

impl<M: ContactModel> Impacts<'_, M> {
    /// One collision at normal speed `v_n` and slip `v_s` (length/time); `x` only names it in
    /// errors.
    fn run(&self, v_n: f64, v_s: f64, x: f64) -> Result<SoftCollision, FitError> {
        let t_c = self.model.contact_time(self.effective_mass, self.effective_radius, v_n);
        if !(t_c > 0.0 && t_c.is_finite()) {
            return Err(FitError::NoContactTime { x, v_n, contact_time: t_c });
        }
        let o = self.options;
        let mut options = CollisionOptions::new(t_c / o.dt_over_tc);
        options.gap_fraction = o.gap_fraction;
        options.record_history = false;
        options.friction = self.friction;
        options.max_steps = o.max_steps;
        let velocity = Vec3::new(v_s, 0.0, -v_n);
        collide(self.model, &VelocityVerlet, o.radius, o.mass, velocity, Vec3::zeros(), self.target, &options).map_err(
            |source| match source {
                CollisionError::NoSeparation(steps) => FitError::NoSeparation { x, v_n, steps },
                source => FitError::Collision { x, v_n, source },
            },
        )
    }
}

/// Measures the tables of a [`dem_contact::FittedOperator`] for contact law `model` and one
/// kind of contact, `target` (a sphere at rest, [`Target::sphere_at_rest`], for the pair
/// table; [`Target::Wall`] for the wall table), hit by the moving sphere of `options`.
///
/// `mu` (dimensionless, > 0) and `restitution_nominal` (`ê`, in (0, 1]) define
/// `X = (7/2) μ (1 + ê) v_n/v_s` and are stored in the tables; they should be the law's own
/// friction coefficient and nominal restitution for this contact. `kappa` (the stiffness
/// ratio, dimensionless, > 0) enters only the `ψ₁` of the measured quantities, not the
/// tables. See the module
/// documentation for the impacts; the grids are [`FitOptions`]'s.
///
/// Errors: arguments out of range; a moving target; a collision that does not end within
/// the step limit, or that the driver refuses, named by its `X` and `v_n`; measured values
/// that do not make valid tables.
pub fn fit_tables<M: ContactModel>(
    model: &M,
    target: Target,
    mu: f64,
    kappa: f64,
    restitution_nominal: f64,
    options: &FitOptions,
) -> Result<FittedTables, FitError> {
    let o = options;
    check("mu", mu, mu > 0.0, "mu > 0")?;
    check("kappa", kappa, kappa > 0.0, "kappa > 0")?;
    let e_hat = restitution_nominal;
    check("restitution_nominal", e_hat, e_hat > 0.0 && e_hat <= 1.0, "0 < e_n <= 1")?;
    check("x_min", o.x_min, o.x_min > 0.0, "x_min > 0")?;
    check("x_max", o.x_max, o.x_max > o.x_min, "x_max > x_min")?;
    check("x_points", o.x_points as f64, o.x_points >= 2, "at least 2")?;
    check("beta_speed", o.beta_speed, o.beta_speed > 0.0, "a speed > 0")?;
    check("speed_min", o.speed_min, o.speed_min > 0.0, "a speed > 0")?;
    check("speed_max", o.speed_max, o.speed_max > o.speed_min, "speed_max > speed_min")?;
    check("speed_points", o.speed_points as f64, o.speed_points >= 2, "at least 2")?;
    check("dt_over_tc", o.dt_over_tc, o.dt_over_tc > 0.0, "dt_over_tc > 0")?;
    check("restitution_tolerance", o.restitution_tolerance, o.restitution_tolerance >= 0.0, ">= 0")?;
    check("radius", o.radius, o.radius > 0.0, "radius > 0")?;
    check("mass", o.mass, o.mass > 0.0, "mass > 0")?;
    let (effective_mass, effective_radius) = match target {
        Target::Sphere { radius, mass, velocity, angular_velocity } => {
            if velocity != Vec3::zeros() || angular_velocity != Vec3::zeros() {
                return Err(FitError::MovingTarget { velocity, angular_velocity });
            }
            check("target radius", radius, radius > 0.0, "radius > 0")?;
            check("target mass", mass, mass > 0.0, "mass > 0")?;
            (o.mass * mass / (o.mass + mass), o.radius * radius / (o.radius + radius))
        }
        // A plane: infinite mass and radius, so m* = m and R* = R.
        Target::Wall => (o.mass, o.radius),
    };
    let impacts = Impacts { model, target, options, friction: mu, effective_mass, effective_radius };

    let x = log_spaced(o.x_min, o.x_max, o.x_points);
    let beta = x
        .iter()
        .map(|&x| {
            let v_s = 3.5 * mu * (1.0 + e_hat) * o.beta_speed / x;
            Ok(impacts.run(o.beta_speed, v_s, x)?.quantities(kappa, mu, e_hat).beta)
        })
        .collect::<Result<Vec<_>, FitError>>()?;

    let head_on = |v_n: f64| -> Result<f64, FitError> {
        Ok(impacts.run(v_n, 0.0, f64::INFINITY)?.quantities(kappa, mu, e_hat).e_n_measured)
    };
    let (e_low, e_high) = (head_on(o.speed_min)?, head_on(o.speed_max)?);
    let restitution = if (e_low - e_high).abs() <= o.restitution_tolerance {
        RestitutionTable::Constant(e_low)
    } else {
        let speeds = log_spaced(o.speed_min, o.speed_max, o.speed_points);
        let n = speeds.len();
        let values = speeds
            .iter()
            .enumerate()
            .map(|(k, &v)| match k {
                0 => Ok(e_low),
                k if k + 1 == n => Ok(e_high),
                _ => head_on(v),
            })
            .collect::<Result<Vec<_>, FitError>>()?;
        RestitutionTable::Speeds { speeds, values }
    };

    let tables = FittedTables { x, beta, restitution, nominal_restitution: e_hat, friction: mu };
    tables.validate()?;
    Ok(tables)
}
