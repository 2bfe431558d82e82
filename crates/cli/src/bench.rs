//! `dem bench`: throughput of the paper's vibrated bed, measured the way the project measures
//! LAMMPS (the benchmark deck of BENCHMARKS.md): the `paper` scenario (κ = 3/4, μ = 0.5,
//! Δt = t_c/10; four lattice layers 1.5 d apart from z = 0.75 with Gaussian velocities of unit
//! spread) with `N` particles in a square box of side `40 √(N/6400)` d (so the bed keeps the
//! paper's depth), a spin-up, then a timed run. Reports particle-steps per second
//! = N × steps / wall seconds of the timed stepping loop.
//!
//! `dem bench --model walton --gas` ([`run_gas_bench`]) times the event-driven engine
//! (`dem_event`) on the elastic hard-sphere gas instead: collisions per second.

use crate::build::build_lsd;
use crate::load_scenario;
use dem_analysis::distributions::VelocityDistributions;
use dem_analysis::insitu::Sampler;
use dem_analysis::posthoc::Wall;
use dem_analysis::profiles::{BaseState, ContactAssignment, ProfileAccumulator, ProfileConfig};
use dem_analysis::tracker::{CollisionTracker, TrackerConfig};
use serde::Serialize;
use std::time::Instant;

/// What to run.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Particles.
    pub n: usize,
    /// Spin-up steps (not timed).
    pub spinup: u64,
    /// Timed steps.
    pub steps: u64,
    /// Worker threads.
    pub threads: usize,
    /// Time step as t_c/N: this N (10 in the LAMMPS protocol).
    pub dt_over_tc: f64,
    /// Time step of the spin-up as t_c/N.
    pub spinup_dt_over_tc: f64,
    /// Run the timed steps with the in-run analysis of `dem run`: collision tracking with
    /// force histories, and profile and distribution samples every this many steps (0: no
    /// analysis).
    pub analysis_every: u64,
    /// Verlet skin (d).
    pub skin: f64,
    /// Spatial re-sort interval (neighbour-list builds; 0: never).
    pub sort_every: u64,
    /// After the timed run, this many rounds of `steps` steps on one thread then `steps` on
    /// two, continuing the same bed ([`ThreadComparison`]; 0: none).
    pub compare_threads: u64,
    /// Keep the energy ledger while stepping (`dem run`'s default; off in the LAMMPS
    /// protocol, whose deck books no energies).
    pub energy_ledger: bool,
}

impl Default for BenchOptions {
    fn default() -> Self {
        Self {
            n: 6400,
            spinup: 200_000,
            steps: 50_000,
            threads: 1,
            dt_over_tc: 10.0,
            spinup_dt_over_tc: 10.0,
            analysis_every: 0,
            skin: 0.1,
            sort_every: 20,
            compare_threads: 0,
            energy_ledger: false,
        }
    }
}

/// Two threads against one, interleaved in time on the same bed: each round times `steps`
/// steps on one thread, then the next `steps` on two. On a machine whose speed drifts (a
/// shared host) the ratio within a round is steadier than that of two separate runs.
#[derive(Clone, Debug, Serialize)]
pub struct ThreadComparison {
    /// Rounds run.
    pub rounds: u64,
    /// Steps timed per thread count and round.
    pub steps: u64,
    /// Particle-steps per second on one thread, per round.
    pub one_thread: Vec<f64>,
    /// Particle-steps per second on two threads, per round.
    pub two_threads: Vec<f64>,
    /// `two_threads[k] / one_thread[k]`.
    pub ratios: Vec<f64>,
    /// The median of `ratios`.
    pub median_ratio: f64,
    /// The fastest two-thread round over the fastest one-thread round: on a shared host the
    /// least disturbed round of each (other tenants only ever slow a round down).
    pub best_ratio: f64,
}

