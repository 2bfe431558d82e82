//! Contact events for observers, emitted out of line.

use crate::Vec3;
use crate::boundary::WallState;
use crate::observer::{ContactEvent, ContactObserver, ForceEvent, Partner, PartnerId, full_step_body};
use crate::particle::Particle;
use dem_contact::ContactForce;
use dem_integrators::Integrator;

// Event emission, kept out of line so that the observer's code does not crowd the registers
// of the loops it is called from (contacts begin and end rarely).

/// A wall contact's begin (`begin`, state before the step) or end (state after it).
#[cold]
#[inline(never)]
#[allow(clippy::too_many_arguments)]
pub(super) fn emit_wall_event<I: Integrator, O: ContactObserver>(
    observer: &mut O,
    begin: bool,
    step: u64,
    time: f64,
    p: &Particle,
    (integrator, body_state): (&I, &I::BodyState),
    gravity: &Vec3,
    dt: f64,
    wall: usize,
    state: WallState,
    normal: Vec3,
) {
    let event = ContactEvent {
        step,
        state_step: if begin { step - 1 } else { step },
        time,
        first: full_step_body(integrator, p, body_state, gravity, dt, begin),
        second: Partner::Wall { index: wall, state },
        normal,
    };
    if begin { observer.contact_begin(&event) } else { observer.contact_end(&event) }
}

/// A pair contact's begin or end; `direction` is along the normal from `pi` to `pj`.
#[cold]
#[inline(never)]
#[allow(clippy::too_many_arguments)]
pub(super) fn emit_pair_event<I: Integrator, O: ContactObserver>(
    observer: &mut O,
    begin: bool,
    step: u64,
    time: f64,
    pi: &Particle,
    pj: &Particle,
    (integrator, state_i, state_j): (&I, &I::BodyState, &I::BodyState),
    gravity: &Vec3,
    dt: f64,
    direction: &Vec3,
) {
    let length = direction.norm();
    let event = ContactEvent {
        step,
        state_step: if begin { step - 1 } else { step },
        time,
        first: full_step_body(integrator, pi, state_i, gravity, dt, begin),
        second: Partner::Particle(full_step_body(integrator, pj, state_j, gravity, dt, begin)),
        normal: if length > 0.0 { direction / length } else { *direction },
    };
    if begin { observer.contact_begin(&event) } else { observer.contact_end(&event) }
}

/// Where a contact's force acts, for [`ForceEvent`].
pub(super) struct ForceGeometry {
    pub(super) normal: Vec3,
    pub(super) overlap: f64,
    pub(super) branch: Vec3,
    pub(super) point_z: f64,
    pub(super) first_z: f64,
}

/// The force of a contact in progress.
#[inline(never)]
pub(super) fn emit_force<O: ContactObserver>(
    observer: &mut O,
    step: u64,
    first: u64,
    second: PartnerId,
    geometry: &ForceGeometry,
    f: &ContactForce,
) {
    observer.contact_force(&ForceEvent {
        step,
        first,
        second,
        overlap: geometry.overlap,
        normal_force: f.normal,
        tangential_force: f.tangential.norm(),
        sliding: f.sliding,
        normal: geometry.normal,
        force_on_first: f.on_first(&geometry.normal),
        branch: geometry.branch,
        contact_point_z: geometry.point_z,
        first_z: geometry.first_z,
    });
}
