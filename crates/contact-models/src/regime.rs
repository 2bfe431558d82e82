//! Contact regimes of an oblique collision (Maw, Barber & Fawcett 1976; Di Maio & Di Renzo
//! 2004; docs/physics.md §5) classified from a soft contact's force history.
//!
//! The history is read as a sequence of stick and slip phases while the normal force is
//! repulsive (`f_n > 0`); the tensile tail of a damped contact just before separation is
//! ignored. Phases lasting at most a fraction of the contact time (1 % by default, the
//! paper's rule) are merged into their neighbours: every damped contact starts with a short
//! stick while the spring loads against the dashpot's jump (docs/physics.md §5.3), which would
//! otherwise make gross sliding impossible. Then:
//!
//! | phases | regime |
//! |---|---|
//! | slip | `gross-sliding` |
//! | slip, stick, slip | `intermediate` |
//! | stick, slip (or stick throughout) | `near-normal` |
//! | stick, slip, stick, slip | `intermediate` |
//!
//! The last row is the damped form of the intermediate regime: just above ψ₁ = 1 the
//! dashpot's initial stick lasts `≈ (c_n/k_n)/(ψ₁ − 1)`, longer than 1 % of the contact
//! (docs/physics.md §5.3), before the slip–stick–slip sequence of Maw's intermediate regime. Any
//! other sequence is `other`. Walton's hard-sphere operator has its own two outcomes,
//! `sliding` and `sticking`.

use serde::{Deserialize, Serialize};
use std::fmt;

/// The regime of one collision.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Regime {
    /// Slip throughout (ψ₁ above the gross-sliding boundary).
    GrossSliding,
    /// Slip, then stick, then slip.
    Intermediate,
    /// Stick, then slip at the end (or stick throughout).
    NearNormal,
    /// A sequence that fits none of the above.
    Other,
    /// Walton's operator: the tangential impulse reached the friction cone.
    Sliding,
    /// Walton's operator: the tangential impulse fitted inside the friction cone.
    Sticking,
}

impl Regime {
    /// The name used in CSV and JSON outputs.
    pub fn name(&self) -> &'static str {
        match self {
            Regime::GrossSliding => "gross-sliding",
            Regime::Intermediate => "intermediate",
            Regime::NearNormal => "near-normal",
            Regime::Other => "other",
            Regime::Sliding => "sliding",
            Regime::Sticking => "sticking",
        }
    }
}