/// The result (`dem bench --json`).
#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    /// N × steps / wall_s of the timed run.
    pub particle_steps_per_s: f64,
    /// Simulated time per wall second of the timed run, steps × dt / wall_s (τ/s).
    pub simulated_time_per_wall_s: f64,
    /// Nanoseconds per particle-step of the timed run.
    pub ns_per_particle_step: f64,
    /// Particles.
    pub n: usize,
    /// Timed steps.
    pub steps: u64,
    /// Spin-up steps.
    pub spinup: u64,
    /// Worker threads.
    pub threads: usize,
    /// Wall seconds of the timed run.
    pub wall_s: f64,
    /// Verlet skin (d).
    pub skin: f64,
    /// Spatial re-sort interval (builds).
    pub sort_every: u64,
    /// Wall seconds of the spin-up.
    pub spinup_wall_s: f64,
    /// Neighbour-list builds during the timed run.
    pub neighbour_rebuilds: u64,
    /// Mean particle–particle contacts per step in the timed run (sampled every 100 steps).
    pub mean_contacts: f64,
    /// Mean particle–wall contacts per step (sampled every 100 steps).
    pub mean_wall_contacts: f64,
    /// Mean pair-list entries per particle (sampled every 100 steps).
    pub listed_pairs_per_particle: f64,
    /// Box side (d).
    pub box_side: f64,
    /// Whether the energy ledger was kept (`--ledger`).
    pub energy_ledger: bool,
    /// Time step (τ).
    pub dt: f64,
    /// Time step as t_c/N: this N.
    pub dt_over_tc: f64,
    /// Spin-up time step as t_c/N.
    pub spinup_dt_over_tc: f64,
    /// In-run analysis sampling interval of the timed run (0: none).
    pub analysis_every: u64,
    /// Collisions tracked in the timed run (with in-run analysis).
    pub collisions_tracked: u64,
    /// Resident memory of the process after the run, bytes per particle (Linux; null elsewhere).
    pub rss_bytes_per_particle: Option<f64>,
    /// Version of dem.
    pub dem_version: String,
    /// With `--compare-threads`: the rounds of one thread against two (else absent).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub thread_comparison: Option<ThreadComparison>,
    /// The allocator of the `dem` binary: `"jemalloc, transparent huge pages"` on Linux
    /// (see `crates/cli/src/main.rs`), else `"system"`.
    pub allocator: String,
}

/// Largest `--n`.
pub const MAX_BENCH_PARTICLES: usize = 10_000_000;

/// Side of the bench's square box for `n` particles (d): `40 √(n/6400)`.
pub fn bench_side(n: usize) -> f64 {
    40.0 * (n as f64 / 6400.0).sqrt()
}

/// The smallest `--n` whose box admits the neighbour cutoff (unit diameter + `skin`) with a
/// unique nearest image: side > 2 × (1 + skin).
pub fn smallest_bed(skin: f64) -> usize {
    let min_side = 2.0 * (1.0 + skin);
    let mut n = (6400.0 * (min_side / 40.0).powi(2)).floor() as usize;
    while bench_side(n) <= min_side {
        n += 1;
    }
    n.max(1)
}

/// Steps between samples of the contact counts.
const SAMPLE_EVERY: u64 = 100;

