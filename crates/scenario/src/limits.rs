//! Resources a scenario plans to use, estimated from the scenario alone before anything is
//! built or allocated, and checked against its `[limits]` ([`crate::scenario::Limits`]).
//!
//! [`estimate`] adds up, in bytes, what a run holds at its peak: the particle records and the
//! engine's per-particle bookkeeping, the neighbour grid's columns (one counter per column of
//! the periodic plane, so it grows with the box: a 1e6 d × 1e6 d box needs 3.3 TB), the pair
//! list with its contact histories, the in-run collision tracker's force histories, the
//! in-situ profile accumulators, the energy series of a stage run until steady, the text of a
//! snapshot, the copies a checkpoint makes, and the program itself. Each term is an upper
//! estimate (see its constant), meant to refuse a run that cannot fit before it starts rather
//! than to predict the resident memory. Measured peaks (`/usr/bin/time -v`): 17 MB of 23 MB
//! estimated for the resting bed of 100 spheres, 56 MB of 130 MB for two cycles of the default
//! preset, 652 MB of 3.96 GB for 102 400 spheres with collision tracking, 27 MB of 1.20 GB for a
//! shortened paper preset (whose estimate is mostly the tracker's cap of
//! [`dem_analysis::tracker::DEFAULT_MAX_HISTORY_RUNS`] history entries, which a fluidised bed
//! never nears).
//! [`check`] refuses a scenario whose estimate exceeds `limits.memory_gb` or whose stages plan
//! more than `limits.total_steps` steps, naming the estimate, its largest term and the keys that
//! change them. [`crate::validate::validate`] calls both, so every command that validates a
//! scenario (`run`, `run --resume`, `study`, `analyze`, `bench`) refuses it in well under a
//! second.

use crate::build::{base_period, planned_stage_steps};
use crate::scenario::{Scenario, ScenarioError};
use crate::validate::{max_diameter, number};
use dem_analysis::posthoc::Wall;
use dem_analysis::tracker::{
    DEFAULT_HISTORY_CONTACT_TIMES, DEFAULT_MAX_HISTORY_RUNS, TrackerConfig, max_history_steps_for,
};
use std::fmt;
use std::mem::size_of;

/// Default `limits.memory_gb`: what a laptop can give a run (GB, 1e9 bytes).
pub const DEFAULT_MEMORY_GB: f64 = 8.0;

/// Default `limits.total_steps`: 1e10 steps, about 16 hours for a bed of 400 particles on one
/// core, and over 800 times what the paper preset plans (1.2e7).
pub const DEFAULT_TOTAL_STEPS: f64 = 1e10;

/// Largest `limits.memory_gb` that can be asked for (GB).
pub const MAX_MEMORY_GB: f64 = 1e9;

/// Largest `limits.total_steps` that can be asked for.
pub const MAX_TOTAL_STEPS: f64 = 1e15;

/// Engine bookkeeping per particle beyond its record and its wall histories (bytes): the
/// reference position of the last neighbour build (24), the compact copy in cell order (48),
/// its column, cell-order index and pair-start entries (12), its id (8), the re-ordering
/// permutation (8) and three flag bytes, rounded up.
pub const BOOKKEEPING_BYTES_PER_PARTICLE: f64 = 104.0;

/// Bytes per column of the neighbour grid: one `u32` start index.
pub const BYTES_PER_COLUMN: f64 = 4.0;

/// Steps of a run's chunk between two drains of the tracker's completed records (at most 1000,
/// as `dem run` steps).
const CHUNK_STEPS: f64 = 1000.0;

/// Contact times between two collisions a particle completes, at the least, for the records the
/// collision tracker holds until a chunk drains them: one per particle and this many contact
/// times (the default preset's strongly fluidised bed completes 0.8 per particle and 100
/// contact times, 2.4 times fewer).
pub const RECORD_CONTACT_TIMES: f64 = 50.0;

