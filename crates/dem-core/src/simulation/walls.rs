//! Particle-wall contacts: the wall kernel and the proximity that lets the pass skip far walls.

use super::HistoryUpdate;
use crate::Vec3;
pub(super) use crate::boundary::WallHistory;
use crate::boundary::{Boundary, WallState};
use crate::contact::{wall_contact, wall_loads};
use crate::particle::Particle;
use dem_contact::{ContactForce, ContactModel};

/// The [`Simulation::near_walls`](super::Simulation::near_walls) bits of a particle of radius
/// `radius` at reference position `reference` whose history with wall `w` is `history(w)`: bit
/// `w` set if that history is loaded or the wall is near ([`wall_proximity`]).
pub(super) fn proximity_bits<B: Boundary>(
    walls: &[B],
    history: impl Fn(usize) -> WallHistory<B>,
    radius: f64,
    reference: &Vec3,
    margin: f64,
) -> u8 {
    let mut bits = 0u8;
    for (w, wall) in walls.iter().enumerate() {
        let law = wall.law();
        let loaded = law.has_history() && law.history_loaded(&history(w));
        if loaded || wall_proximity(wall, radius, reference, margin) {
            bits |= 1 << w;
        }
    }
    bits
}

/// Whether a particle of radius `radius` whose position at the last neighbour-list build was
/// `reference` may touch `wall` before the next build.
///
/// The fused pass uses the flag only while the particle is within half the skin of its
/// reference position (beyond, it visits every wall, and a build follows that step), and the
/// wall stays within its peak displacement of its reference placement. So if the gap between
/// the two ranges, `clearance − reach − R` ([`Boundary::clearance`]), exceeds `margin` (a whole
/// skin is passed: twice what is needed, against rounding), neither a contact nor a history to
/// reset can arise, and the pass skips the wall for this particle without reading its history.
/// The skip is exact: the trajectory is the one of visiting every wall for every particle
/// (`tests/tests/wall_skip.rs`).
pub(super) fn wall_proximity<B: Boundary>(wall: &B, radius: f64, reference: &Vec3, margin: f64) -> bool {
    let gap = wall.clearance(reference) - wall.motion().peak_displacement() - radius;
    // `!(gap > margin)`: a NaN position counts as near.
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // the NaN case is the point
    let near = !(gap > margin);
    near
}

/// What a particle–wall contact did.
pub(super) enum WallOutcome {
    /// No overlap (the history was reset if the model keeps one).
    Open,
    /// The centre is behind the surface (overlap above the radius).
    Escaped,
    /// A contact: its normal (particle → wall), its overlap over the diameter
    /// (dimensionless) and the law's answer; its force and torque were added to the particle.
    Contact(Vec3, f64, ContactForce),
}

/// The contact of particle `p` with wall `wall_index` (`wall`, in `state`): adds its force
/// and torque to `p` and advances (or, with [`HistoryUpdate::Keep`], only reads) its
/// `history`.
#[inline(always)]
pub(super) fn wall_force<B: Boundary>(
    wall: &B,
    p: &mut Particle,
    wall_index: usize,
    state: &WallState,
    history: &mut WallHistory<B>,
    dt: f64,
    update: HistoryUpdate,
) -> WallOutcome {
    let model = wall.law();
    let Some(touch) = wall.touch(state, &p.position, p.radius) else {
        // Nearly every particle is off every wall: test the history's cheap flag, and write
        // only a loaded one.
        if model.has_history() && model.history_loaded(history) {
            *history = Default::default();
        }
        return WallOutcome::Open;
    };
    let overlap = touch.overlap;
    if overlap > p.radius {
        return WallOutcome::Escaped;
    }
    let contact = wall_contact(model, p, wall_index, &touch, &state.velocity, dt);
    let f = match update {
        HistoryUpdate::Advance => model.force(&contact.state, history),
        HistoryUpdate::Keep => model.force(&contact.state, &mut history.clone()),
    };
    let (force, torque) = wall_loads(&contact, &f);
    p.force += force;
    p.torque += torque;
    WallOutcome::Contact(touch.normal, overlap / (2.0 * p.radius), f)
}