/// Runs the benchmark.
pub fn run_bench(options: &BenchOptions) -> Result<BenchReport, String> {
    if !(1..=2).contains(&options.threads) {
        return Err(format!("--threads = {} is out of range: allowed 1 or 2", options.threads));
    }
    // The bed's particles have unit diameter; the scenario's validation would blame its own keys
    // (box.lx for a small --n), so the options are checked here first.
    let max_skin = crate::validate::MAX_SKIN_DIAMETERS;
    if !(options.skin > 0.0 && options.skin <= max_skin) {
        return Err(format!("--skin = {} is out of range: allowed 0 < skin <= {max_skin} (d)", options.skin));
    }
    if options.sort_every > 1_000_000 {
        return Err(format!(
            "--sort-every = {} is out of range: allowed 0 (never) to 1000000 builds",
            options.sort_every
        ));
    }
    let n_min = smallest_bed(options.skin);
    if options.n < n_min || options.n > MAX_BENCH_PARTICLES {
        return Err(format!(
            "--n = {} is out of range: allowed {n_min} to {MAX_BENCH_PARTICLES} (the box side 40 sqrt(N/6400) d = {} must exceed 2 x (diameter + skin) = {} d)",
            options.n,
            bench_side(options.n),
            2.0 * (1.0 + options.skin)
        ));
    }
    let min = crate::validate::MIN_DT_OVER_TC;
    for (option, value) in [("dt-over-tc", options.dt_over_tc), ("spinup-dt-over-tc", options.spinup_dt_over_tc)] {
        if !(value.is_finite() && value >= min) {
            return Err(format!("--{option} = {value} is out of range: allowed >= {min}"));
        }
    }
    if options.steps == 0 {
        return Err("--steps = 0 is out of range: allowed >= 1".into());
    }
    let (scenario, source) = bench_scenario(options, &[])?;
    let side = bench_side(options.n);
    let mut built = build_lsd(&scenario, &source).map_err(|e| e.to_string())?;
    let spinup_dt = built.stages[0].dt;
    let dt = spinup_dt * options.spinup_dt_over_tc / options.dt_over_tc;
    built.simulation.set_time_step(spinup_dt).map_err(|e| e.to_string())?;
    built.simulation.set_threads(options.threads).map_err(|e| e.to_string())?;
    let sim = &mut built.simulation;

    let start = Instant::now();
    sim.run(options.spinup).map_err(|e| format!("the bed became unstable during the spin-up: {e}"))?;
    let spinup_wall_s = start.elapsed().as_secs_f64();
    if dt != spinup_dt {
        sim.set_time_step(dt).map_err(|e| e.to_string())?;
    }

    let builds_before = sim.neighbours().builds();
    let (mut contacts, mut wall_contacts, mut listed, mut samples) = (0u64, 0u64, 0u64, 0u64);
    let mut wall_s = 0.0;
    let mut done = 0;
    // The in-run analysis of `dem run`, as its [analysis] section sets it up.
    let mut analysis = (options.analysis_every > 0).then(|| {
        let tracker = CollisionTracker::new(TrackerConfig::new(0.75, 0.5, 0.95, vec![Wall::Base, Wall::Lid], dt));
        let u = built.velocity_scale;
        let config = ProfileConfig {
            bin_width: 1.0,
            bin_count: 50,
            area: side * side,
            base_peak_velocity: u,
            gravity: 1.0,
            samples_per_block: 100,
            phase_bins: 1,
            volume_fraction: Default::default(),
            contact_assignment: ContactAssignment::LineSplit,
        };
        let sampler =
            Sampler::new(ProfileAccumulator::new(config), VelocityDistributions::new(u, 5.0, 100), side, side);
        (tracker, sampler)
    });
    let mut collisions_tracked = 0u64;
    let sim = &mut built.simulation;
    while done < options.steps {
        let n = SAMPLE_EVERY.min(options.steps - done);
        let t = Instant::now();
        match &mut analysis {
            None => sim.run(n).map_err(|e| format!("the bed became unstable during the timed run: {e}"))?,
            Some((tracker, sampler)) => {
                let every = options.analysis_every;
                let mut left = n;
                while left > 0 {
                    let step = sim.step_count();
                    let to_sample = every - step % every;
                    if to_sample > left {
                        sim.run_observed(left, tracker).map_err(|e| e.to_string())?;
                        break;
                    }
                    sim.run_observed(to_sample - 1, tracker).map_err(|e| e.to_string())?;
                    sampler.arm();
                    sim.run_observed(1, &mut (&mut *tracker, &mut *sampler)).map_err(|e| e.to_string())?;
                    let base = sim.wall_state(built.base);
                    sampler.sample(sim.particles(), BaseState { z: base.height, velocity: base.velocity.z }, 0.0);
                    left -= to_sample;
                }
                collisions_tracked += tracker.take_records().len() as u64;
            }
        }
        wall_s += t.elapsed().as_secs_f64();
        done += n;
        let s = sim.statistics();
        contacts += s.pair_contacts as u64;
        wall_contacts += s.wall_contacts as u64;
        listed += sim.neighbours().pairs.len() as u64;
        samples += 1;
    }
    let particle_steps = options.n as f64 * options.steps as f64;
    let neighbour_rebuilds = sim.neighbours().builds() - builds_before;
    let rss_bytes_per_particle = resident_bytes().map(|b| b as f64 / options.n as f64);
    let thread_comparison = (options.compare_threads > 0)
        .then(|| compare_threads(sim, options.compare_threads, options.steps, options.threads))
        .transpose()?;
    Ok(BenchReport {
        particle_steps_per_s: particle_steps / wall_s,
        simulated_time_per_wall_s: options.steps as f64 * dt / wall_s,
        ns_per_particle_step: 1e9 * wall_s / particle_steps,
        n: options.n,
        steps: options.steps,
        spinup: options.spinup,
        threads: options.threads,
        wall_s,
        skin: options.skin,
        sort_every: options.sort_every,
        spinup_wall_s,
        neighbour_rebuilds,
        mean_contacts: contacts as f64 / samples as f64,
        mean_wall_contacts: wall_contacts as f64 / samples as f64,
        listed_pairs_per_particle: listed as f64 / samples as f64 / options.n as f64,
        box_side: side,
        energy_ledger: options.energy_ledger,
        dt,
        dt_over_tc: options.dt_over_tc,
        spinup_dt_over_tc: options.spinup_dt_over_tc,
        analysis_every: options.analysis_every,
        collisions_tracked,
        rss_bytes_per_particle,
        thread_comparison,
        dem_version: env!("CARGO_PKG_VERSION").into(),
        allocator: if cfg!(all(target_os = "linux", not(target_env = "msvc"))) {
            "jemalloc, transparent huge pages".into()
        } else {
            "system".into()
        },
    })
}

