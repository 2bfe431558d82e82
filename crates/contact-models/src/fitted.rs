//! A hard-sphere collision operator whose tangential and normal restitution are tables fitted
//! to a soft contact law's own binary collisions (docs/physics.md §4 and §7.1; issue 18).
//!
//! Walton's operator ([`crate::walton`]) closes the collision rule with three constants,
//! `β = min(β₀, −1 + X)`. A soft law (the LSD model of the paper, Hertz–Mindlin) gives a
//! `β(X)` that is not of that shape: it bends away from the sliding line before reaching its
//! large-`X` (sticking, `ψ₁ → 0`) limit, and for `κ ≥ 3/4` it is not even monotone. The
//! [`FittedOperator`] applies, instead, the `β(X)` and `e_n(v_n)` measured from the soft law
//! (`dem_core::fit::fit_tables` measures them), interpolated between the measured nodes.
//!
//! Conventions are those of [`crate::collision`]: `n̂` from the first body to the second (for
//! a wall, the sphere first), `g = v₁ − v₂ + (R₁ω₁ + R₂ω₂) × n̂`, approach while `g·n̂ > 0`,
//! `v_n = g·n̂`, `g_t = g − v_n n̂`, `v_s = |g_t|`, `k̂_s = g_t/v_s`,
//! `β = −(g_t′·k̂_s)/v_s` and `X = (7/2) μ (1 + ê) v_n/v_s` with the *nominal* restitution
//! `ê` of the table (not the measured one), so that `X` is a property of the impact alone.
//!
//! # The rule
//!
//! * `e_n = e_n(v_n)`: the table's single value, or monotone PCHIP in `ln v_n` between its
//!   nodes, held at the end values outside them;
//! * `β = β(X)`: monotone PCHIP in `ln X` between the table's nodes; the table's last value
//!   above its largest `X` (the sticking limit, `ψ₁ → 0`); below its smallest `X`, the
//!   sliding line `β_s` below;
//! * the impulse on the first body is Walton's, `J = −m*(1 + e_n) v_n n̂ − m_t (1 + β) g_t`,
//!   along the pre-collision slip direction; the second body receives `−J`.
//!
//! # The sliding line
//!
//! With `J` as above, the tangential impulse is `J_t = −m_t (1 + β) g_t` and the normal one
//! `J_n = −m* (1 + e_n) v_n n̂` (the effective masses of
//! [`effective_masses`]:
//! `1/m* = 1/m₁ + 1/m₂`, `1/m_t = 1/m* + R₁²/I₁ + R₂²/I₂`). A contact that slides for the
//! whole collision transmits the Coulomb limit, `|J_t| = μ |J_n|`:
//!
//! `m_t (1 + β) v_s = μ m* (1 + e_n) v_n`, so `β_s = −1 + μ (1 + e_n)(m*/m_t) v_n/v_s`.
//!
//! In terms of the paper's `X`, `β_s = −1 + X · [(m*/m_t)/(7/2)] · [(1 + e_n)/(1 + ê)]`. For
//! solid spheres (`I = (2/5) m R²`), `R²/I = (5/2)/m`, so `1/m_t = (1/m*)(1 + 5/2)` and
//! `m*/m_t = 7/2`, pair or wall; where in addition `e_n = ê` (a law whose restitution does not
//! depend on the speed, fitted with its own nominal value) this is the issue's `β_s = −1 + X`.
//! The operator uses the general form, which keeps `|J_t| = μ|J_n|` exact for every body and
//! every `e_n(v_n)`, clamped to `β_s ≤ 1` so that no table, however short, can gain energy.
//! The soft laws slide on this line at small `X` (docs/physics.md §4: LSD's sliding contacts
//! follow Walton's line), which is why the table need not reach `X → 0`.
//!
//! # Energy
//!
//! With `Δg_n = J_n/m*` and `Δg_t = J_t/m_t` (walton.rs), the kinetic energy changes by
//! `−½ m* (1 − e_n²) v_n² − ½ m_t (1 − β²) v_s²`, never positive for `e_n ∈ (0, 1]` and
//! `β ∈ [−1, 1]`: the tables are checked for both, and PCHIP stays within the range of the
//! nodes it interpolates (it is monotone between monotone nodes and flat at a local extremum).

use crate::Vec3;
use crate::collision::{CollisionBody, CollisionOperator, CollisionOutcome, contact_velocity, effective_masses};
use serde::{Deserialize, Serialize};

/// Relative tolerance of the sticking flag (dimensionless): a collision counts as sliding when
/// `1 + β ≥ (1 − SLIDING_TOLERANCE)(1 + β_s)`, i.e. when its tangential impulse is within
/// this fraction of the Coulomb limit `μ|J_n|`. Measured `β` of a soft law that slides
/// throughout sits on the line only approximately, hence a tolerance rather than an exact
/// comparison: the paper's LSD law (κ = 3/4, `Δt = t_c/1000`) gives `1 + β` from 2e-4 to
/// 5e-4 (relative) above the line for `X` from 0.01 to 1, its Coulomb bound `μ|F_n|` adding
/// friction in the tensile tail of the normal force.
pub const SLIDING_TOLERANCE: f64 = 1e-3;

/// The normal restitution part of a [`FittedTables`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RestitutionTable {
    /// A law whose restitution does not depend on the impact speed: the single value
    /// (dimensionless, in (0, 1]).
    Constant(f64),
    /// Restitution against normal impact speed: interpolated by PCHIP in `ln v_n`, held at
    /// the end values outside the nodes.
    Speeds {
        /// Normal impact speeds `v_n` (length/time; > 0, strictly increasing, at least 2).
        speeds: Vec<f64>,
        /// `e_n` at each speed (dimensionless, in (0, 1]).
        values: Vec<f64>,
    },
}

