//! The collision tracker's bounded force histories (`dem_analysis::tracker`, issue 14):
//! * the run-length-encoded history ([`ForceHistory`]) replays into the classifier with the
//!   same phases, bit for bit, as the full per-step history, and so gives the same regime;
//! * a contact that lasts more than `max_history_steps` (a sphere resting on the base for
//!   thousands of contact times) holds no history while it lasts and ends `enduring`;
//! * the per-run cap `max_history_runs` holds: a contact whose history would pass it ends
//!   `unclassified`, counted by `histories_dropped`, while the others are classified as
//!   without the cap.

use dem_analysis::posthoc::{Body, Wall};
use dem_analysis::tracker::{
    CollisionTracker, ForceHistory, HistoryOutcome, TrackedCollision, TrackerConfig, max_history_steps_for,
};
use dem_contact::ContactModel;
use dem_contact::regime::{classify, phases};
use dem_core::{PeriodicBox, Vec3, WallFacing};
use dem_tests::{MASS, RADIUS, lsd, simulation, static_wall, unit_sphere};
use proptest::prelude::*;
use std::cmp::Ordering;

const KAPPA: f64 = 0.75;
const MU: f64 = 0.5;

/// One step of a generated history: the normal force and the sliding flag.
fn step() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => 1.0e-300f64..1.0e6,
        1 => Just(0.0),
        1 => Just(-0.0),
        1 => -1.0e3f64..0.0,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::MIN_POSITIVE),
    ]
}

/// A history as runs of steps with one kind of force and one flag: long runs and single
/// steps, tensile gaps between equal flags included.
fn history() -> impl Strategy<Value = Vec<(f64, bool)>> {
    prop::collection::vec((step(), any::<bool>(), prop_oneof![Just(1usize), 1usize..5, 1usize..300]), 0..40)
        .prop_map(|runs| runs.into_iter().flat_map(|(f, s, n)| std::iter::repeat_n((f, s), n)).collect())
}

/// `dem_contact::regime::phases` as `(sliding, duration bits)`.
fn phase_bits(samples: impl IntoIterator<Item = (f64, bool)>, dt: f64) -> Vec<(bool, u64)> {
    phases(samples, dt).iter().map(|p| (p.sliding, p.duration.to_bits())).collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// The replayed history gives the phases of the full history bit for bit, the same
    /// contact time bit for bit, and the same regime for several merge fractions: the old
    /// tracker's `classify(forces, dt, count(f > 0) × dt, fraction)`.
    #[test]
    fn run_length_history_classifies_as_the_full_history(
        forces in history(),
        dt in prop_oneof![Just(0.1), 1.0e-7f64..1.0],
    ) {
        let mut h = ForceHistory::new();
        for &(f, s) in &forces {
            h.push(f, s);
        }
        prop_assert_eq!(phase_bits(h.samples(), dt), phase_bits(forces.iter().copied(), dt));
        let contact_time = forces.iter().filter(|(f, _)| *f > 0.0).count() as f64 * dt;
        prop_assert_eq!(h.contact_time(dt).to_bits(), contact_time.to_bits());
        for fraction in [0.0, 0.01, 0.05, 0.3, 1.0] {
            prop_assert_eq!(
                h.classify(dt, fraction),
                classify(forces.iter().copied(), dt, contact_time, fraction),
                "fraction {}", fraction
            );
        }
        // One entry per run of equal flags among the steps the classifier counts.
        let counted: Vec<bool> = forces.iter().filter(|(f, _)| !matches!(f.partial_cmp(&0.0), Some(Ordering::Less | Ordering::Equal))).map(|&(_, s)| s).collect();
        let changes = counted.windows(2).filter(|w| w[0] != w[1]).count();
        prop_assert_eq!(h.entries(), if counted.is_empty() { 0 } else { changes + 1 });
        prop_assert_eq!(h.runs().map(|(_, n)| n).sum::<u64>(), counted.len() as u64);
    }
}

#[test]
fn history_steps_from_contact_times() {
    assert_eq!(max_history_steps_for(10.0, 1.0, 0.02), Some(500));
    assert_eq!(max_history_steps_for(10.0, 1.0, 0.03), Some(334));
    assert_eq!(max_history_steps_for(1e20, 1.0, 1.0), Some(u64::MAX));
    assert_eq!(max_history_steps_for(1e300, 1.0, 1e-300), None);
    assert_eq!(max_history_steps_for(f64::NAN, 1.0, 0.1), None);
    assert_eq!(max_history_steps_for(10.0, 1.0, 0.0), None);
    assert_eq!(max_history_steps_for(-1.0, 1.0, 0.1), None);
}

