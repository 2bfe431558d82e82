//! The simulation box: along `x` and `y` each either periodic or closed by walls, bounded in `z`
//! by walls.

use crate::Vec3;
use serde::{Deserialize, Serialize};

/// A box with side lengths `lx`, `ly` (length), origin at `x = y = 0`, each of `x` and `y`
/// either periodic or walled.
///
/// * Along a **periodic** axis the side length is the period: positions are wrapped into
///   `[0, l)` and separations take the minimum image.
/// * Along a **walled** axis the box spans `[0, l)` and is closed by walls that the caller
///   adds (the box itself adds none). Positions are never wrapped and separations are plain
///   differences. Particles must stay inside `[0, l)`; one outside is the caller's error to
///   report (the neighbour search stays safe and correct for it, counting it in the end cell).
///
/// The vertical direction is never periodic; walls bound it. [`PeriodicBox::new`] is periodic
/// along both axes.
///
/// In serialized form the box is `{ lx, ly, periodic_x, periodic_y }`, the two flags `true`
/// where absent (the form before per-axis periodicity).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(from = "BoxForm", into = "BoxForm")]
pub struct PeriodicBox {
    /// Side length along `x` (length): the period if `x` is periodic.
    pub lx: f64,
    /// Side length along `y` (length): the period if `y` is periodic.
    pub ly: f64,
    /// Half the period along `x` (length), `+∞` if `x` is walled: the separation beyond which
    /// [`PeriodicBox::separation`] takes another image, never for a walled axis.
    half_x: f64,
    /// Half the period along `y` (length), `+∞` if `y` is walled.
    half_y: f64,
    periodic_x: bool,
    periodic_y: bool,
}

/// The serialized form of [`PeriodicBox`]: the half periods are derived, not stored.
#[derive(Serialize, Deserialize)]
struct BoxForm {
    lx: f64,
    ly: f64,
    #[serde(default = "periodic_by_default")]
    periodic_x: bool,
    #[serde(default = "periodic_by_default")]
    periodic_y: bool,
}

fn periodic_by_default() -> bool {
    true
}

impl From<BoxForm> for PeriodicBox {
    fn from(f: BoxForm) -> Self {
        PeriodicBox::with_periodicity(f.lx, f.ly, f.periodic_x, f.periodic_y)
    }
}

impl From<PeriodicBox> for BoxForm {
    fn from(b: PeriodicBox) -> Self {
        BoxForm { lx: b.lx, ly: b.ly, periodic_x: b.periodic_x, periodic_y: b.periodic_y }
    }
}

impl PeriodicBox {
    /// A box periodic along `x` and `y` with periods `lx` × `ly` (length).
    pub fn new(lx: f64, ly: f64) -> Self {
        Self::with_periodicity(lx, ly, true, true)
    }

    /// A box of sides `lx` × `ly` (length), periodic along `x` if `periodic_x` and along `y` if
    /// `periodic_y`, walled (spanning `[0, l)`, walls added by the caller) otherwise.
    ///
    /// `lx`, `ly` are read once here: change a box by making a new one, not by assigning its
    /// public fields (the half periods the separation uses would not follow).
    pub fn with_periodicity(lx: f64, ly: f64, periodic_x: bool, periodic_y: bool) -> Self {
        // `0.5 * l` as the separation computed it before per-axis periodicity: bit for bit.
        let half = |l: f64, periodic: bool| if periodic { 0.5 * l } else { f64::INFINITY };
        Self { lx, ly, half_x: half(lx, periodic_x), half_y: half(ly, periodic_y), periodic_x, periodic_y }
    }

    /// Whether `x` is periodic (else walled).
    pub fn periodic_x(&self) -> bool {
        self.periodic_x
    }

    /// Whether `y` is periodic (else walled).
    pub fn periodic_y(&self) -> bool {
        self.periodic_y
    }

    /// Lateral area `lx ly` (length²).
    pub fn area(&self) -> f64 {
        self.lx * self.ly
    }

    /// Wraps `x` into `[0, lx)` if `x` is periodic and `y` into `[0, ly)` if `y` is; a walled
    /// coordinate is left as it is.
    #[inline]
    pub fn wrap(&self, position: &mut Vec3) {
        if self.periodic_x {
            position.x = wrap_coordinate(position.x, self.lx);
        }
        if self.periodic_y {
            position.y = wrap_coordinate(position.y, self.ly);
        }
    }

    /// Separation `x_j − x_i`, by the minimum image along the periodic axes, for positions
    /// that are each within one period of the box along them (as they are between rebuilds);
    /// the plain difference along a walled axis. One conditional per axis, no rounding call,
    /// and no test of the periodicity: a walled axis has an infinite half period, which no
    /// separation exceeds.
    #[inline(always)]
    pub fn separation(&self, from: &Vec3, to: &Vec3) -> Vec3 {
        debug_assert!(
            (!self.periodic_x || self.half_x == 0.5 * self.lx || self.lx.is_nan())
                && (!self.periodic_y || self.half_y == 0.5 * self.ly || self.ly.is_nan()),
            "PeriodicBox: lx or ly assigned after construction (make a new box instead)"
        );
        let mut d = to - from;
        d.x = nearest_image(d.x, self.lx, self.half_x);
        d.y = nearest_image(d.y, self.ly, self.half_y);
        d
    }

    /// [`Self::separation`] for arbitrary positions (slower; for tests and set-up).
    pub fn separation_any(&self, from: &Vec3, to: &Vec3) -> Vec3 {
        let mut d = to - from;
        if self.periodic_x {
            d.x -= self.lx * (d.x / self.lx).round();
        }
        if self.periodic_y {
            d.y -= self.ly * (d.y / self.ly).round();
        }
        d
    }
}

#[inline]
fn wrap_coordinate(x: f64, period: f64) -> f64 {
    let mut w = x.rem_euclid(period);
    // rem_euclid can return `period` itself for tiny negative x.
    if w >= period {
        w -= period;
    }
    w
}

/// The image of separation `d` nearest zero for a period `period` whose half is `half` (`+∞`
/// on a walled axis: `d` itself).
#[inline(always)]
fn nearest_image(d: f64, period: f64, half: f64) -> f64 {
    if d > half {
        d - period
    } else if d < -half {
        d + period
    } else {
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wraps_and_images() {
        let b = PeriodicBox::new(10.0, 4.0);
        let mut p = Vec3::new(-0.5, 9.0, 3.0);
        b.wrap(&mut p);
        assert!((p.x - 9.5).abs() < 1e-14 && (p.y - 1.0).abs() < 1e-14 && p.z == 3.0);
        let d = b.separation(&Vec3::new(9.8, 0.1, 0.0), &Vec3::new(0.2, 3.9, 1.0));
        assert!((d.x - 0.4).abs() < 1e-12 && (d.y + 0.2).abs() < 1e-12 && d.z == 1.0);
        let mut q = Vec3::new(-1e-18, 0.0, 0.0);
        b.wrap(&mut q);
        assert!(q.x >= 0.0 && q.x < 10.0);
    }
}
