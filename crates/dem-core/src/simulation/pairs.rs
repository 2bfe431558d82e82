//! Particle-pair contacts: the pair kernel, its tally, and the loop over a group of listed pairs.

use super::HistoryUpdate;
use super::events::{ForceGeometry, emit_force, emit_pair_event};
use super::ledger::Book;
use crate::Vec3;
use crate::contact::{PairContact, PairLoads, pair_contact, pair_loads};
use crate::domain::PeriodicBox;
use crate::neighbour::Pair;
use crate::observer::{ContactObserver, PartnerId};
use crate::particle::Particle;
use dem_contact::{ContactForce, ContactModel};
use dem_integrators::Integrator;

/// Contacts of a group of pairs and the first pair with the largest overlap (global indices).
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct PairTally {
    pub(super) contacts: usize,
    pub(super) max_fraction: f64,
    pub(super) worst: Option<(usize, usize)>,
}

impl PairTally {
    /// Counts a contact of `pair` (global indices) with overlap `normal_overlap` (length)
    /// between radii `radius_i` and `radius_j`, keeping the first with the largest overlap
    /// over the smaller diameter.
    #[inline(always)]
    pub(super) fn record(&mut self, normal_overlap: f64, radius_i: f64, radius_j: f64, pair: Pair) {
        self.contacts += 1;
        let fraction = normal_overlap / (2.0 * radius_i.min(radius_j));
        if fraction > self.max_fraction {
            self.max_fraction = fraction;
            self.worst = Some((pair.i as usize, pair.j as usize));
        }
    }
}

/// What pair events of the force computation in progress report (observer module).
#[derive(Clone, Copy, Debug)]
pub(super) struct PairEvents {
    /// The step being computed and the time at its end.
    pub(super) step: u64,
    pub(super) time: f64,
    pub(super) gravity: Vec3,
    /// The time step, for the full-step states of events (time).
    pub(super) step_dt: f64,
    /// An active observer and a model with histories: events are reported.
    pub(super) observing: bool,
    /// The observer also wants every contact's force.
    pub(super) wants_forces: bool,
}

/// Which pairs of a group [`pair_run`] evaluates, by the `far` flags of their members.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum PairFilter {
    /// Every pair (no particle of the step is flagged).
    All,
    /// The pairs without a flagged member (the others wait for the step's build).
    SkipFlagged,
    /// The pairs with a flagged member (after the build).
    OnlyFlagged,
}

/// A run of consecutive pairs of the list with their histories; `particles[0]` of the slice
/// they are evaluated on has global index `offset`.
pub(super) struct PairGroup<'a, H, I: Integrator> {
    pub(super) pairs: &'a [Pair],
    pub(super) histories: &'a mut [H],
    pub(super) offset: usize,
    pub(super) filter: PairFilter,
    /// The integrator and its states of the particles (for the events' full-step states).
    pub(super) bodies: Bodies<'a, I>,
    /// The energy ledger's per-particle book, indexed like the particles (empty without it).
    pub(super) book: Book<'a>,
}

/// The integrator and its per-body states of a slice of particles (indexed alike), which
/// contact events need to report full-step states ([`Integrator::full_step`]).
pub(super) struct Bodies<'a, I: Integrator> {
    pub(super) integrator: &'a I,
    pub(super) states: &'a [I::BodyState],
}

impl<I: Integrator> Clone for Bodies<'_, I> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<I: Integrator> Copy for Bodies<'_, I> {}

/// The pairs of `group`, in order, on `particles` (and `far`, indexed alike). Out of line so
/// that the pair loop gets registers of its own (inlined into the step, it reloaded the box
/// from the stack at every pair), with the box by value.
#[inline(never)]
#[allow(clippy::too_many_arguments)]
pub(super) fn pair_run<M: ContactModel, I: Integrator, O: ContactObserver, const LEDGER: bool>(
    model: &M,
    domain: PeriodicBox,
    particles: &mut [Particle],
    group: PairGroup<'_, M::History, I>,
    far: &[u8],
    dt: f64,
    update: HistoryUpdate,
    events: &PairEvents,
    observer: &mut O,
    tally: &mut PairTally,
) {
    let PairGroup { pairs, histories, offset, filter, bodies, mut book } = group;
    for (&pair, history) in pairs.iter().zip(histories.iter_mut()) {
        if filter != PairFilter::All {
            let flagged = (far[pair.i as usize - offset] | far[pair.j as usize - offset]) != 0;
            if flagged != (filter == PairFilter::OnlyFlagged) {
                continue;
            }
        }
        evaluate_pair::<M, I, O, LEDGER>(
            model, &domain, particles, bodies, offset, pair, history, dt, update, events, observer, tally, &mut book,
        );
    }
}