#[test]
fn memory_bound_grows_with_contacts_and_not_without_a_cap_on_steps() {
    let mut c = TrackerConfig::new(KAPPA, MU, 0.5, vec![Wall::Base, Wall::Lid], 1e-3);
    c.max_history_steps = 500;
    let small = c.memory_bound_bytes(100, 0);
    assert!(small < c.memory_bound_bytes(1000, 0) && c.memory_bound_bytes(1000, 0) < c.memory_bound_bytes(1000, 10));
    // 100 contacts of ≤ 500 entries: the histories are at most 100 × (2 × 500 + 4) × 8 bytes.
    assert!((100 * 1004 * 8..100 * 1004 * 10 + 200_000).contains(&small), "{small}");
    // Unbounded per contact, the cap bounds the histories.
    c.max_history_steps = u64::MAX;
    let capped = c.memory_bound_bytes(100, 0);
    assert!((2 * 8 * c.max_history_runs..2 * 10 * c.max_history_runs + 200_000).contains(&capped), "{capped}");
    assert_eq!(c.memory_bound_bytes(u64::MAX, u64::MAX), u64::MAX);
}

/// A sphere dropped onto the base, resting on it for 2000 contact times, then lifted off:
/// returns the records of the bounces, of the lift-off, the tracker, and the most history
/// entries held at the end of a chunk of 100 steps while it rested (from step 10 000 on).
fn rest_and_lift(
    max_history_steps: u64,
    max_history_runs: u64,
) -> (Vec<TrackedCollision>, Vec<TrackedCollision>, CollisionTracker, u64) {
    let model = lsd(1.0e5, 0.5, KAPPA, MU);
    let dt = model.contact_time(MASS, RADIUS, 1.0) / 50.0;
    let g = Vec3::new(0.0, 0.0, -1.0);
    let walls =
        vec![static_wall("base", 0.0, WallFacing::Up, model), static_wall("lid", 20.0, WallFacing::Down, model)];
    let particles = vec![unit_sphere(5, Vec3::new(2.0, 2.0, RADIUS + 0.01), Vec3::new(0.05, 0.0, 0.0))];
    let mut sim = simulation(particles, PeriodicBox::new(5.0, 5.0), model, walls, g, 0.1, dt);
    let mut config = TrackerConfig::new(KAPPA, MU, 0.5, vec![Wall::Base, Wall::Lid], dt);
    config.max_history_steps = max_history_steps;
    config.max_history_runs = max_history_runs;
    let mut tracker = CollisionTracker::new(config);
    let mut resting_peak = 0;
    for chunk in 0..1000 {
        sim.run_observed(100, &mut tracker).unwrap();
        if chunk >= 100 {
            assert_eq!(tracker.in_progress(), 1, "chunk {chunk}: not resting");
            resting_peak = resting_peak.max(tracker.history_entries());
        }
    }
    let bounces = tracker.take_records();
    sim.particles_mut()[0].velocity = Vec3::new(0.05, 0.0, 0.5);
    for _ in 0..100 {
        sim.run_observed(10, &mut tracker).unwrap();
        if !tracker.records().is_empty() {
            break;
        }
    }
    let lift = tracker.take_records();
    (bounces, lift, tracker, resting_peak)
}

/// The resting contact holds no history once it has been in contact for `max_history_steps`
/// (10 contact times), and ends `enduring` when it is lifted off, with its record measured as
/// any other; without the bound it holds its history to the end and is classified.
#[test]
fn a_resting_contact_holds_no_history_and_ends_enduring() {
    let model = lsd(1.0e5, 0.5, KAPPA, MU);
    let t_c = model.contact_time(MASS, RADIUS, 1.0);
    let bound = max_history_steps_for(10.0, t_c, t_c / 50.0).unwrap();
    assert_eq!(bound, 500);
    let (bounces, lift, tracker, resting_peak) = rest_and_lift(bound, u64::MAX);
    // The bounces before it came to rest were classified as ever.
    assert!(!bounces.is_empty());
    assert!(bounces.iter().all(|r| r.history == HistoryOutcome::Classified && r.regime.is_some()));
    assert_eq!(resting_peak, 0, "history entries held while resting");
    let [r] = lift.as_slice() else { panic!("{} records after the lift-off", lift.len()) };
    assert_eq!((r.record.i, r.record.j), (Body::Wall(Wall::Base), Body::Particle(5)));
    assert_eq!(r.history, HistoryOutcome::Enduring);
    assert_eq!((r.regime, r.regime_name()), (None, "enduring"));
    // It came to rest before step 10 000 and stayed in contact until the lift-off.
    assert!(r.record.step_begin < 10_000 && r.contact_steps > 90_000, "{} steps", r.contact_steps);
    assert!(r.record.quantities.v_s.is_finite() && r.record.normal_post.z > 0.99);
    assert!(r.record.post.1.velocity.z > 0.4, "{}", r.record.post.1.velocity);
    assert_eq!((tracker.history_entries(), tracker.in_progress(), tracker.histories_dropped()), (0, 0, 0));

    // Unbounded, the same contact is classified from its whole history.
    let (free_bounces, free_lift, _, free_peak) = rest_and_lift(u64::MAX, u64::MAX);
    assert_eq!(free_bounces, bounces);
    assert!(free_peak >= 1, "{free_peak}");
    let [f] = free_lift.as_slice() else { panic!("{} records", free_lift.len()) };
    assert_eq!(f.record, r.record);
    assert_eq!(f.history, HistoryOutcome::Classified);
    assert_ne!(f.regime_name(), "enduring");

    // With no room for any history, every contact is dropped at the cap and counted; the
    // resting one still ends enduring.
    let (capped_bounces, capped_lift, capped, _) = rest_and_lift(bound, 0);
    assert!(
        capped_bounces.iter().all(|r| r.history == HistoryOutcome::CapReached && r.regime_name() == "unclassified")
    );
    assert_eq!(capped.histories_dropped(), bounces.len() as u64 + 1);
    assert_eq!(capped_lift[0].regime_name(), "enduring");
    assert_eq!(capped_lift[0].record, r.record);
}