/// Bytes of one profile bin of one phase in the in-situ accumulator: the sums of the block in
/// progress and of the last complete one (2 × 304) and the block statistics (264).
pub const PROFILE_BYTES_PER_BIN_PHASE: f64 = 872.0;

/// Bytes of one profile bin beyond its phases: the statistics of all phases together (264),
/// the scratch sums (304), and the bin's row of `profiles.csv` with its record (about 1400).
pub const PROFILE_BYTES_PER_BIN: f64 = 1968.0;

/// Bytes of one energy row of a stage run until steady: its `ke_trans` (8), plus the row of
/// `energy.csv` read back when the stage is resumed part-way (about 170).
pub const BYTES_PER_SERIES_ROW: f64 = 178.0;

/// Bytes of one particle's line in a snapshot's text (`dumps/`), an upper bound.
pub const DUMP_BYTES_PER_PARTICLE: f64 = 256.0;

/// Copies a checkpoint makes of the state it saves: the state taken from the engine (with the
/// tracker and the sampler), its encoding, and the file's image.
pub const CHECKPOINT_COPIES: f64 = 3.0;

/// Copies of the tracker's bound a checkpoint makes: its clone (up to the bound) and two
/// encodings (each at most half the bound, which counts its maps' nodes a fifth full and a
/// quarter for the allocator's rounding).
pub const TRACKER_CHECKPOINT_COPIES: f64 = 2.0;

/// The program itself: code, thread stacks, allocator arenas (bytes).
pub const PROGRAM_BYTES: f64 = 16e6;

/// Densest packing fraction of equal spheres, for the bounds on neighbours.
const DENSEST_PACKING: f64 = 0.74;

/// What a scenario plans to use: the terms of its peak memory in bytes (floats: an absurd
/// scenario's estimate is a number to report, possibly infinite, not a saturated integer), and
/// its steps.
#[derive(Clone, Debug, PartialEq)]
pub struct ResourceEstimate {
    /// Particles.
    pub particles: usize,
    /// Particle records (twice: the records and their re-ordering copy), the wall histories and
    /// the engine's per-particle bookkeeping (bytes).
    pub particle_bytes: f64,
    /// Columns of the neighbour grid: `floor(lx/c) × floor(ly/c)` for the cutoff
    /// `c` = largest diameter + skin.
    pub cell_columns: f64,
    /// The neighbour grid's column starts (bytes).
    pub cell_grid_bytes: f64,
    /// Pairs listed per particle, a bound: half the neighbours a dense packing puts within the
    /// cutoff.
    pub pairs_per_particle: f64,
    /// The pair list, its contact histories, the histories carried over a rebuild and the
    /// search's scratch (bytes).
    pub pair_list_bytes: f64,
    /// Contacts in progress at once, a bound: those a dense packing has per particle, plus one
    /// wall contact each (0 without collision tracking).
    pub tracked_contacts: f64,
    /// Steps of force history a contact in progress keeps at most
    /// ([`dem_analysis::tracker::DEFAULT_HISTORY_CONTACT_TIMES`] contact times at the finest time
    /// step of the tracked stages, at most that stage's length; 0 without force histories).
    /// All contacts together hold at most [`dem_analysis::tracker::DEFAULT_MAX_HISTORY_RUNS`]
    /// entries.
    pub history_steps_per_contact: f64,
    /// The collision tracker: contacts in progress with their force histories, and the
    /// completed records of a chunk ([`dem_analysis::tracker::TrackerConfig::memory_bound_bytes`];
    /// bytes).
    pub tracker_bytes: f64,
    /// The part of `tracker_bytes` a checkpoint saves: the contacts in progress (bytes).
    pub tracker_state_bytes: f64,
    /// Profile bins of the in-situ sampler (`analysis.profile_height / analysis.bin_width`;
    /// 0 without sampling).
    pub profile_bins: f64,
    /// The in-situ sampler's accumulators and outputs (bytes).
    pub profile_bytes: f64,
    /// The part of `profile_bytes` a checkpoint saves (bytes).
    pub profile_state_bytes: f64,
    /// Energy rows of the longest stage run until steady (0 if none).
    pub series_rows: f64,
    /// The energy series of a stage run until steady (bytes).
    pub series_bytes: f64,
    /// The text of one snapshot (bytes; 0 if none is written).
    pub dump_bytes: f64,
    /// The copies of a checkpoint (bytes).
    pub checkpoint_bytes: f64,
    /// The program itself (bytes).
    pub program_bytes: f64,
    /// Steps each stage plans at most (`None`: no contact time, which the build then reports).
    pub stage_steps: Option<Vec<f64>>,
}