impl fmt::Display for Regime {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One stick or slip phase: whether it slides and how long it lasts (time).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Phase {
    /// True for a slip phase.
    pub sliding: bool,
    /// Duration (time).
    pub duration: f64,
}

/// The phases of a force history: `samples` yields `(normal_force, sliding)` per step of
/// length `dt` (time); steps with `normal_force <= 0` are skipped.
pub fn phases(samples: impl IntoIterator<Item = (f64, bool)>, dt: f64) -> Vec<Phase> {
    let mut out: Vec<Phase> = Vec::new();
    for (normal_force, sliding) in samples {
        if normal_force <= 0.0 {
            continue;
        }
        match out.last_mut() {
            Some(last) if last.sliding == sliding => last.duration += dt,
            _ => out.push(Phase { sliding, duration: dt }),
        }
    }
    out
}

/// Merges every phase no longer than `min_duration` (time) into its neighbours, shortest
/// first, until none is left or one phase remains.
pub fn merge_short_phases(mut phases: Vec<Phase>, min_duration: f64) -> Vec<Phase> {
    loop {
        if phases.len() <= 1 {
            return phases;
        }
        let shortest = phases
            .iter()
            .enumerate()
            .filter(|(_, p)| p.duration <= min_duration)
            .min_by(|a, b| a.1.duration.total_cmp(&b.1.duration))
            .map(|(k, _)| k);
        let Some(k) = shortest else { return phases };
        // Flipping the phase joins it to its neighbours, which have the other flag.
        let removed = phases.remove(k);
        if k > 0 && k < phases.len() {
            // Neighbours k-1 and (new) k are equal-flagged: fuse them with the removed time.
            let next = phases.remove(k);
            phases[k - 1].duration += removed.duration + next.duration;
        } else if k == 0 {
            phases[0].duration += removed.duration;
        } else {
            phases[k - 1].duration += removed.duration;
        }
    }
}

/// Classifies a sequence of (already merged) phases.
pub fn classify_phases(phases: &[Phase]) -> Regime {
    let flags: Vec<bool> = phases.iter().map(|p| p.sliding).collect();
    match flags.as_slice() {
        [true] => Regime::GrossSliding,
        [true, false, true] | [false, true, false, true] => Regime::Intermediate,
        [false, true] | [false] => Regime::NearNormal,
        _ => Regime::Other,
    }
}

/// The paper's rule: phases of at most 1 % of the contact time are merged.
pub const DEFAULT_MIN_PHASE_FRACTION: f64 = 0.01;

/// Classifies a force history: `samples` are `(normal_force, sliding)` per step of length `dt`
/// (time); `contact_time` (time) sets the merge threshold `min_phase_fraction × contact_time`.
pub fn classify(
    samples: impl IntoIterator<Item = (f64, bool)>,
    dt: f64,
    contact_time: f64,
    min_phase_fraction: f64,
) -> Regime {
    let merged = merge_short_phases(phases(samples, dt), min_phase_fraction * contact_time);
    classify_phases(&merged)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn history(spec: &[(bool, usize)]) -> Vec<(f64, bool)> {
        spec.iter().flat_map(|&(s, n)| std::iter::repeat_n((1.0, s), n)).collect()
    }

    #[test]
    fn sequences() {
        let dt = 1.0;
        // 100 steps of contact: a 1-step initial stick (1 %) is merged away.
        assert_eq!(classify(history(&[(false, 1), (true, 99)]), dt, 100.0, 0.01), Regime::GrossSliding);
        // A 2-step initial stick (2 %) is a phase: stick–slip.
        assert_eq!(classify(history(&[(false, 2), (true, 98)]), dt, 100.0, 0.01), Regime::NearNormal);
        assert_eq!(classify(history(&[(true, 10), (false, 60), (true, 30)]), dt, 100.0, 0.01), Regime::Intermediate);
        assert_eq!(classify(history(&[(false, 100)]), dt, 100.0, 0.01), Regime::NearNormal);
        assert_eq!(
            classify(history(&[(false, 3), (true, 30), (false, 57), (true, 10)]), dt, 100.0, 0.01),
            Regime::Intermediate
        );
        assert_eq!(
            classify(history(&[(true, 30), (false, 30), (true, 30), (false, 10)]), dt, 100.0, 0.01),
            Regime::Other
        );
        // A 1-step stick inside a slip is merged: slip only.
        assert_eq!(classify(history(&[(true, 50), (false, 1), (true, 49)]), dt, 100.0, 0.01), Regime::GrossSliding);
    }

    #[test]
    fn tensile_tail_is_ignored() {
        let mut h = history(&[(true, 95)]);
        // Tensile tail that sticks for 5 steps (5 %): ignored because f_n <= 0.
        h.extend(std::iter::repeat_n((-0.1, false), 5));
        assert_eq!(classify(h, 1.0, 100.0, 0.01), Regime::GrossSliding);
    }

    #[test]
    fn merging_keeps_total_duration() {
        let p = phases(history(&[(false, 1), (true, 3), (false, 1), (true, 5)]), 0.5);
        let total: f64 = p.iter().map(|x| x.duration).sum();
        let merged = merge_short_phases(p, 0.6);
        assert_eq!(merged.len(), 1);
        assert!((merged[0].duration - total).abs() < 1e-12);
        assert!(merged[0].sliding);
    }
}
