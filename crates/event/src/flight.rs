//! Free flight and the times of the next events of one body: the first contact of two spheres
//! (their relative motion is free of gravity, so a quadratic in time), the crossing of a cell
//! face (a quadratic along the axis of gravity, linear across it), and the first contact with
//! a moving plane, whose gap is not a polynomial: found by conservative advancement, which
//! steps by the first root of a lower bound of the gap and so can never step over its first
//! root.
//!
//! Times here are durations from the moment the state was taken (time). The formulas are in
//! `docs/physics.md` §10.

use dem_core::Vec3;

/// Position after a free flight of duration `t` (length): `x + v t + ½ g t²`.
#[inline]
pub fn position_after(position: &Vec3, velocity: &Vec3, gravity: &Vec3, t: f64) -> Vec3 {
    position + velocity * t + gravity * (0.5 * t * t)
}

/// Velocity after a free flight of duration `t` (length/time): `v + g t`.
#[inline]
pub fn velocity_after(velocity: &Vec3, gravity: &Vec3, t: f64) -> Vec3 {
    velocity + gravity * t
}

/// The duration until two spheres whose centres are `separation` apart (from the first to the
/// second, length) and approach with relative velocity `relative_velocity` (second's minus
/// first's, length/time) first touch at centre distance `contact` (length), or `None` if they
/// do not. Gravity acts on both alike, so `r(t) = r + u t` and the contact is the smaller root
/// of `|r + u t|² = σ²`: with `b = r·u`, `c = |r|² − σ²`, `t = c/(−b + √(b² − |u|² c))`, the
/// form without cancellation. Spheres that already overlap (rounding after an event) and
/// approach touch at once (`0`); receding ones never.
#[inline]
pub fn pair_contact(separation: &Vec3, relative_velocity: &Vec3, contact: f64) -> Option<f64> {
    let b = separation.dot(relative_velocity);
    if b >= 0.0 {
        return None; // receding or moving sideways: the distance grows from here
    }
    let c = separation.norm_squared() - contact * contact;
    if c <= 0.0 {
        return Some(0.0);
    }
    let u2 = relative_velocity.norm_squared();
    let discriminant = b * b - u2 * c;
    if discriminant < 0.0 {
        return None; // they pass by
    }
    Some(c / (-b + discriminant.sqrt()))
}

/// The real roots of `a t² + b t + c = 0` in increasing order (a double root twice; the one
/// root of the linear equation twice when `a = 0`), without cancellation: `q = −(b ± √D)/2`
/// with the sign of `b`, roots `q/a` and `c/q`.
pub fn quadratic_roots(a: f64, b: f64, c: f64) -> Option<(f64, f64)> {
    if a == 0.0 {
        if b == 0.0 {
            return None;
        }
        let t = -c / b;
        return Some((t, t));
    }
    let discriminant = b * b - 4.0 * a * c;
    if discriminant < 0.0 {
        return None;
    }
    let sign = if b < 0.0 { -1.0 } else { 1.0 };
    let q = -0.5 * (b + sign * discriminant.sqrt());
    if q == 0.0 {
        return Some((0.0, 0.0)); // b = c = 0
    }
    let (r1, r2) = (q / a, c / q);
    Some(if r1 <= r2 { (r1, r2) } else { (r2, r1) })
}

/// The smallest `t > 0` at which `x + v t + ½ a t² = target` (time), or `None`: the crossing of
/// a face at coordinate `target` by a coordinate at `x` with speed `v` and acceleration `a`.
/// A coordinate on the face and moving away from it (`x = target`, the crossing just made) is
/// not counted again.
pub fn first_crossing(x: f64, v: f64, a: f64, target: f64) -> Option<f64> {
    let (lo, hi) = quadratic_roots(0.5 * a, v, x - target)?;
    if lo > 0.0 {
        Some(lo)
    } else if hi > 0.0 {
        Some(hi)
    } else {
        None
    }
}

/// A gap function of time and its derivative: `gap(t)` (length) and `rate(t)` (length/time),
/// with `|gap''| ≤ curvature` for all `t`.
pub trait Gap {
    /// The gap at time `t` (positive apart, zero at contact).
    fn gap(&self, t: f64) -> f64;
    /// Its time derivative at `t`.
    fn rate(&self, t: f64) -> f64;
    /// A bound on `|gap''|` (length/time²): `|g| + ` the wall's peak acceleration for a sphere
    /// and a moving plane.
    fn curvature(&self) -> f64;
}

/// Outcome of [`first_contact`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Contact {
    /// The gap closes at this time, approaching.
    At(f64),
    /// No contact before the horizon.
    None,
    /// The search stopped undecided at this time (a grazing approach after
    /// [`MAX_ADVANCES`] steps): look again from there.
    Undecided(f64),
}

/// Steps of [`first_contact`] before it reports [`Contact::Undecided`].
pub const MAX_ADVANCES: usize = 400;