/// The bench's bed: the `paper` preset with N particles in a box of side 40 √(N/6400) d, the
/// LAMMPS protocol's start and the spin-up's time step, no in-run analysis; `extra`
/// overrides after these.
fn bench_scenario(
    options: &BenchOptions,
    extra: &[String],
) -> Result<(dem_scenario::scenario::Scenario, String), String> {
    let side = bench_side(options.n);
    let mut overrides: Vec<String> = vec![
        format!("particles.count={}", options.n),
        format!("box.lx={side}"),
        format!("box.ly={side}"),
        "particles.bottom=0.75".into(),
        "particles.layer_spacing=1.5".into(),
        "particles.velocity_spread=1.0".into(),
        "contact.kappa=0.75".into(),
        "contact.mu=0.5".into(),
        format!("stages.0.dt_over_tc={}", options.spinup_dt_over_tc),
        format!("neighbour.skin={}", options.skin),
        format!("neighbour.sort_every={}", options.sort_every),
        // The bench steps the bed itself: none of the run's in-run analysis, dumps or
        // checkpoints that [limits] budgets for, and its bed is bounded by --n.
        "analysis.collisions=false".into(),
        "analysis.sample_every=0".into(),
        format!("limits.memory_gb={:e}", crate::limits::MAX_MEMORY_GB),
        format!("output.energy_ledger={}", options.energy_ledger),
    ];
    overrides.extend_from_slice(extra);
    load_scenario(None, Some("paper"), &overrides).map_err(|e| e.to_string())
}