/// What [`pair_kernel`] found for one listed pair.
// Returned by value from an inlined kernel and matched at once, never stored: boxing the large
// variant would allocate per contact.
#[allow(clippy::large_enum_variant)]
pub(super) enum PairOutcome {
    /// The pair does not overlap; `was_loaded`: it held a loaded history, now reset (the
    /// contact ended in this step).
    Apart { was_loaded: bool },
    /// The pair is in contact: its geometry, the law's answer, and the loads to add (not yet
    /// added). `began`: its history was fresh before the law ran (the contact began in this
    /// step), reported only when the caller asked (`watch_begin`).
    Contact { contact: PairContact, force: ContactForce, loads: PairLoads, began: bool },
}

/// The one pair kernel of the engine, for one thread's pair loop ([`evaluate_pair`]) and the
/// two-thread joining pairs (`parallel::joining_pairs`) alike: the contact test of `pi` and
/// `pj` (in the list's order, `separation` = `x_j − x_i` by minimum image), the history reset
/// of a pair found apart ([`reset_if_loaded`]), or the tally, the law (advancing `history`
/// with [`HistoryUpdate::Advance`], a scratch copy of it with [`HistoryUpdate::Keep`]) and the
/// loads. The caller adds the loads to the bodies it owns and reports events.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn pair_kernel<M: ContactModel>(
    model: &M,
    pi: &Particle,
    pj: &Particle,
    separation: &Vec3,
    pair: Pair,
    history: &mut M::History,
    dt: f64,
    update: HistoryUpdate,
    watch_begin: bool,
    tally: &mut PairTally,
) -> PairOutcome {
    let Some(contact) = pair_contact(model, pi, pj, separation, dt) else {
        return PairOutcome::Apart { was_loaded: reset_if_loaded(model, history) };
    };
    let began = watch_begin && !model.history_loaded(history);
    tally.record(contact.state.normal_overlap, pi.radius, pj.radius, pair);
    let force = match update {
        HistoryUpdate::Advance => model.force(&contact.state, history),
        HistoryUpdate::Keep => model.force(&contact.state, &mut history.clone()),
    };
    let loads = pair_loads(&contact, &force);
    PairOutcome::Contact { contact, force, loads, began }
}

/// The history of a pair found apart: most listed pairs are apart with a fresh history, so
/// the cheap flag is tested and only a loaded history is written (reset to its default).
/// Returns whether it was loaded.
#[inline(always)]
pub(super) fn reset_if_loaded<M: ContactModel>(model: &M, history: &mut M::History) -> bool {
    let loaded = model.history_loaded(history);
    if loaded {
        *history = M::History::default();
    }
    loaded
}

/// One listed pair of one thread's force computation: [`pair_kernel`], the loads on both
/// particles and the observer's events. `particles[0]` has global index `offset`; `pair`
/// holds global indices.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn evaluate_pair<M: ContactModel, I: Integrator, O: ContactObserver, const LEDGER: bool>(
    model: &M,
    domain: &PeriodicBox,
    particles: &mut [Particle],
    bodies: Bodies<'_, I>,
    offset: usize,
    pair: Pair,
    history: &mut M::History,
    dt: f64,
    update: HistoryUpdate,
    events: &PairEvents,
    observer: &mut O,
    tally: &mut PairTally,
    book: &mut Book<'_>,
) {
    let (i, j) = (pair.i as usize - offset, pair.j as usize - offset);
    let (pi, pj) = (&particles[i], &particles[j]);
    let separation = domain.separation(&pi.position, &pj.position);
    let observing = O::ACTIVE && events.observing;
    match pair_kernel(model, pi, pj, &separation, pair, history, dt, update, observing, tally) {
        PairOutcome::Apart { was_loaded } => {
            if observing && was_loaded {
                let (step, time, g, step_dt) = (events.step, events.time, &events.gravity, events.step_dt);
                let states = (bodies.integrator, &bodies.states[i], &bodies.states[j]);
                emit_pair_event(observer, false, step, time, pi, pj, states, g, step_dt, &separation);
            }
        }
        PairOutcome::Contact { contact, force, loads, began } => {
            if began {
                let (step, time, g, step_dt) =
                    (events.step, events.time - events.step_dt, &events.gravity, events.step_dt);
                let states = (bodies.integrator, &bodies.states[i], &bodies.states[j]);
                emit_pair_event(observer, true, step, time, pi, pj, states, g, step_dt, &contact.state.normal);
            }
            if O::ACTIVE && events.wants_forces {
                let geometry = ForceGeometry {
                    normal: contact.state.normal,
                    overlap: contact.state.normal_overlap,
                    branch: separation,
                    point_z: pi.position.z + contact.lever_i * contact.state.normal.z,
                    first_z: pi.position.z,
                };
                emit_force(observer, events.step, pi.id, PartnerId::Particle(pj.id), &geometry, &force);
            }
            particles[i].force += loads.force_on_i;
            particles[i].torque += loads.torque_on_i;
            particles[j].force -= loads.force_on_i;
            particles[j].torque += loads.torque_on_j;
            if LEDGER {
                book.add(i, force.tangential);
                book.add(j, -force.tangential);
            }
        }
    }
}
