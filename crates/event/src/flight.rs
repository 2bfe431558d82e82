//! Free flight and the times of the next events of one body: the first contact of two spheres
//! (their relative motion is free of gravity, so a quadratic in time; a quartic when one rests
//! on a plane and the other flies, [`accelerated_pair_contact`]), the crossing of a cell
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

/// Relative margin by which [`accelerated_pair_contact`] widens the window of times in which
/// a contact is possible, so that rounding in the window's ends cannot cut off a contact that
/// lies on one of them (a head-on approach along the acceleration touches exactly at an end).
const WINDOW_MARGIN: f64 = 1e-9;

/// The closing rate below which [`accelerated_pair_contact`] takes two spheres that touch at
/// the start as tangent, not closing, relative to `|r||u|`: well above the rounding of
/// `r·u` (a few 10⁻¹⁶), so that a collision at the start, when reported, approaches also by
/// the collision rule's own `g·n̂` (another rounding of the same quantity).
const CLOSING: f64 = 1e-12;

/// The growth of the overlap (relative to the contact distance) after which
/// [`accelerated_pair_contact`] reports a contact between spheres that touch but do not
/// clearly close: the largest overlap it leaves, far below the 10⁻¹⁰ d checked by the tests.
const OVERLAP_STEP: f64 = 1e-12;

/// Halvings of an interval in [`accelerated_pair_contact`]: enough to reach adjacent floating
/// point numbers from any interval of finite numbers (about 1075 from a width of 1 down to the
/// smallest subnormal); the loops stop there earlier.
const HALVINGS: usize = 1100;