impl ResourceEstimate {
    /// The named terms of the memory estimate (bytes), in a fixed order.
    pub fn terms(&self) -> [(&'static str, f64); 9] {
        [
            ("particles", self.particle_bytes),
            ("cell grid", self.cell_grid_bytes),
            ("pair list", self.pair_list_bytes),
            ("force histories", self.tracker_bytes),
            ("profiles", self.profile_bytes),
            ("steady-state series", self.series_bytes),
            ("snapshot text", self.dump_bytes),
            ("checkpoint copies", self.checkpoint_bytes),
            ("program", self.program_bytes),
        ]
    }

    /// Peak memory the run plans (bytes): the sum of the terms.
    pub fn total_bytes(&self) -> f64 {
        self.terms().iter().map(|(_, b)| b).sum()
    }

    /// The largest term.
    pub fn largest(&self) -> (&'static str, f64) {
        self.terms().into_iter().fold(("particles", f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a })
    }

    /// Steps all stages plan together (`None` without a contact time).
    pub fn planned_steps(&self) -> Option<f64> {
        self.stage_steps.as_ref().map(|s| s.iter().sum())
    }
}

impl fmt::Display for ResourceEstimate {
    /// One line: `memory ~ 61 MB (particles 755 kB, ...), 998000 steps`; terms of zero left out.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let parts: Vec<String> =
            self.terms().iter().filter(|(_, b)| *b > 0.0).map(|(name, b)| format!("{name} {}", bytes(*b))).collect();
        write!(f, "memory ~ {} ({})", bytes(self.total_bytes()), parts.join(", "))?;
        if let Some(steps) = self.planned_steps() {
            write!(f, ", {} steps", count(steps))?;
        }
        Ok(())
    }
}

/// `b` bytes in decimal units for messages: `3.3 TB`, `512 B`; `an unbounded amount` if not
/// finite.
pub fn bytes(b: f64) -> String {
    if !b.is_finite() {
        return "an unbounded amount".into();
    }
    const UNITS: [&str; 7] = ["B", "kB", "MB", "GB", "TB", "PB", "EB"];
    let mut value = b;
    let mut unit = 0;
    while value >= 1000.0 && unit + 1 < UNITS.len() {
        value /= 1000.0;
        unit += 1;
    }
    if value >= 1000.0 {
        format!("{b:.2e} B")
    } else if unit == 0 || value >= 100.0 {
        format!("{value:.0} {}", UNITS[unit])
    } else if value >= 10.0 {
        format!("{value:.1} {}", UNITS[unit])
    } else {
        format!("{value:.2} {}", UNITS[unit])
    }
}

/// A count for messages: exact below 1e15, else in e-notation.
fn count(n: f64) -> String {
    if n.is_finite() && n < 1e15 { format!("{n:.0}") } else { format!("{n:.4e}") }
}

/// Neighbours within `cutoff` (length) of a particle in a dense packing of spheres of diameter
/// `d`: the 12 of a close packing at contact, then the densest packing's centres (a density of
/// 0.74 × 6/(π d³)) in the shell out to the cutoff. Exact for a face-centred cubic packing out to
/// 1.1 d (12 + 1.96) and within 2 % of its count out to 2 d.
fn dense_neighbours(cutoff: f64, d: f64) -> f64 {
    12.0 + DENSEST_PACKING * 8.0 * ((cutoff / d).powi(3) - 1.0).max(0.0)
}