/// Two oblique impacts on the base at once, each with several stick and slip runs: with room
/// for all but one entry of both histories, one is dropped at the cap (`unclassified`, counted) and the other
/// gets the regime it gets without the cap.
#[test]
fn the_cap_on_history_entries_drops_a_history_and_counts_it() {
    let model = lsd(1.0e8, 0.95, KAPPA, MU);
    let t_c = model.contact_time(MASS, RADIUS, 1.0);
    let dt = t_c / 200.0;
    // ψ₁ = 2: stick, slip, stick, slip (intermediate), and ψ₁ = 1.5.
    let build = || {
        let v = |psi1: f64| Vec3::new(psi1 * MU * 0.01 / KAPPA, 0.0, -0.01);
        let gap = 0.5 * 0.01 * dt;
        let particles = vec![
            unit_sphere(1, Vec3::new(1.0, 1.0, RADIUS + gap), v(2.0)),
            unit_sphere(2, Vec3::new(3.0, 3.0, RADIUS + gap), v(1.5)),
        ];
        let walls =
            vec![static_wall("base", 0.0, WallFacing::Up, model), static_wall("lid", 20.0, WallFacing::Down, model)];
        simulation(particles, PeriodicBox::new(5.0, 5.0), model, walls, Vec3::zeros(), 0.1, dt)
    };
    let run = |cap: u64| {
        let mut sim = build();
        let mut config = TrackerConfig::new(KAPPA, MU, 0.95, vec![Wall::Base, Wall::Lid], dt);
        config.max_history_runs = cap;
        let mut tracker = CollisionTracker::new(config);
        let mut peak = 0;
        for _ in 0..1000 {
            sim.run_observed(1, &mut tracker).unwrap();
            peak = peak.max(tracker.history_entries());
        }
        let mut records = tracker.take_records();
        records.sort_by_key(|r| match r.record.j {
            Body::Particle(id) => id,
            Body::Wall(_) => u64::MAX,
        });
        (records, peak, tracker.histories_dropped())
    };
    let (free, free_peak, free_dropped) = run(u64::MAX);
    assert_eq!(free.len(), 2);
    assert!(free.iter().all(|r| r.history == HistoryOutcome::Classified), "{free:?}");
    let runs_needed = free_peak;
    assert!(runs_needed >= 4 && free_dropped == 0, "{runs_needed} entries");
    // One entry short of both histories: the first contact to need an entry beyond the cap
    // drops its history; the other then has room for all of its own.
    let cap = runs_needed - 1;
    let (capped, peak, dropped) = run(cap);
    assert!(peak <= cap, "{peak} entries held, cap {cap}");
    assert_eq!(dropped, 1);
    let unclassified: Vec<_> = capped.iter().filter(|r| r.history == HistoryOutcome::CapReached).collect();
    assert_eq!(unclassified.len(), 1);
    assert_eq!((unclassified[0].regime, unclassified[0].regime_name()), (None, "unclassified"));
    for (c, f) in capped.iter().zip(&free) {
        // The records are the same but for the history.
        assert_eq!(c.record, f.record);
        if c.history == HistoryOutcome::Classified {
            assert_eq!(c.regime, f.regime);
            assert_eq!(c.regime_name(), f.regime.unwrap().name());
        }
    }
    // Deterministic: the same events drop the same history.
    let (again, _, _) = run(cap);
    assert_eq!(again, capped);
}