/// The duration until two spheres first touch when the second accelerates relative to the
/// first (one rests on a plane while the other flies under gravity): separation `separation`
/// (second minus first, length), relative velocity `relative_velocity` (length/time) and
/// relative acceleration `relative_acceleration` (length/time²), contact distance `contact`
/// (length); `None` if they never touch.
///
/// The separation is `d(t) = r + u t + ½ a t²`, so `f(t) = |d(t)|² − σ²` is a quartic in `t`,
/// not the quadratic of [`pair_contact`] (to which this falls back when `a = 0`). Its first
/// zero with `f` decreasing is found exactly, never skipped:
/// * a contact needs `|d| ≤ σ`, so the component along `â = a/|a|`,
///   `r·â + (u·â) t + ½|a| t²`, at most `σ`, and the straight perpendicular part
///   `|r⊥ + u⊥ t|` at most `σ`: each holds on one interval of time (roots of a quadratic),
///   and outside their intersection `[lo, hi]` (with `0`) `f > 0`; the window is finite
///   because the component along `â` grows without bound;
/// * `f''/2 = (3/2)|a|² t² + 3 (u·a) t + |u|² + r·a` is a quadratic: between its roots `f'`
///   is monotone, so each such piece holds at most one zero of `f'` (found by bisection of a
///   sign change), and between consecutive zeros of `f'` (and the window's ends) `f` is
///   monotone and crosses zero at most once;
/// * the first piece on which `f` decreases from `f > 0` to `f ≤ 0` holds the contact, found
///   by bisection to adjacent floating point numbers, the time returned being the side with
///   `f > 0` (no overlap);
/// * a piece on which `f` decreases from `f ≤ 0` (touching within rounding): at `t = 0`, if
///   clearly closing (`f'(0) < −2·10⁻¹² |r||u|`), the contact is at once; otherwise (tangent
///   within rounding, or a turning point of the gap within rounding of contact) it comes
///   once the overlap has grown by 10⁻¹² σ, found the same way, when the pair is closing
///   beyond doubt. A contact at once for a tangent pair would be found again and again at
///   one instant, its collision rule seeing no approach; the collision just made, which
///   leaves the pair touching and receding, is on an increasing piece and not found again.
///
/// A receding pair can come back (the flying sphere bounces off the resting one and falls
/// onto it again), which is why receding is no reason to stop here, unlike [`pair_contact`].
pub fn accelerated_pair_contact(
    separation: &Vec3,
    relative_velocity: &Vec3,
    relative_acceleration: &Vec3,
    contact: f64,
) -> Option<f64> {
    let (r, u, a) = (separation, relative_velocity, relative_acceleration);
    let a_norm = a.norm();
    if a_norm == 0.0 {
        return pair_contact(r, u, contact);
    }
    let sigma2 = contact * contact;
    let f = |t: f64| (r + u * t + a * (0.5 * t * t)).norm_squared() - sigma2;
    let rate = |t: f64| 2.0 * (r + u * t + a * (0.5 * t * t)).dot(&(u + a * t));
    // The window: along the acceleration and across it, each widened by WINDOW_MARGIN.
    let reach = contact * (1.0 + WINDOW_MARGIN);
    let axis = a / a_norm;
    let (r_par, u_par) = (r.dot(&axis), u.dot(&axis));
    let (s1, s2) = quadratic_roots(0.5 * a_norm, u_par, r_par - reach)?;
    let (r_perp, u_perp) = (r - axis * r_par, u - axis * u_par);
    let u_perp2 = u_perp.norm_squared();
    let (p1, p2) = if u_perp2 > 0.0 {
        quadratic_roots(u_perp2, 2.0 * r_perp.dot(&u_perp), r_perp.norm_squared() - reach * reach)?
    } else if r_perp.norm_squared() <= reach * reach {
        (f64::NEG_INFINITY, f64::INFINITY)
    } else {
        return None; // abreast, never within reach across the acceleration
    };
    let (lo, hi) = (s1.max(p1).max(0.0), s2.min(p2));
    if lo > hi {
        return None;
    }
    // The pieces on which f' is monotone: the window cut at the roots of f''.
    let mut bends = [lo, hi, hi, hi];
    let mut nb = 1;
    if let Some((b1, b2)) = quadratic_roots(1.5 * a_norm * a_norm, 3.0 * u.dot(a), u.norm_squared() + r.dot(a)) {
        for b in [b1, b2] {
            if b > lo && b < hi {
                bends[nb] = b;
                nb += 1;
            }
        }
    }
    bends[nb] = hi;
    // The breakpoints of f: the window's ends and the zeros of f' between them.
    let mut breaks = [lo, hi, hi, hi, hi];
    let mut nk = 1;
    for k in 0..nb {
        let (x, y) = (bends[k], bends[k + 1]);
        let (rx, ry) = (rate(x), rate(y));
        if (rx < 0.0 && ry > 0.0) || (rx > 0.0 && ry < 0.0) {
            breaks[nk] = bisect(x, y, |t| (rate(t) > 0.0) == (rx > 0.0));
            nk += 1;
        }
    }
    breaks[nk] = hi;
    for k in 0..nk {
        let (p, q) = (breaks[k], breaks[k + 1]);
        let (fp, fq) = (f(p), f(q));
        if fq >= fp {
            continue; // not closing on this piece
        }
        if fp > 0.0 {
            if fq <= 0.0 {
                return Some(bisect(p, q, |t| f(t) > 0.0));
            }
        } else if p == 0.0 && rate(0.0) < -2.0 * CLOSING * r.norm() * u.norm() {
            return Some(0.0);
        } else {
            // Touching but not clearly closing: the contact once the overlap has grown by
            // OVERLAP_STEP (clearly closing then), if it does on this piece.
            let target = fp - 2.0 * sigma2 * OVERLAP_STEP;
            if fq <= target {
                return Some(bisect(p, q, |t| f(t) > target));
            }
        }
    }
    None
}