/// [`ThreadComparison`]: `rounds` rounds of `steps` steps on one thread, then two; leaves the
/// simulation on `threads` threads.
fn compare_threads<M: dem_contact::ContactModel, B: dem_core::Boundary>(
    sim: &mut dem_core::Simulation<M, dem_integrators::VelocityVerlet, B>,
    rounds: u64,
    steps: u64,
    threads: usize,
) -> Result<ThreadComparison, String> {
    let particle_steps = sim.particles().len() as f64 * steps as f64;
    let mut timed = |threads: usize| -> Result<f64, String> {
        sim.set_threads(threads).map_err(|e| e.to_string())?;
        let t = Instant::now();
        sim.run(steps).map_err(|e| format!("the bed became unstable during the thread comparison: {e}"))?;
        Ok(particle_steps / t.elapsed().as_secs_f64())
    };
    let (mut one_thread, mut two_threads) = (Vec::new(), Vec::new());
    for _ in 0..rounds {
        one_thread.push(timed(1)?);
        two_threads.push(timed(2)?);
    }
    sim.set_threads(threads).map_err(|e| e.to_string())?;
    let ratios: Vec<f64> = two_threads.iter().zip(&one_thread).map(|(two, one)| two / one).collect();
    let mut sorted = ratios.clone();
    sorted.sort_by(f64::total_cmp);
    let middle = sorted.len() / 2;
    let median_ratio = if sorted.len() % 2 == 1 { sorted[middle] } else { 0.5 * (sorted[middle - 1] + sorted[middle]) };
    let fastest = |rates: &[f64]| rates.iter().copied().fold(0.0, f64::max);
    let best_ratio = fastest(&two_threads) / fastest(&one_thread);
    Ok(ThreadComparison { rounds, steps, one_thread, two_threads, ratios, median_ratio, best_ratio })
}

/// Resident set size of this process (bytes), from `/proc/self/statm` (Linux).
fn resident_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: u64 = text.split_whitespace().nth(1)?.parse().ok()?;
    Some(pages * 4096)
}

/// What `dem bench --model walton --gas` runs: the elastic, smooth hard-sphere gas of the
/// event-driven engine's tests (periodic in x, y and z, no gravity, Walton's operator with
/// e_n = 1, β₀ = −1, μ = 0), `n` spheres of unit diameter on an FCC lattice
/// ([`dem_event::fcc_gas`]) at solid fraction `phi`, equilibrated by
/// [`GAS_EQUILIBRATION`] collisions per particle, then timed over `collisions` collisions.
#[derive(Clone, Debug)]
pub struct GasBenchOptions {
    /// Particles.
    pub n: usize,
    /// Solid fraction.
    pub phi: f64,
    /// Pair collisions timed.
    pub collisions: u64,
    /// Seed of the lattice sites and the velocities.
    pub seed: u64,
}

/// Collisions per particle run before the timing starts: enough to forget the lattice (the
/// velocity distribution relaxes within a few collisions per particle).
pub const GAS_EQUILIBRATION: u64 = 10;

/// Largest `--n` of the gas bench.
pub const MAX_GAS_PARTICLES: usize = 10_000_000;

/// The result (`dem bench --model walton --gas --json`); counts are those of the timed run.
#[derive(Clone, Debug, Serialize)]
pub struct GasBenchReport {
    /// `"walton"`.
    pub model: String,
    /// `"gas"`.
    pub system: String,
    /// Pair collisions per second of wall time.
    pub collisions_per_s: f64,
    /// Events (collisions and cell crossings) per second of wall time.
    pub events_per_s: f64,
    /// Particles.
    pub n: usize,
    /// Solid fraction.
    pub phi: f64,
    /// Box side (d).
    pub box_side: f64,
    /// Seed.
    pub seed: u64,
    /// Wall seconds of the timed run.
    pub wall_s: f64,
    /// Events processed: pair and wall collisions, cell crossings and rechecks.
    pub events: u64,
    /// Particle–particle collisions.
    pub pair_collisions: u64,
    /// Particle–wall collisions (none: the gas has no walls).
    pub wall_collisions: u64,
    /// Cell crossings.
    pub cell_crossings: u64,
    /// Wall searches resumed (none without walls).
    pub rechecks: u64,
    /// Predicted pair contacts dropped because the partner collided first.
    pub stale: u64,
    /// Collisions of the equilibration (not timed).
    pub equilibration_collisions: u64,
    /// Wall seconds of the equilibration.
    pub equilibration_wall_s: f64,
    /// Simulated time of the timed run (d/√(T/m) with T/m ≈ 1).
    pub simulated_time: f64,
    /// Version of dem.
    pub dem_version: String,
}