/// What a [`FittedOperator`] applies to one kind of contact (sphere–sphere or sphere–wall):
/// the measured `β(X)` and `e_n(v_n)` of a soft law, and the `ê` and `μ` that define its `X`.
///
/// Serialisable so that a fit can be cached (as JSON) in a run directory. Deserialising does
/// not check anything; [`FittedTables::validate`] (and [`FittedOperator::new`]) do.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FittedTables {
    /// Nodes `X = (7/2) μ (1 + ê) v_n/v_s` (dimensionless; > 0, strictly increasing, at least
    /// 2), normally log-spaced.
    pub x: Vec<f64>,
    /// Tangential restitution `β` at each node (dimensionless, in [−1, 1]).
    pub beta: Vec<f64>,
    /// Normal restitution.
    pub restitution: RestitutionTable,
    /// Nominal restitution `ê` used in `X` (dimensionless, in (0, 1]).
    pub nominal_restitution: f64,
    /// Friction coefficient `μ` used in `X` and in the sliding line (dimensionless, > 0).
    pub friction: f64,
}

/// A table that [`FittedTables::validate`] or [`MonotoneCubic::new`] refuses.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FittedTableError {
    /// A value is not finite or outside its range.
    #[error("{field} = {value} is out of range: {allowed}")]
    OutOfRange {
        /// The field, with the index of the node (for example `wall.beta[3]`).
        field: String,
        /// The rejected value.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
    /// A grid with fewer than two nodes.
    #[error("{field} has {count} node(s): at least 2 are needed")]
    TooFewNodes {
        /// The grid.
        field: String,
        /// Its number of nodes.
        count: usize,
    },
    /// A grid and its values of different lengths.
    #[error("{field} has {values} value(s) for {nodes} node(s)")]
    LengthMismatch {
        /// The values.
        field: String,
        /// Nodes of the grid.
        nodes: usize,
        /// Values given.
        values: usize,
    },
}

fn out_of_range(field: String, value: f64, allowed: &'static str) -> FittedTableError {
    FittedTableError::OutOfRange { field, value, allowed }
}

/// Checks a grid of positive abscissae interpolated in their logarithm, and its values with
/// `ok_value` (described by `allowed`).
fn check_log_grid(
    grid_name: &str,
    grid: &[f64],
    values_name: &str,
    values: &[f64],
    ok_value: impl Fn(f64) -> bool,
    allowed: &'static str,
) -> Result<(), FittedTableError> {
    if grid.len() < 2 {
        return Err(FittedTableError::TooFewNodes { field: grid_name.to_owned(), count: grid.len() });
    }
    if values.len() != grid.len() {
        return Err(FittedTableError::LengthMismatch {
            field: values_name.to_owned(),
            nodes: grid.len(),
            values: values.len(),
        });
    }
    for (i, &x) in grid.iter().enumerate() {
        if !(x > 0.0 && x.is_finite()) {
            return Err(out_of_range(format!("{grid_name}[{i}]"), x, "a finite value > 0"));
        }
        // The interpolation is in ln x: two nodes one rounding apart could share a logarithm.
        if i > 0 && !(x > grid[i - 1] && x.ln() > grid[i - 1].ln()) {
            return Err(out_of_range(
                format!("{grid_name}[{i}]"),
                x,
                "greater than the node before, in value and in logarithm (a strictly increasing grid)",
            ));
        }
    }
    for (i, &v) in values.iter().enumerate() {
        if !(v.is_finite() && ok_value(v)) {
            return Err(out_of_range(format!("{values_name}[{i}]"), v, allowed));
        }
    }
    Ok(())
}

fn valid_restitution(e: f64) -> bool {
    e > 0.0 && e <= 1.0
}

impl FittedTables {
    /// Checks the tables: finite values, grids of at least two strictly increasing positive
    /// nodes, `e_n ∈ (0, 1]`, `β ∈ [−1, 1]`, `ê ∈ (0, 1]`, `μ > 0`. Errors name the field
    /// (with the node's index) and the value.
    pub fn validate(&self) -> Result<(), FittedTableError> {
        self.validate_as("")
    }

    /// [`FittedTables::validate`] with `prefix` before every field name.
    fn validate_as(&self, prefix: &str) -> Result<(), FittedTableError> {
        let name = |field: &str| format!("{prefix}{field}");
        check_log_grid(
            &name("x"),
            &self.x,
            &name("beta"),
            &self.beta,
            |b| (-1.0..=1.0).contains(&b),
            "-1 <= beta <= 1",
        )?;
        match &self.restitution {
            RestitutionTable::Constant(e) => {
                if !(e.is_finite() && valid_restitution(*e)) {
                    return Err(out_of_range(name("restitution"), *e, "0 < e_n <= 1"));
                }
            }
            RestitutionTable::Speeds { speeds, values } => check_log_grid(
                &name("restitution.speeds"),
                speeds,
                &name("restitution.values"),
                values,
                valid_restitution,
                "0 < e_n <= 1",
            )?,
        }
        let e = self.nominal_restitution;
        if !(e.is_finite() && valid_restitution(e)) {
            return Err(out_of_range(name("nominal_restitution"), e, "0 < e_n <= 1"));
        }
        let mu = self.friction;
        if !(mu > 0.0 && mu.is_finite()) {
            return Err(out_of_range(name("friction"), mu, "a finite mu > 0"));
        }
        Ok(())
    }
}