/// The last point of `[x, y]` found by bisection where `first(t)` holds, given that it holds
/// at `x` and not at `y` (to adjacent floating point numbers).
fn bisect(mut x: f64, mut y: f64, first: impl Fn(f64) -> bool) -> f64 {
    for _ in 0..HALVINGS {
        let m = 0.5 * (x + y);
        if m <= x || m >= y {
            break;
        }
        if first(m) {
            x = m;
        } else {
            y = m;
        }
    }
    x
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

    /// The gap `|r + u t + ½ a t²| − σ` of [`accelerated_pair_contact`], written out here.
    fn accelerated_gap(r: Vec3, u: Vec3, a: Vec3, sigma: f64, t: f64) -> f64 {
        (r + u * t + a * (0.5 * t * t)).norm() - sigma
    }

    /// The first time after 0 (from `h` on) at which a scan in steps `h` up to `end` finds
    /// the gap at or below zero after a positive value, bisected; `None` if none.
    fn scanned_contact(r: Vec3, u: Vec3, a: Vec3, h: f64, end: f64) -> Option<f64> {
        let gap = |t: f64| accelerated_gap(r, u, a, 1.0, t);
        let mut t = h;
        while t <= end {
            if gap(t) <= 0.0 && gap(t - h) > 0.0 {
                let (mut lo, mut hi) = (t - h, t);
                for _ in 0..200 {
                    let mid = 0.5 * (lo + hi);
                    if gap(mid) > 0.0 {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                return Some(lo);
            }
            t += h;
        }
        None
    }

    /// A resting sphere and one flying under g = 1 (relative acceleration (0, 0, −1) of the
    /// flying one): a fall onto it off-centre, a bounce off it that comes back (touching and
    /// receding at the start: a straight-line prediction says never), a side approach while
    /// falling, a fall past it, and a departure downwards that never returns; against a fine
    /// scan of the gap.
    #[test]
    fn accelerated_contacts_match_a_scan() {
        let a = Vec3::new(0.0, 0.0, -1.0);
        let back = Vec3::new(0.05, 0.0, (1.0f64 - 0.0025).sqrt() + 1e-13);
        let cases = [
            (Vec3::new(0.3, 0.1, 2.0), Vec3::zeros()),
            (back, Vec3::new(0.02, 0.0, 1.0)),
            (Vec3::new(-3.0, 0.0, 0.8), Vec3::new(1.0, 0.0, 0.5)),
            (Vec3::new(1.5, 0.0, 2.0), Vec3::new(0.0, 0.1, 0.0)),
            (Vec3::new(0.0, 0.0, -1.0), Vec3::new(0.0, 0.0, -1.0)),
        ];
        for (k, (r, u)) in cases.into_iter().enumerate() {
            let found = accelerated_pair_contact(&r, &u, &a, 1.0);
            let scanned = scanned_contact(r, u, a, 1e-5, 20.0);
            println!("case {k}: {found:?} (scan {scanned:?})");
            match (found, scanned) {
                (Some(t), Some(s)) => assert!((t - s).abs() < 1e-10, "case {k}: {t} vs scan {s}"),
                (None, None) => {}
                _ => panic!("case {k}: {found:?} vs scan {scanned:?}"),
            }
        }
        // The straight prediction misses the bounce that comes back.
        assert_eq!(pair_contact(&back, &Vec3::new(0.02, 0.0, 1.0), 1.0), None);
        assert!(accelerated_pair_contact(&back, &Vec3::new(0.02, 0.0, 1.0), &a, 1.0).unwrap() > 1.0);
    }

    /// Random pairs with relative acceleration along a random direction: where the function
    /// finds a contact, the gap there is zero and closing and no point of a scan before it has
    /// a negative gap (it did not step over the first contact); where a scan finds one, the
    /// function's comes no later.
    #[test]
    fn accelerated_contacts_are_never_skipped() {
        let mut rng = dem_core::Rng::seed_from(7);
        let mut hits = 0;
        for case in 0..1000 {
            let random = |rng: &mut dem_core::Rng| Vec3::new(rng.normal(), rng.normal(), rng.normal());
            // Apart at the start, by up to 2 diameters.
            let r = random(&mut rng).normalize() * (1.0 + 2.0 * rng.uniform());
            let (u, a) = (random(&mut rng), random(&mut rng));
            let h = 1e-3;
            let found = accelerated_pair_contact(&r, &u, &a, 1.0);
            let scanned = scanned_contact(r, u, a, h, 30.0);
            if let Some(t) = found {
                hits += 1;
                let d = r + u * t + a * (0.5 * t * t);
                assert!(accelerated_gap(r, u, a, 1.0, t).abs() < 1e-12, "case {case}: gap {}", d.norm() - 1.0);
                assert!(d.dot(&(u + a * t)) <= 0.0, "case {case}: not closing at {t}");
                let n = (t / h) as usize;
                let early = (0..n).map(|k| k as f64 * h).find(|&s| accelerated_gap(r, u, a, 1.0, s) < -1e-12);
                assert_eq!(early, None, "case {case}: negative gap before {t}");
            }
            if let Some(s) = scanned {
                assert!(found.is_some_and(|t| t <= s + 1e-12), "case {case}: scan {s}, found {found:?}");
            }
        }
        println!("{hits} contacts in 1000 cases");
        assert!(hits > 50, "only {hits} contacts");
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