/// The resources `s` (resolved and validated up to its limits, of a built-in contact law)
/// plans to use. Allocates nothing that grows with the scenario.
pub fn estimate(s: &Scenario) -> ResourceEstimate {
    estimate_with(&crate::registry::Registry::builtin(), s)
}

/// [`estimate`] for a scenario whose contact law is one of `registry`'s.
pub fn estimate_with(registry: &crate::registry::Registry, s: &Scenario) -> ResourceEstimate {
    estimate_at(s, registry.contact_time(s, "").ok())
}

/// [`estimate`] with the contact time `contact_time` (τ; `None`: unknown, and the planned
/// steps with it).
pub fn estimate_at(s: &Scenario, contact_time: Option<f64>) -> ResourceEstimate {
    let n = s.particles.count as f64;
    let d = s.particles.diameter;
    let d_max = max_diameter(s);
    let skin = s.neighbour.skin;
    let record = size_of::<dem_core::Particle>() as f64;
    let history = size_of::<dem_contact::tangential::TangentialSpring>() as f64;
    let pair = size_of::<dem_core::Pair>() as f64;
    let walls = 2.0;

    let particle_bytes = n * (2.0 * record + walls * history + BOOKKEEPING_BYTES_PER_PARTICLE);

    let cutoff = d_max + skin;
    let columns_along = |side: f64| (side / cutoff).floor().max(1.0);
    let cell_columns = columns_along(s.domain.lx) * columns_along(s.domain.ly);
    let cell_grid_bytes = BYTES_PER_COLUMN * (cell_columns + 1.0);

    // Each listed pair: its entry and history, the history carried over by id at a rebuild
    // ((id, id), history) and the search's scratch entry.
    let pairs_per_particle = 0.5 * dense_neighbours(cutoff, d);
    let pair_list_bytes = n * pairs_per_particle * (2.0 * pair + 16.0 + 2.0 * history);

    let period = base_period(s);
    let stage_steps: Option<Vec<f64>> = contact_time
        .map(|t_c| s.stages.iter().map(|st| planned_stage_steps(st, period, t_c / st.dt_over_tc)).collect());

    let a = &s.analysis;
    let last = s.stages.len().saturating_sub(1);
    let tracked =
        |k: usize, name: &str| if a.stages.is_empty() { k == last } else { a.stages.iter().any(|t| t == name) };
    let (tracked_contacts, history_steps_per_contact, tracker_bytes, tracker_state_bytes) = if a.collisions {
        let contacts = (n * (0.5 * dense_neighbours(d_max, d) + 1.0)).ceil();
        let tracked_stages: Vec<usize> = (0..s.stages.len()).filter(|&k| tracked(k, &s.stages[k].name)).collect();
        // As the run bounds each contact's history: ten contact times at the stage's step.
        let history_steps = |k: usize| {
            let st = &s.stages[k];
            let bound = match contact_time {
                Some(t_c) => max_history_steps_for(DEFAULT_HISTORY_CONTACT_TIMES, t_c, t_c / st.dt_over_tc)
                    .map_or(f64::INFINITY, |n| n as f64),
                None => (DEFAULT_HISTORY_CONTACT_TIMES * st.dt_over_tc).ceil(),
            };
            stage_steps.as_ref().map_or(bound, |steps| bound.min(steps[k]))
        };
        let steps =
            if a.force_history { tracked_stages.iter().map(|&k| history_steps(k)).fold(0.0, f64::max) } else { 0.0 };
        // Records completed in a chunk, before it drains them: one per particle and
        // RECORD_CONTACT_TIMES contact times.
        let finest = tracked_stages.iter().map(|&k| s.stages[k].dt_over_tc).fold(f64::INFINITY, f64::min);
        let records = n * (CHUNK_STEPS / (RECORD_CONTACT_TIMES * finest)).ceil().max(1.0);
        let mut config = TrackerConfig::new(0.5, 0.5, 1.0, vec![Wall::Base, Wall::Lid], 1.0);
        config.force_history = a.force_history;
        config.max_history_steps = steps as u64;
        let bytes = config.memory_bound_bytes(contacts as u64, records as u64) as f64;
        let state = config.memory_bound_bytes(contacts as u64, 0) as f64;
        (contacts, steps, bytes, state)
    } else {
        (0.0, 0.0, 0.0, 0.0)
    };

    let (profile_bins, profile_state) = if a.sample_every > 0 {
        let bins = (a.profile_height / a.bin_width).ceil();
        let phases = a.phase_bins.max(1) as f64;
        (bins, bins * (phases * PROFILE_BYTES_PER_BIN_PHASE + 568.0))
    } else {
        (0.0, 0.0)
    };
    let profile_bytes = profile_state + profile_bins * (PROFILE_BYTES_PER_BIN - 568.0);

    let series_rows = match &stage_steps {
        Some(steps) => s
            .stages
            .iter()
            .zip(steps)
            .filter(|(st, _)| st.until_steady)
            .map(|(st, &planned)| {
                let every = st.energy_every.unwrap_or(s.output.energy_every).max(1) as f64;
                (planned / every).floor()
            })
            .fold(0.0, f64::max),
        None => 0.0,
    };
    let series_bytes = series_rows * BYTES_PER_SERIES_ROW;

    let dumps = s.output.dump_final
        || s.output.dump_every > 0
        || s.stages.iter().any(|st| st.dump_every.is_some_and(|every| every > 0));
    let dump_bytes = if dumps { n * DUMP_BYTES_PER_PARTICLE } else { 0.0 };

    let snapshot = n * (record + 24.0 + walls * history) + n * pairs_per_particle * (pair + history);
    // A checkpoint is written after the chunk's records were drained: the tracker without them,
    // whose bound holds its maps' slack, which the clone keeps and the encoding does not.
    let checkpoint_bytes =
        CHECKPOINT_COPIES * (snapshot + profile_state) + TRACKER_CHECKPOINT_COPIES * tracker_state_bytes;

    ResourceEstimate {
        particles: s.particles.count,
        particle_bytes,
        cell_columns,
        cell_grid_bytes,
        pairs_per_particle,
        pair_list_bytes,
        tracked_contacts,
        history_steps_per_contact,
        tracker_bytes,
        tracker_state_bytes,
        profile_bins,
        profile_bytes,
        profile_state_bytes: profile_state,
        series_rows,
        series_bytes,
        dump_bytes,
        checkpoint_bytes,
        program_bytes: PROGRAM_BYTES,
        stage_steps,
    }
}