/// A monotone piecewise-cubic Hermite interpolant (PCHIP) of values `y` at knots `t`.
///
/// The slopes are those of Fritsch & Carlson (1980) in the weighted-harmonic-mean form of
/// Fritsch & Butland (1984), as SLATEC's `PCHIM` computes them: at an interior knot,
/// `d = (w₁ + w₂)/(w₁/δ₋ + w₂/δ₊)` with `w₁ = 2h₊ + h₋`, `w₂ = h₊ + 2h₋` (δ the secant
/// slopes, `h` the spacings on either side), and `d = 0` where the secants differ in sign or
/// one is zero; at the ends, the three-point formula, set to zero if it points against the
/// end secant and limited to three times that secant where the data turn. Such slopes lie in
/// the Fritsch–Carlson region, so the interpolant is monotone wherever the data are, has no
/// overshoot at a local extremum, reproduces linear data, and passes through every knot
/// exactly (the cubic is evaluated as `y_k + s(d_k + s(c₂ + s c₃))`, `s = t − t_k`).
#[derive(Clone, Debug, PartialEq)]
pub struct MonotoneCubic {
    knots: Vec<f64>,
    values: Vec<f64>,
    slopes: Vec<f64>,
}

impl MonotoneCubic {
    /// The interpolant of `values` at `knots` (finite, strictly increasing, at least two, as
    /// many values as knots). Errors name the field `knots` or `values` and the index.
    pub fn new(knots: Vec<f64>, values: Vec<f64>) -> Result<Self, FittedTableError> {
        if knots.len() < 2 {
            return Err(FittedTableError::TooFewNodes { field: "knots".into(), count: knots.len() });
        }
        if values.len() != knots.len() {
            return Err(FittedTableError::LengthMismatch {
                field: "values".into(),
                nodes: knots.len(),
                values: values.len(),
            });
        }
        for (i, &t) in knots.iter().enumerate() {
            if !t.is_finite() || (i > 0 && t <= knots[i - 1]) {
                return Err(out_of_range(format!("knots[{i}]"), t, "finite and greater than the knot before"));
            }
        }
        if let Some((i, &v)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(out_of_range(format!("values[{i}]"), v, "a finite value"));
        }
        let slopes = pchip_slopes(&knots, &values);
        Ok(Self { knots, values, slopes })
    }

    /// The knots (abscissae), as given.
    pub fn knots(&self) -> &[f64] {
        &self.knots
    }

    /// The values at the knots, as given.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// The interpolant at `t`, held at the end values outside the knots (the first value for a
    /// `t` that is not a number).
    pub fn eval(&self, t: f64) -> f64 {
        let n = self.knots.len();
        if t <= self.knots[0] || t.is_nan() {
            return self.values[0];
        }
        if t >= self.knots[n - 1] {
            return self.values[n - 1];
        }
        // knots[k] ≤ t < knots[k + 1]: a knot itself falls at s = 0 of its own interval.
        let k = self.knots.partition_point(|&u| u <= t) - 1;
        let h = self.knots[k + 1] - self.knots[k];
        let s = t - self.knots[k];
        let (y0, y1) = (self.values[k], self.values[k + 1]);
        let (d0, d1) = (self.slopes[k], self.slopes[k + 1]);
        let delta = (y1 - y0) / h;
        let c2 = (3.0 * delta - 2.0 * d0 - d1) / h;
        let c3 = (d0 + d1 - 2.0 * delta) / (h * h);
        y0 + s * (d0 + s * (c2 + s * c3))
    }
}

/// Fritsch–Butland slopes (see [`MonotoneCubic`]).
fn pchip_slopes(t: &[f64], y: &[f64]) -> Vec<f64> {
    let n = t.len();
    let h: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let delta: Vec<f64> = (0..n - 1).map(|k| (y[k + 1] - y[k]) / h[k]).collect();
    if n == 2 {
        return vec![delta[0]; 2];
    }
    let mut d = vec![0.0; n];
    for k in 1..n - 1 {
        let (before, after) = (delta[k - 1], delta[k]);
        // A zero or a change of sign of the secants is a local extremum (or flat): slope 0.
        if before * after > 0.0 {
            let w1 = 2.0 * h[k] + h[k - 1];
            let w2 = h[k] + 2.0 * h[k - 1];
            d[k] = (w1 + w2) / (w1 / before + w2 / after);
        }
    }
    d[0] = end_slope(h[0], h[1], delta[0], delta[1]);
    d[n - 1] = end_slope(h[n - 2], h[n - 3], delta[n - 2], delta[n - 3]);
    d
}

/// The shape-preserving three-point end slope: `h0`, `delta0` of the end interval, `h1`,
/// `delta1` of its neighbour.
fn end_slope(h0: f64, h1: f64, delta0: f64, delta1: f64) -> f64 {
    let d = ((2.0 * h0 + h1) * delta0 - h0 * delta1) / (h0 + h1);
    if d * delta0 <= 0.0 {
        0.0
    } else if delta0 * delta1 < 0.0 && d.abs() > 3.0 * delta0.abs() {
        3.0 * delta0
    } else {
        d
    }
}

/// `e_n(v_n)` ready to evaluate.
#[derive(Clone, Debug, PartialEq)]
enum RestitutionCurve {
    Constant(f64),
    /// PCHIP in `ln v_n`.
    LogSpeed(MonotoneCubic),
}