/// The first time in `[start, horizon]` where `gap` closes while approaching, by conservative
/// advancement: from `t` with gap `f > 0` and rate `f'`, `gap(t + τ) ≥ f + f' τ − ½ M τ²`
/// (Taylor with `|gap''| ≤ M`), so the first root `τ* = (f' + √(f'² + 2 M f))/M` of that
/// lower bound comes no later than the gap's first root; stepping by it never skips a contact.
/// The steps shrink as the gap closes (like Newton's near a simple root), and the search ends
/// when the gap is below `tolerance` (length) and closing.
pub fn first_contact(gap: &impl Gap, start: f64, horizon: f64, tolerance: f64) -> Contact {
    let m = gap.curvature();
    let mut t = start;
    for _ in 0..MAX_ADVANCES {
        let (f, rate) = (gap.gap(t), gap.rate(t));
        if f <= tolerance && rate < 0.0 {
            return Contact::At(t);
        }
        // Touching and separating (the collision just made) steps on as from a gap of one
        // tolerance: past the point where the lower bound comes back to it.
        let f_pos = f.max(tolerance);
        let step = if m > 0.0 {
            (rate + (rate * rate + 2.0 * m * f_pos).sqrt()) / m
        } else if rate < 0.0 {
            f_pos / -rate
        } else {
            return Contact::None; // no curvature and not closing: never
        };
        t += step.max(f64::EPSILON * t.abs());
        if t > horizon {
            return Contact::None;
        }
    }
    Contact::Undecided(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two spheres on a line, 3 apart, closing at 2: they touch at distance 1 after 1.
    #[test]
    fn head_on_pair_touches_when_the_gap_is_closed() {
        let t = pair_contact(&Vec3::new(3.0, 0.0, 0.0), &Vec3::new(-2.0, 0.0, 0.0), 1.0).unwrap();
        assert!((t - 1.0).abs() < 1e-15);
        assert_eq!(pair_contact(&Vec3::new(3.0, 0.0, 0.0), &Vec3::new(2.0, 0.0, 0.0), 1.0), None);
        // Offset by 0.6 sideways: contact when the axial gap is √(1 − 0.36) = 0.8.
        let t = pair_contact(&Vec3::new(3.0, 0.6, 0.0), &Vec3::new(-1.0, 0.0, 0.0), 1.0).unwrap();
        assert!((t - 2.2).abs() < 1e-14, "{t}");
        // Offset by 1.1: they pass.
        assert_eq!(pair_contact(&Vec3::new(3.0, 1.1, 0.0), &Vec3::new(-1.0, 0.0, 0.0), 1.0), None);
    }

    /// A grazing-incidence case where the naive root formula loses all digits: separation
    /// 1 + 1e-12 along the motion, the contact after (1e-12)/speed.
    #[test]
    fn pair_contact_keeps_digits_near_contact() {
        let t = pair_contact(&Vec3::new(1.0 + 1e-12, 0.0, 0.0), &Vec3::new(-3.0, 0.0, 0.0), 1.0).unwrap();
        assert!((t / (1e-12 / 3.0) - 1.0).abs() < 1e-3, "{t}");
    }

    /// Thrown up at 2 from 0 under g = −1 towards a face at 1.5: 2t − t²/2 = 1.5 at t = 1 and 3;
    /// the first is the crossing. A face at 3 (above the apex at 2) is never reached.
    #[test]
    fn crossing_under_gravity() {
        assert!((first_crossing(0.0, 2.0, -1.0, 1.5).unwrap() - 1.0).abs() < 1e-15);
        assert_eq!(first_crossing(0.0, 2.0, -1.0, 3.0), None);
        // Falling back through a face below at −2: ½t² − 2t − 2 = 0, t = 2 + √8.
        assert!((first_crossing(0.0, 2.0, -1.0, -2.0).unwrap() - (2.0 + 8f64.sqrt())).abs() < 1e-14);
        assert!((first_crossing(1.0, -0.5, 0.0, 0.0).unwrap() - 2.0).abs() < 1e-15);
        // On the face, moving away: not again.
        assert_eq!(first_crossing(1.0, 0.5, 0.0, 1.0), None);
    }

    /// A sphere falling on a plane shaken as z_w = A sin(ω t): the contact conservative
    /// advancement finds has a gap below the tolerance, and no earlier time of a fine scan
    /// has a negative gap (it did not step over the first root).
    #[test]
    fn conservative_advancement_finds_the_first_root() {
        struct Fall {
            amplitude: f64,
            omega: f64,
            z0: f64,
            v0: f64,
        }
        impl Gap for Fall {
            fn gap(&self, t: f64) -> f64 {
                self.z0 + self.v0 * t - 0.5 * t * t - self.amplitude * (self.omega * t).sin()
            }
            fn rate(&self, t: f64) -> f64 {
                self.v0 - t - self.amplitude * self.omega * (self.omega * t).cos()
            }
            fn curvature(&self) -> f64 {
                1.0 + self.amplitude * self.omega * self.omega
            }
        }
        for (z0, v0) in [(2.0, 0.0), (0.5, 3.0), (0.31, -0.2), (5.0, 1.0)] {
            let fall = Fall { amplitude: 0.3, omega: 14.18, z0, v0 };
            let Contact::At(t) = first_contact(&fall, 0.0, 100.0, 1e-13) else { panic!("no contact from {z0}") };
            assert!(fall.gap(t).abs() < 1e-12 && fall.rate(t) < 0.0, "z0 {z0}: gap {} at {t}", fall.gap(t));
            let n = 200_000;
            let first_negative = (0..n).map(|k| t * k as f64 / n as f64).find(|&s| fall.gap(s) < -1e-12);
            assert_eq!(first_negative, None, "z0 {z0}: the gap was negative before {t}");
        }
    }
}