/// Runs the gas benchmark.
pub fn run_gas_bench(options: &GasBenchOptions) -> Result<GasBenchReport, String> {
    let phi_max = 0.5;
    if !(options.phi > 0.0 && options.phi <= phi_max) {
        return Err(format!("--phi = {} is out of range: allowed 0 < phi <= {phi_max}", options.phi));
    }
    if options.n < 2 || options.n > MAX_GAS_PARTICLES {
        return Err(format!("--n = {} is out of range: allowed 2 to {MAX_GAS_PARTICLES}", options.n));
    }
    if options.collisions == 0 {
        return Err("--collisions = 0 is out of range: allowed >= 1".into());
    }
    let (particles, side) = dem_event::fcc_gas(options.n, options.phi, options.seed)
        .ok_or_else(|| format!("--n = {} at --phi = {}: the lattice start would overlap", options.n, options.phi))?;
    if side < 3.0 {
        return Err(format!(
            "--n = {} at --phi = {}: the box side {side:.3} d is below three diameters (use more particles)",
            options.n, options.phi
        ));
    }
    let rule = dem_contact::WaltonOperator::new(1.0, -1.0, 0.0).map_err(|e| e.to_string())?;
    let domain = dem_event::EventBox::periodic(dem_core::Vec3::new(side, side, side));
    let mut sim = dem_event::EventSimulation::new(&particles, domain, vec![], dem_core::Vec3::zeros(), rule, 0.0)
        .map_err(|e| e.to_string())?;
    // Runs events until `target` more pair collisions: an event is at most one collision, so
    // running as many events as collisions are missing never overshoots.
    let collide = |sim: &mut dem_event::EventSimulation<dem_contact::WaltonOperator>, target: u64| {
        let end = sim.counts().pair_collisions + target;
        loop {
            let missing = end - sim.counts().pair_collisions;
            if missing == 0 {
                return Ok(());
            }
            if sim.run_events(missing) == 0 {
                return Err("the gas ran out of events".to_string());
            }
        }
    };
    let equilibration = GAS_EQUILIBRATION * options.n as u64 / 2;
    let start = Instant::now();
    collide(&mut sim, equilibration)?;
    let equilibration_wall_s = start.elapsed().as_secs_f64();
    let (before, t0) = (sim.counts(), sim.time());
    let start = Instant::now();
    collide(&mut sim, options.collisions)?;
    let wall_s = start.elapsed().as_secs_f64();
    let after = sim.counts();
    let events = after.events() - before.events();
    let pair_collisions = after.pair_collisions - before.pair_collisions;
    Ok(GasBenchReport {
        model: "walton".into(),
        system: "gas".into(),
        collisions_per_s: pair_collisions as f64 / wall_s,
        events_per_s: events as f64 / wall_s,
        n: options.n,
        phi: options.phi,
        box_side: side,
        seed: options.seed,
        wall_s,
        events,
        pair_collisions,
        wall_collisions: after.wall_collisions - before.wall_collisions,
        cell_crossings: after.cell_crossings - before.cell_crossings,
        rechecks: after.rechecks - before.rechecks,
        stale: after.stale - before.stale,
        equilibration_collisions: before.pair_collisions,
        equilibration_wall_s,
        simulated_time: sim.time() - t0,
        dem_version: env!("CARGO_PKG_VERSION").into(),
    })
}