/// One kind of contact of a [`FittedOperator`]: its tables and their interpolants.
#[derive(Clone, Debug, PartialEq)]
pub struct FittedCurves {
    tables: FittedTables,
    /// `β` against `ln X`.
    beta: MonotoneCubic,
    restitution: RestitutionCurve,
}

impl FittedCurves {
    fn new(tables: FittedTables, prefix: &str) -> Result<Self, FittedTableError> {
        tables.validate_as(prefix)?;
        let log = |v: &[f64]| v.iter().map(|x| x.ln()).collect::<Vec<_>>();
        let beta = MonotoneCubic::new(log(&tables.x), tables.beta.clone())?;
        let restitution = match &tables.restitution {
            RestitutionTable::Constant(e) => RestitutionCurve::Constant(*e),
            RestitutionTable::Speeds { speeds, values } => {
                RestitutionCurve::LogSpeed(MonotoneCubic::new(log(speeds), values.clone())?)
            }
        };
        Ok(Self { tables, beta, restitution })
    }

    /// The tables these curves interpolate.
    pub fn tables(&self) -> &FittedTables {
        &self.tables
    }

    /// Normal restitution `e_n` (dimensionless) at normal impact speed `v_n` (length/time):
    /// the table's value at a node, PCHIP in `ln v_n` between nodes, the end value beyond.
    pub fn restitution(&self, v_n: f64) -> f64 {
        match &self.restitution {
            RestitutionCurve::Constant(e) => *e,
            // ln of a non-positive speed is not a number; the lowest node holds there.
            RestitutionCurve::LogSpeed(curve) => {
                if v_n > 0.0 {
                    curve.eval(v_n.ln())
                } else {
                    curve.values()[0]
                }
            }
        }
    }

    /// `X = (7/2) μ (1 + ê) v_n/v_s` (dimensionless) with this table's `μ` and `ê`, for normal
    /// speed `v_n` and slip speed `v_s` (length/time); `∞` for `v_s = 0`.
    pub fn x(&self, v_n: f64, v_s: f64) -> f64 {
        let t = &self.tables;
        if v_s > 0.0 { 3.5 * t.friction * (1.0 + t.nominal_restitution) * v_n / v_s } else { f64::INFINITY }
    }

    /// The tangential restitution the operator applies, `(β, 1 + β, sticking)`, for a
    /// collision with normal speed `v_n > 0` and slip `v_s > 0` (length/time), mass ratio
    /// `m*/m_t` and normal restitution `e_n` (see the module documentation). `1 + β` is
    /// computed directly on the sliding line, so that a small `X` keeps its relative
    /// precision in the impulse.
    fn branch(&self, v_n: f64, v_s: f64, mass_ratio: f64, e_n: f64) -> (f64, f64, bool) {
        let t = &self.tables;
        // 1 + β_s = μ (1 + e_n)(m*/m_t) v_n/v_s, clamped to 1 + β_s ≤ 2.
        let one_plus_line = (t.friction * (1.0 + e_n) * mass_ratio * v_n / v_s).min(2.0);
        let x = self.x(v_n, v_s);
        if x < t.x[0] {
            return (one_plus_line - 1.0, one_plus_line, false);
        }
        let beta = self.beta.eval(x.ln());
        let sticking = 1.0 + beta < (1.0 - SLIDING_TOLERANCE) * one_plus_line;
        (beta, 1.0 + beta, sticking)
    }

    /// Tangential restitution `β` (dimensionless) that the operator applies to a collision
    /// with normal approach speed `v_n > 0` and slip speed `v_s > 0` (length/time) between
    /// bodies of mass ratio `mass_ratio = m*/m_t` (7/2 for solid spheres): the table at
    /// `X` from [`FittedCurves::x`], or the sliding line below its smallest node. For
    /// `v_s = 0` (head-on, where `β` has no effect) the table's last value.
    pub fn beta(&self, v_n: f64, v_s: f64, mass_ratio: f64) -> f64 {
        if v_s > 0.0 {
            self.branch(v_n, v_s, mass_ratio, self.restitution(v_n)).0
        } else {
            self.tables.beta[self.tables.beta.len() - 1]
        }
    }
}

/// A hard-sphere collision operator with `β(X)` and `e_n(v_n)` tabulated from a soft law's
/// collisions, one set of tables for sphere–sphere and one for sphere–wall contacts (see the
/// module documentation for the rule and its derivation).
///
/// Behaviour at the edges (no NaN, no panic, for finite input):
/// * bodies that are not approaching (`g·n̂ ≤ 0`), or both of infinite mass, come back
///   unchanged with `sticking = true` (as [`crate::WaltonOperator`]);
/// * a head-on collision (`v_s = 0`) gets the normal impulse only and `sticking = true`;
/// * the wall tables are used when either body is a wall ([`CollisionBody::is_wall`]; by
///   convention the wall is the second body).
///
/// `sticking` of a collision means "not on the sliding branch": the tangential impulse
/// `m_t(1 + β)v_s` is below the Coulomb limit `μ m*(1 + e_n) v_n` by more than the relative
/// [`SLIDING_TOLERANCE`] (equivalently, `β` lies below the sliding line `β_s`, the largest `β`
/// Coulomb friction allows); below the table's smallest `X` it is always false.
#[derive(Clone, Debug, PartialEq)]
pub struct FittedOperator {
    pair: FittedCurves,
    wall: FittedCurves,
}