/// What a term of the estimate is made of, and the keys that shrink it.
fn explain(s: &Scenario, e: &ResourceEstimate, term: &str) -> String {
    let n = e.particles;
    match term {
        "cell grid" => format!(
            "the neighbour grid of a {} d x {} d box has {} columns of (largest diameter + skin) = {} d, {} bytes each; shrink box.lx and box.ly",
            number(s.domain.lx),
            number(s.domain.ly),
            count(e.cell_columns),
            number(max_diameter(s) + s.neighbour.skin),
            BYTES_PER_COLUMN
        ),
        "particles" => format!(
            "{n} particle records with the engine's bookkeeping, {} each; lower particles.count",
            bytes(e.particle_bytes / n as f64)
        ),
        "pair list" => format!(
            "{n} particles x up to {:.1} listed pairs each (neighbour.skin = {} d); lower particles.count or neighbour.skin",
            e.pairs_per_particle, s.neighbour.skin
        ),
        "force histories" => format!(
            "up to {} contacts in progress, each keeping up to {} steps of force history ({DEFAULT_HISTORY_CONTACT_TIMES} contact times at the finest tracked time step), at most {DEFAULT_MAX_HISTORY_RUNS} entries in all; set analysis.force_history = false, track fewer stages (analysis.stages) or lower particles.count",
            count(e.tracked_contacts),
            count(e.history_steps_per_contact),
        ),
        "profiles" => format!(
            "{} profile bins (analysis.profile_height / analysis.bin_width) x {} phase bins; raise analysis.bin_width or lower analysis.profile_height or analysis.phase_bins",
            count(e.profile_bins),
            s.analysis.phase_bins
        ),
        "steady-state series" => format!(
            "{} energy rows of a stage run until steady (its max_steps / energy_every) x {} bytes; raise the stage's energy_every or lower its max_steps",
            count(e.series_rows),
            BYTES_PER_SERIES_ROW
        ),
        "snapshot text" => format!("a snapshot of {n} particles; lower particles.count"),
        "checkpoint copies" => {
            let state = (e.checkpoint_bytes - TRACKER_CHECKPOINT_COPIES * e.tracker_state_bytes) / CHECKPOINT_COPIES
                - e.profile_state_bytes;
            let parts = [
                ("particles and pairs", state),
                ("force histories", e.tracker_state_bytes),
                ("profiles", e.profile_state_bytes),
            ];
            let (name, largest) = parts.into_iter().fold(parts[0], |a, b| if b.1 > a.1 { b } else { a });
            let (_, advice) = explain(s, e, if name == "particles and pairs" { "pair list" } else { name })
                .rsplit_once("; ")
                .map(|(a, b)| (a.to_string(), b.to_string()))
                .unwrap_or_default();
            format!(
                "the copies of the state a checkpoint saves, mostly its {name} ({} a copy); {advice}",
                bytes(largest)
            )
        }
        _ => "the program itself".into(),
    }
}