/// `dem bench --model walton-fitted`: the bench's bed with the hard-sphere operator fitted to
/// its soft `lsd` contact, run event-driven, beside the soft engine's timed run of the same
/// bed (the LAMMPS protocol of [`run_bench`]) in the same command.
#[derive(Clone, Debug, Serialize)]
pub struct HardBedReport {
    /// `"walton-fitted"`.
    pub model: String,
    /// Particles.
    pub n: usize,
    /// All events processed per wall second of the timed part (collisions, cell crossings,
    /// wall-search rechecks).
    pub events_per_s: f64,
    /// Pair collisions per wall second.
    pub pair_events_per_s: f64,
    /// Wall collisions per wall second.
    pub wall_events_per_s: f64,
    /// Cell crossings per wall second.
    pub cell_events_per_s: f64,
    /// Other events (resumed wall searches) per wall second.
    pub other_events_per_s: f64,
    /// Simulated time per wall second of the timed part (τ/s).
    pub simulated_time_per_wall_s: f64,
    /// The soft engine's simulated time per wall second in this command's timed run at its
    /// time step (τ/s).
    pub soft_simulated_time_per_wall_s: f64,
    /// `simulated_time_per_wall_s / soft_simulated_time_per_wall_s` (the target: 10).
    pub speedup_over_soft: f64,
    /// Simulated time of the event-driven spin-up (τ): the soft spin-up's steps × its dt.
    pub spinup_time: f64,
    /// Simulated time timed (τ): `--event-time-factor` × the soft timed run's steps × dt.
    pub timed_time: f64,
    /// Wall seconds of the timed part.
    pub wall_s: f64,
    /// Events of the timed part.
    pub events: u64,
    /// Fraction of the timed part's collisions made elastic and smooth by the TC model.
    pub tc_fraction: f64,
    /// The TC time (τ): the fitted soft contact's duration.
    pub tc: f64,
    /// The soft engine's report (the same bed, same command).
    pub soft: BenchReport,
}

/// Runs [`HardBedReport`]: first the soft bench (`options`), then the fitted bed from a random
/// placement (hard spheres need a gap; the lattice of the LAMMPS protocol touches), spun up for
/// the soft spin-up's simulated time and timed for `time_factor` times the soft timed run's.
pub fn run_hard_bed_bench(options: &BenchOptions, time_factor: f64) -> Result<HardBedReport, String> {
    if !(time_factor.is_finite() && time_factor > 0.0) {
        return Err(format!("--event-time-factor = {time_factor} is out of range: allowed > 0"));
    }
    let soft = run_bench(options)?;
    let extra = ["contact.model=\"walton-fitted\"".to_string(), "particles.placement=\"random\"".into()];
    let (scenario, source) = bench_scenario(options, &extra)?;
    let fitted = dem_scenario::event_run::WaltonFitted::builtin();
    let mut bed = fitted.event_bed(&scenario, &source).map_err(|e| e.to_string())?;
    let tc =
        dem_scenario::registry::ModelEngine::contact_time(&fitted, &scenario, &source).map_err(|e| e.to_string())?;
    let sim = &mut bed.simulation;
    let spinup_time = options.spinup as f64 * soft.dt * options.dt_over_tc / options.spinup_dt_over_tc;
    sim.run_until(spinup_time).map_err(|e| format!("the hard-sphere bed failed during its spin-up: {e}"))?;
    let before = sim.counts();
    let timed_time = time_factor * options.steps as f64 * soft.dt;
    let start = Instant::now();
    sim.run_until(spinup_time + timed_time).map_err(|e| format!("the hard-sphere bed failed: {e}"))?;
    let wall_s = start.elapsed().as_secs_f64().max(1e-9);
    let after = sim.counts();
    let rate = |a: u64, b: u64| (a - b) as f64 / wall_s;
    let collisions =
        (after.pair_collisions + after.wall_collisions) - (before.pair_collisions + before.wall_collisions);
    let tc_collisions = after.tc_collisions - before.tc_collisions;
    let simulated_time_per_wall_s = timed_time / wall_s;
    Ok(HardBedReport {
        model: "walton-fitted".into(),
        n: options.n,
        events_per_s: rate(after.events(), before.events()),
        pair_events_per_s: rate(after.pair_collisions, before.pair_collisions),
        wall_events_per_s: rate(after.wall_collisions, before.wall_collisions),
        cell_events_per_s: rate(after.cell_crossings, before.cell_crossings),
        other_events_per_s: rate(after.rechecks, before.rechecks),
        simulated_time_per_wall_s,
        soft_simulated_time_per_wall_s: soft.simulated_time_per_wall_s,
        speedup_over_soft: simulated_time_per_wall_s / soft.simulated_time_per_wall_s,
        spinup_time,
        timed_time,
        wall_s,
        events: after.events() - before.events(),
        tc_fraction: if collisions > 0 { tc_collisions as f64 / collisions as f64 } else { 0.0 },
        tc,
        soft,
    })
}