impl FittedOperator {
    /// The operator with tables `pair` (sphere–sphere) and `wall` (sphere–wall), checked as
    /// [`FittedTables::validate`] does; errors name the field with a `pair.` or `wall.` prefix.
    pub fn new(pair: FittedTables, wall: FittedTables) -> Result<Self, FittedTableError> {
        Ok(Self { pair: FittedCurves::new(pair, "pair.")?, wall: FittedCurves::new(wall, "wall.")? })
    }

    /// The sphere–sphere curves.
    pub fn pair(&self) -> &FittedCurves {
        &self.pair
    }

    /// The sphere–wall curves.
    pub fn wall(&self) -> &FittedCurves {
        &self.wall
    }

    /// The impulse on `first` (mass·length/time; `second` receives its negative) and the
    /// sticking flag, or `None` when there is nothing to apply (not approaching, or two
    /// infinite masses).
    pub fn impulse(&self, first: &CollisionBody, second: &CollisionBody, normal: &Vec3) -> Option<(Vec3, bool)> {
        let g = contact_velocity(first, second, normal);
        let v_n = g.dot(normal);
        // False for NaN as well: non-finite input is returned unchanged.
        let approaching = v_n > 0.0;
        if !approaching || first.inverse_mass + second.inverse_mass <= 0.0 {
            return None;
        }
        let curves = if first.is_wall() || second.is_wall() { &self.wall } else { &self.pair };
        let (m_n, m_t) = effective_masses(first, second);
        let e_n = curves.restitution(v_n);
        let normal_impulse = -m_n * (1.0 + e_n) * v_n * normal;
        let g_t = g - v_n * normal;
        let v_s = g_t.norm();
        if v_s == 0.0 {
            return Some((normal_impulse, true));
        }
        let (_, one_plus_beta, sticking) = curves.branch(v_n, v_s, m_n / m_t, e_n);
        Some((normal_impulse - m_t * one_plus_beta * g_t, sticking))
    }
}