/// Whether `value` is at most `limit` (false for NaN).
fn within(value: f64, limit: f64) -> bool {
    matches!(value.partial_cmp(&limit), Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal))
}

/// Refuses `s` if the estimate `e` ([`estimate`]) exceeds `limits.memory_gb`, or its stages plan
/// more than `limits.total_steps` steps. `source` names the file or preset.
pub fn check(s: &Scenario, e: &ResourceEstimate, source: &str) -> Result<(), ScenarioError> {
    let over = |message: String| Err(ScenarioError::OverLimit { source_name: source.into(), message });
    let limits = &s.limits;
    if let (Some(stage_steps), Some(total)) = (&e.stage_steps, e.planned_steps())
        && !within(total, limits.total_steps)
    {
        // The first of the longest stages (max_by keeps the last of equals).
        let (k, &longest) =
            stage_steps.iter().enumerate().rev().max_by(|a, b| a.1.total_cmp(b.1)).unwrap_or((0, &f64::INFINITY));
        let st = &s.stages[k];
        let length = match (st.steps, st.cycles) {
            (Some(n), _) if st.until_steady => format!("until steady, at least {n} steps"),
            (Some(n), _) => format!("{n} steps"),
            (None, Some(c)) => format!(
                "{} cycles of the base's period {} tau at dt = t_c/{}{}",
                number(c),
                number(base_period(s)),
                number(st.dt_over_tc),
                if st.until_steady { ", until steady" } else { "" }
            ),
            (None, None) => String::new(),
        };
        return over(format!(
            "the stages plan {} steps in all, above limits.total_steps = {:e}: stage {k} ('{}') plans {} ({length}); shorten the stages or raise limits.total_steps",
            count(total),
            limits.total_steps,
            st.name,
            count(longest)
        ));
    }
    let total = e.total_bytes();
    let limit = limits.memory_gb * 1e9;
    if !within(total, limit) {
        let (term, largest) = e.largest();
        return over(format!(
            "the run needs about {} of memory, above limits.memory_gb = {} (GB); the largest part, {}, is the {term}: {}; or raise limits.memory_gb",
            bytes(total),
            number(limits.memory_gb),
            bytes(largest),
            explain(s, e, term)
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{DEFAULT_PRESET, PAPER_PRESET, parse_scenario};

    fn scenario(text: &str, sets: &[&str]) -> Scenario {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let mut s = parse_scenario(text, "test", &sets).unwrap();
        s.resolve();
        s
    }

    #[test]
    fn byte_counts_read_well() {
        assert_eq!(bytes(512.0), "512 B");
        assert_eq!(bytes(3.3e12), "3.30 TB");
        assert_eq!(bytes(33.06e9), "33.1 GB");
        assert_eq!(bytes(f64::INFINITY), "an unbounded amount");
        assert_eq!(bytes(2e30), "2.00e30 B");
    }

    /// The grid of the boxes: (1e6/1.1)² × 4 bytes = 3.3 TB, (1e5/1.1)² × 4 = 33 GB.
    #[test]
    fn cell_grid_of_large_boxes() {
        let e = estimate(&scenario(DEFAULT_PRESET, &["box.lx=1e6", "box.ly=1e6"]));
        assert_eq!(e.cell_columns, (1e6f64 / 1.1).floor().powi(2));
        assert!((e.cell_grid_bytes / 3.306e12 - 1.0).abs() < 1e-3, "{}", e.cell_grid_bytes);
        assert_eq!(e.largest().0, "cell grid");
        let e = estimate(&scenario(DEFAULT_PRESET, &["box.lx=1e5", "box.ly=1e5"]));
        assert!((e.cell_grid_bytes / 33.06e9 - 1.0).abs() < 1e-3, "{}", e.cell_grid_bytes);
    }

    /// The presets' estimates fit the default limits, and their planned steps are those the
    /// engine builds.
    #[test]
    fn presets_fit_and_steps_match_the_build() {
        for text in [DEFAULT_PRESET, PAPER_PRESET] {
            let s = scenario(text, &[]);
            let e = estimate(&s);
            check(&s, &e, "test").unwrap();
            let built = crate::build::build_lsd(&s, "test").unwrap();
            let steps: f64 = built.stages.iter().map(|st| st.max_steps as f64).sum();
            assert_eq!(e.planned_steps(), Some(steps));
        }
    }

    /// A force-history bound per contact: ten contact times of steps, at most the stage; the
    /// tracker's cap on the entries of all contacts bounds the term.
    #[test]
    fn force_histories_are_bounded_by_contact_times_the_stage_and_the_cap() {
        let s = scenario(DEFAULT_PRESET, &[]);
        assert_eq!(estimate(&s).history_steps_per_contact, 100.0);
        let s = scenario(DEFAULT_PRESET, &["stages.0={name=\"a\",dt_over_tc=1e6,steps=50}"]);
        assert_eq!(estimate(&s).history_steps_per_contact, 50.0);
        let s = scenario(DEFAULT_PRESET, &["analysis.force_history=false"]);
        assert_eq!(estimate(&s).history_steps_per_contact, 0.0);
        let capped = scenario(DEFAULT_PRESET, &["stages.0={name=\"a\",dt_over_tc=1e5,steps=1000000}"]);
        let e = estimate(&capped);
        let entries = DEFAULT_MAX_HISTORY_RUNS as f64 * 8.0;
        assert!(e.tracked_contacts * e.history_steps_per_contact * 8.0 > 10.0 * entries, "{e:?}");
        assert!(e.tracker_bytes < 4.0 * entries, "{e:?}");
    }

    #[test]
    fn limits_refuse_with_the_key_that_raises_them() {
        let s = scenario(DEFAULT_PRESET, &["limits.memory_gb=0.001"]);
        let msg = check(&s, &estimate(&s), "test").unwrap_err().to_string();
        assert!(msg.contains("above limits.memory_gb = 0.001 (GB)") && msg.contains("raise limits.memory_gb"), "{msg}");
        let s = scenario(DEFAULT_PRESET, &["limits.total_steps=1000"]);
        let msg = check(&s, &estimate(&s), "test").unwrap_err().to_string();
        assert!(msg.contains("above limits.total_steps = 1e3") && msg.contains("stage 0 ('fluidise')"), "{msg}");
    }
}