impl CollisionOperator for FittedOperator {
    /// The fitted collision (module documentation). Bodies that are not approaching, or both
    /// of infinite mass, come back unchanged with `sticking = true`.
    fn collide(&self, first: &CollisionBody, second: &CollisionBody, normal: &Vec3) -> CollisionOutcome {
        match self.impulse(first, second, normal) {
            Some((j, sticking)) => {
                let (a, b) = crate::walton::apply(first, second, normal, &j);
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
    use proptest::prelude::*;

    /// `n` log-spaced values from `lo` to `hi`.
    fn log_grid(lo: f64, hi: f64, n: usize) -> Vec<f64> {
        (0..n).map(|k| lo * (hi / lo).powf(k as f64 / (n - 1) as f64)).collect()
    }

    /// A made-up β(X) with the shape of a soft law's: on the sliding line at small X, a
    /// maximum, then a lower plateau (not monotone, as LSD's for κ ≥ 3/4).
    fn shaped_beta(x: f64) -> f64 {
        (-1.0 + x).min(0.6 - 0.2 * (x / 4.0).ln().abs().min(1.0))
    }

    fn tables(x: Vec<f64>, restitution: RestitutionTable, nominal: f64, mu: f64) -> FittedTables {
        let beta = x.iter().map(|&x| shaped_beta(x)).collect();
        FittedTables { x, beta, restitution, nominal_restitution: nominal, friction: mu }
    }

    fn paper_like() -> FittedTables {
        tables(log_grid(1e-2, 1e2, 17), RestitutionTable::Constant(0.95), 0.95, 0.5)
    }

    fn speed_table() -> RestitutionTable {
        RestitutionTable::Speeds { speeds: vec![0.1, 1.0, 10.0], values: vec![0.97, 0.9, 0.8] }
    }

    /// A sphere of radius 0.5 and mass 1 moving in +z (normal speed `v_n`, slip `v_s` along
    /// x, no spin) onto a second body at rest at +z: `n̂ = ẑ`, `g = (v_s, 0, v_n)`.
    fn impact(v_n: f64, v_s: f64, wall: bool) -> (CollisionBody, CollisionBody) {
        let first = CollisionBody::solid_sphere(0.5, 1.0, Vec3::new(v_s, 0.0, v_n), Vec3::zeros());
        let second = if wall {
            CollisionBody::wall(Vec3::zeros())
        } else {
            CollisionBody::solid_sphere(0.5, 1.0, Vec3::zeros(), Vec3::zeros())
        };
        (first, second)
    }

    fn measure(
        op: &FittedOperator,
        bodies: (CollisionBody, CollisionBody),
        t: &FittedTables,
    ) -> (CollisionQuantities, bool) {
        let out = op.collide(&bodies.0, &bodies.1, &Vec3::z());
        let q = CollisionQuantities::measure(
            (&bodies.0, &bodies.1),
            (&out.first, &out.second),
            &Vec3::z(),
            0.75,
            t.friction,
            t.nominal_restitution,
        );
        (q, out.sticking)
    }

    #[test]
    fn pchip_passes_through_the_nodes_exactly() {
        let knots = vec![-3.0, -1.2, 0.0, 0.4, 2.5, 7.0];
        let values = vec![1.0, -0.3, 0.8, 0.8, 2.0, -1.0];
        let p = MonotoneCubic::new(knots.clone(), values.clone()).unwrap();
        for (t, v) in knots.iter().zip(&values) {
            assert_eq!(p.eval(*t), *v, "at {t}");
        }
        // Held at the ends outside.
        assert_eq!(p.eval(-10.0), 1.0);
        assert_eq!(p.eval(10.0), -1.0);
        // Two nodes: the straight line.
        let line = MonotoneCubic::new(vec![0.0, 2.0], vec![1.0, 2.0]).unwrap();
        assert!((line.eval(0.5) - 1.25).abs() < 1e-15);
    }

    #[test]
    fn pchip_reproduces_a_line_in_log_x() {
        // β = a + b ln X on a log grid: interpolated in ln X it is exactly linear.
        let x = log_grid(1e-2, 1e2, 9);
        let (a, b) = (0.1, 0.07);
        let curve =
            MonotoneCubic::new(x.iter().map(|x| x.ln()).collect(), x.iter().map(|x| a + b * x.ln()).collect()).unwrap();
        for k in 0..=400 {
            let xx = 1e-2 * 1e4f64.powf(k as f64 / 400.0);
            let expected = a + b * xx.ln();
            assert!((curve.eval(xx.ln()) - expected).abs() < 1e-13, "X = {xx}");
        }
        // A line on a non-uniform grid too (the end and interior slopes are both exact).
        let knots = vec![0.0, 0.3, 1.7, 2.0, 5.5];
        let line = MonotoneCubic::new(knots.clone(), knots.iter().map(|t| 2.0 - 0.5 * t).collect()).unwrap();
        for k in 0..=100 {
            let t = 5.5 * k as f64 / 100.0;
            assert!((line.eval(t) - (2.0 - 0.5 * t)).abs() < 1e-14, "t = {t}");
        }
    }

    #[test]
    fn pchip_is_flat_at_a_local_extremum() {
        // A peak at the middle node: no overshoot above it on either side.
        let p = MonotoneCubic::new(vec![0.0, 1.0, 2.0, 3.0], vec![0.0, 0.9, 1.0, 0.2]).unwrap();
        for k in 0..=300 {
            let v = p.eval(3.0 * k as f64 / 300.0);
            assert!((0.0..=1.0).contains(&v), "{v}");
        }
    }

    /// Strictly increasing knots from positive gaps.
    fn knots_and_values() -> impl Strategy<Value = (Vec<f64>, Vec<f64>)> {
        prop::collection::vec((0.01..3.0f64, -2.0..2.0f64), 2..12).prop_map(|pairs| {
            let mut t = -1.0;
            let mut knots = Vec::new();
            let mut values = Vec::new();
            for (gap, v) in pairs {
                t += gap;
                knots.push(t);
                values.push(v);
            }
            (knots, values)
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(500))]

        /// On every interval the interpolant is monotone and stays between the interval's
        /// two node values, whatever the data; so monotone data give a monotone curve.
        #[test]
        fn pchip_is_monotone_between_nodes((knots, values) in knots_and_values()) {
            let p = MonotoneCubic::new(knots.clone(), values.clone()).unwrap();
            for k in 0..knots.len() - 1 {
                let (y0, y1) = (values[k], values[k + 1]);
                let slack = 1e-12 * (1.0 + y0.abs().max(y1.abs()));
                let mut previous = y0;
                for j in 1..=40 {
                    let t = knots[k] + (knots[k + 1] - knots[k]) * j as f64 / 40.0;
                    let v = p.eval(t);
                    prop_assert!(v >= y0.min(y1) - slack && v <= y0.max(y1) + slack, "interval {k}: {v}");
                    prop_assert!((v - previous) * (y1 - y0) >= -slack, "not monotone in interval {k}");
                    previous = v;
                }
            }
        }

        /// Sorted values: the whole curve is monotone.
        #[test]
        fn pchip_of_sorted_values_is_monotone((knots, mut values) in knots_and_values()) {
            values.sort_by(f64::total_cmp);
            let p = MonotoneCubic::new(knots.clone(), values).unwrap();
            let (lo, hi) = (knots[0], knots[knots.len() - 1]);
            let mut previous = p.eval(lo);
            for j in 1..=500 {
                let v = p.eval(lo + (hi - lo) * j as f64 / 500.0);
                prop_assert!(v >= previous - 1e-12, "{v} after {previous}");
                previous = v;
            }
        }
    }

    #[test]
    fn the_operator_gives_the_node_values_at_the_nodes() {
        let pair = paper_like();
        let wall = tables(log_grid(1e-2, 1e2, 9), speed_table(), 0.9, 0.3);
        let op = FittedOperator::new(pair.clone(), wall.clone()).unwrap();
        for (t, is_wall, v_n) in [(&pair, false, 0.37), (&wall, true, 1.0)] {
            for (&x, &beta) in t.x.iter().zip(&t.beta) {
                // X = (7/2) μ (1 + ê) v_n/v_s, solved for v_s.
                let v_s = 3.5 * t.friction * (1.0 + t.nominal_restitution) * v_n / x;
                let (q, _) = measure(&op, impact(v_n, v_s, is_wall), t);
                assert!((q.x / x - 1.0).abs() < 1e-14, "X {} vs {x}", q.x);
                assert!((q.beta - beta).abs() < 1e-12, "wall {is_wall} X {x}: beta {} vs {beta}", q.beta);
                let e = if is_wall { 0.9 } else { 0.95 }; // the table's value at v_n = 1 / constant
                assert!((q.e_n_measured - e).abs() < 1e-12, "e {} vs {e}", q.e_n_measured);
            }
        }
        // Head-on at each speed node of the wall table: that node's e_n, no spin.
        if let RestitutionTable::Speeds { speeds, values } = speed_table() {
            for (&v, &e) in speeds.iter().zip(&values) {
                let (first, second) = impact(v, 0.0, true);
                let out = op.collide(&first, &second, &Vec3::z());
                assert!((-out.first.velocity.z / v - e).abs() < 1e-14);
                assert_eq!(out.first.angular_velocity, Vec3::zeros());
                assert!(out.sticking);
            }
            // Held at the end values beyond the grid, monotone in between.
            assert_eq!(op.wall().restitution(0.01), 0.97);
            assert_eq!(op.wall().restitution(100.0), 0.8);
            let mid = op.wall().restitution(3.0);
            assert!(mid < 0.9 && mid > 0.8, "{mid}");
        }
    }

    #[test]
    fn below_the_grid_the_sliding_line() {
        let t = paper_like();
        let op = FittedOperator::new(t.clone(), t.clone()).unwrap();
        for wall in [false, true] {
            for x in [1e-4, 3e-3, 9.9e-3] {
                let v_s = 3.5 * 0.5 * 1.95 / x;
                let (q, sticking) = measure(&op, impact(1.0, v_s, wall), &t);
                assert!((q.beta - (-1.0 + x)).abs() < 1e-12, "X {x}: beta {}", q.beta);
                assert!(!sticking);
            }
        }
        // Above the grid: the last value; at the peak of the table: below the line, sticking.
        let (q, sticking) = measure(&op, impact(1.0, 3.5 * 0.5 * 1.95 / 1e3, false), &t);
        assert!((q.beta - shaped_beta(1e2)).abs() < 1e-12 && sticking);
        let peak = t.x[10]; // X = 10^0.5, near the made-up maximum at X = 4
        let (q, sticking) = measure(&op, impact(1.0, 3.5 * 0.5 * 1.95 / peak, false), &t);
        assert!((q.beta - shaped_beta(peak)).abs() < 1e-12 && sticking, "{}", q.beta);
        // On the line inside the table (X = 0.1, a node on −1 + X): sliding.
        let (q, sticking) = measure(&op, impact(1.0, 3.5 * 0.5 * 1.95 / 0.1, false), &t);
        assert!((q.beta + 0.9).abs() < 1e-12 && !sticking);
    }

    /// Bodies of any inertia and an e_n other than ê: below the grid the tangential impulse is
    /// exactly the Coulomb limit μ|J_n|, measured from the first body's momentum change.
    #[test]
    fn the_sliding_line_is_the_coulomb_limit() {
        let t = tables(log_grid(0.5, 50.0, 5), speed_table(), 0.95, 0.4);
        let op = FittedOperator::new(t.clone(), t).unwrap();
        let hollow = |r: f64, m: f64, v: Vec3| CollisionBody {
            velocity: v,
            angular_velocity: Vec3::new(0.3, -0.2, 0.1),
            radius: r,
            inverse_mass: 1.0 / m,
            inverse_inertia: 1.0 / (0.66 * m * r * r),
        };
        let n = Vec3::new(0.0, 0.6, 0.8);
        let a = hollow(0.4, 2.0, Vec3::new(9.0, 0.3, 0.5));
        for b in [hollow(0.7, 0.5, Vec3::new(-1.0, 0.0, -0.2)), CollisionBody::wall(Vec3::new(0.5, 0.0, 0.0))] {
            let out = op.collide(&a, &b, &n);
            assert!(!out.sticking);
            let j = (out.first.velocity - a.velocity) / a.inverse_mass;
            let j_n = j.dot(&n);
            let j_t = (j - j_n * n).norm();
            assert!((j_t - 0.4 * j_n.abs()).abs() < 1e-12 * j_t, "{j_t} vs {}", 0.4 * j_n.abs());
            // And the normal part restitutes with the table's e_n at this v_n.
            let g = contact_velocity(&a, &b, &n).dot(&n);
            let g_post = contact_velocity(&out.first, &out.second, &n).dot(&n);
            assert!((-g_post / g - op.pair().restitution(g)).abs() < 1e-12);
        }
    }

    #[test]
    fn non_approaching_and_infinite_masses_are_unchanged() {
        let op = FittedOperator::new(paper_like(), paper_like()).unwrap();
        let (a, b) = impact(-1.0, 2.0, false);
        let out = op.collide(&a, &b, &Vec3::z());
        assert_eq!(out, CollisionOutcome { first: a, second: b, sticking: true });
        let (w1, w2) = (CollisionBody::wall(Vec3::z()), CollisionBody::wall(Vec3::zeros()));
        assert!(op.impulse(&w1, &w2, &Vec3::z()).is_none());
    }

    #[test]
    fn validation_names_the_field_and_value() {
        let good = paper_like();
        assert!(good.validate().is_ok());
        let field_of = |e: FittedTableError| match e {
            FittedTableError::OutOfRange { field, value, .. } => format!("{field} {value}"),
            FittedTableError::TooFewNodes { field, count } => format!("{field} n={count}"),
            FittedTableError::LengthMismatch { field, nodes, values } => format!("{field} {values}/{nodes}"),
        };
        type Spoil = Box<dyn Fn(&mut FittedTables)>;
        let cases: Vec<(Spoil, &str)> = vec![
            (Box::new(|t| t.x[3] = f64::NAN), "wall.x[3] NaN"),
            (Box::new(|t| t.x[0] = -1.0), "wall.x[0] -1"),
            (Box::new(|t| t.x[5] = t.x[4]), "wall.x[5]"),
            (Box::new(|t| t.beta[2] = 1.5), "wall.beta[2] 1.5"),
            (Box::new(|t| t.beta[1] = f64::INFINITY), "wall.beta[1] inf"),
            (Box::new(|t| t.beta.pop().map(|_| ()).unwrap()), "wall.beta 16/17"),
            (Box::new(|t| *t = FittedTables { x: vec![1.0], beta: vec![0.0], ..t.clone() }), "wall.x n=1"),
            (Box::new(|t| t.restitution = RestitutionTable::Constant(0.0)), "wall.restitution 0"),
            (
                Box::new(|t| {
                    t.restitution = RestitutionTable::Speeds { speeds: vec![1.0, 2.0], values: vec![0.9, 1.2] }
                }),
                "wall.restitution.values[1] 1.2",
            ),
            (
                Box::new(|t| {
                    t.restitution = RestitutionTable::Speeds { speeds: vec![2.0, 1.0], values: vec![0.9, 0.8] }
                }),
                "wall.restitution.speeds[1] 1",
            ),
            (Box::new(|t| t.nominal_restitution = 1.1), "wall.nominal_restitution 1.1"),
            (Box::new(|t| t.friction = 0.0), "wall.friction 0"),
        ];
        for (spoil, expected) in cases {
            let mut bad = good.clone();
            spoil(&mut bad);
            let err = FittedOperator::new(good.clone(), bad).unwrap_err();
            let named = field_of(err.clone());
            assert!(named.starts_with(expected), "{named} (expected {expected}): {err}");
        }
        // The message itself names both.
        let mut bad = good.clone();
        bad.beta[2] = -1.25;
        let message = FittedOperator::new(bad, good).unwrap_err().to_string();
        assert!(message.contains("pair.beta[2]") && message.contains("-1.25"), "{message}");
    }

    fn vec3(a: f64) -> impl Strategy<Value = Vec3> {
        prop::array::uniform3(-a..a).prop_map(|c| Vec3::new(c[0], c[1], c[2]))
    }

    /// A sphere of any inertia `I = k m R²`, `k ∈ [0.1, 1]`, or (half the time, as the second
    /// body) a moving wall.
    fn body(wall_allowed: bool) -> BoxedStrategy<CollisionBody> {
        let sphere =
            (0.2..1.0f64, 0.1..10.0f64, 0.1..1.0f64, vec3(5.0), vec3(5.0)).prop_map(|(r, m, k, v, w)| CollisionBody {
                velocity: v,
                angular_velocity: w,
                radius: r,
                inverse_mass: 1.0 / m,
                inverse_inertia: 1.0 / (k * m * r * r),
            });
        if wall_allowed { prop_oneof![sphere, vec3(5.0).prop_map(CollisionBody::wall)].boxed() } else { sphere.boxed() }
    }

    /// Tables with random β ∈ [−1, 1] and e_n ∈ (0, 1] on a random log grid.
    fn any_tables() -> impl Strategy<Value = FittedTables> {
        (
            1e-3..1.0f64,
            1.0..1e3f64,
            prop::collection::vec(-1.0..=1.0f64, 2..10),
            prop::collection::vec(0.05..=1.0f64, 3),
            0.05..=1.0f64,
            0.01..2.0f64,
            any::<bool>(),
        )
            .prop_map(|(lo, hi, beta, e, nominal, mu, constant)| FittedTables {
                x: log_grid(lo, hi, beta.len()),
                beta,
                restitution: if constant {
                    RestitutionTable::Constant(e[0])
                } else {
                    RestitutionTable::Speeds { speeds: vec![0.1, 1.0, 10.0], values: e }
                },
                nominal_restitution: nominal,
                friction: mu,
            })
    }

    fn unit() -> impl Strategy<Value = Vec3> {
        (-1.0..1.0f64, 0.0..std::f64::consts::TAU).prop_map(|(c, phi)| {
            let s = (1.0 - c * c).sqrt();
            Vec3::new(s * phi.cos(), s * phi.sin(), c)
        })
    }

    /// Kinetic energy of the non-wall bodies, in the frame moving with `frame`.
    fn energy(bodies: [&CollisionBody; 2], frame: Vec3) -> f64 {
        bodies
            .iter()
            .filter(|b| !b.is_wall())
            .map(|b| {
                0.5 * (b.velocity - frame).norm_squared() / b.inverse_mass
                    + 0.5 * b.angular_velocity.norm_squared() / b.inverse_inertia
            })
            .sum()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]

        /// A pair conserves linear momentum, and no collision (pair or moving wall, any
        /// inertia, any valid table) gains kinetic energy in the second body's frame.
        #[test]
        fn momentum_conserved_energy_never_gained(
            a in body(false), b in body(true), n in unit(), pair in any_tables(), wall in any_tables()
        ) {
            let n = if (a.velocity - b.velocity).dot(&n) < 0.0 { -n } else { n };
            let op = FittedOperator::new(pair, wall).unwrap();
            let out = op.collide(&a, &b, &n);
            if !b.is_wall() {
                let p0 = a.velocity / a.inverse_mass + b.velocity / b.inverse_mass;
                let p1 = out.first.velocity / a.inverse_mass + out.second.velocity / b.inverse_mass;
                prop_assert!((p1 - p0).norm() <= 1e-12 * (1.0 + p0.norm() + a.velocity.norm() / a.inverse_mass), "{p0} {p1}");
            } else {
                prop_assert_eq!(out.second, b);
            }
            let frame = b.velocity;
            let (k0, k1) = (energy([&a, &b], frame), energy([&out.first, &out.second], frame));
            prop_assert!(k1 <= k0 * (1.0 + 1e-12) + 1e-14, "energy {k0} -> {k1}");
            prop_assert!(out.first.velocity.iter().chain(out.first.angular_velocity.iter()).all(|c| c.is_finite()));
        }
    }
}
